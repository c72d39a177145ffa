/* vsm_runfind: the runs announced on a domain (the coordinators' RunInfo samples) and the choice
 * of the one a tool talks to, for vsm-inject and vsm-monitor.
 *
 * vsm_runfind() waits until the run asked for (or, without one, the only run on the domain) is
 * announced and not ended. Without a run id, it listens a short grace window after the first
 * run appears, so that a second one can show itself. Failures are logged the way both tools
 * have always logged them (vsm_log, plus the list of runs when there are several); an
 * interruption is returned without a message, for the caller to report or not. */
#ifndef VSM_RUNFIND_H
#define VSM_RUNFIND_H

#include <signal.h>
#include <stddef.h>
#include <stdint.h>

#include "vsm_bus.h"

/* Longest single wait on the bus, so that a signal or a deadline is noticed promptly. */
#define VSM_RUNFIND_WAIT_SLICE 0.25

/* The tools catch the signals with vsm_cli_signals(&stop, 0) (vsm_cli.h): every wait here is at
 * most VSM_RUNFIND_WAIT_SLICE long and checks o->stop. */

typedef struct {
  uint32_t run;
  char scenario[128];
  uint32_t n_nodes;
  long long steps;
  int state; /* 0 waiting for nodes, 1 running, 2 ended */
  long pid;
  int alive; /* the coordinator is still there */
  double dt; /* s */
  char host[64];
  char out_dir[4096];   /* absolute ("" from a coordinator that does not say) */
  char controller[128]; /* "pi_washout", "none", or both with counts */
  char exchange[48];    /* as summary.json's "exchange" ("" until the plan is announced) */
  char laws[256];       /* "vsm 30, sg 9" */
} vsm_run_ent;

/* Zero-initialise; free with vsm_run_table_free(). Entries move when the table grows: look a
 * run up again with vsm_run_table_find() after every vsm_run_table_take(). */
typedef struct {
  vsm_run_ent *v;
  size_t n, cap;
  int oom;
  /* Optional: called with every RunInfo sample taken (a const vsm_RunInfo *; alive as for
   * vsm_bus_take), after the table has it: vsm-web keeps the followed run's node ids, COI
   * weights and edges from it. */
  void (*hook)(void *ctx, const void *runinfo, int alive);
  void *hook_ctx;
} vsm_run_table;

void vsm_run_table_free(vsm_run_table *rt);
/* The entry of run, or NULL. */
vsm_run_ent *vsm_run_table_find(vsm_run_table *rt, uint32_t run);
/* Take the RunInfo samples waiting on bus into the table. VSM_OK, a negative bus status, or
 * VSM_ENOMEM if the table could not grow (now or earlier). */
int vsm_run_table_take(vsm_bus *bus, vsm_run_table *rt);

typedef struct {
  uint32_t want;    /* the run asked for (--run); 0: the only one on the domain */
  uint32_t domain;  /* for the messages */
  double timeout;   /* for the messages */
  double deadline;  /* vsm_cli_now() time to give up (the grace window may run past it) */
  volatile sig_atomic_t *stop; /* set by a signal handler: return VSM_RUNFIND_STOPPED */
  /* Optional: called before each vsm_run_table_take() to take the samples of the caller's
   * other readers (a waitset wakes for any reader holding data). VSM_OK or a negative status
   * (VSM_ENOMEM for out of memory), which ends the search as a read failure. */
  int (*drain)(void *ctx);
  void *drain_ctx;
} vsm_runfind_opts;

enum {
  VSM_RUNFIND_OK = 0,      /* *run is set; vsm_run_table_find(rt, *run) is its entry */
  VSM_RUNFIND_FAILED = 1,  /* no run, several, ended, or a DDS failure: message logged */
  VSM_RUNFIND_STOPPED = 2, /* *o->stop was set: nothing logged */
};

int vsm_runfind(vsm_bus *bus, vsm_run_table *rt, const vsm_runfind_opts *o, uint32_t *run);

#endif
