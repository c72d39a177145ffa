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

/* --- metrics of a stored trajectory (the studies' tables; the rows of trajectory.csv and
 * coi.csv as they were written, so the numbers are those of the files) -------------------- */

#define VSM_STILL_OMEGA 1e-9 /* rad/s: a network that moved less than this did not move */

typedef struct {
  double peak;    /* max over nodes and rows at t >= t0 of |omega_i - omega_i(t_end)|, rad/s */
  bool still;     /* peak <= VSM_STILL_OMEGA: nothing moved beyond rounding */
  bool settled;   /* the last row outside the band is before the final row */
  double seconds; /* that row's t minus t0 (t0 if no row is outside the band); s */
} vsm_settling_final;

/* Settling to the final state: rows (t[k], node[k], omega[k]), k < n_rows, in time order, node
 * an index < n_nodes; omega_i(t_end) is node i's value in its last row. The band is
 * VSM_SETTLING_BAND of the peak deviation (strictly greater is outside). VSM_EINVAL if a node
 * index is out of range or n_rows is 0. */
int vsm_metrics_settling_final(size_t n_rows, const double *t, const size_t *node,
                               const double *omega, size_t n_nodes, double t0,
                               vsm_settling_final *r);

/* Following a reference: the first time at or after t0 from which every later value of w
 * (rows (t[k], w[k]) in time order) stays within frac * |target| of target, minus t0 (s);
 * false if the last row is outside. */
bool vsm_metrics_time_within(size_t n_rows, const double *t, const double *w, double t0,
                             double target, double frac, double *seconds);

#endif
