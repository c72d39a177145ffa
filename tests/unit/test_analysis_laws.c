/* test_analysis_laws: the small-signal analysis for every grid-forming law (issue 11) and for
 * mixed fleets. Oracles:
 *   (a) each law's tangent (vsm_law_tangent) against central differences of vsm_model_rhs;
 *   (b) A0 and A1 of a fleet against a numerical Jacobian by central differences of
 *       vsm_model_rhs around the equilibrium (the algebraic omega eliminated, as vsm_model_rhs
 *       does: theta' is the law's frequency), the neighbours' angles perturbed apart from the
 *       node's own (the delayed columns), and the modes of both at 1e-6 relative; the
 *       critical delay of the numerical matrices;
 *   (c) closed forms: two equal nodes of each law, whose relative angle (and common motion)
 *       obey their own low-order equations, e.g. -2 mp K cos(d*) for droop with tau_f = 0;
 *       the delayed first-order pair s + a (1 +- e^{-s tau}) = 0 (Lambert W); the
 *       participation factors of equal nodes are alike;
 *   (d) simulations (the in-process reference solver, vsm_network): after a small angle kick
 *       the slowest mode's decay rate and frequency, for a first-order fleet and for a fleet
 *       with governors.
 * Scenarios are parsed and planned as vsm-analyze does (vsm_plan), so the equilibrium is the
 * one the tool linearises at. */
#include <complex.h>
#include <gsl/gsl_poly.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_analysis.h"
#include "vsm_law.h"
#include "vsm_metrics.h"
#include "vsm_network.h"
#include "vsm_plan.h"
#include "vsm_run.h"
#include "vsm_scenario.h"
#include "vsm_status.h"
#include "vsm_test.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ---- (a) the laws' tangents -------------------------------------------------------------- */

static const vsm_node_params LAWS[] = {
    {.M = 2.0, .D = 3.0, .Kp = 8.0, .Ki = 4.0, .tau = 1.5, .law = VSM_LAW_VSM},
    {.Kp = 4.0, .Ki = 2.0, .tau = 1.0, .law = VSM_LAW_DROOP, .mp = 0.25, .tau_f = 0.4},
    {.Kp = 4.0, .Ki = 2.0, .tau = 1.0, .law = VSM_LAW_DROOP, .mp = 0.25, .tau_f = 0.0},
    {.Kp = 2.0, .Ki = 1.5, .tau = 2.0, .law = VSM_LAW_DVOC, .eta = 0.6, .v_set = 1.2},
    {.M = 2.5, .D = 1.0, .Kp = 3.0, .Ki = 1.0, .tau = 1.0, .law = VSM_LAW_SG, .R = 0.5,
     .T_g = 0.6}};
#define N_LAWS (sizeof LAWS / sizeof LAWS[0])

static void test_tangent(void) {
  const vsm_node_state y = {.theta = 0.1, .omega = 0.05, .z = -0.02, .pm = 0.7};
  const double P = 0.6, S = 0.4, wr = 0.01, h = 1e-5;
  for (size_t l = 0; l < N_LAWS; l++)
    for (int pi = 0; pi < 2; pi++) {
      vsm_node_params q = LAWS[l];
      q.ctrl = pi ? VSM_CTRL_PI_WASHOUT : VSM_CTRL_NONE;
      const char *name = vsm_law_name(q.law);
      unsigned mask = vsm_law_states(&q);
      CHECK(!(mask & VSM_X_BIT(VSM_X_OMEGA)) == !!vsm_law_is_algebraic(&q),
            "%s: omega is a state exactly when the law is not algebraic", name);
      CHECK(!!(mask & VSM_X_BIT(VSM_X_Z)) == pi, "%s: z exactly under the PI", name);
      CHECK(!!(mask & VSM_X_BIT(VSM_X_PM)) == (q.law == VSM_LAW_SG), "%s: p_m: governors", name);
      /* directions: each state component (theta: none, it enters through S), S, omega_ref */
      for (int dir = 0; dir < VSM_N_X + 2; dir++) {
        if (dir < VSM_N_X && (dir == VSM_X_THETA || !(mask & VSM_X_BIT(dir))))
          continue;
        vsm_node_state dy = {0, 0, 0, 0}, yp = y, ym = y, fp, fm, d;
        double dS = 0.0, dref = 0.0;
        if (dir < VSM_N_X) {
          *vsm_law_component(&dy, dir) = 1.0;
          *vsm_law_component(&yp, dir) += h;
          *vsm_law_component(&ym, dir) -= h;
        }
        dS = dir == VSM_N_X ? 1.0 : 0.0;
        dref = dir == VSM_N_X + 1 ? 1.0 : 0.0;
        vsm_model_rhs(&q, &yp, P, S + h * dS, wr + h * dref, &fp);
        vsm_model_rhs(&q, &ym, P, S - h * dS, wr - h * dref, &fm);
        vsm_law_tangent(&q, &dy, dS, dref, &d);
        for (int r = 0; r < VSM_N_X; r++) {
          if (!(mask & VSM_X_BIT(r)))
            continue;
          double fd = (*vsm_law_component(&fp, r) - *vsm_law_component(&fm, r)) / (2 * h);
          CHECK(fabs(*vsm_law_component(&d, r) - fd) <= 1e-9 * fmax(1.0, fabs(fd)),
                "%s %s: d %s' / d %s: tangent %.12g, central difference %.12g", name,
                pi ? "pi" : "none", vsm_law_state_name(r),
                dir < VSM_N_X ? vsm_law_state_name(dir) : dir == VSM_N_X ? "S" : "omega_ref",
                *vsm_law_component(&d, r), fd);
        }
      }
    }
  CHECK(vsm_law_state_name(VSM_X_PM) && !strcmp(vsm_law_state_name(VSM_X_PM), "p_m") &&
            !vsm_law_state_name(VSM_N_X),
        "state names");
}

/* ---- a scenario, its plan and its linearisation ---------------------------------------- */

typedef struct {
  vsm_run run;
  size_t dim;
  vsm_analysis_state *st;
  double *A0, *A1, *A;
} fleet;

#define HDR                                                                                     \
  "{\"name\":\"t\",\"dt\":0.01,\"t_end\":1,\"output_interval\":0.01,\"controller\":\"none\","

static int fleet_load(const char *txt, fleet *f) {
  char err[512];
  memset(f, 0, sizeof *f);
  /* the run as vsm-analyze describes it, from the text */
  const vsm_run_request q = {.scenario = "t.json", .text = txt, .text_len = strlen(txt),
                             .t_end = NAN, .force_size = 1};
  int rc = vsm_run_describe(&q, &f->run, err, sizeof err);
  CHECK(rc == VSM_OK && f->run.plan.have_final_eq, "run: %s", err);
  if (rc != VSM_OK)
    return rc;
  f->dim = vsm_analysis_dim(f->run.s.n, f->run.plan.params);
  size_t d = f->dim;
  f->st = malloc(d * sizeof *f->st);
  f->A0 = malloc(3 * d * d * sizeof *f->A0);
  f->A1 = f->A0 + d * d;
  f->A = f->A1 + d * d;
  CHECK(vsm_analysis_states(f->run.s.n, f->run.plan.params, f->st) == d, "states");
  rc = vsm_analysis_linearise_phi(f->run.s.n, f->run.plan.params, f->run.s.K, f->run.s.lossy ? f->run.s.phi : NULL,
                                  f->run.plan.theta_final_eq, f->A0, f->A1);
  CHECK(rc == VSM_OK, "linearise: %s", vsm_strstatus(rc));
  for (size_t k = 0; k < d * d; k++)
    f->A[k] = f->A0[k] + f->A1[k];
  return rc;
}

static void fleet_free(fleet *f) {
  free(f->A0);
  free(f->st);
  vsm_run_free(&f->run);
}

/* The rates of the whole fleet at x (the analysis' layout), node i seeing the neighbours'
 * angles seen[] (its own from x): vsm_model_rhs node by node, so an algebraic omega is the
 * law's frequency in theta'. */
static void fleet_rhs(const fleet *f, const double *x, const double *seen, double *out) {
  const size_t n = f->run.s.n;
  vsm_node_state *y = calloc(n, sizeof *y), d;
  for (size_t c = 0; c < f->dim; c++)
    *vsm_law_component(&y[f->st[c].node], f->st[c].kind) = x[c];
  for (size_t c = 0; c < f->dim; c++) {
    size_t i = f->st[c].node;
    double S = 0.0;
    for (size_t j = 0; j < n; j++)
      if (j != i && f->run.s.K[i * n + j] != 0.0)
        S += f->run.s.K[i * n + j] * sin(y[i].theta - seen[j] - (f->run.s.phi ? f->run.s.phi[i * n + j] : 0.0));
    vsm_model_rhs(&f->run.plan.params[i], &y[i], f->run.plan.P0[i], S, f->run.s.omega_ref, &d);
    out[c] = *vsm_law_component(&d, f->st[c].kind);
  }
  free(y);
}

/* The equilibrium state in the layout: theta*, omega = Omega, the washout's steady z and the
 * governor's steady p_m (the laws are affine in these, so any value would do). */
static void fleet_point(const fleet *f, double *x) {
  const double W = f->run.plan.Omega_final, wr = f->run.s.omega_ref;
  for (size_t c = 0; c < f->dim; c++) {
    size_t i = f->st[c].node;
    const vsm_node_params *q = &f->run.plan.params[i];
    double z = q->ctrl == VSM_CTRL_PI_WASHOUT ? q->tau * (W - wr) : 0.0;
    double u = q->ctrl == VSM_CTRL_PI_WASHOUT ? -q->Kp * (W - wr) - q->Ki * z : 0.0;
    switch (f->st[c].kind) {
    case VSM_X_THETA: x[c] = f->run.plan.theta_final_eq[i]; break;
    case VSM_X_OMEGA: x[c] = W; break;
    case VSM_X_Z: x[c] = z; break;
    default: x[c] = f->run.plan.P0[i] + u - (q->R > 0.0 ? W / q->R : 0.0);
    }
  }
}

/* Central differences: N0 (own states and own angle) and N1 (the neighbours' angles). */
static void fleet_fd(const fleet *f, double *N0, double *N1) {
  const size_t d = f->dim, n = f->run.s.n;
  const double h = 1e-6;
  double *x = malloc(4 * d * sizeof *x), *fp = x + d, *fm = fp + d, *xs = fm + d;
  double *seen = malloc(n * sizeof *seen);
  fleet_point(f, x);
  for (size_t i = 0; i < n; i++)
    seen[i] = f->run.plan.theta_final_eq[i];
  for (size_t c = 0; c < d; c++) {
    /* own: x[c] moves, neighbours keep seeing the equilibrium angle */
    memcpy(xs, x, d * sizeof *x);
    xs[c] = x[c] + h;
    fleet_rhs(f, xs, seen, fp);
    xs[c] = x[c] - h;
    fleet_rhs(f, xs, seen, fm);
    for (size_t r = 0; r < d; r++)
      N0[r * d + c] = (fp[r] - fm[r]) / (2 * h);
    for (size_t r = 0; r < d; r++)
      N1[r * d + c] = 0.0;
    if (f->st[c].kind != VSM_X_THETA)
      continue;
    size_t j = f->st[c].node; /* the angle the neighbours see (delayed) */
    seen[j] += h;
    fleet_rhs(f, x, seen, fp);
    seen[j] -= 2 * h;
    fleet_rhs(f, x, seen, fm);
    seen[j] += h;
    for (size_t r = 0; r < d; r++)
      N1[r * d + c] = (fp[r] - fm[r]) / (2 * h);
  }
  free(seen);
  free(x);
}

/* Every mode of a against the nearest unused of b, relative 1e-6. */
static void match_modes(const char *what, const vsm_mode *a, const vsm_mode *b, size_t cnt,
                        double tol) {
  char used[64] = {0};
  double worst = 0.0;
  for (size_t k = 0; k < cnt && cnt <= 64; k++) {
    size_t best = SIZE_MAX;
    double bd = INFINITY;
    for (size_t m = 0; m < cnt; m++) {
      double dd = hypot(a[k].re - b[m].re, a[k].im - b[m].im);
      if (!used[m] && dd < bd)
        bd = dd, best = m;
    }
    used[best] = 1;
    worst = fmax(worst, bd / fmax(1.0, hypot(a[k].re, a[k].im)));
  }
  CHECK(worst <= tol, "%s: modes agree to %.3g relative (tol %g)", what, worst, tol);
  printf("%s: %zu modes, worst relative difference %.3g\n", what, cnt, worst);
}

static void check_fd(const char *what, const fleet *f) {
  const size_t d = f->dim;
  double *N0 = malloc(3 * d * d * sizeof *N0), *N1 = N0 + d * d, *N = N1 + d * d;
  fleet_fd(f, N0, N1);
  double scale = 0.0, e0 = 0.0, e1 = 0.0;
  for (size_t k = 0; k < d * d; k++) {
    scale = fmax(scale, fmax(fabs(f->A0[k]), fabs(f->A1[k])));
    e0 = fmax(e0, fabs(f->A0[k] - N0[k]));
    e1 = fmax(e1, fabs(f->A1[k] - N1[k]));
    N[k] = N0[k] + N1[k];
  }
  CHECK(e0 <= 1e-7 * scale && e1 <= 1e-7 * scale,
        "%s: A0, A1 vs central differences: %.3g, %.3g (scale %g)", what, e0, e1, scale);
  vsm_mode *ma = malloc(2 * d * sizeof *ma), *mb = ma + d;
  size_t ca = 0, cb = 0;
  CHECK(vsm_analysis_modes(d, f->A, ma, &ca, NULL) == VSM_OK &&
            vsm_analysis_modes(d, N, mb, &cb, NULL) == VSM_OK && ca == d - 1 && cb == ca,
        "%s: modes (%zu, %zu of %zu)", what, ca, cb, d);
  match_modes(what, ma, mb, ca, 1e-6);
  free(ma);
  free(N0);
}

/* ---- (b) fleets against central differences ------------------------------------------- */

static const char *MIXED =
    HDR "\"omega_ref\":0.02,\"allow_imbalance\":true,\"nodes\":["
        "{\"id\":1,\"type\":\"vsm\",\"M\":2,\"D\":0.5,\"P\":0.6},"
        "{\"id\":2,\"type\":\"droop\",\"mp\":0.3333333333333333,\"tau_f\":0,\"P\":-0.3,"
        "\"controller\":\"pi_washout\",\"Kp\":4,\"Ki\":2,\"tau\":1},"
        "{\"id\":3,\"type\":\"dvoc\",\"eta\":0.3,\"v_set\":1.1,\"P\":-0.5},"
        "{\"id\":4,\"type\":\"sg\",\"M\":2.5,\"D\":1,\"R\":0.5,\"T_g\":0.5,\"P\":0.2,"
        "\"controller\":\"pi_washout\",\"Kp\":3,\"Ki\":1,\"tau\":1.2},"
        "{\"id\":5,\"type\":\"droop\",\"mp\":0.5,\"tau_f\":0.3,\"P\":0.1}],"
        "\"coupling\":{\"edges\":[{\"i\":1,\"j\":2,\"K\":6},{\"i\":2,\"j\":3,\"K\":5,\"phi\":0.1},"
        "{\"i\":3,\"j\":4,\"K\":7},{\"i\":4,\"j\":1,\"K\":4},{\"i\":1,\"j\":3,\"K\":3},"
        "{\"i\":5,\"j\":4,\"K\":2.5,\"phi\":-0.05},{\"i\":5,\"j\":2,\"K\":3}]}}";

static void test_fd(void) {
  fleet f;
  if (fleet_load(MIXED, &f) != VSM_OK)
    return;
  /* the layout: thetas 1-5; omega of 1 (vsm), 4 (sg), 5 (droop, filter); z of 2, 4; p_m 4 */
  static const int want[][2] = {{0, VSM_X_THETA}, {1, VSM_X_THETA}, {2, VSM_X_THETA},
                                {3, VSM_X_THETA}, {4, VSM_X_THETA}, {0, VSM_X_OMEGA},
                                {3, VSM_X_OMEGA}, {4, VSM_X_OMEGA}, {1, VSM_X_Z},
                                {3, VSM_X_Z},     {3, VSM_X_PM}};
  CHECK(f.dim == 11, "mixed fleet: 11 states (%zu)", f.dim);
  for (size_t c = 0; c < f.dim && c < 11; c++)
    CHECK(f.st[c].node == (size_t)want[c][0] && f.st[c].kind == want[c][1],
          "state %zu: node %zu kind %d", c, f.st[c].node, f.st[c].kind);
  CHECK(f.run.s.lossy && fabs(f.run.plan.Omega_final) > 1e-3, "lossy, drifting (Omega %g)",
        f.run.plan.Omega_final);
  check_fd("mixed fleet (5 laws, lossy, omega_ref 0.02)", &f);
  /* the first-order rows: node 2's (droop, tau_f = 0) and node 3's (dvoc) angle rows hold
   * their neighbours' angles in A1, the vsm's does not */
  CHECK(f.A1[1 * f.dim + 0] > 0.0 && f.A1[2 * f.dim + 3] > 0.0 && f.A1[0 * f.dim + 1] == 0.0,
        "first-order rows are delayed-coupled");
  /* with a delay: the critical delay of the numerical matrices is the analysis' */
  double *N0 = malloc(2 * f.dim * f.dim * sizeof *N0), *N1 = N0 + f.dim * f.dim;
  fleet_fd(&f, N0, N1);
  vsm_critical_delay ca, cb;
  CHECK(vsm_dde_critical_delay(f.dim, f.A0, f.A1, 2.0, 0, 100, &ca) == VSM_OK &&
            vsm_dde_critical_delay(f.dim, N0, N1, 2.0, 0, 100, &cb) == VSM_OK,
        "critical delays");
  CHECK(ca.found && cb.found && fabs(ca.tau - cb.tau) < 1e-6,
        "critical delay: analysis %d %.9g, central differences %d %.9g", ca.found, ca.tau,
        cb.found, cb.tau);
  printf("mixed fleet: critical delay %.9f s (central differences %.9f s)\n", ca.tau, cb.tau);
  free(N0);
  fleet_free(&f);

  /* each law alone, with and without the PI (3 nodes, a ring) */
  static const char *law_keys[] = {
      "\"type\":\"vsm\",\"M\":%g,\"D\":1.2",
      "\"type\":\"droop\",\"mp\":%g,\"tau_f\":0.25",
      "\"type\":\"droop\",\"mp\":%g,\"tau_f\":0",
      "\"type\":\"dvoc\",\"eta\":%g,\"v_set\":1.05",
      "\"type\":\"sg\",\"M\":%g,\"D\":0.8,\"R\":0.4,\"T_g\":0.7"};
  for (size_t l = 0; l < sizeof law_keys / sizeof law_keys[0]; l++)
    for (int pi = 0; pi < 2; pi++) {
      char txt[2048], nodes[3][256], k[128];
      static const double P[3] = {0.5, -0.2, -0.3}, g[3] = {0.4, 0.6, 0.5};
      for (int i = 0; i < 3; i++) {
        snprintf(k, sizeof k, law_keys[l], pi ? g[i] : 4 * g[i]);
        snprintf(nodes[i], sizeof nodes[i],
                 "{\"id\":%d,%s,\"P\":%g,\"Kp\":%g,\"Ki\":%g,\"tau\":%g}", i + 1, k, P[i],
                 2.0 + i, 1.0 + 0.5 * i, 0.8 + 0.3 * i);
      }
      snprintf(txt, sizeof txt,
               "{\"name\":\"t\",\"dt\":0.01,\"t_end\":1,\"output_interval\":0.01,"
               "\"controller\":\"%s\",\"allow_imbalance\":true,\"nodes\":[%s,%s,%s],"
               "\"coupling\":{\"edges\":[{\"i\":1,\"j\":2,\"K\":3},{\"i\":2,\"j\":3,\"K\":2},"
               "{\"i\":3,\"j\":1,\"K\":4}]}}",
               pi ? "pi_washout" : "none", nodes[0], nodes[1], nodes[2]);
      if (fleet_load(txt, &f) != VSM_OK)
        continue;
      char what[64];
      snprintf(what, sizeof what, "%s%s alone, %s", l == 2 ? "droop (tau_f 0)" : "",
               l == 2 ? "" : vsm_law_name(f.run.plan.params[0].law), pi ? "pi_washout" : "none");
      check_fd(what, &f);
      fleet_free(&f);
    }
}

/* ---- (c) closed forms ---------------------------------------------------------------- */

/* Two equal nodes with powers +-p on one line K: d* = asin(p / K), Kc = K cos d*. */
static int pair(const char *keys, const char *ctrl, double p, double K0, fleet *f) {
  char txt[1024];
  snprintf(txt, sizeof txt,
           HDR "\"nodes\":[{\"id\":1,%s,\"P\":%.17g,\"controller\":\"%s\"},"
               "{\"id\":2,%s,\"P\":%.17g,\"controller\":\"%s\"}],"
               "\"coupling\":{\"all_to_all\":%.17g}}",
           keys, p, ctrl, keys, -p, ctrl, K0);
  return fleet_load(txt, f);
}

/* The roots of the polynomial c[0] + c[1] s + ... against the modes (one pair's worth). */
static void check_poly(const char *what, const double *c, size_t deg, const vsm_mode *m,
                       size_t cnt) {
  double z[16];
  gsl_poly_complex_workspace *w = gsl_poly_complex_workspace_alloc(deg + 1);
  int rc = gsl_poly_complex_solve(c, deg + 1, w, z);
  gsl_poly_complex_workspace_free(w);
  CHECK(rc == 0, "%s: polynomial roots", what);
  for (size_t r = 0; r < deg; r++) {
    double best = INFINITY;
    for (size_t k = 0; k < cnt; k++)
      best = fmin(best, hypot(m[k].re - z[2 * r], m[k].im - z[2 * r + 1]));
    CHECK(best <= 1e-9 * fmax(1.0, hypot(z[2 * r], z[2 * r + 1])),
          "%s: root %.12g%+.12gi is a mode (nearest %.3g away)", what, z[2 * r], z[2 * r + 1],
          best);
  }
}

static void test_closed_forms(void) {
  const double p = 0.9, K0 = 2.5, Kc = K0 * cos(asin(p / K0));
  fleet f;
  vsm_mode m[8];
  size_t cnt = 0;
  /* droop, tau_f = 0, no PI: d delta' = -mp 2 Kc delta: one mode -2 mp Kc */
  const double mp = 0.4;
  char keys[256];
  snprintf(keys, sizeof keys, "\"type\":\"droop\",\"mp\":%.17g,\"tau_f\":0", mp);
  if (pair(keys, "none", p, K0, &f) == VSM_OK) {
    CHECK_NEAR(f.run.plan.theta_final_eq[0] - f.run.plan.theta_final_eq[1], asin(p / K0), 1e-12, "d*");
    CHECK(f.dim == 2 && vsm_analysis_modes(2, f.A, m, &cnt, NULL) == VSM_OK && cnt == 1,
          "droop pair: one mode (%zu states)", f.dim);
    CHECK_NEAR(m[0].re, -2 * mp * Kc, 1e-12, "droop pair: -2 mp K cos d*");
    CHECK(m[0].im == 0.0 && m[0].damping == 1.0, "droop pair: real");
    printf("droop pair: mode %.15g (analytic %.15g)\n", m[0].re, -2 * mp * Kc);

    /* with a uniform delay: delta' = -a (delta + delta(t - tau)), sigma' = -a (sigma -
     * sigma(t - tau)); every root is one of s + a (1 +- e^{-s tau}) = 0, the rightmost
     * (the zero root of the minus sign left out) -a + W0(-a tau e^{a tau}) / tau */
    const double a = mp * Kc, tau = 0.8;
    vsm_dde_root r[6];
    size_t nr = 0;
    CHECK(vsm_dde_roots(2, f.A0, f.A1, tau, 0, 1, r, 6, &nr, NULL) == VSM_OK && nr == 6,
          "delayed droop pair: roots (%zu)", nr);
    for (size_t k = 0; k < nr; k++) {
      double complex s = r[k].mode.re + I * r[k].mode.im, e = cexp(-s * tau);
      double res = fmin(cabs(s + a + a * e), cabs(s + a - a * e));
      CHECK(res < 1e-10 * (1 + cabs(s)), "delayed droop pair: root %zu solves a scalar "
            "equation (residual %.3g)", k, res);
    }
    double complex zz = -a * tau * exp(a * tau), w = clog(zz) - clog(clog(zz));
    for (int it = 0; it < 100; it++) { /* Halley on w e^w = zz */
      double complex ew = cexp(w), fw = w * ew - zz;
      w -= fw / (ew * (w + 1) - (w + 2) * fw / (2 * w + 2));
    }
    double complex s0 = -a + w / tau;
    CHECK(cabs(w * cexp(w) - zz) < 1e-12, "Lambert W converged");
    CHECK(fabs(r[0].mode.re - creal(s0)) < 1e-10 && fabs(r[0].mode.im - fabs(cimag(s0))) < 1e-10,
          "delayed droop pair: rightmost root %.12g%+.12gi = -a + W0(-a tau e^{a tau}) / tau "
          "= %.12g%+.12gi",
          r[0].mode.re, r[0].mode.im, creal(s0), cimag(s0));
    vsm_critical_delay cd;
    CHECK(vsm_dde_critical_delay(2, f.A0, f.A1, 5.0, 0, 50, &cd) == VSM_OK && !cd.found &&
              cd.alpha_end < 0.0,
          "first-order pair: stable for every delay up to 5 s (|a| = b)");
    fleet_free(&f);
  }
  /* dvoc, no PI: g = eta / v_set^2, one mode -2 g Kc */
  const double eta = 0.3, vs = 1.1, g = eta / (vs * vs);
  snprintf(keys, sizeof keys, "\"type\":\"dvoc\",\"eta\":%.17g,\"v_set\":%.17g", eta, vs);
  if (pair(keys, "none", p, K0, &f) == VSM_OK) {
    CHECK(f.dim == 2 && vsm_analysis_modes(2, f.A, m, &cnt, NULL) == VSM_OK && cnt == 1,
          "dvoc pair: one mode");
    CHECK_NEAR(m[0].re, -2 * g * Kc, 1e-12, "dvoc pair: -2 g K cos d*");
    fleet_free(&f);
  }
  /* droop, tau_f = 0, with the PI: c = mp / (1 + mp Kp); relative
   * s^2 + (1/tau + 2 c Kc + c Ki) s + 2 c Kc / tau = 0, common s = -(1/tau + c Ki) */
  const double Kp = 3.0, Ki = 2.0, tw = 0.7, c = mp / (1 + mp * Kp);
  snprintf(keys, sizeof keys,
           "\"type\":\"droop\",\"mp\":%.17g,\"tau_f\":0,\"Kp\":%.17g,\"Ki\":%.17g,\"tau\":%.17g",
           mp, Kp, Ki, tw);
  if (pair(keys, "pi_washout", p, K0, &f) == VSM_OK) {
    CHECK(f.dim == 4 && vsm_analysis_modes(4, f.A, m, &cnt, NULL) == VSM_OK && cnt == 3,
          "droop pair with PI: 3 modes");
    const double q[3] = {2 * c * Kc / tw, 1 / tw + 2 * c * Kc + c * Ki, 1.0};
    check_poly("droop pair with PI, relative", q, 2, m, cnt);
    const double q1[2] = {1 / tw + c * Ki, 1.0};
    check_poly("droop pair with PI, common", q1, 1, m, cnt);
    fleet_free(&f);
  }
  /* droop with the filter: tau_f s^2 + s + 2 mp Kc = 0 (relative), tau_f s + 1 = 0 */
  const double tf = 0.3;
  snprintf(keys, sizeof keys, "\"type\":\"droop\",\"mp\":%.17g,\"tau_f\":%.17g", mp, tf);
  if (pair(keys, "none", p, K0, &f) == VSM_OK) {
    CHECK(f.dim == 4 && vsm_analysis_modes(4, f.A, m, &cnt, NULL) == VSM_OK && cnt == 3,
          "filtered droop pair: 3 modes");
    const double q[3] = {2 * mp * Kc, 1.0, tf}, q1[2] = {1.0, tf};
    check_poly("filtered droop pair, relative", q, 2, m, cnt);
    check_poly("filtered droop pair, common", q1, 1, m, cnt);
    fleet_free(&f);
  }
  /* sg: relative (M s^2 + D s + 2 Kc)(T_g s + 1) + s / R = 0, common (M s + D)(T_g s + 1) +
   * 1 / R = 0 */
  const double M = 2.0, D = 0.6, R = 0.25, Tg = 0.8;
  snprintf(keys, sizeof keys,
           "\"type\":\"sg\",\"M\":%.17g,\"D\":%.17g,\"R\":%.17g,\"T_g\":%.17g", M, D, R, Tg);
  if (pair(keys, "none", p, K0, &f) == VSM_OK) {
    CHECK(f.dim == 6 && vsm_analysis_modes(6, f.A, m, &cnt, NULL) == VSM_OK && cnt == 5,
          "sg pair: 5 modes");
    const double q[4] = {2 * Kc, D + 2 * Kc * Tg + 1 / R, M + D * Tg, M * Tg};
    const double q1[3] = {D + 1 / R, M + D * Tg, M * Tg};
    check_poly("sg pair, relative (governor)", q, 3, m, cnt);
    check_poly("sg pair, common (governor)", q1, 2, m, cnt);
    /* equal nodes: every mode has both nodes' states alike (theta1 theta2 omega1 omega2 p_m1
     * p_m2), and the governor's p_m takes part */
    double pf[36], asym = 0.0, pm = 0.0;
    CHECK(vsm_analysis_participation(6, f.A, m, cnt, pf) == VSM_OK, "sg pair: participation");
    for (size_t k = 0; k < cnt; k++)
      for (int st = 0; st < 6; st += 2) {
        asym = fmax(asym, fabs(pf[k * 6 + st] - pf[k * 6 + st + 1]));
        pm = fmax(pm, st == 4 ? pf[k * 6 + st] : 0.0);
      }
    CHECK(asym < 1e-9 && pm > 0.1, "sg pair: symmetric participation (%.3g), p_m up to %.3g",
          asym, pm);
    fleet_free(&f);
  }
}

/* ---- (d) simulations ------------------------------------------------------------------- */

/* Run the fleet from its equilibrium with node 0's angle kicked by eps, for T s at step h;
 * fit the decay rate (and for an oscillatory mode the frequency) of the relative angle
 * theta_a - theta_b over the last half, and compare with the slowest mode. */
static void check_sim(const char *what, const fleet *f, size_t a, size_t b, double T) {
  const size_t n = f->run.s.n, d = f->dim;
  vsm_mode *m = malloc(d * sizeof *m);
  size_t cnt = 0;
  CHECK(vsm_analysis_modes(d, f->A, m, &cnt, NULL) == VSM_OK, "%s: modes", what);
  const vsm_mode slow = m[0]; /* sorted by real part, the rightmost first */
  CHECK(slow.re < 0.0 && (cnt < 3 || m[slow.im != 0.0 ? 2 : 1].re < 1.5 * slow.re),
        "%s: the slowest mode %.6g stands apart (next %.6g)", what, slow.re,
        cnt > 1 ? m[slow.im != 0.0 ? 2 : 1].re : NAN);
  vsm_node_state *y0 = calloc(n, sizeof *y0);
  for (size_t i = 0; i < n; i++)
    vsm_law_rest(&f->run.plan.params[i], f->run.plan.P0[i], f->run.plan.theta0[i], &y0[i]);
  y0[0].theta += 1e-4;
  const double h = 0.005, wref[3] = {f->run.s.omega_ref, f->run.s.omega_ref, f->run.s.omega_ref};
  vsm_network net;
  CHECK(vsm_network_init(&net, n, h, f->run.plan.params, f->run.plan.nb_off, f->run.plan.nb_idx, f->run.plan.nb_K, y0,
                         f->run.plan.P0) == VSM_OK,
        "%s: init", what);
  net.nb_phi = f->run.s.lossy ? f->run.plan.nb_phi : NULL;
  const long steps = lround(T / h);
  const double d_eq = f->run.plan.theta_final_eq[a] - f->run.plan.theta_final_eq[b];
  double *x = malloc((size_t)(steps + 1) * sizeof *x);
  vsm_metrics mt;
  vsm_metrics_init(&mt, 1, 0.0);
  for (long k = 0; k <= steps; k++) {
    x[k] = net.y[a].theta - net.y[b].theta - d_eq;
    double zero = 0.0;
    vsm_metrics_push(&mt, (double)k * h, &x[k], &zero);
    vsm_network_step(&net, wref);
  }
  double rate, freq = 0.0;
  if (slow.im == 0.0) { /* least squares of log|x| over the last half */
    double st = 0, sy = 0, stt = 0, sty = 0, cntp = 0;
    for (long k = steps / 2; k <= steps; k++) {
      double t = (double)k * h, l = log(fabs(x[k]));
      st += t, sy += l, stt += t * t, sty += t * l, cntp++;
    }
    rate = (cntp * sty - st * sy) / (cntp * stt - st * st);
    CHECK(fabs(rate - slow.re) <= 0.002 * fabs(slow.re),
          "%s: simulated decay %.6f vs the slowest mode %.6f", what, rate, slow.re);
  } else {
    rate = vsm_metrics_growth_rate(&mt, 0);
    size_t nl = mt.n_lobes[0];
    double period = nl > 10 ? 2.0 * (mt.lobes[0][nl - 2].t - mt.lobes[0][nl / 2].t) /
                                  (double)(nl - 2 - nl / 2)
                            : NAN;
    freq = 2 * M_PI / period;
    CHECK(fabs(rate - slow.re) <= 0.002 * fabs(slow.re),
          "%s: simulated decay %.6f vs the slowest mode %.6f", what, rate, slow.re);
    CHECK(fabs(freq - fabs(slow.im)) <= 0.0005 * fabs(slow.im),
          "%s: simulated frequency %.6f vs the slowest mode %.6f rad/s", what, freq,
          fabs(slow.im));
  }
  printf("%s: slowest mode %.6f %+.6fi, simulated %.6f %+.6fi\n", what, slow.re,
         fabs(slow.im), rate, freq);
  vsm_metrics_free(&mt);
  free(x);
  vsm_network_free(&net);
  free(y0);
  free(m);
}

static void test_simulation(void) {
  static const struct {
    const char *what, *nodes, *coupling;
    size_t a, b; /* the relative angle theta_a - theta_b */
    double T;    /* s */
  } runs[] = {
      /* first-order: droop (tau_f 0) and dvoc nodes, one droop with the PI */
      {"first-order fleet",
       "{\"id\":1,\"type\":\"droop\",\"mp\":0.5,\"tau_f\":0,\"P\":0.4},"
       "{\"id\":2,\"type\":\"dvoc\",\"eta\":0.4,\"v_set\":1,\"P\":-0.1},"
       "{\"id\":3,\"type\":\"droop\",\"mp\":0.3,\"tau_f\":0,\"P\":-0.3,"
       "\"controller\":\"pi_washout\",\"Kp\":2,\"Ki\":1,\"tau\":1},"
       "{\"id\":4,\"type\":\"dvoc\",\"eta\":0.2,\"v_set\":1,\"P\":0.0}",
       "{\"edges\":[{\"i\":1,\"j\":2,\"K\":1.5},{\"i\":2,\"j\":3,\"K\":2},"
       "{\"i\":3,\"j\":4,\"K\":0.6},{\"i\":4,\"j\":1,\"K\":2.5}]}",
       0, 2, 30.0},
      /* governors: two synchronous machines and a well damped vsm */
      {"governor fleet",
       "{\"id\":1,\"type\":\"sg\",\"M\":3,\"D\":0.5,\"R\":0.3,\"T_g\":1.5,\"P\":0.5},"
       "{\"id\":2,\"type\":\"sg\",\"M\":2,\"D\":0.4,\"R\":0.5,\"T_g\":1.0,\"P\":-0.2},"
       "{\"id\":3,\"type\":\"vsm\",\"M\":1.5,\"D\":4,\"P\":-0.3}",
       "{\"all_to_all\":3}", 0, 2, 40.0}};
  for (size_t k = 0; k < sizeof runs / sizeof runs[0]; k++) {
    char txt[2048];
    fleet f;
    snprintf(txt, sizeof txt, HDR "\"nodes\":[%s],\"coupling\":%s}", runs[k].nodes,
             runs[k].coupling);
    if (fleet_load(txt, &f) != VSM_OK)
      continue;
    check_sim(runs[k].what, &f, runs[k].a, runs[k].b, runs[k].T);
    fleet_free(&f);
  }
}

int main(void) {
  test_tangent();
  test_fd();
  test_closed_forms();
  test_simulation();
  return vsm_test_done();
}
