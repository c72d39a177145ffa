/* vsm_rk4_region: classical RK4's stability region along an eigenvalue's ray (issue 20: a stiff
 * step diverged without a word). The boundary found must be where |R(dt lambda)| = 1, it must
 * scale as 1/|lambda|, and it is 2.785293563405282 / |lambda| only on the real axis. */
#include <math.h>
#include <stdint.h>

#include "vsm_rk4_region.h"
#include "vsm_test.h"

int main(void) {
  CHECK_NEAR(vsm_rk4_amplification(0.0, 0.0), 1.0, 0.0, "R(0) = 1");
  CHECK_NEAR(vsm_rk4_amplification(-1.0, 0.0), 1.0 - 1.0 + 0.5 - 1.0 / 6 + 1.0 / 24, 1e-15, "R(-1)");
  CHECK_NEAR(vsm_rk4_amplification(0.0, 2.0),
             hypot(1.0 - 2.0 + 16.0 / 24, 2.0 - 8.0 / 6), 1e-15, "R(2i)");

  const double real_edge = 2.785293563405282; /* the root of R(-x) = 1, x > 0 */
  CHECK_NEAR(vsm_rk4_h_max(-1.0, 0.0), real_edge, 1e-9, "negative real axis");
  CHECK_NEAR(vsm_rk4_h_max(-1e9, 0.0) * 1e9, real_edge, 1e-9, "T_g = 1e-9: 2.785e-9 s");
  CHECK_NEAR(vsm_rk4_h_max(-1e12, 0.0) * 1e12, real_edge, 1e-9, "tau_f = 1e-12");
  CHECK_NEAR(vsm_rk4_h_max(0.0, 1.0), 2.0 * sqrt(2.0), 1e-9, "imaginary axis: 2 sqrt 2");
  CHECK_NEAR(vsm_rk4_h_max(0.0, -3.0) * 3.0, 2.0 * sqrt(2.0), 1e-9, "imaginary axis, below");

  /* complex rays: on the boundary, inside just below, outside just above, not 2.785/|lambda| */
  const double lam[][2] = {{-1, 1}, {-1, 3}, {-3, 1}, {-0.01, 1}, {-1e6, 2e6}, {-1, -2}};
  for (size_t k = 0; k < sizeof lam / sizeof lam[0]; k++) {
    const double re = lam[k][0], im = lam[k][1], h = vsm_rk4_h_max(re, im);
    CHECK(isfinite(h) && h > 0, "lambda %g%+gi: h_max %g", re, im, h);
    CHECK_NEAR(vsm_rk4_amplification(h * re, h * im), 1.0, 1e-9, "on the boundary");
    CHECK(vsm_rk4_amplification(0.999 * h * re, 0.999 * h * im) <= 1.0, "inside below");
    CHECK(vsm_rk4_amplification(1.001 * h * re, 1.001 * h * im) > 1.0, "outside above");
    for (int j = 1; j < 100; j++) /* and inside all the way from 0 */
      CHECK(vsm_rk4_amplification(j / 100.0 * h * re, j / 100.0 * h * im) <= 1.0 + 1e-12,
            "lambda %g%+gi inside at %d%% of h_max", re, im, j);
  }
  const double h11 = vsm_rk4_h_max(-1.0, 1.0) * hypot(1.0, 1.0);
  CHECK(fabs(h11 - real_edge) > 0.05, "off the real axis the edge is not 2.785 (got %g)", h11);

  CHECK(isinf(vsm_rk4_h_max(0.0, 0.0)), "lambda = 0: no limit");
  CHECK(isinf(vsm_rk4_h_max(1e-3, 5.0)), "a growing mode: no limit");
  CHECK(isnan(vsm_rk4_h_max(NAN, 1.0)), "NaN");

  /* a scenario's modes: the sg governor's -1/T_g at dt = 1 ms, and ordinary swing modes */
  const double re[] = {-0.5, -1e9, -2.0, -1e3};
  const double im[] = {2.9, 0.0, 0.0, 0.0};
  size_t worst = 0;
  double need = 0;
  CHECK(vsm_rk4_check(1e-3, 4, re, im, &worst, &need) == 1, "one mode outside at dt = 1 ms");
  CHECK(worst == 1, "the stiff one (got %zu)", worst);
  CHECK_NEAR(need * 1e9, real_edge, 1e-9, "the dt it needs");
  CHECK(vsm_rk4_check(1e-10, 4, re, im, &worst, &need) == 0 && worst == SIZE_MAX,
        "none at dt = 1e-10");
  CHECK(vsm_rk4_check(1e-3, 1, re, im, &worst, &need) == 0 && need > 0.5, "the swing mode alone");
  CHECK(vsm_rk4_check(3e-3, 2, (const double[]){-1e3, -2e3}, (const double[]){0, 0}, &worst,
                      &need) == 2 && worst == 1,
        "both outside: the worst is the fastest (%zu)", worst);
  return vsm_test_done();
}
