/* vsm_ids: a run's node ids in ascending order, each with its index in the caller's order, so
 * that a sample's node id finds its slot in O(log n). The coordinator, the relay and the
 * relay's bridge keep such a table; this is the one way it is built and searched. */
#ifndef VSM_IDS_H
#define VSM_IDS_H

#include <stddef.h>
#include <stdint.h>

/* Insert id, the caller's index-th, into sorted[0..k) (ascending), keeping pos[0..k) (each
 * one's index; NULL: none kept) alongside: an insertion sort one id at a time (done once, and
 * ids are few and mostly sorted already). sorted and pos have room for k + 1. */
void vsm_ids_insert(uint32_t *sorted, size_t *pos, size_t k, uint32_t id, size_t index);

/* id's place in sorted[0..n) (ascending), or -1. */
long vsm_ids_find(const uint32_t *sorted, size_t n, uint32_t id);

#endif
