/* test_grid: numerics/vsm_grid without files: Ybus of a 3-bus hand case, the power flow on
 * the WSCC 9-bus data against its published solution, the Kron reduction of a chain against
 * its closed form, the equilibrium identity of the reduced network, and the failure modes
 * (islands, a singular Y_bb, a power flow that cannot converge).
 *
 * Hand case (baseMVA 100): branch 0-1 with r = 0.01, x = 0.1, b = 0.02; branch 1-2 with
 * x = 0.2, tap 0.95 and shift 10 deg at bus 1; a shunt Gs = 5 MW, Bs = 10 MVAr at bus 2.
 *   ys1 = 1/(0.01 + 0.1j) = (0.01 - 0.1j)/0.0101 = 0.990099 - 9.900990j
 *   Y00 = ys1 + 0.01j;  Y01 = Y10 = -ys1
 *   ys2 = -5j, a = 0.95 e^{j 10 deg}: Yff = ys2/0.9025 = -5.540166j,
 *   Yft = -ys2/conj(a) = (5/0.95) j e^{j 10 deg} = -0.913938 + 5.183199j, Ytf = 0.913938 + 5.183199j
 *   Y11 = ys1 + 0.01j + Yff = 0.990099 - 15.431156j;  Y22 = -5j + 0.05 + 0.1j = 0.05 - 4.9j */
#include <complex.h>
#include <math.h>
#include <string.h>

#include "vsm_grid.h"
#include "vsm_status.h"
#include "vsm_test.h"

#define DEG (M_PI / 180.0)
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static void test_ybus_hand(void) {
  vsm_grid_bus bus[3] = {{VSM_GRID_REF, 0, 0, 0, 0, 1, 0},
                         {VSM_GRID_PQ, 0, 0, 0, 0, 1, 0},
                         {VSM_GRID_PQ, 0, 0, 5, 10, 1, 0}};
  vsm_grid_branch br[2] = {{0, 1, 0.01, 0.1, 0.02, 0, 0}, {1, 2, 0, 0.2, 0, 0.95, 10 * DEG}};
  vsm_grid g = {100, 3, 2, 0, bus, br, NULL};
  double complex Y[9];
  CHECK(vsm_grid_ybus(&g, Y, NULL) == VSM_OK, "ybus");
  const double complex want[9] = {
      0.99009900990099 - 9.890990099009901 * I, -(0.99009900990099 - 9.900990099009901 * I), 0,
      -(0.99009900990099 - 9.900990099009901 * I), 0.99009900990099 - 15.431156303996051 * I,
      -0.9139377771943703 + 5.183198700064254 * I, 0, 0.9139377771943703 + 5.183198700064254 * I,
      0.05 - 4.9 * I};
  for (int k = 0; k < 9; k++)
    CHECK(cabs(Y[k] - want[k]) < 1e-12, "Y[%d][%d] = %.15g%+.15gj, want %.15g%+.15gj", k / 3,
          k % 3, creal(Y[k]), cimag(Y[k]), creal(want[k]), cimag(want[k]));
  /* a zero-impedance branch is refused, naming it */
  vsm_grid_branch z[1] = {{0, 1, 0, 0, 0, 0, 0}};
  vsm_grid gz = {100, 3, 1, 0, bus, z, NULL};
  size_t bad = 99;
  CHECK(vsm_grid_ybus(&gz, Y, &bad) == VSM_EINVAL && bad == 0, "zero impedance refused");
}

/* MATPOWER case9 (Anderson & Fouad's WSCC system), flat start. */
static vsm_grid_bus c9bus[9];
static vsm_grid_branch c9br[9];
static vsm_grid_gen c9gen[3];

static void case9(vsm_grid *g) {
  static const double bus[9][4] = {{3, 0, 0, 0},  {2, 0, 0, 0},  {2, 0, 0, 0},
                                   {1, 0, 0, 0},  {1, 90, 30, 0}, {1, 0, 0, 0},
                                   {1, 100, 35, 0}, {1, 0, 0, 0}, {1, 125, 50, 0}};
  static const double br[9][5] = {{1, 4, 0, 0.0576, 0},          {4, 5, 0.017, 0.092, 0.158},
                                  {5, 6, 0.039, 0.17, 0.358},     {3, 6, 0, 0.0586, 0},
                                  {6, 7, 0.0119, 0.1008, 0.209},  {7, 8, 0.0085, 0.072, 0.149},
                                  {8, 2, 0, 0.0625, 0},           {8, 9, 0.032, 0.161, 0.306},
                                  {9, 4, 0.01, 0.085, 0.176}};
  static const double gen[3][7] = {{1, 72.3, 27.03, 1.04, 0.0608, 23.64, 2},
                                    {2, 163, 6.54, 1.025, 0.1198, 6.4, 2},
                                    {3, 85, -10.95, 1.025, 0.1813, 3.01, 2}};
  for (int i = 0; i < 9; i++)
    c9bus[i] = (vsm_grid_bus){(int)bus[i][0], bus[i][1], bus[i][2], 0, 0, 1, 0};
  for (int k = 0; k < 9; k++)
    c9br[k] = (vsm_grid_branch){(size_t)br[k][0] - 1, (size_t)br[k][1] - 1, br[k][2], br[k][3],
                                br[k][4], 0, 0};
  for (int k = 0; k < 3; k++)
    c9gen[k] = (vsm_grid_gen){(size_t)gen[k][0] - 1, gen[k][1], gen[k][2], gen[k][3],
                              gen[k][4], gen[k][5], gen[k][6]};
  *g = (vsm_grid){100, 9, 9, 3, c9bus, c9br, c9gen};
}

static void test_powerflow_case9(void) {
  vsm_grid g;
  case9(&g);
  double complex Y[81];
  CHECK(vsm_grid_ybus(&g, Y, NULL) == VSM_OK, "case9 ybus");
  CHECK(vsm_grid_mismatch(&g, Y, NULL) > 1.0, "flat start is not a solution");
  vsm_grid_pf_info info;
  int rc = vsm_grid_powerflow(&g, Y, 1e-10, 20, &info);
  CHECK(rc == VSM_OK, "case9 power flow rc %d", rc);
  CHECK(info.iterations >= 2 && info.iterations <= 6, "Newton iterations %d", info.iterations);
  CHECK(info.mismatch <= 1e-10, "pf mismatch %g", info.mismatch);
  CHECK(vsm_grid_mismatch(&g, Y, NULL) <= 1e-10, "mismatch of the result (with Pg, Qg) %g",
        vsm_grid_mismatch(&g, Y, NULL));
  /* MATPOWER runpf(case9), printed to 3 decimals (Anderson & Fouad Fig. 2.19 agree to theirs);
   * the tolerance is half the last printed digit. */
  static const double Vm[9] = {1.040, 1.025, 1.025, 1.026, 1.013, 1.032, 1.016, 1.026, 0.996};
  static const double Va[9] = {0.000, 9.280, 4.665, -2.217, -3.687, 1.967, 0.728, 3.720, -3.989};
  for (int i = 0; i < 9; i++) {
    CHECK_NEAR(g.bus[i].Vm, Vm[i], 5e-4 + 1e-12, "case9 Vm");
    CHECK_NEAR(g.bus[i].Va / DEG, Va[i], 5e-4 + 1e-12, "case9 Va (deg)");
  }
  CHECK_NEAR(g.gen[0].Pg, 71.64, 5e-3, "slack Pg (MW)");
  CHECK_NEAR(g.gen[0].Qg, 27.05, 5e-3, "Qg1 (MVAr)");
  CHECK_NEAR(g.gen[1].Qg, 6.65, 5e-3, "Qg2 (MVAr)");
  CHECK_NEAR(g.gen[2].Qg, -10.86, 5e-3, "Qg3 (MVAr)");
  CHECK_NEAR(g.gen[1].Pg, 163.0, 0, "PV Pg unchanged");

  /* the reduction: EMFs of Anderson & Fouad's example (as remembered: 1.0566 at 2.2717 deg,
   * 1.0502 at 19.7315 deg, 1.0170 at 13.1752 deg). The third angle is met only to 1e-2 deg:
   * A&F computed from the rounded power flow (Va3 4.7 deg, Qg3 -10.9 MVAr). */
  double complex E[3], Yr[9];
  CHECK(vsm_grid_reduce(&g, Y, E, Yr) == VSM_OK, "case9 reduction");
  CHECK_NEAR(cabs(E[0]), 1.0566, 5e-5, "|E1|");
  CHECK_NEAR(cabs(E[1]), 1.0502, 5e-5, "|E2|");
  CHECK_NEAR(cabs(E[2]), 1.0170, 5e-5, "|E3|");
  CHECK_NEAR(carg(E[0]) / DEG, 2.2717, 5e-4, "arg E1 (deg)");
  CHECK_NEAR(carg(E[1]) / DEG, 19.7315, 5e-4, "arg E2 (deg)");
  CHECK_NEAR(carg(E[2]) / DEG, 13.17, 1e-2, "arg E3 (deg)");
  /* reciprocity (no phase shifters) */
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++)
      CHECK(cabs(Yr[i * 3 + j] - Yr[j * 3 + i]) < 1e-12, "Y_red symmetric");
  /* the equilibrium identity: theta = arg E solves P_i = sum K_ij sin(th_i - th_j - phi_ij) */
  double K[9], phi[9], P[3], M[3], D[3];
  vsm_grid_swing(&g, 60.0, E, Yr, K, phi, P, M, D);
  double res = 0.0, sumP = 0.0;
  for (int i = 0; i < 3; i++) {
    double s = 0.0;
    for (int j = 0; j < 3; j++)
      if (j != i)
        s += K[i * 3 + j] * sin(carg(E[i]) - carg(E[j]) - phi[i * 3 + j]);
    res = fmax(res, fabs(P[i] - s));
    sumP += P[i];
    CHECK_NEAR(M[i], 2.0 * c9gen[i].H / (2 * M_PI * 60), 1e-15, "M = 2H/w_R");
    CHECK_NEAR(D[i], 2.0 / (2 * M_PI * 60), 1e-15, "D = D_case/w_R");
  }
  CHECK(res < 1e-9, "equilibrium residual at arg(E): %g", res);
  CHECK(fabs(sumP) > 1e-3, "a lossy network: sum P = %g", sumP);
}

/* Two machines joined by a line, no loads: Y_red = y [[1, -1], [-1, 1]], y = 1/(j(x1+x+x2)). */
static void test_reduce_chain(void) {
  vsm_grid_bus bus[2] = {{VSM_GRID_REF, 0, 0, 0, 0, 1.0, 0.0}, {VSM_GRID_PV, 0, 0, 0, 0, 1.0, -0.1}};
  vsm_grid_branch br[1] = {{0, 1, 0, 0.5, 0, 0, 0}};
  double P = sin(0.1) / 0.5 * 100; /* MW over the line at 0.1 rad */
  vsm_grid_gen gen[2] = {{0, P, 0, 1, 0.2, 5, 1}, {1, -P, 0, 1, 0.3, 4, 1}};
  vsm_grid g = {100, 2, 1, 2, bus, br, gen};
  double complex Y[4], E[2], Yr[4];
  CHECK(vsm_grid_ybus(&g, Y, NULL) == VSM_OK, "chain ybus");
  gen[0].Qg = gen[1].Qg = 0; /* Q follows from the power flow */
  CHECK(vsm_grid_powerflow(&g, Y, 1e-13, 20, NULL) == VSM_OK, "chain pf");
  CHECK(vsm_grid_reduce(&g, Y, E, Yr) == VSM_OK, "chain reduction");
  double complex y = 1.0 / (I * (0.2 + 0.5 + 0.3));
  CHECK(cabs(Yr[0] - y) < 1e-14 && cabs(Yr[3] - y) < 1e-14, "diagonal y");
  CHECK(cabs(Yr[1] + y) < 1e-14 && cabs(Yr[2] + y) < 1e-14, "off-diagonal -y");
  double K[4], phi[4], Pn[2], M[2], D[2];
  vsm_grid_swing(&g, 50.0, E, Yr, K, phi, Pn, M, D);
  CHECK_NEAR(phi[1], 0.0, 1e-14, "lossless: phi = 0");
  CHECK_NEAR(Pn[0] + Pn[1], 0.0, 1e-12, "lossless: P sums to 0");
  CHECK_NEAR(Pn[0], K[1] * sin(carg(E[0]) - carg(E[1])), 1e-12, "P1 = K sin(d)");
}

static void test_failures(void) {
  /* islanded: bus 2 hangs on nothing */
  vsm_grid_bus bus[3] = {{VSM_GRID_REF, 0, 0, 0, 0, 1, 0},
                         {VSM_GRID_PV, 0, 0, 0, 0, 1, 0},
                         {VSM_GRID_PQ, 0, 0, 0, 0, 1, 0}};
  vsm_grid_branch br[1] = {{0, 1, 0, 0.1, 0, 0, 0}};
  vsm_grid_gen gen[2] = {{0, 0, 0, 1, 0.1, 1, 0}, {1, 0, 0, 1, 0.1, 1, 0}};
  vsm_grid g = {100, 3, 1, 2, bus, br, gen};
  size_t lost = 0;
  CHECK(vsm_grid_islanded(&g, &lost) == 1 && lost == 2, "island found at bus 2 (%zu)", lost);
  /* ... and with no load or shunt there, Y_bb is singular */
  double complex Y[9], E[2], Yr[4];
  CHECK(vsm_grid_ybus(&g, Y, NULL) == VSM_OK, "ybus");
  CHECK(vsm_grid_reduce(&g, Y, E, Yr) == VSM_EINVAL, "singular Y_bb refused");
  vsm_grid_branch br2[2] = {{0, 1, 0, 0.1, 0, 0, 0}, {1, 2, 0, 0.1, 0, 0, 0}};
  g.nl = 2;
  g.br = br2;
  CHECK(vsm_grid_islanded(&g, &lost) == 0, "connected");
  gen[0].xd = 0;
  CHECK(vsm_grid_reduce(&g, Y, E, Yr) == VSM_EINVAL, "x'_d = 0 refused");
  /* a load far beyond what the line carries: no power flow solution */
  bus[2].Pd = 1e5;
  double complex Y2[9];
  CHECK(vsm_grid_ybus(&g, Y2, NULL) == VSM_OK, "ybus 2");
  vsm_grid_pf_info info;
  CHECK(vsm_grid_powerflow(&g, Y2, 1e-10, 30, &info) == VSM_ENOCONV, "no convergence");
  /* no reference bus */
  bus[0].type = VSM_GRID_PQ;
  bus[2].Pd = 0;
  CHECK(vsm_grid_powerflow(&g, Y2, 1e-10, 30, &info) == VSM_EINVAL, "no slack refused");
}

int main(void) {
  test_ybus_hand();
  test_powerflow_case9();
  test_reduce_chain();
  test_failures();
  return vsm_test_done();
}
