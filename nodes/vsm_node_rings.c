/* vsm_node_rings: the samples a node holds. Buffers are rings indexed by step: a neighbour's
 * samples are kept from the oldest one a delayed link can still select (n - dmax) to the newest
 * it can have sent (the coordinator's tick window ahead); ticks back to n - ref_delay; in the
 * one-round exchange each member's States for this step and the next. The handlers here run in
 * whichever thread takes the samples (the lock is held); the predicates say whether the data a
 * phase needs is complete, and which neighbours are missing. */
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

static void on_state_hop(node_ctx *c, const vsm_State *m, int alive, int lat_bin);

/* Buffers are rings indexed by step. A neighbour's samples are kept from the oldest one a
 * delayed link can still select (n - dmax) to the newest it can have sent: it is never more
 * than the coordinator's tick window ahead of us. Ticks are kept back to n - ref_delay. */
long node_ring_size(long need) {
  long r = 16;
  while (r < need)
    r *= 2;
  return r;
}

/* The neighbour with this id, or NULL. A Bundle's samples come in the plan's order, which is
 * also the order of the neighbours: the one after the last found is tried first, so a Bundle
 * of a dense run costs O(k), not O(k^2); otherwise a linear scan (degrees are small). */
static nb_t *find_nb(node_ctx *c, uint32_t id) {
  if (c->nb_next < c->k && c->nb[c->nb_next].id == id)
    return &c->nb[c->nb_next++];
  for (size_t j = 0; j < c->k; j++)
    if (c->nb[j].id == id) {
      c->nb_next = j + 1;
      return &c->nb[j];
    }
  return NULL;
}

void node_on_tick(void *ctx, const void *sample, int alive, double latency) {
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
  c->ticked = 1; /* a grant of our run (check_coordinator) */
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

/* One sample of neighbour nb measured (its latency's histogram bin): into its link's
 * histogram, or through the relay into the Bundles' one (vsm_node_ctx.h). */
static void node_count_latency(node_ctx *c, nb_t *nb, int lat_bin) {
  nb->n_lat++;
  if (!c->bundle_lat)
    vsm_histo_add_bin(&nb->lat, lat_bin);
  else if (nb == c->nb)
    vsm_histo_add_bin(c->bundle_lat, lat_bin);
}

static nb_slot *slot_for(node_ctx *c, uint32_t node, uint32_t run, long long step, int *lost,
                         int alive, int lat_bin) {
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
  node_count_latency(c, nb, lat_bin);
  nb_slot *s = &nb->ring[step & (c->nb_ring - 1)];
  if (s->step != step) {
    s->step = step;
    s->have_state = s->have_stage = 0;
    s->parts = 0;
  }
  return s;
}

/* A neighbour's State (or a member's, one-round), its latency as a histogram bin. */
static void state_in(node_ctx *c, const vsm_State *m, int alive, int lat_bin) {
  if (c->hop) {
    on_state_hop(c, m, alive, lat_bin);
    return;
  }
  int lost = 0;
  nb_slot *s = slot_for(c, m->node, m->run, m->step, &lost, alive, lat_bin);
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

member_t *node_find_member(node_ctx *c, uint32_t id) {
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

void node_on_state(void *ctx, const void *sample, int alive, double latency) {
  state_in(ctx, sample, alive, vsm_histo_bin(latency));
}

static void on_state_hop(node_ctx *c, const vsm_State *m, int alive, int lat_bin) {
  member_t *mb = node_find_member(c, m->node);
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
    node_count_latency(c, nb, lat_bin);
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

static void stage_in(node_ctx *c, const vsm_Stage *m, int alive, int lat_bin) {
  int lost = 0;
  nb_slot *s = slot_for(c, m->node, m->run, m->step, &lost, alive, lat_bin);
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

void node_on_stage(void *ctx, const void *sample, int alive, double latency) {
  stage_in(ctx, sample, alive, vsm_histo_bin(latency));
}

int node_tick_ready(node_ctx *c) {
  return c->ticks[c->cur & (c->tick_ring - 1)].step == c->cur;
}

/* The slot holding the sample neighbour j's link selected this step, or NULL for the
 * pre-t=0 history. */
const nb_slot *node_src_slot(const node_ctx *c, size_t j) {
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
  const nb_slot *sl = node_src_slot(c, j);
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
int node_stage_ready(node_ctx *c, int s) {
  for (size_t j = 0; j < c->k; j++)
    if (!have(c, j, s))
      return 0;
  return 1;
}

int node_states_ready(node_ctx *c) { return c->hop ? hop_ready(c) : node_stage_ready(c, 0); }

/* Neighbours whose data of stage s (0..3) for the current step is missing, for the timeout
 * message. */
void node_missing_list(node_ctx *c, int s, char *buf, size_t len) {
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

/* A relay's Bundle: the samples it carries, each as if it had come on its own (the same
 * windows, checks and rings), so a relayed run computes with the very same doubles. */
void node_on_bundle(void *ctx, const void *sample, int alive, double latency) {
  node_ctx *c = ctx;
  const vsm_Bundle *b = sample;
  if (!alive) {
    c->relay_lost = 1;
    return;
  }
  if (b->run != c->run) {
    c->dropped++;
    return;
  }
  const int bin = vsm_histo_bin(latency); /* one latency for all its samples */
  for (size_t k = 0; k < vsm_codec_bundle_n_states(b); k++)
    state_in(c, vsm_codec_bundle_state(b, k), 1, bin);
  for (size_t k = 0; k < vsm_codec_bundle_n_stages(b); k++)
    stage_in(c, vsm_codec_bundle_stage(b, k), 1, bin);
  for (size_t k = 0; k < vsm_codec_bundle_n_angles(b); k++) {
    vsm_State st;
    vsm_Stage sg;
    vsm_codec_bundle_angle(b, k, &st, &sg);
    state_in(c, &st, 1, bin);
    stage_in(c, &sg, 1, bin);
  }
}
