/* vsm_node_config: what the coordinator tells a node, decoded (through vsm_codec) into the
 * node's context. The Config gives the node's law, its neighbours in summation order (in the
 * one-round exchange the Network's row of this node gives them instead), the delays and the
 * run's exchange; from the neighbours the rings and the tick ring are sized. In the one-round
 * exchange the Network (every node's parameters and the graph) also gives the two-hop
 * neighbourhood: the members whose States the node reads, and per neighbour the inputs of its
 * round A in its own summation order. A Network may arrive before the node's Config: up to
 * four are kept until the Config names the run. The take callback of Config only copies the
 * node's own sample out of DDS; the node's main thread applies it (node_apply_config). */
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

void node_on_config(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  node_ctx *c = ctx;
  const vsm_Config *cfg = sample;
  if (!alive) { /* the writer of our Config is gone: the coordinator (this reader is deleted once
                 we are wired up, long before the coordinator deletes its Config writer; from
                 then on its Tick writer says it is there, check_coordinator) */
    if (c->have_cfg && cfg->node == c->o->id && cfg->nonce == c->nonce)
      c->coord_lost = 1;
    return;
  }
  if (c->have_cfg || cfg->node != c->o->id || cfg->nonce != c->nonce)
    return;
  if (c->o->run && cfg->run != c->o->run)
    return;
  /* Ours: only copied out of the loaned sample here (vsm_codec's plain form); the main thread
   * sizes and allocates the node from it in node_apply_config(), after the take. */
  c->have_cfg = 1;
  c->run = cfg->run;
  c->cfg_in_rc = vsm_codec_config_decode(cfg, &c->cfg_in);
  c->cfg_in_pending = 1;
}

static void set_neighbours(node_ctx *c, const vsm_wire_neighbor *nbs, size_t k);

void node_apply_config(node_ctx *c) {
  if (!c->cfg_in_pending)
    return;
  c->cfg_in_pending = 0;
  vsm_node_config nc = c->cfg_in;
  memset(&c->cfg_in, 0, sizeof c->cfg_in);
  const int drc = c->cfg_in_rc;
  if (drc != VSM_OK) {
    vsm_codec_node_config_free(&nc);
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "%s", drc == VSM_ENOMEM ? "out of memory"
                                                 : "the coordinator's Config is malformed");
    return;
  }
  if (nc.rejected) {
    vsm_codec_node_config_free(&nc);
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
  c->relay = nc.relay;
  if (c->relay && c->hop) {
    /* the relay computes each neighbour's round A (the one-round exchange's work, O(k^2) per
     * node, done once for all in O(N k)): the node then receives as in the two-round exchange,
     * States and Stages, both in the one Bundle of the step */
    c->relay_stages = 1;
    c->hop = 0;
    c->exchange = VSM_EXCHANGE_TWO_ROUND;
  }
  c->tick_ring = node_ring_size(c->ref_delay + VSM_TICK_WINDOW + 2 * VSM_TICK_BATCH + 8);
  c->ticks = calloc((size_t)c->tick_ring, sizeof *c->ticks);
  if (c->relay)
    c->bundle_lat = calloc(1, sizeof *c->bundle_lat);
  if (!c->ticks || (c->relay && !c->bundle_lat)) {
    vsm_codec_node_config_free(&nc);
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "out of memory");
    return;
  }
  for (long r = 0; r < c->tick_ring; r++)
    c->ticks[r].step = -1;
  c->seed = nc.seed;
  c->jitter = nc.jitter;
  c->loss = nc.loss;
  /* one round: the neighbours are the Network's (node_use_network), not the Config's */
  c->need_net = nc.exchange == VSM_EXCHANGE_ONE_ROUND;
  if (!c->need_net)
    set_neighbours(c, nc.nb, nc.k);
  vsm_codec_node_config_free(&nc);
}

/* The neighbours in summation order, and what is sized from them: the links and the
 * neighbour rings. A failure rejects the Config (c->reason). */
static void set_neighbours(node_ctx *c, const vsm_wire_neighbor *nbs, size_t k) {
  c->k = k;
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
    const vsm_wire_neighbor *nb = &nbs[j];
    c->nb[j].id = nb->id;
    c->nb[j].K = nb->K;
    c->nb[j].theta0 = nb->theta0;
    c->Kbuf[j] = nb->K;
    c->phibuf[j] = nb->phi;
    vsm_link_init(&c->nb[j].link, c->seed, nb->id, c->o->id, nb->delay, c->jitter, c->dt, c->loss);
    c->nb[j].held_step = -2;
    if (c->nb[j].link.dmax > c->dmax_in)
      c->dmax_in = c->nb[j].link.dmax;
  }
  /* Two rounds (delays): a neighbour may be its delay plus the coordinator's window ahead.
   * One round: every member of the two-hop neighbourhood waits for this node's State too (the
   * coupling is symmetric), so none is more than one step ahead of the step this node is on:
   * its States for cur and cur + 1 are all a ring holds (on_state_hop drops anything beyond
   * the ring, and the run then stops on its step timeout instead of computing with it). */
  c->nb_ring = c->hop ? 16 : node_ring_size(c->dmax_in + VSM_TICK_WINDOW + 8);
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

static int cmp_member(const void *a, const void *b) {
  const uint32_t x = ((const member_t *)a)->id, y = ((const member_t *)b)->id;
  return x < y ? -1 : x > y;
}

/* Our two-hop neighbourhood and each neighbour's round A inputs, from c->net, where we are at
 * position `self` (our neighbours, c->nb, are that row). The Network's CSR is the
 * coordinator's plan, so each neighbour's list is in its own summation order. */
static int build_hop(node_ctx *c, size_t self) {
  const vsm_wire_network *n = &c->net;
  unsigned char *in = calloc(n->n, 1);
  if (!in)
    return VSM_ENOMEM;
  size_t cnt = 0, maxk = 0;
  for (uint32_t e = n->off[self]; e < n->off[self + 1]; e++) {
    const uint32_t j = n->idx[e];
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
    h->self = (size_t)(node_find_member(c, n->id[j]) - c->mem);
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
      h->nb[q] = m == (uint32_t)self ? -1 : (long)(node_find_member(c, n->id[m]) - c->mem);
    }
  }
  free(in);
  return rc;
}

void node_use_network(node_ctx *c, const vsm_wire_network *n) {
  c->net = *n;
  c->have_net = 1;
  vsm_wire_neighbor *nbs = NULL;
  size_t k = 0;
  const size_t self = vsm_codec_network_index(n, c->o->id);
  const int rc = vsm_codec_network_neighbors(n, self, &nbs, &k);
  if (rc != VSM_OK) {
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "%s",
             rc == VSM_ENOMEM ? "out of memory" : "the coordinator's Network does not list this node");
    return;
  }
  set_neighbours(c, nbs, k);
  free(nbs);
  if (c->cfg_rejected)
    return;
  if (!c->hop) { /* through the relay: the neighbours were all it was for */
    vsm_codec_network_free(&c->net);
    return;
  }
  if (build_hop(c, self) != VSM_OK) {
    c->cfg_rejected = 1;
    snprintf(c->reason, sizeof c->reason, "out of memory");
  }
}

void node_on_network(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  node_ctx *c = ctx;
  const vsm_Network *nw = sample;
  if (!alive || c->have_net || (c->o->run && nw->run != c->o->run))
    return;
  vsm_wire_network cp;
  if (vsm_codec_network_decode(nw, &cp) != VSM_OK)
    return;
  if (c->have_cfg && !c->cfg_rejected && c->need_net && nw->run == c->run) {
    node_use_network(c, &cp);
    return;
  }
  if (c->have_cfg || c->n_nets == sizeof c->nets / sizeof c->nets[0]) {
    vsm_codec_network_free(&cp); /* not ours, or no room: a run of ours is announced at most once */
    return;
  }
  c->nets[c->n_nets++] = cp;
}
