/* vsm_coordinator_main: the run's coordinator process (vsm-coordinator, or forked by the node
 * spawner). Parses flags, describes the run once (core/vsm_run: the scenario with its
 * overrides, the plan, the discovery layout) and runs vsm_coord_run() on it, or prints the
 * layout (--check, --dds-layout). */
#include <getopt.h>
#include <malloc.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <sys/resource.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_coord.h"
#include "vsm_coord_cli.h"
#include "vsm_log.h"
#include "vsm_run.h"
#include "vsm_stepcheck.h"
#include "vsm_status.h"

static volatile sig_atomic_t stop_flag; /* signals caught (vsm_cli_signals): the run counts them */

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

/* The coordinator's own refusals of a scenario, before its plan is built: more nodes than one
 * DDS domain holds, and DDS settings from the environment that the processes would refuse
 * (with --check and --dds-layout before any process starts). */
static int admit(const vsm_scenario *s, void *arg, char *err, size_t errlen) {
  const int *check = arg;
  char why[1024];
  if (vsm_bus_check_capacity(s->n, why, sizeof why) != 0) {
    snprintf(err, errlen, "%s: %s", s->path, why);
    return -1;
  }
  (void)check; /* the DDS settings are checked for a run too: a bad one is a usage error */
  if (vsm_bus_check_env(err, errlen) != 0)
    return -1;
  return 0;
}

/* --check: the node ids one per line; --dds-layout: each node's position (1..N, the
 * coordinator is 0), with --cpus its CPU slot, and its discovery peers' positions, from which
 * a launcher gives every process its discovery peers. */
static int print_layout(vsm_run *run, int layout, unsigned ncpu, unsigned nblocks,
                        const size_t *sizes) {
  char err[256];
  if (layout && nblocks) {
    size_t sum = 0;
    for (unsigned b = 0; b < nblocks; b++)
      sum += sizes[b];
    if (sum != run->s.n) {
      VSM_ERROR("--blocks: the block sizes add up to %zu, the scenario %s has %zu nodes", sum,
                run->s.path, run->s.n);
      return 2;
    }
  }
  if (layout && (nblocks ? vsm_run_layout_sized(run, nblocks, sizes, err, sizeof err)
                         : vsm_run_layout(run, ncpu, err, sizeof err)) != VSM_OK) {
    VSM_ERROR("%s", err);
    return 1;
  }
  for (size_t i = 0; i < run->s.n; i++) {
    printf("%u", run->s.nodes[i].id);
    if (layout) {
      printf(" %zu ", i + 1);
      if (run->slot)
        printf("%u ", run->slot[i]);
      for (size_t e = run->peer_off[i]; e < run->peer_off[i + 1]; e++)
        printf("%s%zu", e > run->peer_off[i] ? "," : "", run->peer_idx[e] + 1);
    }
    putchar('\n');
  }
  if (layout && run->plan.relay) { /* the relay: no CPU slot of its own ("-") */
    printf("relay %zu %s", run->s.n + 1, run->slot ? "- " : "");
    for (size_t j = 0; j < run->s.n; j++)
      printf("%s%zu", j ? "," : "", j + 1);
    putchar('\n');
  }
  return 0;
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
          "  -s, --start-timeout S  seconds to wait for all nodes to join (default "
          VSM_CLI_XSTR(VSM_CLI_START_TIMEOUT) ")\n"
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
          "                         the node ids one per line, and exit (0 valid, 2 invalid);\n"
          "                         warns when dt leaves classical RK4's stability region for\n"
          "                         a mode of the linearisation (naming it and the dt it needs)\n"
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
          "      --blocks N1,N2,... with --dds-layout, instead of --cpus: SLOT the block of\n"
          "                         sizes N1, N2, ... (adding up to the nodes; neighbouring\n"
          "                         blocks neighbours in the graph): the host each node runs on\n"
          "                         with run_scenario.sh --hosts\n"
          "  -v, --verbose          debug logging\n"
          "  -h, --help             this text\n"
          "Exit status: 0 ok, 1 run failed or aborted, 2 usage error or invalid scenario.\n");
}

int vsm_coordinator_main(int argc, char **argv) {
  const double t_launch = vsm_cli_wall();
  /* one malloc arena, as the relay: Cyclone's threads would each get their own */
  mallopt(M_ARENA_MAX, 1);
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
                                       {"blocks", required_argument, NULL, 'B'},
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
  vsm_coord_opts o = {.start_timeout = VSM_CLI_START_TIMEOUT, .step_timeout = 5.0, .stop = &stop_flag,
                      .signal_text = signal_text};
  vsm_run_request q = {.t_end = NAN, .size_rule = VSM_RUN_SIZE_ASKED, .admit = admit};
  char err[1024];
  double scale; /* slow machines (sanitizers, loaded CI) scale every default deadline */
  if (vsm_cli_env_scale(&scale, err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  o.start_timeout *= scale;
  o.step_timeout *= scale;
  vsm_cli_flags fl = {.shortopts = ":o:r:d:s:T:qcLC:B:R:e:p:PFG:N:vh",
                      .longopts = opts,
                      .run = &o.run,
                      .domain = &o.domain,
                      .operands = 1};
  int c, check = 0;
  unsigned ncpu = 0, nblocks = 0;
  static size_t sizes[1024];
  long lv;
  while ((c = vsm_cli_getopt(argc, argv, &fl, err, sizeof err)) != -1) {
    switch (c) {
    case 'o':
      if (vsm_cli_out_dir(optarg, err, sizeof err) != 0) {
        VSM_ERROR("%s", err);
        return 2;
      }
      o.out = optarg;
      break;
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
    case 'B':
      nblocks = 0;
      for (const char *p = optarg;;) {
        char *e = NULL;
        const long v = *p >= '0' && *p <= '9' ? strtol(p, &e, 10) : -1;
        if (v < 1 || v > 100000 || nblocks == 1024 || (*e && *e != ',')) {
          VSM_ERROR("--blocks must be a comma-separated list of at most 1024 whole numbers >= 1 (got '%s')",
                    optarg);
          return 2;
        }
        sizes[nblocks++] = (size_t)v;
        if (!*e)
          break;
        p = e + 1;
      }
      break;
    case 'R':
      if (vsm_cli_double(optarg, 1e-6, 1e6, &o.realtime) != 0) {
        VSM_ERROR("--realtime must be a factor in [1e-6, 1e6] (got '%s')", optarg);
        return 2;
      }
      break;
    case 'e':
      if (!strcmp(optarg, "inf")) {
        q.t_end = INFINITY;
      } else if (vsm_cli_double(optarg, 1e-9, 1e12, &q.t_end) != 0) {
        VSM_ERROR("--t-end must be a positive number of seconds or inf (got '%s')", optarg);
        return 2;
      }
      break;
    case 'p': q.replay = optarg; break;
    case 'P': o.progress = 1; break;
    case 'F': q.force_size = 1; break;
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
  q.scenario = argv[optind];
  if ((ncpu || nblocks) && check < 2) {
    VSM_ERROR("%s only goes with --dds-layout (see --help)", ncpu ? "--cpus" : "--blocks");
    return 2;
  }
  if (ncpu && nblocks) {
    VSM_ERROR("--cpus and --blocks exclude each other (see --help)");
    return 2;
  }
  /* keep an inherited SIG_IGN for SIGINT/SIGHUP (started in the background by a script, which
   * forwards a stop as SIGTERM), so a terminal's Ctrl-C reaches only the script; a run counts
   * a signal from here on, while its plan is built too */
  if (!check)
    vsm_cli_signals(&stop_flag, 1);
  q.admit_arg = &check;
  vsm_run run;
  if (vsm_run_describe(&q, &run, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    return 2;
  }
  /* a step too large for the laws' fastest modes makes a stable run diverge: said before
   * anything starts (--check, --dds-layout: run_scenario.sh's validation) and in the log of
   * a run started by hand (one that run_scenario.sh started was checked by its --dds-layout:
   * the eigenvalues of a large fleet take a while) */
  const char *launcher = getenv("VSM_LAUNCHER_PID");
  vsm_stepcheck sc;
  if ((check || !launcher || !*launcher) && vsm_stepcheck_run(&run.plan, &sc) == VSM_OK &&
      sc.outside) {
    vsm_stepcheck_text(&run.plan, &sc, err, sizeof err);
    VSM_WARN("%s", err);
  }
  if (check) {
    const int rc = print_layout(&run, check > 1, ncpu, nblocks, sizes);
    vsm_run_free(&run);
    return rc;
  }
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
  /* the launcher that supervises the run: when it dies, however it dies, we are reparented (or
   * the node spawner that forked us is) and the run ends (a run nobody supervises would go on
   * for ever); "parent": our parent at the start stands in for it (run_scenario.sh --hosts:
   * the process a host's prefix runs us under) */
  const char *sp = getenv("VSM_SPAWNER_PID");
  if (sp && *sp && vsm_cli_long(sp, 1, 4194304, &lv) == 0 && lv == (long)getppid())
    o.spawner_pid = lv; /* anything else: not forked by it (a stray variable) */
  unsetenv("VSM_SPAWNER_PID");
  const char *lp = getenv("VSM_LAUNCHER_PID");
  if (lp && !strcmp(lp, "parent")) {
    lv = o.spawner_pid > 0 ? vsm_cli_ppid_of(o.spawner_pid) : (long)getppid();
  } else if (lp && *lp && (vsm_cli_long(lp, 1, 4194304, &lv) != 0)) {
    VSM_ERROR("VSM_LAUNCHER_PID must be a process id or \"parent\" (got '%s')", lp);
    vsm_run_free(&run);
    return 2;
  }
  if (lp && *lp)
    o.launcher_pid = lv;
  /* the log's first line says which process wrote it */
  if (o.run)
    VSM_INFO("pid %ld: run %08x, domain %u, scenario %s", (long)getpid(), (unsigned)o.run,
             (unsigned)o.domain, q.scenario);
  else
    VSM_INFO("pid %ld: domain %u, scenario %s", (long)getpid(), (unsigned)o.domain, q.scenario);
  const int rc = vsm_coord_run(&o, &run);
  vsm_run_free(&run);
  struct rusage ru;
  if (getrusage(RUSAGE_SELF, &ru) == 0) /* for bench/scale.sh, as the nodes and the relay say */
    VSM_INFO("max RSS %.1f MB; CPU %.3f s user + %.3f s system", (double)ru.ru_maxrss / 1024.0,
             (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec,
             (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec);
  return rc;
}
