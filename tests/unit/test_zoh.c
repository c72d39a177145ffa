/* test_zoh: the optional zero-order-hold coupling (one exchange per step). It must converge to
 * the exact solution with order 1 in dt (error ratio ~2 when dt halves), stay far closer than
 * that at dt = 1 ms (the documented ~1e-4 rad/s scale), and be different from the exact scheme
 * (so the flag is really applied). Oracle: the exact RK4 scheme at a fine step. */
#include <math.h>
#include <stdlib.h>

#include "vsm_equilibrium.h"
#include "vsm_network.h"
#include "vsm_test.h"

#define N 3

static const double M[N] = {2.0, 3.0, 2.5}, D[N] = {3.0, 3.0, 3.0};
static const double Kp[N] = {8.0, 4.0, 3.0}, Ki[N] = {4.0, 2.0, 1.0};

/* omega of node 0 at t = T after a balanced step of 2 on node 0 at t = 1 */
static double run(int zoh, vsm_controller ctrl, double h, double T) {
  double K[N * N], P[N] = {0.6, -0.3, -0.3}, th[N];
  for (int i = 0; i < N; i++)
    for (int j = 0; j < N; j++)
      K[i * N + j] = i == j ? 0.0 : 8.0;
  if (vsm_equilibrium_solve(N, M, P, K, 1e-13, th, NULL) != 0)
    return NAN;
  size_t off[N + 1] = {0, 2, 4, 6}, idx[6] = {1, 2, 0, 2, 0, 1};
  double Kv[6] = {8, 8, 8, 8, 8, 8};
  vsm_node_params p[N];
  vsm_node_state y0[N];
  for (int i = 0; i < N; i++) {
    p[i] = (vsm_node_params){.M = M[i], .D = D[i], .Kp = Kp[i], .Ki = Ki[i], .tau = 1.0, .ctrl = ctrl};
    y0[i] = (vsm_node_state){th[i], 0.0, 0.0, 0.0};
  }
  vsm_network net;
  if (vsm_network_init(&net, N, h, p, off, idx, Kv, y0, P) != 0)
    return NAN;
  net.zoh = zoh;
  const long steps = lround(T / h), t0 = lround(1.0 / h);
  const double wref[3] = {0, 0, 0};
  for (long n = 0; n < steps; n++) {
    if (n == t0) {
      double d[N];
      vsm_disturbance_delta(N, 0, 2.0, 1, d);
      for (int i = 0; i < N; i++)
        net.P[i] += d[i];
    }
    vsm_network_step(&net, wref);
  }
  double w = net.y[0].omega;
  vsm_network_free(&net);
  return w;
}

int main(void) {
  const vsm_controller ctrls[2] = {VSM_CTRL_NONE, VSM_CTRL_PI_WASHOUT};
  for (int c = 0; c < 2; c++) {
    const double T = 2.0, exact = run(0, ctrls[c], 1e-4, T);
    double err[4];
    const double hs[4] = {0.008, 0.004, 0.002, 0.001};
    for (int k = 0; k < 4; k++)
      err[k] = fabs(run(1, ctrls[c], hs[k], T) - exact);
    for (int k = 0; k + 1 < 4; k++) {
      double r = err[k] / err[k + 1];
      CHECK(r > 1.6 && r < 2.5, "ctrl %d: zoh error ratio dt %g -> %g is %.3f (order 1 expected)", c,
            hs[k], hs[k + 1], r);
    }
    CHECK(err[3] < 1e-3 && err[3] > 1e-7, "ctrl %d: zoh error at dt = 1 ms is %.3g", c, err[3]);
    const double ex1 = fabs(run(0, ctrls[c], 0.001, T) - exact);
    CHECK(ex1 < 1e-9, "ctrl %d: the exact scheme at 1 ms is within 1e-9 (%.3g)", c, ex1);
    CHECK(err[3] > 100 * ex1, "ctrl %d: zoh differs from exact (%.3g vs %.3g)", c, err[3], ex1);
  }
  return vsm_test_done();
}
