/* vsm_node_ctx: the state of one node process, shared by the files of vsm-node (private).
 *
 *   vsm_node.c            the process's life: join, configuration, wiring, the run, leaving
 *   vsm_node_config.c     what the coordinator tells a node (Config, Network), decoded through
 *                         the codec into neighbour rings and the one-round exchange's two-hop
 *                         neighbourhood
 *   vsm_node_rings.c      the samples a node holds: per-neighbour rings indexed by step, delay
 *                         windows, the tick ring, and whether a step's data is complete
 *   vsm_node_lockstep.c   the lockstep state machine (TICK, STATES, STAGES) and the RK4 stage
 *                         order of each exchange (the rules themselves: numerics/vsm_exchange)
 *   vsm_node_writes.c     the lockstep's writes and their back-pressure (a write that would
 *                         block is left to the main thread)
 *   vsm_node_supervise.c  the main thread: waits with deadlines, listener or waitset, lost
 *                         peers, signals, slow-wait flushes
 * See vsm_node.h for the protocol and docs/protocol.md for the messages. */
#ifndef VSM_NODE_CTX_H
#define VSM_NODE_CTX_H

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>

#include "vsm_bus.h"
#include "vsm_codec.h"
#include "vsm_delay.h"
#include "vsm_exchange.h"
#include "vsm_histo.h"
#include "vsm_node.h"
#include "vsm_rk4.h"

/* States sent to the coordinator per Report sample. */
#define REPORT_BLOCK 32

enum { PH_TICK, PH_SEND_STATE, PH_STATES, PH_STAGES, PH_DONE, PH_STALLED };         /* lockstep phases */
enum { PEND_NONE, PEND_STATE, PEND_STAGE, PEND_REPORT };              /* a write left to the main thread */

typedef struct {
  long long step; /* step this slot holds, -1 = empty */
  int have_state, have_stage;
  unsigned parts; /* the four-round exchange: bit 2, 3, 4 set when that stage's angle is here */
  vsm_exchange_sample m; /* what the neighbour sent for this step */
} nb_slot;

typedef struct {
  uint32_t id;
  double K;
  double theta0; /* pre-t=0 history */
  int lost;
  vsm_link link; /* which of its samples we use at each step */
  long src;      /* sample in use this step (-1: the pre-t=0 history) */
  long held_step; /* which older sample held[] holds (-2: none) */
  double held[4]; /* its four stage angles: after a run of losses it may be older than the ring */
  nb_slot *ring; /* [nb_ring] */
  vsm_histo lat; /* observed real latency of its samples (not used through the relay) */
  unsigned long long n_lat; /* its samples measured (lat.count, or through the relay) */
} nb_t;

typedef struct {
  long long step; /* -1 = empty */
  double wref[3];
  size_t n_dp, cap_dp;
  double *dp; /* this node's power increments at this step, in order */
} tick_slot;

typedef struct {
  long long step; /* -1 = empty */
  double theta, omega, z, P, p_m;
} hop_slot;

typedef struct {
  uint32_t id;
  int lost;
  hop_slot *ring;       /* [nb_ring] */
  vsm_stage_angles a;   /* its a1, a2 at the current step */
} member_t;

typedef struct {
  vsm_node_params p;
  size_t self;          /* its member index */
  size_t k;             /* its degree */
  long *nb;             /* [k] member index of each of its neighbours, -1 = this node */
  const double *K, *phi; /* [k], into net */
} hopnb_t;

typedef struct {
  const vsm_node_opts *o;
  vsm_bus *bus;
  uint64_t nonce;
  uint32_t run;
  /* configuration from the coordinator */
  int have_cfg, cfg_rejected;
  vsm_node_config cfg_in; /* our Config as node_on_config copied it, until node_apply_config */
  int cfg_in_pending, cfg_in_rc; /* cfg_in is there to apply; the copy's status */
  int joined; /* run partition readers exist */
  vsm_exchange exchange; /* the run's exchange (Config.exchange, vsm_exchange.h) */
  int zoh;       /* the zoh exchange: neighbours' step-start angles at every stage, no Stage */
  int four;      /* the four-round exchange: every stage angle is a Stage of its own */
  int relay;     /* the exchange goes through the run's relay: Bundles in, not the neighbours' */
  int relay_lost; /* the relay's Bundle writer disappeared */
  /* Through the relay every neighbour's samples come in the relay's Bundles, each with the
   * Bundle's latency: every link's histogram would be the same. One is kept (the first
   * neighbour's, so the link's own), the links count their samples (nb_t.n_lat). */
  vsm_histo *bundle_lat;
  int relay_stages; /* one round through the relay: it computes every node's round A and sends
                       the stage-3/4 angles with the States (the node writes no Stage) */
  int stage;     /* staged: the RK4 stage (0..3) whose angles are awaited */
  char reason[256];
  uint32_t n_nodes;
  double dt, step_timeout;
  double jitter, loss; /* every incoming link's (Config) */
  uint64_t seed;       /* of the links' draws */
  double start_wait; /* s: wiring up, and then the first tick (the start phase) */
  double realtime; /* the coordinator's pacing factor, 0 = as fast as possible */
  long long steps;
  vsm_node_params p;
  double P, theta0;
  nb_t *nb;
  size_t k;
  size_t nb_next; /* find_nb's first guess: the neighbour after the last one found */
  double *Kbuf, *abuf;
  double *phibuf; /* [k] phase shift of each neighbour's edge, rad */
  long nb_ring, dmax_in, ref_delay;
  /* lockstep */
  tick_slot *ticks;
  long tick_ring;
  long long cur; /* step being computed */
  int ended, aborted, coord_lost;
  int ticked; /* a Tick of our run came: from then on the Tick writer tells us the coordinator is
                 there (its instances go not alive when it goes) */
  int cfg_dropped; /* wired up, our Config reader deleted: until the first Tick the coordinator
                      is there while its Tick writer is matched (check_coordinator) */
  char abort_reason[256];
  unsigned long long dropped;
  vsm_Row report[REPORT_BLOCK];
  uint32_t n_report;
  long long report_first; /* step of report[0] */
  unsigned long long n_wait; /* wait statistics (debug log) */
  double t_wait;
  /* the lockstep state machine (node_advance()), shared by the receive thread and the main thread */
  pthread_mutex_t mu;
  pthread_cond_t cv;
  int listener;                 /* node_advance() runs in Cyclone's receive thread */
  int stopped;                  /* the lockstep is over: the listeners only take */
  int phase;                    /* PH_* */
  unsigned long long progress;  /* phases completed: the main thread's measure of progress */
  int failed;                   /* a write or read failed in node_advance(): status, fail_msg */
  char fail_msg[160];
  vsm_node_state y;             /* own states at the start of step cur */
  double wref[3];               /* omega_ref at t, t + h/2, t + h of step cur, rad/s */
  vsm_rk4_work w;
  vsm_stage_angles mine;        /* own stage angles of step cur */
  /* the one-round exchange (Config.hop): every node of the two-hop neighbourhood H */
  int hop;                      /* 1: this run exchanges one round per step */
  int need_net;                 /* one round: the neighbours are the Network's */
  int have_net;                 /* the Network of our run came (used, or found wrong) */
  vsm_wire_network nets[4];     /* Networks seen before our Config told us the run */
  size_t n_nets;
  vsm_wire_network net;         /* ours (owns the arrays hopnb points into) */
  member_t *mem;                /* [n_mem], sorted by id */
  size_t n_mem;
  hopnb_t *hnb;                 /* [k]: each neighbour's round A inputs */
  double *hbuf1, *hbuf2;        /* scratch [max degree] */
  double *ha1, *ha2, *ha3, *ha4; /* [k] the neighbours' four stage angles */
  int pending;                  /* PEND_*: a write that would have blocked, for the main thread */
  vsm_State pend_state;
  vsm_Stage pend_stage;
  unsigned long long n_pending_writes; /* how often that happened (debug log) */
} node_ctx;

/* A wait's condition (vsm_node_supervise.c's node_wait_for). */
typedef int (*ready_fn)(node_ctx *c);

/* vsm_node_config.c */
void node_on_config(void *ctx, const void *sample, int alive, double latency);
/* The main thread's half of node_on_config: our Config, if one came, checked and applied
 * (the law, the neighbours, the rings sized and allocated). */
void node_apply_config(node_ctx *c);
void node_use_network(node_ctx *c, const vsm_wire_network *n);
void node_on_network(void *ctx, const void *sample, int alive, double latency);

/* vsm_node_rings.c */
void node_on_bundle(void *ctx, const void *sample, int alive, double latency);
long node_ring_size(long need);
void node_on_tick(void *ctx, const void *sample, int alive, double latency);
void node_on_state(void *ctx, const void *sample, int alive, double latency);
member_t *node_find_member(node_ctx *c, uint32_t id);
void node_on_stage(void *ctx, const void *sample, int alive, double latency);
int node_tick_ready(node_ctx *c);
const nb_slot *node_src_slot(const node_ctx *c, size_t j);
int node_stage_ready(node_ctx *c, int s);
int node_states_ready(node_ctx *c);
void node_missing_list(node_ctx *c, int s, char *buf, size_t len);

/* vsm_node_lockstep.c */
const char *node_phase_what(const node_ctx *c, char *buf, size_t len);
int node_staged(const node_ctx *c);
void node_advance(node_ctx *c);
void node_on_tick_data(void *arg);
void node_on_state_data(void *arg);
void node_on_stage_data(void *arg);
void node_on_bundle_data(void *arg);
int node_listener_safe(const node_ctx *c);

/* vsm_node_writes.c */
int node_flush_report(node_ctx *c);
int node_lockstep_write(node_ctx *c, vsm_topic t, const void *sample);
int node_write_pending(node_ctx *c);

/* vsm_node_supervise.c */
int node_wait_for(node_ctx *c, ready_fn ready, double timeout, const char *what);
int node_integrate(node_ctx *c);

/* vsm_node.c */
int node_end_ready(node_ctx *c);

#endif
