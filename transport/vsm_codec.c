/* vsm_codec: the run's messages to and from the program's own types; see vsm_codec.h. */
#include "vsm_codec.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_status.h"

/* --- a node's model on the wire (Config's and NetNode's fields) ------------------------------ */

static void law_to_wire(const vsm_node_params *p, vsm_LawParams *w) {
  w->type = (uint8_t)p->law;
  w->mp = p->mp;
  w->tau_f = p->tau_f;
  w->eta = p->eta;
  w->v_set = p->v_set;
  w->R = p->R;
  w->T_g = p->T_g;
}

static uint8_t ctrl_to_wire(const vsm_node_params *p) { return p->ctrl == VSM_CTRL_PI_WASHOUT ? 1 : 0; }

static vsm_node_params params_from_wire(double M, double D, double Kp, double Ki, double tau,
                                        uint8_t controller, const vsm_LawParams *w) {
  return (vsm_node_params){.M = M, .D = D, .Kp = Kp, .Ki = Ki, .tau = tau,
                           .ctrl = controller == 1 ? VSM_CTRL_PI_WASHOUT : VSM_CTRL_NONE,
                           .law = w->type < VSM_N_LAWS ? (vsm_law_id)w->type : VSM_LAW_VSM,
                           .mp = w->mp, .tau_f = w->tau_f, .eta = w->eta, .v_set = w->v_set,
                           .R = w->R, .T_g = w->T_g};
}

/* --- Config ---------------------------------------------------------------------------------- */

int vsm_codec_config_encode(const vsm_plan *p, size_t i, uint32_t node, uint64_t nonce,
                            uint32_t run, double step_timeout, double realtime, vsm_Config *cfg) {
  memset(cfg, 0, sizeof *cfg);
  cfg->node = node;
  cfg->nonce = nonce;
  cfg->run = run;
  cfg->reason = (char *)"";
  const vsm_scenario *s = p->s;
  /* one round: the Network lists the neighbours (vsm_codec.h) */
  const size_t k = p->exchange == VSM_EXCHANGE_ONE_ROUND ? 0 : p->nb_off[i + 1] - p->nb_off[i];
  vsm_Neighbor *nbs = calloc(k ? k : 1, sizeof *nbs);
  if (!nbs)
    return VSM_ENOMEM;
  for (size_t e = 0; e < k; e++) {
    const size_t edge = p->nb_off[i] + e;
    nbs[e].id = s->nodes[p->nb_idx[edge]].id;
    nbs[e].K = p->nb_K[edge];
    nbs[e].theta0 = p->theta0[p->nb_idx[edge]];
    nbs[e].delay = p->nb_delay[edge];
    nbs[e].phi = p->nb_phi[edge];
  }
  cfg->jitter = s->delay.jitter;
  cfg->loss = s->delay.loss;
  cfg->seed = s->delay.seed;
  cfg->ref_delay = p->ref_delay;
  cfg->exchange = (uint8_t)p->exchange;
  cfg->relay = p->relay ? 1 : 0;
  cfg->realtime = realtime;
  cfg->n_nodes = (uint32_t)p->n;
  cfg->dt = s->dt;
  cfg->steps = s->steps;
  cfg->controller = ctrl_to_wire(&p->params[i]);
  law_to_wire(&p->params[i], &cfg->law);
  cfg->M = p->params[i].M;
  cfg->D = p->params[i].D;
  cfg->P0 = p->P0[i];
  cfg->Kp = p->params[i].Kp;
  cfg->Ki = p->params[i].Ki;
  cfg->tau = p->params[i].tau;
  cfg->theta0 = p->theta0[i];
  cfg->neighbors._buffer = nbs;
  cfg->neighbors._length = cfg->neighbors._maximum = (uint32_t)k;
  cfg->step_timeout = step_timeout;
  return VSM_OK;
}

int vsm_codec_config_relay(const vsm_plan *p, uint64_t nonce, uint32_t run, double step_timeout,
                           vsm_Config *cfg) {
  memset(cfg, 0, sizeof *cfg);
  cfg->node = 0;
  cfg->nonce = nonce;
  cfg->run = run;
  cfg->reason = (char *)"";
  vsm_Neighbor *nbs = calloc(p->n ? p->n : 1, sizeof *nbs);
  if (!nbs)
    return VSM_ENOMEM;
  for (size_t i = 0; i < p->n; i++)
    nbs[i].id = p->s->nodes[i].id;
  cfg->exchange = (uint8_t)p->exchange;
  cfg->relay = p->relay ? 1 : 0; /* the coordinator adds 2 when the relay bridges the run */
  cfg->n_nodes = (uint32_t)p->n;
  cfg->dt = p->s->dt;
  cfg->steps = p->s->steps;
  cfg->ref_delay = p->ref_delay;
  cfg->neighbors._buffer = nbs;
  cfg->neighbors._length = cfg->neighbors._maximum = (uint32_t)p->n;
  cfg->step_timeout = step_timeout;
  return VSM_OK;
}

void vsm_codec_config_reject(uint32_t node, uint64_t nonce, uint32_t run, const char *reason,
                             vsm_Config *cfg) {
  memset(cfg, 0, sizeof *cfg);
  cfg->node = node;
  cfg->nonce = nonce;
  cfg->run = run;
  cfg->status = 1;
  cfg->reason = (char *)reason;
}

void vsm_codec_config_release(vsm_Config *cfg) {
  free(cfg->neighbors._buffer);
  cfg->neighbors._buffer = NULL;
  cfg->neighbors._length = cfg->neighbors._maximum = 0;
}

int vsm_codec_config_decode(const vsm_Config *in, vsm_node_config *c) {
  memset(c, 0, sizeof *c);
  c->node = in->node;
  c->run = in->run;
  c->nonce = in->nonce;
  if (in->status != 0) {
    c->rejected = 1;
    snprintf(c->reason, sizeof c->reason, "%s", in->reason ? in->reason : "(no reason given)");
    return VSM_OK;
  }
  if (in->exchange >= VSM_N_EXCHANGES)
    return VSM_EINVAL;
  c->n_nodes = in->n_nodes;
  c->dt = in->dt;
  c->steps = in->steps;
  c->step_timeout = in->step_timeout;
  c->realtime = in->realtime;
  c->p = params_from_wire(in->M, in->D, in->Kp, in->Ki, in->tau, in->controller, &in->law);
  c->P0 = in->P0;
  c->theta0 = in->theta0;
  c->jitter = in->jitter;
  c->loss = in->loss;
  c->seed = in->seed;
  c->ref_delay = (long)in->ref_delay;
  c->exchange = (vsm_exchange)in->exchange;
  c->relay = (in->relay & 1) != 0;
  c->bridge = (in->relay & 2) != 0;
  c->k = in->neighbors._length;
  c->nb = calloc(c->k ? c->k : 1, sizeof *c->nb);
  if (!c->nb)
    return VSM_ENOMEM;
  for (size_t j = 0; j < c->k; j++) {
    const vsm_Neighbor *nb = &in->neighbors._buffer[j];
    c->nb[j] = (vsm_wire_neighbor){nb->id, nb->K, nb->theta0, (long)nb->delay, nb->phi};
  }
  return VSM_OK;
}

void vsm_codec_node_config_free(vsm_node_config *c) {
  free(c->nb);
  c->nb = NULL;
  c->k = 0;
}

/* --- Network --------------------------------------------------------------------------------- */

size_t vsm_codec_network_index(const vsm_wire_network *n, uint32_t id) {
  size_t i = 0;
  while (i < n->n && n->id[i] != id)
    i++;
  return i;
}

int vsm_codec_network_neighbors(const vsm_wire_network *n, size_t self, vsm_wire_neighbor **nb,
                                size_t *k) {
  *nb = NULL;
  *k = 0;
  if (self >= n->n)
    return VSM_EINVAL;
  const size_t deg = n->off[self + 1] - n->off[self];
  vsm_wire_neighbor *out = calloc(deg ? deg : 1, sizeof *out);
  if (!out)
    return VSM_ENOMEM;
  for (size_t e = 0; e < deg; e++) {
    const size_t edge = n->off[self] + e;
    out[e] = (vsm_wire_neighbor){n->id[n->idx[edge]], n->K[edge], NAN, 0, n->phi[edge]};
  }
  *nb = out;
  *k = deg;
  return VSM_OK;
}

int vsm_codec_network_encode(const vsm_plan *p, const uint32_t *ids, uint32_t run, vsm_Network *net) {
  const size_t n = p->n, m = p->nb_off[n];
  memset(net, 0, sizeof *net);
  net->run = run;
  vsm_NetNode *nodes = calloc(n, sizeof *nodes);
  uint32_t *off = calloc(n + 1, sizeof *off), *idx = calloc(m + 1, sizeof *idx);
  double *K = calloc(m + 1, sizeof *K), *phi = calloc(m + 1, sizeof *phi);
  if (!nodes || !off || !idx || !K || !phi) {
    free(nodes);
    free(off);
    free(idx);
    free(K);
    free(phi);
    return VSM_ENOMEM;
  }
  for (size_t i = 0; i < n; i++) {
    nodes[i].id = ids[i];
    nodes[i].M = p->params[i].M;
    nodes[i].D = p->params[i].D;
    nodes[i].Kp = p->params[i].Kp;
    nodes[i].Ki = p->params[i].Ki;
    nodes[i].tau = p->params[i].tau;
    nodes[i].controller = ctrl_to_wire(&p->params[i]);
    law_to_wire(&p->params[i], &nodes[i].law);
  }
  for (size_t i = 0; i <= n; i++)
    off[i] = (uint32_t)p->nb_off[i];
  for (size_t e = 0; e < m; e++) {
    idx[e] = (uint32_t)p->nb_idx[e];
    K[e] = p->nb_K[e];
    phi[e] = p->nb_phi ? p->nb_phi[e] : 0.0;
  }
  net->nodes._buffer = nodes;
  net->nodes._length = net->nodes._maximum = (uint32_t)n;
  net->nb_off._buffer = off;
  net->nb_off._length = net->nb_off._maximum = (uint32_t)(n + 1);
  net->nb_idx._buffer = idx;
  net->nb_idx._length = net->nb_idx._maximum = (uint32_t)m;
  net->nb_K._buffer = K;
  net->nb_K._length = net->nb_K._maximum = (uint32_t)m;
  net->nb_phi._buffer = phi;
  net->nb_phi._length = net->nb_phi._maximum = (uint32_t)m;
  return VSM_OK;
}

void vsm_codec_network_release(vsm_Network *net) {
  free(net->nodes._buffer);
  free(net->nb_off._buffer);
  free(net->nb_idx._buffer);
  free(net->nb_K._buffer);
  free(net->nb_phi._buffer);
  memset(net, 0, sizeof *net);
}

void vsm_codec_network_free(vsm_wire_network *d) {
  free(d->id);
  free(d->p);
  free(d->off);
  free(d->idx);
  free(d->K);
  free(d->phi);
  memset(d, 0, sizeof *d);
}

int vsm_codec_network_decode(const vsm_Network *s, vsm_wire_network *d) {
  memset(d, 0, sizeof *d);
  d->run = s->run;
  d->n = s->nodes._length;
  d->m = s->nb_idx._length;
  if (s->nb_off._length != d->n + 1 || s->nb_K._length != d->m || s->nb_phi._length != d->m)
    return VSM_EINVAL;
  d->id = malloc((d->n + 1) * sizeof *d->id);
  d->p = malloc((d->n + 1) * sizeof *d->p);
  d->off = malloc((d->n + 1) * sizeof *d->off);
  d->idx = malloc((d->m + 1) * sizeof *d->idx);
  d->K = malloc((d->m + 1) * sizeof *d->K);
  d->phi = malloc((d->m + 1) * sizeof *d->phi);
  if (!d->id || !d->p || !d->off || !d->idx || !d->K || !d->phi) {
    vsm_codec_network_free(d);
    return VSM_ENOMEM;
  }
  for (size_t i = 0; i < d->n; i++) {
    const vsm_NetNode *nj = &s->nodes._buffer[i];
    d->id[i] = nj->id;
    d->p[i] = params_from_wire(nj->M, nj->D, nj->Kp, nj->Ki, nj->tau, nj->controller, &nj->law);
  }
  memcpy(d->off, s->nb_off._buffer, (d->n + 1) * sizeof *d->off);
  memcpy(d->idx, s->nb_idx._buffer, d->m * sizeof *d->idx);
  memcpy(d->K, s->nb_K._buffer, d->m * sizeof *d->K);
  memcpy(d->phi, s->nb_phi._buffer, d->m * sizeof *d->phi);
  for (size_t i = 0; i < d->n; i++)
    if (d->off[i] > d->off[i + 1] || d->off[i + 1] > d->m) {
      vsm_codec_network_free(d);
      return VSM_EINVAL;
    }
  for (size_t e = 0; e < d->m; e++)
    if (d->idx[e] >= d->n) {
      vsm_codec_network_free(d);
      return VSM_EINVAL;
    }
  return VSM_OK;
}

/* --- Tick ------------------------------------------------------------------------------------ */

void vsm_codec_tick_encode(uint32_t run, long long step, uint32_t count, int kind,
                           const char *reason, long long final_step, double *wref,
                           vsm_Event *ev, size_t n_ev, vsm_Tick *t) {
  memset(t, 0, sizeof *t);
  t->run = run;
  t->step = step;
  t->count = count;
  t->kind = (uint8_t)kind;
  t->reason = (char *)(reason ? reason : "");
  t->omega_ref._buffer = wref;
  t->omega_ref._length = t->omega_ref._maximum = 3 * count;
  t->events._buffer = ev;
  t->events._length = t->events._maximum = (uint32_t)n_ev;
  t->final_step = final_step;
}

int vsm_codec_tick_valid(const vsm_Tick *t) {
  return t->count > 0 && t->omega_ref._length == 3 * t->count;
}

const double *vsm_codec_tick_wref(const vsm_Tick *t, uint32_t k) { return &t->omega_ref._buffer[3 * k]; }

size_t vsm_codec_tick_n_events(const vsm_Tick *t) { return t->events._length; }

const vsm_Event *vsm_codec_tick_event(const vsm_Tick *t, size_t e) { return &t->events._buffer[e]; }

/* --- Report ---------------------------------------------------------------------------------- */

void vsm_codec_report_encode(uint32_t run, uint32_t node, long long first_step, vsm_Row *rows,
                             uint32_t n_rows, vsm_Report *out) {
  memset(out, 0, sizeof *out);
  out->run = run;
  out->node = node;
  out->step = first_step;
  out->rows._buffer = rows;
  out->rows._length = out->rows._maximum = n_rows;
}

uint32_t vsm_codec_report_n_rows(const vsm_Report *r) { return r->rows._length; }

int vsm_codec_report_row(const vsm_Report *r, uint32_t k, vsm_sample *y) {
  const vsm_Row *x = &r->rows._buffer[k];
  if (!(isfinite(x->theta) && isfinite(x->omega) && isfinite(x->z) && isfinite(x->u) &&
        isfinite(x->p_m)))
    return 0;
  y->theta = x->theta;
  y->omega = x->omega;
  y->z = x->z;
  y->u = x->u;
  y->p_m = x->p_m;
  return 1;
}

/* --- Join ------------------------------------------------------------------------------------ */

void vsm_codec_join_latencies(vsm_Latency *lat, uint32_t n, vsm_Join *j) {
  j->latencies._buffer = lat;
  j->latencies._length = j->latencies._maximum = n;
}

size_t vsm_codec_join_n_latencies(const vsm_Join *j) { return j->latencies._length; }

void vsm_codec_join_latency(const vsm_Join *j, size_t k, vsm_link_latency *l) {
  const vsm_Latency *x = &j->latencies._buffer[k];
  l->from = x->from;
  l->to = j->node;
  l->count = x->count;
  l->median = x->median;
  l->p99 = x->p99;
}

/* --- Bundle --------------------------------------------------------------------------------- */

void vsm_codec_bundle_states(uint32_t run, long long step, vsm_State *st, uint32_t n, vsm_Bundle *b) {
  memset(b, 0, sizeof *b);
  b->run = run;
  b->step = step;
  b->kind = 0;
  b->states._buffer = st;
  b->states._length = b->states._maximum = n;
}

void vsm_codec_bundle_angles(uint32_t run, long long step, vsm_NodeAngles *an, uint32_t n, vsm_Bundle *b) {
  memset(b, 0, sizeof *b);
  b->run = run;
  b->step = step;
  b->kind = 2;
  b->angles._buffer = an;
  b->angles._length = b->angles._maximum = n;
}

size_t vsm_codec_bundle_n_angles(const vsm_Bundle *b) { return b->angles._length; }

void vsm_codec_bundle_angle(const vsm_Bundle *b, size_t k, vsm_State *st, vsm_Stage *sg) {
  const vsm_NodeAngles *a = &b->angles._buffer[k];
  *st = (vsm_State){b->run, a->node, b->step, a->theta, a->omega, 0.0, 0.0, 0.0};
  *sg = (vsm_Stage){b->run, a->node, b->step, a->a3, a->a4, 0};
}

void vsm_codec_bundle_stages(uint32_t run, long long step, int part, vsm_Stage *sg, uint32_t n,
                             vsm_Bundle *b) {
  memset(b, 0, sizeof *b);
  b->run = run;
  b->step = step;
  b->kind = 1;
  b->part = (uint8_t)part;
  b->stages._buffer = sg;
  b->stages._length = b->stages._maximum = n;
}

size_t vsm_codec_bundle_n_states(const vsm_Bundle *b) { return b->states._length; }

const vsm_State *vsm_codec_bundle_state(const vsm_Bundle *b, size_t k) { return &b->states._buffer[k]; }

size_t vsm_codec_bundle_n_stages(const vsm_Bundle *b) { return b->stages._length; }

const vsm_Stage *vsm_codec_bundle_stage(const vsm_Bundle *b, size_t k) { return &b->stages._buffer[k]; }

/* --- Status and Reply ------------------------------------------------------------------------ */

void vsm_codec_status_rows(vsm_StatusRow *rows, uint32_t n, vsm_Status *st) {
  st->rows._buffer = rows;
  st->rows._length = st->rows._maximum = n;
}

size_t vsm_codec_status_n_rows(const vsm_Status *st) { return st->rows._length; }

const vsm_StatusRow *vsm_codec_status_row(const vsm_Status *st, size_t k) { return &st->rows._buffer[k]; }

void vsm_codec_reply_deltas(vsm_Event *ev, uint32_t n, vsm_Reply *r) {
  r->deltas._buffer = ev;
  r->deltas._length = r->deltas._maximum = n;
}

size_t vsm_codec_reply_n_deltas(const vsm_Reply *r) { return r->deltas._length; }

const vsm_Event *vsm_codec_reply_delta(const vsm_Reply *r, size_t k) { return &r->deltas._buffer[k]; }
