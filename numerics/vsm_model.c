/* vsm_model: swing right-hand side, PI + washout controller and the sinusoidal coupling sum.
 * See vsm_model.h for the equations. */
#include "vsm_model.h"

#include <math.h>

#include "vsm_law.h"

double vsm_model_u(const vsm_node_params *p, const vsm_node_state *y, double omega_ref) {
  if (p->ctrl != VSM_CTRL_PI_WASHOUT)
    return 0.0;
  return -p->Kp * (y->omega - omega_ref) - p->Ki * y->z;
}

void vsm_model_rhs(const vsm_node_params *p, const vsm_node_state *y, double P, double S,
                   double omega_ref, vsm_node_state *dydt) {
  vsm_law_get(p->law)->rates(p, y, P, S, omega_ref, dydt);
  if (p->ctrl == VSM_CTRL_PI_WASHOUT) /* on the frequency, whether a state or algebraic */
    dydt->z = (dydt->theta - omega_ref) - y->z / p->tau;
  else
    dydt->z = 0.0;
}

double vsm_coupling_sum(double theta_i, size_t k, const double *K, const double *theta_nb) {
  double s = 0.0;
  for (size_t j = 0; j < k; j++)
    s += K[j] * sin(theta_i - theta_nb[j]);
  return s;
}

double vsm_coupling_sum_phi(double theta_i, size_t k, const double *K, const double *phi,
                            const double *theta_nb) {
  if (!phi)
    return vsm_coupling_sum(theta_i, k, K, theta_nb);
  double s = 0.0;
  for (size_t j = 0; j < k; j++)
    s += K[j] * sin(theta_i - theta_nb[j] - phi[j]);
  return s;
}
