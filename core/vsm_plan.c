/* vsm_plan: derived run data shared by the coordinator and the reference; see vsm_plan.h. */
#include "vsm_plan.h"

#include "vsm_law.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_network.h"
#include "vsm_status.h"

#define EQ_TOL 1e-12

/* The schedule at half-step q (t = q dt / 2): steps compare as integers, ramps interpolate.
 * left: the left limit at q, i.e. a step item at exactly q does not count yet. A step's value
 * belongs to the RK4 steps that start at or after its time; the last stage of the step that
 * ends there must see the value before it, or the integrator samples a discontinuous
 * right-hand side inside a step and drops to first order. Ramps are continuous, so their
 * left limit is their value (v (1 - 0) + r 0 = v). */
static double ref_at(const vsm_scenario *s, long q, int left) {
  double v = s->omega_ref;
  for (size_t k = 0; k < s->n_ref; k++) {
    const vsm_scn_ref_point *r = &s->ref[k];
    const long q0 = 2 * r->step;
    if (q < q0 || (left && q == q0))
      break;
    if (!r->ramp) {
      v = r->value;
    } else {
      const double tau = (double)(q - q0) * 0.5 * s->dt;
      const double f = tau / r->over; /* a convex combination cannot overflow */
      v = tau >= r->over ? r->value : v * (1.0 - f) + r->value * f;
    }
  }
  return v;
}

void vsm_plan_omega_ref(const vsm_plan *plan, long step, double out[3]) {
  for (int k = 0; k < 3; k++)
    out[k] = ref_at(plan->s, 2 * step + k, k == 2);
  /* a run-time change holds from its step on (all stage times of that step and later; the
   * step before ends on the left limit, the schedule's value) */
  for (size_t o = plan->n_ovr; o-- > 0;)
    if (plan->ovr[o].step <= step) {
      out[0] = out[1] = out[2] = plan->ovr[o].value;
      break;
    }
}

int vsm_plan_add_disturbance(vsm_plan *plan, long step, size_t k, double dP, int balanced,
                             double *delta_out) {
  const size_t n = plan->n;
  double *delta = delta_out ? delta_out : malloc(n * sizeof *delta);
  if (!delta)
    return VSM_ENOMEM;
  vsm_disturbance_delta(n, k, dP, balanced, delta);
  if (plan->n_ev + n > plan->cap_ev) {
    size_t nc = plan->cap_ev ? plan->cap_ev : 16;
    while (nc < plan->n_ev + n)
      nc *= 2;
    vsm_plan_event *q = realloc(plan->ev, nc * sizeof *q);
    if (!q) {
      if (!delta_out)
        free(delta);
      return VSM_ENOMEM;
    }
    plan->ev = q;
    plan->cap_ev = nc;
  }
  /* insert after every event at or before `step` (events stay sorted, insertion order kept) */
  size_t at = plan->n_ev;
  while (at > 0 && plan->ev[at - 1].step > step)
    at--;
  size_t add = 0;
  for (size_t i = 0; i < n; i++)
    add += delta[i] != 0.0;
  memmove(&plan->ev[at + add], &plan->ev[at], (plan->n_ev - at) * sizeof *plan->ev);
  for (size_t i = 0, w = at; i < n; i++) {
    if (delta[i] == 0.0)
      continue;
    plan->ev[w].step = step;
    plan->ev[w].node = i;
    plan->ev[w].dP = delta[i];
    plan->ev[w].src = plan->n_dist;
    w++;
  }
  plan->n_ev += add;
  if (plan->n_dist == 0 || (double)step * plan->s->dt < plan->t_first)
    plan->t_first = (double)step * plan->s->dt;
  plan->n_dist++;
  if (!delta_out)
    free(delta);
  return VSM_OK;
}

void vsm_plan_clear_disturbances(vsm_plan *plan) {
  plan->n_ev = 0;
  plan->n_dist = 0;
  plan->t_first = 0.0;
}

int vsm_plan_add_ref_override(vsm_plan *plan, long step, double value) {
  if (plan->n_ovr == plan->cap_ovr) {
    size_t nc = plan->cap_ovr ? 2 * plan->cap_ovr : 8;
    void *q = realloc(plan->ovr, nc * sizeof *plan->ovr);
    if (!q)
      return VSM_ENOMEM;
    plan->ovr = q;
    plan->cap_ovr = nc;
  }
  size_t at = plan->n_ovr;
  while (at > 0 && plan->ovr[at - 1].step > step)
    at--;
  memmove(&plan->ovr[at + 1], &plan->ovr[at], (plan->n_ovr - at) * sizeof *plan->ovr);
  plan->ovr[at].step = step;
  plan->ovr[at].value = value;
  plan->n_ovr++;
  return VSM_OK;
}

void vsm_plan_trim(vsm_plan *plan, long last_step) {
  size_t w = 0;
  for (size_t e = 0; e < plan->n_ev; e++)
    if (plan->ev[e].step <= last_step)
      plan->ev[w++] = plan->ev[e];
  plan->n_ev = w;
}

/* The reference at the run's last step (the steady state the run heads for). */
static double final_ref(const vsm_plan *plan) {
  double w[3];
  vsm_plan_omega_ref(plan, plan->s->steps > 0 ? plan->s->steps : 0, w);
  return w[0];
}

void vsm_plan_update_final_eq(vsm_plan *plan) {
  double *Pf = malloc(plan->n * sizeof *Pf);
  if (!Pf) {
    plan->have_final_eq = false;
    return;
  }
  memcpy(Pf, plan->P0, plan->n * sizeof *Pf);
  for (size_t e = 0; e < plan->n_ev; e++)
    Pf[plan->ev[e].node] += plan->ev[e].dP;
  vsm_equilibrium_info info;
  plan->have_final_eq =
      vsm_plan_equilibrium(plan, Pf, final_ref(plan), plan->theta_final_eq, &plan->Omega_final,
                           &info) == VSM_OK;
  if (!plan->have_final_eq)
    plan->Omega_final = NAN;
  free(Pf);
}

long vsm_plan_ref_source(const vsm_plan *plan, long step) {
  return vsm_exchange_ref_source(step, plan->ref_delay);
}

void vsm_plan_links(const vsm_plan *plan, vsm_link *out) {
  const vsm_scenario *s = plan->s;
  for (size_t i = 0; i < plan->n; i++)
    for (size_t e = plan->nb_off[i]; e < plan->nb_off[i + 1]; e++)
      vsm_link_init(&out[e], s->delay.seed, s->nodes[plan->nb_idx[e]].id, s->nodes[i].id,
                    plan->nb_delay[e], s->delay.jitter, s->dt, s->delay.loss);
}

int vsm_plan_equilibrium(const vsm_plan *plan, const double *P, double omega_ref,
                         double *theta, double *Omega, vsm_equilibrium_info *info) {
  const vsm_scenario *s = plan->s;
  double *D = malloc(s->n * sizeof *D), *Pe = malloc(s->n * sizeof *Pe), Om = 0.0;
  if (!D || !Pe) {
    free(D);
    free(Pe);
    return VSM_ENOMEM;
  }
  for (size_t i = 0; i < s->n; i++) {
    double gamma;
    vsm_law_steady(&plan->params[i], &D[i], &gamma);
    Pe[i] = gamma != 0.0 ? P[i] + gamma * omega_ref : P[i];
  }
  int rc = vsm_equilibrium_solve_sync(s->n, plan->coi_w, D, Pe, s->K, s->lossy ? s->phi : NULL,
                                      EQ_TOL, theta, &Om, info);
  if (Omega)
    *Omega = Om;
  free(D);
  free(Pe);
  return rc;
}

static void describe_nosync(const vsm_plan *plan, const vsm_equilibrium_info *info,
                            const char *what, char *err, size_t errlen) {
  const vsm_scenario *s = plan->s;
  if (info->node >= 0) {
    size_t i = (size_t)info->node;
    double cap = 0.0;
    for (size_t j = 0; j < s->n; j++)
      cap += s->K[i * s->n + j];
    snprintf(err, errlen,
             "%s: no synchronous equilibrium for the %s: node %u has |P| = %g but its couplings "
             "total only %g",
             s->path, what, s->nodes[i].id, fabs(plan->P0[i]), cap);
  } else {
    snprintf(err, errlen,
             "%s: no synchronous equilibrium for the %s (Newton stopped at residual %.3g after %d "
             "iterations%s): the powers are too large for the coupling",
             s->path, what, info->residual, info->iterations,
             isnan(info->lambda2) ? "" : ", or only an unstable equilibrium exists");
  }
}

/* A disconnected coupling graph is refused, naming its islands: the islands' angles are not
 * tied together, so there is no common synchronous state (and no COI gauge) to start from. */
static int check_islands(const vsm_plan *plan, char *err, size_t errlen) {
  const vsm_scenario *s = plan->s;
  const size_t n = plan->n;
  size_t *island = malloc(n * sizeof *island), *queue = malloc(n * sizeof *queue);
  if (!island || !queue) {
    free(island);
    free(queue);
    snprintf(err, errlen, "%s: out of memory", s->path);
    return VSM_ENOMEM;
  }
  for (size_t i = 0; i < n; i++)
    island[i] = (size_t)-1;
  size_t count = 0;
  for (size_t root = 0; root < n; root++) { /* breadth-first labelling */
    if (island[root] != (size_t)-1)
      continue;
    size_t head = 0, tail = 0;
    island[root] = count;
    queue[tail++] = root;
    while (head < tail) {
      const size_t i = queue[head++];
      for (size_t e = plan->nb_off[i]; e < plan->nb_off[i + 1]; e++)
        if (island[plan->nb_idx[e]] == (size_t)-1) {
          island[plan->nb_idx[e]] = count;
          queue[tail++] = plan->nb_idx[e];
        }
    }
    count++;
  }
  int rc = VSM_OK;
  if (count > 1) {
    char list[512];
    size_t used = 0;
    for (size_t k = 0; k < count && k < 4 && used + 40 < sizeof list; k++) {
      used += (size_t)snprintf(list + used, sizeof list - used, "%s{", k ? ", " : "");
      size_t shown = 0;
      for (size_t i = 0; i < n && used + 40 < sizeof list; i++) {
        if (island[i] != k)
          continue;
        if (shown++ == 8) {
          used += (size_t)snprintf(list + used, sizeof list - used, ", ...");
          break;
        }
        used += (size_t)snprintf(list + used, sizeof list - used, "%s%u", shown > 1 ? ", " : "",
                                 s->nodes[i].id);
      }
      used += (size_t)snprintf(list + used, sizeof list - used, "}");
    }
    snprintf(err, errlen,
             "%s: coupling: the network has %zu islands (nodes %s%s): every node must be coupled "
             "to every other through some path",
             s->path, count, list, count > 4 ? ", ..." : "");
    rc = VSM_ENOSYNC; /* no synchronous state ties the islands together */
  }
  free(island);
  free(queue);
  return rc;
}

int vsm_plan_build(const vsm_scenario *s, vsm_plan *plan, char *err, size_t errlen) {
  memset(plan, 0, sizeof *plan);
  plan->s = s;
  const size_t n = s->n;
  plan->n = n;
  size_t ne = 0;
  for (size_t i = 0; i < n * n; i++)
    ne += s->K[i] != 0.0;
  plan->params = calloc(n, sizeof *plan->params);
  plan->nb_off = calloc(n + 1, sizeof *plan->nb_off);
  plan->nb_idx = calloc(ne + 1, sizeof *plan->nb_idx);
  plan->nb_K = calloc(ne + 1, sizeof *plan->nb_K);
  plan->nb_phi = calloc(ne + 1, sizeof *plan->nb_phi);
  plan->nb_delay = calloc(ne + 1, sizeof *plan->nb_delay);
  plan->theta0 = calloc(n, sizeof *plan->theta0);
  plan->coi_w = calloc(n, sizeof *plan->coi_w);
  plan->P0 = calloc(n, sizeof *plan->P0);
  plan->theta_final_eq = calloc(n, sizeof *plan->theta_final_eq);
  double *delta = calloc(n, sizeof *delta), *Pf = calloc(n, sizeof *Pf);
  int rc = VSM_ENOMEM;
  if (!plan->params || !plan->nb_off || !plan->nb_idx || !plan->nb_K || !plan->nb_phi ||
      !plan->nb_delay || !plan->theta0 || !plan->coi_w ||
      !plan->P0 || !plan->theta_final_eq || !delta || !Pf) {
    snprintf(err, errlen, "%s: out of memory", s->path);
    goto fail;
  }
  size_t e = 0;
  for (size_t i = 0; i < n; i++) {
    vsm_scenario_node_params(s, i, &plan->params[i]);
    plan->P0[i] = s->nodes[i].P;
    plan->nb_off[i] = e;
    for (size_t j = 0; j < n; j++)
      if (s->K[i * n + j] != 0.0) {
        plan->nb_idx[e] = j;
        plan->nb_K[e] = s->K[i * n + j];
        plan->nb_phi[e] = s->phi ? s->phi[i * n + j] : 0.0;
        plan->nb_delay[e] = vsm_scenario_link_delay_steps(s, j, i);
        if (plan->nb_delay[e] > 0)
          plan->has_delay = true;
        e++;
      }
  }
  plan->nb_off[n] = e;
  double wsum = 0.0;
  for (size_t i = 0; i < n; i++)
    wsum += plan->coi_w[i] = vsm_law_inertia(&plan->params[i]);
  for (size_t i = 0; i < n && !(wsum > 0.0); i++)
    plan->coi_w[i] = 1.0; /* no inertia anywhere (dvoc, algebraic droop): the plain mean */
  plan->ref_delay = s->delay.reference_steps;
  if (s->delay.jitter > 0.0 || s->delay.loss > 0.0)
    plan->has_delay = true;

  const char *ex = getenv("VSM_EXCHANGE");
  plan->exchange = vsm_exchange_choose(s->zoh, vsm_plan_algebraic(plan), plan->has_delay,
                                       ex && !strcmp(ex, "two-round"));
  unsigned char *mark = malloc(n + 1);
  if (!mark) {
    rc = VSM_ENOMEM;
    goto fail;
  }
  plan->relay = vsm_route_relay(s->route, plan->exchange, n, plan->nb_off, plan->nb_idx, mark,
                                plan->relay_why, sizeof plan->relay_why) != 0;
  free(mark);

  rc = check_islands(plan, err, errlen);
  if (rc != VSM_OK)
    goto fail;
  /* the nodes start at rest (omega = z = 0), before the reference acts: the balance of the
   * base powers alone */
  rc = vsm_plan_equilibrium(plan, plan->P0, 0.0, plan->theta0, &plan->Omega0, &plan->eq0);
  if (rc != VSM_OK) {
    describe_nosync(plan, &plan->eq0, "base powers (initial angles)", err, errlen);
    goto fail;
  }
  if (!s->allow_imbalance && !(fabs(plan->Omega0) <= VSM_PLAN_OMEGA_TOL)) {
    double sumP = 0.0;
    for (size_t i = 0; i < n; i++)
      sumP += plan->P0[i];
    snprintf(err, errlen,
             "%s: the base powers are not balanced: their synchronous frequency is Omega = %.6g "
             "rad/s, beyond +-%g rad/s (sum of nodes[].P = %.6g); set \"allow_imbalance\": "
             "true to allow it",
             s->path, plan->Omega0, VSM_PLAN_OMEGA_TOL, sumP);
    rc = VSM_EINVAL;
    goto fail;
  }

  for (size_t d = 0; d < s->n_dist; d++) {
    const vsm_scn_disturbance *ds = &s->dist[d];
    if ((rc = vsm_plan_add_disturbance(plan, ds->step, ds->node, ds->dP, ds->balanced, delta)) !=
        VSM_OK) {
      snprintf(err, errlen, "%s: out of memory", s->path);
      goto fail;
    }
  }
  vsm_plan_update_final_eq(plan);
  free(delta);
  free(Pf);
  return VSM_OK;
fail:
  free(delta);
  free(Pf);
  vsm_plan_free(plan);
  return rc;
}

void vsm_plan_free(vsm_plan *plan) {
  free(plan->params);
  free(plan->nb_off);
  free(plan->nb_idx);
  free(plan->nb_K);
  free(plan->nb_phi);
  free(plan->nb_delay);
  free(plan->theta0);
  free(plan->coi_w);
  free(plan->P0);
  free(plan->theta_final_eq);
  free(plan->ev);
  free(plan->ovr);
  memset(plan, 0, sizeof *plan);
}

int vsm_plan_algebraic(const vsm_plan *plan) {
  for (size_t i = 0; i < plan->n; i++)
    if (vsm_law_is_algebraic(&plan->params[i]))
      return 1;
  return 0;
}

