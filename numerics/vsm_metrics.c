/* vsm_metrics: streaming transient metrics; definitions in vsm_metrics.h. */
#include "vsm_metrics.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_status.h"

static int grow(void **p, size_t *cap, size_t need, size_t elem) {
  if (need <= *cap)
    return 0;
  size_t nc = *cap ? *cap * 2 : 64;
  while (nc < need)
    nc *= 2;
  void *q = realloc(*p, nc * elem);
  if (!q)
    return -1;
  *p = q;
  *cap = nc;
  return 0;
}

int vsm_metrics_init(vsm_metrics *m, size_t n, double t0) {
  memset(m, 0, sizeof *m);
  m->n = n;
  m->t0 = t0;
  m->t_peak = NAN;
  m->node_peak = calloc(n, sizeof *m->node_peak);
  m->lobes = calloc(n, sizeof *m->lobes);
  m->n_lobes = calloc(n, sizeof *m->n_lobes);
  m->cap_lobes = calloc(n, sizeof *m->cap_lobes);
  if (!m->node_peak || !m->lobes || !m->n_lobes || !m->cap_lobes) {
    vsm_metrics_free(m);
    return VSM_ENOMEM;
  }
  return VSM_OK;
}

int vsm_metrics_push(vsm_metrics *m, double t, const double *omega, const double *theta_rel) {
  for (size_t i = 0; i < m->n; i++)
    m->max_theta_rel = fmax(m->max_theta_rel, fabs(theta_rel[i]));
  m->t_last = t;
  if (t < m->t0)
    return VSM_OK;
  double mx = 0.0;
  for (size_t i = 0; i < m->n; i++) {
    double a = fabs(omega[i]);
    mx = fmax(mx, a);
    m->node_peak[i] = fmax(m->node_peak[i], a);
    int s = omega[i] > 0.0 ? 1 : (omega[i] < 0.0 ? -1 : 0);
    if (s == 0)
      continue;
    size_t nl = m->n_lobes[i];
    /* A closed lobe below the noise floor is noise around zero in the steady state: drop it,
     * so it costs no memory. */
    if (nl > 0 && m->lobes[i][nl - 1].sign != s && m->lobes[i][nl - 1].amp <= VSM_LOBE_FLOOR)
      nl = --m->n_lobes[i];
    if (nl > 0 && m->lobes[i][nl - 1].sign == s) {
      if (a > m->lobes[i][nl - 1].amp) {
        m->lobes[i][nl - 1].amp = a;
        m->lobes[i][nl - 1].t = t;
      }
    } else {
      if (grow((void **)&m->lobes[i], &m->cap_lobes[i], nl + 1, sizeof(vsm_metrics_lobe)))
        return VSM_ENOMEM;
      m->lobes[i][nl].sign = s;
      m->lobes[i][nl].amp = a;
      m->lobes[i][nl].t = t;
      m->n_lobes[i] = nl + 1;
    }
  }
  if (isnan(m->t_peak) || mx > m->peak) {
    m->peak = mx;
    m->t_peak = t;
  }
  while (m->n_suffix > 0 && m->suffix[m->n_suffix - 1].v <= mx)
    m->n_suffix--;
  if (grow((void **)&m->suffix, &m->cap_suffix, m->n_suffix + 1, sizeof(vsm_metrics_point)))
    return VSM_ENOMEM;
  m->suffix[m->n_suffix].t = t;
  m->suffix[m->n_suffix].v = mx;
  m->n_suffix++;
  return VSM_OK;
}

void vsm_metrics_result_get(const vsm_metrics *m, vsm_metrics_result *r) {
  r->growth_rate = NAN;
  for (size_t i = 0; i < m->n; i++) {
    double g = vsm_metrics_growth_rate(m, i);
    if (!isnan(g) && (isnan(r->growth_rate) || g > r->growth_rate))
      r->growth_rate = g;
  }
  r->peak_abs_omega = m->peak;
  r->t_peak = m->t_peak;
  r->max_abs_theta_rel = m->max_theta_rel;
  double thr = VSM_SETTLING_BAND * m->peak;
  /* suffix values decrease with index; find the last entry still >= thr */
  double t_last_in = NAN;
  for (size_t k = 0; k < m->n_suffix; k++) {
    if (m->suffix[k].v >= thr && m->peak > 0.0)
      t_last_in = m->suffix[k].t;
    else
      break;
  }
  if (m->peak == 0.0 || m->n_suffix == 0) {
    r->settled = true;
    r->settling_time = 0.0;
  } else if (t_last_in == m->t_last) {
    r->settled = false;
    r->settling_time = NAN;
  } else {
    r->settled = true;
    r->settling_time = t_last_in - m->t0;
  }
}

unsigned vsm_metrics_zero_crossings(const vsm_metrics *m, size_t i) {
  double band = VSM_SETTLING_BAND * m->peak;
  unsigned count = 0;
  int last = 0;
  for (size_t k = 0; k < m->n_lobes[i]; k++) {
    const vsm_metrics_lobe *l = &m->lobes[i][k];
    if (l->amp <= band)
      continue;
    if (last != 0 && l->sign != last)
      count++;
    last = l->sign;
  }
  return count;
}

double vsm_metrics_node_peak(const vsm_metrics *m, size_t i) { return m->node_peak[i]; }

double vsm_metrics_growth_rate(const vsm_metrics *m, size_t i) {
  const double t_from = m->t0 + 0.5 * (m->t_last - m->t0);
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  size_t k = 0;
  /* the last lobe may still be open (its peak not reached): leave it out */
  for (size_t l = 0; l + 1 < m->n_lobes[i]; l++) {
    const vsm_metrics_lobe *lb = &m->lobes[i][l];
    if (lb->t < t_from || lb->amp <= VSM_LOBE_FLOOR)
      continue;
    const double x = lb->t, y = log(lb->amp);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
    k++;
  }
  if (k < 4)
    return NAN;
  const double den = (double)k * sxx - sx * sx;
  return den > 0 ? ((double)k * sxy - sx * sy) / den : NAN;
}

void vsm_metrics_free(vsm_metrics *m) {
  if (m->lobes)
    for (size_t i = 0; i < m->n; i++)
      free(m->lobes[i]);
  free(m->lobes);
  free(m->n_lobes);
  free(m->cap_lobes);
  free(m->node_peak);
  free(m->suffix);
  memset(m, 0, sizeof *m);
}

int vsm_metrics_settling_final(size_t n_rows, const double *t, const size_t *node,
                               const double *omega, size_t n_nodes, double t0,
                               vsm_settling_final *r) {
  if (n_rows == 0 || n_nodes == 0)
    return VSM_EINVAL;
  double *fin = malloc(n_nodes * sizeof *fin);
  if (!fin)
    return VSM_ENOMEM;
  for (size_t k = 0; k < n_rows; k++) {
    if (node[k] >= n_nodes) {
      free(fin);
      return VSM_EINVAL;
    }
    fin[node[k]] = omega[k];
  }
  double pk = 0.0;
  for (size_t k = 0; k < n_rows; k++)
    if (t[k] >= t0)
      pk = fmax(pk, fabs(omega[k] - fin[node[k]]));
  double last = t0;
  for (size_t k = 0; k < n_rows; k++)
    if (t[k] >= t0 && fabs(omega[k] - fin[node[k]]) > VSM_SETTLING_BAND * pk)
      last = t[k];
  free(fin);
  r->peak = pk;
  r->still = pk <= VSM_STILL_OMEGA;
  r->settled = last < t[n_rows - 1];
  r->seconds = last - t0;
  return VSM_OK;
}

bool vsm_metrics_time_within(size_t n_rows, const double *t, const double *w, double t0,
                             double target, double frac, double *seconds) {
  bool in = false;
  double since = 0.0;
  for (size_t k = 0; k < n_rows; k++) {
    if (!(t[k] >= t0))
      continue;
    if (fabs(w[k] - target) > frac * fabs(target))
      in = false;
    else if (!in) {
      in = true;
      since = t[k];
    }
  }
  if (in)
    *seconds = since - t0;
  return in;
}
