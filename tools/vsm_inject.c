/* vsm-inject: ask a running coordinator for a run-time change (a power step or pulse at one
 * node, a new frequency reference, or the end of the run) and print its answer. It finds the
 * run from the coordinators' RunInfo announcements, writes one Request with a random id and
 * waits for the Reply with that id; every wait is bounded by --timeout.
 * Exit 0 applied, 1 rejected / no run / no reply, 2 usage error. */
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_log.h"
#include "vsm_status.h"

/* After the first run is seen, listen this long for others before picking it. */
#define DISCOVERY_GRACE 0.3
/* After the target's coordinator went away, this long for a reply that may still be on its way. */
#define GONE_GRACE 0.5
/* Longest single wait, so a signal or a deadline is noticed promptly. */
#define WAIT_SLICE 0.25

static volatile sig_atomic_t stop_flag;
static vsm_bus *active_bus;

static void on_signal(int sig) {
  (void)sig;
  stop_flag = 1;
  vsm_bus_wake(active_bus);
}

/* --- the runs announced on the domain ------------------------------------------------------ */

typedef struct {
  uint32_t run;
  char scenario[128];
  uint32_t n_nodes;
  long long steps;
  int state; /* 0 waiting for nodes, 1 running, 2 ended */
  long pid;
  int alive;
} run_ent;

typedef struct {
  run_ent *v;
  size_t n, cap;
  int oom;
} run_table;

static run_ent *run_find(run_table *rt, uint32_t run) {
  for (size_t i = 0; i < rt->n; i++)
    if (rt->v[i].run == run)
      return &rt->v[i];
  return NULL;
}

static void on_run(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  run_table *rt = ctx;
  const vsm_RunInfo *ri = sample;
  run_ent *e = run_find(rt, ri->run);
  if (!e) {
    if (!alive)
      return;
    if (rt->n == rt->cap) {
      size_t cap = rt->cap ? 2 * rt->cap : 8;
      run_ent *v = realloc(rt->v, cap * sizeof *v);
      if (!v) {
        rt->oom = 1;
        return;
      }
      rt->v = v;
      rt->cap = cap;
    }
    e = &rt->v[rt->n++];
    memset(e, 0, sizeof *e);
    e->run = ri->run;
  }
  e->alive = alive;
  if (!alive)
    return;
  snprintf(e->scenario, sizeof e->scenario, "%s", ri->scenario ? ri->scenario : "?");
  e->n_nodes = ri->n_nodes;
  e->steps = (long long)ri->steps;
  e->state = ri->state;
  e->pid = (long)ri->pid;
}

static int is_candidate(const run_ent *e) { return e->alive && e->state != 2; }

static const char *state_name(int s) {
  return s == 0 ? "waiting for nodes" : s == 1 ? "running" : s == 2 ? "ended" : "unknown state";
}

static int cmp_run(const void *a, const void *b) {
  const run_ent *x = *(run_ent *const *)a, *y = *(run_ent *const *)b;
  return x->run < y->run ? -1 : x->run > y->run;
}

/* --- the request and its reply ------------------------------------------------------------- */

typedef struct {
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
  r->n_dp = rp->deltas._length;
  if (r->n_dp) {
    r->dp = malloc(r->n_dp * sizeof *r->dp);
    if (!r->dp) {
      r->oom = 1;
      r->n_dp = 0;
      return;
    }
    for (size_t i = 0; i < r->n_dp; i++)
      r->dp[i] = rp->deltas._buffer[i].dP;
  }
}

static uint64_t make_id(void) {
  uint64_t v = 0;
  FILE *f = fopen("/dev/urandom", "rb");
  if (f) {
    if (fread(&v, sizeof v, 1, f) != 1)
      v = 0;
    fclose(f);
  }
  if (v == 0) {
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    v = ((uint64_t)ts.tv_nsec << 20) ^ (uint64_t)ts.tv_sec ^ ((uint64_t)getpid() << 40);
  }
  return v ? v : 1;
}

/* Take every reader's samples (a waitset wakes for any reader holding data). */
static int drain(vsm_bus *bus, run_table *rt, reply_ctx *rp) {
  int rc = vsm_bus_take(bus, VSM_TOPIC_REPLY, on_reply, rp);
  if (rc >= 0)
    rc = vsm_bus_take(bus, VSM_TOPIC_RUN, on_run, rt);
  if (rc < 0)
    return rc;
  if (rt->oom || rp->oom)
    return VSM_ENOMEM;
  return VSM_OK;
}

/* Wait for a run to target. 0: *out set; 1: failed (message printed). */
static int find_run(vsm_bus *bus, run_table *rt, reply_ctx *rp, uint32_t want, uint32_t domain,
                    double timeout, double deadline, run_ent **out) {
  double settle = -1; /* end of the grace window after the first run was seen */
  for (;;) {
    int rc = drain(bus, rt, rp);
    if (rc < 0) {
      VSM_ERROR("DDS read failed while looking for a run: %s", vsm_strstatus(rc));
      return 1;
    }
    const double now = vsm_cli_now();
    if (want) {
      run_ent *e = run_find(rt, want);
      if (e && e->alive && e->state == 2) {
        VSM_ERROR("run %08x has already ended (coordinator pid %ld)", (unsigned)want, e->pid);
        return 1;
      }
      if (e && is_candidate(e)) {
        *out = e;
        return 0;
      }
    } else {
      size_t nc = 0;
      for (size_t i = 0; i < rt->n; i++)
        nc += (size_t)is_candidate(&rt->v[i]);
      if (nc == 0) {
        settle = -1;
      } else if (settle < 0) {
        settle = now + DISCOVERY_GRACE;
      } else if (now >= settle) {
        if (nc == 1) {
          for (size_t i = 0; i < rt->n; i++)
            if (is_candidate(&rt->v[i]))
              *out = &rt->v[i];
          return 0;
        }
        run_ent **list = malloc(nc * sizeof *list);
        if (!list) {
          VSM_ERROR("out of memory");
          return 1;
        }
        size_t k = 0;
        for (size_t i = 0; i < rt->n; i++)
          if (is_candidate(&rt->v[i]))
            list[k++] = &rt->v[i];
        qsort(list, nc, sizeof *list, cmp_run);
        VSM_ERROR("several runs on domain %u: pick one with --run", (unsigned)domain);
        for (size_t i = 0; i < nc; i++)
          fprintf(stderr, "run %08x: scenario %s, %u nodes, %s, pid %ld\n", (unsigned)list[i]->run,
                  list[i]->scenario, (unsigned)list[i]->n_nodes, state_name(list[i]->state),
                  list[i]->pid);
        free(list);
        return 1;
      }
    }
    if (stop_flag) {
      VSM_ERROR("interrupted while looking for a run on domain %u", (unsigned)domain);
      return 1;
    }
    double rem = deadline - now;
    if (settle >= 0)
      rem = settle - now; /* a run was seen: finish the grace window, even past the deadline */
    else if (rem <= 0) {
      if (want)
        VSM_ERROR("no running coordinator of run %08x on domain %u within %g s", (unsigned)want,
                  (unsigned)domain, timeout);
      else
        VSM_ERROR("no running coordinator on domain %u within %g s", (unsigned)domain, timeout);
      return 1;
    }
    rc = vsm_bus_wait(bus, rem < WAIT_SLICE ? rem : WAIT_SLICE);
    if (rc < 0) {
      VSM_ERROR("DDS wait failed while looking for a run: %s", vsm_strstatus(rc));
      return 1;
    }
  }
}

enum { ACT_NONE = -1, ACT_DP = 0, ACT_OMEGA = 1, ACT_STOP = 2 };

/* Find the run, send the request (rq->run is set here) and report the reply. Exit status. */
static int inject(vsm_bus *bus, vsm_Request *rq, uint32_t want, uint32_t domain, double timeout,
                  run_table *rt, reply_ctx *rp) {
  const double deadline = vsm_cli_now() + timeout;
  rp->id = rq->id;
  run_ent *target = NULL;
  if (find_run(bus, rt, rp, want, domain, timeout, deadline, &target) != 0)
    return 1;
  const uint32_t run = target->run;
  const long pid = target->pid;
  rq->run = run;
  int rc = vsm_bus_write(bus, VSM_TOPIC_REQUEST, rq);
  if (rc != VSM_OK) {
    VSM_ERROR("cannot send the request to run %08x: %s", (unsigned)run, vsm_strstatus(rc));
    return 1;
  }

  /* The reply, until the deadline; if the coordinator goes away, a short grace for a reply
   * that is still on its way. */
  double gone_at = -1;
  for (;;) {
    rc = drain(bus, rt, rp);
    if (rc < 0) {
      VSM_ERROR("DDS read failed while waiting for the reply from run %08x: %s", (unsigned)run,
                vsm_strstatus(rc));
      return 1;
    }
    if (rp->have)
      break;
    const double now = vsm_cli_now();
    const run_ent *e = run_find(rt, run); /* the table may have moved */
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
    rc = vsm_bus_wait(bus, rem < WAIT_SLICE ? rem : WAIT_SLICE);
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
    printf("applied to run %08x at t=%.3f s (step %lld): omega_ref=%+.3f rad/s\n", (unsigned)run,
           rp->t, rp->step, rq->value);
  } else {
    printf("applied to run %08x at t=%.3f s (step %lld): node %u dP=%+.3f, ", (unsigned)run, rp->t,
           rp->step, (unsigned)rq->node, rq->value);
    if (!rq->balanced) {
      printf("unbalanced");
    } else {
      printf("balanced");
      for (size_t i = 0; i < rp->n_dp; i++)
        printf("%s%+.3f", i == 0 ? " (" : " / ", rp->dp[i]);
      if (rp->n_dp)
        printf(")");
    }
    if (rq->duration > 0)
      printf(", pulse of %.3f s", rq->duration);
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
          "  -p, --dp X           power step of X pu at node N (needs --node)\n"
          "  -n, --node N         node id of the power step (positive integer)\n"
          "  -u, --unbalanced     apply X at node N only (default: balanced, the mean over all\n"
          "                       nodes removed, so node N gets X(1-1/n) and the others -X/n)\n"
          "  -D, --duration S     make it a pulse: removed again after S s (> 0; default: a step\n"
          "                       that stays)\n"
          "  -w, --omega-ref W    set the frequency reference to W rad/s\n"
          "  -s, --stop           end the run\n"
          "When (default: as soon as the coordinator can):\n"
          "  -a, --at T           at simulated time T s (>= 0)\n"
          "  -i, --in S           S s of simulated time after the current time (>= 0)\n"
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
  const char *env_domain = getenv("VSM_DOMAIN");
  if (env_domain && *env_domain) {
    if (vsm_cli_long(env_domain, 0, 229, &v) != 0) {
      VSM_ERROR("VSM_DOMAIN must be an integer in [0, 229] (got '%s')", env_domain);
      return 2;
    }
    domain = (uint32_t)v;
  }
  int c;
  opterr = 0;
  while ((c = getopt_long(argc, argv, ":n:p:a:i:uD:w:sr:d:t:h", opts, NULL)) != -1) {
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
        VSM_ERROR("--dp must be a finite number of pu (got '%s')", optarg);
        return 2;
      }
      act = ACT_DP;
      n_act++;
      break;
    case 'w':
      if (vsm_cli_double(optarg, -1e300, 1e300, &omega_ref) != 0) {
        VSM_ERROR("--omega-ref must be a finite number of rad/s (got '%s')", optarg);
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
        VSM_ERROR("--at must be a finite time in s, >= 0 (got '%s')", optarg);
        return 2;
      }
      have_at = 1;
      break;
    case 'i':
      if (vsm_cli_double(optarg, 0.0, 1e300, &in) != 0) {
        VSM_ERROR("--in must be a finite number of s, >= 0 (got '%s')", optarg);
        return 2;
      }
      have_in = 1;
      break;
    case 'u': unbalanced = 1; break;
    case 'D':
      if (vsm_cli_double(optarg, 0.0, 1e300, &duration) != 0 || !(duration > 0)) {
        VSM_ERROR("--duration must be a finite number of s, > 0 (got '%s')", optarg);
        return 2;
      }
      have_duration = 1;
      break;
    case 'r':
      if (vsm_cli_run_id(optarg, &run) != 0) {
        VSM_ERROR("--run must be 1 to 8 hex digits, not 0 (got '%s')", optarg);
        return 2;
      }
      break;
    case 'd':
      if (vsm_cli_long(optarg, 0, 229, &v) != 0) {
        VSM_ERROR("--domain must be an integer in [0, 229] (got '%s')", optarg);
        return 2;
      }
      domain = (uint32_t)v;
      break;
    case 't':
      if (vsm_cli_double(optarg, 0.1, 3600.0, &timeout) != 0) {
        VSM_ERROR("--timeout must be a number of seconds in [0.1, 3600] (got '%s')", optarg);
        return 2;
      }
      break;
    case 'h': usage(stdout); return 0;
    case ':': VSM_ERROR("option %s needs a value (see --help)", argv[optind - 1]); return 2;
    default: VSM_ERROR("unknown option %s (see --help)", argv[optind - 1]); return 2;
    }
  }
  if (optind != argc) {
    VSM_ERROR("unexpected argument '%s' (see --help)", argv[optind]);
    return 2;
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

  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, NULL);
  sigaction(SIGTERM, &sa, NULL);

  vsm_bus *bus = NULL;
  int rc = vsm_bus_open(&bus, domain, VSM_BIT(VSM_TOPIC_RUN) | VSM_BIT(VSM_TOPIC_REPLY),
                        VSM_BIT(VSM_TOPIC_REQUEST));
  if (rc != VSM_OK) {
    VSM_ERROR("cannot open DDS domain %u: %s", (unsigned)domain, vsm_strstatus(rc));
    vsm_bus_close(bus);
    return 1;
  }
  active_bus = bus;
  char source[64];
  snprintf(source, sizeof source, "vsm-inject pid %ld", (long)getpid());
  vsm_Request rq;
  memset(&rq, 0, sizeof rq);
  rq.id = make_id();
  rq.kind = (uint8_t)act;
  rq.node = act == ACT_DP ? node : 0;
  rq.value = act == ACT_DP ? dp : act == ACT_OMEGA ? omega_ref : 0.0;
  rq.balanced = act == ACT_DP && !unbalanced;
  rq.at = have_at ? at : -1.0;
  rq.in = have_in ? in : -1.0;
  rq.duration = have_duration ? duration : 0.0;
  rq.source = source;
  run_table rt = {0};
  reply_ctx rp = {0};
  const int status = inject(bus, &rq, run, domain, timeout, &rt, &rp);
  active_bus = NULL;
  vsm_bus_close(bus);
  free(rt.v);
  free(rp.dp);
  return status;
}
