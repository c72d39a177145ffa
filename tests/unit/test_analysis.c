/* Small-signal analysis: linearisation, modes against the analytic 2-node system, the paper's
 * 3-node case, delayed characteristic roots against closed forms (Lambert W, scalar and
 * second-order DDE crossing formulas), and the critical delay. */
#include <complex.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_analysis.h"
#include "vsm_equilibrium.h"
#include "vsm_status.h"
#include "vsm_test.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define MAXD 12

static void set_params(vsm_node_params *p, size_t n, const double *M, const double *D,
                       const double *Kp, const double *Ki, vsm_controller ctrl) {
  for (size_t i = 0; i < n; i++) {
    p[i] = (vsm_node_params){0}; /* the vsm law; the other laws' keys unused */
    p[i].M = M[i];
    p[i].D = D[i];
    p[i].Kp = Kp ? Kp[i] : 0.0;
    p[i].Ki = Ki ? Ki[i] : 0.0;
    p[i].tau = 1.0;
    p[i].ctrl = ctrl;
  }
}

static void sum_matrix(size_t dim, const double *A0, const double *A1, double *A) {
  for (size_t k = 0; k < dim * dim; k++)
    A[k] = A0[k] + A1[k];
}

static double alpha_at(size_t dim, const double *A0, const double *A1, double tau) {
  double a = NAN;
  size_t cnt;
  int rc = vsm_dde_roots(dim, A0, A1, tau, 0, 1, NULL, 0, &cnt, &a);
  CHECK(rc == VSM_OK, "alpha at tau %g: %d", tau, rc);
  return a;
}

/* Smallest tau > 0 with e^{-i w tau} = z (|z| = 1). */
static double phase_delay(double complex z, double w) {
  double ph = fmod(-carg(z), 2.0 * M_PI);
  if (ph <= 0.0)
    ph += 2.0 * M_PI;
  return ph / w;
}

/* 2 nodes, M1 = M2 = M, D1 = D2 = D, powers +-p: relative mode M s^2 + D s + 2 Kc = 0 and the
 * COI mode s = -D/M (plus the dropped zero); Kc = K cos(asin(p / K)). */
static void test_two_node(void) {
  const double Mm = 2.0, Dd = 0.5, K0 = 4.0, p = 1.5;
  double M[2] = {Mm, Mm}, D[2] = {Dd, Dd}, P[2] = {p, -p}, K[4] = {0, K0, K0, 0}, th[2];
  CHECK(vsm_equilibrium_solve(2, M, P, K, 1e-13, th, NULL) == VSM_OK, "2-node equilibrium");
  vsm_node_params prm[2];
  set_params(prm, 2, M, D, NULL, NULL, VSM_CTRL_NONE);
  CHECK(vsm_analysis_dim(2, prm) == 4, "dim natural");
  double A0[16], A1[16], A[16];
  CHECK(vsm_analysis_linearise(2, prm, K, th, A0, A1) == VSM_OK, "linearise");
  double kc = K0 * cos(asin(p / K0));
  /* structure: A1 only the delayed neighbour angle, A0 the rest */
  CHECK_NEAR(A1[2 * 4 + 1], kc / Mm, 1e-14, "A1 omega0 <- theta1");
  CHECK_NEAR(A1[3 * 4 + 0], kc / Mm, 1e-14, "A1 omega1 <- theta0");
  CHECK_NEAR(A0[2 * 4 + 0], -kc / Mm, 1e-14, "A0 omega0 <- theta0");
  CHECK_NEAR(A0[2 * 4 + 2], -Dd / Mm, 1e-15, "A0 omega0 <- omega0");
  CHECK(A0[0 * 4 + 2] == 1.0 && A0[0 * 4 + 1] == 0.0 && A0[2 * 4 + 1] == 0.0, "A0 pattern");
  int a1nz = 0;
  for (int k = 0; k < 16; k++)
    a1nz += A1[k] != 0.0;
  CHECK(a1nz == 2, "A1 has 2 non-zeros (%d)", a1nz);
  sum_matrix(4, A0, A1, A);
  vsm_mode m[4];
  size_t cnt = 0, least = 99;
  CHECK(vsm_analysis_modes(4, A, m, &cnt, &least) == VSM_OK, "modes");
  CHECK(cnt == 3, "3 modes after dropping the zero mode (%zu)", cnt);
  double re = -Dd / (2 * Mm), im = sqrt(2 * kc / Mm - re * re);
  /* sorted by real part descending: relative pair (-D/2M +- i im), then COI (-D/M) */
  CHECK_NEAR(m[0].re, re, 1e-10, "relative mode re");
  CHECK_NEAR(m[0].im, im, 1e-10, "relative mode im");
  CHECK_NEAR(m[1].re, re, 1e-10, "conjugate re");
  CHECK_NEAR(m[1].im, -im, 1e-10, "conjugate im");
  CHECK_NEAR(m[2].re, -Dd / Mm, 1e-10, "COI mode");
  CHECK_NEAR(m[2].im, 0.0, 1e-10, "COI mode real");
  CHECK(least == 0, "least damped = the relative mode (%zu)", least);
  CHECK_NEAR(m[0].damping, -re / hypot(re, im), 1e-10, "damping ratio");
  CHECK_NEAR(m[0].freq_hz, im / (2 * M_PI), 1e-11, "frequency");
  CHECK_NEAR(m[2].damping, 1.0, 1e-12, "real negative mode: zeta = 1");

  /* Delayed: sum mode M s^2 + D s + Kc (1 - e^{-s tau}) and difference mode
   * M s^2 + D s + Kc (1 + e^{-s tau}) both cross at w^2 = (2 Kc M - D^2) / M^2. */
  double w = sqrt(2 * kc * Mm - Dd * Dd) / Mm;
  double complex q = kc - Mm * w * w + I * Dd * w;
  double t_sum = phase_delay(q / kc, w), t_diff = phase_delay(-q / kc, w);
  double t_star = fmin(t_sum, t_diff);
  vsm_critical_delay cd;
  CHECK(vsm_dde_critical_delay(4, A0, A1, 2.0, 0, 0, &cd) == VSM_OK, "2-node critical delay");
  CHECK(cd.found == 1, "2-node: a crossing below 2 s (analytic %.6f)", t_star);
  CHECK_NEAR(cd.tau, t_star, 2e-7, "2-node critical delay vs analytic");
  CHECK_NEAR(cd.omega, w, 1e-6, "2-node crossing frequency vs analytic");
  CHECK_NEAR(cd.alpha0, re, 1e-10, "alpha(0) = relative mode re");
  printf("2-node: tau* %.10f (analytic %.10f), omega %.10f (analytic %.10f)\n", cd.tau, t_star,
         cd.omega, w);
}

/* The paper's 3-node case at its post-disturbance equilibrium. */
static void paper_system(int pi, double *A0, double *A1, size_t *dim) {
  double M[3] = {2.0, 3.0, 2.5}, D[3] = {3.0, 3.0, 3.0}, Kp[3] = {8, 4, 3}, Ki[3] = {4, 2, 1};
  double P[3] = {0.6 + 2.0 - 2.0 / 3.0, -0.3 - 2.0 / 3.0, -0.3 - 2.0 / 3.0};
  double K[9] = {0, 8, 8, 8, 0, 8, 8, 8, 0}, th[3];
  CHECK(vsm_equilibrium_solve(3, M, P, K, 1e-13, th, NULL) == VSM_OK, "paper equilibrium");
  vsm_node_params prm[3];
  set_params(prm, 3, M, D, Kp, Ki, pi ? VSM_CTRL_PI_WASHOUT : VSM_CTRL_NONE);
  *dim = vsm_analysis_dim(3, prm);
  CHECK(*dim == (pi ? 9u : 6u), "paper dim %zu", *dim);
  CHECK(vsm_analysis_linearise(3, prm, K, th, A0, A1) == VSM_OK, "paper linearise");
}

static double eig_residual(size_t dim, const double *A, double re, double im, const double *vr,
                           const double *vi, size_t c) {
  double r = 0.0;
  for (size_t i = 0; i < dim; i++) {
    double complex s = 0.0;
    for (size_t j = 0; j < dim; j++)
      s += A[i * dim + j] * (vr[j * dim + c] + I * vi[j * dim + c]);
    s -= (re + I * im) * (vr[i * dim + c] + I * vi[i * dim + c]);
    r += creal(s * conj(s));
  }
  return sqrt(r);
}

static void test_paper(void) {
  double A0[2][81], A1[2][81], A[81];
  size_t dim[2];
  vsm_mode m[2][9];
  size_t cnt[2], least[2];
  for (int pi = 0; pi < 2; pi++) {
    paper_system(pi, A0[pi], A1[pi], &dim[pi]);
    size_t d = dim[pi];
    sum_matrix(d, A0[pi], A1[pi], A);
    CHECK(vsm_analysis_modes(d, A, m[pi], &cnt[pi], &least[pi]) == VSM_OK, "paper modes");
    CHECK(cnt[pi] == d - 1, "one zero mode dropped (%zu of %zu)", cnt[pi], d);
    for (size_t k = 0; k < cnt[pi]; k++) {
      CHECK(m[pi][k].re < -1e-3, "%s mode %zu stable: re %g", pi ? "PI" : "natural", k,
            m[pi][k].re);
      if (k > 0)
        CHECK(m[pi][k].re <= m[pi][k - 1].re, "sorted by real part");
    }
    CHECK(m[pi][least[pi]].im > 0.0, "least damped is oscillatory");
    for (size_t k = 0; k < cnt[pi]; k++)
      if (m[pi][k].im > 0.0)
        CHECK(m[pi][k].damping >= m[pi][least[pi]].damping, "least damped is the minimum");
    /* eigen-residuals, and the dropped mode is the rotational one (equal angles, rest 0) */
    double re[9], im[9], vr[81], vi[81], anorm = 0.0;
    for (size_t k = 0; k < d * d; k++)
      anorm = fmax(anorm, fabs(A[k]));
    CHECK(vsm_analysis_eig(d, A, re, im, vr, vi) == VSM_OK, "eig with vectors");
    size_t zeros = 0, zc = 0;
    for (size_t c = 0; c < d; c++) {
      double res = eig_residual(d, A, re[c], im[c], vr, vi, c);
      CHECK(res < 1e-12 * anorm * d, "eigen-residual %zu: %g", c, res);
      if (hypot(re[c], im[c]) < 1e-10)
        zeros++, zc = c;
    }
    CHECK(zeros == 1, "exactly one zero eigenvalue (%zu)", zeros);
    double v0 = vr[0 * d + zc];
    for (size_t i = 0; i < d; i++) {
      double want = i < 3 ? v0 : 0.0;
      CHECK(fabs(vr[i * d + zc] - want) < 1e-10 && fabs(vi[i * d + zc]) < 1e-10,
            "rotational eigenvector component %zu", i);
    }
    printf("paper %s: least damped %.6f %+.6fi, zeta %.6f, %.6f Hz\n", pi ? "PI" : "natural",
           m[pi][least[pi]].re, m[pi][least[pi]].im, m[pi][least[pi]].damping,
           m[pi][least[pi]].freq_hz);
  }
  CHECK(m[1][least[1]].damping > m[0][least[0]].damping,
        "PI least-damped mode better damped (%g vs %g)", m[1][least[1]].damping,
        m[0][least[0]].damping);

  /* tau = 0: the delayed solver returns exactly the undelayed upper-half-plane modes; a tiny
   * delay moves them by O(tau). */
  for (int pi = 0; pi < 2; pi++) {
    vsm_dde_root r[9];
    size_t n = 0, j = 0;
    double alpha;
    CHECK(vsm_dde_roots(dim[pi], A0[pi], A1[pi], 0.0, 0, 1, r, 9, &n, &alpha) == VSM_OK,
          "tau 0 roots");
    for (size_t k = 0; k < cnt[pi]; k++) {
      if (m[pi][k].im < 0.0)
        continue;
      CHECK(j < n, "tau 0: root %zu present", j);
      if (j < n) {
        CHECK_NEAR(r[j].mode.re, m[pi][k].re, 1e-12, "tau 0 root re");
        CHECK_NEAR(r[j].mode.im, m[pi][k].im, 1e-12, "tau 0 root im");
      }
      j++;
    }
    CHECK(n == j, "tau 0: %zu roots for %zu modes", n, j);
    CHECK_NEAR(alpha, m[pi][0].re, 1e-12, "tau 0: alpha = rightmost mode");
    CHECK(vsm_dde_roots(dim[pi], A0[pi], A1[pi], 1e-6, 0, 1, r, 9, &n, &alpha) == VSM_OK,
          "tiny-delay roots");
    CHECK_NEAR(alpha, m[pi][0].re, 1e-4, "tau 1e-6: alpha close to undelayed");
    CHECK_NEAR(r[0].mode.im, fabs(m[pi][0].im), 1e-4, "tau 1e-6: rightmost im close");
  }

  /* Delayed roots at tau = 0.3 s: collocation vs Newton, and the characteristic equation */
  for (int pi = 0; pi < 2; pi++) {
    vsm_dde_root r[6];
    size_t n = 0, d = dim[pi];
    CHECK(vsm_dde_roots(d, A0[pi], A1[pi], 0.3, 0, 1, r, 6, &n, NULL) == VSM_OK, "tau .3");
    CHECK(n == 6, "6 roots (%zu)", n);
    for (size_t k = 0; k < n; k++) {
      CHECK(r[k].polished == 1, "root %zu polished", k);
      CHECK(hypot(r[k].mode.re - r[k].coll_re, r[k].mode.im - r[k].coll_im) < 1e-10,
            "collocation root %zu within 1e-10 of Newton", k);
      double re = r[k].mode.re, im = r[k].mode.im, step;
      CHECK(vsm_dde_newton(d, A0[pi], A1[pi], 0.3, &re, &im, &step) == VSM_OK, "re-polish");
      CHECK(hypot(re - r[k].mode.re, im - r[k].mode.im) < 1e-12, "Newton fixed point");
    }
  }

  /* Critical delay. Natural: an independent sweep of the 3x3 characteristic determinant
   * det(-w^2 M + i w D + L_d - Kc_off e^{-i phi}) over (w, phi) gave its first imaginary-axis
   * crossing at w = 2.5359132859, tau = phi / w = 0.5216861163; check it here via the
   * determinant itself at the reported point and via alpha on both sides. */
  vsm_critical_delay cd;
  CHECK(vsm_dde_critical_delay(dim[0], A0[0], A1[0], 2.0, 0, 0, &cd) == VSM_OK, "crit nat");
  CHECK(cd.found == 1, "natural: critical delay below 2 s");
  CHECK_NEAR(cd.tau, 0.5216861163, 2e-7, "natural critical delay (independent sweep)");
  CHECK_NEAR(cd.omega, 2.5359132859, 1e-6, "natural crossing frequency (independent sweep)");
  {
    double complex Q[3][3];
    const double M[3] = {2.0, 3.0, 2.5};
    double complex e = cexp(-I * cd.omega * cd.tau);
    for (int i = 0; i < 3; i++)
      for (int j = 0; j < 3; j++) {
        /* rows of A1 / A0 are scaled by 1/M_i: undo it */
        double kc = A1[0][(3 + i) * 6 + j] * M[i];
        Q[i][j] = i == j ? -cd.omega * cd.omega * M[i] + I * cd.omega * 3.0 -
                               A0[0][(3 + i) * 6 + i] * M[i]
                         : -kc * e;
      }
    double complex det = Q[0][0] * (Q[1][1] * Q[2][2] - Q[1][2] * Q[2][1]) -
                         Q[0][1] * (Q[1][0] * Q[2][2] - Q[1][2] * Q[2][0]) +
                         Q[0][2] * (Q[1][0] * Q[2][1] - Q[1][1] * Q[2][0]);
    CHECK(cabs(det) < 1e-5, "|det| at the crossing: %g", cabs(det));
  }
  CHECK(alpha_at(dim[0], A0[0], A1[0], cd.tau - 1e-4) < 0.0, "natural: stable just below");
  CHECK(alpha_at(dim[0], A0[0], A1[0], cd.tau + 1e-4) > 0.0, "natural: unstable just above");
  printf("paper natural: critical delay %.10f s, omega %.10f rad/s (%d evaluations)\n", cd.tau,
         cd.omega, cd.evaluations);
  CHECK(vsm_dde_critical_delay(dim[1], A0[1], A1[1], 2.0, 0, 100, &cd) == VSM_OK, "crit PI");
  CHECK(cd.found == 0, "PI: no critical delay up to 2 s (found %d at %g)", cd.found, cd.tau);
  CHECK(cd.alpha_end < 0.0 && cd.alpha_end > -1.0, "PI: alpha(2) %g", cd.alpha_end);
  CHECK_NEAR(cd.alpha_end, alpha_at(dim[1], A0[1], A1[1], 2.0), 1e-13, "alpha_end");
}

/* Scalar DDEs with closed-form roots and crossings. */
static void test_scalar(void) {
  /* x' = -x(t - 1): the roots are W_k(-1) (Lambert W);
   * W_0(-1) = -0.31813150520476413 + 1.3372357014306895i */
  double A0 = 0.0, A1 = -1.0;
  vsm_dde_root r[4];
  size_t n = 0;
  double alpha;
  CHECK(vsm_dde_roots(1, &A0, &A1, 1.0, 0, 1, r, 4, &n, &alpha) == VSM_OK, "scalar roots");
  CHECK(n == 4, "4 roots (%zu)", n);
  CHECK_NEAR(r[0].mode.re, -0.31813150520476413, 1e-13, "W0(-1) re");
  CHECK_NEAR(r[0].mode.im, 1.3372357014306895, 1e-13, "W0(-1) im");
  CHECK_NEAR(alpha, -0.31813150520476413, 1e-13, "alpha = Re W0(-1)");
  for (size_t k = 0; k < n; k++) {
    double complex s = r[k].mode.re + I * r[k].mode.im;
    CHECK(r[k].polished, "scalar root %zu polished", k);
    CHECK(cabs(s + cexp(-s)) < 1e-12 * (1.0 + cabs(s)), "s + e^{-s} = 0 for root %zu", k);
    CHECK(hypot(r[k].mode.re - r[k].coll_re, r[k].mode.im - r[k].coll_im) < 1e-9,
          "collocation root %zu vs Newton: %g", k,
          hypot(r[k].mode.re - r[k].coll_re, r[k].mode.im - r[k].coll_im));
    if (k > 0)
      CHECK(r[k].mode.re <= r[k - 1].mode.re, "sorted");
  }
  /* W_{-1}(-1) = W_0(-1) conjugate is excluded (im >= 0), next is W_1(-1) */
  CHECK_NEAR(r[1].mode.re, -2.0622777295982, 1e-10, "W1(-1) re");
  CHECK_NEAR(r[1].mode.im, 7.5886311784725, 1e-10, "W1(-1) im");

  /* x' = -a x(t - tau): tau* = pi / (2a), omega = a */
  const double a = 1.3;
  A1 = -a;
  vsm_critical_delay cd;
  CHECK(vsm_dde_critical_delay(1, &A0, &A1, 3.0, 0, 0, &cd) == VSM_OK, "scalar crit");
  CHECK(cd.found, "scalar crossing found");
  CHECK_NEAR(cd.tau, M_PI / (2 * a), 2e-7, "tau* = pi/(2a)");
  CHECK_NEAR(cd.omega, a, 1e-6, "omega = a");
  CHECK_NEAR(cd.alpha0, -a, 1e-14, "alpha(0) = -a");
  CHECK(alpha_at(1, &A0, &A1, 0.95 * M_PI / (2 * a)) < 0.0, "stable before tau*");
  CHECK(alpha_at(1, &A0, &A1, 1.05 * M_PI / (2 * a)) > 0.0, "unstable after tau*");
  /* the bracket from a single grid interval (bisection alone) */
  CHECK(vsm_dde_critical_delay(1, &A0, &A1, 3.0, 0, 1, &cd) == VSM_OK && cd.found, "grid 1");
  CHECK_NEAR(cd.tau, M_PI / (2 * a), 2e-7, "grid 1: tau*");

  /* x' = -b x - a x(t - tau), a > b > 0: omega = sqrt(a^2 - b^2), tau* = acos(-b/a) / omega */
  const double b = 1.0, a2 = 2.0, w = sqrt(a2 * a2 - b * b), ts = acos(-b / a2) / w;
  A0 = -b;
  A1 = -a2;
  CHECK(vsm_dde_critical_delay(1, &A0, &A1, 2.0, 0, 0, &cd) == VSM_OK && cd.found, "b,a crit");
  CHECK_NEAR(cd.tau, ts, 2e-7, "tau* = acos(-b/a)/sqrt(a^2-b^2)");
  CHECK_NEAR(cd.omega, w, 1e-6, "omega = sqrt(a^2 - b^2)");
  CHECK(alpha_at(1, &A0, &A1, ts - 1e-3) < 0.0, "stable before");
  CHECK(alpha_at(1, &A0, &A1, ts + 1e-3) > 0.0, "unstable after");
  printf("scalar: tau* %.10f (analytic %.10f), omega %.10f (analytic %.10f)\n", cd.tau, ts,
         cd.omega, w);

  /* b > a: stable for every delay; a > 0 undelayed-unstable: critical delay 0 */
  A0 = -2.0;
  A1 = -1.0;
  CHECK(vsm_dde_critical_delay(1, &A0, &A1, 5.0, 0, 0, &cd) == VSM_OK, "delay-independent");
  CHECK(cd.found == 0 && cd.alpha_end < 0.0, "no crossing when b > a");
  A0 = 0.5;
  A1 = -0.1;
  CHECK(vsm_dde_critical_delay(1, &A0, &A1, 5.0, 0, 0, &cd) == VSM_OK, "unstable at 0");
  CHECK(cd.found == 1 && cd.tau == 0.0 && cd.alpha0 > 0.0, "unstable without delay: tau 0");
}

/* x'' + c1 x' + c0 x + c x(t - tau) = 0 with two crossing frequencies: a narrow instability
 * window (tau+_0, tau-_0) (Cooke & Grossman). With a coarse grid whose points all miss it, only
 * the local-maximum search can find it. */
static void test_window(void) {
  const double c1 = 0.5174, c0 = 1.0, c = 0.5;
  double A0[4] = {0, 1, -c0, -c1}, A1[4] = {0, 0, -c, 0};
  double B = 2 * c0 - c1 * c1, disc = B * B - 4 * (c0 * c0 - c * c);
  double wp = sqrt((B + sqrt(disc)) / 2), wm = sqrt((B - sqrt(disc)) / 2);
  double tp = phase_delay(-(c0 - wp * wp + I * c1 * wp) / c, wp);
  double tm = phase_delay(-(c0 - wm * wm + I * c1 * wm) / c, wm);
  CHECK(tp < tm && tm - tp < 0.15, "window (%g, %g)", tp, tm);
  CHECK(alpha_at(2, A0, A1, 0.5 * (tp + tm)) > 0.0, "unstable inside the window");
  CHECK(alpha_at(2, A0, A1, tm + 0.1) < 0.0, "stable again after it");
  vsm_critical_delay cd;
  CHECK(vsm_dde_critical_delay(2, A0, A1, 4.0, 0, 0, &cd) == VSM_OK && cd.found, "fine grid");
  CHECK_NEAR(cd.tau, tp, 2e-7, "window start (fine grid)");
  CHECK_NEAR(cd.omega, wp, 1e-6, "window frequency");
  /* grid points 1.1, 2.2, 3.3, 4.4 all stable */
  CHECK(alpha_at(2, A0, A1, 2.2) < 0.0 && alpha_at(2, A0, A1, 1.1) < 0.0, "coarse grid misses");
  CHECK(vsm_dde_critical_delay(2, A0, A1, 4.4, 0, 4, &cd) == VSM_OK && cd.found,
        "coarse grid: local maximum search");
  CHECK_NEAR(cd.tau, tp, 2e-7, "window start (coarse grid)");
}

/* Participation factors: a 2x2 closed form (p = (lambda1 - d) / (lambda1 - lambda2) of state
 * 1 in mode 1), a triangular matrix (each mode on its own state), sums of 1 and conjugate
 * pairs alike on the paper case. */
static void test_participation(void) {
  const double A[4] = {-1.0, 2.0, 0.5, -3.0}, l1 = -2.0 + sqrt(2.0), l2 = -2.0 - sqrt(2.0);
  vsm_mode m[2];
  size_t cnt;
  double pf[4];
  CHECK(vsm_analysis_modes(2, A, m, &cnt, NULL) == VSM_OK && cnt == 2, "2x2 modes");
  CHECK(vsm_analysis_participation(2, A, m, 2, pf) == VSM_OK, "2x2 participation");
  const double p11 = (l1 + 3.0) / (l1 - l2);
  CHECK_NEAR(m[0].re, l1, 1e-14, "2x2 lambda1");
  CHECK_NEAR(pf[0], p11, 1e-13, "2x2: state 1 in mode 1");
  CHECK_NEAR(pf[1], 1.0 - p11, 1e-13, "2x2: state 2 in mode 1");
  CHECK_NEAR(pf[2], 1.0 - p11, 1e-13, "2x2: state 1 in mode 2");
  const double T[9] = {-1, 3, 0.5, 0, -2, 4, 0, 0, -5};
  vsm_mode mt[3];
  double pt[9];
  CHECK(vsm_analysis_modes(3, T, mt, &cnt, NULL) == VSM_OK && cnt == 3, "triangular modes");
  CHECK(vsm_analysis_participation(3, T, mt, 3, pt) == VSM_OK, "triangular participation");
  for (int k = 0; k < 3; k++) /* mode k (sorted: -1, -2, -5) sits on state k alone */
    for (int st = 0; st < 3; st++)
      CHECK_NEAR(pt[k * 3 + st], k == st ? 1.0 : 0.0, 1e-14, "triangular: own state");
  double A0[81], A1[81], S[81], p9[81];
  size_t dim;
  vsm_mode mp[9];
  paper_system(1, A0, A1, &dim);
  sum_matrix(dim, A0, A1, S);
  CHECK(vsm_analysis_modes(dim, S, mp, &cnt, NULL) == VSM_OK, "paper modes");
  CHECK(vsm_analysis_participation(dim, S, mp, cnt, p9) == VSM_OK, "paper participation");
  for (size_t k = 0; k < cnt; k++) {
    double sum = 0.0;
    for (size_t st = 0; st < dim; st++)
      sum += p9[k * dim + st];
    CHECK_NEAR(sum, 1.0, 1e-12, "participation sums to 1");
    if (k > 0 && mp[k].im < 0.0)
      for (size_t st = 0; st < dim; st++)
        CHECK_NEAR(p9[k * dim + st], p9[(k - 1) * dim + st], 1e-12, "conjugates alike");
  }
  CHECK(vsm_analysis_participation(2, A, m, 3, pf) == VSM_EINVAL, "more modes than states");
}

static void test_invalid(void) {
  double M[2] = {1, 1}, D[2] = {1, 1}, K[4] = {0, 1, 1, 0}, th[2] = {0, 0}, A0[36], A1[36];
  vsm_node_params p[2];
  set_params(p, 2, M, D, NULL, NULL, VSM_CTRL_NONE);
  p[1].ctrl = VSM_CTRL_PI_WASHOUT;
  /* a node's own controller (issue 11): z only where it is pi_washout */
  CHECK(vsm_analysis_dim(2, p) == 5, "mixed controllers: theta0 theta1 omega0 omega1 z1");
  CHECK(vsm_analysis_linearise(2, p, K, th, A0, A1) == VSM_OK, "mixed controllers linearise");
  CHECK(A0[4 * 5 + 3] == 1.0 && A0[4 * 5 + 4] == -1.0 && A0[4 * 5 + 2] == 0.0,
        "z1' = omega1 - z1 / tau");
  p[1].law = VSM_N_LAWS;
  CHECK(vsm_analysis_dim(2, p) == 0, "unknown law");
  CHECK(vsm_analysis_linearise(2, p, K, th, A0, A1) == VSM_EINVAL, "unknown law: EINVAL");
  p[1].law = VSM_LAW_VSM;
  p[1].ctrl = (vsm_controller)7;
  CHECK(vsm_analysis_dim(2, p) == 0, "unknown controller");
  set_params(p, 2, M, D, NULL, NULL, VSM_CTRL_PI_WASHOUT);
  CHECK(vsm_analysis_dim(2, p) == 6, "PI dim");
  p[0].tau = 0.0;
  CHECK(vsm_analysis_linearise(2, p, K, th, A0, A1) == VSM_EINVAL, "tau 0: EINVAL");
  set_params(p, 2, M, D, NULL, NULL, VSM_CTRL_NONE);
  p[0].M = 0.0;
  CHECK(vsm_analysis_linearise(2, p, K, th, A0, A1) == VSM_EINVAL, "M 0: EINVAL");
  p[0].M = 1.0;
  double Ka[4] = {0, 1, 2, 0};
  CHECK(vsm_analysis_linearise(2, p, Ka, th, A0, A1) == VSM_EINVAL, "asymmetric K");
  CHECK(vsm_analysis_linearise(2, p, K, th, A0, A1) == VSM_OK, "valid");
  vsm_critical_delay cd;
  CHECK(vsm_dde_critical_delay(4, A0, A1, 0.0, 0, 0, &cd) == VSM_EINVAL, "tau_max 0");
  size_t n;
  CHECK(vsm_dde_roots(4, A0, A1, -1.0, 0, 1, NULL, 0, &n, NULL) == VSM_EINVAL, "tau < 0");
  CHECK(vsm_dde_roots(4, A0, A1, 1.0, 3, 1, NULL, 0, &n, NULL) == VSM_EINVAL, "cheb 3");
  vsm_mode md = vsm_mode_of(0.0, 0.0);
  CHECK(isnan(md.damping), "zero eigenvalue: damping NaN");
  md = vsm_mode_of(0.5, 0.0);
  CHECK(md.damping == -1.0, "real positive: zeta = -1");
  /* least damped without oscillatory modes: largest real part */
  vsm_mode ms[3] = {vsm_mode_of(-3, 0), vsm_mode_of(-1, 0), vsm_mode_of(-2, 0)};
  CHECK(vsm_least_damped(ms, 3) == 1, "no oscillatory mode: rightmost");
}

int main(void) {
  test_two_node();
  test_paper();
  test_scalar();
  test_window();
  test_participation();
  test_invalid();
  return vsm_test_done();
}
