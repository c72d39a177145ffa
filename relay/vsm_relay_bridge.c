/* vsm_relay_bridge: pass a bridged run's handshake and clock on; see vsm_relay_bridge.h. */
#include "vsm_relay_bridge.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_ids.h"
#include "vsm_log.h"
#include "vsm_status.h"

int vsm_bridge_init(vsm_bridge *b, vsm_bus *bus, uint32_t run, const uint32_t *sorted, size_t n) {
  memset(b, 0, sizeof *b);
  b->bus = bus;
  b->run = run;
  b->n = n;
  b->sorted = sorted;
  b->n_near = n;
  pthread_mutex_init(&b->qmu, NULL);
  b->done = calloc(n + 1, 1);
  b->ready = calloc(n + 1, 1);
  b->nonce = calloc(n + 1, sizeof *b->nonce);
  b->q[0].cap = 16;
  b->q[1].cap = 2 * n + 16;
  for (int k = 0; k < 2; k++)
    b->q[k].sd = calloc(b->q[k].cap, sizeof *b->q[k].sd);
  if (!b->done || !b->ready || !b->nonce || !b->q[0].sd || !b->q[1].sd)
    return VSM_ENOMEM;
  return VSM_OK;
}

void vsm_bridge_free(vsm_bridge *b) {
  if (!b->sorted)
    return; /* never set up (vsm_bridge_init sets it first) */
  for (int k = 0; k < 2; k++) {
    rawq *q = &b->q[k];
    for (size_t i = 0; i < q->len; i++)
      vsm_bus_raw_unref(q->sd[(q->head + i) % q->cap]);
    free(q->sd);
  }
  free(b->done);
  free(b->ready);
  free(b->nonce);
  b->sorted = NULL;
  b->done = NULL;
  pthread_mutex_destroy(&b->qmu);
}

static long index_of(const vsm_bridge *b, uint32_t id) { return vsm_ids_find(b->sorted, b->n, id); }

/* (with qmu held) */
static void fail_locked(vsm_bridge *b, int rc, const char *what, uint32_t node) {
  if (b->failed)
    return;
  if (node)
    snprintf(b->fail_msg, sizeof b->fail_msg, "cannot pass on %s (node %u): %s", what,
             (unsigned)node, vsm_strstatus(rc));
  else
    snprintf(b->fail_msg, sizeof b->fail_msg, "cannot pass on %s: %s", what, vsm_strstatus(rc));
  b->failed = rc;
}

int vsm_bridge_failed(vsm_bridge *b, char *buf, size_t len) {
  if (!b->sorted)
    return 0; /* never set up */
  pthread_mutex_lock(&b->qmu);
  const int f = b->failed;
  if (f)
    snprintf(buf, len, "%s", b->fail_msg);
  pthread_mutex_unlock(&b->qmu);
  return f;
}

static void fail(vsm_bridge *b, int rc, const char *what, uint32_t node) {
  pthread_mutex_lock(&b->qmu);
  fail_locked(b, rc, what, node);
  pthread_mutex_unlock(&b->qmu);
}

/* The run's node `node` if (node, nonce) is the process the coordinator accepted as it, else
 * -1 (a refused duplicate, a node of another run, one not configured yet). */
static long member(const vsm_bridge *b, uint32_t node, uint64_t nonce) {
  const long i = index_of(b, node);
  return i >= 0 && nonce && b->nonce[i] == nonce ? i : -1;
}

static void mark_done(vsm_bridge *b, uint32_t node, uint64_t nonce) {
  const long i = member(b, node, nonce);
  if (i >= 0 && !b->done[i]) {
    b->done[i] = 1;
    b->n_done++;
  }
}

void vsm_bridge_join(vsm_bridge *b, struct ddsi_serdata *sd, const vsm_Join *j, int alive) {
  if (j->node == 0)
    return; /* the relay's own (or another relay's: it has the coordinator as a peer) */
  int rc;
  if (!alive) {
    /* the node is gone (its lease ended, or it left): so is its instance upstream */
    rc = vsm_bus_unregister(b->bus, VSM_TOPIC_JOIN, j);
    mark_done(b, j->node, j->nonce);
  } else {
    if (j->run != 0 && j->run != b->run)
      return; /* a node of another run */
    rc = sd ? vsm_bus_write_raw(b->bus, VSM_TOPIC_JOIN, sd) : vsm_bus_write(b->bus, VSM_TOPIC_JOIN, j);
    b->joins++;
    if (j->phase == 1) {
      const long i = member(b, j->node, j->nonce);
      if (i >= 0 && !(b->ready[i] & 1)) {
        b->ready[i] |= 1;
        b->n_ready++;
      }
    }
    if (j->phase == 2) {
      mark_done(b, j->node, j->nonce);
      /* the goodbye (with its latencies, 4 kB at 118 nodes) is the instance's last word: our
       * history need not keep it once it is acknowledged */
      if (rc == VSM_OK)
        rc = vsm_bus_unregister(b->bus, VSM_TOPIC_JOIN, j);
    }
  }
  if (rc != VSM_OK)
    fail(b, rc, "a Join", j->node);
}

void vsm_bridge_config(vsm_bridge *b, struct ddsi_serdata *sd, const vsm_Config *cfg, int alive) {
  /* (an instance's end has only its key, node and nonce: ours to end if we wrote it) */
  if (cfg->node == 0 || (alive && cfg->run != b->run))
    return;
  if (alive && cfg->status == 0) { /* accepted: this (node, nonce) is the run's node */
    const long i = index_of(b, cfg->node);
    if (i >= 0)
      b->nonce[i] = cfg->nonce;
  }
  /* the coordinator deletes its Config writer once step 0 is recorded (its history serves
   * nobody): so do we, instance by instance; the second half's nodes' go to it */
  const int rc = vsm_half_serves(b->half, cfg->node)
                     ? vsm_half_send(b->half, VSM_TOPIC_CONFIG, alive ? VSM_HALF_WRITE : VSM_HALF_UNREGISTER, cfg)
                 : alive ? vsm_bus_write_raw(b->bus, VSM_TOPIC_CONFIG, sd)
                         : vsm_bus_unregister(b->bus, VSM_TOPIC_CONFIG, cfg);
  b->configs += alive != 0;
  if (rc != VSM_OK)
    fail(b, rc, "a Config", cfg->node);
}

void vsm_bridge_network(vsm_bridge *b, struct ddsi_serdata *sd, const vsm_Network *nw, int alive) {
  if (nw->run != b->run)
    return;
  int rc = alive ? vsm_bus_write_raw(b->bus, VSM_TOPIC_NETWORK, sd)
                 : vsm_bus_unregister(b->bus, VSM_TOPIC_NETWORK, nw);
  if (rc == VSM_OK && b->half)
    rc = vsm_half_send(b->half, VSM_TOPIC_NETWORK, alive ? VSM_HALF_WRITE : VSM_HALF_UNREGISTER, nw);
  b->networks += alive != 0;
  if (rc != VSM_OK)
    fail(b, rc, "the Network", 0);
}

/* (qmu held) Write sd, or queue it behind what waits already; ours is the caller's reference. */
static void forward(vsm_bridge *b, int k, struct ddsi_serdata *sd) {
  static const vsm_topic topic[2] = {VSM_TOPIC_TICK, VSM_TOPIC_REPORT};
  rawq *q = &b->q[k];
  int rc = q->len ? VSM_ETIMEOUT : vsm_bus_try_write_raw(b->bus, topic[k], sd);
  if (rc == VSM_OK) {
    vsm_bus_raw_unref(sd);
    return;
  }
  if (rc == VSM_ETIMEOUT) {
    b->waited++;
    if (q->len == q->cap) {
      const size_t cap = 2 * q->cap;
      struct ddsi_serdata **n = calloc(cap, sizeof *n);
      if (n) {
        for (size_t i = 0; i < q->len; i++)
          n[i] = q->sd[(q->head + i) % q->cap];
        free(q->sd);
        q->sd = n;
        q->head = 0;
        q->cap = cap;
      }
    }
    if (q->len < q->cap) {
      q->sd[(q->head + q->len++) % q->cap] = sd;
      return;
    }
    rc = VSM_ENOMEM;
  }
  vsm_bus_raw_unref(sd);
  fail_locked(b, rc, k == 0 ? "a Tick" : "a Report", 0);
}

void vsm_bridge_tick(vsm_bridge *b, struct ddsi_serdata *sd, const vsm_Tick *t) {
  if (t->run != b->run)
    return;
  pthread_mutex_lock(&b->qmu);
  b->ticks++;
  forward(b, 0, vsm_bus_raw_ref(sd));
  if (b->half && vsm_half_send(b->half, VSM_TOPIC_TICK, VSM_HALF_WRITE, t) != VSM_OK)
    fail_locked(b, VSM_ELOST, "a Tick to the relay's second half", 0);
  pthread_mutex_unlock(&b->qmu);
}

void vsm_bridge_report(vsm_bridge *b, const vsm_Report *r) {
  if (r->run != b->run)
    return;
  /* written at once: this node's Reports all come this way, so they stay in order */
  const int rc = vsm_bus_write(b->bus, VSM_TOPIC_REPORT, r);
  pthread_mutex_lock(&b->qmu);
  b->reports++;
  if (rc != VSM_OK)
    fail_locked(b, rc, "a Report", r->node);
  pthread_mutex_unlock(&b->qmu);
}

void vsm_bridge_split(vsm_bridge *b, vsm_half *h) {
  b->half = h;
  b->n_near = b->n - vsm_half_count(h);
}

static void on_report_raw(void *ctx, struct ddsi_serdata *sd) {
  vsm_bridge *b = ctx;
  b->reports++;
  forward(b, 1, sd);
}

int vsm_bridge_reports(vsm_bridge *b) {
  pthread_mutex_lock(&b->qmu);
  const int rc = vsm_bus_take_raw(b->bus, VSM_TOPIC_REPORT, on_report_raw, b);
  pthread_mutex_unlock(&b->qmu);
  return rc;
}

int vsm_bridge_queued(vsm_bridge *b) {
  pthread_mutex_lock(&b->qmu);
  const int q = b->q[0].len + b->q[1].len > 0 && !b->failed;
  pthread_mutex_unlock(&b->qmu);
  return q;
}

void vsm_bridge_flush(vsm_bridge *b) {
  static const vsm_topic topic[2] = {VSM_TOPIC_TICK, VSM_TOPIC_REPORT};
  for (;;) {
    /* the front stays in its queue while it is written, so a newer sample waits behind it */
    pthread_mutex_lock(&b->qmu);
    const int k = b->q[0].len ? 0 : 1;
    rawq *q = &b->q[k];
    if (b->failed || !q->len) {
      pthread_mutex_unlock(&b->qmu);
      return;
    }
    struct ddsi_serdata *sd = q->sd[q->head];
    pthread_mutex_unlock(&b->qmu);
    const int rc = vsm_bus_write_raw(b->bus, topic[k], sd);
    pthread_mutex_lock(&b->qmu);
    if (rc != VSM_OK) {
      fail_locked(b, rc, k == 0 ? "a Tick" : "a Report", 0);
    } else {
      vsm_bus_raw_unref(q->sd[q->head]);
      q->head = (q->head + 1) % q->cap;
      q->len--;
    }
    pthread_mutex_unlock(&b->qmu);
  }
}

int vsm_bridge_wired(vsm_bridge *b) {
  int r, w;
  const int n = (int)b->n_near; /* (the half's are the half's to wait for) */
  if (vsm_bus_matched(b->bus, VSM_TOPIC_TICK, &r, &w) != VSM_OK || r < n || w < 1)
    return 0;
  return vsm_bus_matched(b->bus, VSM_TOPIC_REPORT, &r, &w) == VSM_OK && r >= 1 && w >= n;
}

int vsm_bridge_all_done(const vsm_bridge *b) { return b->n_done >= b->n; }

void vsm_bridge_trim(vsm_bridge *b) {
  if (b->trimmed || b->n_ready < b->n)
    return;
  /* every node said ready: it has its Config and its Network and deleted its readers of both
   * (as it does before it wires up), so our copies serve nobody; as the coordinator's, the
   * writers go (a stray's refusal later makes the Config writer again) */
  int rc = VSM_OK;
  if (!(b->trimmed & 1) && (rc = vsm_bus_drop_writer(b->bus, VSM_TOPIC_CONFIG)) != VSM_ETIMEOUT)
    b->trimmed |= 1;
  if (!(b->trimmed & 2) && (rc = vsm_bus_drop_writer(b->bus, VSM_TOPIC_NETWORK)) != VSM_ETIMEOUT)
    b->trimmed |= 2;
  if ((b->trimmed & 3) == 3 && b->half && !(b->trimmed & 4)) { /* and the half's */
    b->trimmed |= 4;
    vsm_half_send(b->half, VSM_TOPIC_CONFIG, VSM_HALF_DROP, NULL);
    vsm_half_send(b->half, VSM_TOPIC_NETWORK, VSM_HALF_DROP, NULL);
  }
  (void)rc; /* a writer we never made (no Network) is VSM_EINVAL: nothing to drop */
}
