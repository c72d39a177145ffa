/* vsm_network: the whole network advanced in one process, the in-process reference solver.
 *
 * It calls exactly the per-node functions of vsm_rk4 that each node process calls (stage by
 * stage for every node), with neighbours' stage angles summed in the same
 * order, so a distributed run reproduces it bit for bit. Adjacency is given in CSR form: the
 * neighbours of node i are nb_idx[nb_off[i] .. nb_off[i+1]) with weights nb_K. With links
 * (vsm_network_set_links) node i couples to the stage angles of the sample of neighbour j that
 * link e = (j -> i) selects at each step (vsm_delay), kept in a per-node history ring; before
 * t = 0 the history is the initial angles. */
#ifndef VSM_NETWORK_H
#define VSM_NETWORK_H

#include <stddef.h>

#include "vsm_delay.h"
#include "vsm_rk4.h"

typedef struct {
  size_t n;
  double h;                  /* step, s */
  const vsm_node_params *p;  /* [n] */
  const size_t *nb_off;      /* [n+1] */
  const size_t *nb_idx;      /* [nb_off[n]] */
  const double *nb_K;        /* [nb_off[n]] pu */
  const double *nb_phi;      /* [nb_off[n]] rad, phase shift of each edge; NULL: all 0 (set
                                after vsm_network_init, like zoh) */
  vsm_node_state *y;         /* [n] current states (owned) */
  double *P;                 /* [n] current mechanical powers, pu (owned) */
  vsm_stage_angles *ang;     /* [n] scratch */
  vsm_rk4_work *w;           /* [n] scratch */
  double *nbuf;              /* [max degree] scratch */
  vsm_link *links;           /* [nb_off[n]] or NULL: exact coupling (no delay) */
  long *src;                 /* [nb_off[n]] sample in use per edge this step */
  long *held_step;           /* [nb_off[n]] which sample held[] holds (-2: none) */
  double *held;              /* [nb_off[n] * 4] stage angles of an older held sample: after a
                                run of losses it may be older than the ring */
  double *theta0;            /* [n] pre-t=0 history */
  double *hist;              /* [n * R * 4] stage angles by node and step */
  long R;                    /* history length (power of two) */
  long step;                 /* steps taken */
  int zoh;                   /* hold neighbours' step-start angles over the step (see vsm_rk4.h) */
} vsm_network;

/* The row of entry k of a CSR layout with n rows (off[n + 1], k < off[n]): the i with
 * off[i] <= k < off[i + 1] (rows without entries are skipped). Binary search. */
size_t vsm_csr_row(const size_t *off, size_t n, size_t k);

/* Set up with initial states y0[n] and powers P0[n]. Pointers p, nb_* must outlive net. */
int vsm_network_init(vsm_network *net, size_t n, double h, const vsm_node_params *p,
                     const size_t *nb_off, const size_t *nb_idx, const double *nb_K,
                     const vsm_node_state *y0, const double *P0);

/* Use delayed links, one per CSR edge e (receiver i, sender nb_idx[e]); copied. */
int vsm_network_set_links(vsm_network *net, const vsm_link *links);

/* Advance every node one step with the reference omega_ref[0..2] at t, t+h/2, t+h:
 * vsm_network_begin (the delayed links' samples of this step, and RK4 stage 1 of every node:
 * from then on vsm_network_frequency holds each node's frequency at the step's start), then
 * vsm_network_finish (stages 2 to 4). The four stages run over all nodes in turn, which is
 * exact for every law; with laws where theta' = omega it is the two rounds' arithmetic. */
void vsm_network_step(vsm_network *net, const double omega_ref[3]);
void vsm_network_begin(vsm_network *net, const double omega_ref[3]);
void vsm_network_finish(vsm_network *net, const double omega_ref[3]);
/* Node i's frequency at the start of the step (after vsm_network_begin), rad/s: its omega, or
 * for an algebraic law the value its law gives at the stage-1 coupling. */
double vsm_network_frequency(const vsm_network *net, size_t i);

/* Coupling sum S_i = p_e of node i at the current angles, pu. */
double vsm_network_pe(const vsm_network *net, size_t i);

void vsm_network_free(vsm_network *net);

/* Per-node increments of a power step of dP on node k: dP on k, minus dP/n on every node when
 * balanced (the paper's mean removal). Node processes and the reference both apply exactly
 * these increments, so P stays bit-identical. */
void vsm_disturbance_delta(size_t n, size_t k, double dP, int balanced, double *delta);

#endif
