/* vsm_coord_runid: the run id, announced and claimed. RunInfo (transient-local) says which
 * run this coordinator has and in which state (0 waiting, 1 its clock runs, 2 ended).
 *
 * A coordinator announces its run id (RunInfo, transient-local, state "waiting") before it
 * listens RUN_PROBE_S (x $VSM_TIMEOUT_SCALE) for the RunInfo of other coordinators, and it
 * keeps listening until its clock starts. A run id is taken when another coordinator of it is
 * running, or waiting and launched earlier (equal launches: the smaller host name, then pid,
 * wins), so two coordinators that claim one id at nearly the same time still agree which one
 * yields. Before anything but RunInfo is written, the probe listens on while fewer runs have
 * been heard of than RunInfo writers are matched (a coordinator still starting up), up to
 * RUN_PROBE_MAX_S. An id the launcher drew at random ($VSM_RUN_DRAWN=1) is not probed: a
 * collision is a 2^-32 chance per run, and the check until the clock starts still refuses it. */
#include "vsm_coord_ctx.h"

#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_cli.h"
#include "vsm_law.h"
#include "vsm_log.h"
#include "vsm_status.h"

/* A random run id, not 0: the 64 random bits folded to 32. */
uint32_t coord_random_run_id(void) {
  const uint64_t r = vsm_cli_random64();
  const uint32_t v = (uint32_t)(r ^ (r >> 32));
  return v ? v : 1;
}

/* A drawing of the network needs its edges; a denser one than this is drawn as nodes only. */
#define RUNINFO_MAX_EDGES 4096

/* "vsm 30, sg 9": the laws in the order of vsm_law_id, with their counts (for observers). */
static void count_laws(coord_ctx *c) {
  size_t n_law[VSM_N_LAWS] = {0}, n_ctrl[2] = {0};
  for (size_t i = 0; i < c->n; i++) {
    n_law[c->s->nodes[i].prm.law]++;
    n_ctrl[c->s->nodes[i].prm.ctrl == VSM_CTRL_PI_WASHOUT]++;
  }
  size_t k = 0;
  c->laws[0] = '\0';
  for (int l = 0; l < VSM_N_LAWS; l++)
    if (n_law[l] && k < sizeof c->laws)
      k += (size_t)snprintf(c->laws + k, sizeof c->laws - k, "%s%s %zu", k ? ", " : "",
                            vsm_law_name((vsm_law_id)l), n_law[l]);
  if (!n_ctrl[0] || !n_ctrl[1])
    snprintf(c->controllers, sizeof c->controllers, "%s", n_ctrl[1] ? "pi_washout" : "none");
  else
    snprintf(c->controllers, sizeof c->controllers, "pi_washout %zu, none %zu", n_ctrl[1],
             n_ctrl[0]);
  /* the node ids and the edges (left out, not the run, when out of memory) */
  const size_t n = c->n;
  size_t ne = 0;
  for (size_t i = 0; i < n; i++)
    for (size_t j = i + 1; j < n; j++)
      ne += c->s->K[i * n + j] != 0.0;
  if (ne > RUNINFO_MAX_EDGES)
    ne = 0;
  c->ri_ids = malloc(n * sizeof *c->ri_ids);
  c->ri_edges = malloc((2 * ne + 1) * sizeof *c->ri_edges);
  if (!c->ri_ids || !c->ri_edges) {
    free(c->ri_ids);
    free(c->ri_edges);
    c->ri_ids = c->ri_edges = NULL;
    return;
  }
  for (size_t i = 0; i < n; i++)
    c->ri_ids[i] = (uint32_t)c->s->nodes[i].id;
  size_t e = 0;
  for (size_t i = 0; i < n && ne; i++)
    for (size_t j = i + 1; j < n; j++)
      if (c->s->K[i * n + j] != 0.0) {
        c->ri_edges[e++] = (uint32_t)i;
        c->ri_edges[e++] = (uint32_t)j;
      }
  c->ri_n_edges = ne;
}

void coord_announce(coord_ctx *c, int state) {
  if (!c->laws[0])
    count_laws(c);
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
  ri.out_dir = c->out_abs;
  ri.controller = c->controllers;
  ri.exchange = c->exchange ? (char *)c->exchange : "";
  ri.laws = c->laws;
  if (c->ri_ids) {
    ri.node_ids._length = ri.node_ids._maximum = (uint32_t)c->n;
    ri.node_ids._buffer = c->ri_ids;
    ri.coi_w._length = ri.coi_w._maximum = (uint32_t)c->n;
    ri.coi_w._buffer = c->plan->coi_w;
    ri.edges._length = ri.edges._maximum = (uint32_t)(2 * c->ri_n_edges);
    ri.edges._buffer = c->ri_edges;
  }
  int rc = vsm_bus_write(c->bus, VSM_TOPIC_RUN, &ri);
  if (rc != VSM_OK)
    VSM_WARN("cannot announce run %08x: %s", (unsigned)c->run, vsm_strstatus(rc));
}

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

void coord_announce(coord_ctx *c, int state);

/* VSM_OK: c->run is free (a random one is redrawn until it is); VSM_EINVAL with err naming
 * the other coordinator when the --run id is taken. */
int coord_claim_run_id(coord_ctx *c, char *err, size_t errlen) {
  run_probe *p = calloc(1, sizeof *p);
  if (!p)
    return VSM_ENOMEM;
  p->c = c;
  double scale = 1.0;
  char serr[160];
  if (vsm_cli_env_scale(&scale, serr, sizeof serr) != 0)
    scale = 1.0;
  if (c->o->run)
    coord_announce(c, 0); /* so that a coordinator claiming the same id now sees ours */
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
      c->run = coord_random_run_id(); /* a random id that collides: draw again, check all seen */
      k = (size_t)-1;
    }
  free(p);
  return rc;
}

/* Until the clock starts: has a coordinator that takes our run id shown up since the probe
 * (a slow discovery)? Then err says whose it is. */
int coord_run_id_lost(coord_ctx *c, char *err, size_t errlen) {
  run_probe p;
  memset(&p, 0, sizeof p);
  p.c = c;
  if (vsm_bus_take(c->bus, VSM_TOPIC_RUN, on_runinfo, &p) < 0 || !p.taken)
    return 0;
  taken_message(c, &p, err, errlen);
  return 1;
}
