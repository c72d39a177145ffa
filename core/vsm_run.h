/* vsm_run: the description of one run, built once per process from the scenario file and the
 * command line's overrides, and used by every program that runs or lays out a run
 * (vsm-coordinator's run, its --check and --dds-layout, vsm-reference, vsm-analyze, and
 * vsm-grid's check of what it writes):
 *   - the scenario, loaded once, with the run's length: --t-end (a whole number of steps, or
 *     inf: open-ended) and then a replayed events.csv's stop, both applied and validated here,
 *     before anything is derived, so nothing changes the scenario afterwards;
 *   - the plan, built once from it, with a replay's events in place of the disturbances;
 *   - the events the run applies (events.csv: the scenario's disturbances or the replay's);
 *   - the step count: t_end / dt is computed here only (the scenario file's own by the
 *     parser), and so is the grid check of --t-end and the output size limit;
 *   - on request (vsm_run_layout), the discovery layout (each node's discovery peers: its
 *     neighbours and, with the one-round exchange, theirs) and its CPU placement (vsm_place).
 * Errors are one line in err, in this order: the scenario, --t-end, the output size (the length
 * asked for), the program's own refusal (admit), the plan, the replay file, the output size
 * (the run's length). */
#ifndef VSM_RUN_H
#define VSM_RUN_H

#include <stddef.h>

#include "vsm_events.h"
#include "vsm_plan.h"
#include "vsm_scenario.h"

/* Which length the output size limit (VSM_OUTPUT_LIMIT, unless force_size) is checked
 * against. The two programs have always differed here; issue 18 changes no behaviour. */
typedef enum {
  VSM_RUN_SIZE_ASKED, /* the scenario's or --t-end's (none when open-ended), before the replay
                         is read: vsm-coordinator */
  VSM_RUN_SIZE_RUN    /* the run's, a replay's stop included, once the replay is applied:
                         vsm-reference */
} vsm_run_size_rule;

typedef struct {
  const char *scenario;       /* path (with text: the name its errors give) */
  const char *text;           /* the scenario's text instead of the file's (vsm-grid checks
                                 what it is about to write, the unit tests their fixtures) */
  size_t text_len;
  double t_end;               /* --t-end, s: NAN the scenario's own, INFINITY open-ended */
  const char *replay;         /* --replay: events.csv to apply instead of the disturbances */
  int force_size;             /* --force-size: no output size limit */
  vsm_run_size_rule size_rule;
  /* The program's own refusal of the scenario, asked once it is loaded and its length set,
   * before the plan is built (vsm-coordinator: whether the nodes fit one DDS domain). Writes
   * the whole line to show into err and returns non-zero to refuse. NULL: none. */
  int (*admit)(const vsm_scenario *s, void *arg, char *err, size_t errlen);
  void *admit_arg;
} vsm_run_request;

typedef struct {
  vsm_scenario s;       /* the scenario with the run's length (t_end, steps; open-ended:
                           t_end INFINITY, steps LONG_MAX / 4) */
  vsm_plan plan;        /* built from s, once */
  vsm_event_log events; /* what the run applies, in order (events.csv, summary.json) */
  long long final;      /* the run's last step; -1 while open-ended */
  /* vsm_run_layout: node i's discovery peers are peer_idx[peer_off[i] .. peer_off[i + 1])
     (index n: the relay of a run through it, whose own peers are every node)
   * (node indices, ascending) */
  size_t *peer_off, *peer_idx;
  unsigned *slot;       /* [n] CPU slot of each node (0..B-1, vsm_place_blocks), NULL without */
} vsm_run;

/* Describe the run. VSM_OK, or an error status with the one line to show in err (run is then
 * left freed). */
int vsm_run_describe(const vsm_run_request *q, vsm_run *run, char *err, size_t errlen);

/* The discovery layout and, for ncpu > 0, the CPU placement on ncpu CPUs. VSM_OK or
 * VSM_ENOMEM (err says so). */
int vsm_run_layout(vsm_run *run, unsigned ncpu, char *err, size_t errlen);
/* The discovery layout, and slot[i] the block of nblocks blocks of the given sizes (adding up to
 * the nodes; vsm_place_sized): the host each node runs on across hosts. */
int vsm_run_layout_sized(vsm_run *run, unsigned nblocks, const size_t *sizes, char *err,
                         size_t errlen);

void vsm_run_free(vsm_run *run);

#endif
