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
 * settles at a synchronous frequency Omega != 0 in general (vsm_equilibrium.h). */
#ifndef VSM_MODEL_H
#define VSM_MODEL_H

#include <stddef.h>

typedef enum { VSM_CTRL_NONE = 0, VSM_CTRL_PI_WASHOUT = 1 } vsm_controller;

typedef struct {
  double M;             /* inertia, pu s^2/rad (> 0) */
  double D;             /* damping, pu s/rad (>= 0) */
  double Kp;            /* proportional gain, pu s/rad (>= 0) */
  double Ki;            /* integral gain, pu/rad (>= 0) */
  double tau;           /* washout time constant, s (> 0 when pi_washout) */
  vsm_controller ctrl;  /* controller law */
} vsm_node_params;

typedef struct {
  double theta; /* angle in the rotating frame, rad */
  double omega; /* frequency deviation from nominal, rad/s */
  double z;     /* washout integrator state, rad */
} vsm_node_state;

/* Control effort u (pu) for the state and reference omega_ref (rad/s). */
double vsm_model_u(const vsm_node_params *p, const vsm_node_state *y, double omega_ref);

/* Time derivative of the node's own states, for mechanical power P (pu), coupling sum S (pu)
 * and reference omega_ref (rad/s). */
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
