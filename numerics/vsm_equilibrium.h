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

/* The synchronous state of a network with damping D[n] (pu s/rad) and phase shifts phi[n*n]
 * (rad, symmetric, row-major; NULL means all 0): the angles theta[n] (COI gauge) and the
 * common frequency *Omega (rad/s) with
 *   D_i Omega = P_i - sum_j K_ij sin(theta_i - theta_j - phi_ij)   for every i.
 * Lossless (every phi = 0): summing the equations gives Omega = sum P / sum D exactly (0 when
 * |sum P| <= 1e-12 or sum D = 0), and the angles are vsm_equilibrium_solve's for the powers
 * P_i - D_i Omega (the same numbers as before phase shifts existed).
 * Lossy: sum_i P_e,i != 0, so Omega depends on the angles; damped Newton on all N + 1
 * unknowns (N power equations and the gauge), from theta = 0, Omega = sum P / sum D. With
 * sum D = 0, Omega = 0 and all N power equations must hold (as in vsm_equilibrium_solve).
 * Stability as in vsm_equilibrium_solve, for the Jacobian L = d P_e / d theta
 * (L_ij = -K_ij cos(theta_i - theta_j - phi_ij), L_ii = -sum_j L_ij), which is no longer
 * symmetric: every eigenvalue but its one zero eigenvalue must have real part > 1e-9;
 * info->lambda2 receives the smallest of those real parts (for phi = 0 it is the Laplacian's
 * lambda2). The capacity test applies to the lossless case only. */
int vsm_equilibrium_solve_sync(size_t n, const double *M, const double *D, const double *P,
                               const double *K, const double *phi, double tol, double *theta,
                               double *Omega, vsm_equilibrium_info *info);

#endif
