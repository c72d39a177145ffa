/* vsm_analysis: linearisation, modes, delayed characteristic roots and the critical coupling
 * delay; see vsm_analysis.h for the model and the method. */
#include "vsm_analysis.h"

#include <gsl/gsl_complex.h>
#include <gsl/gsl_complex_math.h>
#include <gsl/gsl_eigen.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_matrix.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_law.h"
#include "vsm_status.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define ZERO_ROOT_REL 1e-8   /* |lambda| < this * max(1, ||A||_inf): the rotational zero mode */
#define NEWTON_MAX_IT 50
#define NEWTON_STEP_TOL 1e-14 /* relative step at which Newton stops */
#define NEWTON_ACCEPT 1e-6    /* a polished root may move at most this * (1 + |s|) */

vsm_mode vsm_mode_of(double re, double im) {
  vsm_mode m;
  double mag = hypot(re, im);
  m.re = re;
  m.im = im;
  m.damping = mag > 0.0 ? -re / mag : NAN;
  m.freq_hz = fabs(im) / (2.0 * M_PI);
  return m;
}

/* A node the analysis can take: a known law and controller. */
static int node_ok(const vsm_node_params *q) {
  return (unsigned)q->law < VSM_N_LAWS &&
         (q->ctrl == VSM_CTRL_NONE || q->ctrl == VSM_CTRL_PI_WASHOUT);
}

size_t vsm_analysis_states(size_t n, const vsm_node_params *p, vsm_analysis_state *out) {
  if (n == 0 || !p)
    return 0;
  for (size_t i = 0; i < n; i++)
    if (!node_ok(&p[i]))
      return 0;
  size_t c = 0;
  for (int k = 0; k < VSM_N_X; k++) /* in blocks of one component, each in node order */
    for (size_t i = 0; i < n; i++)
      if (vsm_law_states(&p[i]) & VSM_X_BIT(k)) {
        if (out)
          out[c] = (vsm_analysis_state){i, k};
        c++;
      }
  return c;
}

size_t vsm_analysis_dim(size_t n, const vsm_node_params *p) {
  return vsm_analysis_states(n, p, NULL);
}

int vsm_analysis_linearise(size_t n, const vsm_node_params *p, const double *K,
                           const double *theta, double *A0, double *A1) {
  return vsm_analysis_linearise_phi(n, p, K, NULL, theta, A0, A1);
}

/* Every key of the node's law (finite, > 0 or >= 0 as the law says) and, under the PI, its
 * gains and washout. */
static int params_ok(const vsm_node_params *q) {
  for (const vsm_law_param *k = vsm_law_get(q->law)->params; k->key; k++) {
    double v = *(const double *)((const char *)q + k->offset);
    if (!isfinite(v) || (k->strict ? !(v > 0.0) : v < 0.0))
      return 0;
  }
  if (q->ctrl == VSM_CTRL_PI_WASHOUT &&
      (!isfinite(q->Kp) || q->Kp < 0.0 || !isfinite(q->Ki) || q->Ki < 0.0 ||
       !isfinite(q->tau) || !(q->tau > 0.0)))
    return 0;
  return 1;
}

/* Node i's rows of A (A0 or A1) from its tangent d at column c. */
static void put_rows(size_t dim, const size_t *idx, size_t i, vsm_node_state *d, size_t c,
                     double *A) {
  for (int r = 0; r < VSM_N_X; r++)
    if (idx[i * VSM_N_X + r] != SIZE_MAX)
      A[idx[i * VSM_N_X + r] * dim + c] = *vsm_law_component(d, r);
}

int vsm_analysis_linearise_phi(size_t n, const vsm_node_params *p, const double *K,
                               const double *phi, const double *theta, double *A0, double *A1) {
  size_t dim = vsm_analysis_dim(n, p);
  if (dim == 0 || !K || !theta || !A0 || !A1)
    return VSM_EINVAL;
  for (size_t i = 0; i < n; i++) {
    if (!isfinite(theta[i]) || !params_ok(&p[i]))
      return VSM_EINVAL;
    for (size_t j = 0; j < n; j++) {
      double k = K[i * n + j];
      if (!isfinite(k) || k != K[j * n + i] || (i == j && k != 0.0))
        return VSM_EINVAL;
      if (phi && (!isfinite(phi[i * n + j]) || phi[i * n + j] != phi[j * n + i]))
        return VSM_EINVAL;
    }
  }
  vsm_analysis_state *st = malloc(dim * sizeof *st);
  size_t *idx = malloc(n * VSM_N_X * sizeof *idx); /* node, component -> state index */
  if (!st || !idx) {
    free(st);
    free(idx);
    return VSM_ENOMEM;
  }
  vsm_analysis_states(n, p, st);
  for (size_t k = 0; k < n * VSM_N_X; k++)
    idx[k] = SIZE_MAX;
  for (size_t c = 0; c < dim; c++)
    idx[st[c].node * VSM_N_X + (size_t)st[c].kind] = c;
  memset(A0, 0, dim * dim * sizeof *A0);
  memset(A1, 0, dim * dim * sizeof *A1);
  /* Node i's rates depend on the network only through S_i: dS_i = sum_j Kc_ij (dtheta_i -
   * dtheta_j(t - tau_c)). Column by column, the tangent of its rates (vsm_law_tangent). */
  const vsm_node_state zero = {0.0, 0.0, 0.0, 0.0};
  vsm_node_state dy, d;
  for (size_t i = 0; i < n; i++) {
    const vsm_node_params *q = &p[i];
    double ksum = 0.0;
    for (size_t j = 0; j < n; j++) {
      if (j == i || K[i * n + j] == 0.0)
        continue;
      double kc = K[i * n + j] * cos(theta[i] - theta[j] - (phi ? phi[i * n + j] : 0.0));
      ksum += kc;
      vsm_law_tangent(q, &zero, -kc, 0.0, &d); /* neighbour angle, delayed */
      put_rows(dim, idx, i, &d, idx[j * VSM_N_X + VSM_X_THETA], A1);
    }
    vsm_law_tangent(q, &zero, ksum, 0.0, &d); /* own angle, undelayed */
    put_rows(dim, idx, i, &d, idx[i * VSM_N_X + VSM_X_THETA], A0);
    for (int k = VSM_X_THETA + 1; k < VSM_N_X; k++) { /* its other states */
      size_t c = idx[i * VSM_N_X + k];
      if (c == SIZE_MAX)
        continue;
      dy = zero;
      *vsm_law_component(&dy, k) = 1.0;
      vsm_law_tangent(q, &dy, 0.0, 0.0, &d);
      put_rows(dim, idx, i, &d, c, A0);
    }
  }
  free(idx);
  free(st);
  return VSM_OK;
}

/* ---- eigenvalues ---------------------------------------------------------------------- */

typedef struct {
  double re, im;
  size_t k;
} eig_item;

static int eig_cmp(const void *a, const void *b) {
  const eig_item *x = a, *y = b;
  if (x->re != y->re)
    return x->re > y->re ? -1 : 1;
  if (x->im != y->im)
    return x->im > y->im ? -1 : 1;
  return x->k < y->k ? -1 : (x->k > y->k);
}

static double norm_inf(size_t dim, const double *A) {
  double m = 0.0;
  for (size_t i = 0; i < dim; i++) {
    double s = 0.0;
    for (size_t j = 0; j < dim; j++)
      s += fabs(A[i * dim + j]);
    if (s > m)
      m = s;
  }
  return m;
}

/* GSL's eigenvalues into items[] (keeping their index), sorted; VSM_ENOCONV if one is not
 * finite. */
static int collect(const gsl_vector_complex *ev, eig_item *items) {
  const size_t m = ev->size;
  for (size_t k = 0; k < m; k++) {
    gsl_complex z = gsl_vector_complex_get(ev, k);
    items[k].re = GSL_REAL(z);
    items[k].im = GSL_IMAG(z);
    items[k].k = k;
    if (!isfinite(items[k].re) || !isfinite(items[k].im))
      return VSM_ENOCONV;
  }
  qsort(items, m, sizeof *items, eig_cmp);
  return VSM_OK;
}

/* Eigenvalues of the m x m matrix in G (destroyed) into items[m], sorted. */
static int eig_values(gsl_matrix *G, eig_item *items) {
  size_t m = G->size1;
  gsl_vector_complex *ev = gsl_vector_complex_alloc(m);
  gsl_eigen_nonsymm_workspace *w = gsl_eigen_nonsymm_alloc(m);
  int rc = VSM_ENOMEM;
  if (ev && w) {
    gsl_eigen_nonsymm_params(0, 1, w);
    rc = gsl_eigen_nonsymm(G, ev, w) == 0 ? VSM_OK : VSM_ENOCONV;
    if (rc == VSM_OK)
      rc = collect(ev, items);
  }
  if (w)
    gsl_eigen_nonsymm_free(w);
  if (ev)
    gsl_vector_complex_free(ev);
  return rc;
}

int vsm_analysis_eig(size_t dim, const double *A, double *re, double *im, double *vr,
                     double *vi) {
  if (dim == 0 || !A || !re || !im || (!vr) != (!vi))
    return VSM_EINVAL;
  for (size_t k = 0; k < dim * dim; k++)
    if (!isfinite(A[k]))
      return VSM_EINVAL;
  gsl_matrix *G = gsl_matrix_alloc(dim, dim);
  eig_item *items = malloc(dim * sizeof *items);
  gsl_vector_complex *ev = NULL;
  gsl_matrix_complex *evec = NULL;
  gsl_eigen_nonsymmv_workspace *w = NULL;
  int rc = VSM_ENOMEM;
  if (!G || !items)
    goto out;
  memcpy(G->data, A, dim * dim * sizeof *A); /* fresh gsl_matrix: tda == dim */
  if (!vr) {
    rc = eig_values(G, items);
  } else {
    ev = gsl_vector_complex_alloc(dim);
    evec = gsl_matrix_complex_alloc(dim, dim);
    w = gsl_eigen_nonsymmv_alloc(dim);
    if (!ev || !evec || !w)
      goto out;
    gsl_eigen_nonsymmv_params(1, w);
    rc = gsl_eigen_nonsymmv(G, ev, evec, w) == 0 ? VSM_OK : VSM_ENOCONV;
    if (rc == VSM_OK)
      rc = collect(ev, items);
  }
  if (rc != VSM_OK)
    goto out;
  for (size_t c = 0; c < dim; c++) {
    re[c] = items[c].re;
    im[c] = items[c].im;
    if (vr)
      for (size_t r = 0; r < dim; r++) {
        gsl_complex z = gsl_matrix_complex_get(evec, r, items[c].k);
        vr[r * dim + c] = GSL_REAL(z);
        vi[r * dim + c] = GSL_IMAG(z);
      }
  }
out:
  if (w)
    gsl_eigen_nonsymmv_free(w);
  if (evec)
    gsl_matrix_complex_free(evec);
  if (ev)
    gsl_vector_complex_free(ev);
  free(items);
  if (G)
    gsl_matrix_free(G);
  return rc;
}

/* Index of the eigenvalue closest to 0 if it is a rotational zero mode, else -1. */
static long zero_index(size_t m, const double *re, const double *im, double scale) {
  long best = -1;
  double bmag = INFINITY;
  for (size_t k = 0; k < m; k++) {
    double mag = hypot(re[k], im[k]);
    if (mag < bmag) {
      bmag = mag;
      best = (long)k;
    }
  }
  return bmag < ZERO_ROOT_REL * fmax(1.0, scale) ? best : -1;
}

size_t vsm_least_damped(const vsm_mode *modes, size_t count) {
  size_t best = 0;
  int osc = 0;
  for (size_t k = 0; k < count; k++) {
    if (!(modes[k].im > 0.0))
      continue;
    if (!osc || modes[k].damping < modes[best].damping) {
      best = k;
      osc = 1;
    }
  }
  if (osc)
    return best;
  for (size_t k = 1; k < count; k++)
    if (modes[k].re > modes[best].re)
      best = k;
  return best;
}

int vsm_analysis_modes(size_t dim, const double *A, vsm_mode *modes, size_t *count,
                       size_t *least) {
  if (dim == 0 || !A || !modes || !count)
    return VSM_EINVAL;
  double *re = malloc(2 * dim * sizeof *re);
  if (!re)
    return VSM_ENOMEM;
  double *im = re + dim;
  int rc = vsm_analysis_eig(dim, A, re, im, NULL, NULL);
  if (rc == VSM_OK) {
    long z = zero_index(dim, re, im, norm_inf(dim, A));
    size_t c = 0;
    for (size_t k = 0; k < dim; k++)
      if ((long)k != z)
        modes[c++] = vsm_mode_of(re[k], im[k]);
    *count = c;
    if (least)
      *least = vsm_least_damped(modes, c);
  }
  free(re);
  return rc;
}

int vsm_analysis_participation(size_t dim, const double *A, const vsm_mode *modes,
                               size_t count, double *pf) {
  if (dim == 0 || !A || (count > 0 && (!modes || !pf)) || count > dim)
    return VSM_EINVAL;
  double *buf = malloc((2 * dim + 2 * dim * dim) * sizeof *buf);
  char *used = calloc(dim, 1);
  gsl_matrix_complex *V = gsl_matrix_complex_alloc(dim, dim);
  gsl_matrix_complex *W = gsl_matrix_complex_alloc(dim, dim);
  gsl_permutation *perm = gsl_permutation_alloc(dim);
  int rc = VSM_ENOMEM;
  if (!buf || !used || !V || !W || !perm)
    goto out;
  double *re = buf, *im = buf + dim, *vr = buf + 2 * dim, *vi = vr + dim * dim;
  if ((rc = vsm_analysis_eig(dim, A, re, im, vr, vi)) != VSM_OK)
    goto out;
  for (size_t r = 0; r < dim; r++)
    for (size_t c = 0; c < dim; c++)
      gsl_matrix_complex_set(V, r, c, gsl_complex_rect(vr[r * dim + c], vi[r * dim + c]));
  int signum;
  gsl_linalg_complex_LU_decomp(V, perm, &signum);
  rc = VSM_ENOCONV; /* a defective A: no basis of eigenvectors */
  for (size_t k = 0; k < dim; k++)
    if (!(gsl_complex_abs(gsl_matrix_complex_get(V, k, k)) > 1e-14))
      goto out;
  if (gsl_linalg_complex_LU_invert(V, perm, W) != 0)
    goto out;
  /* V after LU is not needed again; its eigenvectors are still in vr, vi */
  for (size_t k = 0; k < count; k++) {
    size_t e = SIZE_MAX;
    double best = INFINITY;
    for (size_t c = 0; c < dim; c++) {
      double dist = hypot(re[c] - modes[k].re, im[c] - modes[k].im);
      if (!used[c] && dist < best)
        best = dist, e = c;
    }
    used[e] = 1;
    double sum = 0.0;
    for (size_t st = 0; st < dim; st++) {
      gsl_complex v = gsl_complex_rect(vr[st * dim + e], vi[st * dim + e]);
      double a = gsl_complex_abs(gsl_complex_mul(v, gsl_matrix_complex_get(W, e, st)));
      pf[k * dim + st] = a;
      sum += a;
    }
    if (!(sum > 0.0) || !isfinite(sum))
      goto out;
    for (size_t st = 0; st < dim; st++)
      pf[k * dim + st] /= sum;
  }
  rc = VSM_OK;
out:
  if (perm)
    gsl_permutation_free(perm);
  if (W)
    gsl_matrix_complex_free(W);
  if (V)
    gsl_matrix_complex_free(V);
  free(used);
  free(buf);
  return rc;
}

/* ---- delayed characteristic roots ----------------------------------------------------- */

/* Delta(s) = s I - A0 - A1 e^{-s tau} into D; Delta'(s) = I + tau A1 e^{-s tau} into Dp. */
static void char_matrix(size_t dim, const double *A0, const double *A1, double tau,
                        gsl_complex s, gsl_matrix_complex *D, gsl_matrix_complex *Dp) {
  gsl_complex e = gsl_complex_exp(gsl_complex_mul_real(s, -tau));
  for (size_t i = 0; i < dim; i++)
    for (size_t j = 0; j < dim; j++) {
      double a0 = A0[i * dim + j], a1 = A1[i * dim + j];
      gsl_complex d = gsl_complex_rect(-a0 - a1 * GSL_REAL(e), -a1 * GSL_IMAG(e));
      gsl_complex dp = gsl_complex_rect(tau * a1 * GSL_REAL(e), tau * a1 * GSL_IMAG(e));
      if (i == j) {
        d = gsl_complex_add(d, s);
        dp = gsl_complex_add_real(dp, 1.0);
      }
      gsl_matrix_complex_set(D, i, j, d);
      gsl_matrix_complex_set(Dp, i, j, dp);
    }
}

int vsm_dde_newton(size_t dim, const double *A0, const double *A1, double tau, double *re,
                   double *im, double *step) {
  if (dim == 0 || !A0 || !A1 || !re || !im || !isfinite(*re) || !isfinite(*im) ||
      !isfinite(tau) || tau < 0.0)
    return VSM_EINVAL;
  gsl_matrix_complex *D = gsl_matrix_complex_alloc(dim, dim);
  gsl_matrix_complex *Dp = gsl_matrix_complex_alloc(dim, dim);
  gsl_vector_complex *x = gsl_vector_complex_alloc(dim);
  gsl_permutation *perm = gsl_permutation_alloc(dim);
  int rc = VSM_ENOMEM;
  double last = INFINITY;
  if (!D || !Dp || !x || !perm)
    goto out;
  gsl_complex s = gsl_complex_rect(*re, *im);
  rc = VSM_ENOCONV;
  for (int it = 0; it < NEWTON_MAX_IT; it++) {
    char_matrix(dim, A0, A1, tau, s, D, Dp);
    double dnorm = 0.0;
    for (size_t k = 0; k < dim * dim; k++)
      dnorm = fmax(dnorm, hypot(D->data[2 * k], D->data[2 * k + 1]));
    int signum;
    gsl_linalg_complex_LU_decomp(D, perm, &signum);
    int singular = 0;
    for (size_t k = 0; k < dim; k++)
      if (gsl_complex_abs(gsl_matrix_complex_get(D, k, k)) <= 1e-300 * fmax(1.0, dnorm))
        singular = 1;
    if (singular) { /* Delta(s) exactly singular: s is a root */
      last = 0.0;
      rc = VSM_OK;
      break;
    }
    /* d/ds log det Delta = tr(Delta^{-1} Delta') */
    gsl_complex tr = gsl_complex_rect(0.0, 0.0);
    for (size_t c = 0; c < dim; c++) {
      gsl_vector_complex_view col = gsl_matrix_complex_column(Dp, c);
      if (gsl_linalg_complex_LU_solve(D, perm, &col.vector, x) != 0)
        goto out;
      tr = gsl_complex_add(tr, gsl_vector_complex_get(x, c));
    }
    if (!(gsl_complex_abs(tr) > 0.0) || !isfinite(gsl_complex_abs(tr)))
      goto out;
    gsl_complex ds = gsl_complex_negative(gsl_complex_inverse(tr));
    s = gsl_complex_add(s, ds);
    last = gsl_complex_abs(ds);
    if (!isfinite(GSL_REAL(s)) || !isfinite(GSL_IMAG(s)))
      goto out;
    if (last <= NEWTON_STEP_TOL * (1.0 + gsl_complex_abs(s))) {
      rc = VSM_OK;
      break;
    }
  }
  if (rc == VSM_OK) {
    *re = GSL_REAL(s);
    *im = GSL_IMAG(s);
  }
out:
  if (step)
    *step = last;
  if (perm)
    gsl_permutation_free(perm);
  if (x)
    gsl_vector_complex_free(x);
  if (Dp)
    gsl_matrix_complex_free(Dp);
  if (D)
    gsl_matrix_complex_free(D);
  return rc;
}

static int root_cmp(const void *a, const void *b) {
  const vsm_dde_root *x = a, *y = b;
  if (x->mode.re != y->mode.re)
    return x->mode.re > y->mode.re ? -1 : 1;
  if (x->mode.im != y->mode.im)
    return x->mode.im > y->mode.im ? -1 : 1;
  return 0;
}

/* Chebyshev-Lobatto differentiation matrix on x_k = cos(k pi / N), k = 0..N, (N+1)^2 row-major
 * (Trefethen, Spectral Methods in MATLAB, cheb.m, with the trigonometric form of x_i - x_j and
 * the negative-sum diagonal). */
static void cheb_matrix(int N, double *Dm) {
  size_t n1 = (size_t)N + 1;
  for (size_t i = 0; i < n1; i++) {
    double rs = 0.0;
    for (size_t j = 0; j < n1; j++) {
      if (i == j)
        continue;
      double ci = (i == 0 || i == (size_t)N) ? 2.0 : 1.0;
      double cj = (j == 0 || j == (size_t)N) ? 2.0 : 1.0;
      double dx = 2.0 * sin((double)(i + j) * M_PI / (2.0 * N)) *
                  sin(((double)j - (double)i) * M_PI / (2.0 * N)); /* x_i - x_j */
      double v = (ci / cj) * (((i + j) % 2) ? -1.0 : 1.0) / dx;
      Dm[i * n1 + j] = v;
      rs += v;
    }
    Dm[i * n1 + i] = -rs;
  }
}

/* One collocation solve with degree N (0: tau = 0, the eigenvalues of S = A0 + A1). Fills
 * cand[] (room for dim + N q) with the roots in the upper half plane, zero root removed,
 * sorted; the first np are Newton-polished when polish. *nc receives the count, *unresolved
 * whether the rightmost root could not be polished although it is under-resolved
 * (|s| tau > N / 4), so that a higher degree would help. */
static int roots_once(size_t dim, const double *A0, const double *A1, const double *S,
                      double tau, size_t N, const size_t *del, size_t q, int has_zero,
                      int polish, size_t np, vsm_dde_root *cand, size_t *nc, int *unresolved) {
  size_t m = dim + N * q;
  gsl_matrix *G = gsl_matrix_calloc(m, m);
  eig_item *items = malloc(m * sizeof *items);
  double *Dm = NULL;
  int rc = VSM_ENOMEM;
  *nc = 0;
  *unresolved = 0;
  if (!G || !items)
    goto out;
  if (N == 0) {
    for (size_t i = 0; i < dim; i++)
      for (size_t j = 0; j < dim; j++)
        gsl_matrix_set(G, i, j, S[i * dim + j]);
  } else {
    size_t n1 = N + 1;
    Dm = malloc(n1 * n1 * sizeof *Dm);
    if (!Dm)
      goto out;
    cheb_matrix((int)N, Dm);
    double sc = 2.0 / tau; /* theta = tau (x - 1) / 2 */
    /* x(0)' = A0 x(0) + A1 x(-tau); the delayed part of x(-tau) is history node N */
    for (size_t i = 0; i < dim; i++) {
      for (size_t j = 0; j < dim; j++)
        gsl_matrix_set(G, i, j, A0[i * dim + j]);
      for (size_t c = 0; c < q; c++)
        gsl_matrix_set(G, i, dim + (N - 1) * q + c, A1[i * dim + del[c]]);
    }
    /* history nodes k = 1..N: y_k' = sc (D_k0 y_0 + sum_j D_kj y_j), y_0 = delayed part of x(0) */
    for (size_t k = 1; k <= N; k++)
      for (size_t c = 0; c < q; c++) {
        size_t row = dim + (k - 1) * q + c;
        gsl_matrix_set(G, row, del[c], sc * Dm[k * n1]);
        for (size_t j = 1; j <= N; j++)
          gsl_matrix_set(G, row, dim + (j - 1) * q + c, sc * Dm[k * n1 + j]);
      }
  }
  /* Newton may move a root by the collocation's rounding error, ~eps ||G|| amplified by the
   * non-normality of the differentiation block (large for a tiny tau). */
  double gnorm = 0.0;
  for (size_t i = 0; i < m; i++) {
    double rs = 0.0;
    for (size_t j = 0; j < m; j++)
      rs += fabs(gsl_matrix_get(G, i, j));
    gnorm = fmax(gnorm, rs);
  }
  double accept_abs = 1e3 * DBL_EPSILON * gnorm;
  rc = eig_values(G, items);
  if (rc != VSM_OK)
    goto out;
  long zk = -1; /* the rotational zero root: exactly one, the eigenvalue closest to 0 */
  if (has_zero) {
    double bmag = INFINITY;
    for (size_t k = 0; k < m; k++) {
      double mag = hypot(items[k].re, items[k].im);
      if (mag < bmag) {
        bmag = mag;
        zk = (long)k;
      }
    }
  }
  size_t c = 0;
  for (size_t k = 0; k < m; k++) {
    if ((long)k == zk || items[k].im < 0.0)
      continue;
    cand[c].mode = vsm_mode_of(items[k].re, items[k].im);
    cand[c].coll_re = items[k].re;
    cand[c].coll_im = items[k].im;
    cand[c].polished = 0;
    c++;
  }
  *nc = c;
  if (polish && N > 0) {
    if (np > c)
      np = c;
    for (size_t k = 0; k < np; k++) {
      double re = cand[k].coll_re, im = cand[k].coll_im;
      int r = vsm_dde_newton(dim, A0, A1, tau, &re, &im, NULL);
      if (r == VSM_ENOMEM) {
        rc = r;
        goto out;
      }
      double mag = hypot(cand[k].coll_re, cand[k].coll_im);
      if (r == VSM_OK && hypot(re - cand[k].coll_re, im - cand[k].coll_im) <=
                             fmax(NEWTON_ACCEPT * (1.0 + mag), accept_abs)) {
        if (cand[k].coll_im == 0.0)
          im = 0.0;
        else if (im < 0.0)
          im = -im;
        cand[k].mode = vsm_mode_of(re, im);
        cand[k].polished = 1;
      } else if (k == 0 && tau * mag > 0.25 * (double)N) {
        *unresolved = 1; /* under-resolved (not rounding-limited): more nodes will help */
      }
    }
    qsort(cand, c, sizeof *cand, root_cmp);
  }
out:
  free(Dm);
  free(items);
  if (G)
    gsl_matrix_free(G);
  return rc;
}

int vsm_dde_roots(size_t dim, const double *A0, const double *A1, double tau, int cheb,
                  int polish, vsm_dde_root *roots, size_t max_roots, size_t *count,
                  double *alpha) {
  if (cheb == 0)
    cheb = VSM_DDE_CHEB_DEFAULT;
  if (dim == 0 || !A0 || !A1 || !count || !isfinite(tau) || tau < 0.0 || cheb < 4 ||
      cheb > VSM_DDE_CHEB_MAX || (max_roots > 0 && !roots))
    return VSM_EINVAL;
  for (size_t k = 0; k < dim * dim; k++)
    if (!isfinite(A0[k]) || !isfinite(A1[k]))
      return VSM_EINVAL;
  *count = 0;
  if (alpha)
    *alpha = -INFINITY;
  size_t *del = malloc(dim * sizeof *del);
  double *S = malloc(dim * dim * sizeof *S);
  double *sre = malloc(2 * dim * sizeof *sre);
  vsm_dde_root *cand = NULL;
  int rc = VSM_ENOMEM;
  if (!del || !S || !sre)
    goto out;
  /* The zero root: Delta(0) = -(A0 + A1) does not depend on tau. */
  for (size_t k = 0; k < dim * dim; k++)
    S[k] = A0[k] + A1[k];
  rc = vsm_analysis_eig(dim, S, sre, sre + dim, NULL, NULL);
  if (rc != VSM_OK)
    goto out;
  int has_zero = zero_index(dim, sre, sre + dim, norm_inf(dim, S)) >= 0;
  /* Delayed components: the non-zero columns of A1. */
  size_t q = 0;
  for (size_t j = 0; j < dim; j++) {
    int nz = 0;
    for (size_t i = 0; i < dim; i++)
      nz |= A1[i * dim + j] != 0.0;
    if (nz)
      del[q++] = j;
  }
  size_t np = max_roots > 2 ? max_roots : 2, nc = 0;
  size_t N = tau > 0.0 && q > 0 ? (size_t)cheb : 0;
  for (;;) {
    int unresolved;
    rc = VSM_ENOMEM;
    free(cand);
    cand = malloc((dim + N * q) * sizeof *cand);
    if (!cand)
      goto out;
    rc = roots_once(dim, A0, A1, S, tau, N, del, q, has_zero, polish, np, cand, &nc,
                    &unresolved);
    if (rc != VSM_OK)
      goto out;
    /* a rightmost root Newton could not confirm: refine the collocation */
    if (!unresolved || N == 0 || N >= VSM_DDE_CHEB_MAX)
      break;
    N = 2 * N < VSM_DDE_CHEB_MAX ? 2 * N : VSM_DDE_CHEB_MAX;
  }
  if (alpha && nc > 0)
    *alpha = cand[0].mode.re;
  for (size_t k = 0; k < nc && k < max_roots; k++)
    roots[k] = cand[k];
  *count = nc < max_roots ? nc : max_roots;
out:
  free(cand);
  free(sre);
  free(S);
  free(del);
  return rc;
}

/* ---- critical delay -------------------------------------------------------------------- */

typedef struct {
  size_t dim;
  const double *A0, *A1;
  int cheb;
  int evals;
} abscissa_ctx;

static int abscissa(abscissa_ctx *c, double tau, double *alpha, double *omega) {
  vsm_dde_root r;
  size_t cnt;
  c->evals++;
  int rc = vsm_dde_roots(c->dim, c->A0, c->A1, tau, c->cheb, 1, &r, 1, &cnt, alpha);
  if (rc == VSM_OK && omega)
    *omega = cnt ? fabs(r.mode.im) : NAN;
  return rc;
}

int vsm_dde_critical_delay(size_t dim, const double *A0, const double *A1, double tau_max,
                           int cheb, int grid, vsm_critical_delay *out) {
  if (!out || !isfinite(tau_max) || !(tau_max > 0.0) || grid < 0)
    return VSM_EINVAL;
  if (grid == 0)
    grid = VSM_DDE_SCAN_DEFAULT;
  memset(out, 0, sizeof *out);
  abscissa_ctx c = {dim, A0, A1, cheb, 0};
  double a0, w0;
  int rc = abscissa(&c, 0.0, &a0, &w0);
  if (rc != VSM_OK)
    return rc;
  out->alpha0 = a0;
  if (a0 >= 0.0) {
    out->found = 1;
    out->tau = 0.0;
    out->omega = w0;
    out->evaluations = c.evals;
    return VSM_OK;
  }
  double h = tau_max / grid;
  double t_prev2 = 0.0, a_prev2 = NAN, t_prev = 0.0, a_prev = a0;
  double lo = 0.0, hi = 0.0, alo = 0.0, ahi = 0.0;
  int bracket = 0;
  for (int k = 1; k <= grid && !bracket; k++) {
    double t = k == grid ? tau_max : k * h, a;
    if ((rc = abscissa(&c, t, &a, NULL)) != VSM_OK)
      return rc;
    if (a >= 0.0) {
      lo = t_prev, alo = a_prev, hi = t, ahi = a;
      bracket = 1;
      break;
    }
    /* a local maximum of alpha at t_prev may peak above 0 between the grid points */
    if (k >= 2 && a_prev > a_prev2 && a_prev >= a &&
        a_prev > -2.0 * (fabs(a_prev - a_prev2) + fabs(a_prev - a))) {
      const double g = 0.5 * (sqrt(5.0) - 1.0);
      double x0 = t_prev2, x3 = t, x1 = x3 - g * (x3 - x0), x2 = x0 + g * (x3 - x0), f1, f2;
      if ((rc = abscissa(&c, x1, &f1, NULL)) != VSM_OK ||
          (rc = abscissa(&c, x2, &f2, NULL)) != VSM_OK)
        return rc;
      for (int it = 0; it < 40 && f1 < 0.0 && f2 < 0.0 && x3 - x0 > VSM_DDE_TAU_TOL; it++) {
        if (f1 > f2) {
          x3 = x2, x2 = x1, f2 = f1;
          x1 = x3 - g * (x3 - x0);
          if ((rc = abscissa(&c, x1, &f1, NULL)) != VSM_OK)
            return rc;
        } else {
          x0 = x1, x1 = x2, f1 = f2;
          x2 = x0 + g * (x3 - x0);
          if ((rc = abscissa(&c, x2, &f2, NULL)) != VSM_OK)
            return rc;
        }
      }
      if (f1 >= 0.0 || f2 >= 0.0) {
        lo = t_prev2, alo = a_prev2;
        hi = f1 >= 0.0 ? x1 : x2, ahi = f1 >= 0.0 ? f1 : f2;
        bracket = 1;
        break;
      }
    }
    t_prev2 = t_prev, a_prev2 = a_prev;
    t_prev = t, a_prev = a;
  }
  if (!bracket) {
    out->found = 0;
    out->alpha_end = a_prev;
    out->evaluations = c.evals;
    return VSM_OK;
  }
  while (hi - lo > VSM_DDE_TAU_TOL) {
    double mid = 0.5 * (lo + hi), a;
    if ((rc = abscissa(&c, mid, &a, NULL)) != VSM_OK)
      return rc;
    if (a >= 0.0)
      hi = mid, ahi = a;
    else
      lo = mid, alo = a;
  }
  double t = ahi > alo ? lo + (hi - lo) * (-alo) / (ahi - alo) : hi;
  if (!(t >= lo && t <= hi))
    t = hi;
  double a, w;
  if ((rc = abscissa(&c, t, &a, &w)) != VSM_OK)
    return rc;
  out->found = 1;
  out->tau = t;
  out->omega = w;
  out->evaluations = c.evals;
  return VSM_OK;
}
