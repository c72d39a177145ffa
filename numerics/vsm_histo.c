/* vsm_histo: log-binned histogram; see vsm_histo.h. */
#include "vsm_histo.h"

#include <math.h>

#define LO 1e-7
#define RATIO 1.02

int vsm_histo_bin(double x) {
  long b = 0;
  if (x > LO)
    b = (long)(log(x / LO) / log(RATIO));
  return b >= VSM_HISTO_BINS ? VSM_HISTO_BINS - 1 : (int)b;
}

void vsm_histo_add_bin(vsm_histo *h, int b) {
  h->bin[b]++;
  h->count++;
}

void vsm_histo_add(vsm_histo *h, double x) { vsm_histo_add_bin(h, vsm_histo_bin(x)); }

double vsm_histo_quantile(const vsm_histo *h, double q) {
  if (h->count == 0)
    return NAN;
  unsigned long long target = (unsigned long long)ceil(q * (double)h->count), acc = 0;
  if (target == 0)
    target = 1;
  for (int b = 0; b < VSM_HISTO_BINS; b++) {
    acc += h->bin[b];
    if (acc >= target)
      return LO * pow(RATIO, b + 0.5);
  }
  return LO * pow(RATIO, VSM_HISTO_BINS);
}
