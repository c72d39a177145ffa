/* vsm_stepcheck: the step against RK4's stability region; see vsm_stepcheck.h. */
#include "vsm_stepcheck.h"

#include <gsl/gsl_errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_analysis.h"
#include "vsm_rk4_region.h"
#include "vsm_status.h"

#define N_STATES 3        /* states named per mode */
#define STATE_MIN 0.10    /* ... each taking at least this part (the first one always) */

/* One equilibrium: its modes' check into *r if its dt_needed is the smaller. */
static int check_at(const vsm_plan *p, const double *theta, size_t dim, double *A0, double *A1,
                    double *A, vsm_mode *modes, double *re, double *im, vsm_stepcheck *r,
                    int *worst_here, size_t *worst_k, size_t *n_modes) {
  const vsm_scenario *s = p->s;
  int rc = vsm_analysis_linearise_phi(p->n, p->params, s->K, s->lossy ? s->phi : NULL, theta,
                                      A0, A1);
  if (rc != VSM_OK)
    return rc;
  for (size_t k = 0; k < dim * dim; k++)
    A[k] = A0[k] + A1[k];
  size_t count = 0;
  if ((rc = vsm_analysis_modes(dim, A, modes, &count, NULL)) != VSM_OK)
    return rc;
  for (size_t k = 0; k < count; k++) {
    re[k] = modes[k].re;
    im[k] = modes[k].im;
  }
  size_t w;
  double need;
  const size_t bad = vsm_rk4_check(s->dt, count, re, im, &w, &need);
  *worst_here = 0;
  if (need < r->dt_needed) { /* when bad, the worst mode is the one that sets need */
    r->dt_needed = need;
    if (bad) {
      r->outside = bad;
      r->re = re[w];
      r->im = im[w];
      *worst_here = 1;
      *worst_k = w;
      *n_modes = count;
    }
  }
  return VSM_OK;
}

int vsm_stepcheck_run(const vsm_plan *p, vsm_stepcheck *r) {
  memset(r, 0, sizeof *r);
  r->dt_needed = INFINITY;
  const size_t dim = vsm_analysis_dim(p->n, p->params);
  if (dim == 0)
    return VSM_EINVAL;
  gsl_error_handler_t *old = gsl_set_error_handler_off(); /* a status, not an abort */
  double *A0 = malloc(dim * dim * sizeof *A0), *A1 = malloc(dim * dim * sizeof *A1);
  double *A = malloc(dim * dim * sizeof *A), *re = malloc(dim * sizeof *re);
  double *im = malloc(dim * sizeof *im), *pf = malloc(dim * sizeof *pf);
  vsm_mode *modes = malloc(dim * sizeof *modes);
  vsm_analysis_state *st = malloc(dim * sizeof *st);
  int rc = VSM_ENOMEM;
  if (!A0 || !A1 || !A || !re || !im || !pf || !modes || !st)
    goto done;
  const double *eq[2] = {p->theta0, p->have_final_eq ? p->theta_final_eq : NULL};
  for (int e = 0; e < 2; e++) {
    if (!eq[e])
      continue;
    int here = 0;
    size_t wk = 0, nm = 0;
    if ((rc = check_at(p, eq[e], dim, A0, A1, A, modes, re, im, r, &here, &wk, &nm)) != VSM_OK)
      goto done;
    if (!here)
      continue;
    /* name the worst mode by its states (A still holds this equilibrium's matrix) */
    vsm_mode m = modes[wk];
    r->states[0] = 0;
    if (vsm_analysis_participation(dim, A, &m, 1, pf) == VSM_OK) {
      vsm_analysis_states(p->n, p->params, st);
      int taken[N_STATES] = {-1, -1, -1};
      size_t used = 0;
      for (int c = 0; c < N_STATES; c++) {
        int best = -1;
        for (size_t j = 0; j < dim; j++) {
          int t = 0;
          for (int q = 0; q < c; q++)
            t |= taken[q] == (int)j;
          if (!t && (best < 0 || pf[j] > pf[best]))
            best = (int)j;
        }
        if (best < 0 || (c > 0 && pf[best] < STATE_MIN))
          break;
        taken[c] = best;
        used += (size_t)snprintf(r->states + used, sizeof r->states - used, "%s%s%u %.0f%%",
                                 c ? ", " : "", vsm_law_state_name(st[best].kind),
                                 p->s->nodes[st[best].node].id, 100.0 * pf[best]);
        if (used >= sizeof r->states)
          break;
      }
    }
  }
  rc = VSM_OK;
done:
  if (rc != VSM_OK) {
    r->outside = 0;
    r->dt_needed = INFINITY;
  }
  free(st);
  free(modes);
  free(pf);
  free(im);
  free(re);
  free(A);
  free(A1);
  free(A0);
  gsl_set_error_handler(old);
  return rc;
}

void vsm_stepcheck_text(const vsm_plan *p, const vsm_stepcheck *r, char *buf, size_t len) {
  const double dt = p->s->dt;
  char lam[64];
  if (r->im != 0.0)
    snprintf(lam, sizeof lam, "%.4g %c %.4gi 1/s", r->re, r->im < 0 ? '-' : '+', fabs(r->im));
  else
    snprintf(lam, sizeof lam, "%.4g 1/s", r->re);
  snprintf(buf, len,
           "%s: dt = %g s leaves classical RK4's stability region (|R(dt lambda)| > 1) for %zu "
           "decaying mode%s: the fastest, lambda = %s%s%s%s, grows in the integration although "
           "it decays; integrating it needs dt <= %.4g s",
           p->s->path, dt, r->outside, r->outside == 1 ? "" : "s", lam,
           r->states[0] ? " (states " : "", r->states, r->states[0] ? ")" : "", r->dt_needed);
}
