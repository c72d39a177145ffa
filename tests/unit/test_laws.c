/* test_laws: the grid-forming laws of issue 11 (numerics/vsm_law*.c).
 *   (a) each law's rates against the equations, hand-evaluated; the closed forms of
 *       the algebraic laws with the PI satisfy their implicit equations w = mp (P - S + u(w)),
 *       w = w_c + g (P - S + u(w));
 *   (b) fourth order for each law alone and for a mixed fleet: the error of the RK4 network
 *       step against a fine solution falls ~16x per halving of dt (first-order nodes need
 *       every stage's angles: a scheme that held them would be first order);
 *   (c) the steady-state sensitivities: an isolated node of each law without the PI settles
 *       at Omega = (P + gamma w_ref) / alpha, the value vsm_law_steady gives;
 *   (d) a four-stage step equals the two rounds A and B bit for bit for the dynamic laws.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "vsm_law.h"
#include "vsm_model.h"
#include "vsm_network.h"
#include "vsm_rk4.h"
#include "vsm_test.h"

static const vsm_node_params P_VSM = {.M = 2.0, .D = 3.0, .Kp = 8.0, .Ki = 4.0, .tau = 1.5,
                                      .ctrl = VSM_CTRL_PI_WASHOUT, .law = VSM_LAW_VSM};
static const vsm_node_params P_DROOPF = {.Kp = 4.0, .Ki = 2.0, .tau = 1.0, .ctrl = VSM_CTRL_PI_WASHOUT,
                                         .law = VSM_LAW_DROOP, .mp = 0.25, .tau_f = 0.4};
static const vsm_node_params P_DROOP0 = {.Kp = 4.0, .Ki = 2.0, .tau = 1.0, .ctrl = VSM_CTRL_PI_WASHOUT,
                                         .law = VSM_LAW_DROOP, .mp = 0.25, .tau_f = 0.0};
static const vsm_node_params P_DVOC = {.Kp = 2.0, .Ki = 1.5, .tau = 2.0, .ctrl = VSM_CTRL_PI_WASHOUT,
                                       .law = VSM_LAW_DVOC, .eta = 0.6, .v_set = 1.2};
static const vsm_node_params P_SG = {.M = 2.5, .D = 1.0, .Kp = 3.0, .Ki = 1.0, .tau = 1.0,
                                     .ctrl = VSM_CTRL_PI_WASHOUT, .law = VSM_LAW_SG, .R = 0.5,
                                     .T_g = 0.6};

static void test_rates(void) {
  const vsm_node_state y = {.theta = 0.1, .omega = 0.05, .z = -0.02, .pm = 0.7};
  const double P = 0.6, S = 0.4, wr = 0.01;
  vsm_node_state d;
  /* droop with a filter: u = -4 (0.04) - 2 (-0.02) = -0.12; w' = (-0.05 + 0.25 (0.2 - 0.12)) / 0.4 */
  vsm_model_rhs(&P_DROOPF, &y, P, S, wr, &d);
  CHECK_NEAR(d.theta, 0.05, 0.0, "droop (filter): theta' = omega");
  CHECK_NEAR(d.omega, (-0.05 + 0.25 * (0.2 - 0.12)) / 0.4, 1e-15, "droop (filter): omega'");
  CHECK_NEAR(d.z, 0.04 + 0.02, 1e-15, "droop (filter): z'");
  CHECK(!vsm_law_is_algebraic(&P_DROOPF) && vsm_law_is_algebraic(&P_DROOP0), "droop algebraic iff tau_f = 0");
  /* droop, algebraic: w = mp (P - S + Kp wr - Ki z) / (1 + mp Kp) */
  vsm_model_rhs(&P_DROOP0, &y, P, S, wr, &d);
  const double wd = 0.25 * (0.2 + 4.0 * 0.01 + 2.0 * 0.02) / (1.0 + 0.25 * 4.0);
  CHECK_NEAR(d.theta, wd, 1e-15, "droop (algebraic): closed form");
  vsm_node_state at = y;
  at.omega = d.theta; /* the implicit law holds at that frequency */
  CHECK_NEAR(d.theta, 0.25 * (P - S + vsm_model_u(&P_DROOP0, &at, wr)), 1e-15,
             "droop (algebraic): w = mp (P - S + u(w))");
  CHECK(d.omega == 0.0, "droop (algebraic): omega is no state");
  CHECK_NEAR(d.z, (wd - wr) + 0.02, 1e-15, "droop (algebraic): z' on the algebraic frequency");
  /* droop without the PI: w = mp (P - S) */
  vsm_node_params q = P_DROOP0;
  q.ctrl = VSM_CTRL_NONE;
  vsm_model_rhs(&q, &y, P, S, wr, &d);
  CHECK_NEAR(d.theta, 0.25 * 0.2, 1e-16, "droop (none): w = mp (P - S)");
  CHECK(d.z == 0.0, "droop (none): no z");
  /* dvoc: g = 0.6 / 1.44; w = wr + g (P - S - Ki z) / (1 + g Kp) */
  vsm_model_rhs(&P_DVOC, &y, P, S, wr, &d);
  const double g = 0.6 / 1.44;
  const double wv = wr + g * (0.2 + 1.5 * 0.02) / (1.0 + g * 2.0);
  CHECK_NEAR(d.theta, wv, 1e-15, "dvoc: closed form");
  at.omega = d.theta;
  CHECK_NEAR(d.theta, wr + g * (P - S + vsm_model_u(&P_DVOC, &at, wr)), 1e-15,
             "dvoc: w = w_c + g (P - S + u(w))");
  q = P_DVOC;
  q.ctrl = VSM_CTRL_NONE;
  vsm_model_rhs(&q, &y, P, S, wr, &d);
  CHECK_NEAR(d.theta, wr + g * 0.2, 1e-16, "dvoc (none): the reference enters directly");
  /* sg: u = -3 (0.04) - (-0.02) = -0.10; M w' = pm - D w - S; T_g pm' = P + u - pm - w / R */
  vsm_model_rhs(&P_SG, &y, P, S, wr, &d);
  CHECK_NEAR(d.theta, 0.05, 0.0, "sg: theta' = omega");
  CHECK_NEAR(d.omega, (0.7 - 0.05 - 0.4) / 2.5, 1e-15, "sg: omega' (u acts on the governor)");
  CHECK_NEAR(d.pm, (0.6 - 0.10 - 0.7 - 0.05 / 0.5) / 0.6, 1e-15, "sg: p_m'");
  CHECK(vsm_law_p_m(&P_SG, &y, P) == 0.7 && vsm_law_p_m(&P_VSM, &y, P) == P, "p_m column");
  vsm_node_state r;
  vsm_law_rest(&P_SG, 0.3, 0.2, &r);
  CHECK(r.pm == 0.3 && r.theta == 0.2 && r.omega == 0.0, "sg at rest: p_m = P");
  vsm_law_id id;
  CHECK(vsm_law_find("dvoc", &id) && id == VSM_LAW_DVOC && !vsm_law_find("DVOC", NULL), "law names");
}

/* An all-to-all network of n nodes with these params, integrated to T with step h from a
 * perturbed state; returns the state vector (theta, omega, z, pm per node) in out. */
static int g_zoh; /* hold the neighbours' step-start angles (the check that the order test can fail) */

static void integrate(size_t n, const vsm_node_params *p, double h, double T, double *out) {
  enum { NMAX = 4 };
  size_t off[NMAX + 1], idx[NMAX * NMAX];
  double K[NMAX * NMAX];
  size_t e = 0;
  for (size_t i = 0; i < n; i++) {
    off[i] = e;
    for (size_t j = 0; j < n; j++)
      if (j != i) {
        idx[e] = j;
        K[e++] = 3.0 + (double)(i + j);
      }
  }
  off[n] = e;
  vsm_node_state y0[NMAX];
  double P[NMAX];
  for (size_t i = 0; i < n; i++) {
    vsm_law_rest(&p[i], 0.0, 0.3 * (double)i - 0.4, &y0[i]);
    y0[i].omega = vsm_law_is_algebraic(&p[i]) ? 0.0 : 0.2 - 0.1 * (double)i;
    y0[i].z = p[i].ctrl ? 0.05 : 0.0;
    P[i] = 0.5 - 0.4 * (double)i;
  }
  vsm_network net;
  CHECK(vsm_network_init(&net, n, h, p, off, idx, K, y0, P) == 0, "network init");
  net.zoh = g_zoh;
  const long steps = lround(T / h);
  const double wref[3] = {0.02, 0.02, 0.02};
  for (long s = 0; s < steps; s++)
    vsm_network_step(&net, wref);
  for (size_t i = 0; i < n; i++) {
    out[4 * i] = net.y[i].theta;
    out[4 * i + 1] = net.y[i].omega;
    out[4 * i + 2] = net.y[i].z;
    out[4 * i + 3] = net.y[i].pm;
  }
  vsm_network_free(&net);
}

static double maxdiff(size_t n, const double *a, const double *b) {
  double m = 0.0;
  for (size_t k = 0; k < 4 * n; k++)
    m = fmax(m, fabs(a[k] - b[k]));
  return m;
}

static void order_of(const char *what, size_t n, const vsm_node_params *p) {
  double ref[16], y[3][16];
  const double T = 1.0, hs[3] = {0.04, 0.02, 0.01};
  integrate(n, p, 0.000625, T, ref);
  double e[3];
  for (int k = 0; k < 3; k++) {
    integrate(n, p, hs[k], T, y[k]);
    e[k] = maxdiff(n, y[k], ref);
  }
  for (int k = 0; k < 2; k++) {
    const double r = e[k] / e[k + 1];
    printf("(b) %s: err(%g) = %.3e, err(%g) = %.3e, ratio %.2f\n", what, hs[k], e[k], hs[k + 1],
           e[k + 1], r);
    CHECK(r > 13.0 && r < 19.5, "%s: convergence ratio %g at dt %g (fourth order: ~16)", what, r,
          hs[k]);
  }
}

static void test_order(void) {
  const vsm_node_params *one[5] = {&P_VSM, &P_DROOPF, &P_DROOP0, &P_DVOC, &P_SG};
  const char *names[5] = {"vsm", "droop (tau_f > 0)", "droop (tau_f = 0)", "dvoc", "sg"};
  for (int k = 0; k < 5; k++) {
    vsm_node_params p[3] = {*one[k], *one[k], *one[k]};
    p[1].Kp *= 0.5;
    p[2].ctrl = VSM_CTRL_NONE;
    order_of(names[k], 3, p);
  }
  const vsm_node_params mix[4] = {P_VSM, P_DROOP0, P_DVOC, P_SG};
  order_of("mixed fleet (vsm, droop, dvoc, sg)", 4, mix);
  /* the same measure sees a first-order scheme: neighbours' angles held over the step */
  double ref[16], y1[16], y2[16];
  g_zoh = 1;
  integrate(4, mix, 0.000625, 1.0, ref);
  integrate(4, mix, 0.02, 1.0, y1);
  integrate(4, mix, 0.01, 1.0, y2);
  g_zoh = 0;
  const double r = maxdiff(4, y1, ref) / maxdiff(4, y2, ref);
  printf("(b) mixed fleet, held angles (zoh): ratio %.2f\n", r);
  CHECK(r > 1.5 && r < 3.0, "held angles are first order: ratio %g (~2)", r);
}

/* (c) an isolated node (S = 0, P = 0.3, reference 0.05) settles at (P + gamma wr) / alpha */
static void test_steady(void) {
  const vsm_node_params *all[5] = {&P_VSM, &P_DROOPF, &P_DROOP0, &P_DVOC, &P_SG};
  for (int k = 0; k < 5; k++) {
    vsm_node_params pp = *all[k];
    pp.ctrl = VSM_CTRL_NONE;
    const vsm_node_params *p = &pp;
    double alpha, gamma;
    vsm_law_steady(p, &alpha, &gamma);
    const double wr = 0.05, P = 0.3, Om = (P + gamma * wr) / alpha;
    vsm_node_state y;
    vsm_law_rest(p, 0.0, 0.0, &y);
    const double wref[3] = {wr, wr, wr};
    vsm_rk4_work w;
    for (int s = 0; s < 80000; s++) { /* 80 s at 1 ms */
      vsm_rk4_begin(&y, &w);
      for (int st = 0; st < 4; st++)
        vsm_rk4_stage(p, &y, P, 0.0, wref, 1e-3, st, &w);
      vsm_rk4_finish(&y, 1e-3, &w, &y);
    }
    vsm_node_state d;
    vsm_model_rhs(p, &y, P, 0.0, wr, &d);
    const double f = d.theta; /* the frequency, a state or algebraic */
    CHECK_NEAR(f, Om, 1e-9, vsm_law_name(p->law));
  }
}

/* (d) stage by stage equals rounds A and B bit for bit (dynamic laws) */
static void test_rounds_equal_stages(void) {
  const vsm_node_params *dyn[3] = {&P_VSM, &P_DROOPF, &P_SG};
  for (int k = 0; k < 3; k++) {
    const vsm_node_state y = {.theta = 0.3, .omega = -0.07, .z = 0.01, .pm = 0.4};
    const double S[4] = {0.31, 0.29, 0.305, 0.27}, wref[3] = {0.0, 0.01, 0.02}, h = 1e-3;
    vsm_rk4_work w1, w2;
    vsm_stage_angles a;
    vsm_node_state y1, y2;
    vsm_rk4_round_a(dyn[k], &y, 0.5, S[0], S[1], wref, h, &w1, &a);
    vsm_rk4_round_b(dyn[k], &y, 0.5, S[2], S[3], wref, h, &w1, &y1);
    vsm_rk4_begin(&y, &w2);
    double b[4] = {y.theta, 0, 0, 0};
    for (int s = 0; s < 4; s++) {
      const double an = vsm_rk4_stage(dyn[k], &y, 0.5, S[s], wref, h, s, &w2);
      if (s < 3)
        b[s + 1] = an;
    }
    vsm_rk4_finish(&y, h, &w2, &y2);
    CHECK(memcmp(a.a, b, sizeof b) == 0, "%s: stage angles of the rounds and the stages",
          vsm_law_name(dyn[k]->law));
    CHECK(memcmp(&y1, &y2, sizeof y1) == 0, "%s: the step of the rounds and the stages",
          vsm_law_name(dyn[k]->law));
  }
}

int main(void) {
  test_rates();
  test_order();
  test_steady();
  test_rounds_equal_stages();
  return vsm_test_done();
}
