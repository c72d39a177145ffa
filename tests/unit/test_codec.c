/* test_codec: the wire codec's round trips without DDS (transport/vsm_codec). From real plans
 * (a mixed fleet with delays, jitter and loss; lossy lines; rings), every node's Config decodes to
 * exactly its part of the plan, the Network to the plan's parameters and graph, a Tick to its
 * references and events, a Report to its rows and a leaving Join to its latencies; malformed
 * messages (an unknown exchange, CSR lengths or offsets or indices out of range, a Tick whose
 * omega_ref is short, a non-finite row) are refused. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_codec.h"
#include "vsm_run.h"
#include "vsm_status.h"
#include "vsm_test.h"

static int same_params(const vsm_node_params *a, const vsm_node_params *b) {
  return a->M == b->M && a->D == b->D && a->Kp == b->Kp && a->Ki == b->Ki && a->tau == b->tau &&
         a->ctrl == b->ctrl && a->law == b->law && a->mp == b->mp && a->tau_f == b->tau_f &&
         a->eta == b->eta && a->v_set == b->v_set && a->R == b->R && a->T_g == b->T_g;
}

static void test_plan(const char *file, vsm_exchange want) {
  char path[1024], err[512];
  const char *src = getenv("VSM_SOURCE_DIR");
  snprintf(path, sizeof path, "%s/tests/data/scenarios/%s", src ? src : ".", file);
  const vsm_run_request q = {.scenario = path, .t_end = NAN, .force_size = 1};
  vsm_run run;
  if (vsm_run_describe(&q, &run, err, sizeof err) != VSM_OK) {
    CHECK(0, "%s: %s", file, err);
    return;
  }
  const vsm_scenario *s = &run.s;
  const vsm_plan *p = &run.plan;
  CHECK(p->exchange == want, "%s: exchange %s, expected %s", file, vsm_exchange_name(p->exchange),
        vsm_exchange_name(want));
  for (size_t i = 0; i < p->n; i++) {
    vsm_Config cfg;
    CHECK(vsm_codec_config_encode(p, i, s->nodes[i].id, 77u + i, 0xabcdu, 2.5, 0.5, &cfg) == VSM_OK,
          "encode");
    vsm_node_config nc;
    CHECK(vsm_codec_config_decode(&cfg, &nc) == VSM_OK, "decode");
    CHECK(!nc.rejected && nc.node == s->nodes[i].id && nc.nonce == 77u + i && nc.run == 0xabcdu,
          "%s node %zu: identity", file, i);
    CHECK(same_params(&nc.p, &p->params[i]), "%s node %zu: parameters", file, i);
    CHECK(nc.P0 == p->P0[i] && nc.theta0 == p->theta0[i] && nc.dt == s->dt && nc.steps == s->steps &&
              nc.n_nodes == p->n && nc.step_timeout == 2.5 && nc.realtime == 0.5,
          "%s node %zu: run values", file, i);
    CHECK(nc.jitter == s->delay.jitter && nc.loss == s->delay.loss && nc.seed == s->delay.seed &&
              nc.ref_delay == p->ref_delay && nc.exchange == p->exchange,
          "%s node %zu: delays and exchange", file, i);
    /* one round: no neighbours in the Config, the Network lists them (below) */
    const size_t deg = p->nb_off[i + 1] - p->nb_off[i];
    CHECK(nc.k == (p->exchange == VSM_EXCHANGE_ONE_ROUND ? 0 : deg), "%s node %zu: degree %zu in the Config",
          file, i, nc.k);
    for (size_t e = 0; e < nc.k; e++) {
      const size_t edge = p->nb_off[i] + e, j = p->nb_idx[edge];
      CHECK(nc.nb[e].id == s->nodes[j].id && nc.nb[e].K == p->nb_K[edge] &&
                nc.nb[e].theta0 == p->theta0[j] && nc.nb[e].delay == p->nb_delay[edge] &&
                nc.nb[e].phi == p->nb_phi[edge],
            "%s node %zu neighbour %zu", file, i, e);
    }
    vsm_codec_node_config_free(&nc);
    cfg.exchange = VSM_N_EXCHANGES;
    CHECK(vsm_codec_config_decode(&cfg, &nc) == VSM_EINVAL, "an unknown exchange is refused");
    vsm_codec_config_release(&cfg);
  }
  uint32_t *ids = calloc(p->n, sizeof *ids);
  for (size_t i = 0; i < p->n; i++)
    ids[i] = s->nodes[i].id;
  vsm_Network net;
  CHECK(vsm_codec_network_encode(p, ids, 5u, &net) == VSM_OK, "network encode");
  vsm_wire_network w;
  CHECK(vsm_codec_network_decode(&net, &w) == VSM_OK, "network decode");
  CHECK(w.run == 5u && w.n == p->n && w.m == p->nb_off[p->n], "%s: network size", file);
  int ok = 1;
  for (size_t i = 0; i < w.n; i++)
    ok &= w.id[i] == ids[i] && same_params(&w.p[i], &p->params[i]) && w.off[i] == p->nb_off[i];
  ok &= w.off[w.n] == p->nb_off[p->n];
  for (size_t e = 0; e < w.m; e++)
    ok &= w.idx[e] == p->nb_idx[e] && w.K[e] == p->nb_K[e] && w.phi[e] == p->nb_phi[e];
  CHECK(ok, "%s: the Network is the plan's parameters and graph", file);
  /* each node's neighbours from the Network: the plan's, in its summation order, delay 0 and
   * no pre-t=0 angle (theta0 NAN) */
  for (size_t i = 0; i < p->n; i++) {
    vsm_wire_neighbor *nb = NULL;
    size_t k = 0;
    CHECK(vsm_codec_network_index(&w, ids[i]) == i, "%s node %zu: its position", file, i);
    CHECK(vsm_codec_network_neighbors(&w, i, &nb, &k) == VSM_OK, "%s node %zu: neighbours", file, i);
    int same = k == p->nb_off[i + 1] - p->nb_off[i];
    for (size_t e = 0; same && e < k; e++) {
      const size_t edge = p->nb_off[i] + e;
      same = nb[e].id == ids[p->nb_idx[edge]] && nb[e].K == p->nb_K[edge] &&
             nb[e].phi == p->nb_phi[edge] && nb[e].delay == 0 && isnan(nb[e].theta0);
    }
    CHECK(same, "%s node %zu: the Network's neighbours are the plan's", file, i);
    free(nb);
  }
  {
    vsm_wire_neighbor *nb = NULL;
    size_t k = 7;
    CHECK(vsm_codec_network_index(&w, 4000000u) == w.n, "a node the Network does not list: n");
    CHECK(vsm_codec_network_neighbors(&w, w.n, &nb, &k) == VSM_EINVAL && !nb && k == 0,
          "a position past the Network: VSM_EINVAL");
  }
  vsm_codec_network_free(&w);
  /* malformed: each one refused */
  net.nb_off._length--;
  CHECK(vsm_codec_network_decode(&net, &w) == VSM_EINVAL, "short nb_off refused");
  net.nb_off._length++;
  const uint32_t keep = net.nb_idx._buffer[0];
  net.nb_idx._buffer[0] = (uint32_t)p->n;
  CHECK(vsm_codec_network_decode(&net, &w) == VSM_EINVAL, "an index out of range refused");
  net.nb_idx._buffer[0] = keep;
  net.nb_off._buffer[1] = (uint32_t)p->nb_off[p->n] + 1;
  CHECK(vsm_codec_network_decode(&net, &w) == VSM_EINVAL, "an offset out of range refused");
  vsm_codec_network_release(&net);
  free(ids);
  vsm_run_free(&run);
}

static void test_tick_report_join(void) {
  double wref[6] = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6};
  vsm_Event ev[2] = {{10, 3, 0.25}, {11, 4, -0.5}};
  vsm_Tick t;
  vsm_codec_tick_encode(9u, 10, 2, 0, NULL, 99, wref, ev, 2, &t);
  CHECK(vsm_codec_tick_valid(&t) && t.run == 9u && t.step == 10 && t.final_step == 99 &&
            !strcmp(t.reason, ""),
        "tick fields");
  CHECK(vsm_codec_tick_wref(&t, 1)[0] == 0.4 && vsm_codec_tick_wref(&t, 1)[2] == 0.6, "tick wref");
  CHECK(vsm_codec_tick_n_events(&t) == 2 && vsm_codec_tick_event(&t, 1)->node == 4 &&
            vsm_codec_tick_event(&t, 1)->dP == -0.5,
        "tick events");
  t.omega_ref._length = 5;
  CHECK(!vsm_codec_tick_valid(&t), "a short omega_ref is refused");
  vsm_codec_tick_encode(9u, 10, 0, 1, "done", -1, NULL, NULL, 0, &t);
  CHECK(!vsm_codec_tick_valid(&t) && t.kind == 1 && !strcmp(t.reason, "done"), "an END is no grant");

  vsm_Row rows[2] = {{1, 2, 3, 4, 5}, {6, NAN, 8, 9, 10}};
  vsm_Report r;
  vsm_codec_report_encode(9u, 3u, 40, rows, 2, &r);
  vsm_sample y;
  CHECK(vsm_codec_report_n_rows(&r) == 2 && r.step == 40 && r.node == 3u, "report fields");
  CHECK(vsm_codec_report_row(&r, 0, &y) && y.theta == 1 && y.omega == 2 && y.z == 3 && y.u == 4 &&
            y.p_m == 5,
        "report row");
  CHECK(!vsm_codec_report_row(&r, 1, &y), "a non-finite row is refused");

  vsm_NodeAngles an[2] = {{4u, 0.1, 0.2, 0.3, 0.4}, {9u, 1.1, 1.2, 1.3, 1.4}};
  vsm_Bundle bd;
  vsm_codec_bundle_angles(9u, 77, an, 2, &bd);
  vsm_State st;
  vsm_Stage sg;
  CHECK(vsm_codec_bundle_n_angles(&bd) == 2 && vsm_codec_bundle_n_states(&bd) == 0 &&
            vsm_codec_bundle_n_stages(&bd) == 0 && bd.kind == 2,
        "an Angles bundle");
  vsm_codec_bundle_angle(&bd, 1, &st, &sg);
  CHECK(st.run == 9u && st.node == 9u && st.step == 77 && st.theta == 1.1 && st.omega == 1.2 &&
            sg.run == 9u && sg.node == 9u && sg.step == 77 && sg.a3 == 1.3 && sg.a4 == 1.4 && sg.part == 0,
        "an Angles entry is the State and the round-B Stage it stands for");
  vsm_State sts[1] = {{9u, 3u, 5, 1, 2, 3, 4, 5}};
  vsm_codec_bundle_states(9u, 5, sts, 1, &bd);
  CHECK(bd.kind == 0 && vsm_codec_bundle_n_states(&bd) == 1 && vsm_codec_bundle_state(&bd, 0)->P == 4,
        "a States bundle");
  vsm_Stage sgs[1] = {{9u, 3u, 5, 1.5, 2.5, 3}};
  vsm_codec_bundle_stages(9u, 5, 3, sgs, 1, &bd);
  CHECK(bd.kind == 1 && bd.part == 3 && vsm_codec_bundle_n_stages(&bd) == 1 &&
            vsm_codec_bundle_stage(&bd, 0)->a4 == 2.5,
        "a Stages bundle");

  vsm_Latency lat[1] = {{7u, 100, 1e-5, 2e-5}};
  vsm_Join j;
  memset(&j, 0, sizeof j);
  j.node = 3u;
  vsm_codec_join_latencies(lat, 1, &j);
  vsm_link_latency l;
  CHECK(vsm_codec_join_n_latencies(&j) == 1, "join latencies");
  vsm_codec_join_latency(&j, 0, &l);
  CHECK(l.from == 7u && l.to == 3u && l.count == 100 && l.median == 1e-5 && l.p99 == 2e-5,
        "join latency");
}

int main(void) {
  test_plan("mixed4_delay.json", VSM_EXCHANGE_FOUR_ROUND);
  test_plan("two_lossy.json", VSM_EXCHANGE_ONE_ROUND);
  test_plan("ring6_pi.json", VSM_EXCHANGE_ONE_ROUND);
  test_plan("ring4_lossy.json", VSM_EXCHANGE_TWO_ROUND);
  test_plan("delay_ring.json", VSM_EXCHANGE_TWO_ROUND);
  test_plan("mixed4_zoh.json", VSM_EXCHANGE_ZOH);
  test_tick_report_join();
  return vsm_test_done();
}
