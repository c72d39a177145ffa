/* vsm_coord_requests: run-time requests (vsm-inject): a power step (or pulse) on a node, a new
 * omega_ref, a stop. Each is answered once (by its id) with the step it applies at, or why
 * not: a step already granted cannot change, nor one at or after the end of the run (where a
 * disturbance or a reference change would act on nothing; a stop there is moot). What applies
 * goes into the plan (so the Ticks carry it) and into the events (events.csv). */
#include "vsm_coord_ctx.h"

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_log.h"
#include "vsm_status.h"

static int handled_before(coord_ctx *c, uint64_t id) {
  for (size_t k = 0; k < c->n_handled; k++)
    if (c->handled[k] == id)
      return 1;
  if (c->n_handled == c->cap_handled) {
    size_t nc = c->cap_handled ? 2 * c->cap_handled : 16;
    uint64_t *q = realloc(c->handled, nc * sizeof *q);
    if (!q)
      return 0;
    c->handled = q;
    c->cap_handled = nc;
  }
  c->handled[c->n_handled++] = id;
  return 0;
}

static void reply(coord_ctx *c, const vsm_Request *q, int status, const char *text, long long step,
                  const double *delta) {
  vsm_Reply r;
  memset(&r, 0, sizeof r);
  r.id = q->id;
  r.run = c->run;
  r.status = (uint8_t)status;
  r.text = (char *)(text ? text : "");
  r.step = step;
  r.t = (double)step * c->s->dt;
  vsm_Event *ev = calloc(c->n + 1, sizeof *ev);
  uint32_t ne = 0;
  for (size_t i = 0; ev && delta && i < c->n; i++) {
    if (delta[i] == 0.0)
      continue;
    ev[ne].step = step;
    ev[ne].node = c->s->nodes[i].id;
    ev[ne].dP = delta[i];
    ne++;
  }
  vsm_codec_reply_deltas(ev, ne, &r);
  int rc = vsm_bus_write(c->bus, VSM_TOPIC_REPLY, &r);
  if (rc != VSM_OK)
    VSM_WARN("cannot answer request %016llx: %s", (unsigned long long)q->id, vsm_strstatus(rc));
  free(ev);
}

/* The first step a request can still change: nothing at or after it has been granted. */
long long coord_earliest_step(const coord_ctx *c) { return c->next_tick < 0 ? 0 : c->next_tick; }

long long coord_last_step(const coord_ctx *c) { return c->final >= 0 ? c->final : LLONG_MAX / 4; }

void coord_request_stop(coord_ctx *c, long long step, const char *source) {
  if (step < coord_earliest_step(c))
    step = coord_earliest_step(c);
  if (c->final >= 0 && c->final <= step)
    return; /* ends sooner anyway */
  c->final = step;
  c->stop_requested = 1;
  vsm_recorder_set_final(&c->rec, (long)step);
  vsm_events_add(c->events, (long)step, VSM_EV_STOP, 0, 0.0, false, source);
  VSM_INFO("run %08x stops at t = %.3f s (step %lld) (%s)", (unsigned)c->run,
           (double)step * c->s->dt, step, source);
  coord_announce(c, c->next_tick < 0 ? 0 : 1);
}

/* Why an event at time t (at or after the end of a run with an end) is refused: a disturbance
 * or a reference change at the last step acts on no RK4 step, yet it would count in the
 * metrics (README, "Events at t_end"). Names the last step at which one still acts. */
static void at_end(const coord_ctx *c, char *why, size_t len, double t) {
  const double dt = c->s->dt;
  const long long last = c->final - 1, early = coord_earliest_step(c);
  if (last >= early)
    snprintf(why, len,
             "t = %.12g s is at or after the end of the run (t = %.12g s), where an event acts on "
             "nothing: the last step at which one still acts starts at t = %.12g s (step %lld)",
             t, (double)c->final * dt, (double)last * dt, last);
  else
    snprintf(why, len,
             "t = %.12g s is at or after the end of the run (t = %.12g s), where an event acts on "
             "nothing, and no step before the end can still change",
             t, (double)c->final * dt);
}

void coord_on_request(void *ctx, const void *sample, int alive, double latency) {
  coord_ctx *c = ctx;
  const vsm_Request *q = sample;
  (void)latency;
  if (!alive || q->run != c->run || handled_before(c, q->id))
    return;
  char why[320];
  const char *src = q->source && q->source[0] ? q->source : "request";
  if (c->finished) {
    reply(c, q, 1, "the run has finished", -1, NULL);
    return;
  }
  const long long lim = coord_last_step(c), early = coord_earliest_step(c);
  long long step = early;
  if (!isfinite(q->value) || !isfinite(q->at) || !isfinite(q->in_s) || !isfinite(q->duration) ||
      q->duration < 0) {
    reply(c, q, 1, "value, at, in and duration must be finite (duration >= 0)", -1, NULL);
    return;
  }
  /* times become steps only once they are known to fit (llround of a huge value is UB) */
  const double dt = c->s->dt;
  if (q->at >= 0) {
    if (q->at / dt > (double)lim + 0.5) {
      if (q->kind == 2) { /* a stop after the end: the run ends sooner anyway */
        coord_request_stop(c, lim, src);
        reply(c, q, 0, NULL, c->final, NULL);
        return;
      }
      if (c->final < 0)
        snprintf(why, sizeof why,
                 "t = %g s is beyond what this open-ended run can reach (it counts up to step "
                 "%lld, t = %g s)",
                 q->at, lim, (double)lim * dt);
      else
        at_end(c, why, sizeof why, q->at);
      reply(c, q, 1, why, -1, NULL);
      return;
    }
    step = llround(q->at / dt);
    if (step < early) {
      snprintf(why, sizeof why,
               "t = %.3f s (step %lld) has already passed: the earliest step that can still change "
               "is %lld (t = %.3f s)",
               q->at, step, early, (double)early * dt);
      reply(c, q, 1, why, -1, NULL);
      return;
    }
  } else if (q->in_s >= 0) {
    if (q->in_s / dt > (double)(lim - c->next_rec) + 0.5) {
      step = lim + 1;
    } else {
      step = c->next_rec + llround(q->in_s / dt);
      if (step < early)
        step = early;
    }
  }
  /* a stop may land on the last step; a disturbance or a reference change there (or later)
   * would act on nothing */
  if (step > lim || (q->kind != 2 && c->final >= 0 && step >= c->final)) {
    if (q->kind == 2) {
      coord_request_stop(c, lim, src);
      reply(c, q, 0, NULL, c->final, NULL);
      return;
    }
    if (c->final < 0)
      snprintf(why, sizeof why,
               "that is beyond what this open-ended run can reach (it counts up to step %lld, t = "
               "%g s)",
               lim, (double)lim * dt);
    else
      at_end(c, why, sizeof why, (double)step * dt);
    reply(c, q, 1, why, -1, NULL);
    return;
  }
  if (q->kind == 0) {
    long idx = coord_index_of(c, q->node);
    if (idx < 0) {
      char ids[128];
      (void)coord_id_list(c, ids, sizeof ids);
      snprintf(why, sizeof why, "node %u is not in the run (nodes %s)", (unsigned)q->node, ids);
      reply(c, q, 1, why, -1, NULL);
      return;
    }
    double *delta = calloc(c->n, sizeof *delta), *undo = calloc(c->n, sizeof *undo);
    int rc = delta && undo ? vsm_plan_add_disturbance(c->plan, (long)step, (size_t)idx, q->value,
                                                      q->balanced, delta)
                           : VSM_ENOMEM;
    if (rc == VSM_OK)
      rc = vsm_events_add(c->events, (long)step, VSM_EV_DP, q->node, q->value, q->balanced, src);
    const int end_fits = q->duration / c->s->dt <= (double)(lim - step);
    const long long end = end_fits ? step + llround(q->duration / c->s->dt) : lim + 1;
    if (rc == VSM_OK && q->duration > 0 && end < lim) { /* an end at the last step acts on nothing */
      char s2[96];
      snprintf(s2, sizeof s2, "%s (pulse end)", src);
      rc = vsm_plan_add_disturbance(c->plan, (long)end, (size_t)idx, -q->value, q->balanced, undo);
      if (rc == VSM_OK)
        rc = vsm_events_add(c->events, (long)end, VSM_EV_DP, q->node, -q->value, q->balanced, s2);
    }
    if (rc != VSM_OK) {
      reply(c, q, 1, "out of memory", -1, NULL);
    } else {
      /* the metrics count from the run's first disturbance, as a replay of this run will */
      c->rec.m.t0 = c->plan->t_first;
      VSM_INFO("applied at step %lld: node %u dP = %+g%s (%s)", step, (unsigned)q->node, q->value,
               q->balanced ? ", balanced" : "", src);
      reply(c, q, 0, NULL, step, delta);
    }
    free(delta);
    free(undo);
  } else if (q->kind == 1) {
    if (vsm_plan_add_ref_override(c->plan, (long)step, q->value) != VSM_OK ||
        vsm_events_add(c->events, (long)step, VSM_EV_OMEGA_REF, 0, q->value, false, src) != VSM_OK) {
      reply(c, q, 1, "out of memory", -1, NULL);
      return;
    }
    VSM_INFO("applied at step %lld: omega_ref = %g (%s)", step, q->value, src);
    reply(c, q, 0, NULL, step, NULL);
  } else if (q->kind == 2) {
    coord_request_stop(c, step, src);
    reply(c, q, 0, NULL, c->final, NULL);
  } else {
    reply(c, q, 1, "unknown request kind", -1, NULL);
  }
}
