/* vsm_recorder: trajectory CSV, metrics and summary JSON; see vsm_recorder.h. */
#include "vsm_recorder.h"
#include "vsm_jsonout.h"

#include "vsm_law.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "vsm_events.h"
#include "vsm_model.h"
#include "vsm_network.h"
#include "vsm_status.h"

#define VSM_PI 3.14159265358979323846

int vsm_mkdir_p(const char *dir) {
  char buf[4096];
  if (snprintf(buf, sizeof buf, "%s", dir) >= (int)sizeof buf) {
    errno = ENAMETOOLONG;
    return -1;
  }
  for (char *p = buf + 1; *p; p++) {
    if (*p != '/')
      continue;
    *p = 0;
    if (mkdir(buf, 0777) != 0 && errno != EEXIST)
      return -1;
    *p = '/';
  }
  if (mkdir(buf, 0777) != 0 && errno != EEXIST)
    return -1;
  struct stat st;
  if (stat(buf, &st) != 0 || !S_ISDIR(st.st_mode)) {
    errno = ENOTDIR;
    return -1;
  }
  return 0;
}

int vsm_recorder_open(vsm_recorder *r, const vsm_plan *plan, const char *dir, char *err,
                      size_t errlen) {
  memset(r, 0, sizeof *r);
  r->plan = plan;
  r->last_step = -1;
  r->final_step = plan->s->steps;
  const size_t n = plan->n;
  if (vsm_mkdir_p(dir) != 0) {
    snprintf(err, errlen, "%s: cannot create output directory: %s", dir, strerror(errno));
    return VSM_EIO;
  }
  r->dir = strdup(dir);
  r->theta_rel = calloc(n, sizeof(double));
  r->omega = calloc(n, sizeof(double));
  r->pe = calloc(n, sizeof(double));
  r->nbuf = calloc(n, sizeof(double));
  r->last = calloc(n, sizeof(vsm_sample));
  if (!r->dir || !r->theta_rel || !r->omega || !r->pe || !r->nbuf || !r->last ||
      vsm_metrics_init(&r->m, n, plan->t_first) != VSM_OK) {
    snprintf(err, errlen, "%s: out of memory", dir);
    vsm_recorder_free(r);
    return VSM_ENOMEM;
  }
  char path[4200];
  snprintf(path, sizeof path, "%s/trajectory.csv", dir);
  r->csv = fopen(path, "w");
  if (!r->csv) {
    snprintf(err, errlen, "%s: cannot write: %s", path, strerror(errno));
    vsm_recorder_free(r);
    return VSM_EIO;
  }
  fputs("t,node,theta,omega,theta_rel,z,u,p_m,p_e\n", r->csv);
  snprintf(path, sizeof path, "%s/coi.csv", dir);
  r->coi = fopen(path, "w");
  if (!r->coi) {
    snprintf(err, errlen, "%s: cannot write: %s", path, strerror(errno));
    vsm_recorder_free(r);
    return VSM_EIO;
  }
  fputs("t,omega_coi,rocof\n", r->coi);
  r->nadir = r->t_nadir = r->rocof_max = r->t_rocof_max = r->omega_coi = NAN;
  r->prev_step = -1;
  return VSM_OK;
}

/* -0 is written as 0 (x + 0.0 is +0 for x = -0 and x otherwise): the sign of a zero carries
 * no information here and only confuses text comparisons. */
static double no_neg0(double x) { return x + 0.0; }

int vsm_recorder_push(vsm_recorder *r, long step, const vsm_sample *rows) {
  const vsm_plan *pl = r->plan;
  const vsm_scenario *s = pl->s;
  const size_t n = pl->n;
  double num = 0.0, den = 0.0;
  for (size_t i = 0; i < n; i++) {
    num += pl->coi_w[i] * rows[i].theta;
    den += pl->coi_w[i];
  }
  const double coi = num / den;
  for (size_t i = 0; i < n; i++) {
    size_t k = 0;
    for (size_t e = pl->nb_off[i]; e < pl->nb_off[i + 1]; e++)
      r->nbuf[k++] = rows[pl->nb_idx[e]].theta;
    r->pe[i] = vsm_coupling_sum_phi(rows[i].theta, k, pl->nb_K + pl->nb_off[i],
                                    pl->s->lossy ? pl->nb_phi + pl->nb_off[i] : NULL, r->nbuf);
    r->theta_rel[i] = rows[i].theta - coi;
    r->omega[i] = rows[i].omega;
  }
  const double t = (double)step * s->dt;
  /* the COI frequency and its derivative from the right-hand side (each law's omega' with the
   * sample's p_m, p_e and u); where a weighted node's omega is algebraic, from the difference
   * with the previous sample */
  double wnum = 0.0, dnum = 0.0;
  for (size_t i = 0; i < n; i++) {
    const double w = pl->coi_w[i];
    wnum += w * rows[i].omega;
    if (w != 0.0)
      dnum += w * vsm_law_accel(&pl->params[i], rows[i].omega, rows[i].p_m, r->pe[i], rows[i].u);
  }
  const double w_coi = wnum / den;
  double rocof = dnum / den;
  if (isnan(rocof))
    rocof = r->prev_step >= 0 && step > r->prev_step
                ? (w_coi - r->prev_w_coi) / ((double)(step - r->prev_step) * s->dt)
                : 0.0;
  r->prev_step = step;
  r->prev_w_coi = w_coi;
  r->omega_coi = w_coi;
  if (t >= pl->t_first) {
    /* first sample, then strictly larger moduli: the earliest time of the extreme */
    if (isnan(r->t_nadir) || fabs(w_coi) > fabs(r->nadir)) {
      r->nadir = w_coi;
      r->t_nadir = t;
    }
    if (isnan(r->t_rocof_max) || fabs(rocof) > r->rocof_max) {
      r->rocof_max = fabs(rocof);
      r->t_rocof_max = t;
    }
  }
  int rc = vsm_metrics_push(&r->m, t, r->omega, r->theta_rel);
  if (rc != VSM_OK)
    return rc;
  int diverged = 0;
  for (size_t i = 0; i < n; i++) {
    if (!isfinite(rows[i].theta) || !isfinite(rows[i].omega) || !isfinite(rows[i].z) ||
        !(fabs(r->theta_rel[i]) <= VSM_DIVERGED_THETA_REL))
      diverged = 1;
    /* a pole slip: two coupled units more than pi apart have lost synchronism */
    for (size_t e = pl->nb_off[i]; e < pl->nb_off[i + 1]; e++)
      if (fabs(rows[i].theta - rows[pl->nb_idx[e]].theta) > VSM_PI)
        diverged = 1;
  }
  if (step % s->output_every == 0 || step == r->final_step || diverged) {
    for (size_t i = 0; i < n; i++) {
      const double v[7] = {no_neg0(rows[i].theta), no_neg0(rows[i].omega), no_neg0(r->theta_rel[i]),
                           no_neg0(rows[i].z),     no_neg0(rows[i].u),     no_neg0(rows[i].p_m),
                           no_neg0(r->pe[i])};
      fprintf(r->csv, "%.17g,%u,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", t, s->nodes[i].id,
              v[0], v[1], v[2], v[3], v[4], v[5], v[6]);
      if (r->on_row)
        r->on_row(r->on_row_ctx, step, t, s->nodes[i].id, v);
    }
    fprintf(r->coi, "%.17g,%.17g,%.17g\n", t, no_neg0(w_coi), no_neg0(rocof));
  }
  memcpy(r->last, rows, n * sizeof *rows);
  r->last_step = step;
  return diverged ? VSM_EUNSTABLE : VSM_OK;
}

static cJSON *num_or_null(double v) { return isfinite(v) ? cJSON_CreateNumber(v) : cJSON_CreateNull(); }

/* summary.json's arrays of one object per link (the delays' links, the latencies) are written
 * straight to the file: as a cJSON tree they cost about 600 bytes a link (8.5 MB at the end of
 * a 118-node all-to-all run, 13 806 links). The tree holds a marker string in their place;
 * each item is printed on its own, as cJSON would print it there (the same numbers, the
 * item's lines indented by the array's depth), and the marker replaced by them. */
#define SPLICE_MARK "vsm:array-written-apart"

typedef struct {
  const char *key; /* the array's key */
  int depth;       /* tabs before the key (1: a key of the top object) */
  size_t n;
  void (*fill)(const void *ctx, size_t k, cJSON *o); /* item k's members into o */
  const void *ctx;
} splice;

static void add_spliced(cJSON *obj, const splice *sp) {
  cJSON_AddStringToObject(obj, sp->key, SPLICE_MARK);
}

/* text (vsm_json_print of the tree) to f with the spliced arrays in the order they appear; 0 or
 * -1 (a write failed or a marker is missing) */
static int write_spliced(FILE *f, const char *text, const splice *sp, size_t nsp) {
  const char *p = text;
  for (size_t i = 0; i < nsp; i++) {
    char needle[160];
    int len = snprintf(needle, sizeof needle, "\n%.*s\"%s\":\t\"" SPLICE_MARK "\"",
                       sp[i].depth, "\t\t\t\t\t\t\t\t", sp[i].key);
    const char *q = strstr(p, needle);
    if (!q || len <= 0 || (size_t)len >= sizeof needle)
      return -1;
    const size_t head = (size_t)(q - p) + (size_t)len - strlen("\"" SPLICE_MARK "\"");
    if (fwrite(p, 1, head, f) != head || fputc('[', f) == EOF)
      return -1;
    for (size_t k = 0; k < sp[i].n; k++) {
      cJSON *o = cJSON_CreateObject();
      if (!o)
        return -1;
      sp[i].fill(sp[i].ctx, k, o);
      char *t = vsm_json_print(o, 1);
      cJSON_Delete(o);
      if (!t)
        return -1;
      int bad = 0;
      for (const char *c = t; *c && !bad; c++) /* each line one array depth further in */
        bad = fputc(*c, f) == EOF ||
              (*c == '\n' && fprintf(f, "%.*s", sp[i].depth + 1, "\t\t\t\t\t\t\t\t\t") < 0);
      free(t);
      if (bad || (k + 1 < sp[i].n && fputs(", ", f) == EOF))
        return -1;
    }
    if (fputc(']', f) == EOF)
      return -1;
    p = q + len;
  }
  return fputs(p, f) == EOF ? -1 : 0;
}

/* the delays' links: from, to, steps */
static void fill_delay_link(const void *ctx, size_t k, cJSON *o) {
  const vsm_plan *pl = ctx;
  const size_t i = vsm_csr_row(pl->nb_off, pl->n, k); /* the receiver of link k */
  cJSON_AddNumberToObject(o, "from", pl->s->nodes[pl->nb_idx[k]].id);
  cJSON_AddNumberToObject(o, "to", pl->s->nodes[i].id);
  cJSON_AddNumberToObject(o, "steps", (double)pl->nb_delay[k]);
}

static void fill_latency(const void *ctx, size_t k, cJSON *o) {
  const vsm_recorder_final *fin = ctx;
  vsm_link_latency got;
  const vsm_link_latency *l = fin->latency ? &fin->latency[k] : &got;
  if (!fin->latency)
    fin->latency_get(fin->latency_ctx, k, &got);
  cJSON_AddNumberToObject(o, "from", l->from);
  cJSON_AddNumberToObject(o, "to", l->to);
  cJSON_AddNumberToObject(o, "samples", (double)l->count);
  cJSON_AddItemToObject(o, "median_s", num_or_null(l->median));
  cJSON_AddItemToObject(o, "p99_s", num_or_null(l->p99));
}

void vsm_recorder_set_final(vsm_recorder *r, long step) { r->final_step = step; }

int vsm_recorder_finish(vsm_recorder *r, const vsm_recorder_final *fin, char *err, size_t errlen) {
  const vsm_plan *pl = r->plan;
  const vsm_scenario *s = pl->s;
  int rc = VSM_OK;
  if (r->csv) {
    if (fclose(r->csv) != 0) {
      snprintf(err, errlen, "%s/trajectory.csv: write failed: %s", r->dir, strerror(errno));
      rc = VSM_EIO;
    }
    r->csv = NULL;
  }
  if (r->coi) {
    if (fclose(r->coi) != 0 && rc == VSM_OK) {
      snprintf(err, errlen, "%s/coi.csv: write failed: %s", r->dir, strerror(errno));
      rc = VSM_EIO;
    }
    r->coi = NULL;
  }
  vsm_metrics_result mr;
  vsm_metrics_result_get(&r->m, &mr);
  cJSON *j = cJSON_CreateObject();
  splice sp[2];
  size_t nsp = 0;
  cJSON_AddStringToObject(j, "scenario", s->name);
  cJSON_AddStringToObject(j, "scenario_file", s->path);
  cJSON_AddStringToObject(j, "controller", s->controller == VSM_CTRL_PI_WASHOUT ? "pi_washout" : "none");
  cJSON_AddStringToObject(j, "mode", fin->mode);
  if (fin->exchange)
    cJSON_AddStringToObject(j, "exchange", fin->exchange);
  cJSON_AddStringToObject(j, "status", fin->status);
  if (fin->reason)
    cJSON_AddStringToObject(j, "reason", fin->reason);
  if (fin->run_id) {
    char rid[16];
    snprintf(rid, sizeof rid, "%08x", (unsigned)fin->run_id);
    cJSON_AddStringToObject(j, "run_id", rid);
  }
  cJSON_AddNumberToObject(j, "n_nodes", (double)pl->n);
  cJSON_AddNumberToObject(j, "dt", s->dt);
  /* an open-ended run (--t-end inf) has no end time: null, and open_ended says why (JSON has
   * no infinity; the length it reached is steps and t_final) */
  cJSON_AddItemToObject(j, "t_end", isfinite(s->t_end) ? cJSON_CreateNumber(s->t_end)
                                                       : cJSON_CreateNull());
  cJSON_AddBoolToObject(j, "open_ended", !isfinite(s->t_end));
  cJSON_AddNumberToObject(j, "steps", (double)(r->last_step < 0 ? 0 : r->last_step));
  cJSON_AddNumberToObject(j, "t_final", r->last_step < 0 ? 0.0 : (double)r->last_step * s->dt);
  cJSON_AddNumberToObject(j, "wall_seconds", fin->wall_seconds);
  if (fin->startup_seconds >= 0)
    cJSON_AddNumberToObject(j, "startup_seconds", fin->startup_seconds);
  cJSON_AddNumberToObject(j, "t_first_disturbance", pl->t_first);
  cJSON_AddItemToObject(j, "peak_abs_omega", num_or_null(mr.peak_abs_omega));
  cJSON_AddItemToObject(j, "t_peak", num_or_null(mr.t_peak));
  cJSON_AddItemToObject(j, "settling_time", num_or_null(mr.settling_time));
  cJSON_AddBoolToObject(j, "settled", mr.settled);
  cJSON_AddItemToObject(j, "max_abs_theta_rel", num_or_null(mr.max_abs_theta_rel));
  {
    /* centre-of-inertia frequency (coi.csv): the extreme after the first disturbance, the
     * largest rate of change, the final value */
    cJSON *nd = cJSON_AddObjectToObject(j, "nadir");
    cJSON_AddItemToObject(nd, "value", num_or_null(r->nadir));
    cJSON_AddItemToObject(nd, "t", num_or_null(r->t_nadir));
    cJSON_AddItemToObject(j, "rocof_max", num_or_null(r->rocof_max));
    cJSON_AddItemToObject(j, "t_rocof_max", num_or_null(r->t_rocof_max));
    cJSON_AddItemToObject(j, "omega_coi_final", num_or_null(r->omega_coi));
  }
  /* stability: diverged runs are unstable; otherwise a growing oscillation is, a decaying or
   * absent one is not (see vsm_metrics.h for the growth-rate estimate) */
  const bool diverged = strcmp(fin->status, "unstable") == 0;
  const bool stable = !diverged && (isnan(mr.growth_rate) || mr.growth_rate < 0.0 || mr.settled);
  cJSON_AddItemToObject(j, "growth_rate", num_or_null(mr.growth_rate));
  cJSON_AddBoolToObject(j, "stable", stable);
  if (r->last_step >= 0) {
    /* steady state: the centre-of-inertia frequency and how far it is from the reference
     * (the washout hands the final frequency back to the power balance, so a reference step
     * is not fully tracked) */
    double num = 0.0, den = 0.0, wref[3];
    for (size_t i = 0; i < pl->n; i++) {
      num += pl->coi_w[i] * r->last[i].omega;
      den += pl->coi_w[i];
    }
    vsm_plan_omega_ref(pl, r->last_step, wref);
    cJSON_AddNumberToObject(j, "omega_ref_final", wref[0]);
    cJSON_AddItemToObject(j, "omega_steady", num_or_null(num / den));
    cJSON_AddItemToObject(j, "tracking_error", num_or_null(num / den - wref[0]));
  }
  cJSON *nodes = cJSON_AddArrayToObject(j, "nodes");
  for (size_t i = 0; i < pl->n && r->last_step >= 0; i++) {
    cJSON *o = cJSON_CreateObject();
    const vsm_sample *x = &r->last[i];
    cJSON_AddNumberToObject(o, "id", s->nodes[i].id);
    cJSON_AddStringToObject(o, "type", vsm_law_name(pl->params[i].law));
    cJSON_AddItemToObject(o, "p_m", num_or_null(x->p_m));
    cJSON_AddItemToObject(o, "u", num_or_null(x->u));
    cJSON_AddItemToObject(o, "p_e", num_or_null(r->pe[i]));
    cJSON_AddItemToObject(o, "error", num_or_null(x->p_m + x->u - r->pe[i]));
    cJSON_AddItemToObject(o, "theta_rel_final", num_or_null(r->theta_rel[i]));
    cJSON_AddItemToObject(o, "omega_final", num_or_null(x->omega));
    cJSON_AddItemToObject(o, "peak_abs_omega", num_or_null(vsm_metrics_node_peak(&r->m, i)));
    cJSON_AddNumberToObject(o, "zero_crossings", vsm_metrics_zero_crossings(&r->m, i));
    cJSON_AddItemToArray(nodes, o);
  }
  /* the delay model as run: effective delays in steps, every link's; a run without any says
   * "none" (the links of 118 nodes all-to-all, all 0, were 400 kB of summary) */
  int any_delay = s->delay.coupling_steps || s->delay.reference_steps || s->delay.jitter > 0 ||
                  s->delay.loss > 0;
  for (size_t e = 0; !any_delay && e < pl->nb_off[pl->n]; e++)
    any_delay = pl->nb_delay[e] != 0;
  if (!any_delay) {
    cJSON_AddStringToObject(j, "delay", "none");
  } else {
    const vsm_scn_delay *d = &s->delay;
    cJSON *dj = cJSON_AddObjectToObject(j, "delay");
    cJSON_AddNumberToObject(dj, "coupling", d->coupling);
    cJSON_AddNumberToObject(dj, "coupling_steps", (double)d->coupling_steps);
    cJSON_AddNumberToObject(dj, "reference", d->reference);
    cJSON_AddNumberToObject(dj, "reference_steps", (double)d->reference_steps);
    cJSON_AddNumberToObject(dj, "jitter", d->jitter);
    cJSON_AddNumberToObject(dj, "loss", d->loss);
    cJSON_AddNumberToObject(dj, "seed", (double)d->seed);
    sp[nsp] = (splice){"links", 2, pl->nb_off[pl->n], fill_delay_link, pl};
    add_spliced(dj, &sp[nsp++]);
  }
  if (fin->n_latency) {
    sp[nsp] = (splice){"latency", 1, fin->n_latency, fill_latency, fin};
    add_spliced(j, &sp[nsp++]);
  }
  if (strcmp(fin->mode, "dds") == 0) {
    cJSON *dr = cJSON_AddObjectToObject(j, "dropped");
    cJSON_AddNumberToObject(dr, "foreign", (double)fin->dropped_foreign);
    cJSON_AddNumberToObject(dr, "invalid", (double)fin->dropped_invalid);
    cJSON *fe = cJSON_AddArrayToObject(j, "foreign_endpoints");
    for (size_t k = 0; k < fin->n_foreign; k++) {
      const vsm_foreign_endpoint *f = &fin->foreign[k];
      cJSON *o = cJSON_CreateObject();
      cJSON_AddStringToObject(o, "topic", f->topic);
      cJSON_AddStringToObject(o, "kind", f->kind);
      cJSON_AddStringToObject(o, "participant", f->participant);
      cJSON_AddStringToObject(o, "guid", f->guid);
      cJSON_AddItemToArray(fe, o);
    }
  }
  if (fin->events) {
    cJSON *ev = cJSON_AddArrayToObject(j, "events");
    for (size_t k = 0; k < fin->events->n; k++) {
      const vsm_event_rec *e = &fin->events->v[k];
      cJSON *o = cJSON_CreateObject();
      cJSON_AddNumberToObject(o, "step", (double)e->step);
      cJSON_AddNumberToObject(o, "t", (double)e->step * s->dt);
      cJSON_AddStringToObject(o, "kind", vsm_event_kind_name(e->kind));
      if (e->kind == VSM_EV_DP) {
        cJSON_AddNumberToObject(o, "node", e->node);
        cJSON_AddBoolToObject(o, "balanced", e->balanced);
      }
      if (e->kind != VSM_EV_STOP)
        cJSON_AddNumberToObject(o, "value", e->value);
      cJSON_AddStringToObject(o, "source", e->source);
      cJSON_AddItemToArray(ev, o);
    }
  }
  {
    /* the synchronous frequency Omega of the equilibrium before and after the disturbances
     * (rad/s; D_i Omega = P_i - P_e,i(theta*)): 0 for a balanced lossless network */
    cJSON *sf = cJSON_AddObjectToObject(j, "synchronous_frequency");
    cJSON_AddItemToObject(sf, "initial", num_or_null(pl->Omega0));
    cJSON_AddItemToObject(sf, "final", pl->have_final_eq ? num_or_null(pl->Omega_final)
                                                         : cJSON_CreateNull());
  }
  cJSON *eq = cJSON_AddArrayToObject(j, "equilibrium");
  cJSON *eq0 = cJSON_AddArrayToObject(j, "equilibrium_initial");
  for (size_t i = 0; i < pl->n; i++) {
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "id", s->nodes[i].id);
    if (pl->have_final_eq)
      cJSON_AddNumberToObject(o, "theta_rel", pl->theta_final_eq[i]);
    else
      cJSON_AddNullToObject(o, "theta_rel");
    cJSON_AddItemToArray(eq, o);
    o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "id", s->nodes[i].id);
    cJSON_AddNumberToObject(o, "theta_rel", pl->theta0[i]);
    cJSON_AddItemToArray(eq0, o);
  }
  char *text = vsm_json_print(j, 1);
  cJSON_Delete(j);
  char path[4200];
  snprintf(path, sizeof path, "%s/summary.json", r->dir);
  FILE *f = text ? fopen(path, "w") : NULL;
  int wrote = f && write_spliced(f, text, sp, nsp) == 0 && fputc('\n', f) >= 0;
  if (f && fclose(f) != 0)
    wrote = 0;
  if (!wrote) {
    if (rc == VSM_OK)
      snprintf(err, errlen, "%s: cannot write: %s", path, text ? strerror(errno) : "out of memory");
    rc = VSM_EIO;
  }
  free(text);
  return rc;
}

void vsm_recorder_print_table(const vsm_recorder *r, FILE *out) {
  const vsm_plan *pl = r->plan;
  const vsm_scenario *s = pl->s;
  if (r->last_step < 0)
    return;
  int pi = 0, typed = 0; /* a PI anywhere (per-node controllers), a law other than vsm */
  for (size_t i = 0; i < pl->n; i++) {
    pi |= pl->params[i].ctrl == VSM_CTRL_PI_WASHOUT;
    typed |= pl->params[i].law != VSM_LAW_VSM;
  }
  fprintf(out, "Steady-state power sharing at t = %.3f s: %s (%s)\n", (double)r->last_step * s->dt,
          s->name, pi ? "reference-tracking PI with washout" : "natural, no reference");
  const char *osc = typed ? "Osc.  Type " : "Osc.";
  if (pi)
    fprintf(out, "%-*s %12s %14s %12s %12s\n", typed ? 11 : 6, osc, "P_m (pu)", "u (pu)", "P_e (pu)", "Error");
  else
    fprintf(out, "%-*s %12s %12s %12s\n", typed ? 11 : 6, osc, "P_m (pu)", "P_e (pu)", "Error");
  double sm = 0.0, se = 0.0, su = 0.0;
  for (size_t i = 0; i < pl->n; i++) {
    const vsm_sample *x = &r->last[i];
    double e = x->p_m + x->u - r->pe[i];
    sm += x->p_m;
    se += r->pe[i];
    su += x->u;
    char who[32];
    if (typed)
      snprintf(who, sizeof who, "%-5u %-5s", s->nodes[i].id, vsm_law_name(pl->params[i].law));
    else
      snprintf(who, sizeof who, "%u", s->nodes[i].id);
    if (pi)
      fprintf(out, "%-*s %12.5f %14.3e %12.5f %12.1e\n", typed ? 11 : 6, who, x->p_m, x->u, r->pe[i], e);
    else
      fprintf(out, "%-*s %12.5f %12.5f %12.1e\n", typed ? 11 : 6, who, x->p_m, r->pe[i], e);
  }
  if (pi)
    fprintf(out, "%-*s %12.5f %14.3e %12.5f %12s\n", typed ? 11 : 6, "Total", sm + 0.0, su, se + 0.0, "---");
  else
    fprintf(out, "%-*s %12.5f %12.5f %12s\n", typed ? 11 : 6, "Total", sm + 0.0, se + 0.0, "---");
}

void vsm_recorder_free(vsm_recorder *r) {
  if (r->csv)
    fclose(r->csv);
  if (r->coi)
    fclose(r->coi);
  vsm_metrics_free(&r->m);
  free(r->dir);
  free(r->theta_rel);
  free(r->omega);
  free(r->pe);
  free(r->nbuf);
  free(r->last);
  memset(r, 0, sizeof *r);
}

double vsm_recorder_estimate_bytes(double steps, long output_every, size_t n_nodes) {
  const double samples = steps / (double)(output_every > 0 ? output_every : 1) + 2.0;
  return 160.0 * samples * (double)n_nodes;
}
