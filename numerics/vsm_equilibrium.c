/* vsm_equilibrium: damped Newton for the synchronous angles; see vsm_equilibrium.h. */
#include "vsm_equilibrium.h"

#include <gsl/gsl_complex_math.h>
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

/* The weighted Laplacian L = dP_e/dtheta at th into the zeroed n x n matrix L: L_ij =
 * -K_ij cos(th_i - th_j - phi_ij) for j != i, L_ii = -sum_j L_ij; phi NULL means phi = 0 (then
 * L is symmetric). */
static void laplacian(size_t n, const double *K, const double *phi, const double *th,
                      gsl_matrix *L) {
  for (size_t i = 0; i < n; i++) {
    double d = 0.0;
    for (size_t j = 0; j < n; j++) {
      if (j == i || K[i * n + j] == 0.0)
        continue;
      double a = th[i] - th[j];
      if (phi)
        a -= phi[i * n + j];
      double c = K[i * n + j] * cos(a);
      gsl_matrix_set(L, i, j, -c);
      d += c;
    }
    gsl_matrix_set(L, i, i, d);
  }
}

/* Second-smallest eigenvalue of the weighted Laplacian at th (the first is 0). */
static double laplacian_lambda2(size_t n, const double *K, const double *th) {
  gsl_matrix *L = gsl_matrix_calloc(n, n);
  gsl_vector *ev = gsl_vector_alloc(n);
  gsl_eigen_symm_workspace *ws = gsl_eigen_symm_alloc(n);
  double l2 = NAN;
  if (L && ev && ws) {
    laplacian(n, K, NULL, th, L);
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

/* ---- synchronous state with damping and phase shifts ----------------------------------- */

static int any_phi(size_t n, const double *phi) {
  if (!phi)
    return 0;
  for (size_t k = 0; k < n * n; k++)
    if (phi[k] != 0.0)
      return 1;
  return 0;
}

/* R_i = P_i - D_i Omega - sum_j K_ij sin(theta_i - theta_j - phi_ij), all n equations. */
static void sync_residual(size_t n, const double *D, const double *P, const double *K,
                          const double *phi, const double *th, double Om, double *R) {
  for (size_t i = 0; i < n; i++) {
    double s = 0.0;
    for (size_t j = 0; j < n; j++)
      if (K[i * n + j] != 0.0)
        s += K[i * n + j] * sin(th[i] - th[j] - phi[i * n + j]);
    R[i] = P[i] - D[i] * Om - s;
  }
}

/* Newton system of size m: with Omega as unknown (m = n + 1) rows 0..n-1 are the power
 * equations and row n the gauge; without (m = n) rows 0..n-2 and row n-1 the gauge. */
static double sync_system(size_t n, size_t m, const double *M, const double *D, const double *P,
                          const double *K, const double *phi, const double *x, double *R,
                          double *F) {
  sync_residual(n, D, P, K, phi, x, m > n ? x[n] : 0.0, R);
  double g = 0.0;
  for (size_t i = 0; i < n; i++)
    g += M[i] * x[i];
  for (size_t i = 0; i + 1 < m; i++)
    F[i] = R[i];
  F[m - 1] = g;
  double nrm = 0.0;
  for (size_t i = 0; i < m; i++)
    nrm += F[i] * F[i];
  return sqrt(nrm);
}

static void sync_jacobian(size_t n, size_t m, const double *M, const double *D, const double *K,
                          const double *phi, const double *x, gsl_matrix *J) {
  gsl_matrix_set_zero(J);
  for (size_t i = 0; i + 1 < m; i++) {
    double diag = 0.0;
    for (size_t j = 0; j < n; j++) {
      double k = K[i * n + j];
      if (j == i || k == 0.0)
        continue;
      double c = k * cos(x[i] - x[j] - phi[i * n + j]);
      gsl_matrix_set(J, i, j, c);
      diag -= c;
    }
    gsl_matrix_set(J, i, i, diag);
    if (m > n)
      gsl_matrix_set(J, i, n, -D[i]);
  }
  for (size_t j = 0; j < n; j++)
    gsl_matrix_set(J, m - 1, j, M[j]);
}

/* Smallest real part over the eigenvalues of L = dP_e/dtheta except the one closest to 0. */
static double jacobian_lambda2(size_t n, const double *K, const double *phi, const double *th) {
  gsl_matrix *L = gsl_matrix_calloc(n, n);
  gsl_vector_complex *ev = gsl_vector_complex_alloc(n);
  gsl_eigen_nonsymm_workspace *ws = gsl_eigen_nonsymm_alloc(n);
  double l2 = NAN;
  if (L && ev && ws) {
    laplacian(n, K, phi, th, L);
    if (gsl_eigen_nonsymm(L, ev, ws) == 0) {
      size_t z = 0;
      for (size_t k = 1; k < n; k++)
        if (gsl_complex_abs(gsl_vector_complex_get(ev, k)) <
            gsl_complex_abs(gsl_vector_complex_get(ev, z)))
          z = k;
      l2 = INFINITY;
      for (size_t k = 0; k < n; k++)
        if (k != z)
          l2 = fmin(l2, GSL_REAL(gsl_vector_complex_get(ev, k)));
    }
  }
  gsl_eigen_nonsymm_free(ws);
  gsl_vector_complex_free(ev);
  gsl_matrix_free(L);
  return l2;
}

int vsm_equilibrium_solve_sync(size_t n, const double *M, const double *D, const double *P,
                               const double *K, const double *phi, double tol, double *theta,
                               double *Omega, vsm_equilibrium_info *info) {
  vsm_equilibrium_info local = {0, NAN, NAN, -1};
  if (!info)
    info = &local;
  *info = local;
  if (n < 2 || !M || !D || !P || !K || !theta || !Omega || !(tol > 0.0))
    return VSM_EINVAL;
  double sumP = 0.0, sumD = 0.0;
  for (size_t i = 0; i < n; i++) {
    sumP += P[i];
    sumD += D[i];
  }
  if (!any_phi(n, phi)) {
    double *Pd = malloc(n * sizeof *Pd);
    if (!Pd)
      return VSM_ENOMEM;
    const double ws = (fabs(sumP) > 1e-12 && sumD > 0.0) ? sumP / sumD : 0.0;
    for (size_t i = 0; i < n; i++)
      Pd[i] = P[i] - D[i] * ws;
    int rc = vsm_equilibrium_solve(n, M, Pd, K, tol, theta, info);
    free(Pd);
    *Omega = ws;
    return rc;
  }

  const size_t m = sumD > 0.0 ? n + 1 : n;
  int rc = VSM_ENOMEM;
  double *x = malloc((n + 1) * sizeof *x), *trial = malloc((n + 1) * sizeof *trial);
  double *F = malloc(m * sizeof *F), *Ft = malloc(m * sizeof *Ft), *R = malloc(n * sizeof *R);
  double *step = malloc(m * sizeof *step);
  gsl_matrix *J = gsl_matrix_alloc(m, m);
  gsl_permutation *perm = gsl_permutation_alloc(m);
  gsl_vector *xs = gsl_vector_alloc(m);
  if (!x || !trial || !F || !Ft || !R || !step || !J || !perm || !xs)
    goto done;
  for (size_t i = 0; i < n; i++)
    x[i] = 0.0;
  x[n] = m > n ? sumP / sumD : 0.0;
  trial[n] = x[n];

  rc = VSM_ENOSYNC;
  double nrm = sync_system(n, m, M, D, P, K, phi, x, R, F);
  for (int it = 0; it < 100; it++) {
    double worst = 0.0;
    for (size_t i = 0; i < n; i++)
      if (!(fabs(R[i]) <= worst))
        worst = fabs(R[i]); /* NaN-propagating */
    info->iterations = it;
    info->residual = worst;
    if (worst <= tol && fabs(F[m - 1]) <= tol) {
      rc = VSM_OK;
      break;
    }
    sync_jacobian(n, m, M, D, K, phi, x, J);
    for (size_t i = 0; i < m; i++)
      step[i] = -F[i];
    if (lu_solve(J, perm, step, xs) != 0)
      break;
    double lam = 1.0, nt = INFINITY;
    for (int k = 0; k < 30; k++, lam *= 0.5) {
      for (size_t i = 0; i < m; i++)
        trial[i] = x[i] + lam * step[i];
      nt = sync_system(n, m, M, D, P, K, phi, trial, R, Ft);
      if (nt < (1.0 - 1e-4 * lam) * nrm || nt <= tol * 1e-3)
        break;
    }
    if (!(nt < nrm))
      break;
    memcpy(x, trial, (n + 1) * sizeof *x);
    memcpy(F, Ft, m * sizeof *F);
    nrm = nt;
  }
  if (rc == VSM_OK) {
    info->lambda2 = jacobian_lambda2(n, K, phi, x);
    if (!(info->lambda2 > 1e-9))
      rc = VSM_ENOSYNC;
  }
  memcpy(theta, x, n * sizeof *theta);
  *Omega = x[n];
done:
  gsl_vector_free(xs);
  gsl_permutation_free(perm);
  gsl_matrix_free(J);
  free(step);
  free(R);
  free(Ft);
  free(F);
  free(trial);
  free(x);
  return rc;
}
