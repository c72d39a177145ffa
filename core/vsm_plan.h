/* vsm_plan: everything a run derives from a validated scenario, computed once and shared by
 * the coordinator (which hands it to the nodes) and the in-process reference (which uses it
 * directly), so both start from the very same numbers:
 *   - per-node model parameters and the adjacency in CSR form (neighbours in index order: the
 *     summation order of the coupling everywhere);
 *   - the initial angles: the synchronous equilibrium of the base powers, COI gauge;
 *   - the disturbance schedule flattened to per-node power increments at exact steps;
 *   - the post-disturbance equilibrium (for the summary), when one exists.
 * The equilibrium is the synchronous state (vsm_equilibrium_solve_sync): angles and a common
 * frequency Omega with D_i Omega = P_i - P_e,i(theta). Lossless, Omega = sum P / sum D; with
 * phase shifts (lossy lines) it follows from the angles. Without allow_imbalance a base state
 * with |Omega| > VSM_PLAN_OMEGA_TOL is refused (the message gives Omega). With it (or with a
 * small Omega) the run starts at the equilibrium angles and omega = 0, as the paper's flat
 * start and as before phase shifts existed: the network then settles to the drift at Omega,
 * which the summary reports as synchronous_frequency. */
#ifndef VSM_PLAN_H
#define VSM_PLAN_H

#include <stdbool.h>
#include <stddef.h>

#include "vsm_delay.h"
#include "vsm_equilibrium.h"
#include "vsm_exchange.h"
#include "vsm_scenario.h"

typedef struct {
  long step;   /* applies from this step on */
  size_t node; /* node index */
  double dP;   /* increment of P, pu */
  size_t src;  /* index of the disturbance in the scenario (or injected request) */
} vsm_plan_event;

typedef struct {
  const vsm_scenario *s;
  size_t n;
  vsm_node_params *params; /* [n] */
  size_t *nb_off;          /* [n+1] */
  size_t *nb_idx;          /* [nb_off[n]] */
  double *nb_K;            /* [nb_off[n]] */
  double *nb_phi;          /* [nb_off[n]] phase shift of each edge, rad */
  long *nb_delay;          /* [nb_off[n]] delay in steps of link nb_idx[e] -> i */
  bool has_delay;          /* any link delay, jitter or loss (else the exact coupling) */
  long ref_delay;          /* reference delay, steps */
  vsm_exchange exchange;   /* how the nodes exchange angles: decided here, once (vsm_exchange.h) */
  bool relay;              /* the samples travel through the run's relay (vsm_route_relay) */
  char relay_why[96];      /* why (or why not), for the coordinator's log */
  double *theta0;          /* [n] initial angles, rad */
  double *coi_w;           /* [n] centre-of-inertia weights: each law's inertia (vsm, sg: M;
                              droop: tau_f / mp; dvoc: 0), all 1 when they sum to 0 */
  double *P0;              /* [n] base powers, pu */
  vsm_equilibrium_info eq0;
  double Omega0;          /* synchronous frequency of the base powers, rad/s */
  bool have_final_eq;     /* a post-disturbance equilibrium exists */
  double *theta_final_eq; /* [n] its COI-relative angles, rad */
  double Omega_final;     /* its synchronous frequency, rad/s (NAN when there is none) */
  size_t n_ev, cap_ev;
  vsm_plan_event *ev; /* flattened, by step, then insertion order, then node index */
  double t_first;     /* time of the first disturbance, s (0 if none) */
  size_t n_ovr, cap_ovr;
  struct {
    long step;    /* from this step on */
    double value; /* rad/s */
  } *ovr;         /* run-time omega_ref overrides, by step: they replace the schedule */
  size_t n_dist;  /* disturbances added (scenario and run time) */
} vsm_plan;

/* Build the plan. On error (no synchronous start) returns VSM_ENOSYNC/VSM_ENOMEM with one line
 * in err naming the scenario file. */
int vsm_plan_build(const vsm_scenario *s, vsm_plan *plan, char *err, size_t errlen);
void vsm_plan_free(vsm_plan *plan);

/* The broadcast reference omega_ref (the scenario's schedule) at t_n, t_n + h/2, t_n + h for
 * step n >= 0. A value that changes at t (a schedule step or a run-time change) belongs only
 * to the steps that start at or after t: at t_n + h a step uses the left limit, so RK4 never
 * integrates across a jump and stays fourth order (ramps are continuous: unaffected). */
void vsm_plan_omega_ref(const vsm_plan *plan, long step, double out[3]);

/* The reference a node tracks at step n: the broadcast one of step n - ref_delay, and before
 * t = 0 the value at t = 0. `broadcast` gives the broadcast values of that step (the node
 * passes what the coordinator sent; the reference solver passes vsm_plan_omega_ref). */
long vsm_plan_ref_source(const vsm_plan *plan, long step);

/* The delayed links, one per CSR edge (receiver i, sender nb_idx[e]): out[nb_off[n]]. */
void vsm_plan_links(const vsm_plan *plan, vsm_link *out);

/* Add a power step of dP on node index k from `step` on (balanced: mean removed), after the
 * events already at that step. delta[n] (may be NULL) receives the per-node increments.
 * Returns VSM_OK or VSM_ENOMEM. */
int vsm_plan_add_disturbance(vsm_plan *plan, long step, size_t k, double dP, int balanced,
                             double *delta);
/* Drop every disturbance (a replay brings its own). */
void vsm_plan_clear_disturbances(vsm_plan *plan);
/* From `step` on the broadcast reference is `value` (a run-time change). */
int vsm_plan_add_ref_override(vsm_plan *plan, long step, double value);
/* Drop the power increments after `last_step` (they never applied). */
void vsm_plan_trim(vsm_plan *plan, long last_step);
/* Recompute the post-disturbance equilibrium after disturbances were added. */
void vsm_plan_update_final_eq(vsm_plan *plan);

/* Largest |Omega| (rad/s) of the base powers accepted without allow_imbalance. */
#define VSM_PLAN_OMEGA_TOL 1e-4

/* Solve the synchronous state for powers P[n] under the reference omega_ref: angles theta[n]
 * and *Omega (may be NULL). Each node's law and controller set its steady sensitivity
 * (vsm_law_steady: P_e,i = P_i - alpha_i Omega + gamma_i omega_ref): alpha_i takes the place
 * of D_i in vsm_equilibrium_solve_sync, P_i + gamma_i omega_ref that of P_i, and the COI
 * weights coi_w that of M. */
int vsm_plan_equilibrium(const vsm_plan *plan, const double *P, double omega_ref,
                         double *theta, double *Omega, vsm_equilibrium_info *info);

/* The plan's exchange (plan->exchange) is vsm_exchange_choose of the scenario's zoh, whether
 * some law is algebraic, has_delay, and VSM_EXCHANGE=two-round in the environment (the
 * two-round exchange where one round would do, for comparison); vsm_plan_build decides it. */
/* Whether some node's law is algebraic (droop with tau_f = 0, dvoc): then every RK4 stage's
 * angle is exchanged (four rounds per step) and no one-round exchange. */
int vsm_plan_algebraic(const vsm_plan *plan);

#endif
