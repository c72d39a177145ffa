/* test_ids: the sorted id table of the coordinator, the relay and its bridge (core/vsm_ids.h):
 * ids inserted in any order come out ascending with each one's index in the caller's order,
 * every id is found at its place and maps back to its index, and ids not there (below, between,
 * above, and in an empty table) are not found. */
#include <stdint.h>
#include <stdlib.h>

#include "vsm_ids.h"
#include "vsm_test.h"

int main(void) {
  const uint32_t ids[] = {30, 7, 118, 1, 54, 2, 89, 10};
  const size_t n = sizeof ids / sizeof ids[0];
  uint32_t sorted[8];
  size_t pos[8];
  for (size_t i = 0; i < n; i++)
    vsm_ids_insert(sorted, pos, i, ids[i], i);
  for (size_t k = 1; k < n; k++)
    CHECK(sorted[k - 1] < sorted[k], "ascending at %zu: %u then %u", k, sorted[k - 1], sorted[k]);
  for (size_t i = 0; i < n; i++) {
    const long k = vsm_ids_find(sorted, n, ids[i]);
    CHECK(k >= 0 && sorted[k] == ids[i], "id %u found at its place (%ld)", ids[i], k);
    CHECK(k >= 0 && pos[k] == i, "id %u maps back to index %zu (got %zu)", ids[i], i,
          k >= 0 ? pos[k] : (size_t)-1);
  }
  const uint32_t absent[] = {0, 3, 29, 31, 117, 119, 4000000000u};
  for (size_t a = 0; a < sizeof absent / sizeof absent[0]; a++)
    CHECK(vsm_ids_find(sorted, n, absent[a]) == -1, "id %u is not there", absent[a]);
  CHECK(vsm_ids_find(sorted, 0, 7) == -1, "an empty table has nothing");
  /* without the indices (pos NULL), and a single id */
  uint32_t one[1];
  vsm_ids_insert(one, NULL, 0, 5, 0);
  CHECK(one[0] == 5 && vsm_ids_find(one, 1, 5) == 0 && vsm_ids_find(one, 1, 4) == -1,
        "a table of one id, no indices kept");
  return vsm_test_done();
}
