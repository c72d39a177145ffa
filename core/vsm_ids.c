/* vsm_ids: see vsm_ids.h. */
#include "vsm_ids.h"

void vsm_ids_insert(uint32_t *sorted, size_t *pos, size_t k, uint32_t id, size_t index) {
  while (k > 0 && sorted[k - 1] > id) {
    sorted[k] = sorted[k - 1];
    if (pos)
      pos[k] = pos[k - 1];
    k--;
  }
  sorted[k] = id;
  if (pos)
    pos[k] = index;
}

long vsm_ids_find(const uint32_t *sorted, size_t n, uint32_t id) {
  size_t lo = 0, hi = n;
  while (lo < hi) {
    const size_t mid = (lo + hi) / 2;
    if (sorted[mid] < id)
      lo = mid + 1;
    else
      hi = mid;
  }
  return lo < n && sorted[lo] == id ? (long)lo : -1;
}
