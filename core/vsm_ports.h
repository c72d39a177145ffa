/* vsm_ports: where a DDS participant listens, in one place. Cyclone's default port mapping
 * puts participant index i of domain d at the unicast discovery port 7400 + 250 d + 10 + 2 i
 * (and its data port one above): PortBase 7400, DomainGain 250, ParticipantGain 2, offset d1
 * 10. The transport writes each process's discovery peers with it (vsm_bus), and the launcher
 * asks `vsm-ports` which indices of a domain are taken before it hands out a block of them
 * (run_scenario.sh). No DDS here: the formula, and the kernel's table of bound UDP ports. */
#ifndef VSM_PORTS_H
#define VSM_PORTS_H

#include <stddef.h>
#include <stdint.h>

/* The unicast discovery port of participant index i on domain d. */
long vsm_ports_discovery(uint32_t domain, long index);

/* Which participant indices 0..n-1 of `domain` have a port bound by some process (either of
 * the two ports of an index), from /proc/net/udp and /proc/net/udp6: bound[i] = 1 or 0.
 * Returns 0, or -1 when neither table can be read (bound all 0). */
int vsm_ports_bound(uint32_t domain, unsigned char *bound, size_t n);

/* The highest base b with indices b .. b + count - 1 all free and b + count <= n (the top of
 * the range: tools started by hand take the lowest free indices), or -1. */
long vsm_ports_free_block(const unsigned char *bound, size_t n, size_t count);

/* This machine's ephemeral port range (/proc/sys/net/ipv4/ip_local_port_range; Linux's default
 * 32768-60999 when it cannot be read), from which the kernel picks the port of every socket bound
 * to port 0 (Cyclone binds each participant's transmit socket so). 1 if the ports of participant
 * indices 0..n-1 of `domain` reach into it (then another process's socket can take a port an
 * index needs, at random: with the shipped 120 indices and Linux's default range, domains 101
 * to 214 do), 0 if not; *lo and *hi get the range either way. */
int vsm_ports_ephemeral_overlap(uint32_t domain, long n, long *lo, long *hi);
/* The highest domain whose indices 0..n-1 all lie below port lo (100 for 120 indices below
 * 32768), or -1. */
long vsm_ports_highest_below(long n, long lo);

#endif
