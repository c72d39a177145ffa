/* vsm_ports: the port mapping and the bound-port table; see vsm_ports.h. */
#include "vsm_ports.h"

#include <stdio.h>
#include <string.h>

long vsm_ports_discovery(uint32_t domain, long index) { return 7400 + 250L * (long)domain + 10 + 2 * index; }

/* Mark the indices whose ports /proc/net/udp[6] lists (the local address's port, hex). */
static int scan(const char *path, uint32_t domain, unsigned char *bound, size_t n) {
  FILE *f = fopen(path, "r");
  if (!f)
    return -1;
  char line[512];
  const long lo = vsm_ports_discovery(domain, 0);
  if (!fgets(line, sizeof line, f)) { /* the header */
    fclose(f);
    return 0;
  }
  while (fgets(line, sizeof line, f)) {
    char local[128];
    if (sscanf(line, "%*s %127s", local) != 1)
      continue;
    const char *colon = strrchr(local, ':');
    unsigned port;
    if (!colon || sscanf(colon + 1, "%x", &port) != 1)
      continue;
    const long off = (long)port - lo;
    if (off >= 0 && (size_t)(off / 2) < n)
      bound[off / 2] = 1;
  }
  fclose(f);
  return 0;
}

int vsm_ports_bound(uint32_t domain, unsigned char *bound, size_t n) {
  memset(bound, 0, n);
  const int a = scan("/proc/net/udp", domain, bound, n);
  const int b = scan("/proc/net/udp6", domain, bound, n);
  return a == 0 || b == 0 ? 0 : -1;
}

long vsm_ports_free_block(const unsigned char *bound, size_t n, size_t count) {
  if (count == 0 || count > n)
    return -1;
  for (long b = (long)(n - count); b >= 0; b--) {
    size_t i = 0;
    while (i < count && !bound[(size_t)b + i])
      i++;
    if (i == count)
      return b;
  }
  return -1;
}

int vsm_ports_ephemeral_overlap(uint32_t domain, long n, long *lo, long *hi) {
  *lo = 32768, *hi = 60999;
  FILE *f = fopen("/proc/sys/net/ipv4/ip_local_port_range", "r");
  if (f) {
    long a, b;
    if (fscanf(f, "%ld %ld", &a, &b) == 2 && a > 0 && a <= b)
      *lo = a, *hi = b;
    fclose(f);
  }
  const long first = vsm_ports_discovery(domain, 0), last = vsm_ports_discovery(domain, n - 1) + 1;
  return n > 0 && first <= *hi && last >= *lo;
}

long vsm_ports_highest_below(long n, long lo) {
  const long top = vsm_ports_discovery(0, n > 0 ? n - 1 : 0) + 1; /* the last data port, domain 0 */
  return top < lo ? (lo - 1 - top) / 250 : -1;
}
