/* vsm_recorder: turns the per-step states of all nodes into the run's outputs, the same way
 * for the DDS coordinator and the in-process reference:
 *   DIR/trajectory.csv  t,node,theta,omega,theta_rel,z,u,p_m,p_e  (every output_interval, plus
 *                       t = 0 and t_end; %.17g, so a run's file is its exact numbers)
 *   DIR/coi.csv         t,omega_coi,rocof at the same samples: the centre-of-inertia frequency
 *                       omega_coi = sum M_i omega_i / sum M_i and its derivative rocof =
 *                       sum M_i omega_i' / sum M_i, omega_i' from the model's right-hand side
 *                       at the sample (its p_m, p_e, u; no finite differences)
 *   DIR/summary.json    metrics, steady-state power sharing, equilibria, status; from the COI
 *                       series of every step: nadir (the signed omega_coi of largest modulus at
 *                       t >= the first disturbance, and its time), rocof_max (largest |rocof|
 *                       there) and omega_coi_final
 * and prints the paper's Table II/III power-sharing table. p_e and theta_rel are computed
 * here from the angles (the same coupling sum, in the same order, as in the nodes). */
#ifndef VSM_RECORDER_H
#define VSM_RECORDER_H

#include <stdint.h>
#include <stdio.h>

#include "vsm_metrics.h"
#include "vsm_plan.h"

typedef struct {
  double theta; /* rad */
  double omega; /* rad/s */
  double z;     /* rad */
  double u;     /* pu */
  double p_m;   /* pu */
} vsm_sample;

typedef struct {
  const vsm_plan *plan;
  char *dir;
  FILE *csv;
  /* called for every row written to trajectory.csv, with exactly its values (DDS runs publish
   * them on the trace topic); NULL: none */
  void (*on_row)(void *ctx, long step, double t, uint32_t node, const double v[7]);
  void *on_row_ctx;
  FILE *coi; /* coi.csv */
  vsm_metrics m;
  double nadir, t_nadir;         /* rad/s, s (NAN before the first sample at t >= t0) */
  double rocof_max, t_rocof_max; /* rad/s^2 (largest |rocof|), s */
  double omega_coi;              /* rad/s, at the last pushed step */
  long prev_step;                /* the previous pushed step (-1: none), for a rocof by difference */
  double prev_w_coi;             /* its COI frequency */
  double *theta_rel, *omega, *pe, *nbuf; /* [n] scratch (nbuf: max degree) */
  vsm_sample *last;                      /* [n] last pushed sample */
  long last_step;                        /* -1 before the first push */
  long final_step;                       /* the run's last step (always written) */
} vsm_recorder;

/* Divergence: the run is stopped once an angle is this far from the centre of inertia. */
#define VSM_DIVERGED_THETA_REL 50.0

typedef struct {
  uint32_t from, to;   /* sender and receiver node ids */
  unsigned long long count;
  double median, p99;  /* s */
} vsm_link_latency;

/* A reader or writer on a lockstep topic that does not belong to the run (DDS runs). */
typedef struct {
  const char *topic;       /* "vsm_state", ... */
  const char *kind;        /* "reader" or "writer" */
  const char *participant; /* its participant's name, or its GUID if it has no name */
  const char *guid;        /* the participant's GUID */
} vsm_foreign_endpoint;

typedef struct {
  const char *mode;   /* "dds" or "reference" */
  const char *exchange; /* dds: how the neighbours exchange per step ("one-round", "two-round",
                           "four-round" with an algebraic law, "zoh"); NULL: not written */
  const char *status; /* "ok", "aborted", "unstable" */
  const char *reason; /* NULL when ok */
  double wall_seconds;    /* s: the lockstep (DDS: clock start to the last step), or the solve */
  double startup_seconds; /* s: launch to clock start (DDS runs); < 0 = not applicable */
  uint32_t run_id; /* 0 for the reference */
  size_t n_latency;
  const vsm_link_latency *latency; /* observed real message latency per link (DDS runs) */
  /* or, where latency is NULL, link k < n_latency from latency_get(latency_ctx, k, &l) */
  void (*latency_get)(const void *ctx, size_t k, vsm_link_latency *out);
  const void *latency_ctx;
  unsigned long long dropped_foreign, dropped_invalid; /* samples dropped and not used */
  size_t n_foreign;
  const vsm_foreign_endpoint *foreign; /* DDS runs: foreign endpoints seen on lockstep topics */
  const struct vsm_event_log_s *events; /* applied events (NULL: none listed) */
} vsm_recorder_final;

/* Create DIR (and parents) and open trajectory.csv. One line in err on failure. */
int vsm_recorder_open(vsm_recorder *r, const vsm_plan *plan, const char *dir, char *err,
                      size_t errlen);
/* All nodes' samples at step (consecutive from 0). Returns VSM_EUNSTABLE (after recording the
 * step) when the run has lost synchronism: a pole slip (two coupled nodes more than pi apart),
 * |theta_rel| > VSM_DIVERGED_THETA_REL, or a non-finite state. */
int vsm_recorder_push(vsm_recorder *r, long step, const vsm_sample *rows);
/* The run ends at `step` instead of the scenario's t_end (a stop, or an open-ended run). */
void vsm_recorder_set_final(vsm_recorder *r, long step);
/* Write summary.json and close the CSV. */
int vsm_recorder_finish(vsm_recorder *r, const vsm_recorder_final *fin, char *err, size_t errlen);
/* The steady-state power-sharing table at the last pushed step (paper Tables II/III). */
void vsm_recorder_print_table(const vsm_recorder *r, FILE *out);
void vsm_recorder_free(vsm_recorder *r);
/* About how many bytes a run's trajectory.csv takes (about 160 per row: one row per node per
 * output sample), so that a run far too large can be refused before it starts. */
double vsm_recorder_estimate_bytes(double steps, long output_every, size_t n_nodes);
/* Runs whose estimate exceeds this are refused unless --force-size is given. */
#define VSM_OUTPUT_LIMIT 1e10 /* bytes (10 GB) */

/* mkdir -p; 0 or -1 with errno. */
int vsm_mkdir_p(const char *dir);

#endif
