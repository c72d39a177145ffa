/* vsm_relay: gather a step's samples of one kind from every node and write them as one Bundle;
 * see vsm_relay.h and docs/protocol.md (section 3, "The relay"). */
#include "vsm_relay.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_codec.h"
#include "vsm_exchange.h"
#include "vsm_ids.h"
#include "vsm_log.h"
#include "vsm_relay_bridge.h"
#include "vsm_relay_half.h"
#include "vsm_status.h"

/* Kinds of bundle: 0 the States, 1..4 the Stages of part 0 (round B), 2, 3, 4 (four-round). */
#define N_KINDS 5

static int kind_of_part(unsigned part) { return part == 0 ? 1 : part >= 2 && part <= 4 ? (int)part : -1; }
static int part_of_kind(int kind) { return kind == 1 ? 0 : kind; }

/* The kinds an exchange has. */
static unsigned kinds_of(vsm_exchange x) {
  switch (x) {
  case VSM_EXCHANGE_TWO_ROUND: return 0x3u;
  case VSM_EXCHANGE_FOUR_ROUND: return 0x1u | 0x4u | 0x8u | 0x10u;
  default: return 0x1u;
  }
}

/* One step's samples. Slots are a ring indexed by step: no node is further ahead of the
 * slowest than the coordinator's window (it grants steps only after every node's rows of the
 * steps before), so a slot is free again long before the ring comes round. */
typedef struct {
  long long step;          /* -1 = empty */
  uint32_t have[N_KINDS];  /* samples here, per kind */
  unsigned sent;           /* bit k: the bundle of kind k was written */
  unsigned char *got;      /* [N_KINDS * n] which node's sample of each kind is here */
  vsm_State *st;           /* [n] in node order */
  vsm_Stage *sg;           /* [4 * n] parts 0, 2, 3, 4 */
  vsm_NodeAngles *an;          /* [n] the one-round exchange: what the relay computed */
} slot;

typedef struct {
  long long step;
  int kind;
} bundle_ref;

typedef struct {
  const vsm_relay_opts *o;
  vsm_bus *bus;
  uint64_t nonce;
  uint32_t run;
  int have_cfg, rejected, joined;
  char reason[256];
  size_t n;
  uint32_t *ids;         /* [n] the nodes, in the Config's order */
  uint32_t *sorted;      /* [n] ascending, and each one's index */
  size_t *sorted_idx;
  vsm_exchange exchange;
  unsigned kinds;        /* the kinds this run's exchange has */
  double step_timeout, dt, realtime;
  slot *ring;
  long R;
  bundle_ref *q;         /* [R * N_KINDS] complete bundles not yet written, in order */
  size_t q_head, q_len, q_cap;
  int pending;           /* the front of q would have blocked: the main thread writes it */
  int front_to_half;     /* the front of q went to our second half already */
  int ended, aborted, coord_lost, failed;
  int cfg_dropped, ticked; /* wired up, the Config reader deleted; a Tick of our run came */
  char abort_reason[256], fail_msg[192];
  uint32_t lost_node;
  unsigned long long dropped_foreign, dropped_bad, bundles, pending_writes;
  long long newest;      /* the newest step with a complete State bundle */
  /* the one-round exchange: the relay computes every node's round A (vsm_exchange_round_a,
   * each node's own arithmetic) and sends its stage-3/4 angles with the States */
  int compute;
  int have_net;
  vsm_wire_network net;      /* ours: every node's parameters and the graph, in node order */
  long ref_delay;            /* steps */
  long T;                    /* the tick ring: the reference of each granted step */
  long long *tick_step;      /* [T] -1 = empty */
  double *tick_wref;         /* [3 T] */
  long long compute_next;    /* the next step whose States are to be completed */
  double *a1, *a2, *b1, *b2; /* [n] scratch */
  int exchange_on;           /* the exchange goes through us (Bundles); 0: we only bridge */
  int bridge;                /* we carry the handshake and the clock (vsm_relay_bridge.h) */
  int net_reader, join_reader; /* made once our Config says we need them */
  vsm_bridge br;
  vsm_half *half;            /* our second half (vsm_relay_half.h), or NULL */
  int half_wired;            /* it has its nodes (under mu); its loss: vsm_half_lost */
  int split_refused;         /* our Config's run is not one the launcher's split fits */
  pthread_mutex_t bmu;       /* the bridge's handshake state: our main thread and the half's reader */
  pthread_mutex_t mu;
  pthread_cond_t cv;
} relay_ctx;

static long ring_size(long need) {
  long r = 16;
  while (r < need)
    r *= 2;
  return r;
}

static long index_of(const relay_ctx *c, uint32_t id) {
  const long k = vsm_ids_find(c->sorted, c->n, id);
  return k < 0 ? -1 : (long)c->sorted_idx[k];
}

/* --- configuration -------------------------------------------------------------------------- */

static int set_up(relay_ctx *c, const vsm_node_config *nc) {
  c->n = nc->k;
  c->exchange = nc->exchange;
  c->exchange_on = nc->relay;
  c->bridge = nc->bridge;
  c->kinds = nc->relay ? kinds_of(nc->exchange) : 0u;
  c->compute = nc->relay && nc->exchange == VSM_EXCHANGE_ONE_ROUND;
  c->ref_delay = nc->ref_delay;
  c->step_timeout = nc->step_timeout;
  c->dt = nc->dt;
  c->realtime = nc->realtime;
  c->ids = calloc(c->n + 1, sizeof *c->ids);
  c->sorted = calloc(c->n + 1, sizeof *c->sorted);
  c->sorted_idx = calloc(c->n + 1, sizeof *c->sorted_idx);
  /* undelayed (the one-round exchange) no node is more than a step ahead of the bundle it
   * needs; with delays a node may look ahead by up to the coordinator's window (a relay that
   * only bridges gathers nothing) */
  c->R = !c->exchange_on ? 0 : c->compute ? 8 : ring_size(VSM_TICK_WINDOW + 2 * VSM_TICK_BATCH + 16);
  c->ring = calloc((size_t)c->R + 1, sizeof *c->ring);
  c->q_cap = (size_t)c->R * N_KINDS;
  c->q = calloc(c->q_cap + 1, sizeof *c->q);
  if (!c->ids || !c->sorted || !c->sorted_idx || !c->ring || !c->q)
    return VSM_ENOMEM;
  for (size_t i = 0; i < c->n; i++) {
    c->ids[i] = nc->nb[i].id;
    vsm_ids_insert(c->sorted, c->sorted_idx, i, c->ids[i], i);
  }
  if (c->bridge && vsm_bridge_init(&c->br, c->bus, c->run, c->sorted, c->n) != VSM_OK)
    return VSM_ENOMEM;
  for (long r = 0; r < c->R; r++) {
    slot *s = &c->ring[r];
    s->step = -1;
    s->got = calloc(N_KINDS * c->n, 1);
    s->st = calloc(c->n, sizeof *s->st);
    s->sg = c->kinds != 1u ? calloc(4 * c->n, sizeof *s->sg) : NULL;
    s->an = c->compute ? calloc(c->n, sizeof *s->an) : NULL; /* the one-round exchange's */
    if (!s->got || !s->st || (c->kinds != 1u && !s->sg) || (c->compute && !s->an))
      return VSM_ENOMEM;
  }
  if (c->compute) {
    c->T = ring_size(c->ref_delay + VSM_TICK_WINDOW + 2 * VSM_TICK_BATCH + 8);
    c->tick_step = malloc((size_t)c->T * sizeof *c->tick_step);
    c->tick_wref = malloc((size_t)c->T * 3 * sizeof *c->tick_wref);
    c->a1 = calloc(c->n, sizeof *c->a1);
    c->a2 = calloc(c->n, sizeof *c->a2);
    c->b1 = calloc(c->n, sizeof *c->b1);
    c->b2 = calloc(c->n, sizeof *c->b2);
    if (!c->tick_step || !c->tick_wref || !c->a1 || !c->a2 || !c->b1 || !c->b2)
      return VSM_ENOMEM;
    for (long t = 0; t < c->T; t++)
      c->tick_step[t] = -1;
  }
  c->newest = -1;
  return VSM_OK;
}

static void on_half(void *ctx, int t, const void *sample, int alive);

/* Our second half takes its nodes from here on: the bridge sends their Configs to it, and it
 * joins the run (a run it cannot serve is refused: our Config decides). */
static void split(relay_ctx *c) {
  const char *why = NULL;
  if (!c->bridge || !c->exchange_on)
    why = "the relay's split needs a bridged run whose exchange goes through the relay";
  size_t found = 0;
  for (size_t i = 0; i < c->n; i++)
    found += vsm_half_serves(c->half, c->ids[i]) != 0;
  if (!why && found != vsm_half_count(c->half))
    why = "$VSM_RELAY_HALF_IDS names a node that is not in the run";
  if (!why && found == c->n)
    why = "$VSM_RELAY_HALF_IDS names every node of the run: the relay would serve none";
  if (why) {
    c->rejected = c->split_refused = 1;
    snprintf(c->reason, sizeof c->reason, "%s", why);
    return;
  }
  vsm_bridge_split(&c->br, c->half);
  if (vsm_half_listen(c->half, on_half, c) != VSM_OK ||
      vsm_half_setup(c->half, c->run, c->kinds != 1u) != VSM_OK) {
    c->rejected = c->split_refused = 1;
    snprintf(c->reason, sizeof c->reason, "cannot reach the relay's second half (pid %d)",
             (int)vsm_half_pid(c->half));
    return;
  }
  VSM_INFO("split: this relay discovers %zu nodes, its second half (pid %d) the other %zu",
           c->n - vsm_half_count(c->half), (int)vsm_half_pid(c->half), vsm_half_count(c->half));
}

static void on_config(void *ctx, struct ddsi_serdata *sd, const void *sample, int alive) {
  relay_ctx *c = ctx;
  const vsm_Config *cfg = sample;
  if (!alive) { /* before the first Tick the coordinator is gone (it deletes its Config writer
                   only once step 0 is recorded); taken only until we are wired up, unless we
                   bridge the run */
    if (c->have_cfg && cfg->node == 0 && cfg->nonce == c->nonce) {
      if (!c->ticked)
        c->coord_lost = 1;
    } else if (c->bridge) {
      vsm_bridge_config(&c->br, sd, cfg, 0);
    }
    return;
  }
  if (c->bridge && cfg->node != 0) {
    vsm_bridge_config(&c->br, sd, cfg, 1);
    return;
  }
  if (c->have_cfg || cfg->node != 0 || cfg->nonce != c->nonce || (c->o->run && cfg->run != c->o->run))
    return;
  c->have_cfg = 1;
  c->run = cfg->run;
  vsm_node_config nc;
  const int rc = vsm_codec_config_decode(cfg, &nc);
  if (rc != VSM_OK || nc.rejected || (!nc.relay && !nc.bridge)) {
    c->rejected = 1;
    snprintf(c->reason, sizeof c->reason, "%s",
             rc == VSM_ENOMEM ? "out of memory"
             : rc != VSM_OK   ? "the coordinator's Config is malformed"
             : nc.rejected    ? nc.reason
                              : "this run has no relay");
    vsm_codec_node_config_free(&nc);
    return;
  }
  if (set_up(c, &nc) != VSM_OK) {
    c->rejected = 1;
    snprintf(c->reason, sizeof c->reason, "out of memory");
  }
  vsm_codec_node_config_free(&nc);
  if (!c->rejected && c->half)
    split(c);
}

/* The one-round exchange: our run's Network, if it is the plan our Config came from. */
static void use_network(relay_ctx *c, vsm_wire_network *w) {
  int ok = w->n == c->n;
  for (size_t i = 0; ok && i < c->n; i++)
    ok = w->id[i] == c->ids[i];
  if (!ok) {
    c->rejected = 1;
    snprintf(c->reason, sizeof c->reason, "the coordinator's Network does not match its Config");
    vsm_codec_network_free(w);
    return;
  }
  c->net = *w;
  c->have_net = 1;
  /* a lossless network's phase shifts are all 0: none kept (vsm_coupling_sum_phi takes NULL for
   * that, with the same bits), 0.1 MB less at 118 nodes all-to-all */
  size_t e = 0;
  while (e < c->net.m && c->net.phi[e] == 0.0)
    e++;
  if (e == c->net.m) {
    free(c->net.phi);
    c->net.phi = NULL;
  }
}

static void on_network(void *ctx, struct ddsi_serdata *sd, const void *sample, int alive) {
  relay_ctx *c = ctx;
  const vsm_Network *nw = sample;
  if (c->bridge)
    vsm_bridge_network(&c->br, sd, nw, alive);
  /* (the reader is made once our Config is here, wait_handshake: no Network comes before it) */
  if (!alive || c->have_net || !c->have_cfg || c->rejected || !c->compute || nw->run != c->run)
    return;
  vsm_wire_network w;
  if (vsm_codec_network_decode(nw, &w) == VSM_OK)
    use_network(c, &w);
}

/* --- the samples ------------------------------------------------------------------------------ */

static void fail(relay_ctx *c, int rc, const char *fmt, long long step) {
  if (c->failed)
    return;
  c->failed = rc;
  snprintf(c->fail_msg, sizeof c->fail_msg, fmt, step);
}

/* The slot for a sample of `step`, or NULL (counted) when it cannot be kept. */
static slot *slot_for(relay_ctx *c, long long step) {
  slot *s = &c->ring[step & (c->R - 1)];
  if (s->step == step)
    return s;
  if (s->step > step || step < 0) {
    c->dropped_bad++; /* older than what the slot holds: a stray */
    return NULL;
  }
  if (s->step >= 0 && s->sent != c->kinds) {
    /* the ring came round before that step's bundles went out: cannot happen within the
     * coordinator's window; the run stops on its step timeout rather than mix steps */
    c->dropped_bad++;
    fail(c, VSM_EINVAL, "samples of step %lld arrived while an older step was still gathered", step);
    return NULL;
  }
  s->step = step;
  s->sent = 0;
  memset(s->have, 0, sizeof s->have);
  memset(s->got, 0, N_KINDS * c->n);
  return s;
}

/* The Bundle of a complete kind (it points into the slot). */
static slot *encode(relay_ctx *c, const bundle_ref *b, vsm_Bundle *bd) {
  slot *s = &c->ring[b->step & (c->R - 1)];
  if (b->kind == 0 && c->compute)
    vsm_codec_bundle_angles(c->run, b->step, s->an, (uint32_t)c->n, bd);
  else if (b->kind == 0)
    vsm_codec_bundle_states(c->run, b->step, s->st, (uint32_t)c->n, bd);
  else
    vsm_codec_bundle_stages(c->run, b->step, part_of_kind(b->kind), s->sg + (size_t)(b->kind - 1) * c->n,
                            (uint32_t)c->n, bd);
  return s;
}

/* Write the complete bundles in the order they completed, until one would block. */
static void flush(relay_ctx *c) {
  while (c->q_len && !c->pending && !c->failed) {
    const bundle_ref *b = &c->q[c->q_head];
    vsm_Bundle bd;
    slot *s = encode(c, b, &bd);
    /* our second half's nodes first: it sends to them on the other CPU while we send to ours */
    if (c->half && !c->front_to_half) {
      if (vsm_half_send(c->half, VSM_TOPIC_BUNDLE, VSM_HALF_WRITE, &bd) != VSM_OK) {
        pthread_cond_signal(&c->cv); /* the half is lost (vsm_half_lost): the main thread says it */
        return;
      }
      c->front_to_half = 1;
    }
    const int rc = vsm_bus_try_write(c->bus, VSM_TOPIC_BUNDLE, &bd);
    if (rc == VSM_ETIMEOUT) {
      c->pending = 1;
      pthread_cond_signal(&c->cv);
      return;
    }
    if (rc != VSM_OK) {
      fail(c, rc, "writing the bundle of step %lld failed", b->step);
      return;
    }
    s->sent |= 1u << b->kind;
    c->bundles++;
    c->q_head = (c->q_head + 1) % c->q_cap;
    c->q_len--;
    c->front_to_half = 0;
  }
}

static void complete(relay_ctx *c, slot *s, int kind) {
  if (c->q_len == c->q_cap) {
    fail(c, VSM_ENOMEM, "more complete bundles than the ring holds at step %lld", s->step);
    return;
  }
  c->q[(c->q_head + c->q_len) % c->q_cap] = (bundle_ref){s->step, kind};
  c->q_len++;
  if (kind == 0 && s->step > c->newest)
    c->newest = s->step;
}

/* The broadcast reference of `step` from its Tick, or NULL while that Tick is not here. */
static const double *tick_ref(const relay_ctx *c, long long step) {
  const long long t = step & (c->T - 1);
  return c->tick_step[t] == step ? &c->tick_wref[3 * t] : NULL;
}

/* The one-round exchange: every node's round A, exactly as that node computes it (its state,
 * P and parameters; its neighbours' stage-1/2 angles in its summation order; the reference as
 * it reaches it), into the slot's Stages. */
static void round_a(relay_ctx *c, slot *s, const double wref[3]) {
  const vsm_wire_network *w = &c->net;
  for (size_t i = 0; i < c->n; i++) {
    vsm_stage_angles a;
    vsm_rk4_angles12(s->st[i].theta, s->st[i].omega, c->dt, &a);
    c->a1[i] = a.a[0];
    c->a2[i] = a.a[1];
  }
  for (size_t j = 0; j < c->n; j++) {
    const size_t k = w->off[j + 1] - w->off[j];
    for (size_t q = 0; q < k; q++) {
      const uint32_t m = w->idx[w->off[j] + q];
      c->b1[q] = c->a1[m];
      c->b2[q] = c->a2[m];
    }
    const vsm_State *x = &s->st[j];
    const vsm_node_state y = {x->theta, x->omega, x->z, x->p_m};
    double a3, a4;
    vsm_exchange_round_a(&w->p[j], &y, x->P, k, w->K + w->off[j], w->phi ? w->phi + w->off[j] : NULL,
                         c->b1, c->b2, wref, c->dt, &a3, &a4);
    s->an[j] = (vsm_NodeAngles){c->ids[j], x->theta, x->omega, a3, a4};
  }
}

/* The one-round exchange: complete the steps whose States are all here and whose reference
 * is known, in step order (a State can come before the Tick its node acted on). */
static void try_compute(relay_ctx *c) {
  for (;;) {
    slot *s = &c->ring[c->compute_next & (c->R - 1)];
    if (s->step != c->compute_next || s->have[0] != c->n)
      return;
    const long long rs = vsm_exchange_ref_source((long)c->compute_next, c->ref_delay);
    const double *b = tick_ref(c, rs >= 0 ? rs : 0);
    if (!b)
      return;
    double wref[3];
    vsm_exchange_reference(rs >= 0 ? b : NULL, b[0], wref);
    round_a(c, s, wref);
    complete(c, s, 0);
    c->compute_next++;
  }
}

static void on_state(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  relay_ctx *c = ctx;
  const vsm_State *m = sample;
  const long i = index_of(c, m->node);
  if (!alive) {
    if (i >= 0 && !c->lost_node && !c->ended)
      c->lost_node = m->node;
    return;
  }
  if (i < 0 || m->run != c->run) {
    c->dropped_foreign++;
    return;
  }
  slot *s = slot_for(c, m->step);
  if (!s)
    return;
  if (s->got[(size_t)i]) {
    c->dropped_bad++; /* a duplicate */
    return;
  }
  s->got[(size_t)i] = 1;
  s->st[i] = *m;
  if (++s->have[0] == c->n) {
    if (c->compute)
      try_compute(c);
    else
      complete(c, s, 0);
  }
}

static void on_stage(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  relay_ctx *c = ctx;
  const vsm_Stage *m = sample;
  const long i = index_of(c, m->node);
  if (!alive) {
    if (i >= 0 && !c->lost_node && !c->ended)
      c->lost_node = m->node;
    return;
  }
  const int kind = kind_of_part(m->part);
  if (i < 0 || m->run != c->run) {
    c->dropped_foreign++;
    return;
  }
  if (kind < 0 || !(c->kinds >> kind & 1u)) {
    c->dropped_bad++;
    return;
  }
  slot *s = slot_for(c, m->step);
  if (!s)
    return;
  unsigned char *got = &s->got[(size_t)kind * c->n + (size_t)i];
  if (*got) {
    c->dropped_bad++;
    return;
  }
  *got = 1;
  s->sg[(size_t)(kind - 1) * c->n + (size_t)i] = *m;
  if (++s->have[kind] == c->n)
    complete(c, s, kind);
}

static void on_tick(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  relay_ctx *c = ctx;
  const vsm_Tick *t = sample;
  if (!alive) {
    c->coord_lost = 1;
    return;
  }
  if (t->run != c->run)
    return;
  c->ticked = 1; /* from here on the Tick's instances say the coordinator is lost */
  if (t->kind == 0 && c->compute && vsm_codec_tick_valid(t)) {
    for (uint32_t k = 0; k < t->count; k++) {
      const long long step = t->step + k, r = step & (c->T - 1);
      c->tick_step[r] = step;
      memcpy(&c->tick_wref[3 * r], vsm_codec_tick_wref(t, k), 3 * sizeof(double));
    }
    try_compute(c);
  }
  if (t->kind == 1)
    c->ended = 1;
  else if (t->kind == 2) {
    c->aborted = 1;
    snprintf(c->abort_reason, sizeof c->abort_reason, "%s", t->reason ? t->reason : "");
  }
}

static void on_join(void *ctx, struct ddsi_serdata *sd, const void *sample, int alive) {
  relay_ctx *c = ctx;
  pthread_mutex_lock(&c->bmu);
  vsm_bridge_join(&c->br, sd, sample, alive);
  pthread_mutex_unlock(&c->bmu);
}

/* In the lockstep (no lock held): only what the bridge passes on; our own Config and Network
 * are in hand, and the coordinator's loss is the Tick's to say from here on. */
static void on_config_fwd(void *ctx, struct ddsi_serdata *sd, const void *sample, int alive) {
  relay_ctx *c = ctx;
  const vsm_Config *cfg = sample;
  if (cfg->node != 0)
    vsm_bridge_config(&c->br, sd, cfg, alive);
}

static void on_network_fwd(void *ctx, struct ddsi_serdata *sd, const void *sample, int alive) {
  relay_ctx *c = ctx;
  vsm_bridge_network(&c->br, sd, sample, alive);
}

/* A bridged run's Tick: first on to the nodes, as it came, then ours. */
static void on_tick_both(void *ctx, struct ddsi_serdata *sd, const void *sample, int alive) {
  relay_ctx *c = ctx;
  if (alive)
    vsm_bridge_tick(&c->br, sd, sample);
  on_tick(ctx, sample, alive, 0.0);
}

/* Take what topic t has (the lock held): a bridged run's Ticks go on to the nodes as they came,
 * and its Reports unparsed. */
static int take(relay_ctx *c, vsm_topic t) {
  switch (t) {
  case VSM_TOPIC_STATE: return vsm_bus_take(c->bus, t, on_state, c);
  case VSM_TOPIC_STAGE: return vsm_bus_take(c->bus, t, on_stage, c);
  case VSM_TOPIC_REPORT: return vsm_bridge_reports(&c->br);
  default:
    return c->bridge ? vsm_bus_take_both(c->bus, t, on_tick_both, c) : vsm_bus_take(c->bus, t, on_tick, c);
  }
}

/* Listener entry points (Cyclone's receive thread). */
static void on_data(relay_ctx *c, vsm_topic t) {
  pthread_mutex_lock(&c->mu);
  const int rc = take(c, t);
  if (rc < 0)
    fail(c, VSM_EDDS, "DDS read failed (newest step %lld)", c->newest);
  flush(c);
  if (c->pending || c->ended || c->aborted || c->coord_lost || c->failed || c->lost_node ||
      (c->bridge && (t == VSM_TOPIC_TICK || t == VSM_TOPIC_REPORT) && vsm_bridge_queued(&c->br)))
    pthread_cond_signal(&c->cv);
  pthread_mutex_unlock(&c->mu);
}
static void on_state_data(void *arg) { on_data(arg, VSM_TOPIC_STATE); }
static void on_stage_data(void *arg) { on_data(arg, VSM_TOPIC_STAGE); }
static void on_tick_data(void *arg) { on_data(arg, VSM_TOPIC_TICK); }
static void on_report_data(void *arg) { on_data(arg, VSM_TOPIC_REPORT); }

/* What our second half sends up (its reader thread): its nodes' samples, as if they came to us. */
static void on_half(void *ctx, int t, const void *sample, int alive) {
  relay_ctx *c = ctx;
  if (t == VSM_TOPIC_JOIN) {
    pthread_mutex_lock(&c->bmu);
    vsm_bridge_join(&c->br, NULL, sample, alive);
    pthread_mutex_unlock(&c->bmu);
    return;
  }
  if (t == VSM_TOPIC_REPORT) {
    if (alive)
      vsm_bridge_report(&c->br, sample);
    return;
  }
  pthread_mutex_lock(&c->mu);
  if (t == VSM_TOPIC_STATE)
    on_state(c, sample, alive, 0.0);
  else if (t == VSM_TOPIC_STAGE)
    on_stage(c, sample, alive, 0.0);
  else if (t == -1)
    c->half_wired = 1;
  if (t == VSM_TOPIC_STATE || t == VSM_TOPIC_STAGE)
    flush(c);
  /* the main thread only for what it does (as on_data), not for every sample */
  if (t < 0 || !alive || c->pending || c->failed || c->lost_node)
    pthread_cond_signal(&c->cv);
  pthread_mutex_unlock(&c->mu);
}

/* The handshake (main thread): our Config, and in a bridged run the nodes' Joins up and the
 * coordinator's Configs and Network down. With the lock held while we wait for our Config and
 * the wiring (no listener runs yet); without it in the lockstep, where a write that waits for
 * acknowledgements must leave the receive thread free (the bridge locks its own state).
 * Negative: a read failed. */
static int pump(relay_ctx *c, int lockstep) {
  int rc = 0;
  if (c->join_reader)
    rc = vsm_bus_take_both(c->bus, VSM_TOPIC_JOIN, on_join, c);
  if (rc >= 0)
    rc = vsm_bus_take_both(c->bus, VSM_TOPIC_CONFIG, lockstep ? on_config_fwd : on_config, c);
  if (rc >= 0 && c->net_reader)
    rc = vsm_bus_take_both(c->bus, VSM_TOPIC_NETWORK, lockstep ? on_network_fwd : on_network, c);
  return rc;
}

/* The main thread's half of a write that would have blocked (called with the lock held). */
static void write_pending(relay_ctx *c) {
  const bundle_ref b = c->q[c->q_head];
  vsm_Bundle bd;
  slot *s = encode(c, &b, &bd);
  pthread_mutex_unlock(&c->mu); /* the receive thread must stay free for the acknowledgements */
  const int rc = vsm_bus_write(c->bus, VSM_TOPIC_BUNDLE, &bd);
  pthread_mutex_lock(&c->mu);
  c->pending_writes++;
  if (rc != VSM_OK) {
    fail(c, rc, "writing the bundle of step %lld failed", b.step);
    return;
  }
  s->sent |= 1u << b.kind; /* (our second half has it: flush sent it first) */
  c->front_to_half = 0;
  c->bundles++;
  c->q_head = (c->q_head + 1) % c->q_cap;
  c->q_len--;
  c->pending = 0;
  flush(c);
}

/* --- the handshake ---------------------------------------------------------------------------- */

static int publish_join(relay_ctx *c, int phase) {
  vsm_Join j;
  memset(&j, 0, sizeof j);
  j.node = 0;
  j.nonce = c->nonce;
  j.run = c->o->run ? c->o->run : c->run;
  j.pid = (int32_t)getpid();
  j.phase = (uint8_t)phase;
  if (phase == 2)
    j.dropped = c->dropped_foreign + c->dropped_bad;
  return vsm_bus_write(c->bus, VSM_TOPIC_JOIN, &j);
}

static int wired(relay_ctx *c) {
  int r, w, n = (int)(c->n - vsm_half_count(c->half)); /* (the half's nodes are its to wait for) */
  if (c->half && !c->half_wired)
    return 0;
  if (c->bridge && !vsm_bridge_wired(&c->br))
    return 0;
  if (!c->exchange_on)
    return 1;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_STATE, &r, &w) != VSM_OK || w < n)
    return 0;
  if (c->exchange != VSM_EXCHANGE_ONE_ROUND &&
      (vsm_bus_matched(c->bus, VSM_TOPIC_STAGE, &r, &w) != VSM_OK || w < n))
    return 0;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_BUNDLE, &r, &w) != VSM_OK || r < n)
    return 0;
  return vsm_bus_matched(c->bus, VSM_TOPIC_TICK, &r, &w) == VSM_OK && w >= 1;
}

/* Wait (main thread, waitset) for the Config (what = 0) or the wiring (what = 1). */
static int wait_handshake(relay_ctx *c, int what, double timeout) {
  const double deadline = vsm_cli_now() + timeout;
  for (;;) {
    pthread_mutex_lock(&c->mu);
    int rc = pump(c, 0);
    /* what our Config says we need: the Network (to compute with, or to pass on), the nodes'
     * Joins (to pass on); made now, their writers' histories still reach them */
    if (rc >= 0 && c->have_cfg && !c->rejected && (c->compute || c->bridge) && !c->net_reader) {
      rc = vsm_bus_add_reader(c->bus, VSM_TOPIC_NETWORK) == VSM_OK ? 0 : -1;
      c->net_reader = rc == 0;
    }
    if (rc >= 0 && c->have_cfg && !c->rejected && c->bridge && !c->join_reader) {
      rc = vsm_bus_add_reader(c->bus, VSM_TOPIC_JOIN) == VSM_OK ? 0 : -1;
      c->join_reader = rc == 0;
    }
    if (rc >= 0 && c->joined)
      rc = take(c, VSM_TOPIC_TICK);
    const int done = what == 0 ? c->have_cfg && (c->rejected || !c->compute || c->have_net) : wired(c);
    const int aborted = c->aborted, lost = c->coord_lost;
    const char *half_lost = vsm_half_lost(c->half);
    char bmsg[sizeof c->br.fail_msg];
    const int bfail = c->bridge ? vsm_bridge_failed(&c->br, bmsg, sizeof bmsg) : 0;
    pthread_mutex_unlock(&c->mu);
    if (rc < 0) {
      VSM_ERROR("DDS read failed while waiting for %s", what ? "the run's nodes" : "a configuration");
      return VSM_EDDS;
    }
    if (bfail) {
      VSM_ERROR("%s", bmsg);
      return bfail;
    }
    if (done)
      return VSM_OK;
    if (half_lost) {
      VSM_ERROR("lost the relay's second half (pid %d) while waiting for %s: %s",
                (int)vsm_half_pid(c->half), what ? "the run's nodes" : "a configuration", half_lost);
      return VSM_ELOST;
    }
    if (aborted) {
      VSM_ERROR("the coordinator aborted the run before it started: %s", c->abort_reason);
      return VSM_EREJECT;
    }
    if (lost) {
      VSM_ERROR("lost the coordinator (its writer disappeared) while waiting for %s",
                what ? "the run's nodes" : "a configuration");
      return VSM_ELOST;
    }
    if (*c->o->stop) {
      VSM_ERROR("interrupted while waiting for %s", what ? "the run's nodes" : "a configuration");
      return VSM_EINTR;
    }
    const double rem = deadline - vsm_cli_now();
    if (rem <= 0) {
      if (what == 0) {
        VSM_ERROR("timed out after %.1f s waiting for a coordinator's configuration for the relay "
                  "on domain %u%s", timeout, (unsigned)c->o->domain,
                  c->o->run ? " (run given by --run)" : "");
      } else if (c->exchange_on) {
        int r = -1, w = -1;
        vsm_bus_matched(c->bus, VSM_TOPIC_STATE, &r, &w);
        VSM_ERROR("timed out after %.1f s waiting for the run's %zu nodes to be discovered (%d "
                  "of their State writers matched%s)", timeout, c->n, w < 0 ? 0 : w,
                  !c->half ? "" : c->half_wired ? "; our second half has its nodes"
                                                : "; our second half not yet wired up to its nodes");
      } else {
        int r = -1, w = -1, rr = -1, rw = -1;
        vsm_bus_matched(c->bus, VSM_TOPIC_TICK, &r, &w);
        vsm_bus_matched(c->bus, VSM_TOPIC_REPORT, &rr, &rw);
        VSM_ERROR("timed out after %.1f s waiting for the run's %zu nodes to be discovered (%d "
                  "of their Tick readers, %d of their Report writers matched; the coordinator's "
                  "Tick writer %s)", timeout, c->n, r < 0 ? 0 : r, rw < 0 ? 0 : rw,
                  w > 0 ? "matched" : "not matched");
      }
      return VSM_ETIMEOUT;
    }
    if (vsm_bus_wait(c->bus, rem < VSM_BUS_WAIT_SLICE ? rem : VSM_BUS_WAIT_SLICE) < 0) {
      VSM_ERROR("DDS wait failed");
      return VSM_EDDS;
    }
  }
}

/* The nodes whose sample of the oldest incomplete bundle is missing, for a timeout message. */
static void missing(relay_ctx *c, char *buf, size_t len, long long *step, int *kind) {
  buf[0] = 0;
  *step = -1;
  *kind = 0;
  const slot *best = NULL;
  for (long r = 0; r < c->R; r++) {
    const slot *s = &c->ring[r];
    if (s->step >= 0 && s->sent != c->kinds &&
        (!best || s->step < best->step))
      best = s;
  }
  if (!best)
    return;
  *step = best->step;
  for (int k = 0; k < N_KINDS; k++)
    if ((c->kinds >> k & 1u) && best->have[k] < c->n) {
      *kind = k;
      size_t used = 0;
      for (size_t i = 0; i < c->n && used + 16 < len; i++)
        if (!best->got[(size_t)k * c->n + i])
          used += (size_t)snprintf(buf + used, len - used, "%s%u", used ? ", " : "", (unsigned)c->ids[i]);
      return;
    }
}

/* The lockstep: the listeners do the work; the main thread writes what would have blocked and
 * watches. 0: the run ended, negative: failed or aborted (logged). */
static int relay_lockstep(relay_ctx *c) {
  const int stages = c->exchange_on && c->exchange != VSM_EXCHANGE_ONE_ROUND;
  if ((c->exchange_on && vsm_bus_listen(c->bus, VSM_TOPIC_STATE, on_state_data, c) != VSM_OK) ||
      (stages && vsm_bus_listen(c->bus, VSM_TOPIC_STAGE, on_stage_data, c) != VSM_OK) ||
      (c->bridge && vsm_bus_listen(c->bus, VSM_TOPIC_REPORT, on_report_data, c) != VSM_OK) ||
      vsm_bus_listen(c->bus, VSM_TOPIC_TICK, on_tick_data, c) != VSM_OK) {
    VSM_ERROR("cannot attach the relay's listeners");
    return VSM_EDDS;
  }
  /* what arrived before the listeners */
  if (c->exchange_on)
    on_data(c, VSM_TOPIC_STATE);
  if (stages)
    on_data(c, VSM_TOPIC_STAGE);
  if (c->bridge)
    on_data(c, VSM_TOPIC_REPORT);
  on_data(c, VSM_TOPIC_TICK);
  /* a bridged run's end: the nodes' goodbyes (their latencies) still go up through us, so we
   * leave when every node has left or is lost, or after this long */
  const double end_wait = 2.0 * vsm_bus_lease_s() + 2.0;
  double end_since = 0.0;
  /* no deadline of its own beyond the nodes' (the coordinator names a stuck step first; a
   * lost coordinator is seen by its lease): twice theirs, with the pacing's slack */
  const double limit = 4.0 * c->step_timeout + (c->realtime > 0 ? 2.0 * c->dt / c->realtime : 0.0);
  unsigned long long seen = ~0ull;
  double since = vsm_cli_now(), lost_since = 0.0;
  int rc = VSM_OK;
  pthread_mutex_lock(&c->mu);
  for (;;) {
    if (c->pending)
      write_pending(c);
    const double now = vsm_cli_now();
    if (c->bundles != seen) {
      seen = c->bundles;
      since = now;
    }
    const char *half_lost = vsm_half_lost(c->half);
    if (half_lost) {
      /* as if we had been killed: our Join writer's end (the nodes' instances with ours) is
       * the coordinator's to see by our lease, so that it names us, not one of them */
      VSM_ERROR("lost the relay's second half (pid %d): %s; newest step bundled %lld",
                (int)vsm_half_pid(c->half), half_lost, c->newest);
      _exit(1);
    }
    if (c->failed) {
      VSM_ERROR("%s", c->fail_msg);
      rc = c->failed;
      break;
    }
    if (c->bridge) {
      /* the handshake's writes may wait for acknowledgements, which the receive thread
       * processes (our listeners take the lock there): without the lock */
      pthread_mutex_unlock(&c->mu);
      const int prc = pump(c, 1);
      vsm_bridge_flush(&c->br);
      vsm_bridge_trim(&c->br);
      char bmsg[sizeof c->br.fail_msg];
      const int bfail = vsm_bridge_failed(&c->br, bmsg, sizeof bmsg);
      pthread_mutex_lock(&c->mu);
      if (prc < 0) {
        VSM_ERROR("DDS read failed while passing on the handshake");
        rc = VSM_EDDS;
        break;
      }
      if (bfail && !vsm_half_lost(c->half)) { /* (a lost half is said below) */
        VSM_ERROR("%s", bmsg);
        rc = bfail;
        break;
      }
    }
    int draining = 0; /* the run is over, and nodes' goodbyes are still to pass on */
    if ((c->ended || c->aborted) && c->bridge && !vsm_bridge_all_done(&c->br)) {
      if (end_since == 0.0)
        end_since = now;
      draining = now - end_since < end_wait && !*c->o->stop;
      if (!draining)
        VSM_WARN("%zu of %zu nodes had neither left nor been lost %.1f s after the end",
                 c->n - c->br.n_done, c->n, end_wait);
    }
    if (c->ended && !draining)
      break;
    if (c->aborted && !draining) {
      VSM_ERROR("the coordinator aborted the run after %llu bundles: %s", c->bundles, c->abort_reason);
      rc = VSM_EREJECT;
      break;
    }
    int mr, mw; /* before the first Tick: the coordinator is there while its Tick writer is matched */
    if (c->cfg_dropped && !c->ticked && vsm_bus_matched(c->bus, VSM_TOPIC_TICK, &mr, &mw) == VSM_OK &&
        mw == 0)
      c->coord_lost = 1;
    if (c->coord_lost) {
      VSM_ERROR("lost the coordinator (its writer disappeared); newest step bundled %lld", c->newest);
      rc = VSM_ELOST;
      break;
    }
    if (c->lost_node) { /* the coordinator aborts the run; give its word a moment */
      if (lost_since == 0.0)
        lost_since = now;
      if (now - lost_since > 2.0 + c->step_timeout) {
        VSM_ERROR("lost node %u (its writer disappeared); newest step bundled %lld",
                  (unsigned)c->lost_node, c->newest);
        rc = VSM_ELOST;
        break;
      }
    }
    if (*c->o->stop) {
      VSM_ERROR("interrupted after %llu bundles (newest step %lld)", c->bundles, c->newest);
      rc = VSM_EINTR;
      break;
    }
    if (c->bundles > 0 && now - since > limit) {
      char miss[256];
      long long step;
      int kind;
      missing(c, miss, sizeof miss, &step, &kind);
      if (step >= 0 && miss[0]) {
        VSM_ERROR("timed out after %.1f s waiting for the %s of step %lld from node(s) %s", limit,
                  kind == 0 ? "States" : "Stages", step, miss);
        rc = VSM_ETIMEOUT;
        break;
      }
      since = now; /* nothing is missing: the run is between steps (a pause, the end) */
    }
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    ts.tv_nsec += (draining ? 10 : 100) * 1000 * 1000; /* draining: the goodbyes come to pump() */
    if (ts.tv_nsec >= 1000000000L) {
      ts.tv_sec++;
      ts.tv_nsec -= 1000000000L;
    }
    pthread_cond_timedwait(&c->cv, &c->mu, &ts);
  }
  pthread_mutex_unlock(&c->mu);
  return rc;
}

static void release(relay_ctx *c) {
  for (long r = 0; c->ring && r < c->R; r++) {
    free(c->ring[r].got);
    free(c->ring[r].st);
    free(c->ring[r].sg);
    free(c->ring[r].an);
  }
  free(c->ring);
  free(c->q);
  free(c->tick_step);
  free(c->tick_wref);
  free(c->a1);
  free(c->a2);
  free(c->b1);
  free(c->b2);
  vsm_codec_network_free(&c->net);
  vsm_bridge_free(&c->br);
  free(c->ids);
  free(c->sorted);
  free(c->sorted_idx);
}

int vsm_relay_run(const vsm_relay_opts *o) {
  relay_ctx c;
  memset(&c, 0, sizeof c);
  pthread_mutex_init(&c.mu, NULL);
  pthread_mutex_init(&c.bmu, NULL);
  pthread_cond_init(&c.cv, NULL);
  c.o = o;
  c.nonce = vsm_cli_random64();
  int status = 1, rc;
  char name[64];
  const int nl = snprintf(name, sizeof name, "vsm-relay");
  if (o->run)
    snprintf(name + nl, sizeof name - (size_t)nl, " run %08x", (unsigned)o->run);
  /* a bridged run has us read and write the same topics: never our own samples */
  vsm_bus_ignore_local();
  /* the Bundle goes to every node: asking all of them for acknowledgements at half of 100 kB
   * unacknowledged instead of half of Cyclone's 30 kB (bench/README.md: all-to-all 54 steps
   * 2-7 % faster, 6 fewer datagrams a step; for every process it slowed the 64-ring) */
  vsm_bus_writer_limit(100);
  /* smaller receive buffers: a relay receives only small datagrams, and those of up to 64 kB
   * still fit (bench/README.md: 0.1-0.2 MB less at 118 nodes all-to-all) */
  vsm_bus_receive_buffers(66, 140);
  /* a split run (the launcher's layout): our second half, forked before DDS starts, with the
   * settings above */
  char herr[256];
  if (vsm_half_start(&c.half, o->domain, o->start_timeout, herr, sizeof herr) < 0) {
    VSM_ERROR("%s", herr);
    status = 2;
    goto out;
  }
  /* the Network and the nodes' Joins only once our Config says we need them (wait_handshake);
   * the Config and Network writers only if we bridge the run (their first write makes them) */
  if ((rc = vsm_bus_open(&c.bus, o->domain, name, VSM_BIT(VSM_TOPIC_CONFIG), VSM_BIT(VSM_TOPIC_JOIN))) !=
          VSM_OK ||
      (rc = vsm_bus_defer_writer(c.bus, VSM_TOPIC_CONFIG)) != VSM_OK ||
      (rc = vsm_bus_defer_writer(c.bus, VSM_TOPIC_NETWORK)) != VSM_OK) {
    VSM_ERROR("cannot open DDS domain %u: %s", (unsigned)o->domain,
              vsm_bus_error(c.bus) ? vsm_bus_error(c.bus) : vsm_strstatus(rc));
    goto out;
  }
  if (vsm_bus_layout_fallback(c.bus))
    VSM_WARN("participant index $VSM_DDS_INDEX is taken on domain %u (another run, or an "
             "ephemeral port): using a free one", (unsigned)o->domain);
  if ((rc = publish_join(&c, 0)) != VSM_OK) {
    VSM_ERROR("cannot announce the relay: %s", vsm_strstatus(rc));
    goto out;
  }
  if (wait_handshake(&c, 0, o->start_timeout) != VSM_OK)
    goto out;
  if (c.rejected) {
    VSM_ERROR(c.split_refused ? "cannot split the relay of run %08x: %s" : "refused by the coordinator of run %08x: %s",
              (unsigned)c.run, c.reason);
    status = 2;
    goto out;
  }
  /* the Network is in hand (or not needed), and the Config reader goes once we are wired up:
   * as a node's (vsm_node.c), so nobody keeps proxies of them; a bridge keeps both, to pass
   * on what comes later (a refusal, the writers' going) */
  if (!c.bridge && c.net_reader && (rc = vsm_bus_drop_reader(c.bus, VSM_TOPIC_NETWORK)) != VSM_OK) {
    VSM_ERROR("cannot delete the Network reader: %s", vsm_strstatus(rc));
    goto out;
  }
  VSM_DEBUG("relay of run %08x: %zu nodes, %s exchange%s%s", (unsigned)c.run, c.n,
            vsm_exchange_name(c.exchange), c.exchange_on ? " through us" : " (direct)",
            c.bridge ? "; bridging the handshake and the clock" : "");
  const unsigned rd = VSM_BIT(VSM_TOPIC_STATE) |
                      (c.exchange != VSM_EXCHANGE_ONE_ROUND ? VSM_BIT(VSM_TOPIC_STAGE) : 0u);
  const unsigned bridged = c.bridge ? VSM_BIT(VSM_TOPIC_TICK) | VSM_BIT(VSM_TOPIC_REPORT) : 0u;
  if ((rc = vsm_bus_join_run(c.bus, c.run, VSM_BIT(VSM_TOPIC_TICK) | bridged, bridged)) != VSM_OK ||
      (c.exchange_on &&
       (rc = vsm_bus_route_node(c.bus, c.run, 0, c.ids, c.n, rd, VSM_BIT(VSM_TOPIC_BUNDLE))) != VSM_OK)) {
    VSM_ERROR("cannot join run %08x: %s", (unsigned)c.run, vsm_strstatus(rc));
    goto out;
  }
  c.joined = 1;
  if (wait_handshake(&c, 1, o->start_timeout + 0.5 * (double)c.n) != VSM_OK)
    goto out;
  if (!c.bridge && (rc = vsm_bus_drop_reader(c.bus, VSM_TOPIC_CONFIG)) != VSM_OK) {
    VSM_ERROR("cannot delete the Config reader: %s", vsm_strstatus(rc));
    goto out;
  }
  c.cfg_dropped = 1; /* (a bridge's is still there: wired up, either way) */
  if ((rc = publish_join(&c, 1)) != VSM_OK) {
    VSM_ERROR("cannot report ready: %s", vsm_strstatus(rc));
    goto out;
  }
  if (relay_lockstep(&c) != VSM_OK)
    goto out;
  if (c.dropped_foreign || c.dropped_bad)
    VSM_INFO("dropped %llu stray samples (%llu foreign)", c.dropped_foreign + c.dropped_bad,
             c.dropped_foreign);
  struct rusage ru;
  char halfs[96] = "";
  if (c.half) { /* every node has left: the half's part is done */
    long kb = 0;
    const pid_t hp = vsm_half_pid(c.half);
    vsm_half_end(c.half, 2.0, &kb);
    c.half = NULL;
    snprintf(halfs, sizeof halfs, "; the second half (pid %d) max RSS %.1f MB", (int)hp, (double)kb / 1024.0);
  }
  pthread_mutex_lock(&c.mu); /* (the listeners count the Ticks and Reports under it) */
  if (getrusage(RUSAGE_SELF, &ru) == 0)
    VSM_INFO("%llu bundles up to step %lld; passed on %llu Joins, %llu Configs, %llu Ticks, %llu "
             "Reports; max RSS %.1f MB; CPU %.3f s user + %.3f s system; "
             "%llu writes waited%s", c.bundles, c.newest, c.br.joins, c.br.configs, c.br.ticks,
             c.br.reports, (double)ru.ru_maxrss / 1024.0,
             (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec,
             (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec, c.pending_writes, halfs);
  pthread_mutex_unlock(&c.mu);
  publish_join(&c, 2);
  status = 0;
#ifndef __SANITIZE_ADDRESS__
  /* Done: once the coordinator has our goodbye (and the nodes' we passed on), the process ends
   * without taking its participant down. That deletes a proxy of every node's participant and
   * endpoints (a gc request each, 1,900 of them at 118 nodes: 0.2 MB more of the relay's
   * peak RSS, bench/README.md); the coordinator is past needing us, and the others see our
   * lease end. Sanitized builds go the long way, so that the leak check sees everything. */
  if (vsm_bus_wait_acks(c.bus, VSM_TOPIC_JOIN, 1.0) == VSM_OK)
    _exit(0);
#endif
out:
  vsm_half_end(c.half, 1.0, NULL); /* (a failed run: the half goes first) */
  c.half = NULL;
  /* the queued samples go back while their domain exists (Cyclone recycles small ones into
   * the domain's pool) */
  vsm_bridge_free(&c.br);
  vsm_bus_close(c.bus);
  release(&c);
  pthread_cond_destroy(&c.cv);
  pthread_mutex_destroy(&c.mu);
  pthread_mutex_destroy(&c.bmu);
  return status;
}
