/* test_coi: the centre-of-inertia outputs (coi.csv, nadir, rocof_max, omega_coi_final) of the
 * shared recorder, through the in-process reference run. Oracle: with lossless coupling and a
 * uniform ratio D_i / M_i = c the COI obeys sum M omega_coi' = sum P - c sum M omega_coi (the
 * coupling cancels), so after an unbalanced step dP at t0 from equilibrium
 *   omega_coi(t) = dP / sum D (1 - e^{-c (t - t0)}),  rocof(t) = dP / sum M e^{-c (t - t0)}.
 * rocof comes from the right-hand side, so at t0 it is the full dP / sum M, which a finite
 * difference of the samples could not give.
 * A fleet without inertia (dvoc and algebraic droop: omega is algebraic) has the plain mean as
 * its COI and no right-hand side for rocof: there rocof is the difference of omega_coi with
 * the previous step's over dt (0 at t = 0), checked against the rows (one per step). */
#define _POSIX_C_SOURCE 200809L
#include <cjson/cJSON.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_file.h"
#include "vsm_plan.h"
#include "vsm_recorder.h"
#include "vsm_refsim.h"
#include "vsm_run.h"
#include "vsm_status.h"
#include "vsm_test.h"

/* The run of the scenario file as vsm-reference describes it (no output size limit here). */
static int describe(const char *path, vsm_run *run, char *err, size_t errlen) {
  const vsm_run_request q = {.scenario = path, .t_end = NAN, .force_size = 1};
  return vsm_run_describe(&q, run, err, errlen);
}

/* a whole output file (NULL, and the test's check fails, if it cannot be read whole) */
static char *slurp(const char *path) {
  char *buf = NULL, err[256];
  if (vsm_file_read(path, (size_t)1 << 26, &buf, NULL, NULL, err, sizeof err) != VSM_OK)
    fprintf(stderr, "%s: %s\n", path, err);
  return buf;
}

static double jnum(const cJSON *o, const char *a, const char *b) {
  const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, a);
  if (v && b)
    v = cJSON_GetObjectItemCaseSensitive(v, b);
  return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

static void rm_run(const char *dir) {
  char path[256];
  const char *names[] = {"s.json", "coi.csv", "summary.json", "trajectory.csv", NULL};
  for (int k = 0; names[k]; k++) {
    snprintf(path, sizeof path, "%s/%s", dir, names[k]);
    unlink(path);
  }
  rmdir(dir);
}

/* the in-process run of the scenario text in a fresh directory (dir: its name) */
static int run_text(const char *text, char *dir) {
  char path[256], err[512];
  if (!mkdtemp(dir))
    return -1;
  snprintf(path, sizeof path, "%s/s.json", dir);
  FILE *f = fopen(path, "w");
  if (!f)
    return -1;
  fputs(text, f);
  fclose(f);
  vsm_run run;
  vsm_recorder rec;
  int ok = describe(path, &run, err, sizeof err) == VSM_OK;
  CHECK(ok, "plan: %s", err);
  if (!ok)
    return -1;
  ok = vsm_recorder_open(&rec, &run.plan, dir, err, sizeof err) == VSM_OK;
  CHECK(ok, "open: %s", err);
  if (ok) {
    CHECK(vsm_refsim_run(&run.plan, &rec) == VSM_OK, "run");
    vsm_recorder_final fin = {.mode = "reference", .status = "ok", .startup_seconds = -1.0};
    CHECK(vsm_recorder_finish(&rec, &fin, err, sizeof err) == VSM_OK, "finish: %s", err);
    vsm_recorder_free(&rec);
  }
  vsm_run_free(&run);
  return ok ? 0 : -1;
}

/* dvoc and algebraic droop only: plain-mean COI, rocof by difference of the samples */
static void inertialess(void) {
  char dir[] = "/tmp/test_coi_XXXXXX", path[256];
  const char *text =
      "{\"name\": \"coi0\", \"dt\": 0.01, \"t_end\": 1.2, \"output_interval\": 0.01,"
      " \"controller\": \"none\","
      " \"nodes\": [{\"id\": 1, \"type\": \"droop\", \"mp\": 0.5, \"tau_f\": 0.0, \"P\": 0.4},"
      " {\"id\": 2, \"type\": \"dvoc\", \"eta\": 0.4, \"v_set\": 1.0, \"P\": -0.1},"
      " {\"id\": 3, \"type\": \"dvoc\", \"eta\": 0.2, \"v_set\": 1.0, \"P\": -0.3}],"
      " \"coupling\": {\"all_to_all\": 2.0},"
      " \"disturbances\": [{\"t\": 0.5, \"node\": 1, \"dP\": 0.2, \"balanced\": false}]}";
  if (run_text(text, dir) != 0)
    return;
  /* the mean of the nodes' omega in trajectory.csv, per sample (rows in time order, 3 nodes) */
  snprintf(path, sizeof path, "%s/trajectory.csv", dir);
  char *traj = slurp(path);
  double mean[256];
  size_t nt = 0, nrow = 0;
  for (char *line = traj ? strchr(traj, '\n') : NULL; line && line[1] && nt < 256;
       line = strchr(line + 1, '\n')) {
    double t, th, w;
    unsigned id;
    if (sscanf(line + 1, "%lf,%u,%lf,%lf", &t, &id, &th, &w) != 4)
      break;
    if (nrow % 3 == 0)
      mean[nt] = 0.0;
    mean[nt] += w;
    if (++nrow % 3 == 0) {
      mean[nt] /= 3.0;
      nt++;
    }
  }
  free(traj);
  snprintf(path, sizeof path, "%s/coi.csv", dir);
  char *csv = slurp(path);
  size_t rows = 0;
  double prev_t = NAN, prev_w = NAN, maxe_mean = 0.0, maxe_diff = 0.0, max_r = 0.0, t_max = NAN;
  double r0 = NAN, r_after = 0.0;
  for (char *line = csv ? strchr(csv, '\n') : NULL; line && line[1];
       line = strchr(line + 1, '\n')) {
    double t, w, r;
    if (sscanf(line + 1, "%lf,%lf,%lf", &t, &w, &r) != 3)
      break;
    if (rows < nt)
      maxe_mean = fmax(maxe_mean, fabs(w - mean[rows]));
    if (rows == 0) {
      r0 = r;
    } else {
      const double d = (w - prev_w) / (t - prev_t);
      maxe_diff = fmax(maxe_diff, fabs(r - d) / fmax(1.0, fabs(d)));
    }
    if (isnan(t_max) || fabs(r) > max_r) {
      max_r = fabs(r);
      t_max = t;
    }
    if (fabs(t - 0.5) < 1e-9)
      r_after = r;
    prev_t = t;
    prev_w = w;
    rows++;
  }
  free(csv);
  printf("inertia-less fleet: %zu rows, omega_coi - mean %.3g, rocof - difference %.3g, "
         "rocof at the step %.4g\n",
         rows, maxe_mean, maxe_diff, r_after);
  CHECK(rows == 121 && nt == 121, "one row per output sample (%zu, trajectory %zu)", rows, nt);
  CHECK(maxe_mean < 1e-15, "omega_coi is the plain mean of the nodes' omega: %g", maxe_mean);
  CHECK(r0 == 0.0, "rocof on the first row: 0 (got %g)", r0);
  CHECK(maxe_diff < 1e-12, "rocof = difference of omega_coi over dt: %g", maxe_diff);
  CHECK(r_after > 0.0, "the step raises the COI frequency at once: rocof %g > 0 at t0", r_after);
  snprintf(path, sizeof path, "%s/summary.json", dir);
  char *txt = slurp(path);
  cJSON *j = txt ? cJSON_Parse(txt) : NULL;
  CHECK(j != NULL, "summary.json parses (inertia-less)");
  CHECK_NEAR(jnum(j, "rocof_max", NULL), max_r, 1e-15, "rocof_max is the largest |rocof| row");
  CHECK_NEAR(jnum(j, "t_rocof_max", NULL), t_max, 1e-12, "at its time");
  cJSON_Delete(j);
  free(txt);
  rm_run(dir);
}

int main(void) {
  inertialess();
  char dir[] = "/tmp/test_coi_XXXXXX";
  if (!mkdtemp(dir))
    return 1;
  char path[256], err[512];
  snprintf(path, sizeof path, "%s/s.json", dir);
  FILE *f = fopen(path, "w");
  /* D / M = 1.5 everywhere; unbalanced step of -0.3 on node 2 at t0 = 1 */
  fputs("{\"name\": \"coi\", \"dt\": 0.01, \"t_end\": 4, \"output_interval\": 0.05,"
        " \"controller\": \"none\","
        " \"nodes\": [{\"id\": 1, \"M\": 2.0, \"D\": 3.0, \"P\": 0.6},"
        " {\"id\": 2, \"M\": 3.0, \"D\": 4.5, \"P\": -0.3}, {\"id\": 3, \"M\": 2.5, \"D\": 3.75,"
        " \"P\": -0.3}], \"coupling\": {\"all_to_all\": 8.0},"
        " \"disturbances\": [{\"t\": 1.0, \"node\": 2, \"dP\": -0.3, \"balanced\": false}]}",
        f);
  fclose(f);
  vsm_run run;
  vsm_recorder rec;
  CHECK(describe(path, &run, err, sizeof err) == VSM_OK, "plan: %s", err);
  CHECK(vsm_recorder_open(&rec, &run.plan, dir, err, sizeof err) == VSM_OK, "open: %s", err);
  CHECK(vsm_refsim_run(&run.plan, &rec) == VSM_OK, "run");
  vsm_recorder_final fin = {.mode = "reference", .status = "ok", .startup_seconds = -1.0};
  CHECK(vsm_recorder_finish(&rec, &fin, err, sizeof err) == VSM_OK, "finish: %s", err);
  vsm_recorder_free(&rec);

  const double dP = -0.3, sM = 7.5, sD = 11.25, c = 1.5, t0 = 1.0;
  snprintf(path, sizeof path, "%s/coi.csv", dir);
  char *csv = slurp(path);
  CHECK(csv && strncmp(csv, "t,omega_coi,rocof\n", 18) == 0, "coi.csv header");
  size_t rows = 0;
  double maxe_w = 0.0, maxe_r = 0.0, r_at_t0 = NAN, last_w = NAN, last_t = NAN;
  for (char *line = csv ? strchr(csv, '\n') : NULL; line && line[1];
       line = strchr(line + 1, '\n')) {
    double t, w, r;
    if (sscanf(line + 1, "%lf,%lf,%lf", &t, &w, &r) != 3)
      break;
    rows++;
    const double tau = t - t0;
    const double we = tau >= 0 ? dP / sD * (1.0 - exp(-c * tau)) : 0.0;
    const double re = tau >= 0 ? dP / sM * exp(-c * tau) : 0.0;
    maxe_w = fmax(maxe_w, fabs(w - we));
    maxe_r = fmax(maxe_r, fabs(r - re));
    if (fabs(tau) < 1e-9)
      r_at_t0 = r;
    last_w = w;
    last_t = t;
  }
  printf("coi.csv: %zu rows, max error omega_coi %.3g, rocof %.3g\n", rows, maxe_w, maxe_r);
  CHECK(rows == 81, "one row per output sample (%zu)", rows);
  CHECK(maxe_w < 1e-9, "omega_coi vs closed form: %g", maxe_w);
  CHECK(maxe_r < 1e-9, "rocof vs closed form: %g", maxe_r);
  CHECK_NEAR(r_at_t0, dP / sM, 1e-12, "rocof at t0 = dP / sum M (right-hand side)");
  CHECK(last_t == 4.0, "last row at t_end");
  free(csv);

  snprintf(path, sizeof path, "%s/summary.json", dir);
  char *txt = slurp(path);
  cJSON *j = txt ? cJSON_Parse(txt) : NULL;
  CHECK(j != NULL, "summary.json parses");
  const double wend = dP / sD * (1.0 - exp(-c * 3.0));
  CHECK_NEAR(jnum(j, "nadir", "value"), wend, 1e-9, "nadir: the extreme (monotone: at t_end)");
  CHECK_NEAR(jnum(j, "nadir", "t"), 4.0, 1e-12, "nadir time");
  CHECK(jnum(j, "nadir", "value") < 0.0, "nadir is signed");
  CHECK_NEAR(jnum(j, "rocof_max", NULL), fabs(dP) / sM, 1e-12, "rocof_max = |dP| / sum M");
  CHECK_NEAR(jnum(j, "t_rocof_max", NULL), t0, 1e-12, "rocof_max at t0");
  CHECK(jnum(j, "omega_coi_final", NULL) == last_w, "omega_coi_final is the last row's");
  CHECK(jnum(j, "synchronous_frequency", "initial") == 0.0, "balanced start: Omega0 = 0");
  CHECK_NEAR(jnum(j, "synchronous_frequency", "final"), dP / sD, 1e-15,
             "after the unbalanced step: Omega = dP / sum D");
  cJSON_Delete(j);
  free(txt);
  vsm_run_free(&run);
  rm_run(dir);
  return vsm_test_done();
}
