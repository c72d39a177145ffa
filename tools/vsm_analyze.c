/* vsm-analyze: small-signal analysis of a scenario's network at its post-disturbance
 * equilibrium: the modes (eigenvalues, damping ratios, frequencies, the states that take part
 * most), the least damped mode, the stability verdict, the rightmost characteristic roots with
 * the scenario's coupling delay and the critical uniform coupling delay. Every node type
 * (vsm_law.h) and mixed fleets: each node contributes its law's states, labelled by kind and
 * node id (theta1, omega1, z1, p_m4). No DDS, no run: the numbers come from vsm_analysis. */
#include <cjson/cJSON.h>
#include <getopt.h>
#include <gsl/gsl_errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_analysis.h"
#include "vsm_jsonout.h"
#include "vsm_stepcheck.h"
#include "vsm_cli.h"
#include "vsm_law.h"
#include "vsm_log.h"
#include "vsm_plan.h"
#include "vsm_run.h"
#include "vsm_scenario.h"
#include "vsm_status.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define MAX_DELAY_LIMIT 20.0 /* s: the collocation stays cheap and resolved below this */
#define N_DELAYED_ROOTS 6    /* delayed roots shown, one per conjugate pair */
#define N_DOMINANT 3         /* states listed per mode, at most */
#define DOMINANT_MIN 0.1     /* ... each with at least this participation (the largest always) */

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-analyze SCENARIO.json [--json] [--max-delay S] [--no-critical-delay]\n"
          "                   [--least-damped-below F]\n"
          "Small-signal analysis at the post-disturbance equilibrium (the state the network\n"
          "settles to after all disturbances): the modes of the linearised network with their\n"
          "damping ratios and frequencies and the states that take part most in each\n"
          "(participation factors), the least damped mode, the stability verdict, the\n"
          "rightmost characteristic roots with the scenario's coupling delay (delay.coupling,\n"
          "when > 0) and the critical coupling delay: the smallest delay, uniform on every link,\n"
          "at which a mode becomes unstable, with its crossing frequency.\n"
          "States: every node's angle theta, its omega where the law has it as a state (vsm,\n"
          "sg, droop with tau_f > 0; droop with tau_f = 0 and dvoc have an algebraic omega,\n"
          "eliminated exactly: a first-order angle row), z under pi_washout and the governor's\n"
          "p_m (sg), labelled kind and node id: theta1, omega1, z1, p_m4.\n"
          "  -j, --json          print one JSON object instead of the tables\n"
          "  -n, --no-critical-delay  skip the critical delay search (its cost grows as the\n"
          "                      cube of the states: minutes for 100 states); JSON\n"
          "                      critical_delay then has \"searched\": false and null values\n"
          "  -d, --max-delay S   search the critical delay up to S seconds (default 2.0,\n"
          "                      0 < S <= %g)\n"
          "  -b, --least-damped-below F  also the least damped oscillatory mode below F Hz\n"
          "                      (e.g. an inter-area mode; JSON least_damped_below, null if\n"
          "                      none)\n"
          "  -h, --help          this text\n"
          "Participation of a state in a mode: |v_s w_s| (right and left eigenvectors),\n"
          "normalised to sum 1 over the states; shown when >= %g %%, up to %d (for a repeated\n"
          "eigenvalue the split among its copies is arbitrary).\n"
          "Notes: the rotational zero mode (a common angle shift) is left out. The linear\n"
          "analysis treats omega_ref as constant (its schedule does not enter) and models one\n"
          "uniform delay on every coupling link (theta_j(t - tau) seen by node i); per-link\n"
          "delay overrides (delay.links), jitter, loss and the reference delay (delay.reference)\n"
          "are not part of it. Edge phase shifts (phi) enter as K_ij cos(theta_i - theta_j -\n"
          "phi_ij). With losses or allow_imbalance the network drifts at its synchronous\n"
          "frequency Omega (printed); the modes are those of the deviations from that motion.\n"
          "Exit status: 0 success, 1 analysis failure, 2 usage error, invalid scenario or no\n"
          "post-disturbance equilibrium.\n",
          MAX_DELAY_LIMIT, 100.0 * DOMINANT_MIN, N_DOMINANT);
}

typedef struct {
  const vsm_scenario *s;
  const vsm_plan *plan;
  size_t dim;
  const vsm_analysis_state *st; /* [dim] */
  const vsm_mode *modes;
  const double *pf; /* [n_modes * dim] participation factors, NULL if not available */
  size_t n_modes, least;
  double coupling; /* the scenario's coupling delay, s (0: none) */
  const vsm_dde_root *roots;
  size_t n_roots;
  double alpha_delay;
  double max_delay;
  const vsm_critical_delay *cd; /* NULL: not searched (--no-critical-delay) */
  double below_hz; /* --least-damped-below: Hz, 0 if not asked */
  vsm_stepcheck sc; /* the scenario's dt against classical RK4's region (vsm_stepcheck.h) */
  int sc_ok;        /* sc was computed */
} report;

/* The least damped oscillatory mode (im > 0) below r->below_hz, the first of equals in the
 * modes' order; SIZE_MAX if there is none. */
static size_t least_below(const report *r) {
  size_t best = SIZE_MAX;
  for (size_t k = 0; k < r->n_modes; k++) {
    const vsm_mode *m = &r->modes[k];
    if (m->im > 0.0 && m->freq_hz < r->below_hz &&
        (best == SIZE_MAX || m->damping < r->modes[best].damping))
      best = k;
  }
  return best;
}

/* "omega3": the state's kind and its node's id */
static void state_label(const report *r, size_t c, char *buf, size_t len) {
  snprintf(buf, len, "%s%u", vsm_law_state_name(r->st[c].kind), r->s->nodes[r->st[c].node].id);
}

/* The states of mode k with the largest participation, largest first: at most N_DOMINANT,
 * each at least DOMINANT_MIN except the first. Returns how many (0 without factors). */
static size_t dominant(const report *r, size_t k, size_t *out) {
  if (!r->pf)
    return 0;
  const double *f = r->pf + k * r->dim;
  size_t c = 0;
  while (c < N_DOMINANT && c < r->dim) {
    size_t best = SIZE_MAX;
    for (size_t j = 0; j < r->dim; j++) {
      int taken = 0;
      for (size_t q = 0; q < c; q++)
        taken |= out[q] == j;
      if (!taken && (best == SIZE_MAX || f[j] > f[best]))
        best = j;
    }
    if (c > 0 && f[best] < DOMINANT_MIN)
      break;
    out[c++] = best;
  }
  return c;
}

/* k: the mode's index in r->modes (for its participation), SIZE_MAX for none */
static cJSON *mode_json(const report *r, const vsm_mode *m, size_t k) {
  cJSON *o = cJSON_CreateObject();
  cJSON_AddNumberToObject(o, "re", m->re);
  cJSON_AddNumberToObject(o, "im", m->im);
  if (isfinite(m->damping))
    cJSON_AddNumberToObject(o, "damping", m->damping);
  else
    cJSON_AddNullToObject(o, "damping");
  cJSON_AddNumberToObject(o, "freq_hz", m->freq_hz);
  if (k != SIZE_MAX && r->pf) {
    size_t idx[N_DOMINANT], c = dominant(r, k, idx);
    cJSON *da = cJSON_AddArrayToObject(o, "dominant");
    for (size_t q = 0; q < c; q++) {
      char lab[64];
      state_label(r, idx[q], lab, sizeof lab);
      cJSON *e = cJSON_CreateObject();
      cJSON_AddStringToObject(e, "state", lab);
      cJSON_AddNumberToObject(e, "node", r->s->nodes[r->st[idx[q]].node].id);
      cJSON_AddStringToObject(e, "kind", vsm_law_state_name(r->st[idx[q]].kind));
      cJSON_AddNumberToObject(e, "participation", r->pf[k * r->dim + idx[q]]);
      cJSON_AddItemToArray(da, e);
    }
  }
  return o;
}

/* k as for mode_json */
static void print_mode_row(const report *r, size_t row, const vsm_mode *m, size_t k,
                           const char *mark) {
  printf("  %3zu  %14.9f  %+14.9f  %9.5f  %10.5f", row + 1, m->re, m->im, m->damping,
         m->freq_hz);
  size_t idx[N_DOMINANT], c = k != SIZE_MAX ? dominant(r, k, idx) : 0;
  for (size_t q = 0; q < c; q++) {
    char lab[64];
    state_label(r, idx[q], lab, sizeof lab);
    printf("%s%s %.0f%%", q ? ", " : "  ", lab, 100.0 * r->pf[k * r->dim + idx[q]]);
  }
  printf("%s\n", mark);
}

static const char *ctrl_name(vsm_controller c) {
  return c == VSM_CTRL_PI_WASHOUT ? "pi_washout" : "none";
}

static int print_json(const report *r) {
  cJSON *o = cJSON_CreateObject();
  if (!o)
    return VSM_ENOMEM;
  cJSON_AddStringToObject(o, "scenario", r->s->name);
  cJSON_AddStringToObject(o, "controller", ctrl_name(r->s->controller));
  cJSON_AddNumberToObject(o, "states", (double)r->dim);
  cJSON *sl = cJSON_AddArrayToObject(o, "state_labels");
  char lab[64];
  for (size_t c = 0; c < r->dim; c++) {
    state_label(r, c, lab, sizeof lab);
    cJSON_AddItemToArray(sl, cJSON_CreateString(lab));
  }
  cJSON *na = cJSON_AddArrayToObject(o, "nodes");
  for (size_t i = 0; i < r->s->n; i++) {
    const vsm_node_params *q = &r->plan->params[i];
    cJSON *e = cJSON_CreateObject();
    cJSON_AddNumberToObject(e, "id", r->s->nodes[i].id);
    cJSON_AddStringToObject(e, "type", vsm_law_name(q->law));
    cJSON_AddStringToObject(e, "controller", ctrl_name(q->ctrl));
    cJSON_AddBoolToObject(e, "algebraic", vsm_law_is_algebraic(q));
    cJSON *ss = cJSON_AddArrayToObject(e, "states");
    for (size_t c = 0; c < r->dim; c++)
      if (r->st[c].node == i) {
        state_label(r, c, lab, sizeof lab);
        cJSON_AddItemToArray(ss, cJSON_CreateString(lab));
      }
    cJSON_AddItemToArray(na, e);
  }
  cJSON *eq = cJSON_AddArrayToObject(o, "equilibrium");
  for (size_t i = 0; i < r->s->n; i++)
    cJSON_AddItemToArray(eq, cJSON_CreateNumber(r->plan->theta_final_eq[i]));
  cJSON_AddNumberToObject(o, "synchronous_frequency", r->plan->Omega_final);
  cJSON *ma = cJSON_AddArrayToObject(o, "modes");
  for (size_t k = 0; k < r->n_modes; k++)
    cJSON_AddItemToArray(ma, mode_json(r, &r->modes[k], k));
  cJSON_AddItemToObject(o, "least_damped", mode_json(r, &r->modes[r->least], r->least));
  if (r->below_hz > 0.0) {
    size_t k = least_below(r);
    cJSON_AddNumberToObject(o, "least_damped_below_hz", r->below_hz);
    if (k != SIZE_MAX)
      cJSON_AddItemToObject(o, "least_damped_below", mode_json(r, &r->modes[k], k));
    else
      cJSON_AddNullToObject(o, "least_damped_below");
  }
  cJSON_AddNumberToObject(o, "spectral_abscissa", r->modes[0].re);
  cJSON_AddBoolToObject(o, "stable", r->modes[0].re < 0.0);
  /* whether the scenario's dt integrates every decaying mode (classical RK4's region) */
  cJSON_AddNumberToObject(o, "dt", r->s->dt);
  if (r->sc_ok) {
    cJSON_AddBoolToObject(o, "integrable", r->sc.outside == 0);
    cJSON_AddItemToObject(o, "dt_needed", isfinite(r->sc.dt_needed)
                                              ? cJSON_CreateNumber(r->sc.dt_needed)
                                              : cJSON_CreateNull());
    if (r->sc.outside) {
      cJSON *nm = cJSON_AddObjectToObject(o, "not_integrable");
      cJSON_AddNumberToObject(nm, "modes", (double)r->sc.outside);
      cJSON_AddNumberToObject(nm, "re", r->sc.re);
      cJSON_AddNumberToObject(nm, "im", r->sc.im);
      cJSON_AddStringToObject(nm, "states", r->sc.states);
    }
  } else {
    cJSON_AddNullToObject(o, "integrable");
    cJSON_AddNullToObject(o, "dt_needed");
  }
  cJSON_AddNumberToObject(o, "coupling_delay", r->coupling);
  if (r->coupling > 0.0) {
    cJSON *da = cJSON_AddArrayToObject(o, "delayed_roots");
    for (size_t k = 0; k < r->n_roots; k++) {
      cJSON *m = mode_json(r, &r->roots[k].mode, SIZE_MAX);
      cJSON_AddBoolToObject(m, "polished", r->roots[k].polished);
      cJSON_AddItemToArray(da, m);
    }
    cJSON_AddNumberToObject(o, "delayed_abscissa", r->alpha_delay);
    cJSON_AddBoolToObject(o, "stable_with_delay", r->alpha_delay < 0.0);
  }
  cJSON_AddNumberToObject(o, "max_delay", r->max_delay);
  cJSON *cd = cJSON_AddObjectToObject(o, "critical_delay");
  cJSON_AddBoolToObject(cd, "searched", r->cd != NULL);
  if (r->cd && r->cd->found) {
    cJSON_AddNumberToObject(cd, "coupling", r->cd->tau);
    cJSON_AddNumberToObject(cd, "omega", r->cd->omega);
  } else {
    cJSON_AddNullToObject(cd, "coupling");
    cJSON_AddNullToObject(cd, "omega");
  }
  char *txt = vsm_json_print(o, 1);
  cJSON_Delete(o);
  if (!txt)
    return VSM_ENOMEM;
  printf("%s\n", txt);
  cJSON_free(txt);
  return VSM_OK;
}

static void print_text(const report *r) {
  const vsm_scenario *s = r->s;
  printf("%s: controller %s, %zu nodes, %zu states\n", s->name, ctrl_name(s->controller), s->n,
         r->dim);
  printf("nodes (type, controller, states):\n");
  for (size_t i = 0; i < s->n; i++) {
    const vsm_node_params *q = &r->plan->params[i];
    printf("  node %-3u  %-6s %-10s ", s->nodes[i].id, vsm_law_name(q->law), ctrl_name(q->ctrl));
    char lab[64];
    for (size_t c = 0; c < r->dim; c++)
      if (r->st[c].node == i) {
        state_label(r, c, lab, sizeof lab);
        printf(" %s", lab);
      }
    printf("%s\n", vsm_law_is_algebraic(q) ? "  (omega algebraic, eliminated)" : "");
  }
  printf("post-disturbance equilibrium (rad, centre-of-inertia gauge):");
  for (size_t i = 0; i < s->n; i++)
    printf(" node %u %.6f%s", s->nodes[i].id, r->plan->theta_final_eq[i],
           i + 1 < s->n ? "," : "\n");
  printf("synchronous frequency Omega = %.9g rad/s\n", r->plan->Omega_final);
  printf("\nmodes without delay (rotational zero mode left out):\n");
  printf("  %3s  %14s  %14s  %9s  %10s%s\n", "#", "re (1/s)", "im (rad/s)", "damping",
         "freq (Hz)", r->pf ? "  states taking part most (participation)" : "");
  for (size_t k = 0; k < r->n_modes; k++)
    print_mode_row(r, k, &r->modes[k], k, k == r->least ? "  <- least damped" : "");
  const vsm_mode *l = &r->modes[r->least];
  printf("least damped mode: %.6f %s %.6fj 1/s, damping ratio %.4f, %.4f Hz\n", l->re,
         l->im != 0.0 ? "+-" : "+", fabs(l->im), l->damping, l->freq_hz);
  if (r->below_hz > 0.0) {
    size_t k = least_below(r);
    if (k == SIZE_MAX)
      printf("least damped mode below %g Hz: none\n", r->below_hz);
    else
      printf("least damped mode below %g Hz: %.6f +- %.6fj 1/s, damping ratio %.4f, %.4f Hz\n",
             r->below_hz, r->modes[k].re, r->modes[k].im, r->modes[k].damping,
             r->modes[k].freq_hz);
  }
  const int stable = r->modes[0].re < 0.0, integrable = !r->sc_ok || r->sc.outside == 0;
  printf("stability without delay: %s (spectral abscissa %.6g 1/s)\n",
         stable && integrable ? "stable"
         : stable             ? "stable, but not integrable at this dt"
                              : "unstable",
         r->modes[0].re);
  if (r->sc_ok && r->sc.outside)
    printf("integration: dt = %g s is outside classical RK4's stability region for %zu mode%s "
           "(the fastest %.6g%+.6gi 1/s, states %s): it needs dt <= %.4g s\n",
           r->s->dt, r->sc.outside, r->sc.outside == 1 ? "" : "s", r->sc.re, r->sc.im,
           r->sc.states[0] ? r->sc.states : "?", r->sc.dt_needed);
  else if (r->sc_ok)
    printf("integration: dt = %g s is inside classical RK4's stability region for every mode "
           "(dt <= %.4g s would do)\n", r->s->dt, r->sc.dt_needed);
  if (r->coupling > 0.0) {
    printf("\nrightmost characteristic roots with the coupling delay %g s (one per conjugate "
           "pair):\n",
           r->coupling);
    printf("  %3s  %14s  %14s  %9s  %10s\n", "#", "re (1/s)", "im (rad/s)", "damping",
           "freq (Hz)");
    for (size_t k = 0; k < r->n_roots; k++)
      print_mode_row(r, k, &r->roots[k].mode, SIZE_MAX,
                     r->roots[k].polished ? "" : "  (not polished)");
    printf("spectral abscissa with the delay: %.6g 1/s (%s)\n", r->alpha_delay,
           r->alpha_delay < 0.0 ? "stable" : "unstable");
  }
  printf("\ncritical coupling delay (uniform on every link): ");
  if (!r->cd)
    printf("not searched (--no-critical-delay)\n");
  else if (!r->cd->found)
    printf("none up to %g s (spectral abscissa at %g s: %.6g 1/s)\n", r->max_delay,
           r->max_delay, r->cd->alpha_end);
  else if (r->cd->tau == 0.0)
    printf("0 s: unstable without delay (spectral abscissa %.6g 1/s)\n", r->cd->alpha0);
  else
    printf("%.7f s, crossing at %.6f rad/s (%.4f Hz)\n", r->cd->tau, r->cd->omega,
           r->cd->omega / (2.0 * M_PI));
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-analyze", VSM_LOG_INFO);
  static const struct option opts[] = {{"json", no_argument, NULL, 'j'},
                                       {"max-delay", required_argument, NULL, 'd'},
                                       {"least-damped-below", required_argument, NULL, 'b'},
                                       {"no-critical-delay", no_argument, NULL, 'n'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  int json = 0, search = 1, c;
  double max_delay = 2.0, below_hz = 0.0;
  char err[1024];
  while ((c = vsm_cli_options(argc, argv, ":jd:b:nh", opts, err, sizeof err)) != -1) {
    switch (c) {
    case 'j': json = 1; break;
    case 'n': search = 0; break;
    case 'd':
      if (vsm_cli_double(optarg, 0.0, MAX_DELAY_LIMIT, &max_delay) != 0 || !(max_delay > 0.0)) {
        VSM_ERROR("--max-delay needs a number of seconds in (0, %g] (got '%s')",
                  MAX_DELAY_LIMIT, optarg);
        return 2;
      }
      break;
    case 'b':
      if (vsm_cli_double(optarg, 0.0, 1e6, &below_hz) != 0 || !(below_hz > 0.0)) {
        VSM_ERROR("--least-damped-below needs a frequency in Hz > 0 (got '%s')", optarg);
        return 2;
      }
      break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }
  if (vsm_cli_operands(argc, 1, 1, "exactly one SCENARIO.json argument", err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  gsl_set_error_handler_off(); /* GSL failures come back as status codes */
  /* the run as every program describes it; no outputs, so no output size limit */
  const vsm_run_request q = {.scenario = argv[optind], .t_end = NAN, .force_size = 1};
  vsm_run run;
  int rc = vsm_run_describe(&q, &run, err, sizeof err);
  if (rc != VSM_OK) {
    VSM_ERROR("%s", err);
    return 2;
  }
  const vsm_scenario *s = &run.s;
  const vsm_plan *plan = &run.plan;
  int status = 1;
  double *A0 = NULL, *A1 = NULL, *A = NULL, *pf = NULL;
  vsm_mode *modes = NULL;
  vsm_analysis_state *st = NULL;
  if (!plan->have_final_eq) {
    VSM_ERROR("%s: no post-disturbance equilibrium exists (the powers after the disturbances "
              "exceed what the coupling can carry), so there is nothing to linearise",
              s->path);
    status = 2;
    goto done;
  }
  size_t dim = vsm_analysis_dim(s->n, plan->params);
  if (dim == 0) {
    VSM_ERROR("%s: cannot linearise (unknown node type or controller)", s->path);
    goto done;
  }
  A0 = malloc(dim * dim * sizeof *A0);
  A1 = malloc(dim * dim * sizeof *A1);
  A = malloc(dim * dim * sizeof *A);
  modes = malloc(dim * sizeof *modes);
  st = malloc(dim * sizeof *st);
  pf = malloc(dim * dim * sizeof *pf);
  if (!A0 || !A1 || !A || !modes || !st || !pf) {
    VSM_ERROR("out of memory");
    goto done;
  }
  rc = vsm_analysis_linearise_phi(s->n, plan->params, s->K, s->lossy ? s->phi : NULL,
                                  plan->theta_final_eq, A0, A1);
  if (rc != VSM_OK) {
    VSM_ERROR("%s: linearisation failed: %s", s->path, vsm_strstatus(rc));
    goto done;
  }
  for (size_t k = 0; k < dim * dim; k++)
    A[k] = A0[k] + A1[k];
  vsm_analysis_states(s->n, plan->params, st);
  report r = {s, plan, dim, st, modes, NULL, 0, 0, s->delay.coupling, NULL, 0, -INFINITY,
              max_delay, NULL, below_hz, {0}, 0};
  rc = vsm_analysis_modes(dim, A, modes, &r.n_modes, &r.least);
  if (rc != VSM_OK || r.n_modes == 0) {
    VSM_ERROR("%s: eigenvalue computation failed: %s", s->path, vsm_strstatus(rc));
    goto done;
  }
  rc = vsm_analysis_participation(dim, A, modes, r.n_modes, pf);
  if (rc == VSM_OK)
    r.pf = pf;
  else if (rc == VSM_ENOCONV)
    VSM_WARN("%s: no participation factors (the eigenvectors are nearly dependent)", s->path);
  else {
    VSM_ERROR("%s: participation factors failed: %s", s->path, vsm_strstatus(rc));
    goto done;
  }
  if (s->delay.n_links > 0 || s->delay.jitter > 0.0 || s->delay.loss > 0.0 ||
      s->delay.reference > 0.0)
    VSM_WARN("%s: per-link delay overrides, jitter, loss and the reference delay are not part "
             "of the linear analysis (it uses the uniform coupling delay only)",
             s->path);
  r.sc_ok = vsm_stepcheck_run(plan, &r.sc) == VSM_OK;
  if (r.sc_ok && r.sc.outside) {
    vsm_stepcheck_text(plan, &r.sc, err, sizeof err);
    VSM_WARN("%s", err);
  }
  vsm_dde_root roots[N_DELAYED_ROOTS];
  if (r.coupling > 0.0) {
    rc = vsm_dde_roots(dim, A0, A1, r.coupling, 0, 1, roots, N_DELAYED_ROOTS, &r.n_roots,
                       &r.alpha_delay);
    if (rc != VSM_OK) {
      VSM_ERROR("%s: delayed roots failed: %s", s->path, vsm_strstatus(rc));
      goto done;
    }
    r.roots = roots;
  }
  vsm_critical_delay cd;
  if (search) {
    rc = vsm_dde_critical_delay(dim, A0, A1, max_delay, 0, 0, &cd);
    if (rc != VSM_OK) {
      VSM_ERROR("%s: critical delay search failed: %s", s->path, vsm_strstatus(rc));
      goto done;
    }
    r.cd = &cd;
  }
  if (json) {
    if (print_json(&r) != VSM_OK) {
      VSM_ERROR("out of memory");
      goto done;
    }
  } else {
    print_text(&r);
  }
  status = 0;
done:
  free(pf);
  free(st);
  free(modes);
  free(A);
  free(A1);
  free(A0);
  vsm_run_free(&run);
  return status;
}
