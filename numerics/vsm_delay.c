/* vsm_delay: deterministic delay, jitter and loss of link samples; see vsm_delay.h. */
#include "vsm_delay.h"

#include <math.h>

static uint64_t mix(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double vsm_hash_uniform(uint64_t seed, uint32_t a, uint32_t b, uint64_t m, uint32_t stream) {
  uint64_t h = mix(seed);
  h = mix(h ^ (((uint64_t)a << 32) | b));
  h = mix(h ^ m);
  h = mix(h ^ stream);
  return (double)(h >> 11) * 0x1.0p-53;
}

void vsm_link_init(vsm_link *l, uint64_t seed, uint32_t from, uint32_t to, long d_steps,
                   double jitter, double dt, double loss) {
  l->seed = seed;
  l->from = from;
  l->to = to;
  l->d = d_steps;
  l->jitter_steps = jitter > 0.0 ? jitter / dt : 0.0;
  l->loss = loss;
  l->dmax = d_steps + (long)ceil(l->jitter_steps);
  l->last = -1;
}

long vsm_link_sample_delay(const vsm_link *l, long m) {
  if (l->jitter_steps == 0.0)
    return l->d;
  double u = vsm_hash_uniform(l->seed, l->from, l->to, (uint64_t)m, 0);
  return l->d + lround(u * l->jitter_steps);
}

int vsm_link_sample_lost(const vsm_link *l, long m) {
  if (l->loss <= 0.0)
    return 0;
  return vsm_hash_uniform(l->seed, l->from, l->to, (uint64_t)m, 1) < l->loss;
}

long vsm_link_advance(vsm_link *l, long n) {
  /* Samples older than n - dmax have all arrived or been lost already; only the window
   * [n - dmax, n - d] can hold a newer arrival. Newest first. */
  long lo = n - l->dmax;
  if (lo <= l->last)
    lo = l->last + 1;
  for (long m = n - l->d; m >= lo && m >= 0; m--) {
    if (!vsm_link_sample_lost(l, m) && m + vsm_link_sample_delay(l, m) <= n) {
      l->last = m;
      break;
    }
  }
  return l->last;
}
