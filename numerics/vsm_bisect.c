/* vsm_bisect: the critical-delay search's decisions (see vsm_bisect.h). */
#include "vsm_bisect.h"

#include "vsm_status.h"

int vsm_bisect_next(long max_steps, size_t n, const long *steps, const bool *stable,
                    vsm_bisect_step *out) {
  if (max_steps < 0 || !out || (n && (!steps || !stable)))
    return VSM_EINVAL;
  vsm_bisect_step s = {.kind = VSM_BISECT_RUN, .next = max_steps};
  for (size_t i = 0; i < n; i++) {
    if (s.kind != VSM_BISECT_RUN || steps[i] != s.next)
      return VSM_EINVAL;
    if (i == 0) { /* the run at the bound */
      if (stable[i]) {
        s.kind = VSM_BISECT_NONE;
        continue;
      }
      s.hi = max_steps;
      if (max_steps == 0) {
        s.kind = VSM_BISECT_AT_BOUND;
        s.critical = 0;
        continue;
      }
      s.next = 0;
      continue;
    }
    if (i == 1) { /* the run at 0 */
      if (!stable[i]) {
        s.kind = VSM_BISECT_AT_ZERO;
        s.critical = 0;
        continue;
      }
      s.lo = 0;
    } else if (stable[i]) {
      s.lo = steps[i];
    } else {
      s.hi = steps[i];
    }
    s.bracket = true;
    if (s.hi - s.lo <= 1) {
      s.kind = VSM_BISECT_FOUND;
      s.critical = s.hi;
      continue;
    }
    s.next = (s.lo + s.hi) / 2;
  }
  *out = s;
  return VSM_OK;
}
