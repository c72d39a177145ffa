/* vsm_node_supervise: the main thread's part. It drains the readers that no listener takes,
 * waits with a deadline for the handshake's conditions, and during the lockstep only watches:
 * step deadlines (which name the missing neighbours), the signal flag, a lost coordinator or
 * neighbour, pending writes and slow-wait flushes. Every wait is sliced, so a signal or a
 * deadline is seen within a slice. */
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

static int drain(node_ctx *c) {
  int rc;
  /* Always drain Config while its reader lives (until we are wired up): every node hears every
   * node's answer, and a sample left in a reader would keep the waitset triggered (a busy
   * loop). A deleted reader takes nothing. */
  const int taken = vsm_bus_take(c->bus, VSM_TOPIC_CONFIG, node_on_config, c);
  node_apply_config(c); /* here, out of the take, and before the Networks (they need it) */
  if (taken < 0 || vsm_bus_take(c->bus, VSM_TOPIC_NETWORK, node_on_network, c) < 0)
    return VSM_EDDS;
  if (c->have_cfg && !c->cfg_rejected && c->need_net && !c->have_net) /* one before our Config */
    for (size_t k = 0; k < c->n_nets && !c->have_net; k++)
      if (c->nets[k].run == c->run) {
        node_use_network(c, &c->nets[k]);
        c->nets[k] = c->nets[--c->n_nets];
      }
  if (!c->joined)
    return VSM_OK;
  if ((rc = vsm_bus_take(c->bus, VSM_TOPIC_TICK, node_on_tick, c)) < 0)
    return VSM_EDDS;
  if (c->relay) {
    if (vsm_bus_take(c->bus, VSM_TOPIC_BUNDLE, node_on_bundle, c) < 0)
      return VSM_EDDS;
  } else if (c->k > 0 && ((rc = vsm_bus_take(c->bus, VSM_TOPIC_STATE, node_on_state, c)) < 0 ||
                          (!c->hop && (rc = vsm_bus_take(c->bus, VSM_TOPIC_STAGE, node_on_stage, c)) < 0))) {
    return VSM_EDDS;
  }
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

/* Between our Config reader's deletion and the first Tick the coordinator has written no
 * sample we hold, so no instance of it can go not alive: it is there while its Tick writer
 * is matched (the reader's match goes when its participant's lease ends, as an instance's
 * would). From the first Tick on, the Tick's instances tell (node_on_tick). */
static void check_coordinator(node_ctx *c) {
  if (!c->cfg_dropped || c->ticked || c->coord_lost)
    return;
  int r, w;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_TICK, &r, &w) == VSM_OK && w == 0)
    c->coord_lost = 1;
}

/* The waits outside the lockstep (node_integrate() has its own): the Config, wiring up, the END. */
int node_wait_for(node_ctx *c, ready_fn ready, double timeout, const char *what) {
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
    check_coordinator(c);
    if (c->coord_lost) {
      VSM_ERROR("lost the coordinator (its writer disappeared) while waiting for %s at step %lld",
                what, c->cur);
      return VSM_ELOST;
    }
    /* After the last step a neighbour that leaves is done, not lost: only the coordinator's
     * END matters then. And a neighbour that left may have seen an END (an early end) that
     * has not reached us yet: give the coordinator's word a moment before calling it lost. */
    if (c->relay_lost && ready != node_end_ready) {
      if (lost_since == 0.0)
        lost_since = vsm_cli_now();
      if (vsm_cli_now() - lost_since >= 1.0) {
        VSM_ERROR("lost the run's relay (its writer disappeared) while waiting for %s at step %lld",
                  what, c->cur);
        return VSM_ELOST;
      }
    }
    for (size_t j = 0; j < c->k && ready != node_end_ready; j++)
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

/* Run the lockstep to the last step. 0: done (wait for END), 1: the coordinator ended the run
 * early, negative: failed (logged). */
int node_integrate(node_ctx *c) {
  vsm_law_rest(&c->p, c->P, c->theta0, &c->y);
  c->stage = 0;
  c->cur = 0;
  c->phase = PH_TICK;
  const char *drive = getenv("VSM_NODE_DRIVE");
  c->listener = !(drive && !strcmp(drive, "waitset")) && node_listener_safe(c);
  if (c->listener &&
      (vsm_bus_listen(c->bus, VSM_TOPIC_TICK, node_on_tick_data, c) != VSM_OK ||
       (c->relay ? vsm_bus_listen(c->bus, VSM_TOPIC_BUNDLE, node_on_bundle_data, c) != VSM_OK
        : c->k > 0 &&
            (vsm_bus_listen(c->bus, VSM_TOPIC_STATE, node_on_state_data, c) != VSM_OK ||
             (!c->hop && vsm_bus_listen(c->bus, VSM_TOPIC_STAGE, node_on_stage_data, c) != VSM_OK))))) {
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
      node_advance(c);
    }
    if (c->pending && node_write_pending(c) == VSM_OK)
      node_advance(c); /* nothing may arrive to wake the listeners: everyone may wait on us */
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
    check_coordinator(c);
    if (c->coord_lost) {
      VSM_ERROR("lost the coordinator (its writer disappeared) while waiting for %s",
                node_phase_what(c, what, sizeof what));
      rc = VSM_ELOST;
      break;
    }
    /* a neighbour that left may have seen an END (an early end) that has not reached us yet:
     * give the coordinator's word a moment before calling it lost */
    uint32_t lost = 0;
    if (c->relay_lost) {
      if (lost_since == 0.0)
        lost_since = now;
      if (now - lost_since >= 1.0) {
        VSM_ERROR("lost the run's relay (its writer disappeared) while waiting for %s",
                  node_phase_what(c, what, sizeof what));
        rc = VSM_ELOST;
        break;
      }
    }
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
                  node_phase_what(c, what, sizeof what));
        rc = VSM_ELOST;
        break;
      }
    }
    if (*c->o->stop) {
      VSM_ERROR("interrupted while waiting for %s", node_phase_what(c, what, sizeof what));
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
        if ((rc = node_write_pending(c)) != VSM_OK) {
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
        node_missing_list(c, c->phase == PH_STATES ? 0 : node_staged(c) ? c->stage : 2, miss, sizeof miss);
      VSM_ERROR("timed out after %.1f s waiting for %s%s%s", limit, node_phase_what(c, what, sizeof what),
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
        VSM_ERROR("DDS wait failed while waiting for %s", node_phase_what(c, what, sizeof what));
        rc = VSM_EDDS;
        break;
      }
    }
  }
  c->stopped = 1; /* from here on the main thread drains with the waitset path again */
  pthread_mutex_unlock(&c->mu);
  return rc;
}
