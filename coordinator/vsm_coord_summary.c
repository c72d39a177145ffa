/* vsm_coord_summary: the end of a run and its summary. A run that completed (or diverged: a
 * result, not a failure) ends with an END tick, then the coordinator waits up to 5 s for every
 * node's goodbye (its links' latencies); any other ends with an ABORT tick and the reason.
 * Then the events that applied (a stop or an early end cuts the rest) go to events.csv and,
 * with the latencies, the foreign endpoints and the drop counts, into summary.json; the last
 * Status and RunInfo say it ended, and the power-sharing table goes to stdout. */
#include "vsm_coord_ctx.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_cli.h"
#include "vsm_log.h"
#include "vsm_network.h"
#include "vsm_status.h"

/* Let the nodes see the end before our writers go away; they report latencies. */
static void wait_for_goodbyes(coord_ctx *c) {
  const double deadline = vsm_cli_now() + 5.0;
  while (!coord_all_left(c) && vsm_cli_now() < deadline && *c->o->stop <= c->signals_seen) {
    if (coord_drain(c) != VSM_OK)
      break;
    if (!coord_all_left(c))
      vsm_bus_wait(c->bus, 0.1);
  }
  if (!coord_all_left(c)) {
    char miss[256];
    coord_missing_nodes(c, 2, miss, sizeof miss);
    VSM_WARN("node(s) %s did not confirm the end of the run within 5 s", miss);
  }
}

/* After the END or ABORT tick: what the lockstep held goes before the nodes leave (each leaving
 * adds to Cyclone's memory for a moment, the goodbyes bring their latencies, and the summary
 * needs memory too): the rows' ring, and the watch on discovery (its last finds kept). The
 * coordinator's highest memory at 118 nodes all-to-all was this moment (bench/README.md). */
static void let_go(coord_ctx *c) {
  coord_release_rows(c);
  if (c->watching) {
    (void)vsm_bus_take_endpoints(c->bus, coord_on_endpoint, c);
    vsm_bus_unwatch(c->bus);
    c->watching = 0;
  }
}

/* The END or ABORT tick for the lockstep's status rc, and the summary's status and reason. */
static void end_run(coord_ctx *c, int rc, double wall, vsm_recorder_final *fin) {
  if (rc == VSM_OK || rc == VSM_EUNSTABLE) {
    /* END: the nodes exit 0; a diverged run is a result, not a failure */
    int wrc = coord_publish_tick(c, c->next_rec, 0, 1, rc == VSM_OK ? NULL : c->lost_msg);
    if (wrc != VSM_OK)
      VSM_WARN("could not publish the end of the run: %s", vsm_strstatus(wrc));
    if (rc == VSM_OK) {
      VSM_INFO("run %08x: %lld steps done in %.3f s", (unsigned)c->run, c->final, wall);
      if (c->signals_seen) { /* an open-ended run stopped by a signal: say which */
        snprintf(c->lost_msg, sizeof c->lost_msg, "stopped at step %lld: %s", c->final, c->sig_msg);
        fin->reason = c->lost_msg;
      }
    } else {
      VSM_WARN("run %08x %s", (unsigned)c->run, c->lost_msg);
      fin->status = "unstable";
      fin->reason = c->lost_msg;
    }
    let_go(c);
    wait_for_goodbyes(c);
  } else {
    if (!c->lost_msg[0])
      snprintf(c->lost_msg, sizeof c->lost_msg, "%s", vsm_strstatus(rc));
    VSM_ERROR("run %08x aborted at step %lld: %s", (unsigned)c->run, c->next_rec, c->lost_msg);
    int wrc = coord_publish_tick(c, c->next_rec, 0, 2, c->lost_msg);
    if (wrc != VSM_OK)
      VSM_WARN("could not publish the abort: %s", vsm_strstatus(wrc));
    fin->status = "aborted";
    fin->reason = c->lost_msg;
    let_go(c);
  }
}

typedef struct {
  const coord_ctx *c;
  const size_t *off; /* [n + 1]: node i's links are off[i] .. off[i + 1] */
} lat_ctx;

/* Link k of all the nodes' goodbyes, in node order (vsm_recorder_final.latency_get). */
static void latency_at(const void *ctx, size_t k, vsm_link_latency *out) {
  const lat_ctx *u = ctx;
  const size_t i = vsm_csr_row(u->off, u->c->n, k);
  const node_slot *ns = &u->c->nodes[i];
  const size_t q = k - u->off[i];
  if (ns->lat_every) { /* the relay's Bundles: every link alike, in the plan's order */
    const vsm_plan *p = u->c->plan;
    *out = ns->lat[0];
    out->from = p->s->nodes[p->nb_idx[p->nb_off[i] + q]].id;
  } else {
    *out = ns->lat[q];
  }
}

/* events.csv and summary.json in out: VSM_OK or VSM_EIO (said). */
static int write_summary(coord_ctx *c, vsm_recorder_final *fin, const char *out) {
  char err[1024];
  int rc = VSM_OK;
  /* the links' latencies straight from each node's goodbye (a node that never said goodbye
   * has none): lat_off[i] is where node i's start, so no merged copy is made */
  size_t *lat_off = calloc(c->n + 1, sizeof *lat_off), n_every = 0;
  for (size_t i = 0; lat_off && i < c->n; i++) {
    lat_off[i + 1] = lat_off[i] + c->nodes[i].n_lat;
    n_every += c->nodes[i].lat_every ? 1 : 0;
  }
  if (n_every)
    VSM_INFO("latencies: %zu of %zu nodes said them once for all their links (the relay's Bundles)",
             n_every, c->n);
  for (size_t i = 0; i < c->n; i++)
    c->dropped_bad += c->nodes[i].dropped;
  c->dropped_bad += c->relay.dropped; /* the relay's strays (its goodbye), as a node's */
  lat_ctx lc = {c, lat_off};
  if (lat_off) {
    fin->n_latency = lat_off[c->n];
    fin->latency_get = latency_at;
    fin->latency_ctx = &lc;
  }
  fin->events = c->events;
  fin->dropped_foreign = c->dropped_foreign;
  fin->dropped_invalid = c->dropped_bad;
  vsm_foreign_endpoint *fe = calloc(c->n_foreign + 1, sizeof *fe);
  for (size_t k = 0; fe && k < c->n_foreign; k++, fin->n_foreign++) {
    fe[k].topic = c->foreign[k].topic;
    fe[k].kind = c->foreign[k].reader ? "reader" : "writer";
    fe[k].participant = c->foreign[k].participant;
    fe[k].guid = c->foreign[k].guid;
  }
  fin->foreign = fe;
  if (c->n_foreign)
    VSM_WARN("%zu foreign endpoint(s) on the run's lockstep topics (summary.json: foreign_endpoints)",
             c->n_foreign);
  if (c->trace_dropped)
    VSM_INFO("%llu trace samples were not written: an observer fell behind", c->trace_dropped);
  if (c->dropped_foreign || c->dropped_bad)
    VSM_INFO("dropped %llu samples of other runs/unknown nodes and %llu out-of-window or invalid",
             c->dropped_foreign, c->dropped_bad);
  /* events after the last recorded step (a stop, an early end) never applied */
  vsm_events_trim(c->events, c->rec.last_step);
  vsm_plan_trim(c->plan, c->rec.last_step);
  vsm_plan_update_final_eq(c->plan);
  char evpath[4200];
  snprintf(evpath, sizeof evpath, "%s/events.csv", out);
  if (vsm_events_write_csv(c->events, c->s->dt, evpath, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    rc = VSM_EIO;
  }
  if (vsm_recorder_finish(&c->rec, fin, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    rc = VSM_EIO;
  }
  free(lat_off);
  free(fe);
  return rc;
}

int coord_finish(coord_ctx *c, int rc, const char *out) {
  c->finished = 1;
  const double wall = c->t_run_start > 0 ? vsm_cli_now() - c->t_run_start : 0.0;
  coord_show_progress(c, vsm_cli_now(), 1);
  vsm_recorder_final fin = {.mode = "dds",
                            .exchange = c->exchange,
                            .status = "ok",
                            .wall_seconds = wall,
                            .startup_seconds = c->startup_seconds,
                            .run_id = c->run};
  const int ended = rc == VSM_OK || rc == VSM_EUNSTABLE;
  end_run(c, rc, wall, &fin);
  const int wrc = write_summary(c, &fin, out);
  coord_publish_status(c, 2, vsm_cli_now());
  coord_announce(c, 2);
  if (ended && wrc != VSM_EIO) {
    vsm_recorder_print_table(&c->rec, stdout);
    return 0;
  }
  return 1;
}
