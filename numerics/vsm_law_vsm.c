/* vsm_law_vsm: the virtual synchronous machine (the paper's model), M w' + D w = P - P_e + u. */
#include <stddef.h>

#include "vsm_law.h"

static void rates(const vsm_node_params *p, const vsm_node_state *y, double P, double S,
                  double omega_ref, vsm_node_state *dydt) {
  const double u = vsm_model_u(p, y, omega_ref);
  dydt->theta = y->omega;
  dydt->omega = (P - p->D * y->omega - S + u) / p->M;
  dydt->pm = 0.0;
}

static void steady(const vsm_node_params *p, double *alpha, double *gamma) {
  *alpha = p->D;
  *gamma = 0.0;
}

static double inertia(const vsm_node_params *p) { return p->M; }

/* the row's p_m is P */
static double accel(const vsm_node_params *p, double omega, double p_m, double p_e, double u) {
  return (p_m - p->D * omega - p_e + u) / p->M;
}

static unsigned states(const vsm_node_params *p) {
  (void)p;
  return VSM_X_BIT(VSM_X_OMEGA);
}

static void tangent(const vsm_node_params *p, const vsm_node_state *dy, double dS, double dref,
                    vsm_node_state *d) {
  const double du = vsm_law_du(p, dy, dref);
  d->theta = dy->omega;
  d->omega = (-p->D * dy->omega - dS + du) / p->M;
  d->pm = 0.0;
}

static const vsm_law_param params[] = {
    {"M", offsetof(vsm_node_params, M), 1, "pu s^2/rad"},
    {"D", offsetof(vsm_node_params, D), 0, "pu s/rad"},
    {NULL, 0, 0, NULL}};

const vsm_law vsm_law_vsm = {"vsm", params, vsm_law_never, rates, steady, inertia,
    vsm_law_rest_plain, vsm_law_p_m_setpoint, accel, states, tangent};
