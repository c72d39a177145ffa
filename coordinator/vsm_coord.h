/* vsm_coord: the coordinator of one run (the logic behind vsm-coordinator's thin main).
 *
 * It runs a run described by core/vsm_run (the scenario validated with its overrides, the
 * initial angles solved in the plan): it answers each node's Join with
 * that node's parameters and neighbour list (or a refusal: unknown or duplicate id), waits for
 * every node to be wired up (a deadline names the missing ones), then drives the lockstep
 * clock: a Tick grants a block of steps with the reference omega_ref at every stage time and
 * the power increments that apply at each step, at most VSM_TICK_WINDOW steps ahead of the
 * last step it has recorded (fewer beyond 64 nodes: coord_window). It collects every node's states (sent in Report blocks) into the
 * recorder (trajectory, metrics, summary), ends
 * the run with an END tick, and aborts with a reason (ABORT tick, status "aborted") if a node
 * is lost or a step does not complete within the step timeout. Its files, one concern each,
 * are listed in vsm_coord_ctx.h. */
#ifndef VSM_COORD_H
#define VSM_COORD_H

#include <signal.h>
#include <stddef.h>
#include <stdio.h>
#include <stdint.h>

#include "vsm_run.h"

typedef struct {
  const char *out;       /* output directory, NULL = out/<name> */
  uint32_t domain;
  uint32_t run;          /* 0 = pick a random run id */
  int run_drawn;         /* run was drawn at random by the launcher ($VSM_RUN_DRAWN=1): no probe */
  double start_timeout;  /* s to wait for all nodes */
  double step_timeout;   /* s for one step to complete */
  int quiet;             /* no progress display */
  int progress;          /* progress on the terminal even when stderr is not one */
  FILE *progress_to;     /* progress here instead (--progress-fd), NULL: as above */
  double realtime;       /* pace: simulated time = realtime x wall time; 0 = as fast as possible */
  double launch_wall;    /* wall-clock time (vsm_cli_wall) of the run's launch, for startup_seconds */
  volatile sig_atomic_t *stop; /* count of SIGINT/SIGTERM/SIGHUP received */
  long launcher_pid;     /* run_scenario.sh ($VSM_LAUNCHER_PID), our parent: the run ends when
                            it is no longer (0: none, started by hand) */
  long spawner_pid;      /* forked by the node spawner ($VSM_SPAWNER_PID), our parent: the
                            launcher is its parent, and the run ends when either is gone */
  /* what the last signal was and who sent it, for the reason (NULL: "a signal") */
  void (*signal_text)(char *buf, size_t len);
} vsm_coord_opts;

/* Run the described run (core/vsm_run: the scenario with its length, the plan, the events):
 * run-time requests add to its plan and events, and its end trims them. Exit status: 0 ok
 * (also a run that diverged and was stopped early: status "unstable"), 1 run failed or
 * aborted, 2 the run id is another coordinator's. An open-ended run (t_end inf) ends cleanly
 * on the first SIGINT/SIGTERM or a stop request; a second signal aborts. */
int vsm_coord_run(const vsm_coord_opts *opts, vsm_run *run);

#endif
