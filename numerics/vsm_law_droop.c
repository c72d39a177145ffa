/* vsm_law_droop: frequency droop with a power-measurement filter,
 *   tau_f w' = -w + mp (P - P_e + u);   tau_f = 0: w = mp (P - P_e + u) (algebraic),
 * with the PI solved for w in closed form: w = mp (P - P_e + Kp w_ref - Ki z) / (1 + mp Kp). */
#include <math.h>
#include <stddef.h>

#include "vsm_law.h"

static int algebraic(const vsm_node_params *p) { return !(p->tau_f > 0.0); }

static void rates(const vsm_node_params *p, const vsm_node_state *y, double P, double S,
                  double omega_ref, vsm_node_state *dydt) {
  dydt->pm = 0.0;
  if (p->tau_f > 0.0) {
    const double u = vsm_model_u(p, y, omega_ref);
    dydt->theta = y->omega;
    dydt->omega = (-y->omega + p->mp * (P - S + u)) / p->tau_f;
    return;
  }
  dydt->theta = p->ctrl == VSM_CTRL_PI_WASHOUT
                    ? p->mp * (P - S + p->Kp * omega_ref - p->Ki * y->z) / (1.0 + p->mp * p->Kp)
                    : p->mp * (P - S);
  dydt->omega = 0.0;
}

static void steady(const vsm_node_params *p, double *alpha, double *gamma) {
  *alpha = 1.0 / p->mp;
  *gamma = 0.0;
}

/* tau_f omega' + omega = mp (...) is M_eq omega' + D_eq omega = (...) with M_eq = tau_f / mp */
static double inertia(const vsm_node_params *p) { return p->tau_f / p->mp; }

static double accel(const vsm_node_params *p, double omega, double p_m, double p_e, double u) {
  return p->tau_f > 0.0 ? (-omega + p->mp * (p_m - p_e + u)) / p->tau_f : NAN;
}

static unsigned states(const vsm_node_params *p) {
  return p->tau_f > 0.0 ? VSM_X_BIT(VSM_X_OMEGA) : 0u;
}

static void tangent(const vsm_node_params *p, const vsm_node_state *dy, double dS, double dref,
                    vsm_node_state *d) {
  d->pm = 0.0;
  if (p->tau_f > 0.0) {
    const double du = vsm_law_du(p, dy, dref);
    d->theta = dy->omega;
    d->omega = (-dy->omega + p->mp * (-dS + du)) / p->tau_f;
    return;
  }
  d->theta = p->ctrl == VSM_CTRL_PI_WASHOUT
                 ? p->mp * (-dS + p->Kp * dref - p->Ki * dy->z) / (1.0 + p->mp * p->Kp)
                 : p->mp * -dS;
  d->omega = 0.0;
}

static const vsm_law_param params[] = {
    {"mp", offsetof(vsm_node_params, mp), 1, "rad/s per pu"},
    {"tau_f", offsetof(vsm_node_params, tau_f), 0, "s"},
    {NULL, 0, 0, NULL}};

const vsm_law vsm_law_droop = {"droop", params, algebraic, rates, steady, inertia,
    vsm_law_rest_plain, vsm_law_p_m_setpoint, accel, states, tangent};
