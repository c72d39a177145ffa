/* vsm_rk4_region: whether a fixed step dt can integrate a linear mode with classical RK4 (pure:
 * libm only, no I/O).
 *
 * RK4 applied to x' = lambda x multiplies x by R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 per step,
 * z = dt lambda (complex). A decaying mode (re lambda < 0) decays in the scheme only while
 * |R(z)| <= 1: its stability region. Outside it the mode grows by |R| per step however stable
 * the system is, which is how a stiff law (a governor with T_g = 1e-9 s at dt = 1 ms, droop
 * with tau_f = 1e-12) ends "unstable" or at 1e38 without a word. The largest step along the
 * ray of lambda, h_max, is where dt lambda first leaves the region: found by scanning |R| out
 * from 0 and bisecting on |R(h lambda)| = 1, so it holds for every direction (on the negative
 * real axis it is 2.785293563405282 / |lambda|, on the imaginary axis 2 sqrt 2 / |lambda|). */
#ifndef VSM_RK4_REGION_H
#define VSM_RK4_REGION_H

#include <stddef.h>

/* |R(z)| for z = zr + i zi. */
double vsm_rk4_amplification(double zr, double zi);

/* The largest step h with |R(s lambda)| <= 1 for every s in (0, h], lambda = re + i im, to a
 * relative 1e-12: INFINITY for lambda = 0 or re > 0 (a growing mode, which the scheme should
 * let grow), NAN for a non-finite lambda. */
double vsm_rk4_h_max(double re, double im);

/* Of n eigenvalues (re[k], im[k]), those that dt leaves outside the region (dt > h_max):
 * returns how many; *worst (may be NULL) the index of the one with the smallest h_max (SIZE_MAX
 * when none is outside) and *dt_needed (may be NULL) the smallest h_max over all n (INFINITY
 * when none limits the step), the largest step that integrates every one of them. */
size_t vsm_rk4_check(double dt, size_t n, const double *re, const double *im, size_t *worst,
                     double *dt_needed);

#endif
