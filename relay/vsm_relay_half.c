/* vsm_relay_half: the relay's second half (see vsm_relay_half.h). */
#include "vsm_relay_half.h"

#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "vsm_cli.h"
#include "vsm_ids.h"
#include "vsm_log.h"
#include "vsm_status.h"

/* A frame on the socket: this header, then len bytes. */
typedef struct {
  uint32_t len;
  uint8_t type, topic, arg, pad;
} frame;

enum {
  DOWN_SETUP = 1,  /* uint32 run, uint32 stages */
  DOWN_SAMPLE = 2, /* arg: VSM_HALF_WRITE/UNREGISTER/DROP; the sample's CDR */
  DOWN_END = 3,
  UP_SAMPLE = 11,  /* arg: alive; the sample's CDR */
  UP_WIRED = 12,
  UP_FAIL = 13,    /* a line of text */
  UP_BYE = 14      /* int64 max RSS kB */
};

#define MAX_FRAME (64u << 20)

struct vsm_half {
  int fd;
  pid_t pid;
  uint32_t *ids; /* ascending */
  size_t n;
  pthread_mutex_t wmu; /* one frame at a time */
  atomic_int lost;     /* why says why once it is 1 */
  char why[300];
  pthread_t reader;
  int reading;
  vsm_half_fn fn;
  void *ctx;
  long rss_kb; /* from the half's goodbye (the reader's until vsm_half_end has joined it) */
};

/* (the first loss says why; any thread) */
static void lose(vsm_half *h, const char *why) {
  int no = 0;
  if (atomic_compare_exchange_strong(&h->lost, &no, 2)) {
    snprintf(h->why, sizeof h->why, "%s", why);
    atomic_store(&h->lost, 1);
  }
}

/* --- the socket -------------------------------------------------------------------------- */

/* All len bytes sent (writing) or read: 0, or -1 (closed, broken). */
static int io_all(int fd, void *p, size_t len, int writing) {
  unsigned char *b = p;
  while (len) {
    const ssize_t k = writing ? send(fd, b, len, MSG_NOSIGNAL) : read(fd, b, len);
    if (k < 0 && errno == EINTR)
      continue;
    if (k <= 0)
      return -1;
    b += k;
    len -= (size_t)k;
  }
  return 0;
}

static int send_frame(int fd, pthread_mutex_t *mu, int type, int topic, int arg, const void *data,
                      size_t len) {
  frame f = {(uint32_t)len, (uint8_t)type, (uint8_t)topic, (uint8_t)arg, 0};
  pthread_mutex_lock(mu);
  const int rc = io_all(fd, &f, sizeof f, 1) == 0 && (!len || io_all(fd, (void *)data, len, 1) == 0) ? 0 : -1;
  pthread_mutex_unlock(mu);
  return rc;
}

/* One frame into f and *data (malloc'd, NULL when empty): 0, or -1 (closed, broken). */
static int read_frame(int fd, frame *f, unsigned char **data) {
  *data = NULL;
  if (io_all(fd, f, sizeof *f, 0) != 0 || f->len > MAX_FRAME)
    return -1;
  if (!f->len)
    return 0;
  *data = malloc(f->len);
  if (!*data || io_all(fd, *data, f->len, 0) != 0) {
    free(*data);
    *data = NULL;
    return -1;
  }
  return 0;
}

static int send_sample(int fd, pthread_mutex_t *mu, int type, vsm_topic t, int arg, const void *sample) {
  unsigned char *buf = NULL;
  size_t len = 0;
  if (sample && vsm_bus_pack(t, sample, &buf, &len) != VSM_OK)
    return -1;
  const int rc = send_frame(fd, mu, type, (int)t, arg, buf, len);
  free(buf);
  return rc;
}

/* --- the second half (the child) ------------------------------------------------------------ */

typedef struct {
  int fd;
  pthread_mutex_t wmu;
  vsm_bus *bus;
  const uint32_t *ids;
  size_t n;
  int stages;
  int failed; /* a send up failed: the relay is gone */
} half_ctx;

/* The samples of topic t, each up as it came (a listener, or the main thread). */
typedef struct {
  half_ctx *h;
  vsm_topic t;
} up_arg;

static void up_one(void *ctx, struct ddsi_serdata *sd, const void *sample, int alive) {
  (void)sd;
  up_arg *a = ctx;
  if (send_sample(a->h->fd, &a->h->wmu, UP_SAMPLE, a->t, alive, sample) != 0)
    a->h->failed = 1;
}

static int up_take(half_ctx *h, vsm_topic t) {
  up_arg a = {h, t};
  return vsm_bus_take_both(h->bus, t, up_one, &a);
}

static half_ctx *listening; /* the listeners' context (one half per process) */
static void on_state(void *arg) { (void)arg; up_take(listening, VSM_TOPIC_STATE); }
static void on_stage(void *arg) { (void)arg; up_take(listening, VSM_TOPIC_STAGE); }
static void on_report(void *arg) { (void)arg; up_take(listening, VSM_TOPIC_REPORT); }

static int half_wired(half_ctx *h) {
  int r, w;
  const int n = (int)h->n;
  if (vsm_bus_matched(h->bus, VSM_TOPIC_STATE, &r, &w) != VSM_OK || w < n)
    return 0;
  if (h->stages && (vsm_bus_matched(h->bus, VSM_TOPIC_STAGE, &r, &w) != VSM_OK || w < n))
    return 0;
  if (vsm_bus_matched(h->bus, VSM_TOPIC_BUNDLE, &r, &w) != VSM_OK || r < n)
    return 0;
  if (vsm_bus_matched(h->bus, VSM_TOPIC_TICK, &r, &w) != VSM_OK || r < n)
    return 0;
  return vsm_bus_matched(h->bus, VSM_TOPIC_REPORT, &r, &w) == VSM_OK && w >= n;
}

static void half_fail(half_ctx *h, const char *fmt, const char *what) {
  char line[256];
  snprintf(line, sizeof line, fmt, what);
  VSM_ERROR("%s", line);
  send_frame(h->fd, &h->wmu, UP_FAIL, 0, 0, line, strlen(line));
}

/* What came down: written, unregistered or dropped on our side. */
static int down(half_ctx *h, const frame *f, const unsigned char *data) {
  const vsm_topic t = (vsm_topic)f->topic;
  if (f->topic >= VSM_TOPIC_COUNT)
    return VSM_EINVAL;
  if (f->arg == VSM_HALF_DROP)
    return vsm_bus_drop_writer(h->bus, t) == VSM_ETIMEOUT ? VSM_ETIMEOUT : VSM_OK;
  void *s = vsm_bus_unpack(t, data, f->len);
  if (!s)
    return VSM_EINVAL;
  const int rc = f->arg == VSM_HALF_UNREGISTER ? vsm_bus_unregister(h->bus, t, s) : vsm_bus_write(h->bus, t, s);
  vsm_bus_sample_free(t, s);
  return rc;
}

static void half_child(int fd, uint32_t domain, double start_timeout, const uint32_t *ids, size_t n) {
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  signal(SIGINT, SIG_IGN); /* the relay ends us */
  signal(SIGTERM, SIG_IGN);
  signal(SIGHUP, SIG_IGN);
  vsm_log_init("relay (second half)", VSM_LOG_INFO);
  half_ctx h;
  memset(&h, 0, sizeof h);
  h.fd = fd;
  h.ids = ids;
  h.n = n;
  pthread_mutex_init(&h.wmu, NULL);
  VSM_INFO("pid %ld: the relay's second half, %zu nodes, domain %u", (long)getpid(), n, (unsigned)domain);
  int rc;
  if ((rc = vsm_bus_open(&h.bus, domain, "vsm-relay second half", VSM_BIT(VSM_TOPIC_JOIN), 0)) != VSM_OK ||
      (rc = vsm_bus_defer_writer(h.bus, VSM_TOPIC_CONFIG)) != VSM_OK ||
      (rc = vsm_bus_defer_writer(h.bus, VSM_TOPIC_NETWORK)) != VSM_OK) {
    half_fail(&h, "the relay's second half cannot open DDS: %s",
              vsm_bus_error(h.bus) ? vsm_bus_error(h.bus) : vsm_strstatus(rc));
    _exit(1);
  }
  const double deadline = vsm_cli_now() + start_timeout;
  int joined = 0, wired = 0;
  for (;;) {
    struct pollfd p = {fd, POLLIN, 0};
    const int pr = poll(&p, 1, 20);
    if (pr < 0 && errno != EINTR)
      break;
    if (pr > 0) {
      frame f;
      unsigned char *data;
      if (read_frame(fd, &f, &data) != 0) { /* the relay is gone */
        VSM_ERROR("the relay closed its socket; leaving");
        _exit(1);
      }
      if (f.type == DOWN_END) {
        free(data);
        break;
      }
      if (f.type == DOWN_SETUP && !joined && f.len == 8) {
        uint32_t v[2];
        memcpy(v, data, sizeof v);
        h.stages = v[1] != 0;
        const unsigned rd = VSM_BIT(VSM_TOPIC_STATE) | (h.stages ? VSM_BIT(VSM_TOPIC_STAGE) : 0u);
        if ((rc = vsm_bus_join_run(h.bus, v[0], VSM_BIT(VSM_TOPIC_REPORT), VSM_BIT(VSM_TOPIC_TICK))) != VSM_OK ||
            (rc = vsm_bus_route_node(h.bus, v[0], 0, ids, n, rd, VSM_BIT(VSM_TOPIC_BUNDLE))) != VSM_OK) {
          free(data);
          half_fail(&h, "the relay's second half cannot join the run: %s", vsm_strstatus(rc));
          _exit(1);
        }
        listening = &h;
        if (vsm_bus_listen(h.bus, VSM_TOPIC_STATE, on_state, NULL) != VSM_OK ||
            (h.stages && vsm_bus_listen(h.bus, VSM_TOPIC_STAGE, on_stage, NULL) != VSM_OK) ||
            vsm_bus_listen(h.bus, VSM_TOPIC_REPORT, on_report, NULL) != VSM_OK) {
          free(data);
          half_fail(&h, "the relay's second half cannot attach its listeners%s", "");
          _exit(1);
        }
        joined = 1;
      } else if (f.type == DOWN_SAMPLE && (rc = down(&h, &f, data)) != VSM_OK && rc != VSM_ETIMEOUT) {
        free(data);
        half_fail(&h, "the relay's second half cannot pass a sample on: %s", vsm_strstatus(rc));
        _exit(1);
      }
      free(data);
    }
    const int jr = up_take(&h, VSM_TOPIC_JOIN);
    if (jr < 0 || h.failed) {
      VSM_ERROR("the relay's second half %s (%d)", h.failed ? "lost its socket" : "cannot read its nodes' Joins", jr);
      _exit(1);
    }
    if (joined && !wired && half_wired(&h)) {
      wired = 1;
      if (send_frame(fd, &h.wmu, UP_WIRED, 0, 0, NULL, 0) != 0)
        _exit(1);
    }
    if (!joined && vsm_cli_now() > deadline) {
      half_fail(&h, "the relay's second half timed out waiting for its run%s", "");
      _exit(1);
    }
  }
  struct rusage ru;
  int64_t kb = getrusage(RUSAGE_SELF, &ru) == 0 ? (int64_t)ru.ru_maxrss : 0;
  send_frame(fd, &h.wmu, UP_BYE, 0, 0, &kb, sizeof kb);
#ifdef __SANITIZE_ADDRESS__
  vsm_bus_close(h.bus);
#endif
  _exit(0); /* as the relay: our peers see our lease end */
}

/* --- the relay's side ---------------------------------------------------------------------- */

static int parse_ids(const char *s, uint32_t **out, size_t *n) {
  size_t cap = 16;
  *n = 0;
  size_t *idx = malloc(cap * sizeof *idx);
  uint32_t *sorted = malloc(cap * sizeof *sorted);
  if (!idx || !sorted)
    goto bad;
  for (const char *p = s; *p;) {
    char *end;
    errno = 0;
    const unsigned long x = strtoul(p, &end, 10);
    if (errno || end == p || x == 0 || x > UINT32_MAX || (*end && *end != ','))
      goto bad;
    if (*n == cap) {
      cap *= 2;
      uint32_t *nv = realloc(sorted, cap * sizeof *nv);
      if (!nv)
        goto bad;
      sorted = nv;
      size_t *ni = realloc(idx, cap * sizeof *ni);
      if (!ni)
        goto bad;
      idx = ni;
    }
    if (vsm_ids_find(sorted, *n, (uint32_t)x) >= 0)
      goto bad;
    vsm_ids_insert(sorted, idx, *n, (uint32_t)x, *n);
    (*n)++;
    p = *end ? end + 1 : end;
  }
  free(idx);
  if (!*n) {
    free(sorted);
    return -1;
  }
  *out = sorted;
  return 0;
bad:
  free(idx);
  free(sorted);
  return -1;
}

int vsm_half_start(vsm_half **out, uint32_t domain, double start_timeout, char *err, size_t len) {
  *out = NULL;
  const char *ids = getenv("VSM_RELAY_HALF_IDS"), *peers = getenv("VSM_RELAY_HALF_PEERS");
  const char *uri = getenv("CYCLONEDDS_URI");
  if (!ids || !*ids || (uri && *uri))
    return 0;
  vsm_half *h = calloc(1, sizeof *h);
  if (!h || parse_ids(ids, &h->ids, &h->n) != 0) {
    free(h);
    snprintf(err, len, "VSM_RELAY_HALF_IDS must be a comma-separated list of distinct node ids (got '%s')", ids);
    return -1;
  }
  if (!peers || !*peers) {
    free(h->ids);
    free(h);
    snprintf(err, len, "VSM_RELAY_HALF_IDS needs VSM_RELAY_HALF_PEERS (the second half's discovery peers)");
    return -1;
  }
  int sv[2];
  if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) {
    snprintf(err, len, "cannot make the relay's socket pair: %s", strerror(errno));
    free(h->ids);
    free(h);
    return -1;
  }
  fflush(NULL);
  const pid_t pid = fork();
  if (pid < 0) {
    snprintf(err, len, "cannot fork the relay's second half: %s", strerror(errno));
    close(sv[0]);
    close(sv[1]);
    free(h->ids);
    free(h);
    return -1;
  }
  if (pid == 0) {
    close(sv[0]);
    /* its own discovery layout: no index, its nodes as peers */
    setenv("VSM_DDS_INDEX", "none", 1);
    setenv("VSM_DDS_PEERS", peers, 1);
    unsetenv("VSM_RELAY_HALF_IDS");
    unsetenv("VSM_RELAY_HALF_PEERS");
    half_child(sv[1], domain, start_timeout, h->ids, h->n);
    _exit(1);
  }
  close(sv[1]);
  /* room for a handshake's worth of Configs each way (the kernel caps it at its limit) */
  const int buf = 4 << 20;
  setsockopt(sv[0], SOL_SOCKET, SO_SNDBUF, &buf, sizeof buf);
  setsockopt(sv[0], SOL_SOCKET, SO_RCVBUF, &buf, sizeof buf);
  h->fd = sv[0];
  h->pid = pid;
  pthread_mutex_init(&h->wmu, NULL);
  *out = h;
  return 1;
}

size_t vsm_half_count(const vsm_half *h) { return h ? h->n : 0; }
int vsm_half_serves(const vsm_half *h, uint32_t node) { return h && vsm_ids_find(h->ids, h->n, node) >= 0; }
pid_t vsm_half_pid(const vsm_half *h) { return h ? h->pid : 0; }
const char *vsm_half_lost(vsm_half *h) { return h && atomic_load(&h->lost) == 1 ? h->why : NULL; }

int vsm_half_setup(vsm_half *h, uint32_t run, int stages) {
  const uint32_t v[2] = {run, stages ? 1u : 0u};
  return send_frame(h->fd, &h->wmu, DOWN_SETUP, 0, 0, v, sizeof v) == 0 ? VSM_OK : VSM_ELOST;
}

int vsm_half_send(vsm_half *h, vsm_topic t, int op, const void *sample) {
  if (atomic_load(&h->lost))
    return VSM_ELOST;
  if (send_sample(h->fd, &h->wmu, DOWN_SAMPLE, t, op, op == VSM_HALF_DROP ? NULL : sample) != 0) {
    lose(h, "a send to it failed");
    return VSM_ELOST;
  }
  return VSM_OK;
}

static void *reader(void *arg) {
  vsm_half *h = arg;
  char why[300];
  snprintf(why, sizeof why, "its socket closed");
  for (;;) {
    frame f;
    unsigned char *data;
    if (read_frame(h->fd, &f, &data) != 0)
      break;
    if (f.type == UP_SAMPLE && f.topic < VSM_TOPIC_COUNT) {
      void *s = vsm_bus_unpack((vsm_topic)f.topic, data, f.len);
      if (s)
        h->fn(h->ctx, f.topic, s, f.arg);
      vsm_bus_sample_free((vsm_topic)f.topic, s);
      free(data);
      if (!s) {
        snprintf(why, sizeof why, "it sent a malformed sample");
        break;
      }
      continue;
    }
    if (f.type == UP_WIRED) {
      h->fn(h->ctx, -1, NULL, 1);
    } else if (f.type == UP_FAIL) {
      snprintf(why, sizeof why, "%.*s", (int)(f.len < 280 ? f.len : 280), data ? (const char *)data : "");
      free(data);
      break;
    } else if (f.type == UP_BYE) { /* its last word: the end's, not a loss */
      int64_t kb = 0;
      if (f.len == sizeof kb)
        memcpy(&kb, data, sizeof kb);
      h->rss_kb = (long)kb;
      free(data);
      return NULL;
    }
    free(data);
  }
  lose(h, why);
  h->fn(h->ctx, -2, NULL, 0);
  return NULL;
}

int vsm_half_listen(vsm_half *h, vsm_half_fn fn, void *ctx) {
  h->fn = fn;
  h->ctx = ctx;
  if (pthread_create(&h->reader, NULL, reader, h) != 0)
    return VSM_ENOMEM;
  h->reading = 1;
  return VSM_OK;
}

void vsm_half_end(vsm_half *h, double timeout, long *rss_kb) {
  if (rss_kb)
    *rss_kb = 0;
  if (!h)
    return;
  if (!atomic_load(&h->lost))
    send_frame(h->fd, &h->wmu, DOWN_END, 0, 0, NULL, 0);
  const double deadline = vsm_cli_now() + timeout;
  int status, reaped = 0;
  for (;;) {
    const pid_t p = waitpid(h->pid, &status, WNOHANG);
    if (p == h->pid || (p < 0 && errno == ECHILD)) {
      reaped = 1;
      break;
    }
    if (vsm_cli_now() > deadline)
      break;
    const struct timespec nap = {0, 5 * 1000 * 1000};
    nanosleep(&nap, NULL);
  }
  if (!reaped) {
    VSM_WARN("the relay's second half (pid %d) did not leave within %.1f s: killing it", (int)h->pid, timeout);
    kill(h->pid, SIGKILL);
    waitpid(h->pid, &status, 0);
  }
  shutdown(h->fd, SHUT_RDWR);
  if (h->reading)
    pthread_join(h->reader, NULL);
  close(h->fd);
  if (rss_kb)
    *rss_kb = h->rss_kb;
  free(h->ids);
  pthread_mutex_destroy(&h->wmu);
  free(h);
}
