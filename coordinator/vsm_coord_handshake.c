/* vsm_coord_handshake: the nodes' Join samples. A node's first Join (phase 0) is answered
 * with its Config: its parameters and neighbours from the plan (vsm_codec), or a refusal when
 * its id is not in the scenario or already taken by another process; phase 1 says it is wired
 * up, phase 2 that it saw the end (with its links' latencies). A Join instance that is no
 * longer alive is a lost node. With the one-round exchange the nodes also get the Network:
 * every node's parameters and the graph, one sample. */
#include "vsm_coord_ctx.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_ids.h"
#include "vsm_log.h"
#include "vsm_status.h"

long coord_index_of(const coord_ctx *c, uint32_t id) {
  const long k = vsm_ids_find(c->ids_sorted, c->n, id);
  return k < 0 ? -1 : (long)c->idx_sorted[k];
}

/* "1, 2, 3": the scenario's node ids, as many as fit buf; 1 when some did not fit. */
int coord_id_list(const coord_ctx *c, char *buf, size_t len) {
  size_t used = 0;
  buf[0] = 0;
  for (size_t i = 0; i < c->n && used + 12 < len; i++)
    used += (size_t)snprintf(buf + used, len - used, "%s%u", i ? ", " : "", c->s->nodes[i].id);
  return used + 12 >= len;
}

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

static void lose_relay(coord_ctx *c) {
  node_slot *ns = &c->relay;
  ns->lost = 1;
  if (!c->lost_any)
    snprintf(c->lost_msg, sizeof c->lost_msg, "the relay (pid %d) was lost at step %lld",
             (int)ns->pid, c->next_rec);
  c->lost_any = 1;
}

/* A bridged run's node instances go with the relay's Join writer: its loss, not theirs (the
 * relay unregisters a lost node's instance and keeps its writer). */
static int bridge_gone(coord_ctx *c) {
  int r, w, rr, rw;
  if (!c->bridged || !c->relay.nonce || c->relay.left)
    return 0;
  return c->relay.lost ||
         (vsm_bus_matched(c->bus, VSM_TOPIC_JOIN, &r, &w) == VSM_OK && w == 0) ||
         (vsm_bus_matched(c->bus, VSM_TOPIC_REPORT, &rr, &rw) == VSM_OK && rw == 0);
}

/* The relay's Join (node 0): answered with the relay's Config when the plan has a relay and
 * none has joined yet; it is lost, ready and leaving like a node. */
static void relay_join(coord_ctx *c, const vsm_Join *j, int alive) {
  node_slot *ns = &c->relay;
  if (!alive) {
    if (ns->nonce == j->nonce && !ns->left && !ns->lost)
      lose_relay(c);
    return;
  }
  if (j->run != 0 && j->run != c->run)
    return;
  if (j->phase == 0) {
    char why[160];
    vsm_Config cfg;
    if (!c->plan->relay && !c->bridged) {
      snprintf(why, sizeof why, "run %08x has no relay (its exchange is %s)", (unsigned)c->run,
               vsm_exchange_name(c->plan->exchange));
      VSM_WARN("refused a relay (pid %d): this run has none", (int)j->pid);
      vsm_codec_config_reject(0, j->nonce, c->run, why, &cfg);
    } else if (ns->nonce && ns->nonce != j->nonce) {
      snprintf(why, sizeof why, "run %08x already has its relay (pid %d)", (unsigned)c->run, (int)ns->pid);
      VSM_WARN("refused a second relay (pid %d; the relay is pid %d)", (int)j->pid, (int)ns->pid);
      vsm_codec_config_reject(0, j->nonce, c->run, why, &cfg);
    } else if (!ns->nonce) {
      ns->nonce = j->nonce;
      ns->pid = j->pid;
      ns->have_guid = vsm_bus_sample_origin(c->bus, &ns->guid) == VSM_OK;
      VSM_DEBUG("the relay joined (pid %d)", (int)j->pid);
      if (vsm_codec_config_relay(c->plan, j->nonce, c->run, c->o->step_timeout, &cfg) != VSM_OK) {
        VSM_ERROR("out of memory answering the relay");
        return;
      }
      cfg.realtime = c->o->realtime;
      if (c->bridged)
        cfg.relay |= 2;
    } else {
      return; /* its hello again: the transient-local Config covers it */
    }
    const int rc = vsm_bus_write(c->bus, VSM_TOPIC_CONFIG, &cfg);
    if (rc != VSM_OK)
      VSM_ERROR("cannot answer the relay: %s", vsm_strstatus(rc));
    vsm_codec_config_release(&cfg);
  } else if (ns->nonce == j->nonce) {
    if (j->phase == 1)
      ns->ready = 1;
    else if (j->phase == 2) {
      ns->left = 1;
      ns->dropped = j->dropped;
    }
  }
}

void coord_on_join(void *ctx, const void *sample, int alive, double latency) {
  coord_ctx *c = ctx;
  (void)latency;
  const vsm_Join *j = sample;
  if (j->node == 0) {
    relay_join(c, j, alive);
    return;
  }
  long idx = coord_index_of(c, j->node);
  node_slot *ns = idx >= 0 ? &c->nodes[idx] : NULL;
  if (!alive) {
    if (ns && ns->nonce == j->nonce && !ns->left && !ns->lost) {
      ns->lost = 1;
      if (bridge_gone(c) && !c->relay.lost)
        lose_relay(c); /* the reason is the relay's, said first */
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
      char ids[128];
      const int cut = coord_id_list(c, ids, sizeof ids);
      snprintf(why, sizeof why, "node %u is not in scenario %s (nodes %s%s)", (unsigned)j->node,
               c->s->name, ids, cut ? ", ..." : "");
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
      /* one entry for every incoming link (through the relay): its links are the plan's */
      ns->lat_every = ns->n_lat == 1 && ns->lat[0].from == VSM_LATENCY_EVERY_LINK;
      if (ns->lat_every)
        ns->n_lat = c->plan->nb_off[idx + 1] - c->plan->nb_off[idx];
    }
  }
}

int coord_all_ready(coord_ctx *c) {
  for (size_t i = 0; i < c->n; i++)
    if (!c->nodes[i].ready)
      return 0;
  if ((c->plan->relay || c->bridged) && !c->relay.ready)
    return 0;
  /* (the relay reads the Ticks too: it computes with their reference; bridged, it is the one
   * reader and writer we see, and it said ready once every node's are matched to its own) */
  int r, w;
  const int readers = c->bridged ? 1 : (int)c->n + (c->plan->relay ? 1 : 0);
  if (vsm_bus_matched(c->bus, VSM_TOPIC_TICK, &r, &w) != VSM_OK || r < readers)
    return 0;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_REPORT, &r, &w) != VSM_OK || w < (c->bridged ? 1 : (int)c->n))
    return 0;
  return 1;
}

int coord_all_left(coord_ctx *c) {
  for (size_t i = 0; i < c->n; i++)
    if (!c->nodes[i].left && !c->nodes[i].lost)
      return 0;
  if ((c->plan->relay || c->bridged) && c->relay.nonce && !c->relay.left && !c->relay.lost)
    return 0; /* its goodbye carries the strays it dropped */
  return 1;
}

/* The one-round exchange's Network. Without coupling delays (and not zoh) a node can compute its neighbours' RK4 round A itself
 * from their States (theta, omega, z, P) and their neighbours' States, so one exchange round
 * per step suffices: the same arithmetic as the neighbours' own, hence the same bits. The
 * nodes need every node's parameters and the graph: one Network sample. VSM_EXCHANGE=two-round
 * keeps the two-round exchange (for comparison). */
int coord_publish_network(coord_ctx *c) {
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

/* Once a step is recorded the handshake is over: every node has its Config and its Network and
 * has had a grant, and the relay took its own before it said ready. The writers' transient-
 * local histories then serve nobody and are the coordinator's memory (at 118 all-to-all the
 * Configs 8 KB a node, the Network 0.3 MB): each writer goes, a discovery message per peer
 * (replacing the samples would be one per instance and reader, 118 x 119 for the Configs).
 * The nodes and the relay deleted their readers of both before they said ready, so nothing
 * of this reaches them (only a process still starting, which is then refused). A refusal later (a stray
 * Join) makes the Config writer again (vsm_bus_drop_writer). Failing costs memory only. */
int coord_drop_handshake_writer(coord_ctx *c, vsm_topic t) {
  const int rc = vsm_bus_drop_writer(c->bus, t);
  if (rc == VSM_ETIMEOUT)
    return 0; /* a reader has not acknowledged it all yet: a later pass */
  if (rc != VSM_OK)
    VSM_WARN("could not delete the %s writer (memory only): %s",
             t == VSM_TOPIC_CONFIG ? "Config" : "Network", vsm_strstatus(rc));
  else
    VSM_DEBUG("step %lld recorded: the %s writer and its history deleted", c->next_rec - 1,
              t == VSM_TOPIC_CONFIG ? "Config" : "Network");
  return 1;
}
