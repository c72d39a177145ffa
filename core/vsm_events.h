/* vsm_events: the record of every disturbance a run applied (scheduled in the scenario or
 * injected at run time), written as DIR/events.csv with the header
 *   step,t,kind,node,value,balanced,source
 * (kind dP: a power step on `node`, `balanced` as in the paper; kind omega_ref: the broadcast
 * reference becomes `value`; kind stop: the run ends at `step`). Replaying the file into the
 * same scenario reproduces the run bit for bit: the step is authoritative, t is for people. */
#ifndef VSM_EVENTS_H
#define VSM_EVENTS_H

#include <stdbool.h>
#include <stddef.h>

#include "vsm_plan.h"

typedef enum { VSM_EV_DP = 0, VSM_EV_OMEGA_REF = 1, VSM_EV_STOP = 2 } vsm_event_kind;

typedef struct {
  long step;           /* applies from this step on */
  vsm_event_kind kind;
  unsigned node;       /* node id (dP only) */
  double value;        /* dP (pu) or omega_ref (rad/s) */
  bool balanced;       /* dP only */
  char source[64];     /* "scenario", "vsm-inject pid 123", ... (no commas) */
} vsm_event_rec;

typedef struct vsm_event_log_s {
  size_t n, cap;
  vsm_event_rec *v;
} vsm_event_log;

int vsm_events_add(vsm_event_log *log, long step, vsm_event_kind kind, unsigned node, double value,
                   bool balanced, const char *source);
/* The scenario's own disturbances, as the run applies them. */
int vsm_events_add_scenario(vsm_event_log *log, const vsm_scenario *s);
int vsm_events_write_csv(const vsm_event_log *log, double dt, const char *path, char *err,
                         size_t errlen);
/* Strict reader: one line in err naming the file, line and field on error (VSM_EINVAL). */
int vsm_events_read_csv(const char *path, vsm_event_log *log, char *err, size_t errlen);
/* Replay: replace the plan's disturbances by the log's, add its reference changes, and give
 * the stop step (or -1). Checks nodes and steps against the scenario. */
int vsm_events_apply(const vsm_event_log *log, const char *label, vsm_plan *plan, long *final_step,
                     char *err, size_t errlen);
const char *vsm_event_kind_name(vsm_event_kind k);
/* Drop the events after `last_step`, a stop too: they were never reached. */
void vsm_events_trim(vsm_event_log *log, long last_step);
void vsm_events_free(vsm_event_log *log);

#endif
