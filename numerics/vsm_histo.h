/* vsm_histo: a fixed-memory log-binned histogram (bins 2% wide from 100 ns to ~40 s) for the
 * observed message latencies: median and p99 of any number of samples in 8 KB. */
#ifndef VSM_HISTO_H
#define VSM_HISTO_H

#define VSM_HISTO_BINS 1000

typedef struct {
  unsigned long long count;
  unsigned long long bin[VSM_HISTO_BINS];
} vsm_histo;

void vsm_histo_add(vsm_histo *h, double x);
/* The same in two parts, for one x added to many histograms: its bin, once, then each add. */
int vsm_histo_bin(double x);
void vsm_histo_add_bin(vsm_histo *h, int b);
/* q-quantile (0..1) as the geometric centre of its bin; NAN when empty. */
double vsm_histo_quantile(const vsm_histo *h, double q);

#endif
