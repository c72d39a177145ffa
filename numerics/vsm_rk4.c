/* vsm_rk4: RK4 split into two exchange rounds; see vsm_rk4.h for why this is exact. */
#include "vsm_rk4.h"

void vsm_rk4_angles12(double theta, double omega, double h, vsm_stage_angles *out) {
  out->a[0] = theta;
  out->a[1] = theta + 0.5 * h * omega;
}

static void axpy(const vsm_node_state *y, double c, const vsm_node_state *k, vsm_node_state *out) {
  out->theta = y->theta + c * k->theta;
  out->omega = y->omega + c * k->omega;
  out->z = y->z + c * k->z;
}

void vsm_rk4_round_a(const vsm_node_params *p, const vsm_node_state *y, double P, double S1,
                     double S2, const double omega_ref[3], double h, vsm_rk4_work *w,
                     vsm_stage_angles *out) {
  vsm_node_state y2;
  vsm_rk4_angles12(y->theta, y->omega, h, out);
  vsm_model_rhs(p, y, P, S1, omega_ref[0], &w->k1);
  axpy(y, 0.5 * h, &w->k1, &y2);
  y2.theta = out->a[1]; /* the same expression the neighbours evaluate from (theta, omega) */
  vsm_model_rhs(p, &y2, P, S2, omega_ref[1], &w->k2);
  axpy(y, 0.5 * h, &w->k2, &w->y3);
  out->a[2] = w->y3.theta;
  out->a[3] = y->theta + h * w->y3.omega;
}

void vsm_rk4_round_b(const vsm_node_params *p, const vsm_node_state *y, double P, double S3,
                     double S4, const double omega_ref[3], double h, const vsm_rk4_work *w,
                     vsm_node_state *y_next) {
  vsm_node_state k3, k4, y4;
  vsm_model_rhs(p, &w->y3, P, S3, omega_ref[1], &k3);
  axpy(y, h, &k3, &y4);
  vsm_model_rhs(p, &y4, P, S4, omega_ref[2], &k4);
  const double c = h / 6.0;
  y_next->theta = y->theta + c * (w->k1.theta + 2.0 * w->k2.theta + 2.0 * k3.theta + k4.theta);
  y_next->omega = y->omega + c * (w->k1.omega + 2.0 * w->k2.omega + 2.0 * k3.omega + k4.omega);
  y_next->z = y->z + c * (w->k1.z + 2.0 * w->k2.z + 2.0 * k3.z + k4.z);
}
