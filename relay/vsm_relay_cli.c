/* The relay's command line (relay/vsm_relay.h): parses flags and runs vsm_relay_run(). Both
 * vsm-relay's main and vsm-node's spawner (a SPEC line "relay", nodes/vsm_spawn.h) call it;
 * run_scenario.sh starts the relay when the plan says so. */
#include <getopt.h>
#include <malloc.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_log.h"
#include "vsm_relay.h"
#include "vsm_relay_cli.h"

static volatile sig_atomic_t stop_flag; /* signals caught (vsm_cli_signals) */

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-relay [--run RUN_ID] [--domain D] [--start-timeout S] [--verbose]\n"
          "The relay of a dense vsmsync run: it gathers every node's State (and Stage) of a\n"
          "step and sends them to every node as one bundle, N deliveries per round instead of\n"
          "N(N-1). The coordinator tells it the run (scenario key \"exchange\").\n"
          "  -r, --run RUN_ID       join only this run (hex, as the coordinator prints); default any\n"
          "  -d, --domain D         DDS domain id (default $VSM_DOMAIN or 0)\n"
          "  -t, --start-timeout S  seconds to wait for the coordinator (default "
          VSM_CLI_XSTR(VSM_CLI_START_TIMEOUT) ", times\n"
          "                         $VSM_TIMEOUT_SCALE if set)\n"
          "  -v, --verbose          debug logging\n"
          "  -h, --help             this text\n"
          "Exit status: 0 run completed, 1 run failed, 2 usage error or refused.\n");
}

int vsm_relay_main(int argc, char **argv) {
  /* one malloc arena: Cyclone's threads would each get their own, and the relay's memory (its
   * RSS, 10 MB at most for 54 nodes) is mostly Cyclone's per-peer state (bench/README.md) */
  mallopt(M_ARENA_MAX, 1);
  vsm_log_init("relay", VSM_LOG_INFO);
  static const struct option opts[] = {{"run", required_argument, NULL, 'r'},
                                       {"domain", required_argument, NULL, 'd'},
                                       {"start-timeout", required_argument, NULL, 't'},
                                       {"verbose", no_argument, NULL, 'v'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  vsm_relay_opts o = {0, 0, VSM_CLI_START_TIMEOUT, &stop_flag};
  char err[1024];
  double scale;
  if (vsm_cli_env_scale(&scale, err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  o.start_timeout *= scale;
  vsm_cli_flags fl = {.shortopts = ":r:d:t:vh", .longopts = opts, .run = &o.run, .domain = &o.domain};
  int c;
  while ((c = vsm_cli_getopt(argc, argv, &fl, err, sizeof err)) != -1) {
    switch (c) {
    case 't':
      if (vsm_cli_seconds("--start-timeout", optarg, &o.start_timeout, err, sizeof err) != 0) {
        VSM_ERROR("%s", err);
        return 2;
      }
      break;
    case 'v': vsm_log_set_level(VSM_LOG_DEBUG); break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2;
    }
  }
  if (vsm_bus_check_env(err, sizeof err) != 0) { /* VSM_DDS_INDEX, ...: before DDS starts */
    VSM_ERROR("%s", err);
    return 2;
  }
  /* the log's first line says which process wrote it */
  if (o.run)
    VSM_INFO("pid %ld: vsm-relay of run %08x, domain %u", (long)getpid(), (unsigned)o.run,
             (unsigned)o.domain);
  else
    VSM_INFO("pid %ld: vsm-relay, domain %u", (long)getpid(), (unsigned)o.domain);
  vsm_cli_signals(&stop_flag, 1);
  const int rc = vsm_relay_run(&o);
  if (stop_flag) {
    char why[256];
    vsm_cli_signal_text("relay", why, sizeof why, NULL);
    VSM_ERROR("stopped by %s", why);
  }
  return rc;
}
