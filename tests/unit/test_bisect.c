/* vsm_bisect: the critical-delay search asks for the bound, then 0, then each bracket's
 * midpoint, and stops at a bracket one step wide; every early end; results that are not the
 * runs it asked for are refused. */
#include <stdbool.h>

#include "vsm_bisect.h"
#include "vsm_status.h"
#include "vsm_test.h"

/* Run the search against an oracle "unstable from `crit` steps on" (crit > max: never);
 * return the final step and the number of runs. */
static vsm_bisect_step search(long max, long crit, size_t *runs) {
  long steps[64];
  bool stable[64];
  size_t n = 0;
  vsm_bisect_step s;
  for (;;) {
    int rc = vsm_bisect_next(max, n, steps, stable, &s);
    CHECK(rc == VSM_OK, "max %ld crit %ld after %zu runs: %d", max, crit, n, rc);
    if (rc != VSM_OK || s.kind != VSM_BISECT_RUN || n == 64)
      break;
    if (n >= 2)
      CHECK(s.bracket && s.next == (s.lo + s.hi) / 2 && s.lo < s.next && s.next < s.hi,
            "midpoint %ld of [%ld, %ld]", s.next, s.lo, s.hi);
    else
      CHECK(!s.bracket && s.next == (n == 0 ? max : 0), "run %zu at %ld", n, s.next);
    steps[n] = s.next;
    stable[n] = s.next < crit;
    n++;
  }
  *runs = n;
  return s;
}

int main(void) {
  size_t runs;
  vsm_bisect_step s;

  /* the first run is the bound; with no results there is no bracket */
  CHECK(vsm_bisect_next(100, 0, NULL, NULL, &s) == VSM_OK && s.kind == VSM_BISECT_RUN &&
            s.next == 100 && !s.bracket,
        "first: kind %d next %ld", s.kind, s.next);

  /* the delay_sweep test's fixture: 100 steps, unstable from 52 */
  s = search(100, 52, &runs);
  CHECK(s.kind == VSM_BISECT_FOUND && s.critical == 52 && s.lo == 51 && s.hi == 52,
        "found %d: %ld [%ld, %ld]", s.kind, s.critical, s.lo, s.hi);
  CHECK(runs == 2 + 7, "runs %zu", runs); /* 100 -> 50 -> 75 -> 62 -> 56 -> 53 -> 51 -> 52 */

  /* every critical delay in 1..max is found to the step, for several bounds */
  for (long max = 1; max <= 40; max++)
    for (long crit = 1; crit <= max; crit++) {
      s = search(max, crit, &runs);
      CHECK(s.kind == VSM_BISECT_FOUND && s.critical == crit && s.hi == crit && s.lo == crit - 1,
            "max %ld crit %ld: kind %d critical %ld", max, crit, s.kind, s.critical);
    }

  /* stable at the bound: no critical delay, one run */
  s = search(100, 101, &runs);
  CHECK(s.kind == VSM_BISECT_NONE && runs == 1, "none: kind %d runs %zu", s.kind, runs);
  /* unstable at 0 (and at the bound): 0, two runs */
  s = search(100, 0, &runs);
  CHECK(s.kind == VSM_BISECT_AT_ZERO && s.critical == 0 && runs == 2, "zero: kind %d runs %zu",
        s.kind, runs);
  /* a bound of 0: one run decides */
  s = search(0, 0, &runs);
  CHECK(s.kind == VSM_BISECT_AT_BOUND && s.critical == 0 && runs == 1, "bound 0 unstable: %d",
        s.kind);
  s = search(0, 1, &runs);
  CHECK(s.kind == VSM_BISECT_NONE && runs == 1, "bound 0 stable: %d", s.kind);
  /* a bound of 1: the bound and 0 bracket it already */
  s = search(1, 1, &runs);
  CHECK(s.kind == VSM_BISECT_FOUND && s.lo == 0 && s.hi == 1 && runs == 2, "bound 1: %d %zu",
        s.kind, runs);

  /* refused: a result not at the delay asked for, one after the end, a negative bound */
  long st[3] = {50, 0, 50};
  bool sb[3] = {false, true, true};
  CHECK(vsm_bisect_next(100, 1, st, sb, &s) == VSM_EINVAL, "first result not at the bound");
  st[0] = 100;
  st[1] = 3;
  CHECK(vsm_bisect_next(100, 2, st, sb, &s) == VSM_EINVAL, "second result not at 0");
  st[1] = 0;
  st[2] = 49;
  CHECK(vsm_bisect_next(100, 3, st, sb, &s) == VSM_EINVAL, "third result not at the midpoint");
  sb[0] = true; /* stable at the bound: over */
  st[1] = 0;
  CHECK(vsm_bisect_next(100, 2, st, sb, &s) == VSM_EINVAL, "a result after the end");
  CHECK(vsm_bisect_next(-1, 0, NULL, NULL, &s) == VSM_EINVAL, "negative bound");
  return vsm_test_done();
}
