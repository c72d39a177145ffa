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

#endif
