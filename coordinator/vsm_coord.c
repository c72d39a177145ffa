/* vsm_coord: the coordinator of one run, assembled from its parts (vsm_coord_ctx.h lists the
 * files): the participant under the run's id once the id is claimed, the outputs, the run's
 * partitions and the audit of strangers, the announcement, the lockstep, and the end with its
 * summary; see vsm_coord.h and docs/protocol.md. */
#define _XOPEN_SOURCE 700 /* realpath */
#include "vsm_coord_ctx.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_ids.h"
#include "vsm_log.h"
#include "vsm_ports.h"
#include "vsm_outlock.h"
#include "vsm_status.h"

/* The topics the coordinator reads and writes outside the run's partitions. */
#define COORD_RMASK (VSM_BIT(VSM_TOPIC_JOIN) | VSM_BIT(VSM_TOPIC_REQUEST) | VSM_BIT(VSM_TOPIC_RUN))
#define COORD_WMASK                                                                                \
  (VSM_BIT(VSM_TOPIC_CONFIG) | VSM_BIT(VSM_TOPIC_RUN) | VSM_BIT(VSM_TOPIC_REPLY) |                 \
   VSM_BIT(VSM_TOPIC_NETWORK))

int coord_window(size_t n) {
  const size_t w = COORD_ROW_BUDGET / (n ? n : 1);
  if (w >= VSM_TICK_WINDOW + 4)
    return VSM_TICK_WINDOW;
  return w < COORD_MIN_WINDOW + 4 ? COORD_MIN_WINDOW : (int)w - 4;
}

static int setup(coord_ctx *c, char *err, size_t errlen) {
  const size_t n = c->s->n;
  c->n = n;
  c->nodes = calloc(n, sizeof *c->nodes);
  c->ids_sorted = calloc(n, sizeof *c->ids_sorted);
  c->idx_sorted = calloc(n, sizeof *c->idx_sorted);
  c->evbuf = calloc(c->plan->n_ev + 1, sizeof *c->evbuf);
  c->window = coord_window(n);
  c->ring = c->window + 4;
  c->rows = calloc((size_t)c->ring, sizeof *c->rows);
  if (!c->nodes || !c->ids_sorted || !c->idx_sorted || !c->evbuf || !c->rows)
    goto nomem;
  for (int r = 0; r < c->ring; r++) {
    c->rows[r].step = -1;
    c->rows[r].got = calloc(n, 1);
    c->rows[r].rows = calloc(n, sizeof(vsm_sample));
    if (!c->rows[r].got || !c->rows[r].rows)
      goto nomem;
  }
  for (size_t i = 0; i < n; i++)
    vsm_ids_insert(c->ids_sorted, c->idx_sorted, i, c->s->nodes[i].id, i);
  return VSM_OK;
nomem:
  snprintf(err, errlen, "out of memory");
  return VSM_ENOMEM;
}

static void teardown(coord_ctx *c) {
  coord_release_rows(c);
  for (size_t i = 0; c->nodes && i < c->n; i++)
    free(c->nodes[i].lat);
  free(c->nodes);
  free(c->ids_sorted);
  free(c->idx_sorted);
  free(c->evbuf);
  free(c->foreign);
}

/* The participant, named after the run id, once the id is ours: *refused (err says whose it
 * is) when the --run id is another coordinator's; a random id that was taken is drawn again,
 * and so is the name. Returns the bus's status. */
static int open_participant(coord_ctx *c, int *refused, char *err, size_t errlen) {
  char pname[64];
  const uint32_t named = c->run;
  snprintf(pname, sizeof pname, "vsm-coordinator run %08x", (unsigned)named);
  int rc = vsm_bus_open(&c->bus, c->o->domain, pname, COORD_RMASK, COORD_WMASK);
  if (rc == VSM_OK && coord_claim_run_id(c, err, errlen) != VSM_OK) {
    *refused = 1;
    return rc;
  }
  if (rc == VSM_OK && c->run != named) {
    vsm_bus_close(c->bus);
    snprintf(pname, sizeof pname, "vsm-coordinator run %08x", (unsigned)c->run);
    rc = vsm_bus_open(&c->bus, c->o->domain, pname, COORD_RMASK, COORD_WMASK);
  }
  return rc;
}

/* The run's partitions: its Reports in, its Ticks, Status and trace out; every recorded row
 * also goes to observers. */
static int join_run(coord_ctx *c) {
  unsigned depth = vsm_trace_depth(c->n);
  vsm_bus_set_trace_depth(c->bus, depth);
  if (depth < VSM_TRACE_DEPTH) /* the docs/protocol.md rule: said where it bites */
    VSM_INFO("trace history for late observers: the last %u rows per node (%d over all nodes)",
             depth, VSM_TRACE_ROWS);
  int rc = vsm_bus_join_run(c->bus, c->run, VSM_BIT(VSM_TOPIC_REPORT),
                            VSM_BIT(VSM_TOPIC_TICK) | VSM_BIT(VSM_TOPIC_STATUS) |
                                VSM_BIT(VSM_TOPIC_TRACE));
  if (rc == VSM_OK) {
    c->rec.on_row = coord_publish_trace;
    c->rec.on_row_ctx = c;
  }
  return rc;
}

/* Watch for strangers on the run's lockstep topics, publish the Network (the one-round
 * exchange) and announce the run: then the nodes may come. */
static int wire(coord_ctx *c) {
  const vsm_coord_opts *o = c->o;
  if (vsm_bus_layout_fallback(c->bus))
    VSM_WARN("participant index $VSM_DDS_INDEX is taken on domain %u (another run, or an "
             "ephemeral port): using a free one", (unsigned)o->domain);
  long lo, hi;
  const char *uri = getenv("CYCLONEDDS_URI");
  const long nix = (long)c->n + 2; /* the nodes, this coordinator, a relay or a tool */
  if ((!uri || !*uri) && vsm_ports_ephemeral_overlap(o->domain, nix, &lo, &hi))
    VSM_WARN("domain %u's DDS ports (%ld-%ld) lie in this machine's ephemeral port range "
             "(%ld-%ld): any process's socket may take one a participant needs, so a run may "
             "fail to start (the likelier, the more processes); domains 0-%ld avoid it",
             (unsigned)o->domain, vsm_ports_discovery(o->domain, 0),
             vsm_ports_discovery(o->domain, nix - 1) + 1, lo, hi, vsm_ports_highest_below(nix, lo));
  c->hop = c->plan->exchange == VSM_EXCHANGE_ONE_ROUND;
  c->bridged = vsm_bus_bridged();
  /* the lockstep topics this run has (the one-round exchange has no Stage), for strangers */
  const unsigned steptopics = VSM_BIT(VSM_TOPIC_TICK) | VSM_BIT(VSM_TOPIC_STATE) |
                              VSM_BIT(VSM_TOPIC_REPORT) | (c->hop ? 0u : VSM_BIT(VSM_TOPIC_STAGE));
  c->watching = vsm_bus_self(c->bus, &c->self) == VSM_OK &&
                vsm_bus_watch_run(c->bus, c->run, steptopics, c->ids_sorted, c->n) == VSM_OK;
  if (!c->watching)
    VSM_WARN("cannot watch discovery: foreign endpoints on the lockstep topics go unnoticed");
  int rc;
  if (c->hop && (rc = coord_publish_network(c)) != VSM_OK) {
    VSM_ERROR("cannot publish the network for the one-round exchange: %s", vsm_strstatus(rc));
    return rc;
  }
  snprintf(c->exchange_buf, sizeof c->exchange_buf, "%s%s", vsm_exchange_name(c->plan->exchange),
           c->plan->relay ? ", relay" : "");
  c->exchange = c->exchange_buf;
  VSM_INFO("exchange: %s, %s (%s)", vsm_exchange_name(c->plan->exchange),
           c->plan->relay ? "through the relay" : "direct", c->plan->relay_why);
  if (c->bridged)
    VSM_INFO("bridged: the relay carries the Joins, Configs, Network, Ticks and Reports of the "
             "%zu nodes, which this coordinator does not discover (the launcher's layout)", c->n);
  coord_announce(c, 0);
  if (c->final >= 0)
    VSM_INFO("run %08x: scenario %s, %zu nodes, %lld steps, domain %u; waiting for nodes",
             (unsigned)c->run, c->s->name, c->n, c->final, (unsigned)o->domain);
  else
    VSM_INFO("run %08x: scenario %s, %zu nodes, open-ended (stop with SIGINT or vsm-inject --stop), "
             "domain %u; waiting for nodes",
             (unsigned)c->run, c->s->name, c->n, (unsigned)o->domain);
  return VSM_OK;
}

int vsm_coord_run(const vsm_coord_opts *o, vsm_run *run) {
  coord_ctx c;
  memset(&c, 0, sizeof c);
  c.o = o;
  c.s = &run->s;
  c.plan = &run->plan;
  c.events = &run->events;
  c.final = run->final;
  char err[1024];
  int status = 1, have_rec = 0, refused = 0;
  vsm_outlock olock = {.fd = -1};
  char defdir[512];
  const char *out = o->out;
  if (!out) {
    snprintf(defdir, sizeof defdir, "out/%s", c.s->name);
    out = defdir;
  }
  if (setup(&c, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    goto done;
  }
  coord_open_progress(&c);
  c.run = o->run ? o->run : coord_random_run_id();
  if (gethostname(c.host, sizeof c.host - 1) != 0)
    snprintf(c.host, sizeof c.host, "?");
  /* the output directory first, before anything of the run exists: one in use by another run
   * is refused (exit 2) and not touched */
  int rc = vsm_outlock_take(&olock, out, "vsm-coordinator", c.run, (long)o->domain, err, sizeof err);
  if (rc != VSM_OK) {
    VSM_ERROR("%s", err);
    status = 2;
    goto done;
  }
  /* absolute, for RunInfo: an observer started elsewhere links the run's files by it */
  if (!realpath(out, c.out_abs))
    snprintf(c.out_abs, sizeof c.out_abs, "%s", out);
  const uint32_t asked = c.run;
  rc = open_participant(&c, &refused, err, sizeof err);
  if (c.run != asked)
    vsm_outlock_set_run(&olock, "vsm-coordinator", c.run, (long)o->domain);
  if (refused) {
    VSM_ERROR("%s", err); /* nothing written: the run that has the id is not touched */
    status = 2;
    goto done;
  }
  /* the outputs only once the id is ours: a refused coordinator with the same --out must not
   * truncate the running run's files */
  if (rc == VSM_OK && vsm_recorder_open(&c.rec, c.plan, out, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    goto done;
  }
  if (rc == VSM_OK) {
    have_rec = 1;
    vsm_recorder_set_final(&c.rec, c.final >= 0 ? (long)c.final : c.s->steps);
    rc = join_run(&c);
  }
  if (rc != VSM_OK) {
    VSM_ERROR("cannot open DDS domain %u: %s", (unsigned)o->domain,
              vsm_bus_error(c.bus) ? vsm_bus_error(c.bus) : vsm_strstatus(rc));
    goto done;
  }
  if (wire(&c) != VSM_OK)
    goto done;
  c.startup_seconds = -1.0;
  rc = coord_lockstep(&c);
  if (c.id_taken) { /* before our clock: the run that has the id is not touched by us */
    VSM_ERROR("%s", c.lost_msg);
    status = 2;
    goto done;
  }
  status = coord_finish(&c, rc, out);
done:
  vsm_bus_close(c.bus);
  if (have_rec)
    vsm_recorder_free(&c.rec);
  teardown(&c);
  free(c.handled);
  free(c.ri_ids);
  free(c.ri_edges);
  vsm_outlock_release(&olock); /* after the last output is written */
  if (c.progress && c.progress != stderr && c.progress != o->progress_to)
    fclose(c.progress);
  return status;
}

