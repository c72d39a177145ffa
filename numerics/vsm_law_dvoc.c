/* vsm_law_dvoc: the phase dynamics of dispatchable virtual oscillator control at constant
 * amplitude, w = w_c + (eta / v_set^2) (P - P_e + u), where w_c is the broadcast reference as
 * this node receives it: the one law in which the reference enters primary control directly.
 * With the PI solved for w in closed form: w = w_c + g (P - P_e - Ki z) / (1 + g Kp). */
#include <math.h>
#include <stddef.h>

#include "vsm_law.h"

double vsm_law_dvoc_gain(const vsm_node_params *p) { return p->eta / (p->v_set * p->v_set); }

static void rates(const vsm_node_params *p, const vsm_node_state *y, double P, double S,
                  double omega_ref, vsm_node_state *dydt) {
  const double g = vsm_law_dvoc_gain(p);
  dydt->theta = p->ctrl == VSM_CTRL_PI_WASHOUT
                    ? omega_ref + g * (P - S - p->Ki * y->z) / (1.0 + g * p->Kp)
                    : omega_ref + g * (P - S);
  dydt->omega = 0.0;
  dydt->pm = 0.0;
}

/* Omega = w_c + g (P - P_e): P_e = P - Omega / g + w_c / g */
static void steady(const vsm_node_params *p, double *alpha, double *gamma) {
  const double g = vsm_law_dvoc_gain(p);
  *alpha = 1.0 / g;
  *gamma = 1.0 / g;
}

static double inertia(const vsm_node_params *p) {
  (void)p;
  return 0.0;
}

static double accel(const vsm_node_params *p, double omega, double p_m, double p_e, double u) {
  (void)p;
  (void)omega;
  (void)p_m;
  (void)p_e;
  (void)u;
  return NAN;
}

static unsigned states(const vsm_node_params *p) {
  (void)p;
  return 0u;
}

static void tangent(const vsm_node_params *p, const vsm_node_state *dy, double dS, double dref,
                    vsm_node_state *d) {
  const double g = vsm_law_dvoc_gain(p);
  d->theta = p->ctrl == VSM_CTRL_PI_WASHOUT ? dref + g * (-dS - p->Ki * dy->z) / (1.0 + g * p->Kp)
                                            : dref + g * -dS;
  d->omega = 0.0;
  d->pm = 0.0;
}

static const vsm_law_param params[] = {
    {"eta", offsetof(vsm_node_params, eta), 1, "rad/s per pu at v_set = 1"},
    {"v_set", offsetof(vsm_node_params, v_set), 1, "pu"},
    {NULL, 0, 0, NULL}};

const vsm_law vsm_law_dvoc = {"dvoc", params, vsm_law_always, rates, steady, inertia,
    vsm_law_rest_plain, vsm_law_p_m_setpoint, accel, states, tangent};
