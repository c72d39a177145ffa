/* vsm_node: the generator process's life: announce (Join), take the configuration, join the
 * run's partition with routes to the neighbours only, wait until wired, report ready, run the
 * lockstep, wait for the coordinator's end and leave with the observed latencies. See
 * vsm_node.h and docs/protocol.md; vsm_node_ctx.h lists the files of the node. */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/resource.h>
#include <unistd.h>

#include "vsm_cli.h"
#include "vsm_law.h"
#include "vsm_log.h"
#include "vsm_node_ctx.h"
#include "vsm_status.h"

/* The Join nonce: random, never 0 (the coordinator's "unassigned"). */
static uint64_t make_nonce(void) { return vsm_cli_random64(); }

static int cfg_ready(node_ctx *c) {
  return c->have_cfg && (c->cfg_rejected || !c->need_net || c->have_net);
}

static int wired_ready(node_ctx *c) {
  /* every neighbour reads our State/Stage and we read each neighbour's (the coupling is
   * symmetric), or with a relay the relay reads ours and writes our Bundles; the coordinator
   * reads our Report and writes our Tick */
  int r, w, k = c->hop ? (int)c->n_mem : (int)c->k;
  if (c->relay) {
    if (vsm_bus_matched(c->bus, VSM_TOPIC_STATE, &r, &w) != VSM_OK || r < 1 ||
        vsm_bus_matched(c->bus, VSM_TOPIC_BUNDLE, &r, &w) != VSM_OK || w < 1 ||
        (!c->hop && !c->relay_stages &&
         (vsm_bus_matched(c->bus, VSM_TOPIC_STAGE, &r, &w) != VSM_OK || r < 1)))
      return 0;
    k = 0; /* the neighbour checks below are the relay's now */
  }
  if (k > 0 && (vsm_bus_matched(c->bus, VSM_TOPIC_STATE, &r, &w) != VSM_OK || r < k || w < k))
    return 0;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_REPORT, &r, &w) != VSM_OK || r < 1)
    return 0;
  if (k > 0 && !c->hop &&
      (vsm_bus_matched(c->bus, VSM_TOPIC_STAGE, &r, &w) != VSM_OK || r < k || w < k))
    return 0;
  if (vsm_bus_matched(c->bus, VSM_TOPIC_TICK, &r, &w) != VSM_OK || w < 1)
    return 0;
  return 1;
}

int node_end_ready(node_ctx *c) { return c->ended; }

static int publish_join(node_ctx *c, int phase) {
  vsm_Join j;
  memset(&j, 0, sizeof j);
  j.node = c->o->id;
  j.nonce = c->nonce;
  j.run = c->o->run ? c->o->run : c->run;
  j.pid = (int32_t)getpid();
  j.phase = (uint8_t)phase;
  vsm_Latency *lat = NULL;
  if (phase == 2 && (lat = calloc(c->k + 1, sizeof *lat)) != NULL) {
    uint32_t n = 0;
    /* through the relay every link has the Bundles' latencies: said once for all of them
     * (VSM_LATENCY_EVERY_LINK) when they counted alike, as they do (vsm_node_ctx.h); else
     * each link with its own count and the first link's histogram, the only one kept */
    int same = c->bundle_lat != NULL && c->k > 0;
    for (size_t e = 1; same && e < c->k; e++)
      same = c->nb[e].n_lat == c->nb[0].n_lat;
    for (size_t e = 0; e < (same ? 1 : c->k); e++) {
      const vsm_histo *h = c->bundle_lat ? c->bundle_lat : &c->nb[e].lat;
      lat[n].from = same ? VSM_LATENCY_EVERY_LINK : c->nb[e].id;
      lat[n].count = c->nb[e].n_lat;
      lat[n].median = lat[n].count && h->count ? vsm_histo_quantile(h, 0.5) : 0.0;
      lat[n].p99 = lat[n].count && h->count ? vsm_histo_quantile(h, 0.99) : 0.0;
      n++;
    }
    vsm_codec_join_latencies(lat, n, &j);
    j.dropped = c->dropped;
  }
  int rc = vsm_bus_write(c->bus, VSM_TOPIC_JOIN, &j);
  free(lat);
  return rc;
}

int vsm_node_run(const vsm_node_opts *o) {
  node_ctx c;
  memset(&c, 0, sizeof c);
  pthread_mutex_init(&c.mu, NULL);
  pthread_cond_init(&c.cv, NULL);
  c.o = o;
  c.nonce = make_nonce();
  int status = 1, rc;
  char name[64]; /* the run is known here only with --run, and the name cannot change later */
  const int nl = snprintf(name, sizeof name, "vsm-node %u", (unsigned)o->id);
  if (o->run)
    snprintf(name + nl, sizeof name - (size_t)nl, " run %08x", (unsigned)o->run);
  if ((rc = vsm_bus_open(&c.bus, o->domain, name, VSM_BIT(VSM_TOPIC_CONFIG) | VSM_BIT(VSM_TOPIC_NETWORK),
                         VSM_BIT(VSM_TOPIC_JOIN))) !=
      VSM_OK) {
    VSM_ERROR("cannot open DDS domain %u: %s", (unsigned)o->domain,
              vsm_bus_error(c.bus) ? vsm_bus_error(c.bus) : vsm_strstatus(rc));
    goto out;
  }
  if (vsm_bus_layout_fallback(c.bus))
    VSM_WARN("participant index $VSM_DDS_INDEX is taken on domain %u (another run, or an "
             "ephemeral port): using a free one", (unsigned)o->domain);
  if ((rc = publish_join(&c, 0)) != VSM_OK) {
    VSM_ERROR("cannot announce node %u: %s", (unsigned)o->id, vsm_strstatus(rc));
    goto out;
  }
  char what[160];
  snprintf(what, sizeof what, "a coordinator's configuration for node %u on domain %u%s",
           (unsigned)o->id, (unsigned)o->domain, o->run ? " (run given by --run)" : "");
  if (node_wait_for(&c, cfg_ready, o->start_timeout, what) != VSM_OK)
    goto out;
  if (c.cfg_rejected) {
    VSM_ERROR("refused by the coordinator of run %08x: %s", (unsigned)c.run, c.reason);
    status = 2;
    goto out;
  }
  VSM_DEBUG("configured for run %08x: %u nodes, %zu neighbours, %lld steps", (unsigned)c.run,
            (unsigned)c.n_nodes, c.k, c.steps);
  /* The Network is in hand (or not needed): its reader goes, so the run's other processes free
   * their proxies of it before our run endpoints reach them (docs/protocol.md, section 2). */
  if ((rc = vsm_bus_drop_reader(c.bus, VSM_TOPIC_NETWORK)) != VSM_OK) {
    VSM_ERROR("cannot delete the Network reader: %s", vsm_strstatus(rc));
    goto out;
  }
  /* the exchange goes only to the nodes that use it: the neighbours, and in the one-round
   * exchange the two-hop neighbourhood */
  /* (with a relay, only to the relay, self 0, and back from it as Bundles) */
  const size_t n_ex = c.relay ? 1 : c.hop ? c.n_mem : c.k;
  const unsigned ex_mask =
      VSM_BIT(VSM_TOPIC_STATE) | (c.hop || c.relay_stages ? 0u : VSM_BIT(VSM_TOPIC_STAGE));
  uint32_t *nb_ids = calloc(n_ex + 1, sizeof *nb_ids);
  for (size_t j = 0; nb_ids && j < n_ex; j++)
    nb_ids[j] = c.relay ? 0u : c.hop ? c.mem[j].id : c.nb[j].id;
  rc = nb_ids ? vsm_bus_join_run(c.bus, c.run, VSM_BIT(VSM_TOPIC_TICK), VSM_BIT(VSM_TOPIC_REPORT))
              : VSM_ENOMEM;
  if (rc == VSM_OK) /* the neighbour exchange goes only to the neighbours */
    rc = vsm_bus_route_node(c.bus, c.run, o->id, nb_ids, n_ex,
                            c.relay ? VSM_BIT(VSM_TOPIC_BUNDLE) : ex_mask,
                            ex_mask); /* one round: no Stage endpoints at all */
  free(nb_ids);
  if (rc != VSM_OK) {
    VSM_ERROR("cannot join run %08x: %s", (unsigned)c.run, vsm_strstatus(rc));
    goto out;
  }
  c.joined = 1;
  /* Start-up is a phase, not a step: discovery grows with the run's size, and the coordinator
   * (which sees every node's progress) names a stuck start long before this deadline. */
  c.start_wait = o->start_timeout + 0.5 * (double)c.n_nodes;
  if (node_wait_for(&c, wired_ready, c.start_wait, "all participants of the run to be discovered") !=
      VSM_OK)
    goto out;
  /* The Config reader goes too, before we say ready; until the first Tick the coordinator's
   * Tick writer, matched now, tells us it is there (check_coordinator). */
  if ((rc = vsm_bus_drop_reader(c.bus, VSM_TOPIC_CONFIG)) != VSM_OK) {
    VSM_ERROR("cannot delete the Config reader: %s", vsm_strstatus(rc));
    goto out;
  }
  c.cfg_dropped = 1;
  VSM_DEBUG("wired up: ready for run %08x", (unsigned)c.run);
  if ((rc = publish_join(&c, 1)) != VSM_OK) {
    VSM_ERROR("cannot report ready: %s", vsm_strstatus(rc));
    goto out;
  }
  rc = node_integrate(&c);
  if (rc < 0)
    goto out;
  if (rc == 0 &&
      node_wait_for(&c, node_end_ready, 2.0 * c.step_timeout + 5.0, "the coordinator's end of run") != VSM_OK)
    goto out;
  if (c.dropped)
    VSM_INFO("dropped %llu stray samples", c.dropped);
  struct rusage ru;
  if (getrusage(RUSAGE_SELF, &ru) == 0) /* for bench/scale.sh: memory and CPU per node */
    VSM_INFO("%lld steps; max RSS %.1f MB; CPU %.3f s user + %.3f s system; %llu writes waited",
             c.steps,
             (double)ru.ru_maxrss / 1024.0, (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec,
             (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec, c.n_pending_writes);
  publish_join(&c, 2);
  VSM_DEBUG("%llu waits, %.3f s waiting; %llu writes had to wait for acknowledgements", c.n_wait,
            c.t_wait, c.n_pending_writes);
  status = 0;
out:
  vsm_bus_close(c.bus);
  for (long i = 0; c.ticks && i < c.tick_ring; i++)
    free(c.ticks[i].dp);
  free(c.ticks);
  for (size_t j = 0; c.nb && j < c.k; j++)
    free(c.nb[j].ring);
  free(c.nb);
  free(c.bundle_lat);
  free(c.Kbuf);
  free(c.phibuf);
  for (size_t m = 0; c.mem && m < c.n_mem; m++)
    free(c.mem[m].ring);
  free(c.mem);
  for (size_t e = 0; c.hnb && e < c.k; e++)
    free(c.hnb[e].nb);
  free(c.hnb);
  free(c.hbuf1);
  free(c.hbuf2);
  free(c.ha1);
  free(c.ha2);
  free(c.ha3);
  free(c.ha4);
  vsm_codec_node_config_free(&c.cfg_in);
  vsm_codec_network_free(&c.net);
  for (size_t k = 0; k < c.n_nets; k++)
    vsm_codec_network_free(&c.nets[k]);
  free(c.abuf);
  pthread_cond_destroy(&c.cv);
  pthread_mutex_destroy(&c.mu);
  return status;
}
