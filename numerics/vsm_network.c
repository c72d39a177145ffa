/* vsm_network: central RK4 over the whole network using the per-node rounds; see the header. */
#include "vsm_network.h"

#include <stdlib.h>
#include <string.h>

#include "vsm_status.h"

size_t vsm_csr_row(const size_t *off, size_t n, size_t k) {
  size_t lo = 0, hi = n; /* off[lo] <= k < off[hi] */
  while (hi - lo > 1) {
    const size_t mid = lo + (hi - lo) / 2;
    if (off[mid] <= k)
      lo = mid;
    else
      hi = mid;
  }
  return lo;
}

int vsm_network_init(vsm_network *net, size_t n, double h, const vsm_node_params *p,
                     const size_t *nb_off, const size_t *nb_idx, const double *nb_K,
                     const vsm_node_state *y0, const double *P0) {
  memset(net, 0, sizeof *net);
  if (n == 0 || !(h > 0.0))
    return VSM_EINVAL;
  size_t maxdeg = 1;
  for (size_t i = 0; i < n; i++)
    if (nb_off[i + 1] - nb_off[i] > maxdeg)
      maxdeg = nb_off[i + 1] - nb_off[i];
  net->n = n;
  net->h = h;
  net->p = p;
  net->nb_off = nb_off;
  net->nb_idx = nb_idx;
  net->nb_K = nb_K;
  net->y = malloc(n * sizeof *net->y);
  net->P = malloc(n * sizeof *net->P);
  net->ang = malloc(n * sizeof *net->ang);
  net->w = malloc(n * sizeof *net->w);
  net->nbuf = malloc(maxdeg * sizeof *net->nbuf);
  if (!net->y || !net->P || !net->ang || !net->w || !net->nbuf) {
    vsm_network_free(net);
    return VSM_ENOMEM;
  }
  memcpy(net->y, y0, n * sizeof *net->y);
  memcpy(net->P, P0, n * sizeof *net->P);
  net->theta0 = malloc(n * sizeof *net->theta0);
  if (!net->theta0) {
    vsm_network_free(net);
    return VSM_ENOMEM;
  }
  for (size_t i = 0; i < n; i++)
    net->theta0[i] = y0[i].theta;
  return VSM_OK;
}

int vsm_network_set_links(vsm_network *net, const vsm_link *links) {
  const size_t ne = net->nb_off[net->n];
  long dmax = 0;
  for (size_t e = 0; e < ne; e++)
    if (links[e].dmax > dmax)
      dmax = links[e].dmax;
  long R = 2;
  while (R < dmax + 2)
    R *= 2;
  net->links = malloc((ne ? ne : 1) * sizeof *net->links);
  net->src = malloc((ne ? ne : 1) * sizeof *net->src);
  net->hist = malloc(net->n * (size_t)R * 4 * sizeof *net->hist);
  net->held_step = malloc((ne ? ne : 1) * sizeof *net->held_step);
  net->held = malloc((ne ? ne : 1) * 4 * sizeof *net->held);
  if (!net->links || !net->src || !net->hist || !net->held_step || !net->held)
    return VSM_ENOMEM;
  for (size_t e = 0; e < ne; e++)
    net->held_step[e] = -2;
  memcpy(net->links, links, ne * sizeof *links);
  net->R = R;
  return VSM_OK;
}

/* Stage-s angle of the neighbour on edge e, as the receiver sees it this step. */
static double edge_angle(const vsm_network *net, size_t e, int s) {
  const size_t j = net->nb_idx[e];
  if (net->zoh)
    s = 0;
  const long m = net->links ? net->src[e] : net->step;
  if (m == net->step)
    return net->ang[j].a[s];
  if (m < 0)
    return net->theta0[j];
  return net->held[e * 4 + (size_t)s];
}

/* When a link selects an older sample than last step's, copy it out of the ring while it is
 * certainly there (a new selection is never older than dmax); it may be held for longer. */
static void hold_samples(vsm_network *net) {
  for (size_t e = 0; e < net->nb_off[net->n]; e++) {
    const long m = net->src[e];
    if (m < 0 || m == net->step || m == net->held_step[e])
      continue;
    const size_t j = net->nb_idx[e];
    memcpy(&net->held[e * 4], &net->hist[((size_t)j * (size_t)net->R + (size_t)(m & (net->R - 1))) * 4],
           4 * sizeof(double));
    net->held_step[e] = m;
  }
}

/* Coupling sum of node i at stage s from the stage angles of its neighbours. */
static double stage_sum(vsm_network *net, size_t i, int s, double theta_i) {
  size_t k = 0;
  for (size_t e = net->nb_off[i]; e < net->nb_off[i + 1]; e++)
    net->nbuf[k++] = edge_angle(net, e, s);
  return vsm_coupling_sum_phi(theta_i, k, net->nb_K + net->nb_off[i],
                              net->nb_phi ? net->nb_phi + net->nb_off[i] : NULL, net->nbuf);
}

/* Stage s of every node, once every node's stage-s angle is in net->ang: an exact RK4 stage
 * of the whole network, for every law (the four-round exchange does the same per node). */
static void network_stage(vsm_network *net, const double omega_ref[3], int s) {
  const size_t n = net->n;
  for (size_t i = 0; i < n; i++) {
    const double S = stage_sum(net, i, s, net->ang[i].a[s]);
    const double a = vsm_rk4_stage(&net->p[i], &net->y[i], net->P[i], S, omega_ref, net->h, s,
                                   &net->w[i]);
    if (s < 3)
      net->ang[i].a[s + 1] = a; /* read by the others only at stage s + 1 */
  }
}

void vsm_network_begin(vsm_network *net, const double omega_ref[3]) {
  const size_t n = net->n;
  for (size_t i = 0; i < n; i++) {
    vsm_rk4_begin(&net->y[i], &net->w[i]);
    net->ang[i].a[0] = net->y[i].theta;
  }
  if (net->links) {
    for (size_t e = 0; e < net->nb_off[n]; e++)
      net->src[e] = vsm_link_advance(&net->links[e], net->step);
    hold_samples(net);
  }
  network_stage(net, omega_ref, 0);
}

void vsm_network_finish(vsm_network *net, const double omega_ref[3]) {
  const size_t n = net->n;
  for (int s = 1; s < 4; s++)
    network_stage(net, omega_ref, s);
  for (size_t i = 0; i < n; i++)
    vsm_rk4_finish(&net->y[i], net->h, &net->w[i], &net->y[i]);
  if (net->hist)
    for (size_t j = 0; j < n; j++)
      memcpy(&net->hist[((size_t)j * (size_t)net->R + (size_t)(net->step & (net->R - 1))) * 4],
             net->ang[j].a, 4 * sizeof(double));
  net->step++;
}

void vsm_network_step(vsm_network *net, const double omega_ref[3]) {
  vsm_network_begin(net, omega_ref);
  vsm_network_finish(net, omega_ref);
}

double vsm_network_frequency(const vsm_network *net, size_t i) { return net->w[i].k[0].theta; }

double vsm_network_pe(const vsm_network *net, size_t i) {
  size_t k = 0;
  for (size_t e = net->nb_off[i]; e < net->nb_off[i + 1]; e++)
    net->nbuf[k++] = net->y[net->nb_idx[e]].theta;
  return vsm_coupling_sum_phi(net->y[i].theta, k, net->nb_K + net->nb_off[i],
                              net->nb_phi ? net->nb_phi + net->nb_off[i] : NULL, net->nbuf);
}

void vsm_network_free(vsm_network *net) {
  free(net->y);
  free(net->P);
  free(net->ang);
  free(net->w);
  free(net->nbuf);
  free(net->links);
  free(net->src);
  free(net->theta0);
  free(net->hist);
  free(net->held_step);
  free(net->held);
  memset(net, 0, sizeof *net);
}

void vsm_disturbance_delta(size_t n, size_t k, double dP, int balanced, double *delta) {
  double mean = balanced ? dP / (double)n : 0.0;
  for (size_t i = 0; i < n; i++)
    delta[i] = (i == k ? dP : 0.0) - mean;
}
