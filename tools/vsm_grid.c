/* vsm-grid: a MATPOWER case in, a scenario out. Reads the case (core/vsm_matpower) and the
 * --dyn CSV or the --dyn-rule (core/vsm_dyn), builds the network (core/vsm_case), checks or
 * solves its power flow, Kron-reduces the network to the generators' internal nodes
 * (numerics/vsm_grid) and writes the swing network as a scenario: node ids are the
 * generators' bus numbers, every pair with K_ij > 0 is an edge {i, j, K, phi}. */
#include <cjson/cJSON.h>
#include <complex.h>
#include <errno.h>
#include <getopt.h>
#include <gsl/gsl_errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_case.h"
#include "vsm_jsonout.h"
#include "vsm_cli.h"
#include "vsm_log.h"
#include "vsm_plan.h"
#include "vsm_run.h"
#include "vsm_scenario.h"
#include "vsm_status.h"

#define DEF_DT 0.001
#define DEF_T_END 20.0
#define DEF_OUTPUT 0.01
#define BALANCE_TOL 1e-9 /* |sum P| above this: allow_imbalance (a lossy network) */

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-grid CASE.m --out SCENARIO.json [--name NAME] [--dyn FILE]\n"
          "                [--dyn-rule RULE] [--controller none|pi_washout --kp X --ki Y --tau Z]\n"
          "                [--dt S] [--t-end S] [--output-interval S] [--solve-pf]\n"
          "Reduce a MATPOWER case (format 2, with mpc.gen_dyn [x'_d H D] per generator, a\n"
          "--dyn CSV or a --dyn-rule) to the swing network of its generators and write it as a\n"
          "scenario.\n"
          "  -o, --out FILE        scenario to write (required)\n"
          "  -n, --name NAME       scenario name (default: the case file's name)\n"
          "  -y, --dyn FILE        dynamic data CSV: bus,xd_prime,H,D (instead of mpc.gen_dyn)\n"
          "      --dyn-rule RULE   estimate x'_d, H, D of every generator that has no machine\n"
          "                        data (no mpc.gen_dyn, no --dyn row): none (default: refused)\n"
          "                        or nishikawa-motter, the default estimates of Nishikawa &\n"
          "                        Motter (New J. Phys. 17 015012, 2015) from the unit's Pg in\n"
          "                        MW after the power flow: x'_d = min(1, 92.8 |Pg|^-1.3) pu\n"
          "                        on the case's base (1 at Pg = 0), H = max(0.1, 0.04 |Pg|) s,\n"
          "                        D = 50 pu; the default name gains \"-nishikawa-motter\"\n"
          "  -c, --controller C    none (default) or pi_washout (needs --kp, --ki, --tau)\n"
          "      --kp X, --ki Y, --tau Z   PI washout gains for every node (pu s/rad, pu/rad, s)\n"
          "      --dt S            step (default %g s)\n"
          "      --t-end S         end time (default %g s)\n"
          "      --output-interval S  sampling of the outputs (default %g s)\n"
          "  -r, --reduction FILE  also write E and Y_red as CSV: kind,bus_i,bus_j,re,im\n"
          "                        (kind E: the EMF of bus_i; kind Y: Y_red between bus_i, bus_j)\n"
          "  -s, --solve-pf        run a Newton-Raphson AC power flow first (Q limits ignored);\n"
          "                        without it the case's own solution must have a bus power\n"
          "                        mismatch <= %g pu\n"
          "  -q, --quiet           only errors\n"
          "  -h, --help            this text\n",
          DEF_DT, DEF_T_END, DEF_OUTPUT, VSM_CASE_MAX_MISMATCH);
}

/* Notes (what was skipped or assumed) are held back and printed only when the scenario is
 * written, so that a refusal is exactly one line. */
#define MAX_NOTES 64
static char notes[MAX_NOTES][512];
static size_t n_notes, n_dropped;

static void note(void *ctx, const char *msg) {
  (void)ctx;
  if (n_notes < MAX_NOTES)
    snprintf(notes[n_notes++], sizeof notes[0], "%s", msg);
  else
    n_dropped++;
}

static void print_notes(void) {
  for (size_t k = 0; k < n_notes; k++)
    VSM_INFO("%s", notes[k]);
  if (n_dropped)
    VSM_INFO("... and %zu more notes", n_dropped);
}

/* Default name: the file name without directory and extension. */
static void default_name(const char *path, char *out, size_t cap) {
  const char *b = strrchr(path, '/');
  b = b ? b + 1 : path;
  snprintf(out, cap, "%s", b);
  char *dot = strrchr(out, '.');
  if (dot && dot != out)
    *dot = 0;
  if (!out[0])
    snprintf(out, cap, "grid");
}

static cJSON *scenario_json(const vsm_case_swing *sw, const char *name, double dt,
                            double t_end, double output, int pi, double kp, double ki,
                            double tau, size_t *n_edges) {
  cJSON *root = cJSON_CreateObject();
  if (!root)
    return NULL;
  double sum = 0.0;
  for (size_t i = 0; i < sw->n; i++)
    sum += sw->P[i];
  int ok = cJSON_AddStringToObject(root, "name", name) &&
           cJSON_AddNumberToObject(root, "dt", dt) &&
           cJSON_AddNumberToObject(root, "t_end", t_end) &&
           cJSON_AddNumberToObject(root, "output_interval", output) &&
           cJSON_AddStringToObject(root, "controller", pi ? "pi_washout" : "none") &&
           cJSON_AddNumberToObject(root, "omega_ref", 0.0);
  if (ok && fabs(sum) > BALANCE_TOL)
    ok = cJSON_AddBoolToObject(root, "allow_imbalance", 1) != NULL;
  cJSON *nodes = ok ? cJSON_AddArrayToObject(root, "nodes") : NULL;
  for (size_t i = 0; nodes && i < sw->n; i++) {
    cJSON *o = cJSON_CreateObject();
    if (!o || !cJSON_AddItemToArray(nodes, o) || !cJSON_AddNumberToObject(o, "id", sw->id[i]) ||
        !cJSON_AddNumberToObject(o, "M", sw->M[i]) ||
        !cJSON_AddNumberToObject(o, "D", sw->D[i]) ||
        !cJSON_AddNumberToObject(o, "P", sw->P[i]) ||
        (pi && (!cJSON_AddNumberToObject(o, "Kp", kp) || !cJSON_AddNumberToObject(o, "Ki", ki) ||
                !cJSON_AddNumberToObject(o, "tau", tau))))
      nodes = NULL;
  }
  cJSON *coupling = nodes ? cJSON_AddObjectToObject(root, "coupling") : NULL;
  cJSON *edges = coupling ? cJSON_AddArrayToObject(coupling, "edges") : NULL;
  *n_edges = 0;
  for (size_t i = 0; edges && i < sw->n; i++)
    for (size_t j = i + 1; edges && j < sw->n; j++) {
      double K = sw->K[i * sw->n + j];
      if (!(K > 0.0))
        continue;
      cJSON *o = cJSON_CreateObject();
      if (!o || !cJSON_AddItemToArray(edges, o) ||
          !cJSON_AddNumberToObject(o, "i", sw->id[i]) ||
          !cJSON_AddNumberToObject(o, "j", sw->id[j]) || !cJSON_AddNumberToObject(o, "K", K) ||
          !cJSON_AddNumberToObject(o, "phi", sw->phi[i * sw->n + j]))
        edges = NULL;
      else
        (*n_edges)++;
    }
  if (!edges) {
    cJSON_Delete(root);
    return NULL;
  }
  return root;
}

/* E and Y_red with 17 significant digits, for checks against other tools. */
static int write_reduction(const char *path, const vsm_case_swing *sw) {
  FILE *f = fopen(path, "w");
  if (!f)
    return -1;
  int bad = fprintf(f, "kind,bus_i,bus_j,re,im\n") < 0;
  for (size_t i = 0; i < sw->n; i++)
    bad |= fprintf(f, "E,%u,%u,%.17g,%.17g\n", sw->id[i], sw->id[i], creal(sw->E[i]),
                   cimag(sw->E[i])) < 0;
  for (size_t i = 0; i < sw->n; i++)
    for (size_t j = 0; j < sw->n; j++)
      bad |= fprintf(f, "Y,%u,%u,%.17g,%.17g\n", sw->id[i], sw->id[j],
                     creal(sw->Yred[i * sw->n + j]), cimag(sw->Yred[i * sw->n + j])) < 0;
  if (fclose(f) != 0)
    bad = 1;
  return bad ? -1 : 0;
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-grid", VSM_LOG_INFO);
  enum { OPT_KP = 1000, OPT_KI, OPT_TAU, OPT_DT, OPT_TEND, OPT_OUTPUT, OPT_DYN_RULE };
  static const struct option opts[] = {{"out", required_argument, NULL, 'o'},
                                       {"name", required_argument, NULL, 'n'},
                                       {"dyn", required_argument, NULL, 'y'},
                                       {"dyn-rule", required_argument, NULL, OPT_DYN_RULE},
                                       {"controller", required_argument, NULL, 'c'},
                                       {"kp", required_argument, NULL, OPT_KP},
                                       {"ki", required_argument, NULL, OPT_KI},
                                       {"tau", required_argument, NULL, OPT_TAU},
                                       {"dt", required_argument, NULL, OPT_DT},
                                       {"t-end", required_argument, NULL, OPT_TEND},
                                       {"output-interval", required_argument, NULL, OPT_OUTPUT},
                                       {"solve-pf", no_argument, NULL, 's'},
                                       {"reduction", required_argument, NULL, 'r'},
                                       {"quiet", no_argument, NULL, 'q'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  const char *out = NULL, *name = NULL, *dynpath = NULL, *redpath = NULL;
  double dt = DEF_DT, t_end = DEF_T_END, output = DEF_OUTPUT, kp = NAN, ki = NAN, tau = NAN;
  int pi = 0, solve_pf = 0, c;
  vsm_dyn_rule rule = VSM_DYN_RULE_NONE;
  char err[1024];
  while ((c = vsm_cli_options(argc, argv, ":o:n:y:c:r:sqh", opts, err, sizeof err)) != -1) {
    double *num = NULL, lo = 0.0, hi = 1e12;
    const char *flag = NULL;
    switch (c) {
    case 'o': out = optarg; break;
    case 'n':
      if (!optarg[0]) {
        VSM_ERROR("--name must not be empty");
        return 2;
      }
      name = optarg;
      break;
    case 'y': dynpath = optarg; break;
    case OPT_DYN_RULE:
      if (vsm_dyn_rule_parse(optarg, &rule) != VSM_OK) {
        VSM_ERROR("--dyn-rule must be one of %s (got '%s')", VSM_DYN_RULE_NAMES, optarg);
        return 2;
      }
      break;
    case 'c':
      if (strcmp(optarg, "none") == 0) {
        pi = 0;
      } else if (strcmp(optarg, "pi_washout") == 0) {
        pi = 1;
      } else {
        VSM_ERROR("--controller must be none or pi_washout (got '%s')", optarg);
        return 2;
      }
      break;
    case OPT_KP: num = &kp, flag = "--kp"; break;
    case OPT_KI: num = &ki, flag = "--ki"; break;
    case OPT_TAU: num = &tau, flag = "--tau", lo = 1e-12; break;
    case OPT_DT: num = &dt, flag = "--dt", lo = 1e-9, hi = 1e6; break;
    case OPT_TEND: num = &t_end, flag = "--t-end", lo = 1e-9; break;
    case OPT_OUTPUT: num = &output, flag = "--output-interval", lo = 1e-9; break;
    case 's': solve_pf = 1; break;
    case 'r': redpath = optarg; break;
    case 'q': vsm_log_set_level(VSM_LOG_WARN); break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
    if (num && vsm_cli_double(optarg, lo, hi, num) != 0) {
      VSM_ERROR("%s must be a number %s (got '%s')", flag,
                lo > 0.0 ? "> 0" : ">= 0", optarg);
      return 2;
    }
  }
  if (vsm_cli_operands(argc, 1, 1, "exactly one CASE.m argument", err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  if (!out) {
    VSM_ERROR("--out SCENARIO.json is required");
    return 2;
  }
  if (pi && (isnan(kp) || isnan(ki) || isnan(tau))) {
    VSM_ERROR("--controller pi_washout needs --kp, --ki and --tau");
    return 2;
  }
  if (!pi && (!isnan(kp) || !isnan(ki) || !isnan(tau))) {
    VSM_ERROR("--kp, --ki and --tau need --controller pi_washout");
    return 2;
  }
  const char *path = argv[optind];
  char defname[256];
  if (!name) {
    default_name(path, defname, sizeof defname);
    name = defname;
  }
  gsl_set_error_handler_off(); /* GSL failures come back as status codes */

  int status = 2;
  vsm_matpower cs;
  vsm_dyn dyn = {0};
  vsm_case_net net = {0};
  vsm_case_swing sw = {0};
  cJSON *root = NULL;
  char *text = NULL;
  if (vsm_matpower_load(path, &cs, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    return 2;
  }
  if (dynpath && vsm_dyn_load(dynpath, &dyn, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    goto done;
  }
  if (vsm_case_network(&cs, dynpath ? &dyn : NULL, rule, &net, note, NULL, err, sizeof err) !=
      VSM_OK) {
    VSM_ERROR("%s", err);
    goto done;
  }
  if (name == defname && net.n_rule) { /* the scenario says where its machine data came from */
    size_t l = strlen(defname);
    snprintf(defname + l, sizeof defname - l, "-%s", vsm_dyn_rule_name(rule));
  }
  int rc = vsm_case_swing_build(&cs, &net, solve_pf, &sw, note, NULL, err, sizeof err);
  if (rc != VSM_OK) {
    VSM_ERROR("%s", err);
    status = rc == VSM_ENOMEM ? 1 : 2;
    goto done;
  }
  size_t n_edges = 0;
  root = scenario_json(&sw, name, dt, t_end, output, pi, kp, ki, tau, &n_edges);
  text = root ? vsm_json_print(root, 1) : NULL;
  if (!text) {
    VSM_ERROR("out of memory");
    status = 1;
    goto done;
  }
  /* What is written must run: a valid scenario (the step grid, the gains) with a synchronous
   * initial state, checked as vsm-coordinator --check would. */
  const vsm_run_request q = {.scenario = out, .text = text, .text_len = strlen(text),
                             .t_end = NAN, .force_size = 1};
  vsm_run check;
  if (vsm_run_describe(&q, &check, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", err);
    goto done;
  }
  const double Omega0 = check.plan.Omega0;
  vsm_run_free(&check);
  FILE *f = fopen(out, "w");
  int werr = !f || fputs(text, f) < 0 || fputc('\n', f) == EOF;
  if (f && fclose(f) != 0)
    werr = 1;
  if (werr) {
    VSM_ERROR("%s: cannot write: %s", out, strerror(errno));
    status = 1;
    goto done;
  }
  if (redpath && write_reduction(redpath, &sw) != 0) {
    VSM_ERROR("%s: cannot write: %s", redpath, strerror(errno));
    status = 1;
    goto done;
  }
  VSM_INFO("%s: %zu buses, %zu branches, %zu generators in service; base %g MVA, %g Hz", path,
           net.g.nb, net.g.nl, net.g.ng, cs.baseMVA, cs.ref_freq);
  print_notes();
  VSM_INFO("%s: largest bus power mismatch of the case's solution: %.3g pu (bus %u)", path,
           sw.mismatch_case, sw.mismatch_bus);
  if (sw.pf_iterations >= 0)
    VSM_INFO("%s: power flow converged in %d Newton iterations, mismatch %.3g pu", path,
             sw.pf_iterations, sw.mismatch);
  VSM_INFO("wrote %s: %zu nodes, %zu edges; synchronous frequency of the base state %.3g rad/s",
           out, sw.n, n_edges, Omega0);
  status = 0;
done:
  free(text);
  cJSON_Delete(root);
  vsm_case_swing_free(&sw);
  vsm_case_net_free(&net);
  vsm_dyn_free(&dyn);
  vsm_matpower_free(&cs);
  return status;
}
