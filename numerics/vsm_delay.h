/* vsm_delay: which of a neighbour's published samples a receiver uses at each step, under a
 * communication delay with jitter and loss, in simulated time and fully deterministic.
 *
 * A link carries the sender's per-step samples (its four RK4 stage angles of step m). Sample m
 * is delayed by d + round(U * jitter / dt) steps, U uniform in [0, 1), and lost with
 * probability `loss`; both draws are a hash of (seed, sender id, receiver id, m), so they need
 * no state, are identical in every process, and the same seed gives the same run. At step n
 * the receiver uses the newest sample that has arrived (m + delay(m) <= n, not lost), and never
 * goes back to an older one; before any sample has arrived it uses the pre-t=0 history (the
 * initial equilibrium). With d = 0, no jitter and no loss this is sample n: the exact coupling.
 * Because a sample of step m carries all four stage angles of that step, a delay of d steps
 * evaluates the neighbour's angle at t - d*dt at every RK4 stage: the delayed scheme stays
 * fourth-order consistent (method of steps). */
#ifndef VSM_DELAY_H
#define VSM_DELAY_H

#include <stdint.h>

typedef struct {
  uint64_t seed;
  uint32_t from, to; /* sender and receiver node ids (the hash inputs) */
  long d;            /* base delay, steps */
  double jitter_steps; /* jitter / dt */
  double loss;       /* probability in [0, 1) */
  long dmax;         /* largest delay a sample can have, steps */
  long last;         /* newest sample in use, -1 = none yet (pre-t=0 history) */
} vsm_link;

void vsm_link_init(vsm_link *l, uint64_t seed, uint32_t from, uint32_t to, long d_steps,
                   double jitter, double dt, double loss);
/* Delay of sample m in steps (a pure function of the link parameters and m). */
long vsm_link_sample_delay(const vsm_link *l, long m);
/* Whether sample m is lost (pure). */
int vsm_link_sample_lost(const vsm_link *l, long m);
/* The sample in use at step n; call once per step with n = 0, 1, 2, ... Returns -1 while no
 * sample has arrived yet. */
long vsm_link_advance(vsm_link *l, long n);

/* Uniform double in [0, 1) from a hash of the inputs (splitmix64 mixing). */
double vsm_hash_uniform(uint64_t seed, uint32_t a, uint32_t b, uint64_t m, uint32_t stream);

#endif
