/* vsm-monitor: watch a running co-simulation. It finds the run from the coordinators' RunInfo
 * announcements and subscribes to the run's best-effort Status (a few samples a second), so it
 * can never slow the run down: it has no writers and no reliable reader in the run partition.
 * On a terminal the table is redrawn in place; otherwise it is appended at each refresh, or
 * with --csv one row per node per Status is streamed.
 * Exit 0 when the run ends or on SIGINT/SIGTERM, 1 no run / no status, 2 usage error. */
#include <errno.h>
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_codec.h"
#include "vsm_log.h"
#include "vsm_runfind.h"
#include "vsm_status.h"

/* A run that is announced as running but sends no Status for this long is reported. */
#define STALL_TIMEOUT 10.0
/* After the RunInfo says "ended", this long for the last Status. */
#define END_GRACE 0.3
/* --trace, once the run has ended: rows still on their way (a reader behind the run gets the
 * last steps' rows after their Status) are taken until every node's row of the last Status's
 * step has come, or, for a run whose last step has no row, none came for TRACE_QUIET s; at
 * most TRACE_DRAIN s. */
#define TRACE_QUIET 0.5
#define TRACE_DRAIN 5.0
static volatile sig_atomic_t stop_flag; /* SIGINT, SIGTERM */

/* --- the run's status ---------------------------------------------------------------------- */

enum { MODE_TTY, MODE_TEXT, MODE_CSV, MODE_TRACE };

typedef struct {
  uint32_t run;
  int mode;
  /* the latest Status */
  int have;
  long long step, steps;
  double t, rate;
  int state;
  vsm_StatusRow *rows;
  size_t n_rows, cap_rows;
  int fresh;           /* a Status with a new step (or state) arrived since the last refresh */
  long long last_step; /* step of the latest Status taken (duplicates are skipped) */
  double t_last;       /* monotonic time of the last Status */
  int oom, out_err;
  long long n_trace;    /* trace rows printed */
  long long trace_step; /* the latest step of a trace row, and how many rows it had */
  size_t at_trace_step;
} status_ctx;

/* --trace: the trace topic's rows, which are trajectory.csv's rows (same doubles, printed the
 * same way); keyed by node, so rows come grouped by node within one take: sort by (t, node) to
 * compare with the file. */
static void on_trace(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  status_ctx *s = ctx;
  const vsm_Trace *r = sample;
  if (!alive || r->run != s->run)
    return;
  if (printf("%.17g,%u,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", r->t, (unsigned)r->node,
             r->theta, r->omega, r->theta_rel, r->z, r->u, r->p_m, r->p_e) < 0)
    s->out_err = 1;
  s->n_trace++;
  if ((long long)r->step > s->trace_step) {
    s->trace_step = (long long)r->step;
    s->at_trace_step = 0;
  }
  if ((long long)r->step == s->trace_step)
    s->at_trace_step++;
}

/* States as trajectory.csv has them (17 significant digits); "+ 0.0" turns -0 into 0. */
static void csv_rows(status_ctx *s) {
  for (size_t i = 0; i < s->n_rows; i++) {
    const vsm_StatusRow *r = &s->rows[i];
    if (printf("%.17g,%u,%.17g,%.17g,%.17g,%.17g,%.1f\n", s->t, (unsigned)r->id, r->omega + 0.0,
               r->theta_rel + 0.0, r->u + 0.0, r->p_e + 0.0, s->rate) < 0)
      s->out_err = 1;
  }
}

static void on_status(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  status_ctx *s = ctx;
  const vsm_Status *st = sample;
  if (!alive || st->run != s->run)
    return;
  s->t_last = vsm_cli_now();
  const int dup = s->have && (long long)st->step == s->last_step;
  if (dup && st->run_state == s->state)
    return;
  const size_t nr = vsm_codec_status_n_rows(st);
  if (nr > s->cap_rows) {
    vsm_StatusRow *r = realloc(s->rows, nr * sizeof *r);
    if (!r) {
      s->oom = 1;
      return;
    }
    s->rows = r;
    s->cap_rows = nr;
  }
  for (size_t k = 0; k < nr; k++)
    s->rows[k] = *vsm_codec_status_row(st, k);
  s->n_rows = nr;
  s->have = 1;
  s->step = (long long)st->step;
  s->steps = (long long)st->steps;
  s->t = st->t;
  s->rate = st->rate;
  s->state = st->run_state;
  s->last_step = s->step;
  s->fresh = 1;
  if (s->mode == MODE_CSV && !dup)
    csv_rows(s); /* every Status, not only one per refresh */
}

static void print_table(const status_ctx *s, const vsm_run_ent *e, const char *scenario) {
  printf("run %08x %s", (unsigned)s->run, scenario);
  if (!s->have) {
    printf("  %s\n", e && e->alive && e->state == 0 ? "waiting for nodes" : "no status yet");
    return;
  }
  printf("  t = %.3f s", s->t);
  if (s->steps >= 0)
    printf("  (%.1f%%)", s->steps > 0 ? 100.0 * (double)s->step / (double)s->steps : 100.0);
  printf("  %.0f steps/s\n", s->rate);
  printf("%6s %10s %13s %13s %13s %13s\n", "node", "t", "omega", "theta_rel", "u", "p_e");
  for (size_t i = 0; i < s->n_rows; i++)
    printf("%6u %10.3f %13.6f %13.6f %13.6f %13.6f\n", (unsigned)s->rows[i].id, s->t,
           s->rows[i].omega + 0.0, s->rows[i].theta_rel + 0.0, s->rows[i].u + 0.0,
           s->rows[i].p_e + 0.0);
}

/* Refresh the view with the latest Status. */
static void refresh(status_ctx *s, const vsm_run_ent *e, const char *scenario, int force) {
  if (s->mode == MODE_CSV || s->mode == MODE_TRACE || (!s->fresh && !force))
    return;
  if (s->mode == MODE_TTY) {
    fputs("\033[H\033[2J", stdout);
    print_table(s, e, scenario);
  } else if (s->have) {
    print_table(s, e, scenario);
    putchar('\n');
  }
  s->fresh = 0;
}

/* 0 ok; 1 the reader of a pipe went away (| head: stop quietly); 2 writing failed (message
 * printed). */
static int flush_out(status_ctx *s) {
  errno = 0;
  if (fflush(stdout) == 0 && !s->out_err && !ferror(stdout))
    return 0;
  if (errno == EPIPE)
    return 1;
  VSM_ERROR("cannot write to stdout: %s", errno ? strerror(errno) : "write error");
  return 2;
}

/* Find the run and watch it until it ends. Exit status. */
static int monitor(vsm_bus *bus, status_ctx *s, vsm_run_table *rt, uint32_t want, uint32_t domain,
                   double timeout, double interval) {
  char scenario[128] = "";
  const vsm_runfind_opts fo = {.want = want,
                               .domain = domain,
                               .timeout = timeout,
                               .deadline = vsm_cli_now() + timeout,
                               .stop = &stop_flag};
  int rc = vsm_runfind(bus, rt, &fo, &s->run);
  if (rc != VSM_RUNFIND_OK)
    return rc == VSM_RUNFIND_STOPPED ? 0 : 1; /* interrupted: detach quietly */
  snprintf(scenario, sizeof scenario, "%s", vsm_run_table_find(rt, s->run)->scenario);
  const long pid = vsm_run_table_find(rt, s->run)->pid;
  rc = vsm_bus_join_run(bus, s->run,
                        VSM_BIT(VSM_TOPIC_STATUS) | (s->mode == MODE_TRACE ? VSM_BIT(VSM_TOPIC_TRACE) : 0u),
                        0);
  if (rc != VSM_OK) {
    VSM_ERROR("cannot subscribe to the status of run %08x: %s", (unsigned)s->run,
              vsm_strstatus(rc));
    return 1;
  }
  if (s->mode == MODE_CSV)
    printf("t,node,omega,theta_rel,u,p_e,rate\n");
  else if (s->mode == MODE_TRACE)
    printf("t,node,theta,omega,theta_rel,z,u,p_m,p_e\n");
  else if (s->mode == MODE_TTY)
    refresh(s, vsm_run_table_find(rt, s->run), scenario, 1);
  if ((rc = flush_out(s)) != 0)
    return rc == 1 ? 0 : 1;

  double now = vsm_cli_now();
  double next_draw = now + interval;
  double stall_from = now; /* the no-status clock runs only while the run is announced running */
  double end_at = -1;      /* RunInfo said "ended": the last Status may still come until then */
  const char *why = NULL;  /* how the run ended */
  for (;;) {
    rc = vsm_bus_take(bus, VSM_TOPIC_STATUS, on_status, s);
    if (rc >= 0 && s->mode == MODE_TRACE)
      rc = vsm_bus_take(bus, VSM_TOPIC_TRACE, on_trace, s);
    if (rc >= 0)
      rc = vsm_run_table_take(bus, rt);
    if (rc < 0 || s->oom) {
      VSM_ERROR("DDS read failed while watching run %08x: %s", (unsigned)s->run,
                vsm_strstatus(rc < 0 ? rc : VSM_ENOMEM));
      return 1;
    }
    if (s->out_err && (rc = flush_out(s)) != 0)
      return rc == 1 ? 0 : 1;
    now = vsm_cli_now();
    const vsm_run_ent *e = vsm_run_table_find(rt, s->run);
    if (s->have && s->state == 2) {
      why = "";
      break;
    }
    if (!e || !e->alive) {
      why = " (its coordinator went away)";
      break;
    }
    if (e->state == 2) {
      if (end_at < 0)
        end_at = now + END_GRACE;
      else if (now >= end_at) {
        why = "";
        break;
      }
    }
    if (stop_flag) {
      refresh(s, e, scenario, 0);
      flush_out(s);
      VSM_INFO("detached from run %08x", (unsigned)s->run);
      return 0;
    }
    if (s->have && s->t_last > stall_from)
      stall_from = s->t_last;
    if (e->state != 1 && end_at < 0)
      stall_from = now; /* waiting for nodes: the coordinator bounds that wait itself */
    if (now - stall_from >= STALL_TIMEOUT) {
      refresh(s, e, scenario, 0);
      flush_out(s);
      VSM_ERROR("no status from run %08x for %g s, although its coordinator (pid %ld) still "
                "announces it as running",
                (unsigned)s->run, STALL_TIMEOUT, pid);
      return 1;
    }
    if (now >= next_draw) {
      refresh(s, e, scenario, s->mode == MODE_TTY && !s->have);
      if ((rc = flush_out(s)) != 0)
        return rc == 1 ? 0 : 1;
      next_draw += interval;
      if (next_draw < now)
        next_draw = now + interval;
    }
    double rem = next_draw - now;
    if (stall_from + STALL_TIMEOUT - now < rem)
      rem = stall_from + STALL_TIMEOUT - now;
    if (end_at >= 0 && end_at - now < rem)
      rem = end_at - now;
    rc = vsm_bus_wait(bus, rem < VSM_RUNFIND_WAIT_SLICE ? rem : VSM_RUNFIND_WAIT_SLICE);
    if (rc < 0) {
      VSM_ERROR("DDS wait failed while watching run %08x: %s", (unsigned)s->run, vsm_strstatus(rc));
      return 1;
    }
  }

  if (s->mode == MODE_TRACE) { /* the rows still on their way */
    const double t_end = vsm_cli_now() + TRACE_DRAIN;
    double quiet_from = vsm_cli_now();
    for (long long seen = s->n_trace;;) {
      if ((rc = vsm_bus_take(bus, VSM_TOPIC_TRACE, on_trace, s)) < 0) {
        VSM_ERROR("DDS read failed while taking run %08x's last rows: %s", (unsigned)s->run,
                  vsm_strstatus(rc));
        return 1;
      }
      if (s->out_err || (s->have && s->trace_step >= s->step && s->at_trace_step >= s->n_rows))
        break; /* every node's row of the last step */
      now = vsm_cli_now();
      if (s->n_trace != seen) {
        seen = s->n_trace;
        quiet_from = now;
      }
      if (now - quiet_from >= TRACE_QUIET || now >= t_end || stop_flag)
        break;
      if ((rc = vsm_bus_wait(bus, 0.05)) < 0) {
        VSM_ERROR("DDS wait failed while taking run %08x's last rows: %s", (unsigned)s->run,
                  vsm_strstatus(rc));
        return 1;
      }
    }
  }
  /* The run ended: the last view, then one line saying so (on stderr with --csv, so the
   * stream stays pure CSV). */
  refresh(s, vsm_run_table_find(rt, s->run), scenario, 0);
  if ((rc = flush_out(s)) != 0)
    return rc == 1 ? 0 : 1;
  char line[256];
  if (s->have)
    snprintf(line, sizeof line, "run %08x ended at t = %.3f s%s", (unsigned)s->run, s->t, why);
  else
    snprintf(line, sizeof line, "run %08x ended before any status arrived%s", (unsigned)s->run,
             why);
  if (s->mode == MODE_CSV || s->mode == MODE_TRACE) {
    VSM_INFO("%s", line);
  } else {
    printf("%s\n", line);
    if ((rc = flush_out(s)) != 0)
      return rc == 1 ? 0 : 1;
  }
  return 0;
}

/* --- main ---------------------------------------------------------------------------------- */

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-monitor [--run RUN_ID] [--domain D] [--csv | --trace] [--interval S]\n"
          "                   [--timeout S]\n"
          "Show the progress and the node states of a running co-simulation, read from the\n"
          "coordinator's best-effort status samples (a monitor cannot slow the run down).\n"
          "  -r, --run RUN_ID   the run (hex, as the coordinator prints); default: the only one\n"
          "                     running on the domain (several: they are listed, exit 1)\n"
          "  -d, --domain D     DDS domain id (default $VSM_DOMAIN or 0)\n"
          "  -c, --csv          stream t,node,omega,theta_rel,u,p_e,rate: one row per node per\n"
          "                     status sample (default: a table, redrawn in place on a terminal,\n"
          "                     appended at each refresh otherwise)\n"
          "  -T, --trace        stream the trace topic: the rows of trajectory.csv bit for bit\n"
          "                     (t,node,theta,omega,theta_rel,z,u,p_m,p_e), the last %d per node\n"
          "                     from before the monitor started included (%d rows over all\n"
          "                     nodes in runs of more than %d); grouped by node within\n"
          "                     a batch (sort by t, node to compare with the file)\n"
          "  -i, --interval S   seconds between table refreshes, in [0.01, 60] (default 0.25)\n"
          "  -t, --timeout S    seconds to wait for a run to appear, in [0.1, 3600] (default 10)\n"
          "  -h, --help         this text\n"
          "It stops when the run ends (with --trace once every node's row of the last step has\n"
          "come, or %g s without a row, %g s at most), when interrupted (SIGINT, SIGTERM), or\n"
          "when a run that is announced as running sends no status for %g s.\n"
          "Exit status: 0 run ended or interrupted, 1 no run or no status, 2 usage error.\n",
          VSM_TRACE_DEPTH, VSM_TRACE_ROWS, VSM_TRACE_ROWS / VSM_TRACE_DEPTH, TRACE_QUIET, TRACE_DRAIN,
          STALL_TIMEOUT);
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-monitor", VSM_LOG_INFO);
  static const struct option opts[] = {{"run", required_argument, NULL, 'r'},
                                       {"domain", required_argument, NULL, 'd'},
                                       {"csv", no_argument, NULL, 'c'},
                                       {"trace", no_argument, NULL, 'T'},
                                       {"interval", required_argument, NULL, 'i'},
                                       {"timeout", required_argument, NULL, 't'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  uint32_t domain = 0, want = 0;
  double interval = 0.25, timeout = 10.0;
  int csv = 0, trace = 0;
  char err[1024];
  vsm_cli_flags fl = {.shortopts = ":r:d:cTi:t:h",
                      .longopts = opts,
                      .run = &want,
                      .domain = &domain,
                      .timeout = &timeout};
  int c;
  while ((c = vsm_cli_getopt(argc, argv, &fl, err, sizeof err)) != -1) {
    switch (c) {
    case 'c': csv = 1; break;
    case 'T': trace = 1; break;
    case 'i':
      if (vsm_cli_double(optarg, 0.01, 60.0, &interval) != 0) {
        VSM_ERROR("--interval must be a number of seconds in [0.01, 60] (got '%s')", optarg);
        return 2;
      }
      break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }

  if (csv && trace) {
    VSM_ERROR("--csv and --trace exclude each other (see --help)");
    return 2;
  }
  if (vsm_bus_check_env(err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  vsm_cli_signals(&stop_flag, 0);
  signal(SIGPIPE, SIG_IGN); /* a closed pipe (| head) shows up as EPIPE: stop quietly */

  vsm_bus *bus = NULL;
  int rc = vsm_bus_open(&bus, domain, "vsm-monitor", VSM_BIT(VSM_TOPIC_RUN), 0);
  if (rc != VSM_OK) {
    VSM_ERROR("cannot open DDS domain %u: %s", (unsigned)domain,
              vsm_bus_error(bus) ? vsm_bus_error(bus) : vsm_strstatus(rc));
    vsm_bus_close(bus);
    return 1;
  }
  vsm_run_table rt = {0};
  status_ctx s;
  memset(&s, 0, sizeof s);
  s.mode = trace ? MODE_TRACE : csv ? MODE_CSV : isatty(STDOUT_FILENO) ? MODE_TTY : MODE_TEXT;
  s.last_step = -1;
  const int status = monitor(bus, &s, &rt, want, domain, timeout, interval);
  vsm_bus_close(bus);
  vsm_run_table_free(&rt);
  free(s.rows);
  return status;
}
