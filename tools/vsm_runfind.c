/* vsm_runfind: the runs on a domain and the choice of one; see vsm_runfind.h. */
#include "vsm_runfind.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_cli.h"
#include "vsm_log.h"
#include "vsm_status.h"

/* After the first run is seen, listen this long for others before picking it. */
#define DISCOVERY_GRACE 0.3
void vsm_run_table_free(vsm_run_table *rt) {
  free(rt->v);
  memset(rt, 0, sizeof *rt);
}

vsm_run_ent *vsm_run_table_find(vsm_run_table *rt, uint32_t run) {
  for (size_t i = 0; i < rt->n; i++)
    if (rt->v[i].run == run)
      return &rt->v[i];
  return NULL;
}

static void on_run(void *ctx, const void *sample, int alive, double latency) {
  (void)latency;
  vsm_run_table *rt = ctx;
  const vsm_RunInfo *ri = sample;
  vsm_run_ent *e = vsm_run_table_find(rt, ri->run);
  if (!e) {
    if (!alive)
      return;
    if (rt->n == rt->cap) {
      size_t cap = rt->cap ? 2 * rt->cap : 8;
      vsm_run_ent *v = realloc(rt->v, cap * sizeof *v);
      if (!v) {
        rt->oom = 1;
        return;
      }
      rt->v = v;
      rt->cap = cap;
    }
    e = &rt->v[rt->n++];
    memset(e, 0, sizeof *e);
    e->run = ri->run;
  }
  e->alive = alive;
  if (rt->hook)
    rt->hook(rt->hook_ctx, ri, alive);
  if (!alive)
    return;
  snprintf(e->scenario, sizeof e->scenario, "%s", ri->scenario ? ri->scenario : "?");
  e->n_nodes = ri->n_nodes;
  e->steps = (long long)ri->steps;
  e->state = ri->run_state;
  e->pid = (long)ri->pid;
  e->dt = ri->dt;
#define COPY(f) snprintf(e->f, sizeof e->f, "%s", ri->f ? ri->f : "")
  COPY(host);
  COPY(out_dir);
  COPY(controller);
  COPY(exchange);
  COPY(laws);
#undef COPY
}

int vsm_run_table_take(vsm_bus *bus, vsm_run_table *rt) {
  int rc = vsm_bus_take(bus, VSM_TOPIC_RUN, on_run, rt);
  if (rc < 0)
    return rc;
  return rt->oom ? VSM_ENOMEM : VSM_OK;
}

static int is_candidate(const vsm_run_ent *e) { return e->alive && e->state != 2; }

static const char *state_name(int s) {
  return s == 0 ? "waiting for nodes" : s == 1 ? "running" : s == 2 ? "ended" : "unknown state";
}

static int cmp_run(const void *a, const void *b) {
  const vsm_run_ent *x = *(vsm_run_ent *const *)a, *y = *(vsm_run_ent *const *)b;
  return x->run < y->run ? -1 : x->run > y->run;
}

/* The grace window is over with nc > 1 candidates: say so and list them by run id. */
static void list_runs(vsm_run_table *rt, size_t nc, uint32_t domain) {
  vsm_run_ent **list = malloc(nc * sizeof *list);
  if (!list) {
    VSM_ERROR("out of memory");
    return;
  }
  size_t k = 0;
  for (size_t i = 0; i < rt->n; i++)
    if (is_candidate(&rt->v[i]))
      list[k++] = &rt->v[i];
  qsort(list, nc, sizeof *list, cmp_run);
  VSM_ERROR("several runs on domain %u: pick one with --run", (unsigned)domain);
  for (size_t i = 0; i < nc; i++)
    fprintf(stderr, "run %08x: scenario %s, %u nodes, %s, pid %ld\n", (unsigned)list[i]->run,
            list[i]->scenario, (unsigned)list[i]->n_nodes, state_name(list[i]->state),
            list[i]->pid);
  free(list);
}

int vsm_runfind(vsm_bus *bus, vsm_run_table *rt, const vsm_runfind_opts *o, uint32_t *run) {
  const uint32_t want = o->want;
  double settle = -1; /* end of the grace window after the first run was seen */
  for (;;) {
    int rc = o->drain ? o->drain(o->drain_ctx) : VSM_OK;
    if (rc >= 0)
      rc = vsm_run_table_take(bus, rt);
    if (rc < 0) {
      VSM_ERROR("DDS read failed while looking for a run: %s", vsm_strstatus(rc));
      return VSM_RUNFIND_FAILED;
    }
    const double now = vsm_cli_now();
    if (want) {
      const vsm_run_ent *e = vsm_run_table_find(rt, want);
      if (e && e->alive && e->state == 2) {
        VSM_ERROR("run %08x has already ended (coordinator pid %ld)", (unsigned)want, e->pid);
        return VSM_RUNFIND_FAILED;
      }
      if (e && is_candidate(e)) {
        *run = want;
        return VSM_RUNFIND_OK;
      }
    } else {
      size_t nc = 0;
      for (size_t i = 0; i < rt->n; i++)
        nc += (size_t)is_candidate(&rt->v[i]);
      if (nc == 0) {
        settle = -1;
      } else if (settle < 0) {
        settle = now + DISCOVERY_GRACE;
      } else if (now >= settle) {
        if (nc > 1) {
          list_runs(rt, nc, o->domain);
          return VSM_RUNFIND_FAILED;
        }
        for (size_t i = 0; i < rt->n; i++)
          if (is_candidate(&rt->v[i]))
            *run = rt->v[i].run;
        return VSM_RUNFIND_OK;
      }
    }
    if (o->stop && *o->stop)
      return VSM_RUNFIND_STOPPED;
    double rem = o->deadline - now;
    if (settle >= 0)
      rem = settle - now; /* a run was seen: finish the grace window, even past the deadline */
    else if (rem <= 0) {
      if (want)
        VSM_ERROR("no running coordinator of run %08x on domain %u within %g s", (unsigned)want,
                  (unsigned)o->domain, o->timeout);
      else
        VSM_ERROR("no running coordinator on domain %u within %g s", (unsigned)o->domain,
                  o->timeout);
      return VSM_RUNFIND_FAILED;
    }
    rc = vsm_bus_wait(bus, rem < VSM_RUNFIND_WAIT_SLICE ? rem : VSM_RUNFIND_WAIT_SLICE);
    if (rc < 0) {
      VSM_ERROR("DDS wait failed while looking for a run: %s", vsm_strstatus(rc));
      return VSM_RUNFIND_FAILED;
    }
  }
}
