/* vsm_cli: strict flag value parsing; see vsm_cli.h. */
#include "vsm_cli.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <time.h>

int vsm_cli_long(const char *s, long lo, long hi, long *out) {
  if (!s || !*s)
    return -1;
  char *end;
  errno = 0;
  long v = strtol(s, &end, 10);
  if (errno || *end || v < lo || v > hi)
    return -1;
  *out = v;
  return 0;
}

int vsm_cli_double(const char *s, double lo, double hi, double *out) {
  if (!s || !*s)
    return -1;
  char *end;
  errno = 0;
  double v = strtod(s, &end);
  if (errno || *end || !isfinite(v) || v < lo || v > hi)
    return -1;
  *out = v;
  return 0;
}

int vsm_cli_run_id(const char *s, uint32_t *out) {
  if (!s || !*s)
    return -1;
  int n = 0;
  for (const char *c = s; *c; c++, n++) {
    if (!((*c >= '0' && *c <= '9') || (*c >= 'a' && *c <= 'f') || (*c >= 'A' && *c <= 'F')))
      return -1;
  }
  if (n > 8)
    return -1;
  unsigned long v = strtoul(s, NULL, 16);
  if (v == 0)
    return -1;
  *out = (uint32_t)v;
  return 0;
}

double vsm_cli_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
