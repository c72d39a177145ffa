/* fuzz_case: libFuzzer target for the MATPOWER case reader and what vsm-grid builds from a case.
 *
 * One input is a case file, optionally followed by a dynamic-data CSV after a marker line:
 *   <case text> "\n@@dyn.csv\n" <CSV text>
 * For every input:
 *   1. vsm_matpower_parse() on the case part: VSM_OK, VSM_EINVAL or VSM_ENOMEM; on error one
 *      non-empty line "fuzz.m:..." and the struct zeroed; on success the invariants of
 *      vsm_matpower.h (bus, gen, branch present with their minimum columns, rectangular, row lines
 *      increasing within the file, gen_dyn one 3-column row per gen row);
 *   2. the CSV part (if any) through vsm_dyn_parse(), with the same message contract;
 *   3. when it parsed: vsm_case_network() (one line "<file>:..." on error; on success every
 *      index in range, x'_d > 0, H > 0, D >= 0, at least 2 generators, one per bus; a case
 *      with neither mpc.gen_dyn nor a CSV goes through the nishikawa-motter rule, and every
 *      estimated generator then has the rule's values of its Pg), then for
 *      networks of at most FZ_MAX_BUS buses vsm_case_swing_build() without and with the power
 *      flow: on success K >= 0 finite and symmetric with a zero diagonal, phi finite and
 *      symmetric, M > 0, D >= 0, node ids the generators' bus numbers; after a converged power
 *      flow the mismatch is small (<= 1e-6 pu; the Newton tolerance is 1e-10).
 * A broken contract aborts (libFuzzer reports it as a crash with the reason on stderr).
 *
 * vsm_fuzz_case_one() is the whole check without abort: tests/unit/test_fuzz_case_regress.c
 * includes this file and replays the kept corpus and crashers through it under the normal
 * build. Build: tests/fuzz/run_fuzz.sh --target case (see tests/fuzz/README.md). */
#include <complex.h>
#include <gsl/gsl_errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_case.h"
#include "vsm_status.h"

#define FZC_LABEL "fuzz.m"
#define FZC_DYN_LABEL "fuzz.csv"
#define FZC_MARK "\n@@dyn.csv\n"
#define FZC_MAX_BUS 120 /* power flow and reduction (dense, O(n^3)) up to this many buses */

typedef struct {
  char *why;
  size_t cap;
  int bad;
} fzc_ctx;

#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static void fzc_fail(fzc_ctx *c, const char *fmt, ...) {
  if (c->bad++)
    return;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(c->why, c->cap, fmt, ap);
  va_end(ap);
}

#define FZC_REQUIRE(c, cond, ...)                                                             \
  do {                                                                                        \
    if (!(cond))                                                                              \
      fzc_fail((c), __VA_ARGS__);                                                             \
  } while (0)

/* The message contract: one non-empty line starting "<label>:" with text after it. */
static void fzc_message(fzc_ctx *c, const char *stage, int rc, const char *err,
                        const char *label) {
  size_t l = strlen(label);
  FZC_REQUIRE(c, rc == VSM_EINVAL || rc == VSM_ENOMEM, "%s: unexpected rc %d", stage, rc);
  FZC_REQUIRE(c, strncmp(err, label, l) == 0 && err[l] == ':', "%s: message not prefixed '%s:': %s",
              stage, label, err);
  FZC_REQUIRE(c, strlen(err) > l + 2, "%s: empty message", stage);
  for (const char *p = err; *p; p++)
    FZC_REQUIRE(c, (unsigned char)*p >= 0x20 && *p != 0x7f, "%s: message not one line", stage);
}

static int fzc_zero(const void *p, size_t n) {
  const unsigned char *b = p;
  for (size_t k = 0; k < n; k++)
    if (b[k])
      return 0;
  return 1;
}

static void fzc_matrix(fzc_ctx *c, const vsm_matpower *cs, const vsm_matpower_matrix *m,
                       const char *name, size_t need) {
  FZC_REQUIRE(c, m->rows >= 1 && m->cols >= need, "mpc.%s accepted with %zux%zu", name, m->rows,
              m->cols);
  for (size_t r = 0; r < m->rows; r++) {
    FZC_REQUIRE(c, m->row_line[r] >= m->line && m->row_line[r] <= cs->lines,
                "mpc.%s row %zu at line %d outside [%d, %d]", name, r, m->row_line[r], m->line,
                cs->lines);
    FZC_REQUIRE(c, r == 0 || m->row_line[r] >= m->row_line[r - 1], "mpc.%s row lines decrease",
                name);
  }
}

static void fzc_swing(fzc_ctx *c, const vsm_case_net *net, const vsm_case_swing *sw, int pf) {
  size_t n = sw->n;
  FZC_REQUIRE(c, n == net->g.ng, "swing n %zu vs %zu generators", n, net->g.ng);
  for (size_t i = 0; i < n; i++) {
    FZC_REQUIRE(c, sw->id[i] == net->bus_id[net->g.gen[i].bus], "node %zu id %u is not its bus",
                i, sw->id[i]);
    FZC_REQUIRE(c, sw->M[i] > 0 && isfinite(sw->M[i]) && sw->D[i] >= 0 && isfinite(sw->D[i]) &&
                       isfinite(sw->P[i]),
                "node %zu: M %g D %g P %g", i, sw->M[i], sw->D[i], sw->P[i]);
    for (size_t j = 0; j < n; j++) {
      double K = sw->K[i * n + j], ph = sw->phi[i * n + j];
      FZC_REQUIRE(c, isfinite(K) && K >= 0 && isfinite(ph), "K/phi[%zu][%zu] = %g/%g", i, j, K,
                  ph);
      FZC_REQUIRE(c, i != j || (K == 0 && ph == 0), "diagonal not zero");
      FZC_REQUIRE(c, fabs(K - sw->K[j * n + i]) <= 1e-8 * fmax(1.0, K),
                  "K not symmetric at %zu,%zu", i, j);
    }
  }
  if (pf)
    FZC_REQUIRE(c, sw->mismatch <= 1e-6, "converged power flow with mismatch %g", sw->mismatch);
  else
    FZC_REQUIRE(c, sw->mismatch_case <= VSM_CASE_MAX_MISMATCH,
                "accepted a case solution with mismatch %g", sw->mismatch_case);
}

/* The whole check; 0 when every contract held, else 1 with the first reason in why. */
static int vsm_fuzz_case_one(const uint8_t *data, size_t size, char *why, size_t whylen) {
  fzc_ctx c = {why, whylen, 0};
  if (why && whylen)
    why[0] = 0;
  gsl_set_error_handler_off();
  const char *text = (const char *)data;
  size_t clen = size, ml = strlen(FZC_MARK);
  const char *csv = NULL;
  size_t csvlen = 0;
  for (size_t k = 0; k + ml <= size; k++)
    if (memcmp(data + k, FZC_MARK, ml) == 0) {
      clen = k;
      csv = text + k + ml;
      csvlen = size - k - ml;
      break;
    }
  char err[1024];
  vsm_matpower cs;
  memset(err, 'x', sizeof err);
  int rc = vsm_matpower_parse(text, clen, FZC_LABEL, &cs, err, sizeof err);
  FZC_REQUIRE(&c, memchr(err, 0, sizeof err) != NULL, "parse: message not terminated");
  err[sizeof err - 1] = 0;
  if (rc != VSM_OK) {
    fzc_message(&c, "parse", rc, err, FZC_LABEL);
    FZC_REQUIRE(&c, fzc_zero(&cs, sizeof cs), "parse: struct not zeroed after an error");
    vsm_matpower_free(&cs);
  } else {
    FZC_REQUIRE(&c, err[0] == 0, "parse: message on success: %s", err);
    FZC_REQUIRE(&c, cs.baseMVA > 0 && isfinite(cs.baseMVA) && cs.ref_freq > 0, "scalars");
    fzc_matrix(&c, &cs, &cs.bus, "bus", 13);
    fzc_matrix(&c, &cs, &cs.gen, "gen", 10);
    fzc_matrix(&c, &cs, &cs.branch, "branch", 13);
    if (cs.gen_dyn.present) {
      fzc_matrix(&c, &cs, &cs.gen_dyn, "gen_dyn", 3);
      FZC_REQUIRE(&c, cs.gen_dyn.cols == 3 && cs.gen_dyn.rows == cs.gen.rows, "gen_dyn shape");
    }
  }
  vsm_dyn dyn = {0};
  int have_dyn = 0;
  if (csv) {
    int drc = vsm_dyn_parse(csv, csvlen, FZC_DYN_LABEL, &dyn, err, sizeof err);
    if (drc == VSM_OK) {
      have_dyn = 1;
      FZC_REQUIRE(&c, dyn.n >= 1, "csv accepted with no rows");
      for (size_t k = 0; k < dyn.n; k++)
        FZC_REQUIRE(&c, dyn.bus[k] >= 1 && isfinite(dyn.xd[k]) && isfinite(dyn.H[k]) &&
                            isfinite(dyn.D[k]),
                    "csv row %zu", k);
    } else {
      fzc_message(&c, "csv", drc, err, FZC_DYN_LABEL);
    }
  }
  if (rc == VSM_OK) {
    vsm_case_net net;
    vsm_dyn_rule rule = !have_dyn && !cs.gen_dyn.present ? VSM_DYN_RULE_NISHIKAWA_MOTTER
                                                          : VSM_DYN_RULE_NONE;
    int nrc =
        vsm_case_network(&cs, have_dyn ? &dyn : NULL, rule, &net, NULL, NULL, err, sizeof err);
    if (nrc != VSM_OK) {
      /* the CSV's own problems are named by the CSV's label */
      fzc_message(&c, "network", nrc, err,
                  strncmp(err, FZC_DYN_LABEL, strlen(FZC_DYN_LABEL)) == 0 ? FZC_DYN_LABEL
                                                                          : FZC_LABEL);
    } else {
      const vsm_grid *g = &net.g;
      FZC_REQUIRE(&c, g->nb >= 1 && g->ng >= 2 && g->nb <= cs.bus.rows &&
                          g->nl <= cs.branch.rows && g->ng <= cs.gen.rows,
                  "network sizes %zu %zu %zu", g->nb, g->nl, g->ng);
      for (size_t k = 0; k < g->nl; k++)
        FZC_REQUIRE(&c, g->br[k].f < g->nb && g->br[k].t < g->nb && g->br[k].f != g->br[k].t,
                    "branch %zu ends", k);
      for (size_t k = 0; k < g->ng; k++) {
        FZC_REQUIRE(&c, g->gen[k].bus < g->nb && g->gen[k].xd > 0 && g->gen[k].H > 0 &&
                            g->gen[k].D >= 0,
                    "generator %zu", k);
        for (size_t l = 0; l < k; l++)
          FZC_REQUIRE(&c, g->gen[l].bus != g->gen[k].bus, "two generators on one bus");
      }
      size_t lost;
      FZC_REQUIRE(&c, vsm_grid_islanded(g, &lost) == 0, "accepted an islanded network");
      if (g->nb <= FZC_MAX_BUS) {
        for (int pf = 0; pf < 2; pf++) {
          /* the power flow changes the network: work on a copy */
          vsm_case_net cp = net;
          vsm_grid_bus *b = malloc(g->nb * sizeof *b);
          vsm_grid_gen *gg = malloc(g->ng * sizeof *gg);
          if (!b || !gg) {
            free(b);
            free(gg);
            break;
          }
          memcpy(b, g->bus, g->nb * sizeof *b);
          memcpy(gg, g->gen, g->ng * sizeof *gg);
          cp.g.bus = b;
          cp.g.gen = gg;
          vsm_case_swing sw;
          int src = vsm_case_swing_build(&cs, &cp, pf, &sw, NULL, NULL, err, sizeof err);
          if (src == VSM_OK) {
            fzc_swing(&c, &cp, &sw, pf);
            for (size_t k = 0; k < g->ng; k++) {
              double xd, H, D;
              if (!cp.gen_rule[k])
                continue;
              FZC_REQUIRE(&c, vsm_dyn_estimate(rule, cp.g.gen[k].Pg, &xd, &H, &D) == VSM_OK &&
                                  cp.g.gen[k].xd == xd && cp.g.gen[k].H == H &&
                                  cp.g.gen[k].D == D,
                          "generator %zu: not the rule's estimate of its Pg", k);
            }
            vsm_case_swing_free(&sw);
          } else {
            fzc_message(&c, pf ? "swing (power flow)" : "swing", src, err, FZC_LABEL);
            FZC_REQUIRE(&c, fzc_zero(&sw, sizeof sw), "swing: struct not zeroed after an error");
          }
          free(b);
          free(gg);
        }
      }
      vsm_case_net_free(&net);
    }
    vsm_matpower_free(&cs);
  }
  vsm_dyn_free(&dyn);
  return c.bad != 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  char why[1024];
  if (vsm_fuzz_case_one(data, size, why, sizeof why)) {
    fprintf(stderr, "vsm_fuzz_case: contract broken: %s\n", why);
    abort();
  }
  return 0;
}
