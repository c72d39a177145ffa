/* vsm-web: a live view of a run in the browser. One page (embedded in the binary: no CDN, no
 * download) with the run's information, omega of every node and the COI frequency against time,
 * theta_rel and u, the network coloured by omega, the controls of vsm-inject and, when the run
 * ends, its summary.json and links to its output files.
 *
 * It reads the run only through the observer topics (RunInfo, Status, the trace), like
 * vsm-monitor: the main thread takes the samples into a bounded history (the recent window at
 * full resolution, the whole run downsampled); the HTTP server (libmicrohttpd, one thread per
 * connection) copies from that history under a mutex and formats outside it, so a browser that
 * is slow or stops reading costs only its own thread, never the DDS reader, never the run.
 * The controls run vsm-inject itself (the same acked request, under --secure with the injector
 * identity, while this process holds the monitor identity) and show its answer verbatim.
 * Exit 0 on SIGINT/SIGTERM, 1 DDS failure, 2 usage error (bad flag, taken port, an address
 * that is not loopback without --allow-remote). */
#define _GNU_SOURCE /* environ, strcasestr */
#include <arpa/inet.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <math.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cjson/cJSON.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_codec.h"
#include "vsm_log.h"
#include "vsm_runfind.h"
#include "vsm_status.h"
/* generated from tools/web/ (cmake/embed_bytes.cmake) */
#include "web_index_html.h"
#include "web_app_js.h"
#include "web_style_css.h"

extern char **environ;

/* History: frames (one output sample of every node) of the followed run. */
#define RECENT_FRAMES 3000 /* the scrolling window, full resolution */
#define WHOLE_FRAMES 1500  /* the whole run: every stride-th frame, the stride doubling */
#define PENDING 64         /* frames being assembled from the per-node trace samples */
#define STREAM_BATCH 64    /* frames per server-sent event */
#define INJECT_TIMEOUT "5" /* s, vsm-inject's --timeout */

static volatile sig_atomic_t stop_flag;

typedef struct {
  long long seq, step;
  double t, coi;
  double *v; /* [3n]: omega[n], theta_rel[n], u[n] */
} frame;

typedef struct {
  long long step;
  double t; /* the trace's, trajectory.csv's */
  size_t have;
  unsigned char *got; /* [n] */
  double *v;          /* [3n] */
} pend;

/* Everything the HTTP threads read, under mu. */
static struct {
  pthread_mutex_t mu;
  pthread_cond_t cv;
  int quitting;
  uint32_t domain;
  int read_only;
  char inject_bin[4200];
  char inject_uri[4400]; /* CYCLONEDDS_URI for vsm-inject under --secure, else "" */
  /* the runs on the domain, as JSON (rebuilt when RunInfo changes) */
  char *runs_json;
  /* the followed run */
  uint32_t run;       /* 0: none yet */
  uint32_t want_run;  /* asked by a page (POST /api/follow): the main thread switches */
  vsm_run_ent info;
  size_t n;
  uint32_t *ids;
  double *coi_w, coi_den;
  uint32_t *edges;
  size_t n_edges;
  /* the latest Status */
  int have_status, state;
  long long step, steps;
  double t, rate;
  long long info_version; /* bumped on every change of the above */
  /* frames */
  frame recent[RECENT_FRAMES];
  long long seq_next; /* frames completed so far */
  frame whole[WHOLE_FRAMES];
  size_t n_whole;
  long long stride;
  pend pending[PENDING];
  long long last_step; /* of the last completed frame, -1 none */
  long long lost;      /* frames given up (a trace sample that never came) */
  /* the end */
  char *summary; /* summary.json's text once the run ended and it is there */
  int oom;
} W;

/* --- small helpers --------------------------------------------------------------------------- */

typedef struct {
  char *s;
  size_t len, cap;
  int oom;
} buf;

static void bput(buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void bput(buf *b, const char *fmt, ...) {
  if (b->oom)
    return;
  for (;;) {
    va_list ap;
    va_start(ap, fmt);
    const int k = vsnprintf(b->s ? b->s + b->len : NULL, b->s ? b->cap - b->len : 0, fmt, ap);
    va_end(ap);
    if (k < 0) {
      b->oom = 1;
      return;
    }
    if (b->s && b->len + (size_t)k < b->cap) {
      b->len += (size_t)k;
      return;
    }
    size_t cap = b->cap ? b->cap : 4096;
    while (cap <= b->len + (size_t)k)
      cap *= 2;
    char *s = realloc(b->s, cap);
    if (!s) {
      b->oom = 1;
      return;
    }
    b->s = s;
    b->cap = cap;
  }
}

/* A double as JSON: %.17g (the same digits as trajectory.csv), null for NaN and infinities. */
static void bnum(buf *b, double v) {
  if (isfinite(v))
    bput(b, "%.17g", v);
  else
    bput(b, "null");
}

/* A JSON string. */
static void bstr(buf *b, const char *s) {
  bput(b, "\"");
  for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
    if (*p == '"' || *p == '\\')
      bput(b, "\\%c", *p);
    else if (*p < 0x20)
      bput(b, "\\u%04x", *p);
    else
      bput(b, "%c", *p);
  }
  bput(b, "\"");
}

static const char *state_name(int s) {
  return s == 0 ? "waiting for nodes" : s == 1 ? "running" : s == 2 ? "ended" : "unknown";
}

/* --- the history (main thread writes, under mu) --------------------------------------------- */

static void free_frame(frame *f) {
  free(f->v);
  f->v = NULL;
}

static void reset_run(void) {
  for (size_t i = 0; i < RECENT_FRAMES; i++)
    free_frame(&W.recent[i]);
  for (size_t i = 0; i < WHOLE_FRAMES; i++)
    free_frame(&W.whole[i]);
  for (size_t i = 0; i < PENDING; i++) {
    free(W.pending[i].got);
    free(W.pending[i].v);
    W.pending[i].got = NULL;
    W.pending[i].v = NULL;
    W.pending[i].step = -1;
  }
  free(W.ids);
  free(W.coi_w);
  free(W.edges);
  free(W.summary);
  W.ids = NULL;
  W.coi_w = NULL;
  W.edges = NULL;
  W.summary = NULL;
  W.n = W.n_edges = 0;
  W.seq_next = 0;
  W.n_whole = 0;
  W.stride = 1;
  W.last_step = -1;
  W.lost = 0;
  W.have_status = 0;
  W.state = 0;
  W.step = W.steps = 0;
  W.t = W.rate = 0;
  W.info_version++;
}

static int frame_set(frame *f, long long seq, long long step, double t, double coi,
                     const double *v, size_t n) {
  if (!f->v && !(f->v = malloc(3 * n * sizeof *f->v)))
    return -1;
  memcpy(f->v, v, 3 * n * sizeof *v);
  f->seq = seq;
  f->step = step;
  f->t = t;
  f->coi = coi;
  return 0;
}

/* A complete frame: into the recent ring and, every stride-th, the whole-run series. */
static void push_frame(const pend *p) {
  const size_t n = W.n;
  double num = 0.0;
  for (size_t i = 0; i < n; i++)
    num += W.coi_w[i] * p->v[i]; /* as the recorder sums it: coi.csv's omega_coi */
  const double coi = num / W.coi_den;
  const double t = p->t;
  const long long seq = W.seq_next;
  if (frame_set(&W.recent[seq % RECENT_FRAMES], seq, p->step, t, coi, p->v, n) != 0) {
    W.oom = 1;
    return;
  }
  if (seq % W.stride == 0) {
    if (W.n_whole == WHOLE_FRAMES) { /* full: keep every other one, double the stride */
      size_t k = 0;
      for (size_t i = 0; i < W.n_whole; i += 2) {
        frame tmp = W.whole[k];
        W.whole[k] = W.whole[i];
        W.whole[i] = tmp;
        k++;
      }
      W.n_whole = k;
      W.stride *= 2;
    }
    if (seq % W.stride == 0) {
      if (frame_set(&W.whole[W.n_whole], seq, p->step, t, coi, p->v, n) != 0) {
        W.oom = 1;
        return;
      }
      W.n_whole++;
    }
  }
  W.seq_next++;
  W.last_step = p->step;
}

static int cmp_pend(const void *a, const void *b) {
  const pend *x = a, *y = b;
  return (x->step > y->step) - (x->step < y->step);
}

/* After a take: the completed frames in step order; an incomplete one older than a complete one
 * lost a sample (the trace writer never waits: an observer too slow loses rows) and is given up. */
static void flush_pending(void) {
  qsort(W.pending, PENDING, sizeof W.pending[0], cmp_pend); /* empty ones (-1) first */
  long long newest_complete = -1;
  for (size_t i = 0; i < PENDING; i++)
    if (W.pending[i].step >= 0 && W.pending[i].have == W.n)
      newest_complete = W.pending[i].step;
  int pushed = 0;
  for (size_t i = 0; i < PENDING; i++) {
    pend *p = &W.pending[i];
    if (p->step < 0 || p->step > newest_complete)
      continue;
    if (p->have == W.n) {
      push_frame(p);
      pushed = 1;
    } else {
      W.lost++;
    }
    p->step = -1;
  }
  if (pushed)
    pthread_cond_broadcast(&W.cv);
}

static void on_trace(void *ctx, const void *sample, int alive, double latency) {
  (void)ctx;
  (void)latency;
  const vsm_Trace *r = sample;
  if (!alive || r->run != W.run || !W.n)
    return;
  const long long step = (long long)r->step;
  if (step <= W.last_step)
    return; /* a frame already complete (the transient-local history, again) */
  size_t pos = W.n;
  for (size_t i = 0; i < W.n; i++)
    if (W.ids[i] == r->node) {
      pos = i;
      break;
    }
  if (pos == W.n)
    return;
  pend *p = NULL, *free_slot = NULL, *oldest = NULL;
  for (size_t i = 0; i < PENDING; i++) {
    pend *q = &W.pending[i];
    if (q->step == step) {
      p = q;
      break;
    }
    if (q->step < 0 && !free_slot)
      free_slot = q;
    if (q->step >= 0 && (!oldest || q->step < oldest->step))
      oldest = q;
  }
  if (!p) {
    if (!free_slot) { /* full: the oldest incomplete frame is given up */
      free_slot = oldest;
      W.lost++;
    }
    p = free_slot;
    if (!p->got && !(p->got = malloc(W.n)))
      goto oom;
    if (!p->v && !(p->v = malloc(3 * W.n * sizeof *p->v)))
      goto oom;
    memset(p->got, 0, W.n);
    p->have = 0;
    p->step = step;
    p->t = r->t;
  }
  if (!p->got[pos]) {
    p->got[pos] = 1;
    p->have++;
  }
  p->v[pos] = r->omega;
  p->v[W.n + pos] = r->theta_rel;
  p->v[2 * W.n + pos] = r->u;
  return;
oom:
  W.oom = 1;
}

static void on_status(void *ctx, const void *sample, int alive, double latency) {
  (void)ctx;
  (void)latency;
  const vsm_Status *st = sample;
  if (!alive || st->run != W.run)
    return;
  if (W.have_status && W.step == (long long)st->step && W.state == st->run_state)
    return;
  W.have_status = 1;
  W.step = (long long)st->step;
  W.steps = (long long)st->steps;
  W.t = st->t;
  W.rate = st->rate;
  W.state = st->run_state;
  W.info_version++;
  pthread_cond_broadcast(&W.cv);
}

/* Every run's node ids, COI weights and edges from its RunInfo (they do not change), kept
 * until it is followed: the RunInfo may come before the choice. */
typedef struct {
  uint32_t run;
  size_t n, n_edges;
  uint32_t *ids, *edges;
  double *coi_w;
} graph;
static graph *graphs;
static size_t n_graphs;

static void on_runinfo(void *ctx, const void *sample, int alive) {
  (void)ctx;
  const vsm_RunInfo *ri = sample;
  const size_t n = ri->node_ids._length;
  if (!alive || n == 0 || ri->coi_w._length != n)
    return;
  for (size_t i = 0; i < n_graphs; i++)
    if (graphs[i].run == ri->run)
      return;
  graph *g = realloc(graphs, (n_graphs + 1) * sizeof *g);
  if (!g) {
    W.oom = 1;
    return;
  }
  graphs = g;
  g = &graphs[n_graphs];
  memset(g, 0, sizeof *g);
  g->run = ri->run;
  g->ids = malloc(n * sizeof *g->ids);
  g->coi_w = malloc(n * sizeof *g->coi_w);
  g->n_edges = ri->edges._length / 2;
  g->edges = malloc((2 * g->n_edges + 1) * sizeof *g->edges);
  if (!g->ids || !g->coi_w || !g->edges) {
    free(g->ids);
    free(g->coi_w);
    free(g->edges);
    W.oom = 1;
    return;
  }
  n_graphs++;
  g->n = n;
  memcpy(g->ids, ri->node_ids._buffer, n * sizeof *g->ids);
  memcpy(g->coi_w, ri->coi_w._buffer, n * sizeof *g->coi_w);
  for (size_t k = 0; k < 2 * g->n_edges; k++)
    g->edges[k] = ri->edges._buffer[k] < n ? ri->edges._buffer[k] : 0;
}

static void free_graphs(void) {
  for (size_t i = 0; i < n_graphs; i++) {
    free(graphs[i].ids);
    free(graphs[i].coi_w);
    free(graphs[i].edges);
  }
  free(graphs);
  graphs = NULL;
  n_graphs = 0;
}

/* The followed run's graph, once its RunInfo was seen (copied: reset_run frees W's). */
static void adopt_graph(void) {
  for (size_t i = 0; i < n_graphs; i++) {
    const graph *g = &graphs[i];
    if (g->run != W.run)
      continue;
    W.ids = malloc(g->n * sizeof *W.ids);
    W.coi_w = malloc(g->n * sizeof *W.coi_w);
    W.edges = malloc((2 * g->n_edges + 1) * sizeof *W.edges);
    if (!W.ids || !W.coi_w || !W.edges) {
      W.oom = 1;
      return;
    }
    memcpy(W.ids, g->ids, g->n * sizeof *W.ids);
    memcpy(W.coi_w, g->coi_w, g->n * sizeof *W.coi_w);
    memcpy(W.edges, g->edges, 2 * g->n_edges * sizeof *W.edges);
    W.coi_den = 0.0;
    for (size_t k = 0; k < g->n; k++)
      W.coi_den += W.coi_w[k];
    W.n = g->n;
    W.n_edges = g->n_edges;
    W.info_version++;
    return;
  }
}

static void rebuild_runs(vsm_run_table *rt) {
  buf b = {0};
  bput(&b, "{\"domain\":%u,\"following\":", (unsigned)W.domain);
  if (W.run)
    bput(&b, "\"%08x\"", (unsigned)W.run);
  else
    bput(&b, "null");
  bput(&b, ",\"runs\":[");
  size_t k = 0;
  for (size_t i = 0; i < rt->n; i++) {
    const vsm_run_ent *e = &rt->v[i];
    bput(&b, "%s{\"run\":\"%08x\",\"scenario\":", k++ ? "," : "", (unsigned)e->run);
    bstr(&b, e->scenario);
    bput(&b, ",\"n_nodes\":%u,\"steps\":%lld,\"state\":\"%s\",\"alive\":%s,\"pid\":%ld,\"host\":",
         (unsigned)e->n_nodes, e->steps, e->alive ? state_name(e->state) : "gone",
         e->alive ? "true" : "false", e->pid);
    bstr(&b, e->host);
    bput(&b, "}");
  }
  bput(&b, "]}");
  if (b.oom) {
    free(b.s);
    W.oom = 1;
    return;
  }
  if (!W.runs_json || strcmp(W.runs_json, b.s) != 0)
    W.info_version++;
  free(W.runs_json);
  W.runs_json = b.s;
}

/* summary.json of the ended run, once it is there (the coordinator writes it before it
 * announces the end). */
static void load_summary(void) {
  if (W.summary || !W.info.out_dir[0] || W.state != 2)
    return;
  char path[4300];
  snprintf(path, sizeof path, "%s/summary.json", W.info.out_dir);
  FILE *f = fopen(path, "r");
  if (!f)
    return;
  buf b = {0};
  char chunk[4096];
  size_t k;
  while ((k = fread(chunk, 1, sizeof chunk, f)) > 0)
    bput(&b, "%.*s", (int)k, chunk);
  fclose(f);
  cJSON *j = b.s ? cJSON_Parse(b.s) : NULL;
  if (!j) { /* not complete yet, or not JSON: try again */
    free(b.s);
    return;
  }
  cJSON_Delete(j);
  W.summary = b.s;
  W.info_version++;
  pthread_cond_broadcast(&W.cv);
}

/* --- the DDS side (main thread) ------------------------------------------------------------ */

static int open_bus(vsm_bus **bus) {
  int rc = vsm_bus_open(bus, W.domain, "vsm-web", VSM_BIT(VSM_TOPIC_RUN), 0);
  if (rc != VSM_OK) {
    VSM_ERROR("cannot open DDS domain %u: %s", (unsigned)W.domain,
              vsm_bus_error(*bus) ? vsm_bus_error(*bus) : vsm_strstatus(rc));
    vsm_bus_close(*bus);
    *bus = NULL;
  }
  return rc;
}

/* The run to follow when nobody chose one: the one asked for (--run), else the newest run
 * announced that has not ended, else none yet. */
static uint32_t choose(const vsm_run_table *rt, uint32_t want) {
  if (want)
    return vsm_run_table_find((vsm_run_table *)rt, want) ? want : 0;
  for (size_t i = rt->n; i-- > 0;)
    if (rt->v[i].alive && rt->v[i].state != 2)
      return rt->v[i].run;
  return 0;
}

static int watch(uint32_t want) {
  vsm_bus *bus = NULL;
  if (open_bus(&bus) != VSM_OK)
    return 1;
  vsm_run_table rt = {.hook = on_runinfo};
  int joined = 0, status = 0;
  while (!stop_flag) {
    pthread_mutex_lock(&W.mu);
    int rc = vsm_run_table_take(bus, &rt);
    if (rc >= 0 && joined) {
      rc = vsm_bus_take(bus, VSM_TOPIC_STATUS, on_status, NULL);
      if (rc >= 0)
        rc = vsm_bus_take(bus, VSM_TOPIC_TRACE, on_trace, NULL);
      flush_pending();
    }
    if (rc >= 0 && (rt.oom || W.oom))
      rc = VSM_ENOMEM;
    if (rc < 0) {
      pthread_mutex_unlock(&W.mu);
      VSM_ERROR("DDS read failed on domain %u: %s", (unsigned)W.domain, vsm_strstatus(rc));
      status = 1;
      break;
    }
    /* a page chose another run: the run partition is per participant, so a new one */
    uint32_t switch_to = 0;
    if (W.want_run && W.want_run != W.run) {
      switch_to = W.want_run;
    } else if (!W.run) {
      const uint32_t r = choose(&rt, want);
      if (r) {
        W.run = r;
        reset_run();
        W.info = *vsm_run_table_find(&rt, r);
      }
    }
    W.want_run = 0;
    if (W.run) {
      const vsm_run_ent *e = vsm_run_table_find(&rt, W.run);
      if (e && memcmp(&W.info, e, sizeof *e) != 0) {
        W.info = *e;
        if (e->state == 2 && W.state != 2) /* no last Status: RunInfo says it */
          W.state = 2;
        W.info_version++;
      }
      if (!W.ids)
        adopt_graph();
      load_summary();
    }
    rebuild_runs(&rt);
    pthread_cond_broadcast(&W.cv);
    pthread_mutex_unlock(&W.mu);
    if (switch_to) {
      vsm_bus_close(bus);
      bus = NULL;
      vsm_run_table_free(&rt);
      memset(&rt, 0, sizeof rt);
      rt.hook = on_runinfo;
      joined = 0;
      pthread_mutex_lock(&W.mu);
      W.run = switch_to;
      reset_run();
      memset(&W.info, 0, sizeof W.info);
      W.info.run = switch_to;
      pthread_mutex_unlock(&W.mu);
      if (open_bus(&bus) != VSM_OK) {
        status = 1;
        break;
      }
      continue;
    }
    if (W.run && !joined) {
      rc = vsm_bus_join_run(bus, W.run, VSM_BIT(VSM_TOPIC_STATUS) | VSM_BIT(VSM_TOPIC_TRACE), 0);
      if (rc != VSM_OK) {
        VSM_ERROR("cannot subscribe to run %08x: %s", (unsigned)W.run, vsm_strstatus(rc));
        status = 1;
        break;
      }
      joined = 1;
      VSM_INFO("following run %08x", (unsigned)W.run);
    }
    rc = vsm_bus_wait(bus, 0.1);
    if (rc < 0) {
      VSM_ERROR("DDS wait failed on domain %u: %s", (unsigned)W.domain, vsm_strstatus(rc));
      status = 1;
      break;
    }
  }
  vsm_bus_close(bus);
  vsm_run_table_free(&rt);
  free_graphs();
  return status;
}

/* --- HTTP ---------------------------------------------------------------------------------- */

static enum MHD_Result reply(struct MHD_Connection *c, unsigned code, const char *type,
                             char *body, size_t len, int must_free) {
  struct MHD_Response *r = MHD_create_response_from_buffer(
      len, body, must_free ? MHD_RESPMEM_MUST_FREE : MHD_RESPMEM_PERSISTENT);
  if (!r) {
    if (must_free)
      free(body);
    return MHD_NO;
  }
  MHD_add_response_header(r, "Content-Type", type);
  MHD_add_response_header(r, "Cache-Control", "no-store");
  MHD_add_response_header(r, "X-Content-Type-Options", "nosniff");
  const enum MHD_Result ret = MHD_queue_response(c, code, r);
  MHD_destroy_response(r);
  return ret;
}

static enum MHD_Result reply_buf(struct MHD_Connection *c, unsigned code, buf *b) {
  if (b->oom || !b->s) {
    free(b->s);
    return reply(c, 500, "text/plain", "out of memory\n", 14, 0);
  }
  return reply(c, code, "application/json", b->s, b->len, 1);
}

static enum MHD_Result reply_error(struct MHD_Connection *c, unsigned code, const char *msg) {
  buf b = {0};
  bput(&b, "{\"error\":");
  bstr(&b, msg);
  bput(&b, "}");
  return reply_buf(c, code, &b);
}

/* The followed run's description (under mu). */

/* The files the page may link to and serve: a run's outputs at the top of its directory (CSV,
 * JSON, text and PNG files: trajectory.csv, summary.json, power_sharing.txt, the figures), and
 * only from a directory that holds a summary.json. The directory comes from RunInfo, which any
 * participant of the domain can publish: this keeps a forged one from serving other files. */
static int is_run_file(const char *name) {
  static const char *const ext[] = {".csv", ".json", ".txt", ".png"};
  if (!*name || name[0] == '.' || strchr(name, '/'))
    return 0;
  const char *dot = strrchr(name, '.');
  for (size_t k = 0; dot && k < sizeof ext / sizeof ext[0]; k++)
    if (strcmp(dot, ext[k]) == 0)
      return 1;
  return 0;
}

static int is_run_dir(const char *dir) {
  char path[4400];
  struct stat st;
  snprintf(path, sizeof path, "%s/summary.json", dir);
  return dir[0] == '/' && stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

static void run_json(buf *b) {
  const vsm_run_ent *e = &W.info;
  bput(b, "{\"run\":\"%08x\",\"scenario\":", (unsigned)W.run);
  bstr(b, e->scenario);
  bput(b, ",\"n_nodes\":%u,\"dt\":", (unsigned)e->n_nodes);
  bnum(b, e->dt);
  bput(b, ",\"steps\":%lld,\"laws\":", W.have_status ? W.steps : e->steps);
  bstr(b, e->laws);
  bput(b, ",\"controller\":");
  bstr(b, e->controller);
  bput(b, ",\"exchange\":");
  bstr(b, e->exchange);
  bput(b, ",\"host\":");
  bstr(b, e->host);
  bput(b, ",\"pid\":%ld,\"out_dir\":", e->pid);
  bstr(b, e->out_dir);
  bput(b, ",\"state\":\"%s\",\"alive\":%s,\"t\":",
       e->alive || W.state == 2 ? state_name(W.have_status ? W.state : e->state) : "gone",
       e->alive ? "true" : "false");
  bnum(b, W.t);
  bput(b, ",\"step\":%lld,\"rate\":", W.step);
  bnum(b, W.rate);
  bput(b, ",\"frames\":%lld,\"lost_frames\":%lld,\"stride\":%lld,\"read_only\":%s,\"node_ids\":[",
       W.seq_next, W.lost, W.stride, W.read_only ? "true" : "false");
  for (size_t i = 0; i < W.n; i++)
    bput(b, "%s%u", i ? "," : "", (unsigned)W.ids[i]);
  bput(b, "],\"coi_w\":[");
  for (size_t i = 0; i < W.n; i++) {
    if (i)
      bput(b, ",");
    bnum(b, W.coi_w[i]);
  }
  bput(b, "],\"edges\":[");
  for (size_t k = 0; k < W.n_edges; k++)
    bput(b, "%s[%u,%u]", k ? "," : "", (unsigned)W.edges[2 * k], (unsigned)W.edges[2 * k + 1]);
  bput(b, "],\"summary\":%s,\"files\":[", W.summary ? W.summary : "null");
  if (W.summary && e->out_dir[0] && is_run_dir(e->out_dir)) { /* the output files, once the run ended */
    DIR *d = opendir(e->out_dir);
    struct dirent *de;
    size_t k = 0;
    while (d && (de = readdir(d)) != NULL) {
      char path[4400];
      struct stat st;
      snprintf(path, sizeof path, "%s/%s", e->out_dir, de->d_name);
      if (!is_run_file(de->d_name) || stat(path, &st) != 0 || !S_ISREG(st.st_mode))
        continue;
      bput(b, "%s", k++ ? "," : "");
      bstr(b, de->d_name);
    }
    if (d)
      closedir(d);
  }
  bput(b, "]}");
}

/* Frames as JSON, copied out under mu and formatted outside it. */
typedef struct {
  long long seq, step;
  double t, coi;
} frame_head;

static void frames_json(buf *b, size_t n, const frame_head *h, const double *v, size_t nf) {
  bput(b, "[");
  for (size_t k = 0; k < nf; k++) {
    bput(b, "%s{\"seq\":%lld,\"step\":%lld,\"t\":", k ? "," : "", h[k].seq, h[k].step);
    bnum(b, h[k].t);
    bput(b, ",\"coi\":");
    bnum(b, h[k].coi);
    static const char *const names[3] = {"omega", "theta_rel", "u"};
    for (int q = 0; q < 3; q++) {
      bput(b, ",\"%s\":[", names[q]);
      for (size_t i = 0; i < n; i++) {
        if (i)
          bput(b, ",");
        bnum(b, v[(k * 3 + (size_t)q) * n + i]);
      }
      bput(b, "]");
    }
    bput(b, "}");
  }
  bput(b, "]");
}

/* Copy frames [from, ...) of the recent ring (at most max), or the whole-run series. Under mu.
 * Returns the count; *next is the seq after the last one copied. */
static size_t copy_frames(int whole, long long from, size_t max, size_t *n, frame_head **hp,
                          double **vp, long long *next) {
  *n = W.n;
  *hp = NULL;
  *vp = NULL;
  *next = W.seq_next;
  if (!W.n)
    return 0;
  size_t cnt = 0, first = 0;
  if (whole) {
    while (first < W.n_whole && W.whole[first].seq < from)
      first++;
    cnt = W.n_whole - first;
  } else {
    const long long oldest = W.seq_next > RECENT_FRAMES ? W.seq_next - RECENT_FRAMES : 0;
    if (from < oldest)
      from = oldest; /* fell behind the window: what is lost is lost, the run is not held */
    if (from > W.seq_next)
      from = W.seq_next;
    cnt = (size_t)(W.seq_next - from);
  }
  if (cnt > max)
    cnt = max;
  if (!cnt)
    return 0;
  frame_head *h = malloc(cnt * sizeof *h);
  double *v = malloc(cnt * 3 * W.n * sizeof *v);
  if (!h || !v) {
    free(h);
    free(v);
    return 0;
  }
  for (size_t k = 0; k < cnt; k++) {
    const frame *f = whole ? &W.whole[first + k] : &W.recent[(from + (long long)k) % RECENT_FRAMES];
    h[k] = (frame_head){f->seq, f->step, f->t, f->coi};
    memcpy(v + k * 3 * W.n, f->v, 3 * W.n * sizeof *v);
  }
  *next = h[cnt - 1].seq + 1;
  *hp = h;
  *vp = v;
  return cnt;
}

static enum MHD_Result api_samples(struct MHD_Connection *c) {
  const char *view = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "view");
  const char *from_s = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "from");
  const char *max_s = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "max");
  const int whole = view && strcmp(view, "whole") == 0;
  if (view && !whole && strcmp(view, "recent") != 0)
    return reply_error(c, 400, "view must be recent or whole");
  long from = 0, max = RECENT_FRAMES;
  if (from_s && vsm_cli_long(from_s, 0, 0x7fffffffL, &from) != 0)
    return reply_error(c, 400, "from must be a frame number >= 0");
  if (max_s && vsm_cli_long(max_s, 1, RECENT_FRAMES, &max) != 0)
    return reply_error(c, 400, "max must be an integer in [1, 3000]");
  size_t n, cnt;
  frame_head *h;
  double *v;
  long long next;
  uint32_t run;
  pthread_mutex_lock(&W.mu);
  run = W.run;
  cnt = copy_frames(whole, from, (size_t)max, &n, &h, &v, &next);
  const long long stride = W.stride;
  pthread_mutex_unlock(&W.mu);
  buf b = {0};
  bput(&b, "{\"run\":\"%08x\",\"view\":\"%s\",\"stride\":%lld,\"next\":%lld,\"frames\":",
       (unsigned)run, whole ? "whole" : "recent", whole ? stride : 1, next);
  frames_json(&b, n, h, v, cnt);
  bput(&b, "}");
  free(h);
  free(v);
  return reply_buf(c, 200, &b);
}

/* --- the stream: server-sent events --------------------------------------------------------- */

typedef struct {
  long long seq;     /* next frame to send */
  long long version; /* of the run's description last sent */
  uint32_t run;
  buf out;
  size_t off;
  double t_ping;
} stream;

static ssize_t stream_read(void *cls, uint64_t pos, char *dst, size_t max) {
  (void)pos;
  stream *s = cls;
  if (s->off == s->out.len) { /* the next event(s) */
    s->out.len = s->off = 0;
    pthread_mutex_lock(&W.mu);
    const double until = vsm_cli_now() + 1.0;
    while (!W.quitting && !stop_flag && W.seq_next <= s->seq && W.info_version == s->version &&
           W.run == s->run && vsm_cli_now() < until) {
      struct timespec ts;
      clock_gettime(CLOCK_REALTIME, &ts);
      ts.tv_nsec += 250 * 1000000L;
      if (ts.tv_nsec >= 1000000000L) {
        ts.tv_sec++;
        ts.tv_nsec -= 1000000000L;
      }
      pthread_cond_timedwait(&W.cv, &W.mu, &ts);
    }
    if (W.quitting || stop_flag) {
      pthread_mutex_unlock(&W.mu);
      return MHD_CONTENT_READER_END_OF_STREAM;
    }
    buf info = {0};
    if (W.run != s->run) { /* another run is followed: the page reloads its data */
      s->run = W.run;
      s->seq = 0;
      s->version = -1;
      bput(&info, "event: run\ndata: {\"run\":\"%08x\"}\n\n", (unsigned)W.run);
    }
    if (W.info_version != s->version) {
      s->version = W.info_version;
      buf j = {0};
      run_json(&j);
      /* a data field is one line: summary.json's newlines are only whitespace in JSON */
      for (size_t q = 0; q < j.len; q++)
        if (j.s[q] == '\n' || j.s[q] == '\r')
          j.s[q] = ' ';
      bput(&info, "event: info\ndata: %s\n\nevent: runs\ndata: %s\n\n", j.s ? j.s : "{}",
           W.runs_json ? W.runs_json : "{}");
      if (j.oom)
        info.oom = 1;
      free(j.s);
    }
    size_t n;
    frame_head *h;
    double *v;
    long long next;
    const size_t cnt = copy_frames(0, s->seq, STREAM_BATCH, &n, &h, &v, &next);
    pthread_mutex_unlock(&W.mu);
    if (info.s)
      bput(&s->out, "%s", info.s);
    free(info.s);
    if (cnt) {
      bput(&s->out, "event: frames\ndata: ");
      frames_json(&s->out, n, h, v, cnt);
      bput(&s->out, "\n\n");
      s->seq = next;
    }
    free(h);
    free(v);
    if (s->out.len == 0)
      bput(&s->out, ": ping\n\n"); /* keeps the connection, and notices a closed one */
    if (s->out.oom)
      return MHD_CONTENT_READER_END_WITH_ERROR;
  }
  size_t k = s->out.len - s->off;
  if (k > max)
    k = max;
  memcpy(dst, s->out.s + s->off, k);
  s->off += k;
  return (ssize_t)k;
}

static void stream_free(void *cls) {
  stream *s = cls;
  free(s->out.s);
  free(s);
}

static enum MHD_Result api_stream(struct MHD_Connection *c) {
  const char *from_s = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "from");
  long from = -1;
  if (from_s && vsm_cli_long(from_s, 0, 0x7fffffffL, &from) != 0)
    return reply_error(c, 400, "from must be a frame number >= 0");
  stream *s = calloc(1, sizeof *s);
  if (!s)
    return MHD_NO;
  pthread_mutex_lock(&W.mu);
  s->run = W.run;
  s->seq = from >= 0 ? from : W.seq_next;
  s->version = -1;
  pthread_mutex_unlock(&W.mu);
  struct MHD_Response *r =
      MHD_create_response_from_callback(MHD_SIZE_UNKNOWN, 16 * 1024, stream_read, s, stream_free);
  if (!r) {
    free(s);
    return MHD_NO;
  }
  MHD_add_response_header(r, "Content-Type", "text/event-stream");
  MHD_add_response_header(r, "Cache-Control", "no-store");
  const enum MHD_Result ret = MHD_queue_response(c, 200, r);
  MHD_destroy_response(r);
  return ret;
}

/* --- the controls: vsm-inject ---------------------------------------------------------------- */

/* Run vsm-inject with argv (NULL-terminated) and return its exit status and its output
 * (stdout and stderr together, verbatim) in *out. */
static int run_inject(char *const argv[], buf *out) {
  int fd[2];
  if (pipe(fd) != 0) {
    bput(out, "vsm-web: cannot run vsm-inject: %s", strerror(errno));
    return -1;
  }
  /* the environment, with the injector's identity under --secure */
  size_t ne = 0;
  while (environ[ne])
    ne++;
  char **env = calloc(ne + 2, sizeof *env);
  if (!env) {
    close(fd[0]);
    close(fd[1]);
    bput(out, "vsm-web: out of memory");
    return -1;
  }
  size_t k = 0;
  for (size_t i = 0; i < ne; i++)
    if (!W.inject_uri[0] || strncmp(environ[i], "CYCLONEDDS_URI=", 15) != 0)
      env[k++] = environ[i];
  if (W.inject_uri[0])
    env[k++] = W.inject_uri;
  env[k] = NULL;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addclose(&fa, fd[0]);
  posix_spawn_file_actions_adddup2(&fa, fd[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&fa, fd[1], STDERR_FILENO);
  posix_spawn_file_actions_addclose(&fa, fd[1]);
  posix_spawn_file_actions_addopen(&fa, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  pid_t pid;
  const int rc = posix_spawn(&pid, W.inject_bin, &fa, NULL, argv, env);
  posix_spawn_file_actions_destroy(&fa);
  free(env);
  close(fd[1]);
  if (rc != 0) {
    close(fd[0]);
    bput(out, "vsm-web: cannot run %s: %s", W.inject_bin, strerror(rc));
    return -1;
  }
  char chunk[1024];
  ssize_t got;
  while ((got = read(fd[0], chunk, sizeof chunk)) > 0 || (got < 0 && errno == EINTR))
    if (got > 0 && out->len < 64 * 1024)
      bput(out, "%.*s", (int)got, chunk);
  close(fd[0]);
  int st = 0;
  while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  while (out->len && out->s[out->len - 1] == '\n')
    out->s[--out->len] = '\0';
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
}

static const char *arg(struct MHD_Connection *c, const char *k) {
  const char *v = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, k);
  return v && *v ? v : NULL;
}

static enum MHD_Result api_request(struct MHD_Connection *c, uint32_t run) {
  if (W.read_only)
    return reply_error(c, 403, "vsm-web runs with --read-only: no controls");
  /* a page of another site may POST here (a "simple" cross-origin request); it cannot set this
   * header without a CORS preflight, which is never answered */
  if (!MHD_lookup_connection_value(c, MHD_HEADER_KIND, "X-Vsm-Request"))
    return reply_error(c, 403, "a request needs the header X-Vsm-Request (the page sends it)");
  const char *kind = arg(c, "kind");
  char runs[16];
  snprintf(runs, sizeof runs, "%08x", (unsigned)run);
  char doms[16];
  snprintf(doms, sizeof doms, "%u", (unsigned)W.domain);
  char *argv[24];
  size_t a = 0;
  argv[a++] = "vsm-inject";
  /* the values are checked here as vsm-inject checks them, so none can pass for a flag */
  long lv;
  double dv;
  const char *node = arg(c, "node"), *dp = arg(c, "dp"), *w = arg(c, "omega_ref"),
             *dur = arg(c, "duration"), *at = arg(c, "at"), *in = arg(c, "in"),
             *bal = arg(c, "balanced");
  if (!kind)
    return reply_error(c, 400, "kind must be dp, omega_ref or stop");
  if (strcmp(kind, "dp") == 0) {
    if (!node || vsm_cli_long(node, 1, 4294967295L, &lv) != 0)
      return reply_error(c, 400, "node must be a positive integer");
    if (!dp || vsm_cli_double(dp, -1e300, 1e300, &dv) != 0)
      return reply_error(c, 400, "dp must be a number of pu in [-1e300, 1e300]");
    argv[a++] = "--node";
    argv[a++] = (char *)node;
    argv[a++] = "--dp";
    argv[a++] = (char *)dp;
    if (bal && strcmp(bal, "0") == 0)
      argv[a++] = "--unbalanced";
    if (dur) {
      if (vsm_cli_double(dur, 0, 1e300, &dv) != 0 || !(dv > 0))
        return reply_error(c, 400, "duration must be a number of s in (0, 1e300]");
      argv[a++] = "--duration";
      argv[a++] = (char *)dur;
    }
  } else if (strcmp(kind, "omega_ref") == 0) {
    if (!w || vsm_cli_double(w, -1e300, 1e300, &dv) != 0)
      return reply_error(c, 400, "omega_ref must be a number of rad/s in [-1e300, 1e300]");
    argv[a++] = "--omega-ref";
    argv[a++] = (char *)w;
  } else if (strcmp(kind, "stop") == 0) {
    argv[a++] = "--stop";
  } else {
    return reply_error(c, 400, "kind must be dp, omega_ref or stop");
  }
  if (at && in)
    return reply_error(c, 400, "at and in exclude each other");
  if (at) {
    if (vsm_cli_double(at, 0, 1e300, &dv) != 0)
      return reply_error(c, 400, "at must be a time in s in [0, 1e300]");
    argv[a++] = "--at";
    argv[a++] = (char *)at;
  }
  if (in) {
    if (vsm_cli_double(in, 0, 1e300, &dv) != 0)
      return reply_error(c, 400, "in must be a number of s in [0, 1e300]");
    argv[a++] = "--in";
    argv[a++] = (char *)in;
  }
  argv[a++] = "--run";
  argv[a++] = runs;
  argv[a++] = "--domain";
  argv[a++] = doms;
  argv[a++] = "--timeout";
  argv[a++] = INJECT_TIMEOUT;
  argv[a] = NULL;
  buf out = {0};
  const int rc = run_inject(argv, &out);
  buf b = {0};
  bput(&b, "{\"exit\":%d,\"applied\":%s,\"answer\":", rc, rc == 0 ? "true" : "false");
  bstr(&b, out.s ? out.s : "");
  bput(&b, ",\"command\":");
  buf cmd = {0};
  for (size_t i = 0; i < a; i++)
    bput(&cmd, "%s%s", i ? " " : "", argv[i]);
  bstr(&b, cmd.s ? cmd.s : "");
  bput(&b, "}");
  free(cmd.s);
  free(out.s);
  return reply_buf(c, 200, &b);
}

/* --- files of the run ------------------------------------------------------------------------ */

static enum MHD_Result serve_file(struct MHD_Connection *c, const char *name) {
  if (!is_run_file(name))
    return reply_error(c, 404, "no such file");
  char dir[4096];
  pthread_mutex_lock(&W.mu);
  snprintf(dir, sizeof dir, "%s", W.info.out_dir);
  pthread_mutex_unlock(&W.mu);
  if (!dir[0] || !is_run_dir(dir))
    return reply_error(c, 404, "the run's output directory is not known");
  char path[4400];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  const int fd = open(path, O_RDONLY | O_CLOEXEC);
  struct stat st;
  if (fd < 0 || fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    if (fd >= 0)
      close(fd);
    return reply_error(c, 404, "no such file");
  }
  struct MHD_Response *r = MHD_create_response_from_fd((uint64_t)st.st_size, fd);
  if (!r) {
    close(fd);
    return MHD_NO;
  }
  const char *dot = strrchr(name, '.');
  const char *type = dot && strcmp(dot, ".json") == 0 ? "application/json"
                     : dot && strcmp(dot, ".png") == 0 ? "image/png"
                                                       : "text/plain; charset=utf-8";
  MHD_add_response_header(r, "Content-Type", type);
  MHD_add_response_header(r, "X-Content-Type-Options", "nosniff");
  const enum MHD_Result ret = MHD_queue_response(c, 200, r);
  MHD_destroy_response(r);
  return ret;
}

/* /api/run/ID[/samples|/request]: ID must be the followed run (the page knows which). */
static enum MHD_Result api_run(struct MHD_Connection *c, const char *rest, int post) {
  char ids[16];
  size_t k = 0;
  while (rest[k] && rest[k] != '/' && k < sizeof ids - 1) {
    ids[k] = rest[k];
    k++;
  }
  ids[k] = '\0';
  const char *sub = rest + k;
  uint32_t run = 0;
  if (vsm_cli_run_id(ids, &run) != 0)
    return reply_error(c, 404, "not a run id");
  pthread_mutex_lock(&W.mu);
  const uint32_t cur = W.run;
  pthread_mutex_unlock(&W.mu);
  if (strcmp(sub, "/request") == 0) {
    if (!post)
      return reply_error(c, 405, "a request is a POST");
    return api_request(c, run); /* any run on the domain: the coordinator answers */
  }
  if (run != cur)
    return reply_error(c, 404, "vsm-web does not follow this run (POST /api/follow?run=ID)");
  if (!*sub) {
    buf b = {0};
    pthread_mutex_lock(&W.mu);
    run_json(&b);
    pthread_mutex_unlock(&W.mu);
    return reply_buf(c, 200, &b);
  }
  if (strcmp(sub, "/samples") == 0)
    return api_samples(c);
  return reply_error(c, 404, "no such resource");
}

static enum MHD_Result handler(void *cls, struct MHD_Connection *c, const char *url,
                               const char *method, const char *version, const char *data,
                               size_t *data_size, void **con_cls) {
  (void)cls;
  (void)version;
  (void)data;
  const int post = strcmp(method, "POST") == 0;
  if (post && *con_cls == NULL) { /* the first call of a POST: its body (ignored) follows */
    static int marker;
    *con_cls = &marker;
    return MHD_YES;
  }
  if (post && *data_size) {
    *data_size = 0;
    return MHD_YES;
  }
  if (!post && strcmp(method, "GET") != 0 && strcmp(method, "HEAD") != 0)
    return reply_error(c, 405, "only GET and POST");
  if (strcmp(url, "/") == 0 || strcmp(url, "/index.html") == 0)
    return reply(c, 200, "text/html; charset=utf-8", (char *)web_index_html, web_index_html_len, 0);
  if (strcmp(url, "/app.js") == 0)
    return reply(c, 200, "text/javascript; charset=utf-8", (char *)web_app_js, web_app_js_len, 0);
  if (strcmp(url, "/style.css") == 0)
    return reply(c, 200, "text/css; charset=utf-8", (char *)web_style_css, web_style_css_len, 0);
  if (strcmp(url, "/favicon.ico") == 0)
    return reply(c, 204, "text/plain", "", 0, 0);
  if (strcmp(url, "/api/runs") == 0) {
    pthread_mutex_lock(&W.mu);
    buf b = {0};
    bput(&b, "%s", W.runs_json ? W.runs_json : "{\"runs\":[]}");
    pthread_mutex_unlock(&W.mu);
    return reply_buf(c, 200, &b);
  }
  if (strcmp(url, "/api/stream") == 0)
    return api_stream(c);
  if (strcmp(url, "/api/follow") == 0) {
    if (!post)
      return reply_error(c, 405, "follow is a POST");
    if (!MHD_lookup_connection_value(c, MHD_HEADER_KIND, "X-Vsm-Request"))
      return reply_error(c, 403, "a request needs the header X-Vsm-Request (the page sends it)");
    const char *r = arg(c, "run");
    uint32_t run;
    if (!r || vsm_cli_run_id(r, &run) != 0)
      return reply_error(c, 400, "run must be a run id (hex)");
    pthread_mutex_lock(&W.mu);
    W.want_run = run;
    pthread_mutex_unlock(&W.mu);
    buf b = {0};
    bput(&b, "{\"following\":\"%08x\"}", (unsigned)run);
    return reply_buf(c, 200, &b);
  }
  if (strncmp(url, "/api/run/", 9) == 0)
    return api_run(c, url + 9, post);
  if (strncmp(url, "/files/", 7) == 0)
    return serve_file(c, url + 7);
  return reply_error(c, 404, "no such page");
}

/* --- main ------------------------------------------------------------------------------------ */

static int is_loopback(const struct sockaddr_storage *ss) {
  if (ss->ss_family == AF_INET)
    return (ntohl(((const struct sockaddr_in *)ss)->sin_addr.s_addr) >> 24) == 127;
  const struct in6_addr *a = &((const struct sockaddr_in6 *)ss)->sin6_addr;
  return IN6_IS_ADDR_LOOPBACK(a);
}

/* "ADDR:PORT" or "[ADDR6]:PORT" into ss: 0, or -1. */
static int parse_listen(const char *s, struct sockaddr_storage *ss, socklen_t *len) {
  char host[128];
  const char *colon;
  if (s[0] == '[') {
    const char *e = strchr(s, ']');
    if (!e || e[1] != ':' || (size_t)(e - s - 1) >= sizeof host)
      return -1;
    memcpy(host, s + 1, (size_t)(e - s - 1));
    host[e - s - 1] = '\0';
    colon = e + 1;
  } else {
    colon = strrchr(s, ':');
    if (!colon || (size_t)(colon - s) >= sizeof host)
      return -1;
    memcpy(host, s, (size_t)(colon - s));
    host[colon - s] = '\0';
  }
  long port;
  if (vsm_cli_long(colon + 1, 1, 65535, &port) != 0)
    return -1;
  memset(ss, 0, sizeof *ss);
  if (strcmp(host, "localhost") == 0)
    snprintf(host, sizeof host, "127.0.0.1");
  struct sockaddr_in *a4 = (struct sockaddr_in *)ss;
  struct sockaddr_in6 *a6 = (struct sockaddr_in6 *)ss;
  if (inet_pton(AF_INET, host, &a4->sin_addr) == 1) {
    a4->sin_family = AF_INET;
    a4->sin_port = htons((uint16_t)port);
    *len = sizeof *a4;
    return 0;
  }
  if (inet_pton(AF_INET6, host, &a6->sin6_addr) == 1) {
    a6->sin6_family = AF_INET6;
    a6->sin6_port = htons((uint16_t)port);
    *len = sizeof *a6;
    return 0;
  }
  return -1;
}

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-web [--domain D] [--run RUN_ID] [--listen ADDR:PORT] [--allow-remote]\n"
          "               [--read-only] [--secure DIR]\n"
          "Serve a live view of a running co-simulation to a browser: the run, omega of every\n"
          "node and the COI frequency, theta_rel and u, the network, vsm-inject's controls and,\n"
          "when the run ends, its summary and output files. It reads only the observer topics\n"
          "(RunInfo, Status, the trace): it cannot slow or change a run.\n"
          "  -d, --domain D       DDS domain id (default $VSM_DOMAIN or 0)\n"
          "  -r, --run RUN_ID     follow this run (hex); default: the newest one not ended on\n"
          "                       the domain (the page lists them all and can switch)\n"
          "  -l, --listen A:P     the address and port to serve on (default 127.0.0.1:8088;\n"
          "                       IPv6 as [::1]:8088)\n"
          "  -A, --allow-remote   allow an address that is not loopback in --listen (the page\n"
          "                       has no login: prefer an SSH tunnel, see README)\n"
          "  -R, --read-only      no controls (the page shows none, requests are refused)\n"
          "  -s, --secure DIR     DDS Security credentials of launch_scripts/make_credentials.sh:\n"
          "                       the monitor identity (DIR/monitor) for reading, the injector\n"
          "                       identity (DIR/injector) only for the controls\n"
          "  -h, --help           this text\n"
          "It prints the URL to open and runs until SIGINT or SIGTERM.\n"
          "Exit status: 0 interrupted, 1 DDS failure, 2 usage error (a bad flag, a port that is\n"
          "taken, an address that is not loopback without --allow-remote).\n");
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-web", VSM_LOG_INFO);
  static const struct option opts[] = {{"domain", required_argument, NULL, 'd'},
                                       {"run", required_argument, NULL, 'r'},
                                       {"listen", required_argument, NULL, 'l'},
                                       {"allow-remote", no_argument, NULL, 'A'},
                                       {"read-only", no_argument, NULL, 'R'},
                                       {"secure", required_argument, NULL, 's'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  uint32_t domain = 0, want = 0;
  const char *listen_s = "127.0.0.1:8088", *secure = NULL;
  int allow_remote = 0, read_only = 0;
  char err[1024];
  vsm_cli_flags fl = {.shortopts = ":d:r:l:ARs:h", .longopts = opts, .run = &want, .domain = &domain};
  int c;
  while ((c = vsm_cli_getopt(argc, argv, &fl, err, sizeof err)) != -1) {
    switch (c) {
    case 'l': listen_s = optarg; break;
    case 'A': allow_remote = 1; break;
    case 'R': read_only = 1; break;
    case 's': secure = optarg; break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2;
    }
  }
  struct sockaddr_storage ss;
  socklen_t sslen = 0;
  if (parse_listen(listen_s, &ss, &sslen) != 0) {
    VSM_ERROR("--listen must be ADDR:PORT with a numeric IPv4 address (or [IPv6]:PORT, or "
              "localhost:PORT) and a port in [1, 65535] (got '%s')", listen_s);
    return 2;
  }
  if (!allow_remote && !is_loopback(&ss)) {
    VSM_ERROR("--listen %s is not a loopback address: give --allow-remote to serve it (the page "
              "has no login; an SSH tunnel is safer, see README)", listen_s);
    return 2;
  }
  W.domain = domain;
  W.read_only = read_only;
  W.stride = 1;
  W.last_step = -1;
  for (size_t i = 0; i < PENDING; i++)
    W.pending[i].step = -1;
  pthread_mutex_init(&W.mu, NULL);
  pthread_cond_init(&W.cv, NULL);

  /* vsm-inject beside this binary */
  char self[4096];
  const ssize_t sl = readlink("/proc/self/exe", self, sizeof self - 1);
  if (sl <= 0) {
    VSM_ERROR("cannot find this program's directory (/proc/self/exe): %s", strerror(errno));
    return 1;
  }
  self[sl] = '\0';
  char *slash = strrchr(self, '/');
  *slash = '\0';
  snprintf(W.inject_bin, sizeof W.inject_bin, "%s/vsm-inject", self);
  if (!read_only && access(W.inject_bin, X_OK) != 0) {
    VSM_ERROR("the controls need %s (or give --read-only): %s", W.inject_bin, strerror(errno));
    return 2;
  }
  if (secure) {
    char abs[4096];
    if (!realpath(secure, abs)) {
      VSM_ERROR("--secure %s: %s", secure, strerror(errno));
      return 2;
    }
    char mon[4200], inj[4200];
    snprintf(mon, sizeof mon, "%s/monitor/cyclonedds.xml", abs);
    snprintf(inj, sizeof inj, "%s/injector/cyclonedds.xml", abs);
    if (access(mon, R_OK) != 0 || (!read_only && access(inj, R_OK) != 0)) {
      VSM_ERROR("--secure %s: no %s (make them with launch_scripts/make_credentials.sh)", secure,
                access(mon, R_OK) != 0 ? mon : inj);
      return 2;
    }
    char uri[4300];
    snprintf(uri, sizeof uri, "file://%s", mon);
    setenv("CYCLONEDDS_URI", uri, 1);
    snprintf(W.inject_uri, sizeof W.inject_uri, "CYCLONEDDS_URI=file://%s", inj);
  }

  if (vsm_bus_check_env(err, sizeof err) != 0) { /* VSM_DDS_INDEX, ...: a usage error */
    VSM_ERROR("%s", err);
    return 2;
  }
  /* the port first: a taken one is a usage error, before DDS */
  const int fd = socket(ss.ss_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  const int one = 1;
  if (fd < 0 || setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) != 0 ||
      bind(fd, (struct sockaddr *)&ss, sslen) != 0 || listen(fd, 64) != 0) {
    VSM_ERROR("--listen %s: cannot listen there: %s", listen_s, strerror(errno));
    return 2;
  }
  signal(SIGPIPE, SIG_IGN);
  vsm_cli_signals(&stop_flag, 0);

  struct MHD_Daemon *d = MHD_start_daemon(
      MHD_USE_THREAD_PER_CONNECTION | MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_ERROR_LOG, 0, NULL,
      NULL, handler, NULL, MHD_OPTION_LISTEN_SOCKET, fd, MHD_OPTION_CONNECTION_LIMIT, 200,
      MHD_OPTION_CONNECTION_TIMEOUT, 30u, MHD_OPTION_END);
  if (!d) {
    VSM_ERROR("--listen %s: cannot start the HTTP server", listen_s);
    return 1;
  }
  char host[160];
  if (ss.ss_family == AF_INET6) {
    char a[INET6_ADDRSTRLEN];
    inet_ntop(AF_INET6, &((struct sockaddr_in6 *)&ss)->sin6_addr, a, sizeof a);
    snprintf(host, sizeof host, "[%s]:%u", a, ntohs(((struct sockaddr_in6 *)&ss)->sin6_port));
  } else {
    char a[INET_ADDRSTRLEN];
    inet_ntop(AF_INET, &((struct sockaddr_in *)&ss)->sin_addr, a, sizeof a);
    snprintf(host, sizeof host, "%s:%u", a, ntohs(((struct sockaddr_in *)&ss)->sin_port));
  }
  printf("vsm-web: open http://%s/ (domain %u%s)\n", host, (unsigned)domain,
         read_only ? ", read-only" : "");
  fflush(stdout);

  const int status = watch(want);
  pthread_mutex_lock(&W.mu);
  W.quitting = 1;
  pthread_cond_broadcast(&W.cv);
  pthread_mutex_unlock(&W.mu);
  MHD_stop_daemon(d);
  close(fd);
  reset_run();
  free(W.runs_json);
  return status;
}
