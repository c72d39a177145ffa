/* vsm_codec: the one place where the run's messages meet the program's own types. The
 * coordinator encodes the plan into Config (one node's parameters and neighbours), Network
 * (every node's parameters and the graph, for the one-round exchange) and Tick (a block of
 * granted steps: the reference at every stage time and the power increments), and decodes the
 * nodes' Reports and Joins; the node decodes Config, Network and Tick and encodes its Report
 * rows and leaving Join; the coordinator's Status rows and Reply deltas are read by the tools
 * through it too. No program fills or reads an IDL sequence (_buffer, _length) itself.
 *
 * Encoders fill a message whose sequences point into buffers the codec allocates; release
 * them with the matching _release call after the write. Decoders check the message's shape
 * (sequence lengths, CSR offsets, the exchange enum) and return VSM_EINVAL for a malformed
 * one; what they allocate is freed with the matching _free call. Wire details: idl/vsm.idl
 * and docs/protocol.md. */
#ifndef VSM_CODEC_H
#define VSM_CODEC_H

#include <stddef.h>
#include <stdint.h>

#include "vsm.h" /* generated from idl/vsm.idl */
#include "vsm_exchange.h"
#include "vsm_model.h"
#include "vsm_plan.h"
#include "vsm_recorder.h"

/* --- Config: one node's part of the plan ---------------------------------------------------- */

typedef struct {
  uint32_t id;   /* neighbour node id */
  double K;      /* coupling, pu */
  double theta0; /* its initial angle (pre-t=0 history of a delayed link), rad */
  long delay;    /* the link's delay from it to this node, steps */
  double phi;    /* phase shift of the edge, rad */
} vsm_wire_neighbor;

typedef struct {
  uint32_t node, run;
  uint64_t nonce;         /* the Join this answers */
  int rejected;           /* the coordinator refused the node: reason says why */
  char reason[256];
  uint32_t n_nodes;
  double dt;              /* s */
  long long steps;
  double step_timeout;    /* s */
  double realtime;        /* pacing factor, 0 = as fast as possible */
  vsm_node_params p;      /* the node's law and controller */
  double P0, theta0;      /* pu, rad */
  size_t k;
  vsm_wire_neighbor *nb;  /* [k] in summation order (owned) */
  double jitter, loss;    /* s, probability */
  uint64_t seed;
  long ref_delay;         /* steps */
  vsm_exchange exchange;
  int relay;              /* the exchange goes through the run's relay (Bundle): Config.relay bit 0 */
  int bridge;             /* the relay's Config only: it carries the handshake and the clock
                             between the coordinator and the nodes (bit 1; docs/protocol.md,
                             section 2, "Bridged runs") */
} vsm_node_config;

/* Node index i's Config of the plan, answering Join (node, nonce) in run `run`. In the one-round
 * exchange it lists no neighbours (k = 0): the run's Network has every node's, in the same
 * summation order (vsm_codec_network_neighbors), and every node hears every node's Config, so
 * a Config of O(k) bytes cost O(N^2 k) bytes at start-up and the coordinator's writer history
 * O(N k) (8 KB a node at 118 all-to-all). */
int vsm_codec_config_encode(const vsm_plan *plan, size_t i, uint32_t node, uint64_t nonce,
                            uint32_t run, double step_timeout, double realtime, vsm_Config *out);
/* The relay's Config: the run's exchange, its nodes' ids in the plan's order (as neighbours,
 * K 0), the steps, the reference delay and the step timeout. */
int vsm_codec_config_relay(const vsm_plan *plan, uint64_t nonce, uint32_t run,
                           double step_timeout, vsm_Config *out);
/* A refusal: status 1 and the reason (not copied: it must outlive the write). */
void vsm_codec_config_reject(uint32_t node, uint64_t nonce, uint32_t run, const char *reason,
                             vsm_Config *out);
void vsm_codec_config_release(vsm_Config *cfg);
int vsm_codec_config_decode(const vsm_Config *in, vsm_node_config *out);
void vsm_codec_node_config_free(vsm_node_config *c);

/* --- Network: every node's parameters and the graph (the one-round exchange) ------------------ */

typedef struct {
  uint32_t run;
  size_t n, m;
  uint32_t *id;         /* [n] node ids, in the plan's order */
  vsm_node_params *p;   /* [n] */
  uint32_t *off, *idx;  /* [n+1], [m]: CSR adjacency, the plan's summation order */
  double *K, *phi;      /* [m] pu, rad */
} vsm_wire_network;

/* ids[n]: the node ids in the plan's order. */
int vsm_codec_network_encode(const vsm_plan *plan, const uint32_t *ids, uint32_t run,
                             vsm_Network *out);
void vsm_codec_network_release(vsm_Network *net);
int vsm_codec_network_decode(const vsm_Network *in, vsm_wire_network *out);
void vsm_codec_network_free(vsm_wire_network *n);
/* The position of node `id` in the Network, n->n if it is not there. */
size_t vsm_codec_network_index(const vsm_wire_network *n, uint32_t id);
/* The neighbours of the node at position `self`, as its Config lists them in the other
 * exchanges: the plan's summation order, delay 0, theta0 NAN (the one-round exchange has no
 * delayed link, so no pre-t=0 history). *nb is malloc'd ([*k], at least one element).
 * VSM_EINVAL if self >= n->n, VSM_ENOMEM. */
int vsm_codec_network_neighbors(const vsm_wire_network *n, size_t self, vsm_wire_neighbor **nb,
                                size_t *k);

/* --- Tick: a block of steps granted, or the end --------------------------------------------- */

/* Steps [step, step + count): omega_ref at the three stage times of each (wref[3 * count]),
 * the events (step, node id, dP) that apply in them; kind 1 ends and kind 2 aborts the run
 * (count 0, reason). final_step: the run's last step once known, else -1. The Tick points
 * into wref and ev. */
void vsm_codec_tick_encode(uint32_t run, long long step, uint32_t count, int kind,
                           const char *reason, long long final_step, double *wref,
                           vsm_Event *ev, size_t n_ev, vsm_Tick *out);
/* Whether a grant's shape is right (omega_ref has 3 values per step, count > 0). */
int vsm_codec_tick_valid(const vsm_Tick *t);
/* omega_ref at the three stage times of step t->step + k. */
const double *vsm_codec_tick_wref(const vsm_Tick *t, uint32_t k);
size_t vsm_codec_tick_n_events(const vsm_Tick *t);
const vsm_Event *vsm_codec_tick_event(const vsm_Tick *t, size_t e);

/* --- Report: a node's rows of consecutive steps ---------------------------------------------- */

void vsm_codec_report_encode(uint32_t run, uint32_t node, long long first_step, vsm_Row *rows,
                             uint32_t n_rows, vsm_Report *out);
uint32_t vsm_codec_report_n_rows(const vsm_Report *r);
/* Row k (step r->step + k) as a sample; 0 if one of its values is not finite. */
int vsm_codec_report_row(const vsm_Report *r, uint32_t k, vsm_sample *out);

/* --- Join: the leaving node's observed latencies ---------------------------------------------- */

/* Latency.from of a goodbye's only entry that stands for every incoming link of the node
 * (each link's count and latencies are the entry's): through the relay, where every link's
 * samples come in the relay's Bundles. No node has id 0. */
#define VSM_LATENCY_EVERY_LINK 0u

/* lat[n] (to = the node) into the Join; j points into lat. */
void vsm_codec_join_latencies(vsm_Latency *lat, uint32_t n, vsm_Join *j);
size_t vsm_codec_join_n_latencies(const vsm_Join *j);
/* Incoming link k of the leaving node as a summary entry. */
void vsm_codec_join_latency(const vsm_Join *j, size_t k, vsm_link_latency *out);

/* --- Bundle: the relay's samples of one step ------------------------------------------------ */

/* States st[n] of `step` (kind 0), or Stages sg[n] of one part (kind 1); b points into them. */
void vsm_codec_bundle_states(uint32_t run, long long step, vsm_State *st, uint32_t n, vsm_Bundle *b);
void vsm_codec_bundle_stages(uint32_t run, long long step, int part, vsm_Stage *sg, uint32_t n,
                             vsm_Bundle *b);
/* The one-round exchange through the relay: every node's Angles of `step` (theta, omega from
 * its State; a3, a4 of its round A, computed by the relay), in one Bundle (kind 2). */
void vsm_codec_bundle_angles(uint32_t run, long long step, vsm_NodeAngles *an, uint32_t n, vsm_Bundle *b);
size_t vsm_codec_bundle_n_angles(const vsm_Bundle *b);
/* Entry k of a kind-2 Bundle as the State and the round-B Stage it stands for (the State's z,
 * P, p_m are 0: nothing reads them in the two-round exchange the node then steps in). */
void vsm_codec_bundle_angle(const vsm_Bundle *b, size_t k, vsm_State *st, vsm_Stage *sg);
size_t vsm_codec_bundle_n_states(const vsm_Bundle *b);
const vsm_State *vsm_codec_bundle_state(const vsm_Bundle *b, size_t k);
size_t vsm_codec_bundle_n_stages(const vsm_Bundle *b);
const vsm_Stage *vsm_codec_bundle_stage(const vsm_Bundle *b, size_t k);

/* --- Status and Reply: what observers and clients read ------------------------------------ */

/* rows[n] into the Status; st points into rows. */
void vsm_codec_status_rows(vsm_StatusRow *rows, uint32_t n, vsm_Status *st);
size_t vsm_codec_status_n_rows(const vsm_Status *st);
const vsm_StatusRow *vsm_codec_status_row(const vsm_Status *st, size_t k);
/* ev[n] (the per-node increments applied at the request's step) into the Reply. */
void vsm_codec_reply_deltas(vsm_Event *ev, uint32_t n, vsm_Reply *r);
size_t vsm_codec_reply_n_deltas(const vsm_Reply *r);
const vsm_Event *vsm_codec_reply_delta(const vsm_Reply *r, size_t k);

#endif
