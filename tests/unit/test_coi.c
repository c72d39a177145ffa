/* test_coi: the centre-of-inertia outputs (coi.csv, nadir, rocof_max, omega_coi_final) of the
 * shared recorder, through the in-process reference run. Oracle: with lossless coupling and a
 * uniform ratio D_i / M_i = c the COI obeys sum M omega_coi' = sum P - c sum M omega_coi (the
 * coupling cancels), so after an unbalanced step dP at t0 from equilibrium
 *   omega_coi(t) = dP / sum D (1 - e^{-c (t - t0)}),  rocof(t) = dP / sum M e^{-c (t - t0)}.
 * rocof comes from the right-hand side, so at t0 it is the full dP / sum M, which a finite
 * difference of the samples could not give. */
#define _POSIX_C_SOURCE 200809L
#include <cjson/cJSON.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_plan.h"
#include "vsm_recorder.h"
#include "vsm_refsim.h"
#include "vsm_status.h"
#include "vsm_test.h"

static char *slurp(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f)
    return NULL;
  char *buf = calloc(1, 1 << 22);
  size_t n = buf ? fread(buf, 1, (1 << 22) - 1, f) : 0;
  (void)n;
  fclose(f);
  return buf;
}

static double jnum(const cJSON *o, const char *a, const char *b) {
  const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, a);
  if (v && b)
    v = cJSON_GetObjectItemCaseSensitive(v, b);
  return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

int main(void) {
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
  vsm_scenario s;
  vsm_plan pl;
  vsm_recorder rec;
  CHECK(vsm_plan_load(path, &s, &pl, err, sizeof err) == VSM_OK, "plan: %s", err);
  CHECK(vsm_recorder_open(&rec, &pl, dir, err, sizeof err) == VSM_OK, "open: %s", err);
  CHECK(vsm_refsim_run(&pl, &rec) == VSM_OK, "run");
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
  vsm_plan_free(&pl);
  vsm_scenario_free(&s);
  const char *names[] = {"s.json", "coi.csv", "summary.json", "trajectory.csv", NULL};
  for (int k = 0; names[k]; k++) {
    snprintf(path, sizeof path, "%s/%s", dir, names[k]);
    unlink(path);
  }
  rmdir(dir);
  return vsm_test_done();
}
