/* vsm_coord_audit: foreign endpoints. A reader or writer on a lockstep topic (Tick, State,
 * Stage, Report) that meets this run's partitions and is not ours or an accepted node's: a
 * reliable reader there that stops reading holds its writers back (docs/protocol.md, "Reading
 * a run from your own program"). It is named once (log and summary.json) as soon as discovery
 * shows it; the run goes on. */
#include "vsm_coord_ctx.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_log.h"

static int is_member(const coord_ctx *c, const vsm_guid *g) {
  if (!memcmp(g->v, c->self.v, sizeof g->v))
    return 1;
  if (c->relay.have_guid && !memcmp(g->v, c->relay.guid.v, sizeof g->v))
    return 1;
  for (size_t i = 0; i < c->n; i++)
    if (c->nodes[i].have_guid && !memcmp(g->v, c->nodes[i].guid.v, sizeof g->v))
      return 1;
  return 0;
}

void coord_on_endpoint(void *ctx, const vsm_bus_endpoint *e) {
  coord_ctx *c = ctx;
  if (is_member(c, &e->participant))
    return;
  for (size_t k = 0; k < c->n_foreign; k++)
    if (!memcmp(c->foreign[k].endpoint.v, e->endpoint.v, sizeof e->endpoint.v))
      return; /* seen (a QoS change) */
  if (c->n_foreign == c->cap_foreign) {
    const size_t nc = c->cap_foreign ? 2 * c->cap_foreign : 8;
    foreign_ep *f = realloc(c->foreign, nc * sizeof *f);
    if (!f)
      return;
    c->foreign = f;
    c->cap_foreign = nc;
  }
  foreign_ep *f = &c->foreign[c->n_foreign++];
  f->endpoint = e->endpoint;
  f->topic = e->topic_name;
  f->reader = e->reader;
  vsm_bus_guid_str(&e->participant, f->guid);
  snprintf(f->participant, sizeof f->participant, "%s", e->name[0] ? e->name : f->guid);
  char who[200];
  if (e->name[0])
    snprintf(who, sizeof who, "\"%s\" (guid %s)", e->name, f->guid);
  else
    snprintf(who, sizeof who, "%s (no name)", f->guid);
  VSM_WARN("foreign %s on %s (partition \"%s\") of participant %s: not a member of run %08x",
           e->reader ? "reader" : "writer", e->topic_name, e->partition, who, (unsigned)c->run);
}
