/* vsm-reference: the scenario solved in one process with no DDS, writing the same outputs as
 * vsm-coordinator. Users check the co-simulation against it and measure its overhead. */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_cli.h"
#include "vsm_log.h"
#include "vsm_outlock.h"
#include "vsm_recorder.h"
#include "vsm_refsim.h"
#include "vsm_run.h"
#include "vsm_status.h"

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-reference SCENARIO.json [--out DIR] [--replay EVENTS.csv] [--force-size] [--quiet]\n"
          "Solve the scenario in one process (no DDS) and write DIR/trajectory.csv,\n"
          "DIR/coi.csv and DIR/summary.json, as vsm-coordinator does for the distributed run.\n"
          "  -o, --out DIR   output directory (default: out/<scenario name>-reference)\n"
          "  -p, --replay FILE  apply a run's events.csv instead of the scenario's disturbances\n"
          "  -F, --force-size  write outputs estimated above 10 GB (refused by default)\n"
          "  -q, --quiet     do not print the power-sharing table\n"
          "  -h, --help      this text\n");
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-reference", VSM_LOG_INFO);
  static const struct option opts[] = {{"out", required_argument, NULL, 'o'},
                                       {"replay", required_argument, NULL, 'p'},
                                       {"quiet", no_argument, NULL, 'q'},
                                       {"force-size", no_argument, NULL, 'F'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  const char *out = NULL, *replay = NULL;
  int quiet = 0, force_size = 0, c;
  char err[1024];
  while ((c = vsm_cli_options(argc, argv, ":o:p:qFh", opts, err, sizeof err)) != -1) {
    switch (c) {
    case 'o':
      if (vsm_cli_out_dir(optarg, err, sizeof err) != 0) {
        VSM_ERROR("%s", err);
        return 2;
      }
      out = optarg;
      break;
    case 'p': replay = optarg; break;
    case 'q': quiet = 1; break;
    case 'F': force_size = 1; break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }
  if (vsm_cli_operands(argc, 1, 1, "exactly one SCENARIO.json argument", err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  const vsm_run_request q = {.scenario = argv[optind],
                             .t_end = NAN,
                             .replay = replay,
                             .force_size = force_size,
                             .size_rule = VSM_RUN_SIZE_RUN};
  vsm_run run;
  if (vsm_run_describe(&q, &run, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    return 2;
  }
  const vsm_scenario *s = &run.s;
  vsm_plan *plan = &run.plan;
  vsm_event_log *events = &run.events;
  vsm_recorder rec;
  char defdir[512];
  if (!out) {
    snprintf(defdir, sizeof defdir, "out/%s-reference", s->name);
    out = defdir;
  }
  int status = 1;
  vsm_outlock olock;
  const int lrc = vsm_outlock_take(&olock, out, "vsm-reference", 0, -1, err, sizeof err);
  if (lrc != VSM_OK) { /* another run's directory: refused, nothing touched */
    VSM_ERROR("%s", err);
    status = lrc == VSM_EREJECT ? 2 : 1;
    goto done_plan;
  }
  double t0 = vsm_cli_now();
  if (vsm_recorder_open(&rec, plan, out, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    goto done_plan;
  }
  const int rc = vsm_refsim_run(plan, &rec);
  if (rc != VSM_OK && rc != VSM_EUNSTABLE) {
    VSM_ERROR("run failed: %s", vsm_strstatus(rc));
    goto done_rec;
  }
  char why[128] = "";
  if (rc == VSM_EUNSTABLE) {
    snprintf(why, sizeof why, "diverged at t = %.6g s: stopped early", (double)rec.last_step * s->dt);
    VSM_WARN("run %s", why);
  }
  vsm_recorder_final fin = {.mode = "reference",
                            .status = rc == VSM_OK ? "ok" : "unstable",
                            .reason = why[0] ? why : NULL,
                            .wall_seconds = vsm_cli_now() - t0,
                            .startup_seconds = -1.0,
                            .events = events};
  vsm_events_trim(events, rec.last_step);
  vsm_plan_trim(plan, rec.last_step);
  vsm_plan_update_final_eq(plan);
  char evpath[4200];
  snprintf(evpath, sizeof evpath, "%s/events.csv", out);
  if (vsm_events_write_csv(events, s->dt, evpath, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    goto done_rec;
  }
  if (vsm_recorder_finish(&rec, &fin, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    goto done_rec;
  }
  if (!quiet)
    vsm_recorder_print_table(&rec, stdout);
  status = 0;
done_rec:
  vsm_recorder_free(&rec);
done_plan:
  vsm_outlock_release(&olock);
  vsm_run_free(&run);
  return status;
}
