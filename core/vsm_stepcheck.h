/* vsm_stepcheck: can the scenario's fixed step integrate its dynamics? (issue 20: an sg node
 * with T_g = 1e-9 s at dt = 1 ms ended "unstable" and vsm-analyze called it stable; droop with
 * tau_f = 1e-12 reached 5.7e38, both without a word.)
 *
 * The network is linearised at its initial equilibrium and, when there is one, at the
 * post-disturbance equilibrium (vsm_analysis, without delay); every decaying mode lambda must
 * have dt lambda inside classical RK4's stability region (vsm_rk4_region.h), or the scheme
 * makes it grow, however stable the system is. The worst mode is named by the states that
 * take part most in it (participation factors) with the largest dt that would integrate every
 * mode. Used by vsm-coordinator (--check, --dds-layout, a run: so run_scenario.sh warns before
 * anything starts) and vsm-analyze. A warning, not a refusal: the run is the user's to make. */
#ifndef VSM_STEPCHECK_H
#define VSM_STEPCHECK_H

#include <stddef.h>

#include "vsm_plan.h"

typedef struct {
  size_t outside;   /* decaying modes that dt leaves outside RK4's region (0: integrable) */
  double dt_needed; /* the largest dt that integrates every mode, s (INFINITY: none limits it) */
  double re, im;    /* the worst mode (outside > 0) */
  char states[192]; /* its states taking part most, e.g. "p_m3 100%" (empty without factors) */
} vsm_stepcheck;

/* Check plan's scenario at its dt. VSM_OK with *r filled, or a status (VSM_ENOMEM, VSM_EINVAL
 * when it cannot be linearised, VSM_ENOCONV) with *r saying nothing is outside. */
int vsm_stepcheck_run(const vsm_plan *plan, vsm_stepcheck *r);

/* The warning's text (no program prefix): "FILE: dt = 0.001 s leaves classical RK4's stability
 * region ... lambda = -1e+09 1/s (states p_m3 100%) ... needs dt <= 2.785e-09 s". */
void vsm_stepcheck_text(const vsm_plan *plan, const vsm_stepcheck *r, char *buf, size_t len);

#endif
