/* vsm_case: MATPOWER case files (format version 2) and the generators' dynamic data, read
 * and turned into the swing network of the generators (numerics/vsm_grid.h does the maths).
 *
 * The reader takes the subset of MATLAB a case file uses: a `function mpc = caseN` header,
 * `%` comments, `...` continuations, scalars (`mpc.baseMVA = 100;`), strings
 * (`mpc.version = '2';`), matrices `mpc.X = [ ... ];` with rows separated by `;` and/or new
 * lines and entries by blanks or commas, and cell arrays `{ ... }` (skipped). It keeps
 * mpc.baseMVA, mpc.ref_freq (default 60 Hz), mpc.bus, mpc.gen, mpc.branch and mpc.gen_dyn
 * (one row [x'_d H D] per mpc.gen row, the layout of the Nishikawa-Motter data sets); other
 * fields (gencost, areas, bus_name, ...) are read and ignored. Every error is one line
 * "<file>:<line>: <problem>", e.g.
 *   case39.m:57: mpc.branch row has 12 columns, expected at least 13
 * Out-of-service generators and branches, isolated buses (type 4) and what hangs on them are
 * skipped, each reported through the note callback. */
#ifndef VSM_CASE_H
#define VSM_CASE_H

#include <complex.h>
#include <stdbool.h>
#include <stddef.h>

#include "vsm_grid.h"

typedef struct {
  bool present;
  int line;      /* line of "mpc.X =" */
  size_t rows;   /* data rows */
  size_t cols;   /* entries per row (the rows are rectangular) */
  double *v;     /* [rows*cols], row-major */
  int *row_line; /* [rows] line where each row starts */
} vsm_case_matrix;

typedef struct {
  char *path;          /* label in messages */
  int lines;           /* lines in the file */
  double baseMVA;      /* MVA */
  int baseMVA_line;    /* 0 when absent */
  double ref_freq;     /* Hz, 60 when absent */
  vsm_case_matrix bus, gen, branch, gen_dyn;
} vsm_case;

/* Dynamic data from a CSV file "bus,xd_prime,H,D" (one row per generator bus). */
typedef struct {
  char *path;
  size_t n;
  unsigned *bus;  /* bus numbers */
  double *xd, *H, *D;
  int *line;
} vsm_case_dyn;

/* Receives the notes about what was skipped or assumed (one line each, no newline). */
typedef void (*vsm_case_note_fn)(void *ctx, const char *msg);

/* Parse a case file's text; label names it in messages. VSM_OK, or VSM_EINVAL / VSM_ENOMEM
 * with one line in err and *c zeroed. Release with vsm_case_free(). */
int vsm_case_parse(const char *text, size_t len, const char *label, vsm_case *c, char *err,
                   size_t errlen);
/* Read a file and parse it (VSM_EIO when it cannot be read). */
int vsm_case_load(const char *path, vsm_case *c, char *err, size_t errlen);
void vsm_case_free(vsm_case *c);

/* Read a dynamic-data CSV file (header "bus,xd_prime,H,D", then one row per bus). */
int vsm_case_dyn_load(const char *path, vsm_case_dyn *d, char *err, size_t errlen);
int vsm_case_dyn_parse(const char *text, size_t len, const char *label, vsm_case_dyn *d,
                       char *err, size_t errlen);
void vsm_case_dyn_free(vsm_case_dyn *d);

/* The network: in-service buses, branches and generators as numerics types, with the bus
 * numbers and source lines kept for messages. */
typedef struct {
  vsm_grid g;
  unsigned *bus_id;  /* [g.nb] MATPOWER bus numbers */
  int *bus_line;     /* [g.nb] */
  int *gen_line;     /* [g.ng] line of the mpc.gen row */
  size_t *gen_row;   /* [g.ng] row index in mpc.gen */
} vsm_case_net;

/* Build the network from the case and the dynamic data (dyn may be NULL: then mpc.gen_dyn is
 * required; when both are given, dyn wins, with a note). Validates the bus numbers and types,
 * the branches' and generators' buses, x'_d > 0, H > 0, D >= 0, one generator per bus, a
 * reference bus, positive baseMVA and ref_freq, and that the network is not islanded.
 * VSM_OK or VSM_EINVAL / VSM_ENOMEM with one line in err. Release with vsm_case_net_free(). */
int vsm_case_network(const vsm_case *c, const vsm_case_dyn *dyn, vsm_case_net *net,
                     vsm_case_note_fn note, void *note_ctx, char *err, size_t errlen);
void vsm_case_net_free(vsm_case_net *net);

/* The generators' swing network. */
typedef struct {
  size_t n;
  unsigned *id;          /* [n] node ids: the generators' bus numbers */
  double complex *E;     /* [n] internal EMFs, pu */
  double complex *Yred;  /* [n*n] reduced admittance, pu */
  double *K, *phi;       /* [n*n] coupling (pu) and phase (rad), zero diagonal */
  double *P, *M, *D;     /* [n] pu, pu s^2/rad, pu s/rad */
  double mismatch_case;  /* largest bus power mismatch of the case's solution, pu */
  unsigned mismatch_bus; /* bus number where it is largest */
  double mismatch;       /* the same after the power flow (= mismatch_case without it) */
  int pf_iterations;     /* Newton iterations (-1: not run) */
} vsm_case_swing;

#define VSM_CASE_MAX_MISMATCH 1e-3 /* pu: a case's own solution is accepted up to this */

/* Ybus, the mismatch of the case's solution (refused above VSM_CASE_MAX_MISMATCH unless
 * solve_pf, which first runs the Newton-Raphson power flow, Q limits ignored), then the
 * reduction and the swing parameters. net is updated by the power flow. VSM_OK or VSM_EINVAL
 * / VSM_ENOCONV / VSM_ENOMEM with one line in err; on success release with
 * vsm_case_swing_free(). */
int vsm_case_swing_build(const vsm_case *c, vsm_case_net *net, bool solve_pf,
                         vsm_case_swing *sw, vsm_case_note_fn note, void *note_ctx, char *err,
                         size_t errlen);
void vsm_case_swing_free(vsm_case_swing *sw);

#endif
