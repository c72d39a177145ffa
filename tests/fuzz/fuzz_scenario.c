/* fuzz_scenario: libFuzzer target for the scenario loader and what is built from a scenario.
 *
 * One input is a scenario file, optionally followed by an events.csv after a marker line:
 *   <JSON text> "\n@@events.csv\n" <CSV text>
 * (a plain JSON file is the common case; the marker lets the fuzzer also reach the events
 * reader and the replay). For every input:
 *   1. vsm_scenario_parse() on the JSON part: it must return VSM_OK, VSM_EINVAL or VSM_ENOMEM;
 *      on error with one non-empty line "<label>: ..." and the struct left zeroed, on success
 *      with no message and a scenario that keeps every invariant vsm_scenario.h promises (a
 *      node's parameters by its type, from vsm_law.h's parameter tables);
 *   2. when it parsed and n <= FZ_MAX_PLAN_N: vsm_plan_build() (the equilibrium solver). An
 *      accepted equilibrium is checked independently (finite angles, power residual, gauge);
 *      the reference schedule is sampled; the delayed links are set up; the scenario's own
 *      disturbances go through events.csv (write, strict read, replay) and must come back
 *      bit for bit;
 *   3. the CSV part (if any) through vsm_events_read_csv() (via a temporary file: the reader
 *      takes a path) and, when the scenario planned, vsm_events_apply().
 * A broken contract aborts (libFuzzer reports it as a crash with the reason on stderr);
 * sanitizers catch the memory and UB errors.
 *
 * vsm_fuzz_one() is the whole check without abort: tests/unit/test_fuzz_regress.c includes
 * this file and replays the kept corpus and crashers through it under the normal build.
 *
 * Build: see tests/fuzz/README.md (clang -fsanitize=fuzzer,address,undefined). */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_events.h"
#include "vsm_law.h"
#include "vsm_plan.h"
#include "vsm_scenario.h"
#include "vsm_status.h"

#define FZ_LABEL "fuzz.json"          /* label of the scenario in messages */
#define FZ_MARK "\n@@events.csv\n"    /* separates the JSON part from the CSV part */
#define FZ_MAX_PLAN_N 64              /* plan (equilibrium: O(n^3) per Newton step) up to n */
#define FZ_MAX_REPLAY 20000           /* replay at most this many (events x nodes): the plan's
                                         insertion is quadratic for unsorted logs */
#define FZ_EQ_TOL 1e-10               /* residual an accepted equilibrium must meet here */
#define FZ_REF_SANE 1e300             /* omega_ref values checked for a finite schedule */

typedef struct {
  char *why;
  size_t cap;
  int bad;
} fz_ctx;

#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static void fz_fail(fz_ctx *c, const char *fmt, ...) {
  if (c->bad++)
    return; /* keep the first reason */
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(c->why, c->cap, fmt, ap);
  va_end(ap);
}

#define FZ_REQUIRE(c, cond, ...)                                                              \
  do {                                                                                        \
    if (!(cond))                                                                              \
      fz_fail((c), __VA_ARGS__);                                                              \
  } while (0)

/* ------------------------------------------------------------------------------------------ */
/* Temporary file for the CSV reader                                                          */

/* The reader and writer take a path. Where /proc/self/fd works, the file is unlinked at once
 * and reached through its descriptor, so nothing is left behind however the process ends
 * (libFuzzer often leaves by _Exit or a signal); otherwise a named file removed at exit. */
static char fz_tmp[4096];

static void fz_tmp_cleanup(void) {
  if (fz_tmp[0])
    unlink(fz_tmp);
}

static const char *fz_tmp_path(void) {
  if (fz_tmp[0])
    return fz_tmp;
  const char *dir = getenv("TMPDIR");
  if (!dir || !dir[0])
    dir = "/tmp";
  char name[4096];
  snprintf(name, sizeof name, "%s/vsm_fuzz_events_XXXXXX", dir);
  int fd = mkstemp(name);
  if (fd < 0)
    return NULL;
  snprintf(fz_tmp, sizeof fz_tmp, "/proc/self/fd/%d", fd);
  FILE *probe = fopen(fz_tmp, "w");
  if (probe) {
    fclose(probe);
    unlink(name); /* fd stays open: the file lives as long as the process */
    return fz_tmp;
  }
  close(fd);
  snprintf(fz_tmp, sizeof fz_tmp, "%s", name);
  atexit(fz_tmp_cleanup);
  return fz_tmp;
}

static int fz_write_file(const char *path, const char *p, size_t n) {
  FILE *f = fopen(path, "wb");
  if (!f)
    return -1;
  size_t w = n ? fwrite(p, 1, n, f) : 0;
  return fclose(f) == 0 && w == n ? 0 : -1;
}

/* ------------------------------------------------------------------------------------------ */
/* Contracts                                                                                  */

/* An error message: one non-empty line starting "<prefix>:". */
static void fz_check_msg(fz_ctx *c, const char *what, const char *err, const char *prefix) {
  size_t lp = strlen(prefix);
  if (!err[0]) {
    fz_fail(c, "%s: failed without a message", what);
    return;
  }
  if (strncmp(err, prefix, lp) != 0 || err[lp] != ':') {
    fz_fail(c, "%s: message not prefixed with \"%s:\": %s", what, prefix, err);
    return;
  }
  for (const char *p = err; *p; p++)
    if ((unsigned char)*p < 0x20 || *p == 0x7f) {
      fz_fail(c, "%s: message is not one line (byte 0x%02x at %zu)", what, (unsigned char)*p,
              (size_t)(p - err));
      return;
    }
}

static int fz_is_zero(const void *p, size_t n) {
  const unsigned char *b = p;
  for (size_t i = 0; i < n; i++)
    if (b[i])
      return 0;
  return 1;
}

/* Whether key is one of law's parameters. */
static int fz_law_has(const vsm_law *law, const char *key) {
  for (const vsm_law_param *q = law->params; q->key; q++)
    if (strcmp(q->key, key) == 0)
      return 1;
  return 0;
}

/* Node i by its type (nodes[].type): a known law whose name finds it again; its model
 * parameters are the node's; every key of its law (vsm_law.h's table) is finite and > 0 or
 * >= 0 as the table says; every other law's key is 0 (M, D are 0 for laws without them); the
 * controller is none or pi_washout, with Kp = Ki = 0 and tau = 1 when none. */
static void fz_check_node_law(fz_ctx *c, const vsm_scenario *s, size_t i) {
  const vsm_scn_node *d = &s->nodes[i];
  FZ_REQUIRE(c, (unsigned)d->prm.law < VSM_N_LAWS, "nodes[%zu]: law %d", i, (int)d->prm.law);
  if (c->bad)
    return;
  const vsm_law *own = vsm_law_get(d->prm.law);
  vsm_law_id back = VSM_N_LAWS;
  FZ_REQUIRE(c, vsm_law_find(vsm_law_name(d->prm.law), &back) == own && back == d->prm.law,
             "nodes[%zu]: type \"%s\" does not find its law", i, vsm_law_name(d->prm.law));
  vsm_node_params p;
  vsm_scenario_node_params(s, i, &p);
  FZ_REQUIRE(c, p.law == d->prm.law && p.ctrl == d->prm.ctrl && p.M == d->prm.M && p.D == d->prm.D &&
                    p.Kp == d->prm.Kp && p.Ki == d->prm.Ki && p.tau == d->prm.tau && p.mp == d->prm.mp &&
                    p.tau_f == d->prm.tau_f && p.eta == d->prm.eta && p.v_set == d->prm.v_set &&
                    p.R == d->prm.R && p.T_g == d->prm.T_g,
             "nodes[%zu]: vsm_scenario_node_params differs from the node", i);
  for (int k = 0; k < VSM_N_LAWS && !c->bad; k++)
    for (const vsm_law_param *q = vsm_law_get((vsm_law_id)k)->params; q->key && !c->bad; q++) {
      double v;
      memcpy(&v, (const char *)&p + q->offset, sizeof v);
      if (fz_law_has(own, q->key))
        FZ_REQUIRE(c, isfinite(v) && (q->strict ? v > 0.0 : v >= 0.0),
                   "nodes[%zu].%s %g accepted on a %s node (must be %s 0)", i, q->key, v,
                   own->name, q->strict ? ">" : ">=");
      else
        FZ_REQUIRE(c, v == 0.0, "nodes[%zu].%s %g on a %s node (not its key: must be 0)", i,
                   q->key, v, own->name);
    }
  FZ_REQUIRE(c, d->prm.ctrl == VSM_CTRL_NONE || d->prm.ctrl == VSM_CTRL_PI_WASHOUT,
             "nodes[%zu]: controller %d", i, (int)d->prm.ctrl);
  FZ_REQUIRE(c, d->prm.ctrl != VSM_CTRL_NONE || (d->prm.Kp == 0.0 && d->prm.Ki == 0.0 && d->prm.tau == 1.0),
             "nodes[%zu]: controller none with Kp %g, Ki %g, tau %g", i, d->prm.Kp, d->prm.Ki, d->prm.tau);
}

/* Everything vsm_scenario.h promises about a validated scenario. */
static void fz_check_scenario(fz_ctx *c, const vsm_scenario *s) {
  FZ_REQUIRE(c, s->path && strcmp(s->path, FZ_LABEL) == 0, "scenario: path is not the label");
  FZ_REQUIRE(c, s->name && s->name[0], "scenario: empty name");
  FZ_REQUIRE(c, s->dt > 0.0 && isfinite(s->dt), "scenario: dt %g", s->dt);
  FZ_REQUIRE(c, s->t_end >= s->dt && isfinite(s->t_end), "scenario: t_end %g", s->t_end);
  FZ_REQUIRE(c, s->steps >= 1, "scenario: steps %ld", s->steps);
  FZ_REQUIRE(c, s->output_every >= 1, "scenario: output_every %ld", s->output_every);
  FZ_REQUIRE(c, isfinite(s->omega_ref), "scenario: omega_ref %g", s->omega_ref);
  FZ_REQUIRE(c, s->n >= 2 && s->nodes && s->K, "scenario: n %zu", s->n);
  if (c->bad)
    return;
  const size_t n = s->n;
  double sumP = 0.0;
  for (size_t i = 0; i < n; i++) {
    const vsm_scn_node *d = &s->nodes[i];
    FZ_REQUIRE(c, d->id >= 1, "nodes[%zu].id 0", i);
    fz_check_node_law(c, s, i); /* M, D and the other laws' keys, by type */
    FZ_REQUIRE(c, isfinite(d->P), "nodes[%zu].P %g", i, d->P);
    FZ_REQUIRE(c, d->prm.Kp >= 0.0 && isfinite(d->prm.Kp), "nodes[%zu].Kp %g", i, d->prm.Kp);
    FZ_REQUIRE(c, d->prm.Ki >= 0.0 && isfinite(d->prm.Ki), "nodes[%zu].Ki %g", i, d->prm.Ki);
    FZ_REQUIRE(c, d->prm.tau > 0.0 && isfinite(d->prm.tau), "nodes[%zu].tau %g", i, d->prm.tau);
    FZ_REQUIRE(c, vsm_scenario_index_of(s, d->id) == (long)i, "nodes[%zu].id %u not unique", i,
               d->id);
    sumP += d->P;
    for (size_t j = 0; j < n; j++) {
      double k = s->K[i * n + j];
      FZ_REQUIRE(c, k >= 0.0 && isfinite(k), "K[%zu][%zu] %g", i, j, k);
      FZ_REQUIRE(c, k == s->K[j * n + i], "K not symmetric at %zu,%zu", i, j);
      const double ph = s->phi ? s->phi[i * n + j] : 0.0, phT = s->phi ? s->phi[j * n + i] : 0.0;
      FZ_REQUIRE(c, ph == phT && fabs(ph) < 1.5708 && (k != 0.0 || ph == 0.0), "phi[%zu][%zu] %g",
                 i, j, ph);
    }
    FZ_REQUIRE(c, s->K[i * n + i] == 0.0, "K[%zu][%zu] (self loop) %g", i, i, s->K[i * n + i]);
    if (c->bad)
      return;
  }
  (void)sumP; /* the balance rule is the plan's (|Omega| <= VSM_PLAN_OMEGA_TOL) */
  FZ_REQUIRE(c, s->n_dist == 0 || s->dist, "n_dist %zu without dist", s->n_dist);
  for (size_t d = 0; d < s->n_dist && !c->bad; d++) {
    const vsm_scn_disturbance *x = &s->dist[d];
    FZ_REQUIRE(c, x->node < n, "dist[%zu].node %zu", d, x->node);
    FZ_REQUIRE(c, x->step >= 0 && x->step <= s->steps, "dist[%zu].step %ld", d, x->step);
    FZ_REQUIRE(c, d == 0 || s->dist[d - 1].step <= x->step, "dist not sorted at %zu", d);
    FZ_REQUIRE(c, isfinite(x->dP), "dist[%zu].dP %g", d, x->dP);
  }
  FZ_REQUIRE(c, s->n_ref == 0 || s->ref, "n_ref %zu without ref", s->n_ref);
  for (size_t k = 0; k < s->n_ref && !c->bad; k++) {
    const vsm_scn_ref_point *r = &s->ref[k];
    FZ_REQUIRE(c, r->step >= 0 && r->step <= s->steps, "ref[%zu].step %ld", k, r->step);
    FZ_REQUIRE(c, k == 0 || s->ref[k - 1].step < r->step, "ref not increasing at %zu", k);
    FZ_REQUIRE(c, isfinite(r->value), "ref[%zu].value %g", k, r->value);
    FZ_REQUIRE(c, r->ramp ? r->over > 0.0 && isfinite(r->over) : r->over == 0.0,
               "ref[%zu].over %g", k, r->over);
  }
  const vsm_scn_delay *dl = &s->delay;
  FZ_REQUIRE(c, dl->coupling >= 0.0 && dl->coupling_steps >= 0, "delay.coupling %g", dl->coupling);
  FZ_REQUIRE(c, dl->reference >= 0.0 && dl->reference_steps >= 0, "delay.reference %g",
             dl->reference);
  FZ_REQUIRE(c, dl->jitter >= 0.0 && isfinite(dl->jitter), "delay.jitter %g", dl->jitter);
  FZ_REQUIRE(c, dl->loss >= 0.0 && dl->loss < 1.0, "delay.loss %g", dl->loss);
  FZ_REQUIRE(c, dl->n_links == 0 || dl->links, "n_links %zu without links", dl->n_links);
  for (size_t k = 0; k < dl->n_links && !c->bad; k++) {
    const vsm_scn_link_delay *l = &dl->links[k];
    FZ_REQUIRE(c, l->from < n && l->to < n && l->from != l->to, "links[%zu] %zu -> %zu", k,
               l->from, l->to);
    if (c->bad)
      return;
    FZ_REQUIRE(c, s->K[l->from * n + l->to] > 0.0, "links[%zu] not neighbours", k);
    FZ_REQUIRE(c, l->delay >= 0.0 && l->steps >= 0, "links[%zu].delay %g", k, l->delay);
  }
}

/* An accepted equilibrium, recomputed here: drift-corrected powers as vsm_plan.h describes,
 * P_e,i = P_i + gamma_i omega_ref - alpha_i Omega with each node's law's steady sensitivity
 * (vsm_law_steady: vsm D, droop 1/mp, dvoc v_set^2/eta with the reference, sg D + 1/R), in
 * the gauge of the plan's COI weights. */
static void fz_check_equilibrium(fz_ctx *c, const vsm_plan *pl, const double *P,
                                 double omega_ref, const double *theta, double ws,
                                 const char *what) {
  const vsm_scenario *s = pl->s;
  const size_t n = s->n;
  double g = 0.0, gabs = 0.0;
  FZ_REQUIRE(c, isfinite(ws), "%s: Omega = %g accepted", what, ws);
  for (size_t i = 0; i < n && !c->bad; i++) {
    FZ_REQUIRE(c, isfinite(theta[i]), "%s: theta[%zu] = %g accepted", what, i, theta[i]);
    double alpha, gamma;
    vsm_law_steady(&pl->params[i], &alpha, &gamma);
    double pe = P[i] + (gamma != 0.0 ? gamma * omega_ref : 0.0) - alpha * ws, sum = 0.0;
    for (size_t j = 0; j < n; j++)
      if (s->K[i * n + j] != 0.0)
        sum += s->K[i * n + j] * sin(theta[i] - theta[j] - (s->phi ? s->phi[i * n + j] : 0.0));
    FZ_REQUIRE(c, fabs(pe - sum) <= FZ_EQ_TOL, "%s: power residual %g at node %zu accepted", what,
               pe - sum, i);
    g += pl->coi_w[i] * theta[i];
    gabs += fabs(pl->coi_w[i] * theta[i]);
  }
  /* the gauge is imposed by subtracting the weighted mean: exact up to rounding of the sum */
  FZ_REQUIRE(c, fabs(g) <= FZ_EQ_TOL * (1.0 + gabs), "%s: COI gauge %g accepted", what, g);
}

/* The COI weights: each law's inertia (vsm, sg: M; droop: tau_f / mp; dvoc: 0), all 1 when
 * they sum to 0; and the plan is algebraic exactly when some node's law is. */
static void fz_check_weights(fz_ctx *c, const vsm_plan *pl) {
  const size_t n = pl->n;
  double wsum = 0.0;
  int any_alg = 0;
  for (size_t i = 0; i < n; i++) {
    wsum += vsm_law_inertia(&pl->params[i]);
    any_alg |= vsm_law_is_algebraic(&pl->params[i]) != 0;
  }
  for (size_t i = 0; i < n && !c->bad; i++) {
    double w = vsm_law_inertia(&pl->params[i]);
    FZ_REQUIRE(c, isfinite(pl->coi_w[i]) && pl->coi_w[i] >= 0.0 &&
                      pl->coi_w[i] == (wsum > 0.0 ? w : 1.0),
               "plan: coi_w[%zu] = %g (law inertia %g, sum %g)", i, pl->coi_w[i], w, wsum);
  }
  FZ_REQUIRE(c, (vsm_plan_algebraic(pl) != 0) == any_alg, "plan: algebraic %d, laws say %d",
             vsm_plan_algebraic(pl), any_alg);
}

static void fz_check_plan(fz_ctx *c, const vsm_scenario *s, const vsm_plan *pl) {
  const size_t n = s->n;
  FZ_REQUIRE(c, pl->n == n && pl->s == s, "plan: n %zu", pl->n);
  if (c->bad)
    return;
  size_t ne = 0;
  for (size_t i = 0; i < n * n; i++)
    ne += s->K[i] != 0.0;
  FZ_REQUIRE(c, pl->nb_off[0] == 0 && pl->nb_off[n] == ne, "plan: CSR %zu edges, K has %zu",
             pl->nb_off[n], ne);
  for (size_t i = 0; i < n && !c->bad; i++)
    for (size_t e = pl->nb_off[i]; e < pl->nb_off[i + 1]; e++) {
      FZ_REQUIRE(c, pl->nb_idx[e] < n && pl->nb_K[e] == s->K[i * n + pl->nb_idx[e]],
                 "plan: CSR edge %zu of node %zu", e, i);
      FZ_REQUIRE(c, pl->nb_delay[e] >= 0, "plan: negative link delay %ld", pl->nb_delay[e]);
    }
  fz_check_weights(c, pl);
  fz_check_equilibrium(c, pl, pl->P0, 0.0, pl->theta0, pl->Omega0, "initial equilibrium");
  FZ_REQUIRE(c, s->allow_imbalance || fabs(pl->Omega0) <= VSM_PLAN_OMEGA_TOL,
             "Omega %g accepted without allow_imbalance", pl->Omega0);
  FZ_REQUIRE(c, pl->eq0.lambda2 > 1e-9, "initial equilibrium: lambda2 %g accepted",
             pl->eq0.lambda2);
  if (pl->have_final_eq) {
    double *Pf = malloc(n * sizeof *Pf);
    if (Pf) {
      memcpy(Pf, pl->P0, n * sizeof *Pf);
      for (size_t e = 0; e < pl->n_ev; e++)
        Pf[pl->ev[e].node] += pl->ev[e].dP;
      double wf[3];
      vsm_plan_omega_ref(pl, s->steps, wf); /* the reference the run heads for */
      fz_check_equilibrium(c, pl, Pf, wf[0], pl->theta_final_eq, pl->Omega_final,
                           "final equilibrium");
      free(Pf);
    }
  }
  for (size_t e = 0; e < pl->n_ev && !c->bad; e++) {
    FZ_REQUIRE(c, pl->ev[e].node < n && pl->ev[e].step >= 0 && pl->ev[e].step <= s->steps,
               "plan: event %zu (node %zu, step %ld)", e, pl->ev[e].node, pl->ev[e].step);
    FZ_REQUIRE(c, e == 0 || pl->ev[e - 1].step <= pl->ev[e].step, "plan: events unsorted at %zu",
               e);
  }

  /* The broadcast reference: finite everywhere for sane values (see FZ_REF_SANE). */
  int sane = fabs(s->omega_ref) <= FZ_REF_SANE;
  for (size_t k = 0; k < s->n_ref; k++)
    sane = sane && fabs(s->ref[k].value) <= FZ_REF_SANE;
  const long probe[] = {0, 1, s->n_ref ? s->ref[s->n_ref - 1].step : 0, s->steps / 2,
                        s->steps - 1, s->steps};
  for (size_t k = 0; k < sizeof probe / sizeof probe[0] && !c->bad; k++) {
    double w[3];
    vsm_plan_omega_ref(pl, probe[k], w);
    FZ_REQUIRE(c, !sane || (isfinite(w[0]) && isfinite(w[1]) && isfinite(w[2])),
               "plan: omega_ref at step %ld not finite (%g %g %g)", probe[k], w[0], w[1], w[2]);
  }
  for (size_t k = 0; k < s->n_ref && !c->bad; k++) {
    double w[3];
    vsm_plan_omega_ref(pl, s->ref[k].step, w);
    FZ_REQUIRE(c, !sane || isfinite(w[0]), "plan: omega_ref at ref[%zu] not finite", k);
  }

  /* The delayed links the coordinator hands out, and their first steps. */
  vsm_link *links = malloc((ne ? ne : 1) * sizeof *links);
  if (!links)
    return;
  vsm_plan_links(pl, links);
  for (size_t e = 0; e < ne && !c->bad; e++) {
    FZ_REQUIRE(c, links[e].d >= 0 && links[e].dmax >= links[e].d, "link %zu: d %ld dmax %ld", e,
               links[e].d, links[e].dmax);
    long d0 = vsm_link_sample_delay(&links[e], 0);
    FZ_REQUIRE(c, d0 >= links[e].d && d0 <= links[e].dmax, "link %zu: sample delay %ld", e, d0);
    long last = -1;
    for (long m = 0; m <= 8 && m <= s->steps; m++) {
      long src = vsm_link_advance(&links[e], m);
      FZ_REQUIRE(c, src >= last && src <= m, "link %zu: sample %ld at step %ld", e, src, m);
      last = src;
    }
  }
  free(links);
}

/* The scenario's disturbances through events.csv and back, then replayed into the plan. */
static void fz_check_events_roundtrip(fz_ctx *c, const vsm_scenario *s, vsm_plan *pl) {
  const char *tmp = fz_tmp_path();
  if (!tmp)
    return;
  char err[512] = "";
  vsm_event_log out = {0, 0, NULL}, in = {0, 0, NULL};
  if (vsm_events_add_scenario(&out, s) != VSM_OK)
    goto done;
  int rc = vsm_events_write_csv(&out, s->dt, tmp, err, sizeof err);
  if (rc != VSM_OK)
    goto done; /* I/O trouble is not the code under test */
  rc = vsm_events_read_csv(tmp, &in, err, sizeof err);
  FZ_REQUIRE(c, rc == VSM_OK, "events round trip: read back failed (%d): %s", rc, err);
  FZ_REQUIRE(c, in.n == out.n, "events round trip: %zu written, %zu read", out.n, in.n);
  for (size_t k = 0; k < in.n && k < out.n && !c->bad; k++) {
    const vsm_event_rec *a = &out.v[k], *b = &in.v[k];
    FZ_REQUIRE(c, a->step == b->step && a->kind == b->kind && a->node == b->node &&
                      a->value == b->value && a->balanced == b->balanced &&
                      strcmp(a->source, b->source) == 0,
               "events round trip: record %zu differs", k);
  }
  if (pl && !c->bad) {
    long final_step = 0;
    size_t n_ev = pl->n_ev;
    err[0] = '\0';
    rc = vsm_events_apply(&in, FZ_LABEL, pl, &final_step, err, sizeof err);
    FZ_REQUIRE(c, rc == VSM_OK || rc == VSM_ENOMEM, "events round trip: replay refused (%d): %s",
               rc, err);
    if (rc == VSM_OK) {
      FZ_REQUIRE(c, final_step == -1, "events round trip: stop at %ld", final_step);
      FZ_REQUIRE(c, pl->n_ev == n_ev && pl->n_dist == s->n_dist,
                 "events round trip: %zu events / %zu disturbances after replay (had %zu / %zu)",
                 pl->n_ev, pl->n_dist, n_ev, s->n_dist);
    }
  }
done:
  vsm_events_free(&out);
  vsm_events_free(&in);
}

/* The CSV part of the input: strict reader, then replay when there is a plan. */
static void fz_check_events_input(fz_ctx *c, const char *csv, size_t len, vsm_plan *pl) {
  const char *tmp = fz_tmp_path();
  if (!tmp || fz_write_file(tmp, csv, len) != 0)
    return;
  char err[512] = "";
  vsm_event_log log = {0, 0, NULL};
  int rc = vsm_events_read_csv(tmp, &log, err, sizeof err);
  FZ_REQUIRE(c, rc == VSM_OK || rc == VSM_EINVAL || rc == VSM_ENOMEM,
             "events: read returned %d", rc);
  if (rc != VSM_OK && rc != VSM_ENOMEM) {
    /* The reader quotes fields, which may hold any byte but newline: only check the prefix. */
    FZ_REQUIRE(c, err[0] && strncmp(err, tmp, strlen(tmp)) == 0 && err[strlen(tmp)] == ':',
               "events: message not prefixed with the path: %s", err);
  }
  for (size_t k = 0; rc == VSM_OK && k < log.n && !c->bad; k++) {
    const vsm_event_rec *e = &log.v[k];
    FZ_REQUIRE(c, e->step >= 0, "events: record %zu step %ld", k, e->step);
    FZ_REQUIRE(c, e->kind == VSM_EV_STOP || isfinite(e->value), "events: record %zu value", k);
    FZ_REQUIRE(c, e->kind != VSM_EV_DP || e->node >= 1, "events: record %zu node 0", k);
    FZ_REQUIRE(c, memchr(e->source, '\0', sizeof e->source) != NULL, "events: source %zu", k);
  }
  if (rc == VSM_OK && pl && !c->bad && log.n <= FZ_MAX_REPLAY / (pl->n ? pl->n : 1)) {
    long final_step = 0;
    err[0] = '\0';
    rc = vsm_events_apply(&log, FZ_LABEL, pl, &final_step, err, sizeof err);
    FZ_REQUIRE(c, rc == VSM_OK || rc == VSM_EINVAL || rc == VSM_ENOMEM,
               "events: apply returned %d", rc);
    if (rc != VSM_OK)
      FZ_REQUIRE(c, err[0] && strncmp(err, FZ_LABEL ":", strlen(FZ_LABEL) + 1) == 0,
                 "events: apply message not prefixed with the label: %s", err);
    else
      FZ_REQUIRE(c, final_step >= -1 && final_step <= pl->s->steps, "events: stop at %ld",
                 final_step);
    if (rc == VSM_OK)
      for (size_t e = 0; e < pl->n_ev && !c->bad; e++)
        FZ_REQUIRE(c, e == 0 || pl->ev[e - 1].step <= pl->ev[e].step,
                   "events: plan events unsorted after replay at %zu", e);
  }
  vsm_events_free(&log);
}

/* The whole check. Returns 0, or 1 with the first broken contract in why. */
int vsm_fuzz_one(const uint8_t *data, size_t size, char *why, size_t whylen);
int vsm_fuzz_one(const uint8_t *data, size_t size, char *why, size_t whylen) {
  fz_ctx c = {why, whylen, 0};
  if (whylen)
    why[0] = '\0';
  const char *text = (const char *)data;
  size_t json_len = size;
  const char *csv = NULL;
  size_t csv_len = 0;
  const size_t ml = sizeof FZ_MARK - 1;
  for (size_t i = 0; i + ml <= size; i++)
    if (text[i] == '\n' && memcmp(text + i, FZ_MARK, ml) == 0) {
      json_len = i;
      csv = text + i + ml;
      csv_len = size - i - ml;
      break;
    }

  /* The JSON part in a buffer of its own exactly as long, so over-reads are seen. */
  char *json = malloc(json_len ? json_len : 1);
  if (!json)
    return 0;
  if (json_len)
    memcpy(json, text, json_len);

  vsm_scenario s;
  char err[1024];
  memset(err, 'x', sizeof err);
  int rc = vsm_scenario_parse(json_len ? json : NULL, json_len, FZ_LABEL, &s, err, sizeof err);
  FZ_REQUIRE(&c, memchr(err, '\0', sizeof err) != NULL, "parse: message not terminated");
  if (c.bad) {
    free(json);
    return 1;
  }
  FZ_REQUIRE(&c, rc == VSM_OK || rc == VSM_EINVAL || rc == VSM_ENOMEM, "parse: returned %d", rc);
  if (rc != VSM_OK) {
    if (rc != VSM_ENOMEM || err[0])
      fz_check_msg(&c, "parse", err, FZ_LABEL);
    FZ_REQUIRE(&c, fz_is_zero(&s, sizeof s), "parse: scenario not zeroed after failure");
  } else {
    FZ_REQUIRE(&c, err[0] == '\0', "parse: message on success: %s", err);
    fz_check_scenario(&c, &s);
  }

  vsm_plan plan;
  int planned = 0;
  if (rc == VSM_OK && !c.bad && s.n <= FZ_MAX_PLAN_N) {
    err[0] = '\0';
    int prc = vsm_plan_build(&s, &plan, err, sizeof err);
    /* VSM_EINVAL: unbalanced base powers (|Omega| too large without allow_imbalance) */
    FZ_REQUIRE(&c, prc == VSM_OK || prc == VSM_ENOSYNC || prc == VSM_EINVAL || prc == VSM_ENOMEM,
               "plan: returned %d", prc);
    if (prc == VSM_OK) {
      planned = 1;
      fz_check_plan(&c, &s, &plan);
    } else if (prc == VSM_ENOSYNC || prc == VSM_EINVAL) {
      fz_check_msg(&c, "plan", err, FZ_LABEL);
      FZ_REQUIRE(&c, prc != VSM_EINVAL || (!s.allow_imbalance && strstr(err, "Omega = ")),
                 "plan: EINVAL other than the balance rule: %s", err);
    }
  }
  if (rc == VSM_OK && !c.bad)
    fz_check_events_roundtrip(&c, &s, planned ? &plan : NULL);
  if (csv && !c.bad)
    fz_check_events_input(&c, csv, csv_len, planned ? &plan : NULL);

  if (planned)
    vsm_plan_free(&plan);
  vsm_scenario_free(&s);
  free(json);
  return c.bad ? 1 : 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  char why[1024];
  if (vsm_fuzz_one(data, size, why, sizeof why)) {
    fprintf(stderr, "vsm_fuzz: contract broken: %s\n", why);
    abort();
  }
  return 0;
}
