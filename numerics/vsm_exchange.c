/* vsm_exchange: the exchange rules of a distributed step; see vsm_exchange.h. */
#include "vsm_exchange.h"

#include <stdio.h>
#include <string.h>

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

const char *vsm_route_name(vsm_route r) {
  static const char *const names[] = {"auto", "direct", "relay"};
  return (unsigned)r < 3 ? names[r] : NULL;
}

int vsm_route_parse(const char *name, vsm_route *out) {
  for (int r = 0; r < 3; r++)
    if (!strcmp(name, vsm_route_name((vsm_route)r))) {
      *out = (vsm_route)r;
      return 0;
    }
  return -1;
}

int vsm_route_relay(vsm_route asked, vsm_exchange x, size_t n, const size_t *nb_off,
                    const size_t *nb_idx, unsigned char *mark, char *why, size_t len) {
  if (asked != VSM_ROUTE_AUTO) {
    snprintf(why, len, "the scenario asks for it (\"exchange\": \"%s\")", vsm_route_name(asked));
    return asked == VSM_ROUTE_RELAY;
  }
  double sum = 0.0; /* deliveries per round, direct */
  for (size_t i = 0; i < n; i++) {
    if (x != VSM_EXCHANGE_ONE_ROUND) {
      sum += (double)(nb_off[i + 1] - nb_off[i]);
      continue;
    }
    memset(mark, 0, n);
    size_t h = 0;
    for (size_t e = nb_off[i]; e < nb_off[i + 1]; e++) {
      const size_t j = nb_idx[e];
      h += !mark[j];
      mark[j] = 1;
      for (size_t f = nb_off[j]; f < nb_off[j + 1]; f++) {
        const size_t m = nb_idx[f];
        if (m != i && !mark[m]) {
          mark[m] = 1;
          h++;
        }
      }
    }
    sum += (double)h;
  }
  const double mean = sum / (double)n, limit = 2.0 * VSM_ROUTE_RELAY_RATIO;
  const int relay = mean >= limit;
  snprintf(why, len, "auto: a mean %s of %.1f nodes %s %g", x == VSM_EXCHANGE_ONE_ROUND ? "two-hop neighbourhood" : "neighbourhood", mean,
           relay ? ">=" : "<", limit);
  return relay;
}
