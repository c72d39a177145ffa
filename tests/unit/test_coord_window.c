/* The coordinator's grant window (coord_window): VSM_TICK_WINDOW steps up to 64 nodes; beyond,
 * as many as COORD_ROW_BUDGET rows hold with the ring's 4 spare steps, never under
 * COORD_MIN_WINDOW (two report blocks and a margin, so a node is never held back waiting for
 * a grant that waits for its own next report). */
#include "vsm_test.h"
#include "vsm_coord_ctx.h"

int main(void) {
  const size_t ns[] = {1, 3, 54, 64, 65, 100, 118, 119, 1000};
  const int want[] = {128, 128, 128, 128, 125, 80, 68, 68, 68};
  for (size_t k = 0; k < sizeof ns / sizeof ns[0]; k++) {
    const int w = coord_window(ns[k]);
    CHECK(w == want[k], "%zu nodes: a window of %d steps (got %d)", ns[k], want[k], w);
    CHECK(w >= COORD_MIN_WINDOW && w <= VSM_TICK_WINDOW, "%zu nodes: within [%d, %d]", ns[k],
          COORD_MIN_WINDOW, VSM_TICK_WINDOW);
    CHECK(w == COORD_MIN_WINDOW || (size_t)(w + 4) * ns[k] <= COORD_ROW_BUDGET,
          "%zu nodes: the rows' ring (%d steps) within the budget of %d rows", ns[k], w + 4,
          COORD_ROW_BUDGET);
  }
  CHECK(COORD_MIN_WINDOW >= 2 * VSM_TICK_BATCH, "the least window holds two report blocks");
  return vsm_test_done();
}
