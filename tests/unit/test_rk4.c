/* test_rk4: the two-round RK4 (vsm_rk4) and the central network stepper (vsm_network).
 *   (a) an isolated node without controller is the linear ODE M w' + D w = P with a closed-form
 *       solution: error at dt = 1e-3 < 1e-10, and error ratio ~16 per halving of dt;
 *   (b) the paper's 3-node network (both controllers) with a balanced power step at t = 3:
 *       convergence order ~4 against a dt = 1e-4 reference, the dt = 1e-3 run within 1e-6 of it
 *       over t in [0, 20], the equilibrium held exactly before the step, and the linear
 *       invariant of the network (below) conserved to rounding;
 *   (c) a textbook RK4 on the full state vector written here from the model equations agrees
 *       with vsm_network to 1e-12 (also with a time-varying omega_ref), so the two-round split
 *       is central RK4.
 *
 * Linear invariant. Summing M_i w_i' = P_i - D_i w_i - S_i + u_i over the nodes, the coupling
 * cancels (K symmetric, sin odd). Without controller d/dt sum M w = sum P - sum D w, so
 *   I = sum_i (M_i w_i + D_i theta_i) - t sum_i P_i
 * is constant. With PI + washout, Ki z = Ki tau (w - z') turns the integral term into
 * derivatives too, and
 *   I = sum_i (M_i w_i + (D_i + Kp_i + Ki_i tau_i) theta_i - Ki_i tau_i z_i) - t sum_i P_i
 * is constant. RK4 conserves linear invariants exactly, so I drifts only by rounding.
 * (Note sum_i M_i w_i itself is NOT conserved here: with uniform D but unequal M it obeys
 * d/dt sum M w = -D sum w, not a closed ODE; only D_i/M_i uniform would make it one.) */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_equilibrium.h"
#include "vsm_model.h"
#include "vsm_network.h"
#include "vsm_rk4.h"
#include "vsm_status.h"
#include "vsm_test.h"

/* ---------------------------------------------------------------- (a) isolated linear node */

static void single_node(double M, double D, double P, double h, long steps, double *theta,
                        double *omega) {
  const vsm_node_params p = {.M = M, .D = D, .ctrl = VSM_CTRL_NONE};
  const double wref[3] = {0.0, 0.0, 0.0};
  vsm_node_state y = {0.0, 0.0, 0.0, 0.0};
  for (long k = 0; k < steps; k++) {
    vsm_rk4_work w;
    vsm_stage_angles ang;
    vsm_rk4_round_a(&p, &y, P, 0.0, 0.0, wref, h, &w, &ang);
    vsm_rk4_round_b(&p, &y, P, 0.0, 0.0, wref, h, &w, &y);
  }
  *theta = y.theta;
  *omega = y.omega;
}

static double single_node_error(double h, double T) {
  const double M = 2.0, D = 3.0, P = 0.6;
  double th, w;
  single_node(M, D, P, h, lround(T / h), &th, &w);
  const double e = exp(-D * T / M);
  const double w_ex = P / D * (1.0 - e);
  const double th_ex = P / D * (T - M / D * (1.0 - e));
  return fmax(fabs(th - th_ex), fabs(w - w_ex));
}

static void test_single_node(void) {
  const double T = 4.0;
  double e3 = single_node_error(1e-3, T);
  printf("(a) isolated node: error at dt=1e-3: %.3g\n", e3);
  CHECK(e3 < 1e-10, "isolated node error at dt=1e-3: %g", e3);
  double e[3], h[3] = {0.1, 0.05, 0.025};
  for (int i = 0; i < 3; i++)
    e[i] = single_node_error(h[i], T);
  for (int i = 0; i < 2; i++) {
    double r = e[i] / e[i + 1];
    printf("(a) isolated node: err(%.3g) = %.3e, err(%.3g) = %.3e, ratio %.3f\n", h[i], e[i],
           h[i + 1], e[i + 1], r);
    CHECK(e[i + 1] > 1e-13, "error %g above rounding", e[i + 1]);
    CHECK(r > 12.0 && r < 20.0, "isolated node convergence ratio %g (dt %g)", r, h[i]);
  }
}

/* ---------------------------------------------------------------- the paper's 3-node case */

enum { N = 3 };
static const double pM[N] = {2.0, 3.0, 2.5}, pD[N] = {3.0, 3.0, 3.0};
static const double pKp[N] = {8.0, 4.0, 3.0}, pKi[N] = {4.0, 2.0, 1.0}, pTau[N] = {1.0, 1.0, 1.0};
static const double pP0[N] = {0.6, -0.3, -0.3};
static const double pK = 8.0;
static const size_t nb_off[N + 1] = {0, 2, 4, 6}, nb_idx[6] = {1, 2, 0, 2, 0, 1};
static const double nb_K[6] = {8, 8, 8, 8, 8, 8};
static const double T_STEP = 3.0, DP = 2.0;
static double th_eq[N];

static void paper_params(vsm_controller ctrl, vsm_node_params *p) {
  for (int i = 0; i < N; i++)
    p[i] = (vsm_node_params){.M = pM[i], .D = pD[i], .Kp = pKp[i], .Ki = pKi[i],
                             .tau = pTau[i], .ctrl = ctrl};
}

/* The invariant of the file comment (without the t sum P term). */
static double invariant(vsm_controller ctrl, const vsm_node_state *y) {
  double s = 0.0;
  for (int i = 0; i < N; i++) {
    if (ctrl == VSM_CTRL_PI_WASHOUT)
      s += pM[i] * y[i].omega + (pD[i] + pKp[i] + pKi[i] * pTau[i]) * y[i].theta -
           pKi[i] * pTau[i] * y[i].z;
    else
      s += pM[i] * y[i].omega + pD[i] * y[i].theta;
  }
  return s;
}

typedef struct {
  double pre_omega, pre_theta; /* max deviation from the equilibrium before the step */
  double inv_drift;            /* max |I(t) - I(0)| */
  double max_coi_momentum;     /* max |sum M w| (reported only) */
} run_diag;

/* Run vsm_network from the equilibrium, the step applied before step index round(3/h),
 * storing the state every `stride` steps into out[(m*N + i)] for m = 0..T/(h*stride). */
static void run_network(vsm_controller ctrl, double h, double T, long stride,
                        vsm_node_state *out, run_diag *dg) {
  vsm_node_params p[N];
  paper_params(ctrl, p);
  vsm_node_state y0[N];
  for (int i = 0; i < N; i++)
    y0[i] = (vsm_node_state){th_eq[i], 0.0, 0.0, 0.0};
  vsm_network net;
  if (vsm_network_init(&net, N, h, p, nb_off, nb_idx, nb_K, y0, pP0) != VSM_OK) {
    CHECK(0, "vsm_network_init failed");
    return;
  }
  const double wref[3] = {0.0, 0.0, 0.0};
  const long steps = lround(T / h), kstep = lround(T_STEP / h);
  const double I0 = invariant(ctrl, net.y);
  double sumP_t = 0.0; /* integral of sum P dt */
  run_diag d = {0, 0, 0, 0};
  memcpy(&out[0], net.y, N * sizeof *net.y);
  for (long k = 0; k < steps; k++) {
    if (k == kstep) {
      double delta[N];
      vsm_disturbance_delta(N, 0, DP, 1, delta);
      for (int i = 0; i < N; i++)
        net.P[i] += delta[i];
    }
    double sp = 0.0;
    for (int i = 0; i < N; i++)
      sp += net.P[i];
    vsm_network_step(&net, wref);
    sumP_t += sp * h;
    if (k + 1 <= kstep)
      for (int i = 0; i < N; i++) {
        d.pre_omega = fmax(d.pre_omega, fabs(net.y[i].omega));
        d.pre_theta = fmax(d.pre_theta, fabs(net.y[i].theta - th_eq[i]));
      }
    d.inv_drift = fmax(d.inv_drift, fabs(invariant(ctrl, net.y) - sumP_t - I0));
    double mom = 0.0;
    for (int i = 0; i < N; i++)
      mom += pM[i] * net.y[i].omega;
    d.max_coi_momentum = fmax(d.max_coi_momentum, fabs(mom));
    if ((k + 1) % stride == 0)
      memcpy(&out[((k + 1) / stride) * N], net.y, N * sizeof *net.y);
  }
  vsm_network_free(&net);
  if (dg)
    *dg = d;
}

/* max over samples and nodes of |a - b| in theta, omega and z */
static double max_diff(const vsm_node_state *a, const vsm_node_state *b, size_t count) {
  double e = 0.0;
  for (size_t k = 0; k < count; k++) {
    e = fmax(e, fabs(a[k].theta - b[k].theta));
    e = fmax(e, fabs(a[k].omega - b[k].omega));
    e = fmax(e, fabs(a[k].z - b[k].z));
  }
  return e;
}

static const char *cname(vsm_controller c) { return c == VSM_CTRL_NONE ? "none" : "pi_washout"; }

static void test_network_convergence(vsm_controller ctrl) {
  /* order: T = 6, samples every 0.04 s (on the grid of every dt used) */
  const double T = 6.0, hs[3] = {0.04, 0.02, 0.01}, href = 1e-4;
  const size_t ns = (size_t)lround(T / 0.04) + 1;
  vsm_node_state *ref = malloc(ns * N * sizeof *ref), *sol = malloc(ns * N * sizeof *sol);
  if (!ref || !sol) {
    CHECK(0, "malloc");
    free(ref);
    free(sol);
    return;
  }
  run_network(ctrl, href, T, lround(0.04 / href), ref, NULL);
  double e[3];
  for (int j = 0; j < 3; j++) {
    run_network(ctrl, hs[j], T, lround(0.04 / hs[j]), sol, NULL);
    e[j] = max_diff(sol, ref, ns * N);
  }
  for (int j = 0; j < 2; j++) {
    double r = e[j] / e[j + 1];
    printf("(b) %s: err(%.3g) = %.3e, err(%.3g) = %.3e, ratio %.3f\n", cname(ctrl), hs[j], e[j],
           hs[j + 1], e[j + 1], r);
    CHECK(e[j + 1] > 1e-11, "error %g well above the reference's", e[j + 1]);
    CHECK(r > 12.0 && r < 20.0, "%s: network convergence ratio %g (dt %g)", cname(ctrl), r, hs[j]);
  }
  free(ref);
  free(sol);

  /* accuracy: dt = 1e-3 vs dt = 1e-4 over [0, 20], every 0.01 s */
  const double T2 = 20.0;
  const size_t ns2 = (size_t)lround(T2 / 0.01) + 1;
  ref = malloc(ns2 * N * sizeof *ref);
  sol = malloc(ns2 * N * sizeof *sol);
  if (!ref || !sol) {
    CHECK(0, "malloc");
    free(ref);
    free(sol);
    return;
  }
  run_diag dref, dsol;
  run_network(ctrl, href, T2, 100, ref, &dref);
  run_network(ctrl, 1e-3, T2, 10, sol, &dsol);
  double err = max_diff(sol, ref, ns2 * N);
  /* the transient is real: the step moves omega by a visible amount */
  double wpeak = 0.0;
  for (size_t k = 0; k < ns2 * N; k++)
    wpeak = fmax(wpeak, fabs(ref[k].omega));
  printf("(b) %s: dt=1e-3 vs 1e-4 over [0,20]: max err %.3e (peak |omega| %.4f)\n", cname(ctrl),
         err, wpeak);
  printf("(b) %s: before the step max|omega| %.3g, max|theta-theta_eq| %.3g; invariant drift "
         "%.3g (dt=1e-3), %.3g (dt=1e-4); max|sum M w| %.3g (not conserved)\n",
         cname(ctrl), dsol.pre_omega, dsol.pre_theta, dsol.inv_drift, dref.inv_drift,
         dsol.max_coi_momentum);
  CHECK(err < 1e-6, "%s: dt=1e-3 within 1e-6 of dt=1e-4: %g", cname(ctrl), err);
  CHECK(wpeak > 0.01, "%s: transient visible: peak %g", cname(ctrl), wpeak);
  CHECK(dsol.pre_omega < 1e-12, "%s: at rest before the step: |omega| %g", cname(ctrl),
        dsol.pre_omega);
  CHECK(dsol.pre_theta < 1e-12, "%s: at the equilibrium before the step: %g", cname(ctrl),
        dsol.pre_theta);
  CHECK(dsol.inv_drift < 1e-10, "%s: linear invariant drift %g (dt 1e-3)", cname(ctrl),
        dsol.inv_drift);
  CHECK(dref.inv_drift < 1e-10, "%s: linear invariant drift %g (dt 1e-4)", cname(ctrl),
        dref.inv_drift);
  free(ref);
  free(sol);
}

/* ---------------------------------------------------------------- (c) textbook central RK4 */

/* Y = [theta_0, omega_0, z_0, theta_1, ...]; f written from the model equations, dense K. */
static void central_f(vsm_controller ctrl, const double *P, double wref, const double *Y,
                      double *F) {
  for (int i = 0; i < N; i++) {
    double th = Y[3 * i], w = Y[3 * i + 1], z = Y[3 * i + 2];
    double S = 0.0;
    for (int j = 0; j < N; j++)
      if (j != i)
        S += pK * sin(th - Y[3 * j]);
    double u = ctrl == VSM_CTRL_PI_WASHOUT ? -pKp[i] * (w - wref) - pKi[i] * z : 0.0;
    F[3 * i] = w;
    F[3 * i + 1] = (P[i] - pD[i] * w - S + u) / pM[i];
    F[3 * i + 2] = ctrl == VSM_CTRL_PI_WASHOUT ? (w - wref) - z / pTau[i] : 0.0;
  }
}

/* A time-varying frequency reference, to check which stage sees which reference (the textbook
 * non-autonomous RK4 evaluates at t, t + h/2, t + h/2, t + h). */
static double ref_signal(double t) { return 0.02 * sin(1.3 * t); }

static void test_central_equivalence(vsm_controller ctrl, double h, int with_ref) {
  enum { L = 3 * N };
  const double T = 20.0;
  const long steps = lround(T / h), kstep = lround(T_STEP / h);
  vsm_node_params p[N];
  paper_params(ctrl, p);
  vsm_node_state y0[N];
  double Y[L], P[N];
  for (int i = 0; i < N; i++) {
    y0[i] = (vsm_node_state){th_eq[i], 0.0, 0.0, 0.0};
    Y[3 * i] = th_eq[i];
    Y[3 * i + 1] = Y[3 * i + 2] = 0.0;
    P[i] = pP0[i];
  }
  vsm_network net;
  if (vsm_network_init(&net, N, h, p, nb_off, nb_idx, nb_K, y0, pP0) != VSM_OK) {
    CHECK(0, "vsm_network_init failed");
    return;
  }
  double maxd = 0.0, maxmove = 0.0;
  for (long k = 0; k < steps; k++) {
    const double tk = (double)k * h;
    const double wref[3] = {with_ref ? ref_signal(tk) : 0.0,
                            with_ref ? ref_signal(tk + 0.5 * h) : 0.0,
                            with_ref ? ref_signal(tk + h) : 0.0};
    if (k == kstep) {
      double delta[N];
      vsm_disturbance_delta(N, 0, DP, 1, delta);
      for (int i = 0; i < N; i++) {
        net.P[i] += delta[i];
        P[i] += delta[i];
      }
    }
    vsm_network_step(&net, wref);
    double k1[L], k2[L], k3[L], k4[L], t[L];
    central_f(ctrl, P, wref[0], Y, k1);
    for (int q = 0; q < L; q++)
      t[q] = Y[q] + 0.5 * h * k1[q];
    central_f(ctrl, P, wref[1], t, k2);
    for (int q = 0; q < L; q++)
      t[q] = Y[q] + 0.5 * h * k2[q];
    central_f(ctrl, P, wref[1], t, k3);
    for (int q = 0; q < L; q++)
      t[q] = Y[q] + h * k3[q];
    central_f(ctrl, P, wref[2], t, k4);
    for (int q = 0; q < L; q++)
      Y[q] += h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]);
    for (int i = 0; i < N; i++) {
      maxd = fmax(maxd, fabs(net.y[i].theta - Y[3 * i]));
      maxd = fmax(maxd, fabs(net.y[i].omega - Y[3 * i + 1]));
      maxd = fmax(maxd, fabs(net.y[i].z - Y[3 * i + 2]));
      maxmove = fmax(maxmove, fabs(Y[3 * i + 1]));
    }
  }
  vsm_network_free(&net);
  printf("(c) %s dt=%g%s: vsm_network vs textbook RK4 max diff %.3e (peak |omega| %.4f)\n",
         cname(ctrl), h, with_ref ? " omega_ref(t)" : "", maxd, maxmove);
  CHECK(maxd < 1e-12, "%s dt=%g ref %d: two-round RK4 vs central RK4: %g", cname(ctrl), h,
        with_ref, maxd);
  CHECK(maxmove > 0.01, "transient visible: %g", maxmove);
}

/* One coarse step driven through the per-node vsm_rk4 API directly (as a node process does),
 * from a state with nonzero omega so the four stage angles are distinct: it matches the
 * textbook step, its stage angles are the textbook stage states' angles, and a naive split
 * (stage-3/4 angles extrapolated from omega_n) would differ by far more than the 1e-12 used
 * in (c), so that tolerance is discriminating. */
static void test_split_sensitivity(void) {
  const double h = 0.05;
  vsm_node_params p[N];
  paper_params(VSM_CTRL_NONE, p);
  double P[N];
  vsm_disturbance_delta(N, 0, DP, 1, P);
  for (int i = 0; i < N; i++)
    P[i] += pP0[i];
  /* one step from the pre-step equilibrium with the post-step powers, done two ways */
  vsm_node_state y[N], yw[N];
  vsm_stage_angles ang[N];
  vsm_rk4_work w[N];
  for (int i = 0; i < N; i++) {
    y[i] = (vsm_node_state){th_eq[i], 0.1 * (i + 1), 0.0, 0.0}; /* nonzero omega: stages differ */
    vsm_rk4_angles12(y[i].theta, y[i].omega, h, &ang[i]);
  }
  for (int i = 0; i < N; i++) {
    double S[2] = {0, 0};
    for (int s = 0; s < 2; s++)
      for (int j = 0; j < N; j++)
        if (j != i)
          S[s] += pK * sin(ang[i].a[s] - ang[j].a[s]);
    vsm_stage_angles mine;
    vsm_rk4_round_a(&p[i], &y[i], P[i], S[0], S[1], (double[3]){0, 0, 0}, h, &w[i], &mine);
    CHECK(mine.a[0] == ang[i].a[0] && mine.a[1] == ang[i].a[1], "round A keeps a1, a2");
    ang[i].a[2] = mine.a[2];
    ang[i].a[3] = mine.a[3];
  }
  for (int i = 0; i < N; i++) {
    double S[2] = {0, 0};
    for (int s = 0; s < 2; s++)
      for (int j = 0; j < N; j++)
        if (j != i)
          S[s] += pK * sin(ang[i].a[s + 2] - ang[j].a[s + 2]);
    vsm_rk4_round_b(&p[i], &y[i], P[i], S[0], S[1], (double[3]){0, 0, 0}, h, &w[i], &yw[i]);
  }
  /* the naive split: a3 = theta + h/2 omega_n (= a2), a4 = theta + h omega_n */
  vsm_node_state ynaive[N];
  for (int i = 0; i < N; i++) {
    double S[2] = {0, 0};
    for (int j = 0; j < N; j++)
      if (j != i) {
        S[0] += pK * sin(ang[i].a[1] - ang[j].a[1]);
        S[1] += pK * sin((y[i].theta + h * y[i].omega) - (y[j].theta + h * y[j].omega));
      }
    vsm_rk4_round_b(&p[i], &y[i], P[i], S[0], S[1], (double[3]){0, 0, 0}, h, &w[i], &ynaive[i]);
  }
  double Y[3 * N], k1[3 * N], k2[3 * N], k3[3 * N], k4[3 * N], t[3 * N];
  for (int i = 0; i < N; i++) {
    Y[3 * i] = y[i].theta;
    Y[3 * i + 1] = y[i].omega;
    Y[3 * i + 2] = 0.0;
  }
  central_f(VSM_CTRL_NONE, P, 0.0, Y, k1);
  for (int q = 0; q < 3 * N; q++)
    t[q] = Y[q] + 0.5 * h * k1[q];
  central_f(VSM_CTRL_NONE, P, 0.0, t, k2);
  for (int q = 0; q < 3 * N; q++)
    t[q] = Y[q] + 0.5 * h * k2[q];
  central_f(VSM_CTRL_NONE, P, 0.0, t, k3);
  for (int q = 0; q < 3 * N; q++)
    t[q] = Y[q] + h * k3[q];
  central_f(VSM_CTRL_NONE, P, 0.0, t, k4);
  double d = 0.0;
  for (int i = 0; i < N; i++) {
    double th = Y[3 * i] + h / 6.0 * (k1[3 * i] + 2 * k2[3 * i] + 2 * k3[3 * i] + k4[3 * i]);
    double om = Y[3 * i + 1] +
                h / 6.0 * (k1[3 * i + 1] + 2 * k2[3 * i + 1] + 2 * k3[3 * i + 1] + k4[3 * i + 1]);
    d = fmax(d, fmax(fabs(th - yw[i].theta), fabs(om - yw[i].omega)));
    /* stage angles equal the textbook stage states' angles */
    CHECK_NEAR(ang[i].a[2], Y[3 * i] + 0.5 * h * k2[3 * i], 1e-15, "a3 = theta + h/2 k2");
    CHECK_NEAR(ang[i].a[3], Y[3 * i] + h * k3[3 * i], 1e-15, "a4 = theta + h k3");
    /* and differ from the naive ones, so the previous checks are not vacuous */
    CHECK(fabs(ang[i].a[2] - ang[i].a[1]) > 1e-6, "a3 != a2 (%g)", ang[i].a[2] - ang[i].a[1]);
  }
  double dn = 0.0;
  for (int i = 0; i < N; i++)
    dn = fmax(dn, fabs(ynaive[i].omega - yw[i].omega));
  printf("(c) one step dt=0.05: rounds vs textbook %.3g; a naive split would differ by %.3g\n", d,
         dn);
  CHECK(d < 1e-14, "one coarse step: per-node rounds vs textbook RK4: %g", d);
  CHECK(dn > 1e-8, "naive split differs visibly: %g", dn);
}

int main(void) {
  test_single_node();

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

  test_network_convergence(VSM_CTRL_NONE);
  test_network_convergence(VSM_CTRL_PI_WASHOUT);
  test_central_equivalence(VSM_CTRL_NONE, 1e-3, 0);
  test_central_equivalence(VSM_CTRL_PI_WASHOUT, 1e-3, 0);
  test_central_equivalence(VSM_CTRL_NONE, 0.05, 0);
  test_central_equivalence(VSM_CTRL_PI_WASHOUT, 0.05, 0);
  test_central_equivalence(VSM_CTRL_PI_WASHOUT, 1e-3, 1);
  test_central_equivalence(VSM_CTRL_PI_WASHOUT, 0.05, 1);
  test_split_sensitivity();
  return vsm_test_done();
}
