/* test_refstep: an omega_ref step must not cost the integrator its order. The paper's PI case
 * with omega_ref 0 -> 0.05 at T = 8 s (and a balanced power step at 3 s), integrated as the
 * reference solver does (vsm_plan_omega_ref per step, vsm_network), must converge with order 4:
 * the error of omega_1 at t = 10 s against a fine-step run shrinks ~16x per halving of dt. The
 * same with the reference delayed by 0.2 s. A value that changes at T belongs only to the
 * steps starting at or after T; the old rule (the last stage of the step ending at T already
 * saw the new value) is replayed here too and shows order 1 (ratio ~2), so the oracle can
 * tell the two apart. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "vsm_network.h"
#include "vsm_plan.h"
#include "vsm_scenario.h"
#include "vsm_status.h"
#include "vsm_test.h"

/* omega of node 1 at t_end = 10 s (and at T = 8 s in *at_T) */
static double run(double dt, double ref_delay, int old_rule, int ramp, double *at_T) {
  char txt[2048], err[512];
  const char *ref = ramp ? "{\"t\": 8, \"ramp_to\": 0.05, \"over\": 0.4}"
                         : "[{\"t\": 0, \"value\": 0}, {\"t\": 8, \"value\": 0.05}]";
  snprintf(txt, sizeof txt,
           "{\"name\": \"pi-ref-step\", \"dt\": %.17g, \"t_end\": 10, \"output_interval\": 0.04,"
           " \"controller\": \"pi_washout\", \"omega_ref\": %s,"
           " \"nodes\": [{\"id\": 1, \"M\": 2.0, \"D\": 3.0, \"P\": 0.6, \"Kp\": 8.0, \"Ki\": 4.0,"
           " \"tau\": 1.0}, {\"id\": 2, \"M\": 3.0, \"D\": 3.0, \"P\": -0.3, \"Kp\": 4.0, \"Ki\": 2.0,"
           " \"tau\": 1.0}, {\"id\": 3, \"M\": 2.5, \"D\": 3.0, \"P\": -0.3, \"Kp\": 3.0, \"Ki\": 1.0,"
           " \"tau\": 1.0}], \"coupling\": {\"all_to_all\": 8.0},"
           " \"delay\": {\"reference\": %.17g},"
           " \"disturbances\": [{\"t\": 3.0, \"node\": 1, \"dP\": 2.0}]}",
           dt, ref, ref_delay);
  vsm_scenario s;
  vsm_plan pl;
  if (vsm_scenario_parse(txt, strlen(txt), "refstep", &s, err, sizeof err) != VSM_OK) {
    fprintf(stderr, "%s\n", err);
    return NAN;
  }
  if (vsm_plan_build(&s, &pl, err, sizeof err) != VSM_OK) {
    fprintf(stderr, "%s\n", err);
    vsm_scenario_free(&s);
    return NAN;
  }
  vsm_node_state y0[3];
  for (int i = 0; i < 3; i++)
    y0[i] = (vsm_node_state){pl.theta0[i], 0.0, 0.0, 0.0};
  vsm_network net;
  vsm_network_init(&net, 3, dt, pl.params, pl.nb_off, pl.nb_idx, pl.nb_K, y0, pl.P0);
  size_t k = 0;
  const long T = lround(8.0 / dt);
  for (long step = 0; step < s.steps; step++) {
    for (; k < pl.n_ev && pl.ev[k].step == step; k++)
      net.P[pl.ev[k].node] += pl.ev[k].dP;
    double w[3];
    const long rs = vsm_plan_ref_source(&pl, step);
    if (rs >= 0) {
      vsm_plan_omega_ref(&pl, rs, w);
      if (old_rule && rs + 1 == T)
        w[2] = 0.05; /* the defect: the step ending at T saw the new value at its end */
    } else {
      vsm_plan_omega_ref(&pl, 0, w);
      w[1] = w[2] = w[0];
    }
    if (step == T && at_T)
      *at_T = net.y[0].omega;
    vsm_network_step(&net, w);
  }
  const double out = net.y[0].omega;
  vsm_network_free(&net);
  vsm_plan_free(&pl);
  vsm_scenario_free(&s);
  return out;
}

static void order(const char *what, double ref_delay, int old_rule, int ramp, double lo,
                  double hi) {
  const double hs[4] = {0.04, 0.02, 0.01, 0.005};
  const double exact = run(0.000625, ref_delay, old_rule, ramp, NULL);
  double e[4];
  for (int k = 0; k < 4; k++)
    e[k] = fabs(run(hs[k], ref_delay, old_rule, ramp, NULL) - exact);
  printf("%s: errors", what);
  for (int k = 0; k < 4; k++)
    printf(" %.3e", e[k]);
  printf("; ratios %.2f %.2f %.2f\n", e[0] / e[1], e[1] / e[2], e[2] / e[3]);
  for (int k = 1; k < 3; k++)
    CHECK(e[k] / e[k + 1] >= lo && e[k] / e[k + 1] <= hi,
          "%s: error ratio %.2f at dt %g -> %g (expected %g..%g)", what, e[k] / e[k + 1], hs[k],
          hs[k + 1], lo, hi);
}

int main(void) {
  order("reference step", 0.0, 0, 0, 12.0, 20.0);
  order("delayed reference step (0.2 s)", 0.2, 0, 0, 12.0, 20.0);
  order("reference ramp", 0.0, 0, 1, 12.0, 20.0);
  /* the old rule: first order, so the check above can fail */
  order("old rule (new value at the end of the step ending at T)", 0.0, 1, 0, 1.5, 2.5);

  /* the size of the defect at dt = 1 ms (issue: 3.3e-5 rad/s at T) and what is left */
  double wT_exact = 0, wT = 0, wT_old = 0;
  run(0.000125, 0.0, 0, 0, &wT_exact);
  run(0.001, 0.0, 0, 0, &wT);
  run(0.001, 0.0, 1, 0, &wT_old);
  printf("omega_1 at T = 8 s, dt = 1 ms: error %.3e (old rule %.3e)\n", fabs(wT - wT_exact),
         fabs(wT_old - wT_exact));
  CHECK(fabs(wT - wT_exact) < 1e-10, "error at T with the fix: %g", fabs(wT - wT_exact));
  CHECK(fabs(wT_old - wT_exact) > 1e-5, "the old rule's error at T is visible: %g",
        fabs(wT_old - wT_exact));
  return vsm_test_done();
}
