/* test_model: the per-node swing model (vsm_model) against hand-computed values, its sign
 * conventions, and the steady states of the PI + washout controller:
 *   - an isolated node (S = 0) with a constant P settles where P - D w - Kp w - Ki z = 0 and
 *     z = tau w, i.e. w_ss = P / (D + Kp + Ki tau), z_ss = tau w_ss, u_ss = -(Kp + Ki tau) w_ss
 *     (u does NOT wash out here: the node has nothing to share its power with);
 *   - in a connected network with sum P = 0 the synchronous frequency is 0, so z -> 0 and
 *     u -> 0 (the washout property), checked on the paper's 3-node case after a power step;
 *   - vsm_csr_row, the row of a CSR entry, with empty rows first, between and last. */
#include <math.h>
#include <stddef.h>

#include "vsm_equilibrium.h"
#include "vsm_model.h"
#include "vsm_network.h"
#include "vsm_rk4.h"
#include "vsm_status.h"
#include "vsm_test.h"

static void test_rhs_pi(void) {
  const vsm_node_params p = {.M = 2.0, .D = 3.0, .Kp = 8.0, .Ki = 4.0, .tau = 1.5,
                             .ctrl = VSM_CTRL_PI_WASHOUT};
  const vsm_node_state y = {.theta = 0.1, .omega = 0.05, .z = -0.02};
  const double P = 0.6, S = 0.4, wref = 0.01;
  /* u = -8 (0.05 - 0.01) - 4 (-0.02) = -0.32 + 0.08 = -0.24 */
  CHECK_NEAR(vsm_model_u(&p, &y, wref), -0.24, 1e-15, "u (PI)");
  vsm_node_state d;
  vsm_model_rhs(&p, &y, P, S, wref, &d);
  CHECK_NEAR(d.theta, 0.05, 0.0, "theta' = omega");
  /* M w' = 0.6 - 3*0.05 (damping on omega itself, not omega - ref) - 0.4 - 0.24 = -0.19 */
  CHECK_NEAR(d.omega, -0.095, 1e-15, "omega' (PI)");
  /* z' = (0.05 - 0.01) - (-0.02)/1.5 = 0.04 + 0.0133.. */
  CHECK_NEAR(d.z, 0.04 + 0.02 / 1.5, 1e-15, "z' (PI)");

  /* omega_ref = 0: the paper's form */
  CHECK_NEAR(vsm_model_u(&p, &y, 0.0), -0.4 + 0.08, 1e-15, "u (PI, ref 0)");
  vsm_model_rhs(&p, &y, P, S, 0.0, &d);
  CHECK_NEAR(d.omega, (0.6 - 0.15 - 0.4 - 0.32) / 2.0, 1e-15, "omega' (PI, ref 0)");
  CHECK_NEAR(d.z, 0.05 + 0.02 / 1.5, 1e-15, "z' (PI, ref 0)");
}

static void test_rhs_none(void) {
  /* Gains set but ignored: the controller law is NONE. */
  const vsm_node_params p = {.M = 2.0, .D = 3.0, .Kp = 8.0, .Ki = 4.0, .tau = 1.5,
                             .ctrl = VSM_CTRL_NONE};
  const vsm_node_state y = {.theta = 0.1, .omega = 0.05, .z = -0.02};
  CHECK(vsm_model_u(&p, &y, 0.01) == 0.0, "u = %g for NONE", vsm_model_u(&p, &y, 0.01));
  CHECK(vsm_model_u(&p, &y, 0.0) == 0.0, "u = %g for NONE", vsm_model_u(&p, &y, 0.0));
  vsm_node_state d;
  vsm_model_rhs(&p, &y, 0.6, 0.4, 0.01, &d);
  CHECK_NEAR(d.theta, 0.05, 0.0, "theta' (NONE)");
  CHECK_NEAR(d.omega, (0.6 - 0.15 - 0.4) / 2.0, 1e-15, "omega' (NONE)");
  CHECK(d.z == 0.0, "z' = %g for NONE (z = -0.02)", d.z);
}

static void test_coupling_sum(void) {
  const double K[3] = {8.0, 2.5, 1.0}, nb[3] = {0.1, -0.2, 0.5};
  /* 8 sin(0.2) + 2.5 sin(0.5) + sin(-0.2), evaluated independently (python math) */
  CHECK_NEAR(vsm_coupling_sum(0.3, 3, K, nb), 2.589249162075936, 1e-14, "S (literal)");
  double direct = 0.0;
  for (int j = 0; j < 3; j++)
    direct += K[j] * sin(0.3 - nb[j]);
  CHECK_NEAR(vsm_coupling_sum(0.3, 3, K, nb), direct, 1e-15, "S (direct)");
  CHECK(vsm_coupling_sum(0.3, 0, K, nb) == 0.0, "S with no neighbours = %g",
        vsm_coupling_sum(0.3, 0, K, nb));
  /* rotation invariance: only angle differences matter */
  const double nb2[3] = {0.1 + 1.0, -0.2 + 1.0, 0.5 + 1.0};
  CHECK_NEAR(vsm_coupling_sum(1.3, 3, K, nb2), direct, 1e-14, "S rotation invariant");
}

static void test_signs(void) {
  /* A node ahead in angle exports power: S > 0, and its partner imports the same amount. */
  const double K = 5.0, a = 0.2, b = -0.1;
  double S_ahead = vsm_coupling_sum(a, 1, &K, &b);
  double S_behind = vsm_coupling_sum(b, 1, &K, &a);
  CHECK(S_ahead > 0.0, "node ahead exports: S = %g", S_ahead);
  CHECK(S_behind < 0.0, "node behind imports: S = %g", S_behind);
  CHECK_NEAR(S_ahead, -S_behind, 1e-15, "power conservation on the edge");
  CHECK_NEAR(S_ahead, K * sin(0.3), 1e-15, "S = K sin(theta_i - theta_j)");

  /* Exporting decelerates the node: omega' falls by S/M. */
  const vsm_node_params p = {.M = 2.0, .D = 1.0, .ctrl = VSM_CTRL_NONE};
  const vsm_node_state y = {.theta = a, .omega = 0.0, .z = 0.0};
  vsm_node_state d0, d1;
  vsm_model_rhs(&p, &y, 0.5, 0.0, 0.0, &d0);
  vsm_model_rhs(&p, &y, 0.5, S_ahead, 0.0, &d1);
  CHECK_NEAR(d0.omega - d1.omega, S_ahead / 2.0, 1e-15, "export decelerates by S/M");

  /* Positive omega with the controller gives negative (braking) effort; P > 0 accelerates. */
  const vsm_node_params q = {.M = 1.0, .D = 0.0, .Kp = 2.0, .Ki = 1.0, .tau = 1.0,
                             .ctrl = VSM_CTRL_PI_WASHOUT};
  const vsm_node_state yq = {.theta = 0.0, .omega = 0.1, .z = 0.05};
  CHECK(vsm_model_u(&q, &yq, 0.0) < 0.0, "u brakes a fast node: %g", vsm_model_u(&q, &yq, 0.0));
  vsm_node_state dq;
  vsm_model_rhs(&p, &(vsm_node_state){0}, 0.5, 0.0, 0.0, &dq);
  CHECK(dq.omega > 0.0, "P > 0 accelerates: %g", dq.omega);

  /* The same convention through vsm_network_pe on a 2-node network. */
  const vsm_node_params pp[2] = {p, p};
  const size_t off[3] = {0, 1, 2}, idx[2] = {1, 0};
  const double KK[2] = {K, K};
  const vsm_node_state y0[2] = {{a, 0.0, 0.0, 0.0}, {b, 0.0, 0.0, 0.0}};
  const double P0[2] = {0.0, 0.0};
  vsm_network net;
  CHECK(vsm_network_init(&net, 2, 0.01, pp, off, idx, KK, y0, P0) == VSM_OK, "network init");
  CHECK_NEAR(vsm_network_pe(&net, 0), K * sin(a - b), 1e-15, "pe of the node ahead");
  CHECK_NEAR(vsm_network_pe(&net, 1), -K * sin(a - b), 1e-15, "pe of the node behind");
  vsm_network_free(&net);
}

/* Isolated node (S = 0 at every stage) under PI + washout with a constant P. */
static void test_isolated_steady_state(void) {
  const vsm_node_params p = {.M = 2.0, .D = 3.0, .Kp = 8.0, .Ki = 4.0, .tau = 1.0,
                             .ctrl = VSM_CTRL_PI_WASHOUT};
  const double P = 0.6, h = 1e-3, wref[3] = {0.0, 0.0, 0.0};
  vsm_node_state y = {0.0, 0.0, 0.0, 0.0};
  /* linear system, eigenvalues -1.5 and -5 (s^2 + 6.5 s + 7.5): by t = 30 the transient is
   * e^-45 of the step */
  for (int k = 0; k < 30000; k++) {
    vsm_rk4_work w;
    vsm_stage_angles ang;
    vsm_rk4_round_a(&p, &y, P, 0.0, 0.0, wref, h, &w, &ang);
    vsm_rk4_round_b(&p, &y, P, 0.0, 0.0, wref, h, &w, &y);
  }
  const double wss = P / (p.D + p.Kp + p.Ki * p.tau); /* 0.04 */
  CHECK_NEAR(y.omega, wss, 1e-12, "isolated omega_ss = P/(D+Kp+Ki tau)");
  CHECK_NEAR(y.z, p.tau * wss, 1e-12, "isolated z_ss = tau omega_ss");
  const double u = vsm_model_u(&p, &y, 0.0);
  CHECK_NEAR(u, -(p.Kp + p.Ki * p.tau) * wss, 1e-11, "isolated u_ss = -(Kp+Ki tau) omega_ss");
  CHECK(fabs(u) > 0.1, "isolated node: u does not wash out (%g)", u);
  CHECK_NEAR(P - p.D * y.omega + u, 0.0, 1e-11, "isolated power balance");
  /* without the controller the same node settles at P/D */
  vsm_node_params q = p;
  q.ctrl = VSM_CTRL_NONE;
  y = (vsm_node_state){0.0, 0.0, 0.0, 0.0};
  for (int k = 0; k < 30000; k++) { /* rate D/M = 1.5 */
    vsm_rk4_work w;
    vsm_stage_angles ang;
    vsm_rk4_round_a(&q, &y, P, 0.0, 0.0, wref, h, &w, &ang);
    vsm_rk4_round_b(&q, &y, P, 0.0, 0.0, wref, h, &w, &y);
  }
  CHECK_NEAR(y.omega, P / q.D, 1e-12, "isolated omega_ss = P/D without controller");
  CHECK(y.z == 0.0, "z stays 0 without controller (%g)", y.z);
}

/* The paper's 3-node network with PI + washout: after a balanced power step u -> 0. */
static void test_network_washout(void) {
  enum { N = 3 };
  const double M[N] = {2.0, 3.0, 2.5}, Kp[N] = {8.0, 4.0, 3.0}, Ki[N] = {4.0, 2.0, 1.0};
  double P[N] = {0.6, -0.3, -0.3};
  double Kfull[N * N] = {0, 8, 8, 8, 0, 8, 8, 8, 0};
  const size_t off[N + 1] = {0, 2, 4, 6}, idx[6] = {1, 2, 0, 2, 0, 1};
  const double nbK[6] = {8, 8, 8, 8, 8, 8};
  vsm_node_params p[N];
  for (int i = 0; i < N; i++)
    p[i] = (vsm_node_params){.M = M[i], .D = 3.0, .Kp = Kp[i], .Ki = Ki[i], .tau = 1.0,
                             .ctrl = VSM_CTRL_PI_WASHOUT};
  double th[N];
  CHECK(vsm_equilibrium_solve(N, M, P, Kfull, 1e-13, th, NULL) == VSM_OK, "equilibrium");
  vsm_node_state y0[N];
  for (int i = 0; i < N; i++)
    y0[i] = (vsm_node_state){th[i], 0.0, 0.0, 0.0};
  const double h = 1e-3, wref[3] = {0.0, 0.0, 0.0};
  vsm_network net;
  CHECK(vsm_network_init(&net, N, h, p, off, idx, nbK, y0, P) == VSM_OK, "network init");
  double umax_mid = 0.0;
  for (long k = 0; k < 20000; k++) {
    if (k == 3000) {
      double d[N];
      vsm_disturbance_delta(N, 0, 2.0, 1, d);
      for (int i = 0; i < N; i++)
        net.P[i] += d[i];
    }
    vsm_network_step(&net, wref);
    if (k > 3000 && k < 6000)
      for (int i = 0; i < N; i++)
        umax_mid = fmax(umax_mid, fabs(vsm_model_u(&p[i], &net.y[i], 0.0)));
  }
  /* the controller did act during the transient ... */
  CHECK(umax_mid > 0.05, "controller active after the step: max|u| = %g", umax_mid);
  /* ... and washes out at steady state (t = 20) */
  double umax = 0.0, wmax = 0.0, zmax = 0.0;
  for (int i = 0; i < N; i++) {
    umax = fmax(umax, fabs(vsm_model_u(&p[i], &net.y[i], 0.0)));
    wmax = fmax(wmax, fabs(net.y[i].omega));
    zmax = fmax(zmax, fabs(net.y[i].z));
  }
  printf("network washout: max|u| during transient %.3g, at t=20: |u| %.3g |omega| %.3g |z| %.3g\n",
         umax_mid, umax, wmax, zmax);
  CHECK(umax < 1e-5, "u washes out at t=20: max|u| = %g", umax);
  CHECK(wmax < 1e-6, "omega -> 0 at t=20: %g", wmax);
  CHECK(zmax < 1e-6, "z -> 0 at t=20: %g", zmax);
  /* the angles sit at the post-step equilibrium: p_e = P on every node */
  for (int i = 0; i < N; i++)
    CHECK_NEAR(vsm_network_pe(&net, (size_t)i), net.P[i], 1e-5, "p_e = P at t=20");
  vsm_network_free(&net);
}

static void test_csr_row(void) {
  /* rows 0 and 2 and 5 empty: entries 0-1 are row 1, 2-4 row 3, 5 row 4 */
  const size_t off[] = {0, 0, 2, 2, 5, 6, 6};
  const size_t want[] = {1, 1, 3, 3, 3, 4};
  for (size_t k = 0; k < 6; k++)
    CHECK(vsm_csr_row(off, 6, k) == want[k], "entry %zu: row %zu, expected %zu", k,
          vsm_csr_row(off, 6, k), want[k]);
  const size_t one[] = {0, 3};
  CHECK(vsm_csr_row(one, 1, 2) == 0, "one row: row 0");
}

int main(void) {
  test_csr_row();
  test_rhs_pi();
  test_rhs_none();
  test_coupling_sum();
  test_signs();
  test_isolated_steady_state();
  test_network_washout();
  return vsm_test_done();
}
