/* vsm_equilibrium: the synchronous operating point of the network (the paper's fsolve step).
 *
 * Solves  P_i = sum_j K_ij sin(theta_i - theta_j),  i = 1..N,  in the centre-of-inertia gauge
 * sum_i M_i theta_i = 0, by damped Newton (backtracking on the residual norm) from the DC power
 * flow estimate L theta = P, with GSL's LU for the linear steps. A solution is accepted only if
 * every power equation holds to `tol` and it is a stable (locking) equilibrium: the weighted
 * Laplacian with weights K_ij cos(theta_i - theta_j) is positive semidefinite with a one-
 * dimensional kernel. Otherwise the network has no synchronous state for these powers and the
 * solver says so (VSM_ENOSYNC) rather than returning a garbage start. */
#ifndef VSM_EQUILIBRIUM_H
#define VSM_EQUILIBRIUM_H

#include <stddef.h>

typedef struct {
  int iterations;  /* Newton iterations used */
  double residual; /* max_i |P_i - sum_j K_ij sin(.)|, pu */
  double lambda2;  /* second-smallest eigenvalue of the weighted Laplacian (> 0: stable) */
  int node;        /* on VSM_ENOSYNC from the capacity test: index of the offending node, else -1 */
} vsm_equilibrium_info;

/* n >= 2 nodes; M[n] inertias (gauge weights); P[n] powers (must sum to ~0); K[n*n] symmetric
 * coupling (row-major, zero diagonal). theta[n] receives the COI-relative angles (rad).
 * Returns VSM_OK, VSM_EINVAL, VSM_ENOMEM, VSM_ENOSYNC. info may be NULL. */
int vsm_equilibrium_solve(size_t n, const double *M, const double *P, const double *K,
                          double tol, double *theta, vsm_equilibrium_info *info);

#endif
