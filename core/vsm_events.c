/* vsm_events: events.csv writing, strict reading and replay; see vsm_events.h. */
#include "vsm_events.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_status.h"

static const char *const header = "step,t,kind,node,value,balanced,source";

const char *vsm_event_kind_name(vsm_event_kind k) {
  return k == VSM_EV_DP ? "dP" : k == VSM_EV_OMEGA_REF ? "omega_ref" : "stop";
}

int vsm_events_add(vsm_event_log *log, long step, vsm_event_kind kind, unsigned node, double value,
                   bool balanced, const char *source) {
  if (log->n == log->cap) {
    size_t nc = log->cap ? 2 * log->cap : 16;
    vsm_event_rec *q = realloc(log->v, nc * sizeof *q);
    if (!q)
      return VSM_ENOMEM;
    log->v = q;
    log->cap = nc;
  }
  vsm_event_rec *e = &log->v[log->n++];
  e->step = step;
  e->kind = kind;
  e->node = node;
  e->value = value;
  e->balanced = balanced;
  snprintf(e->source, sizeof e->source, "%s", source ? source : "");
  for (char *c = e->source; *c; c++)
    if (*c == ',' || *c == '\n' || *c == '\r')
      *c = ';';
  return VSM_OK;
}

int vsm_events_add_scenario(vsm_event_log *log, const vsm_scenario *s) {
  for (size_t d = 0; d < s->n_dist; d++) {
    const vsm_scn_disturbance *ds = &s->dist[d];
    int rc = vsm_events_add(log, ds->step, VSM_EV_DP, s->nodes[ds->node].id, ds->dP, ds->balanced,
                            "scenario");
    if (rc != VSM_OK)
      return rc;
  }
  return VSM_OK;
}

int vsm_events_write_csv(const vsm_event_log *log, double dt, const char *path, char *err,
                         size_t errlen) {
  FILE *f = fopen(path, "w");
  if (!f) {
    snprintf(err, errlen, "%s: cannot write: %s", path, strerror(errno));
    return VSM_EIO;
  }
  fprintf(f, "%s\n", header);
  for (size_t k = 0; k < log->n; k++) {
    const vsm_event_rec *e = &log->v[k];
    fprintf(f, "%ld,%.17g,%s,", e->step, (double)e->step * dt, vsm_event_kind_name(e->kind));
    if (e->kind == VSM_EV_DP)
      fprintf(f, "%u,%.17g,%s,%s\n", e->node, e->value, e->balanced ? "true" : "false", e->source);
    else if (e->kind == VSM_EV_OMEGA_REF)
      fprintf(f, ",%.17g,,%s\n", e->value, e->source);
    else
      fprintf(f, ",,,%s\n", e->source);
  }
  if (fclose(f) != 0) {
    snprintf(err, errlen, "%s: write failed: %s", path, strerror(errno));
    return VSM_EIO;
  }
  return VSM_OK;
}

/* Split a line into exactly 7 fields (in place). */
static int split7(char *line, char *f[7]) {
  int k = 0;
  f[k++] = line;
  for (char *c = line; *c; c++) {
    if (*c == '\n' || *c == '\r') {
      *c = 0;
      break;
    }
    if (*c == ',') {
      if (k == 7)
        return -1;
      *c = 0;
      f[k++] = c + 1;
    }
  }
  return k == 7 ? 0 : -1;
}

int vsm_events_read_csv(const char *path, vsm_event_log *log, char *err, size_t errlen) {
  FILE *f = fopen(path, "r");
  if (!f) {
    snprintf(err, errlen, "%s: cannot read: %s", path, strerror(errno));
    return VSM_EIO;
  }
  char line[512];
  int rc = VSM_OK;
  long lineno = 1;
  if (!fgets(line, sizeof line, f) || strncmp(line, header, strlen(header)) != 0) {
    snprintf(err, errlen, "%s:1: expected the header %s", path, header);
    fclose(f);
    return VSM_EINVAL;
  }
  while (fgets(line, sizeof line, f)) {
    lineno++;
    char *fl[7], *end;
    if (line[0] == '\n' || line[0] == 0)
      continue;
    if (split7(line, fl) != 0) {
      snprintf(err, errlen, "%s:%ld: expected 7 comma-separated fields", path, lineno);
      rc = VSM_EINVAL;
      break;
    }
    errno = 0;
    long step = strtol(fl[0], &end, 10);
    if (errno || *end || end == fl[0] || step < 0) {
      snprintf(err, errlen, "%s:%ld: step must be a non-negative integer (got '%s')", path, lineno, fl[0]);
      rc = VSM_EINVAL;
      break;
    }
    vsm_event_kind kind;
    if (!strcmp(fl[2], "dP"))
      kind = VSM_EV_DP;
    else if (!strcmp(fl[2], "omega_ref"))
      kind = VSM_EV_OMEGA_REF;
    else if (!strcmp(fl[2], "stop"))
      kind = VSM_EV_STOP;
    else {
      snprintf(err, errlen, "%s:%ld: kind must be dP, omega_ref or stop (got '%s')", path, lineno, fl[2]);
      rc = VSM_EINVAL;
      break;
    }
    unsigned long node = 0;
    double value = 0.0;
    bool balanced = false;
    if (kind == VSM_EV_DP) {
      node = strtoul(fl[3], &end, 10);
      if (*end || end == fl[3] || node == 0 || node > 0xffffffffUL) {
        snprintf(err, errlen, "%s:%ld: node must be a node id (got '%s')", path, lineno, fl[3]);
        rc = VSM_EINVAL;
        break;
      }
      if (strcmp(fl[5], "true") && strcmp(fl[5], "false")) {
        snprintf(err, errlen, "%s:%ld: balanced must be true or false (got '%s')", path, lineno, fl[5]);
        rc = VSM_EINVAL;
        break;
      }
      balanced = !strcmp(fl[5], "true");
    }
    if (kind != VSM_EV_STOP) {
      value = strtod(fl[4], &end);
      if (*end || end == fl[4] || !isfinite(value)) {
        snprintf(err, errlen, "%s:%ld: value must be a finite number (got '%s')", path, lineno, fl[4]);
        rc = VSM_EINVAL;
        break;
      }
    }
    if ((rc = vsm_events_add(log, step, kind, (unsigned)node, value, balanced, fl[6])) != VSM_OK)
      break;
  }
  fclose(f);
  return rc;
}

int vsm_events_apply(const vsm_event_log *log, const char *label, vsm_plan *plan, long *final_step,
                     char *err, size_t errlen) {
  const vsm_scenario *s = plan->s;
  vsm_plan_clear_disturbances(plan);
  *final_step = -1;
  for (size_t k = 0; k < log->n; k++) {
    const vsm_event_rec *e = &log->v[k];
    if (e->step > s->steps)
      continue; /* after the run's end (a recorded stop came first): it never applied */
    int rc = VSM_OK;
    if (e->kind == VSM_EV_DP) {
      long idx = vsm_scenario_index_of(s, e->node);
      if (idx < 0) {
        snprintf(err, errlen, "%s: event %zu names node %u, which is not in scenario %s", label, k + 1,
                 e->node, s->name);
        return VSM_EINVAL;
      }
      rc = vsm_plan_add_disturbance(plan, e->step, (size_t)idx, e->value, e->balanced, NULL);
    } else if (e->kind == VSM_EV_OMEGA_REF) {
      rc = vsm_plan_add_ref_override(plan, e->step, e->value);
    } else if (*final_step < 0 || e->step < *final_step) {
      *final_step = e->step;
    }
    if (rc != VSM_OK) {
      snprintf(err, errlen, "%s: out of memory", label);
      return rc;
    }
  }
  vsm_plan_update_final_eq(plan);
  return VSM_OK;
}

void vsm_events_trim(vsm_event_log *log, long last_step) {
  size_t w = 0;
  for (size_t k = 0; k < log->n; k++)
    if (log->v[k].step <= last_step)
      log->v[w++] = log->v[k];
  log->n = w;
}

void vsm_events_free(vsm_event_log *log) {
  free(log->v);
  log->v = NULL;
  log->n = log->cap = 0;
}
