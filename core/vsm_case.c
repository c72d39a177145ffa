/* vsm_case: a parsed MATPOWER case (vsm_matpower) and its dynamic data (mpc.gen_dyn or a
 * vsm_dyn CSV) turned into the numerics' network (vsm_grid) and then into the generators'
 * swing network a scenario holds; see vsm_case.h. The maths (Ybus, the power flow, the Kron
 * reduction, the swing parameters) is numerics/vsm_grid.c's; here are the checks that need
 * the case (bus numbers, statuses, the dynamic data, connectivity, the mismatch of the case's
 * own solution, reciprocity) and their messages, which name the case's lines. */
#include "vsm_case.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_file.h"
#include "vsm_status.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define CASE_PF_TOL 1e-10 /* pu, Newton-Raphson convergence */
#define CASE_PF_MAXIT 30
#define CASE_RECIPROCITY_TOL 1e-9 /* relative |Yred_ij - Yred_ji| accepted as symmetric */

static void VSM_FILE_PRINTF(3, 4) note_f(vsm_case_note_fn fn, void *ctx, const char *fmt, ...) {
  if (!fn)
    return;
  char line[512];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  fn(ctx, line);
}

/* ------------------------------------------------------------------------------------------ */
/* The network                                                                                */

/* MATPOWER columns (0-based) */
enum { BUS_I = 0, BUS_TYPE = 1, PD = 2, QD = 3, GS = 4, BS = 5, VM = 7, VA = 8 };
enum { GEN_BUS = 0, PG = 1, QG = 2, VG = 5, GEN_STATUS = 7 };
enum { F_BUS = 0, T_BUS = 1, BR_R = 2, BR_X = 3, BR_B = 4, TAP = 8, SHIFT = 9, BR_STATUS = 10 };

typedef struct {
  unsigned id;
  size_t row;
} id_row;

static int cmp_id(const void *a, const void *b) {
  unsigned x = ((const id_row *)a)->id, y = ((const id_row *)b)->id;
  return x < y ? -1 : x > y;
}

static long find_row(const id_row *map, size_t n, double id) {
  if (!(id >= 1.0 && id <= 4294967295.0 && id == floor(id)))
    return -1;
  id_row key = {(unsigned)id, 0};
  const id_row *r = bsearch(&key, map, n, sizeof *map, cmp_id);
  return r ? (long)r->row : -1;
}

void vsm_case_net_free(vsm_case_net *net) {
  if (!net)
    return;
  free(net->g.bus);
  free(net->g.br);
  free(net->g.gen);
  free(net->bus_id);
  free(net->bus_line);
  free(net->gen_line);
  free(net->gen_row);
  free(net->gen_rule);
  memset(net, 0, sizeof *net);
}

#define ROW(m, r) ((m)->v + (r) * (m)->cols)

int vsm_case_network(const vsm_matpower *c, const vsm_dyn *dyn, vsm_dyn_rule rule,
                     vsm_case_net *net, vsm_case_note_fn note, void *nctx, char *err,
                     size_t errlen) {
  memset(net, 0, sizeof *net);
  if (err && errlen)
    err[0] = 0;
  const char *L = c->path ? c->path : "case";
  const vsm_matpower_matrix *B = &c->bus, *G = &c->gen, *R = &c->branch, *Y = &c->gen_dyn;
  size_t nbr = B->rows, ngr = G->rows, nlr = R->rows;
  int rc = VSM_ENOMEM;
  id_row *map = malloc((nbr ? nbr : 1) * sizeof *map);
  long *idx = malloc((nbr ? nbr : 1) * sizeof *idx); /* bus row -> network index, -1 isolated */
  long *gen_at = malloc((nbr ? nbr : 1) * sizeof *gen_at); /* bus row -> gen row, -1 */
  net->g.bus = malloc((nbr ? nbr : 1) * sizeof *net->g.bus);
  net->bus_id = malloc((nbr ? nbr : 1) * sizeof *net->bus_id);
  net->bus_line = malloc((nbr ? nbr : 1) * sizeof *net->bus_line);
  net->g.br = malloc((nlr ? nlr : 1) * sizeof *net->g.br);
  net->g.gen = malloc((ngr ? ngr : 1) * sizeof *net->g.gen);
  net->gen_line = malloc((ngr ? ngr : 1) * sizeof *net->gen_line);
  net->gen_row = malloc((ngr ? ngr : 1) * sizeof *net->gen_row);
  net->gen_rule = calloc(ngr ? ngr : 1, sizeof *net->gen_rule);
  net->rule = rule;
  if (!map || !idx || !gen_at || !net->g.bus || !net->bus_id || !net->bus_line || !net->g.br ||
      !net->g.gen || !net->gen_line || !net->gen_row || !net->gen_rule) {
    vsm_file_say(err, errlen, L, 0, "out of memory");
    goto fail;
  }
  rc = VSM_EINVAL;
  if (!B->present || !G->present || !R->present || B->cols < VSM_MATPOWER_BUS_COLS ||
      G->cols < VSM_MATPOWER_GEN_COLS || R->cols < VSM_MATPOWER_BRANCH_COLS ||
      !(c->baseMVA > 0.0) || !isfinite(c->baseMVA) || !(c->ref_freq > 0.0) ||
      !isfinite(c->ref_freq)) {
    vsm_file_say(err, errlen, L, 0, "incomplete case (mpc.baseMVA, mpc.bus, mpc.gen, mpc.branch)");
    goto fail;
  }
  net->g.baseMVA = c->baseMVA;
  /* buses */
  for (size_t r = 0; r < nbr; r++) {
    const double *b = ROW(B, r);
    int line = B->row_line[r];
    if (!(b[BUS_I] >= 1.0 && b[BUS_I] <= 4294967295.0 && b[BUS_I] == floor(b[BUS_I]))) {
      vsm_file_say(err, errlen, L, line, "mpc.bus: bus number must be a positive integer (got %g)",
          b[BUS_I]);
      goto fail;
    }
    map[r].id = (unsigned)b[BUS_I];
    map[r].row = r;
    double t = b[BUS_TYPE];
    if (!(t == 1.0 || t == 2.0 || t == 3.0 || t == 4.0)) {
      vsm_file_say(err, errlen, L, line, "mpc.bus: bus %u type must be 1, 2, 3 or 4 (got %g)",
                   map[r].id, t);
      goto fail;
    }
    const int cols[] = {PD, QD, GS, BS, VM, VA};
    const char *names[] = {"Pd", "Qd", "Gs", "Bs", "Vm", "Va"};
    for (size_t k = 0; k < 6; k++)
      if (!isfinite(b[cols[k]])) {
        vsm_file_say(err, errlen, L, line, "mpc.bus: bus %u %s must be finite (got %g)", map[r].id,
            names[k], b[cols[k]]);
        goto fail;
      }
    if (t != 4.0 && !(b[VM] > 0.0)) {
      vsm_file_say(err, errlen, L, line, "mpc.bus: bus %u Vm must be > 0 (got %g)", map[r].id,
                   b[VM]);
      goto fail;
    }
  }
  qsort(map, nbr, sizeof *map, cmp_id);
  for (size_t r = 1; r < nbr; r++)
    if (map[r].id == map[r - 1].id) {
      size_t a = map[r - 1].row < map[r].row ? map[r - 1].row : map[r].row;
      size_t z = map[r - 1].row < map[r].row ? map[r].row : map[r - 1].row;
      vsm_file_say(err, errlen, L, B->row_line[z],
                   "mpc.bus: bus number %u given twice (first at line %d)", map[r].id,
                   B->row_line[a]);
      goto fail;
    }
  size_t nb = 0, nref = 0;
  for (size_t r = 0; r < nbr; r++) {
    const double *b = ROW(B, r);
    gen_at[r] = -1;
    if (b[BUS_TYPE] == 4.0) {
      idx[r] = -1;
      note_f(note, nctx, "%s:%d: bus %u is isolated (type 4): skipped", L, B->row_line[r],
             (unsigned)b[BUS_I]);
      continue;
    }
    idx[r] = (long)nb;
    vsm_grid_bus *gb = &net->g.bus[nb];
    gb->type = (int)b[BUS_TYPE];
    if (gb->type == VSM_GRID_REF && nref++ > 0) {
      note_f(note, nctx, "%s:%d: bus %u is a second reference bus: treated as PV", L,
             B->row_line[r], (unsigned)b[BUS_I]);
      gb->type = VSM_GRID_PV;
    }
    gb->Pd = b[PD];
    gb->Qd = b[QD];
    gb->Gs = b[GS];
    gb->Bs = b[BS];
    gb->Vm = b[VM];
    gb->Va = b[VA] * M_PI / 180.0;
    net->bus_id[nb] = (unsigned)b[BUS_I];
    net->bus_line[nb] = B->row_line[r];
    nb++;
  }
  net->g.nb = nb;
  if (nb == 0) {
    vsm_file_say(err, errlen, L, B->line, "mpc.bus: no bus in service");
    goto fail;
  }
  if (nref == 0) {
    vsm_file_say(err, errlen, L, B->line, "mpc.bus: no reference bus (type 3)");
    goto fail;
  }
  /* branches */
  size_t nl = 0;
  for (size_t r = 0; r < nlr; r++) {
    const double *b = ROW(R, r);
    int line = R->row_line[r];
    long rf = find_row(map, nbr, b[F_BUS]), rt = find_row(map, nbr, b[T_BUS]);
    if (rf < 0 || rt < 0) {
      vsm_file_say(err, errlen, L, line, "mpc.branch: branch to unknown bus %g",
                   rf < 0 ? b[F_BUS] : b[T_BUS]);
      goto fail;
    }
    const int cols[] = {BR_R, BR_X, BR_B, TAP, SHIFT, BR_STATUS};
    const char *names[] = {"r", "x", "b", "ratio", "angle", "status"};
    for (size_t k = 0; k < 6; k++)
      if (!isfinite(b[cols[k]])) {
        vsm_file_say(err, errlen, L, line, "mpc.branch: %s must be finite (got %g)", names[k],
            b[cols[k]]);
        goto fail;
      }
    unsigned fi = (unsigned)b[F_BUS], ti = (unsigned)b[T_BUS];
    if (b[BR_STATUS] == 0.0) {
      note_f(note, nctx, "%s:%d: branch %u-%u is out of service: skipped", L, line, fi, ti);
      continue;
    }
    if (idx[rf] < 0 || idx[rt] < 0) {
      note_f(note, nctx, "%s:%d: branch %u-%u touches an isolated bus: skipped", L, line, fi, ti);
      continue;
    }
    if (rf == rt) {
      vsm_file_say(err, errlen, L, line, "mpc.branch: branch from bus %u to itself", fi);
      goto fail;
    }
    if (b[BR_R] == 0.0 && b[BR_X] == 0.0) {
      vsm_file_say(err, errlen, L, line, "mpc.branch: branch %u-%u has zero impedance (r = x = 0)",
                   fi, ti);
      goto fail;
    }
    if (b[TAP] < 0.0) {
      vsm_file_say(err, errlen, L, line, "mpc.branch: branch %u-%u tap ratio must be >= 0 (got %g)",
                   fi, ti, b[TAP]);
      goto fail;
    }
    vsm_grid_branch *gb = &net->g.br[nl++];
    gb->f = (size_t)idx[rf];
    gb->t = (size_t)idx[rt];
    gb->r = b[BR_R];
    gb->x = b[BR_X];
    gb->b = b[BR_B];
    gb->ratio = b[TAP];
    gb->shift = b[SHIFT] * M_PI / 180.0;
  }
  net->g.nl = nl;
  /* generators */
  if (dyn && Y->present)
    note_f(note, nctx, "%s: dynamic data from %s, not from mpc.gen_dyn", L,
           dyn->path ? dyn->path : "--dyn");
  if (!dyn && !Y->present && rule == VSM_DYN_RULE_NONE) {
    vsm_file_say(err, errlen, L, G->line,
                 "no mpc.gen_dyn matrix [x'_d H D], no dynamic-data file and no rule to "
                 "estimate them (--dyn-rule)");
    goto fail;
  }
  size_t ng = 0;
  for (size_t r = 0; r < ngr; r++) {
    const double *gr = ROW(G, r);
    int line = G->row_line[r];
    long br = find_row(map, nbr, gr[GEN_BUS]);
    if (br < 0) {
      vsm_file_say(err, errlen, L, line, "mpc.gen: generator at unknown bus %g", gr[GEN_BUS]);
      goto fail;
    }
    unsigned bus = (unsigned)gr[GEN_BUS];
    const int cols[] = {PG, QG, VG, GEN_STATUS};
    const char *names[] = {"Pg", "Qg", "Vg", "status"};
    for (size_t k = 0; k < 4; k++)
      if (!isfinite(gr[cols[k]])) {
        vsm_file_say(err, errlen, L, line,
                     "mpc.gen: generator on bus %u %s must be finite (got %g)", bus, names[k],
                     gr[cols[k]]);
        goto fail;
      }
    if (!(gr[GEN_STATUS] > 0.0)) {
      note_f(note, nctx, "%s:%d: generator on bus %u is out of service: skipped", L, line, bus);
      continue;
    }
    if (idx[br] < 0) {
      note_f(note, nctx, "%s:%d: generator on isolated bus %u: skipped", L, line, bus);
      continue;
    }
    if (gen_at[br] >= 0) {
      vsm_file_say(err, errlen, L, line,
          "mpc.gen: a second generator on bus %u (first at line %d): node ids are bus "
          "numbers, so one generator per bus",
          bus, G->row_line[gen_at[br]]);
      goto fail;
    }
    if (!(gr[VG] > 0.0)) {
      vsm_file_say(err, errlen, L, line, "mpc.gen: generator on bus %u Vg must be > 0 (got %g)",
                   bus, gr[VG]);
      goto fail;
    }
    gen_at[br] = (long)r;
    double xd, H, D;
    const char *dl = L;
    int dline = line;
    size_t k = 0;
    if (dyn)
      while (k < dyn->n && dyn->bus[k] != bus)
        k++;
    if ((dyn && k == dyn->n) || (!dyn && !Y->present)) {
      /* no machine data: the rule's estimate from the case's Pg, refreshed from the solved
       * Pg by vsm_case_swing_build() */
      if (vsm_dyn_estimate(rule, gr[PG], &xd, &H, &D) != VSM_OK) {
        vsm_file_say(err, errlen, dyn && dyn->path ? dyn->path : "--dyn", 0,
            "no row for the generator on bus %u (%s:%d)", bus, L, line);
        goto fail;
      }
      net->gen_rule[ng] = 1;
      net->n_rule++;
    } else if (dyn) {
      xd = dyn->xd[k];
      H = dyn->H[k];
      D = dyn->D[k];
      dl = dyn->path ? dyn->path : "--dyn";
      dline = dyn->line[k];
    } else {
      const double *d = ROW(Y, r);
      xd = d[0];
      H = d[1];
      D = d[2];
      dline = Y->row_line[r];
    }
    if (!(xd > 0.0) || !isfinite(xd)) {
      vsm_file_say(err, errlen, dl, dline, "generator on bus %u: x'_d must be > 0 (got %g)", bus,
                   xd);
      goto fail;
    }
    if (!(H > 0.0) || !isfinite(H)) {
      vsm_file_say(err, errlen, dl, dline, "generator on bus %u: H must be > 0 (got %g)", bus, H);
      goto fail;
    }
    if (!(D >= 0.0) || !isfinite(D)) {
      vsm_file_say(err, errlen, dl, dline, "generator on bus %u: D must be >= 0 (got %g)", bus, D);
      goto fail;
    }
    vsm_grid_gen *gg = &net->g.gen[ng];
    gg->bus = (size_t)idx[br];
    gg->Pg = gr[PG];
    gg->Qg = gr[QG];
    gg->Vg = gr[VG];
    gg->xd = xd;
    gg->H = H;
    gg->D = D;
    net->gen_line[ng] = line;
    net->gen_row[ng] = r;
    ng++;
  }
  net->g.ng = ng;
  if (dyn)
    for (size_t k = 0; k < dyn->n; k++) {
      long br = find_row(map, nbr, (double)dyn->bus[k]);
      if (br < 0 || gen_at[br] < 0)
        note_f(note, nctx, "%s:%d: bus %u has no generator in service: row ignored",
               dyn->path ? dyn->path : "--dyn", dyn->line[k], dyn->bus[k]);
    }
  if (net->n_rule)
    note_f(note, nctx,
           "%s: %zu of %zu generators have no machine data: x'_d, H, D from the %s rule on "
           "their Pg",
           L, net->n_rule, ng, vsm_dyn_rule_name(rule));
  if (ng < 2) {
    vsm_file_say(err, errlen, L, G->line,
                 "mpc.gen: %zu generator(s) in service, a scenario needs at least 2", ng);
    goto fail;
  }
  for (size_t i = 0; i < nb; i++)
    if (net->g.bus[i].type == VSM_GRID_PV) {
      int has = 0;
      for (size_t k = 0; k < ng; k++)
        has |= net->g.gen[k].bus == i;
      if (!has)
        note_f(note, nctx, "%s:%d: PV bus %u has no generator in service: treated as PQ", L,
               net->bus_line[i], net->bus_id[i]);
    }
  size_t lost = 0;
  int isl = vsm_grid_islanded(&net->g, &lost);
  if (isl == VSM_ENOMEM) {
    rc = VSM_ENOMEM;
    vsm_file_say(err, errlen, L, 0, "out of memory");
    goto fail;
  }
  if (isl) {
    vsm_file_say(err, errlen, L, net->bus_line[lost],
        "islanded network: bus %u is not connected to bus %u", net->bus_id[lost],
        net->bus_id[0]);
    goto fail;
  }
  free(map);
  free(idx);
  free(gen_at);
  return VSM_OK;
fail:
  if (rc != VSM_ENOMEM)
    rc = VSM_EINVAL;
  free(map);
  free(idx);
  free(gen_at);
  vsm_case_net_free(net);
  return rc;
}

/* ------------------------------------------------------------------------------------------ */
/* The swing network                                                                          */

void vsm_case_swing_free(vsm_case_swing *sw) {
  if (!sw)
    return;
  free(sw->id);
  free(sw->E);
  free(sw->Yred);
  free(sw->K);
  free(sw->phi);
  free(sw->P);
  free(sw->M);
  free(sw->D);
  memset(sw, 0, sizeof *sw);
}

int vsm_case_swing_build(const vsm_matpower *c, vsm_case_net *net, bool solve_pf,
                         vsm_case_swing *sw, vsm_case_note_fn note, void *nctx, char *err,
                         size_t errlen) {
  memset(sw, 0, sizeof *sw);
  if (err && errlen)
    err[0] = 0;
  const char *L = c->path ? c->path : "case";
  vsm_grid *g = &net->g;
  size_t nb = g->nb, ng = g->ng;
  int rc = VSM_ENOMEM;
  double complex *Y = malloc(nb * nb * sizeof *Y);
  sw->n = ng;
  sw->id = malloc(ng * sizeof *sw->id);
  sw->E = malloc(ng * sizeof *sw->E);
  sw->Yred = malloc(ng * ng * sizeof *sw->Yred);
  sw->K = malloc(ng * ng * sizeof *sw->K);
  sw->phi = malloc(ng * ng * sizeof *sw->phi);
  sw->P = malloc(ng * sizeof *sw->P);
  sw->M = malloc(ng * sizeof *sw->M);
  sw->D = malloc(ng * sizeof *sw->D);
  if (!Y || !sw->id || !sw->E || !sw->Yred || !sw->K || !sw->phi || !sw->P || !sw->M || !sw->D) {
    vsm_file_say(err, errlen, L, 0, "out of memory");
    goto fail;
  }
  rc = VSM_EINVAL;
  size_t bad = 0;
  if (vsm_grid_ybus(g, Y, &bad) != VSM_OK) {
    vsm_file_say(err, errlen, L, c->branch.line, "mpc.branch: branch %zu cannot enter Ybus",
                 bad + 1);
    goto fail;
  }
  size_t worst = 0;
  sw->mismatch_case = vsm_grid_mismatch(g, Y, &worst);
  sw->mismatch_bus = net->bus_id[worst];
  sw->mismatch = sw->mismatch_case;
  sw->pf_iterations = -1;
  if (solve_pf) {
    note_f(note, nctx, "%s: power flow: Newton-Raphson from the case's Vm, Va; Q limits ignored",
           L);
    vsm_grid_pf_info info;
    rc = vsm_grid_powerflow(g, Y, CASE_PF_TOL, CASE_PF_MAXIT, &info);
    if (rc == VSM_ENOMEM) {
      vsm_file_say(err, errlen, L, 0, "out of memory");
      goto fail;
    }
    if (rc != VSM_OK) {
      if (rc == VSM_EINVAL)
        vsm_file_say(err, errlen, L, c->bus.line,
            "power flow: the reference bus has no generator in service");
      else
        vsm_file_say(err, errlen, L, c->bus.line,
            "power flow did not converge (mismatch %.3g pu after %d iterations)", info.mismatch,
            info.iterations);
      rc = VSM_EINVAL;
      goto fail;
    }
    sw->pf_iterations = info.iterations;
    sw->mismatch = vsm_grid_mismatch(g, Y, &worst);
    rc = VSM_EINVAL;
  } else if (!(sw->mismatch_case <= VSM_CASE_MAX_MISMATCH)) {
    vsm_file_say(err, errlen, L, net->bus_line[worst],
        "the case's power flow solution has a bus power mismatch of %.3g pu at bus %u, above "
        "%g pu (solve the power flow first: --solve-pf)",
        sw->mismatch_case, sw->mismatch_bus, VSM_CASE_MAX_MISMATCH);
    goto fail;
  }
  /* Estimated machine data from the Pg the reduction uses: after the power flow, the slack
   * unit's solved output. */
  for (size_t k = 0; k < ng; k++)
    if (net->gen_rule && net->gen_rule[k] &&
        vsm_dyn_estimate(net->rule, g->gen[k].Pg, &g->gen[k].xd, &g->gen[k].H,
                         &g->gen[k].D) != VSM_OK) {
      vsm_file_say(err, errlen, L, net->gen_line[k],
                   "generator on bus %u: no estimate of its machine data (Pg %g MW)",
                   net->bus_id[g->gen[k].bus], g->gen[k].Pg);
      goto fail;
    }
  rc = vsm_grid_reduce(g, Y, sw->E, sw->Yred);
  if (rc == VSM_ENOMEM) {
    vsm_file_say(err, errlen, L, 0, "out of memory");
    goto fail;
  }
  if (rc != VSM_OK) {
    vsm_file_say(err, errlen, L, c->bus.line,
        "singular reduction: the bus admittance matrix with loads and x'_d cannot be factorised");
    rc = VSM_EINVAL;
    goto fail;
  }
  for (size_t i = 0; i < ng; i++) {
    sw->id[i] = net->bus_id[g->gen[i].bus];
    for (size_t j = 0; j < i; j++) {
      double complex a = sw->Yred[i * ng + j], b = sw->Yred[j * ng + i];
      if (!(cabs(a - b) <= CASE_RECIPROCITY_TOL * fmax(cabs(a), cabs(b)))) {
        int line = c->branch.line;
        for (size_t r = 0; r < c->branch.rows; r++)
          if (ROW(&c->branch, r)[SHIFT] != 0.0 && ROW(&c->branch, r)[BR_STATUS] != 0.0) {
            line = c->branch.row_line[r];
            break;
          }
        vsm_file_say(err, errlen, L, line,
            "the reduced network is not reciprocal (phase shifter?): Y_red between buses %u "
            "and %u differs by direction, and scenario edges are symmetric",
            sw->id[j], sw->id[i]);
        goto fail;
      }
    }
  }
  vsm_grid_swing(g, c->ref_freq, sw->E, sw->Yred, sw->K, sw->phi, sw->P, sw->M, sw->D);
  for (size_t k = 0; k < ng * ng; k++)
    if (!isfinite(sw->K[k]) || !isfinite(sw->phi[k])) {
      vsm_file_say(err, errlen, L, c->bus.line,
                   "singular reduction: non-finite reduced admittance");
      goto fail;
    }
  /* The scenario's coupling K sin(. - phi) holds |phi| < pi/2 only (a transfer admittance
   * with a positive imaginary part, as a reduced network of inductive lines has). */
  for (size_t i = 0; i < ng; i++)
    for (size_t j = i + 1; j < ng; j++)
      if (sw->K[i * ng + j] > 0.0 && !(fabs(sw->phi[i * ng + j]) < M_PI / 2.0)) {
        vsm_file_say(err, errlen, L, c->bus.line,
            "the reduced network couples buses %u and %u with phi = %.6g rad, outside "
            "(-pi/2, pi/2) (a capacitive transfer admittance), which a scenario cannot hold",
            sw->id[i], sw->id[j], sw->phi[i * ng + j]);
        goto fail;
      }
  for (size_t i = 0; i < ng; i++)
    if (!isfinite(sw->P[i]) || !isfinite(creal(sw->E[i])) || !isfinite(cimag(sw->E[i]))) {
      vsm_file_say(err, errlen, L, net->gen_line[i], "generator on bus %u: non-finite EMF or power",
          sw->id[i]);
      goto fail;
    }
  free(Y);
  return VSM_OK;
fail:
  if (rc != VSM_ENOMEM)
    rc = VSM_EINVAL; /* a sub-step's VSM_OK must not leak out of a failure */
  free(Y);
  vsm_case_swing_free(sw);
  return rc;
}
