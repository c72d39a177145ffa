/* vsm_law: the grid-forming laws a node can follow (nodes[].type), behind one small interface.
 *
 * Every law has theta' = omega (the frequency deviation, rotating frame), the network coupling
 * P_e = S (vsm_model.h), its set-point P (with its disturbances) and the reference-tracking
 * controller u = -Kp (omega - omega_ref) - Ki z, z' = (omega - omega_ref) - z / tau (u = 0,
 * no z, for "none"). The laws:
 *   vsm    M omega' + D omega = P - P_e + u                                (the paper's model)
 *   droop  tau_f omega' = -omega + mp (P - P_e + u);  tau_f = 0: omega = mp (P - P_e + u),
 *          with the PI solved in closed form: omega = mp (P - P_e + Kp omega_ref - Ki z) / (1 + mp Kp)
 *   dvoc   omega = omega_c + (eta / v_set^2) (P - P_e + u), omega_c the reference as this node
 *          receives it; with the PI: omega = omega_c + g (P - P_e - Ki z) / (1 + g Kp), g = eta / v_set^2
 *   sg     M omega' + D omega = p_m - P_e,  T_g p_m' = P + u - p_m - omega / R
 * A law is "algebraic" when omega is not a state but a function of P_e (droop with tau_f = 0,
 * dvoc): its angle rate depends on the neighbours' angles at the same RK4 stage, so an exact
 * distributed step exchanges every stage's angle (four rounds, vsm_rk4.h).
 *
 * Adding a law is adding a file numerics/vsm_law_<name>.c with its vsm_law and an entry in
 * vsm_law.c's table: the integrator, the equilibrium, the node process, the scenario parser
 * and the small-signal analysis (vsm_analysis.h) use only this interface.
 *
 * For the analysis a law names its states (`states`: theta always, z with the PI, and its own:
 * omega where it is not algebraic, the governor's p_m) and gives the analytic derivative of
 * its rates (`tangent`). Every law here is affine in its states, the coupling S and omega_ref
 * (the one nonlinearity, sin in S, belongs to the network), so the derivative holds at every
 * operating point; a law that is not would need the point passed to `tangent`. */
#ifndef VSM_LAW_H
#define VSM_LAW_H

#include <stddef.h>

#include "vsm_model.h"

/* The components of a node's state, the fields of vsm_node_state in order; a state mask has
 * bit VSM_X_BIT(k) set for each component k that is a state. */
enum { VSM_X_THETA = 0, VSM_X_OMEGA = 1, VSM_X_Z = 2, VSM_X_PM = 3, VSM_N_X = 4 };
#define VSM_X_BIT(k) (1u << (k))

/* A scenario key of a law: nodes[].<key>, stored at params + offset (a double). */
typedef struct {
  const char *key;
  size_t offset;   /* offsetof(vsm_node_params, ...) */
  int strict;      /* 1: must be > 0; 0: must be >= 0 */
  const char *unit; /* for help texts */
} vsm_law_param;

typedef struct {
  const char *name;                /* nodes[].type */
  const vsm_law_param *params;     /* its keys, NULL-key terminated */
  /* whether omega is algebraic (not a state) for these parameters */
  int (*algebraic)(const vsm_node_params *p);
  /* dydt for the state y: dydt->theta is the frequency (the angle rate) at y, u the control
   * effort at that frequency; the caller fills z' (the controller is shared) */
  void (*rates)(const vsm_node_params *p, const vsm_node_state *y, double P, double S,
                double omega_ref, vsm_node_state *dydt);
  /* the steady state at a common frequency Omega with reference omega_ref:
   * P_e = P - alpha Omega + gamma omega_ref (the controller's share is added by the caller) */
  void (*steady)(const vsm_node_params *p, double *alpha, double *gamma);
  /* weight of the node in the centre of inertia (its inertia or equivalent; 0 for none) */
  double (*inertia)(const vsm_node_params *p);
  /* the state at rest with set-point P, angle theta, omega = z = 0 */
  void (*rest)(const vsm_node_params *p, double P, double theta, vsm_node_state *y);
  /* the p_m column of trajectory.csv: the mechanical power (sg: its governor state) */
  double (*p_m)(const vsm_node_state *y, double P);
  /* omega' from what trajectory.csv reports (omega, the p_m column, p_e, u); NAN where omega
   * is algebraic (its rate is not a function of the row) */
  double (*accel)(const vsm_node_params *p, double omega, double p_m, double p_e, double u);
  /* its own states besides theta and the controller's z: VSM_X_BIT(VSM_X_OMEGA) where omega
   * is not algebraic (so exactly when `algebraic` is 0), VSM_X_BIT(VSM_X_PM) for a governor */
  unsigned (*states)(const vsm_node_params *p);
  /* the derivative of `rates` along the direction (dy, dS, dref) of (y, S, omega_ref):
   * d->theta (the frequency), d->omega and d->pm as `rates` fills them (0 where they are not
   * states); the caller fills d->z. Components of dy that are not states are ignored. It
   * mirrors `rates` operation by operation, so the analysis' matrices for the vsm law are
   * the same numbers as when it was written out by hand. */
  void (*tangent)(const vsm_node_params *p, const vsm_node_state *dy, double dS, double dref,
                  vsm_node_state *d);
} vsm_law;

extern const vsm_law vsm_law_vsm, vsm_law_droop, vsm_law_dvoc, vsm_law_sg;

/* dvoc's gain g = eta / v_set^2, rad/s per pu (infinite when v_set is too small for it). */
double vsm_law_dvoc_gain(const vsm_node_params *p);

/* Entries a law may share: never / always algebraic; at rest: theta, every other state 0; the
 * p_m column is the set-point P. */
int vsm_law_never(const vsm_node_params *p);
int vsm_law_always(const vsm_node_params *p);
void vsm_law_rest_plain(const vsm_node_params *p, double P, double theta, vsm_node_state *y);
double vsm_law_p_m_setpoint(const vsm_node_state *y, double P);

/* The law with this id (VSM_LAW_VSM for anything out of range). */
const vsm_law *vsm_law_get(vsm_law_id id);
/* The law named `name`, or NULL. */
const vsm_law *vsm_law_find(const char *name, vsm_law_id *id);
/* "vsm", "droop", "dvoc", "sg" */
const char *vsm_law_name(vsm_law_id id);
/* Whether node p's omega is algebraic (its law says, for its parameters). */
int vsm_law_is_algebraic(const vsm_node_params *p);
/* The steady-state sensitivity of a node's primary law: at a common frequency Omega,
 * P_e = P - alpha Omega + gamma omega_ref (vsm: alpha = D; droop: 1/mp; dvoc: alpha = gamma =
 * v_set^2 / eta; sg: D + 1/R). The synchronous frequency is defined by the primary laws, as
 * D_i Omega = P_i - P_e,i defines it for the vsm law (issue 10): the reference-tracking PI is
 * left out (its washout share, Kp + Ki tau, matters only where Omega != omega_ref). */
void vsm_law_steady(const vsm_node_params *p, double *alpha, double *gamma);
/* COI weight (vsm_law.inertia). */
double vsm_law_inertia(const vsm_node_params *p);
/* The initial state of a node at rest (theta, omega = 0, z = 0, the law's other states). */
void vsm_law_rest(const vsm_node_params *p, double P, double theta, vsm_node_state *y);
/* omega' of node p from its trajectory row (vsm_law.accel). */
double vsm_law_accel(const vsm_node_params *p, double omega, double p_m, double p_e, double u);
/* The p_m column for state y and set-point P. */
double vsm_law_p_m(const vsm_node_params *p, const vsm_node_state *y, double P);

/* What trajectory.csv reports of a node at the start of a step: its frequency `freq` (the
 * stage-1 angle rate, vsm_rk4's k[0].theta: omega itself for a dynamic law), the control
 * effort at that frequency and the p_m column. */
void vsm_law_report(const vsm_node_params *p, const vsm_node_state *y, double P, double freq,
                    double omega_ref, double *omega, double *u, double *p_m);

/* --- the linearisation (vsm_analysis) ----------------------------------------------------- */

/* The state components of node p (a mask of VSM_X_BIT): theta, its law's states, and z under
 * pi_washout. */
unsigned vsm_law_states(const vsm_node_params *p);
/* Component k (VSM_X_THETA..VSM_X_PM) of a state. */
double *vsm_law_component(vsm_node_state *y, int k);
/* "theta", "omega", "z", "p_m" for component k (NULL out of range). */
const char *vsm_law_state_name(int k);
/* The derivative of vsm_model_rhs along (dy, dS, dref): the law's tangent and the
 * controller's z' = (theta' - omega_ref) - z / tau (d->z = 0 without the PI). */
void vsm_law_tangent(const vsm_node_params *p, const vsm_node_state *dy, double dS, double dref,
                     vsm_node_state *d);
/* The tangent of the controller's u = -Kp (omega - omega_ref) - Ki z (0 without the PI), for
 * the laws' tangents: dy->omega the direction of the frequency. */
double vsm_law_du(const vsm_node_params *p, const vsm_node_state *dy, double dref);

#endif
