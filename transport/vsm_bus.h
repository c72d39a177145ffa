/* vsm_bus: vsmsync's DDS transport, the only module that includes dds/dds.h.
 *
 * One participant per process. Two partitions: "vsm" holds the discovery handshake (Join,
 * Config; reliable, transient-local, keep-last 1 per instance, so start order does not
 * matter), and "vsm.run.<id>" holds one run's lockstep traffic (Tick, State, Stage; reliable,
 * keep-all, volatile: nothing may be lost, and nothing from another run is ever delivered;
 * Report carries the nodes' states to the coordinator in blocks).
 * Unless CYCLONEDDS_URI is set, the domain is created from the loopback-only configuration
 * compiled in from launch_scripts/cyclonedds-loopback.xml. All waits have finite timeouts;
 * callers wait in slices of at most a quarter second and check their signal flag between them
 * (a signal handler may not call into DDS). QoS choices are explained in docs/protocol.md. */
#ifndef VSM_BUS_H
#define VSM_BUS_H

#include <stdint.h>

#include "vsm.h" /* generated from idl/vsm.idl */

typedef enum {
  VSM_TOPIC_JOIN = 0,
  VSM_TOPIC_CONFIG,
  VSM_TOPIC_TICK,
  VSM_TOPIC_STATE,
  VSM_TOPIC_STAGE,
  VSM_TOPIC_REPORT,
  VSM_TOPIC_RUN,     /* "vsm" partition: run announcements */
  VSM_TOPIC_REQUEST, /* "vsm" partition: run-time changes asked of a coordinator */
  VSM_TOPIC_REPLY,   /* "vsm" partition: the answers */
  VSM_TOPIC_STATUS,  /* run partition: best-effort progress for monitors */
  VSM_TOPIC_NETWORK, /* "vsm" partition: the whole network, for the one-round exchange */
  VSM_TOPIC_TRACE,   /* run partition: the trajectory rows, for observers */
  VSM_TOPIC_BUNDLE,  /* "vsm.run.<id>.n0": the relay's bundles of a dense run (routed) */
  VSM_TOPIC_COUNT
} vsm_topic;

#define VSM_BIT(t) (1u << (t))

/* Protocol constants: steps the coordinator grants ahead of the last step it has recorded,
 * and steps per Tick sample. A node's buffers are sized from the window. */
#define VSM_TICK_WINDOW 128
#define VSM_TICK_BATCH 32
/* Trace samples kept per node for observers that match late (transient-local, keep-last):
 * VSM_TRACE_DEPTH at most, and VSM_TRACE_ROWS over all nodes (the history is the writer's
 * memory, about 650 bytes a row: 256 rows of 118 nodes were 20 MB of the coordinator's RSS;
 * 4096 rows over all nodes were 1.3 MB more than 1024 in a 54-node run, and the difference
 * between 10.5 and 9.2 MB, bench/README.md "Memory"), but never fewer than
 * VSM_TRACE_MIN_DEPTH (8 rows of 118 nodes instead of 16: 0.6 MB less of a 118-node
 * coordinator); vsm_trace_depth(n) gives a run's. */
#define VSM_TRACE_DEPTH 256
#define VSM_TRACE_ROWS 1024
#define VSM_TRACE_MIN_DEPTH 8
/* The longest nap of a wait outside the lockstep (a node wiring up, the coordinator waiting
 * for its nodes): endpoint matches raise no data and wake no wait, so they are noticed within
 * this (0.25 s cost the paper run 0.2 s of start-up, twice). */
#define VSM_BUS_WAIT_SLICE 0.05

typedef struct vsm_bus vsm_bus;

/* The largest participant index of the shipped configuration (MaxAutoParticipantIndex). */
#define VSM_BUS_MAX_INDEX 119

/* Open a participant on `domain`, with readers for the topics in read_mask and writers for
 * write_mask among the "vsm" partition's topics (JOIN, CONFIG, RUN, REQUEST, REPLY, NETWORK).
 * `name` (NULL: none) is the participant's entity name, sent in discovery so that traces,
 * Wireshark and other DDS tools show who is who ("vsm-node 3 run 1a2b3c4d"); it cannot change
 * once the participant exists (Cyclone: an immutable policy).
 *
 * Discovery layout: with the compiled-in configuration (CYCLONEDDS_URI unset) a participant
 * takes the first free index and sends discovery to all VSM_BUS_MAX_INDEX + 1 ports, so every
 * process discovers every other one (O(N^2) pairs). A launcher that knows the run sets
 * VSM_DDS_INDEX (this process's fixed participant index, or "none": ports the kernel picks, for
 * a process that only reaches out, as the relay's second half) and VSM_DDS_PEERS (the indices of the
 * only processes it needs: for a node the coordinator and its neighbours, for the coordinator
 * every node; "*" for every index: the coordinator, so that it also finds tools started before
 * it at once), so discovery costs O(N k) pairs. Tools keep the automatic layout; they reach
 * everyone, and everyone answers them.
 * Across hosts (run_scenario.sh --hosts) VSM_DDS_ADDRESS is this host's IPv4 address: the
 * interface becomes that address's instead of lo, and VSM_DDS_PEERS entries may name other
 * hosts: "I" index I on this host, "*" every index on this host, "A" every index on host A,
 * "A:I" index I on host A (participant indices are per host). docs/protocol.md section 9. */
int vsm_bus_open(vsm_bus **bus, uint32_t domain, const char *name, unsigned read_mask,
                 unsigned write_mask);

/* Nodes one domain holds with the shipped configuration: participant indices 0..119 are the
 * nodes, the coordinator and at least one tool. */
#define VSM_BUS_MAX_NODES (VSM_BUS_MAX_INDEX - 1)

/* A run of n nodes fits the DDS configuration in force: 0, or -1 with a one-line reason
 * (the limit and how to raise it). With the user's own CYCLONEDDS_URI the user's config
 * decides, and this always says yes. */
int vsm_bus_check_capacity(size_t n, char *err, size_t errlen);

/* The DDS settings this process takes from its environment are valid (VSM_DDS_HEARTBEAT_MS,
 * and without CYCLONEDDS_URI VSM_DDS_INDEX and VSM_DDS_PEERS; docs/protocol.md section 9): 0,
 * or -1 with a one-line reason naming the variable. Every program checks them before it
 * starts, as a usage error (exit 2). */
int vsm_bus_check_env(char *err, size_t errlen);

/* 1 when the launcher's discovery layout has the relay bridge the run ($VSM_DDS_BRIDGE=1, and
 * the shipped configuration: CYCLONEDDS_URI unset): the coordinator discovers only the relay
 * (and the tools), the nodes only the relay (relay/vsm_relay_bridge.h). */
int vsm_bus_bridged(void);

/* The participant lease of the shipped configuration (launch_scripts/cyclonedds-loopback.xml),
 * in s: how long a process may go without running before its peers lose it. */
#define VSM_BUS_LEASE_S 1.5
/* The lease in force with the compiled-in configuration: VSM_BUS_LEASE_S times
 * $VSM_TIMEOUT_SCALE (1 when unset), like every default deadline. With the user's own
 * CYCLONEDDS_URI, the user's file decides. */
double vsm_bus_lease_s(void);

/* The Cyclone configuration vsm_bus_open uses when CYCLONEDDS_URI is unset: the compiled-in
 * loopback one with the discovery layout and DDS settings of the environment (VSM_DDS_INDEX,
 * VSM_DDS_PEERS, VSM_DDS_ADDRESS, VSM_DDS_HEARTBEAT_MS, VSM_DDS_TRACE) and the lease scaled by
 * $VSM_TIMEOUT_SCALE. malloc'd; NULL with a
 * one-line reason in err on a bad setting. */
char *vsm_bus_config_xml(uint32_t domain, char *err, size_t errlen);

/* 1 if the launcher's participant index (VSM_DDS_INDEX) was taken, so this participant took a
 * free one and discovers every process instead (slower to start, same result). */
int vsm_bus_layout_fallback(const vsm_bus *bus);

/* Why vsm_bus_open failed, in words, or NULL if a status is all there is. */
const char *vsm_bus_error(const vsm_bus *bus);

/* Create the run partition's readers/writers (TICK, STATE, STAGE, REPORT, STATUS) for run
 * `run`. */
int vsm_bus_join_run(vsm_bus *bus, uint32_t run, unsigned read_mask, unsigned write_mask);
/* The trace history per node of a run of n nodes: min(VSM_TRACE_DEPTH, max(VSM_TRACE_MIN_DEPTH,
 * VSM_TRACE_ROWS / n)), so 256 up to 4 nodes, 42 for 24, 18 for 54, 16 for 64 and more. */
unsigned vsm_trace_depth(size_t n);
/* The history a trace writer keeps per node (default VSM_TRACE_DEPTH); set before
 * vsm_bus_join_run. Readers always keep VSM_TRACE_DEPTH. */
void vsm_bus_set_trace_depth(vsm_bus *bus, unsigned depth);

/* A node's neighbour exchange (STATE, STAGE, BUNDLE): it publishes in its own partition
 * "vsm.run.<id>.n<self>" and subscribes to its k neighbours' partitions only, so every sample
 * goes to the nodes that use it (O(N k) deliveries per step, not O(N^2)). The relay of a dense
 * run is self 0: it reads every node's partition and writes the bundles in its own, which is
 * the only one a node of that run reads (nbs = {0}). */
int vsm_bus_route_node(vsm_bus *bus, uint32_t run, uint32_t self, const uint32_t *nbs, size_t k,
                       unsigned read_mask, unsigned write_mask);

/* Wait up to timeout s until every matched reader has acknowledged all our writer of t wrote:
 * VSM_OK (also without such a writer), VSM_ETIMEOUT. */
int vsm_bus_wait_acks(vsm_bus *bus, vsm_topic t, double timeout);

/* Delete this process's writer of handshake topic t (CONFIG or NETWORK) and its history with it:
 * its readers see its instances unregistered (no writer left; a discovery message to each
 * peer, not a sample per instance and reader). The next write of t makes the writer again,
 * empty, with the same QoS. VSM_OK; VSM_ETIMEOUT, nothing done, while a matched reader has not
 * acknowledged all of it (the deletion would wait for that); VSM_EINVAL for another topic or
 * one this process has no writer of. */
int vsm_bus_drop_writer(vsm_bus *bus, vsm_topic t);

/* Handshake topic t (CONFIG, NETWORK or JOIN) gets its writer at its first write, not now: the
 * relay's copies of the coordinator's Configs and Network exist only in a run it bridges.
 * VSM_EINVAL for another topic or one that has a writer. */
int vsm_bus_defer_writer(vsm_bus *bus, vsm_topic t);

/* Samples as they came, serialized (the relay passing them on, unchanged and unparsed): take
 * every valid sample of t, calling fn with one reference to each, which fn owns (it ends it
 * with vsm_bus_raw_unref). The number taken, or a negative status. */
struct ddsi_serdata;
int vsm_bus_take_raw(vsm_bus *bus, vsm_topic t, void (*fn)(void *ctx, struct ddsi_serdata *sd),
                     void *ctx);
/* Write a sample vsm_bus_take_raw gave (the caller keeps its reference): at once or
 * VSM_ETIMEOUT (try), or waiting for up to 5 s (write), as vsm_bus_try_write/vsm_bus_write. */
int vsm_bus_try_write_raw(vsm_bus *bus, vsm_topic t, struct ddsi_serdata *sd);
int vsm_bus_write_raw(vsm_bus *bus, vsm_topic t, struct ddsi_serdata *sd);
void vsm_bus_raw_unref(struct ddsi_serdata *sd);
struct ddsi_serdata *vsm_bus_raw_ref(struct ddsi_serdata *sd); /* one more reference */
/* vsm_bus_take with each sample also as it came: fn(ctx, sd, sample, alive) as vsm_bus_take's
 * fn, sd valid only during the call (vsm_bus_try_write_raw and vsm_bus_write_raw take their own
 * reference). VSM_EINVAL if a sample cannot be read. */
typedef void (*vsm_bus_raw_fn)(void *ctx, struct ddsi_serdata *sd, const void *sample, int alive);
int vsm_bus_take_both(vsm_bus *bus, vsm_topic t, vsm_bus_raw_fn fn, void *ctx);

/* A sample of topic t as bytes (XCDR1, this machine's byte order: for another process of this
 * host, the relay's second half, relay/vsm_relay_half.h) into *buf (malloc'd, *len bytes), and
 * back: vsm_bus_unpack gives a new sample (NULL: malformed or out of memory) that
 * vsm_bus_sample_free ends. */
int vsm_bus_pack(vsm_topic t, const void *sample, unsigned char **buf, size_t *len);
void *vsm_bus_unpack(vsm_topic t, const unsigned char *buf, size_t len);
void vsm_bus_sample_free(vsm_topic t, void *sample);

/* A reader of handshake topic t (CONFIG, NETWORK or JOIN) made now, not at vsm_bus_open: the
 * writers' transient-local histories still reach it. VSM_EINVAL for another topic or one that
 * has a reader. */
int vsm_bus_add_reader(vsm_bus *bus, vsm_topic t);

/* Unregister the instance of our writer of t whose key fields `key` has (the relay passing on
 * that its source's instance is gone: with no writer left, its readers see it not alive).
 * VSM_OK also when this process has no writer of t or never wrote that instance. */
int vsm_bus_unregister(vsm_bus *bus, vsm_topic t, const void *key);

/* From now on (call before vsm_bus_open) every reader of this process ignores what this
 * process's own writers write: the relay, which reads and writes the same topics when it
 * bridges a run (docs/protocol.md, section 2). */
void vsm_bus_ignore_local(void);

/* Before vsm_bus_open: this process's writers keep a history limit of kb kB (Cyclone's
 * Internal/Watermarks/WhcHighInit; not adaptive, it lasts) instead of Cyclone's 30 kB, with the
 * shipped configuration (not a user's CYCLONEDDS_URI). A writer asks its readers for
 * acknowledgements whenever half its limit is unacknowledged: the relay's Bundle, 2.2 kB to
 * 54 nodes, did every 7 steps, 54 datagrams each time (docs/protocol.md section 9). */
void vsm_bus_writer_limit(unsigned kb);

/* Before vsm_bus_open: each of this process's receive threads takes its datagrams in buffers
 * of buffer_kb kB (Cyclone's Sizing/ReceiveBufferSize; the shipped file's 256 kB otherwise),
 * each datagram in at most chunk_kb kB (ReceiveBufferChunkSize; Cyclone's 128 kB), with the
 * shipped configuration (not a user's CYCLONEDDS_URI). The relay, whose every discovered node
 * costs memory, takes 140 and 66: a UDP datagram is at most 64 kB (bench/README.md, "The
 * relay's receive buffers"). */
void vsm_bus_receive_buffers(unsigned chunk_kb, unsigned buffer_kb);

/* Delete this process's reader of handshake topic t (CONFIG, NETWORK, or JOIN) once it has what it
 * needs from it: every process that discovered the reader holds a proxy of it until it goes
 * (at 118 nodes a node's two were 0.6 MB of the coordinator's RSS, bench/README.md). From
 * then on vsm_bus_take of t takes nothing (0) and vsm_bus_matched gives -1 writers for it.
 * VSM_EINVAL for another topic or one this process has no reader of. */
int vsm_bus_drop_reader(vsm_bus *bus, vsm_topic t);

/* Publish one sample of the topic's IDL type. A lockstep write that cannot go out at once (the
 * writer waits for acknowledgements) is retried for up to 5 s, then VSM_ETIMEOUT. */
int vsm_bus_write(vsm_bus *bus, vsm_topic t, const void *sample);

/* The same without waiting: VSM_ETIMEOUT at once if the write would block. For Cyclone's
 * receive thread, which must never wait for the acknowledgements it alone processes. */
int vsm_bus_try_write(vsm_bus *bus, vsm_topic t, const void *sample);

/* Take every available sample of topic t, calling fn for each valid one (alive = 1) and for
 * instances whose writer disappeared (alive = 0, key fields valid only). latency is the real
 * time from the sample's source timestamp to now, in seconds. Returns the number of samples
 * seen or a negative status. */
typedef void (*vsm_bus_fn)(void *ctx, const void *sample, int alive, double latency);
int vsm_bus_take(vsm_bus *bus, vsm_topic t, vsm_bus_fn fn, void *ctx);

/* Deliver topic t's data in Cyclone's receive thread: fn(arg) is called there whenever the
 * reader has data (or an instance changed state); fn takes it with vsm_bus_take. The reader
 * leaves the waitset. Callbacks of one process may run concurrently with its main thread (and,
 * for different topics, with each other): fn must lock. fn may write (dds_write sends from the
 * calling thread); a write that blocked there (a full writer history) would wait for
 * acknowledgements this thread has to process, so callers keep their unacknowledged data
 * below the history's limit (VSM_BUS_WHC_BYTES; docs/protocol.md, section 3). */
int vsm_bus_listen(vsm_bus *bus, vsm_topic t, void (*fn)(void *arg), void *arg);

/* The writer history's ceiling in the shipped configuration (WhcHigh, bytes). Not adaptive,
 * a writer stays at its initial limit (WhcHighInit: Cyclone's 30 kB, or vsm_bus_writer_limit's):
 * callers in the receive thread write with vsm_bus_try_write, which never blocks. */
#define VSM_BUS_WHC_BYTES (4 * 1024 * 1024)

/* Wait up to timeout seconds for data on any reader. 1: something to do, 0: timed out,
 * negative: error. */
int vsm_bus_wait(vsm_bus *bus, double timeout);

/* Matched remote endpoints: readers matched to our writer of t, writers matched to our reader
 * of t (-1 where we have no such endpoint). */
int vsm_bus_matched(vsm_bus *bus, vsm_topic t, int *readers, int *writers);

/* --- who is who: participants and foreign endpoints ---------------------------------------- */

/* A participant's or endpoint's GUID, as DDS discovery names it. */
typedef struct {
  unsigned char v[16];
} vsm_guid;

#define VSM_GUID_STRLEN 36 /* "xxxxxxxx:xxxxxxxx:xxxxxxxx:xxxxxxxx" and the NUL */

/* The GUID as four groups of 8 hex digits (Cyclone's trace writes the same groups without
 * leading zeros). */
void vsm_bus_guid_str(const vsm_guid *g, char buf[VSM_GUID_STRLEN]);

/* This process's participant. */
int vsm_bus_self(vsm_bus *bus, vsm_guid *g);

/* Only inside a vsm_bus_take callback: the participant whose writer wrote the sample passed
 * (VSM_OK), or VSM_EINVAL if that writer is gone already. */
int vsm_bus_sample_origin(vsm_bus *bus, vsm_guid *g);

/* A reader or writer somewhere on the domain that would match one of run `run`'s lockstep
 * endpoints (vsm_bus_watch_run). */
typedef struct {
  vsm_topic topic;
  const char *topic_name; /* its DDS name, "vsm_state" */
  int reader;            /* 1: a reader, 0: a writer */
  vsm_guid endpoint, participant;
  const char *name;      /* the participant's entity name, "" if it has none or is unknown */
  const char *partition; /* the partition (or pattern) by which it matches */
} vsm_bus_endpoint;

/* Watch discovery for readers and writers that match run `run`'s lockstep endpoints of the
 * topics in `topics` (a mask of TICK, STATE, STAGE, REPORT: those the run has): Tick and Report
 * in "vsm.run.<run>", State and Stage in "vsm.run.<run>.n<id>" for the node ids given (an exact
 * partition name or a pattern such as "vsm.run.*"), with the same type name and QoS that match
 * (a volatile reader, a reliable writer). Discovery data arrives only when endpoints appear, so
 * this costs nothing per step; vsm_bus_wait returns when some arrives. */
int vsm_bus_watch_run(vsm_bus *bus, uint32_t run, unsigned topics, const uint32_t *ids, size_t n);

/* Call fn for each such endpoint discovered since the last call (this process's own and its
 * peers' too: the caller knows who belongs to the run). Returns how many, or a negative
 * status. */
int vsm_bus_take_endpoints(vsm_bus *bus, void (*fn)(void *ctx, const vsm_bus_endpoint *e),
                           void *ctx);

/* Stop watching (vsm_bus_watch_run): its builtin readers go, and with them their state of every
 * endpoint seen (about 0.4 MB at 118 nodes), before the run's processes leave, each leaving
 * would add a sample to them. vsm_bus_take_endpoints then says VSM_EINVAL. */
void vsm_bus_unwatch(vsm_bus *bus);

void vsm_bus_close(vsm_bus *bus);

#endif
