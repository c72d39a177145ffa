/* vsm_model: one generator of the second-order Kuramoto (swing) network, in the synchronous
 * rotating frame, with an optional PI frequency controller with washout (paper, Sec. III-IV):
 *
 *   theta_i' = omega_i
 *   M_i omega_i' = P_i - D_i omega_i - S_i + u_i,   S_i = sum_j K_ij sin(theta_i - theta_j - phi_ij)
 *   z_i' = (omega_i - omega_ref) - z_i / tau_i        (pi_washout only; z stays 0 otherwise)
 *   u_i = -Kp_i (omega_i - omega_ref) - Ki_i z_i      (pi_washout only; u = 0 otherwise)
 *
 * The damping acts on the deviation from nominal (the physical term), the controller on the
 * deviation from the broadcast reference; with omega_ref = 0 both are the paper's Delta omega.
 * The right-hand side of one node depends on the others only through S_i, which is why a
 * node can be integrated in its own process from the neighbours' angles alone. phi_ij = phi_ji
 * (rad, default 0) is the phase shift of a lossy line: with it sum_i S_i != 0, so the network
 * settles at a synchronous frequency Omega != 0 in general (vsm_equilibrium.h).
 *
 * That is the "vsm" law. A node may follow another grid-forming law instead (nodes[].type:
 * droop, dvoc, a synchronous machine with a governor); vsm_law.h defines them. Every law
 * shares theta' = omega, the coupling S_i and the controller u_i above; with an algebraic law
 * (droop with tau_f = 0, dvoc) omega is a function of S_i, so the angle rate depends on the
 * neighbours' angles at the same instant. */
#ifndef VSM_MODEL_H
#define VSM_MODEL_H

#include <stddef.h>

typedef enum { VSM_CTRL_NONE = 0, VSM_CTRL_PI_WASHOUT = 1 } vsm_controller;

/* The grid-forming law of a node (nodes[].type); vsm_law.h has one entry per law. */
typedef enum {
  VSM_LAW_VSM = 0,   /* "vsm": M w' + D w = P - P_e + u */
  VSM_LAW_DROOP = 1, /* "droop": tau_f w' = -w + mp (P - P_e + u); tau_f = 0: w = mp (...) */
  VSM_LAW_DVOC = 2,  /* "dvoc": w = w_c + eta / v_set^2 (P - P_e + u), w_c the received reference */
  VSM_LAW_SG = 3,    /* "sg": M w' + D w = p_m - P_e, T_g p_m' = P + u - p_m - w / R */
  VSM_N_LAWS = 4
} vsm_law_id;

typedef struct {
  double M;             /* inertia, pu s^2/rad (> 0; vsm, sg) */
  double D;             /* damping, pu s/rad (>= 0; vsm, sg) */
  double Kp;            /* proportional gain, pu s/rad (>= 0) */
  double Ki;            /* integral gain, pu/rad (>= 0) */
  double tau;           /* washout time constant, s (> 0 when pi_washout) */
  vsm_controller ctrl;  /* controller law */
  vsm_law_id law;       /* grid-forming law (0: vsm, so zeroed params are today's model) */
  double mp;            /* droop: rad/s per pu (> 0) */
  double tau_f;         /* droop: power-measurement filter, s (>= 0; 0 = algebraic) */
  double eta;           /* dvoc: gain (> 0) */
  double v_set;         /* dvoc: voltage set-point, pu (> 0) */
  double R;             /* sg: governor droop, rad/s per pu (> 0) */
  double T_g;           /* sg: governor time constant, s (> 0) */
} vsm_node_params;

typedef struct {
  double theta; /* angle in the rotating frame, rad */
  double omega; /* frequency deviation from nominal, rad/s (a state of vsm, sg and droop with
                   tau_f > 0; for the algebraic laws not a state: held, never integrated) */
  double z;     /* washout integrator state, rad */
  double pm;    /* sg: mechanical power from the governor, pu (0 for the other laws) */
} vsm_node_state;

/* Control effort u (pu) for the state and reference omega_ref (rad/s): y->omega must be the
 * node's frequency (for an algebraic law, vsm_model_rhs's dydt->theta at that state). */
double vsm_model_u(const vsm_node_params *p, const vsm_node_state *y, double omega_ref);

/* Time derivative of the node's own states, for set-point power P (pu), coupling sum S (pu)
 * and reference omega_ref (rad/s), by the node's law (vsm_law.h). dydt->theta is the node's
 * frequency at this state in every law; dydt->omega is 0 where omega is not a state. */
void vsm_model_rhs(const vsm_node_params *p, const vsm_node_state *y, double P, double S,
                   double omega_ref, vsm_node_state *dydt);

/* S_i = sum_k K[k] sin(theta_i - theta_nb[k]) over the k neighbours, summed in array order
 * (every caller sums in the same order, so distributed and central runs agree bit for bit). */
double vsm_coupling_sum(double theta_i, size_t k, const double *K, const double *theta_nb);

/* S_i = sum_k K[k] sin(theta_i - theta_nb[k] - phi[k]), phi[k] in rad; phi NULL means all 0.
 * (x - 0.0 == x for every finite x, so with phi = 0 this equals vsm_coupling_sum bit for bit.) */
double vsm_coupling_sum_phi(double theta_i, size_t k, const double *K, const double *phi,
                            const double *theta_nb);

#endif
