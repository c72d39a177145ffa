/* test_case: the MATPOWER case reader (core/vsm_matpower) and the dynamic-data CSV
 * (core/vsm_dyn) on small texts: the MATLAB subset (comments, continuations, rows split by ';'
 * and/or new lines, commas, cell arrays and other fields skipped), the network built from it (statuses, isolated buses, bus-number mapping,
 * dynamic data from mpc.gen_dyn, CSV or the nishikawa-motter rule) and every refusal as one line
 * "<file>:<line>: ...". */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_case.h"
#include "vsm_status.h"
#include "vsm_test.h"

/* A 3-bus, 2-generator case with arbitrary bus numbers (10, 20, 30). Line numbers matter:
 * keep them in step with the comments. */
static const char *base_case =
    "function mpc = tiny\n"                                                  /* 1 */
    "% a comment\n"                                                          /* 2 */
    "mpc.version = '2';\n"                                                   /* 3 */
    "mpc.baseMVA = 100;\n"                                                   /* 4 */
    "mpc.bus = [\n"                                                          /* 5 */
    "  10 3 0 0 0 0 1 1.0 0 345 1 1.1 0.9;\n"                                /* 6 */
    "  20 2 0 0 0 0 1 1.0 0 345 1 1.1 0.9\n"                                 /* 7 */
    "  30 1 50, 10, 0 0 1 1.0 0 345 1 1.1 0.9;  % load bus\n"                /* 8 */
    "];\n"                                                                   /* 9 */
    "mpc.gen = [ 10 25 0 300 -300 1.0 100 1 250 10;\n"                       /* 10 */
    "  20 25 0 300 -300 1.0 100 1 250 10;\n"                                 /* 11 */
    "];\n"                                                                   /* 12 */
    "mpc.branch = [\n"                                                       /* 13 */
    "  10 30 0.01 0.1 0.02 250 250 250 0 0 1 -360 360;\n"                    /* 14 */
    "  20 30 0.01 0.1 0.02 250 250 250 0 0 1 ...\n"                          /* 15 */
    "     -360 360;\n"                                                       /* 16 */
    "];\n"                                                                   /* 17 */
    "mpc.gencost = [2 0 0 3 0.1 1 0; 2 0 0 3 0.1 1 0];\n"                    /* 18 */
    "mpc.bus_name = { 'A'; 'B}'; 'C' };\n"                                   /* 19 */
    "mpc.gen_dyn = [0.1 5 1; 0.2 4 1];\n";                                   /* 20 */

static int parse(const char *text, vsm_matpower *c, char *err, size_t n) {
  return vsm_matpower_parse(text, strlen(text), "t.m", c, err, n);
}

/* Replace the first occurrence of `from` in base_case by `to`. */
static char *edit(const char *from, const char *to) {
  const char *p = strstr(base_case, from);
  if (!p) {
    fprintf(stderr, "edit: '%s' not in the case\n", from);
    exit(1);
  }
  size_t a = (size_t)(p - base_case), lf = strlen(from), lt = strlen(to);
  char *s = malloc(strlen(base_case) - lf + lt + 1);
  memcpy(s, base_case, a);
  memcpy(s + a, to, lt);
  strcpy(s + a + lt, p + lf);
  return s;
}

static int notes;
static void count_note(void *ctx, const char *msg) {
  (void)ctx;
  (void)msg;
  notes++;
}

/* Parse and build; returns the rc of the failing stage; err gets its message. */
static int build(const char *text, char *err, size_t n, vsm_case_swing *sw_out) {
  vsm_matpower c;
  int rc = parse(text, &c, err, n);
  if (rc != VSM_OK)
    return rc;
  vsm_case_net net;
  rc = vsm_case_network(&c, NULL, VSM_DYN_RULE_NONE, &net, count_note, NULL, err, n);
  if (rc == VSM_OK) {
    vsm_case_swing sw;
    rc = vsm_case_swing_build(&c, &net, true, &sw, count_note, NULL, err, n);
    if (rc == VSM_OK && sw_out)
      *sw_out = sw;
    else if (rc == VSM_OK)
      vsm_case_swing_free(&sw);
    vsm_case_net_free(&net);
  }
  vsm_matpower_free(&c);
  return rc;
}

static void test_good(void) {
  vsm_matpower c;
  char err[512] = "x";
  CHECK(parse(base_case, &c, err, sizeof err) == VSM_OK, "base case parses: %s", err);
  CHECK(err[0] == 0, "no message on success");
  CHECK(c.baseMVA == 100 && c.ref_freq == 60, "scalars");
  CHECK(c.bus.rows == 3 && c.bus.cols == 13, "bus %zux%zu", c.bus.rows, c.bus.cols);
  CHECK(c.bus.row_line[0] == 6 && c.bus.row_line[2] == 8, "bus row lines");
  CHECK(c.bus.v[2 * 13 + 2] == 50 && c.bus.v[2 * 13 + 3] == 10, "commas separate entries");
  CHECK(c.gen.rows == 2 && c.gen.cols == 10 && c.gen.row_line[0] == 10, "gen");
  CHECK(c.branch.rows == 2 && c.branch.cols == 13, "continuation joins a row (%zux%zu)",
        c.branch.rows, c.branch.cols);
  CHECK(c.gen_dyn.rows == 2 && c.gen_dyn.cols == 3, "gen_dyn");
  vsm_case_net net;
  notes = 0;
  CHECK(vsm_case_network(&c, NULL, VSM_DYN_RULE_NONE, &net, count_note, NULL, err, sizeof err) ==
            VSM_OK,
        "network: %s", err);
  CHECK(net.g.nb == 3 && net.g.nl == 2 && net.g.ng == 2, "sizes");
  CHECK(net.bus_id[2] == 30 && net.g.br[1].f == 1 && net.g.br[1].t == 2, "bus numbers mapped");
  CHECK(notes == 0, "no notes for a clean case (%d)", notes);
  vsm_case_swing sw;
  CHECK(vsm_case_swing_build(&c, &net, false, &sw, NULL, NULL, err, sizeof err) == VSM_EINVAL,
        "flat start refused without solve_pf");
  CHECK(strncmp(err, "t.m:", 4) == 0 && strstr(err, "mismatch") && strstr(err, "--solve-pf"),
        "mismatch message: %s", err);
  CHECK(vsm_case_swing_build(&c, &net, true, &sw, NULL, NULL, err, sizeof err) == VSM_OK,
        "solved: %s", err);
  CHECK(sw.n == 2 && sw.id[0] == 10 && sw.id[1] == 20, "node ids are bus numbers");
  CHECK(sw.mismatch < 1e-9 && sw.pf_iterations > 0, "pf mismatch %g", sw.mismatch);
  CHECK(sw.K[1] > 0 && sw.K[1] == sw.K[2], "symmetric K");
  vsm_case_swing_free(&sw);
  vsm_case_net_free(&net);
  vsm_matpower_free(&c);

  /* dynamic data from CSV instead of gen_dyn gives the same network */
  char *nodyn = edit("mpc.gen_dyn = [0.1 5 1; 0.2 4 1];\n", "");
  const char *csv = "bus,xd_prime,H,D\n10,0.1,5,1\n20, 0.2, 4, 1\n99,1,1,1\n";
  vsm_dyn d;
  CHECK(vsm_dyn_parse(csv, strlen(csv), "d.csv", &d, err, sizeof err) == VSM_OK,
        "csv: %s", err);
  CHECK(parse(nodyn, &c, err, sizeof err) == VSM_OK, "no gen_dyn parses");
  CHECK(vsm_case_network(&c, NULL, VSM_DYN_RULE_NONE, &net, NULL, NULL, err, sizeof err) ==
                VSM_EINVAL &&
            strstr(err, "no mpc.gen_dyn"),
        "without dynamic data: %s", err);
  notes = 0;
  CHECK(vsm_case_network(&c, &d, VSM_DYN_RULE_NONE, &net, count_note, NULL, err, sizeof err) ==
            VSM_OK,
        "with csv: %s", err);
  CHECK(notes == 1, "the CSV row for bus 99 is noted (%d)", notes);
  CHECK(net.g.gen[1].xd == 0.2 && net.g.gen[1].H == 4, "csv values used");
  vsm_case_net_free(&net);
  vsm_matpower_free(&c);
  vsm_dyn_free(&d);
  free(nodyn);

  /* out of service and isolated: skipped and noted; with branch 20-30 out, bus 20 is an
   * island */
  char *off = edit("0 0 1 ...\n", "0 0 0 ...\n");
  const char *at = strstr(off, "];\nmpc.gen =");
  const char *row = "  40 4 0 0 0 0 1 1 0 345 1 1.1 0.9;\n";
  char *more = malloc(strlen(off) + strlen(row) + 1);
  size_t a = (size_t)(at - off);
  memcpy(more, off, a);
  strcpy(more + a, row);
  strcat(more, at);
  notes = 0;
  CHECK(build(more, err, sizeof err, NULL) == VSM_EINVAL && strstr(err, "islanded") &&
            strncmp(err, "t.m:7:", 6) == 0,
        "islanded once the branch is out: %s", err);
  CHECK(notes == 2, "two notes (isolated bus 40, branch out of service): %d", notes);
  free(off);
  free(more);
}

static void test_bad(void) {
  static const struct {
    const char *from, *to, *want;
  } cases[] = {
      {"  10 30 0.01 0.1 0.02 250 250 250 0 0 1 -360 360;\n",
       "  10 30 0.01 0.1 0.02 250 250 250 0 0 1 -360;\n",
       "t.m:14: mpc.branch row has 12 columns, expected at least 13"},
      {"  20 30 0.01 0.1 0.02 250 250 250 0 0 1 ...\n     -360 360;",
       "  20 30 0.01 0.1 0.02 250 250 250 0 0 1 ...\n     -360 360 7;",
       "t.m:15: mpc.branch row has 14 columns, the rows above have 13"},
      {"mpc.branch = [\n  10 30 0.01 0.1 0.02 250 250 250 0 0 1 -360 360;\n  20 30 0.01 0.1 0.02 250 250 250 0 0 1 ...\n     -360 360;",
       "mpc.branch = [\n  10 30 0.01 0.1 0.02 250 250 250 0 0 1 -360;\n  20 30 0.01 0.1 0.02 250 250 250 0 0 1 ...\n     -360;",
       "t.m:14: mpc.branch row has 12 columns, expected at least 13"},
      {"mpc.gen = [", "mpc.genx = [", "t.m:20: end of file: no mpc.gen matrix"},
      {"mpc.baseMVA = 100;", "", "end of file: no mpc.baseMVA"},
      {"  20 30 0.01", "  20 31 0.01", "t.m:15: mpc.branch: branch to unknown bus 31"},
      {"[0.1 5 1; 0.2 4 1]", "[0.1 5 1; 0 4 1]", "t.m:20: generator on bus 20: x'_d must be > 0 (got 0)"},
      {"[0.1 5 1; 0.2 4 1]", "[0.1 -5 1; 0.2 4 1]", "t.m:20: generator on bus 10: H must be > 0 (got -5)"},
      {"[0.1 5 1; 0.2 4 1]", "[0.1 5 1 2; 0.2 4 1 2]", "t.m:20: mpc.gen_dyn row has 4 columns, expected 3"},
      {"[0.1 5 1; 0.2 4 1]", "[0.1 5 1]", "t.m:20: mpc.gen_dyn has 1 rows, expected one per mpc.gen row (2)"},
      {"  20 25 0 300", "  10 25 0 300", "t.m:11: mpc.gen: a second generator on bus 10 (first at line 10)"},
      {"  20 2 0 0 0 0 1 1.0", "  10 2 0 0 0 0 1 1.0", "t.m:7: mpc.bus: bus number 10 given twice"},
      {"  30 1 50,", "  30 7 50,", "t.m:8: mpc.bus: bus 30 type must be 1, 2, 3 or 4 (got 7)"},
      {"  10 3 0 0", "  10 1 0 0", "mpc.bus: no reference bus (type 3)"},
      {"mpc.version = '2';", "mpc.version = '1';", "t.m:3: MATPOWER case format version '1' is not supported"},
      {"mpc.baseMVA = 100;", "mpc.baseMVA = -1;", "t.m:4: mpc.baseMVA must be > 0 (got -1)"},
      {"];\nmpc.gen = [", "\nmpc.gen = [", "t.m:5: mpc.bus: no closing ']' before line 10"},
      {"mpc.bus_name = { 'A'; 'B}'; 'C' };", "mpc.bus_name = { 'A';", "t.m:19: mpc.bus_name: no closing '}'"},
      {"% a comment", "x = 3;", "t.m:2: expected 'mpc.<field> = ...', got 'x = 3;'"},
      {"1.0 0 345 1 1.1 0.9;\n  20", "1.0 0 345 1 1.1 0.9z;\n  20", "t.m:6: mpc.bus: expected a number, got '0.9z;'"},
      {"  10 30 0.01 0.1 0.02", "  10 30 0 0 0.02", "t.m:14: mpc.branch: branch 10-30 has zero impedance"},
      {"  20 25 0 300 -300 1.0 100 1", "  20 25 0 300 -300 1.0 100 0", "t.m:10: mpc.gen: 1 generator(s) in service, a scenario needs at least 2"},
      {"mpc.baseMVA = 100;", "mpc.baseMVA = 100;\nmpc.baseMVA = 10;", "t.m:5: mpc.baseMVA given twice (first at line 4)"},
      {"  10 30 0.01 0.1 0.02 250 250 250 0 0 1", "  10 30 0.01 0.1 0.02 250 250 250 0 5 1",
       "t.m:14: the reduced network is not reciprocal"},
  };
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
    char *text = edit(cases[k].from, cases[k].to);
    char err[512] = "";
    int rc = build(text, err, sizeof err, NULL);
    CHECK(rc == VSM_EINVAL, "case %zu: rc %d (%s)", k, rc, err);
    CHECK(strstr(err, cases[k].want) != NULL, "case %zu: message '%s' lacks '%s'", k, err,
          cases[k].want);
    CHECK(strncmp(err, "t.m:", 4) == 0 && !strchr(err, '\n'), "case %zu: one line naming the file: %s", k, err);
    free(text);
  }
  /* CSV refusals */
  static const struct {
    const char *csv, *want;
  } bad_csv[] = {
      {"bus,xd_prime,H,D\n10,0.1,5\n", "d.csv:2: row has 3 fields"},
      {"bus,xd_prime,H,D\n10,0.1,5,1\n10,0.1,5,1\n", "d.csv:3: bus 10 given twice (first at line 2)"},
      {"bus,xd_prime,H,D\n10,abc,5,1\n", "d.csv:2: xd_prime is not a finite number"},
      {"bus,xd_prime,H,D\n-1,0.1,5,1\n", "d.csv:2: bus must be a positive integer"},
      {"bus,xd_prime,H,D\n", "no data rows"},
  };
  for (size_t k = 0; k < sizeof bad_csv / sizeof bad_csv[0]; k++) {
    vsm_dyn d;
    char err[512] = "";
    int rc = vsm_dyn_parse(bad_csv[k].csv, strlen(bad_csv[k].csv), "d.csv", &d, err, sizeof err);
    CHECK(rc == VSM_EINVAL && strstr(err, bad_csv[k].want), "csv %zu: %s", k, err);
  }
  /* a CSV value out of range, reported with its line */
  {
    char *nodyn = edit("mpc.gen_dyn = [0.1 5 1; 0.2 4 1];\n", "");
    const char *csv = "bus,xd_prime,H,D\n10,0.1,5,1\n20,0.2,0,1\n";
    vsm_dyn d;
    vsm_matpower c;
    vsm_case_net net;
    char err[512] = "";
    CHECK(vsm_dyn_parse(csv, strlen(csv), "d.csv", &d, err, sizeof err) == VSM_OK, "csv");
    CHECK(parse(nodyn, &c, err, sizeof err) == VSM_OK, "parse");
    CHECK(vsm_case_network(&c, &d, VSM_DYN_RULE_NONE, &net, NULL, NULL, err, sizeof err) ==
                  VSM_EINVAL &&
              strstr(err, "d.csv:3: generator on bus 20: H must be > 0 (got 0)"),
          "csv H <= 0: %s", err);
    vsm_matpower_free(&c);
    vsm_dyn_free(&d);
    free(nodyn);
  }
  /* a series capacitor between two machines: Y_red,12 = -1/(j(0.1 - 0.5 + 0.1)) has a
   * negative imaginary part, phi = -pi, which the scenario schema cannot hold */
  {
    const char *cap = "mpc.baseMVA = 100;\n"
                      "mpc.bus = [1 3 0 0 0 0 1 1 0 345 1 1.1 0.9; 2 2 0 0 0 0 1 1 0 345 1 1.1 0.9];\n"
                      "mpc.gen = [1 0 0 9 -9 1 100 1 9 0; 2 0 0 9 -9 1 100 1 9 0];\n"
                      "mpc.branch = [1 2 0 -0.5 0 9 9 9 0 0 1 -360 360];\n"
                      "mpc.gen_dyn = [0.1 1 0; 0.1 1 0];\n";
    char err2[512] = "";
    CHECK(build(cap, err2, sizeof err2, NULL) == VSM_EINVAL &&
              strstr(err2, "t.m:2: the reduced network couples buses 1 and 2 with phi = -3.14159"),
          "capacitive transfer admittance refused: %s", err2);
  }
  /* a missing file */
  vsm_matpower c;
  char err[512] = "";
  CHECK(vsm_matpower_load("/nonexistent/x.m", &c, err, sizeof err) == VSM_EIO &&
            strncmp(err, "/nonexistent/x.m: cannot read", 29) == 0,
        "missing file: %s", err);
}

/* The nishikawa-motter rule, x'_d = min(1, 92.8 |Pg|^-1.3), H = max(0.1, 0.04 |Pg|), D = 50,
 * against values worked out apart from the code (Python: 92.8 * 607 ** -1.3), at its clamps,
 * at Pg = 0 and for a negative Pg; then that the slack unit's estimate is from its solved Pg. */
static void test_dyn_rule(void) {
  const vsm_dyn_rule NM = VSM_DYN_RULE_NISHIKAWA_MOTTER;
  double xd = -1, H = -1, D = -1;
  CHECK(vsm_dyn_estimate(NM, 607.0, &xd, &H, &D) == VSM_OK, "Pg 607");
  CHECK_NEAR(xd, 0.022356441512768787, 1e-15, "x'_d at 607 MW");
  CHECK_NEAR(H, 24.28, 1e-12, "H at 607 MW");
  CHECK(D == 50.0, "D at 607 MW: %g", D);
  CHECK(vsm_dyn_estimate(NM, 200.0, &xd, &H, &D) == VSM_OK, "Pg 200");
  CHECK_NEAR(xd, 0.09466925988429233, 1e-15, "x'_d at 200 MW");
  CHECK_NEAR(H, 8.0, 1e-12, "H at 200 MW");
  double xn, Hn, Dn;
  CHECK(vsm_dyn_estimate(NM, -200.0, &xn, &Hn, &Dn) == VSM_OK, "Pg -200");
  CHECK(xn == xd && Hn == H && Dn == 50.0, "a negative Pg is |Pg|: %g %g %g", xn, Hn, Dn);
  CHECK(vsm_dyn_estimate(NM, 0.0, &xd, &H, &D) == VSM_OK, "Pg 0");
  CHECK(xd == 1.0 && H == 0.1 && D == 50.0, "Pg 0: x'_d 1, H 0.1 (got %g %g %g)", xd, H, D);
  CHECK(vsm_dyn_estimate(NM, -0.0, &xd, &H, &D) == VSM_OK && xd == 1.0 && H == 0.1, "Pg -0");
  /* both clamps: 92.8 |Pg|^-1.3 > 1 below 32.6 MW, 0.04 |Pg| < 0.1 below 2.5 MW */
  const double tiny[] = {1e-300, 1e-3, 1.0, -2.0};
  for (size_t k = 0; k < sizeof tiny / sizeof tiny[0]; k++) {
    CHECK(vsm_dyn_estimate(NM, tiny[k], &xd, &H, &D) == VSM_OK, "Pg %g", tiny[k]);
    CHECK(xd == 1.0 && H == 0.1 && D == 50.0, "Pg %g: both clamps (got %g %g %g)", tiny[k], xd,
          H, D);
  }
  CHECK(vsm_dyn_estimate(NM, 20.0, &xd, &H, &D) == VSM_OK && xd == 1.0 && H == 0.8,
        "Pg 20: x'_d clamped, H not (got %g %g)", xd, H);
  CHECK(vsm_dyn_estimate(NM, 40.0, &xd, &H, &D) == VSM_OK && xd < 1.0 && xd > 0.76 &&
            H == 1.6,
        "Pg 40: neither clamped (got %g %g)", xd, H);
  xd = H = D = -1;
  CHECK(vsm_dyn_estimate(NM, NAN, &xd, &H, &D) == VSM_EINVAL && xd == -1, "NaN refused");
  CHECK(vsm_dyn_estimate(VSM_DYN_RULE_NONE, 100.0, &xd, &H, &D) == VSM_EINVAL && xd == -1,
        "rule none estimates nothing");
  vsm_dyn_rule r = VSM_DYN_RULE_NONE;
  CHECK(vsm_dyn_rule_parse("nishikawa-motter", &r) == VSM_OK && r == NM, "rule by name");
  CHECK(vsm_dyn_rule_parse("none", &r) == VSM_OK && r == VSM_DYN_RULE_NONE, "none by name");
  CHECK(vsm_dyn_rule_parse("Nishikawa-Motter", &r) == VSM_EINVAL &&
            vsm_dyn_rule_parse("", &r) == VSM_EINVAL && vsm_dyn_rule_parse(NULL, &r) == VSM_EINVAL,
        "other names refused");
  CHECK(strcmp(vsm_dyn_rule_name(NM), "nishikawa-motter") == 0, "name");

  /* The tiny case without gen_dyn, 250 MW of load: the slack on bus 10 is stored at 25 MW and
   * solves to about 225 MW; bus 20 holds 25 MW. */
  char *nodyn = edit("mpc.gen_dyn = [0.1 5 1; 0.2 4 1];\n", "");
  char *heavy = NULL;
  {
    const char *p = strstr(nodyn, "30 1 50, 10,");
    size_t a = (size_t)(p - nodyn);
    heavy = malloc(strlen(nodyn) + 2);
    memcpy(heavy, nodyn, a);
    strcpy(heavy + a, "30 1 250, 10,");
    strcpy(heavy + a + strlen("30 1 250, 10,"), p + strlen("30 1 50, 10,"));
  }
  vsm_matpower c;
  vsm_case_net net;
  vsm_case_swing sw;
  char err[512] = "";
  CHECK(parse(heavy, &c, err, sizeof err) == VSM_OK, "heavy parses: %s", err);
  CHECK(vsm_case_network(&c, NULL, VSM_DYN_RULE_NONE, &net, NULL, NULL, err, sizeof err) ==
                VSM_EINVAL &&
            strstr(err, "t.m:10: no mpc.gen_dyn") && strstr(err, "--dyn-rule"),
        "no machine data and no rule: %s", err);
  notes = 0;
  CHECK(vsm_case_network(&c, NULL, NM, &net, count_note, NULL, err, sizeof err) == VSM_OK,
        "with the rule: %s", err);
  CHECK(notes == 1 && net.n_rule == 2 && net.gen_rule[0] && net.gen_rule[1],
        "both estimated, one note (%d notes, %zu)", notes, net.n_rule);
  CHECK(net.g.gen[0].H == 0.04 * 25.0, "before the power flow: the case's Pg (H %g)",
        net.g.gen[0].H);
  CHECK(vsm_case_swing_build(&c, &net, true, &sw, NULL, NULL, err, sizeof err) == VSM_OK,
        "swing: %s", err);
  double Pg = net.g.gen[0].Pg;
  CHECK(Pg > 225.0 && Pg < 240.0, "slack solved Pg %g MW", Pg);
  CHECK(net.g.gen[0].H == 0.04 * Pg && net.g.gen[0].xd == fmin(1.0, 92.8 * pow(Pg, -1.3)) &&
            net.g.gen[0].D == 50.0,
        "slack: estimate of the solved Pg (x'_d %g, H %g)", net.g.gen[0].xd, net.g.gen[0].H);
  CHECK(net.g.gen[0].xd < 0.1, "slack x'_d not clamped (%g)", net.g.gen[0].xd);
  CHECK(net.g.gen[1].Pg == 25.0 && net.g.gen[1].H == 1.0 && net.g.gen[1].xd == 1.0,
        "PV unit: its own Pg (H %g, x'_d %g)", net.g.gen[1].H, net.g.gen[1].xd);
  const double wR = 2.0 * 3.14159265358979323846 * 60.0;
  CHECK_NEAR(sw.M[0], 2.0 * 0.04 * Pg / wR, 1e-15, "slack M = 2 H / w_R");
  CHECK_NEAR(sw.D[0], 50.0 / wR, 1e-15, "D = 50 / w_R");
  vsm_case_swing_free(&sw);
  vsm_case_net_free(&net);

  /* a CSV for bus 20 only: bus 10 from the rule, bus 20 from the CSV */
  const char *csv = "20,0.2,4,1\n";
  vsm_dyn d;
  CHECK(vsm_dyn_parse(csv, strlen(csv), "d.csv", &d, err, sizeof err) == VSM_OK, "csv");
  CHECK(vsm_case_network(&c, &d, VSM_DYN_RULE_NONE, &net, NULL, NULL, err, sizeof err) ==
                VSM_EINVAL &&
            strstr(err, "no row for the generator on bus 10"),
        "a missing CSV row without a rule: %s", err);
  CHECK(vsm_case_network(&c, &d, NM, &net, NULL, NULL, err, sizeof err) == VSM_OK,
        "csv and rule: %s", err);
  CHECK(net.n_rule == 1 && net.gen_rule[0] && !net.gen_rule[1] && net.g.gen[1].xd == 0.2 &&
            net.g.gen[1].H == 4.0,
        "the rule fills only the generator the CSV lacks");
  vsm_case_net_free(&net);
  vsm_dyn_free(&d);
  vsm_matpower_free(&c);

  /* mpc.gen_dyn present: the rule has nothing to fill */
  CHECK(parse(base_case, &c, err, sizeof err) == VSM_OK, "base parses");
  CHECK(vsm_case_network(&c, NULL, NM, &net, NULL, NULL, err, sizeof err) == VSM_OK &&
            net.n_rule == 0 && net.g.gen[0].xd == 0.1,
        "gen_dyn wins over the rule");
  vsm_case_net_free(&net);
  vsm_matpower_free(&c);
  free(heavy);
  free(nodyn);
}

int main(void) {
  test_good();
  test_bad();
  test_dyn_rule();
  return vsm_test_done();
}
