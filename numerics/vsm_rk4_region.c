/* vsm_rk4_region: classical RK4's stability region along a ray; see vsm_rk4_region.h. */
#include "vsm_rk4_region.h"

#include <math.h>
#include <stdint.h>

double vsm_rk4_amplification(double zr, double zi) {
  /* Horner in complex arithmetic: 1 + z (1 + z/2 (1 + z/3 (1 + z/4))) */
  double pr = 1.0, pi = 0.0;
  for (int k = 4; k >= 1; k--) {
    const double qr = (zr * pr - zi * pi) / k, qi = (zr * pi + zi * pr) / k;
    pr = 1.0 + qr;
    pi = qi;
  }
  return hypot(pr, pi);
}

/* |R(s lambda)| > 1 at step s (s > 0). The margin keeps rounding (|R| is 1 - O(s) near 0, a
 * few ulps from 1 for a mode near the imaginary axis) from counting as an exit; it moves the
 * boundary by a relative 1e-12 at most. */
static int outside(double s, double re, double im) {
  return vsm_rk4_amplification(s * re, s * im) > 1.0 + 1e-12;
}

double vsm_rk4_h_max(double re, double im) {
  if (!isfinite(re) || !isfinite(im))
    return NAN;
  const double mag = hypot(re, im);
  if (mag == 0.0 || re > 0.0)
    return INFINITY;
  /* in units of 1/|lambda|: the region lies within |z| < 3 (|R| > |z|^4/24 - |z|^3/6 - |z|^2/2
   * - |z| - 1 > 1 beyond), so the first exit is found by a scan out to |z| = 4 fine enough not
   * to step over the region's thinnest part near the imaginary axis, then a bisection */
  const int n_scan = 4096;
  double lo = 0.0, hi = -1.0;
  for (int k = 1; k <= n_scan; k++) {
    const double s = 4.0 * k / n_scan / mag;
    if (outside(s, re, im)) {
      hi = s;
      break;
    }
    lo = s;
  }
  if (hi < 0.0) /* not reached for a finite lambda (see above) */
    return INFINITY;
  for (int it = 0; it < 200 && hi - lo > 1e-13 * hi; it++) {
    const double mid = 0.5 * (lo + hi);
    if (outside(mid, re, im))
      hi = mid;
    else
      lo = mid;
  }
  return lo;
}

size_t vsm_rk4_check(double dt, size_t n, const double *re, const double *im, size_t *worst,
                     double *dt_needed) {
  size_t bad = 0, w = SIZE_MAX;
  double need = INFINITY, wh = INFINITY;
  for (size_t k = 0; k < n; k++) {
    const double h = vsm_rk4_h_max(re[k], im[k]);
    if (isnan(h))
      continue;
    if (h < need)
      need = h;
    if (dt > h) {
      bad++;
      if (h < wh) {
        wh = h;
        w = k;
      }
    }
  }
  if (worst)
    *worst = w;
  if (dt_needed)
    *dt_needed = need;
  return bad;
}
