/* vsm_coord_collect: every node's states, sent in Report blocks, held by step in a ring of
 * c->ring steps until every node's row of a step is here, then recorded in step order into
 * the recorder (trajectory, metrics, summary), each recorded row also published on the trace
 * topic for observers. Samples of other runs, unknown nodes, steps outside the window or
 * repeated rows are dropped and counted. */
#include "vsm_coord_ctx.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_status.h"

void coord_on_report(void *ctx, const void *sample, int alive, double latency) {
  coord_ctx *c = ctx;
  (void)latency;
  const vsm_Report *m = sample;
  if (!alive)
    return; /* node liveliness is tracked on the Join topic */
  long idx = coord_index_of(c, m->node);
  if (m->run != c->run || idx < 0) {
    c->dropped_foreign++;
    return;
  }
  if (c->next_tick < 0) {
    c->dropped_bad++; /* no step has been granted yet */
    return;
  }
  const uint32_t nr = vsm_codec_report_n_rows(m);
  if (!c->rows) { /* the run has ended (coord_release_rows): every row is out of the window */
    c->dropped_bad += nr;
    return;
  }
  for (uint32_t k = 0; k < nr; k++) {
    const long long step = m->step + k;
    vsm_sample x;
    if (step < c->next_rec || step >= c->next_rec + c->ring || step > coord_last_step(c) ||
        !vsm_codec_report_row(m, k, &x)) {
      c->dropped_bad++;
      continue;
    }
    row_slot *r = &c->rows[step % c->ring];
    if (r->step != step) {
      r->step = step;
      r->have = 0;
      memset(r->got, 0, c->n);
    }
    if (r->got[idx]) {
      c->dropped_bad++;
      continue;
    }
    r->got[idx] = 1;
    r->have++;
    r->rows[idx] = x;
  }
}

/* The trace topic: the row just written to trajectory.csv, for observers. Never waits (a
 * stopped observer costs it samples, counted, not time). */
void coord_publish_trace(void *ctx, long step, double t, uint32_t node, const double v[7]) {
  coord_ctx *c = ctx;
  vsm_Trace tr = {c->run, node, step, t, v[0], v[1], v[2], v[3], v[4], v[5], v[6]};
  if (vsm_bus_try_write(c->bus, VSM_TOPIC_TRACE, &tr) != VSM_OK)
    c->trace_dropped++;
}

/* Record the steps every node's row is here for, in step order; *progressed = 1 if any. A
 * diverged run ends at the step it diverged (VSM_EUNSTABLE: c->final, the END tick tells the
 * nodes); any other error says so in c->lost_msg. */
int coord_record_steps(coord_ctx *c, int *progressed) {
  while (c->next_rec <= coord_last_step(c)) {
    row_slot *r = &c->rows[c->next_rec % c->ring];
    if (r->step != c->next_rec || r->have != c->n)
      break;
    int rc = vsm_recorder_push(&c->rec, (long)c->next_rec, r->rows);
    if (rc == VSM_EUNSTABLE) {
      snprintf(c->lost_msg, sizeof c->lost_msg, "diverged at t = %.6g s: stopped early",
               (double)c->next_rec * c->s->dt);
      c->final = c->next_rec; /* the END tick tells the nodes */
      return rc;
    }
    if (rc != VSM_OK) {
      snprintf(c->lost_msg, sizeof c->lost_msg, "recording step %lld failed: %s", c->next_rec,
               vsm_strstatus(rc));
      return rc;
    }
    r->step = -1;
    c->next_rec++;
    *progressed = 1;
  }
  return VSM_OK;
}

void coord_release_rows(coord_ctx *c) {
  for (int r = 0; c->rows && r < c->ring; r++) {
    free(c->rows[r].got);
    free(c->rows[r].rows);
  }
  free(c->rows);
  c->rows = NULL;
}
