/* vsm_node: one generator as a DDS participant (the logic behind vsm-node's thin main).
 *
 * The node knows only its id. It announces itself (Join), takes its parameters and neighbour
 * list from the coordinator (Config), wires up to the run's partition, reports ready, and then
 * runs the lockstep: for each step n it waits for the coordinator's Tick n (reference and power
 * increments), publishes its State n (theta, omega, z, u, p_m), waits for its neighbours'
 * State n to compute RK4 round A, publishes its Stage n (stage-3/4 angles), waits for the
 * neighbours' Stage n and finishes the step (round B). It integrates only its own states.
 * Every wait has a deadline; losing the coordinator, an abort tick, or a step timeout ends the
 * node with a message and a non-zero exit. */
#ifndef VSM_NODE_H
#define VSM_NODE_H

#include <signal.h>
#include <stdint.h>

typedef struct {
  uint32_t id;           /* node id */
  uint32_t domain;       /* DDS domain */
  uint32_t run;          /* run id to join, 0 = whichever coordinator answers */
  double start_timeout;  /* s to wait for the coordinator's Config and for wiring up */
  volatile sig_atomic_t *stop; /* set by the signal handler */
  long long stall_at;    /* fault injection (tests): stop computing at this step, stay alive */
} vsm_node_opts;

/* Exit status: 0 run completed, 1 failed at run time, 2 refused (unknown or duplicate id). */
int vsm_node_run(const vsm_node_opts *opts);


#endif
