/* vsm_node_lockstep: one node's step as a state machine driven by arriving data, and the RK4
 * stage order of each exchange (the rules on plain arrays are numerics/vsm_exchange).
 *
 * Each step n goes through three phases: TICK (the coordinator's grant of step n: apply its
 * power increments, keep the row, publish State n), STATES (the neighbours' samples for round
 * A: compute it, publish Stage n) and STAGES (round B's samples: finish the step). node_advance()
 * takes every phase whose data is there, so it runs as far as the data allows. It runs where
 * the data arrives: by default in Cyclone's receive thread (a listener), which saves the
 * hand-off to the main thread at every message; with VSM_NODE_DRIVE=waitset in the main
 * thread after a waitset wake-up (the design before, kept for comparison and as a fallback
 * when a long delay would let the unacknowledged data approach the writer history's limit).
 * The main thread only watches (vsm_node_supervise.c). */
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

/* The coupling sum at RK4 stage `stage` from each neighbour's angle of that stage: the sample
 * its link selected this step, an older one held, or the pre-t=0 history. */
static double coupling(node_ctx *c, double theta_i, int stage) {
  for (size_t j = 0; j < c->k; j++) {
    const nb_slot *s = node_src_slot(c, j);
    if (!s)
      c->abuf[j] = c->nb[j].theta0;
    else if (c->nb[j].src != c->cur)
      c->abuf[j] = c->nb[j].held[vsm_exchange_stage_used(c->exchange, stage)];
    else
      c->abuf[j] = vsm_exchange_angle(c->exchange, &s->m, c->dt, stage);
  }
  return vsm_coupling_sum_phi(theta_i, c->k, c->Kbuf, c->phibuf, c->abuf);
}

const char *node_phase_what(const node_ctx *c, char *buf, size_t len) {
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
  if ((c->n_report == REPORT_BLOCK || c->cur == c->steps) && (rc = node_flush_report(c)) != VSM_OK) {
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
int node_staged(const node_ctx *c) { return vsm_exchange_staged(c->exchange); }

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
      int rc = node_lockstep_write(c, VSM_TOPIC_STAGE, &sg);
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

void node_advance(node_ctx *c) {
  int rc;
  while (!c->failed && !c->pending) {
    switch (c->phase) {
    case PH_TICK: {
      if (!node_tick_ready(c)) {
        /* the coordinator grants the next block once it has our rows: send them now */
        if (c->n_report && (rc = node_flush_report(c)) != VSM_OK)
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
      if ((rc = node_lockstep_write(c, VSM_TOPIC_STATE, &st)) != VSM_OK) {
        fail_step(c, "state", rc);
        return;
      }
      c->phase = PH_STATES;
      c->progress++;
      break;
    }
    case PH_STATES: {
      if (!node_states_ready(c))
        return;
      if (c->hop) {
        hop_step(c);
        c->cur++;
        c->phase = PH_TICK;
        c->progress += 2;
        break;
      }
      if (node_staged(c)) {
        staged_stage(c);
        break;
      }
      vsm_rk4_angles12(c->y.theta, c->y.omega, c->dt, &c->mine);
      const double S1 = coupling(c, c->mine.a[0], 0), S2 = coupling(c, c->mine.a[1], 1);
      vsm_rk4_round_a(&c->p, &c->y, c->P, S1, S2, c->wref, c->dt, &c->w, &c->mine);
      c->phase = PH_STAGES;
      c->progress++;
      if (!c->zoh && !c->relay_stages) { /* (through the relay the relay computes these) */
        vsm_Stage sg = {c->run, c->o->id, c->cur, c->mine.a[2], c->mine.a[3], 0};
        if ((rc = node_lockstep_write(c, VSM_TOPIC_STAGE, &sg)) != VSM_OK) {
          fail_step(c, "stage angles", rc);
          return;
        }
      }
      break;
    }
    case PH_STAGES: {
      if (!node_stage_ready(c, node_staged(c) ? c->stage : 2))
        return;
      if (node_staged(c)) {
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
  int rc = t == VSM_TOPIC_TICK     ? vsm_bus_take(c->bus, t, node_on_tick, c)
           : t == VSM_TOPIC_STATE  ? vsm_bus_take(c->bus, t, node_on_state, c)
           : t == VSM_TOPIC_BUNDLE ? vsm_bus_take(c->bus, t, node_on_bundle, c)
                                   : vsm_bus_take(c->bus, t, node_on_stage, c);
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
    node_advance(c);
  if (c->phase != before || c->pending || c->ended || c->aborted || c->coord_lost || c->failed ||
      c->relay_lost)
    pthread_cond_signal(&c->cv); /* the main thread watches, it does not compute */
  pthread_mutex_unlock(&c->mu);
}

void node_on_tick_data(void *arg) { on_data(arg, VSM_TOPIC_TICK); }

void node_on_state_data(void *arg) { on_data(arg, VSM_TOPIC_STATE); }

void node_on_stage_data(void *arg) { on_data(arg, VSM_TOPIC_STAGE); }

void node_on_bundle_data(void *arg) { on_data(arg, VSM_TOPIC_BUNDLE); }

/* Whether the lockstep may run in the receive thread: the unacknowledged data a writer can
 * hold (the coordinator's window plus the longest look-ahead a delay allows, in States, Stages
 * and Reports) stays far below the history's ceiling (VSM_BUS_WHC_BYTES). A write there never
 * blocks in any case: it is a try-write, and one the history refuses (a writer's real limit
 * is its initial one, 30 kB: vsm_bus.h) goes to the main thread (vsm_node_writes.c). */
int node_listener_safe(const node_ctx *c) {
  const double steps_ahead = (double)(VSM_TICK_WINDOW + 2 * VSM_TICK_BATCH + c->dmax_in + 8);
  const double per_step = 256.0; /* bytes per State or Stage sample, with RTPS overhead, rounded up */
  return steps_ahead * per_step * 4 < (double)VSM_BUS_WHC_BYTES;
}
