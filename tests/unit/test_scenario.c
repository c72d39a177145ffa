/* test_scenario: the scenario parser and validator (core/vsm_scenario.c).
 *
 * The good fixtures in tests/data/scenarios/ must parse to exactly the values written in
 * them; every case of the bad table, inline text or a bad_*.json fixture, must be refused with
 * VSM_EINVAL and one line naming the field and the rule; and the struct must be left zeroed
 * and safe to free after any failure. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_plan.h"
#include "vsm_scenario.h"
#include "vsm_status.h"
#include "vsm_test.h"

static const char *source_dir(void) {
  const char *d = getenv("VSM_SOURCE_DIR");
  return d && d[0] ? d : ".";
}

static void fixture(char *out, size_t cap, const char *name) {
  snprintf(out, cap, "%s/tests/data/scenarios/%s", source_dir(), name);
}

static int all_zero(const vsm_scenario *s) {
  static const vsm_scenario zero;
  return s->path == zero.path && s->name == zero.name && s->nodes == zero.nodes &&
         s->K == zero.K && s->dist == zero.dist && s->n == 0 && s->n_dist == 0 &&
         s->steps == 0 && s->output_every == 0 && s->ref == zero.ref && s->n_ref == 0 &&
         s->delay.links == zero.delay.links && s->delay.n_links == 0 && s->delay.seed == 0 &&
         s->delay.coupling == 0.0 && s->delay.coupling_steps == 0 &&
         s->delay.reference == 0.0 && s->delay.reference_steps == 0 &&
         s->delay.jitter == 0.0 && s->delay.loss == 0.0 && s->omega_ref == 0.0;
}

/* ------------------------------------------------------------------------------------------ */
/* Good fixtures                                                                              */

static void test_good_pi(void) {
  char path[1024], err[512] = "";
  vsm_scenario s;
  fixture(path, sizeof path, "good_pi.json");
  int rc = vsm_scenario_load(path, &s, err, sizeof err);
  CHECK(rc == VSM_OK, "good_pi.json: rc %d: %s", rc, err);
  if (rc != VSM_OK)
    return;
  CHECK(err[0] == '\0', "no message on success (got %s)", err);
  CHECK(strcmp(s.path, path) == 0, "path %s", s.path);
  CHECK(strcmp(s.name, "paper_three_node_pi_washout") == 0, "name %s", s.name);
  CHECK(s.dt == 0.001, "dt %g", s.dt);
  CHECK(s.t_end == 20.0, "t_end %g", s.t_end);
  CHECK(s.output_interval == 0.01, "output_interval %g", s.output_interval);
  CHECK(s.omega_ref == 0.0, "omega_ref default %g", s.omega_ref);
  CHECK(s.controller == VSM_CTRL_PI_WASHOUT, "controller %d", (int)s.controller);
  CHECK(!s.allow_imbalance, "allow_imbalance default false");
  CHECK(s.steps == 20000, "steps %ld", s.steps);
  CHECK(s.output_every == 10, "output_every %ld", s.output_every);
  CHECK(s.n == 3, "n %zu", s.n);
  if (s.n == 3) {
    const double M[3] = {2, 3, 2.5}, P[3] = {0.6, -0.3, -0.3};
    const double Kp[3] = {8, 4, 3}, Ki[3] = {4, 2, 1};
    for (size_t i = 0; i < 3; i++) {
      CHECK(s.nodes[i].id == i + 1, "nodes[%zu].id %u", i, s.nodes[i].id);
      CHECK(s.nodes[i].prm.M == M[i], "nodes[%zu].M %g", i, s.nodes[i].prm.M);
      CHECK(s.nodes[i].prm.D == 3.0, "nodes[%zu].D %g", i, s.nodes[i].prm.D);
      CHECK(s.nodes[i].P == P[i], "nodes[%zu].P %g", i, s.nodes[i].P);
      CHECK(s.nodes[i].prm.Kp == Kp[i], "nodes[%zu].Kp %g", i, s.nodes[i].prm.Kp);
      CHECK(s.nodes[i].prm.Ki == Ki[i], "nodes[%zu].Ki %g", i, s.nodes[i].prm.Ki);
      CHECK(s.nodes[i].prm.tau == 1.0, "nodes[%zu].tau %g", i, s.nodes[i].prm.tau);
      for (size_t j = 0; j < 3; j++)
        CHECK(s.K[i * 3 + j] == (i == j ? 0.0 : 8.0), "K[%zu][%zu] %g", i, j, s.K[i * 3 + j]);
    }
    vsm_node_params p;
    vsm_scenario_node_params(&s, 1, &p);
    CHECK(p.M == 3.0 && p.D == 3.0 && p.Kp == 4.0 && p.Ki == 2.0 && p.tau == 1.0 &&
              p.ctrl == VSM_CTRL_PI_WASHOUT,
          "node_params(1): M %g D %g Kp %g Ki %g tau %g ctrl %d", p.M, p.D, p.Kp, p.Ki, p.tau,
          (int)p.ctrl);
  }
  CHECK(s.n_dist == 1, "n_dist %zu", s.n_dist);
  if (s.n_dist == 1) {
    CHECK(s.dist[0].t == 3.0 && s.dist[0].step == 3000, "dist t %g step %ld", s.dist[0].t,
          s.dist[0].step);
    CHECK(s.dist[0].node == 0, "dist node index %zu", s.dist[0].node);
    CHECK(s.dist[0].dP == 2.0, "dist dP %g", s.dist[0].dP);
    CHECK(s.dist[0].balanced, "dist balanced");
  }
  CHECK(vsm_scenario_index_of(&s, 1) == 0, "index_of 1");
  CHECK(vsm_scenario_index_of(&s, 3) == 2, "index_of 3");
  CHECK(vsm_scenario_index_of(&s, 4) == -1, "index_of 4");
  /* no delay block: all zero but the seed, which defaults to 1; no omega_ref schedule */
  CHECK(s.delay.seed == 1, "seed default %llu", s.delay.seed);
  CHECK(s.delay.coupling == 0.0 && s.delay.coupling_steps == 0 && s.delay.reference == 0.0 &&
            s.delay.reference_steps == 0 && s.delay.n_links == 0 && !s.delay.links &&
            s.delay.jitter == 0.0 && s.delay.loss == 0.0,
        "delay defaults");
  CHECK(vsm_scenario_link_delay_steps(&s, 0, 1) == 0, "no delay: link 0 -> 1");
  CHECK(s.n_ref == 0 && !s.ref, "no omega_ref schedule");
  vsm_scenario_free(&s);
  CHECK(all_zero(&s), "free zeroes the struct");
  vsm_scenario_free(&s); /* a second free of the freed struct is harmless */
}

static void test_good_edges(void) {
  char path[1024], err[512] = "";
  vsm_scenario s;
  fixture(path, sizeof path, "good_edges.json");
  int rc = vsm_scenario_load(path, &s, err, sizeof err);
  CHECK(rc == VSM_OK, "good_edges.json: rc %d: %s", rc, err);
  if (rc != VSM_OK)
    return;
  CHECK(strcmp(s.name, "ring_of_four") == 0, "name %s", s.name);
  CHECK(s.controller == VSM_CTRL_NONE, "controller none");
  CHECK(s.omega_ref == 0.5, "omega_ref %g", s.omega_ref);
  CHECK(s.n_ref == 0 && !s.ref, "a number is no schedule");
  CHECK(s.steps == 500, "steps %ld", s.steps);
  CHECK(s.output_every == 3, "output_every %ld (need not divide steps)", s.output_every);
  CHECK(s.n == 4, "n %zu", s.n);
  if (s.n == 4) {
    const unsigned ids[4] = {10, 20, 30, 40};
    const double M[4] = {1, 1.5, 2, 2.5}, D[4] = {2, 0, 1, 1.5}, P[4] = {0.5, -0.25, 0.25, -0.5};
    for (size_t i = 0; i < 4; i++) {
      CHECK(s.nodes[i].id == ids[i], "nodes[%zu].id %u", i, s.nodes[i].id);
      CHECK(s.nodes[i].prm.M == M[i] && s.nodes[i].prm.D == D[i] && s.nodes[i].P == P[i],
            "nodes[%zu] M %g D %g P %g", i, s.nodes[i].prm.M, s.nodes[i].prm.D, s.nodes[i].P);
      /* controller none: gains ignored even where given (nodes[1]) */
      CHECK(s.nodes[i].prm.Kp == 0.0 && s.nodes[i].prm.Ki == 0.0 && s.nodes[i].prm.tau == 1.0,
            "nodes[%zu] Kp %g Ki %g tau %g", i, s.nodes[i].prm.Kp, s.nodes[i].prm.Ki, s.nodes[i].prm.tau);
      CHECK(vsm_scenario_index_of(&s, ids[i]) == (long)i, "index_of %u", ids[i]);
    }
    const double K[16] = {0, 5, 0, 2, /**/ 5, 0, 4, 0, /**/ 0, 4, 0, 3, /**/ 2, 0, 3, 0};
    for (size_t k = 0; k < 16; k++)
      CHECK(s.K[k] == K[k], "K[%zu][%zu] %g, want %g", k / 4, k % 4, s.K[k], K[k]);
    vsm_node_params p;
    vsm_scenario_node_params(&s, 1, &p);
    CHECK(p.M == 1.5 && p.D == 0.0 && p.Kp == 0.0 && p.Ki == 0.0 && p.tau == 1.0 &&
              p.ctrl == VSM_CTRL_NONE,
          "node_params(1)");
  }
  /* sorted by step, file order kept within a step */
  CHECK(s.n_dist == 5, "n_dist %zu", s.n_dist);
  if (s.n_dist == 5) {
    const long step[5] = {0, 100, 200, 200, 499}; /* the last step that an event acts on */
    const size_t node[5] = {3, 0, 2, 1, 3};
    const double dP[5] = {0.05, 0.2, -0.5, 0.1, -0.05};
    const bool bal[5] = {true, true, false, true, true};
    const double t[5] = {0, 1, 2, 2, 4.99};
    for (size_t k = 0; k < 5; k++) {
      CHECK(s.dist[k].step == step[k], "dist[%zu].step %ld", k, s.dist[k].step);
      CHECK(s.dist[k].node == node[k], "dist[%zu].node %zu", k, s.dist[k].node);
      CHECK(s.dist[k].dP == dP[k], "dist[%zu].dP %g", k, s.dist[k].dP);
      CHECK(s.dist[k].balanced == bal[k], "dist[%zu].balanced", k);
      CHECK(s.dist[k].t == t[k], "dist[%zu].t %g", k, s.dist[k].t);
    }
  }
  vsm_scenario_free(&s);
  CHECK(all_zero(&s), "free zeroes the struct");
}

static void test_good_delay(void) {
  char path[1024], err[512] = "";
  vsm_scenario s;
  fixture(path, sizeof path, "delay_ring.json");
  int rc = vsm_scenario_load(path, &s, err, sizeof err);
  CHECK(rc == VSM_OK, "delay_ring.json: rc %d: %s", rc, err);
  if (rc != VSM_OK)
    return;
  CHECK(s.steps == 500 && s.output_every == 5, "steps %ld output_every %ld", s.steps,
        s.output_every);
  CHECK(s.n == 4, "n %zu", s.n);
  /* delay block */
  const vsm_scn_delay *d = &s.delay;
  CHECK(d->coupling == 0.05 && d->coupling_steps == 5, "coupling %g steps %ld", d->coupling,
        d->coupling_steps);
  CHECK(d->reference == 0.02 && d->reference_steps == 2, "reference %g steps %ld", d->reference,
        d->reference_steps);
  CHECK(d->jitter == 0.0037, "jitter %g (need not be on the grid)", d->jitter);
  CHECK(d->loss == 0.25, "loss %g", d->loss);
  CHECK(d->seed == 12345678901ULL, "seed %llu", d->seed);
  CHECK(d->n_links == 2 && d->links, "n_links %zu", d->n_links);
  if (d->n_links == 2) {
    CHECK(d->links[0].from == 1 && d->links[0].to == 0, "links[0] %zu -> %zu", d->links[0].from,
          d->links[0].to);
    CHECK(d->links[0].delay == 0.1 && d->links[0].steps == 10, "links[0] delay %g steps %ld",
          d->links[0].delay, d->links[0].steps);
    CHECK(d->links[1].from == 0 && d->links[1].to == 3, "links[1] %zu -> %zu", d->links[1].from,
          d->links[1].to);
    CHECK(d->links[1].delay == 0.0 && d->links[1].steps == 0, "links[1] delay %g steps %ld",
          d->links[1].delay, d->links[1].steps);
  }
  /* overrides are per direction: 20 -> 10 is 10 steps, 10 -> 20 the coupling default */
  CHECK(vsm_scenario_link_delay_steps(&s, 1, 0) == 10, "link 20 -> 10 overridden");
  CHECK(vsm_scenario_link_delay_steps(&s, 0, 1) == 5, "link 10 -> 20 default");
  CHECK(vsm_scenario_link_delay_steps(&s, 0, 3) == 0, "link 10 -> 40 overridden to 0");
  CHECK(vsm_scenario_link_delay_steps(&s, 2, 3) == 5, "link 30 -> 40 default");
  /* omega_ref schedule: a step, a ramp that ends exactly at the next item, a step */
  CHECK(s.omega_ref == 0.0, "omega_ref %g with a schedule", s.omega_ref);
  CHECK(s.n_ref == 3 && s.ref, "n_ref %zu", s.n_ref);
  if (s.n_ref == 3) {
    const double t[3] = {0, 1, 3}, value[3] = {0.1, 0.5, -0.2}, over[3] = {0, 2, 0};
    const long step[3] = {0, 100, 300};
    const int ramp[3] = {0, 1, 0};
    for (size_t k = 0; k < 3; k++)
      CHECK(s.ref[k].t == t[k] && s.ref[k].step == step[k] && s.ref[k].ramp == ramp[k] &&
                s.ref[k].value == value[k] && s.ref[k].over == over[k],
            "ref[%zu]: t %g step %ld ramp %d value %g over %g", k, s.ref[k].t, s.ref[k].step,
            s.ref[k].ramp, s.ref[k].value, s.ref[k].over);
  }
  vsm_scenario_free(&s);
  CHECK(all_zero(&s), "free zeroes the struct");
}

/* ------------------------------------------------------------------------------------------ */
/* Inline documents                                                                           */

#define HDR_REST "\"output_interval\":0.01,\"controller\":\"pi_washout\""
#define HDR "\"name\":\"t\",\"dt\":0.001,\"t_end\":20," HDR_REST
#define NODE(id, M, D, P) \
  "{\"id\":" #id ",\"M\":" #M ",\"D\":" #D ",\"P\":" #P ",\"Kp\":1,\"Ki\":1,\"tau\":1}"
#define N0 NODE(1, 2, 3, 0.6)
#define N1 NODE(2, 3, 3, -0.3)
#define N2 NODE(3, 2.5, 3, -0.3)
#define NODES "\"nodes\":[" N0 "," N1 "," N2 "]"
#define A2A "\"coupling\":{\"all_to_all\":8}"
#define DOC(hdr, nodes, coupling, extra) "{" hdr "," nodes "," coupling extra "}"
#define GOOD DOC(HDR, NODES, A2A, "")
#define EDGES(e) "\"coupling\":{\"edges\":[" e "]}"
#define DIST(d) ",\"disturbances\":[" d "]"
#define DELAY(x) ",\"delay\":{" x "}"
#define LINKS(l) "\"links\":[" l "]"
#define REF(r) HDR ",\"omega_ref\":" r
#define EDGE12 EDGES("{\"i\":1,\"j\":2,\"K\":3},{\"i\":2,\"j\":3,\"K\":3}")

static void test_inline_good(void) {
  char err[512] = "";
  vsm_scenario s;
  int rc = vsm_scenario_parse(GOOD, strlen(GOOD), "inline", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "base document: %s", err);
  vsm_scenario_free(&s);

  /* imbalance refused without the flag, accepted with it */
  static const char imb[] = DOC(HDR, "\"nodes\":[" N0 "," N1 "," NODE(3, 2.5, 3, -0.2) "]", A2A,
                                "");
  static const char imb_ok[] = DOC(HDR ",\"allow_imbalance\":true",
                                   "\"nodes\":[" N0 "," N1 "," NODE(3, 2.5, 3, -0.2) "]", A2A,
                                   "");
  /* the parser accepts it: the balance rule is the plan's (it needs the synchronous frequency
   * Omega = sum P / sum D = 0.1 / 9 here) */
  rc = vsm_scenario_parse(imb, strlen(imb), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "imbalance parsed: %s", err);
  {
    vsm_plan pl;
    rc = vsm_plan_build(&s, &pl, err, sizeof err);
    CHECK(rc == VSM_EINVAL && strstr(err, "x.json: ") && strstr(err, "Omega = 0.0111111 rad/s") &&
              strstr(err, "sum of nodes[].P = 0.1") && strstr(err, "allow_imbalance"),
          "imbalance refused by the plan: rc %d: %s", rc, err);
  }
  vsm_scenario_free(&s);
  rc = vsm_scenario_parse(imb_ok, strlen(imb_ok), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK && s.allow_imbalance, "imbalance accepted with allow_imbalance: %s", err);
  vsm_scenario_free(&s);

  /* a disconnected graph is the equilibrium solver's business, not the parser's */
  static const char disc[] = DOC(HDR, NODES, EDGES("{\"i\":1,\"j\":2,\"K\":3}"), "");
  rc = vsm_scenario_parse(disc, strlen(disc), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "disconnected graph accepted: %s", err);
  if (rc == VSM_OK)
    CHECK(s.K[0 * 3 + 1] == 3.0 && s.K[1 * 3 + 0] == 3.0 && s.K[2 * 3 + 0] == 0.0 &&
              s.K[2 * 3 + 1] == 0.0,
          "edge K stored symmetric");
  if (rc == VSM_OK) { /* ... and the plan refuses it, naming the islands (issue 9) */
    vsm_plan plan;
    rc = vsm_plan_build(&s, &plan, err, sizeof err);
    CHECK(rc == VSM_ENOSYNC && strstr(err, "x.json: coupling: the network has 2 islands (nodes {1, 2}, {3})"),
          "disconnected graph refused with its islands: rc %d: %s", rc, err);
    if (rc == VSM_OK)
      vsm_plan_free(&plan);
  }
  vsm_scenario_free(&s);

  /* a UTF-8 byte-order mark at the start is accepted on purpose (some editors write one) */
  static const char bom[] = "\xEF\xBB\xBF" DOC(HDR, NODES, A2A, "");
  rc = vsm_scenario_parse(bom, strlen(bom), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "UTF-8 byte-order mark accepted: %s", err);
  vsm_scenario_free(&s);

  /* t_end and a disturbance written with rounding noise are still on the grid */
  static const char noisy[] = DOC("\"name\":\"t\",\"dt\":0.1,\"t_end\":0.30000000000000004,"
                                  "\"output_interval\":0.1,\"controller\":\"pi_washout\"",
                                  NODES, A2A, DIST("{\"t\":0.20000000000000001,\"node\":3,\"dP\":1}"));
  rc = vsm_scenario_parse(noisy, strlen(noisy), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "grid tolerance: %s", err);
  if (rc == VSM_OK)
    CHECK(s.steps == 3 && s.n_dist == 1 && s.dist[0].step == 2 && s.dist[0].node == 2,
          "steps %ld", s.steps);
  vsm_scenario_free(&s);

  /* an event at t_end (here within the grid tolerance of it) acts on no step: refused, naming
   * the last step at which one still acts (issue 20) */
  static const char at_end[] = DOC("\"name\":\"t\",\"dt\":0.1,\"t_end\":0.30000000000000004,"
                                   "\"output_interval\":0.1,\"controller\":\"pi_washout\"",
                                   NODES, A2A, DIST("{\"t\":0.3,\"node\":3,\"dP\":1}"));
  rc = vsm_scenario_parse(at_end, strlen(at_end), "x.json", &s, err, sizeof err);
  CHECK(rc != VSM_OK && strstr(err, "disturbances[0].t = 0.3 is t_end") &&
            strstr(err, "acts on nothing") && strstr(err, "starts at t = 0.2"),
        "a disturbance at t_end is refused: %s", err);
  vsm_scenario_free(&s);

  /* a delay block on an all-to-all graph: both directions of a link are separate */
  static const char dly[] = DOC(HDR, NODES, A2A,
                                DELAY("\"coupling\":0.02," LINKS(
                                    "{\"from\":2,\"to\":1,\"delay\":0.005},"
                                    "{\"from\":1,\"to\":2,\"delay\":0.007}") ",\"seed\":0"));
  rc = vsm_scenario_parse(dly, strlen(dly), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "delay on all_to_all: %s", err);
  if (rc == VSM_OK) {
    CHECK(s.delay.coupling_steps == 20 && s.delay.n_links == 2 && s.delay.seed == 0 &&
              s.delay.reference == 0.0 && s.delay.reference_steps == 0 &&
              s.delay.jitter == 0.0 && s.delay.loss == 0.0,
          "delay fields: coupling_steps %ld n_links %zu seed %llu", s.delay.coupling_steps,
          s.delay.n_links, s.delay.seed);
    CHECK(vsm_scenario_link_delay_steps(&s, 1, 0) == 5, "2 -> 1: %ld",
          vsm_scenario_link_delay_steps(&s, 1, 0));
    CHECK(vsm_scenario_link_delay_steps(&s, 0, 1) == 7, "1 -> 2: %ld",
          vsm_scenario_link_delay_steps(&s, 0, 1));
    CHECK(vsm_scenario_link_delay_steps(&s, 2, 0) == 20, "3 -> 1 default");
  }
  vsm_scenario_free(&s);

  /* an empty delay block: everything default, seed 1 */
  static const char dly0[] = DOC(HDR, NODES, A2A, DELAY("\"links\":[]"));
  rc = vsm_scenario_parse(dly0, strlen(dly0), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "empty delay block: %s", err);
  if (rc == VSM_OK)
    CHECK(s.delay.seed == 1 && s.delay.n_links == 0 && s.delay.coupling_steps == 0 &&
              vsm_scenario_link_delay_steps(&s, 0, 1) == 0,
          "empty delay block defaults");
  vsm_scenario_free(&s);

  /* the largest seed, 2^53 */
  static const char dlyseed[] = DOC(HDR, NODES, A2A, DELAY("\"seed\":9007199254740992"));
  rc = vsm_scenario_parse(dlyseed, strlen(dlyseed), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK && s.delay.seed == 9007199254740992ULL, "seed 2^53: %s", err);
  vsm_scenario_free(&s);

  /* omega_ref as a single ramp object */
  static const char ramp1[] = DOC(REF("{\"t\":2,\"ramp_to\":1.5,\"over\":0.5}"), NODES, A2A,
                                  "");
  rc = vsm_scenario_parse(ramp1, strlen(ramp1), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "single ramp object: %s", err);
  if (rc == VSM_OK) {
    CHECK(s.n_ref == 1 && s.omega_ref == 0.0, "n_ref %zu omega_ref %g", s.n_ref, s.omega_ref);
    if (s.n_ref == 1)
      CHECK(s.ref[0].t == 2.0 && s.ref[0].step == 2000 && s.ref[0].ramp == 1 &&
                s.ref[0].value == 1.5 && s.ref[0].over == 0.5,
            "ramp: t %g step %ld ramp %d value %g over %g", s.ref[0].t, s.ref[0].step,
            s.ref[0].ramp, s.ref[0].value, s.ref[0].over);
  }
  vsm_scenario_free(&s);

  /* an omega_ref step at t_end would act on nothing, yet be omega_ref_final: refused */
  static const char ref_end[] = DOC(REF("[{\"t\":0,\"value\":0.2},{\"t\":20,\"value\":0}]"),
                                    NODES, A2A, "");
  rc = vsm_scenario_parse(ref_end, strlen(ref_end), "x.json", &s, err, sizeof err);
  CHECK(rc != VSM_OK && strstr(err, "omega_ref[1].t = 20 is t_end") && strstr(err, "19.999"),
        "an omega_ref step at t_end is refused: %s", err);
  vsm_scenario_free(&s);

  /* omega_ref as a list of steps, the last one step before t_end */
  static const char steps[] = DOC(REF("[{\"t\":0,\"value\":0.2},{\"t\":5.5,\"value\":-1},"
                                      "{\"t\":19.999,\"value\":0}]"),
                                  NODES, A2A, "");
  rc = vsm_scenario_parse(steps, strlen(steps), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "list of steps: %s", err);
  if (rc == VSM_OK) {
    CHECK(s.n_ref == 3, "n_ref %zu", s.n_ref);
    if (s.n_ref == 3) {
      const double t[3] = {0, 5.5, 19.999}, value[3] = {0.2, -1, 0};
      const long step[3] = {0, 5500, 19999};
      for (size_t k = 0; k < 3; k++)
        CHECK(s.ref[k].t == t[k] && s.ref[k].step == step[k] && s.ref[k].ramp == 0 &&
                  s.ref[k].value == value[k] && s.ref[k].over == 0.0,
              "ref[%zu]: t %g step %ld ramp %d value %g over %g", k, s.ref[k].t, s.ref[k].step,
              s.ref[k].ramp, s.ref[k].value, s.ref[k].over);
    }
  }
  vsm_scenario_free(&s);

  /* a ramp ending at the next item up to rounding noise (0.1 + 0.2 > 0.3) is accepted */
  static const char rnoisy[] = DOC("\"name\":\"t\",\"dt\":0.1,\"t_end\":1,"
                                   "\"output_interval\":0.1,\"controller\":\"pi_washout\","
                                   "\"omega_ref\":[{\"t\":0.1,\"ramp_to\":1,\"over\":0.2},"
                                   "{\"t\":0.3,\"value\":0}]",
                                   NODES, A2A, "");
  rc = vsm_scenario_parse(rnoisy, strlen(rnoisy), "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "ramp end within the grid tolerance: %s", err);
  if (rc == VSM_OK)
    CHECK(s.n_ref == 2 && s.ref[0].step == 1 && s.ref[1].step == 3, "steps %ld %ld",
          s.ref[0].step, s.ref[1].step);
  vsm_scenario_free(&s);

  /* a text that is not NUL-terminated: only len bytes are read */
  char buf[sizeof GOOD + 8];
  memcpy(buf, GOOD, sizeof GOOD - 1);
  memset(buf + sizeof GOOD - 1, 'x', 9);
  rc = vsm_scenario_parse(buf, sizeof GOOD - 1, "x.json", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "length-bounded text: %s", err);
  vsm_scenario_free(&s);
}

/* ------------------------------------------------------------------------------------------ */
/* The bad table                                                                              */

typedef struct {
  const char *text; /* inline document, or NULL */
  const char *file; /* tests/data/scenarios/<file>, or NULL */
  int rc;           /* expected status */
  const char *want1, *want2; /* substrings the message must contain (want2 may be NULL) */
} bad_case;

static const bad_case bad_cases[] = {
    /* missing keys */
    {"{\"dt\":0.001,\"t_end\":20," HDR_REST "," NODES "," A2A "}", NULL, VSM_EINVAL,
     "x.json: missing required key \"name\"", NULL},
    {"{\"name\":\"t\",\"t_end\":20," HDR_REST "," NODES "," A2A "}", NULL, VSM_EINVAL,
     "x.json: missing required key \"dt\"", NULL},
    {"{\"name\":\"t\",\"dt\":0.001," HDR_REST "," NODES "," A2A "}", NULL, VSM_EINVAL,
     "missing required key \"t_end\"", NULL},
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":20,\"controller\":\"none\"," NODES "," A2A "}", NULL,
     VSM_EINVAL, "missing required key \"output_interval\"", NULL},
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":20,\"output_interval\":0.01," NODES "," A2A "}", NULL,
     VSM_EINVAL, "missing required key \"controller\"", NULL},
    {"{" HDR "," A2A "}", NULL, VSM_EINVAL, "missing required key \"nodes\"", NULL},
    {"{" HDR "," NODES "}", NULL, VSM_EINVAL, "missing required key \"coupling\"", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"D\":3,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A,
         ""),
     NULL, VSM_EINVAL, "nodes[1]: missing required key \"M\"", NULL},
    {DOC(HDR, NODES, EDGES("{\"i\":1,\"j\":2}"), ""), NULL, VSM_EINVAL,
     "coupling.edges[0]: missing required key \"K\"", NULL},
    {DOC(HDR, NODES, A2A, DIST("{\"t\":1,\"node\":1}")), NULL, VSM_EINVAL,
     "disturbances[0]: missing required key \"dP\"", NULL},

    /* node types (issue 11): one line naming node and key, the type where it matters */
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":\"vsn\",\"M\":3,\"D\":3,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].type must be \"vsm\", \"droop\", \"dvoc\" or \"sg\" (got \"vsn\")", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":7,\"P\":-0.6}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].type must be a string (got number)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":\"droop\",\"M\":3,\"mp\":0.3,\"tau_f\":0,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].M is not a parameter of type \"droop\" (a droop node takes mp, tau_f)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":\"droop\",\"tau_f\":0,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1]: missing required key \"mp\" (a droop node takes it)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":\"droop\",\"mp\":0.3,\"tau_f\":-0.1,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].tau_f must be >= 0 (got -0.1)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":\"droop\",\"mp\":0,\"tau_f\":0,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].mp must be > 0 (got 0)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":\"dvoc\",\"eta\":0.3,\"v_set\":-1,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].v_set must be > 0 (got -1)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":\"dvoc\",\"eta\":0.3,\"v_set\":1e-200,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].v_set is too small: the gain eta / v_set^2 overflows (got 1e-200)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":\"dvoc\",\"eta\":0.3,\"v_set\":1,\"D\":1,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].D is not a parameter of type \"dvoc\" (a dvoc node takes eta, v_set)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":\"sg\",\"M\":3,\"D\":1,\"R\":0.5,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1]: missing required key \"T_g\" (a sg node takes it)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"type\":\"sg\",\"M\":3,\"D\":1,\"R\":0,\"T_g\":1,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].R must be > 0 (got 0)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"M\":3,\"D\":3,\"mp\":1,\"P\":-0.6,\"Kp\":1,\"Ki\":1,\"tau\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].mp is not a parameter of type \"vsm\" (a vsm node takes M, D)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"M\":3,\"D\":3,\"P\":-0.6,\"controller\":\"pid\"}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].controller must be \"none\" or \"pi_washout\" (got \"pid\")", NULL},
    {DOC("\"name\":\"t\",\"dt\":0.001,\"t_end\":20,\"output_interval\":0.01,\"controller\":\"none\"",
         "\"nodes\":[" N0 ",{\"id\":2,\"M\":3,\"D\":3,\"P\":-0.6,\"controller\":\"pi_washout\",\"Kp\":1,\"Ki\":1}]", A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].tau is required when controller is \"pi_washout\"", NULL},

    /* wrong types */
    {DOC(HDR, "\"nodes\":[{\"id\":1,\"M\":\"2\",\"D\":3,\"P\":0,\"Kp\":1,\"Ki\":1,\"tau\":1}," N1
              "," N2 "]",
         A2A, ""),
     NULL, VSM_EINVAL, "nodes[0].M must be a number (got string)", NULL},
    {"{\"name\":\"t\",\"dt\":\"0.001\",\"t_end\":20," HDR_REST "," NODES "," A2A "}", NULL,
     VSM_EINVAL, "dt must be a number (got string)", NULL},
    {"{\"name\":7,\"dt\":0.001,\"t_end\":20," HDR_REST "," NODES "," A2A "}", NULL, VSM_EINVAL,
     "name must be a string (got number)", NULL},
    {"{\"name\":\"\",\"dt\":0.001,\"t_end\":20," HDR_REST "," NODES "," A2A "}", NULL,
     VSM_EINVAL, "name must not be empty", NULL},
    {DOC(HDR ",\"allow_imbalance\":1", NODES, A2A, ""), NULL, VSM_EINVAL,
     "allow_imbalance must be a boolean (got number)", NULL},
    {DOC(HDR ",\"exchange\":\"bundled\"", NODES, A2A, ""), NULL, VSM_EINVAL,
     "exchange must be \"auto\", \"direct\" or \"relay\" (got \"bundled\")", NULL},
    {DOC(HDR ",\"exchange\":1", NODES, A2A, ""), NULL, VSM_EINVAL,
     "exchange must be a string (got number)", NULL},
    {DOC(HDR ",\"omega_ref\":null", NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref must be a number, an object or an array (got null)", NULL},
    {DOC(HDR, "\"nodes\":{}", A2A, ""), NULL, VSM_EINVAL, "nodes must be an array (got object)",
     NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",[]]", A2A, ""), NULL, VSM_EINVAL,
     "nodes[1] must be an object (got array)", NULL},
    {DOC(HDR, NODES, "\"coupling\":[]", ""), NULL, VSM_EINVAL,
     "coupling must be an object (got array)", NULL},
    {DOC(HDR, NODES, "\"coupling\":{\"edges\":{}}", ""), NULL, VSM_EINVAL,
     "coupling.edges must be an array (got object)", NULL},
    {DOC(HDR, NODES, A2A, ",\"disturbances\":{}"), NULL, VSM_EINVAL,
     "disturbances must be an array (got object)", NULL},
    {DOC(HDR, NODES, A2A, DIST("{\"t\":1,\"node\":1,\"dP\":1,\"balanced\":\"yes\"}")), NULL,
     VSM_EINVAL, "disturbances[0].balanced must be a boolean (got string)", NULL},
    {DOC(HDR, NODES, A2A, DIST("3")), NULL, VSM_EINVAL,
     "disturbances[0] must be an object (got number)", NULL},
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":20,\"output_interval\":0.01,\"controller\":1," NODES
     "," A2A "}",
     NULL, VSM_EINVAL, "controller must be a string (got number)", NULL},

    /* unknown and duplicate keys */
    {DOC(HDR ",\"dtt\":0.001", NODES, A2A, ""), NULL, VSM_EINVAL,
     "x.json: unknown key \"dtt\" at top level", "did you mean \"dt\"?"},
    {DOC(HDR ",\"comment\":\"x\"", NODES, A2A, ""), NULL, VSM_EINVAL,
     "unknown key \"comment\" at top level", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"Mass\":3,\"D\":3,\"P\":-0.6}]", A2A, ""), NULL,
     VSM_EINVAL, "unknown key \"Mass\" in nodes[1]", NULL},
    {DOC(HDR, NODES, "\"coupling\":{\"all_to_all\":8,\"foo\":1}", ""), NULL, VSM_EINVAL,
     "unknown key \"foo\" in coupling", NULL},
    {DOC(HDR, NODES, EDGES("{\"i\":1,\"j\":2,\"k\":3}"), ""), NULL, VSM_EINVAL,
     "unknown key \"k\" in coupling.edges[0]", "did you mean \"K\"?"},
    {DOC(HDR, NODES, A2A, DIST("{\"t\":1,\"node\":1,\"dp\":1}")), NULL, VSM_EINVAL,
     "unknown key \"dp\" in disturbances[0]", NULL},
    {DOC(HDR ",\"dt\":0.002", NODES, A2A, ""), NULL, VSM_EINVAL,
     "duplicate key \"dt\" at top level", NULL},

    /* node fields */
    {DOC(HDR, "\"nodes\":[" N0 "," N1 "," NODE(3, -1, 3, -0.3) "]", A2A, ""), NULL, VSM_EINVAL,
     "x.json: nodes[2].M must be > 0 (got -1)", NULL},
    {DOC(HDR, "\"nodes\":[" NODE(1, 0, 3, 0.6) "," N1 "," N2 "]", A2A, ""), NULL, VSM_EINVAL,
     "nodes[0].M must be > 0 (got 0)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 "," NODE(2, 3, -0.5, -0.3) "," N2 "]", A2A, ""), NULL,
     VSM_EINVAL, "nodes[1].D must be >= 0 (got -0.5)", NULL},
    {DOC(HDR, "\"nodes\":[" NODE(1, 2, 3, 1e999) "," N1 "," N2 "]", A2A, ""), NULL, VSM_EINVAL,
     "nodes[0].P is out of range", "beyond +1.8e308"},
    {DOC(HDR, "\"nodes\":[" NODE(1, -1e999, 3, 0.6) "," N1 "," N2 "]", A2A, ""), NULL,
     VSM_EINVAL, "nodes[0].M is out of range: a number beyond -1.8e308", NULL},
    {DOC(HDR, "\"nodes\":[" N0 "," N1 "," NODE(1, 2.5, 3, -0.3) "]", A2A, ""), NULL, VSM_EINVAL,
     "nodes[2].id duplicates nodes[0].id (got 1)", NULL},
    {DOC(HDR, "\"nodes\":[" NODE(0, 2, 3, 0.6) "," N1 "," N2 "]", A2A, ""), NULL, VSM_EINVAL,
     "nodes[0].id must be a positive integer (got 0)", NULL},
    {DOC(HDR, "\"nodes\":[" NODE(1.5, 2, 3, 0.6) "," N1 "," N2 "]", A2A, ""), NULL, VSM_EINVAL,
     "nodes[0].id must be a positive integer (got 1.5)", NULL},
    {DOC(HDR, "\"nodes\":[" NODE(-1, 2, 3, 0.6) "," N1 "," N2 "]", A2A, ""), NULL, VSM_EINVAL,
     "nodes[0].id must be a positive integer (got -1)", NULL},
    {DOC(HDR, "\"nodes\":[" NODE(4294967296, 2, 3, 0.6) "," N1 "," N2 "]", A2A, ""), NULL,
     VSM_EINVAL, "nodes[0].id must be <= 4294967295 (got 4294967296)", NULL},
    {DOC(HDR, "\"nodes\":[" NODE(1, 2, 3, 0) "]", A2A, ""), NULL, VSM_EINVAL,
     "nodes must have at least 2 entries (got 1)", NULL},
    {DOC(HDR, "\"nodes\":[]", A2A, ""), NULL, VSM_EINVAL,
     "nodes must have at least 2 entries (got 0)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"M\":3,\"D\":3,\"P\":-0.6,\"Ki\":1,\"tau\":1}]", A2A,
         ""),
     NULL, VSM_EINVAL, "x.json: nodes[1].Kp is required when controller is \"pi_washout\"", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"M\":3,\"D\":3,\"P\":-0.6,\"Kp\":1,\"Ki\":1}]", A2A,
         ""),
     NULL, VSM_EINVAL, "nodes[1].tau is required when controller is \"pi_washout\"", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"M\":3,\"D\":3,\"P\":-0.6,\"Kp\":-1,\"Ki\":1,"
              "\"tau\":1}]",
         A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].Kp must be >= 0 (got -1)", NULL},
    {DOC(HDR, "\"nodes\":[" N0 ",{\"id\":2,\"M\":3,\"D\":3,\"P\":-0.6,\"Kp\":1,\"Ki\":1,"
              "\"tau\":0}]",
         A2A, ""),
     NULL, VSM_EINVAL, "nodes[1].tau must be > 0 (got 0)", NULL},
    /* under "none" the gains may be left out, but a value given is still checked */
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":20,\"output_interval\":0.01,\"controller\":\"none\","
     "\"nodes\":[{\"id\":1,\"M\":1,\"D\":1,\"P\":0},{\"id\":2,\"M\":1,\"D\":1,\"P\":0,\"tau\":-1}],"
     A2A "}",
     NULL, VSM_EINVAL, "nodes[1].tau must be > 0 (got -1)", NULL},

    /* header scalars and the step grid */
    {"{\"name\":\"t\",\"dt\":0,\"t_end\":20," HDR_REST "," NODES "," A2A "}", NULL, VSM_EINVAL,
     "dt must be > 0 (got 0)", NULL},
    {"{\"name\":\"t\",\"dt\":-0.001,\"t_end\":20," HDR_REST "," NODES "," A2A "}", NULL,
     VSM_EINVAL, "dt must be > 0 (got -0.001)", NULL},
    {"{\"name\":\"t\",\"dt\":1e999,\"t_end\":20," HDR_REST "," NODES "," A2A "}", NULL,
     VSM_EINVAL, "dt is out of range: a number beyond +1.8e308", NULL},
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":0.0005," HDR_REST "," NODES "," A2A "}", NULL,
     VSM_EINVAL, "t_end must be >= dt = 0.001 (got 0.0005)", NULL},
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":20.0005," HDR_REST "," NODES "," A2A "}", NULL,
     VSM_EINVAL, "t_end must be a whole multiple of dt = 0.001 (got 20.0005)",
     "nearest valid values are 20 and 20.001"},
    {"{\"name\":\"t\",\"dt\":1e-300,\"t_end\":20," HDR_REST "," NODES "," A2A "}", NULL,
     VSM_EINVAL, "t_end / dt must be at most", NULL},
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":20,\"output_interval\":0.0105,"
     "\"controller\":\"pi_washout\"," NODES "," A2A "}",
     NULL, VSM_EINVAL, "output_interval must be a whole multiple of dt = 0.001 (got 0.0105)",
     "nearest valid values are 0.01 and 0.011"},
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":20,\"output_interval\":0.0004,"
     "\"controller\":\"pi_washout\"," NODES "," A2A "}",
     NULL, VSM_EINVAL, "output_interval must be a whole multiple of dt",
     "nearest valid value is 0.001"},
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":20,\"output_interval\":0,"
     "\"controller\":\"pi_washout\"," NODES "," A2A "}",
     NULL, VSM_EINVAL, "output_interval must be > 0 (got 0)", NULL},
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":20,\"output_interval\":0.01,\"controller\":\"pid\","
     NODES "," A2A "}",
     NULL, VSM_EINVAL, "controller must be \"none\" or \"pi_washout\" (got \"pid\")", NULL},
    {"{\"name\":\"t\",\"dt\":0.001,\"t_end\":20,\"output_interval\":0.01,"
     "\"controller\":\"PI\\nwashout\"," NODES "," A2A "}",
     NULL, VSM_EINVAL, "(got \"PI\\nwashout\")", NULL},

    /* coupling */
    {DOC(HDR, NODES, "\"coupling\":{}", ""), NULL, VSM_EINVAL,
     "coupling must have exactly one of \"all_to_all\" or \"edges\" (got neither)", NULL},
    {DOC(HDR, NODES, "\"coupling\":{\"all_to_all\":8,\"edges\":[]}", ""), NULL, VSM_EINVAL,
     "coupling must have exactly one of \"all_to_all\" or \"edges\" (got both)", NULL},
    {DOC(HDR, NODES, "\"coupling\":{\"all_to_all\":0}", ""), NULL, VSM_EINVAL,
     "coupling.all_to_all must be > 0 (got 0)", NULL},
    {DOC(HDR, NODES, "\"coupling\":{\"all_to_all\":true}", ""), NULL, VSM_EINVAL,
     "coupling.all_to_all must be a number (got boolean)", NULL},
    {NULL, "bad_edge_unknown_node.json", VSM_EINVAL, "coupling.edges[0].j names unknown node 7",
     NULL},
    {DOC(HDR, NODES, EDGES("{\"i\":1,\"j\":2,\"K\":1},{\"i\":9,\"j\":2,\"K\":1}"), ""), NULL,
     VSM_EINVAL, "coupling.edges[1].i names unknown node 9", NULL},
    {DOC(HDR, NODES, EDGES("{\"i\":2,\"j\":2,\"K\":1}"), ""), NULL, VSM_EINVAL,
     "coupling.edges[0] is a self loop (i = j = 2)", NULL},
    {NULL, "bad_dup_edge.json", VSM_EINVAL, "coupling.edges[2] duplicates coupling.edges[0]",
     NULL},
    {DOC(HDR, NODES, EDGES("{\"i\":1,\"j\":3,\"K\":1},{\"i\":1,\"j\":3,\"K\":2}"), ""), NULL,
     VSM_EINVAL, "coupling.edges[1] duplicates coupling.edges[0]", NULL},
    {DOC(HDR, NODES, EDGES("{\"i\":1,\"j\":2,\"K\":-4}"), ""), NULL, VSM_EINVAL,
     "coupling.edges[0].K must be > 0 (got -4)", NULL},
    {DOC(HDR, NODES, EDGES("{\"i\":1.5,\"j\":2,\"K\":4}"), ""), NULL, VSM_EINVAL,
     "coupling.edges[0].i must be a positive integer (got 1.5)", NULL},

    /* disturbances */
    {DOC(HDR, NODES, A2A, DIST("{\"t\":1,\"node\":9,\"dP\":1}")), NULL, VSM_EINVAL,
     "disturbances[0].node names unknown node 9", NULL},
    {NULL, "bad_disturbance_off_grid.json", VSM_EINVAL,
     "disturbances[1].t must be a whole multiple of dt = 0.001 (got 3.0005)",
     "nearest valid values are 3 and 3.001"},
    {DOC(HDR, NODES, A2A, DIST("{\"t\":-1,\"node\":1,\"dP\":1}")), NULL, VSM_EINVAL,
     "disturbances[0].t must be >= 0 (got -1)", NULL},
    {DOC(HDR, NODES, A2A, DIST("{\"t\":20.001,\"node\":1,\"dP\":1}")), NULL, VSM_EINVAL,
     "disturbances[0].t must be < t_end = 20 (got 20.001)", NULL},
    {DOC(HDR, NODES, A2A, DIST("{\"t\":1,\"node\":1,\"dP\":1e999}")), NULL, VSM_EINVAL,
     "disturbances[0].dP is out of range", NULL},

    /* delay */
    {DOC(HDR, NODES, A2A, DELAY("\"coupling\":0.0505")), NULL, VSM_EINVAL,
     "x.json: delay.coupling must be a whole multiple of dt = 0.001 (got 0.0505)",
     "; nearest valid values are 0.05 and 0.051"},
    {DOC(HDR, NODES, A2A, DELAY("\"reference\":0.0004")), NULL, VSM_EINVAL,
     "delay.reference must be a whole multiple of dt = 0.001 (got 0.0004)",
     "nearest valid values are 0 and 0.001"},
    {DOC(HDR, NODES, A2A, DELAY(LINKS("{\"from\":1,\"to\":2,\"delay\":0.0105}"))), NULL,
     VSM_EINVAL, "delay.links[0].delay must be a whole multiple of dt = 0.001 (got 0.0105)",
     "nearest valid values are 0.01 and 0.011"},
    {DOC(HDR, NODES, A2A, DELAY("\"coupling\":-0.01")), NULL, VSM_EINVAL,
     "delay.coupling must be >= 0 (got -0.01)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"reference\":-1")), NULL, VSM_EINVAL,
     "delay.reference must be >= 0 (got -1)", NULL},
    {DOC(HDR, NODES, A2A, DELAY(LINKS("{\"from\":1,\"to\":2,\"delay\":-0.002}"))), NULL,
     VSM_EINVAL, "delay.links[0].delay must be >= 0 (got -0.002)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"coupling\":1e999")), NULL, VSM_EINVAL,
     "delay.coupling is out of range: a number beyond +1.8e308", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"jitter\":-1e999")), NULL, VSM_EINVAL,
     "delay.jitter is out of range: a number beyond -1.8e308", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"coupling\":1e300")), NULL, VSM_EINVAL,
     "delay.coupling / dt must be at most", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"coupling\":\"0.01\"")), NULL, VSM_EINVAL,
     "delay.coupling must be a number (got string)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"loss\":1")), NULL, VSM_EINVAL,
     "x.json: delay.loss must be in [0, 1) (got 1)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"loss\":-0.1")), NULL, VSM_EINVAL,
     "delay.loss must be in [0, 1) (got -0.1)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"jitter\":-0.001")), NULL, VSM_EINVAL,
     "delay.jitter must be >= 0 (got -0.001)", NULL},
    {DOC(HDR, NODES, A2A, DELAY(LINKS("{\"from\":9,\"to\":2,\"delay\":0}"))), NULL,
     VSM_EINVAL, "delay.links[0].from names unknown node 9", NULL},
    {DOC(HDR, NODES, A2A,
         DELAY(LINKS("{\"from\":1,\"to\":2,\"delay\":0},{\"from\":1,\"to\":7,\"delay\":0}"))),
     NULL, VSM_EINVAL, "delay.links[1].to names unknown node 7", NULL},
    {DOC(HDR, NODES, A2A, DELAY(LINKS("{\"from\":0,\"to\":2,\"delay\":0}"))), NULL,
     VSM_EINVAL, "delay.links[0].from must be a positive integer (got 0)", NULL},
    {DOC(HDR, NODES, EDGE12, DELAY(LINKS("{\"from\":1,\"to\":3,\"delay\":0}"))), NULL,
     VSM_EINVAL, "x.json: delay.links[0] names nodes 1 and 3, which are not neighbours", NULL},
    {DOC(HDR, NODES, EDGE12,
         DELAY(LINKS("{\"from\":3,\"to\":2,\"delay\":0},{\"from\":3,\"to\":1,\"delay\":0}"))),
     NULL, VSM_EINVAL, "delay.links[1] names nodes 3 and 1, which are not neighbours", NULL},
    {DOC(HDR, NODES, A2A,
         DELAY(LINKS("{\"from\":2,\"to\":1,\"delay\":0.01},"
                     "{\"from\":2,\"to\":1,\"delay\":0.02}"))),
     NULL, VSM_EINVAL, "x.json: delay.links[1] duplicates delay.links[0] (link 2 -> 1)", NULL},
    {DOC(HDR, NODES, A2A,
         DELAY(LINKS("{\"from\":2,\"to\":1,\"delay\":0.01},{\"from\":1,\"to\":2,\"delay\":0},"
                     "{\"from\":1,\"to\":2,\"delay\":0.02}"))),
     NULL, VSM_EINVAL, "delay.links[2] duplicates delay.links[1] (link 1 -> 2)", NULL},
    {DOC(HDR, NODES, A2A, DELAY(LINKS("{\"from\":2,\"to\":2,\"delay\":0}"))), NULL,
     VSM_EINVAL, "delay.links[0] is a self loop (from = to = 2)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"jiter\":0.001")), NULL, VSM_EINVAL,
     "x.json: unknown key \"jiter\" in delay", "did you mean \"jitter\"?"},
    {DOC(HDR, NODES, A2A, DELAY("\"comment\":\"x\"")), NULL, VSM_EINVAL,
     "unknown key \"comment\" in delay", NULL},
    {DOC(HDR, NODES, A2A, DELAY(LINKS("{\"from\":1,\"to\":2,\"dealy\":0}"))), NULL,
     VSM_EINVAL, "unknown key \"dealy\" in delay.links[0]", "did you mean \"delay\"?"},
    {DOC(HDR, NODES, A2A,
         DELAY(LINKS("{\"from\":1,\"to\":2,\"delay\":0},"
                     "{\"from\":2,\"to\":1,\"delay\":0,\"K\":1}"))),
     NULL, VSM_EINVAL, "unknown key \"K\" in delay.links[1]", NULL},
    {DOC(HDR, NODES, A2A, DELAY(LINKS("{\"from\":1,\"to\":2}"))), NULL, VSM_EINVAL,
     "delay.links[0]: missing required key \"delay\"", NULL},
    {DOC(HDR, NODES, A2A, DELAY(LINKS("{\"to\":2,\"delay\":0}"))), NULL, VSM_EINVAL,
     "delay.links[0]: missing required key \"from\"", NULL},
    {DOC(HDR, NODES, A2A, DELAY(LINKS("5"))), NULL, VSM_EINVAL,
     "delay.links[0] must be an object (got number)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"links\":{}")), NULL, VSM_EINVAL,
     "delay.links must be an array (got object)", NULL},
    {DOC(HDR, NODES, A2A, ",\"delay\":0.01"), NULL, VSM_EINVAL,
     "delay must be an object (got number)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"seed\":-1")), NULL, VSM_EINVAL,
     "x.json: delay.seed must be a non-negative integer (got -1)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"seed\":1.5")), NULL, VSM_EINVAL,
     "delay.seed must be a non-negative integer (got 1.5)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"seed\":9007199254740994")), NULL, VSM_EINVAL,
     "delay.seed must be <= 9007199254740992 (got 9007199254740994)", NULL},
    {DOC(HDR, NODES, A2A, DELAY("\"seed\":\"42\"")), NULL, VSM_EINVAL,
     "delay.seed must be a number (got string)", NULL},
    /* nodes and coupling come before the delay block */
    {DOC(HDR, NODES, "\"coupling\":{\"all_to_all\":0}", DELAY("\"coupling\":-1")), NULL,
     VSM_EINVAL, "coupling.all_to_all must be > 0 (got 0)", NULL},

    /* omega_ref schedule */
    {DOC(REF("[{\"t\":1,\"ramp_to\":1,\"over\":0}]"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "x.json: omega_ref[0].over must be > 0 (got 0)", NULL},
    {DOC(REF("{\"t\":1,\"ramp_to\":1,\"over\":-2}"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref.over must be > 0 (got -2)", NULL},
    {DOC(REF("[{\"t\":1,\"ramp_to\":1,\"over\":1e999}]"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref[0].over is out of range: a number beyond +1.8e308", NULL},
    {DOC(REF("[{\"t\":0,\"value\":0},{\"t\":1,\"ramp_to\":1}]"), NODES, A2A, ""), NULL,
     VSM_EINVAL, "omega_ref[1].over is required with \"ramp_to\"", NULL},
    {DOC(REF("[{\"t\":1,\"value\":1,\"over\":2}]"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref[0].over is not allowed with \"value\"", NULL},
    {DOC(REF("[{\"t\":1,\"value\":1,\"ramp_to\":2,\"over\":2}]"), NODES, A2A, ""), NULL,
     VSM_EINVAL, "omega_ref[0] must have exactly one of \"value\" or \"ramp_to\" (got both)",
     NULL},
    {DOC(REF("{\"t\":1}"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref must have exactly one of \"value\" or \"ramp_to\" (got neither)", NULL},
    {DOC(REF("[{\"t\":8,\"value\":1},{\"t\":5,\"value\":2}]"), NODES, A2A, ""), NULL,
     VSM_EINVAL, "x.json: omega_ref[1].t must be greater than omega_ref[0].t = 8 (got 5)", NULL},
    {DOC(REF("[{\"t\":1,\"value\":1},{\"t\":3,\"value\":1},{\"t\":3,\"value\":2}]"),
         NODES, A2A, ""),
     NULL, VSM_EINVAL, "omega_ref[2].t must be greater than omega_ref[1].t = 3 (got 3)", NULL},
    {DOC(REF("[{\"t\":2,\"ramp_to\":1,\"over\":8},{\"t\":9,\"value\":0}]"), NODES, A2A,
         ""),
     NULL, VSM_EINVAL, "x.json: omega_ref[0] ramps until t = 10 but omega_ref[1] starts at t = 9",
     NULL},
    {NULL, "ref_bad_overlap.json", VSM_EINVAL,
     "omega_ref[0] ramps until t = 10 but omega_ref[1] starts at t = 9", NULL},
    {DOC(REF("[{\"t\":0,\"value\":1},{\"t\":1.0005,\"value\":2}]"), NODES, A2A, ""), NULL,
     VSM_EINVAL, "omega_ref[1].t must be a whole multiple of dt = 0.001 (got 1.0005)",
     "nearest valid values are 1 and 1.001"},
    {DOC(REF("{\"t\":0.0025,\"value\":2}"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref.t must be a whole multiple of dt = 0.001 (got 0.0025)",
     "nearest valid values are 0.002 and 0.003"},
    {DOC(REF("[{\"t\":-1,\"value\":1}]"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref[0].t must be >= 0 (got -1)", NULL},
    {DOC(REF("[{\"t\":21,\"value\":1}]"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref[0].t must be < t_end = 20 (got 21)", NULL},
    {DOC(REF("[{\"value\":1}]"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref[0]: missing required key \"t\"", NULL},
    {DOC(REF("[{\"t\":1,\"value\":1e999}]"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref[0].value is out of range: a number beyond +1.8e308", NULL},
    {DOC(REF("[{\"t\":1,\"ramp_to\":\"fast\",\"over\":1}]"), NODES, A2A, ""), NULL,
     VSM_EINVAL, "omega_ref[0].ramp_to must be a number (got string)", NULL},
    {DOC(REF("[{\"t\":1,\"rampto\":1,\"over\":1}]"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "unknown key \"rampto\" in omega_ref[0]", "did you mean \"ramp_to\"?"},
    {DOC(REF("{\"t\":1,\"value\":1,\"note\":\"x\"}"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "unknown key \"note\" in omega_ref", NULL},
    {DOC(REF("[{\"t\":1,\"value\":1},2]"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "omega_ref[1] must be an object (got number)", NULL},
    {DOC(REF("[]"), NODES, A2A, ""), NULL, VSM_EINVAL,
     "x.json: omega_ref must have at least 1 entry (got 0)", NULL},
    {DOC(REF("\"0.5\""), NODES, A2A, ""), NULL, VSM_EINVAL,
     "x.json: omega_ref must be a number, an object or an array (got string)", NULL},
    {DOC(REF("1e999"), NODES, A2A, ""), NULL, VSM_EINVAL, "omega_ref is out of range: a number beyond +1.8e308",
     NULL},

    /* not a scenario at all */
    {NULL, "bad_syntax.json", VSM_EINVAL, "JSON syntax error at line 4", NULL},
    {"{\"name\": \"t\",\n \"dt\": }", NULL, VSM_EINVAL, "x.json: JSON syntax error at line 2",
     NULL},
    {"{\"name\": \"t\"", NULL, VSM_EINVAL, "JSON syntax error at line 1", NULL},
    {GOOD " trailing", NULL, VSM_EINVAL, "unexpected text after the top-level value", NULL},
    {NULL, "bad_empty.json", VSM_EINVAL, "empty file", NULL},
    {"", NULL, VSM_EINVAL, "x.json: empty file", NULL},
    {" \n\t ", NULL, VSM_EINVAL, "empty file", NULL},
    {NULL, "bad_top_array.json", VSM_EINVAL, "top level must be a JSON object (got array)", NULL},
    {"42", NULL, VSM_EINVAL, "top level must be a JSON object (got number)", NULL},
    {NULL, "does_not_exist.json", VSM_EIO, "does_not_exist.json: cannot read: ", "No such file"},
};

static void test_bad_cases(void) {
  size_t ncase = sizeof bad_cases / sizeof bad_cases[0];
  for (size_t k = 0; k < ncase; k++) {
    const bad_case *bc = &bad_cases[k];
    char err[512], path[1024], label[1100];
    vsm_scenario s;
    memset(err, 'Z', sizeof err - 1);
    err[sizeof err - 1] = '\0';
    memset(&s, 0x5a, sizeof s); /* garbage in: parse must not rely on *s being zeroed */
    int rc;
    if (bc->text) {
      snprintf(label, sizeof label, "x.json");
      rc = vsm_scenario_parse(bc->text, strlen(bc->text), label, &s, err, sizeof err);
    } else {
      fixture(path, sizeof path, bc->file);
      snprintf(label, sizeof label, "%s", path);
      rc = vsm_scenario_load(path, &s, err, sizeof err);
    }
    const char *what = bc->text ? bc->text : bc->file;
    CHECK(rc == bc->rc, "case %zu (%.60s): rc %d, want %d: %s", k, what, rc, bc->rc, err);
    CHECK(strstr(err, bc->want1) != NULL, "case %zu: message \"%s\" lacks \"%s\"", k, err,
          bc->want1);
    CHECK(!bc->want2 || strstr(err, bc->want2) != NULL, "case %zu: message \"%s\" lacks \"%s\"",
          k, err, bc->want2);
    CHECK(strncmp(err, label, strlen(label)) == 0 && strncmp(err + strlen(label), ": ", 2) == 0,
          "case %zu: message \"%s\" does not start with the label", k, err);
    CHECK(strchr(err, '\n') == NULL && strchr(err, '\r') == NULL,
          "case %zu: message is not one line", k);
    CHECK(all_zero(&s), "case %zu: struct not zeroed after failure", k);
    vsm_scenario_free(&s); /* after a failed parse */
    vsm_scenario_free(&s); /* and again */
  }
  printf("%zu bad cases\n", ncase);
}

/* ------------------------------------------------------------------------------------------ */
/* Edges of the API                                                                           */

static void test_api_edges(void) {
  char err[512];
  vsm_scenario s;

  /* a zeroed struct frees; NULL frees */
  memset(&s, 0, sizeof s);
  vsm_scenario_free(&s);
  vsm_scenario_free(NULL);
  CHECK(vsm_scenario_index_of(&s, 1) == -1, "index_of on an empty scenario");

  /* a tiny or absent message buffer is never overrun */
  char tiny[8];
  memset(tiny, 'Z', sizeof tiny);
  int rc = vsm_scenario_parse("[]", 2, "a-long-label.json", &s, tiny, 5);
  CHECK(rc == VSM_EINVAL && tiny[4] == '\0' && tiny[5] == 'Z', "truncated message");
  rc = vsm_scenario_parse("[]", 2, "x.json", &s, NULL, 0);
  CHECK(rc == VSM_EINVAL, "NULL message buffer");

  /* a directory opens on Linux but cannot be read */
  rc = vsm_scenario_load(source_dir(), &s, err, sizeof err);
  CHECK(rc == VSM_EIO && strstr(err, "cannot read"), "directory: rc %d: %s", rc, err);
  CHECK(all_zero(&s), "directory: struct zeroed");

  /* files over 16 MiB are refused before parsing */
  char tmp[] = "/tmp/vsm_test_scenario_XXXXXX";
  int fd = mkstemp(tmp);
  CHECK(fd >= 0, "mkstemp");
  if (fd >= 0) {
    FILE *f = fdopen(fd, "wb");
    static char block[65536];
    memset(block, ' ', sizeof block);
    size_t total = 16u * 1024u * 1024u + 1u, done = 0;
    while (f && done < total) {
      size_t w = total - done < sizeof block ? total - done : sizeof block;
      done += fwrite(block, 1, w, f);
      if (ferror(f))
        break;
    }
    if (f)
      fclose(f);
    rc = vsm_scenario_load(tmp, &s, err, sizeof err);
    CHECK(rc == VSM_EINVAL && strstr(err, "larger than 16 MiB"), "big file: rc %d: %s", rc, err);
    CHECK(all_zero(&s), "big file: struct zeroed");
    unlink(tmp);
  }

  /* a parse over a struct that held a scenario, once freed, starts clean */
  rc = vsm_scenario_parse(GOOD, strlen(GOOD), "first", &s, err, sizeof err);
  CHECK(rc == VSM_OK, "first parse: %s", err);
  vsm_scenario_free(&s);
  rc = vsm_scenario_parse("{}", 2, "second", &s, err, sizeof err);
  CHECK(rc == VSM_EINVAL && strstr(err, "second: missing required key \"name\""), "second: %s",
        err);
  CHECK(all_zero(&s), "second: zeroed");
  vsm_scenario_free(&s);
}

int main(void) {
  test_good_pi();
  test_good_edges();
  test_good_delay();
  test_inline_good();
  test_bad_cases();
  test_api_edges();
  return vsm_test_done();
}
