/* vsm_matpower: the MATPOWER case file reader (format version 2). It turns the text into the
 * case's matrices, checking the file's structure and nothing of the network; vsm_case turns
 * the matrices into a network.
 *
 * The reader takes the subset of MATLAB a case file uses: a `function mpc = caseN` header,
 * `%` comments, `...` continuations, scalars (`mpc.baseMVA = 100;`), strings
 * (`mpc.version = '2';`), matrices `mpc.X = [ ... ];` with rows separated by `;` and/or new
 * lines and entries by blanks or commas, and cell arrays `{ ... }` (skipped). It keeps
 * mpc.baseMVA, mpc.ref_freq (default 60 Hz), mpc.bus, mpc.gen, mpc.branch and mpc.gen_dyn
 * (one row [x'_d H D] per mpc.gen row, the layout of the Nishikawa-Motter data sets); other
 * fields (gencost, areas, bus_name, ...) are read and ignored. The file is read completely
 * (structure, column counts) and the first problem found is reported as one line
 * "<file>:<line>: <problem>", e.g.
 *   case39.m:57: mpc.branch row has 12 columns, expected at least 13 */
#ifndef VSM_MATPOWER_H
#define VSM_MATPOWER_H

#include <stdbool.h>
#include <stddef.h>

/* Columns every row of an accepted case has at least (mpc.gen_dyn: exactly). */
#define VSM_MATPOWER_BUS_COLS 13
#define VSM_MATPOWER_GEN_COLS 10
#define VSM_MATPOWER_BRANCH_COLS 13
#define VSM_MATPOWER_GEN_DYN_COLS 3

typedef struct {
  bool present;
  int line;      /* line of "mpc.X =" */
  size_t rows;   /* data rows */
  size_t cols;   /* entries per row (the rows are rectangular) */
  double *v;     /* [rows*cols], row-major */
  int *row_line; /* [rows] line where each row starts */
} vsm_matpower_matrix;

/* A parsed case file. */
typedef struct {
  char *path;          /* label in messages */
  int lines;           /* lines in the file */
  double baseMVA;      /* MVA */
  int baseMVA_line;    /* 0 when absent */
  double ref_freq;     /* Hz, 60 when absent */
  vsm_matpower_matrix bus, gen, branch, gen_dyn;
} vsm_matpower;

/* Parse a case file's text; label names it in messages. VSM_OK, or VSM_EINVAL / VSM_ENOMEM
 * with one line in err and *c zeroed. Release with vsm_matpower_free(). */
int vsm_matpower_parse(const char *text, size_t len, const char *label, vsm_matpower *c,
                       char *err, size_t errlen);
/* Read a file and parse it (VSM_EIO when it cannot be read). */
int vsm_matpower_load(const char *path, vsm_matpower *c, char *err, size_t errlen);
void vsm_matpower_free(vsm_matpower *c);

#endif
