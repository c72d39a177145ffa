/* test_metrics: the streaming transient metrics (vsm_metrics) on synthetic signals, each
 * compared with a brute-force evaluation of the header's definitions over the same stored
 * samples, and where possible with a closed-form answer:
 *   - damped cosine A e^{-a s} cos(w s), s = t - t0: peak A at t0; with a = 0.5, w = 2 pi the
 *     lobe peaks at s = k/2 have amplitude e^{-k/4} > 2% for k <= 15 and < 2% for k >= 16, so
 *     there are 16 lobes beyond the band and 15 hysteresis zero crossings; the settling time
 *     is the last sample where A e^{-a s}|cos(w s)| >= 0.02 A, within one sample of the root of
 *     that equation on lobe 15 (found here by bisection on the continuous signal);
 *   - pure decay A e^{-s}: settling time floor(ln 50 / dt) dt, no crossings;
 *   - undamped / growing signals: not settled;
 *   - three nodes with different phases and amplitudes: network peak, its time (analytic
 *     atan(w/a)/w for the sine node), per-node peaks and crossings; samples before t0 ignored
 *     for everything but max_abs_theta_rel (which covers the whole run);
 *   - a late peak after a small early ringing: the band is 2% of the FINAL peak, so the early
 *     ringing (1.5% of it) does not count;
 *   - a steady tail of +-1e-15 noise flipping sign every sample adds no crossings and no
 *     memory;
 *   - hand-made samples exactly at the band edge (settling: at or above; crossing: beyond);
 *   - the stored-trajectory metrics: settling to the final state of two nodes relaxing
 *     exponentially to different final values (the last sample outside 2 % of the largest
 *     deviation, within a step of the analytic crossing), nothing moving (still), t0 after
 *     the last row (not settled), rows before t0 ignored; and the time a signal stays within
 *     5 % of a target (re-entering resets it). */
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>

#include "vsm_metrics.h"
#include "vsm_status.h"
#include "vsm_test.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

enum { MAXN = 3 };

typedef struct {
  size_t n, ns;
  double t0;
  double *t;     /* [ns] */
  double *w, *q; /* [ns * n] omega and theta_rel */
} signal;

static int sig_alloc(signal *s, size_t n, size_t ns, double t0) {
  s->n = n;
  s->ns = ns;
  s->t0 = t0;
  s->t = calloc(ns, sizeof *s->t);
  s->w = calloc(ns * n, sizeof *s->w);
  s->q = calloc(ns * n, sizeof *s->q);
  return s->t && s->w && s->q ? 0 : -1;
}

static void sig_free(signal *s) {
  free(s->t);
  free(s->w);
  free(s->q);
}

/* ---------------------------------------------------------------- brute force */

typedef struct {
  double peak, t_peak, settling, theta;
  bool settled;
  double node_peak[MAXN];
  unsigned crossings[MAXN];
} expected;

static void brute_force(const signal *s, expected *e) {
  const size_t n = s->n;
  e->peak = 0.0;
  e->t_peak = NAN;
  e->theta = 0.0;
  for (size_t i = 0; i < n; i++) {
    e->node_peak[i] = 0.0;
    e->crossings[i] = 0;
  }
  for (size_t k = 0; k < s->ns; k++) {
    for (size_t i = 0; i < n; i++)
      e->theta = fmax(e->theta, fabs(s->q[k * n + i]));
    if (s->t[k] < s->t0)
      continue;
    for (size_t i = 0; i < n; i++) {
      double a = fabs(s->w[k * n + i]);
      if (isnan(e->t_peak) || a > e->peak) {
        e->peak = a;
        e->t_peak = s->t[k];
      }
      e->node_peak[i] = fmax(e->node_peak[i], a);
    }
  }
  const double band = VSM_SETTLING_BAND * e->peak;
  long last_in = -1, last_k = -1;
  for (size_t k = 0; k < s->ns; k++) {
    if (s->t[k] < s->t0)
      continue;
    last_k = (long)k;
    double mx = 0.0;
    for (size_t i = 0; i < n; i++)
      mx = fmax(mx, fabs(s->w[k * n + i]));
    if (mx >= band)
      last_in = (long)k;
  }
  if (e->peak == 0.0) {
    e->settled = true;
    e->settling = 0.0;
  } else {
    e->settled = last_in != last_k;
    e->settling = e->settled ? s->t[last_in] - s->t0 : NAN;
  }
  for (size_t i = 0; i < n; i++) {
    int last = 0;
    for (size_t k = 0; k < s->ns; k++) {
      double v = s->w[k * n + i];
      if (s->t[k] < s->t0 || !(fabs(v) > band))
        continue;
      int sg = v > 0.0 ? 1 : -1;
      if (last != 0 && sg != last)
        e->crossings[i]++;
      last = sg;
    }
  }
}

/* Feed the signal to vsm_metrics, compare with brute force; the accumulator is returned for
 * further checks (caller frees). */
static void run(const char *name, const signal *s, vsm_metrics *m, vsm_metrics_result *r,
                expected *e) {
  CHECK(vsm_metrics_init(m, s->n, s->t0) == VSM_OK, "%s: init", name);
  for (size_t k = 0; k < s->ns; k++) {
    int rc = vsm_metrics_push(m, s->t[k], &s->w[k * s->n], &s->q[k * s->n]);
    if (rc != VSM_OK) {
      CHECK(0, "%s: push rc %d at sample %zu", name, rc, k);
      break;
    }
  }
  vsm_metrics_result_get(m, r);
  brute_force(s, e);
  CHECK(r->peak_abs_omega == e->peak, "%s: peak %.17g vs brute force %.17g", name,
        r->peak_abs_omega, e->peak);
  CHECK(r->t_peak == e->t_peak, "%s: t_peak %.17g vs brute force %.17g", name, r->t_peak,
        e->t_peak);
  CHECK(r->max_abs_theta_rel == e->theta, "%s: max theta_rel %.17g vs %.17g", name,
        r->max_abs_theta_rel, e->theta);
  CHECK(r->settled == e->settled, "%s: settled %d vs brute force %d", name, r->settled,
        e->settled);
  if (e->settled)
    CHECK(r->settling_time == e->settling, "%s: settling %.17g vs brute force %.17g", name,
          r->settling_time, e->settling);
  else
    CHECK(isnan(r->settling_time), "%s: unsettled, settling %g (want NaN)", name,
          r->settling_time);
  for (size_t i = 0; i < s->n; i++) {
    CHECK(vsm_metrics_node_peak(m, i) == e->node_peak[i], "%s: node %zu peak %.17g vs %.17g",
          name, i, vsm_metrics_node_peak(m, i), e->node_peak[i]);
    CHECK(vsm_metrics_zero_crossings(m, i) == e->crossings[i],
          "%s: node %zu crossings %u vs brute force %u", name, i,
          vsm_metrics_zero_crossings(m, i), e->crossings[i]);
  }
}

/* ---------------------------------------------------------------- scenarios */

static const double DT = 1e-3; /* t_k = k / 1000, exact at the integers and at t0 */
static const double A = 0.3, ALPHA = 0.5, W = 2.0 * M_PI;

static double damped_cos(double s) { return A * exp(-ALPHA * s) * cos(W * s); }

/* root of e^{-a s}|cos(w s)| = 0.02 on the falling side of lobe 15 (s in [7.5, 7.75]) */
static double settle_root(void) {
  double lo = 7.5, hi = 7.75;
  for (int it = 0; it < 200; it++) {
    double mid = 0.5 * (lo + hi);
    if (exp(-ALPHA * mid) * fabs(cos(W * mid)) >= VSM_SETTLING_BAND)
      lo = mid;
    else
      hi = mid;
  }
  return lo;
}

static void test_damped_cosine(void) {
  const double t0 = 3.0, T = 20.0;
  signal s;
  const size_t ns = (size_t)lround(T / DT) + 1;
  if (sig_alloc(&s, 1, ns, t0)) {
    CHECK(0, "alloc");
    sig_free(&s);
    return;
  }
  for (size_t k = 0; k < ns; k++) {
    s.t[k] = (double)k / 1000.0;
    s.w[k] = s.t[k] >= t0 ? damped_cos(s.t[k] - t0) : 0.0;
    s.q[k] = 0.1 * sin(s.t[k]);
  }
  vsm_metrics m;
  vsm_metrics_result r;
  expected e;
  run("damped cosine", &s, &m, &r, &e);
  CHECK(r.peak_abs_omega == A, "damped cosine: peak %.17g = A", r.peak_abs_omega);
  CHECK(r.t_peak == t0, "damped cosine: t_peak %.17g = t0", r.t_peak);
  CHECK(vsm_metrics_zero_crossings(&m, 0) == 15, "damped cosine: %u crossings (analytic 15)",
        vsm_metrics_zero_crossings(&m, 0));
  const double ts = settle_root();
  printf("damped cosine: settling %.6f s (root %.6f), crossings %u, peak %.3f at %.3f\n",
         r.settling_time, ts, vsm_metrics_zero_crossings(&m, 0), r.peak_abs_omega, r.t_peak);
  CHECK(r.settled, "damped cosine settles");
  CHECK(r.settling_time <= ts + 1e-9 && r.settling_time > ts - DT - 1e-9,
        "damped cosine: settling %.9f within one sample below the root %.9f", r.settling_time, ts);
  CHECK_NEAR(r.max_abs_theta_rel, 0.1, 1e-6, "damped cosine: max |theta_rel| = 0.1");
  vsm_metrics_free(&m);
  sig_free(&s);
}

static void test_pure_decay(void) {
  const double t0 = 1.0, T = 10.0;
  signal s;
  const size_t ns = (size_t)lround(T / DT) + 1;
  if (sig_alloc(&s, 1, ns, t0)) {
    CHECK(0, "alloc");
    sig_free(&s);
    return;
  }
  for (size_t k = 0; k < ns; k++) {
    s.t[k] = (double)k / 1000.0;
    s.w[k] = s.t[k] >= t0 ? -A * exp(-(s.t[k] - t0)) : 0.0; /* negative: |omega| counts */
  }
  vsm_metrics m;
  vsm_metrics_result r;
  expected e;
  run("pure decay", &s, &m, &r, &e);
  CHECK(r.peak_abs_omega == A && r.t_peak == t0, "pure decay: peak %g at %g", r.peak_abs_omega,
        r.t_peak);
  CHECK(r.settled, "pure decay settles");
  CHECK_NEAR(r.settling_time, floor(log(50.0) / DT) * DT, 1e-9, "pure decay: settling ln 50");
  CHECK(vsm_metrics_zero_crossings(&m, 0) == 0, "pure decay: no crossings (%u)",
        vsm_metrics_zero_crossings(&m, 0));
  vsm_metrics_free(&m);
  sig_free(&s);
}

static void test_unsettled(void) {
  const double t0 = 0.5, T = 10.5; /* ends at s = 10: cos(w s) = 1 */
  signal s;
  const size_t ns = (size_t)lround(T / DT) + 1;
  for (int c = 0; c < 2; c++) {
    if (sig_alloc(&s, 1, ns, t0)) {
      CHECK(0, "alloc");
      sig_free(&s);
      return;
    }
    for (size_t k = 0; k < ns; k++) {
      s.t[k] = (double)k / 1000.0;
      double x = s.t[k] - t0;
      s.w[k] = s.t[k] < t0 ? 0.0 : c == 0 ? A * cos(W * x) : A * exp(0.1 * x) * cos(W * x);
    }
    vsm_metrics m;
    vsm_metrics_result r;
    expected e;
    run(c == 0 ? "undamped" : "growing", &s, &m, &r, &e);
    CHECK(!r.settled, "%s: never settles", c == 0 ? "undamped" : "growing");
    if (c == 0)
      CHECK(vsm_metrics_zero_crossings(&m, 0) == 20, "undamped: 10 periods, 20 crossings (%u)",
            vsm_metrics_zero_crossings(&m, 0));
    vsm_metrics_free(&m);
    sig_free(&s);
  }
}

static void test_three_nodes(void) {
  const double t0 = 2.0, T = 15.0;
  signal s;
  const size_t ns = (size_t)lround(T / DT) + 1;
  if (sig_alloc(&s, 3, ns, t0)) {
    CHECK(0, "alloc");
    sig_free(&s);
    return;
  }
  for (size_t k = 0; k < ns; k++) {
    double t = (double)k / 1000.0, x = t - t0;
    s.t[k] = t;
    if (t < t0) { /* large pre-disturbance values: ignored except for theta_rel */
      s.w[k * 3 + 0] = 10.0 * A * sin(3.0 * t);
      s.w[k * 3 + 1] = -8.0 * A;
      s.w[k * 3 + 2] = 5.0 * A * cos(t);
      s.q[k * 3 + 1] = k == 700 ? -2.0 : 0.05; /* the run's max |theta_rel|, before t0 */
    } else {
      s.w[k * 3 + 0] = damped_cos(x);
      s.w[k * 3 + 1] = 1.5 * A * exp(-ALPHA * x) * sin(W * x);
      s.w[k * 3 + 2] = -0.2 * A * exp(-2.0 * ALPHA * x) * cos(1.3 * W * x);
      s.q[k * 3 + 0] = 0.3 * exp(-x) * sin(x);
      s.q[k * 3 + 2] = -0.4 * exp(-x);
    }
  }
  vsm_metrics m;
  vsm_metrics_result r;
  expected e;
  run("three nodes", &s, &m, &r, &e);
  /* node 1 holds the network peak, at the first maximum of e^{-a s} sin(w s) */
  const double s1 = atan(W / ALPHA) / W;
  const double p1 = 1.5 * A * exp(-ALPHA * s1) * sin(W * s1);
  printf("three nodes: peak %.9f at %.4f (analytic %.9f at %.4f); node peaks %.4f %.4f %.4f; "
         "crossings %u %u %u\n",
         r.peak_abs_omega, r.t_peak, p1, t0 + s1, vsm_metrics_node_peak(&m, 0),
         vsm_metrics_node_peak(&m, 1), vsm_metrics_node_peak(&m, 2),
         vsm_metrics_zero_crossings(&m, 0), vsm_metrics_zero_crossings(&m, 1),
         vsm_metrics_zero_crossings(&m, 2));
  CHECK(r.peak_abs_omega <= p1 && r.peak_abs_omega > p1 - 1e-5, "three nodes: peak %.12g vs %.12g",
        r.peak_abs_omega, p1);
  CHECK(fabs(r.t_peak - (t0 + s1)) <= DT, "three nodes: t_peak %g vs %g", r.t_peak, t0 + s1);
  CHECK(vsm_metrics_node_peak(&m, 0) == A, "node 0 peak A (%g)", vsm_metrics_node_peak(&m, 0));
  CHECK(vsm_metrics_node_peak(&m, 2) == 0.2 * A, "node 2 peak 0.2 A (%g)",
        vsm_metrics_node_peak(&m, 2));
  CHECK(r.peak_abs_omega < 1.5 * A, "pre-t0 values ignored for the peak (%g)", r.peak_abs_omega);
  CHECK(r.max_abs_theta_rel == 2.0, "theta_rel covers the whole run (%g)", r.max_abs_theta_rel);
  vsm_metrics_free(&m);
  sig_free(&s);
}

static void test_late_peak(void) {
  const double t0 = 0.0, T = 20.0;
  signal s;
  const size_t ns = (size_t)lround(T / DT) + 1;
  if (sig_alloc(&s, 1, ns, t0)) {
    CHECK(0, "alloc");
    sig_free(&s);
    return;
  }
  for (size_t k = 0; k < ns; k++) {
    double t = (double)k / 1000.0;
    s.t[k] = t;
    /* 5 s of ringing at 1.5% of the later peak, then a decaying swing of amplitude A */
    s.w[k] = t < 5.0 ? 0.015 * A * sin(W * t) : A * exp(-ALPHA * (t - 5.0)) * sin(W * (t - 5.0));
  }
  vsm_metrics m;
  vsm_metrics_result r;
  expected e;
  run("late peak", &s, &m, &r, &e);
  /* lobes of the swing at s = 1/4 + k/2 with amplitude ~ e^{-(1/4 + k/2)/2}: > 2% for k <= 15 */
  CHECK(vsm_metrics_zero_crossings(&m, 0) == 15, "late peak: early ringing not counted (%u)",
        vsm_metrics_zero_crossings(&m, 0));
  vsm_metrics_free(&m);
  sig_free(&s);
}

static void test_noise_tail(void) {
  const double t0 = 3.0, T_sig = 15.0, T = 40.0; /* envelope at s = 12: e^-6 = 0.25% */
  signal s;
  const size_t ns = (size_t)lround(T / DT) + 1;
  if (sig_alloc(&s, 2, ns, t0)) {
    CHECK(0, "alloc");
    sig_free(&s);
    return;
  }
  for (size_t k = 0; k < ns; k++) {
    double t = (double)k / 1000.0;
    s.t[k] = t;
    double noise = (k % 2 ? 1e-15 : -1e-15);
    s.w[k * 2 + 0] = t < t0 ? 0.0 : t < T_sig ? damped_cos(t - t0) : noise;
    s.w[k * 2 + 1] = t < t0 ? 0.0 : t < T_sig ? 0.5 * damped_cos(t - t0) : -noise;
  }
  /* the same signal without the tail, for the memory comparison */
  vsm_metrics m0;
  CHECK(vsm_metrics_init(&m0, 2, t0) == VSM_OK, "init");
  const size_t k_tail = (size_t)lround(T_sig / DT);
  for (size_t k = 0; k < k_tail; k++)
    vsm_metrics_push(&m0, s.t[k], &s.w[k * 2], &s.q[k * 2]);
  const size_t suffix0 = m0.n_suffix, lobes0 = m0.n_lobes[0];
  vsm_metrics_result r0;
  vsm_metrics_result_get(&m0, &r0);

  vsm_metrics m;
  vsm_metrics_result r;
  expected e;
  run("noise tail", &s, &m, &r, &e);
  printf("noise tail: crossings %u %u, settled %d at %.4f; lobes stored %zu -> %zu, suffix %zu "
         "-> %zu over %zu noise samples\n",
         vsm_metrics_zero_crossings(&m, 0), vsm_metrics_zero_crossings(&m, 1), r.settled,
         r.settling_time, lobes0, m.n_lobes[0], suffix0, m.n_suffix, ns - k_tail);
  CHECK(vsm_metrics_zero_crossings(&m, 0) == 15, "noise adds no crossings (%u)",
        vsm_metrics_zero_crossings(&m, 0));
  CHECK(vsm_metrics_zero_crossings(&m, 1) == e.crossings[1], "node 1 crossings");
  CHECK(r.settled && r.settling_time == r0.settling_time, "noise tail: settling %g vs %g",
        r.settling_time, r0.settling_time);
  CHECK(m.n_lobes[0] <= lobes0 + 2, "noise tail costs no lobe memory (%zu vs %zu)", m.n_lobes[0],
        lobes0);
  CHECK(m.n_suffix <= suffix0 + 1, "noise tail costs no suffix memory (%zu vs %zu)", m.n_suffix,
        suffix0);
  vsm_metrics_free(&m);
  vsm_metrics_free(&m0);
  sig_free(&s);
}

static void test_all_zero(void) {
  signal s;
  if (sig_alloc(&s, 2, 1000, 0.2)) {
    CHECK(0, "alloc");
    sig_free(&s);
    return;
  }
  for (size_t k = 0; k < s.ns; k++)
    s.t[k] = (double)k / 1000.0;
  vsm_metrics m;
  vsm_metrics_result r;
  expected e;
  run("all zero", &s, &m, &r, &e);
  CHECK(r.peak_abs_omega == 0.0 && r.settled && r.settling_time == 0.0,
        "all zero: peak %g settled %d settling %g", r.peak_abs_omega, r.settled, r.settling_time);
  CHECK(vsm_metrics_zero_crossings(&m, 0) == 0 && vsm_metrics_zero_crossings(&m, 1) == 0,
        "all zero: no crossings");
  vsm_metrics_free(&m);
  sig_free(&s);
}

/* Hand-made samples at the band edges, peak 1 so the band is exactly 0.02: settling counts a
 * sample AT the band ("at or above"), a crossing needs a swing strictly BEYOND it. */
static void test_band_edges(void) {
  struct {
    const char *name;
    double w[6];
    double settling;
    unsigned crossings;
  } cases[] = {
      {"at band", {1.0, 0.5, -0.02, 0.01, 0.0, 0.0}, 0.2, 0},    /* -0.02 settles, no crossing */
      {"beyond band", {1.0, 0.5, -0.03, 0.01, 0.0, 0.0}, 0.2, 1}, /* -0.03 crosses */
      {"below band", {1.0, 0.5, -0.019, 0.01, 0.0, 0.0}, 0.1, 0},
      {"two crossings", {-1.0, 0.021, 0.0, -0.0201, 0.0, 0.0}, 0.3, 2},
      /* the final lobe is still open (never dropped), exactly at the band: unsettled, and it
       * is not a swing beyond the band */
      {"open lobe at band", {1.0, 0.5, 0.0, 0.0, 0.0, -0.02}, NAN, 0},
      {"open lobe beyond band", {1.0, 0.5, 0.0, 0.0, 0.0, -0.021}, NAN, 1},
  };
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
    signal s;
    if (sig_alloc(&s, 1, 7, 1.0)) {
      CHECK(0, "alloc");
      sig_free(&s);
      return;
    }
    s.t[0] = 0.9;
    s.w[0] = 5.0; /* before t0: ignored */
    for (size_t k = 0; k < 6; k++) {
      s.t[k + 1] = 1.0 + 0.1 * (double)k;
      s.w[k + 1] = cases[c].w[k];
    }
    vsm_metrics m;
    vsm_metrics_result r;
    expected e;
    run(cases[c].name, &s, &m, &r, &e);
    CHECK(r.peak_abs_omega == 1.0 && r.t_peak == 1.0, "%s: peak %g at %g", cases[c].name,
          r.peak_abs_omega, r.t_peak);
    if (isnan(cases[c].settling)) {
      CHECK(!r.settled && isnan(r.settling_time), "%s: unsettled (%d, %g)", cases[c].name,
            r.settled, r.settling_time);
    } else {
      CHECK(r.settled, "%s: settled", cases[c].name);
      CHECK_NEAR(r.settling_time, cases[c].settling, 1e-12, cases[c].name);
    }
    CHECK(vsm_metrics_zero_crossings(&m, 0) == cases[c].crossings, "%s: %u crossings (want %u)",
          cases[c].name, vsm_metrics_zero_crossings(&m, 0), cases[c].crossings);
    vsm_metrics_free(&m);
    sig_free(&s);
  }
}

/* rows of two nodes: omega_i(t) = f_i + c_i e^{-(t - t0)} for t >= t0, a large swing before */
static void test_settling_final(void) {
  enum { N = 2 * 1001 };
  static double t[N], w[N];
  static size_t node[N];
  const double dt = 0.01, t0 = 2.0, f[2] = {0.3, -0.1}, c[2] = {1.0, -0.5};
  size_t n = 0;
  for (int k = 0; k <= 1000 - 1; k++)
    for (size_t i = 0; i < 2; i++) {
      double tk = k * dt;
      t[n] = tk, node[n] = i;
      w[n++] = tk < t0 ? 10.0 : f[i] + c[i] * exp(-(tk - t0)); /* 10: before t0, ignored */
    }
  vsm_settling_final r;
  CHECK(vsm_metrics_settling_final(n, t, node, w, 2, t0, &r) == VSM_OK, "settling_final rc");
  /* node 0 dominates: its deviation c (e^{-s} - e^{-s_end}); the band is 2 % of the peak */
  double s_end = t[n - 1] - t0, pk = c[0] * (1.0 - exp(-s_end));
  CHECK_NEAR(r.peak, pk, 1e-12, "settling_final: peak");
  CHECK(r.settled && !r.still, "settling_final: settled, moved");
  double last = 0.0;
  for (size_t k = 0; k < n; k++)
    if (t[k] >= t0 && fabs(w[k] - w[n - 2 + node[k]]) > 0.02 * pk)
      last = t[k] - t0;
  CHECK(r.seconds == last, "settling_final: %.17g vs brute force %.17g", r.seconds, last);
  CHECK(fabs(r.seconds - log(1.0 / (0.02 * (1.0 - exp(-s_end)) + exp(-s_end)))) <= dt,
        "settling_final: %.17g within a step of the analytic crossing", r.seconds);
  /* nothing moves after t0 */
  for (size_t k = 0; k < n; k++)
    if (t[k] >= t0)
      w[k] = f[node[k]];
  CHECK(vsm_metrics_settling_final(n, t, node, w, 2, t0, &r) == VSM_OK && r.still &&
            r.settled && r.seconds == 0.0 && r.peak == 0.0,
        "settling_final: still (peak %g)", r.peak);
  /* every node's last row is its final value, so only a t0 at or after the last row leaves
   * the run unsettled */
  CHECK(vsm_metrics_settling_final(n, t, node, w, 2, 100.0, &r) == VSM_OK && !r.settled &&
            r.seconds == 0.0,
        "settling_final: t0 after the last row: not settled");
  node[0] = 2;
  CHECK(vsm_metrics_settling_final(n, t, node, w, 2, t0, &r) == VSM_EINVAL,
        "settling_final: node index out of range refused");
  CHECK(vsm_metrics_settling_final(0, t, node, w, 2, t0, &r) == VSM_EINVAL,
        "settling_final: no rows refused");
}

static void test_time_within(void) {
  const double t[] = {0, 1, 2, 3, 4, 5, 6}, w[] = {0, 0.2, 0.098, 0.11, 0.096, 0.104, 0.1};
  double s = -1.0;
  /* within 5 % of 0.1 ([0.095, 0.105]) from t = 2, out at 3, in again from 4 */
  CHECK(vsm_metrics_time_within(7, t, w, 1.0, 0.1, 0.05, &s) && s == 3.0,
        "time_within: from t = 4, 3 s after t0 (got %g)", s);
  CHECK(!vsm_metrics_time_within(6, t, w, 1.0, 0.2, 0.05, &s), "time_within: never near 0.2");
  CHECK(!vsm_metrics_time_within(4, t, w, 0.0, 0.1, 0.05, &s), "time_within: out in the last row");
}

int main(void) {
  test_settling_final();
  test_time_within();
  test_damped_cosine();
  test_pure_decay();
  test_unsettled();
  test_three_nodes();
  test_late_peak();
  test_noise_tail();
  test_all_zero();
  test_band_edges();
  return vsm_test_done();
}
