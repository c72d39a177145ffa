/* vsm_node: the generator process's protocol and integration loop; see vsm_node.h and
 * docs/protocol.md. */
#include "vsm_node.h"

#include <math.h>
#include <pthread.h>
#include <sys/resource.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_codec.h"
#include "vsm_delay.h"
#include "vsm_exchange.h"
#include "vsm_histo.h"
#include "vsm_law.h"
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

enum { PH_TICK, PH_SEND_STATE, PH_STATES, PH_STAGES, PH_DONE, PH_STALLED };         /* lockstep phases */
enum { PEND_NONE, PEND_STATE, PEND_STAGE, PEND_REPORT };              /* a write left to the main thread */

typedef struct {
  long long step; /* step this slot holds, -1 = empty */
  int have_state, have_stage;
  unsigned parts; /* the four-round exchange: bit 2, 3, 4 set when that stage's angle is here */
  vsm_exchange_sample m; /* what the neighbour sent for this step */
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
  long long step; /* -1 = empty */
  double theta, omega, z, P, p_m;
} hop_slot;

typedef struct {
  uint32_t id;
  int lost;
  hop_slot *ring;       /* [nb_ring] */
  vsm_stage_angles a;   /* its a1, a2 at the current step */
} member_t;

typedef struct {
  vsm_node_params p;
  size_t self;          /* its member index */
  size_t k;             /* its degree */
  long *nb;             /* [k] member index of each of its neighbours, -1 = this node */
  const double *K, *phi; /* [k], into net */
} hopnb_t;

typedef struct {
  const vsm_node_opts *o;
  vsm_bus *bus;
  uint64_t nonce;
  uint32_t run;
  /* configuration from the coordinator */
  int have_cfg, cfg_rejected;
  int joined; /* run partition readers exist */
  vsm_exchange exchange; /* the run's exchange (Config.exchange, vsm_exchange.h) */
  int zoh;       /* the zoh exchange: neighbours' step-start angles at every stage, no Stage */
  int four;      /* the four-round exchange: every stage angle is a Stage of its own */
  int stage;     /* staged: the RK4 stage (0..3) whose angles are awaited */
  char reason[256];
  uint32_t n_nodes;
  double dt, step_timeout;
  double start_wait; /* s: wiring up, and then the first tick (the start phase) */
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
  unsigned long long n_wait; /* wait statistics (debug log) */
  double t_wait;
  /* the lockstep state machine (advance()), shared by the receive thread and the main thread */
  pthread_mutex_t mu;
  pthread_cond_t cv;
  int listener;                 /* advance() runs in Cyclone's receive thread */
  int stopped;                  /* the lockstep is over: the listeners only take */
  int phase;                    /* PH_* */
  unsigned long long progress;  /* phases completed: the main thread's measure of progress */
  int failed;                   /* a write or read failed in advance(): status, fail_msg */
  char fail_msg[160];
  vsm_node_state y;             /* own states at the start of step cur */
  double wref[3];               /* omega_ref at t, t + h/2, t + h of step cur, rad/s */
  vsm_rk4_work w;
  vsm_stage_angles mine;        /* own stage angles of step cur */
  /* the one-round exchange (Config.hop): every node of the two-hop neighbourhood H */
  int hop;                      /* 1: this run exchanges one round per step */
  int have_net;                 /* the Network of our run is here and built */
  vsm_wire_network nets[4];     /* Networks seen before our Config told us the run */
  size_t n_nets;
  vsm_wire_network net;         /* ours (owns the arrays hopnb points into) */
  member_t *mem;                /* [n_mem], sorted by id */
  size_t n_mem;
  hopnb_t *hnb;                 /* [k]: each neighbour's round A inputs */
  double *hbuf1, *hbuf2;        /* scratch [max degree] */
  double *ha1, *ha2, *ha3, *ha4; /* [k] the neighbours' four stage angles */
  int pending;                  /* PEND_*: a write that would have blocked, for the main thread */
  vsm_State pend_state;
  vsm_Stage pend_stage;
  unsigned long long n_pending_writes; /* how often that happened (debug log) */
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
  if (!alive) { /* the writer of our Config is gone: the coordinator, before any Tick matched */
    if (c->have_cfg && cfg->node == c->o->id && cfg->nonce == c->nonce)
      c->coord_lost = 1;
    return;
  }
  if (c->have_cfg || cfg->node != c->o->id || cfg->nonce != c->nonce)
    return;
  if (c->o->run && cfg->run != c->o->run)
    return;
  c->have_cfg = 1;
  c->run = cfg->run;
  vsm_node_config nc;
  const int drc = vsm_codec_config_decode(cfg, &nc);
  if (drc != VSM_OK) {
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "%s", drc == VSM_ENOMEM ? "out of memory"
                                                 : "the coordinator's Config is malformed");
    return;
  }
  if (nc.rejected) {
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "%s", nc.reason);
    return;
  }
  c->n_nodes = nc.n_nodes;
  c->dt = nc.dt;
  c->steps = nc.steps;
  c->step_timeout = nc.step_timeout;
  c->realtime = nc.realtime;
  c->p = nc.p;
  c->P = nc.P0;
  c->theta0 = nc.theta0;
  c->k = nc.k;
  c->ref_delay = nc.ref_delay;
  c->exchange = nc.exchange;
  c->zoh = nc.exchange == VSM_EXCHANGE_ZOH;
  c->hop = nc.exchange == VSM_EXCHANGE_ONE_ROUND;
  c->four = nc.exchange == VSM_EXCHANGE_FOUR_ROUND;
  c->nb = calloc(c->k ? c->k : 1, sizeof *c->nb);
  c->Kbuf = calloc(c->k ? c->k : 1, sizeof *c->Kbuf);
  c->abuf = calloc(c->k ? c->k : 1, sizeof *c->abuf);
  c->phibuf = calloc(c->k ? c->k : 1, sizeof *c->phibuf);
  if (!c->nb || !c->Kbuf || !c->abuf || !c->phibuf) {
    vsm_codec_node_config_free(&nc);
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "out of memory");
    return;
  }
  for (size_t j = 0; j < c->k; j++) {
    const vsm_wire_neighbor *nb = &nc.nb[j];
    c->nb[j].id = nb->id;
    c->nb[j].K = nb->K;
    c->nb[j].theta0 = nb->theta0;
    c->Kbuf[j] = nb->K;
    c->phibuf[j] = nb->phi;
    vsm_link_init(&c->nb[j].link, nc.seed, nb->id, c->o->id, nb->delay, nc.jitter, nc.dt, nc.loss);
    c->nb[j].held_step = -2;
    if (c->nb[j].link.dmax > c->dmax_in)
      c->dmax_in = c->nb[j].link.dmax;
  }
  vsm_codec_node_config_free(&nc);
  /* Two rounds (delays): a neighbour may be its delay plus the coordinator's window ahead.
   * One round: every member of the two-hop neighbourhood waits for this node's State too (the
   * coupling is symmetric), so none is more than one step ahead of the step this node is on:
   * its States for cur and cur + 1 are all a ring holds (on_state_hop drops anything beyond
   * the ring, and the run then stops on its step timeout instead of computing with it). */
  c->nb_ring = c->hop ? 16 : ring_size(c->dmax_in + VSM_TICK_WINDOW + 8);
  c->tick_ring = ring_size(c->ref_delay + VSM_TICK_WINDOW + 2 * VSM_TICK_BATCH + 8);
  c->ticks = calloc((size_t)c->tick_ring, sizeof *c->ticks);
  if (!c->ticks) {
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "out of memory");
    return;
  }
  for (long r = 0; r < c->tick_ring; r++)
    c->ticks[r].step = -1;
  for (size_t j = 0; !c->hop && j < c->k; j++) { /* one round: the members' rings instead */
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
  if (!vsm_codec_tick_valid(t) || t->step < c->cur ||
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
    memcpy(s->wref, vsm_codec_tick_wref(t, k), sizeof s->wref);
    s->n_dp = 0;
    for (size_t e = 0; e < vsm_codec_tick_n_events(t); e++) {
      const vsm_Event *ev = vsm_codec_tick_event(t, e);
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
    s->parts = 0;
  }
  return s;
}

static void on_state_hop(node_ctx *c, const vsm_State *m, int alive, double latency);

static void on_state(void *ctx, const void *sample, int alive, double latency) {
  node_ctx *c = ctx;
  const vsm_State *m = sample;
  if (c->hop) {
    on_state_hop(c, m, alive, latency);
    return;
  }
  int lost = 0;
  nb_slot *s = slot_for(c, m->node, m->run, m->step, &lost, alive, latency);
  if (!s)
    return;
  if (!isfinite(m->theta) || !isfinite(m->omega) || s->have_state) {
    c->dropped++;
    return;
  }
  s->m.theta = m->theta;
  s->m.omega = m->omega;
  s->have_state = 1;
}

static member_t *find_member(node_ctx *c, uint32_t id) {
  size_t lo = 0, hi = c->n_mem;
  while (lo < hi) {
    const size_t mid = (lo + hi) / 2;
    if (c->mem[mid].id < id)
      lo = mid + 1;
    else
      hi = mid;
  }
  return lo < c->n_mem && c->mem[lo].id == id ? &c->mem[lo] : NULL;
}

static void on_state_hop(node_ctx *c, const vsm_State *m, int alive, double latency) {
  member_t *mb = find_member(c, m->node);
  if (!mb)
    return;
  if (!alive) {
    mb->lost = 1;
    nb_t *nb = find_nb(c, m->node);
    if (nb)
      nb->lost = 1;
    return;
  }
  if (m->run != c->run || m->step >= c->cur + c->nb_ring - 2) {
    c->dropped++;
    return;
  }
  if (m->step < c->cur)
    return;
  nb_t *nb = find_nb(c, m->node);
  if (nb)
    vsm_histo_add(&nb->lat, latency);
  hop_slot *s = &mb->ring[m->step & (c->nb_ring - 1)];
  if (s->step == m->step || !isfinite(m->theta) || !isfinite(m->omega) || !isfinite(m->z) ||
      !isfinite(m->P) || !isfinite(m->p_m)) {
    c->dropped++;
    return;
  }
  s->step = m->step;
  s->theta = m->theta;
  s->omega = m->omega;
  s->z = m->z;
  s->P = m->P;
  s->p_m = m->p_m;
}

static int cmp_member(const void *a, const void *b) {
  const uint32_t x = ((const member_t *)a)->id, y = ((const member_t *)b)->id;
  return x < y ? -1 : x > y;
}

/* Our two-hop neighbourhood and each neighbour's round A inputs, from c->net. The Network's
 * CSR is the coordinator's plan, so each neighbour's list is in its own summation order. */
static int build_hop(node_ctx *c) {
  const vsm_wire_network *n = &c->net;
  long self = -1;
  for (size_t i = 0; i < n->n; i++)
    if (n->id[i] == c->o->id)
      self = (long)i;
  if (self < 0 || n->off[self + 1] - n->off[self] != c->k)
    return VSM_EINVAL;
  unsigned char *in = calloc(n->n, 1);
  if (!in)
    return VSM_ENOMEM;
  size_t cnt = 0, maxk = 0;
  for (uint32_t e = n->off[self]; e < n->off[self + 1]; e++) {
    const uint32_t j = n->idx[e];
    if (n->id[j] != c->nb[e - n->off[self]].id) {
      free(in);
      return VSM_EINVAL; /* not the Config's neighbour order */
    }
    in[j] = 1;
    const size_t kj = n->off[j + 1] - n->off[j];
    if (kj > maxk)
      maxk = kj;
    for (uint32_t f = n->off[j]; f < n->off[j + 1]; f++)
      in[n->idx[f]] = 1;
  }
  in[self] = 0;
  for (size_t i = 0; i < n->n; i++)
    cnt += in[i];
  c->mem = calloc(cnt + 1, sizeof *c->mem);
  c->hnb = calloc(c->k + 1, sizeof *c->hnb);
  c->hbuf1 = calloc(maxk + 1, sizeof(double));
  c->hbuf2 = calloc(maxk + 1, sizeof(double));
  c->ha1 = calloc(c->k + 1, sizeof(double));
  c->ha2 = calloc(c->k + 1, sizeof(double));
  c->ha3 = calloc(c->k + 1, sizeof(double));
  c->ha4 = calloc(c->k + 1, sizeof(double));
  int rc = c->mem && c->hnb && c->hbuf1 && c->hbuf2 && c->ha1 && c->ha2 && c->ha3 && c->ha4
               ? VSM_OK
               : VSM_ENOMEM;
  for (size_t i = 0; rc == VSM_OK && i < n->n; i++) {
    if (!in[i])
      continue;
    member_t *mb = &c->mem[c->n_mem++];
    mb->id = n->id[i];
    mb->ring = malloc((size_t)c->nb_ring * sizeof *mb->ring);
    if (!mb->ring)
      rc = VSM_ENOMEM;
    for (long r = 0; mb->ring && r < c->nb_ring; r++)
      mb->ring[r].step = -1;
  }
  if (rc == VSM_OK)
    qsort(c->mem, c->n_mem, sizeof *c->mem, cmp_member);
  for (size_t e = 0; rc == VSM_OK && e < c->k; e++) {
    const uint32_t j = n->idx[n->off[self] + e];
    hopnb_t *h = &c->hnb[e];
    h->p = n->p[j];
    h->self = (size_t)(find_member(c, n->id[j]) - c->mem);
    h->k = n->off[j + 1] - n->off[j];
    h->K = n->K + n->off[j];
    h->phi = n->phi + n->off[j];
    h->nb = calloc(h->k + 1, sizeof *h->nb);
    if (!h->nb) {
      rc = VSM_ENOMEM;
      break;
    }
    for (size_t q = 0; q < h->k; q++) {
      const uint32_t m = n->idx[n->off[j] + q];
      h->nb[q] = m == (uint32_t)self ? -1 : (long)(find_member(c, n->id[m]) - c->mem);
    }
  }
  free(in);
  return rc;
}

static void use_network(node_ctx *c, const vsm_wire_network *n) {
  c->net = *n;
  if (build_hop(c) != VSM_OK) {
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "the coordinator's Network does not match its Config");
  }
  c->have_net = 1;
}

static void on_network(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  node_ctx *c = ctx;
  const vsm_Network *nw = sample;
  if (!alive || c->have_net || (c->o->run && nw->run != c->o->run))
    return;
  vsm_wire_network cp;
  if (vsm_codec_network_decode(nw, &cp) != VSM_OK)
    return;
  if (c->have_cfg && !c->cfg_rejected && c->hop && nw->run == c->run) {
    use_network(c, &cp);
    return;
  }
  if (c->have_cfg || c->n_nets == sizeof c->nets / sizeof c->nets[0]) {
    vsm_codec_network_free(&cp); /* not ours, or no room: a run of ours is announced at most once */
    return;
  }
  c->nets[c->n_nets++] = cp;
}

static void on_stage(void *ctx, const void *sample, int alive, double latency) {
  node_ctx *c = ctx;
  const vsm_Stage *m = sample;
  int lost = 0;
  nb_slot *s = slot_for(c, m->node, m->run, m->step, &lost, alive, latency);
  if (!s)
    return;
  if (!isfinite(m->a3) || !isfinite(m->a4)) {
    c->dropped++;
    return;
  }
  if (m->part >= 2 && m->part <= 4) { /* the four-round exchange: one stage angle */
    if (!c->four || (s->parts >> m->part & 1u)) {
      c->dropped++;
      return;
    }
    *(m->part == 2 ? &s->m.a2 : m->part == 3 ? &s->m.a3 : &s->m.a4) = m->a3;
    s->parts |= 1u << m->part;
    return;
  }
  if (m->part != 0 || c->four || s->have_stage) {
    c->dropped++;
    return;
  }
  s->m.a3 = m->a3;
  s->m.a4 = m->a4;
  s->have_stage = 1;
}

static int drain(node_ctx *c) {
  int rc;
  /* Always drain Config: every node hears every node's answer, and a sample left in a reader
   * would keep the waitset triggered (a busy loop). */
  if (vsm_bus_take(c->bus, VSM_TOPIC_CONFIG, on_config, c) < 0 ||
      vsm_bus_take(c->bus, VSM_TOPIC_NETWORK, on_network, c) < 0)
    return VSM_EDDS;
  if (c->have_cfg && c->hop && !c->have_net) /* a Network that came before our Config */
    for (size_t k = 0; k < c->n_nets && !c->have_net; k++)
      if (c->nets[k].run == c->run) {
        use_network(c, &c->nets[k]);
        c->nets[k] = c->nets[--c->n_nets];
      }
  if (!c->joined)
    return VSM_OK;
  if ((rc = vsm_bus_take(c->bus, VSM_TOPIC_TICK, on_tick, c)) < 0)
    return VSM_EDDS;
  if (c->k > 0 && ((rc = vsm_bus_take(c->bus, VSM_TOPIC_STATE, on_state, c)) < 0 ||
                   (!c->hop && (rc = vsm_bus_take(c->bus, VSM_TOPIC_STAGE, on_stage, c)) < 0)))
    return VSM_EDDS;
  return VSM_OK;
}

/* --- waiting ------------------------------------------------------------------------------ */

typedef int (*ready_fn)(node_ctx *c);

static int cfg_ready(node_ctx *c) { return c->have_cfg && (c->cfg_rejected || !c->hop || c->have_net); }

static int wired_ready(node_ctx *c) {
  /* every neighbour reads our State/Stage and we read each neighbour's (the coupling is
   * symmetric); the coordinator reads our Report and writes our Tick */
  int r, w, k = c->hop ? (int)c->n_mem : (int)c->k;
  if (k > 0 && (vsm_bus_matched(c->bus, VSM_TOPIC_STATE, &r, &w) != VSM_OK || r < k || w < k))
    return 0;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_REPORT, &r, &w) != VSM_OK || r < 1)
    return 0;
  if (k > 0 && !c->hop &&
      (vsm_bus_matched(c->bus, VSM_TOPIC_STAGE, &r, &w) != VSM_OK || r < k || w < k))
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

/* Whether neighbour j's stage-s angle (s = 0..3) of the sample its link selected is here. An
 * older sample (not this step's) is copied out of the ring the first time it is complete, and
 * held from then on. */
static int have(node_ctx *c, size_t j, int s) {
  nb_t *nb = &c->nb[j];
  if (nb->src < 0 || (nb->src != c->cur && nb->held_step == nb->src))
    return 1;
  const nb_slot *sl = src_slot(c, j);
  if (sl->step != nb->src)
    return 0;
  if (nb->src == c->cur) {
    if (s == 0 || c->zoh || (s == 1 && !c->four))
      return sl->have_state;
    return c->four ? (int)(sl->parts >> (s + 1) & 1u) : sl->have_stage;
  }
  if (!sl->have_state || (!c->zoh && (c->four ? (sl->parts & 0x1cu) != 0x1cu : !sl->have_stage)))
    return 0;
  vsm_exchange_angles(c->exchange, &sl->m, c->dt, nb->held);
  nb->held_step = nb->src;
  return 1;
}

static int hop_ready(node_ctx *c) {
  for (size_t m = 0; m < c->n_mem; m++)
    if (c->mem[m].ring[c->cur & (c->nb_ring - 1)].step != c->cur)
      return 0;
  return 1;
}

/* Every neighbour's stage-s angle is here. */
static int stage_ready(node_ctx *c, int s) {
  for (size_t j = 0; j < c->k; j++)
    if (!have(c, j, s))
      return 0;
  return 1;
}

static int states_ready(node_ctx *c) { return c->hop ? hop_ready(c) : stage_ready(c, 0); }

static int end_ready(node_ctx *c) { return c->ended; }

/* Neighbours whose data of stage s (0..3) for the current step is missing, for the timeout
 * message. */
static void missing_list(node_ctx *c, int s, char *buf, size_t len) {
  size_t used = 0;
  buf[0] = 0;
  for (size_t m = 0; c->hop && m < c->n_mem && used + 16 < len; m++)
    if (c->mem[m].ring[c->cur & (c->nb_ring - 1)].step != c->cur)
      used += (size_t)snprintf(buf + used, len - used, "%s%u", used ? ", " : "", (unsigned)c->mem[m].id);
  if (c->hop)
    return;
  for (size_t j = 0; j < c->k && used + 16 < len; j++)
    if (!have(c, j, s))
      used += (size_t)snprintf(buf + used, len - used, "%s%u", used ? ", " : "", (unsigned)c->nb[j].id);
}

/* Send the states gathered so far to the coordinator (a full block, the last step, or a wait
 * that is taking long: then the coordinator sees exactly which node is behind). */
static int flush_report(node_ctx *c) {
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
static int lockstep_write(node_ctx *c, vsm_topic t, const void *sample) {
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
static int write_pending(node_ctx *c) {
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
    c->n_report = 0; /* advance() stops while a write is pending: nothing was added */
  c->pending = PEND_NONE;
  return VSM_OK;
}

/* One wait slice of at most `timeout` s: on the condition the listeners signal when the
 * lockstep runs in the receive thread, else on the waitset. 0 or negative (DDS error). */
static int wait_slice(node_ctx *c, double timeout) {
  if (!c->listener)
    return vsm_bus_wait(c->bus, timeout) < 0 ? VSM_EDDS : VSM_OK;
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  const long long ns = (long long)ts.tv_nsec + (long long)(timeout * 1e9);
  ts.tv_sec += (time_t)(ns / 1000000000LL);
  ts.tv_nsec = (long)(ns % 1000000000LL);
  pthread_mutex_lock(&c->mu);
  pthread_cond_timedwait(&c->cv, &c->mu, &ts);
  pthread_mutex_unlock(&c->mu);
  return VSM_OK;
}

static int drain_shared(node_ctx *c) {
  pthread_mutex_lock(&c->mu); /* the listeners take from the same readers */
  const int rc = drain(c);
  pthread_mutex_unlock(&c->mu);
  return rc;
}

/* The waits outside the lockstep (integrate() has its own): the Config, wiring up, the END. */
static int wait_for(node_ctx *c, ready_fn ready, double timeout, const char *what) {
  const double deadline = vsm_cli_now() + timeout;
  double lost_since = 0.0;
  for (;;) {
    if (drain_shared(c) != VSM_OK) {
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
    const double rem = deadline - vsm_cli_now();
    if (rem <= 0) {
      VSM_ERROR("timed out after %.1f s waiting for %s", timeout, what);
      return VSM_ETIMEOUT;
    }
    const double tw = vsm_cli_now();
    int wr = wait_slice(c, rem < VSM_BUS_WAIT_SLICE ? rem : VSM_BUS_WAIT_SLICE);
    c->t_wait += vsm_cli_now() - tw;
    c->n_wait++;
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
    vsm_codec_join_latencies(lat, n, &j);
    j.dropped = c->dropped;
  }
  int rc = vsm_bus_write(c->bus, VSM_TOPIC_JOIN, &j);
  free(lat);
  return rc;
}

/* The coupling sum at RK4 stage `stage` from each neighbour's angle of that stage: the sample
 * its link selected this step, an older one held, or the pre-t=0 history. */
static double coupling(node_ctx *c, double theta_i, int stage) {
  for (size_t j = 0; j < c->k; j++) {
    const nb_slot *s = src_slot(c, j);
    if (!s)
      c->abuf[j] = c->nb[j].theta0;
    else if (c->nb[j].src != c->cur)
      c->abuf[j] = c->nb[j].held[vsm_exchange_stage_used(c->exchange, stage)];
    else
      c->abuf[j] = vsm_exchange_angle(c->exchange, &s->m, c->dt, stage);
  }
  return vsm_coupling_sum_phi(theta_i, c->k, c->Kbuf, c->phibuf, c->abuf);
}

/* --- the lockstep: a state machine driven by arriving data ------------------------------
 *
 * Each step n goes through three phases: TICK (the coordinator's grant of step n: apply its
 * power increments, keep the row, publish State n), STATES (the neighbours' samples for round
 * A: compute it, publish Stage n) and STAGES (round B's samples: finish the step). advance()
 * takes every phase whose data is there, so it runs as far as the data allows. It runs where
 * the data arrives: by default in Cyclone's receive thread (a listener), which saves the
 * hand-off to the main thread at every message; with VSM_NODE_DRIVE=waitset in the main
 * thread after a waitset wake-up (the design before, kept for comparison and as a fallback
 * when a long delay would let the unacknowledged data approach the writer history's limit).
 * The main thread only watches: deadlines, the signal flag, lost peers, slow-wait flushes. */


static const char *phase_what(const node_ctx *c, char *buf, size_t len) {
  switch (c->phase) {
  case PH_TICK: snprintf(buf, len, "the coordinator's tick for step %lld", c->cur); break;
  case PH_SEND_STATE: snprintf(buf, len, "the report before the state of step %lld", c->cur); break;
  case PH_STATES: snprintf(buf, len, "neighbour states of step %lld", c->cur); break;
  case PH_STAGES: snprintf(buf, len, "neighbour stage angles of step %lld", c->cur); break;
  default: snprintf(buf, len, "the coordinator's end of run"); break;
  }
  return buf;
}

static void fail_step(node_ctx *c, const char *what, int rc) {
  if (!c->failed) {
    c->failed = rc;
    snprintf(c->fail_msg, sizeof c->fail_msg, "publishing %s of step %lld failed: %s", what, c->cur,
             vsm_strstatus(rc));
  }
}

/* The row of step cur for the coordinator, with the frequency at the step's start (omega, or
 * an algebraic law's value at the stage-1 coupling). Returns 1 when the run's last step is
 * done (the row is the last). */
static int add_row(node_ctx *c, double freq) {
  if (c->n_report == 0)
    c->report_first = c->cur;
  vsm_Row *row = &c->report[c->n_report++];
  row->theta = c->y.theta;
  row->z = c->y.z;
  vsm_law_report(&c->p, &c->y, c->P, freq, c->wref[0], &row->omega, &row->u, &row->p_m);
  int rc;
  if ((c->n_report == REPORT_BLOCK || c->cur == c->steps) && (rc = flush_report(c)) != VSM_OK) {
    fail_step(c, "the report", rc);
    return 1;
  }
  return c->cur == c->steps;
}

/* Start step cur: its grant is here. Returns 0 to go on, 1 when the run's last step is done. */
static int begin_step(node_ctx *c) {
  const tick_slot *t = &c->ticks[c->cur & (c->tick_ring - 1)];
  for (size_t e = 0; e < t->n_dp; e++)
    c->P += t->dp[e];
  /* the reference as it reaches us: the broadcast of step cur - ref_delay */
  const long long rs = c->cur - c->ref_delay;
  if (rs >= 0)
    memcpy(c->wref, c->ticks[rs & (c->tick_ring - 1)].wref, sizeof c->wref);
  else
    c->wref[0] = c->wref[1] = c->wref[2] = c->ticks[0].wref[0];
  for (size_t j = 0; j < c->k; j++)
    c->nb[j].src = vsm_link_advance(&c->nb[j].link, (long)c->cur);
  /* with an algebraic law in the run the row waits for stage 1 (and the last step exchanges
   * its states for it); otherwise the frequency is omega itself */
  return vsm_exchange_staged(c->exchange) ? 0 : add_row(c, c->y.omega);
}

/* Integrate stage by stage (an algebraic law in the run, or zoh), not in rounds A and B. */
static int staged(const node_ctx *c) { return vsm_exchange_staged(c->exchange); }

/* One RK4 stage of the staged integration (an algebraic law in the run, or zoh), once every
 * neighbour's stage-s angle is here: the stage, our next stage angle out (four-round
 * exchange), or the end of the step. */
static void staged_stage(node_ctx *c) {
  const int s = c->stage;
  if (s == 0) {
    vsm_rk4_begin(&c->y, &c->w);
    c->mine.a[0] = c->y.theta;
  }
  const double S = coupling(c, c->mine.a[s], s);
  const double a = vsm_rk4_stage(&c->p, &c->y, c->P, S, c->wref, c->dt, s, &c->w);
  c->progress++;
  if (s == 0 && add_row(c, c->w.k[0].theta)) {
    c->phase = PH_DONE;
    return;
  }
  if (s < 3) {
    c->mine.a[s + 1] = a;
    c->stage = s + 1;
    c->phase = PH_STAGES;
    if (!c->zoh) {
      vsm_Stage sg = {c->run, c->o->id, c->cur, a, a, (uint8_t)(s + 2)};
      int rc = lockstep_write(c, VSM_TOPIC_STAGE, &sg);
      if (rc != VSM_OK)
        fail_step(c, "stage angles", rc);
    }
    return;
  }
  vsm_rk4_finish(&c->y, c->dt, &c->w, &c->y);
  c->cur++;
  c->stage = 0;
  c->phase = PH_TICK;
}

/* One step of the one-round exchange: every neighbour's round A exactly as it computes it
 * (its states, P and parameters, its neighbours' stage-1/2 angles in its summation order), then
 * our own round A and B. The same functions on the same doubles, so the same bits as the
 * neighbour's own computation and as vsm-reference. */
static void hop_step(node_ctx *c) {
  const long r = (long)(c->cur & (c->nb_ring - 1));
  vsm_rk4_angles12(c->y.theta, c->y.omega, c->dt, &c->mine);
  for (size_t m = 0; m < c->n_mem; m++)
    vsm_rk4_angles12(c->mem[m].ring[r].theta, c->mem[m].ring[r].omega, c->dt, &c->mem[m].a);
  for (size_t e = 0; e < c->k; e++) {
    const hopnb_t *h = &c->hnb[e];
    const member_t *j = &c->mem[h->self];
    const hop_slot *js = &j->ring[r];
    for (size_t q = 0; q < h->k; q++) {
      const vsm_stage_angles *a = h->nb[q] < 0 ? &c->mine : &c->mem[h->nb[q]].a;
      c->hbuf1[q] = a->a[0];
      c->hbuf2[q] = a->a[1];
    }
    const vsm_node_state yj = {js->theta, js->omega, js->z, js->p_m};
    vsm_exchange_round_a(&h->p, &yj, js->P, h->k, h->K, h->phi, c->hbuf1, c->hbuf2, c->wref, c->dt,
                         &c->ha3[e], &c->ha4[e]);
    c->ha1[e] = j->a.a[0];
    c->ha2[e] = j->a.a[1];
  }
  vsm_exchange_one_round_step(&c->p, &c->y, c->P, c->k, c->Kbuf, c->phibuf, c->ha1, c->ha2, c->ha3,
                              c->ha4, c->wref, c->dt, &c->w);
}

static void advance(node_ctx *c) {
  int rc;
  while (!c->failed && !c->pending) {
    switch (c->phase) {
    case PH_TICK: {
      if (!tick_ready(c)) {
        /* the coordinator grants the next block once it has our rows: send them now */
        if (c->n_report && (rc = flush_report(c)) != VSM_OK)
          fail_step(c, "the report", rc);
        return;
      }
      if (begin_step(c)) {
        c->phase = PH_DONE;
        return;
      }
      if (c->cur == c->o->stall_at) { /* fault injection for the tests: alive but stuck */
        c->phase = PH_STALLED;
        return;
      }
      c->phase = PH_SEND_STATE; /* after the report, which may be pending */
      break;
    }
    case PH_SEND_STATE: {
      vsm_State st = {c->run, c->o->id, c->cur, c->y.theta, c->y.omega, c->y.z, c->P, c->y.pm};
      if ((rc = lockstep_write(c, VSM_TOPIC_STATE, &st)) != VSM_OK) {
        fail_step(c, "state", rc);
        return;
      }
      c->phase = PH_STATES;
      c->progress++;
      break;
    }
    case PH_STATES: {
      if (!states_ready(c))
        return;
      if (c->hop) {
        hop_step(c);
        c->cur++;
        c->phase = PH_TICK;
        c->progress += 2;
        break;
      }
      if (staged(c)) {
        staged_stage(c);
        break;
      }
      vsm_rk4_angles12(c->y.theta, c->y.omega, c->dt, &c->mine);
      const double S1 = coupling(c, c->mine.a[0], 0), S2 = coupling(c, c->mine.a[1], 1);
      vsm_rk4_round_a(&c->p, &c->y, c->P, S1, S2, c->wref, c->dt, &c->w, &c->mine);
      c->phase = PH_STAGES;
      c->progress++;
      if (!c->zoh) {
        vsm_Stage sg = {c->run, c->o->id, c->cur, c->mine.a[2], c->mine.a[3], 0};
        if ((rc = lockstep_write(c, VSM_TOPIC_STAGE, &sg)) != VSM_OK) {
          fail_step(c, "stage angles", rc);
          return;
        }
      }
      break;
    }
    case PH_STAGES: {
      if (!stage_ready(c, staged(c) ? c->stage : 2))
        return;
      if (staged(c)) {
        staged_stage(c);
        break;
      }
      const double S3 = coupling(c, c->mine.a[2], 2), S4 = coupling(c, c->mine.a[3], 3);
      vsm_rk4_round_b(&c->p, &c->y, c->P, S3, S4, c->wref, c->dt, &c->w, &c->y);
      c->cur++;
      c->phase = PH_TICK;
      c->progress++;
      break;
    }
    default: return;
    }
  }
}

/* Listener entry points (Cyclone's receive thread): take what arrived, then advance. */
static void take_locked(node_ctx *c, vsm_topic t) {
  int rc = t == VSM_TOPIC_TICK    ? vsm_bus_take(c->bus, t, on_tick, c)
           : t == VSM_TOPIC_STATE ? vsm_bus_take(c->bus, t, on_state, c)
                                  : vsm_bus_take(c->bus, t, on_stage, c);
  if (rc < 0 && !c->failed) {
    c->failed = VSM_EDDS;
    snprintf(c->fail_msg, sizeof c->fail_msg, "DDS read failed at step %lld", c->cur);
  }
}

static void on_data(node_ctx *c, vsm_topic t) {
  pthread_mutex_lock(&c->mu);
  take_locked(c, t);
  const int before = c->phase;
  if (!c->stopped)
    advance(c);
  if (c->phase != before || c->pending || c->ended || c->aborted || c->coord_lost || c->failed)
    pthread_cond_signal(&c->cv); /* the main thread watches, it does not compute */
  pthread_mutex_unlock(&c->mu);
}
static void on_tick_data(void *arg) { on_data(arg, VSM_TOPIC_TICK); }
static void on_state_data(void *arg) { on_data(arg, VSM_TOPIC_STATE); }
static void on_stage_data(void *arg) { on_data(arg, VSM_TOPIC_STAGE); }

/* Whether the lockstep may run in the receive thread: the unacknowledged data a writer can
 * hold (the coordinator's window plus the longest look-ahead a delay allows, in States, Stages
 * and Reports) stays far below the history's limit, so a write there never blocks. */
static int listener_safe(const node_ctx *c) {
  const double steps_ahead = (double)(VSM_TICK_WINDOW + 2 * VSM_TICK_BATCH + c->dmax_in + 8);
  const double per_step = 256.0; /* bytes per State or Stage sample, with RTPS overhead, rounded up */
  return steps_ahead * per_step * 4 < (double)VSM_BUS_WHC_BYTES;
}

/* Run the lockstep to the last step. 0: done (wait for END), 1: the coordinator ended the run
 * early, negative: failed (logged). */
static int integrate(node_ctx *c) {
  vsm_law_rest(&c->p, c->P, c->theta0, &c->y);
  c->stage = 0;
  c->cur = 0;
  c->phase = PH_TICK;
  const char *drive = getenv("VSM_NODE_DRIVE");
  c->listener = !(drive && !strcmp(drive, "waitset")) && listener_safe(c);
  if (c->listener &&
      (vsm_bus_listen(c->bus, VSM_TOPIC_TICK, on_tick_data, c) != VSM_OK ||
       (c->k > 0 && (vsm_bus_listen(c->bus, VSM_TOPIC_STATE, on_state_data, c) != VSM_OK ||
                     (!c->hop && vsm_bus_listen(c->bus, VSM_TOPIC_STAGE, on_stage_data, c) != VSM_OK))))) {
    VSM_ERROR("cannot attach the lockstep listeners");
    return VSM_EDDS;
  }
  VSM_DEBUG("lockstep driven by %s", c->listener ? "Cyclone's receive thread (listener)" : "a waitset");
  const double step_wait = 2.0 * c->step_timeout; /* the coordinator names a culprit first */
  const double pace_slack = c->realtime > 0 ? 2.0 * c->dt / c->realtime : 0.0;
  char what[96];
  unsigned long long seen = ~0ull;
  double since = vsm_cli_now(), lost_since = 0.0;
  int flushed = 0, rc = VSM_OK;
  pthread_mutex_lock(&c->mu);
  for (;;) {
    if (!c->listener || seen == ~0ull) { /* the waitset's work, and data that came before the listeners */
      if (drain(c) != VSM_OK) {
        VSM_ERROR("DDS read failed at step %lld", c->cur);
        rc = VSM_EDDS;
        break;
      }
      advance(c);
    }
    if (c->pending && write_pending(c) == VSM_OK)
      advance(c); /* nothing may arrive to wake the listeners: everyone may wait on us */
    const double now = vsm_cli_now();
    if (c->progress != seen) {
      seen = c->progress;
      since = now;
      flushed = 0;
    }
    if (c->failed) {
      VSM_ERROR("%s", c->fail_msg);
      rc = c->failed;
      break;
    }
    if (c->aborted) {
      VSM_ERROR("the coordinator aborted the run at step %lld: %s", c->cur, c->abort_reason);
      rc = VSM_EREJECT;
      break;
    }
    if (c->phase == PH_DONE)
      break;
    if (c->ended) {
      rc = 1; /* the coordinator ended the run early (it diverged): not an error */
      break;
    }
    if (c->coord_lost) {
      VSM_ERROR("lost the coordinator (its writer disappeared) while waiting for %s",
                phase_what(c, what, sizeof what));
      rc = VSM_ELOST;
      break;
    }
    /* a neighbour that left may have seen an END (an early end) that has not reached us yet:
     * give the coordinator's word a moment before calling it lost */
    uint32_t lost = 0;
    for (size_t j = 0; j < c->k && !lost; j++)
      if (c->nb[j].lost)
        lost = c->nb[j].id;
    for (size_t m = 0; m < c->n_mem && !lost; m++) /* one-round: a two-hop neighbour too */
      if (c->mem[m].lost)
        lost = c->mem[m].id;
    if (lost) {
      if (lost_since == 0.0)
        lost_since = now;
      if (now - lost_since >= 1.0) {
        VSM_ERROR("lost neighbour node %u while waiting for %s", (unsigned)lost,
                  phase_what(c, what, sizeof what));
        rc = VSM_ELOST;
        break;
      }
    }
    if (*c->o->stop) {
      VSM_ERROR("interrupted while waiting for %s", phase_what(c, what, sizeof what));
      rc = VSM_EINTR;
      break;
    }
    if (c->phase == PH_STALLED) {
      if (!flushed)
        VSM_WARN("stalling at step %lld (VSM_NODE_STALL_AT)", c->cur);
      flushed = 1;
      since = now; /* alive but stuck: only the others' deadlines apply */
    } else if (!flushed && now - since > 0.25) {
      /* a wait that drags: the coordinator sees exactly which node is behind */
      flushed = 1;
      if (c->n_report && !c->pending) {
        c->pending = PEND_REPORT;
        if ((rc = write_pending(c)) != VSM_OK) {
          VSM_ERROR("%s", c->fail_msg);
          break;
        }
      }
    }
    const double limit = c->phase == PH_TICK && c->cur == 0 ? c->start_wait /* others may still wire up */
                         : c->phase == PH_TICK                ? step_wait + pace_slack
                                                              : step_wait;
    if (c->phase != PH_STALLED && now - since > limit) {
      char miss[256] = "";
      if (c->phase == PH_STATES || c->phase == PH_STAGES)
        missing_list(c, c->phase == PH_STATES ? 0 : staged(c) ? c->stage : 2, miss, sizeof miss);
      VSM_ERROR("timed out after %.1f s waiting for %s%s%s", limit, phase_what(c, what, sizeof what),
                miss[0] ? " from node(s) " : "", miss);
      rc = VSM_ETIMEOUT;
      break;
    }
    if (c->listener) {
      struct timespec ts;
      clock_gettime(CLOCK_REALTIME, &ts);
      ts.tv_nsec += 100 * 1000 * 1000; /* a slice: deadlines and the signal flag */
      if (ts.tv_nsec >= 1000000000L) {
        ts.tv_sec++;
        ts.tv_nsec -= 1000000000L;
      }
      pthread_cond_timedwait(&c->cv, &c->mu, &ts);
    } else {
      pthread_mutex_unlock(&c->mu);
      const double tw = vsm_cli_now();
      int wr = vsm_bus_wait(c->bus, 0.25);
      c->t_wait += vsm_cli_now() - tw;
      c->n_wait++;
      pthread_mutex_lock(&c->mu);
      if (wr < 0) {
        VSM_ERROR("DDS wait failed while waiting for %s", phase_what(c, what, sizeof what));
        rc = VSM_EDDS;
        break;
      }
    }
  }
  c->stopped = 1; /* from here on the main thread drains with the waitset path again */
  pthread_mutex_unlock(&c->mu);
  return rc;
}

int vsm_node_run(const vsm_node_opts *o) {
  node_ctx c;
  memset(&c, 0, sizeof c);
  pthread_mutex_init(&c.mu, NULL);
  pthread_cond_init(&c.cv, NULL);
  c.o = o;
  c.nonce = make_nonce();
  int status = 1, rc;
  char name[64]; /* the run is known here only with --run, and the name cannot change later */
  const int nl = snprintf(name, sizeof name, "vsm-node %u", (unsigned)o->id);
  if (o->run)
    snprintf(name + nl, sizeof name - (size_t)nl, " run %08x", (unsigned)o->run);
  if ((rc = vsm_bus_open(&c.bus, o->domain, name, VSM_BIT(VSM_TOPIC_CONFIG) | VSM_BIT(VSM_TOPIC_NETWORK),
                         VSM_BIT(VSM_TOPIC_JOIN))) !=
      VSM_OK) {
    VSM_ERROR("cannot open DDS domain %u: %s", (unsigned)o->domain,
              vsm_bus_error(c.bus) ? vsm_bus_error(c.bus) : vsm_strstatus(rc));
    goto out;
  }
  if (vsm_bus_layout_fallback(c.bus))
    VSM_WARN("participant index $VSM_DDS_INDEX is taken on domain %u (another run, or an "
             "ephemeral port): using a free one", (unsigned)o->domain);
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
  /* the exchange goes only to the nodes that use it: the neighbours, and in the one-round
   * exchange the two-hop neighbourhood */
  const size_t n_ex = c.hop ? c.n_mem : c.k;
  const unsigned ex_mask = VSM_BIT(VSM_TOPIC_STATE) | (c.hop ? 0u : VSM_BIT(VSM_TOPIC_STAGE));
  uint32_t *nb_ids = calloc(n_ex + 1, sizeof *nb_ids);
  for (size_t j = 0; nb_ids && j < n_ex; j++)
    nb_ids[j] = c.hop ? c.mem[j].id : c.nb[j].id;
  rc = nb_ids ? vsm_bus_join_run(c.bus, c.run, VSM_BIT(VSM_TOPIC_TICK), VSM_BIT(VSM_TOPIC_REPORT))
              : VSM_ENOMEM;
  if (rc == VSM_OK) /* the neighbour exchange goes only to the neighbours */
    rc = vsm_bus_route_node(c.bus, c.run, o->id, nb_ids, n_ex,
                            ex_mask, ex_mask); /* one round: no Stage endpoints at all */
  free(nb_ids);
  if (rc != VSM_OK) {
    VSM_ERROR("cannot join run %08x: %s", (unsigned)c.run, vsm_strstatus(rc));
    goto out;
  }
  c.joined = 1;
  /* Start-up is a phase, not a step: discovery grows with the run's size, and the coordinator
   * (which sees every node's progress) names a stuck start long before this deadline. */
  c.start_wait = o->start_timeout + 0.5 * (double)c.n_nodes;
  if (wait_for(&c, wired_ready, c.start_wait, "all participants of the run to be discovered") !=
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
  struct rusage ru;
  if (getrusage(RUSAGE_SELF, &ru) == 0) /* for bench/scale.sh: memory and CPU per node */
    VSM_INFO("%lld steps; max RSS %.1f MB; CPU %.3f s user + %.3f s system; %llu writes waited",
             c.steps,
             (double)ru.ru_maxrss / 1024.0, (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec,
             (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec, c.n_pending_writes);
  publish_join(&c, 2);
  VSM_DEBUG("%llu waits, %.3f s waiting; %llu writes had to wait for acknowledgements", c.n_wait,
            c.t_wait, c.n_pending_writes);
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
  for (size_t m = 0; c.mem && m < c.n_mem; m++)
    free(c.mem[m].ring);
  free(c.mem);
  for (size_t e = 0; c.hnb && e < c.k; e++)
    free(c.hnb[e].nb);
  free(c.hnb);
  free(c.hbuf1);
  free(c.hbuf2);
  free(c.ha1);
  free(c.ha2);
  free(c.ha3);
  free(c.ha4);
  vsm_codec_network_free(&c.net);
  for (size_t k = 0; k < c.n_nets; k++)
    vsm_codec_network_free(&c.nets[k]);
  free(c.abuf);
  pthread_cond_destroy(&c.cv);
  pthread_mutex_destroy(&c.mu);
  return status;
}
