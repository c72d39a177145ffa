/* test_equilibrium: the synchronous operating point (vsm_equilibrium_solve) against closed-form
 * answers, an inverse problem (angles chosen first, powers computed from them), and cases with
 * no synchronous state, including ones that pass the per-node capacity test but violate a cut
 * condition.
 *
 * Closed forms used:
 *  - 2 nodes, P = [p, -p], coupling K: p = K sin(theta1 - theta2), so d = theta1 - theta2 =
 *    asin(p/K), and the COI gauge M1 theta1 + M2 theta2 = 0 gives theta1 = M2/(M1+M2) d,
 *    theta2 = -M1/(M1+M2) d. Weighted Laplacian eigenvalues 0 and 2 K cos d.
 *  - 3 nodes all-to-all with coupling K and P = [p, -p/2, -p/2]: nodes 2 and 3 are symmetric,
 *    theta2 = theta3, so p = 2 K sin d with d = theta1 - theta2, and nodes 2, 3 then balance
 *    (-p/2 = K sin(-d) + K sin 0). Gauge: theta1 = (M2+M3)/Mt d, theta2 = theta3 = -M1/Mt d.
 *    Laplacian (edge weights c = K cos d on 1-2, 1-3 and K on 2-3): eigenvalues 0, 3c (vector
 *    (2,-1,-1)) and c + 2K (vector (0,1,-1)), so lambda2 = 3 K cos d. */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "vsm_equilibrium.h"
#include "vsm_network.h"
#include "vsm_status.h"
#include "vsm_test.h"

/* Independent residual max_i |P_i - sum_j K_ij sin(theta_i - theta_j)|. */
static double residual(size_t n, const double *P, const double *K, const double *th) {
  double r = 0.0;
  for (size_t i = 0; i < n; i++) {
    double s = 0.0;
    for (size_t j = 0; j < n; j++)
      s += K[i * n + j] * sin(th[i] - th[j]);
    r = fmax(r, fabs(P[i] - s));
  }
  return r;
}

static double gauge(size_t n, const double *M, const double *th) {
  double g = 0.0;
  for (size_t i = 0; i < n; i++)
    g += M[i] * th[i];
  return g;
}

static void add_edge(size_t n, double *K, size_t i, size_t j, double k) {
  K[i * n + j] = k;
  K[j * n + i] = k;
}

static void test_paper(void) {
  enum { N = 3 };
  const double M[N] = {2.0, 3.0, 2.5}, Mt = 7.5, Kc = 8.0;
  double K[N * N] = {0};
  for (size_t i = 0; i < N; i++)
    for (size_t j = 0; j < N; j++)
      K[i * N + j] = i == j ? 0.0 : Kc;

  /* before the disturbance */
  const double P[N] = {0.6, -0.3, -0.3};
  double th[N];
  vsm_equilibrium_info info;
  int rc = vsm_equilibrium_solve(N, M, P, K, 1e-12, th, &info);
  CHECK(rc == VSM_OK, "paper case: rc %d", rc);
  CHECK(info.residual < 1e-12, "paper: reported residual %g", info.residual);
  CHECK(residual(N, P, K, th) < 1e-12, "paper: residual %g", residual(N, P, K, th));
  CHECK(fabs(gauge(N, M, th)) < 1e-12, "paper: COI gauge %g", gauge(N, M, th));
  CHECK(info.node == -1, "paper: info.node %d", info.node);
  CHECK(info.iterations >= 1 && info.iterations < 100, "paper: %d iterations", info.iterations);
  double d = asin(0.6 / (2.0 * Kc));
  CHECK_NEAR(th[0] - th[1], d, 1e-12, "paper: theta1 - theta2 = asin(P1/2K)");
  CHECK_NEAR(th[1], th[2], 1e-12, "paper: theta2 = theta3");
  CHECK_NEAR(th[0], (M[1] + M[2]) / Mt * d, 1e-12, "paper: theta1");
  CHECK_NEAR(th[1], -M[0] / Mt * d, 1e-12, "paper: theta2");
  CHECK_NEAR(info.lambda2, 3.0 * Kc * cos(d), 1e-9, "paper: lambda2 = 3 K cos d");

  /* after the balanced step of +2 pu on node 1 */
  double P2[N], delta[N];
  vsm_disturbance_delta(N, 0, 2.0, 1, delta);
  for (int i = 0; i < N; i++)
    P2[i] = P[i] + delta[i];
  CHECK_NEAR(P2[0], 1.9333333333333333, 1e-15, "post-step P1");
  CHECK_NEAR(P2[1], -0.9666666666666667, 1e-15, "post-step P2");
  CHECK_NEAR(P2[2], -0.9666666666666667, 1e-15, "post-step P3");
  rc = vsm_equilibrium_solve(N, M, P2, K, 1e-12, th, &info);
  CHECK(rc == VSM_OK, "paper post-step: rc %d", rc);
  CHECK(residual(N, P2, K, th) < 1e-12, "post-step residual %g", residual(N, P2, K, th));
  CHECK(fabs(gauge(N, M, th)) < 1e-12, "post-step gauge %g", gauge(N, M, th));
  double d2 = asin(P2[0] / (2.0 * Kc)); /* asin(0.120833..) = 0.1211293... */
  printf("paper post-step: theta1 - theta2 = %.12f (closed form %.12f), lambda2 = %.9f\n",
         th[0] - th[1], d2, info.lambda2);
  CHECK_NEAR(th[0] - th[1], 0.121, 0.002, "post-step separation ~0.121 rad");
  CHECK_NEAR(th[0] - th[1], d2, 1e-12, "post-step separation = asin(P1/2K)");
  CHECK_NEAR(th[0] - th[1], 0.12112932400170685, 1e-12, "post-step separation (literal)");
  CHECK_NEAR(th[1], th[2], 1e-12, "post-step theta2 = theta3");
  CHECK_NEAR(th[0], (M[1] + M[2]) / Mt * d2, 1e-12, "post-step theta1");
  CHECK_NEAR(info.lambda2, 3.0 * Kc * cos(d2), 1e-9, "post-step lambda2");
}

static void test_two_node(void) {
  const double M[2] = {1.5, 4.0}, Kc = 2.0;
  const double K[4] = {0.0, Kc, Kc, 0.0};
  const double ps[3] = {1.2, -0.7, 1.9}; /* the last near capacity: d = asin(0.95) */
  for (int c = 0; c < 3; c++) {
    const double P[2] = {ps[c], -ps[c]};
    double th[2];
    vsm_equilibrium_info info;
    int rc = vsm_equilibrium_solve(2, M, P, K, 1e-12, th, &info);
    CHECK(rc == VSM_OK, "2-node P1=%g: rc %d", ps[c], rc);
    double d = asin(ps[c] / Kc);
    CHECK_NEAR(th[0] - th[1], d, 1e-11, "2-node: theta1 - theta2 = asin(P1/K)");
    CHECK_NEAR(th[0], M[1] / (M[0] + M[1]) * d, 1e-11, "2-node: theta1 = M2/(M1+M2) d");
    CHECK_NEAR(th[1], -M[0] / (M[0] + M[1]) * d, 1e-11, "2-node: theta2 = -M1/(M1+M2) d");
    CHECK_NEAR(info.lambda2, 2.0 * Kc * cos(d), 1e-9, "2-node: lambda2 = 2 K cos d");
  }
}

/* Inverse problem on a 5-ring with unequal couplings: pick angles with every edge difference
 * well inside (-pi/2, pi/2) and winding number 0, compute the powers, solve. (A 5-ring also has
 * stable twisted states of winding number +-1; the DC power-flow start selects winding 0, the
 * only one reachable continuously from theta = 0, which is the one expected here.) */
static void test_ring5(void) {
  enum { N = 5 };
  const double M[N] = {1.0, 2.0, 1.5, 3.0, 2.5};
  const double ke[N] = {2.0, 1.5, 3.0, 1.0, 2.5}; /* edge i -- (i+1) mod 5 */
  double K[N * N] = {0};
  for (size_t i = 0; i < N; i++)
    add_edge(N, K, i, (i + 1) % N, ke[i]);
  double truth[N] = {0.3, -0.1, 0.2, -0.25, 0.05}, P[N], th[N];
  for (size_t i = 0; i < N; i++) {
    P[i] = 0.0;
    for (size_t j = 0; j < N; j++)
      P[i] += K[i * N + j] * sin(truth[i] - truth[j]);
  }
  double g = gauge(N, M, truth), Mt = 0.0;
  for (size_t i = 0; i < N; i++)
    Mt += M[i];
  for (size_t i = 0; i < N; i++)
    truth[i] -= g / Mt; /* the same point in the COI gauge */
  vsm_equilibrium_info info;
  int rc = vsm_equilibrium_solve(N, M, P, K, 1e-12, th, &info);
  CHECK(rc == VSM_OK, "ring5: rc %d", rc);
  double err = 0.0;
  for (size_t i = 0; i < N; i++)
    err = fmax(err, fabs(th[i] - truth[i]));
  CHECK(err < 1e-10, "ring5: recovered angles, max err %g", err);
  CHECK(residual(N, P, K, th) < 1e-12, "ring5: residual %g", residual(N, P, K, th));
  CHECK(fabs(gauge(N, M, th)) < 1e-12, "ring5: gauge %g", gauge(N, M, th));
  CHECK(info.lambda2 > 0.1, "ring5: lambda2 %g", info.lambda2);
}

/* 4-ring (0-1-2-3-0, K = 1) with P = [p, p, -p, -p]. Flows f_ij = sin(theta_i - theta_j):
 * conservation gives f01 = a, f12 = a + p, f23 = a, f30 = a - p, and the loop condition
 * 2 asin(a) + asin(a + p) + asin(a - p) = 0 (odd, increasing in a) forces a = 0 for the stable
 * branch (all edge angles in (-pi/2, pi/2)). So for p <= 1 the solution is theta0 = theta1,
 * theta1 - theta2 = asin(p), theta2 = theta3. For p > 1 there is none on any branch:
 * f12 - f30 = 2p > 2 while both are sines (the cut {0,1}|{2,3} has two unit edges). */
static void test_ring4(void) {
  enum { N = 4 };
  const double M[N] = {1.0, 1.0, 2.0, 2.0};
  double K[N * N] = {0};
  for (size_t i = 0; i < N; i++)
    add_edge(N, K, i, (i + 1) % N, 1.0);
  const double p = 0.95;
  const double P[N] = {p, p, -p, -p};
  double th[N];
  vsm_equilibrium_info info;
  int rc = vsm_equilibrium_solve(N, M, P, K, 1e-12, th, &info);
  CHECK(rc == VSM_OK, "ring4 p=0.95: rc %d", rc);
  CHECK_NEAR(th[0] - th[1], 0.0, 1e-10, "ring4: theta0 = theta1");
  CHECK_NEAR(th[1] - th[2], asin(p), 1e-10, "ring4: theta1 - theta2 = asin(p)");
  CHECK_NEAR(th[2] - th[3], 0.0, 1e-10, "ring4: theta2 = theta3");
  CHECK(fabs(gauge(N, M, th)) < 1e-12, "ring4: gauge %g", gauge(N, M, th));

  /* p = 1.2: every |P_i| = 1.2 <= 2 = sum_j K_ij, yet infeasible (see above) */
  const double Pbad[N] = {1.2, 1.2, -1.2, -1.2};
  rc = vsm_equilibrium_solve(N, M, Pbad, K, 1e-12, th, &info);
  CHECK(rc == VSM_ENOSYNC, "ring4 p=1.2: rc %d (want ENOSYNC)", rc);
  CHECK(info.node == -1, "ring4 p=1.2: not the capacity test (node %d)", info.node);
}

static void test_infeasible(void) {
  vsm_equilibrium_info info;
  /* capacity: 2 nodes, |P| > K */
  {
    const double M[2] = {1.0, 1.0}, K[4] = {0, 2.0, 2.0, 0}, P[2] = {2.5, -2.5};
    double th[2];
    int rc = vsm_equilibrium_solve(2, M, P, K, 1e-12, th, &info);
    CHECK(rc == VSM_ENOSYNC, "2-node |P| > K: rc %d", rc);
    CHECK(info.node == 0, "2-node |P| > K: offending node %d", info.node);
    const double P2[2] = {-2.5, 2.5};
    rc = vsm_equilibrium_solve(2, M, P2, K, 1e-12, th, &info);
    CHECK(rc == VSM_ENOSYNC && info.node == 0, "2-node negative |P| > K: rc %d node %d", rc,
          info.node);
  }
  /* 4-node line 0-1-2-3, K = 1 per edge, P = [0.6, 0.6, -0.6, -0.6]. Each |P_i| is within its
   * node capacity (1, 2, 2, 1), but adding the equations of nodes 0 and 1 the internal edge
   * cancels: P0 + P1 = 1.2 = K12 sin(theta1 - theta2) <= 1. No solution. */
  {
    enum { N = 4 };
    const double M[N] = {1.0, 2.0, 3.0, 4.0};
    double K[N * N] = {0};
    add_edge(N, K, 0, 1, 1.0);
    add_edge(N, K, 1, 2, 1.0);
    add_edge(N, K, 2, 3, 1.0);
    const double P[N] = {0.6, 0.6, -0.6, -0.6};
    double th[N];
    int rc = vsm_equilibrium_solve(N, M, P, K, 1e-12, th, &info);
    CHECK(rc == VSM_ENOSYNC, "line cut 1.2 > 1: rc %d", rc);
    CHECK(info.node == -1, "line: passes the capacity test (node %d)", info.node);
    /* and with half the power it is feasible: edge 1-2 carries 0.9 */
    const double Pok[N] = {0.45, 0.45, -0.45, -0.45};
    rc = vsm_equilibrium_solve(N, M, Pok, K, 1e-12, th, &info);
    CHECK(rc == VSM_OK, "line 0.9 <= 1: rc %d", rc);
    CHECK_NEAR(th[0] - th[1], asin(0.45), 1e-10, "line: edge 0-1 angle");
    CHECK_NEAR(th[1] - th[2], asin(0.9), 1e-10, "line: edge 1-2 angle");
    CHECK_NEAR(th[2] - th[3], asin(0.45), 1e-10, "line: edge 2-3 angle");
  }
  /* unbalanced powers: sum P != 0 has no synchronous state in the rotating frame */
  {
    const double M[2] = {1.0, 1.0}, K[4] = {0, 2.0, 2.0, 0}, P[2] = {0.5, 0.1};
    double th[2];
    int rc = vsm_equilibrium_solve(2, M, P, K, 1e-12, th, &info);
    CHECK(rc == VSM_ENOSYNC || rc == VSM_EINVAL, "sum P != 0: rc %d", rc);
  }
}

/* Two islands {0,1} and {2,3}: no unique synchronous state, whatever the powers. */
static void test_disconnected(void) {
  enum { N = 4 };
  const double M[N] = {1.0, 1.0, 1.0, 1.0};
  double K[N * N] = {0};
  add_edge(N, K, 0, 1, 1.0);
  add_edge(N, K, 2, 3, 1.0);
  const double Ps[3][N] = {{0.3, -0.3, 0.2, -0.2}, /* balanced per island */
                           {0.3, 0.2, -0.2, -0.3}, /* island sums +-0.5 */
                           {0.0, 0.0, 0.0, 0.0}};  /* theta = 0 solves, but lambda2 = 0 */
  for (int c = 0; c < 3; c++) {
    double th[N];
    vsm_equilibrium_info info;
    int rc = vsm_equilibrium_solve(N, M, Ps[c], K, 1e-12, th, &info);
    CHECK(rc == VSM_ENOSYNC, "disconnected case %d: rc %d", c, rc);
  }
}

static void test_einval(void) {
  const double M[2] = {1.0, 1.0}, K[4] = {0, 2.0, 2.0, 0}, P[2] = {0.5, -0.5};
  double th[2];
  vsm_equilibrium_info info;
  CHECK(vsm_equilibrium_solve(1, M, P, K, 1e-12, th, &info) == VSM_EINVAL, "n = 1");
  CHECK(vsm_equilibrium_solve(0, M, P, K, 1e-12, th, &info) == VSM_EINVAL, "n = 0");
  CHECK(vsm_equilibrium_solve(2, M, P, K, 0.0, th, &info) == VSM_EINVAL, "tol = 0");
  CHECK(vsm_equilibrium_solve(2, M, P, K, -1e-9, th, &info) == VSM_EINVAL, "tol < 0");
  CHECK(vsm_equilibrium_solve(2, M, P, K, NAN, th, &info) == VSM_EINVAL, "tol = NaN");
  CHECK(vsm_equilibrium_solve(2, NULL, P, K, 1e-12, th, &info) == VSM_EINVAL, "M = NULL");
  CHECK(vsm_equilibrium_solve(2, M, P, K, 1e-12, NULL, &info) == VSM_EINVAL, "theta = NULL");
  /* info may be NULL */
  CHECK(vsm_equilibrium_solve(2, M, P, K, 1e-12, th, NULL) == VSM_OK, "info = NULL");
  CHECK_NEAR(th[0] - th[1], asin(0.25), 1e-11, "info = NULL still solves");
}

int main(void) {
  test_paper();
  test_two_node();
  test_ring5();
  test_ring4();
  test_infeasible();
  test_disconnected();
  test_einval();
  return vsm_test_done();
}
