/* security_probe: test helper for test_security.sh (DDS Security, docs/security.md).
 *
 *   security_probe listen --domain D --run HEX [--seconds S] [--until-data]
 *     A DDS participant that tries to read a run: RunInfo (topic vsm_run, partition "vsm"), and
 *     Status (vsm_status, partition "vsm.run.<HEX>") and State (vsm_state, the nodes'
 *     partitions "vsm.run.<HEX>.n*"). It uses
 *     CYCLONEDDS_URI when set (e.g. an identity's secure config), otherwise the compiled-in
 *     loopback config, like the vsmsync binaries. Prints one line per topic, "TOPIC N" (valid
 *     samples received in S seconds) or "TOPIC refused" (the reader could not be created: access
 *     control), and for each run seen "run HEX scenario NAME" on stderr. With --until-data it
 *     says "security_probe: have data" on stderr as soon as every topic it may read has given
 *     a sample (a secure discovery under a sanitizer can take seconds: a test waits for that
 *     line, not for a fixed window) and listens on; SIGINT or SIGTERM end the window early, and
 *     the counts are printed then.
 *
 *   security_probe capture --domain D --out FILE [--seconds S] [--ready FILE]
 *     Capture loopback traffic with an AF_PACKET socket on lo (needs root or CAP_NET_RAW) and
 *     append the payload of every UDP datagram sent to a port of DDS domain D's range
 *     [7400 + 250 D, 7400 + 250 D + 249] to FILE, for S seconds or until SIGINT/SIGTERM. Touches
 *     the --ready file once the socket is listening. Prints "captured N datagrams, B bytes".
 *
 * Exit status: 0 ok, 1 DDS or capture error, 2 usage error, 3 raw sockets not permitted. */
#define _DEFAULT_SOURCE /* SO_RCVBUFFORCE, AF_PACKET */
#include <arpa/inet.h>
#include <dds/dds.h>
#include <errno.h>
#include <linux/if_packet.h>
#include <net/ethernet.h>
#include <net/if.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "vsm.h"              /* generated from idl/vsm.idl */
#include "vsm_loopback_xml.h" /* generated from launch_scripts/cyclonedds-loopback.xml */

static volatile sig_atomic_t stop_flag;
static void on_signal(int sig) {
  (void)sig;
  stop_flag = 1;
}

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int usage(void) {
  fprintf(stderr, "usage: security_probe listen --domain D --run HEX [--seconds S] [--until-data]\n"
                  "       security_probe capture --domain D --out FILE [--seconds S] [--ready FILE]\n");
  return 2;
}

/* --- listen ------------------------------------------------------------------------------- */

enum { T_RUN, T_STATUS, T_STATE, T_COUNT };

static int listen_run(uint32_t domain, uint32_t run, double seconds, int until_data) {
  static const dds_topic_descriptor_t *const desc[T_COUNT] = {&vsm_RunInfo_desc, &vsm_Status_desc,
                                                              &vsm_State_desc};
  static const char *const name[T_COUNT] = {"vsm_run", "vsm_status", "vsm_state"};
  char runpart[32], nodeparts[32];
  snprintf(runpart, sizeof runpart, "vsm.run.%08x", (unsigned)run);
  snprintf(nodeparts, sizeof nodeparts, "vsm.run.%08x.n*", (unsigned)run); /* every node's */
  const char *part[T_COUNT] = {"vsm", runpart, nodeparts};
  const char *uri = getenv("CYCLONEDDS_URI");
  dds_entity_t dom = 0;
  if (!uri || !*uri) {
    dom = dds_create_domain(domain, vsm_loopback_xml);
    if (dom < 0) {
      fprintf(stderr, "security_probe: cannot create domain %u: %s\n", (unsigned)domain, dds_strretcode(dom));
      return 1;
    }
  }
  dds_entity_t pp = dds_create_participant(domain, NULL, NULL);
  if (pp < 0) {
    fprintf(stderr, "security_probe: cannot create participant: %s\n", dds_strretcode(pp));
    if (dom > 0)
      dds_delete(dom);
    return 1;
  }
  dds_entity_t rd[T_COUNT] = {0};
  long count[T_COUNT] = {0};
  for (int t = 0; t < T_COUNT; t++) {
    dds_entity_t tp = dds_create_topic(pp, desc[t], name[t], NULL, NULL);
    dds_qos_t *q = dds_create_qos();
    dds_qset_partition(q, 1, &part[t]);
    dds_entity_t sub = tp < 0 ? tp : dds_create_subscriber(pp, q, NULL);
    dds_delete_qos(q);
    q = dds_create_qos();
    if (t == T_RUN) { /* as vsm-inject/vsm-monitor: reliable, transient-local, keep-last 1 */
      dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
      dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
    } else { /* best effort: a probe can never hold the run back */
      dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
    }
    rd[t] = sub < 0 ? sub : dds_create_reader(sub, tp, q, NULL);
    dds_delete_qos(q);
    if (rd[t] < 0)
      fprintf(stderr, "security_probe: %s reader in partition %s: %s\n", name[t], part[t], dds_strretcode(rd[t]));
  }
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  const double deadline = now() + seconds;
  int said = 0;
  while (!stop_flag && now() < deadline) {
    for (int t = 0; t < T_COUNT; t++) {
      if (rd[t] <= 0)
        continue;
      void *buf[16] = {NULL};
      dds_sample_info_t info[16];
      int n = dds_take(rd[t], buf, info, 16, 16);
      for (int i = 0; i < n; i++) {
        if (!info[i].valid_data)
          continue;
        count[t]++;
        if (t == T_RUN) {
          const vsm_RunInfo *ri = buf[i];
          fprintf(stderr, "run %08x scenario %s\n", (unsigned)ri->run, ri->scenario ? ri->scenario : "");
        }
      }
      if (n > 0)
        dds_return_loan(rd[t], buf, n);
    }
    int missing = 0;
    for (int t = 0; t < T_COUNT; t++)
      missing += rd[t] > 0 && count[t] == 0;
    if (until_data && !missing && !said) { /* the test stops us once it has what it waits for */
      fprintf(stderr, "security_probe: have data\n");
      said = 1;
    }
    dds_sleepfor(DDS_MSECS(20));
  }
  for (int t = 0; t < T_COUNT; t++) {
    if (rd[t] < 0)
      printf("%s refused\n", name[t]);
    else
      printf("%s %ld\n", name[t], count[t]);
  }
  dds_delete(pp);
  if (dom > 0)
    dds_delete(dom);
  return 0;
}

/* --- capture ------------------------------------------------------------------------------ */

static int capture(uint32_t domain, const char *out, const char *ready, double seconds) {
  const unsigned lo = 7400 + 250 * domain, hi = lo + 249;
  int fd = socket(AF_PACKET, SOCK_RAW, htons(ETH_P_ALL));
  if (fd < 0) {
    fprintf(stderr, "security_probe: AF_PACKET socket: %s\n", strerror(errno));
    return errno == EPERM || errno == EACCES ? 3 : 1;
  }
  struct sockaddr_ll sll;
  memset(&sll, 0, sizeof sll);
  sll.sll_family = AF_PACKET;
  sll.sll_protocol = htons(ETH_P_ALL);
  sll.sll_ifindex = (int)if_nametoindex("lo");
  if (sll.sll_ifindex == 0 || bind(fd, (struct sockaddr *)&sll, sizeof sll) < 0) {
    fprintf(stderr, "security_probe: cannot bind to lo: %s\n", strerror(errno));
    close(fd);
    return 1;
  }
  /* a start-up's discovery burst while this process waits for a CPU (a sanitized build beside
   * other tests): each captured frame costs a few kB of buffer, so room for ~50 000 */
  int rcvbuf = 128 << 20;
  if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0)
    (void)setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  FILE *f = fopen(out, "wb");
  if (!f) {
    fprintf(stderr, "security_probe: %s: %s\n", out, strerror(errno));
    close(fd);
    return 1;
  }
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, NULL);
  sigaction(SIGTERM, &sa, NULL);
  if (ready) {
    FILE *r = fopen(ready, "w");
    if (r)
      fclose(r);
  }
  static unsigned char buf[1 << 16];
  long packets = 0, bytes = 0, drops = 0;
  const double deadline = now() + seconds;
  while (!stop_flag && now() < deadline) {
    struct pollfd pfd = {.fd = fd, .events = POLLIN};
    if (poll(&pfd, 1, 100) <= 0)
      continue;
    struct sockaddr_ll from;
    socklen_t fl = sizeof from;
    ssize_t n = recvfrom(fd, buf, sizeof buf, 0, (struct sockaddr *)&from, &fl);
    if (n < 0)
      continue;
    if (from.sll_pkttype == PACKET_OUTGOING) /* on lo every datagram is seen going out and in */
      continue;
    /* lo frames carry a 14-byte Ethernet header; IPv4 only (Cyclone uses IPv4 on lo here) */
    if (n < 14 + 20 || buf[12] != 0x08 || buf[13] != 0x00)
      continue;
    const unsigned char *ip = buf + 14;
    const size_t ihl = (size_t)(ip[0] & 0x0f) * 4;
    const unsigned frag_off = ((unsigned)ip[6] << 8 | ip[7]) & 0x1fff;
    if ((ip[0] >> 4) != 4 || ip[9] != 17 || frag_off != 0 || (size_t)n < 14 + ihl + 8)
      continue;
    const unsigned char *udp = ip + ihl;
    /* by destination: Cyclone sends from ephemeral ports, which may fall in any domain's range */
    const unsigned dport = (unsigned)udp[2] << 8 | udp[3];
    if (dport < lo || dport > hi)
      continue;
    const size_t len = (size_t)n - 14 - ihl - 8;
    if (fwrite(udp + 8, 1, len, f) != len)
      drops++;
    packets++;
    bytes += (long)len;
  }
  struct tpacket_stats st; /* frames the kernel dropped because the buffer was full */
  socklen_t sl = sizeof st;
  memset(&st, 0, sizeof st);
  (void)getsockopt(fd, SOL_PACKET, PACKET_STATISTICS, &st, &sl);
  close(fd);
  if (fclose(f) != 0 || drops) {
    fprintf(stderr, "security_probe: %s: write failed\n", out);
    return 1;
  }
  printf("captured %ld datagrams, %ld bytes (domain %u, ports %u..%u); the kernel dropped %u frames\n",
         packets, bytes, (unsigned)domain, lo, hi, st.tp_drops);
  return 0;
}

/* --- main --------------------------------------------------------------------------------- */

int main(int argc, char **argv) {
  if (argc < 2)
    return usage();
  const char *mode = argv[1], *out = NULL, *ready = NULL;
  long domain = -1;
  unsigned long run = 0;
  int have_run = 0;
  double seconds = 3.0;
  int until_data = 0;
  for (int i = 2; i < argc; i++) {
    const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
    char *end = NULL;
    if (strcmp(a, "--until-data") == 0) {
      until_data = 1;
      continue;
    }
    if (!v)
      return usage();
    if (strcmp(a, "--domain") == 0) {
      domain = strtol(v, &end, 10);
      if (*end || domain < 0 || domain > 229)
        return usage();
    } else if (strcmp(a, "--run") == 0) {
      run = strtoul(v, &end, 16);
      if (*end || run == 0 || run > 0xffffffffUL)
        return usage();
      have_run = 1;
    } else if (strcmp(a, "--seconds") == 0) {
      seconds = strtod(v, &end);
      if (*end || !(seconds > 0 && seconds <= 600))
        return usage();
    } else if (strcmp(a, "--out") == 0) {
      out = v;
    } else if (strcmp(a, "--ready") == 0) {
      ready = v;
    } else {
      return usage();
    }
    i++;
  }
  if (domain < 0)
    return usage();
  if (strcmp(mode, "listen") == 0 && have_run)
    return listen_run((uint32_t)domain, (uint32_t)run, seconds, until_data);
  if (strcmp(mode, "capture") == 0 && out)
    return capture((uint32_t)domain, out, ready, seconds);
  return usage();
}
