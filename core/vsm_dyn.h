/* vsm_dyn: the generators' dynamic data for cases whose MATPOWER file has no mpc.gen_dyn,
 * from a CSV file (vsm-grid --dyn) or estimated by a rule (vsm-grid --dyn-rule).
 *
 * The CSV: a header "bus,xd_prime,H,D" (optional), then one row per generator bus (x'_d in
 * pu, H in s, D in pu); blank lines and lines starting with '#' are skipped. The reader checks
 * the file's form (four finite numbers a row, integer bus numbers, each bus once); vsm_case
 * checks the values against the case. Every error is one line "<file>:<line>: <problem>".
 *
 * The rule "nishikawa-motter" is the default estimate of T. Nishikawa and A. E. Motter,
 * "Comparative analysis of existing models for power-grid synchronization", New J. Phys. 17
 * 015012 (2015), for generators without machine data, from the unit's active power Pg in MW:
 *   x'_d = min(1, 92.8 |Pg|^-1.3) pu (on the case's base; 1 pu at Pg = 0),
 *   H = max(0.1, 0.04 |Pg|) s,  D = 50 pu.
 * vsm_case applies it to the Pg after the power flow (the slack unit's solved output). */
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

/* A rule that estimates x'_d, H and D from Pg, for the generators without machine data. */
typedef enum {
  VSM_DYN_RULE_NONE = 0,         /* no estimate: every generator needs its data */
  VSM_DYN_RULE_NISHIKAWA_MOTTER, /* "nishikawa-motter" (see the top of this file) */
} vsm_dyn_rule;

/* The rules' names as a flag takes them, for messages and --help. */
#define VSM_DYN_RULE_NAMES "none, nishikawa-motter"

/* A rule by its name ("none", "nishikawa-motter"): VSM_OK, or VSM_EINVAL for another name. */
int vsm_dyn_rule_parse(const char *name, vsm_dyn_rule *rule);
/* The name of a rule ("?" for a value that is none). */
const char *vsm_dyn_rule_name(vsm_dyn_rule rule);
/* The rule's x'_d (pu), H (s) and D (pu) for a unit of active power Pg (MW, either sign: the
 * rule uses |Pg|). VSM_OK, or VSM_EINVAL for VSM_DYN_RULE_NONE, an unknown rule or a Pg that is
 * not finite (outputs untouched). */
int vsm_dyn_estimate(vsm_dyn_rule rule, double Pg, double *xd, double *H, double *D);

#endif
