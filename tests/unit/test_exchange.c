/* test_exchange: the exchange rules without DDS (numerics/vsm_exchange).
 *   (a) the choice of exchange for every combination of zoh, algebraic, delayed, two-round;
 *   (b) a neighbour's stage angles under each exchange;
 *   (c) the one-round exchange: every node of a lossy ring with a chord computes each
 *       neighbour's round A from the States alone, then its own step; 200 steps of that equal
 *       the central reference solver (vsm_network) bit for bit, and differ from it when a
 *       neighbour's round A takes the stage-1 angles for stage 2 (so the check can fail);
 *   (d) the pre-t = 0 reference rule;
 *   (e) the route: what the scenario asks for, and auto's rule from the neighbourhood sizes
 *       (a ring stays direct, all-to-all goes through the relay from 6 nodes up, the two-hop
 *       neighbourhood counts in the one-round exchange). */
#include <string.h>

#include "vsm_exchange.h"
#include "vsm_network.h"
#include "vsm_test.h"

#define N 5

/* a ring 0-1-2-3-4 with the chord 0-2: CSR in index order */
static const size_t off[N + 1] = {0, 3, 5, 8, 10, 12};
static const size_t idx[12] = {1, 2, 4, 0, 2, 0, 1, 3, 2, 4, 3, 0};
static double Kv[12], phiv[12];

static void edges(void) {
  for (size_t i = 0; i < N; i++)
    for (size_t e = off[i]; e < off[i + 1]; e++) {
      const size_t j = idx[e], a = i < j ? i : j, b = i < j ? j : i;
      Kv[e] = 2.0 + 0.5 * (double)a + 0.25 * (double)b; /* symmetric */
      phiv[e] = 0.01 * (double)(a + b);                 /* phi_ij = phi_ji */
    }
}

/* One step of the one-round exchange for every node, from the step-start states only. */
static void one_round(const vsm_node_params *p, vsm_node_state *y, const double *P,
                      const double wref[3], double h, int wrong) {
  vsm_node_state y0[N];
  memcpy(y0, y, sizeof y0);
  double a1[N], a2[N];
  for (size_t i = 0; i < N; i++) {
    vsm_stage_angles a;
    vsm_rk4_angles12(y0[i].theta, y0[i].omega, h, &a);
    a1[i] = a.a[0];
    a2[i] = a.a[1];
  }
  for (size_t i = 0; i < N; i++) {
    const size_t k = off[i + 1] - off[i];
    double n1[N], n2[N], n3[N], n4[N];
    for (size_t q = 0; q < k; q++) {
      const size_t j = idx[off[i] + q], kj = off[j + 1] - off[j];
      double b1[N], b2[N], K[N], phi[N];
      for (size_t r = 0; r < kj; r++) {
        const size_t e = off[j] + r;
        b1[r] = a1[idx[e]];
        b2[r] = wrong ? a1[idx[e]] : a2[idx[e]];
        K[r] = Kv[e];
        phi[r] = phiv[e];
      }
      n1[q] = a1[j];
      n2[q] = a2[j];
      vsm_exchange_round_a(&p[j], &y0[j], P[j], kj, K, phi, b1, b2, wref, h, &n3[q], &n4[q]);
    }
    vsm_rk4_work w;
    vsm_exchange_one_round_step(&p[i], &y[i], P[i], k, Kv + off[i], phiv + off[i], n1, n2, n3, n4,
                                wref, h, &w);
  }
}

static void test_choose(void) {
  for (int z = 0; z < 2; z++)
    for (int a = 0; a < 2; a++)
      for (int d = 0; d < 2; d++)
        for (int t = 0; t < 2; t++) {
          const vsm_exchange x = vsm_exchange_choose(z, a, d, t);
          const vsm_exchange want = !z && !a && !d && !t ? VSM_EXCHANGE_ONE_ROUND
                                    : z                   ? VSM_EXCHANGE_ZOH
                                    : a                   ? VSM_EXCHANGE_FOUR_ROUND
                                                          : VSM_EXCHANGE_TWO_ROUND;
          CHECK(x == want, "zoh %d algebraic %d delayed %d two-round %d: got %d", z, a, d, t, (int)x);
        }
  CHECK(!strcmp(vsm_exchange_name(VSM_EXCHANGE_ONE_ROUND), "one-round"), "name");
  CHECK(!strcmp(vsm_exchange_name(VSM_EXCHANGE_TWO_ROUND), "two-round"), "name");
  CHECK(!strcmp(vsm_exchange_name(VSM_EXCHANGE_FOUR_ROUND), "four-round"), "name");
  CHECK(!strcmp(vsm_exchange_name(VSM_EXCHANGE_ZOH), "zoh"), "name");
  CHECK(vsm_exchange_name(VSM_N_EXCHANGES) == NULL, "an unknown exchange has no name");
  CHECK(vsm_exchange_staged(VSM_EXCHANGE_FOUR_ROUND) && vsm_exchange_staged(VSM_EXCHANGE_ZOH) &&
            !vsm_exchange_staged(VSM_EXCHANGE_ONE_ROUND) && !vsm_exchange_staged(VSM_EXCHANGE_TWO_ROUND),
        "four-round and zoh integrate stage by stage");
}

static void test_angles(void) {
  const vsm_exchange_sample m = {0.3, -0.2, 11.0, 12.0, 13.0};
  const double h = 0.01;
  double out[4];
  vsm_exchange_angles(VSM_EXCHANGE_TWO_ROUND, &m, h, out);
  CHECK(out[0] == 0.3 && out[1] == 0.3 + 0.5 * h * -0.2 && out[2] == 12.0 && out[3] == 13.0,
        "two-round: theta, theta + h/2 omega, a3, a4: %g %g %g %g", out[0], out[1], out[2], out[3]);
  vsm_exchange_angles(VSM_EXCHANGE_FOUR_ROUND, &m, h, out);
  CHECK(out[0] == 0.3 && out[1] == 11.0 && out[2] == 12.0 && out[3] == 13.0,
        "four-round: theta, a2, a3, a4: %g %g %g %g", out[0], out[1], out[2], out[3]);
  vsm_exchange_angles(VSM_EXCHANGE_ZOH, &m, h, out);
  CHECK(out[0] == 0.3 && out[1] == 0.3 && out[2] == 0.3 && out[3] == 0.3, "zoh: theta at every stage");
  for (int s = 0; s < 4; s++)
    CHECK(vsm_exchange_stage_used(VSM_EXCHANGE_ZOH, s) == 0 &&
              vsm_exchange_stage_used(VSM_EXCHANGE_TWO_ROUND, s) == s,
          "stage used at %d", s);
}

static void test_one_round(void) {
  edges();
  const double h = 0.002, P0[N] = {0.5, -0.2, 0.3, -0.4, -0.2};
  vsm_node_params p[N];
  vsm_node_state y[N];
  for (size_t i = 0; i < N; i++) {
    p[i] = (vsm_node_params){.M = 1.0 + 0.3 * (double)i, .D = 1.5, .Kp = i % 2 ? 3.0 : 0.0,
                             .Ki = i % 2 ? 1.5 : 0.0, .tau = 1.0,
                             .ctrl = i % 2 ? VSM_CTRL_PI_WASHOUT : VSM_CTRL_NONE,
                             .law = i == 3 ? VSM_LAW_SG : VSM_LAW_VSM, .R = 0.5, .T_g = 0.4};
    y[i] = (vsm_node_state){0.05 * (double)i, 0.01 * (double)(i % 3), 0.0, i == 3 ? P0[i] : 0.0};
  }
  vsm_network net;
  CHECK(vsm_network_init(&net, N, h, p, off, idx, Kv, y, P0) == 0, "network init");
  net.nb_phi = phiv;
  vsm_node_state yd[N], yw[N];
  memcpy(yd, y, sizeof yd);
  memcpy(yw, y, sizeof yw);
  const double wref[3] = {0.01, 0.012, 0.014};
  for (int n = 0; n < 200; n++) {
    vsm_network_step(&net, wref);
    one_round(p, yd, P0, wref, h, 0);
    one_round(p, yw, P0, wref, h, 1);
  }
  CHECK(memcmp(net.y, yd, sizeof yd) == 0, "one-round exchange equals the central RK4 bit for bit "
        "(node 0 omega %.17g vs %.17g)", yd[0].omega, net.y[0].omega);
  int differs = 0;
  for (size_t i = 0; i < N; i++)
    differs |= memcmp(&net.y[i], &yw[i], sizeof yw[i]) != 0;
  CHECK(differs, "a neighbour's round A with stage-1 angles for stage 2 differs (the check can fail)");
  vsm_network_free(&net);
}

static void test_reference(void) {
  const double b[3] = {1.0, 2.0, 3.0};
  double out[3];
  vsm_exchange_reference(b, 9.0, out);
  CHECK(out[0] == 1.0 && out[1] == 2.0 && out[2] == 3.0, "broadcast values of the source step");
  vsm_exchange_reference(NULL, 9.0, out);
  CHECK(out[0] == 9.0 && out[1] == 9.0 && out[2] == 9.0, "before t = 0: the value at t = 0");
  CHECK(vsm_exchange_ref_source(10, 3) == 7 && vsm_exchange_ref_source(2, 3) < 0, "source step");
}

/* CSR of a ring or all-to-all network of n nodes (neighbours in index order) */
static void graph(size_t n, int a2a, size_t *o, size_t *x) {
  size_t e = 0;
  for (size_t i = 0; i < n; i++) {
    o[i] = e;
    for (size_t j = 0; j < n; j++)
      if (j != i && (a2a || j == (i + 1) % n || (j + 1) % n == i))
        x[e++] = j;
  }
  o[n] = e;
}

static void test_route(void) {
  size_t o[65], x[64 * 64];
  unsigned char mark[64];
  char why[96];
  vsm_route r;
  CHECK(vsm_route_parse("relay", &r) == 0 && r == VSM_ROUTE_RELAY && vsm_route_parse("auto", &r) == 0 &&
            r == VSM_ROUTE_AUTO && vsm_route_parse("direct", &r) == 0 && r == VSM_ROUTE_DIRECT,
        "route names");
  CHECK(vsm_route_parse("Relay", &r) != 0 && vsm_route_parse("", &r) != 0, "unknown route names refused");
  graph(64, 0, o, x);
  CHECK(!vsm_route_relay(VSM_ROUTE_AUTO, VSM_EXCHANGE_ONE_ROUND, 64, o, x, mark, why, sizeof why),
        "a 64-ring stays direct: %s", why);
  CHECK(strstr(why, "two-hop neighbourhood of 4.0") != NULL, "the ring's two-hop size: %s", why);
  CHECK(vsm_route_relay(VSM_ROUTE_RELAY, VSM_EXCHANGE_ONE_ROUND, 64, o, x, mark, why, sizeof why),
        "asked for, a ring goes through the relay");
  graph(5, 1, o, x);
  CHECK(!vsm_route_relay(VSM_ROUTE_AUTO, VSM_EXCHANGE_TWO_ROUND, 5, o, x, mark, why, sizeof why),
        "all-to-all 5 stays direct: %s", why);
  graph(6, 1, o, x);
  CHECK(vsm_route_relay(VSM_ROUTE_AUTO, VSM_EXCHANGE_TWO_ROUND, 6, o, x, mark, why, sizeof why),
        "all-to-all 6 goes through the relay: %s", why);
  graph(54, 1, o, x);
  CHECK(vsm_route_relay(VSM_ROUTE_AUTO, VSM_EXCHANGE_ONE_ROUND, 54, o, x, mark, why, sizeof why) &&
            strstr(why, "of 53.0") != NULL,
        "all-to-all 54: %s", why);
  CHECK(!vsm_route_relay(VSM_ROUTE_DIRECT, VSM_EXCHANGE_ONE_ROUND, 54, o, x, mark, why, sizeof why),
        "asked for, all-to-all 54 stays direct");
}

int main(void) {
  test_route();
  test_choose();
  test_angles();
  test_one_round();
  test_reference();
  return vsm_test_done();
}
