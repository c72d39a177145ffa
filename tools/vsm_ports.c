/* vsm-ports: which DDS participant indices of a domain are taken, for launchers (core/vsm_ports:
 * the port mapping in one place). run_scenario.sh asks it for a free block of indices to give
 * a run's processes, and how many of them are bound once they start. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>

#include "vsm_cli.h"
#include "vsm_log.h"
#include "vsm_ports.h"

#define N_INDEX 120 /* participant indices 0..119 of the shipped configuration */

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-ports [--domain D] (--free N | --bound BASE N | --port I)\n"
          "The participant indices of DDS domain D (0..%d, as the shipped loopback configuration\n"
          "maps them to ports: 7400 + 250 D + 10 + 2 I) that some process has bound.\n"
          "  -d, --domain D   DDS domain id (default $VSM_DOMAIN or 0)\n"
          "  -f, --free N     print the highest base B whose indices B..B+N-1 are all free\n"
          "                   (exit 1, printing nothing, when there is none)\n"
          "  -b, --bound B N  print how many of the indices B..B+N-1 are bound\n"
          "  -p, --port I     print index I's discovery port\n"
          "  -h, --help       this text\n"
          "Exit status: 0 ok, 1 no free block (or the kernel's port table unreadable), 2 usage.\n",
          N_INDEX - 1);
}

static int count_arg(const char *flag, const char *s, long lo, long hi, long *v) {
  if (vsm_cli_long(s, lo, hi, v) == 0)
    return 0;
  VSM_ERROR("%s must be an integer in [%ld, %ld] (got '%s')", flag, lo, hi, s);
  return -1;
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-ports", VSM_LOG_INFO);
  static const struct option opts[] = {{"domain", required_argument, NULL, 'd'},
                                       {"free", required_argument, NULL, 'f'},
                                       {"bound", required_argument, NULL, 'b'},
                                       {"port", required_argument, NULL, 'p'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  uint32_t domain = 0;
  vsm_cli_flags fl = {.shortopts = ":d:f:b:p:h", .longopts = opts, .domain = &domain, .operands = 1};
  char err[512];
  int c, mode = 0;
  long a = 0, n = 0;
  while ((c = vsm_cli_getopt(argc, argv, &fl, err, sizeof err)) != -1) {
    switch (c) {
    case 'f':
      if (count_arg("--free", optarg, 1, N_INDEX, &n) != 0)
        return 2;
      mode = 'f';
      break;
    case 'b':
      if (count_arg("--bound", optarg, 0, N_INDEX - 1, &a) != 0)
        return 2;
      mode = 'b';
      break;
    case 'p':
      if (count_arg("--port", optarg, 0, N_INDEX - 1, &a) != 0)
        return 2;
      mode = 'p';
      break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2;
    }
  }
  if (mode == 'b') { /* --bound BASE N: N is the operand */
    if (optind != argc - 1) {
      VSM_ERROR("--bound needs BASE and N (see --help)");
      return 2;
    }
    if (count_arg("--bound's N", argv[optind], 1, N_INDEX - a, &n) != 0)
      return 2;
  } else if (optind < argc) {
    VSM_ERROR("unexpected argument '%s' (see --help)", argv[optind]);
    return 2;
  }
  if (!mode) {
    VSM_ERROR("one of --free, --bound, --port is required (see --help)");
    return 2;
  }
  if (mode == 'p') {
    printf("%ld\n", vsm_ports_discovery(domain, a));
    return 0;
  }
  unsigned char bound[N_INDEX];
  if (vsm_ports_bound(domain, bound, N_INDEX) != 0) {
    VSM_ERROR("cannot read the kernel's UDP port table (/proc/net/udp)");
    return 1;
  }
  if (mode == 'b') {
    long k = 0;
    for (long i = a; i < a + n; i++)
      k += bound[i];
    printf("%ld\n", k);
    return 0;
  }
  const long base = vsm_ports_free_block(bound, N_INDEX, (size_t)n);
  if (base < 0)
    return 1;
  printf("%ld\n", base);
  return 0;
}
