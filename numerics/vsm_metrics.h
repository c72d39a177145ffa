/* vsm_metrics: transient metrics of a run, accumulated step by step (streaming, so an
 * open-ended run needs no stored trajectory):
 *   peak_abs_omega  max over nodes of |omega_i| at t >= t0 (t0 = first disturbance, else 0)
 *   t_peak          when it happened
 *   settling_time   seconds from t0 until max_i |omega_i| stays below 2% of peak_abs_omega
 *                   (the last sample at or above the band, minus t0; unsettled if the final
 *                   sample is still in it)
 *   max_abs_theta_rel  max over nodes and the whole run of |theta_i - theta_COI|
 *   zero_crossings  per node, sign changes of omega after t0 counted with hysteresis: a
 *                   crossing counts only when omega swings from beyond +band to beyond -band
 *                   (or back), band = 2% of the network peak, so numerical noise around zero
 *                   in the steady state is not mistaken for ringing.
 *   growth_rate     the exponential growth rate (1/s) of the oscillation: per node, a least-
 *                   squares fit of ln(lobe amplitude) against the time of the lobe's peak over
 *                   the lobes in the second half of the post-disturbance interval (at least 4),
 *                   the largest over the nodes; NAN when no node oscillates that long. A fit
 *                   over many periods averages out the beating of close modes, which fools a
 *                   comparison of two windows' envelopes.
 * Settling and crossings need the final peak, so the accumulator keeps the strictly
 * decreasing suffix maxima of max_i|omega_i| and, per node, the amplitude and time of each
 * lobe (the part of omega between sign changes) above a noise floor of VSM_LOBE_FLOOR: both
 * are small for a decaying transient. */
#ifndef VSM_METRICS_H
#define VSM_METRICS_H

#include <stdbool.h>
#include <stddef.h>

#define VSM_SETTLING_BAND 0.02
#define VSM_LOBE_FLOOR 1e-12 /* rad/s: swings smaller than this are numerical noise */

typedef struct {
  double t, v;
} vsm_metrics_point;

typedef struct {
  int sign;   /* +1 or -1 */
  double amp; /* max |omega| within the lobe, rad/s */
  double t;   /* when it was reached, s */
} vsm_metrics_lobe;

typedef struct {
  size_t n;
  double t0;
  double peak, t_peak, max_theta_rel;
  double *node_peak;           /* [n] */
  vsm_metrics_point *suffix;   /* decreasing suffix maxima of max_i|omega_i|, t >= t0 */
  size_t n_suffix, cap_suffix;
  vsm_metrics_lobe **lobes;    /* [n] growable arrays */
  size_t *n_lobes, *cap_lobes; /* [n] */
  double t_last;
} vsm_metrics;

typedef struct {
  double peak_abs_omega, t_peak, settling_time, max_abs_theta_rel;
  bool settled;
  double growth_rate; /* 1/s, NAN if no sustained oscillation */
} vsm_metrics_result;

int vsm_metrics_init(vsm_metrics *m, size_t n, double t0);
/* Push one sample of every node (omega[n], theta_rel[n]) at time t (nondecreasing). */
int vsm_metrics_push(vsm_metrics *m, double t, const double *omega, const double *theta_rel);
void vsm_metrics_result_get(const vsm_metrics *m, vsm_metrics_result *r);
/* Hysteresis zero crossings of node i (see the file comment). */
unsigned vsm_metrics_zero_crossings(const vsm_metrics *m, size_t i);
/* Growth rate of node i's oscillation (see the file comment), NAN if too few lobes. */
double vsm_metrics_growth_rate(const vsm_metrics *m, size_t i);
double vsm_metrics_node_peak(const vsm_metrics *m, size_t i);
void vsm_metrics_free(vsm_metrics *m);

#endif
