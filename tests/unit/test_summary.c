/* test_summary: summary.json's per-link arrays (the delays' links, the latencies), which the
 * recorder writes straight to the file instead of as a cJSON tree (core/vsm_recorder.c,
 * write_spliced), read back: the file parses, is byte for byte what cJSON prints for the
 * parsed tree (so the same text a whole-tree print gave), and holds every link with its
 * values (a latency without samples: null). Oracle: the plan's links and the latencies given. */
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
#include "vsm_jsonout.h"
#include "vsm_test.h"

static double num(const cJSON *o, const char *k) {
  const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, k);
  return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

int main(void) {
  char dir[] = "/tmp/test_summary_XXXXXX", path[256], err[512];
  CHECK(mkdtemp(dir) != NULL, "temporary directory");
  snprintf(path, sizeof path, "%s/s.json", dir);
  FILE *f = fopen(path, "w");
  /* a scenario name with the characters cJSON escapes, beside the arrays written apart */
  fputs("{\"name\": \"tab\\there \\\"q\\\" vsm:array-written-apart\", \"dt\": 0.01, \"t_end\": 0.5,"
        " \"output_interval\": 0.1, \"controller\": \"none\","
        " \"nodes\": [{\"id\": 1, \"M\": 1.0, \"D\": 1.0, \"P\": 0.2},"
        " {\"id\": 2, \"M\": 1.0, \"D\": 1.0, \"P\": -0.1},"
        " {\"id\": 7, \"M\": 1.0, \"D\": 1.0, \"P\": -0.1}],"
        " \"coupling\": {\"all_to_all\": 3.0},"
        " \"delay\": {\"coupling\": 0.03, \"links\": [{\"from\": 2, \"to\": 1, \"delay\": 0.05}]}}",
        f);
  fclose(f);
  const vsm_run_request q = {.scenario = path, .t_end = NAN, .force_size = 1};
  vsm_run run;
  int ok = vsm_run_describe(&q, &run, err, sizeof err) == VSM_OK;
  CHECK(ok, "plan: %s", err);
  if (!ok)
    return vsm_test_done();
  vsm_recorder rec;
  CHECK(vsm_recorder_open(&rec, &run.plan, dir, err, sizeof err) == VSM_OK, "open: %s", err);
  CHECK(vsm_refsim_run(&run.plan, &rec) == VSM_OK, "run");
  vsm_link_latency lat[] = {{1, 2, 50, 0.001, 0.0025},   {1, 7, 0, NAN, NAN},
                            {2, 1, 51, 1e-300, 0.125},   {2, 7, 52, 1.2345678901234567, 7},
                            {7, 1, 1, 0.1, 0.2},         {7, 2, 123456789, 1.5e-5, 2.5e-5}};
  const size_t n_lat = sizeof lat / sizeof lat[0];
  vsm_recorder_final fin = {.mode = "dds", .status = "ok", .startup_seconds = -1.0,
                            .latency = lat, .n_latency = n_lat};
  CHECK(vsm_recorder_finish(&rec, &fin, err, sizeof err) == VSM_OK, "finish: %s", err);
  vsm_recorder_free(&rec);

  snprintf(path, sizeof path, "%s/summary.json", dir);
  size_t len = 0;
  char *txt = NULL;
  CHECK(vsm_file_text(path, 1 << 20, &txt, &len, err, sizeof err) == VSM_OK, "read: %s", err);
  cJSON *j = txt ? cJSON_Parse(txt) : NULL;
  CHECK(j != NULL, "summary.json parses");
  cJSON *j2 = cJSON_Parse(txt); /* printed apart: the print makes its numbers raw text */
  char *again = j2 ? vsm_json_print(j2, 1) : NULL;
  cJSON_Delete(j2);
  CHECK(again && len == strlen(again) + 1 && strncmp(txt, again, len - 1) == 0 &&
            txt[len - 1] == '\n',
        "summary.json is the print of itself (vsm_json_print), byte for byte (%zu bytes)", len);
  const cJSON *name = cJSON_GetObjectItemCaseSensitive(j, "scenario");
  CHECK(cJSON_IsString(name) && strcmp(name->valuestring, "tab\there \"q\" vsm:array-written-apart") == 0,
        "the scenario's name, with the marker's text in it, is kept");

  /* the delays' links: every edge of the plan, receiver by receiver */
  const cJSON *links = cJSON_GetObjectItemCaseSensitive(
      cJSON_GetObjectItemCaseSensitive(j, "delay"), "links");
  const vsm_plan *pl = &run.plan;
  CHECK(cJSON_IsArray(links) && (size_t)cJSON_GetArraySize(links) == pl->nb_off[pl->n],
        "delay.links: one per link (%d of %zu)", links ? cJSON_GetArraySize(links) : -1,
        pl->nb_off[pl->n]);
  size_t bad = 0, k = 0;
  for (size_t i = 0; i < pl->n; i++)
    for (size_t e = pl->nb_off[i]; e < pl->nb_off[i + 1]; e++, k++) {
      const cJSON *o = cJSON_GetArrayItem(links, (int)k);
      bad += num(o, "from") != run.s.nodes[pl->nb_idx[e]].id || num(o, "to") != run.s.nodes[i].id ||
             num(o, "steps") != (double)pl->nb_delay[e];
    }
  CHECK(bad == 0, "delay.links: from, to and steps as the plan's (%zu differ)", bad);
  const cJSON *l21 = cJSON_GetArrayItem(links, 0);
  CHECK(num(l21, "from") == 2 && num(l21, "to") == 1 && num(l21, "steps") == 5,
        "the link 2 -> 1 has its own delay, 5 steps");

  /* the latencies: as given, a link without samples null */
  const cJSON *la = cJSON_GetObjectItemCaseSensitive(j, "latency");
  CHECK(cJSON_IsArray(la) && (size_t)cJSON_GetArraySize(la) == n_lat, "latency: %zu links",
        n_lat);
  bad = 0;
  for (k = 0; k < n_lat; k++) {
    const cJSON *o = cJSON_GetArrayItem(la, (int)k);
    const cJSON *m = cJSON_GetObjectItemCaseSensitive(o, "median_s");
    const cJSON *p = cJSON_GetObjectItemCaseSensitive(o, "p99_s");
    bad += num(o, "from") != lat[k].from || num(o, "to") != lat[k].to ||
           num(o, "samples") != (double)lat[k].count;
    bad += isfinite(lat[k].median) ? !(cJSON_IsNumber(m) && m->valuedouble == lat[k].median)
                                   : !cJSON_IsNull(m);
    bad += isfinite(lat[k].p99) ? !(cJSON_IsNumber(p) && p->valuedouble == lat[k].p99)
                                : !cJSON_IsNull(p);
  }
  CHECK(bad == 0, "latency: every value as given, to the last digit (%zu differ)", bad);
  CHECK(cJSON_GetObjectItemCaseSensitive(j, "dropped") != NULL &&
            cJSON_GetObjectItemCaseSensitive(j, "equilibrium") != NULL,
        "the keys after the arrays are there");
  free(again);
  cJSON_Delete(j);
  free(txt);
  vsm_run_free(&run);
  const char *names[] = {"s.json", "coi.csv", "summary.json", "trajectory.csv", NULL};
  for (int i = 0; names[i]; i++) {
    snprintf(path, sizeof path, "%s/%s", dir, names[i]);
    unlink(path);
  }
  rmdir(dir);
  return vsm_test_done();
}
