/* vsm_equilibrium: damped Newton for the synchronous angles; see vsm_equilibrium.h. */
#include "vsm_equilibrium.h"

#include <gsl/gsl_eigen.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_matrix.h>
#include <gsl/gsl_sort_vector.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_status.h"

/* F_i = P_i - sum_j K_ij sin(theta_i - theta_j), all n equations. */
static void power_residual(size_t n, const double *P, const double *K, const double *th,
                           double *F) {
  for (size_t i = 0; i < n; i++) {
    double s = 0.0;
    for (size_t j = 0; j < n; j++)
      if (K[i * n + j] != 0.0)
        s += K[i * n + j] * sin(th[i] - th[j]);
    F[i] = P[i] - s;
  }
}

/* Newton system: equations 0..n-2 are power balances, equation n-1 is the COI gauge. */
static double newton_residual(size_t n, const double *M, const double *P, const double *K,
                              const double *th, double *F) {
  power_residual(n, P, K, th, F);
  double g = 0.0;
  for (size_t i = 0; i < n; i++)
    g += M[i] * th[i];
  F[n - 1] = g;
  double nrm = 0.0;
  for (size_t i = 0; i < n; i++)
    nrm += F[i] * F[i];
  return sqrt(nrm);
}

static void newton_jacobian(size_t n, const double *M, const double *K, const double *th,
                            gsl_matrix *J) {
  gsl_matrix_set_zero(J);
  for (size_t i = 0; i + 1 < n; i++) {
    double diag = 0.0;
    for (size_t j = 0; j < n; j++) {
      double k = K[i * n + j];
      if (j == i || k == 0.0)
        continue;
      double c = k * cos(th[i] - th[j]);
      gsl_matrix_set(J, i, j, c);
      diag -= c;
    }
    gsl_matrix_set(J, i, i, diag);
  }
  for (size_t j = 0; j < n; j++)
    gsl_matrix_set(J, n - 1, j, M[j]);
}

/* Solve J x = b in place (b overwritten by x). Returns 0, or -1 when J is singular. */
static int lu_solve(gsl_matrix *J, gsl_permutation *perm, double *b, gsl_vector *x) {
  int signum;
  if (gsl_linalg_LU_decomp(J, perm, &signum) != 0)
    return -1;
  for (size_t i = 0; i < J->size1; i++)
    if (fabs(gsl_matrix_get(J, i, i)) < 1e-300)
      return -1;
  gsl_vector_view bv = gsl_vector_view_array(b, J->size1);
  if (gsl_linalg_LU_solve(J, perm, &bv.vector, x) != 0)
    return -1;
  memcpy(b, x->data, J->size1 * sizeof(double));
  return 0;
}

/* Second-smallest eigenvalue of the weighted Laplacian at th (the first is 0). */
static double laplacian_lambda2(size_t n, const double *K, const double *th) {
  gsl_matrix *L = gsl_matrix_calloc(n, n);
  gsl_vector *ev = gsl_vector_alloc(n);
  gsl_eigen_symm_workspace *ws = gsl_eigen_symm_alloc(n);
  double l2 = NAN;
  if (L && ev && ws) {
    for (size_t i = 0; i < n; i++) {
      double d = 0.0;
      for (size_t j = 0; j < n; j++) {
        if (j == i || K[i * n + j] == 0.0)
          continue;
        double c = K[i * n + j] * cos(th[i] - th[j]);
        gsl_matrix_set(L, i, j, -c);
        d += c;
      }
      gsl_matrix_set(L, i, i, d);
    }
    if (gsl_eigen_symm(L, ev, ws) == 0) {
      gsl_sort_vector(ev);
      l2 = gsl_vector_get(ev, 1);
    }
  }
  gsl_eigen_symm_free(ws);
  gsl_vector_free(ev);
  gsl_matrix_free(L);
  return l2;
}

int vsm_equilibrium_solve(size_t n, const double *M, const double *P, const double *K,
                          double tol, double *theta, vsm_equilibrium_info *info) {
  vsm_equilibrium_info local = {0, NAN, NAN, -1};
  if (!info)
    info = &local;
  *info = local;
  if (n < 2 || !M || !P || !K || !theta || !(tol > 0.0))
    return VSM_EINVAL;

  /* Capacity test: |P_i| can never exceed sum_j |K_ij| (a NaN power fails it too). */
  for (size_t i = 0; i < n; i++) {
    double cap = 0.0;
    for (size_t j = 0; j < n; j++)
      cap += fabs(K[i * n + j]);
    if (!(fabs(P[i]) <= cap)) {
      info->node = (int)i;
      return VSM_ENOSYNC;
    }
  }

  int rc = VSM_ENOMEM;
  double *F = malloc(n * sizeof *F), *Ft = malloc(n * sizeof *Ft), *step = malloc(n * sizeof *step);
  double *trial = malloc(n * sizeof *trial);
  gsl_matrix *J = gsl_matrix_alloc(n, n);
  gsl_permutation *perm = gsl_permutation_alloc(n);
  gsl_vector *x = gsl_vector_alloc(n);
  if (!F || !Ft || !step || !trial || !J || !perm || !x)
    goto done;

  /* DC power flow start: sin(x) ~ x, i.e. the Newton step from theta = 0. */
  for (size_t i = 0; i < n; i++)
    theta[i] = 0.0;

  rc = VSM_ENOSYNC;
  double nrm = newton_residual(n, M, P, K, theta, F);
  for (int it = 0; it < 100; it++) {
    power_residual(n, P, K, theta, Ft);
    double worst = 0.0;
    for (size_t i = 0; i < n; i++)
      if (!(fabs(Ft[i]) <= worst))
        worst = fabs(Ft[i]); /* NaN-propagating: a NaN residual is never converged */
    info->iterations = it;
    info->residual = worst;
    if (worst <= tol && fabs(F[n - 1]) <= tol) {
      rc = VSM_OK;
      break;
    }
    newton_jacobian(n, M, K, theta, J);
    for (size_t i = 0; i < n; i++)
      step[i] = -F[i];
    if (lu_solve(J, perm, step, x) != 0)
      break; /* singular Jacobian: at a saddle-node, no locking state nearby */
    double lam = 1.0, nt = INFINITY;
    for (int k = 0; k < 30; k++, lam *= 0.5) {
      for (size_t i = 0; i < n; i++)
        trial[i] = theta[i] + lam * step[i];
      nt = newton_residual(n, M, P, K, trial, Ft);
      if (nt < (1.0 - 1e-4 * lam) * nrm || nt <= tol * 1e-3)
        break;
    }
    if (!(nt < nrm))
      break; /* no descent: the residual has a floor above zero */
    memcpy(theta, trial, n * sizeof *theta);
    memcpy(F, Ft, n * sizeof *F);
    nrm = nt;
  }
  if (rc == VSM_OK) {
    info->lambda2 = laplacian_lambda2(n, K, theta);
    if (!(info->lambda2 > 1e-9))
      rc = VSM_ENOSYNC; /* an unstable (or disconnected) equilibrium is no operating point */
  }
done:
  gsl_vector_free(x);
  gsl_permutation_free(perm);
  gsl_matrix_free(J);
  free(trial);
  free(step);
  free(Ft);
  free(F);
  return rc;
}
