/* vsm_relay: the relay of a dense run (the logic behind vsm-relay's thin main).
 *
 * A grid reduced to its generators couples every machine to every other, and in the direct
 * exchange every State then goes to every node: N(N-1) deliveries per round. The relay takes
 * them instead. Every node writes its State (and its Stages) once, to the relay; the relay
 * gathers a step's samples of one kind from all N nodes and writes them as one Bundle, which
 * every node reads: N deliveries in and N out per round, at the cost of one more hop. It
 * computes nothing and changes nothing: the nodes unpack a Bundle into the same rings as the
 * samples they would have received, so a relayed run equals the direct one bit for bit.
 *
 * It is a member of the run like a node: it announces itself with a Join of node 0 (no node
 * has id 0), takes its Config from the coordinator (the run's exchange and its nodes' ids),
 * joins the run's partitions (reading every node's exchange partition, writing its own,
 * "vsm.run.<id>.n0", and reading the Ticks to see the end), reports ready when every node's
 * writer and reader are matched, and leaves with a Join when the coordinator ends the run. A
 * relay that dies or stalls is lost to the coordinator by its lease, which aborts the run
 * naming it. Bundles are written in Cyclone's receive thread as the last sample of one
 * arrives; a write that would block is left to the main thread, as in the node.
 *
 * In a bridged run (run_scenario.sh --bridge; its Config's relay field has bit 1) it also
 * carries the handshake and the clock between the coordinator and the nodes, which do not
 * discover each other (vsm_relay_bridge.h); in a run whose exchange is direct it does only
 * that. */
#ifndef VSM_RELAY_H
#define VSM_RELAY_H

#include <signal.h>
#include <stdint.h>

typedef struct {
  uint32_t domain;             /* DDS domain */
  uint32_t run;                /* run id to join, 0 = whichever coordinator answers */
  double start_timeout;        /* s to wait for the coordinator's Config and for wiring up */
  volatile sig_atomic_t *stop; /* set by the signal handler */
} vsm_relay_opts;

/* Exit status: 0 the run ended, 1 failed or the run was aborted, 2 refused. */
int vsm_relay_run(const vsm_relay_opts *opts);

#endif
