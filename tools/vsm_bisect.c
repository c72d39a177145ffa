/* vsm-bisect: the decisions of delay_sweep.sh --critical. Given the search bound in steps and
 * the results so far (in the order they were run), it prints the one next thing to do, so the
 * script only runs the runs and keeps the list (numerics/vsm_bisect.h has the rule):
 *   next N          run the delay of N steps next (the bound, then 0)
 *   next N LO HI    run N = (LO + HI) / 2 next; LO is stable, HI unstable
 *   none            stable at the bound: no critical delay in [0, bound]
 *   bound           unstable at the bound, which is 0: the critical delay is 0
 *   zero            unstable without delay: the critical delay is 0
 *   found LO HI     stable at LO, unstable at HI = LO + 1: the critical delay is HI
 * Exit 0 ok, 2 on a usage error or a result that is not the run the search asked for. */
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_bisect.h"
#include "vsm_cli.h"
#include "vsm_log.h"
#include "vsm_status.h"

#define MAX_RESULTS 4096 /* far above the 2 + log2(steps) runs of a search */

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-bisect MAX_STEPS [N:stable|N:unstable]...\n"
          "The next step of the search for the smallest delay (whole steps of dt) at which a\n"
          "run is unstable, over [0, MAX_STEPS], after the results so far (each the delay in\n"
          "steps and whether that run was stable, in the order they were run): the bound\n"
          "first, then 0, then the midpoint of the bracket until it is one step wide. Prints\n"
          "one line:\n"
          "  next N          run the delay of N steps next\n"
          "  next N LO HI    run N, the midpoint of the bracket (LO stable, HI unstable)\n"
          "  none            stable at the bound: no critical delay in [0, MAX_STEPS]\n"
          "  bound           unstable at the bound, which is 0: the critical delay is 0\n"
          "  zero            unstable without delay: the critical delay is 0\n"
          "  found LO HI     stable at LO, unstable at HI = LO + 1: the critical delay is HI\n"
          "  -h, --help      this text\n"
          "Exit status: 0 ok, 2 usage error or a result that is not the run the search asked\n"
          "for.\n");
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-bisect", VSM_LOG_INFO);
  static const struct option opts[] = {{"help", no_argument, NULL, 'h'}, {NULL, 0, NULL, 0}};
  char err[1024];
  int c;
  while ((c = vsm_cli_options(argc, argv, "+:h", opts, err, sizeof err)) != -1) {
    switch (c) {
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }
  if (vsm_cli_operands(argc, 1, -1, "MAX_STEPS and the results so far", err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  argc -= optind - 1; /* argv[1] is MAX_STEPS */
  argv += optind - 1;
  long max_steps;
  if (vsm_cli_long(argv[1], 0, LONG_MAX / 2, &max_steps) != 0) { /* (lo + hi) cannot overflow */
    VSM_ERROR("MAX_STEPS must be a non-negative integer (got '%s')", argv[1]);
    return 2;
  }
  size_t n = (size_t)argc - 2;
  if (n > MAX_RESULTS) {
    VSM_ERROR("at most %d results (got %zu)", MAX_RESULTS, n);
    return 2;
  }
  static long steps[MAX_RESULTS];
  static bool stable[MAX_RESULTS];
  for (size_t i = 0; i < n; i++) {
    const char *a = argv[i + 2], *colon = strchr(a, ':');
    char num[32];
    size_t len = colon ? (size_t)(colon - a) : 0;
    if (!colon || len == 0 || len >= sizeof num ||
        (strcmp(colon + 1, "stable") != 0 && strcmp(colon + 1, "unstable") != 0)) {
      VSM_ERROR("a result is N:stable or N:unstable (got '%s')", a);
      return 2;
    }
    memcpy(num, a, len);
    num[len] = '\0';
    if (vsm_cli_long(num, 0, max_steps, &steps[i]) != 0) {
      VSM_ERROR("a result's delay is an integer in [0, MAX_STEPS = %ld] (got '%s')", max_steps, a);
      return 2;
    }
    stable[i] = strcmp(colon + 1, "stable") == 0;
  }
  vsm_bisect_step s;
  if (vsm_bisect_next(max_steps, n, steps, stable, &s) != VSM_OK) {
    VSM_ERROR("the results are not the runs the search asks for (the bound %ld, then 0, then "
              "each bracket's midpoint, and none after the end)",
              max_steps);
    return 2;
  }
  switch (s.kind) {
  case VSM_BISECT_RUN:
    if (s.bracket)
      printf("next %ld %ld %ld\n", s.next, s.lo, s.hi);
    else
      printf("next %ld\n", s.next);
    break;
  case VSM_BISECT_NONE: printf("none\n"); break;
  case VSM_BISECT_AT_BOUND: printf("bound\n"); break;
  case VSM_BISECT_AT_ZERO: printf("zero\n"); break;
  case VSM_BISECT_FOUND: printf("found %ld %ld\n", s.lo, s.hi); break;
  }
  if (fflush(stdout) != 0) {
    VSM_ERROR("cannot write the output");
    return 2;
  }
  return 0;
}
