/* vsm-metrics: the metrics of a finished run that its summary.json does not hold, computed from
 * the run's trajectory.csv and coi.csv (the rows as written, so the numbers are the files'),
 * printed as one JSON object. The studies' tables (families.sh, ieee39.sh) read them with
 * vsm-json instead of computing them in awk:
 *   settling_final  seconds from --t0 until every node's |omega_i - omega_i(t_end)| stays
 *                   within 2 % of its largest value after --t0 (null: not by t_end), with that
 *                   peak and "still" (it is <= 1e-9 rad/s: nothing moved)
 *   follow_ref      (--ref-step W) seconds from --t0 until the COI frequency stays within 5 %
 *                   of W (null: not by t_end)
 *   share           (--share NODE:DP) each node's steady share of an unbalanced power step DP
 *                   at NODE: Delta(P - p_e) = -(p_e(t_end) - p_e(0)), + DP at NODE
 * Exit 0 ok, 2 on a usage error or a run directory whose files cannot be read. */
#include <cjson/cJSON.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_cli.h"
#include "vsm_jsonout.h"
#include "vsm_log.h"
#include "vsm_metrics.h"
#include "vsm_status.h"

#define FOLLOW_BAND 0.05 /* of the reference step */
#define MAX_NODES 4096

typedef struct {
  size_t n, cap;
  double *t, *omega, *p_e; /* [n] */
  size_t *node;            /* [n] index into ids */
  unsigned ids[MAX_NODES]; /* node ids in the order of their first row */
  size_t n_nodes;
} rows;

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-metrics RUN_DIR [--t0 S] [--ref-step W] [--share NODE:DP]\n"
          "Metrics of a finished run from RUN_DIR/trajectory.csv (and coi.csv), as one JSON\n"
          "object on stdout:\n"
          "  settling_final {seconds, settled, peak, still}: seconds from t0 until every\n"
          "      node's |omega - omega(t_end)| stays within 2%% of its largest value after t0\n"
          "      (seconds null if not by t_end; still: that peak is <= 1e-9 rad/s)\n"
          "  follow_ref {target, seconds} (with --ref-step): seconds from t0 until the COI\n"
          "      frequency stays within 5%% of W (null if not by t_end)\n"
          "  share [{node, value}] (with --share): each node's steady share of an unbalanced\n"
          "      step DP at NODE, -(p_e(t_end) - p_e(0)) (+ DP at NODE), pu\n"
          "  -t, --t0 S           start of the metrics, s (default 0: the whole run)\n"
          "  -r, --ref-step W     the step of omega_ref, rad/s (non-zero)\n"
          "  -s, --share NODE:DP  the node id and the power step, pu\n"
          "  -h, --help           this text\n"
          "Exit status: 0 ok, 2 usage error or unreadable run files.\n");
}

static int add_row(rows *r, double t, unsigned id, double omega, double p_e) {
  if (r->n == r->cap) {
    size_t cap = r->cap ? 2 * r->cap : 4096;
    double *a = realloc(r->t, cap * sizeof *a), *b = a ? realloc(r->omega, cap * sizeof *b) : NULL;
    if (a)
      r->t = a;
    if (b)
      r->omega = b;
    double *c = b ? realloc(r->p_e, cap * sizeof *c) : NULL;
    if (c)
      r->p_e = c;
    size_t *d = c ? realloc(r->node, cap * sizeof *d) : NULL;
    if (!d)
      return VSM_ENOMEM;
    r->node = d;
    r->cap = cap;
  }
  size_t i = 0;
  while (i < r->n_nodes && r->ids[i] != id)
    i++;
  if (i == r->n_nodes) {
    if (r->n_nodes == MAX_NODES)
      return VSM_EINVAL;
    r->ids[r->n_nodes++] = id;
  }
  r->t[r->n] = t;
  r->omega[r->n] = omega;
  r->p_e[r->n] = p_e;
  r->node[r->n++] = i;
  return VSM_OK;
}

/* The fields of one CSV line into v[0..ncol); 0 ok, -1 malformed. */
static int split(char *line, double *v, int ncol) {
  char *p = line, *end;
  for (int c = 0; c < ncol; c++) {
    v[c] = strtod(p, &end);
    if (end == p || (c < ncol - 1 && *end != ','))
      return -1;
    p = end + 1;
  }
  return *end == '\n' || *end == '\0' || *end == '\r' ? 0 : -1;
}

/* Read DIR/NAME with HEADER and NCOL columns: trajectory.csv's rows (9 columns) go to r as
 * (t, node, omega, p_e), coi.csv's (3) as (t, node 0, omega_coi). */
static int load(const char *dir, const char *name, const char *header, int ncol, rows *r) {
  char path[4096];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  FILE *f = fopen(path, "r");
  if (!f) {
    VSM_ERROR("%s: cannot read", path);
    return -1;
  }
  char line[4096];
  size_t lineno = 1;
  int rc = 0;
  if (!fgets(line, sizeof line, f) || strncmp(line, header, strlen(header)) != 0) {
    VSM_ERROR("%s: the header is not %s", path, header);
    rc = -1;
  }
  while (rc == 0 && fgets(line, sizeof line, f)) {
    lineno++;
    double v[9];
    if (split(line, v, ncol) != 0) {
      VSM_ERROR("%s:%zu: not a row of %d numbers", path, lineno, ncol);
      rc = -1;
    } else if (ncol == 9 ? add_row(r, v[0], (unsigned)v[1], v[3], v[8])
                         : add_row(r, v[0], 0, v[1], 0.0)) {
      VSM_ERROR("%s:%zu: out of memory or more than %d nodes", path, lineno, MAX_NODES);
      rc = -1;
    }
  }
  fclose(f);
  if (rc == 0 && r->n == 0) {
    VSM_ERROR("%s: no rows", path);
    rc = -1;
  }
  return rc;
}

static void rows_free(rows *r) {
  free(r->t);
  free(r->omega);
  free(r->p_e);
  free(r->node);
}

static void add_seconds(cJSON *o, bool ok, double s) {
  if (ok)
    cJSON_AddNumberToObject(o, "seconds", s);
  else
    cJSON_AddNullToObject(o, "seconds");
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-metrics", VSM_LOG_INFO);
  static const struct option opts[] = {{"t0", required_argument, NULL, 't'},
                                       {"ref-step", required_argument, NULL, 'r'},
                                       {"share", required_argument, NULL, 's'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  double t0 = 0.0, ref = 0.0, dp = 0.0;
  int have_ref = 0, have_share = 0, c;
  long share_node = 0;
  char err[1024];
  while ((c = vsm_cli_options(argc, argv, ":t:r:s:h", opts, err, sizeof err)) != -1) {
    switch (c) {
    case 't':
      if (vsm_cli_double(optarg, 0.0, 1e9, &t0) != 0) {
        VSM_ERROR("--t0 must be a number of seconds >= 0 (got '%s')", optarg);
        return 2;
      }
      break;
    case 'r':
      if (vsm_cli_double(optarg, -1e6, 1e6, &ref) != 0 || ref == 0.0) {
        VSM_ERROR("--ref-step must be a non-zero number in rad/s (got '%s')", optarg);
        return 2;
      }
      have_ref = 1;
      break;
    case 's': {
      char *colon = strchr(optarg, ':');
      if (colon)
        *colon = 0;
      if (!colon || vsm_cli_long(optarg, 0, 1000000000L, &share_node) != 0 ||
          vsm_cli_double(colon + 1, -1e6, 1e6, &dp) != 0) {
        if (colon)
          *colon = ':';
        VSM_ERROR("--share takes NODE:DP, a node id and a power step in pu (got '%s')", optarg);
        return 2;
      }
      have_share = 1;
      break;
    }
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }
  if (vsm_cli_operands(argc, 1, 1, "exactly one RUN_DIR", err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  const char *dir = argv[optind];
  int status = 2;
  rows tr = {0}, coi = {0};
  cJSON *o = NULL;
  if (load(dir, "trajectory.csv", "t,node,theta,omega,theta_rel,z,u,p_m,p_e", 9, &tr) != 0)
    goto done;
  if (have_ref && load(dir, "coi.csv", "t,omega_coi,rocof", 3, &coi) != 0)
    goto done;
  vsm_settling_final sf;
  if (vsm_metrics_settling_final(tr.n, tr.t, tr.node, tr.omega, tr.n_nodes, t0, &sf) != VSM_OK) {
    VSM_ERROR("%s/trajectory.csv: out of memory", dir);
    goto done;
  }
  o = cJSON_CreateObject();
  if (!o)
    goto oom;
  cJSON_AddNumberToObject(o, "t0", t0);
  cJSON *s = cJSON_AddObjectToObject(o, "settling_final");
  if (!s)
    goto oom;
  add_seconds(s, sf.settled, sf.seconds);
  cJSON_AddBoolToObject(s, "settled", sf.settled);
  cJSON_AddNumberToObject(s, "peak", sf.peak);
  cJSON_AddBoolToObject(s, "still", sf.still);
  if (have_ref) {
    double sec = 0.0;
    bool in = vsm_metrics_time_within(coi.n, coi.t, coi.omega, t0, ref, FOLLOW_BAND, &sec);
    cJSON *fr = cJSON_AddObjectToObject(o, "follow_ref");
    if (!fr)
      goto oom;
    cJSON_AddNumberToObject(fr, "target", ref);
    add_seconds(fr, in, sec);
  }
  if (have_share) {
    /* each node's first and last p_e */
    cJSON *sa = cJSON_AddArrayToObject(o, "share");
    if (!sa)
      goto oom;
    for (size_t i = 0; i < tr.n_nodes; i++) {
      double first = 0.0, last = 0.0;
      int seen = 0;
      for (size_t k = 0; k < tr.n; k++)
        if (tr.node[k] == i) {
          if (!seen)
            first = tr.p_e[k];
          seen = 1;
          last = tr.p_e[k];
        }
      double v = -(last - first);
      if (tr.ids[i] == (unsigned)share_node)
        v += dp;
      cJSON *e = cJSON_CreateObject();
      if (!e)
        goto oom;
      cJSON_AddNumberToObject(e, "node", tr.ids[i]);
      cJSON_AddNumberToObject(e, "value", v);
      cJSON_AddItemToArray(sa, e);
    }
  }
  char *txt = vsm_json_print(o, 1);
  if (!txt)
    goto oom;
  printf("%s\n", txt);
  cJSON_free(txt);
  status = fflush(stdout) == 0 ? 0 : 2;
  goto done;
oom:
  VSM_ERROR("out of memory");
done:
  cJSON_Delete(o);
  rows_free(&tr);
  rows_free(&coi);
  return status;
}
