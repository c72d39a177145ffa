/* vsm_node_writes: the lockstep's writes. A State, Stage or Report is written from wherever
 * node_advance() runs; a write that would block (the writer's history is full of unacknowledged
 * samples) must not block Cyclone's receive thread, which processes the acknowledgements: it is
 * kept as pending and the main thread writes it with the lock released. Report rows go out in
 * blocks, and at once when a wait drags, so the coordinator sees exactly who is behind. */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "vsm_cli.h"
#include "vsm_law.h"
#include "vsm_log.h"
#include "vsm_node_ctx.h"
#include "vsm_status.h"

/* Send the states gathered so far to the coordinator (a full block, the last step, or a wait
 * that is taking long: then the coordinator sees exactly which node is behind). */
int node_flush_report(node_ctx *c) {
  if (c->n_report == 0 || c->pending)
    return VSM_OK;
  vsm_Report rep;
  vsm_codec_report_encode(c->run, c->o->id, c->report_first, c->report, c->n_report, &rep);
  int rc = vsm_bus_try_write(c->bus, VSM_TOPIC_REPORT, &rep);
  if (rc == VSM_ETIMEOUT) {
    c->pending = PEND_REPORT; /* the main thread writes it, without the lock */
    return VSM_OK;
  }
  if (rc != VSM_OK)
    VSM_ERROR("publishing the report up to step %lld failed: %s", c->cur, vsm_strstatus(rc));
  else
    c->n_report = 0;
  return rc;
}

/* A State or Stage that could not go out at once: kept for the main thread (pending). */
int node_lockstep_write(node_ctx *c, vsm_topic t, const void *sample) {
  int rc = vsm_bus_try_write(c->bus, t, sample);
  if (rc != VSM_ETIMEOUT)
    return rc;
  if (t == VSM_TOPIC_STATE) {
    c->pend_state = *(const vsm_State *)sample;
    c->pending = PEND_STATE;
  } else {
    c->pend_stage = *(const vsm_Stage *)sample;
    c->pending = PEND_STAGE;
  }
  return VSM_OK;
}

/* The main thread's half of a write that would have blocked: with the lock released (the
 * receive thread must stay free to process the acknowledgements), wait for it to go out
 * (vsm_bus_write: up to 5 s). Called and returns with c->mu held. */
int node_write_pending(node_ctx *c) {
  const int kind = c->pending;
  vsm_State st = c->pend_state;
  vsm_Stage sg = c->pend_stage;
  vsm_Row rows[REPORT_BLOCK];
  const uint32_t nr = c->n_report;
  vsm_Report rep;
  vsm_codec_report_encode(c->run, c->o->id, c->report_first, rows, nr, &rep);
  memcpy(rows, c->report, nr * sizeof *rows);
  pthread_mutex_unlock(&c->mu);
  const int rc = kind == PEND_STATE   ? vsm_bus_write(c->bus, VSM_TOPIC_STATE, &st)
                 : kind == PEND_STAGE ? vsm_bus_write(c->bus, VSM_TOPIC_STAGE, &sg)
                                      : vsm_bus_write(c->bus, VSM_TOPIC_REPORT, &rep);
  pthread_mutex_lock(&c->mu);
  c->n_pending_writes++;
  if (rc != VSM_OK) {
    if (!c->failed) {
      c->failed = rc;
      snprintf(c->fail_msg, sizeof c->fail_msg, "publishing %s of step %lld failed: %s",
               kind == PEND_STATE ? "state" : kind == PEND_STAGE ? "stage angles" : "the report",
               kind == PEND_STATE ? st.step : kind == PEND_STAGE ? sg.step : c->report_first + nr - 1,
               vsm_strstatus(rc));
    }
    return rc;
  }
  if (kind == PEND_REPORT)
    c->n_report = 0; /* node_advance() stops while a write is pending: nothing was added */
  c->pending = PEND_NONE;
  return VSM_OK;
}
