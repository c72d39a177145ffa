/* vsm_analysis: small-signal analysis of the network at an equilibrium theta* (pure: no I/O).
 *
 * Every node follows its own law (vsm_law.h) and controller; its rates depend on the network
 * only through its coupling S_i = sum_j K_ij sin(theta_i - theta_j - phi_ij). Linearised
 * (omega_ref constant), with Kc_ij = K_ij cos(theta*_i - theta*_j - phi_ij) (with phi != 0 Kc
 * is not symmetric) and a uniform coupling delay tau_c on every link (node i sees
 * theta_j(t - tau_c)):
 *   dS_i = sum_j Kc_ij (dtheta_i(t) - dtheta_j(t - tau_c))
 * and node i's rows are the derivative of its rates (vsm_law_tangent: analytic, one law at a
 * time, no branch on the type here) along its own states and along dS_i. For the vsm law:
 *   d(dtheta_i) = domega_i
 *   M_i d(domega_i) = -D_i domega_i - sum_j Kc_ij (dtheta_i(t) - dtheta_j(t - tau_c)) + du_i
 *   du_i = -Kp_i domega_i - Ki_i dz_i,   d(dz_i) = domega_i - dz_i / tau_i   (pi_washout only)
 * Where omega is algebraic (droop with tau_f = 0, dvoc) it is eliminated exactly: the angle's
 * row is d(dtheta_i) = domega_i(dS_i, dz_i), a first-order row that holds the neighbours'
 * (delayed) angles itself; a governor (sg) adds its p_m. So x' = A0 x(t) + A1 x(t - tau_c): A1
 * holds only the neighbour-angle terms (the -sum_j Kc_ij dtheta_i term is undelayed), A0
 * everything else. The states, in blocks of one component (vsm_analysis_states):
 *   x = (dtheta of every node, domega of the nodes where it is a state, dz of the nodes under
 *        pi_washout, dp_m of the governors), each block in node order,
 * so a fleet of vsm nodes has 2n states (controller none) or 3n (pi_washout) in the order
 * theta_0..theta_{n-1}, omega_0.., z_0... Without delay the system
 * matrix is A = A0 + A1. A uniform angle shift is an equilibrium, so A (and the delayed
 * characteristic equation, for every tau) has one rotational zero root; it carries no
 * dynamics and is left out of the modes, the roots and the spectral abscissa.
 *
 * Delayed roots: the characteristic equation det(Delta(s)) = 0, Delta(s) = sI - A0 - A1 e^{-s tau},
 * has infinitely many roots; the rightmost ones are the eigenvalues of the infinitesimal
 * generator of the solution semigroup, discretised by Chebyshev collocation on [-tau, 0]
 * (Breda, Maset, Vermiglio, SIAM J. Sci. Comput. 27, 2005) with `cheb` + 1 Chebyshev-Lobatto
 * nodes theta_k = tau (cos(k pi / cheb) - 1) / 2, k = 0..cheb. Only the state components that
 * are actually delayed (the non-zero columns of A1: the angles) carry a history, so the
 * discretised generator has size dim + cheb * (number of delayed components); it is solved
 * with GSL's nonsymmetric eigensolver (balanced). cheb = 32 (VSM_DDE_CHEB_DEFAULT) resolves
 * roots with |s| tau up to ~40 to near machine precision (the paper network, tau <= 10 s: the
 * collocation and the polished roots agree to ~1e-13). The rightmost roots are then polished
 * by Newton's method on det(Delta(s)) (step -1 / tr(Delta^{-1} Delta'), complex LU); a polished
 * root is accepted only within max(1e-6 (1 + |s|), 1e3 eps ||G||) of its collocation value
 * (G the discretised generator: its rounding error dominates for a tiny tau), and if the
 * rightmost root cannot be confirmed that way while it is under-resolved (|s| tau > cheb / 4)
 * the degree is doubled (up to VSM_DDE_CHEB_MAX) and the solve repeated, so a long delay gets
 * the resolution it needs. Roots are reported one per conjugate pair (im >= 0); roots past the
 * polished ones (or that Newton could not confirm) keep their collocation values, polished 0.
 *
 * Status codes are from vsm_status.h. GSL's error handler is not changed here: singular LU
 * pivots are tested before any solve; callers that want a status code instead of an abort for
 * a (never observed) eigensolver non-convergence turn the handler off. */
#ifndef VSM_ANALYSIS_H
#define VSM_ANALYSIS_H

#include <stddef.h>

#include "vsm_law.h"
#include "vsm_model.h"

#define VSM_DDE_CHEB_DEFAULT 32 /* Chebyshev collocation degree (nodes - 1) */
#define VSM_DDE_CHEB_MAX 256     /* upper limit of the automatic refinement */
#define VSM_DDE_SCAN_DEFAULT 400 /* tau grid intervals of the critical-delay scan */
#define VSM_DDE_TAU_TOL 1e-7     /* bisection bracket on the critical delay, s */

typedef struct {
  double re, im;  /* eigenvalue / characteristic root, 1/s */
  double damping; /* zeta = -re / |lambda| (1 for a real negative root); NaN if lambda = 0 */
  double freq_hz; /* |im| / (2 pi) */
} vsm_mode;

typedef struct {
  vsm_mode mode;          /* the root (polished if polished) */
  double coll_re, coll_im; /* the collocation eigenvalue it came from */
  int polished;           /* 1: Newton converged near the collocation value */
} vsm_dde_root;

typedef struct {
  int found;        /* 1: alpha reaches 0 at tau (0 when unstable without delay); 0: none */
  double tau;       /* critical delay, s (valid when found) */
  double omega;     /* |im| of the crossing root, rad/s (valid when found) */
  double alpha0;    /* spectral abscissa without delay, 1/s */
  double alpha_end; /* spectral abscissa at tau_max (when !found), 1/s */
  int evaluations;  /* spectral abscissae computed */
} vsm_critical_delay;

/* One state of the linearised system: its node and which of the node's components. */
typedef struct {
  size_t node; /* node index */
  int kind;    /* VSM_X_THETA, VSM_X_OMEGA, VSM_X_Z or VSM_X_PM (vsm_law.h) */
} vsm_analysis_state;

/* Fill a mode from an eigenvalue. */
vsm_mode vsm_mode_of(double re, double im);

/* The states of the linearisation of nodes p[n], in their order (see the top): out[dim] (may
 * be NULL); returns dim, 0 when n == 0, p is NULL or a node has an unknown law or controller. */
size_t vsm_analysis_states(size_t n, const vsm_node_params *p, vsm_analysis_state *out);

/* State dimension for n nodes: the number of vsm_analysis_states (every node's theta, its
 * law's states, z under pi_washout: 2n for vsm nodes without the PI, 3n with it). */
size_t vsm_analysis_dim(size_t n, const vsm_node_params *p);

/* Linearise at theta[n] (K[n*n] symmetric, row-major, zero diagonal). A0 and A1 receive
 * dim*dim row-major matrices (dim from vsm_analysis_dim). VSM_EINVAL on bad input (a law's
 * key not finite or out of its range, e.g. M <= 0 or D < 0; Kp/Ki < 0 or tau <= 0 under
 * pi_washout; asymmetric K, non-finite), VSM_ENOMEM. */
int vsm_analysis_linearise(size_t n, const vsm_node_params *p, const double *K,
                           const double *theta, double *A0, double *A1);

/* The same with phase shifts phi[n*n] (rad, symmetric, row-major; NULL: all 0). The
 * equilibrium of a lossy network drifts at its synchronous frequency Omega, but the coupling
 * depends on angle differences only, so the deviations from that motion obey the same x' =
 * A0 x + A1 x(t - tau). */
int vsm_analysis_linearise_phi(size_t n, const vsm_node_params *p, const double *K,
                               const double *phi, const double *theta, double *A0, double *A1);

/* All dim eigenvalues of the dim x dim row-major A (GSL nonsymmv, balanced), sorted by real
 * part descending, then imaginary part descending. re, im [dim]; optional vr, vi [dim*dim]
 * (row-major; column k is the unit-norm eigenvector of eigenvalue k). */
int vsm_analysis_eig(size_t dim, const double *A, double *re, double *im, double *vr, double *vi);

/* The small-signal modes of the undelayed A: all eigenvalues (sorted as vsm_analysis_eig)
 * except exactly one rotational zero mode, the eigenvalue closest to 0 provided
 * |lambda| < 1e-8 max(1, ||A||_inf) (if there is none, nothing is dropped). modes[dim];
 * *count receives the number of modes (dim - 1 or dim), *least (may be NULL) the index of the
 * least damped mode: the oscillatory one (im > 0) with the smallest damping ratio, or, with no
 * oscillatory mode, the one with the largest real part (*least = 0 when *count = 0). */
int vsm_analysis_modes(size_t dim, const double *A, vsm_mode *modes, size_t *count, size_t *least);

/* Participation factors of count modes of A (eigenvalues of A, e.g. from vsm_analysis_modes;
 * each is matched to the nearest eigenvalue not matched yet): pf[k*dim + s] = |v_s w_s| /
 * sum_r |v_r w_r| for mode k, v its right and w its left eigenvector (a row of V^{-1}). A
 * mode's factors sum to 1 and say how much each state takes part in it (for a repeated
 * eigenvalue the split among its copies is arbitrary). VSM_ENOCONV when the eigenvectors are
 * (nearly) dependent, A defective. */
int vsm_analysis_participation(size_t dim, const double *A, const vsm_mode *modes,
                               size_t count, double *pf);

/* Index of the least damped of count modes, by the rule above. */
size_t vsm_least_damped(const vsm_mode *modes, size_t count);

/* The rightmost characteristic roots of x' = A0 x(t) + A1 x(t - tau) (dim x dim row-major),
 * tau >= 0, one per conjugate pair (im >= 0), real part descending (ties: im descending); the
 * zero root is left out when A0 + A1 is singular (the rotational mode). Up to max_roots are
 * written to roots (may be NULL when max_roots = 0), *count receives the number written.
 * cheb: collocation degree, 0 for VSM_DDE_CHEB_DEFAULT (4..VSM_DDE_CHEB_MAX; the starting
 * degree when polish refines it); polish: Newton on the max(max_roots, 2) rightmost roots.
 * tau = 0 (or A1 = 0) gives the eigenvalues of A0 + A1 (polished = 0). alpha (may be NULL)
 * receives the spectral abscissa (max real part over all roots but the zero root; -inf if
 * there is none). */
int vsm_dde_roots(size_t dim, const double *A0, const double *A1, double tau, int cheb,
                  int polish, vsm_dde_root *roots, size_t max_roots, size_t *count,
                  double *alpha);

/* Newton's method on det(Delta(s)) from s0 = (*re, *im): at most 50 iterations, stops when the
 * step is below 1e-14 (1 + |s|). Returns VSM_OK (converged; *re, *im updated), VSM_ENOCONV
 * (no convergence; *re, *im unchanged) or VSM_EINVAL/VSM_ENOMEM. *step (may be NULL) receives
 * the last step size. */
int vsm_dde_newton(size_t dim, const double *A0, const double *A1, double tau, double *re,
                   double *im, double *step);

/* The critical delay: the smallest tau in (0, tau_max] at which the spectral abscissa
 * alpha(tau) reaches 0 from below, found by scanning `grid` equal intervals (0 for
 * VSM_DDE_SCAN_DEFAULT; a local maximum of alpha near 0 between grid points is also searched,
 * by golden section) and bisecting the first bracket down to VSM_DDE_TAU_TOL (the reported tau
 * is the secant interpolate inside the final bracket; omega is |im| of the rightmost root
 * there). If alpha(0) >= 0 the system is unstable without delay: found = 1, tau = 0, omega =
 * |im| of the rightmost eigenvalue. alpha uses Newton-polished roots. */
int vsm_dde_critical_delay(size_t dim, const double *A0, const double *A1, double tau_max,
                           int cheb, int grid, vsm_critical_delay *out);

#endif
