/* vsm-node: one generator process. Parses flags and runs vsm_node_run(). */
#define _GNU_SOURCE /* sched_setaffinity, CPU_SET */
#include <errno.h>
#include <getopt.h>
#include <sched.h>
#include <string.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_coord_cli.h"
#include "vsm_log.h"
#include "vsm_node.h"
#include "vsm_relay_cli.h"
#include "vsm_spawn.h"

static volatile sig_atomic_t stop_flag; /* signals caught (vsm_cli_signals) */

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-node --id ID [--run RUN_ID] [--domain D] [--start-timeout S] [--verbose]\n"
          "       vsm-node --spawn SPEC STATUS_DIR [flags]   (many nodes, forked: nodes/vsm_spawn.h)\n"
          "One generator of a vsmsync co-simulation. Its parameters come from the coordinator.\n"
          "  -i, --id ID            node id (positive integer, as in the scenario)\n"
          "  -r, --run RUN_ID       join only this run (hex, as the coordinator prints); default any\n"
          "  -d, --domain D         DDS domain id (default $VSM_DOMAIN or 0)\n"
          "  -t, --start-timeout S  seconds to wait for the coordinator (default "
          VSM_CLI_XSTR(VSM_CLI_START_TIMEOUT) ", times\n"
          "                         $VSM_TIMEOUT_SCALE if set)\n"
          "  -c, --cpu K            run on CPU K only (run_scenario.sh places neighbours on one\n"
          "                         core: vsm-coordinator --dds-layout --cpus)\n"
          "  -v, --verbose          debug logging\n"
          "  -h, --help             this text\n"
          "Exit status: 0 run completed, 1 run failed, 2 usage error or id refused.\n");
}

static int node_main(int argc, char **argv) {
  vsm_log_init("vsm-node", VSM_LOG_INFO);
  static const struct option opts[] = {{"id", required_argument, NULL, 'i'},
                                       {"run", required_argument, NULL, 'r'},
                                       {"domain", required_argument, NULL, 'd'},
                                       {"start-timeout", required_argument, NULL, 't'},
                                       {"cpu", required_argument, NULL, 'c'},
                                       {"verbose", no_argument, NULL, 'v'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  long v;
  vsm_node_opts o = {0, 0, 0, VSM_CLI_START_TIMEOUT, &stop_flag, -1};
  int cpu = -1;
  /* test-only fault injection: a node that is alive (its DDS lease renewed) but stuck */
  const char *env_stall = getenv("VSM_NODE_STALL_AT");
  if (env_stall && *env_stall && vsm_cli_long(env_stall, 0, 1L << 40, &v) == 0)
    o.stall_at = v;
  char err[1024];
  double scale;
  if (vsm_cli_env_scale(&scale, err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  o.start_timeout *= scale;
  vsm_cli_flags fl = {
      .shortopts = ":i:r:d:t:c:vh", .longopts = opts, .run = &o.run, .domain = &o.domain};
  int c, have_id = 0;
  while ((c = vsm_cli_getopt(argc, argv, &fl, err, sizeof err)) != -1) {
    switch (c) {
    case 'i':
      if (vsm_cli_long(optarg, 1, 4294967295L, &v) != 0) {
        VSM_ERROR("--id must be a positive integer (got '%s')", optarg);
        return 2;
      }
      o.id = (uint32_t)v;
      have_id = 1;
      break;
    case 't':
      if (vsm_cli_seconds("--start-timeout", optarg, &o.start_timeout, err, sizeof err) != 0) {
        VSM_ERROR("%s", err);
        return 2;
      }
      break;
    case 'c':
      if (vsm_cli_long(optarg, 0, CPU_SETSIZE - 1, &v) != 0) {
        VSM_ERROR("--cpu must be a CPU number in [0, %d] (got '%s')", CPU_SETSIZE - 1, optarg);
        return 2;
      }
      cpu = (int)v;
      break;
    case 'v': vsm_log_set_level(VSM_LOG_DEBUG); break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }
  if (!have_id) {
    VSM_ERROR("--id is required (see --help)");
    return 2;
  }
  if (vsm_bus_check_env(err, sizeof err) != 0) { /* VSM_DDS_INDEX, ...: before DDS starts */
    VSM_ERROR("%s", err);
    return 2;
  }
  char name[32];
  snprintf(name, sizeof name, "node-%u", (unsigned)o.id);
  vsm_log_init(name, vsm_log_get_level());
  /* the log's first line says which process wrote it (to stop or inspect that one node) */
  if (o.run)
    VSM_INFO("pid %ld: vsm-node %u of run %08x, domain %u", (long)getpid(), (unsigned)o.id,
             (unsigned)o.run, (unsigned)o.domain);
  else
    VSM_INFO("pid %ld: vsm-node %u, domain %u", (long)getpid(), (unsigned)o.id, (unsigned)o.domain);
  if (cpu >= 0) { /* before DDS starts its threads: they inherit the affinity */
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    if (sched_setaffinity(0, sizeof set, &set) != 0) {
      const int e = errno;
      cpu_set_t have;
      char list[128] = "";
      if (sched_getaffinity(0, sizeof have, &have) == 0)
        for (int k = 0, n = 0; k < CPU_SETSIZE && n < 16; k++)
          if (CPU_ISSET(k, &have)) {
            const size_t l = strlen(list);
            snprintf(list + l, sizeof list - l, "%s%d", n++ ? "," : "", k);
          }
      VSM_ERROR("--cpu %d: cannot run on CPU %d (%s); this process may use CPUs %s", cpu,
                cpu, strerror(e), *list ? list : "(unknown)");
      return 2;
    }
    VSM_INFO("pinned to CPU %d", cpu);
  }
  /* keep an inherited SIG_IGN for SIGINT/SIGHUP: nodes started in the background by a script
   * end through the protocol (END/ABORT), not by a terminal's Ctrl-C */
  vsm_cli_signals(&stop_flag, 1);
  const int rc = vsm_node_run(&o);
  if (stop_flag) { /* say which signal, and from whom, ended this node */
    char why[256];
    vsm_cli_signal_text(name, why, sizeof why, NULL);
    VSM_ERROR("stopped by %s", why);
  }
  return rc;
}

int main(int argc, char **argv) {
  if (argc > 1 && !strcmp(argv[1], "--spawn"))
    return vsm_spawn_main(argc, argv,
                          &(vsm_spawn_mains){node_main, vsm_relay_main, vsm_coordinator_main});
  return node_main(argc, argv);
}
