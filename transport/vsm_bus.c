/* vsm_bus: topics, QoS, waitset and the loopback configuration; see vsm_bus.h. All QoS lives
 * in this file. */
#include "vsm_bus.h"

#include <dds/dds.h>
#include <errno.h>
#include <fnmatch.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_cli.h"
#include "vsm_loopback_xml.h"
#include "vsm_ports.h"
#include "vsm_status.h"

#define MAX_TAKE 64

typedef struct {
  void (*fn)(void *arg);
  void *arg;
} listen_cb;

struct vsm_bus {
  dds_entity_t domain_ent, participant, ws;
  dds_entity_t pub0, sub0, pubr, subr, pubn, subn;
  dds_entity_t topic[VSM_TOPIC_COUNT];
  dds_entity_t reader[VSM_TOPIC_COUNT];
  dds_entity_t writer[VSM_TOPIC_COUNT];
  dds_entity_t rcond[VSM_TOPIC_COUNT];
  int last_rc;
  char err[256]; /* why vsm_bus_open failed, when it knows more than a status */
  listen_cb cb[VSM_TOPIC_COUNT];
  int layout_fallback; /* VSM_DDS_INDEX was taken: automatic index, full discovery */
  unsigned trace_depth; /* a trace writer's history per node (0: VSM_TRACE_DEPTH) */
  /* vsm_bus_watch_run: the builtin discovery readers (participants, writers, readers) */
  dds_entity_t bt_part, bt_ep[2], bt_cond[2];
  unsigned dropped; /* handshake writers deleted by vsm_bus_drop_writer, made again on a write */
  unsigned dropped_readers; /* handshake readers deleted by vsm_bus_drop_reader */
  uint32_t watch_run;
  unsigned watch_topics;
  uint32_t *watch_ids;
  size_t n_watch;
};

/* The sample a vsm_bus_take callback is being given, for vsm_bus_sample_origin (per thread:
 * listeners take in Cyclone's threads). */
static _Thread_local struct {
  dds_entity_t reader;
  dds_instance_handle_t writer;
} taking;

static const dds_topic_descriptor_t *const descs[VSM_TOPIC_COUNT] = {
    &vsm_Join_desc,   &vsm_Config_desc,  &vsm_Tick_desc,  &vsm_State_desc, &vsm_Stage_desc,
    &vsm_Report_desc, &vsm_RunInfo_desc, &vsm_Request_desc, &vsm_Reply_desc, &vsm_Status_desc,
    &vsm_Network_desc, &vsm_Trace_desc, &vsm_Bundle_desc};
static const char *const names[VSM_TOPIC_COUNT] = {
    "vsm_join",   "vsm_config", "vsm_tick",    "vsm_state", "vsm_stage",
    "vsm_report", "vsm_run",    "vsm_request", "vsm_reply", "vsm_status", "vsm_network", "vsm_trace",
    "vsm_bundle"};

static int is_handshake(int t) {
  return t == VSM_TOPIC_JOIN || t == VSM_TOPIC_CONFIG || t == VSM_TOPIC_RUN ||
         t == VSM_TOPIC_REQUEST || t == VSM_TOPIC_REPLY || t == VSM_TOPIC_NETWORK;
}

/* Status: best effort, keep-last 1, so a slow or stopped monitor cannot hold the run back. */
/* Trace: reliable and transient-local with the last `depth` rows per node (a reader:
 * VSM_TRACE_DEPTH; the writer: vsm_trace_depth of its run), so a late observer gets the recent
 * history; max_blocking_time 0 and vsm_bus_try_write, so a slow or stopped observer costs it
 * samples, never the coordinator time. */
static dds_qos_t *qos_trace(unsigned depth) {
  dds_qos_t *q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, 0);
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, (int32_t)depth);
  /* Cyclone keeps a transient-local writer's history for late readers per the durability
   * service's history (default: keep-last 1), not the writer's own */
  dds_qset_durability_service(q, 0, DDS_HISTORY_KEEP_LAST, (int32_t)depth, DDS_LENGTH_UNLIMITED,
                              DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  return q;
}

unsigned vsm_trace_depth(size_t n) {
  size_t d = n ? VSM_TRACE_ROWS / n : VSM_TRACE_DEPTH;
  if (d < VSM_TRACE_MIN_DEPTH)
    d = VSM_TRACE_MIN_DEPTH;
  return d > VSM_TRACE_DEPTH ? VSM_TRACE_DEPTH : (unsigned)d;
}

void vsm_bus_set_trace_depth(vsm_bus *bus, unsigned depth) {
  bus->trace_depth = depth;
}

static dds_qos_t *qos_status(void) {
  dds_qos_t *q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  return q;
}


/* Handshake topics: reliable and transient-local with one sample per instance, so a node that
 * starts before the coordinator (or after) still sees the other side's latest word. */
static dds_qos_t *qos_handshake(void) {
  dds_qos_t *q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  return q;
}

/* A handshake endpoint's QoS (the RunInfo reader's if run_reader). Two coordinators may claim
 * one run id, and so write the same RunInfo, Config and Network instances: a writer that goes
 * away unregisters its instances instead of disposing them (which would end the other
 * coordinator's too; with no writer left they are not alive either way), and a RunInfo reader
 * keeps more than the last sample per id. */
static dds_qos_t *qos_handshake_endpoint(int run_reader) {
  dds_qos_t *q = qos_handshake();
  dds_qset_writer_data_lifecycle(q, false);
  if (run_reader)
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 16);
  return q;
}

/* Lockstep topics: reliable keep-all, volatile. A lost or overwritten sample would stall or
 * corrupt the clock; keep-all makes the writer wait (up to max_blocking_time) instead. */
static dds_qos_t *qos_lockstep(void) {
  dds_qos_t *q = dds_create_qos();
  /* max_blocking_time 0: a write that would block (a full history, or the writer
   * retransmitting) fails at once instead; vsm_bus_write then retries for up to 5 s, and
   * vsm_bus_try_write (Cyclone's receive thread, which must never block: it processes the
   * very acknowledgements the write would wait for) hands the write to the main thread */
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, 0);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
  return q;
}

static int fail(vsm_bus *bus, int rc) {
  bus->last_rc = rc;
  return VSM_EDDS;
}

/* vsm_bus_ignore_local: this process's readers take nothing its own writers write. */
static int ignore_local;

void vsm_bus_ignore_local(void) { ignore_local = 1; }

static unsigned writer_limit_kb; /* vsm_bus_writer_limit: 0 = Cyclone's */
void vsm_bus_writer_limit(unsigned kb) { writer_limit_kb = kb; }
static unsigned rbuf_chunk_kb, rbuf_kb; /* vsm_bus_receive_buffers: 0 = the shipped file's */
void vsm_bus_receive_buffers(unsigned chunk_kb, unsigned buffer_kb) {
  rbuf_chunk_kb = chunk_kb;
  rbuf_kb = buffer_kb;
}

/* endpoints() with the QoS as it is given */
static int endpoints_q(vsm_bus *bus, int t, dds_entity_t sub, dds_entity_t pub, const dds_qos_t *q,
                       int read, int write) {
  if (read) {
    bus->reader[t] = dds_create_reader(sub, bus->topic[t], q, NULL);
    if (bus->reader[t] < 0)
      return fail(bus, bus->reader[t]);
    bus->rcond[t] = dds_create_readcondition(bus->reader[t], DDS_ANY_STATE);
    if (bus->rcond[t] < 0)
      return fail(bus, bus->rcond[t]);
    int rc = dds_waitset_attach(bus->ws, bus->rcond[t], t + 1);
    if (rc < 0)
      return fail(bus, rc);
  }
  if (write) {
    bus->writer[t] = dds_create_writer(pub, bus->topic[t], q, NULL);
    if (bus->writer[t] < 0)
      return fail(bus, bus->writer[t]);
  }
  return VSM_OK;
}

/* A reader (with its read condition on the waitset) and/or a writer of topic t, in the
 * given subscriber/publisher. The one way every endpoint of this module is made. */
static int endpoints(vsm_bus *bus, int t, dds_entity_t sub, dds_entity_t pub, const dds_qos_t *q0,
                     int read, int write) {
  dds_qos_t *own = NULL; /* vsm_bus_ignore_local: the same QoS, and nothing of our own */
  if (ignore_local) {
    own = dds_create_qos();
    dds_copy_qos(own, q0);
    dds_qset_ignorelocal(own, DDS_IGNORELOCAL_PARTICIPANT);
  }
  const dds_qos_t *q = own ? own : q0;
  const int rc = endpoints_q(bus, t, sub, pub, q, read, write);
  dds_delete_qos(own);
  return rc;
}

/* A publisher (pub != NULL) and/or subscriber (sub != NULL) on the n partitions. */
static int partitioned(vsm_bus *bus, uint32_t n, const char **parts, dds_entity_t *pub,
                       dds_entity_t *sub) {
  dds_qos_t *pq = dds_create_qos();
  dds_qset_partition(pq, n, parts);
  if (pub)
    *pub = dds_create_publisher(bus->participant, pq, NULL);
  if (sub)
    *sub = dds_create_subscriber(bus->participant, pq, NULL);
  dds_delete_qos(pq);
  if (pub && *pub < 0)
    return fail(bus, *pub);
  if (sub && *sub < 0)
    return fail(bus, *sub);
  return VSM_OK;
}


static int parse_index(const char *s, const char **end, long *v) {
  char *e;
  if (*s < '0' || *s > '9')
    return -1;
  *v = strtol(s, &e, 10);
  *end = e;
  return *v <= VSM_BUS_MAX_INDEX ? 0 : -1;
}

/* xml with the first `from` replaced by `to` (xml is freed), NULL when memory is short or
 * `from` is missing. */
static char *replace_once(char *xml, const char *from, const char *to) {
  char *at = strstr(xml, from);
  const size_t cap = at ? strlen(xml) - strlen(from) + strlen(to) + 1 : 0;
  char *out = at ? malloc(cap) : NULL;
  if (out)
    snprintf(out, cap, "%.*s%s%s", (int)(at - xml), xml, to, at + strlen(from));
  free(xml);
  return out;
}

/* xml with text inserted before the first marker (xml is freed), or xml itself when the marker
 * is missing or memory is short. */
static char *insert_before(char *xml, const char *marker, const char *text) {
  char *at = xml ? strstr(xml, marker) : NULL;
  const size_t cap = at ? strlen(xml) + strlen(text) + 1 : 0;
  char *out = at ? malloc(cap) : NULL;
  if (!out)
    return xml;
  snprintf(out, cap, "%.*s%s%s", (int)(at - xml), xml, text, at);
  free(xml);
  return out;
}

/* VSM_DDS_HEARTBEAT_MS=V: the writers' heartbeat interval V ms instead of Cyclone's 100 ms
 * (HeartbeatInterval, min V/10, minsched V/4), an option for long runs of many nodes: fewer
 * heartbeats and acknowledgements, each one a wake-up, but a slower start-up (docs/protocol.md
 * section 9, bench/README.md). 0: not set; -1 with err set: a bad value. */
static long heartbeat_ms(char *err, size_t errlen) {
  const char *v = getenv("VSM_DDS_HEARTBEAT_MS");
  if (!v || !*v)
    return 0;
  char *end = NULL;
  errno = 0;
  const long ms = strtol(v, &end, 10);
  if (errno || end == v || *end || ms < 20 || ms > 10000) {
    snprintf(err, errlen, "VSM_DDS_HEARTBEAT_MS must be an integer number of ms in [20, 10000] (got '%s')", v);
    return -1;
  }
  return ms;
}


static char *with_heartbeat(char *xml, long ms) {
  char text[192];
  if (ms <= 0)
    return xml;
  snprintf(text, sizeof text,
           "<HeartbeatInterval min=\"%ldms\" minsched=\"%ldms\" max=\"8s\">%ldms</HeartbeatInterval>",
           ms / 10, ms / 4, ms);
  return insert_before(xml, "</Internal>", text);
}

/* vsm_bus_writer_limit's WhcHighInit in the shipped configuration's Watermarks. */
static char *with_writer_limit(char *xml) {
  if (!xml || !writer_limit_kb)
    return xml;
  char text[64];
  snprintf(text, sizeof text, "<WhcHighInit>%ukB</WhcHighInit>", writer_limit_kb);
  return insert_before(xml, "</Watermarks>", text);
}

/* vsm_bus_receive_buffers' sizes in place of the shipped configuration's ReceiveBufferSize (xml
 * unchanged when not set, or when the file has no such element to replace). */
#define RBUF_TEXT "<ReceiveBufferSize>256kB</ReceiveBufferSize>"
static char *with_receive_buffers(char *xml) {
  if (!xml || !rbuf_kb || !strstr(xml, RBUF_TEXT))
    return xml;
  char text[128];
  snprintf(text, sizeof text,
           "<ReceiveBufferSize>%ukB</ReceiveBufferSize><ReceiveBufferChunkSize>%ukB</ReceiveBufferChunkSize>",
           rbuf_kb, rbuf_chunk_kb);
  return replace_once(xml, RBUF_TEXT, text);
}

/* The shipped configuration's participant lease, 1.5 s, scaled by $VSM_TIMEOUT_SCALE like every
 * other default deadline: a machine too loaded for the plain deadlines (a sanitized build, 151
 * processes on two cores) also renews leases late, and a starved process must not look dead. */
#define LEASE_TEXT "<LeaseDuration>1.5s</LeaseDuration>"

double vsm_bus_lease_s(void) {
  double scale = 1.0;
  char err[160];
  if (vsm_cli_env_scale(&scale, err, sizeof err) != 0)
    scale = 1.0; /* refused as a usage error by every main before DDS starts */
  return VSM_BUS_LEASE_S * scale;
}

static char *with_lease(char *xml) {
  const double lease = vsm_bus_lease_s();
  if (!xml || lease == VSM_BUS_LEASE_S || !strstr(xml, LEASE_TEXT))
    return xml;
  char text[96];
  snprintf(text, sizeof text, "<LeaseDuration>%.0fms</LeaseDuration>", 1000.0 * lease);
  return replace_once(xml, LEASE_TEXT, text);
}

/* VSM_DDS_TRACE=FILE (a diagnostic): Cyclone's own trace of discovery and traffic, at
 * verbosity "fine", to FILE (Cyclone expands ${CYCLONEDDS_PID} in it). */
static char *with_trace(char *xml) {
  const char *f = getenv("VSM_DDS_TRACE");
  if (!xml || !f || !*f)
    return xml;
  const size_t cap = strlen(f) + 96;
  char *text = malloc(cap);
  if (!text)
    return xml;
  snprintf(text, cap, "<Tracing><Verbosity>fine</Verbosity><OutputFile>%s</OutputFile></Tracing>", f);
  xml = insert_before(xml, "</Domain>", text);
  free(text);
  return xml;
}

/* An IPv4 address in dotted-quad form, the only form VSM_DDS_ADDRESS and VSM_DDS_PEERS take
 * (it names an interface, so no host names). len: its length in s. */
static int is_ipv4(const char *s, size_t len) {
  int parts = 0;
  size_t k = 0;
  while (k < len) {
    size_t d = 0;
    long v = 0;
    while (k < len && s[k] >= '0' && s[k] <= '9' && d < 4)
      v = 10 * v + (s[k++] - '0'), d++;
    if (d == 0 || d > 3 || v > 255)
      return 0;
    parts++;
    if (k == len)
      break;
    if (s[k++] != '.' || k == len)
      return 0;
  }
  return parts == 4;
}

/* What every use of the shipped configuration adds to it, layout or not: the heartbeat
 * interval (hb ms, 0: Cyclone's), this process's writer limit and receive buffers, the scaled
 * lease, the trace. */
static char *with_settings(char *xml, long hb) {
  return with_trace(with_lease(with_receive_buffers(with_writer_limit(with_heartbeat(xml, hb)))));
}

/* The compiled-in loopback configuration, with the launcher's discovery layout if it gave
 * one (VSM_DDS_INDEX, VSM_DDS_PEERS, VSM_DDS_ADDRESS: see vsm_bus.h; *layout says whether),
 * and the heartbeat interval if set. NULL with err set on a bad layout or interval. */
static char *loopback_config(uint32_t domain, int auto_index, int *layout, char *err, size_t errlen) {
  const char *ix = getenv("VSM_DDS_INDEX"), *peers = getenv("VSM_DDS_PEERS");
  const char *addr = getenv("VSM_DDS_ADDRESS");
  const int have_ix = ix && *ix, have_peers = peers && *peers, have_addr = addr && *addr;
  *layout = have_ix || have_peers || have_addr;
  const long hb = heartbeat_ms(err, errlen);
  if (hb < 0)
    return NULL;
  if (!*layout)
    return with_settings(strdup(vsm_loopback_xml), hb);
  long index = -1; /* -1: "none", no index (ports the kernel picks): it reaches its peers, and
                      they answer the discovery it sends them (the relay's second half) */
  const char *end;
  if (!have_ix || (strcmp(ix, "none") != 0 && (parse_index(ix, &end, &index) != 0 || *end))) {
    snprintf(err, errlen, "VSM_DDS_INDEX must be a participant index in [0, %d] or none (got '%s')",
             VSM_BUS_MAX_INDEX, have_ix ? ix : "");
    return NULL;
  }
  if (have_addr && !is_ipv4(addr, strlen(addr))) {
    snprintf(err, errlen, "VSM_DDS_ADDRESS must be this host's IPv4 address, e.g. 10.0.0.1 (got '%s')",
             addr);
    return NULL;
  }
  const char *self = have_addr ? addr : "127.0.0.1"; /* where "I" and "*" are */
  static const char auto_ix[] = "<ParticipantIndex>auto</ParticipantIndex>";
  static const char any_peer[] = "<Peer address=\"127.0.0.1\"/>";
  static const char lo_if[] = "<NetworkInterface name=\"lo\"/>";
  const char *a = strstr(vsm_loopback_xml, auto_ix), *b = strstr(vsm_loopback_xml, any_peer);
  if (!a || !b || b < a || !strstr(vsm_loopback_xml, lo_if)) {
    snprintf(err, errlen, "internal error: the compiled-in DDS configuration has no %s, %s or %s",
             auto_ix, any_peer, lo_if);
    return NULL;
  }
  /* the peers: "I" (index I on this host), "*" (every index on this host), "A" (every index on
   * host A), "A:I" (index I on host A), comma-separated */
  const size_t plen = have_peers ? strlen(peers) : 0;
  const size_t cap = strlen(vsm_loopback_xml) + 64 + 64 * (plen + 1);
  char *xml = malloc(cap);
  if (!xml) {
    snprintf(err, errlen, "out of memory");
    return NULL;
  }
  size_t used = (size_t)(a - vsm_loopback_xml);
  memcpy(xml, vsm_loopback_xml, used);
  if (auto_index) /* the fallback: any free index, the same few peers */
    used += (size_t)snprintf(xml + used, cap - used, "%s", auto_ix);
  else if (index < 0)
    used += (size_t)snprintf(xml + used, cap - used, "<ParticipantIndex>none</ParticipantIndex>");
  else
    used += (size_t)snprintf(xml + used, cap - used, "<ParticipantIndex>%ld</ParticipantIndex>", index);
  const char *mid = a + strlen(auto_ix);
  memcpy(xml + used, mid, (size_t)(b - mid));
  used += (size_t)(b - mid);
  for (const char *pos = have_peers ? peers : ""; *pos;) {
    const size_t len = strcspn(pos, ",");
    const char *colon = memchr(pos, ':', len);
    const size_t alen = colon ? (size_t)(colon - pos) : len;
    long v = -1;
    int ok = len > 0;
    if (ok && len == 1 && pos[0] == '*') {
      v = -2; /* every index on this host */
    } else if (ok && strspn(pos, "0123456789") == len) {
      ok = parse_index(pos, &end, &v) == 0;
    } else if (ok) { /* A or A:I */
      ok = is_ipv4(pos, alen) && have_addr;
      if (ok && colon)
        ok = parse_index(colon + 1, &end, &v) == 0 && end == pos + len;
    }
    if (!ok) {
      free(xml);
      snprintf(err, errlen,
               "VSM_DDS_PEERS must be a comma-separated list of I, *, A or A:I (I a participant "
               "index in [0, %d], A an IPv4 address, only with VSM_DDS_ADDRESS) (got '%s')",
               VSM_BUS_MAX_INDEX, peers);
      return NULL;
    }
    const char *host = self;
    int hlen = (int)strlen(self);
    if (len > 1 && strspn(pos, "0123456789") != len)
      host = pos, hlen = (int)alen;
    if (v == -2 || (v == -1 && !colon))
      used += (size_t)snprintf(xml + used, cap - used, "<Peer address=\"%.*s\"/>", hlen, host);
    else
      used += (size_t)snprintf(xml + used, cap - used, "<Peer address=\"%.*s:%ld\"/>", hlen, host,
                               vsm_ports_discovery(domain, v));
    pos += len;
    if (*pos)
      pos++;
  }
  snprintf(xml + used, cap - used, "%s", b + strlen(any_peer));
  if (have_addr) { /* the interface that faces the other hosts, by its address */
    char ifx[64];
    snprintf(ifx, sizeof ifx, "<NetworkInterface address=\"%s\"/>", addr);
    xml = replace_once(xml, lo_if, ifx);
    if (!xml) {
      snprintf(err, errlen, "out of memory");
      return NULL;
    }
  }
  return with_settings(xml, hb);
}

/* The heartbeat interval and, with the compiled-in configuration (the only one that reads
 * them), the discovery layout: the same parse as vsm_bus_open's, so a bad value is a usage
 * error (exit 2) before anything starts instead of a failed open (exit 1) later. */
int vsm_bus_bridged(void) {
  const char *b = getenv("VSM_DDS_BRIDGE"), *uri = getenv("CYCLONEDDS_URI");
  return b && !strcmp(b, "1") && !(uri && *uri);
}

int vsm_bus_check_env(char *err, size_t errlen) {
  if (heartbeat_ms(err, errlen) < 0)
    return -1;
  const char *br = getenv("VSM_DDS_BRIDGE");
  if (br && *br && strcmp(br, "0") && strcmp(br, "1")) {
    snprintf(err, errlen, "VSM_DDS_BRIDGE must be 0 or 1 (got '%s')", br);
    return -1;
  }
  const char *uri = getenv("CYCLONEDDS_URI");
  if (uri && *uri)
    return 0;
  int layout = 0;
  char *xml = loopback_config(0, 0, &layout, err, errlen);
  if (!xml)
    return -1;
  free(xml);
  return 0;
}

char *vsm_bus_config_xml(uint32_t domain, char *err, size_t errlen) {
  int layout = 0;
  err[0] = 0;
  return loopback_config(domain, 0, &layout, err, errlen);
}

int vsm_bus_open(vsm_bus **out, uint32_t domain, const char *name, unsigned read_mask,
                 unsigned write_mask) {
  vsm_bus *bus = calloc(1, sizeof *bus);
  if (!bus)
    return VSM_ENOMEM;
  *out = bus;
  dds_qos_t *pq = dds_create_qos(); /* the participant's: its name */
  if (name && *name)
    dds_qset_entity_name(pq, name);
  const char *uri = getenv("CYCLONEDDS_URI");
  if (!uri || !*uri) {
    int layout = 0;
    char *xml = loopback_config(domain, 0, &layout, bus->err, sizeof bus->err);
    if (!xml) {
      dds_delete_qos(pq);
      return VSM_EINVAL;
    }
    bus->domain_ent = dds_create_domain(domain, xml);
    if (bus->domain_ent >= 0)
      bus->participant = dds_create_participant(domain, pq, NULL);
    if ((bus->domain_ent < 0 || bus->participant < 0) && layout) {
      /* the launcher's index was taken (another run on this domain got there first, or on a
       * domain above 100 some process's ephemeral port): take any free index and keep the
       * same peers; they answer the discovery we send them, so the run still forms */
      if (bus->domain_ent >= 0)
        dds_delete(bus->domain_ent);
      bus->participant = 0;
      bus->layout_fallback = 1;
      char *fb = loopback_config(domain, 1, &layout, bus->err, sizeof bus->err);
      bus->domain_ent = fb ? dds_create_domain(domain, fb) : DDS_RETCODE_ERROR;
      free(fb);
    }
    free(xml);
    if (bus->domain_ent < 0) {
      dds_delete_qos(pq);
      long lo, hi;
      const int eph = vsm_ports_ephemeral_overlap(domain, VSM_BUS_MAX_INDEX + 1, &lo, &hi);
      int k = snprintf(bus->err, sizeof bus->err, "cannot create DDS domain %u: %s", (unsigned)domain,
                       dds_strretcode(bus->domain_ent));
      if (eph && k > 0 && (size_t)k < sizeof bus->err)
        snprintf(bus->err + k, sizeof bus->err - (size_t)k,
                 " (no free participant index? this domain's ports lie in the machine's ephemeral "
                 "port range %ld-%ld, where other processes' sockets take them at random; "
                 "domains 0-%ld do not)",
                 lo, hi, vsm_ports_highest_below(VSM_BUS_MAX_INDEX + 1, lo));
      return fail(bus, bus->domain_ent);
    }
  }
  if (bus->participant <= 0)
    bus->participant = dds_create_participant(domain, pq, NULL);
  dds_delete_qos(pq);
  if (bus->participant < 0)
    return fail(bus, bus->participant);
  bus->ws = dds_create_waitset(bus->participant);
  if (bus->ws < 0)
    return fail(bus, bus->ws);
  int rc;
  for (int t = 0; t < VSM_TOPIC_COUNT; t++) {
    bus->topic[t] = dds_create_topic(bus->participant, descs[t], names[t], NULL, NULL);
    if (bus->topic[t] < 0)
      return fail(bus, bus->topic[t]);
  }
  const char *part0[] = {"vsm"};
  if ((rc = partitioned(bus, 1, part0, &bus->pub0, &bus->sub0)) != VSM_OK)
    return rc;
  dds_qos_t *q = qos_handshake_endpoint(0), *qr = qos_handshake_endpoint(1);
  for (int t = 0; t < VSM_TOPIC_COUNT && rc == VSM_OK; t++)
    if (is_handshake(t))
      rc = endpoints(bus, t, bus->sub0, bus->pub0, t == VSM_TOPIC_RUN ? qr : q,
                     (read_mask & VSM_BIT(t)) != 0, (write_mask & VSM_BIT(t)) != 0);
  dds_delete_qos(q);
  dds_delete_qos(qr);
  return rc;
}

int vsm_bus_join_run(vsm_bus *bus, uint32_t run, unsigned read_mask, unsigned write_mask) {
  char part[32];
  snprintf(part, sizeof part, "vsm.run.%08x", (unsigned)run);
  const char *parts[] = {part};
  int rc = partitioned(bus, 1, parts, &bus->pubr, &bus->subr);
  if (rc != VSM_OK)
    return rc;
  dds_qos_t *ql = qos_lockstep(), *qs = qos_status(), *qt = qos_trace(VSM_TRACE_DEPTH);
  dds_qos_t *qtw = qos_trace(bus->trace_depth ? bus->trace_depth : VSM_TRACE_DEPTH);
  for (int t = 0; t < VSM_TOPIC_COUNT && rc == VSM_OK; t++) {
    if (is_handshake(t))
      continue;
    int rd = (read_mask & VSM_BIT(t)) != 0, wr = (write_mask & VSM_BIT(t)) != 0;
    if (t == VSM_TOPIC_TRACE) { /* the reader's and the writer's depths differ */
      rc = endpoints(bus, t, bus->subr, bus->pubr, qt, rd, 0);
      if (rc == VSM_OK)
        rc = endpoints(bus, t, bus->subr, bus->pubr, qtw, 0, wr);
    } else {
      rc = endpoints(bus, t, bus->subr, bus->pubr, t == VSM_TOPIC_STATUS ? qs : ql, rd, wr);
    }
  }
  dds_delete_qos(ql);
  dds_delete_qos(qs);
  dds_delete_qos(qt);
  dds_delete_qos(qtw);
  return rc;
}

int vsm_bus_route_node(vsm_bus *bus, uint32_t run, uint32_t self, const uint32_t *nbs, size_t k,
                       unsigned read_mask, unsigned write_mask) {
  char own[48];
  snprintf(own, sizeof own, "vsm.run.%08x.n%u", (unsigned)run, (unsigned)self);
  const char *own_parts[] = {own};
  int rc = partitioned(bus, 1, own_parts, &bus->pubn, NULL);
  if (rc == VSM_OK && k > 0) {
    char (*names)[48] = calloc(k, sizeof *names);
    const char **parts = calloc(k, sizeof *parts);
    if (!names || !parts) {
      rc = VSM_ENOMEM;
    } else {
      for (size_t j = 0; j < k; j++) {
        snprintf(names[j], sizeof names[j], "vsm.run.%08x.n%u", (unsigned)run, (unsigned)nbs[j]);
        parts[j] = names[j];
      }
      rc = partitioned(bus, (uint32_t)k, parts, NULL, &bus->subn);
    }
    free(names);
    free(parts);
  }
  if (rc != VSM_OK)
    return rc;
  dds_qos_t *q = qos_lockstep();
  static const int routed[] = {VSM_TOPIC_STATE, VSM_TOPIC_STAGE, VSM_TOPIC_BUNDLE};
  for (size_t r = 0; r < sizeof routed / sizeof routed[0] && rc == VSM_OK; r++) {
    const int t = routed[r];
    rc = endpoints(bus, t, bus->subn, bus->pubn, q, k > 0 && (read_mask & VSM_BIT(t)),
                   (write_mask & VSM_BIT(t)) != 0);
  }
  dds_delete_qos(q);
  return rc;
}

/* The handshake topics whose endpoints go once they have served (Config and Network; and the
 * relay's Join reader, in a run it does not bridge). */
static int droppable(vsm_topic t) {
  return t == VSM_TOPIC_CONFIG || t == VSM_TOPIC_NETWORK || t == VSM_TOPIC_JOIN;
}

int vsm_bus_defer_writer(vsm_bus *bus, vsm_topic t) {
  if (!droppable(t) || bus->writer[t] > 0)
    return VSM_EINVAL;
  bus->dropped |= VSM_BIT(t);
  return VSM_OK;
}

/* Cyclone's serdata references (libddsc exports them; its header needs GNU C, we are C11) */
struct ddsi_serdata *ddsi_serdata_ref(const struct ddsi_serdata *serdata_const);
void ddsi_serdata_unref(struct ddsi_serdata *serdata);
bool ddsi_serdata_to_sample(const struct ddsi_serdata *d, void *sample, void **bufptr, void *buflim);

/* Take every available sample of t as it came, MAX_TAKE at a time, calling each(bus, t, sd,
 * info, arg) for every one; each ends or keeps the reference it is given and returns VSM_OK or
 * a status that ends the take. The number taken, or a negative status. */
typedef int (*cdr_fn)(vsm_bus *bus, vsm_topic t, struct ddsi_serdata *sd,
                      const dds_sample_info_t *info, void *arg);
static int take_cdr(vsm_bus *bus, vsm_topic t, cdr_fn each, void *arg) {
  int total = 0;
  for (;;) {
    struct ddsi_serdata *buf[MAX_TAKE] = {NULL};
    dds_sample_info_t info[MAX_TAKE];
    const int n = dds_takecdr(bus->reader[t], buf, MAX_TAKE, info, DDS_ANY_STATE);
    if (n < 0)
      return fail(bus, n);
    int rc = VSM_OK;
    for (int i = 0; i < n; i++) {
      if (rc == VSM_OK)
        rc = each(bus, t, buf[i], &info[i], arg);
      else
        ddsi_serdata_unref(buf[i]);
    }
    if (rc != VSM_OK)
      return rc;
    total += n;
    if (n < MAX_TAKE)
      return total;
  }
}

typedef struct {
  void (*fn)(void *ctx, struct ddsi_serdata *sd);
  void *ctx;
} raw_user;

static int take_raw_one(vsm_bus *bus, vsm_topic t, struct ddsi_serdata *sd,
                        const dds_sample_info_t *info, void *arg) {
  (void)bus;
  (void)t;
  const raw_user *u = arg;
  if (info->valid_data)
    u->fn(u->ctx, sd); /* its reference now */
  else
    ddsi_serdata_unref(sd);
  return VSM_OK;
}

int vsm_bus_take_raw(vsm_bus *bus, vsm_topic t, void (*fn)(void *ctx, struct ddsi_serdata *sd),
                     void *ctx) {
  if (!bus->reader[t])
    return VSM_EINVAL;
  raw_user u = {fn, ctx};
  return take_cdr(bus, t, take_raw_one, &u);
}

static int try_raw(vsm_bus *bus, vsm_topic t, const void *sd);
static int retry(vsm_bus *bus, vsm_topic t, const void *arg,
                 int (*try_fn)(vsm_bus *, vsm_topic, const void *));

int vsm_bus_try_write_raw(vsm_bus *bus, vsm_topic t, struct ddsi_serdata *sd) {
  return try_raw(bus, t, sd);
}

int vsm_bus_write_raw(vsm_bus *bus, vsm_topic t, struct ddsi_serdata *sd) {
  return retry(bus, t, sd, try_raw);
}

void vsm_bus_raw_unref(struct ddsi_serdata *sd) { ddsi_serdata_unref(sd); }
struct ddsi_serdata *vsm_bus_raw_ref(struct ddsi_serdata *sd) { return ddsi_serdata_ref(sd); }

typedef struct {
  vsm_bus_raw_fn fn;
  void *ctx;
} both_user;

static int take_both_one(vsm_bus *bus, vsm_topic t, struct ddsi_serdata *sd,
                         const dds_sample_info_t *info, void *arg) {
  const both_user *u = arg;
  const dds_topic_descriptor_t *desc = descs[t];
  void *sample = dds_alloc(desc->m_size);
  int rc = VSM_OK;
  /* a sample without data (an instance's end) has only its key: the instance's. Once its last
   * sample was taken and its writer unregistered it (a node's Join after its goodbye), the
   * take of that end has freed the instance and its key with it: an end nobody can name, and
   * one that says nothing new, passed over (a writer lost without unregistering leaves the
   * instance, and its key, to its end) */
  if (sample && !info->valid_data &&
      dds_instance_get_key(bus->reader[t], info->instance_handle, sample) < 0) {
    dds_sample_free(sample, desc, DDS_FREE_ALL);
    ddsi_serdata_unref(sd);
    return VSM_OK;
  }
  if (!sample || (info->valid_data && !ddsi_serdata_to_sample(sd, sample, NULL, NULL)))
    rc = VSM_EINVAL;
  if (rc == VSM_OK && info->valid_data)
    u->fn(u->ctx, sd, sample, 1);
  if (rc == VSM_OK && info->instance_state != DDS_IST_ALIVE)
    u->fn(u->ctx, sd, sample, 0);
  if (sample)
    dds_sample_free(sample, desc, DDS_FREE_ALL);
  ddsi_serdata_unref(sd);
  return rc;
}

/* Cyclone's CDR streams (exported; their header needs GNU C) */
typedef struct {
  const unsigned char *m_buffer;
  uint32_t m_size, m_index, m_xcdr_version;
} cdr_istream;
typedef struct {
  unsigned char *m_buffer;
  uint32_t m_size, m_index, m_xcdr_version;
} cdr_ostream;
void dds_istream_init(cdr_istream *st, uint32_t size, const void *input, uint32_t xcdr_version);
void dds_istream_fini(cdr_istream *st);
void dds_ostream_init(cdr_ostream *st, uint32_t size, uint32_t xcdr_version);
void dds_ostream_fini(cdr_ostream *st);
const uint32_t *dds_stream_write(cdr_ostream *os, const char *data, const uint32_t *ops);
const uint32_t *dds_stream_read(cdr_istream *is, char *data, const uint32_t *ops);

int vsm_bus_pack(vsm_topic t, const void *sample, unsigned char **buf, size_t *len) {
  if ((int)t < 0 || t >= VSM_TOPIC_COUNT)
    return VSM_EINVAL;
  cdr_ostream os;
  dds_ostream_init(&os, 0, 1);
  dds_stream_write(&os, sample, descs[t]->m_ops);
  *buf = malloc(os.m_index ? os.m_index : 1);
  if (!*buf) {
    dds_ostream_fini(&os);
    return VSM_ENOMEM;
  }
  memcpy(*buf, os.m_buffer, os.m_index);
  *len = os.m_index;
  dds_ostream_fini(&os);
  return VSM_OK;
}

/* (the bytes are our own process's, vsm_bus_pack's: Cyclone's reader checks no bounds) */
void *vsm_bus_unpack(vsm_topic t, const unsigned char *buf, size_t len) {
  if ((int)t < 0 || t >= VSM_TOPIC_COUNT || len > UINT32_MAX)
    return NULL;
  void *sample = dds_alloc(descs[t]->m_size);
  if (!sample)
    return NULL;
  cdr_istream is;
  dds_istream_init(&is, (uint32_t)len, buf, 1);
  dds_stream_read(&is, sample, descs[t]->m_ops);
  const int whole = is.m_index <= len;
  dds_istream_fini(&is);
  if (!whole) {
    vsm_bus_sample_free(t, sample);
    return NULL;
  }
  return sample;
}

void vsm_bus_sample_free(vsm_topic t, void *sample) {
  if (sample)
    dds_sample_free(sample, descs[t], DDS_FREE_ALL);
}

int vsm_bus_take_both(vsm_bus *bus, vsm_topic t, vsm_bus_raw_fn fn, void *ctx) {
  if (!bus->reader[t])
    return bus->dropped_readers & VSM_BIT(t) ? 0 : VSM_EINVAL;
  both_user u = {fn, ctx};
  return take_cdr(bus, t, take_both_one, &u);
}

int vsm_bus_add_reader(vsm_bus *bus, vsm_topic t) {
  if (!droppable(t) || bus->reader[t] > 0)
    return VSM_EINVAL;
  dds_qos_t *q = qos_handshake_endpoint(0);
  const int rc = endpoints(bus, t, bus->sub0, bus->pub0, q, 1, 0);
  dds_delete_qos(q);
  if (rc == VSM_OK)
    bus->dropped_readers &= ~VSM_BIT(t);
  return rc;
}

int vsm_bus_unregister(vsm_bus *bus, vsm_topic t, const void *key) {
  if (bus->writer[t] <= 0 || dds_lookup_instance(bus->writer[t], key) == DDS_HANDLE_NIL)
    return VSM_OK; /* nothing of ours to unregister */
  const int rc = dds_unregister_instance(bus->writer[t], key);
  return rc < 0 && rc != DDS_RETCODE_PRECONDITION_NOT_MET ? fail(bus, rc) : VSM_OK;
}

int vsm_bus_wait_acks(vsm_bus *bus, vsm_topic t, double timeout) {
  if (bus->writer[t] <= 0)
    return VSM_OK;
  const int rc = dds_wait_for_acks(bus->writer[t], (dds_duration_t)(timeout * 1e9));
  return rc == DDS_RETCODE_TIMEOUT ? VSM_ETIMEOUT : rc < 0 ? fail(bus, rc) : VSM_OK;
}

int vsm_bus_drop_writer(vsm_bus *bus, vsm_topic t) {
  if (!droppable(t) || bus->writer[t] <= 0)
    return VSM_EINVAL;
  /* a writer with unacknowledged samples would linger in dds_delete (up to Cyclone's 1 s
   * WriterLingerDuration): not now */
  int rc = dds_wait_for_acks(bus->writer[t], 0);
  if (rc == DDS_RETCODE_TIMEOUT)
    return VSM_ETIMEOUT;
  if (rc < 0 || (rc = dds_delete(bus->writer[t])) < 0)
    return fail(bus, rc);
  bus->writer[t] = 0;
  bus->dropped |= VSM_BIT(t);
  return VSM_OK;
}

int vsm_bus_drop_reader(vsm_bus *bus, vsm_topic t) {
  if (!droppable(t) || bus->reader[t] <= 0)
    return VSM_EINVAL;
  int rc = dds_delete(bus->reader[t]); /* its read condition (and waitset attachment) with it */
  if (rc < 0)
    return fail(bus, rc);
  bus->reader[t] = 0;
  bus->rcond[t] = 0;
  bus->dropped_readers |= VSM_BIT(t);
  return VSM_OK;
}

/* A writer vsm_bus_drop_writer deleted, made again (empty, the same QoS) for a write. */
static int remake_writer(vsm_bus *bus, vsm_topic t) {
  if (!(bus->dropped & VSM_BIT(t)))
    return VSM_EINVAL; /* this process never had one */
  dds_qos_t *q = qos_handshake_endpoint(0);
  if (ignore_local)
    dds_qset_ignorelocal(q, DDS_IGNORELOCAL_PARTICIPANT);
  const dds_entity_t w = dds_create_writer(bus->pub0, bus->topic[t], q, NULL);
  dds_delete_qos(q);
  if (w < 0)
    return fail(bus, w);
  bus->writer[t] = w;
  bus->dropped &= ~VSM_BIT(t);
  return VSM_OK;
}

/* A write's status as ours: VSM_ETIMEOUT if it would have blocked. */
static int write_status(vsm_bus *bus, int rc) {
  if (rc == DDS_RETCODE_TIMEOUT) {
    bus->last_rc = rc;
    return VSM_ETIMEOUT;
  }
  return rc < 0 ? fail(bus, rc) : VSM_OK;
}

/* Our writer of t, made again if vsm_bus_drop_writer deleted it (or vsm_bus_defer_writer put it
 * off); the lockstep's writers always exist, so this is not on their path. */
static int have_writer(vsm_bus *bus, vsm_topic t) {
  return bus->writer[t] ? VSM_OK : remake_writer(bus, t);
}

static int try_sample(vsm_bus *bus, vsm_topic t, const void *sample) {
  const int rc = have_writer(bus, t);
  return rc != VSM_OK ? rc : write_status(bus, dds_write(bus->writer[t], sample));
}

static int try_raw(vsm_bus *bus, vsm_topic t, const void *sd) {
  const int rc = have_writer(bus, t);
  /* dds_writecdr takes one reference, whatever it returns: the caller keeps its own */
  return rc != VSM_OK ? rc
                      : write_status(bus, dds_writecdr(bus->writer[t],
                                                       ddsi_serdata_ref((const struct ddsi_serdata *)sd)));
}

/* try_fn once, and a lockstep write that would block again in 0.2 ms naps for up to 5 s
 * (handshake writers block, up to 1 s, inside Cyclone). */
static int retry(vsm_bus *bus, vsm_topic t, const void *arg,
                 int (*try_fn)(vsm_bus *, vsm_topic, const void *)) {
  int rc = try_fn(bus, t, arg);
  if (rc != VSM_ETIMEOUT || is_handshake((int)t))
    return rc;
  const dds_time_t deadline = dds_time() + DDS_SECS(5);
  while (rc == VSM_ETIMEOUT && dds_time() < deadline) {
    dds_sleepfor(DDS_USECS(200));
    rc = try_fn(bus, t, arg);
  }
  return rc;
}

int vsm_bus_try_write(vsm_bus *bus, vsm_topic t, const void *sample) { return try_sample(bus, t, sample); }

int vsm_bus_write(vsm_bus *bus, vsm_topic t, const void *sample) { return retry(bus, t, sample, try_sample); }

/* Take every available sample of reader rd, MAX_TAKE at a time, calling each(arg, sample,
 * info, now) for every one (now: the time of its batch's take). Returns how many, or a
 * negative status. */
typedef void (*take_fn)(void *arg, const void *sample, const dds_sample_info_t *info, dds_time_t now);
static int take_all(vsm_bus *bus, dds_entity_t rd, take_fn each, void *arg) {
  int total = 0;
  for (;;) {
    void *buf[MAX_TAKE] = {NULL};
    dds_sample_info_t info[MAX_TAKE];
    int n = dds_take(rd, buf, info, MAX_TAKE, MAX_TAKE);
    if (n < 0)
      return fail(bus, n);
    const dds_time_t now = n > 0 ? dds_time() : 0;
    for (int i = 0; i < n; i++)
      each(arg, buf[i], &info[i], now);
    if (n > 0)
      dds_return_loan(rd, buf, n);
    total += n;
    if (n < MAX_TAKE)
      return total;
  }
}

typedef struct {
  dds_entity_t reader;
  vsm_bus_fn fn;
  void *ctx;
} take_user;

static void take_one(void *arg, const void *sample, const dds_sample_info_t *info, dds_time_t now) {
  const take_user *u = arg;
  const double lat = 1e-9 * (double)(now - info->source_timestamp);
  taking.reader = u->reader;
  taking.writer = info->publication_handle;
  if (info->valid_data)
    u->fn(u->ctx, sample, 1, lat);
  /* a writer that went away: its instance is not alive, whether or not a last valid sample
   * came with that news */
  if (info->instance_state != DDS_IST_ALIVE)
    u->fn(u->ctx, sample, 0, lat);
  taking.reader = 0;
}

int vsm_bus_take(vsm_bus *bus, vsm_topic t, vsm_bus_fn fn, void *ctx) {
  if (!bus->reader[t])
    return bus->dropped_readers & VSM_BIT(t) ? 0 : VSM_EINVAL;
  take_user u = {bus->reader[t], fn, ctx};
  return take_all(bus, bus->reader[t], take_one, &u);
}

static void on_data(dds_entity_t reader, void *arg) {
  (void)reader;
  const listen_cb *cb = arg;
  cb->fn(cb->arg);
}

int vsm_bus_listen(vsm_bus *bus, vsm_topic t, void (*fn)(void *arg), void *arg) {
  if (!bus->reader[t])
    return VSM_EINVAL;
  listen_cb *cb = &bus->cb[t];
  cb->fn = fn;
  cb->arg = arg;
  dds_listener_t *l = dds_create_listener(cb);
  if (!l)
    return VSM_ENOMEM;
  dds_lset_data_available(l, on_data);
  int rc = dds_waitset_detach(bus->ws, bus->rcond[t]);
  if (rc >= 0)
    rc = dds_set_listener(bus->reader[t], l);
  dds_delete_listener(l);
  return rc < 0 ? fail(bus, rc) : VSM_OK;
}

int vsm_bus_wait(vsm_bus *bus, double timeout) {
  if (timeout < 0)
    timeout = 0;
  dds_attach_t trig[VSM_TOPIC_COUNT + 3]; /* the readers, and the discovery readers */
  int rc = dds_waitset_wait(bus->ws, trig, VSM_TOPIC_COUNT + 3, (dds_duration_t)(timeout * 1e9));
  if (rc < 0)
    return fail(bus, rc);
  return rc > 0 ? 1 : 0;
}

int vsm_bus_matched(vsm_bus *bus, vsm_topic t, int *readers, int *writers) {
  *readers = *writers = -1;
  if (bus->writer[t]) {
    dds_publication_matched_status_t st;
    int rc = dds_get_publication_matched_status(bus->writer[t], &st);
    if (rc < 0)
      return fail(bus, rc);
    *readers = (int)st.current_count;
  }
  if (bus->reader[t]) {
    dds_subscription_matched_status_t st;
    int rc = dds_get_subscription_matched_status(bus->reader[t], &st);
    if (rc < 0)
      return fail(bus, rc);
    *writers = (int)st.current_count;
  }
  return VSM_OK;
}

int vsm_bus_check_capacity(size_t n, char *err, size_t errlen) {
  const char *uri = getenv("CYCLONEDDS_URI");
  const char *addr = getenv("VSM_DDS_ADDRESS");
  if ((uri && *uri) || n <= VSM_BUS_MAX_NODES)
    return 0;
  if (addr && *addr) /* a layout across hosts: the launcher checks each host's indices */
    return 0;
  snprintf(err, errlen,
           "%zu nodes do not fit one DDS domain of the shipped loopback configuration: at most %d "
           "(participant indices 0..%d hold the nodes, the coordinator and a tool); to run more, "
           "give your own CYCLONEDDS_URI with a larger MaxAutoParticipantIndex (docs/protocol.md, "
           "section 9)",
           n, VSM_BUS_MAX_NODES, VSM_BUS_MAX_INDEX);
  return -1;
}

int vsm_bus_layout_fallback(const vsm_bus *bus) { return bus && bus->layout_fallback; }

const char *vsm_bus_error(const vsm_bus *bus) { return bus && bus->err[0] ? bus->err : NULL; }

/* --- who is who ----------------------------------------------------------------------------- */

void vsm_bus_guid_str(const vsm_guid *g, char buf[VSM_GUID_STRLEN]) {
  const unsigned char *v = g->v;
  snprintf(buf, VSM_GUID_STRLEN, "%02x%02x%02x%02x:%02x%02x%02x%02x:%02x%02x%02x%02x:%02x%02x%02x%02x",
           v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11], v[12], v[13],
           v[14], v[15]);
}

int vsm_bus_self(vsm_bus *bus, vsm_guid *g) {
  dds_guid_t x;
  int rc = dds_get_guid(bus->participant, &x);
  if (rc < 0)
    return fail(bus, rc);
  memcpy(g->v, x.v, sizeof g->v);
  return VSM_OK;
}

int vsm_bus_sample_origin(vsm_bus *bus, vsm_guid *g) {
  (void)bus;
  if (!taking.reader)
    return VSM_EINVAL;
  dds_builtintopic_endpoint_t *e = dds_get_matched_publication_data(taking.reader, taking.writer);
  if (!e)
    return VSM_EINVAL;
  memcpy(g->v, e->participant_key.v, sizeof g->v);
  dds_builtintopic_free_endpoint(e);
  return VSM_OK;
}

int vsm_bus_watch_run(vsm_bus *bus, uint32_t run, unsigned topics, const uint32_t *ids, size_t n) {
  bus->watch_ids = calloc(n + 1, sizeof *bus->watch_ids);
  if (!bus->watch_ids)
    return VSM_ENOMEM;
  memcpy(bus->watch_ids, ids, n * sizeof *ids);
  bus->n_watch = n;
  bus->watch_run = run;
  bus->watch_topics = topics;
  bus->bt_part = dds_create_reader(bus->participant, DDS_BUILTIN_TOPIC_DCPSPARTICIPANT, NULL, NULL);
  if (bus->bt_part < 0)
    return fail(bus, bus->bt_part);
  const dds_entity_t bt[2] = {DDS_BUILTIN_TOPIC_DCPSPUBLICATION, DDS_BUILTIN_TOPIC_DCPSSUBSCRIPTION};
  for (int k = 0; k < 2; k++) {
    bus->bt_ep[k] = dds_create_reader(bus->participant, bt[k], NULL, NULL);
    if (bus->bt_ep[k] < 0)
      return fail(bus, bus->bt_ep[k]);
    bus->bt_cond[k] = dds_create_readcondition(bus->bt_ep[k], DDS_ANY_STATE);
    if (bus->bt_cond[k] < 0)
      return fail(bus, bus->bt_cond[k]);
    int rc = dds_waitset_attach(bus->ws, bus->bt_cond[k], VSM_TOPIC_COUNT + 1 + k);
    if (rc < 0)
      return fail(bus, rc);
  }
  return VSM_OK;
}

/* Partition name p, or pattern p (Cyclone's wildcards, * and ?), meets `name`. */
static int partition_meets(const char *p, const char *name) {
  return strcmp(p, name) == 0 || (strpbrk(p, "*?") && fnmatch(p, name, 0) == 0);
}

/* The partition by which an endpoint on lockstep topic t with partitions ps[np] meets the
 * watched run's endpoints of t, or NULL. */
static const char *run_partition(const vsm_bus *bus, int t, uint32_t np, char **ps) {
  static const char *const dflt[] = {""}; /* no partition QoS: the default partition */
  const char *const *parts = np ? (const char *const *)ps : dflt;
  char name[48];
  for (uint32_t k = 0; k < (np ? np : 1); k++) {
    if (t == VSM_TOPIC_TICK || t == VSM_TOPIC_REPORT) {
      snprintf(name, sizeof name, "vsm.run.%08x", (unsigned)bus->watch_run);
      if (partition_meets(parts[k], name))
        return parts[k];
      continue;
    }
    for (size_t j = 0; j < bus->n_watch; j++) { /* State, Stage: the nodes' own partitions */
      snprintf(name, sizeof name, "vsm.run.%08x.n%u", (unsigned)bus->watch_run,
               (unsigned)bus->watch_ids[j]);
      if (partition_meets(parts[k], name))
        return parts[k];
    }
  }
  return NULL;
}

/* Remote text goes into one-line logs: control characters become '?'. */
static void printable(char *s) {
  for (; *s; s++)
    if ((unsigned char)*s < 0x20 || *s == 0x7f)
      *s = '?';
}

/* The entity name of the participant of e, "" when it has none (or is not known yet). */
static void participant_name(vsm_bus *bus, const dds_builtintopic_endpoint_t *e, char *buf,
                             size_t len) {
  buf[0] = 0;
  dds_builtintopic_participant_t key;
  memset(&key, 0, sizeof key);
  key.key = e->participant_key;
  const dds_instance_handle_t ih = dds_lookup_instance(bus->bt_part, &key);
  void *s[1] = {NULL};
  dds_sample_info_t si;
  const int n = ih ? dds_read_instance(bus->bt_part, s, &si, 1, 1, ih) : 0;
  if (n <= 0)
    return;
  char *nm = NULL;
  if (si.valid_data && dds_qget_entity_name(((const dds_builtintopic_participant_t *)s[0])->qos, &nm) && nm) {
    snprintf(buf, len, "%s", nm);
    printable(buf);
  }
  dds_free(nm);
  dds_return_loan(bus->bt_part, s, n);
}

/* Would endpoint e (a reader if reader) match one of the watched run's lockstep endpoints?
 * Returns the topic, or -1. Same topic and type, a partition that meets, and the QoS that a
 * reliable, volatile, keep-all endpoint accepts: a reader must not ask for durability, a
 * writer must be reliable. */
static int run_topic(const vsm_bus *bus, const dds_builtintopic_endpoint_t *e, int reader,
                     char *partition, size_t len) {
  int t = -1;
  for (int k = VSM_TOPIC_TICK; k <= VSM_TOPIC_REPORT; k++) /* the lockstep topics */
    if ((bus->watch_topics & VSM_BIT(k)) && e->topic_name && strcmp(e->topic_name, names[k]) == 0)
      t = k;
  if (t < 0 || !e->type_name || strcmp(e->type_name, descs[t]->m_typename) != 0)
    return -1;
  if (reader) {
    dds_durability_kind_t d;
    if (dds_qget_durability(e->qos, &d) && d != DDS_DURABILITY_VOLATILE)
      return -1;
  } else {
    dds_reliability_kind_t r;
    dds_duration_t mbt;
    if (dds_qget_reliability(e->qos, &r, &mbt) && r != DDS_RELIABILITY_RELIABLE)
      return -1;
  }
  uint32_t np = 0;
  char **ps = NULL;
  if (!dds_qget_partition(e->qos, &np, &ps))
    np = 0;
  const char *p = run_partition(bus, t, np, ps);
  if (p) {
    snprintf(partition, len, "%s", p);
    printable(partition);
  }
  for (uint32_t k = 0; k < np; k++)
    dds_free(ps[k]);
  dds_free(ps);
  return p ? t : -1;
}

typedef struct {
  vsm_bus *bus;
  int reader; /* the builtin topic taken: 0 writers (DCPSPublication), 1 readers */
  void (*fn)(void *ctx, const vsm_bus_endpoint *e);
  void *ctx;
  int found;
} take_ep;

static void take_endpoint(void *arg, const void *sample, const dds_sample_info_t *info, dds_time_t now) {
  (void)now;
  take_ep *u = arg;
  const dds_builtintopic_endpoint_t *e = sample;
  char part[256], name[128];
  int t;
  if (!info->valid_data || info->instance_state != DDS_IST_ALIVE ||
      (t = run_topic(u->bus, e, u->reader, part, sizeof part)) < 0)
    return;
  participant_name(u->bus, e, name, sizeof name);
  vsm_bus_endpoint ep = {.topic = (vsm_topic)t, .topic_name = names[t], .reader = u->reader,
                         .name = name, .partition = part};
  memcpy(ep.endpoint.v, e->key.v, sizeof ep.endpoint.v);
  memcpy(ep.participant.v, e->participant_key.v, sizeof ep.participant.v);
  u->fn(u->ctx, &ep);
  u->found++;
}

int vsm_bus_take_endpoints(vsm_bus *bus, void (*fn)(void *ctx, const vsm_bus_endpoint *e),
                           void *ctx) {
  if (!bus->bt_part)
    return VSM_EINVAL;
  take_ep u = {bus, 0, fn, ctx, 0};
  for (u.reader = 0; u.reader < 2; u.reader++) {
    const int rc = take_all(bus, bus->bt_ep[u.reader], take_endpoint, &u);
    if (rc < 0)
      return rc;
  }
  return u.found;
}

void vsm_bus_unwatch(vsm_bus *bus) {
  if (!bus || !bus->bt_part)
    return;
  for (int k = 0; k < 2; k++) {
    if (bus->bt_cond[k] > 0)
      dds_waitset_detach(bus->ws, bus->bt_cond[k]);
    if (bus->bt_ep[k] > 0)
      dds_delete(bus->bt_ep[k]); /* its read condition with it */
    bus->bt_ep[k] = bus->bt_cond[k] = 0;
  }
  if (bus->bt_part > 0)
    dds_delete(bus->bt_part);
  bus->bt_part = 0;
}

void vsm_bus_close(vsm_bus *bus) {
  if (!bus)
    return;
  free(bus->watch_ids);
  if (bus->participant > 0)
    dds_delete(bus->participant);
  if (bus->domain_ent > 0)
    dds_delete(bus->domain_ent);
  free(bus);
}
