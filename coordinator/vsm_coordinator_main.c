/* vsm-coordinator: the run's coordinator process. Parses flags and runs vsm_coord_run(). */
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_coord.h"
#include "vsm_log.h"
#include "vsm_events.h"
#include "vsm_place.h"
#include "vsm_plan.h"
#include "vsm_recorder.h"
#include "vsm_scenario.h"
#include "vsm_status.h"

static volatile sig_atomic_t stop_flag;

static void on_signal(int sig) {
  (void)sig;
  stop_flag++; /* only the flag: DDS calls are not async-signal-safe; waits poll it */
}

/* --signal-note FILE: a launcher that forwards what the user did (run_scenario.sh) writes it
 * there before it signals us; a signal from our parent then takes that text as its reason. */
static const char *signal_note;

static void signal_text(char *buf, size_t len) {
  long from = 0;
  vsm_cli_signal_text("vsm-coordinator", buf, len, &from);
  if (!signal_note || from <= 0 || from != (long)getppid())
    return;
  FILE *f = fopen(signal_note, "r");
  if (!f)
    return;
  char line[512];
  if (fgets(line, sizeof line, f)) {
    line[strcspn(line, "\r\n")] = 0;
    if (line[0])
      snprintf(buf, len, "%s", line);
  }
  fclose(f);
}

/* --t-end T must be a whole number of the scenario's steps, and the trajectory must fit the
 * output limit (unless forced). t_end: NAN for the scenario's own. */
static int check_run_length(const char *path, double t_end, int force) {
  char err[1024];
  vsm_scenario s = {0};
  if (vsm_scenario_load(path, &s, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    return 2;
  }
  int rc = 0;
  double steps = (double)s.steps;
  if (isfinite(t_end)) {
    const double q = t_end / s.dt;
    const double k = floor(q + 0.5);
    steps = k;
    if (k < 1 || fabs(q - k) > 1e-9 * fmax(1.0, k)) {
      VSM_ERROR("--t-end must be a whole number of steps of dt = %g (got %g); nearest valid values "
                "are %.15g and %.15g",
                s.dt, t_end, fmax(1.0, floor(q)) * s.dt, fmax(1.0, ceil(q)) * s.dt);
      rc = 2;
    }
  }
  const double bytes = isinf(t_end) ? 0.0 : vsm_recorder_estimate_bytes(steps, s.output_every, s.n);
  if (rc == 0 && !force && bytes > VSM_OUTPUT_LIMIT) {
    VSM_ERROR("%s: the outputs would take about %.3g GB (t_end %g s, output_interval %g s, %zu "
              "nodes), more than the %.0f GB limit: use a longer output_interval or a shorter "
              "t_end, or give --force-size",
              path, bytes / 1e9, (double)steps * s.dt, s.output_interval, s.n, VSM_OUTPUT_LIMIT / 1e9);
    rc = 2;
  }
  vsm_scenario_free(&s);
  return rc;
}

/* --check: everything the run would refuse (scenario, initial equilibrium, replay file),
 * refused now, before any process starts. */
static int check_scenario(const char *path, const char *replay, int layout, unsigned ncpu) {
  char err[1024];
  vsm_scenario s = {0};
  vsm_plan plan;
  if (vsm_plan_load(path, &s, &plan, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    return 2;
  }
  int rc = 0;
  if (vsm_bus_check_capacity(s.n, err, sizeof err) != 0) {
    VSM_ERROR("%s: %s", path, err);
    rc = 2;
  }
  if (rc == 0 && vsm_bus_check_env(err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    rc = 2;
  }
  if (rc == 0 && replay) {
    vsm_event_log log = {0};
    long stop = -1;
    if (vsm_events_read_csv(replay, &log, err, sizeof err) != VSM_OK ||
        vsm_events_apply(&log, replay, &plan, &stop, err, sizeof err) != VSM_OK) {
      VSM_ERROR("%s", err);
      rc = 2;
    }
    vsm_events_free(&log);
  }
  /* --dds-layout: each node's position (1..N, the coordinator is 0) and its neighbours'
   * positions, from which a launcher gives every process its discovery peers */
  /* With the one-round exchange a node also hears its neighbours' neighbours. */
  const int hop = plan.exchange == VSM_EXCHANGE_ONE_ROUND;
  unsigned char *peer = calloc(s.n + 1, 1);
  /* --cpus N: each node's CPU slot, printed after its position: 0..B-1 for B blocks of the
   * coupling graph, B = vsm_place_blocks(n, N) <= N (core/vsm_place.h) */
  unsigned *slot = ncpu ? calloc(s.n + 1, sizeof *slot) : NULL;
  if (rc == 0 && ncpu &&
      (!slot || vsm_place(s.n, plan.nb_off, plan.nb_idx, vsm_place_blocks(s.n, ncpu), slot) != 0)) {
    VSM_ERROR("out of memory placing %zu nodes on %u CPUs", s.n, ncpu);
    rc = 1;
  }
  /* with a relay (position N + 1) a node talks to it alone, and it to every node */
  for (size_t i = 0; rc == 0 && i < s.n; i++) {
    printf("%u", s.nodes[i].id);
    if (layout && peer && plan.relay) {
      printf(" %zu ", i + 1);
      if (slot)
        printf("%u ", slot[i]);
      printf("%zu", s.n + 1);
    } else if (layout && peer) {
      memset(peer, 0, s.n);
      for (size_t e = plan.nb_off[i]; e < plan.nb_off[i + 1]; e++) {
        const size_t j = plan.nb_idx[e];
        peer[j] = 1;
        for (size_t f = plan.nb_off[j]; hop && f < plan.nb_off[j + 1]; f++)
          peer[plan.nb_idx[f]] = 1;
      }
      peer[i] = 0;
      printf(" %zu ", i + 1);
      if (slot)
        printf("%u ", slot[i]);
      int first = 1;
      for (size_t j = 0; j < s.n; j++)
        if (peer[j]) {
          printf("%s%zu", first ? "" : ",", j + 1);
          first = 0;
        }
    }
    putchar('\n');
  }
  if (rc == 0 && layout && plan.relay) { /* the relay: no CPU slot of its own ("-") */
    printf("relay %zu %s", s.n + 1, slot ? "- " : "");
    for (size_t j = 0; j < s.n; j++)
      printf("%s%zu", j ? "," : "", j + 1);
    putchar('\n');
  }
  free(peer);
  free(slot);
  vsm_plan_free(&plan);
  vsm_scenario_free(&s);
  return rc;
}

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-coordinator SCENARIO.json [--out DIR] [--run RUN_ID] [--domain D]\n"
          "                       [--realtime F] [--t-end T|inf] [--replay EVENTS.csv]\n"
          "                       [--start-timeout S] [--step-timeout S] [--force-size]\n"
          "                       [--quiet] [--verbose]\n"
          "Coordinate one distributed run: start the nodes separately (vsm-node --id I), or use\n"
          "launch_scripts/run_scenario.sh which starts everything.\n"
          "  -o, --out DIR          output directory (default out/<scenario name>)\n"
          "  -r, --run RUN_ID       run id: a non-zero hex number of at most 8 digits (default\n"
          "                         random). Refused (exit 2) if a coordinator on the domain already\n"
          "                         announces it; the check listens 0.4 s before anything is written\n"
          "  -d, --domain D         DDS domain id (default $VSM_DOMAIN or 0)\n"
          "  -s, --start-timeout S  seconds to wait for all nodes to join (default 30)\n"
          "  -T, --step-timeout S   seconds one step may take before the run is aborted (default 5;\n"
          "                         both defaults are multiplied by $VSM_TIMEOUT_SCALE if set)\n"
          "  -R, --realtime F       pace the run: simulated time = F x wall time (1 = real time,\n"
          "                         0.1 = slow motion); default: as fast as possible\n"
          "  -e, --t-end T|inf      end at T s instead of the scenario's t_end; inf runs until\n"
          "                         SIGINT/SIGTERM or vsm-inject --stop, then writes all outputs\n"
          "  -p, --replay FILE      apply the events of a run's events.csv instead of the\n"
          "                         scenario's disturbances (bit-identical reproduction)\n"
          "  -F, --force-size       write outputs estimated above 10 GB (refused by default)\n"
          "  -P, --progress         show progress on the terminal even if stderr is not one\n"
          "      --progress-fd N    show progress on file descriptor N (a terminal; launchers)\n"
          "  -N, --signal-note FILE  for launchers: a signal from the parent process takes the\n"
          "                         first line of FILE (what the user did) as its reason\n"
          "  -q, --quiet            no progress display (the power-sharing table still goes to\n"
          "                         stdout)\n"
          "  -c, --check            validate the scenario (and its initial equilibrium), print\n"
          "                         the node ids one per line, and exit (0 valid, 2 invalid)\n"
          "      --dds-layout       as --check, each line 'ID POS PEER_POS,...' (positions 1..N\n"
          "                         in scenario order; peers: the neighbours, and with the\n"
          "                         one-round exchange theirs): what run_scenario.sh turns into\n"
          "                         VSM_DDS_INDEX / VSM_DDS_PEERS (docs/protocol.md, section 9);\n"
          "                         a run through the relay: every node's peer is the relay,\n"
          "                         and a last line 'relay N+1 PEER_POS,...' names it\n"
          "      --cpus N           with --dds-layout: 'ID POS SLOT PEER_POS,...', SLOT the block\n"
          "                         (0..B-1, B <= N, at least 2 nodes a block) of the coupling\n"
          "                         graph, neighbours together (core/vsm_place.h): the CPU that\n"
          "                         run_scenario.sh pins the node to\n"
          "  -v, --verbose          debug logging\n"
          "  -h, --help             this text\n"
          "Exit status: 0 ok, 1 run failed or aborted, 2 usage error or invalid scenario.\n");
}

int main(int argc, char **argv) {
  const double t_launch = vsm_cli_wall();
  vsm_log_init("vsm-coordinator", VSM_LOG_INFO);
  static const struct option opts[] = {{"out", required_argument, NULL, 'o'},
                                       {"run", required_argument, NULL, 'r'},
                                       {"domain", required_argument, NULL, 'd'},
                                       {"start-timeout", required_argument, NULL, 's'},
                                       {"step-timeout", required_argument, NULL, 'T'},
                                       {"quiet", no_argument, NULL, 'q'},
                                       {"check", no_argument, NULL, 'c'},
                                       {"dds-layout", no_argument, NULL, 'L'},
                                       {"cpus", required_argument, NULL, 'C'},
                                       {"realtime", required_argument, NULL, 'R'},
                                       {"t-end", required_argument, NULL, 'e'},
                                       {"replay", required_argument, NULL, 'p'},
                                       {"progress", no_argument, NULL, 'P'},
                                       {"force-size", no_argument, NULL, 'F'},
                                       {"progress-fd", required_argument, NULL, 'G'},
                                       {"signal-note", required_argument, NULL, 'N'},
                                       {"verbose", no_argument, NULL, 'v'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  vsm_coord_opts o = {.start_timeout = 30.0, .step_timeout = 5.0, .t_end = NAN, .stop = &stop_flag,
                    .signal_text = signal_text};
  char err[1024];
  double scale; /* slow machines (sanitizers, loaded CI) scale every default deadline */
  if (vsm_cli_env_scale(&scale, err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  o.start_timeout *= scale;
  o.step_timeout *= scale;
  vsm_cli_flags fl = {.shortopts = ":o:r:d:s:T:qcLC:R:e:p:PFG:N:vh",
                      .longopts = opts,
                      .run = &o.run,
                      .domain = &o.domain,
                      .operands = 1};
  int c, check = 0;
  unsigned ncpu = 0;
  long lv;
  while ((c = vsm_cli_getopt(argc, argv, &fl, err, sizeof err)) != -1) {
    switch (c) {
    case 'o': o.out = optarg; break;
    case 's':
      if (vsm_cli_seconds("--start-timeout", optarg, &o.start_timeout, err, sizeof err) != 0) {
        VSM_ERROR("%s", err);
        return 2;
      }
      break;
    case 'T':
      if (vsm_cli_seconds("--step-timeout", optarg, &o.step_timeout, err, sizeof err) != 0) {
        VSM_ERROR("%s", err);
        return 2;
      }
      break;
    case 'q': o.quiet = 1; break;
    case 'c': check = check > 1 ? check : 1; break;
    case 'L': check = 2; break;
    case 'C':
      if (vsm_cli_long(optarg, 1, 4096, &lv) != 0) {
        VSM_ERROR("--cpus must be a whole number in [1, 4096] (got '%s')", optarg);
        return 2;
      }
      ncpu = (unsigned)lv;
      break;
    case 'R':
      if (vsm_cli_double(optarg, 1e-6, 1e6, &o.realtime) != 0) {
        VSM_ERROR("--realtime must be a factor in [1e-6, 1e6] (got '%s')", optarg);
        return 2;
      }
      break;
    case 'e':
      if (!strcmp(optarg, "inf")) {
        o.t_end = INFINITY;
      } else if (vsm_cli_double(optarg, 1e-9, 1e12, &o.t_end) != 0) {
        VSM_ERROR("--t-end must be a positive number of seconds or inf (got '%s')", optarg);
        return 2;
      }
      break;
    case 'p': o.replay = optarg; break;
    case 'P': o.progress = 1; break;
    case 'F': o.force_size = 1; break;
    case 'G': {
      long fd;
      if (vsm_cli_long(optarg, 3, 255, &fd) != 0) {
        VSM_ERROR("--progress-fd must be a file descriptor in [3, 255] (got '%s')", optarg);
        return 2;
      }
      if (isatty((int)fd)) /* otherwise silently none: progress is for people only */
        o.progress_to = fdopen((int)fd, "w");
      break;
    }
    case 'N': signal_note = optarg; break;
    case 'v': vsm_log_set_level(VSM_LOG_DEBUG); break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }
  if (optind != argc - 1) {
    VSM_ERROR("expected exactly one SCENARIO.json argument (see --help)");
    return 2;
  }
  o.scenario = argv[optind];
  if (ncpu && check < 2) {
    VSM_ERROR("--cpus only goes with --dds-layout (see --help)");
    return 2;
  }
  if (check_run_length(o.scenario, o.t_end, o.force_size) != 0)
    return 2;
  if (check)
    return check_scenario(o.scenario, o.replay, check > 1, ncpu);
  /* keep an inherited SIG_IGN for SIGINT/SIGHUP (started in the background by a script, which
   * forwards a stop as SIGTERM), so a terminal's Ctrl-C reaches only the script */
  vsm_cli_signals(on_signal, 1);
  /* start-up is measured from the launch: the launcher's time if it says (run_scenario.sh
   * exports VSM_LAUNCH_TIME, wall-clock seconds), else this process's start */
  o.launch_wall = t_launch;
  /* run_scenario.sh draws a random run id itself and says so: a collision is a 2^-32 chance
   * that the check until the clock starts still catches, so start-up does not wait for it */
  const char *drawn = getenv("VSM_RUN_DRAWN");
  o.run_drawn = o.run && drawn && strcmp(drawn, "1") == 0;
  const char *lt = getenv("VSM_LAUNCH_TIME");
  double v;
  if (lt && *lt && vsm_cli_double(lt, 0.0, 1e11, &v) == 0 && v <= t_launch && v > t_launch - 3600)
    o.launch_wall = v;
  return vsm_coord_run(&o);
}
