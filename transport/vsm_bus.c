/* vsm_bus: topics, QoS, waitset and the loopback configuration; see vsm_bus.h. All QoS lives
 * in this file. */
#include "vsm_bus.h"

#include <dds/dds.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_loopback_xml.h"
#include "vsm_status.h"

#define MAX_TAKE 64

struct vsm_bus {
  dds_entity_t domain_ent, participant, ws, guard;
  dds_entity_t pub0, sub0, pubr, subr, pubn, subn;
  dds_entity_t topic[VSM_TOPIC_COUNT];
  dds_entity_t reader[VSM_TOPIC_COUNT];
  dds_entity_t writer[VSM_TOPIC_COUNT];
  dds_entity_t rcond[VSM_TOPIC_COUNT];
  int last_rc;
};

static const dds_topic_descriptor_t *const descs[VSM_TOPIC_COUNT] = {
    &vsm_Join_desc,   &vsm_Config_desc,  &vsm_Tick_desc,  &vsm_State_desc, &vsm_Stage_desc,
    &vsm_Report_desc, &vsm_RunInfo_desc, &vsm_Request_desc, &vsm_Reply_desc, &vsm_Status_desc};
static const char *const names[VSM_TOPIC_COUNT] = {
    "vsm_join",   "vsm_config", "vsm_tick",    "vsm_state", "vsm_stage",
    "vsm_report", "vsm_run",    "vsm_request", "vsm_reply", "vsm_status"};

static int is_handshake(int t) {
  return t == VSM_TOPIC_JOIN || t == VSM_TOPIC_CONFIG || t == VSM_TOPIC_RUN ||
         t == VSM_TOPIC_REQUEST || t == VSM_TOPIC_REPLY;
}

/* Status: best effort, keep-last 1, so a slow or stopped monitor cannot hold the run back. */
static dds_qos_t *qos_status(void) {
  dds_qos_t *q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  return q;
}

const char *vsm_bus_strerror(int rc) { return dds_strretcode(rc < 0 ? -rc : rc); }

/* Handshake topics: reliable and transient-local with one sample per instance, so a node that
 * starts before the coordinator (or after) still sees the other side's latest word. */
static dds_qos_t *qos_handshake(void) {
  dds_qos_t *q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  return q;
}

/* Lockstep topics: reliable keep-all, volatile. A lost or overwritten sample would stall or
 * corrupt the clock; keep-all makes the writer wait (up to max_blocking_time) instead. */
static dds_qos_t *qos_lockstep(void) {
  dds_qos_t *q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(5));
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
  return q;
}

static int fail(vsm_bus *bus, int rc) {
  bus->last_rc = rc;
  return VSM_EDDS;
}

int vsm_bus_open(vsm_bus **out, uint32_t domain, unsigned read_mask, unsigned write_mask) {
  vsm_bus *bus = calloc(1, sizeof *bus);
  if (!bus)
    return VSM_ENOMEM;
  *out = bus;
  const char *uri = getenv("CYCLONEDDS_URI");
  if (!uri || !*uri) {
    bus->domain_ent = dds_create_domain(domain, vsm_loopback_xml);
    if (bus->domain_ent < 0)
      return fail(bus, bus->domain_ent);
  }
  bus->participant = dds_create_participant(domain, NULL, NULL);
  if (bus->participant < 0)
    return fail(bus, bus->participant);
  bus->ws = dds_create_waitset(bus->participant);
  bus->guard = dds_create_guardcondition(bus->participant);
  if (bus->ws < 0 || bus->guard < 0)
    return fail(bus, bus->ws < 0 ? bus->ws : bus->guard);
  int rc = dds_waitset_attach(bus->ws, bus->guard, 0);
  if (rc < 0)
    return fail(bus, rc);
  for (int t = 0; t < VSM_TOPIC_COUNT; t++) {
    bus->topic[t] = dds_create_topic(bus->participant, descs[t], names[t], NULL, NULL);
    if (bus->topic[t] < 0)
      return fail(bus, bus->topic[t]);
  }
  dds_qos_t *pq = dds_create_qos();
  const char *part0[] = {"vsm"};
  dds_qset_partition(pq, 1, part0);
  bus->pub0 = dds_create_publisher(bus->participant, pq, NULL);
  bus->sub0 = dds_create_subscriber(bus->participant, pq, NULL);
  dds_delete_qos(pq);
  if (bus->pub0 < 0 || bus->sub0 < 0)
    return fail(bus, bus->pub0 < 0 ? bus->pub0 : bus->sub0);
  dds_qos_t *q = qos_handshake();
  for (int t = 0; t < VSM_TOPIC_COUNT; t++) {
    if (!is_handshake(t))
      continue;
    if (read_mask & VSM_BIT(t)) {
      bus->reader[t] = dds_create_reader(bus->sub0, bus->topic[t], q, NULL);
      if (bus->reader[t] < 0) {
        dds_delete_qos(q);
        return fail(bus, bus->reader[t]);
      }
    }
    if (write_mask & VSM_BIT(t)) {
      bus->writer[t] = dds_create_writer(bus->pub0, bus->topic[t], q, NULL);
      if (bus->writer[t] < 0) {
        dds_delete_qos(q);
        return fail(bus, bus->writer[t]);
      }
    }
  }
  dds_delete_qos(q);
  for (int t = 0; t < VSM_TOPIC_COUNT; t++) {
    if (!is_handshake(t) || !bus->reader[t])
      continue;
    bus->rcond[t] = dds_create_readcondition(bus->reader[t], DDS_ANY_STATE);
    if (bus->rcond[t] < 0 || (rc = dds_waitset_attach(bus->ws, bus->rcond[t], t + 1)) < 0)
      return fail(bus, bus->rcond[t] < 0 ? bus->rcond[t] : rc);
  }
  return VSM_OK;
}

int vsm_bus_join_run(vsm_bus *bus, uint32_t run, unsigned read_mask, unsigned write_mask) {
  char part[32];
  snprintf(part, sizeof part, "vsm.run.%08x", (unsigned)run);
  const char *parts[] = {part};
  dds_qos_t *pq = dds_create_qos();
  dds_qset_partition(pq, 1, parts);
  bus->pubr = dds_create_publisher(bus->participant, pq, NULL);
  bus->subr = dds_create_subscriber(bus->participant, pq, NULL);
  dds_delete_qos(pq);
  if (bus->pubr < 0 || bus->subr < 0)
    return fail(bus, bus->pubr < 0 ? bus->pubr : bus->subr);
  dds_qos_t *ql = qos_lockstep(), *qs = qos_status();
  int rc = VSM_OK;
  for (int t = 0; t < VSM_TOPIC_COUNT && rc == VSM_OK; t++) {
    if (is_handshake(t))
      continue;
    dds_qos_t *q = t == VSM_TOPIC_STATUS ? qs : ql;
    if (read_mask & VSM_BIT(t)) {
      bus->reader[t] = dds_create_reader(bus->subr, bus->topic[t], q, NULL);
      if (bus->reader[t] < 0) {
        rc = fail(bus, bus->reader[t]);
        break;
      }
      bus->rcond[t] = dds_create_readcondition(bus->reader[t], DDS_ANY_STATE);
      int arc = bus->rcond[t] < 0 ? bus->rcond[t] : dds_waitset_attach(bus->ws, bus->rcond[t], t + 1);
      if (arc < 0)
        rc = fail(bus, arc);
    }
    if (rc == VSM_OK && (write_mask & VSM_BIT(t))) {
      bus->writer[t] = dds_create_writer(bus->pubr, bus->topic[t], q, NULL);
      if (bus->writer[t] < 0)
        rc = fail(bus, bus->writer[t]);
    }
  }
  dds_delete_qos(ql);
  dds_delete_qos(qs);
  return rc;
}

int vsm_bus_route_node(vsm_bus *bus, uint32_t run, uint32_t self, const uint32_t *nbs, size_t k,
                       unsigned read_mask, unsigned write_mask) {
  char own[48];
  snprintf(own, sizeof own, "vsm.run.%08x.n%u", (unsigned)run, (unsigned)self);
  const char *own_parts[] = {own};
  dds_qos_t *pq = dds_create_qos();
  dds_qset_partition(pq, 1, own_parts);
  bus->pubn = dds_create_publisher(bus->participant, pq, NULL);
  dds_delete_qos(pq);
  if (bus->pubn < 0)
    return fail(bus, bus->pubn);
  if (k > 0) {
    char (*names)[48] = calloc(k, sizeof *names);
    const char **parts = calloc(k, sizeof *parts);
    if (!names || !parts) {
      free(names);
      free(parts);
      return VSM_ENOMEM;
    }
    for (size_t j = 0; j < k; j++) {
      snprintf(names[j], sizeof names[j], "vsm.run.%08x.n%u", (unsigned)run, (unsigned)nbs[j]);
      parts[j] = names[j];
    }
    pq = dds_create_qos();
    dds_qset_partition(pq, (uint32_t)k, parts);
    bus->subn = dds_create_subscriber(bus->participant, pq, NULL);
    dds_delete_qos(pq);
    free(names);
    free(parts);
    if (bus->subn < 0)
      return fail(bus, bus->subn);
  }
  dds_qos_t *q = qos_lockstep();
  int rc = VSM_OK;
  for (int t = VSM_TOPIC_STATE; t <= VSM_TOPIC_STAGE && rc == VSM_OK; t++) {
    if ((read_mask & VSM_BIT(t)) && bus->subn > 0) {
      bus->reader[t] = dds_create_reader(bus->subn, bus->topic[t], q, NULL);
      if (bus->reader[t] < 0) {
        rc = fail(bus, bus->reader[t]);
        break;
      }
      bus->rcond[t] = dds_create_readcondition(bus->reader[t], DDS_ANY_STATE);
      int arc = bus->rcond[t] < 0 ? bus->rcond[t] : dds_waitset_attach(bus->ws, bus->rcond[t], t + 1);
      if (arc < 0)
        rc = fail(bus, arc);
    }
    if (rc == VSM_OK && (write_mask & VSM_BIT(t))) {
      bus->writer[t] = dds_create_writer(bus->pubn, bus->topic[t], q, NULL);
      if (bus->writer[t] < 0)
        rc = fail(bus, bus->writer[t]);
    }
  }
  dds_delete_qos(q);
  return rc;
}

int vsm_bus_write(vsm_bus *bus, vsm_topic t, const void *sample) {
  if (!bus->writer[t])
    return VSM_EINVAL;
  int rc = dds_write(bus->writer[t], sample);
  if (rc == DDS_RETCODE_TIMEOUT) {
    bus->last_rc = rc;
    return VSM_ETIMEOUT;
  }
  return rc < 0 ? fail(bus, rc) : VSM_OK;
}

int vsm_bus_take(vsm_bus *bus, vsm_topic t, vsm_bus_fn fn, void *ctx) {
  if (!bus->reader[t])
    return VSM_EINVAL;
  int total = 0;
  for (;;) {
    void *buf[MAX_TAKE] = {NULL};
    dds_sample_info_t info[MAX_TAKE];
    int n = dds_take(bus->reader[t], buf, info, MAX_TAKE, MAX_TAKE);
    if (n < 0)
      return fail(bus, n);
    const dds_time_t now = n > 0 ? dds_time() : 0;
    for (int i = 0; i < n; i++) {
      const double lat = 1e-9 * (double)(now - info[i].source_timestamp);
      if (info[i].valid_data)
        fn(ctx, buf[i], 1, lat);
      /* a writer that went away: its instance is not alive, whether or not a last valid
       * sample came with that news */
      if (info[i].instance_state != DDS_IST_ALIVE)
        fn(ctx, buf[i], 0, lat);
    }
    if (n > 0)
      dds_return_loan(bus->reader[t], buf, n);
    total += n;
    if (n < MAX_TAKE)
      return total;
  }
}

int vsm_bus_wait(vsm_bus *bus, double timeout) {
  if (timeout < 0)
    timeout = 0;
  dds_attach_t trig[VSM_TOPIC_COUNT + 1];
  int rc = dds_waitset_wait(bus->ws, trig, VSM_TOPIC_COUNT + 1, (dds_duration_t)(timeout * 1e9));
  if (rc < 0)
    return fail(bus, rc);
  if (rc > 0)
    dds_set_guardcondition(bus->guard, false);
  return rc > 0 ? 1 : 0;
}

void vsm_bus_wake(vsm_bus *bus) {
  if (bus && bus->guard > 0)
    dds_set_guardcondition(bus->guard, true);
}

int vsm_bus_matched(vsm_bus *bus, vsm_topic t, int *readers, int *writers) {
  *readers = *writers = -1;
  if (bus->writer[t]) {
    dds_publication_matched_status_t st;
    int rc = dds_get_publication_matched_status(bus->writer[t], &st);
    if (rc < 0)
      return fail(bus, rc);
    *readers = (int)st.current_count;
  }
  if (bus->reader[t]) {
    dds_subscription_matched_status_t st;
    int rc = dds_get_subscription_matched_status(bus->reader[t], &st);
    if (rc < 0)
      return fail(bus, rc);
    *writers = (int)st.current_count;
  }
  return VSM_OK;
}

void vsm_bus_close(vsm_bus *bus) {
  if (!bus)
    return;
  if (bus->participant > 0)
    dds_delete(bus->participant);
  if (bus->domain_ent > 0)
    dds_delete(bus->domain_ent);
  free(bus);
}
