/* vsm-compare: compare two trajectory.csv files row by row (same t and node in the same order)
 * and report the largest absolute difference of every state column. The tests use it to
 * demand that the DDS run matches the in-process reference; users use it to check their own
 * runs. Exit 0 if every difference is <= --tol, 1 if not, 2 on usage or format errors. */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_cli.h"
#include "vsm_log.h"

#define NCOL 9
static const char *const header = "t,node,theta,omega,theta_rel,z,u,p_m,p_e";
static const char *const cols[NCOL] = {"t", "node", "theta", "omega", "theta_rel", "z", "u", "p_m", "p_e"};

/* Parse one CSV row into v[NCOL]; 0 ok, -1 malformed. */
static int parse_row(char *line, double *v) {
  char *p = line;
  for (int c = 0; c < NCOL; c++) {
    char *end;
    v[c] = strtod(p, &end);
    if (end == p)
      return -1;
    if (c < NCOL - 1) {
      if (*end != ',')
        return -1;
      p = end + 1;
    } else if (*end != '\n' && *end != '\0' && *end != '\r') {
      return -1;
    }
  }
  return 0;
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-compare", VSM_LOG_INFO);
  static const struct option opts[] = {{"tol", required_argument, NULL, 't'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  double tol = 1e-9;
  int c;
  char err[1024];
  while ((c = vsm_cli_options(argc, argv, ":t:h", opts, err, sizeof err)) != -1) {
    switch (c) {
    case 't':
      if (vsm_cli_double(optarg, 0.0, 1e300, &tol) != 0) {
        VSM_ERROR("--tol must be a finite number >= 0 (got '%s')", optarg);
        return 2;
      }
      break;
    case 'h':
      printf("usage: vsm-compare A/trajectory.csv B/trajectory.csv [--tol X]\n"
             "Largest absolute difference per column of two trajectories with the same rows.\n"
             "  -t, --tol X   pass if every difference is <= X (default 1e-9)\n"
             "Exit status: 0 within tolerance, 1 not, 2 usage or format error.\n");
      return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }
  if (vsm_cli_operands(argc, 2, 2, "two trajectory files", err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  FILE *f[2];
  for (int k = 0; k < 2; k++) {
    f[k] = fopen(argv[optind + k], "r");
    if (!f[k]) {
      VSM_ERROR("%s: cannot read", argv[optind + k]);
      return 2;
    }
  }
  char a[1024], b[1024];
  int status = 2;
  double maxd[NCOL] = {0};
  long rows = 0;
  if (!fgets(a, sizeof a, f[0]) || !fgets(b, sizeof b, f[1]) || strncmp(a, header, strlen(header)) ||
      strncmp(b, header, strlen(header))) {
    VSM_ERROR("both files must start with the header %s", header);
    goto out;
  }
  for (;;) {
    char *ra = fgets(a, sizeof a, f[0]), *rb = fgets(b, sizeof b, f[1]);
    if (!ra && !rb)
      break;
    if (!ra || !rb) {
      VSM_ERROR("%s has more rows than %s (after %ld rows)", argv[optind + (ra ? 0 : 1)],
                argv[optind + (ra ? 1 : 0)], rows);
      goto out;
    }
    double va[NCOL], vb[NCOL];
    if (parse_row(a, va) || parse_row(b, vb)) {
      VSM_ERROR("malformed row %ld", rows + 2);
      goto out;
    }
    if (va[1] != vb[1] || fabs(va[0] - vb[0]) > 1e-9 * fmax(1.0, fabs(va[0]))) {
      VSM_ERROR("row %ld is t=%.17g node %g in one file but t=%.17g node %g in the other", rows + 2,
                va[0], va[1], vb[0], vb[1]);
      goto out;
    }
    for (int k = 2; k < NCOL; k++) {
      double d = fabs(va[k] - vb[k]);
      if (isnan(d))
        d = INFINITY;
      if (d > maxd[k])
        maxd[k] = d;
    }
    rows++;
  }
  double worst = 0.0;
  printf("rows %ld, max |difference|:", rows);
  for (int k = 2; k < NCOL; k++) {
    printf(" %s %.3g", cols[k], maxd[k]);
    worst = fmax(worst, maxd[k]);
  }
  printf("\n");
  if (rows == 0) {
    VSM_ERROR("no data rows");
    goto out;
  }
  status = worst <= tol ? 0 : 1;
  if (status)
    printf("FAIL: largest difference %.3g exceeds tolerance %.3g\n", worst, tol);
  else
    printf("ok: within tolerance %.3g\n", tol);
out:
  fclose(f[0]);
  fclose(f[1]);
  return status;
}
