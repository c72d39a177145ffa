/* vsm_coord: handshake, lockstep clock and collection for one run; see vsm_coord.h and
 * docs/protocol.md. */
#include "vsm_coord.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <limits.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_codec.h"
#include "vsm_events.h"
#include "vsm_log.h"
#include "vsm_plan.h"
#include "vsm_recorder.h"
#include "vsm_scenario.h"
#include "vsm_status.h"

#define ROW_RING (VSM_TICK_WINDOW + 4)

typedef struct {
  uint64_t nonce; /* 0 = unassigned */
  int32_t pid;
  int ready, left, lost;
  size_t n_lat;
  vsm_link_latency *lat; /* [n_lat] incoming links, reported when leaving */
  unsigned long long dropped;
  vsm_guid guid; /* its participant (from its hello), to tell its endpoints from strangers' */
  int have_guid;
} node_slot;

/* A reader or writer on a lockstep topic that is not the coordinator's or an accepted node's. */
typedef struct {
  vsm_guid endpoint;
  const char *topic; /* static (vsm_bus) */
  int reader;
  char participant[128]; /* name, or the GUID when it has none */
  char guid[VSM_GUID_STRLEN];
} foreign_ep;

typedef struct {
  long long step; /* -1 = empty */
  size_t have;    /* how many nodes reported */
  unsigned char *got;
  vsm_sample *rows;
} row_slot;

typedef struct {
  const vsm_coord_opts *o;
  const vsm_scenario *s;     /* the run's (vsm_run) */
  vsm_plan *plan;            /* the run's: requests add to it */
  vsm_recorder rec;
  vsm_bus *bus;
  uint32_t run;
  size_t n;
  node_slot *nodes;
  uint32_t *ids_sorted; /* ids in ascending order */
  size_t *idx_sorted;   /* matching node indices */
  row_slot rows[ROW_RING];
  long long next_tick, next_rec;
  size_t ev_next;
  vsm_Event *evbuf;
  double refbuf[3 * VSM_TICK_BATCH];
  int lost_any;
  char lost_msg[1024];
  unsigned long long dropped_foreign, dropped_bad;
  /* run-time control (issue: injection, pacing, open-ended runs) */
  long long final;           /* the last step; -1 while open-ended */
  int stop_requested;        /* a clean stop was asked for */
  int signals_seen;          /* SIGINT/SIGTERM handled so far */
  int finished;              /* the lockstep is over: requests are refused */
  vsm_event_log *events;     /* the run's: everything applied, for events.csv and the summary */
  uint64_t *handled;         /* request ids answered */
  size_t n_handled, cap_handled;
  double t_run_start;        /* wall time the clock started */
  double t_status, t_progress;
  long long status_step;
  FILE *progress;            /* NULL: no progress display */
  double startup_seconds;    /* launch to clock start; -1 until the clock starts */
  int hop;                   /* the one-round exchange (Network published) */
  const char *exchange;      /* summary.json "exchange": one-round, two-round, four-round, zoh */
  unsigned long long trace_dropped; /* trace samples an observer was too slow to take */
  int watching;              /* vsm_bus_watch_run is on: foreign endpoints are noticed */
  vsm_guid self;             /* our own participant */
  foreign_ep *foreign;       /* every foreign endpoint seen, in order */
  size_t n_foreign, cap_foreign;
  char sig_msg[512];         /* the last signal handled and who sent it */
  char host[64];             /* for RunInfo */
  int id_taken;              /* another coordinator has our run id (found after the probe) */
} coord_ctx;


static long index_of(const coord_ctx *c, uint32_t id) {
  size_t lo = 0, hi = c->n;
  while (lo < hi) {
    size_t mid = (lo + hi) / 2;
    if (c->ids_sorted[mid] < id)
      lo = mid + 1;
    else
      hi = mid;
  }
  return (lo < c->n && c->ids_sorted[lo] == id) ? (long)c->idx_sorted[lo] : -1;
}

/* A random run id, not 0: the 64 random bits folded to 32. */
static uint32_t random_run_id(void) {
  const uint64_t r = vsm_cli_random64();
  const uint32_t v = (uint32_t)(r ^ (r >> 32));
  return v ? v : 1;
}

/* --- handshake ---------------------------------------------------------------------------- */

static void send_config(coord_ctx *c, const vsm_Join *j, long idx, const char *reject) {
  vsm_Config cfg;
  if (reject)
    vsm_codec_config_reject(j->node, j->nonce, c->run, reject, &cfg);
  else if (vsm_codec_config_encode(c->plan, (size_t)idx, j->node, j->nonce, c->run,
                                   c->o->step_timeout, c->o->realtime, &cfg) != VSM_OK) {
    VSM_ERROR("out of memory answering node %u", (unsigned)j->node);
    return;
  }
  int rc = vsm_bus_write(c->bus, VSM_TOPIC_CONFIG, &cfg);
  if (rc != VSM_OK)
    VSM_ERROR("cannot answer node %u: %s", (unsigned)j->node, vsm_strstatus(rc));
  vsm_codec_config_release(&cfg);
}

static void on_join(void *ctx, const void *sample, int alive, double latency) {
  coord_ctx *c = ctx;
  (void)latency;
  const vsm_Join *j = sample;
  long idx = index_of(c, j->node);
  node_slot *ns = idx >= 0 ? &c->nodes[idx] : NULL;
  if (!alive) {
    if (ns && ns->nonce == j->nonce && !ns->left && !ns->lost) {
      ns->lost = 1;
      if (!c->lost_any)
        snprintf(c->lost_msg, sizeof c->lost_msg, "node %u (pid %d) was lost at step %lld",
                 (unsigned)j->node, (int)ns->pid, c->next_rec);
      c->lost_any = 1;
    }
    return;
  }
  if (j->run != 0 && j->run != c->run)
    return; /* a node of another run */
  if (j->phase == 0) {
    char why[256];
    if (!ns) {
      size_t used = 0;
      char ids[128] = "";
      for (size_t i = 0; i < c->n && used + 12 < sizeof ids; i++)
        used += (size_t)snprintf(ids + used, sizeof ids - used, "%s%u", i ? ", " : "", c->s->nodes[i].id);
      snprintf(why, sizeof why, "node %u is not in scenario %s (nodes %s%s)", (unsigned)j->node,
               c->s->name, ids, used + 12 >= sizeof ids ? ", ..." : "");
      VSM_WARN("refused a process claiming node %u (pid %d): unknown id", (unsigned)j->node, (int)j->pid);
      send_config(c, j, -1, why);
    } else if (ns->nonce && ns->nonce != j->nonce) {
      snprintf(why, sizeof why, "node %u is already taken by pid %d in run %08x", (unsigned)j->node,
               (int)ns->pid, (unsigned)c->run);
      VSM_WARN("refused pid %d: duplicate id %u (held by pid %d)", (int)j->pid, (unsigned)j->node,
               (int)ns->pid);
      send_config(c, j, -1, why);
    } else if (!ns->nonce) {
      ns->nonce = j->nonce;
      ns->pid = j->pid;
      /* its endpoints in the run are made after our Config, so known as its before they appear */
      ns->have_guid = vsm_bus_sample_origin(c->bus, &ns->guid) == VSM_OK;
      if (!ns->have_guid)
        VSM_WARN("node %u (pid %d): its participant is not known, so its endpoints will count as "
                 "foreign", (unsigned)j->node, (int)j->pid);
      VSM_DEBUG("node %u joined (pid %d)", (unsigned)j->node, (int)j->pid);
      send_config(c, j, idx, NULL);
    }
  } else if (ns && ns->nonce == j->nonce) {
    if (j->phase == 1) {
      ns->ready = 1;
    } else if (j->phase == 2 && !ns->left) {
      ns->left = 1;
      ns->dropped = j->dropped;
      ns->n_lat = 0;
      free(ns->lat);
      const size_t nl = vsm_codec_join_n_latencies(j);
      ns->lat = calloc(nl + 1, sizeof *ns->lat);
      for (size_t k = 0; ns->lat && k < nl; k++)
        vsm_codec_join_latency(j, k, &ns->lat[ns->n_lat++]);
    }
  }
}

/* --- a run id already in use ---------------------------------------------------------------
 * A coordinator announces its run id (RunInfo, transient-local, state "waiting") before it
 * listens RUN_PROBE_S (x $VSM_TIMEOUT_SCALE) for the RunInfo of other coordinators, and it
 * keeps listening until its clock starts. A run id is taken when another coordinator of it is
 * running, or waiting and launched earlier (equal launches: the smaller host name, then pid,
 * wins), so two coordinators that claim one id at nearly the same time still agree which one
 * yields. Before anything but RunInfo is written, the probe listens on while fewer runs have
 * been heard of than RunInfo writers are matched (a coordinator still starting up), up to
 * RUN_PROBE_MAX_S. An id the launcher drew at random ($VSM_RUN_DRAWN=1) is not probed: a
 * collision is a 2^-32 chance per run, and the check until the clock starts still refuses it.
 */
#define RUN_PROBE_S 0.4 /* discovery of another coordinator takes milliseconds, but more under load */
#define RUN_PROBE_MAX_S 2.0

typedef struct {
  const coord_ctx *c;
  int taken;        /* our run id is another coordinator's */
  int32_t pid;      /* that coordinator's, for the message */
  char host[64];
  uint32_t any[256]; /* every other run heard of, ended ones too */
  size_t n_any;
  uint32_t busy[256]; /* other runs announced and not ended (random ids avoid them) */
  size_t n_busy;
} run_probe;

/* Does RunInfo ri (another coordinator's) take c's run id? */
static int takes_our_id(const coord_ctx *c, const vsm_RunInfo *ri) {
  if (ri->run != c->run || ri->run_state == 2)
    return 0;
  if (ri->run_state == 1)
    return 1; /* its clock runs */
  if (ri->launched != c->o->launch_wall)
    return ri->launched < c->o->launch_wall;
  const int h = strcmp(ri->host ? ri->host : "", c->host);
  return h != 0 ? h < 0 : ri->pid < (int32_t)getpid();
}

static void on_runinfo(void *ctx, const void *sample, int alive, double latency) {
  run_probe *p = ctx;
  const vsm_RunInfo *ri = sample;
  (void)latency;
  if (!alive)
    return;
  if (ri->pid == (int32_t)getpid() && ri->launched == p->c->o->launch_wall &&
      strcmp(ri->host ? ri->host : "", p->c->host) == 0)
    return; /* our own announcement */
  size_t a = 0;
  while (a < p->n_any && p->any[a] != ri->run)
    a++;
  if (a == p->n_any && p->n_any < sizeof p->any / sizeof p->any[0])
    p->any[p->n_any++] = ri->run;
  if (ri->run_state != 2 && p->n_busy < sizeof p->busy / sizeof p->busy[0])
    p->busy[p->n_busy++] = ri->run;
  if (!p->taken && takes_our_id(p->c, ri)) {
    p->taken = 1;
    p->pid = ri->pid;
    snprintf(p->host, sizeof p->host, "%s", ri->host && ri->host[0] ? ri->host : "?");
  }
}

static void taken_message(const coord_ctx *c, const run_probe *p, char *err, size_t errlen) {
  if (c->o->run_drawn || !c->o->run) {
    snprintf(err, errlen,
             "run id %08x, drawn at random by %s, is already in use on domain %u by "
             "vsm-coordinator pid %d on host %s: start the run again",
             (unsigned)c->run, c->o->run ? "the launcher" : "this coordinator",
             (unsigned)c->o->domain, (int)p->pid, p->host);
    return;
  }
  snprintf(err, errlen,
           "--run %08x is already in use on domain %u by vsm-coordinator pid %d on host %s: "
           "choose another run id (or none for a random one)",
           (unsigned)c->run, (unsigned)c->o->domain, (int)p->pid, p->host);
}

static void announce(coord_ctx *c, int state);

/* VSM_OK: c->run is free (a random one is redrawn until it is); VSM_EINVAL with err naming
 * the other coordinator when the --run id is taken. */
static int claim_run_id(coord_ctx *c, char *err, size_t errlen) {
  run_probe *p = calloc(1, sizeof *p);
  if (!p)
    return VSM_ENOMEM;
  p->c = c;
  double scale = 1.0;
  char serr[160];
  if (vsm_cli_env_scale(&scale, serr, sizeof serr) != 0)
    scale = 1.0;
  if (c->o->run)
    announce(c, 0); /* so that a coordinator claiming the same id now sees ours */
  const double t0 = vsm_cli_now();
  const double probe_max = c->o->run_drawn ? 0.0 : RUN_PROBE_MAX_S * scale;
  for (double now = t0; now < t0 + probe_max && !*c->o->stop && !p->taken;
       now = vsm_cli_now()) {
    int readers, writers; /* our own writer is matched too */
    if (now >= t0 + RUN_PROBE_S * scale &&
        (vsm_bus_matched(c->bus, VSM_TOPIC_RUN, &readers, &writers) != VSM_OK ||
         writers - 1 <= (int)p->n_any))
      break;
    if (vsm_bus_wait(c->bus, 0.05) < 0 || vsm_bus_take(c->bus, VSM_TOPIC_RUN, on_runinfo, p) < 0)
      break;
  }
  VSM_DEBUG("run id check: %zu other run(s) heard of in %.2f s", p->n_any, vsm_cli_now() - t0);
  int rc = VSM_OK;
  if (c->o->run && p->taken) {
    taken_message(c, p, err, errlen);
    rc = VSM_EINVAL;
  }
  for (size_t k = 0; !c->o->run && k < p->n_busy; k++)
    if (p->busy[k] == c->run) {
      c->run = random_run_id(); /* a random id that collides: draw again, check all seen */
      k = (size_t)-1;
    }
  free(p);
  return rc;
}

/* Until the clock starts: has a coordinator that takes our run id shown up since the probe
 * (a slow discovery)? Then err says whose it is. */
static int run_id_lost(coord_ctx *c, char *err, size_t errlen) {
  run_probe p;
  memset(&p, 0, sizeof p);
  p.c = c;
  if (vsm_bus_take(c->bus, VSM_TOPIC_RUN, on_runinfo, &p) < 0 || !p.taken)
    return 0;
  taken_message(c, &p, err, errlen);
  return 1;
}

/* --- the one-round exchange ----------------------------------------------------------------
 * Without coupling delays (and not zoh) a node can compute its neighbours' RK4 round A itself
 * from their States (theta, omega, z, P) and their neighbours' States, so one exchange round
 * per step suffices: the same arithmetic as the neighbours' own, hence the same bits. The
 * nodes need every node's parameters and the graph: one Network sample. VSM_EXCHANGE=two-round
 * keeps the two-round exchange (for comparison). */
static int publish_network(coord_ctx *c) {
  uint32_t *ids = calloc(c->n + 1, sizeof *ids);
  if (!ids)
    return VSM_ENOMEM;
  for (size_t i = 0; i < c->n; i++)
    ids[i] = c->s->nodes[i].id;
  vsm_Network net;
  int rc = vsm_codec_network_encode(c->plan, ids, c->run, &net);
  free(ids);
  if (rc != VSM_OK)
    return rc;
  rc = vsm_bus_write(c->bus, VSM_TOPIC_NETWORK, &net);
  vsm_codec_network_release(&net);
  return rc;
}

/* The trace topic: the row just written to trajectory.csv, for observers. Never waits (a
 * stopped observer costs it samples, counted, not time). */
static void publish_trace(void *ctx, long step, double t, uint32_t node, const double v[7]) {
  coord_ctx *c = ctx;
  vsm_Trace tr = {c->run, node, step, t, v[0], v[1], v[2], v[3], v[4], v[5], v[6]};
  if (vsm_bus_try_write(c->bus, VSM_TOPIC_TRACE, &tr) != VSM_OK)
    c->trace_dropped++;
}

/* --- run announcement, status and progress -------------------------------------------- */

static void announce(coord_ctx *c, int state) {
  vsm_RunInfo ri;
  memset(&ri, 0, sizeof ri);
  ri.run = c->run;
  ri.scenario = c->s->name;
  ri.n_nodes = (uint32_t)c->n;
  ri.dt = c->s->dt;
  ri.steps = c->final;
  ri.run_state = (uint8_t)state;
  ri.pid = (int32_t)getpid();
  ri.host = c->host;
  ri.launched = c->o->launch_wall;
  int rc = vsm_bus_write(c->bus, VSM_TOPIC_RUN, &ri);
  if (rc != VSM_OK)
    VSM_WARN("cannot announce run %08x: %s", (unsigned)c->run, vsm_strstatus(rc));
}

static void publish_status(coord_ctx *c, int state, double now) {
  const vsm_recorder *r = &c->rec;
  if (r->last_step < 0)
    return;
  vsm_StatusRow *rows = calloc(c->n, sizeof *rows);
  if (!rows)
    return;
  vsm_Status st;
  memset(&st, 0, sizeof st);
  st.run = c->run;
  st.step = r->last_step;
  st.steps = c->final;
  st.t = (double)r->last_step * c->s->dt;
  st.rate = now > c->t_status ? (double)(r->last_step - c->status_step) / (now - c->t_status) : 0.0;
  st.run_state = (uint8_t)state;
  uint32_t n = 0;
  for (size_t i = 0; i < c->n; i++, n++) {
    rows[n].id = c->s->nodes[i].id;
    rows[n].omega = r->last[i].omega;
    rows[n].theta_rel = r->theta_rel[i];
    rows[n].u = r->last[i].u;
    rows[n].p_e = r->pe[i];
  }
  vsm_codec_status_rows(rows, n, &st);
  (void)vsm_bus_write(c->bus, VSM_TOPIC_STATUS, &st); /* best effort by design */
  free(rows);
  c->t_status = now;
  c->status_step = r->last_step;
}

static void show_progress(coord_ctx *c, double now, int last) {
  if (!c->progress)
    return;
  const double t = (double)(c->next_rec > 0 ? c->next_rec - 1 : 0) * c->s->dt;
  const double wall = now - c->t_run_start;
  const double rate = wall > 0 ? (double)c->next_rec / wall : 0.0;
  if (c->final >= 0) {
    const double pct = 100.0 * (double)c->next_rec / (double)(c->final + 1);
    const double eta = rate > 0 ? (double)(c->final + 1 - c->next_rec) / rate : 0.0;
    fprintf(c->progress, "\r%s: t = %9.3f s of %.3f s  %5.1f%%  %8.0f steps/s  ETA %6.1f s ",
            vsm_log_name(), t, (double)c->final * c->s->dt, pct, rate, eta);
  } else {
    fprintf(c->progress, "\r%s: t = %9.3f s (open-ended)  %8.0f steps/s ", vsm_log_name(), t, rate);
  }
  if (last)
    fputc('\n', c->progress);
  fflush(c->progress);
  c->t_progress = now;
}

/* --- run-time requests --------------------------------------------------------------------- */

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
static long long earliest_step(const coord_ctx *c) { return c->next_tick < 0 ? 0 : c->next_tick; }

static long long last_step_limit(const coord_ctx *c) { return c->final >= 0 ? c->final : LLONG_MAX / 4; }

static void request_stop(coord_ctx *c, long long step, const char *source) {
  if (step < earliest_step(c))
    step = earliest_step(c);
  if (c->final >= 0 && c->final <= step)
    return; /* ends sooner anyway */
  c->final = step;
  c->stop_requested = 1;
  vsm_recorder_set_final(&c->rec, (long)step);
  vsm_events_add(c->events, (long)step, VSM_EV_STOP, 0, 0.0, false, source);
  VSM_INFO("run %08x stops at t = %.3f s (step %lld) (%s)", (unsigned)c->run,
           (double)step * c->s->dt, step, source);
  announce(c, c->next_tick < 0 ? 0 : 1);
}

static void on_request(void *ctx, const void *sample, int alive, double latency) {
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
  const long long lim = last_step_limit(c), early = earliest_step(c);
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
        request_stop(c, lim, src);
        reply(c, q, 0, NULL, c->final, NULL);
        return;
      }
      snprintf(why, sizeof why, "t = %g s is after the end of the run (t = %.3f s)", q->at,
               (double)lim * dt);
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
  if (step > lim) {
    if (q->kind == 2) {
      request_stop(c, lim, src);
      reply(c, q, 0, NULL, c->final, NULL);
      return;
    }
    snprintf(why, sizeof why, "that is after the end of the run (t = %.3f s)", (double)lim * dt);
    reply(c, q, 1, why, -1, NULL);
    return;
  }
  if (q->kind == 0) {
    long idx = index_of(c, q->node);
    if (idx < 0) {
      size_t used = 0;
      char ids[128] = "";
      for (size_t i = 0; i < c->n && used + 12 < sizeof ids; i++)
        used += (size_t)snprintf(ids + used, sizeof ids - used, "%s%u", i ? ", " : "", c->s->nodes[i].id);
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
    if (rc == VSM_OK && q->duration > 0 && end <= lim) {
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
    request_stop(c, step, src);
    reply(c, q, 0, NULL, c->final, NULL);
  } else {
    reply(c, q, 1, "unknown request kind", -1, NULL);
  }
}

/* --- collection --------------------------------------------------------------------------- */

static void on_report(void *ctx, const void *sample, int alive, double latency) {
  coord_ctx *c = ctx;
  (void)latency;
  const vsm_Report *m = sample;
  if (!alive)
    return; /* node liveliness is tracked on the Join topic */
  long idx = index_of(c, m->node);
  if (m->run != c->run || idx < 0) {
    c->dropped_foreign++;
    return;
  }
  if (c->next_tick < 0) {
    c->dropped_bad++; /* no step has been granted yet */
    return;
  }
  const uint32_t nr = vsm_codec_report_n_rows(m);
  for (uint32_t k = 0; k < nr; k++) {
    const long long step = m->step + k;
    vsm_sample x;
    if (step < c->next_rec || step >= c->next_rec + ROW_RING || step > last_step_limit(c) ||
        !vsm_codec_report_row(m, k, &x)) {
      c->dropped_bad++;
      continue;
    }
    row_slot *r = &c->rows[step % ROW_RING];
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

/* Grant steps [step, step + count) (kind 0), or end/abort the run (kind 1/2, count 0). */
static int publish_tick(coord_ctx *c, long long step, uint32_t count, int kind, const char *reason) {
  size_t ne = 0, cap = 0;
  if (c->ev_next < c->plan->n_ev && c->plan->ev[c->ev_next].step < step) {
    VSM_ERROR("internal error: an event for step %ld was added after step %lld was granted",
              c->plan->ev[c->ev_next].step, step);
    return VSM_EINVAL;
  }
  for (size_t e = c->ev_next; e < c->plan->n_ev && c->plan->ev[e].step < step + count; e++)
    cap++;
  free(c->evbuf);
  c->evbuf = calloc(cap + 1, sizeof *c->evbuf);
  if (!c->evbuf)
    return VSM_ENOMEM;
  for (uint32_t k = 0; k < count; k++) {
    vsm_plan_omega_ref(c->plan, (long)(step + k), &c->refbuf[3 * k]);
    while (c->ev_next < c->plan->n_ev && c->plan->ev[c->ev_next].step == step + k) {
      const vsm_plan_event *e = &c->plan->ev[c->ev_next++];
      c->evbuf[ne].step = e->step;
      c->evbuf[ne].node = c->s->nodes[e->node].id;
      c->evbuf[ne].dP = e->dP;
      ne++;
    }
  }
  vsm_Tick t;
  vsm_codec_tick_encode(c->run, step, count, kind, reason, c->final, c->refbuf, c->evbuf, ne, &t);
  return vsm_bus_write(c->bus, VSM_TOPIC_TICK, &t);
}

/* --- foreign endpoints ---------------------------------------------------------------------
 * A reader or writer on a lockstep topic (Tick, State, Stage, Report) that meets this run's
 * partitions and is not ours or an accepted node's: a reliable reader there that stops reading
 * holds its writers back (docs/protocol.md, "Reading a run from your own program"). It is named
 * once (log and summary.json) as soon as discovery shows it; the run goes on. */
static int is_member(const coord_ctx *c, const vsm_guid *g) {
  if (!memcmp(g->v, c->self.v, sizeof g->v))
    return 1;
  for (size_t i = 0; i < c->n; i++)
    if (c->nodes[i].have_guid && !memcmp(g->v, c->nodes[i].guid.v, sizeof g->v))
      return 1;
  return 0;
}

static void on_endpoint(void *ctx, const vsm_bus_endpoint *e) {
  coord_ctx *c = ctx;
  if (is_member(c, &e->participant))
    return;
  for (size_t k = 0; k < c->n_foreign; k++)
    if (!memcmp(c->foreign[k].endpoint.v, e->endpoint.v, sizeof e->endpoint.v))
      return; /* seen (a QoS change) */
  if (c->n_foreign == c->cap_foreign) {
    const size_t nc = c->cap_foreign ? 2 * c->cap_foreign : 8;
    foreign_ep *f = realloc(c->foreign, nc * sizeof *f);
    if (!f)
      return;
    c->foreign = f;
    c->cap_foreign = nc;
  }
  foreign_ep *f = &c->foreign[c->n_foreign++];
  f->endpoint = e->endpoint;
  f->topic = e->topic_name;
  f->reader = e->reader;
  vsm_bus_guid_str(&e->participant, f->guid);
  snprintf(f->participant, sizeof f->participant, "%s", e->name[0] ? e->name : f->guid);
  char who[200];
  if (e->name[0])
    snprintf(who, sizeof who, "\"%s\" (guid %s)", e->name, f->guid);
  else
    snprintf(who, sizeof who, "%s (no name)", f->guid);
  VSM_WARN("foreign %s on %s (partition \"%s\") of participant %s: not a member of run %08x",
           e->reader ? "reader" : "writer", e->topic_name, e->partition, who, (unsigned)c->run);
}

static void ignore_sample(void *ctx, const void *sample, int alive, double latency) {
  (void)ctx;
  (void)sample;
  (void)alive;
  (void)latency;
}

static int drain(coord_ctx *c) {
  /* other coordinators' RunInfo first: before the clock, one that takes our id stops us
   * before we answer another Join (c->id_taken); after it, the samples (ours too) are only
   * taken, so that they do not keep waking every wait */
  if (c->next_tick < 0) {
    if (!c->id_taken && run_id_lost(c, c->lost_msg, sizeof c->lost_msg))
      c->id_taken = 1;
    if (c->id_taken)
      return VSM_OK;
  } else if (vsm_bus_take(c->bus, VSM_TOPIC_RUN, ignore_sample, NULL) < 0) {
    return VSM_EDDS;
  }
  if (c->watching && vsm_bus_take_endpoints(c->bus, on_endpoint, c) < 0)
    return VSM_EDDS;
  if (vsm_bus_take(c->bus, VSM_TOPIC_JOIN, on_join, c) < 0 ||
      vsm_bus_take(c->bus, VSM_TOPIC_REQUEST, on_request, c) < 0)
    return VSM_EDDS;
  if (vsm_bus_take(c->bus, VSM_TOPIC_REPORT, on_report, c) < 0) /* before the clock: dropped */
    return VSM_EDDS;
  return VSM_OK;
}

static void missing_nodes(coord_ctx *c, int what, char *buf, size_t len) {
  size_t used = 0;
  buf[0] = 0;
  const row_slot *r = &c->rows[c->next_rec % ROW_RING];
  for (size_t i = 0; i < c->n && used + 16 < len; i++) {
    int miss = what == 0 ? !c->nodes[i].nonce
               : what == 1 ? !c->nodes[i].ready
               : what == 2 ? !(c->nodes[i].left || c->nodes[i].lost)
                           : !(r->step == c->next_rec && r->got[i]);
    if (miss)
      used += (size_t)snprintf(buf + used, len - used, "%s%u", used ? ", " : "", c->s->nodes[i].id);
  }
}

static int all_ready(coord_ctx *c) {
  for (size_t i = 0; i < c->n; i++)
    if (!c->nodes[i].ready)
      return 0;
  int r, w;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_TICK, &r, &w) != VSM_OK || r < (int)c->n)
    return 0;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_REPORT, &r, &w) != VSM_OK || w < (int)c->n)
    return 0;
  return 1;
}

static int all_left(coord_ctx *c) {
  for (size_t i = 0; i < c->n; i++)
    if (!c->nodes[i].left && !c->nodes[i].lost)
      return 0;
  return 1;
}

/* c->sig_msg: which signal, from whom (the launcher's note when it forwarded one). */
static void note_signal(coord_ctx *c) {
  c->signals_seen = (int)*c->o->stop;
  if (c->o->signal_text)
    c->o->signal_text(c->sig_msg, sizeof c->sig_msg);
  else
    snprintf(c->sig_msg, sizeof c->sig_msg, "a signal");
}

/* Returns VSM_OK when the run completed, else a status with c->lost_msg describing why. */
static int lockstep(coord_ctx *c) {
  const double start = vsm_cli_now();
  char miss[256];
  /* 1. every node joined and wired up. Start-up is a phase, not a step: the deadline runs
   * from the last progress seen (a node joining, a node reporting ready), so a large run that
   * is still discovering is never cut off, and a stuck one is named start_timeout after it
   * stopped moving. */
  c->next_tick = -1;
  double last_move = start;
  int seen_joined = 0, seen_ready = 0;
  for (;;) {
    if (drain(c) != VSM_OK)
      return VSM_EDDS;
    if (c->id_taken) /* before all_ready: the claim this drain took is not seen again below */
      return VSM_EREJECT;
    if (all_ready(c))
      break;
    int nj = 0, nr = 0;
    for (size_t i = 0; i < c->n; i++) {
      nj += c->nodes[i].nonce != 0;
      nr += c->nodes[i].ready;
    }
    if (nj != seen_joined || nr != seen_ready) {
      seen_joined = nj;
      seen_ready = nr;
      last_move = vsm_cli_now();
    }
    if (c->lost_any)
      return VSM_ELOST;
    if (*c->o->stop) {
      note_signal(c);
      snprintf(c->lost_msg, sizeof c->lost_msg, "interrupted while waiting for the nodes: %s",
               c->sig_msg);
      return VSM_EINTR;
    }
    double rem = last_move + c->o->start_timeout - vsm_cli_now();
    if (rem <= 0) {
      char ready[256];
      missing_nodes(c, 0, miss, sizeof miss);
      missing_nodes(c, 1, ready, sizeof ready);
      if (miss[0])
        snprintf(c->lost_msg, sizeof c->lost_msg,
                 "start deadline passed (no progress for %.0f s): node(s) %s never joined",
                 c->o->start_timeout, miss);
      else if (ready[0])
        snprintf(c->lost_msg, sizeof c->lost_msg,
                 "start deadline passed (no progress for %.0f s): node(s) %s joined but never got wired up",
                 c->o->start_timeout, ready);
      else
        snprintf(c->lost_msg, sizeof c->lost_msg,
                 "start deadline passed (no progress for %.0f s): every node reported ready but the "
                 "coordinator's own endpoints never matched all of them",
                 c->o->start_timeout);
      return VSM_ETIMEOUT;
    }
    /* the matches all_ready() checks wake no wait: short slices */
    if (vsm_bus_wait(c->bus, rem < VSM_BUS_WAIT_SLICE ? rem : VSM_BUS_WAIT_SLICE) < 0)
      return VSM_EDDS;
  }
  /* 2. the clock, unless a claim of our id that takes it came in at the last moment */
  if (run_id_lost(c, c->lost_msg, sizeof c->lost_msg)) {
    c->id_taken = 1;
    return VSM_EREJECT;
  }
  c->next_tick = 0;
  c->next_rec = 0;
  announce(c, 1);
  const double t0 = vsm_cli_now();
  c->startup_seconds = vsm_cli_wall() - c->o->launch_wall;
  VSM_INFO("all %zu nodes ready: the clock starts %.3f s after launch", c->n, c->startup_seconds);
  c->t_run_start = c->t_status = c->t_progress = t0;
  double last_progress = t0;
  for (;;) {
    const long long lim = last_step_limit(c);
    double now = vsm_cli_now();
    /* grant: within the window, not past the last step, and (paced) not ahead of the wall
     * clock: step n may start once realtime * wall >= n dt */
    long long pace = LLONG_MAX;
    if (c->o->realtime > 0)
      pace = (long long)floor(c->o->realtime * (now - t0) / c->s->dt);
    while (c->next_tick <= lim && c->next_tick <= pace) {
      long long count = lim + 1 - c->next_tick;
      if (count > VSM_TICK_BATCH)
        count = VSM_TICK_BATCH;
      if (pace != LLONG_MAX && c->next_tick + count - 1 > pace)
        count = pace - c->next_tick + 1;
      if (c->next_tick + count > c->next_rec + VSM_TICK_WINDOW)
        break;
      int rc = publish_tick(c, c->next_tick, (uint32_t)count, 0, NULL);
      if (rc != VSM_OK) {
        snprintf(c->lost_msg, sizeof c->lost_msg, "publishing tick %lld failed: %s", c->next_tick,
                 vsm_strstatus(rc));
        return rc;
      }
      c->next_tick += count;
    }
    if (drain(c) != VSM_OK)
      return VSM_EDDS;
    int progressed = 0;
    while (c->next_rec <= last_step_limit(c)) {
      row_slot *r = &c->rows[c->next_rec % ROW_RING];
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
      progressed = 1;
    }
    if (c->final >= 0 && c->next_rec > c->final)
      return VSM_OK;
    if (c->lost_any)
      return VSM_ELOST;
    if (*c->o->stop > c->signals_seen) {
      note_signal(c);
      if ((c->final < 0 || c->stop_requested) && c->signals_seen == 1) {
        request_stop(c, earliest_step(c), c->sig_msg); /* open-ended: a signal ends it cleanly */
      } else { /* no step here: the node and the log name the step the abort came at */
        snprintf(c->lost_msg, sizeof c->lost_msg, "interrupted: %s", c->sig_msg);
        return VSM_EINTR;
      }
    }
    now = vsm_cli_now();
    if (now - c->t_status >= 0.2)
      publish_status(c, 1, now);
    if (now - c->t_progress >= 0.2)
      show_progress(c, now, 0);
    if (progressed) {
      last_progress = now;
      continue;
    }
    /* paced: a step not yet due is not a stall */
    const int waiting_for_clock = c->next_tick <= last_step_limit(c) && c->next_tick > pace &&
                                  c->next_rec == c->next_tick;
    if (waiting_for_clock)
      last_progress = now;
    if (now - last_progress > c->o->step_timeout) {
      missing_nodes(c, 3, miss, sizeof miss);
      snprintf(c->lost_msg, sizeof c->lost_msg,
               "step %lld did not complete within the step timeout (%.1f s): no state from node(s) %s",
               c->next_rec, c->o->step_timeout, miss);
      return VSM_ETIMEOUT;
    }
    double wait = 0.1;
    if (c->o->realtime > 0) {
      const double due = t0 + (double)(c->next_tick) * c->s->dt / c->o->realtime - now;
      if (due < wait)
        wait = due > 0.0005 ? due : 0.0005;
    }
    if (vsm_bus_wait(c->bus, wait) < 0)
      return VSM_EDDS;
  }
}

static int setup(coord_ctx *c, char *err, size_t errlen) {
  const size_t n = c->s->n;
  c->n = n;
  c->nodes = calloc(n, sizeof *c->nodes);
  c->ids_sorted = calloc(n, sizeof *c->ids_sorted);
  c->idx_sorted = calloc(n, sizeof *c->idx_sorted);
  c->evbuf = calloc(c->plan->n_ev + 1, sizeof *c->evbuf);
  if (!c->nodes || !c->ids_sorted || !c->idx_sorted || !c->evbuf)
    goto nomem;
  for (int r = 0; r < ROW_RING; r++) {
    c->rows[r].step = -1;
    c->rows[r].got = calloc(n, 1);
    c->rows[r].rows = calloc(n, sizeof(vsm_sample));
    if (!c->rows[r].got || !c->rows[r].rows)
      goto nomem;
  }
  for (size_t i = 0; i < n; i++) { /* insertion sort: ids are few and mostly sorted */
    size_t k = i;
    while (k > 0 && c->ids_sorted[k - 1] > c->s->nodes[i].id) {
      c->ids_sorted[k] = c->ids_sorted[k - 1];
      c->idx_sorted[k] = c->idx_sorted[k - 1];
      k--;
    }
    c->ids_sorted[k] = c->s->nodes[i].id;
    c->idx_sorted[k] = i;
  }
  return VSM_OK;
nomem:
  snprintf(err, errlen, "out of memory");
  return VSM_ENOMEM;
}

static void teardown(coord_ctx *c) {
  for (int r = 0; r < ROW_RING; r++) {
    free(c->rows[r].got);
    free(c->rows[r].rows);
  }
  for (size_t i = 0; c->nodes && i < c->n; i++)
    free(c->nodes[i].lat);
  free(c->nodes);
  free(c->ids_sorted);
  free(c->idx_sorted);
  free(c->evbuf);
  free(c->foreign);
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
  int status = 1, have_rec = 0;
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
  if (!o->quiet && (isatty(2) || o->progress || o->progress_to))
    c.progress = o->progress_to ? o->progress_to : isatty(2) ? stderr : fopen("/dev/tty", "w");
  c.run = o->run ? o->run : random_run_id();
  if (gethostname(c.host, sizeof c.host - 1) != 0)
    snprintf(c.host, sizeof c.host, "?");
  const unsigned rmask = VSM_BIT(VSM_TOPIC_JOIN) | VSM_BIT(VSM_TOPIC_REQUEST) | VSM_BIT(VSM_TOPIC_RUN),
                 wmask = VSM_BIT(VSM_TOPIC_CONFIG) | VSM_BIT(VSM_TOPIC_RUN) | VSM_BIT(VSM_TOPIC_REPLY) |
                         VSM_BIT(VSM_TOPIC_NETWORK);
  char pname[64];
  const uint32_t named = c.run;
  snprintf(pname, sizeof pname, "vsm-coordinator run %08x", (unsigned)named);
  int rc = vsm_bus_open(&c.bus, o->domain, pname, rmask, wmask);
  if (rc == VSM_OK && claim_run_id(&c, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err); /* nothing written: the run that has the id is not touched */
    status = 2;
    goto done;
  }
  if (rc == VSM_OK && c.run != named) { /* a random id was taken and drawn again: so is the name */
    vsm_bus_close(c.bus);
    snprintf(pname, sizeof pname, "vsm-coordinator run %08x", (unsigned)c.run);
    rc = vsm_bus_open(&c.bus, o->domain, pname, rmask, wmask);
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
  }
  if (rc == VSM_OK)
    rc = vsm_bus_join_run(c.bus, c.run, VSM_BIT(VSM_TOPIC_REPORT),
                          VSM_BIT(VSM_TOPIC_TICK) | VSM_BIT(VSM_TOPIC_STATUS) |
                              VSM_BIT(VSM_TOPIC_TRACE));
  if (rc == VSM_OK) { /* every recorded row also goes to observers */
    c.rec.on_row = publish_trace;
    c.rec.on_row_ctx = &c;
  }
  if (rc != VSM_OK) {
    VSM_ERROR("cannot open DDS domain %u: %s", (unsigned)o->domain,
              vsm_bus_error(c.bus) ? vsm_bus_error(c.bus) : vsm_strstatus(rc));
    goto done;
  }
  if (vsm_bus_layout_fallback(c.bus))
    VSM_WARN("participant index $VSM_DDS_INDEX is taken on domain %u (another run, or an "
             "ephemeral port): using a free one", (unsigned)o->domain);
  c.hop = c.plan->exchange == VSM_EXCHANGE_ONE_ROUND;
  /* the lockstep topics this run has (the one-round exchange has no Stage), for strangers */
  const unsigned steptopics = VSM_BIT(VSM_TOPIC_TICK) | VSM_BIT(VSM_TOPIC_STATE) |
                              VSM_BIT(VSM_TOPIC_REPORT) | (c.hop ? 0u : VSM_BIT(VSM_TOPIC_STAGE));
  c.watching = vsm_bus_self(c.bus, &c.self) == VSM_OK &&
               vsm_bus_watch_run(c.bus, c.run, steptopics, c.ids_sorted, c.n) == VSM_OK;
  if (!c.watching)
    VSM_WARN("cannot watch discovery: foreign endpoints on the lockstep topics go unnoticed");
  if (c.hop && (rc = publish_network(&c)) != VSM_OK) {
    VSM_ERROR("cannot publish the network for the one-round exchange: %s", vsm_strstatus(rc));
    goto done;
  }
  c.exchange = vsm_exchange_name(c.plan->exchange);
  VSM_DEBUG("exchange: %s", c.exchange);
  announce(&c, 0);
  if (c.final >= 0)
    VSM_INFO("run %08x: scenario %s, %zu nodes, %lld steps, domain %u; waiting for nodes",
             (unsigned)c.run, c.s->name, c.n, c.final, (unsigned)o->domain);
  else
    VSM_INFO("run %08x: scenario %s, %zu nodes, open-ended (stop with SIGINT or vsm-inject --stop), "
             "domain %u; waiting for nodes",
             (unsigned)c.run, c.s->name, c.n, (unsigned)o->domain);
  c.startup_seconds = -1.0;
  rc = lockstep(&c);
  if (c.id_taken) { /* before our clock: the run that has the id is not touched by us */
    VSM_ERROR("%s", c.lost_msg);
    status = 2;
    goto done;
  }
  c.finished = 1;
  const double wall = c.t_run_start > 0 ? vsm_cli_now() - c.t_run_start : 0.0;
  show_progress(&c, vsm_cli_now(), 1);
  vsm_recorder_final fin = {.mode = "dds",
                            .exchange = c.exchange,
                            .status = "ok",
                            .wall_seconds = wall,
                            .startup_seconds = c.startup_seconds,
                            .run_id = c.run};
  const int ended = rc == VSM_OK || rc == VSM_EUNSTABLE;
  if (ended) {
    /* END: the nodes exit 0; a diverged run is a result, not a failure */
    int wrc = publish_tick(&c, c.next_rec, 0, 1, rc == VSM_OK ? NULL : c.lost_msg);
    if (wrc != VSM_OK)
      VSM_WARN("could not publish the end of the run: %s", vsm_strstatus(wrc));
    if (rc == VSM_OK) {
      VSM_INFO("run %08x: %lld steps done in %.3f s", (unsigned)c.run, c.final, wall);
      if (c.signals_seen) { /* an open-ended run stopped by a signal: say which */
        snprintf(c.lost_msg, sizeof c.lost_msg, "stopped at step %lld: %s", c.final, c.sig_msg);
        fin.reason = c.lost_msg;
      }
    } else {
      VSM_WARN("run %08x %s", (unsigned)c.run, c.lost_msg);
      fin.status = "unstable";
      fin.reason = c.lost_msg;
    }
    /* let the nodes see the end before our writers go away; they report latencies */
    const double deadline = vsm_cli_now() + 5.0;
    while (!all_left(&c) && vsm_cli_now() < deadline && *o->stop <= c.signals_seen) {
      if (drain(&c) != VSM_OK)
        break;
      if (!all_left(&c))
        vsm_bus_wait(c.bus, 0.1);
    }
    if (!all_left(&c)) {
      char miss[256];
      missing_nodes(&c, 2, miss, sizeof miss);
      VSM_WARN("node(s) %s did not confirm the end of the run within 5 s", miss);
    }
  } else {
    if (!c.lost_msg[0])
      snprintf(c.lost_msg, sizeof c.lost_msg, "%s", vsm_strstatus(rc));
    VSM_ERROR("run %08x aborted at step %lld: %s", (unsigned)c.run, c.next_rec, c.lost_msg);
    int wrc = publish_tick(&c, c.next_rec, 0, 2, c.lost_msg);
    if (wrc != VSM_OK)
      VSM_WARN("could not publish the abort: %s", vsm_strstatus(wrc));
    fin.status = "aborted";
    fin.reason = c.lost_msg;
  }
  size_t n_lat = 0;
  for (size_t i = 0; i < c.n; i++)
    n_lat += c.nodes[i].n_lat;
  vsm_link_latency *lat = calloc(n_lat + 1, sizeof *lat);
  for (size_t i = 0; lat && i < c.n; i++) {
    if (c.nodes[i].n_lat) /* a node that never said goodbye has none (and lat NULL) */
      memcpy(&lat[fin.n_latency], c.nodes[i].lat, c.nodes[i].n_lat * sizeof *lat);
    fin.n_latency += c.nodes[i].n_lat;
    c.dropped_bad += c.nodes[i].dropped;
  }
  fin.latency = lat;
  fin.events = c.events;
  fin.dropped_foreign = c.dropped_foreign;
  fin.dropped_invalid = c.dropped_bad;
  vsm_foreign_endpoint *fe = calloc(c.n_foreign + 1, sizeof *fe);
  for (size_t k = 0; fe && k < c.n_foreign; k++, fin.n_foreign++) {
    fe[k].topic = c.foreign[k].topic;
    fe[k].kind = c.foreign[k].reader ? "reader" : "writer";
    fe[k].participant = c.foreign[k].participant;
    fe[k].guid = c.foreign[k].guid;
  }
  fin.foreign = fe;
  if (c.n_foreign)
    VSM_WARN("%zu foreign endpoint(s) on the run's lockstep topics (summary.json: foreign_endpoints)",
             c.n_foreign);
  if (c.trace_dropped)
    VSM_INFO("%llu trace samples were not written: an observer fell behind", c.trace_dropped);
  if (c.dropped_foreign || c.dropped_bad)
    VSM_INFO("dropped %llu samples of other runs/unknown nodes and %llu out-of-window or invalid",
             c.dropped_foreign, c.dropped_bad);
  /* events after the last recorded step (a stop, an early end) never applied */
  vsm_events_trim(c.events, c.rec.last_step);
  vsm_plan_trim(c.plan, c.rec.last_step);
  vsm_plan_update_final_eq(c.plan);
  char evpath[4200];
  snprintf(evpath, sizeof evpath, "%s/events.csv", out);
  if (vsm_events_write_csv(c.events, c.s->dt, evpath, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    rc = VSM_EIO;
  }
  if (vsm_recorder_finish(&c.rec, &fin, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    rc = VSM_EIO;
  }
  free(lat);
  free(fe);
  publish_status(&c, 2, vsm_cli_now());
  announce(&c, 2);
  if (ended && rc != VSM_EIO) {
    vsm_recorder_print_table(&c.rec, stdout);
    status = 0;
  }
done:
  vsm_bus_close(c.bus);
  if (have_rec)
    vsm_recorder_free(&c.rec);
  teardown(&c);
  free(c.handled);
  if (c.progress && c.progress != stderr && c.progress != o->progress_to)
    fclose(c.progress);
  return status;
}
