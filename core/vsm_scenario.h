/* vsm_scenario: the scenario file (JSON, parsed with cJSON) and its validation.
 *
 * A scenario is validated completely before any process starts: every rule broken is reported
 * as one line naming the file, the field and the rule, e.g.
 *   scenarios/x.json: nodes[2].M must be > 0 (got -1)
 * Schema (README.md documents it for users):
 *   name (string), dt (> 0), t_end (>= dt, a whole number of steps), output_interval (a whole
 *   number of steps), controller ("none" | "pi_washout"), omega_ref (number, default 0),
 *   nodes: [{id (positive integer, unique), type ("vsm" default | "droop" | "dvoc" | "sg"),
 *     the type's keys (vsm: M > 0, D >= 0; droop: mp > 0, tau_f >= 0; dvoc: eta > 0,
 *     v_set > 0; sg: M > 0, D >= 0, R > 0, T_g > 0; another type's key is refused), P,
 *     controller (overrides the scenario's), Kp, Ki (>= 0), tau (> 0)}],
 *     Kp, Ki, tau required when the node's controller is pi_washout, optional (ignored) otherwise;
 *   coupling: {"all_to_all": K0, "phi": x} | {"edges": [{"i", "j", "K", "phi"}]} (symmetric,
 *     K > 0, no self loops, no duplicates; phi rad, default 0, |phi| < pi/2: the coupling is
 *     K_ij sin(theta_i - theta_j - phi_ij), phi_ij = phi_ji);
 *   disturbances: [{t (on the step grid, 0 <= t <= t_end), node (an id), dP, balanced (bool,
 *     default true)}];
 *   allow_imbalance (bool, default false): otherwise the synchronous frequency Omega of the
 *     base powers must be |Omega| <= 1e-4 rad/s (checked by vsm_plan_build, not here).
 *   coupling_mode ("exact" default | "zoh"): zoh holds the neighbours' angles of the step start
 *     over the whole step (one exchange per step, first-order accurate; see vsm_rk4.h).
 *   exchange ("auto" default | "direct" | "relay"): how the nodes' samples travel, each to the
 *     nodes that use it or bundled through the run's relay; auto decides from the
 *     neighbourhood sizes (vsm_route_relay, numerics/vsm_exchange.h).
 *   omega_ref may also be a schedule: one object or a list of objects in increasing t, each
 *     {t, value} (a step to value at t) or {t, ramp_to, over} (linear from the value at t to
 *     ramp_to over `over` > 0 seconds; it must end by the next item's t); t on the step grid,
 *     0 <= t <= t_end. Before the first item omega_ref is 0.
 *   delay (object, optional): {coupling, reference, links: [{from, to, delay}], jitter, loss,
 *     seed}, all seconds except loss (probability in [0, 1)) and seed (non-negative integer,
 *     default 1). coupling, reference and every links[].delay are >= 0 and whole multiples of
 *     dt (otherwise the error names the nearest valid values); jitter >= 0 (need not be a
 *     multiple); links name existing neighbours (from = sender, to = receiver), once each.
 * Unknown keys are refused (a typo must not silently change a study). */
#ifndef VSM_SCENARIO_H
#define VSM_SCENARIO_H

#include <stdbool.h>
#include <stddef.h>

#include "vsm_exchange.h"
#include "vsm_model.h"

typedef struct {
  unsigned id; /* user-visible node id, positive */
  double P;    /* base mechanical power, pu */
  /* the model: law ("type", default vsm) and its keys (M, D are 0 for laws without them), its
   * controller (its own "controller" key, else the scenario's) with Kp, Ki (0) and tau (1)
   * when that is none */
  vsm_node_params prm;
} vsm_scn_node;

typedef struct {
  double t;      /* time, s (as written in the file) */
  long step;     /* t / dt, exact */
  size_t node;   /* index into nodes[] */
  double dP;     /* step size, pu */
  bool balanced; /* remove the mean over all nodes */
} vsm_scn_disturbance;

typedef struct {
  size_t from, to; /* node indices: sender, receiver (neighbours) */
  double delay;    /* s */
  long steps;      /* delay / dt */
} vsm_scn_link_delay;

/* Communication delay model (simulated time, deterministic). */
typedef struct {
  double coupling;        /* s, default 0 */
  long coupling_steps;    /* coupling / dt */
  double reference;       /* s, default 0 */
  long reference_steps;   /* reference / dt */
  size_t n_links;
  vsm_scn_link_delay *links; /* per directed link overrides, file order */
  double jitter;          /* s, >= 0 */
  double loss;            /* probability in [0, 1) */
  unsigned long long seed; /* default 1 */
} vsm_scn_delay;

typedef struct {
  double t;      /* s, on the step grid */
  long step;     /* t / dt */
  int ramp;      /* 0: step to value at t; 1: ramp to value over `over` */
  double value;  /* rad/s: the new value, or the ramp's end value */
  double over;   /* s, ramp duration (> 0), 0 for steps */
} vsm_scn_ref_point;

typedef struct {
  char *path;             /* file the scenario came from (label in messages) */
  char *name;             /* "name" */
  double dt;              /* s */
  double t_end;           /* s */
  double output_interval; /* s */
  double omega_ref;       /* rad/s when a number; 0 when omega_ref is a schedule */
  vsm_controller controller;
  bool allow_imbalance;
  bool zoh;            /* coupling_mode "zoh": neighbours' angles held over each step */
  vsm_route route;     /* "exchange": auto (default), direct, or through the relay */
  size_t n;            /* number of nodes, >= 2 */
  vsm_scn_node *nodes; /* [n], in file order */
  double *K;           /* [n*n] symmetric coupling, row-major by node index, zero diagonal */
  double *phi;         /* [n*n] symmetric phase shifts, rad (0 where there is no edge);
                          NULL when none is given (not lossy) */
  bool lossy;          /* some phi != 0 */
  size_t n_dist;
  vsm_scn_disturbance *dist; /* [n_dist], sorted by step (stable: file order within a step) */
  long steps;                /* t_end / dt */
  long output_every;         /* output_interval / dt */
  vsm_scn_delay delay;       /* all zero when the "delay" key is absent (seed 1) */
  size_t n_ref;              /* omega_ref schedule items (0 when omega_ref is a number) */
  vsm_scn_ref_point *ref;    /* [n_ref], increasing t */
} vsm_scenario;

/* Delay in steps of the directed link from node index `from` to node index `to` (the
 * per-link override if there is one, else the coupling delay). */
long vsm_scenario_link_delay_steps(const vsm_scenario *s, size_t from, size_t to);

/* Parse and validate JSON text. label names the source in messages (usually the path). On
 * error returns VSM_EINVAL (or VSM_ENOMEM) and writes one line, without a trailing newline,
 * to err. On success *s owns its memory; release with vsm_scenario_free(). */
int vsm_scenario_parse(const char *text, size_t len, const char *label, vsm_scenario *s,
                       char *err, size_t errlen);

/* Read a file and parse it (VSM_EIO with a message if it cannot be read). */
int vsm_scenario_load(const char *path, vsm_scenario *s, char *err, size_t errlen);

void vsm_scenario_free(vsm_scenario *s);

/* Index of the node with this id, or -1. */
long vsm_scenario_index_of(const vsm_scenario *s, unsigned id);

/* Node i's model parameters. */
void vsm_scenario_node_params(const vsm_scenario *s, size_t i, vsm_node_params *p);

#endif
