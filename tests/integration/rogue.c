/* rogue: a misbehaving participant for the fault tests. It joins a run's partition and, for
 * DURATION seconds, publishes samples a real run must drop and never use: Reports and States
 * stamped with another run id, for an unknown node, for steps far in the future or the past,
 * and with non-finite values; and Ticks of another run.
 *   rogue --run HEX --domain D [--duration S] [--node ID]   (node: a real neighbour id to spoof) */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "vsm_bus.h"
#include "vsm_cli.h"
#include "vsm_status.h"

int main(int argc, char **argv) {
  uint32_t run = 0;
  long domain = 0, node = 2;
  double duration = 3.0;
  int c;
  while ((c = getopt(argc, argv, "r:d:t:n:")) != -1) {
    switch (c) {
    case 'r':
      if (vsm_cli_run_id(optarg, &run) != 0)
        return 2;
      break;
    case 'd':
      if (vsm_cli_long(optarg, 0, 229, &domain) != 0)
        return 2;
      break;
    case 't':
      if (vsm_cli_double(optarg, 0.1, 60, &duration) != 0)
        return 2;
      break;
    case 'n':
      if (vsm_cli_long(optarg, 1, 1000000, &node) != 0)
        return 2;
      break;
    default: return 2;
    }
  }
  if (!run) {
    fprintf(stderr, "rogue: -r RUN is required\n");
    return 2;
  }
  vsm_bus *bus = NULL;
  int rc = vsm_bus_open(&bus, (uint32_t)domain, "rogue", 0, 0);
  if (rc == VSM_OK)
    rc = vsm_bus_join_run(bus, run, 0, VSM_BIT(VSM_TOPIC_REPORT) | VSM_BIT(VSM_TOPIC_TICK));
  if (rc == VSM_OK) /* publish States where node `node`'s neighbours listen */
    rc = vsm_bus_route_node(bus, run, (uint32_t)node, NULL, 0, 0, VSM_BIT(VSM_TOPIC_STATE));
  if (rc != VSM_OK) {
    fprintf(stderr, "rogue: cannot open DDS: %s\n", vsm_strstatus(rc));
    vsm_bus_close(bus);
    return 1;
  }
  /* publish once the run's coordinator reads our Reports (a sample written before the match
   * reaches nobody: on a loaded machine discovery can take longer than DURATION), at most 20 s */
  for (double t_match = vsm_cli_now() + 20.0; vsm_cli_now() < t_match;) {
    int r = 0, w = 0;
    if (vsm_bus_matched(bus, VSM_TOPIC_REPORT, &r, &w) == VSM_OK && r > 0)
      break;
    struct timespec ts = {0, 20 * 1000 * 1000};
    nanosleep(&ts, NULL);
  }
  const double end = vsm_cli_now() + duration;
  unsigned long sent = 0;
  vsm_Row row = {0.1, 0.2, 0.0, 0.0, 0.0}, bad = {NAN, INFINITY, 0.0, 0.0, 0.0};
  while (vsm_cli_now() < end) {
    vsm_Report reps[] = {
        {run + 1, (uint32_t)node, 100, {1, 1, &row, false}},  /* another run's id */
        {run, 99, 100, {1, 1, &row, false}},                  /* unknown node */
        {run, (uint32_t)node, 1000000000, {1, 1, &row, false}}, /* far future */
        {run, (uint32_t)node, -5, {1, 1, &row, false}},        /* the past */
        {run, (uint32_t)node, 200, {1, 1, &bad, false}},       /* non-finite */
    };
    for (size_t k = 0; k < sizeof reps / sizeof reps[0]; k++)
      sent += vsm_bus_write(bus, VSM_TOPIC_REPORT, &reps[k]) == VSM_OK;
    vsm_State sts[] = {{run + 1, (uint32_t)node, 10, 0.3, 0.1, 0.0, 0.0, 0.0},
                       {run, (uint32_t)node, 1000000000, 0.3, 0.1, 0.0, 0.0, 0.0},
                       {run, (uint32_t)node, 50, NAN, 0.0, 0.0, 0.0, 0.0}};
    for (size_t k = 0; k < sizeof sts / sizeof sts[0]; k++)
      sent += vsm_bus_write(bus, VSM_TOPIC_STATE, &sts[k]) == VSM_OK;
    double wref[3] = {0.5, 0.5, 0.5};
    vsm_Tick t;
    memset(&t, 0, sizeof t);
    t.run = run + 1;
    t.step = 0;
    t.count = 1;
    t.omega_ref._buffer = wref;
    t.omega_ref._length = t.omega_ref._maximum = 3;
    t.reason = "";
    t.final_step = -1;
    sent += vsm_bus_write(bus, VSM_TOPIC_TICK, &t) == VSM_OK;
    struct timespec ts = {0, 20 * 1000 * 1000};
    nanosleep(&ts, NULL);
  }
  printf("rogue: sent %lu samples\n", sent);
  vsm_bus_close(bus);
  return 0;
}
