/* test_delay: delayed, jittered and lossy links (vsm_delay) and the delayed network stepper
 * (vsm_network_set_links).
 *
 * 1. vsm_link on its own:
 *    (a) d = 0, no jitter, no loss selects sample n at step n (exact coupling);
 *    (b) a constant delay d selects n - d, and the pre-t=0 history (-1) before step d;
 *    (c) the delay and loss draws are a pure function of (seed, from, to, m): the same inputs
 *        give the same sequences, another seed or another (from, to) gives other ones;
 *    (d) jittered delays lie in [d, d + ceil(jitter/dt)], their mean is d + jitter/(2 dt) (up to
 *        the rounding bias, computed exactly below) and their histogram is the one of
 *        round(U J), U uniform;
 *    (e) the loss fraction is `loss` within a binomial tolerance, independent of the delay;
 *    (f) the selection rule against two oracles written here: the definition (newest m <= n,
 *        not lost, m + delay(m) <= n, never below the previous choice) scanned over every m,
 *        and a prefix maximum over arrival steps; 20000 steps for several (d, jitter, loss),
 *        with the reordering the "never go back" rule exists for actually occurring;
 *    (g) vsm_hash_uniform is in [0, 1) and uniform.
 * 2. The delayed network (the paper's 3-node case):
 *    (a) links with d = 0, no jitter, no loss give a trajectory bit-identical to no links;
 *    (b) a coupling delay of 0.06 s held fixed while dt halves (d = 3, 6, 12, 24 steps)
 *        converges to a dt = 0.0005 (d = 120) solution at 4th order (each sample carries all
 *        four RK4 stage angles, so this is RK4 applied to the method of steps), and the delayed
 *        solution differs from the undelayed one by far more than the discretisation error;
 *    (c) before the disturbance the state stays at the equilibrium under any delay, jitter and
 *        loss, since the pre-t=0 history is the equilibrium;
 *    (d) with jitter (no loss) vsm_network is bit-identical to an independent full-history
 *        stepper written here that selects samples with the oracle of 1(f).
 * 3. Delay-induced instability of a weakly damped 2-node swing system (M = 1, D = 0.05, K = 1,
 *    P = 0, antisymmetric start). Linearised, the angle difference x = theta_1 - theta_2 obeys
 *    M x'' + D x' + K (x + x(t - tau)) = 0, characteristic M s^2 + D s + K (1 + e^{-s tau}) = 0.
 *    For small tau, e^{-s tau} ~ 1 - s tau gives effective damping D - K tau: stable below
 *    tau ~ D/K = 0.05, unstable above. The rightmost root near i sqrt(2K/M) is found by Newton
 *    here; the growth of max|omega| from the middle to the last third of a 60 s run must have
 *    the sign and (roughly) the rate exp(20 Re s) it predicts, for tau = 0 and 0.02 (decay) and
 *    tau = 0.1 (growth). */
#include <complex.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_delay.h"
#include "vsm_equilibrium.h"
#include "vsm_model.h"
#include "vsm_network.h"
#include "vsm_rk4.h"
#include "vsm_status.h"
#include "vsm_test.h"

/* ================================================================ 1. vsm_link */

static void test_link_exact(void) {
  vsm_link l;
  vsm_link_init(&l, 42, 1, 2, 0, 0.0, 0.01, 0.0);
  long bad = 0;
  for (long n = 0; n < 20000; n++)
    if (vsm_link_advance(&l, n) != n)
      bad++;
  CHECK(bad == 0, "d=0, no jitter/loss: %ld steps do not select sample n", bad);
  CHECK(l.dmax == 0, "d=0: dmax %ld", l.dmax);
}

static void test_link_constant(void) {
  const long ds[] = {1, 3, 17, 120};
  for (size_t k = 0; k < sizeof ds / sizeof ds[0]; k++) {
    const long d = ds[k];
    vsm_link l;
    vsm_link_init(&l, 7, 0, 1, d, 0.0, 0.01, 0.0);
    long bad = 0, first_bad = -1;
    for (long n = 0; n < 20000; n++) {
      long want = n >= d ? n - d : -1;
      if (vsm_link_advance(&l, n) != want) {
        if (first_bad < 0)
          first_bad = n;
        bad++;
      }
    }
    CHECK(bad == 0, "constant d=%ld: %ld wrong selections, first at n=%ld", d, bad, first_bad);
    CHECK(l.dmax == d, "constant d=%ld: dmax %ld", d, l.dmax);
  }
}

/* Number of m < count where the delay (or loss) draws of a and b differ. */
static long count_diff(const vsm_link *a, const vsm_link *b, long count, int loss) {
  long c = 0;
  for (long m = 0; m < count; m++)
    if (loss ? vsm_link_sample_lost(a, m) != vsm_link_sample_lost(b, m)
             : vsm_link_sample_delay(a, m) != vsm_link_sample_delay(b, m))
      c++;
  return c;
}

static void test_link_determinism(void) {
  const long NS = 1000;
  const double dt = 0.01, jitter = 0.10 /* 10 steps */, loss = 0.5;
  vsm_link a, b;
  vsm_link_init(&a, 12345, 0, 1, 2, jitter, dt, loss);
  vsm_link_init(&b, 12345, 0, 1, 2, jitter, dt, loss);
  /* advancing one of them must not change its pure draws */
  for (long n = 0; n < NS; n++)
    (void)vsm_link_advance(&a, n);
  CHECK(count_diff(&a, &b, NS, 0) == 0, "same inputs: delay sequences differ");
  CHECK(count_diff(&a, &b, NS, 1) == 0, "same inputs: loss sequences differ");
  {
    vsm_link c;
    vsm_link_init(&c, 12345, 0, 1, 2, jitter, dt, loss);
    long bad = 0;
    for (long n = 0; n < NS; n++)
      if (vsm_link_advance(&b, n) != vsm_link_advance(&c, n))
        bad++;
    CHECK(bad == 0, "same inputs: selections differ at %ld steps", bad);
  }
  /* another seed: P(equal delay) = sum_v p_v^2 ~ 1/10, P(equal loss) = 1/2 */
  vsm_link s2;
  vsm_link_init(&s2, 12346, 0, 1, 2, jitter, dt, loss);
  long dd = count_diff(&a, &s2, NS, 0), dl = count_diff(&a, &s2, NS, 1);
  printf("1(c) seed 12345 vs 12346: %ld/%ld delays and %ld/%ld losses differ\n", dd, NS, dl, NS);
  CHECK(dd > 800, "another seed: only %ld of %ld delays differ", dd, NS);
  CHECK(dl > 400 && dl < 600, "another seed: %ld of %ld losses differ (expect ~500)", dl, NS);
  /* other (from, to), including the reversed direction of the same edge */
  const uint32_t ft[][2] = {{0, 1}, {1, 0}, {0, 2}, {2, 0}, {1, 2}, {2, 1}, {0, 0x10000}};
  const size_t nft = sizeof ft / sizeof ft[0];
  vsm_link L[sizeof ft / sizeof ft[0]];
  for (size_t i = 0; i < nft; i++)
    vsm_link_init(&L[i], 12345, ft[i][0], ft[i][1], 2, jitter, dt, loss);
  long mind = NS, minl = NS;
  for (size_t i = 0; i < nft; i++)
    for (size_t j = i + 1; j < nft; j++) {
      long x = count_diff(&L[i], &L[j], NS, 0), y = count_diff(&L[i], &L[j], NS, 1);
      CHECK(x > 800, "(%u,%u) vs (%u,%u): only %ld delays differ", ft[i][0], ft[i][1], ft[j][0],
            ft[j][1], x);
      CHECK(y > 400 && y < 600, "(%u,%u) vs (%u,%u): %ld losses differ (expect ~500)", ft[i][0],
            ft[i][1], ft[j][0], ft[j][1], y);
      mind = x < mind ? x : mind;
      minl = y < minl ? y : minl;
    }
  printf("1(c) %zu (from,to) pairs: at least %ld/%ld delays and %ld/%ld losses differ pairwise\n",
         nft, mind, NS, minl, NS);
}

/* P(round(U J) == v), U uniform in [0, 1), round half away from zero: the length of
 * [v - 1/2, v + 1/2) within [0, J), over J. */
static double round_prob(double J, long v) {
  double lo = fmax((double)v - 0.5, 0.0), hi = fmin((double)v + 0.5, J);
  return hi > lo ? (hi - lo) / J : 0.0;
}

static void test_link_jitter(void) {
  enum { NS = 100000 };
  const double dt = 0.01;
  const struct {
    long d;
    double J; /* jitter in steps */
  } cs[] = {{0, 4.0}, {3, 4.0}, {2, 7.3}, {5, 2.5}, {0, 0.4}, {1, 30.0}};
  for (size_t k = 0; k < sizeof cs / sizeof cs[0]; k++) {
    const long d = cs[k].d;
    const double jitter = cs[k].J * dt;
    vsm_link l;
    vsm_link_init(&l, 99 + k, 3, 4, d, jitter, dt, 0.0);
    const double J = l.jitter_steps;
    const long hi = d + (long)ceil(jitter / dt);
    CHECK(l.dmax == hi, "jitter %g steps: dmax %ld, expect %ld", J, l.dmax, hi);
    long *hist = calloc((size_t)(hi - d + 1), sizeof *hist);
    if (!hist) {
      CHECK(0, "calloc");
      return;
    }
    long out = 0;
    double sum = 0.0;
    for (long m = 0; m < NS; m++) {
      long v = vsm_link_sample_delay(&l, m);
      if (v < d || v > hi) {
        out++;
        continue;
      }
      hist[v - d]++;
      sum += (double)v;
    }
    CHECK(out == 0, "d=%ld J=%g: %ld delays outside [%ld, %ld]", d, J, out, d, hi);
    /* the mean: d + J/2, less the rounding bias min(f, 1-f)^2 / (2J), f = frac(J) */
    const double mean = sum / NS, f = J - floor(J);
    const double bias = fmin(f, 1.0 - f) * fmin(f, 1.0 - f) / (2.0 * J);
    double exact = 0.0, var = 0.0;
    for (long v = 0; v <= hi - d; v++)
      exact += (double)v * round_prob(J, v);
    for (long v = 0; v <= hi - d; v++)
      var += ((double)v - exact) * ((double)v - exact) * round_prob(J, v);
    exact += (double)d;
    const double nominal = (double)d + J / 2.0;
    printf("1(d) d=%ld jitter=%g steps: mean delay %.4f, nominal d+J/2 = %.4f (rel %.2e), "
           "exact E[round] %.4f\n",
           d, J, mean, nominal, (mean - nominal) / nominal, exact);
    CHECK_NEAR(exact, nominal - bias, 1e-12, "exact mean of d + round(U J) vs d + J/2 - bias");
    CHECK(fabs(mean - exact) <= 5.0 * sqrt(var / NS), "d=%ld J=%g: mean %g vs exact %g", d, J,
          mean, exact);
    /* within a few % of d + J/2 once the jitter spans a few steps (below half a step it is
     * rounded away entirely: round(U J) = 0 for J < 1/2) */
    if (J >= 2.0)
      CHECK(fabs(mean - nominal) <= 0.03 * nominal, "d=%ld J=%g: mean %g not within 3%% of %g",
            d, J, mean, nominal);
    else if (J < 0.5)
      CHECK(mean == (double)d, "d=%ld J=%g < 1/2 step: mean %g, expect exactly d", d, J, mean);
    /* histogram: each value with its probability, within 5 binomial sigmas */
    long badbin = 0;
    for (long v = 0; v <= hi - d; v++) {
      const double p = round_prob(J, v), e = p * NS, sd = sqrt(NS * p * (1.0 - p));
      if (fabs((double)hist[v] - e) > 5.0 * sd + 0.5) {
        badbin++;
        fprintf(stderr, "  d=%ld J=%g: delay %ld seen %ld times, expect %.0f +- %.0f\n", d, J,
                d + v, hist[v], e, sd);
      }
    }
    CHECK(badbin == 0, "d=%ld J=%g: %ld histogram bins off", d, J, badbin);
    free(hist);
  }
}

static void test_link_loss(void) {
  enum { NS = 100000 };
  const double losses[] = {0.0, 0.01, 0.1, 0.5, 0.9};
  for (size_t k = 0; k < sizeof losses / sizeof losses[0]; k++) {
    const double q = losses[k];
    vsm_link l;
    vsm_link_init(&l, 2024 + k, 5, 1, 1, 0.08, 0.01, q);
    long lost = 0;
    double dl = 0.0, dk = 0.0; /* delay sums of lost and kept samples */
    for (long m = 0; m < NS; m++) {
      long v = vsm_link_sample_delay(&l, m);
      if (vsm_link_sample_lost(&l, m)) {
        lost++;
        dl += (double)v;
      } else {
        dk += (double)v;
      }
    }
    const double frac = (double)lost / NS, sd = sqrt(q * (1.0 - q) / NS);
    printf("1(e) loss %.2f: lost fraction %.5f (5 sigma = %.5f)\n", q, frac, 5.0 * sd);
    if (q == 0.0) {
      CHECK(lost == 0, "loss 0: %ld samples lost", lost);
      continue;
    }
    CHECK(fabs(frac - q) <= 5.0 * sd, "loss %g: fraction %g", q, frac);
    /* loss independent of the delay: mean delay of lost and kept samples agree (delay sd with
     * J = 8 steps is ~ 8/sqrt(12) = 2.3 steps) */
    const double ml = dl / (double)lost, mk = dk / (double)(NS - lost);
    const double tol = 5.0 * 2.31 * sqrt(1.0 / (double)lost + 1.0 / (double)(NS - lost));
    CHECK(fabs(ml - mk) <= tol, "loss %g: mean delay lost %g vs kept %g (tol %g)", q, ml, mk,
          tol);
  }
}

/* The definition, over every sample: the newest m <= n, not lost, with m + delay(m) <= n; never
 * below prev. Newest first, down to prev + 1 (anything older cannot beat prev). */
static long oracle_definition(const vsm_link *l, long n, long prev) {
  for (long m = n; m > prev; m--)
    if (!vsm_link_sample_lost(l, m) && m + vsm_link_sample_delay(l, m) <= n)
      return m;
  return prev;
}

static void test_link_oracle(void) {
  enum { NSTEP = 20000 };
  const double dt = 0.01;
  const struct {
    long d;
    double J, loss;
  } cs[] = {{0, 0.0, 0.0},  {4, 0.0, 0.0},  {0, 5.0, 0.0},  {0, 3.7, 0.5},  {0, 0.0, 0.5},
            {3, 0.0, 0.5},  {5, 10.0, 0.2}, {2, 2.5, 0.9},  {10, 40.0, 0.3}, {1, 1.0, 0.05},
            {0, 12.0, 0.5}, {7, 0.6, 0.0}};
  long *arr = malloc(NSTEP * sizeof *arr);
  if (!arr) {
    CHECK(0, "malloc");
    return;
  }
  for (size_t k = 0; k < sizeof cs / sizeof cs[0]; k++) {
    vsm_link l, pure;
    vsm_link_init(&l, 555 + 17 * k, (uint32_t)k, (uint32_t)k + 1, cs[k].d, cs[k].J * dt, dt,
                  cs[k].loss);
    pure = l;
    /* second oracle: newest sample arriving at each step, prefix maximum */
    for (long n = 0; n < NSTEP; n++)
      arr[n] = -1;
    for (long m = 0; m < NSTEP; m++) {
      if (vsm_link_sample_lost(&pure, m))
        continue;
      long a = m + vsm_link_sample_delay(&pure, m);
      if (a < NSTEP && m > arr[a])
        arr[a] = m;
    }
    long prev = -1, pm = -1, bad1 = 0, bad2 = 0, first_bad = -1, back = 0, held = 0, nonmono = 0,
         last_sel = -1;
    for (long n = 0; n < NSTEP; n++) {
      long got = vsm_link_advance(&l, n);
      long want = oracle_definition(&pure, n, prev);
      /* a sample arriving now that is older than the one in use: the rule keeps the newer */
      for (long m = n - pure.dmax; m < prev; m++)
        if (m >= 0 && !vsm_link_sample_lost(&pure, m) && m + vsm_link_sample_delay(&pure, m) == n)
          back++;
      if (want == prev && n > 0)
        held++;
      prev = want;
      if (arr[n] > pm)
        pm = arr[n];
      if (got != want) {
        bad1++;
        if (first_bad < 0)
          first_bad = n;
      }
      if (got != pm)
        bad2++;
      if (got < last_sel)
        nonmono++;
      last_sel = got;
    }
    printf("1(f) d=%ld jitter=%g steps loss=%g: %ld mismatches vs definition, %ld vs arrivals; "
           "%ld older arrivals ignored, %ld steps held\n",
           cs[k].d, cs[k].J, cs[k].loss, bad1, bad2, back, held);
    CHECK(bad1 == 0, "d=%ld J=%g loss=%g: %ld selections differ from the definition, first n=%ld",
          cs[k].d, cs[k].J, cs[k].loss, bad1, first_bad);
    CHECK(bad2 == 0, "d=%ld J=%g loss=%g: %ld selections differ from the arrival prefix max",
          cs[k].d, cs[k].J, cs[k].loss, bad2);
    CHECK(nonmono == 0, "selection went back %ld times", nonmono);
    if (cs[k].J >= 2.0)
      CHECK(back > 0, "d=%ld J=%g: no reordering occurred, the rule is not exercised", cs[k].d,
            cs[k].J);
    if (cs[k].loss > 0.0 || cs[k].J >= 2.0)
      CHECK(held > 0, "d=%ld J=%g loss=%g: the selection was never held", cs[k].d, cs[k].J,
            cs[k].loss);
  }
  free(arr);
}

static void test_hash_uniform(void) {
  enum { NB = 10 };
  const uint64_t seeds[] = {0, 1, 0x9E3779B97F4A7C15ull, UINT64_MAX};
  const uint32_t ab[] = {0, 1, 7, UINT32_MAX};
  long hist[NB] = {0}, out = 0, count = 0;
  double lo = 1.0, hi = 0.0, sum = 0.0;
  for (size_t s = 0; s < sizeof seeds / sizeof seeds[0]; s++)
    for (size_t a = 0; a < 4; a++)
      for (size_t b = 0; b < 4; b++)
        for (uint32_t st = 0; st < 3; st++)
          for (uint64_t m = 0; m < 2000; m++) {
            const uint64_t mm = m < 1000 ? m : UINT64_MAX - (m - 1000);
            double u = vsm_hash_uniform(seeds[s], ab[a], ab[b], mm, st);
            count++;
            if (!(u >= 0.0 && u < 1.0)) {
              out++;
              continue;
            }
            lo = fmin(lo, u);
            hi = fmax(hi, u);
            sum += u;
            hist[(int)(u * NB)]++;
          }
  const double mean = sum / (double)count;
  printf("1(g) vsm_hash_uniform: %ld draws in [%.3g, 1 - %.3g], mean %.5f\n", count, lo, 1.0 - hi,
         mean);
  CHECK(out == 0, "%ld draws outside [0, 1)", out);
  CHECK(fabs(mean - 0.5) <= 5.0 * sqrt(1.0 / 12.0 / (double)count), "mean %g", mean);
  CHECK(lo < 1e-4 && hi > 1.0 - 1e-4, "range covered: [%g, %g]", lo, hi);
  const double p = 1.0 / NB, sd = sqrt((double)count * p * (1 - p));
  for (int k = 0; k < NB; k++)
    CHECK(fabs((double)hist[k] - p * (double)count) <= 5.0 * sd, "bin %d: %ld of %ld", k, hist[k],
          count);
  /* the inputs matter: stream, and the order of (a, b) */
  long same_stream = 0, same_ab = 0;
  for (uint64_t m = 0; m < 1000; m++) {
    same_stream += vsm_hash_uniform(1, 2, 3, m, 0) == vsm_hash_uniform(1, 2, 3, m, 1);
    same_ab += vsm_hash_uniform(1, 2, 3, m, 0) == vsm_hash_uniform(1, 3, 2, m, 0);
  }
  CHECK(same_stream == 0 && same_ab == 0, "inputs ignored: %ld equal across streams, %ld across "
        "swapped (a,b)", same_stream, same_ab);
  /* the largest value maps below 1: (2^53 - 1) 2^-53 */
  CHECK((double)((UINT64_MAX >> 11)) * 0x1.0p-53 < 1.0, "top value below 1");
}

/* ================================================================ 2. the delayed network */

enum { N = 3, NE = 6 };
static const double pM[N] = {2.0, 3.0, 2.5}, pD[N] = {3.0, 3.0, 3.0};
static const double pKp[N] = {8.0, 4.0, 3.0}, pKi[N] = {4.0, 2.0, 1.0}, pTau[N] = {1.0, 1.0, 1.0};
static const double pP0[N] = {0.6, -0.3, -0.3};
static const double pK = 8.0;
static const size_t nb_off[N + 1] = {0, 2, 4, 6}, nb_idx[NE] = {1, 2, 0, 2, 0, 1};
static const double nb_K[NE] = {8, 8, 8, 8, 8, 8};
static const double DP = 2.0;
static double th_eq[N];

static void paper_params(vsm_controller ctrl, vsm_node_params *p) {
  for (int i = 0; i < N; i++)
    p[i] = (vsm_node_params){.M = pM[i], .D = pD[i], .Kp = pKp[i], .Ki = pKi[i],
                             .tau = pTau[i], .ctrl = ctrl};
}

static const char *cname(vsm_controller c) { return c == VSM_CTRL_NONE ? "none" : "pi_washout"; }

typedef struct {
  int use;       /* 0: no links (exact coupling) */
  long d;        /* steps */
  double jitter; /* s */
  double loss;
  uint64_t seed;
} linkcfg;

/* The links of every CSR edge (receiver i, sender nb_idx[e]). */
static void make_links(const linkcfg *lc, double h, vsm_link *links) {
  for (size_t i = 0; i < N; i++)
    for (size_t e = nb_off[i]; e < nb_off[i + 1]; e++)
      vsm_link_init(&links[e], lc->seed, (uint32_t)nb_idx[e], (uint32_t)i, lc->d, lc->jitter, h,
                    lc->loss);
}

typedef struct {
  double pre_omega, pre_theta; /* max |omega|, |theta - theta_eq| before the disturbance */
  double peak_omega;           /* max |omega| over the run */
} net_diag;

/* The paper network from the equilibrium for T s, the balanced step DP on node 0 applied before
 * step round(t_dist/h). traj (optional) receives the states after every step, (steps)*N;
 * final the states at T. Returns 0 on success. */
static int run_paper(vsm_controller ctrl, double h, double T, double t_dist, const linkcfg *lc,
                     vsm_node_state *traj, vsm_node_state *final, net_diag *dg) {
  vsm_node_params p[N];
  paper_params(ctrl, p);
  vsm_node_state y0[N];
  for (int i = 0; i < N; i++)
    y0[i] = (vsm_node_state){th_eq[i], 0.0, 0.0, 0.0};
  vsm_network net;
  if (vsm_network_init(&net, N, h, p, nb_off, nb_idx, nb_K, y0, pP0) != VSM_OK) {
    CHECK(0, "vsm_network_init failed");
    return -1;
  }
  if (lc && lc->use) {
    vsm_link links[NE];
    make_links(lc, h, links);
    if (vsm_network_set_links(&net, links) != VSM_OK) {
      CHECK(0, "vsm_network_set_links failed");
      vsm_network_free(&net);
      return -1;
    }
  }
  const double wref[3] = {0.0, 0.0, 0.0};
  const long steps = lround(T / h), kdist = lround(t_dist / h);
  net_diag d = {0, 0, 0};
  for (long k = 0; k < steps; k++) {
    if (k == kdist) {
      double delta[N];
      vsm_disturbance_delta(N, 0, DP, 1, delta);
      for (int i = 0; i < N; i++)
        net.P[i] += delta[i];
    }
    vsm_network_step(&net, wref);
    for (int i = 0; i < N; i++) {
      if (k + 1 <= kdist) {
        d.pre_omega = fmax(d.pre_omega, fabs(net.y[i].omega));
        d.pre_theta = fmax(d.pre_theta, fabs(net.y[i].theta - th_eq[i]));
      }
      d.peak_omega = fmax(d.peak_omega, fabs(net.y[i].omega));
    }
    if (traj)
      memcpy(&traj[k * N], net.y, N * sizeof *net.y);
  }
  if (final)
    memcpy(final, net.y, N * sizeof *net.y);
  vsm_network_free(&net);
  if (dg)
    *dg = d;
  return 0;
}

static double state_diff(const vsm_node_state *a, const vsm_node_state *b, size_t count) {
  double e = 0.0;
  for (size_t k = 0; k < count; k++) {
    e = fmax(e, fabs(a[k].theta - b[k].theta));
    e = fmax(e, fabs(a[k].omega - b[k].omega));
    e = fmax(e, fabs(a[k].z - b[k].z));
  }
  return e;
}

static void test_net_zero_delay(vsm_controller ctrl) {
  const double h = 0.01, T = 8.0;
  const long steps = lround(T / h);
  vsm_node_state *a = malloc((size_t)steps * N * sizeof *a);
  vsm_node_state *b = malloc((size_t)steps * N * sizeof *b);
  if (!a || !b) {
    CHECK(0, "malloc");
    free(a);
    free(b);
    return;
  }
  const linkcfg zero = {1, 0, 0.0, 0.0, 77};
  net_diag dg;
  long diff = 0;
  if (run_paper(ctrl, h, T, 1.0, NULL, a, NULL, &dg) == 0 &&
      run_paper(ctrl, h, T, 1.0, &zero, b, NULL, NULL) == 0) {
    for (long k = 0; k < steps * N; k++)
      if (!(a[k].theta == b[k].theta && a[k].omega == b[k].omega && a[k].z == b[k].z))
        diff++;
    printf("2(a) %s: d=0 links vs no links: %ld of %ld states differ (peak |omega| %.4f)\n",
           cname(ctrl), diff, steps * N, dg.peak_omega);
    CHECK(diff == 0, "%s: zero-delay links not bit-identical: %ld states differ", cname(ctrl),
          diff);
    CHECK(dg.peak_omega > 0.01, "%s: transient visible: %g", cname(ctrl), dg.peak_omega);
  }
  free(a);
  free(b);
}

static void test_net_convergence(vsm_controller ctrl) {
  const double tau = 0.06, T = 4.0, t_dist = 1.0, href = 0.0005;
  const double hs[4] = {0.02, 0.01, 0.005, 0.0025};
  vsm_node_state ref[N], sol[N], undel[N];
  const linkcfg lref = {1, lround(tau / href), 0.0, 0.0, 1};
  CHECK(lref.d == 120, "reference delay %ld steps", lref.d);
  if (run_paper(ctrl, href, T, t_dist, &lref, NULL, ref, NULL) != 0)
    return;
  double e[4];
  for (int j = 0; j < 4; j++) {
    const linkcfg lc = {1, lround(tau / hs[j]), 0.0, 0.0, 1};
    CHECK(fabs((double)lc.d * hs[j] - tau) < 1e-12, "delay %ld steps of %g is %g s", lc.d, hs[j],
          tau);
    if (run_paper(ctrl, hs[j], T, t_dist, &lc, NULL, sol, NULL) != 0)
      return;
    e[j] = state_diff(sol, ref, N);
    printf("2(b) %s: dt=%-6g d=%2ld: |x(4) - x_ref(4)| = %.3e\n", cname(ctrl), hs[j], lc.d, e[j]);
  }
  for (int j = 0; j < 3; j++) {
    const double r = e[j] / e[j + 1];
    printf("2(b) %s: ratio err(%g)/err(%g) = %.3f (order %.2f)\n", cname(ctrl), hs[j], hs[j + 1],
           r, log2(r));
    CHECK(e[j + 1] > 3e-14, "%s: error %g well above the reference's and rounding", cname(ctrl),
          e[j + 1]);
    CHECK(r > 12.0 && r < 20.0, "%s: delayed convergence ratio %g (dt %g -> %g), expect ~16",
          cname(ctrl), r, hs[j], hs[j + 1]);
  }
  /* the delay is really applied: undelayed vs delayed at the finest of the grids */
  if (run_paper(ctrl, hs[3], T, t_dist, NULL, NULL, undel, NULL) != 0)
    return;
  const double effect = state_diff(undel, sol, N);
  printf("2(b) %s: delayed vs undelayed at t=4 (dt=%g): %.3e = %.2e x the discretisation error\n",
         cname(ctrl), hs[3], effect, effect / e[3]);
  CHECK(effect > 1e-3, "%s: delay effect %g too small", cname(ctrl), effect);
  CHECK(effect > 1e4 * e[3], "%s: delay effect %g vs discretisation error %g", cname(ctrl),
        effect, e[3]);
}

static void test_net_rest_before_disturbance(vsm_controller ctrl) {
  const double h = 0.01, T = 3.0;
  const linkcfg cs[] = {{1, 3, 0.0, 0.0, 1},   {1, 24, 0.0, 0.0, 2}, {1, 0, 0.05, 0.0, 3},
                        {1, 6, 0.05, 0.3, 4}, {1, 0, 0.02, 0.5, 5}, {1, 2, 0.0, 0.9, 6}};
  for (size_t k = 0; k < sizeof cs / sizeof cs[0]; k++) {
    net_diag dg;
    if (run_paper(ctrl, h, T, 1.0, &cs[k], NULL, NULL, &dg) != 0)
      return;
    printf("2(c) %s: d=%ld jitter=%g loss=%g: before t=1 max|omega| %.2e, max|theta-eq| %.2e; "
           "peak after %.4f\n",
           cname(ctrl), cs[k].d, cs[k].jitter, cs[k].loss, dg.pre_omega, dg.pre_theta,
           dg.peak_omega);
    CHECK(dg.pre_omega < 1e-12, "%s d=%ld jitter=%g loss=%g: |omega| %g before the step",
          cname(ctrl), cs[k].d, cs[k].jitter, cs[k].loss, dg.pre_omega);
    CHECK(dg.pre_theta < 1e-12, "%s d=%ld: |theta - theta_eq| %g before the step", cname(ctrl),
          cs[k].d, dg.pre_theta);
    CHECK(dg.peak_omega > 0.01, "%s d=%ld: the step moves the state: %g", cname(ctrl), cs[k].d,
          dg.peak_omega);
  }
}

/* An independent delayed stepper: the stage angles of every node at every step are kept (no
 * ring), samples are selected with oracle_definition, pre-t=0 history is theta_eq. */
static int run_full_history(vsm_controller ctrl, double h, double T, double t_dist,
                            const linkcfg *lc, vsm_node_state *traj) {
  vsm_node_params p[N];
  paper_params(ctrl, p);
  const long steps = lround(T / h), kdist = lround(t_dist / h);
  vsm_stage_angles *A = malloc((size_t)steps * N * sizeof *A);
  if (!A) {
    CHECK(0, "malloc");
    return -1;
  }
  vsm_link links[NE];
  make_links(lc, h, links);
  long src[NE];
  for (size_t e = 0; e < NE; e++)
    src[e] = -1;
  vsm_node_state y[N];
  double P[N];
  for (int i = 0; i < N; i++) {
    y[i] = (vsm_node_state){th_eq[i], 0.0, 0.0, 0.0};
    P[i] = pP0[i];
  }
  const double wref[3] = {0.0, 0.0, 0.0};
  vsm_rk4_work w[N];
  for (long k = 0; k < steps; k++) {
    if (k == kdist) {
      double delta[N];
      vsm_disturbance_delta(N, 0, DP, 1, delta);
      for (int i = 0; i < N; i++)
        P[i] += delta[i];
    }
    for (size_t e = 0; e < NE; e++)
      src[e] = oracle_definition(&links[e], k, src[e]);
    for (int i = 0; i < N; i++)
      vsm_rk4_angles12(y[i].theta, y[i].omega, h, &A[k * N + i]);
    /* angle of the sender of edge e at stage s as the receiver sees it */
#define EDGE_ANGLE(e, s) (src[e] < 0 ? th_eq[nb_idx[e]] : A[src[e] * N + (long)nb_idx[e]].a[s])
    for (int i = 0; i < N; i++) {
      double nb1[N], nb2[N];
      size_t c = 0;
      for (size_t e = nb_off[i]; e < nb_off[i + 1]; e++, c++) {
        nb1[c] = EDGE_ANGLE(e, 0);
        nb2[c] = EDGE_ANGLE(e, 1);
      }
      const double *Ki = nb_K + nb_off[i];
      double S1 = vsm_coupling_sum(A[k * N + i].a[0], c, Ki, nb1);
      double S2 = vsm_coupling_sum(A[k * N + i].a[1], c, Ki, nb2);
      vsm_stage_angles mine;
      vsm_rk4_round_a(&p[i], &y[i], P[i], S1, S2, wref, h, &w[i], &mine);
      A[k * N + i].a[2] = mine.a[2];
      A[k * N + i].a[3] = mine.a[3];
    }
    vsm_node_state yn[N];
    for (int i = 0; i < N; i++) {
      double nb3[N], nb4[N];
      size_t c = 0;
      for (size_t e = nb_off[i]; e < nb_off[i + 1]; e++, c++) {
        nb3[c] = EDGE_ANGLE(e, 2);
        nb4[c] = EDGE_ANGLE(e, 3);
      }
      const double *Ki = nb_K + nb_off[i];
      double S3 = vsm_coupling_sum(A[k * N + i].a[2], c, Ki, nb3);
      double S4 = vsm_coupling_sum(A[k * N + i].a[3], c, Ki, nb4);
      vsm_rk4_round_b(&p[i], &y[i], P[i], S3, S4, wref, h, &w[i], &yn[i]);
    }
#undef EDGE_ANGLE
    memcpy(y, yn, sizeof y);
    memcpy(&traj[k * N], y, sizeof y);
  }
  free(A);
  return 0;
}

static void test_net_vs_full_history(vsm_controller ctrl) {
  const double h = 0.01, T = 8.0;
  const long steps = lround(T / h);
  /* jitter, and lossy links whose held sample can get older than the history ring (runs of
   * losses): the stepper must keep its own copy (this failed before it did) */
  const linkcfg cs[] = {{1, 0, 0.0, 0.0, 1},   {1, 5, 0.0, 0.0, 2},   {1, 0, 0.05, 0.0, 3},
                        {1, 3, 0.12, 0.0, 4},  {1, 1, 0.015, 0.0, 5}, {1, 10, 0.3, 0.0, 6},
                        {1, 0, 0.0, 0.5, 7},   {1, 2, 0.0, 0.9, 8},   {1, 1, 0.03, 0.7, 9},
                        {1, 0, 0.02, 0.95, 10}};
  vsm_node_state *a = malloc((size_t)steps * N * sizeof *a);
  vsm_node_state *b = malloc((size_t)steps * N * sizeof *b);
  if (!a || !b) {
    CHECK(0, "malloc");
    free(a);
    free(b);
    return;
  }
  for (size_t q = 0; q < 2 * sizeof cs / sizeof cs[0]; q++) {
    /* the step at t = 1, and at t = 0 (so the first samples differ from the history) */
    const size_t k = q / 2;
    const double t_dist = q % 2 ? 0.0 : 1.0;
    if (run_paper(ctrl, h, T, t_dist, &cs[k], a, NULL, NULL) != 0 ||
        run_full_history(ctrl, h, T, t_dist, &cs[k], b) != 0)
      break;
    long diff = 0, first = -1;
    for (long q = 0; q < steps * N; q++)
      if (!(a[q].theta == b[q].theta && a[q].omega == b[q].omega && a[q].z == b[q].z)) {
        if (first < 0)
          first = q / N;
        diff++;
      }
    printf("2(d) %s: d=%ld jitter=%g, step at t=%g: vsm_network vs full-history stepper: %ld "
           "states differ\n",
           cname(ctrl), cs[k].d, cs[k].jitter, t_dist, diff);
    CHECK(diff == 0, "%s d=%ld jitter=%g t_dist=%g: %ld states differ from the full-history "
          "stepper, first at step %ld", cname(ctrl), cs[k].d, cs[k].jitter, t_dist, diff, first);
  }
  free(a);
  free(b);
}

/* ================================================================ 3. delay-induced instability */

/* Rightmost root of M s^2 + D s + K (1 + e^{-s tau}) near i sqrt(2K/M), by Newton. */
static double complex char_root(double M, double D, double K, double tau) {
  double complex s = I * sqrt(2.0 * K / M);
  for (int it = 0; it < 100; it++) {
    double complex ex = cexp(-s * tau);
    double complex f = M * s * s + D * s + K * (1.0 + ex);
    double complex fp = 2.0 * M * s + D - K * tau * ex;
    double complex ds = f / fp;
    s -= ds;
    if (cabs(ds) < 1e-15)
      break;
  }
  return s;
}

/* 2 nodes, natural, M = 1, D = 0.05, K = 1, P = 0, theta(0) = (+eps, -eps), coupling delay of
 * d steps; max|omega| over [20, 40) and [40, 60]. */
static void two_node_run(long d, double h, double *mid, double *last, double *antisym) {
  enum { N2 = 2 };
  const vsm_node_params p[N2] = {{.M = 1.0, .D = 0.05, .ctrl = VSM_CTRL_NONE},
                                 {.M = 1.0, .D = 0.05, .ctrl = VSM_CTRL_NONE}};
  static const size_t off[N2 + 1] = {0, 1, 2}, idx[N2] = {1, 0};
  static const double Kc[N2] = {1.0, 1.0};
  const double eps = 0.01, T = 60.0, P0[N2] = {0.0, 0.0};
  const vsm_node_state y0[N2] = {{eps, 0.0, 0.0, 0.0}, {-eps, 0.0, 0.0, 0.0}};
  *mid = *last = *antisym = NAN;
  vsm_network net;
  if (vsm_network_init(&net, N2, h, p, off, idx, Kc, y0, P0) != VSM_OK) {
    CHECK(0, "vsm_network_init");
    return;
  }
  if (d > 0) {
    vsm_link l[N2];
    vsm_link_init(&l[0], 9, 1, 0, d, 0.0, h, 0.0);
    vsm_link_init(&l[1], 9, 0, 1, d, 0.0, h, 0.0);
    if (vsm_network_set_links(&net, l) != VSM_OK) {
      CHECK(0, "vsm_network_set_links");
      vsm_network_free(&net);
      return;
    }
  }
  const double wref[3] = {0.0, 0.0, 0.0};
  const long steps = lround(T / h);
  double m2 = 0.0, m3 = 0.0, asym = 0.0;
  for (long k = 0; k < steps; k++) {
    vsm_network_step(&net, wref);
    const double t = (double)(k + 1) * h;
    const double w = fmax(fabs(net.y[0].omega), fabs(net.y[1].omega));
    if (!isfinite(w)) {
      m3 = INFINITY;
      break;
    }
    if (t >= 20.0 && t < 40.0)
      m2 = fmax(m2, w);
    else if (t >= 40.0)
      m3 = fmax(m3, w);
    asym = fmax(asym, fabs(net.y[0].theta + net.y[1].theta));
  }
  vsm_network_free(&net);
  *mid = m2;
  *last = m3;
  *antisym = asym;
}

static void test_delay_instability(void) {
  const double h = 0.01;
  const double taus[] = {0.0, 0.02, 0.1};
  const int grows[] = {0, 0, 1};
  for (size_t k = 0; k < sizeof taus / sizeof taus[0]; k++) {
    const long d = lround(taus[k] / h);
    double mid, last, asym;
    two_node_run(d, h, &mid, &last, &asym);
    const double complex s = char_root(1.0, 0.05, 1.0, taus[k]);
    const double rate = log(last / mid) / 20.0;
    printf("3 tau=%.2f (d=%ld): max|omega| [20,40) %.4e, [40,60] %.4e, ratio %.4f; measured "
           "rate %+.4f /s, linear Re(s) %+.4f /s (Im %.4f); |theta1+theta2| <= %.1e\n",
           taus[k], d, mid, last, last / mid, rate, creal(s), cimag(s), asym);
    CHECK(isfinite(last) && mid > 0.0, "tau=%g: run finite (%g, %g)", taus[k], mid, last);
    if (grows[k]) {
      CHECK(creal(s) > 0.01, "tau=%g: expected an unstable root, Re s = %g", taus[k], creal(s));
      CHECK(last > 1.5 * mid, "tau=%g: no growth: last third %g vs middle third %g", taus[k],
            last, mid);
    } else {
      CHECK(creal(s) < -0.01, "tau=%g: expected a stable root, Re s = %g", taus[k], creal(s));
      CHECK(last < 0.8 * mid, "tau=%g: no decay: last third %g vs middle third %g", taus[k], last,
            mid);
    }
    CHECK(fabs(rate - creal(s)) < 0.004, "tau=%g: growth rate %g vs linear theory %g", taus[k],
          rate, creal(s));
  }
}

int main(void) {
  test_link_exact();
  test_link_constant();
  test_link_determinism();
  test_link_jitter();
  test_link_loss();
  test_link_oracle();
  test_hash_uniform();

  double P0[N], Kd[N * N];
  for (int i = 0; i < N; i++) {
    P0[i] = pP0[i];
    for (int j = 0; j < N; j++)
      Kd[i * N + j] = i == j ? 0.0 : pK;
  }
  int rc = vsm_equilibrium_solve(N, pM, P0, Kd, 1e-14, th_eq, NULL);
  CHECK(rc == VSM_OK, "paper equilibrium: %d", rc);
  if (rc != VSM_OK)
    return vsm_test_done();
  const vsm_controller ctrls[2] = {VSM_CTRL_NONE, VSM_CTRL_PI_WASHOUT};
  for (int c = 0; c < 2; c++) {
    test_net_zero_delay(ctrls[c]);
    test_net_convergence(ctrls[c]);
    test_net_rest_before_disturbance(ctrls[c]);
    test_net_vs_full_history(ctrls[c]);
  }

  test_delay_instability();
  return vsm_test_done();
}
