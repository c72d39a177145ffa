/* vsm_coord_clock: the lockstep clock. After the start phase (every node joined and wired up,
 * a deadline that runs from the last progress), a Tick grants a block of steps with the
 * reference omega_ref at every stage time and the power increments that apply at each step,
 * never more than c->window steps (VSM_TICK_WINDOW, less beyond 64 nodes) ahead of the last
 * recorded step and, when paced, not ahead of the wall clock. A step that does not complete
 * within the step timeout, a lost node or a second signal aborts the run; the message names
 * the node(s) missing. */
#include "vsm_coord_ctx.h"

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_log.h"
#include "vsm_status.h"

/* The Tick granting steps [step, step + count) (kind 0), or ending/aborting the run (kind 1/2,
 * count 0), in *t (it points into c->refbuf and c->evbuf); *ev_after: the plan's next event
 * once it is sent. Nothing else changes, so a write that would block can be offered again. */
static int build_tick(coord_ctx *c, long long step, uint32_t count, int kind, const char *reason,
                      vsm_Tick *t, size_t *ev_after) {
  size_t ne = 0, cap = 0, e = c->ev_next;
  if (e < c->plan->n_ev && c->plan->ev[e].step < step) {
    VSM_ERROR("internal error: an event for step %ld was added after step %lld was granted",
              c->plan->ev[e].step, step);
    return VSM_EINVAL;
  }
  for (size_t k = e; k < c->plan->n_ev && c->plan->ev[k].step < step + count; k++)
    cap++;
  free(c->evbuf);
  c->evbuf = calloc(cap + 1, sizeof *c->evbuf);
  if (!c->evbuf)
    return VSM_ENOMEM;
  for (uint32_t k = 0; k < count; k++) {
    vsm_plan_omega_ref(c->plan, (long)(step + k), &c->refbuf[3 * k]);
    while (e < c->plan->n_ev && c->plan->ev[e].step == step + k) {
      const vsm_plan_event *pe = &c->plan->ev[e++];
      c->evbuf[ne].step = pe->step;
      c->evbuf[ne].node = c->s->nodes[pe->node].id;
      c->evbuf[ne].dP = pe->dP;
      ne++;
    }
  }
  vsm_codec_tick_encode(c->run, step, count, kind, reason, c->final, c->refbuf, c->evbuf, ne, t);
  *ev_after = e;
  return VSM_OK;
}

/* Send a Tick (build_tick). block: wait for room in the writer's history (up to 5 s,
 * vsm_bus_write), else VSM_ETIMEOUT at once when a reader has not acknowledged enough. */
static int send_tick(coord_ctx *c, long long step, uint32_t count, int kind, const char *reason,
                     int block) {
  vsm_Tick t;
  size_t ev_after;
  int rc = build_tick(c, step, count, kind, reason, &t, &ev_after);
  if (rc == VSM_OK)
    rc = block ? vsm_bus_write(c->bus, VSM_TOPIC_TICK, &t) : vsm_bus_try_write(c->bus, VSM_TOPIC_TICK, &t);
  if (rc == VSM_OK)
    c->ev_next = ev_after;
  return rc;
}

/* Grant steps [step, step + count) (kind 0), or end/abort the run (kind 1/2, count 0). */
int coord_publish_tick(coord_ctx *c, long long step, uint32_t count, int kind, const char *reason) {
  return send_tick(c, step, count, kind, reason, 1);
}

static void ignore_sample(void *ctx, const void *sample, int alive, double latency) {
  (void)ctx;
  (void)sample;
  (void)alive;
  (void)latency;
}

int coord_drain(coord_ctx *c) {
  /* other coordinators' RunInfo first: before the clock, one that takes our id stops us
   * before we answer another Join (c->id_taken); after it, the samples (ours too) are only
   * taken, so that they do not keep waking every wait */
  if (c->next_tick < 0) {
    if (!c->id_taken && coord_run_id_lost(c, c->lost_msg, sizeof c->lost_msg))
      c->id_taken = 1;
    if (c->id_taken)
      return VSM_OK;
  } else if (vsm_bus_take(c->bus, VSM_TOPIC_RUN, ignore_sample, NULL) < 0) {
    return VSM_EDDS;
  }
  if (c->watching && vsm_bus_take_endpoints(c->bus, coord_on_endpoint, c) < 0)
    return VSM_EDDS;
  if (vsm_bus_take(c->bus, VSM_TOPIC_JOIN, coord_on_join, c) < 0 ||
      vsm_bus_take(c->bus, VSM_TOPIC_REQUEST, coord_on_request, c) < 0)
    return VSM_EDDS;
  if (vsm_bus_take(c->bus, VSM_TOPIC_REPORT, coord_on_report, c) < 0) /* before the clock: dropped */
    return VSM_EDDS;
  return VSM_OK;
}

/* The missing ones as ranges of ids ("8-80, 85, 90-118": a list of a hundred ids drowns the
 * reason), ascending, cut with "..." if len is short. */
void coord_missing_nodes(coord_ctx *c, int what, char *buf, size_t len) {
  size_t used = 0;
  buf[0] = 0;
  const row_slot *r = c->rows ? &c->rows[c->next_rec % c->ring] : NULL;
  long first = -1, last = -1; /* the open range of missing ids */
  for (size_t k = 0; k <= c->n; k++) {
    int miss = 0;
    long id = -1;
    if (k < c->n) {
      const size_t i = c->idx_sorted[k];
      id = (long)c->ids_sorted[k];
      miss = what == 0   ? !c->nodes[i].nonce
             : what == 1 ? !c->nodes[i].ready
             : what == 2 ? !(c->nodes[i].left || c->nodes[i].lost)
                         : !(r && r->step == c->next_rec && r->got[i]);
    }
    if (miss && first >= 0 && id == last + 1) {
      last = id;
      continue;
    }
    if (first >= 0) { /* close the open range */
      if (used + 32 >= len) {
        used += (size_t)snprintf(buf + used, len - used, "%s...", used ? ", " : "");
        break;
      }
      if (last == first)
        used += (size_t)snprintf(buf + used, len - used, "%s%ld", used ? ", " : "", first);
      else
        used += (size_t)snprintf(buf + used, len - used, "%s%ld%s%ld", used ? ", " : "", first,
                                 last == first + 1 ? ", " : "-", last);
      first = -1;
    }
    if (miss)
      first = last = id;
  }
  const node_slot *rl = &c->relay;
  const int relay_missing = what == 0   ? !rl->nonce
                            : what == 1 ? !rl->ready
                            : what == 2 ? rl->nonce && !(rl->left || rl->lost)
                                        : 0;
  if ((c->plan->relay || c->bridged) && relay_missing && used + 16 < len)
    snprintf(buf + used, len - used, "%sthe relay", used ? " and " : "");
}

/* The participant lease in force (the shipped configuration's, scaled by $VSM_TIMEOUT_SCALE):
 * a coordinator that did not run for longer than this has been lost by its nodes. */
static double coord_lease(void) {
  static double lease; /* the environment's, read once: looks come every step */
  if (lease <= 0)
    lease = vsm_bus_lease_s();
  return lease;
}
#define COORD_LEASE coord_lease()

/* A look at our own clock: a gap since the last look longer than the lease is a stall of this
 * process (SIGSTOP, or a machine that did not schedule it), noted with the step it came at. */
static void look_at_clock(coord_ctx *c, double now) {
  if (c->t_look > 0 && now - c->t_look > COORD_LEASE) {
    c->stall_s = now - c->t_look;
    c->stall_end = now;
    c->stall_step = c->next_rec;
    VSM_WARN("the coordinator was stalled for %.1f s at step %lld (longer than the %.1f s lease)",
             c->stall_s, c->stall_step, COORD_LEASE);
  }
  c->t_look = now;
}

/* A node lost, or a step not done, soon after our own stall: the stall is the cause (the nodes
 * lost us), not the node; the reason says so and keeps what was seen after it. */
static void blame_stall(coord_ctx *c, double now) {
  look_at_clock(c, now);
  if (c->stall_s <= 0 || now - c->stall_end > 2 * COORD_LEASE + c->o->step_timeout)
    return;
  char then[sizeof c->lost_msg];
  snprintf(then, sizeof then, "%s", c->lost_msg);
  snprintf(c->lost_msg, sizeof c->lost_msg,
           "the coordinator was stalled for %.1f s (SIGSTOP, or the machine) at step %lld; the "
           "nodes lost it (then: %.700s)",
           c->stall_s, c->stall_step, then);
}

/* The launcher (run_scenario.sh) is our parent while it lives, or our parent's when the node
 * spawner forked us: once it is not, it died (however: kill -9 too) and nobody supervises the
 * run; the run ends, c->lost_msg says why. Checked at most every 50 ms. */
static int launcher_gone(coord_ctx *c, double now, int force) {
  if (c->o->launcher_pid <= 0 || (!force && now - c->t_ppid < 0.05))
    return 0;
  c->t_ppid = now;
  long parent = (long)getppid();
  if (c->o->spawner_pid > 0) {
    if (parent != c->o->spawner_pid) {
      snprintf(c->lost_msg, sizeof c->lost_msg,
               "the node spawner (pid %ld), the coordinator's parent, disappeared: the run ends "
               "with it", c->o->spawner_pid);
      return 1;
    }
    parent = vsm_cli_ppid_of(parent); /* a reparented spawner: the launcher died */
  }
  if (parent == c->o->launcher_pid)
    return 0;
  snprintf(c->lost_msg, sizeof c->lost_msg,
           "the launcher run_scenario.sh (pid %ld) disappeared: the run ends with it",
           c->o->launcher_pid);
  return 1;
}

/* Why the run cannot go on, when it cannot: the launcher gone (first: its end ends the nodes
 * too), else a lost node, our stall before it taken into account. */
static int lost_or_orphaned(coord_ctx *c) {
  const double now = vsm_cli_now();
  if (launcher_gone(c, now, c->lost_any))
    return VSM_ELOST;
  if (!c->lost_any)
    return VSM_OK;
  blame_stall(c, now);
  return VSM_ELOST;
}

/* c->sig_msg: which signal, from whom (the launcher's note when it forwarded one). */
static void note_signal(coord_ctx *c) {
  c->signals_seen = (int)*c->o->stop;
  if (c->o->signal_text)
    c->o->signal_text(c->sig_msg, sizeof c->sig_msg);
  else
    snprintf(c->sig_msg, sizeof c->sig_msg, "a signal");
}

/* The start phase: every node joined and wired up. Start-up is a phase, not a step: the
 * deadline runs from the last progress seen (a node joining, a node reporting ready), so a
 * large run that is still discovering is never cut off, and a stuck one is named
 * start_timeout after it stopped moving. */
static int wait_for_nodes(coord_ctx *c) {
  char miss[256];
  c->next_tick = -1;
  double last_move = vsm_cli_now();
  int seen_joined = 0, seen_ready = 0;
  for (;;) {
    look_at_clock(c, vsm_cli_now());
    if (coord_drain(c) != VSM_OK)
      return VSM_EDDS;
    if (c->id_taken) /* before all_ready: the claim this drain took is not seen again below */
      return VSM_EREJECT;
    if (coord_all_ready(c))
      return VSM_OK;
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
    if (lost_or_orphaned(c) != VSM_OK)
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
      coord_missing_nodes(c, 0, miss, sizeof miss);
      coord_missing_nodes(c, 1, ready, sizeof ready);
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
}

/* The clock starts, unless a claim of our id that takes it came in at the last moment. */
static int start_clock(coord_ctx *c) {
  if (coord_run_id_lost(c, c->lost_msg, sizeof c->lost_msg)) {
    c->id_taken = 1;
    return VSM_EREJECT;
  }
  c->next_tick = 0;
  c->next_rec = 0;
  coord_announce(c, 1);
  const double t0 = vsm_cli_now();
  c->startup_seconds = vsm_cli_wall() - c->o->launch_wall;
  VSM_INFO("all %zu nodes ready: the clock starts %.3f s after launch", c->n, c->startup_seconds);
  c->t_run_start = c->t_status = c->t_progress = t0;
  return VSM_OK;
}

/* The last step the pace allows by now: step n may start once realtime * wall >= n dt
 * (LLONG_MAX unpaced). */
static long long paced_step(const coord_ctx *c, double now) {
  if (c->o->realtime > 0)
    return (long long)floor(c->o->realtime * (now - c->t_run_start) / c->s->dt);
  return LLONG_MAX;
}

/* Grant: within the window, not past the last step, and (paced) not ahead of the wall clock.
 * A grant the Tick writer has no room for (a node that does not acknowledge: stopped, or
 * behind) waits for the next look, c->tick_held set: the loop must go on, or its step timeout
 * could not name that node before the others' own deadlines pass. */
static int grant(coord_ctx *c, long long pace) {
  const long long lim = coord_last_step(c);
  c->tick_held = 0;
  while (c->next_tick <= lim && c->next_tick <= pace) {
    long long count = lim + 1 - c->next_tick;
    if (count > VSM_TICK_BATCH)
      count = VSM_TICK_BATCH;
    if (pace != LLONG_MAX && c->next_tick + count - 1 > pace)
      count = pace - c->next_tick + 1;
    if (c->next_tick + count > c->next_rec + c->window)
      break;
    int rc = send_tick(c, c->next_tick, (uint32_t)count, 0, NULL, 0);
    if (rc == VSM_ETIMEOUT) {
      c->tick_held = 1;
      break;
    }
    if (rc != VSM_OK) {
      snprintf(c->lost_msg, sizeof c->lost_msg, "publishing tick %lld failed: %s", c->next_tick,
               vsm_strstatus(rc));
      return rc;
    }
    c->next_tick += count;
  }
  return VSM_OK;
}

/* A signal since the last look: the first one ends an open-ended (or already stopping) run
 * cleanly, any other aborts it (VSM_EINTR). */
static int take_signal(coord_ctx *c) {
  if (*c->o->stop <= c->signals_seen)
    return VSM_OK;
  note_signal(c);
  if ((c->final < 0 || c->stop_requested) && c->signals_seen == 1) {
    coord_request_stop(c, coord_earliest_step(c), c->sig_msg); /* open-ended: a signal ends it cleanly */
    return VSM_OK;
  }
  /* no step here: the node and the log name the step the abort came at */
  snprintf(c->lost_msg, sizeof c->lost_msg, "interrupted: %s", c->sig_msg);
  return VSM_EINTR;
}

/* How long to wait for samples: 0.1 s, or less when the pace makes the next step due sooner;
 * 0.2 ms while a grant is held (the acknowledgements that make room wake no wait). */
static double wait_slice(const coord_ctx *c, double now) {
  double wait = c->tick_held ? 0.0002 : 0.1;
  if (c->o->realtime > 0) {
    const double due = c->t_run_start + (double)(c->next_tick) * c->s->dt / c->o->realtime - now;
    if (due < wait)
      wait = due > 0.0005 ? due : 0.0005;
  }
  return wait;
}

/* Returns VSM_OK when the run completed, else a status with c->lost_msg describing why. */
int coord_lockstep(coord_ctx *c) {
  char miss[256];
  int rc = wait_for_nodes(c);
  if (rc == VSM_OK)
    rc = start_clock(c);
  if (rc != VSM_OK)
    return rc;
  double last_progress = c->t_run_start;
  for (;;) {
    const double t_top = vsm_cli_now();
    look_at_clock(c, t_top);
    const long long pace = paced_step(c, t_top);
    if ((rc = grant(c, pace)) != VSM_OK)
      return rc;
    if (coord_drain(c) != VSM_OK)
      return VSM_EDDS;
    int progressed = 0;
    if ((rc = coord_record_steps(c, &progressed)) != VSM_OK)
      return rc;
    if (c->final >= 0 && c->next_rec > c->final)
      return VSM_OK;
    if (c->next_rec > 0) { /* a step recorded: the handshake is over */
      if (!c->config_dropped)
        c->config_dropped = coord_drop_handshake_writer(c, VSM_TOPIC_CONFIG);
      if (!c->network_dropped)
        c->network_dropped = !c->hop || coord_drop_handshake_writer(c, VSM_TOPIC_NETWORK);
    }
    if (lost_or_orphaned(c) != VSM_OK)
      return VSM_ELOST;
    if ((rc = take_signal(c)) != VSM_OK)
      return rc;
    const double now = vsm_cli_now();
    if (now - c->t_status >= 0.2)
      coord_publish_status(c, 1, now);
    if (now - c->t_progress >= 0.2)
      coord_show_progress(c, now, 0);
    if (progressed) {
      last_progress = now;
      continue;
    }
    /* paced: a step not yet due is not a stall */
    const int waiting_for_clock = c->next_tick <= coord_last_step(c) && c->next_tick > pace &&
                                  c->next_rec == c->next_tick;
    if (waiting_for_clock)
      last_progress = now;
    if (now - last_progress > c->o->step_timeout) {
      coord_missing_nodes(c, 3, miss, sizeof miss);
      snprintf(c->lost_msg, sizeof c->lost_msg,
               "step %lld did not complete within the step timeout (%.1f s): no state from node(s) %s",
               c->next_rec, c->o->step_timeout, miss);
      blame_stall(c, now);
      return VSM_ETIMEOUT;
    }
    if (vsm_bus_wait(c->bus, wait_slice(c, now)) < 0)
      return VSM_EDDS;
  }
}
