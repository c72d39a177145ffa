/* vsm_scenario: the scenario file (JSON, parsed with cJSON) and its validation.
 *
 * A scenario is validated completely before any process starts: every rule broken is reported
 * as one line naming the file, the field and the rule, e.g.
 *   scenarios/x.json: nodes[2].M must be > 0 (got -1)
 * Schema (README.md documents it for users):
 *   name (string), dt (> 0), t_end (>= dt, a whole number of steps), output_interval (a whole
 *   number of steps), controller ("none" | "pi_washout"), omega_ref (number, default 0),
 *   nodes: [{id (positive integer, unique), M (> 0), D (>= 0), P, Kp, Ki (>= 0), tau (> 0)}],
 *     Kp, Ki, tau required when controller is pi_washout, optional (ignored) otherwise;
 *   coupling: {"all_to_all": K0} | {"edges": [{"i", "j", "K"}]} (symmetric, K > 0, no self loops,
 *     no duplicates);
 *   disturbances: [{t (on the step grid, 0 <= t <= t_end), node (an id), dP, balanced (bool,
 *     default true)}];
 *   allow_imbalance (bool, default false): otherwise sum of P must be 0 (|sum| <= 1e-9).
 * Unknown keys are refused (a typo must not silently change a study). */
#ifndef VSM_SCENARIO_H
#define VSM_SCENARIO_H

#include <stdbool.h>
#include <stddef.h>

#include "vsm_model.h"

typedef struct {
  unsigned id; /* user-visible node id, positive */
  double M;    /* inertia, pu s^2/rad */
  double D;    /* damping, pu s/rad */
  double P;    /* base mechanical power, pu */
  double Kp;   /* proportional gain, pu s/rad (0 when controller is none) */
  double Ki;   /* integral gain, pu/rad (0 when controller is none) */
  double tau;  /* washout time constant, s (1 when controller is none) */
} vsm_scn_node;

typedef struct {
  double t;      /* time, s (as written in the file) */
  long step;     /* t / dt, exact */
  size_t node;   /* index into nodes[] */
  double dP;     /* step size, pu */
  bool balanced; /* remove the mean over all nodes */
} vsm_scn_disturbance;

typedef struct {
  char *path;             /* file the scenario came from (label in messages) */
  char *name;             /* "name" */
  double dt;              /* s */
  double t_end;           /* s */
  double output_interval; /* s */
  double omega_ref;       /* rad/s */
  vsm_controller controller;
  bool allow_imbalance;
  size_t n;            /* number of nodes, >= 2 */
  vsm_scn_node *nodes; /* [n], in file order */
  double *K;           /* [n*n] symmetric coupling, row-major by node index, zero diagonal */
  size_t n_dist;
  vsm_scn_disturbance *dist; /* [n_dist], sorted by step (stable: file order within a step) */
  long steps;                /* t_end / dt */
  long output_every;         /* output_interval / dt */
} vsm_scenario;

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
