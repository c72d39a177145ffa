/* vsm_exchange: the exchange rules of a distributed step; see vsm_exchange.h. */
#include "vsm_exchange.h"

#include "vsm_model.h"

vsm_exchange vsm_exchange_choose(int zoh, int algebraic, int delayed, int two_round) {
  if (!two_round && !zoh && !delayed && !algebraic)
    return VSM_EXCHANGE_ONE_ROUND;
  if (zoh)
    return VSM_EXCHANGE_ZOH;
  return algebraic ? VSM_EXCHANGE_FOUR_ROUND : VSM_EXCHANGE_TWO_ROUND;
}

const char *vsm_exchange_name(vsm_exchange x) {
  static const char *const names[VSM_N_EXCHANGES] = {"one-round", "two-round", "four-round", "zoh"};
  return (unsigned)x < VSM_N_EXCHANGES ? names[x] : NULL;
}

int vsm_exchange_has_stage(vsm_exchange x) {
  return x == VSM_EXCHANGE_TWO_ROUND || x == VSM_EXCHANGE_FOUR_ROUND;
}

int vsm_exchange_staged(vsm_exchange x) { return x == VSM_EXCHANGE_FOUR_ROUND || x == VSM_EXCHANGE_ZOH; }

int vsm_exchange_stage_used(vsm_exchange x, int s) { return x == VSM_EXCHANGE_ZOH ? 0 : s; }

double vsm_exchange_angle(vsm_exchange x, const vsm_exchange_sample *m, double h, int s) {
  switch (vsm_exchange_stage_used(x, s)) {
  case 0: return m->theta;
  case 1: {
    if (x == VSM_EXCHANGE_FOUR_ROUND)
      return m->a2;
    vsm_stage_angles a;
    vsm_rk4_angles12(m->theta, m->omega, h, &a);
    return a.a[1];
  }
  case 2: return m->a3;
  default: return m->a4;
  }
}

void vsm_exchange_angles(vsm_exchange x, const vsm_exchange_sample *m, double h, double out[4]) {
  for (int s = 0; s < 4; s++)
    out[s] = vsm_exchange_angle(x, m, h, s);
}

void vsm_exchange_round_a(const vsm_node_params *p, const vsm_node_state *y, double P, size_t k,
                          const double *K, const double *phi, const double *nb_a1,
                          const double *nb_a2, const double wref[3], double h, double *a3,
                          double *a4) {
  vsm_stage_angles a;
  vsm_rk4_angles12(y->theta, y->omega, h, &a);
  const double S1 = vsm_coupling_sum_phi(a.a[0], k, K, phi, nb_a1);
  const double S2 = vsm_coupling_sum_phi(a.a[1], k, K, phi, nb_a2);
  vsm_rk4_work w;
  vsm_rk4_round_a(p, y, P, S1, S2, wref, h, &w, &a);
  *a3 = a.a[2];
  *a4 = a.a[3];
}

void vsm_exchange_one_round_step(const vsm_node_params *p, vsm_node_state *y, double P, size_t k,
                                 const double *K, const double *phi, const double *nb_a1,
                                 const double *nb_a2, const double *nb_a3, const double *nb_a4,
                                 const double wref[3], double h, vsm_rk4_work *w) {
  vsm_stage_angles a;
  vsm_rk4_angles12(y->theta, y->omega, h, &a);
  const double S1 = vsm_coupling_sum_phi(a.a[0], k, K, phi, nb_a1);
  const double S2 = vsm_coupling_sum_phi(a.a[1], k, K, phi, nb_a2);
  vsm_rk4_round_a(p, y, P, S1, S2, wref, h, w, &a);
  const double S3 = vsm_coupling_sum_phi(a.a[2], k, K, phi, nb_a3);
  const double S4 = vsm_coupling_sum_phi(a.a[3], k, K, phi, nb_a4);
  vsm_rk4_round_b(p, y, P, S3, S4, wref, h, w, y);
}

long vsm_exchange_ref_source(long step, long ref_delay) { return step - ref_delay; }

void vsm_exchange_reference(const double *broadcast, double at0, double out[3]) {
  if (broadcast) {
    out[0] = broadcast[0];
    out[1] = broadcast[1];
    out[2] = broadcast[2];
  } else {
    out[0] = out[1] = out[2] = at0;
  }
}
