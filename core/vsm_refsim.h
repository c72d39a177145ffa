/* vsm_refsim: the in-process reference run. The same plan, the same per-step order of
 * operations as a node process (apply the step's power increments, report the state, advance
 * with the two RK4 rounds), but all nodes in one loop and no DDS. */
#ifndef VSM_REFSIM_H
#define VSM_REFSIM_H

#include "vsm_plan.h"
#include "vsm_recorder.h"

/* Run all steps of the plan into the recorder. Returns VSM_EUNSTABLE when the run diverged
 * and was stopped early (the recorder holds it up to that step). */
int vsm_refsim_run(const vsm_plan *plan, vsm_recorder *rec);

#endif
