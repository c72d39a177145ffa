/* vsm_cli: strict number parsing for command-line flags (full string, finite, in range), so a
 * typo such as "--id 3x" is a usage error rather than a silent 3. */
#ifndef VSM_CLI_H
#define VSM_CLI_H

#include <stdint.h>

/* 0 on success; -1 if s is not an integer in [lo, hi]. */
int vsm_cli_long(const char *s, long lo, long hi, long *out);
/* 0 on success; -1 if s is not a finite number in [lo, hi]. */
int vsm_cli_double(const char *s, double lo, double hi, double *out);
/* Run id: 1..8 hex digits, not 0. */
int vsm_cli_run_id(const char *s, uint32_t *out);
/* Monotonic clock, seconds. */
double vsm_cli_now(void);

#endif
