/* vsm_run: the description of one run; see vsm_run.h. */
#include "vsm_run.h"

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_place.h"
#include "vsm_recorder.h"
#include "vsm_status.h"

/* --t-end T: a whole number of the scenario's steps. The scenario then ends at T (open-ended:
 * never). */
static int set_t_end(vsm_scenario *s, double t_end, char *err, size_t errlen) {
  if (isinf(t_end)) {
    s->t_end = INFINITY;
    s->steps = LONG_MAX / 4;
    return VSM_OK;
  }
  const double q = t_end / s->dt;
  const double k = floor(q + 0.5);
  if (k < 1 || fabs(q - k) > 1e-9 * fmax(1.0, k)) {
    snprintf(err, errlen,
             "--t-end must be a whole number of steps of dt = %g (got %g); nearest valid values "
             "are %.15g and %.15g",
             s->dt, t_end, fmax(1.0, floor(q)) * s->dt, fmax(1.0, ceil(q)) * s->dt);
    return VSM_EINVAL;
  }
  /* an event at the new end would act on no step and yet count in the metrics, as one at the
   * scenario's own t_end would (refused when it is parsed): refused the same way. Events after
   * a shorter end never happen, and count nowhere. */
  for (size_t i = 0; i < s->n_dist + s->n_ref; i++) {
    const int dist = i < s->n_dist;
    const size_t j = dist ? i : i - s->n_dist;
    if ((dist ? s->dist[j].step : s->ref[j].step) == (long)k) {
      snprintf(err, errlen,
               "--t-end %g is the time of %s[%zu]: an event at the end of the run acts on nothing "
               "(the last step at which an event still acts starts at t = %.15g); end the run a "
               "step later",
               t_end, dist ? "disturbances" : "omega_ref", j, (double)(k - 1) * s->dt);
      return VSM_EINVAL;
    }
  }
  s->t_end = t_end;
  s->steps = (long)k;
  return VSM_OK;
}

/* The outputs of `steps` steps must fit the output limit (unless forced); t is the end shown. */
static int check_size(const vsm_run_request *q, const vsm_scenario *s, double steps, double t,
                      char *err, size_t errlen) {
  const double bytes = vsm_recorder_estimate_bytes(steps, s->output_every, s->n);
  if (q->force_size || !(bytes > VSM_OUTPUT_LIMIT))
    return VSM_OK;
  snprintf(err, errlen,
           "%s: the outputs would take about %.3g GB (t_end %g s, output_interval %g s, %zu "
           "nodes), more than the %.0f GB limit: use a longer output_interval or a shorter "
           "t_end, or give --force-size",
           q->scenario, bytes / 1e9, t, s->output_interval, s->n, VSM_OUTPUT_LIMIT / 1e9);
  return VSM_EINVAL;
}

/* The replay's events: they replace the scenario's disturbances, and its first stop ends the
 * run where the recorded one ended. Read before the plan is built (the stop sets the length
 * the plan is derived for); the caller shows a read error after the plan's own. */
static int read_replay(const vsm_run_request *q, vsm_run *r, char *err, size_t errlen) {
  long stop = -1;
  const int rc = vsm_events_read_csv(q->replay, &r->events, err, errlen);
  if (rc != VSM_OK)
    return rc;
  for (size_t k = 0; k < r->events.n; k++)
    if (r->events.v[k].kind == VSM_EV_STOP && (stop < 0 || r->events.v[k].step < stop))
      stop = r->events.v[k].step;
  if (stop >= 0) {
    r->s.steps = stop;
    r->s.t_end = (double)stop * r->s.dt;
  }
  return VSM_OK;
}

int vsm_run_describe(const vsm_run_request *q, vsm_run *r, char *err, size_t errlen) {
  char rerr[1024] = "";
  int read_rc = VSM_OK;
  memset(r, 0, sizeof *r);
  int rc = q->text ? vsm_scenario_parse(q->text, q->text_len, q->scenario, &r->s, err, errlen)
                   : vsm_scenario_load(q->scenario, &r->s, err, errlen);
  if (rc != VSM_OK)
    return rc;
  if (!isnan(q->t_end) && (rc = set_t_end(&r->s, q->t_end, err, errlen)) != VSM_OK)
    goto fail;
  if (q->size_rule == VSM_RUN_SIZE_ASKED && !isinf(r->s.t_end) &&
      (rc = check_size(q, &r->s, (double)r->s.steps, (double)r->s.steps * r->s.dt, err, errlen)) !=
          VSM_OK)
    goto fail;
  if (q->admit && q->admit(&r->s, q->admit_arg, err, errlen) != 0) {
    rc = VSM_EINVAL;
    goto fail;
  }
  if (q->replay)
    read_rc = read_replay(q, r, rerr, sizeof rerr);
  r->final = isinf(r->s.t_end) ? -1 : r->s.steps;
  if ((rc = vsm_plan_build(&r->s, &r->plan, err, errlen)) != VSM_OK)
    goto fail;
  if (q->replay) {
    long stop = -1;
    if ((rc = read_rc) != VSM_OK) {
      snprintf(err, errlen, "%s", rerr);
      goto fail;
    }
    if ((rc = vsm_events_apply(&r->events, q->replay, &r->plan, &stop, err, errlen)) != VSM_OK)
      goto fail;
    if (r->final < 0) {
      snprintf(err, errlen, "%s: an open-ended run can only be replayed from a file with a stop event",
               q->replay);
      rc = VSM_EINVAL;
      goto fail;
    }
  } else if ((rc = vsm_events_add_scenario(&r->events, &r->s)) != VSM_OK) {
    snprintf(err, errlen, "out of memory");
    goto fail;
  }
  if (q->size_rule == VSM_RUN_SIZE_RUN && !isinf(r->s.t_end) &&
      (rc = check_size(q, &r->s, (double)r->s.steps, r->s.t_end, err, errlen)) != VSM_OK)
    goto fail;
  return VSM_OK;
fail:
  vsm_run_free(r);
  return rc;
}

int vsm_run_layout(vsm_run *r, unsigned ncpu, char *err, size_t errlen) {
  const vsm_plan *p = &r->plan;
  const size_t n = r->s.n;
  /* with the one-round exchange a node also hears its neighbours' neighbours */
  const int hop = p->exchange == VSM_EXCHANGE_ONE_ROUND;
  unsigned char *peer = calloc(n + 1, 1);
  size_t cap = 0, used = 0;
  r->peer_off = calloc(n + 1, sizeof *r->peer_off);
  if (!peer || !r->peer_off)
    goto nomem;
  for (size_t i = 0; i < n; i++) {
    memset(peer, 0, n + 1);
    if (p->relay) /* through the relay (index n, position n + 1) a node talks to it alone */
      peer[n] = 1;
    for (size_t e = p->nb_off[i]; !p->relay && e < p->nb_off[i + 1]; e++) {
      const size_t j = p->nb_idx[e];
      peer[j] = 1;
      for (size_t f = p->nb_off[j]; hop && f < p->nb_off[j + 1]; f++)
        peer[p->nb_idx[f]] = 1;
    }
    peer[i] = 0;
    r->peer_off[i] = used;
    for (size_t j = 0; j <= n; j++) {
      if (!peer[j])
        continue;
      if (used == cap) {
        const size_t nc = cap ? 2 * cap : n + 16;
        size_t *v = realloc(r->peer_idx, nc * sizeof *v);
        if (!v)
          goto nomem;
        r->peer_idx = v;
        cap = nc;
      }
      r->peer_idx[used++] = j;
    }
  }
  r->peer_off[n] = used;
  free(peer);
  peer = NULL;
  /* --cpus N: 0..B-1 for B blocks of the coupling graph, B = vsm_place_blocks(n, N) <= N */
  if (ncpu && (!(r->slot = calloc(n + 1, sizeof *r->slot)) ||
               vsm_place(n, p->nb_off, p->nb_idx, vsm_place_blocks(n, ncpu), r->slot) != 0)) {
    snprintf(err, errlen, "out of memory placing %zu nodes on %u CPUs", n, ncpu);
    return VSM_ENOMEM;
  }
  return VSM_OK;
nomem:
  free(peer);
  snprintf(err, errlen, "out of memory computing the discovery layout of %zu nodes", n);
  return VSM_ENOMEM;
}

int vsm_run_layout_sized(vsm_run *r, unsigned nblocks, const size_t *sizes, char *err,
                         size_t errlen) {
  const int rc = vsm_run_layout(r, 0, err, errlen);
  if (rc != VSM_OK)
    return rc;
  if (!(r->slot = calloc(r->s.n + 1, sizeof *r->slot)) ||
      vsm_place_sized(r->s.n, r->plan.nb_off, r->plan.nb_idx, nblocks, sizes, r->slot) != 0) {
    snprintf(err, errlen, "out of memory placing %zu nodes in %u blocks", r->s.n, nblocks);
    return VSM_ENOMEM;
  }
  return VSM_OK;
}

void vsm_run_free(vsm_run *r) {
  vsm_events_free(&r->events);
  vsm_plan_free(&r->plan);
  vsm_scenario_free(&r->s);
  free(r->peer_off);
  free(r->peer_idx);
  free(r->slot);
  memset(r, 0, sizeof *r);
}
