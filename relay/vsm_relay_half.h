/* vsm_relay_half: the relay in two processes, each discovering half of a large run's nodes
 * (docs/protocol.md, section 2, "The relay's second half").
 *
 * Every node a process discovers costs it Cyclone's proxies of the node's participant and
 * endpoints (about 40 kB at 118 nodes all-to-all: bench/README.md). A bridged run's relay
 * discovers every node, so at a full domain it was the largest process. With a split
 * (run_scenario.sh --relay-split), the launcher's layout gives the relay the coordinator and
 * the first half of the nodes as peers, and names the second half ($VSM_RELAY_HALF_IDS, their
 * peers $VSM_RELAY_HALF_PEERS); those nodes get no peer. The relay forks its second half
 * before DDS starts: a participant without a participant index (the domain is full at 118
 * nodes) that reaches out to those nodes, which answer it, and that talks to the relay over a
 * socket pair, never to the coordinator:
 *   up:   its nodes' Joins, Reports, States and Stages (and each instance's end), as they come;
 *   down: the relay's Configs of its nodes, the Network, the Ticks and every Bundle.
 * It writes what comes down on the same topics, and reads what goes up, so its nodes cannot
 * tell it from the relay; the relay computes and bridges as before, for all the nodes. A
 * sample crosses the socket as the bytes of its CDR (vsm_bus_pack): one codec, the IDL's.
 * It has the relay's DDS settings (its writer limit and receive buffers: forked after they are
 * set). The relay's loss ends the half (the socket closes; PR_SET_PDEATHSIG as well); the half's
 * loss fails the relay, which the coordinator then loses. */
#ifndef VSM_RELAY_HALF_H
#define VSM_RELAY_HALF_H

#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

#include "vsm_bus.h"

typedef struct vsm_half vsm_half;

/* Before DDS starts: with $VSM_RELAY_HALF_IDS set (and the shipped configuration), fork the
 * second half and give *h; 0 and *h NULL when the run is not split; -1 with err on a bad
 * variable or a failed fork. start_timeout: the half's wait for its setup. */
int vsm_half_start(vsm_half **h, uint32_t domain, double start_timeout, char *err, size_t len);

/* The half's nodes (ids, ascending) and their number. */
size_t vsm_half_count(const vsm_half *h);
int vsm_half_serves(const vsm_half *h, uint32_t node);
pid_t vsm_half_pid(const vsm_half *h);

/* Once the run is known: the half joins run `run` for its nodes (stages: the exchange has
 * Stages). VSM_OK or a status. */
int vsm_half_setup(vsm_half *h, uint32_t run, int stages);

/* What goes down: a sample of t written (op 0), its instance unregistered (1, sample holds the
 * key), or t's writer deleted (2, sample NULL). Any thread. VSM_OK, or VSM_ELOST once the half
 * is gone. */
enum { VSM_HALF_WRITE = 0, VSM_HALF_UNREGISTER = 1, VSM_HALF_DROP = 2 };
int vsm_half_send(vsm_half *h, vsm_topic t, int op, const void *sample);

/* Once the half is gone (a send to it failed, its socket closed, it said it failed): why, a line
 * of text; NULL while it is there (and for h NULL). Any thread. */
const char *vsm_half_lost(vsm_half *h);

/* What comes up, in the half's reader thread: fn(ctx, t, sample, alive) for every sample (the
 * sample is freed after the call), fn(ctx, -1, NULL, 1) once the half is wired up (its nodes'
 * writers and readers matched), fn(ctx, -2, NULL, 0) when it is lost
 * (vsm_half_lost says why). */
typedef void (*vsm_half_fn)(void *ctx, int t, const void *sample, int alive);
int vsm_half_listen(vsm_half *h, vsm_half_fn fn, void *ctx);

/* The end: the half leaves (and says its max RSS in kB, *rss_kb, 0 if unknown); after
 * `timeout` s it is killed (by its PID) and reaped. Frees h. */
void vsm_half_end(vsm_half *h, double timeout, long *rss_kb);

#endif
