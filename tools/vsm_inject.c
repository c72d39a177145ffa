/* vsm-inject: ask a running coordinator for a run-time change (a power step or pulse at one
 * node, a new frequency reference, or the end of the run) and print its answer. It finds the
 * run from the coordinators' RunInfo announcements, writes one Request with a random id and
 * waits for the Reply with that id; every wait is bounded by --timeout.
 * Exit 0 applied, 1 rejected / no run / no reply, 2 usage error. */
#include <getopt.h>
#include <signal.h>
#include <math.h>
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

/* After the target's coordinator went away, this long for a reply that may still be on its way. */
#define GONE_GRACE 0.5
static volatile sig_atomic_t stop_flag; /* SIGINT, SIGTERM */

/* --- the request and its reply ------------------------------------------------------------- */

typedef struct {
  vsm_bus *bus;
  uint64_t id;
  int have;
  uint8_t status;
  char text[512];
  long long step;
  double t;
  double *dp; /* deltas in the order received */
  size_t n_dp;
  int oom;
} reply_ctx;

/* A value for people: 3 decimals for ordinary magnitudes; when those would hide it (below
 * 1e-3) or run to hundreds of digits (1e6 and more), %g with the fewest significant digits
 * that still read back as the same double (1e+300, not 1.0000000000000001e+300). */
static const char *fmt_value(char *buf, size_t len, double v) {
  const double a = fabs(v);
  if (a != 0.0 && (a < 1e-3 || a >= 1e6)) {
    for (int prec = 1; prec <= 17; prec++) {
      snprintf(buf, len, "%+.*g", prec, v);
      if (strtod(buf, NULL) == v)
        break;
    }
  } else {
    snprintf(buf, len, "%+.3f", v);
  }
  return buf;
}

static void on_reply(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  reply_ctx *r = ctx;
  const vsm_Reply *rp = sample;
  if (!alive || r->have || rp->id != r->id)
    return;
  r->have = 1;
  r->status = rp->status;
  snprintf(r->text, sizeof r->text, "%s", rp->text && *rp->text ? rp->text : "(no reason given)");
  r->step = (long long)rp->step;
  r->t = rp->t;
  r->n_dp = vsm_codec_reply_n_deltas(rp);
  if (r->n_dp) {
    r->dp = malloc(r->n_dp * sizeof *r->dp);
    if (!r->dp) {
      r->oom = 1;
      r->n_dp = 0;
      return;
    }
    for (size_t i = 0; i < r->n_dp; i++)
      r->dp[i] = vsm_codec_reply_delta(rp, i)->dP;
  }
}

/* Take the Replies (a waitset wakes for any reader holding data). */
static int take_replies(void *ctx) {
  reply_ctx *rp = ctx;
  int rc = vsm_bus_take(rp->bus, VSM_TOPIC_REPLY, on_reply, rp);
  if (rc < 0)
    return rc;
  return rp->oom ? VSM_ENOMEM : VSM_OK;
}

enum { ACT_NONE = -1, ACT_DP = 0, ACT_OMEGA = 1, ACT_STOP = 2 };

/* Find the run, send the request (rq->run is set here) and report the reply. Exit status. */
static int inject(vsm_bus *bus, vsm_Request *rq, uint32_t want, uint32_t domain, double timeout,
                  vsm_run_table *rt, reply_ctx *rp) {
  const double deadline = vsm_cli_now() + timeout;
  rp->bus = bus;
  rp->id = rq->id;
  const vsm_runfind_opts fo = {.want = want,
                               .domain = domain,
                               .timeout = timeout,
                               .deadline = deadline,
                               .stop = &stop_flag,
                               .drain = take_replies,
                               .drain_ctx = rp};
  uint32_t run = 0;
  int rc = vsm_runfind(bus, rt, &fo, &run);
  if (rc == VSM_RUNFIND_STOPPED)
    VSM_ERROR("interrupted while looking for a run on domain %u", (unsigned)domain);
  if (rc != VSM_RUNFIND_OK)
    return 1;
  const long pid = vsm_run_table_find(rt, run)->pid;
  rq->run = run;
  rc = vsm_bus_write(bus, VSM_TOPIC_REQUEST, rq);
  if (rc != VSM_OK) {
    VSM_ERROR("cannot send the request to run %08x: %s", (unsigned)run, vsm_strstatus(rc));
    return 1;
  }

  /* The reply, until the deadline; if the coordinator goes away, a short grace for a reply
   * that is still on its way. */
  double gone_at = -1;
  for (;;) {
    rc = vsm_bus_take(bus, VSM_TOPIC_REPLY, on_reply, rp);
    if (rc >= 0)
      rc = vsm_run_table_take(bus, rt);
    if (rc >= 0 && rp->oom)
      rc = VSM_ENOMEM;
    if (rc < 0) {
      VSM_ERROR("DDS read failed while waiting for the reply from run %08x: %s", (unsigned)run,
                vsm_strstatus(rc));
      return 1;
    }
    if (rp->have)
      break;
    const double now = vsm_cli_now();
    const vsm_run_ent *e = vsm_run_table_find(rt, run); /* the table may have moved */
    if (gone_at < 0 && (!e || !e->alive))
      gone_at = now;
    if (gone_at >= 0 && now - gone_at >= GONE_GRACE) {
      VSM_ERROR("the coordinator of run %08x (pid %ld) went away before replying", (unsigned)run,
                pid);
      return 1;
    }
    if (stop_flag) {
      VSM_ERROR("interrupted while waiting for the reply from run %08x", (unsigned)run);
      return 1;
    }
    double rem = deadline - now;
    if (rem <= 0) {
      VSM_ERROR("no reply from run %08x within %g s", (unsigned)run, timeout);
      return 1;
    }
    if (gone_at >= 0 && gone_at + GONE_GRACE - now < rem)
      rem = gone_at + GONE_GRACE - now;
    rc = vsm_bus_wait(bus, rem < VSM_RUNFIND_WAIT_SLICE ? rem : VSM_RUNFIND_WAIT_SLICE);
    if (rc < 0) {
      VSM_ERROR("DDS wait failed while waiting for the reply from run %08x: %s", (unsigned)run,
                vsm_strstatus(rc));
      return 1;
    }
  }

  if (rp->status != 0) {
    VSM_ERROR("rejected by run %08x: %s", (unsigned)run, rp->text);
    return 1;
  }
  if (rq->kind == ACT_STOP) {
    printf("applied to run %08x: the run stops at t=%.3f s (step %lld)\n", (unsigned)run, rp->t,
           rp->step);
  } else if (rq->kind == ACT_OMEGA) {
    char v[40];
    printf("applied to run %08x at t=%.3f s (step %lld): omega_ref=%s rad/s\n", (unsigned)run,
           rp->t, rp->step, fmt_value(v, sizeof v, rq->value));
  } else {
    char v[40];
    printf("applied to run %08x at t=%.3f s (step %lld): node %u dP=%s, ", (unsigned)run, rp->t,
           rp->step, (unsigned)rq->node, fmt_value(v, sizeof v, rq->value));
    if (!rq->balanced) {
      printf("unbalanced");
    } else {
      printf("balanced");
      for (size_t i = 0; i < rp->n_dp; i++)
        printf("%s%s", i == 0 ? " (" : " / ", fmt_value(v, sizeof v, rp->dp[i]));
      if (rp->n_dp)
        printf(")");
    }
    if (rq->duration > 0) {
      fmt_value(v, sizeof v, rq->duration);
      printf(", pulse of %s s", v + 1); /* a duration has no sign */
    }
    printf("\n");
  }
  if (fflush(stdout) != 0) {
    VSM_ERROR("cannot write to stdout");
    return 1;
  }
  return 0;
}

/* --- main ---------------------------------------------------------------------------------- */

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-inject (--node N --dp X [--unbalanced] [--duration S] | --omega-ref W | --stop)\n"
          "                  [--at T | --in S] [--run RUN_ID] [--domain D] [--timeout S]\n"
          "Ask the coordinator of a running co-simulation for a change and print its answer.\n"
          "Actions (exactly one):\n"
          "  -p, --dp X           power step of X pu at node N (needs --node; |X| <= 1e300)\n"
          "  -n, --node N         node id of the power step (positive integer)\n"
          "  -u, --unbalanced     apply X at node N only (default: balanced, the mean over all\n"
          "                       nodes removed, so node N gets X(1-1/n) and the others -X/n)\n"
          "  -D, --duration S     make it a pulse: removed again after S s (> 0; default: a step\n"
          "                       that stays)\n"
          "  -w, --omega-ref W    set the frequency reference to W rad/s (|W| <= 1e300)\n"
          "  -s, --stop           end the run\n"
          "When (default: as soon as the coordinator can):\n"
          "  -a, --at T           at simulated time T s (0 <= T <= 1e300)\n"
          "  -i, --in S           S s of simulated time after the current time (0 <= S <= 1e300)\n"
          "Which run:\n"
          "  -r, --run RUN_ID     the run (hex, as the coordinator prints); default: the only one\n"
          "                       running on the domain (several: they are listed, exit 1)\n"
          "  -d, --domain D       DDS domain id (default $VSM_DOMAIN or 0)\n"
          "  -t, --timeout S      seconds to find the run and get the reply, in all (default 5)\n"
          "  -h, --help           this text\n"
          "Exit status: 0 applied, 1 rejected, no run or no reply, 2 usage error.\n");
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-inject", VSM_LOG_INFO);
  static const struct option opts[] = {{"node", required_argument, NULL, 'n'},
                                       {"dp", required_argument, NULL, 'p'},
                                       {"at", required_argument, NULL, 'a'},
                                       {"in", required_argument, NULL, 'i'},
                                       {"unbalanced", no_argument, NULL, 'u'},
                                       {"duration", required_argument, NULL, 'D'},
                                       {"omega-ref", required_argument, NULL, 'w'},
                                       {"stop", no_argument, NULL, 's'},
                                       {"run", required_argument, NULL, 'r'},
                                       {"domain", required_argument, NULL, 'd'},
                                       {"timeout", required_argument, NULL, 't'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  uint32_t domain = 0, run = 0, node = 0;
  double dp = 0, omega_ref = 0, at = -1, in = -1, duration = 0, timeout = 5.0;
  int have_node = 0, have_at = 0, have_in = 0, have_duration = 0, unbalanced = 0, n_act = 0;
  int act = ACT_NONE;
  long v;
  char err[1024];
  vsm_cli_flags fl = {.shortopts = ":n:p:a:i:uD:w:sr:d:t:h",
                      .longopts = opts,
                      .run = &run,
                      .domain = &domain,
                      .timeout = &timeout};
  int c;
  while ((c = vsm_cli_getopt(argc, argv, &fl, err, sizeof err)) != -1) {
    switch (c) {
    case 'n':
      if (vsm_cli_long(optarg, 1, 4294967295L, &v) != 0) {
        VSM_ERROR("--node must be a positive integer (got '%s')", optarg);
        return 2;
      }
      node = (uint32_t)v;
      have_node = 1;
      break;
    case 'p':
      if (vsm_cli_double(optarg, -1e300, 1e300, &dp) != 0) {
        VSM_ERROR("--dp must be a number of pu in [-1e300, 1e300] (got '%s')", optarg);
        return 2;
      }
      act = ACT_DP;
      n_act++;
      break;
    case 'w':
      if (vsm_cli_double(optarg, -1e300, 1e300, &omega_ref) != 0) {
        VSM_ERROR("--omega-ref must be a number of rad/s in [-1e300, 1e300] (got '%s')", optarg);
        return 2;
      }
      act = ACT_OMEGA;
      n_act++;
      break;
    case 's':
      act = ACT_STOP;
      n_act++;
      break;
    case 'a':
      if (vsm_cli_double(optarg, 0.0, 1e300, &at) != 0) {
        VSM_ERROR("--at must be a time in s in [0, 1e300] (got '%s')", optarg);
        return 2;
      }
      have_at = 1;
      break;
    case 'i':
      if (vsm_cli_double(optarg, 0.0, 1e300, &in) != 0) {
        VSM_ERROR("--in must be a number of s in [0, 1e300] (got '%s')", optarg);
        return 2;
      }
      have_in = 1;
      break;
    case 'u': unbalanced = 1; break;
    case 'D':
      if (vsm_cli_double(optarg, 0.0, 1e300, &duration) != 0 || !(duration > 0)) {
        VSM_ERROR("--duration must be a number of s in (0, 1e300] (got '%s')", optarg);
        return 2;
      }
      have_duration = 1;
      break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }
  if (n_act != 1) {
    VSM_ERROR("give exactly one of --dp, --omega-ref, --stop (see --help)");
    return 2;
  }
  if (act == ACT_DP && !have_node) {
    VSM_ERROR("--dp needs --node (see --help)");
    return 2;
  }
  if (act != ACT_DP && (have_node || unbalanced || have_duration)) {
    VSM_ERROR("%s only goes with --dp (see --help)",
              have_node ? "--node" : unbalanced ? "--unbalanced" : "--duration");
    return 2;
  }
  if (have_at && have_in) {
    VSM_ERROR("--at and --in exclude each other (see --help)");
    return 2;
  }

  if (vsm_bus_check_env(err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  vsm_cli_signals(&stop_flag, 0);

  vsm_bus *bus = NULL;
  int rc = vsm_bus_open(&bus, domain, "vsm-inject", VSM_BIT(VSM_TOPIC_RUN) | VSM_BIT(VSM_TOPIC_REPLY),
                        VSM_BIT(VSM_TOPIC_REQUEST));
  if (rc != VSM_OK) {
    VSM_ERROR("cannot open DDS domain %u: %s", (unsigned)domain,
              vsm_bus_error(bus) ? vsm_bus_error(bus) : vsm_strstatus(rc));
    vsm_bus_close(bus);
    return 1;
  }
  char source[64];
  snprintf(source, sizeof source, "vsm-inject pid %ld", (long)getpid());
  vsm_Request rq;
  memset(&rq, 0, sizeof rq);
  rq.id = vsm_cli_random64();
  rq.kind = (uint8_t)act;
  rq.node = act == ACT_DP ? node : 0;
  rq.value = act == ACT_DP ? dp : act == ACT_OMEGA ? omega_ref : 0.0;
  rq.balanced = act == ACT_DP && !unbalanced;
  rq.at = have_at ? at : -1.0;
  rq.in_s = have_in ? in : -1.0;
  rq.duration = have_duration ? duration : 0.0;
  rq.source = source;
  vsm_run_table rt = {0};
  reply_ctx rp = {0};
  const int status = inject(bus, &rq, run, domain, timeout, &rt, &rp);
  vsm_bus_close(bus);
  vsm_run_table_free(&rt);
  free(rp.dp);
  return status;
}
