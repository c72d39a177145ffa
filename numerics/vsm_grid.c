/* vsm_grid: admittance matrix, AC power flow and Kron reduction; see vsm_grid.h. */
#include "vsm_grid.h"

#include <gsl/gsl_linalg.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_status.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define VSM_GRID_SINGULAR 1e-13 /* |U_kk| / max |U_kk| below this: singular */

int vsm_grid_ybus(const vsm_grid *g, double complex *Y, size_t *bad) {
  size_t nb = g->nb;
  memset(Y, 0, nb * nb * sizeof *Y);
  for (size_t k = 0; k < g->nl; k++) {
    const vsm_grid_branch *b = &g->br[k];
    if (b->f >= nb || b->t >= nb || (b->r == 0.0 && b->x == 0.0)) {
      if (bad)
        *bad = k;
      return VSM_EINVAL;
    }
    double complex ys = 1.0 / (b->r + I * b->x);
    double t = b->ratio == 0.0 ? 1.0 : b->ratio;
    double complex a = t * cexp(I * b->shift);
    double complex ytt = ys + I * b->b / 2.0;
    double complex yff = ytt / (a * conj(a));
    double complex yft = -ys / conj(a), ytf = -ys / a;
    Y[b->f * nb + b->f] += yff;
    Y[b->t * nb + b->t] += ytt;
    Y[b->f * nb + b->t] += yft;
    Y[b->t * nb + b->f] += ytf;
  }
  for (size_t i = 0; i < nb; i++)
    Y[i * nb + i] += (g->bus[i].Gs + I * g->bus[i].Bs) / g->baseMVA;
  return VSM_OK;
}

/* Specified injections S_spec[nb], pu. */
static void injections(const vsm_grid *g, double complex *S) {
  for (size_t i = 0; i < g->nb; i++)
    S[i] = -(g->bus[i].Pd + I * g->bus[i].Qd) / g->baseMVA;
  for (size_t k = 0; k < g->ng; k++)
    S[g->gen[k].bus] += (g->gen[k].Pg + I * g->gen[k].Qg) / g->baseMVA;
}

static void voltages(const vsm_grid *g, double complex *V) {
  for (size_t i = 0; i < g->nb; i++)
    V[i] = g->bus[i].Vm * cexp(I * g->bus[i].Va);
}

/* mis = V conj(Y V) - S */
static void mismatch_vec(size_t nb, const double complex *Y, const double complex *V,
                         const double complex *S, double complex *mis, double complex *Ibus) {
  for (size_t i = 0; i < nb; i++) {
    double complex c = 0.0;
    for (size_t j = 0; j < nb; j++)
      c += Y[i * nb + j] * V[j];
    if (Ibus)
      Ibus[i] = c;
    mis[i] = V[i] * conj(c) - S[i];
  }
}

double vsm_grid_mismatch(const vsm_grid *g, const double complex *Y, size_t *worst) {
  size_t nb = g->nb;
  double complex *buf = malloc(3 * (nb ? nb : 1) * sizeof *buf);
  if (!buf)
    return INFINITY;
  double complex *V = buf, *S = buf + nb, *mis = buf + 2 * nb;
  voltages(g, V);
  injections(g, S);
  mismatch_vec(nb, Y, V, S, mis, NULL);
  double m = 0.0;
  size_t w = 0;
  for (size_t i = 0; i < nb; i++) {
    double d = fmax(fabs(creal(mis[i])), fabs(cimag(mis[i])));
    if (!(d <= m)) { /* NaN counts as the worst */
      m = d;
      w = i;
    }
  }
  if (worst)
    *worst = w;
  free(buf);
  return m;
}

int vsm_grid_powerflow(vsm_grid *g, const double complex *Y, double tol, int maxit,
                       vsm_grid_pf_info *info) {
  size_t nb = g->nb;
  vsm_grid_pf_info inf = {0, INFINITY, 0};
  int rc = VSM_ENOMEM;
  int *kind = calloc(nb ? nb : 1, sizeof *kind);  /* 0 PQ, 1 PV, 2 slack */
  long *gen1 = malloc((nb ? nb : 1) * sizeof *gen1); /* first generator per bus, -1 none */
  size_t *ia = malloc((nb ? nb : 1) * sizeof *ia), *im = malloc((nb ? nb : 1) * sizeof *im);
  double complex *buf = malloc(5 * (nb ? nb : 1) * sizeof *buf);
  double complex *dVa = malloc((nb ? nb * nb : 1) * sizeof *dVa);
  double complex *dVm = malloc((nb ? nb * nb : 1) * sizeof *dVm);
  size_t dim = 2 * nb;
  gsl_matrix *J = gsl_matrix_alloc(dim ? dim : 1, dim ? dim : 1);
  gsl_vector *F = gsl_vector_alloc(dim ? dim : 1), *dx = gsl_vector_alloc(dim ? dim : 1);
  gsl_permutation *perm = gsl_permutation_alloc(dim ? dim : 1);
  if (!kind || !gen1 || !ia || !im || !buf || !dVa || !dVm || !J || !F || !dx || !perm)
    goto out;
  double complex *V = buf, *S = buf + nb, *mis = buf + 2 * nb, *Ib = buf + 3 * nb,
                 *Vn = buf + 4 * nb;
  for (size_t i = 0; i < nb; i++)
    gen1[i] = -1;
  for (size_t k = g->ng; k-- > 0;)
    gen1[g->gen[k].bus] = (long)k;
  long slack = -1;
  for (size_t i = 0; i < nb; i++) {
    int t = g->bus[i].type;
    if (t == VSM_GRID_REF && gen1[i] >= 0 && slack < 0) {
      slack = (long)i;
      kind[i] = 2;
    } else if ((t == VSM_GRID_REF || t == VSM_GRID_PV) && gen1[i] >= 0) {
      kind[i] = 1;
    } else {
      if (t == VSM_GRID_PV)
        inf.n_pv_as_pq++;
      kind[i] = 0;
    }
    if (kind[i] > 0)
      g->bus[i].Vm = g->gen[gen1[i]].Vg;
  }
  rc = VSM_EINVAL;
  if (slack < 0)
    goto out;
  /* unknowns: Va at PV and PQ buses, Vm at PQ buses */
  size_t na = 0, nm = 0;
  for (size_t i = 0; i < nb; i++) {
    if (kind[i] != 2)
      ia[na++] = i;
    if (kind[i] == 0)
      im[nm++] = i;
  }
  dim = na + nm;
  injections(g, S);
  rc = VSM_ENOCONV;
  for (int it = 0;; it++) {
    voltages(g, V);
    mismatch_vec(nb, Y, V, S, mis, Ib);
    double norm = 0.0;
    for (size_t k = 0; k < na; k++)
      norm = fmax(norm, fabs(creal(mis[ia[k]])));
    for (size_t k = 0; k < nm; k++)
      norm = fmax(norm, fabs(cimag(mis[im[k]])));
    inf.iterations = it;
    inf.mismatch = norm;
    if (!isfinite(norm))
      goto out;
    if (norm <= tol)
      break;
    if (it >= maxit || dim == 0)
      goto out;
    /* MATPOWER's dSbus_dV: dS/dVa = j diag(V) conj(diag(I) - Y diag(V)),
     * dS/dVm = diag(V) conj(Y diag(V/|V|)) + conj(diag(I)) diag(V/|V|) */
    for (size_t i = 0; i < nb; i++) {
      for (size_t j = 0; j < nb; j++) {
        double complex yv = Y[i * nb + j] * V[j];
        double complex vn = V[j] / cabs(V[j]);
        dVa[i * nb + j] = I * V[i] * conj((i == j ? Ib[i] : 0.0) - yv);
        dVm[i * nb + j] = V[i] * conj(Y[i * nb + j] * vn) + (i == j ? conj(Ib[i]) * vn : 0.0);
      }
    }
    gsl_matrix_view Jv = gsl_matrix_submatrix(J, 0, 0, dim, dim);
    gsl_vector_view Fv = gsl_vector_subvector(F, 0, dim), xv = gsl_vector_subvector(dx, 0, dim);
    gsl_permutation_init(perm);
    gsl_permutation pv = {dim, perm->data};
    for (size_t r = 0; r < dim; r++) {
      int qrow = r >= na;
      size_t bi = qrow ? im[r - na] : ia[r];
      gsl_vector_set(&Fv.vector, r, qrow ? cimag(mis[bi]) : creal(mis[bi]));
      for (size_t c = 0; c < dim; c++) {
        double complex d = c < na ? dVa[bi * nb + ia[c]] : dVm[bi * nb + im[c - na]];
        gsl_matrix_set(&Jv.matrix, r, c, qrow ? cimag(d) : creal(d));
      }
    }
    int signum;
    if (gsl_linalg_LU_decomp(&Jv.matrix, &pv, &signum) != 0)
      goto out;
    double umax = 0.0, umin = INFINITY;
    for (size_t k = 0; k < dim; k++) {
      double u = fabs(gsl_matrix_get(&Jv.matrix, k, k));
      umax = fmax(umax, u);
      umin = fmin(umin, u);
    }
    if (!(umin > VSM_GRID_SINGULAR * umax))
      goto out;
    if (gsl_linalg_LU_solve(&Jv.matrix, &pv, &Fv.vector, &xv.vector) != 0)
      goto out;
    for (size_t k = 0; k < na; k++)
      g->bus[ia[k]].Va -= gsl_vector_get(&xv.vector, k);
    for (size_t k = 0; k < nm; k++)
      g->bus[im[k]].Vm -= gsl_vector_get(&xv.vector, na + k);
  }
  /* generator outputs from the solution: S_calc + S_load at the generator buses */
  voltages(g, V);
  mismatch_vec(nb, Y, V, S, mis, NULL);
  for (size_t i = 0; i < nb; i++)
    Vn[i] = (mis[i] + S[i]) * g->baseMVA + (g->bus[i].Pd + I * g->bus[i].Qd); /* generation */
  for (size_t i = 0; i < nb; i++) {
    if (kind[i] == 0)
      continue;
    size_t cnt = 0;
    double pother = 0.0;
    for (size_t k = 0; k < g->ng; k++)
      if (g->gen[k].bus == i) {
        cnt++;
        if ((long)k != gen1[i])
          pother += g->gen[k].Pg;
      }
    for (size_t k = 0; k < g->ng; k++)
      if (g->gen[k].bus == i) {
        g->gen[k].Qg = cimag(Vn[i]) / (double)cnt;
        if (kind[i] == 2 && (long)k == gen1[i])
          g->gen[k].Pg = creal(Vn[i]) - pother;
      }
  }
  rc = VSM_OK;
out:
  if (info)
    *info = inf;
  free(kind);
  free(gen1);
  free(ia);
  free(im);
  free(buf);
  free(dVa);
  free(dVm);
  if (J)
    gsl_matrix_free(J);
  if (F)
    gsl_vector_free(F);
  if (dx)
    gsl_vector_free(dx);
  if (perm)
    gsl_permutation_free(perm);
  return rc;
}

int vsm_grid_islanded(const vsm_grid *g, size_t *unreached) {
  size_t nb = g->nb;
  if (nb == 0)
    return 0;
  /* union-find over the branches */
  size_t *root = malloc(nb * sizeof *root);
  if (!root)
    return VSM_ENOMEM;
  for (size_t i = 0; i < nb; i++)
    root[i] = i;
  for (size_t k = 0; k < g->nl; k++) {
    size_t a = g->br[k].f, b = g->br[k].t;
    if (a >= nb || b >= nb)
      continue;
    while (root[a] != a)
      a = root[a] = root[root[a]];
    while (root[b] != b)
      b = root[b] = root[root[b]];
    if (a != b)
      root[a > b ? a : b] = a < b ? a : b;
  }
  int rc = 0;
  for (size_t i = 0; i < nb; i++) {
    size_t a = i;
    while (root[a] != a)
      a = root[a];
    if (a != 0) {
      if (unreached)
        *unreached = i;
      rc = 1;
      break;
    }
  }
  free(root);
  return rc;
}

/* B[n x m] := A[n x n]^-1 B by GSL's complex LU; VSM_EINVAL when A is singular. */
static int complex_solve(size_t n, const double complex *A, size_t m, double complex *B) {
  int rc = VSM_ENOMEM;
  gsl_matrix_complex *L = gsl_matrix_complex_alloc(n, n);
  gsl_vector_complex *b = gsl_vector_complex_alloc(n), *x = gsl_vector_complex_alloc(n);
  gsl_permutation *p = gsl_permutation_alloc(n);
  if (!L || !b || !x || !p)
    goto out;
  for (size_t i = 0; i < n; i++)
    for (size_t j = 0; j < n; j++) {
      double *d = L->data + 2 * (i * L->tda + j);
      d[0] = creal(A[i * n + j]);
      d[1] = cimag(A[i * n + j]);
    }
  int signum;
  rc = VSM_EINVAL;
  if (gsl_linalg_complex_LU_decomp(L, p, &signum) != 0)
    goto out;
  double umax = 0.0, umin = INFINITY;
  for (size_t k = 0; k < n; k++) {
    const double *d = L->data + 2 * (k * L->tda + k);
    double u = hypot(d[0], d[1]);
    umax = fmax(umax, u);
    umin = fmin(umin, u);
  }
  if (!(umin > VSM_GRID_SINGULAR * umax))
    goto out;
  for (size_t c = 0; c < m; c++) {
    for (size_t i = 0; i < n; i++) {
      b->data[2 * i * b->stride] = creal(B[i * m + c]);
      b->data[2 * i * b->stride + 1] = cimag(B[i * m + c]);
    }
    if (gsl_linalg_complex_LU_solve(L, p, b, x) != 0)
      goto out;
    for (size_t i = 0; i < n; i++)
      B[i * m + c] = x->data[2 * i * x->stride] + I * x->data[2 * i * x->stride + 1];
  }
  rc = VSM_OK;
out:
  if (L)
    gsl_matrix_complex_free(L);
  if (b)
    gsl_vector_complex_free(b);
  if (x)
    gsl_vector_complex_free(x);
  if (p)
    gsl_permutation_free(p);
  return rc;
}

int vsm_grid_reduce(const vsm_grid *g, const double complex *Y, double complex *E,
                    double complex *Yred) {
  size_t nb = g->nb, ng = g->ng;
  if (nb == 0 || ng == 0)
    return VSM_EINVAL;
  for (size_t k = 0; k < ng; k++)
    if (!(g->gen[k].xd > 0.0) || g->gen[k].bus >= nb)
      return VSM_EINVAL;
  for (size_t i = 0; i < nb; i++)
    if (!(g->bus[i].Vm > 0.0))
      return VSM_EINVAL;
  double complex *Ybb = malloc(nb * nb * sizeof *Ybb);
  double complex *X = calloc(nb * ng, sizeof *X); /* Y_bg, then Y_bb^-1 Y_bg */
  if (!Ybb || !X) {
    free(Ybb);
    free(X);
    return VSM_ENOMEM;
  }
  memcpy(Ybb, Y, nb * nb * sizeof *Ybb);
  for (size_t i = 0; i < nb; i++) {
    const vsm_grid_bus *b = &g->bus[i];
    Ybb[i * nb + i] += (b->Pd - I * b->Qd) / g->baseMVA / (b->Vm * b->Vm);
  }
  for (size_t k = 0; k < ng; k++) {
    const vsm_grid_gen *gk = &g->gen[k];
    const vsm_grid_bus *bt = &g->bus[gk->bus];
    double complex yx = 1.0 / (I * gk->xd);
    double complex Vt = bt->Vm * cexp(I * bt->Va);
    double complex Sg = (gk->Pg + I * gk->Qg) / g->baseMVA;
    E[k] = Vt + I * gk->xd * conj(Sg / Vt);
    Ybb[gk->bus * nb + gk->bus] += yx;
    X[gk->bus * ng + k] = -yx; /* Y_bg */
  }
  int rc = complex_solve(nb, Ybb, ng, X);
  if (rc == VSM_OK) {
    /* Y_red = Y_gg - Y_gb X, Y_gg = diag(yx_k), Y_gb[k][bus_k] = -yx_k */
    for (size_t k = 0; k < ng; k++) {
      double complex yx = 1.0 / (I * g->gen[k].xd);
      for (size_t l = 0; l < ng; l++)
        Yred[k * ng + l] = (k == l ? yx : 0.0) + yx * X[g->gen[k].bus * ng + l];
    }
  }
  free(Ybb);
  free(X);
  return rc;
}

void vsm_grid_swing(const vsm_grid *g, double ref_freq, const double complex *E,
                    const double complex *Yred, double *K, double *phi, double *P, double *M,
                    double *D) {
  size_t ng = g->ng;
  double wR = 2.0 * M_PI * ref_freq;
  for (size_t i = 0; i < ng; i++) {
    for (size_t j = 0; j < ng; j++) {
      double complex y = Yred[i * ng + j];
      K[i * ng + j] = i == j ? 0.0 : cabs(E[i]) * cabs(E[j]) * cabs(y);
      phi[i * ng + j] = i == j ? 0.0 : carg(y) - M_PI / 2.0;
    }
    double e2 = creal(E[i] * conj(E[i]));
    P[i] = g->gen[i].Pg / g->baseMVA - e2 * creal(Yred[i * ng + i]);
    M[i] = 2.0 * g->gen[i].H / wR;
    D[i] = g->gen[i].D / wR;
  }
}
