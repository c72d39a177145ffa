/* vsm_coord_ctx: the state of one run's coordinator, shared by the files of vsm-coordinator
 * (private).
 *
 *   vsm_coord.c            the run's assembly: the participant, the outputs, the wiring, the
 *                          lockstep and the summary, in that order (vsm_coord_run)
 *   vsm_coord_runid.c      the run id: its announcement (RunInfo) and the claim that no other
 *                          coordinator has it, before the clock and until it starts
 *   vsm_coord_handshake.c  the nodes' Join: answered with a Config (or a refusal), their
 *                          ready and goodbye phases, and the one-round exchange's Network
 *   vsm_coord_clock.c      the lockstep clock: the start phase, Tick grants within the window
 *                          and the pace, the deadlines and the node(s) they name
 *   vsm_coord_collect.c    the Report rows: held by step until every node's is here, then
 *                          recorded in step order (and published on the trace topic)
 *   vsm_coord_requests.c   run-time requests (vsm-inject): power steps, omega_ref, stops
 *   vsm_coord_audit.c      foreign endpoints on the run's lockstep topics, named once
 *   vsm_coord_status.c     the Status samples (vsm-monitor) and the progress line
 *   vsm_coord_summary.c    the end of the run (END or ABORT tick, the nodes' goodbyes) and its
 *                          summary (events.csv, summary.json, the power-sharing table)
 * See vsm_coord.h for what the coordinator does and docs/protocol.md for the messages. */
#ifndef VSM_COORD_CTX_H
#define VSM_COORD_CTX_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "vsm_bus.h"
#include "vsm_codec.h"
#include "vsm_coord.h"
#include "vsm_events.h"
#include "vsm_plan.h"
#include "vsm_recorder.h"
#include "vsm_run.h"
#include "vsm_scenario.h"

/* The rows of the steps granted and not yet recorded, in a ring of c->ring = c->window + 4
 * steps: the grant window is VSM_TICK_WINDOW up to 64 nodes and shorter beyond, so the ring
 * holds at most COORD_ROW_BUDGET rows (40 bytes each: 0.34 MB instead of 0.62 for 118
 * nodes), never under two report blocks and a margin (coord_window). */
#define COORD_ROW_BUDGET (64 * (VSM_TICK_WINDOW + 4))
#define COORD_MIN_WINDOW (2 * VSM_TICK_BATCH + 4)
int coord_window(size_t n);

typedef struct {
  uint64_t nonce; /* 0 = unassigned */
  int32_t pid;
  int ready, left, lost;
  size_t n_lat;
  vsm_link_latency *lat; /* [n_lat] incoming links, reported when leaving */
  int lat_every; /* lat[0] stands for all n_lat links (VSM_LATENCY_EVERY_LINK: the relay's) */
  unsigned long long dropped;
  vsm_guid guid; /* its participant (from its hello), to tell its endpoints from strangers' */
  int have_guid;
} node_slot;

/* A reader or writer on a lockstep topic that is not the coordinator's or an accepted node's. */
typedef struct {
  vsm_guid endpoint;
  const char *topic; /* static (vsm_bus) */
  int reader;
  char participant[128]; /* name, or the GUID when it has none */
  char guid[VSM_GUID_STRLEN];
} foreign_ep;

typedef struct {
  long long step; /* -1 = empty */
  size_t have;    /* how many nodes reported */
  unsigned char *got;
  vsm_sample *rows;
} row_slot;

typedef struct {
  const vsm_coord_opts *o;
  const vsm_scenario *s;     /* the run's (vsm_run) */
  vsm_plan *plan;            /* the run's: requests add to it */
  vsm_recorder rec;
  vsm_bus *bus;
  uint32_t run;
  size_t n;
  node_slot *nodes;
  uint32_t *ids_sorted; /* ids in ascending order */
  size_t *idx_sorted;   /* matching node indices */
  row_slot *rows; /* [ring] */
  int window, ring;
  long long next_tick, next_rec;
  int tick_held; /* the last grant found no room in the Tick writer's history */
  int config_dropped, network_dropped; /* coord_drop_handshake_writer done */
  size_t ev_next;
  vsm_Event *evbuf;
  double refbuf[3 * VSM_TICK_BATCH];
  int lost_any;
  char lost_msg[1024];
  unsigned long long dropped_foreign, dropped_bad;
  /* run-time control (issue: injection, pacing, open-ended runs) */
  long long final;           /* the last step; -1 while open-ended */
  int stop_requested;        /* a clean stop was asked for */
  int signals_seen;          /* SIGINT/SIGTERM handled so far */
  int finished;              /* the lockstep is over: requests are refused */
  vsm_event_log *events;     /* the run's: everything applied, for events.csv and the summary */
  uint64_t *handled;         /* request ids answered */
  size_t n_handled, cap_handled;
  double t_run_start;        /* wall time the clock started */
  double t_status, t_progress;
  long long status_step;
  FILE *progress;            /* NULL: no progress display */
  double startup_seconds;    /* launch to clock start; -1 until the clock starts */
  int hop;                   /* the one-round exchange (Network published) */
  node_slot relay;           /* the run's relay (plan->relay): a member like a node, Join node 0 */
  int bridged;               /* the relay carries the handshake and the clock: the launcher's
                                layout hides the nodes from us ($VSM_DDS_BRIDGE=1; docs/protocol.md,
                                section 2, "Bridged runs") */
  char exchange_buf[48];     /* "one-round, relay" */
  const char *exchange;      /* summary.json "exchange": one-round, two-round, four-round, zoh */
  unsigned long long trace_dropped; /* trace samples an observer was too slow to take */
  int watching;              /* vsm_bus_watch_run is on: foreign endpoints are noticed */
  vsm_guid self;             /* our own participant */
  foreign_ep *foreign;       /* every foreign endpoint seen, in order */
  size_t n_foreign, cap_foreign;
  char sig_msg[512];         /* the last signal handled and who sent it */
  char host[64];             /* for RunInfo */
  char out_abs[4096];        /* for RunInfo: the output directory, absolute */
  char laws[256];            /* for RunInfo: "vsm 30, sg 9" */
  char controllers[128];     /* for RunInfo: "pi_washout", or "pi_washout 30, none 9" */
  uint32_t *ri_ids, *ri_edges; /* for RunInfo: node ids, edges as pairs of positions */
  size_t ri_n_edges;
  int id_taken;              /* another coordinator has our run id (found after the probe) */
  /* our own stalls (SIGSTOP, a starved machine): a gap in the monotonic clock between two
   * looks longer than the participant lease, after which the nodes have lost us */
  double t_look;             /* the last look (monotonic s; 0: none yet) */
  double stall_s, stall_end; /* the last stall: its length and when it ended (s) */
  long long stall_step;      /* the step the stall came at */
  double t_ppid;             /* the last check of the launcher (monotonic s) */
} coord_ctx;

/* vsm_coord_handshake.c */
long coord_index_of(const coord_ctx *c, uint32_t id);
int coord_id_list(const coord_ctx *c, char *buf, size_t len);
void coord_on_join(void *ctx, const void *sample, int alive, double latency);
int coord_all_ready(coord_ctx *c);
int coord_all_left(coord_ctx *c);
int coord_publish_network(coord_ctx *c);
/* Delete the Config or Network writer once a step is recorded: 1 when done (or failed, said),
 * 0 to try again on a later pass (a reader has not acknowledged it all). */
int coord_drop_handshake_writer(coord_ctx *c, vsm_topic t);

/* vsm_coord_runid.c */
uint32_t coord_random_run_id(void);
void coord_announce(coord_ctx *c, int state);
int coord_claim_run_id(coord_ctx *c, char *err, size_t errlen);
int coord_run_id_lost(coord_ctx *c, char *err, size_t errlen);

/* vsm_coord_clock.c */
int coord_publish_tick(coord_ctx *c, long long step, uint32_t count, int kind, const char *reason);
int coord_drain(coord_ctx *c);
void coord_missing_nodes(coord_ctx *c, int what, char *buf, size_t len);
int coord_lockstep(coord_ctx *c);

/* vsm_coord_collect.c */
void coord_on_report(void *ctx, const void *sample, int alive, double latency);
int coord_record_steps(coord_ctx *c, int *progressed);
/* The run has ended: the rows' ring goes (0.36 MB at 118 nodes, before the goodbyes' latencies
 * and the summary need memory); Reports after it are dropped as out of window. */
void coord_release_rows(coord_ctx *c);
void coord_publish_trace(void *ctx, long step, double t, uint32_t node, const double v[7]);

/* vsm_coord_requests.c */
long long coord_earliest_step(const coord_ctx *c);
long long coord_last_step(const coord_ctx *c);
void coord_request_stop(coord_ctx *c, long long step, const char *source);
void coord_on_request(void *ctx, const void *sample, int alive, double latency);

/* vsm_coord_audit.c */
void coord_on_endpoint(void *ctx, const vsm_bus_endpoint *e);

/* vsm_coord_status.c */
void coord_open_progress(coord_ctx *c);
void coord_publish_status(coord_ctx *c, int state, double now);
void coord_show_progress(coord_ctx *c, double now, int last);

/* vsm_coord_summary.c */
int coord_finish(coord_ctx *c, int rc, const char *out);

#endif
