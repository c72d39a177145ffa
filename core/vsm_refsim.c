/* vsm_refsim: in-process reference run; see vsm_refsim.h. */
#include "vsm_refsim.h"

#include <stdlib.h>

#include "vsm_law.h"
#include "vsm_network.h"
#include "vsm_status.h"

int vsm_refsim_run(const vsm_plan *plan, vsm_recorder *rec) {
  const size_t n = plan->n;
  const vsm_scenario *s = plan->s;
  vsm_node_state *y0 = calloc(n, sizeof *y0);
  vsm_sample *rows = calloc(n, sizeof *rows);
  if (!y0 || !rows) {
    free(y0);
    free(rows);
    return VSM_ENOMEM;
  }
  for (size_t i = 0; i < n; i++)
    vsm_law_rest(&plan->params[i], plan->P0[i], plan->theta0[i], &y0[i]);
  vsm_network net;
  int rc = vsm_network_init(&net, n, s->dt, plan->params, plan->nb_off, plan->nb_idx,
                            plan->nb_K, y0, plan->P0);
  net.zoh = plan->exchange == VSM_EXCHANGE_ZOH;
  net.nb_phi = s->lossy ? plan->nb_phi : NULL;
  vsm_link *links = NULL;
  if (rc == VSM_OK && plan->has_delay) {
    links = calloc(plan->nb_off[n] + 1, sizeof *links);
    if (!links)
      rc = VSM_ENOMEM;
    else {
      vsm_plan_links(plan, links);
      rc = vsm_network_set_links(&net, links);
    }
  }
  size_t k = 0;
  for (long step = 0; rc == VSM_OK && step <= s->steps; step++) {
    for (; k < plan->n_ev && plan->ev[k].step == step; k++)
      net.P[plan->ev[k].node] += plan->ev[k].dP;
    double wref[3], b[3], at0[3] = {0.0, 0.0, 0.0};
    const long rs = vsm_plan_ref_source(plan, step);
    if (rs >= 0)
      vsm_plan_omega_ref(plan, rs, b);
    else
      vsm_plan_omega_ref(plan, 0, at0);
    vsm_exchange_reference(rs >= 0 ? b : NULL, at0[0], wref);
    vsm_network_begin(&net, wref); /* stage 1: every node's frequency at this step */
    for (size_t i = 0; i < n; i++) {
      rows[i].theta = net.y[i].theta;
      rows[i].z = net.y[i].z;
      vsm_law_report(&plan->params[i], &net.y[i], net.P[i], vsm_network_frequency(&net, i),
                     wref[0], &rows[i].omega, &rows[i].u, &rows[i].p_m);
    }
    rc = vsm_recorder_push(rec, step, rows);
    if (step < s->steps)
      vsm_network_finish(&net, wref);
  }
  vsm_network_free(&net);
  free(links);
  free(y0);
  free(rows);
  return rc;
}
