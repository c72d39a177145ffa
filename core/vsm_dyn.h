/* vsm_dyn: the generators' dynamic data from a CSV file (vsm-grid --dyn), for cases whose
 * MATPOWER file has no mpc.gen_dyn: a header "bus,xd_prime,H,D" (optional), then one row per
 * generator bus (x'_d in pu, H in s, D in pu); blank lines and lines starting with '#' are
 * skipped. The reader checks the file's form (four finite numbers a row, integer bus numbers,
 * each bus once); vsm_case checks the values against the case. Every error is one line
 * "<file>:<line>: <problem>". */
#ifndef VSM_DYN_H
#define VSM_DYN_H

#include <stddef.h>

typedef struct {
  char *path;        /* label in messages */
  size_t n;          /* rows */
  unsigned *bus;     /* [n] bus numbers */
  double *xd, *H, *D; /* [n] pu, s, pu */
  int *line;         /* [n] line of each row */
} vsm_dyn;

/* Parse a dynamic-data CSV text; label names it in messages. VSM_OK, or VSM_EINVAL /
 * VSM_ENOMEM with one line in err and *d zeroed. Release with vsm_dyn_free(). */
int vsm_dyn_parse(const char *text, size_t len, const char *label, vsm_dyn *d, char *err,
                  size_t errlen);
/* Read a file and parse it (VSM_EIO when it cannot be read). */
int vsm_dyn_load(const char *path, vsm_dyn *d, char *err, size_t errlen);
void vsm_dyn_free(vsm_dyn *d);

#endif
