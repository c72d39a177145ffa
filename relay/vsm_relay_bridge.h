/* vsm_relay_bridge: the relay carrying a large run's handshake and clock (docs/protocol.md,
 * section 2, "Bridged runs").
 *
 * Every process that discovers another keeps a proxy of its participant and of each of its
 * endpoints: about 30 kB a node. The coordinator discovered every node, so at 118 nodes its
 * memory was mostly that (bench/README.md). In a bridged run the launcher's discovery layout
 * gives the nodes the relay as their only peer and the coordinator only the relay (and the
 * tools), so only the relay discovers the nodes, and it passes on what the two sides say to
 * each other, on the same topics, unchanged:
 *   up:   the nodes' Joins (every phase) and Reports;
 *   down: the coordinator's Configs (of the nodes), its Network and its Ticks.
 * An instance whose writer went away on one side is unregistered on the other, so each side
 * still sees the other's liveliness: a node lost to the relay is a Join instance without a
 * writer at the coordinator, as when it discovered the node itself. The relay's readers ignore
 * its own writers (vsm_bus_ignore_local). Nodes change nothing: they read the same topics and
 * do not know who wrote them. */
#ifndef VSM_RELAY_BRIDGE_H
#define VSM_RELAY_BRIDGE_H

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>

#include "vsm_bus.h"
#include "vsm_relay_half.h"

typedef struct {
  struct ddsi_serdata **sd; /* [cap] a ring */
  size_t head, len, cap;
} rawq;

typedef struct {
  vsm_bus *bus;
  uint32_t run;
  size_t n;
  const uint32_t *sorted;   /* [n] the run's node ids, ascending (the relay's: borrowed) */
  unsigned char *done;      /* [n] 1: left (its phase 2 passed on) or lost */
  size_t n_done;
  uint64_t *nonce;          /* [n] the nonce of the Join the coordinator accepted (0: none yet) */
  unsigned char *ready;     /* [n] 1: its phase 1 passed on */
  size_t n_ready;
  int trimmed;              /* bit 0: our Config copies gone, bit 1: our Network's */
  unsigned long long joins, configs, networks, ticks, reports; /* samples passed on */
  unsigned long long waited; /* Ticks and Reports that could not go out at once */
  /* Ticks [0] and Reports [1] that could not go out at once (a writer waiting for
   * acknowledgements: a listener, in Cyclone's receive thread, must not wait), as they came
   * and in order, for the main thread (vsm_bridge_flush); a sample goes out directly only
   * while nothing waits before it */
  pthread_mutex_t qmu;
  rawq q[2];
  vsm_half *half;           /* the relay's second half (vsm_relay_half.h), or NULL: its nodes'
                               Configs go down to it instead of out, and so do the Network,
                               the Ticks and the trim; its nodes' Joins and Reports come from it */
  size_t n_near;            /* the nodes our own DDS reaches: n, less the half's */
  int failed;               /* a write that could not go out (VSM_* status) */
  char fail_msg[192];
} vsm_bridge;

/* For the run's n nodes: sorted[n] their ids, ascending (vsm_ids.h), which must outlive the
 * bridge; the bridge's per-node state is in that order. VSM_OK or VSM_ENOMEM. */
int vsm_bridge_init(vsm_bridge *b, vsm_bus *bus, uint32_t run, const uint32_t *sorted, size_t n);
void vsm_bridge_free(vsm_bridge *b);

/* Pass one handshake sample on as it came (sd; the vsm_bus_take_both callbacks' arguments; NULL
 * for a Join from the second half: the parsed sample is written), or the end of its instance
 * (alive 0). Joins and Configs of node 0 (the relay's own, or another
 * relay's) are not passed on. From the main thread: a write may wait up to 1 s. */
void vsm_bridge_join(vsm_bridge *b, struct ddsi_serdata *sd, const vsm_Join *j, int alive);
void vsm_bridge_config(vsm_bridge *b, struct ddsi_serdata *sd, const vsm_Config *cfg, int alive);
void vsm_bridge_network(vsm_bridge *b, struct ddsi_serdata *sd, const vsm_Network *nw, int alive);
/* A Tick as it came (sd) and parsed (t), from a listener: never blocking (one that cannot go
 * out at once waits for vsm_bridge_flush). */
void vsm_bridge_tick(vsm_bridge *b, struct ddsi_serdata *sd, const vsm_Tick *t);
/* Take the nodes' Reports and pass them on, unparsed (a listener). Negative: a read failed. */
int vsm_bridge_reports(vsm_bridge *b);
/* A Report of one of the second half's nodes, parsed (its reader thread, which may wait). */
void vsm_bridge_report(vsm_bridge *b, const vsm_Report *r);
/* From now on the half `h` serves its nodes (after vsm_bridge_init). */
void vsm_bridge_split(vsm_bridge *b, vsm_half *h);

/* Something waits for vsm_bridge_flush. */
int vsm_bridge_queued(vsm_bridge *b);
/* Write what waits, in order, waiting for each (main thread, no lock of the caller's held: the
 * receive thread must stay free for the acknowledgements). */
void vsm_bridge_flush(vsm_bridge *b);

/* Both sides of the bridge are matched: every node's Tick reader and Report writer, the
 * coordinator's Tick writer and Report reader. */
int vsm_bridge_wired(vsm_bridge *b);

/* Once every node has said ready (and so deleted its Config and Network readers): our copies
 * of the Configs and of the Network go (vsm_bus_drop_writer); until then, a later call tries
 * again. Main thread. */
void vsm_bridge_trim(vsm_bridge *b);

/* 1 (and the reason in buf) once a write could not go out; any thread. */
int vsm_bridge_failed(vsm_bridge *b, char *buf, size_t len);

/* Every node has left or is lost. */
int vsm_bridge_all_done(const vsm_bridge *b);

#endif
