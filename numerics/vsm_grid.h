/* vsm_grid: from an AC power network to the second-order Kuramoto (swing) network of its
 * generators: the bus admittance matrix, a Newton-Raphson AC power flow, and the Kron
 * reduction to the generators' internal nodes (the classical model, as in Nishikawa & Motter,
 * NJP 17 015012 (2015), "effective network" model).
 *
 * Equations (per unit on baseMVA; angles in radians):
 *  - Ybus as MATPOWER's makeYbus builds it: for a branch with series impedance r + jx, total
 *    line charging b, tap ratio t (0 means 1) and phase shift s,
 *      ys = 1/(r + jx), a = t e^{js},  Ytt = ys + jb/2,  Yff = Ytt / |a|^2,
 *      Yft = -ys / conj(a),  Ytf = -ys / a;
 *    a bus shunt adds (Gs + jBs)/baseMVA to its diagonal.
 *  - Bus injections S = V conj(Ybus V); the specified S_spec = (sum Pg + j Qg - Pd - j Qd)/base.
 *  - Loads become constant admittances y_L = (Pd - j Qd)/baseMVA/Vm^2 at their buses.
 *  - Internal EMF E = V_t + j x'_d conj(S_g / V_t), S_g = (Pg + j Qg)/baseMVA.
 *  - Each internal node joins its terminal bus through 1/(j x'_d); with g the internal nodes and
 *    b the buses, Y_red = Y_gg - Y_gb Y_bb^-1 Y_bg (GSL complex LU solve).
 *  - K_ij = |E_i||E_j||Y_red,ij|, phi_ij = arg(Y_red,ij) - pi/2,
 *    P_i = Pg_i/baseMVA - |E_i|^2 Re(Y_red,ii); M_i = 2 H_i / w_R, D_i = D_case,i / w_R,
 *    w_R = 2 pi f_ref.
 * At the power flow's solution the angles arg(E_i) solve P_i = sum_j K_ij sin(theta_i - theta_j
 * - phi_ij) exactly: the electrical output of internal node i is Re(E_i conj(sum_j Y_red,ij E_j))
 * and x'_d is lossless.
 *
 * Pure maths: no I/O, no printing. Matrices are dense, row-major double complex arrays. */
#ifndef VSM_GRID_H
#define VSM_GRID_H

#include <complex.h>
#include <stddef.h>

enum { VSM_GRID_PQ = 1, VSM_GRID_PV = 2, VSM_GRID_REF = 3 };

typedef struct {
  int type;      /* VSM_GRID_PQ, _PV or _REF (isolated buses are left out by the caller) */
  double Pd, Qd; /* load, MW and MVAr */
  double Gs, Bs; /* shunt, MW and MVAr consumed at V = 1 pu */
  double Vm;     /* voltage magnitude, pu */
  double Va;     /* voltage angle, rad */
} vsm_grid_bus;

typedef struct {
  size_t f, t;    /* from and to bus indices */
  double r, x, b; /* series resistance and reactance, total line charging, pu */
  double ratio;   /* off-nominal tap ratio at the from end (0 means 1) */
  double shift;   /* phase shift, rad */
} vsm_grid_branch;

typedef struct {
  size_t bus;    /* terminal bus index */
  double Pg, Qg; /* output, MW and MVAr */
  double Vg;     /* voltage set point, pu */
  double xd;     /* transient reactance x'_d, pu on baseMVA, > 0 */
  double H;      /* inertia constant, s, > 0 */
  double D;      /* damping as in the case data, pu */
} vsm_grid_gen;

typedef struct {
  double baseMVA;   /* MVA */
  size_t nb, nl, ng; /* buses, in-service branches, in-service generators */
  vsm_grid_bus *bus;
  vsm_grid_branch *br;
  vsm_grid_gen *gen;
} vsm_grid;

typedef struct {
  int iterations;  /* Newton iterations used */
  double mismatch; /* largest |dP|, |dQ| at the end, pu */
  size_t n_pv_as_pq; /* PV buses without a generator, solved as PQ */
} vsm_grid_pf_info;

/* Ybus [nb*nb]. Returns VSM_OK, or VSM_EINVAL for a branch with a zero series impedance or a
 * bus index out of range (*bad, if set, gets the branch index). */
int vsm_grid_ybus(const vsm_grid *g, double complex *Y, size_t *bad);

/* The largest bus power mismatch max_i max(|dP_i|, |dQ_i|) (pu) of the buses' Vm, Va and the
 * generators' Pg, Qg; *worst (if set) gets that bus's index. */
double vsm_grid_mismatch(const vsm_grid *g, const double complex *Y, size_t *worst);

/* Newton-Raphson AC power flow in polar coordinates, from the buses' Vm and Va. The first REF
 * bus keeps its angle (further REF buses are PV); generator buses hold the first generator's
 * Vg; PV buses without a generator are PQ; Q limits are not enforced. On success the buses'
 * Vm, Va are the solution, the slack bus's first generator takes the slack Pg, and the
 * reactive output of each generator bus is split equally among its generators. Returns VSM_OK,
 * VSM_EINVAL (no REF bus with a generator), VSM_ENOCONV (no convergence to tol in maxit
 * iterations, or a singular Jacobian), VSM_ENOMEM. */
int vsm_grid_powerflow(vsm_grid *g, const double complex *Y, double tol, int maxit,
                       vsm_grid_pf_info *info);

/* 0 when every bus is connected to bus 0 through branches; otherwise 1 with *unreached the
 * first bus that is not. VSM_ENOMEM on allocation failure. */
int vsm_grid_islanded(const vsm_grid *g, size_t *unreached);

/* Loads as admittances, EMFs and the Kron reduction: E[ng], Yred[ng*ng]. Returns VSM_OK,
 * VSM_EINVAL (a generator with x'_d <= 0, a bus with Vm <= 0, or a singular Y_bb), VSM_ENOMEM. */
int vsm_grid_reduce(const vsm_grid *g, const double complex *Y, double complex *E,
                    double complex *Yred);

/* The swing network: K, phi [ng*ng] (zero diagonal), P, M, D [ng] (see the top comment).
 * ref_freq in Hz. */
void vsm_grid_swing(const vsm_grid *g, double ref_freq, const double complex *E,
                    const double complex *Yred, double *K, double *phi, double *P, double *M,
                    double *D);

#endif
