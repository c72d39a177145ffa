/* vsm_rk4: RK4 by stages, and the two exchange rounds built from them; see vsm_rk4.h for why
 * this is exact. */
#include "vsm_rk4.h"

#include <math.h>

static void axpy(const vsm_node_state *y, double c, const vsm_node_state *k, vsm_node_state *out) {
  out->theta = y->theta + c * k->theta;
  out->omega = y->omega + c * k->omega;
  out->z = y->z + c * k->z;
  out->pm = y->pm + c * k->pm;
}

void vsm_rk4_begin(const vsm_node_state *y, vsm_rk4_work *w) { w->ys = *y; }

double vsm_rk4_stage(const vsm_node_params *p, const vsm_node_state *y, double P, double S,
                     const double omega_ref[3], double h, int s, vsm_rk4_work *w) {
  static const int ref_of[4] = {0, 1, 1, 2};
  vsm_model_rhs(p, &w->ys, P, S, omega_ref[ref_of[s]], &w->k[s]);
  if (s == 3)
    return NAN;
  axpy(y, s == 2 ? h : 0.5 * h, &w->k[s], &w->ys);
  if (s == 1)
    w->y3 = w->ys;
  return w->ys.theta;
}

void vsm_rk4_finish(const vsm_node_state *y, double h, const vsm_rk4_work *w,
                    vsm_node_state *y_next) {
  const double c = h / 6.0;
  const vsm_node_state *k = w->k;
  y_next->theta = y->theta + c * (k[0].theta + 2.0 * k[1].theta + 2.0 * k[2].theta + k[3].theta);
  y_next->omega = y->omega + c * (k[0].omega + 2.0 * k[1].omega + 2.0 * k[2].omega + k[3].omega);
  y_next->z = y->z + c * (k[0].z + 2.0 * k[1].z + 2.0 * k[2].z + k[3].z);
  y_next->pm = y->pm + c * (k[0].pm + 2.0 * k[1].pm + 2.0 * k[2].pm + k[3].pm);
}

void vsm_rk4_angles12(double theta, double omega, double h, vsm_stage_angles *out) {
  out->a[0] = theta;
  out->a[1] = theta + 0.5 * h * omega;
}

void vsm_rk4_round_a(const vsm_node_params *p, const vsm_node_state *y, double P, double S1,
                     double S2, const double omega_ref[3], double h, vsm_rk4_work *w,
                     vsm_stage_angles *out) {
  vsm_rk4_begin(y, w);
  out->a[0] = y->theta;
  out->a[1] = vsm_rk4_stage(p, y, P, S1, omega_ref, h, 0, w); /* = theta + h/2 omega */
  out->a[2] = vsm_rk4_stage(p, y, P, S2, omega_ref, h, 1, w);
  /* a4 = theta + h k3.theta, and k3.theta = y3.omega whatever S3 is (theta' = omega) */
  out->a[3] = y->theta + h * w->y3.omega;
}

void vsm_rk4_round_b(const vsm_node_params *p, const vsm_node_state *y, double P, double S3,
                     double S4, const double omega_ref[3], double h, vsm_rk4_work *w,
                     vsm_node_state *y_next) {
  w->ys = w->y3;
  vsm_rk4_stage(p, y, P, S3, omega_ref, h, 2, w);
  vsm_rk4_stage(p, y, P, S4, omega_ref, h, 3, w);
  vsm_rk4_finish(y, h, w, y_next);
}
