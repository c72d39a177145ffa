/* test_phi: phase-shifted (lossy) coupling, P_e,i = sum_j K_ij sin(theta_i - theta_j - phi_ij).
 * Oracles: the closed-form two-node synchronous state (sin d = (P1 - P2) / (2 K cos phi),
 * Omega = (P1 + P2 + 2 K cos d sin phi) / (2 D)) and its closed-form modes; scipy's fsolve on
 * a meshed 5-node network (skipped when /usr/bin/python3 with scipy is missing); simulations
 * (the synchronous state drifts rigidly at Omega; a flat start settles to it; the least damped
 * mode of the linearisation is the decay rate and frequency of a simulated transient); the
 * parser's rules and the plan's balance rule |Omega| <= 1e-4 rad/s. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_analysis.h"
#include "vsm_equilibrium.h"
#include "vsm_metrics.h"
#include "vsm_network.h"
#include "vsm_plan.h"
#include "vsm_scenario.h"
#include "vsm_status.h"
#include "vsm_test.h"

static void test_coupling_sum(void) {
  const double K[3] = {1.5, 2.0, 0.7}, nb[3] = {0.1, -0.4, 1.2}, zero[3] = {0, 0, 0};
  const double phi[3] = {0.1, 0.2, -0.3};
  double a = vsm_coupling_sum(0.3, 3, K, nb), b = vsm_coupling_sum_phi(0.3, 3, K, zero, nb);
  CHECK(a == b, "phi = 0 gives the lossless sum bit for bit (%.17g vs %.17g)", a, b);
  CHECK(vsm_coupling_sum_phi(0.3, 3, K, NULL, nb) == a, "phi NULL = lossless");
  double direct = 0.0;
  for (int j = 0; j < 3; j++)
    direct += K[j] * sin(0.3 - nb[j] - phi[j]);
  CHECK(vsm_coupling_sum_phi(0.3, 3, K, phi, nb) == direct, "phi sum is the formula");
}

/* Two nodes, equal D: the closed form. */
static void test_two_node(void) {
  const double K0 = 2.0, ph = 0.2, Dd = 1.5, P1 = 0.9, P2 = -0.3;
  double M[2] = {1.0, 3.0}, D[2] = {Dd, Dd}, P[2] = {P1, P2}, K[4] = {0, K0, K0, 0};
  double phi[4] = {0, ph, ph, 0}, th[2], Om = NAN;
  vsm_equilibrium_info info;
  int rc = vsm_equilibrium_solve_sync(2, M, D, P, K, phi, 1e-13, th, &Om, &info);
  CHECK(rc == VSM_OK, "2-node lossy solve: %s", vsm_strstatus(rc));
  const double d = asin((P1 - P2) / (2 * K0 * cos(ph)));
  const double Om_exact = (P1 + P2 + 2 * K0 * cos(d) * sin(ph)) / (2 * Dd);
  CHECK_NEAR(th[0] - th[1], d, 1e-12, "2-node angle difference");
  CHECK_NEAR(Om, Om_exact, 1e-12, "2-node Omega");
  CHECK_NEAR(M[0] * th[0] + M[1] * th[1], 0.0, 1e-12, "COI gauge");
  /* stability: L has eigenvalues 0 and K (cos(d - phi) + cos(d + phi)) = 2 K cos d cos phi */
  CHECK_NEAR(info.lambda2, 2 * K0 * cos(d) * cos(ph), 1e-10, "2-node lambda2");
  printf("2-node: d %.15f Omega %.15f (exact %.15f), %d iterations\n", th[0] - th[1], Om,
         Om_exact, info.iterations);

  /* lossless: exactly the old drift-corrected solve */
  double phi0[4] = {0, 0, 0, 0}, th0[2], th_old[2], Pd[2], Om0;
  CHECK(vsm_equilibrium_solve_sync(2, M, D, P, K, phi0, 1e-13, th0, &Om0, NULL) == VSM_OK,
        "lossless solve");
  const double ws = (P1 + P2) / (2 * Dd);
  Pd[0] = P1 - Dd * ws;
  Pd[1] = P2 - Dd * ws;
  CHECK(vsm_equilibrium_solve(2, M, Pd, K, 1e-13, th_old, NULL) == VSM_OK, "old solve");
  CHECK(Om0 == ws && th0[0] == th_old[0] && th0[1] == th_old[1],
        "phi = 0: the same numbers as the drift-corrected solve");

  /* beyond the capacity 2 K cos phi: no synchronous state */
  double Pbig[2] = {2.2, -2.2};
  rc = vsm_equilibrium_solve_sync(2, M, D, Pbig, K, phi, 1e-13, th, &Om, NULL);
  CHECK(rc == VSM_ENOSYNC, "no synchronous state beyond capacity: %s", vsm_strstatus(rc));
  /* an unstable equilibrium is refused: with |phi| close to pi/2 and d near pi/2 the pair
   * of operating points merge; the solver never returns the saddle (lambda2 > 0 checked) */
  double Pm[2] = {0.5, -0.5};
  rc = vsm_equilibrium_solve_sync(2, M, D, Pm, K, phi, 1e-13, th, &Om, &info);
  CHECK(rc == VSM_OK && info.lambda2 > 0.0 && fabs(th[0] - th[1]) < M_PI / 2,
        "the stable branch (|d| < pi/2)");
}

/* The 5-node meshed network shared by the scipy check and the simulations. */
#define N5 5
static const double M5[N5] = {2.0, 1.0, 3.0, 1.5, 2.5}, D5[N5] = {1.0, 2.0, 1.5, 0.5, 1.0};
static const double P5[N5] = {0.8, -0.2, 0.5, -0.6, -0.3};
static void net5(double *K, double *phi) {
  static const int e[7][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 0}, {0, 2}, {1, 3}};
  static const double Ke[7] = {3.0, 2.5, 4.0, 2.0, 3.5, 1.5, 2.0};
  static const double ph[7] = {0.10, 0.25, 0.05, 0.30, 0.15, 0.20, 0.0};
  memset(K, 0, N5 * N5 * sizeof *K);
  memset(phi, 0, N5 * N5 * sizeof *phi);
  for (int k = 0; k < 7; k++) {
    K[e[k][0] * N5 + e[k][1]] = K[e[k][1] * N5 + e[k][0]] = Ke[k];
    phi[e[k][0] * N5 + e[k][1]] = phi[e[k][1] * N5 + e[k][0]] = ph[k];
  }
}

static void test_scipy(void) {
  double K[N5 * N5], phi[N5 * N5], th[N5], Om;
  net5(K, phi);
  int rc = vsm_equilibrium_solve_sync(N5, M5, D5, P5, K, phi, 1e-13, th, &Om, NULL);
  CHECK(rc == VSM_OK, "5-node lossy solve: %s", vsm_strstatus(rc));
  if (access("/usr/bin/python3", X_OK) != 0) {
    printf("skipped: the scipy check (no /usr/bin/python3)\n");
    return;
  }
  char path[] = "/tmp/test_phi_XXXXXX";
  int fd = mkstemp(path);
  if (fd < 0)
    return;
  FILE *f = fdopen(fd, "w");
  fprintf(f, "import sys\ntry:\n  import numpy as np\n  from scipy.optimize import fsolve\n"
             "except ImportError:\n  print('skip'); sys.exit(0)\n"
             "import warnings\nwarnings.simplefilter('ignore')\n");
  fprintf(f, "n=%d\nM=np.array([", N5);
  for (int i = 0; i < N5; i++)
    fprintf(f, "%.17g,", M5[i]);
  fprintf(f, "])\nD=np.array([");
  for (int i = 0; i < N5; i++)
    fprintf(f, "%.17g,", D5[i]);
  fprintf(f, "])\nP=np.array([");
  for (int i = 0; i < N5; i++)
    fprintf(f, "%.17g,", P5[i]);
  fprintf(f, "])\nK=np.array([");
  for (int i = 0; i < N5 * N5; i++)
    fprintf(f, "%.17g,", K[i]);
  fprintf(f, "]).reshape(n,n)\nphi=np.array([");
  for (int i = 0; i < N5 * N5; i++)
    fprintf(f, "%.17g,", phi[i]);
  fprintf(f, "]).reshape(n,n)\n"
             "def F(x):\n  th=x[:n]; W=x[n]\n"
             "  pe=(K*np.sin(th[:,None]-th[None,:]-phi)).sum(axis=1)\n"
             "  return np.concatenate([P-D*W-pe,[M@th]])\n"
             "x=fsolve(F,np.concatenate([np.zeros(n),[P.sum()/D.sum()]]),xtol=1e-14)\n"
             "assert np.max(np.abs(F(x)))<1e-11\n"
             "print(' '.join('%%.17g'%%v for v in x))\n");
  fclose(f);
  char cmd[256];
  snprintf(cmd, sizeof cmd, "/usr/bin/python3 %s", path);
  FILE *p = popen(cmd, "r");
  double x[N5 + 1];
  int got = 0;
  char word[64];
  while (p && got <= N5 && fscanf(p, "%63s", word) == 1) {
    if (strcmp(word, "skip") == 0)
      break;
    x[got++] = strtod(word, NULL);
  }
  int prc = p ? pclose(p) : -1;
  unlink(path);
  if (got == 0 && prc == 0) {
    printf("skipped: the scipy check (no numpy/scipy)\n");
    return;
  }
  CHECK(got == N5 + 1 && prc == 0, "scipy answered (%d numbers, status %d)", got, prc);
  if (got != N5 + 1)
    return;
  for (int i = 0; i < N5; i++)
    CHECK_NEAR(th[i], x[i], 1e-10, "5-node theta vs fsolve");
  CHECK_NEAR(Om, x[N5], 1e-11, "5-node Omega vs fsolve");
  printf("5-node: Omega %.15g (fsolve %.15g)\n", Om, x[N5]);
}

/* CSR of a dense K/phi */
typedef struct {
  size_t off[N5 + 1], idx[N5 * N5];
  double K[N5 * N5], phi[N5 * N5];
} csr5;
static void to_csr(const double *K, const double *phi, csr5 *c) {
  size_t e = 0;
  for (size_t i = 0; i < N5; i++) {
    c->off[i] = e;
    for (size_t j = 0; j < N5; j++)
      if (K[i * N5 + j] != 0.0) {
        c->idx[e] = j;
        c->K[e] = K[i * N5 + j];
        c->phi[e++] = phi[i * N5 + j];
      }
  }
  c->off[N5] = e;
}

static void test_simulation(void) {
  double K[N5 * N5], phi[N5 * N5], th[N5], Om;
  net5(K, phi);
  CHECK(vsm_equilibrium_solve_sync(N5, M5, D5, P5, K, phi, 1e-13, th, &Om, NULL) == VSM_OK,
        "5-node solve");
  csr5 c;
  to_csr(K, phi, &c);
  vsm_node_params p[N5];
  vsm_node_state y0[N5];
  for (int i = 0; i < N5; i++) {
    p[i] = (vsm_node_params){.M = M5[i], .D = D5[i], .tau = 1.0, .ctrl = VSM_CTRL_NONE};
    y0[i] = (vsm_node_state){th[i], Om, 0.0, 0.0};
  }
  const double wref[3] = {0, 0, 0}, h = 0.01;
  vsm_network net;
  /* 1. the synchronous state drifts rigidly at Omega */
  CHECK(vsm_network_init(&net, N5, h, p, c.off, c.idx, c.K, y0, P5) == VSM_OK, "init");
  net.nb_phi = c.phi;
  for (int n = 0; n < 1000; n++)
    vsm_network_step(&net, wref);
  double dev = 0.0;
  for (int i = 0; i < N5; i++) {
    dev = fmax(dev, fabs(net.y[i].theta - (th[i] + Om * 10.0)));
    dev = fmax(dev, fabs(net.y[i].omega - Om));
  }
  CHECK(dev < 1e-10, "synchronous state drifts at Omega: deviation %g after 10 s", dev);
  vsm_network_free(&net);

  /* 2. from the flat start (omega = 0, the plan's choice) the network settles to Omega; a
   * balanced-by-mean step dP moves the synchronous state to the final equilibrium's */
  for (int i = 0; i < N5; i++)
    y0[i].omega = 0.0;
  CHECK(vsm_network_init(&net, N5, h, p, c.off, c.idx, c.K, y0, P5) == VSM_OK, "init");
  net.nb_phi = c.phi;
  for (int n = 0; n < 6000; n++)
    vsm_network_step(&net, wref);
  dev = 0.0;
  for (int i = 0; i < N5; i++)
    dev = fmax(dev, fabs(net.y[i].omega - Om));
  CHECK(dev < 1e-6, "flat start settles to Omega: deviation %g after 60 s", dev);
  vsm_network_free(&net);

  /* 3. the least damped mode of the linearisation against a simulated transient: a small
   * angle perturbation, then the growth rate (lobe fit, vsm_metrics) of omega - Omega and the
   * period between lobes */
  double A0[4 * N5 * N5], A1[4 * N5 * N5], A[4 * N5 * N5];
  const size_t dim = 2 * N5;
  CHECK(vsm_analysis_linearise_phi(N5, p, K, phi, th, A0, A1) == VSM_OK, "linearise with phi");
  for (size_t k = 0; k < dim * dim; k++)
    A[k] = A0[k] + A1[k];
  vsm_mode modes[2 * N5];
  size_t cnt = 0, least = 0;
  CHECK(vsm_analysis_modes(dim, A, modes, &cnt, &least) == VSM_OK && cnt == dim - 1,
        "modes (%zu)", cnt);
  const vsm_mode lm = modes[least];
  /* excite that mode alone: the initial deviation is eps Re(v), v its eigenvector */
  double er[2 * N5], ei[2 * N5], vr[4 * N5 * N5], vi[4 * N5 * N5];
  CHECK(vsm_analysis_eig(dim, A, er, ei, vr, vi) == VSM_OK, "eigenvectors");
  size_t km = 0;
  for (size_t k = 1; k < dim; k++)
    if (hypot(er[k] - lm.re, ei[k] - lm.im) < hypot(er[km] - lm.re, ei[km] - lm.im))
      km = k;
  const double eps = 1e-3;
  for (int i = 0; i < N5; i++)
    y0[i] = (vsm_node_state){th[i] + eps * vr[(size_t)i * dim + km],
                             Om + eps * vr[(size_t)(N5 + i) * dim + km], 0.0, 0.0};
  const double hs = 0.002;
  CHECK(vsm_network_init(&net, N5, hs, p, c.off, c.idx, c.K, y0, P5) == VSM_OK, "init");
  net.nb_phi = c.phi;
  vsm_metrics m;
  vsm_metrics_init(&m, N5, 0.0);
  double w[N5], tr[N5] = {0};
  const long steps = lround(40.0 / hs);
  for (long n = 0; n <= steps; n++) {
    for (int i = 0; i < N5; i++)
      w[i] = net.y[i].omega - Om;
    vsm_metrics_push(&m, (double)n * hs, w, tr);
    vsm_network_step(&net, wref);
  }
  double g = NAN;
  size_t best = 0;
  for (size_t i = 0; i < N5; i++) {
    double gi = vsm_metrics_growth_rate(&m, i);
    if (!isnan(gi) && (isnan(g) || gi > g)) {
      g = gi;
      best = i;
    }
  }
  /* lobes alternate in sign every half period: the mean spacing of the fitted lobes */
  size_t nl = m.n_lobes[best];
  double period = nl > 10 ? 2.0 * (m.lobes[best][nl - 2].t - m.lobes[best][nl / 2].t) /
                                (double)(nl - 2 - nl / 2)
                          : NAN;
  printf("least damped mode %.6f +- %.6fj; simulated growth %.6f, frequency %.6f rad/s\n", lm.re,
         lm.im, g, 2 * M_PI / period);
  CHECK(fabs(g - lm.re) <= 0.005 * fabs(lm.re), "simulated decay %.6f vs least damped re %.6f", g,
        lm.re);
  CHECK(fabs(2 * M_PI / period - lm.im) <= 0.001 * lm.im,
        "simulated frequency %.6f vs least damped im %.6f", 2 * M_PI / period, lm.im);
  vsm_metrics_free(&m);
  vsm_network_free(&net);
}

static void test_two_node_modes(void) {
  const double K0 = 2.0, ph = 0.3, Mm = 1.5, Dd = 0.4;
  double M[2] = {Mm, Mm}, D[2] = {Dd, Dd}, P[2] = {0.6, -0.6}, K[4] = {0, K0, K0, 0};
  double phi[4] = {0, ph, ph, 0}, th[2], Om;
  CHECK(vsm_equilibrium_solve_sync(2, M, D, P, K, phi, 1e-13, th, &Om, NULL) == VSM_OK, "solve");
  vsm_node_params p[2] = {{.M = Mm, .D = Dd, .tau = 1, .ctrl = VSM_CTRL_NONE}, {.M = Mm, .D = Dd, .tau = 1, .ctrl = VSM_CTRL_NONE}};
  double A0[16], A1[16], A[16];
  CHECK(vsm_analysis_linearise_phi(2, p, K, phi, th, A0, A1) == VSM_OK, "linearise");
  for (int k = 0; k < 16; k++)
    A[k] = A0[k] + A1[k];
  vsm_mode m[4];
  size_t cnt, least;
  CHECK(vsm_analysis_modes(4, A, m, &cnt, &least) == VSM_OK && cnt == 3, "modes");
  /* relative angle: M d'' + D d' + (K cos(d - phi) + K cos(d + phi)) d = 0 */
  const double d = th[0] - th[1], kk = 2 * K0 * cos(d) * cos(ph);
  const double re = -Dd / (2 * Mm), im = sqrt(kk / Mm - re * re);
  CHECK_NEAR(m[least].re, re, 1e-10, "2-node lossy mode re");
  CHECK_NEAR(m[least].im, im, 1e-10, "2-node lossy mode im");
}

/* Scenario keys and the plan's balance rule. */
#define HDR "{\"name\":\"t\",\"dt\":0.01,\"t_end\":1,\"output_interval\":0.1,\"controller\":\"none\","
#define NODES2(p1, p2)                                                                          \
  "\"nodes\":[{\"id\":1,\"M\":1,\"D\":1.5,\"P\":" p1 "},{\"id\":2,\"M\":3,\"D\":1.5,\"P\":" p2 "}]"

static int parse(const char *txt, vsm_scenario *s, char *err, size_t n) {
  return vsm_scenario_parse(txt, strlen(txt), "x.json", s, err, n);
}

static void test_scenario(void) {
  char err[512];
  vsm_scenario s;
  int rc = parse(HDR NODES2("0.9", "-0.3") ",\"coupling\":{\"edges\":[{\"i\":1,\"j\":2,\"K\":2,"
                 "\"phi\":0.2}]},\"allow_imbalance\":true}",
                 &s, err, sizeof err);
  CHECK(rc == VSM_OK && s.lossy && s.phi[1] == 0.2 && s.phi[2] == 0.2 && s.phi[0] == 0.0,
        "edge phi parsed (symmetric): %s", err);
  vsm_plan pl;
  rc = vsm_plan_build(&s, &pl, err, sizeof err);
  CHECK(rc == VSM_OK, "lossy plan with allow_imbalance: %s", err);
  if (rc == VSM_OK) {
    const double d = asin(1.2 / (4 * cos(0.2))), Om = (0.6 + 4 * cos(d) * sin(0.2)) / 3.0;
    CHECK_NEAR(pl.Omega0, Om, 1e-12, "plan Omega0 (closed form)");
    CHECK_NEAR(pl.theta0[0] - pl.theta0[1], d, 1e-12, "plan angles (closed form)");
    CHECK(pl.nb_phi[0] == 0.2 && pl.nb_phi[1] == 0.2, "plan nb_phi");
    CHECK(pl.have_final_eq && pl.Omega_final == pl.Omega0, "no disturbance: final = initial");
    vsm_plan_free(&pl);
  }
  vsm_scenario_free(&s);

  /* refused without allow_imbalance, with Omega in the message */
  rc = parse(HDR NODES2("0.9", "-0.3") ",\"coupling\":{\"all_to_all\":2,\"phi\":0.2}}", &s, err,
             sizeof err);
  CHECK(rc == VSM_OK && s.lossy && s.phi[1] == 0.2 && s.phi[2] == 0.2 && s.phi[3] == 0.0,
        "all_to_all phi parsed: %s", err);
  rc = vsm_plan_build(&s, &pl, err, sizeof err);
  CHECK(rc == VSM_EINVAL && strstr(err, "x.json: ") && strstr(err, "Omega = 0.452177 rad/s") &&
            strstr(err, "allow_imbalance"),
        "lossy imbalance refused with Omega: %s", err);
  vsm_scenario_free(&s);

  /* lossy but balanced: P1 + P2 = -2 K cos d sin phi gives Omega = 0, accepted */
  {
    const double d = asin(1.2 / (4 * cos(0.2))), sum = -4 * cos(d) * sin(0.2);
    char txt[1024], p1[40], p2[40];
    snprintf(p1, sizeof p1, "%.17g", (sum + 1.2) / 2);
    snprintf(p2, sizeof p2, "%.17g", (sum - 1.2) / 2);
    snprintf(txt, sizeof txt,
             HDR "\"nodes\":[{\"id\":1,\"M\":1,\"D\":1.5,\"P\":%s},{\"id\":2,\"M\":3,\"D\":1.5,"
                 "\"P\":%s}],\"coupling\":{\"all_to_all\":2,\"phi\":0.2}}",
             p1, p2);
    rc = parse(txt, &s, err, sizeof err);
    CHECK(rc == VSM_OK, "balanced lossy parsed: %s", err);
    rc = vsm_plan_build(&s, &pl, err, sizeof err);
    CHECK(rc == VSM_OK && fabs(pl.Omega0) < 1e-12, "balanced lossy accepted (Omega %g): %s",
          rc == VSM_OK ? pl.Omega0 : NAN, err);
    if (rc == VSM_OK)
      vsm_plan_free(&pl);
    vsm_scenario_free(&s);
  }

  static const struct {
    const char *txt, *msg;
  } bad[] = {
      {HDR NODES2("0.5", "-0.5") ",\"coupling\":{\"all_to_all\":2,\"phi\":1.6}}",
       "coupling.phi must be in (-pi/2, pi/2) rad (got 1.6)"},
      {HDR NODES2("0.5", "-0.5") ",\"coupling\":{\"edges\":[{\"i\":1,\"j\":2,\"K\":2,\"phi\":-2}]}}",
       "coupling.edges[0].phi must be in (-pi/2, pi/2) rad (got -2)"},
      {HDR NODES2("0.5", "-0.5") ",\"coupling\":{\"edges\":[{\"i\":1,\"j\":2,\"K\":2,\"phi\":\"x\"}]}}",
       "coupling.edges[0].phi must be a number (got string)"},
      {HDR NODES2("0.5", "-0.5") ",\"coupling\":{\"edges\":[{\"i\":1,\"j\":2,\"K\":2}],\"phi\":0.1}}",
       "coupling.phi is only allowed with \"all_to_all\""},
      {HDR NODES2("0.5", "-0.5") ",\"coupling\":{\"all_to_all\":2,\"ph\":0.1}}",
       "unknown key \"ph\" in coupling; did you mean \"phi\"?"},
  };
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
    rc = parse(bad[k].txt, &s, err, sizeof err);
    CHECK(rc == VSM_EINVAL && strstr(err, bad[k].msg), "bad %zu: %s", k, err);
    vsm_scenario_free(&s);
  }
  /* phi = 0 given explicitly is lossless */
  rc = parse(HDR NODES2("0.5", "-0.5") ",\"coupling\":{\"all_to_all\":2,\"phi\":0}}", &s, err,
             sizeof err);
  CHECK(rc == VSM_OK && !s.lossy, "phi 0 is lossless: %s", err);
  vsm_scenario_free(&s);
}

int main(void) {
  test_coupling_sum();
  test_two_node();
  test_two_node_modes();
  test_scipy();
  test_simulation();
  test_scenario();
  return vsm_test_done();
}
