/* test_bus_config: the Cyclone configuration vsm_bus_open writes from the launcher's discovery
 * layout (transport/vsm_bus.c, docs/protocol.md section 9), without DDS: unset, it is the
 * compiled-in loopback file; VSM_DDS_INDEX/VSM_DDS_PEERS give a fixed index and peers on
 * 127.0.0.1; VSM_DDS_ADDRESS (a run across hosts) makes the interface that address's and lets
 * peers name other hosts ("A" every index there, "A:I" one index); bad values are refused
 * naming the variable; the capacity check is per host once an address is given; the lease is
 * the file's 1.5 s times $VSM_TIMEOUT_SCALE, with and without a layout. */
#include <stdlib.h>
#include <string.h>

#include "vsm_bus.h"
#include "vsm_loopback_xml.h"
#include "vsm_ports.h"
#include "vsm_test.h"

static int count(const char *s, const char *sub) {
  int n = 0;
  for (const char *p = s; (p = strstr(p, sub)); p += strlen(sub))
    n++;
  return n;
}

static void set(const char *ix, const char *peers, const char *addr) {
  if (ix) setenv("VSM_DDS_INDEX", ix, 1); else unsetenv("VSM_DDS_INDEX");
  if (peers) setenv("VSM_DDS_PEERS", peers, 1); else unsetenv("VSM_DDS_PEERS");
  if (addr) setenv("VSM_DDS_ADDRESS", addr, 1); else unsetenv("VSM_DDS_ADDRESS");
}

/* The configuration for domain d, or NULL with err. */
static char *cfg(uint32_t d, char *err, size_t len) { return vsm_bus_config_xml(d, err, len); }

static void refused(const char *ix, const char *peers, const char *addr, const char *var) {
  char err[512];
  set(ix, peers, addr);
  char *x = cfg(7, err, sizeof err);
  CHECK(!x && strstr(err, var), "index '%s' peers '%s' address '%s': want a refusal naming %s, got %s",
        ix ? ix : "-", peers ? peers : "-", addr ? addr : "-", var, x ? "a configuration" : err);
  free(x);
}

int main(void) {
  char err[512], want[128];
  unsetenv("VSM_DDS_HEARTBEAT_MS");
  unsetenv("VSM_DDS_TRACE");
  unsetenv("VSM_TIMEOUT_SCALE"); /* the sanitized pass sets it; its lease is checked below */
  /* no layout: the shipped file, unchanged */
  set(NULL, NULL, NULL);
  char *x = cfg(7, err, sizeof err);
  CHECK(x && !strcmp(x, vsm_loopback_xml), "no layout: the compiled-in configuration (%s)", x ? "differs" : err);
  free(x);

  /* a single-host layout: as before, every peer on 127.0.0.1, interface lo */
  set("5", "0,3,*", NULL);
  x = cfg(7, err, sizeof err);
  CHECK(x != NULL, "single host: %s", err);
  if (x) {
    CHECK(strstr(x, "<ParticipantIndex>5</ParticipantIndex>"), "single host: index 5");
    CHECK(strstr(x, "<NetworkInterface name=\"lo\"/>"), "single host: interface lo");
    snprintf(want, sizeof want, "<Peer address=\"127.0.0.1:%ld\"/>", vsm_ports_discovery(7, 0));
    CHECK(strstr(x, want), "single host: %s", want);
    snprintf(want, sizeof want, "<Peer address=\"127.0.0.1:%ld\"/>", vsm_ports_discovery(7, 3));
    CHECK(strstr(x, want), "single host: %s", want);
    CHECK(count(x, "<Peer address=\"127.0.0.1\"/>") == 1, "single host: * is every index of 127.0.0.1");
    CHECK(count(x, "<Peer ") == 3, "single host: 3 peers, got %d", count(x, "<Peer "));
  }
  free(x);

  /* across hosts: this host 10.231.99.2, peers here and on two other hosts */
  set("117", "116,10.231.99.1:119,10.231.99.3:118,10.231.99.3", "10.231.99.2");
  x = cfg(7, err, sizeof err);
  CHECK(x != NULL, "across hosts: %s", err);
  if (x) {
    CHECK(strstr(x, "<ParticipantIndex>117</ParticipantIndex>"), "across hosts: index 117");
    CHECK(strstr(x, "<NetworkInterface address=\"10.231.99.2\"/>") && !strstr(x, "name=\"lo\""),
          "across hosts: the interface is 10.231.99.2's, not lo");
    CHECK(!strstr(x, "<Peer address=\"127."), "across hosts: no loopback peer");
    snprintf(want, sizeof want, "<Peer address=\"10.231.99.2:%ld\"/>", vsm_ports_discovery(7, 116));
    CHECK(strstr(x, want), "across hosts: a plain index is on this host: %s", want);
    snprintf(want, sizeof want, "<Peer address=\"10.231.99.1:%ld\"/>", vsm_ports_discovery(7, 119));
    CHECK(strstr(x, want), "across hosts: %s", want);
    snprintf(want, sizeof want, "<Peer address=\"10.231.99.3:%ld\"/>", vsm_ports_discovery(7, 118));
    CHECK(strstr(x, want), "across hosts: %s", want);
    CHECK(strstr(x, "<Peer address=\"10.231.99.3\"/>"), "across hosts: A alone is every index of A");
    CHECK(count(x, "<Peer ") == 4, "across hosts: 4 peers, got %d", count(x, "<Peer "));
    CHECK(strstr(x, "<AllowMulticast>false</AllowMulticast>") && strstr(x, "<LeaseDuration>1.5s"),
          "across hosts: the rest of the shipped configuration stays");
  }
  free(x);
  /* the coordinator's: * is every index of its own host */
  set("119", "*,10.231.99.2,10.231.99.3", "10.231.99.1");
  x = cfg(7, err, sizeof err);
  CHECK(x && strstr(x, "<Peer address=\"10.231.99.1\"/>") && count(x, "<Peer ") == 3,
        "coordinator across hosts: every index of 3 hosts (%s)", x ? x : err);
  free(x);

  /* refusals, each naming its variable */
  refused("5", "1,10.0.0.2:3", NULL, "VSM_DDS_PEERS"); /* an address needs VSM_DDS_ADDRESS */
  refused("5", "1,10.0.0:3", "10.0.0.1", "VSM_DDS_PEERS");
  refused("5", "1,10.0.0.2:120", "10.0.0.1", "VSM_DDS_PEERS");
  refused("5", "1,10.0.0.2:", "10.0.0.1", "VSM_DDS_PEERS");
  refused("5", "1,,2", "10.0.0.1", "VSM_DDS_PEERS");
  refused("5", "1,host2:4", "10.0.0.1", "VSM_DDS_PEERS");
  refused("5", "1", "10.0.0.256", "VSM_DDS_ADDRESS");
  refused("5", "1", "eth0", "VSM_DDS_ADDRESS");
  refused(NULL, "1", "10.0.0.1", "VSM_DDS_INDEX");
  refused("120", "1", "10.0.0.1", "VSM_DDS_INDEX");

  /* capacity: one domain holds 118 nodes on one host; across hosts the launcher checks */
  set(NULL, NULL, NULL);
  unsetenv("CYCLONEDDS_URI");
  CHECK(vsm_bus_check_capacity(118, err, sizeof err) == 0, "118 nodes fit one host");
  CHECK(vsm_bus_check_capacity(150, err, sizeof err) != 0 && strstr(err, "118"), "150 do not: %s", err);
  setenv("VSM_DDS_ADDRESS", "10.0.0.1", 1);
  CHECK(vsm_bus_check_capacity(150, err, sizeof err) == 0, "150 nodes across hosts: %s", err);
  unsetenv("VSM_DDS_ADDRESS");

  /* the lease: 1.5 s in the file, scaled by VSM_TIMEOUT_SCALE like every default deadline */
  CHECK(strstr(vsm_loopback_xml, "<LeaseDuration>1.5s</LeaseDuration>"), "the shipped file's lease is 1.5 s");
  CHECK(vsm_bus_lease_s() == 1.5, "unscaled lease 1.5 s (got %g)", vsm_bus_lease_s());
  setenv("VSM_TIMEOUT_SCALE", "3", 1);
  CHECK(vsm_bus_lease_s() == 4.5, "VSM_TIMEOUT_SCALE=3: lease 4.5 s (got %g)", vsm_bus_lease_s());
  for (int layout = 0; layout < 2; layout++) {
    set(layout ? "5" : NULL, layout ? "0,*" : NULL, NULL);
    x = cfg(7, err, sizeof err);
    CHECK(x && strstr(x, "<LeaseDuration>4500ms</LeaseDuration>") && count(x, "<LeaseDuration>") == 1,
          "VSM_TIMEOUT_SCALE=3, %s: one lease of 4500 ms (%s)", layout ? "a layout" : "no layout",
          x ? "not found" : err);
    free(x);
  }
  setenv("VSM_TIMEOUT_SCALE", "0.5", 1);
  set(NULL, NULL, NULL);
  x = cfg(7, err, sizeof err);
  CHECK(x && strstr(x, "<LeaseDuration>750ms</LeaseDuration>"), "VSM_TIMEOUT_SCALE=0.5: a 750 ms lease");
  free(x);
  unsetenv("VSM_TIMEOUT_SCALE");

  /* the ephemeral port range: with Linux's default 32768-60999 the shipped 120 indices of
   * domains 0-100 and 215-229 stay clear of it, 101-214 do not */
  long lo, hi;
  const int eph100 = vsm_ports_ephemeral_overlap(100, 120, &lo, &hi);
  CHECK(lo > 0 && lo <= hi, "the ephemeral range is read (%ld-%ld)", lo, hi);
  if (lo == 32768 && hi == 60999) {
    CHECK(!eph100, "domain 100 is clear of 32768-60999");
    CHECK(vsm_ports_ephemeral_overlap(101, 120, &lo, &hi), "domain 101's top index is not");
    CHECK(!vsm_ports_ephemeral_overlap(101, 50, &lo, &hi), "domain 101's first 50 indices are");
    CHECK(vsm_ports_ephemeral_overlap(125, 2, &lo, &hi), "domain 125 is not");
    CHECK(vsm_ports_ephemeral_overlap(214, 120, &lo, &hi), "domain 214 is not");
    CHECK(!vsm_ports_ephemeral_overlap(215, 120, &lo, &hi), "domain 215 is");
  }
  CHECK(vsm_ports_highest_below(120, 32768) == 100, "120 indices: domain 100 is the highest below 32768 (got %ld)",
        vsm_ports_highest_below(120, 32768));
  CHECK(vsm_ports_discovery(vsm_ports_highest_below(120, 32768), 119) + 1 < 32768 &&
            vsm_ports_discovery(vsm_ports_highest_below(120, 32768) + 1, 119) + 1 >= 32768,
        "the highest domain below is the boundary");
  /* the trace history per node (vsm_trace_depth): VSM_TRACE_ROWS over all nodes, within
   * [VSM_TRACE_MIN_DEPTH, VSM_TRACE_DEPTH] */
  const size_t ns[] = {0, 1, 3, 4, 5, 24, 54, 64, 118};
  const unsigned want_depth[] = {256, 256, 256, 256, 204, 42, 18, 16, 8};
  for (size_t k = 0; k < sizeof ns / sizeof ns[0]; k++)
    CHECK(vsm_trace_depth(ns[k]) == want_depth[k], "trace history of %zu nodes: want %u rows per node, got %u",
          ns[k], want_depth[k], vsm_trace_depth(ns[k]));
  return vsm_test_done();
}
