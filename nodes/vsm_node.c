/* vsm_node: the generator process's protocol and integration loop; see vsm_node.h and
 * docs/protocol.md. */
#include "vsm_node.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_delay.h"
#include "vsm_histo.h"
#include "vsm_log.h"
#include "vsm_rk4.h"
#include "vsm_status.h"

/* Buffers are rings indexed by step. A neighbour's samples are kept from the oldest one a
 * delayed link can still select (n - dmax) to the newest it can have sent: it is never more
 * than the coordinator's tick window ahead of us. Ticks are kept back to n - ref_delay. */
static long ring_size(long need) {
  long r = 16;
  while (r < need)
    r *= 2;
  return r;
}
/* States sent to the coordinator per Report sample. */
#define REPORT_BLOCK 32

typedef struct {
  long long step; /* step this slot holds, -1 = empty */
  int have_state, have_stage;
  double theta, omega, a3, a4;
} nb_slot;

typedef struct {
  uint32_t id;
  double K;
  double theta0; /* pre-t=0 history */
  int lost;
  vsm_link link; /* which of its samples we use at each step */
  long src;      /* sample in use this step (-1: the pre-t=0 history) */
  long held_step; /* which older sample held[] holds (-2: none) */
  double held[4]; /* its four stage angles: after a run of losses it may be older than the ring */
  nb_slot *ring; /* [nb_ring] */
  vsm_histo lat; /* observed real latency of its samples */
} nb_t;

typedef struct {
  long long step; /* -1 = empty */
  double wref[3];
  size_t n_dp, cap_dp;
  double *dp; /* this node's power increments at this step, in order */
} tick_slot;

typedef struct {
  const vsm_node_opts *o;
  vsm_bus *bus;
  uint64_t nonce;
  uint32_t run;
  /* configuration from the coordinator */
  int have_cfg, cfg_rejected;
  int joined; /* run partition readers exist */
  int zoh;    /* coupling_mode zoh: neighbours' step-start angles at every stage, no Stage */
  char reason[256];
  uint32_t n_nodes;
  double dt, step_timeout;
  double realtime; /* the coordinator's pacing factor, 0 = as fast as possible */
  long long steps;
  vsm_node_params p;
  double P, theta0;
  nb_t *nb;
  size_t k;
  double *Kbuf, *abuf;
  double *phibuf; /* [k] phase shift of each neighbour's edge, rad */
  long nb_ring, dmax_in, ref_delay;
  /* lockstep */
  tick_slot *ticks;
  long tick_ring;
  long long cur; /* step being computed */
  int ended, aborted, coord_lost;
  char abort_reason[256];
  unsigned long long dropped;
  vsm_Row report[REPORT_BLOCK];
  uint32_t n_report;
  long long report_first; /* step of report[0] */
  unsigned long long n_wait, n_wait_timeout; /* wait statistics (debug log) */
  double t_wait;
} node_ctx;


/* The Join nonce: random, never 0 (the coordinator's "unassigned"). */
static uint64_t make_nonce(void) { return vsm_cli_random64(); }

static nb_t *find_nb(node_ctx *c, uint32_t id) {
  for (size_t j = 0; j < c->k; j++) /* degree is small; a linear scan beats a hash here */
    if (c->nb[j].id == id)
      return &c->nb[j];
  return NULL;
}

/* --- sample handlers ---------------------------------------------------------------------- */

static void on_config(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  node_ctx *c = ctx;
  const vsm_Config *cfg = sample;
  if (!alive || c->have_cfg || cfg->node != c->o->id || cfg->nonce != c->nonce)
    return;
  if (c->o->run && cfg->run != c->o->run)
    return;
  c->have_cfg = 1;
  c->run = cfg->run;
  if (cfg->status != 0) {
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "%s", cfg->reason ? cfg->reason : "(no reason given)");
    return;
  }
  c->n_nodes = cfg->n_nodes;
  c->dt = cfg->dt;
  c->steps = cfg->steps;
  c->step_timeout = cfg->step_timeout;
  c->realtime = cfg->realtime;
  c->p.M = cfg->M;
  c->p.D = cfg->D;
  c->p.Kp = cfg->Kp;
  c->p.Ki = cfg->Ki;
  c->p.tau = cfg->tau;
  c->p.ctrl = cfg->controller == 1 ? VSM_CTRL_PI_WASHOUT : VSM_CTRL_NONE;
  c->P = cfg->P0;
  c->theta0 = cfg->theta0;
  c->k = cfg->neighbors._length;
  c->ref_delay = (long)cfg->ref_delay;
  c->zoh = cfg->zoh != 0;
  c->nb = calloc(c->k ? c->k : 1, sizeof *c->nb);
  c->Kbuf = calloc(c->k ? c->k : 1, sizeof *c->Kbuf);
  c->abuf = calloc(c->k ? c->k : 1, sizeof *c->abuf);
  c->phibuf = calloc(c->k ? c->k : 1, sizeof *c->phibuf);
  if (!c->nb || !c->Kbuf || !c->abuf || !c->phibuf) {
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "out of memory");
    return;
  }
  for (size_t j = 0; j < c->k; j++) {
    const vsm_Neighbor *nb = &cfg->neighbors._buffer[j];
    c->nb[j].id = nb->id;
    c->nb[j].K = nb->K;
    c->nb[j].theta0 = nb->theta0;
    c->Kbuf[j] = nb->K;
    c->phibuf[j] = nb->phi;
    vsm_link_init(&c->nb[j].link, cfg->seed, nb->id, c->o->id, (long)nb->delay, cfg->jitter, cfg->dt,
                  cfg->loss);
    c->nb[j].held_step = -2;
    if (c->nb[j].link.dmax > c->dmax_in)
      c->dmax_in = c->nb[j].link.dmax;
  }
  c->nb_ring = ring_size(c->dmax_in + VSM_TICK_WINDOW + 8);
  c->tick_ring = ring_size(c->ref_delay + VSM_TICK_WINDOW + 2 * VSM_TICK_BATCH + 8);
  c->ticks = calloc((size_t)c->tick_ring, sizeof *c->ticks);
  if (!c->ticks) {
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "out of memory");
    return;
  }
  for (long r = 0; r < c->tick_ring; r++)
    c->ticks[r].step = -1;
  for (size_t j = 0; j < c->k; j++) {
    c->nb[j].ring = calloc((size_t)c->nb_ring, sizeof(nb_slot));
    if (!c->nb[j].ring) {
      c->cfg_rejected = 1;
      snprintf(c->reason, sizeof c->reason, "out of memory");
      return;
    }
    for (long r = 0; r < c->nb_ring; r++)
      c->nb[j].ring[r].step = -1;
  }
}

static void on_tick(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  node_ctx *c = ctx;
  const vsm_Tick *t = sample;
  if (!alive) {
    c->coord_lost = 1;
    return;
  }
  if (t->run != c->run) {
    c->dropped++;
    return;
  }
  if (t->kind == 1) {
    c->ended = 1;
    return;
  }
  if (t->kind == 2) {
    c->aborted = 1;
    snprintf(c->abort_reason, sizeof c->abort_reason, "%s", t->reason ? t->reason : "");
    return;
  }
  if (t->count == 0 || t->omega_ref._length != 3 * t->count || t->step < c->cur ||
      t->step + (long long)t->count > c->cur + c->tick_ring - c->ref_delay - 1 ||
      t->step + (long long)t->count > c->steps + 1) {
    c->dropped++;
    return;
  }
  if (t->final_step >= 0 && t->final_step < c->steps && t->final_step >= c->cur)
    c->steps = t->final_step; /* the run ends earlier (a stop, or an open-ended run) */
  for (uint32_t k = 0; k < t->count; k++) {
    const long long step = t->step + k;
    tick_slot *s = &c->ticks[step & (c->tick_ring - 1)];
    if (s->step == step) {
      c->dropped++; /* duplicate */
      continue;
    }
    s->step = step;
    memcpy(s->wref, &t->omega_ref._buffer[3 * k], sizeof s->wref);
    s->n_dp = 0;
    for (uint32_t e = 0; e < t->events._length; e++) {
      const vsm_Event *ev = &t->events._buffer[e];
      if (ev->node != c->o->id || ev->step != step)
        continue;
      if (s->n_dp == s->cap_dp) {
        size_t nc = s->cap_dp ? 2 * s->cap_dp : 4;
        double *q = realloc(s->dp, nc * sizeof *q);
        if (!q) {
          c->aborted = 1;
          snprintf(c->abort_reason, sizeof c->abort_reason, "out of memory");
          return;
        }
        s->dp = q;
        s->cap_dp = nc;
      }
      s->dp[s->n_dp++] = ev->dP;
    }
  }
}

static nb_slot *slot_for(node_ctx *c, uint32_t node, uint32_t run, long long step, int *lost,
                         int alive, double latency) {
  nb_t *nb = find_nb(c, node);
  if (!nb)
    return NULL; /* not a neighbour: every node hears every State, only neighbours matter */
  if (!alive) {
    nb->lost = 1;
    *lost = 1;
    return NULL;
  }
  if (run != c->run || step >= c->cur + c->nb_ring - c->dmax_in - 2) {
    c->dropped++;
    return NULL;
  }
  if (step < c->cur - c->dmax_in - 1)
    return NULL; /* our run's, but older than any link can still select: not needed */
  vsm_histo_add(&nb->lat, latency);
  nb_slot *s = &nb->ring[step & (c->nb_ring - 1)];
  if (s->step != step) {
    s->step = step;
    s->have_state = s->have_stage = 0;
  }
  return s;
}

static void on_state(void *ctx, const void *sample, int alive, double latency) {
  node_ctx *c = ctx;
  const vsm_State *m = sample;
  int lost = 0;
  nb_slot *s = slot_for(c, m->node, m->run, m->step, &lost, alive, latency);
  if (!s)
    return;
  if (!isfinite(m->theta) || !isfinite(m->omega) || s->have_state) {
    c->dropped++;
    return;
  }
  s->theta = m->theta;
  s->omega = m->omega;
  s->have_state = 1;
}

static void on_stage(void *ctx, const void *sample, int alive, double latency) {
  node_ctx *c = ctx;
  const vsm_Stage *m = sample;
  int lost = 0;
  nb_slot *s = slot_for(c, m->node, m->run, m->step, &lost, alive, latency);
  if (!s)
    return;
  if (!isfinite(m->a3) || !isfinite(m->a4) || s->have_stage) {
    c->dropped++;
    return;
  }
  s->a3 = m->a3;
  s->a4 = m->a4;
  s->have_stage = 1;
}

static int drain(node_ctx *c) {
  int rc;
  /* Always drain Config: every node hears every node's answer, and a sample left in a reader
   * would keep the waitset triggered (a busy loop). */
  if (vsm_bus_take(c->bus, VSM_TOPIC_CONFIG, on_config, c) < 0)
    return VSM_EDDS;
  if (!c->joined)
    return VSM_OK;
  if ((rc = vsm_bus_take(c->bus, VSM_TOPIC_TICK, on_tick, c)) < 0)
    return VSM_EDDS;
  if (c->k > 0 && ((rc = vsm_bus_take(c->bus, VSM_TOPIC_STATE, on_state, c)) < 0 ||
                   (rc = vsm_bus_take(c->bus, VSM_TOPIC_STAGE, on_stage, c)) < 0))
    return VSM_EDDS;
  return VSM_OK;
}

/* --- waiting ------------------------------------------------------------------------------ */

typedef int (*ready_fn)(node_ctx *c);

static int cfg_ready(node_ctx *c) { return c->have_cfg; }

static int wired_ready(node_ctx *c) {
  /* every neighbour reads our State/Stage and we read each neighbour's (the coupling is
   * symmetric); the coordinator reads our Report and writes our Tick */
  int r, w, k = (int)c->k;
  if (k > 0 && (vsm_bus_matched(c->bus, VSM_TOPIC_STATE, &r, &w) != VSM_OK || r < k || w < k))
    return 0;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_REPORT, &r, &w) != VSM_OK || r < 1)
    return 0;
  if (k > 0 && (vsm_bus_matched(c->bus, VSM_TOPIC_STAGE, &r, &w) != VSM_OK || r < k || w < k))
    return 0;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_TICK, &r, &w) != VSM_OK || w < 1)
    return 0;
  return 1;
}

static int tick_ready(node_ctx *c) {
  return c->ticks[c->cur & (c->tick_ring - 1)].step == c->cur;
}

/* The slot holding the sample neighbour j's link selected this step, or NULL for the
 * pre-t=0 history. */
static const nb_slot *src_slot(const node_ctx *c, size_t j) {
  const nb_t *nb = &c->nb[j];
  return nb->src < 0 ? NULL : &nb->ring[nb->src & (c->nb_ring - 1)];
}

/* Whether the sample neighbour j's link selected is here. An older sample (not this step's)
 * is copied out of the ring the first time it is complete, and held from then on. */
static int have(node_ctx *c, size_t j, int stage) {
  nb_t *nb = &c->nb[j];
  if (nb->src < 0 || (nb->src != c->cur && nb->held_step == nb->src))
    return 1;
  const nb_slot *s = src_slot(c, j);
  if (s->step != nb->src)
    return 0;
  if (nb->src == c->cur)
    return (stage && !c->zoh) ? s->have_stage : s->have_state;
  if (!s->have_state || (!c->zoh && !s->have_stage))
    return 0;
  vsm_stage_angles a;
  vsm_rk4_angles12(s->theta, s->omega, c->dt, &a);
  nb->held[0] = a.a[0];
  nb->held[1] = c->zoh ? a.a[0] : a.a[1];
  nb->held[2] = c->zoh ? a.a[0] : s->a3;
  nb->held[3] = c->zoh ? a.a[0] : s->a4;
  nb->held_step = nb->src;
  return 1;
}

static int states_ready(node_ctx *c) {
  for (size_t j = 0; j < c->k; j++)
    if (!have(c, j, 0))
      return 0;
  return 1;
}

static int stages_ready(node_ctx *c) {
  for (size_t j = 0; j < c->k; j++)
    if (!have(c, j, 1))
      return 0;
  return 1;
}

static int end_ready(node_ctx *c) { return c->ended; }

/* Neighbours whose data for the current step is missing, for the timeout message. */
static void missing_list(node_ctx *c, int stage, char *buf, size_t len) {
  size_t used = 0;
  buf[0] = 0;
  for (size_t j = 0; j < c->k && used + 16 < len; j++)
    if (!have(c, j, stage))
      used += (size_t)snprintf(buf + used, len - used, "%s%u", used ? ", " : "", (unsigned)c->nb[j].id);
}

/* Send the states gathered so far to the coordinator (a full block, the last step, or a wait
 * that is taking long: then the coordinator sees exactly which node is behind). */
static int flush_report(node_ctx *c) {
  if (c->n_report == 0)
    return VSM_OK;
  vsm_Report rep = {c->run, c->o->id, c->report_first, {c->n_report, c->n_report, c->report, false}};
  int rc = vsm_bus_write(c->bus, VSM_TOPIC_REPORT, &rep);
  if (rc != VSM_OK)
    VSM_ERROR("publishing the report up to step %lld failed: %s", c->cur, vsm_strstatus(rc));
  else
    c->n_report = 0;
  return rc;
}

static int wait_for(node_ctx *c, ready_fn ready, double timeout, const char *what) {
  const double start = vsm_cli_now(), deadline = start + timeout;
  double lost_since = 0.0;
  int flushed = 0;
  for (;;) {
    if (drain(c) != VSM_OK) {
      VSM_ERROR("DDS read failed while waiting for %s", what);
      return VSM_EDDS;
    }
    if (c->aborted) {
      VSM_ERROR("the coordinator aborted the run at step %lld: %s", c->cur, c->abort_reason);
      return VSM_EREJECT;
    }
    if (ready(c))
      return VSM_OK;
    if (c->ended)
      return 1; /* the coordinator ended the run early (it diverged): not an error */
    if (c->coord_lost) {
      VSM_ERROR("lost the coordinator (its writer disappeared) while waiting for %s at step %lld",
                what, c->cur);
      return VSM_ELOST;
    }
    /* After the last step a neighbour that leaves is done, not lost: only the coordinator's
     * END matters then. And a neighbour that left may have seen an END (an early end) that
     * has not reached us yet: give the coordinator's word a moment before calling it lost. */
    for (size_t j = 0; j < c->k && ready != end_ready; j++)
      if (c->nb[j].lost) {
        if (lost_since == 0.0)
          lost_since = vsm_cli_now();
        if (vsm_cli_now() - lost_since < 1.0)
          break;
        VSM_ERROR("lost neighbour node %u while waiting for %s at step %lld",
                  (unsigned)c->nb[j].id, what, c->cur);
        return VSM_ELOST;
      }
    if (*c->o->stop) {
      VSM_ERROR("interrupted while waiting for %s", what);
      return VSM_EINTR;
    }
    const double now = vsm_cli_now();
    if (!flushed && c->joined && (ready == tick_ready || now - start > 0.25)) {
      flushed = 1;
      if (flush_report(c) != VSM_OK)
        return VSM_EDDS;
    }
    double rem = deadline - now;
    if (rem <= 0) {
      char miss[256] = "";
      if (ready == states_ready || ready == stages_ready)
        missing_list(c, ready == stages_ready, miss, sizeof miss);
      VSM_ERROR("timed out after %.1f s waiting for %s%s%s", timeout, what,
                miss[0] ? " from node(s) " : "", miss);
      return VSM_ETIMEOUT;
    }
    const double tw = vsm_cli_now();
    int wr = vsm_bus_wait(c->bus, rem < 0.25 ? rem : 0.25);
    c->t_wait += vsm_cli_now() - tw;
    c->n_wait++;
    if (wr == 0)
      c->n_wait_timeout++;
    if (wr < 0) {
      VSM_ERROR("DDS wait failed while waiting for %s", what);
      return VSM_EDDS;
    }
  }
}

/* --- the run ------------------------------------------------------------------------------ */

static int publish_join(node_ctx *c, int phase) {
  vsm_Join j;
  memset(&j, 0, sizeof j);
  j.node = c->o->id;
  j.nonce = c->nonce;
  j.run = c->o->run ? c->o->run : c->run;
  j.pid = (int32_t)getpid();
  j.phase = (uint8_t)phase;
  vsm_Latency *lat = NULL;
  if (phase == 2 && (lat = calloc(c->k + 1, sizeof *lat)) != NULL) {
    uint32_t n = 0;
    for (size_t e = 0; e < c->k; e++) {
      const vsm_histo *h = &c->nb[e].lat;
      lat[n].from = c->nb[e].id;
      lat[n].count = h->count;
      lat[n].median = h->count ? vsm_histo_quantile(h, 0.5) : 0.0;
      lat[n].p99 = h->count ? vsm_histo_quantile(h, 0.99) : 0.0;
      n++;
    }
    j.latency._buffer = lat;
    j.latency._length = j.latency._maximum = n;
    j.dropped = c->dropped;
  }
  int rc = vsm_bus_write(c->bus, VSM_TOPIC_JOIN, &j);
  free(lat);
  return rc;
}

static double coupling(node_ctx *c, double theta_i, int stage) {
  if (c->zoh)
    stage = 0;
  for (size_t j = 0; j < c->k; j++) {
    const nb_slot *s = src_slot(c, j);
    if (!s) {
      c->abuf[j] = c->nb[j].theta0;
      continue;
    }
    if (c->nb[j].src != c->cur) {
      c->abuf[j] = c->nb[j].held[stage];
      continue;
    }
    switch (stage) {
    case 0: c->abuf[j] = s->theta; break;
    case 1: {
      vsm_stage_angles a;
      vsm_rk4_angles12(s->theta, s->omega, c->dt, &a);
      c->abuf[j] = a.a[1];
      break;
    }
    case 2: c->abuf[j] = s->a3; break;
    default: c->abuf[j] = s->a4; break;
    }
  }
  return vsm_coupling_sum_phi(theta_i, c->k, c->Kbuf, c->phibuf, c->abuf);
}

static int integrate(node_ctx *c) {
  vsm_node_state y = {c->theta0, 0.0, 0.0};
  const double step_wait = 2.0 * c->step_timeout; /* the coordinator names a culprit first */
  char what[96];
  for (c->cur = 0;; c->cur++) {
    snprintf(what, sizeof what, "the coordinator's tick for step %lld", c->cur);
    /* a paced run grants a step only when the wall clock reaches it */
    const double tick_wait = step_wait + (c->realtime > 0 ? 2.0 * c->dt / c->realtime : 0.0);
    int rc = wait_for(c, tick_ready, tick_wait, what);
    if (rc != VSM_OK)
      return rc;
    const tick_slot *t = &c->ticks[c->cur & (c->tick_ring - 1)];
    for (size_t e = 0; e < t->n_dp; e++)
      c->P += t->dp[e];
    /* the reference as it reaches us: the broadcast of step cur - ref_delay */
    double wref[3];
    const long long rs = c->cur - c->ref_delay;
    if (rs >= 0) {
      memcpy(wref, c->ticks[rs & (c->tick_ring - 1)].wref, sizeof wref);
    } else {
      wref[0] = wref[1] = wref[2] = c->ticks[0].wref[0];
    }
    for (size_t j = 0; j < c->k; j++)
      c->nb[j].src = vsm_link_advance(&c->nb[j].link, (long)c->cur);
    if (c->n_report == 0)
      c->report_first = c->cur;
    vsm_Row *row = &c->report[c->n_report++];
    row->theta = y.theta;
    row->omega = y.omega;
    row->z = y.z;
    row->u = vsm_model_u(&c->p, &y, wref[0]);
    row->p_m = c->P;
    if ((c->n_report == REPORT_BLOCK || c->cur == c->steps) && (rc = flush_report(c)) != VSM_OK)
      return rc;
    if (c->cur == c->o->stall_at) { /* fault injection for the tests: alive but stuck */
      VSM_WARN("stalling at step %lld (VSM_NODE_STALL_AT)", c->cur);
      while (!*c->o->stop) {
        struct timespec ts = {0, 100 * 1000 * 1000};
        nanosleep(&ts, NULL);
      }
    }
    if (c->cur == c->steps)
      return VSM_OK;
    vsm_State st = {c->run, c->o->id, c->cur, y.theta, y.omega};
    if ((rc = vsm_bus_write(c->bus, VSM_TOPIC_STATE, &st)) != VSM_OK) {
      VSM_ERROR("publishing state of step %lld failed: %s", c->cur, vsm_strstatus(rc));
      return rc;
    }

    snprintf(what, sizeof what, "neighbour states of step %lld", c->cur);
    if ((rc = wait_for(c, states_ready, step_wait, what)) != VSM_OK)
      return rc;
    vsm_stage_angles mine;
    vsm_rk4_angles12(y.theta, y.omega, c->dt, &mine);
    double S1 = coupling(c, mine.a[0], 0), S2 = coupling(c, mine.a[1], 1);
    vsm_rk4_work w;
    vsm_rk4_round_a(&c->p, &y, c->P, S1, S2, wref, c->dt, &w, &mine);
    if (!c->zoh) {
      vsm_Stage sg = {c->run, c->o->id, c->cur, mine.a[2], mine.a[3]};
      if ((rc = vsm_bus_write(c->bus, VSM_TOPIC_STAGE, &sg)) != VSM_OK) {
        VSM_ERROR("publishing stage angles of step %lld failed: %s", c->cur, vsm_strstatus(rc));
        return rc;
      }
      snprintf(what, sizeof what, "neighbour stage angles of step %lld", c->cur);
      if ((rc = wait_for(c, stages_ready, step_wait, what)) != VSM_OK)
        return rc;
    }
    double S3 = coupling(c, mine.a[2], 2), S4 = coupling(c, mine.a[3], 3);
    vsm_rk4_round_b(&c->p, &y, c->P, S3, S4, wref, c->dt, &w, &y);
  }
}

int vsm_node_run(const vsm_node_opts *o) {
  node_ctx c;
  memset(&c, 0, sizeof c);
  c.o = o;
  c.nonce = make_nonce();
  int status = 1, rc;
  if ((rc = vsm_bus_open(&c.bus, o->domain, VSM_BIT(VSM_TOPIC_CONFIG), VSM_BIT(VSM_TOPIC_JOIN))) !=
      VSM_OK) {
    VSM_ERROR("cannot open DDS domain %u: %s", (unsigned)o->domain, vsm_strstatus(rc));
    goto out;
  }
  if ((rc = publish_join(&c, 0)) != VSM_OK) {
    VSM_ERROR("cannot announce node %u: %s", (unsigned)o->id, vsm_strstatus(rc));
    goto out;
  }
  char what[160];
  snprintf(what, sizeof what, "a coordinator's configuration for node %u on domain %u%s",
           (unsigned)o->id, (unsigned)o->domain, o->run ? " (run given by --run)" : "");
  if (wait_for(&c, cfg_ready, o->start_timeout, what) != VSM_OK)
    goto out;
  if (c.cfg_rejected) {
    VSM_ERROR("refused by the coordinator of run %08x: %s", (unsigned)c.run, c.reason);
    status = 2;
    goto out;
  }
  VSM_DEBUG("configured for run %08x: %u nodes, %zu neighbours, %lld steps", (unsigned)c.run,
            (unsigned)c.n_nodes, c.k, c.steps);
  uint32_t *nb_ids = calloc(c.k + 1, sizeof *nb_ids);
  for (size_t j = 0; nb_ids && j < c.k; j++)
    nb_ids[j] = c.nb[j].id;
  rc = nb_ids ? vsm_bus_join_run(c.bus, c.run, VSM_BIT(VSM_TOPIC_TICK), VSM_BIT(VSM_TOPIC_REPORT))
              : VSM_ENOMEM;
  if (rc == VSM_OK) /* the neighbour exchange goes only to the neighbours */
    rc = vsm_bus_route_node(c.bus, c.run, o->id, nb_ids, c.k,
                            VSM_BIT(VSM_TOPIC_STATE) | VSM_BIT(VSM_TOPIC_STAGE),
                            VSM_BIT(VSM_TOPIC_STATE) | VSM_BIT(VSM_TOPIC_STAGE));
  free(nb_ids);
  if (rc != VSM_OK) {
    VSM_ERROR("cannot join run %08x: %s", (unsigned)c.run, vsm_strstatus(rc));
    goto out;
  }
  c.joined = 1;
  if (wait_for(&c, wired_ready, o->start_timeout, "all participants of the run to be discovered") !=
      VSM_OK)
    goto out;
  if ((rc = publish_join(&c, 1)) != VSM_OK) {
    VSM_ERROR("cannot report ready: %s", vsm_strstatus(rc));
    goto out;
  }
  rc = integrate(&c);
  if (rc < 0)
    goto out;
  if (rc == 0 &&
      wait_for(&c, end_ready, 2.0 * c.step_timeout + 5.0, "the coordinator's end of run") != VSM_OK)
    goto out;
  if (c.dropped)
    VSM_INFO("dropped %llu stray samples", c.dropped);
  publish_join(&c, 2);
  VSM_DEBUG("%llu waits (%llu timed out), %.3f s waiting", c.n_wait, c.n_wait_timeout, c.t_wait);
  status = 0;
out:
  vsm_bus_close(c.bus);
  for (long i = 0; c.ticks && i < c.tick_ring; i++)
    free(c.ticks[i].dp);
  free(c.ticks);
  for (size_t j = 0; c.nb && j < c.k; j++)
    free(c.nb[j].ring);
  free(c.nb);
  free(c.Kbuf);
  free(c.phibuf);
  free(c.abuf);
  return status;
}
