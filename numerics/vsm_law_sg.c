/* vsm_law_sg: a synchronous machine with a first-order turbine-governor,
 *   M w' + D w = p_m - P_e,   T_g p_m' = P + u - p_m - w / R
 * (the reference-tracking u acts on the governor's set-point). */
#include <stddef.h>

#include "vsm_law.h"

static void rates(const vsm_node_params *p, const vsm_node_state *y, double P, double S,
                  double omega_ref, vsm_node_state *dydt) {
  const double u = vsm_model_u(p, y, omega_ref);
  dydt->theta = y->omega;
  dydt->omega = (y->pm - p->D * y->omega - S) / p->M;
  dydt->pm = (P + u - y->pm - y->omega / p->R) / p->T_g;
}

/* p_m = P + u - Omega / R and D Omega = p_m - P_e */
static void steady(const vsm_node_params *p, double *alpha, double *gamma) {
  *alpha = p->D + 1.0 / p->R;
  *gamma = 0.0;
}

static double inertia(const vsm_node_params *p) { return p->M; }

/* at rest the governor delivers the set-point */
static void rest(const vsm_node_params *p, double P, double theta, vsm_node_state *y) {
  (void)p;
  *y = (vsm_node_state){theta, 0.0, 0.0, P};
}

static double p_m(const vsm_node_state *y, double P) {
  (void)P;
  return y->pm;
}

/* the row's p_m is the governor state; u acts on the governor, not on the swing equation */
static double accel(const vsm_node_params *p, double omega, double p_m, double p_e, double u) {
  (void)u;
  return (p_m - p->D * omega - p_e) / p->M;
}

static unsigned states(const vsm_node_params *p) {
  (void)p;
  return VSM_X_BIT(VSM_X_OMEGA) | VSM_X_BIT(VSM_X_PM);
}

static void tangent(const vsm_node_params *p, const vsm_node_state *dy, double dS, double dref,
                    vsm_node_state *d) {
  const double du = vsm_law_du(p, dy, dref);
  d->theta = dy->omega;
  d->omega = (dy->pm - p->D * dy->omega - dS) / p->M;
  d->pm = (du - dy->pm - dy->omega / p->R) / p->T_g;
}

static const vsm_law_param params[] = {
    {"M", offsetof(vsm_node_params, M), 1, "pu s^2/rad"},
    {"D", offsetof(vsm_node_params, D), 0, "pu s/rad"},
    {"R", offsetof(vsm_node_params, R), 1, "rad/s per pu"},
    {"T_g", offsetof(vsm_node_params, T_g), 1, "s"},
    {NULL, 0, 0, NULL}};

const vsm_law vsm_law_sg = {"sg", params, vsm_law_never, rates, steady, inertia,
    rest, p_m, accel, states, tangent};
