/* vsm_bisect: the search for the smallest delay, in whole steps, at which a run is unstable,
 * over [0, max_steps], decided from the results so far (delay_sweep.sh --critical runs the
 * runs; this says which one is next and when the search is over).
 *
 * The order: the bound max_steps first (stable there: no critical delay in the range), then 0
 * (unstable there: the critical delay is 0), then the midpoint (lo + hi) / 2 of the bracket
 * [lo, hi] (lo stable, hi unstable) until hi - lo <= 1: the critical delay is hi. The decision
 * is a pure function of the results in the order they were run, so a caller keeps only that
 * list. */
#ifndef VSM_BISECT_H
#define VSM_BISECT_H

#include <stdbool.h>
#include <stddef.h>

typedef enum {
  VSM_BISECT_RUN,      /* run `next` (with the bracket [lo, hi] once both ends are known) */
  VSM_BISECT_NONE,     /* stable at the bound: no critical delay in [0, max_steps] */
  VSM_BISECT_AT_BOUND, /* unstable at the bound, which is 0: the critical delay is 0 */
  VSM_BISECT_AT_ZERO,  /* unstable without delay (0 < bound): the critical delay is 0 */
  VSM_BISECT_FOUND     /* stable at lo, unstable at hi = lo + 1 (or hi = 1, lo = 0) */
} vsm_bisect_kind;

typedef struct {
  vsm_bisect_kind kind;
  long next;     /* RUN: the delay to run next, steps */
  bool bracket;  /* RUN: lo and hi are set (the bisection proper); FOUND: always */
  long lo, hi;   /* the bracket, steps: stable at lo, unstable at hi */
  long critical; /* AT_BOUND, AT_ZERO: 0; FOUND: hi */
} vsm_bisect_step;

/* The next step of the search over [0, max_steps] (max_steps >= 0) after the n results
 * steps[i] (stable[i]: the run with that delay was stable), in the order they were run.
 * VSM_OK, or VSM_EINVAL when a result is not at the delay the search asked for, or comes
 * after the search was over. */
int vsm_bisect_next(long max_steps, size_t n, const long *steps, const bool *stable,
                    vsm_bisect_step *out);

#endif
