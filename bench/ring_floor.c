/* vsm-ring-floor: what the message pattern of a ring's step costs on this machine, without the
 * model. N processes (forked here), each pinned as run_scenario.sh pins nodes (vsm_place: the
 * ring cut into one arc per CPU), exchange rounds: in every round each process sends one message to
 * each member of its H-hop neighbourhood and waits for theirs, exactly the one-round exchange
 * of a vsmsync ring (H = 2: four messages out, four in; docs/protocol.md section 3).
 *
 *   vsm-ring-floor --nodes N [--hops H] [--rounds R] [--transport udp|dds] [--domain D]
 *
 * udp: plain loopback datagrams (blocking recv), the operating system's floor. dds: vsmsync's
 * own transport (vsm_bus: the State topic, its QoS and per-node partitions, the discovery
 * layout, delivery in Cyclone's receive thread), with nothing computed: the DDS floor under
 * the lockstep. Defaults: H 2, R 2000, domain 87 (udp: ports 20000 + 125 (D mod 96) + i on
 * 127.0.0.1). Prints one line: rounds, seconds, microseconds per round, and each process's CPU
 * per round (user + system, start-up included). A benchmark: it asserts nothing about time
 * (bench/README.md has the figures). Exit 1 if a process fails or a wait passes 60 s without
 * progress (each says what it waited for), 2 on a usage error. The processes die with it. */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "vsm_bus.h"
#include "vsm_place.h"
#include "vsm_status.h"

#define WAIT_S 60.0 /* the longest any wait here may take without progress */

typedef struct {
  atomic_int ready, go, done, failed;
  double t0, t_done[1024], cpu[1024], sys[1024]; /* each process's user + system, system s */
} shared_t;

static shared_t *sh;
static int n_nodes = 0, hops = 2, transport_dds = 0, with_coord = 0;
#define BLOCK 32 /* --coordinator: rounds per Report and per Tick, as vsmsync's nodes and coordinator */
static long rounds = 2000;
static unsigned domain = 87;
static uint32_t run_id;

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void nap_ms(long ms) {
  struct timespec ts = {0, ms * 1000000L};
  nanosleep(&ts, NULL);
}

static double cpu_seconds(int i) {
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  sh->sys[i] = (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
  return (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec + sh->sys[i];
}

static void die(int node, const char *what) {
  if (node < 0)
    fprintf(stderr, "vsm-ring-floor: coordinator: error: %s\n", what);
  else
    fprintf(stderr, "vsm-ring-floor: node %d: error: %s\n", node, what);
  atomic_store(&sh->failed, 1);
  _exit(1);
}

/* Wait until *v >= target (or a failure elsewhere) for at most WAIT_S; what names the wait. */
static void wait_for(atomic_int *v, int target, int node, const char *what) {
  const double end = now() + WAIT_S;
  while (atomic_load(v) < target) {
    if (atomic_load(&sh->failed))
      _exit(1);
    if (now() > end) {
      char msg[160];
      snprintf(msg, sizeof msg, "timed out after %.0f s waiting for %s", WAIT_S, what);
      die(node, msg);
    }
    nap_ms(1);
  }
}

/* The H-hop neighbourhood of ring position i (0-based): i-H..i+H except i, mod n. */
static int neighbourhood(int i, int *out) {
  int k = 0;
  for (int d = 1; d <= hops; d++) {
    out[k++] = (i + d) % n_nodes;
    out[k++] = (i - d + n_nodes) % n_nodes;
  }
  return k;
}

/* Each process's CPU as run_scenario.sh places nodes (core/vsm_place.h: the coupling ring cut
 * into equal blocks, one per CPU; -1: not pinned), computed once before the fork. */
static int cpu_of[1024];

static void place(void) {
  const long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
  const unsigned blocks = vsm_place_blocks((size_t)n_nodes, ncpu > 0 ? (unsigned)ncpu : 1);
  size_t off[1025], idx[2048];
  unsigned slot[1024];
  for (int i = 0; i < n_nodes; i++) { /* the coupling graph: a ring, one hop each way */
    off[i] = 2 * (size_t)i;
    idx[2 * i] = (size_t)((i + 1) % n_nodes);
    idx[2 * i + 1] = (size_t)((i + n_nodes - 1) % n_nodes);
    cpu_of[i] = -1;
  }
  off[n_nodes] = 2 * (size_t)n_nodes;
  if (blocks > 1 && vsm_place((size_t)n_nodes, off, idx, blocks, slot) == 0)
    for (int i = 0; i < n_nodes; i++)
      cpu_of[i] = (int)slot[i];
}

static void pin(int i) {
  if (cpu_of[i] < 0)
    return;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu_of[i], &set);
  sched_setaffinity(0, sizeof set, &set);
}

/* --- udp ------------------------------------------------------------------------------------ */

typedef struct {
  uint32_t from, round;
  double payload[5]; /* a State's worth of numbers */
} msg_t;

static void run_udp(int i) {
  int nb[64];
  const int k = neighbourhood(i, nb);
  const int s = socket(AF_INET, SOCK_DGRAM, 0);
  if (s < 0)
    die(i, "socket failed");
  struct sockaddr_in a = {.sin_family = AF_INET, .sin_addr.s_addr = htonl(INADDR_LOOPBACK)};
  const int base = 20000 + 125 * (int)(domain % 96); /* below the ephemeral ports (32768) */
  a.sin_port = htons((uint16_t)(base + i));
  if (bind(s, (struct sockaddr *)&a, sizeof a) != 0)
    die(i, "bind to 127.0.0.1 failed (port taken? try another --domain)");
  struct timeval tv = {5, 0}; /* a lost peer ends the run, not the machine */
  setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  atomic_fetch_add(&sh->ready, 1);
  wait_for(&sh->go, 1, i, "the start");
  int count[2] = {0, 0};
  msg_t m = {.from = (uint32_t)i};
  for (long r = 0; r < rounds; r++) {
    m.round = (uint32_t)r;
    m.payload[0] = (double)r;
    for (int j = 0; j < k; j++) {
      struct sockaddr_in to = a;
      to.sin_port = htons((uint16_t)(base + nb[j]));
      if (sendto(s, &m, sizeof m, 0, (struct sockaddr *)&to, sizeof to) != (ssize_t)sizeof m)
        die(i, "sendto failed");
    }
    while (count[r & 1] < k) {
      msg_t in;
      const ssize_t got = recv(s, &in, sizeof in, 0);
      if (got != (ssize_t)sizeof in)
        die(i, got < 0 && errno == EAGAIN ? "no message for 5 s" : "recv failed");
      if (in.round != (uint32_t)r && in.round != (uint32_t)(r + 1))
        die(i, "a message out of step");
      count[in.round & 1]++;
    }
    count[r & 1] = 0;
  }
  sh->t_done[i] = now();
  sh->cpu[i] = cpu_seconds(i);
  atomic_fetch_add(&sh->done, 1);
  wait_for(&sh->done, n_nodes, i, "the other processes to finish");
  close(s);
}

/* --- dds (vsm_bus) -------------------------------------------------------------------------- */

typedef struct {
  pthread_mutex_t mu;
  pthread_cond_t cv;
  vsm_bus *bus;
  int self, k, started, finished, failed, pending;
  long round;
  int count[2];
  long last[128]; /* the last round seen from each node (diagnostics) */
  long dropped;    /* --coordinator: Reports not written because the writer was full */
} ddsn_t;

static void ignore_sample(void *ctx, const void *sample, int alive, double latency) {
  (void)ctx, (void)sample, (void)alive, (void)latency;
}

static void on_tick_data(void *arg) { /* --coordinator: a node takes the Ticks, and that is all */
  ddsn_t *c = arg;
  pthread_mutex_lock(&c->mu);
  if (vsm_bus_take(c->bus, VSM_TOPIC_TICK, ignore_sample, c) < 0)
    c->failed = 1;
  pthread_mutex_unlock(&c->mu);
}

/* --coordinator: every BLOCK rounds a Report of BLOCK rows, as a vsmsync node sends */
static void send_report(ddsn_t *c) {
  static vsm_Row rows[BLOCK];
  vsm_Report rep = {.run = run_id, .node = (uint32_t)c->self + 1, .step = c->round - BLOCK};
  rep.rows._buffer = rows;
  rep.rows._length = rep.rows._maximum = BLOCK;
  for (int r = 0; r < BLOCK; r++)
    rows[r].theta = (double)(c->round - BLOCK + r);
  if (vsm_bus_try_write(c->bus, VSM_TOPIC_REPORT, &rep) != VSM_OK)
    c->dropped++;
}

static void on_sample(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  ddsn_t *c = ctx;
  const vsm_State *st = sample;
  if (!alive)
    return;
  if (st->step != c->round && st->step != c->round + 1)
    c->failed = 1;
  else
    c->count[st->step & 1]++;
  if (st->node < 128)
    c->last[st->node] = st->step;
}

static int send_round(ddsn_t *c, int blocking) {
  vsm_State st = {.run = run_id, .node = (uint32_t)c->self + 1, .step = c->round, .theta = (double)c->round};
  return blocking ? vsm_bus_write(c->bus, VSM_TOPIC_STATE, &st) : vsm_bus_try_write(c->bus, VSM_TOPIC_STATE, &st);
}

/* With c->mu held: move on while a round is complete (never before this node's own round 0
 * is out: a neighbour's round 0 may arrive first). */
static void advance_locked(ddsn_t *c) {
  while (c->started && !c->finished && !c->failed && !c->pending && c->count[c->round & 1] >= c->k) {
    c->count[c->round & 1] = 0;
    if (++c->round == rounds) {
      c->finished = 1;
      sh->t_done[c->self] = now();
    } else {
      if (with_coord && c->round % BLOCK == 0)
        send_report(c);
      const int rc = send_round(c, 0);
      if (rc == VSM_ETIMEOUT)
        c->pending = 1; /* the main thread writes it (this thread must never block) */
      else if (rc != VSM_OK)
        c->failed = 1;
    }
  }
}

static void on_data(void *arg) {
  ddsn_t *c = arg;
  pthread_mutex_lock(&c->mu);
  if (vsm_bus_take(c->bus, VSM_TOPIC_STATE, on_sample, c) < 0)
    c->failed = 1;
  advance_locked(c);
  if (c->finished || c->failed || c->pending)
    pthread_cond_signal(&c->cv); /* only what the main thread acts on: a wake-up is dear */
  pthread_mutex_unlock(&c->mu);
}

static void run_dds(int i) {
  int nb[64];
  const int k = neighbourhood(i, nb);
  char ix[16], peers[512] = "", name[64];
  snprintf(ix, sizeof ix, "%d", i + 1);
  size_t used = 0;
  uint32_t ids[64];
  for (int j = 0; j < k; j++) {
    ids[j] = (uint32_t)nb[j] + 1;
    used += (size_t)snprintf(peers + used, sizeof peers - used, "%s%d", j ? "," : "", nb[j] + 1);
  }
  if (with_coord)
    used += (size_t)snprintf(peers + used, sizeof peers - used, ",0"); /* the coordinator */
  setenv("VSM_DDS_INDEX", ix, 1);
  setenv("VSM_DDS_PEERS", peers, 1);
  snprintf(name, sizeof name, "vsm-ring-floor %d", i + 1);
  ddsn_t c = {.last = {0}, .mu = PTHREAD_MUTEX_INITIALIZER, .cv = PTHREAD_COND_INITIALIZER, .self = i, .k = k};
  if (vsm_bus_open(&c.bus, domain, name, 0, 0) != VSM_OK)
    die(i, vsm_bus_error(c.bus) ? vsm_bus_error(c.bus) : "cannot open the DDS domain");
  if (with_coord &&
      vsm_bus_join_run(c.bus, run_id, VSM_BIT(VSM_TOPIC_TICK), VSM_BIT(VSM_TOPIC_REPORT)) != VSM_OK)
    die(i, "cannot create the Tick and Report endpoints");
  if (vsm_bus_route_node(c.bus, run_id, (uint32_t)i + 1, ids, (size_t)k, VSM_BIT(VSM_TOPIC_STATE),
                         VSM_BIT(VSM_TOPIC_STATE)) != VSM_OK)
    die(i, "cannot create the State endpoints");
  const double end = now() + WAIT_S;
  for (;;) { /* wired: every neighbour's reader and writer matched */
    int r, w;
    int rr = 1, tw = 1;
    if (with_coord && (vsm_bus_matched(c.bus, VSM_TOPIC_REPORT, &rr, &tw) != VSM_OK ||
                       vsm_bus_matched(c.bus, VSM_TOPIC_TICK, &r, &tw) != VSM_OK))
      rr = tw = 0;
    if (vsm_bus_matched(c.bus, VSM_TOPIC_STATE, &r, &w) == VSM_OK && r >= k && w >= k && rr >= 1 && tw >= 1)
      break;
    if (now() > end)
      die(i, "timed out waiting for the neighbours' State endpoints to match");
    if (atomic_load(&sh->failed))
      _exit(1);
    nap_ms(2);
  }
  if (vsm_bus_listen(c.bus, VSM_TOPIC_STATE, on_data, &c) != VSM_OK ||
      (with_coord && vsm_bus_listen(c.bus, VSM_TOPIC_TICK, on_tick_data, &c) != VSM_OK))
    die(i, "cannot listen on State (and Tick)");
  atomic_fetch_add(&sh->ready, 1);
  wait_for(&sh->go, 1, i, "the start");
  pthread_mutex_lock(&c.mu);
  if (send_round(&c, 1) != VSM_OK)
    c.failed = 1;
  c.started = 1;
  advance_locked(&c); /* the neighbours' round 0 may all be in already */
  double stop = now() + WAIT_S;
  long seen = -1;
  while (!c.finished && !c.failed) {
    if (c.round != seen) { /* progress: the deadline is for a stall, not the run */
      seen = c.round;
      stop = now() + WAIT_S;
    }
    if (c.pending) {
      c.pending = 0;
      if (send_round(&c, 1) != VSM_OK)
        c.failed = 1;
      advance_locked(&c); /* what arrived meanwhile */
      continue;
    }
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    ts.tv_nsec += 200000000L;
    if (ts.tv_nsec >= 1000000000L) {
      ts.tv_sec++;
      ts.tv_nsec -= 1000000000L;
    }
    pthread_cond_timedwait(&c.cv, &c.mu, &ts);
    if (now() > stop || atomic_load(&sh->failed))
      break;
  }
  const int ok = c.finished;
  pthread_mutex_unlock(&c.mu);
  sh->cpu[i] = cpu_seconds(i);
  if (!ok) {
    char msg[160];
    snprintf(msg, sizeof msg, "%s at round %ld (%d + %d of %d States)",
             c.failed ? "a State out of step, or a DDS call failed" : "no progress for 60 s",
             c.round, c.count[c.round & 1], c.count[(c.round + 1) & 1], c.k);
    for (int j = 0; j < k; j++)
      fprintf(stderr, "  node %d: last from %d: %ld\n", i, nb[j] + 1, c.last[nb[j] + 1]);
    die(i, msg);
  }
  atomic_fetch_add(&sh->done, 1);
  wait_for(&sh->done, n_nodes, i, "the other processes to finish");
  vsm_bus_close(c.bus);
}

/* --coordinator: a process like vsmsync's coordinator as the lockstep sees it: it takes every
 * node's Reports and, once a block has all of them, writes one Tick (to every node). It does
 * not gate the nodes (vsmsync's window does; this measures the traffic). Unpinned. */
typedef struct {
  pthread_mutex_t mu;
  vsm_bus *bus;
  int have[8];
  long long next_tick;
  long dropped;
  int failed;
} coord_t;

static void on_report(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  coord_t *c = ctx;
  const vsm_Report *r = sample;
  if (!alive || r->step < 0)
    return;
  const long long b = r->step / BLOCK;
  if (++c->have[b % 8] == n_nodes) {
    c->have[b % 8] = 0;
    vsm_Tick t = {.run = run_id, .step = (b + 1) * BLOCK, .count = BLOCK, .reason = ""};
    if (vsm_bus_try_write(c->bus, VSM_TOPIC_TICK, &t) != VSM_OK)
      c->dropped++;
  }
}

static void on_report_data(void *arg) {
  coord_t *c = arg;
  pthread_mutex_lock(&c->mu);
  if (vsm_bus_take(c->bus, VSM_TOPIC_REPORT, on_report, c) < 0)
    c->failed = 1;
  pthread_mutex_unlock(&c->mu);
}

static void run_coordinator(void) {
  char peers[1024] = "";
  size_t used = 0;
  for (int j = 0; j < n_nodes; j++)
    used += (size_t)snprintf(peers + used, sizeof peers - used, "%s%d", j ? "," : "", j + 1);
  setenv("VSM_DDS_INDEX", "0", 1);
  setenv("VSM_DDS_PEERS", peers, 1);
  coord_t c = {.mu = PTHREAD_MUTEX_INITIALIZER};
  if (vsm_bus_open(&c.bus, domain, "vsm-ring-floor coordinator", 0, 0) != VSM_OK ||
      vsm_bus_join_run(c.bus, run_id, VSM_BIT(VSM_TOPIC_REPORT), VSM_BIT(VSM_TOPIC_TICK)) != VSM_OK)
    die(-1, "the coordinator cannot open its endpoints");
  const double end = now() + WAIT_S;
  for (;;) {
    int r, w, r2, w2;
    if (vsm_bus_matched(c.bus, VSM_TOPIC_REPORT, &r, &w) == VSM_OK && w >= n_nodes &&
        vsm_bus_matched(c.bus, VSM_TOPIC_TICK, &r2, &w2) == VSM_OK && r2 >= n_nodes)
      break;
    if (now() > end)
      die(-1, "the coordinator timed out waiting for every node's Report writer and Tick reader");
    if (atomic_load(&sh->failed))
      _exit(1);
    nap_ms(2);
  }
  if (vsm_bus_listen(c.bus, VSM_TOPIC_REPORT, on_report_data, &c) != VSM_OK)
    die(-1, "the coordinator cannot listen on Report");
  atomic_fetch_add(&sh->ready, 1);
  wait_for(&sh->done, n_nodes, -1, "the nodes to finish");
  vsm_bus_close(c.bus);
}

static int usage(const char *msg, const char *flag) {
  fprintf(stderr, "vsm-ring-floor: error: %s%s\nusage: vsm-ring-floor --nodes N [--hops H] [--rounds R] "
                  "[--transport udp|dds] [--domain D] [--coordinator]\n", flag ? flag : "", msg);
  return 2;
}

int main(int argc, char **argv) {
  for (int a = 1; a < argc; a++) {
    const char *f = argv[a], *v = a + 1 < argc ? argv[a + 1] : NULL;
    long *num = !strcmp(f, "--nodes") || !strcmp(f, "--hops") || !strcmp(f, "--rounds") || !strcmp(f, "--domain")
                    ? &(long){0}
                    : NULL;
    if (!strcmp(f, "--coordinator")) {
      with_coord = 1;
      continue;
    }
    if (!num && strcmp(f, "--transport"))
      return usage(" is not a flag of vsm-ring-floor", f);
    if (!v)
      return usage(" needs a value", f);
    a++;
    if (!num) {
      if (strcmp(v, "udp") && strcmp(v, "dds"))
        return usage(" must be udp or dds", f);
      transport_dds = !strcmp(v, "dds");
      continue;
    }
    char *e = NULL;
    errno = 0;
    *num = strtol(v, &e, 10);
    if (errno || e == v || *e)
      return usage(" needs an integer", f);
    if (!strcmp(f, "--nodes"))
      n_nodes = *num < 0 || *num > 100000 ? -1 : (int)*num;
    else if (!strcmp(f, "--hops"))
      hops = *num < 0 || *num > 100000 ? -1 : (int)*num;
    else if (!strcmp(f, "--rounds"))
      rounds = *num;
    else
      domain = *num < 0 || *num > 230 ? 999u : (unsigned)*num;
  }
  if (n_nodes < 3 || n_nodes > VSM_BUS_MAX_NODES)
    return usage(" must be in [3, 118] (and is required)", "--nodes");
  if (hops < 1 || 2 * hops >= n_nodes || hops > 16)
    return usage(" must be in [1, 16] with 2 H < N", "--hops");
  if (rounds < 1)
    return usage(" must be >= 1", "--rounds");
  if (domain > 230)
    return usage(" must be in [0, 230]", "--domain");
  if (with_coord && !transport_dds)
    return usage(" needs --transport dds", "--coordinator");
  sh = mmap(NULL, sizeof *sh, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (sh == MAP_FAILED) {
    fprintf(stderr, "vsm-ring-floor: error: out of memory\n");
    return 1;
  }
  memset(sh, 0, sizeof *sh);
  struct timespec seed;
  clock_gettime(CLOCK_REALTIME, &seed);
  run_id = (uint32_t)(seed.tv_nsec ^ getpid());
  place();
  pid_t pids[1025] = {0};
  const pid_t parent = getpid();
  const int n_proc = n_nodes + with_coord; /* the coordinator is the last (never pinned) */
  for (int i = 0; i < n_proc; i++) {
    pids[i] = fork();
    if (pids[i] == 0) {
      prctl(PR_SET_PDEATHSIG, SIGTERM); /* nothing outlives the benchmark */
      if (getppid() != parent)
        _exit(1);
      if (i == n_nodes) {
        run_coordinator();
      } else {
        pin(i);
        if (transport_dds)
          run_dds(i);
        else
          run_udp(i);
      }
      _exit(0);
    }
    if (pids[i] < 0) {
      atomic_store(&sh->failed, 1);
      break;
    }
  }
  const double t_launch = now(), end = t_launch + WAIT_S;
  while (atomic_load(&sh->ready) < n_proc && !atomic_load(&sh->failed) && now() < end)
    nap_ms(1);
  int rc = 0;
  if (atomic_load(&sh->ready) < n_proc) {
    fprintf(stderr, "vsm-ring-floor: error: %d of %d processes ready after %.0f s\n",
            atomic_load(&sh->ready), n_proc, now() - t_launch);
    atomic_store(&sh->failed, 1);
    rc = 1;
  } else {
    sh->t0 = now();
    atomic_store(&sh->go, 1);
  }
  for (int i = 0; i < n_proc && pids[i] > 0; i++) {
    int st = 0;
    if (waitpid(pids[i], &st, 0) < 0 || !WIFEXITED(st) || WEXITSTATUS(st) != 0)
      rc = 1;
  }
  if (rc == 0) {
    double last = sh->t0;
    for (int i = 0; i < n_nodes; i++)
      if (sh->t_done[i] > last)
        last = sh->t_done[i];
    double cpu = 0, sys = 0;
    for (int i = 0; i < n_nodes; i++) {
      cpu += sh->cpu[i];
      sys += sh->sys[i];
    }
    printf("transport %s nodes %d hops %d rounds %ld: start %.2f s, %.3f s, %.1f us per round, "
           "%.1f us CPU per process and round (%.1f system; start-up included)\n",
           transport_dds ? "dds" : "udp", n_nodes, hops, rounds, sh->t0 - t_launch, last - sh->t0,
           1e6 * (last - sh->t0) / (double)rounds, 1e6 * cpu / n_nodes / (double)rounds,
           1e6 * sys / n_nodes / (double)rounds);
  }
  return rc;
}
