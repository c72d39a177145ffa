/* CPU placement (core/vsm_place.c): balanced blocks, and a cut no larger than the graph's
 * shape requires (a ring cut into c arcs has c cut edges, a chain c-1, separate islands 0);
 * blocks of given sizes (vsm_place_sized, the hosts of a run across hosts) likewise. */
#include <stdlib.h>
#include <string.h>

#include "vsm_place.h"
#include "vsm_test.h"

typedef struct {
  size_t n, off[200], idx[4000];
} graph;

/* adjacency from an edge predicate, CSR in ascending neighbour order */
static void build(graph *g, size_t n, int (*edge)(size_t, size_t, size_t)) {
  g->n = n;
  size_t m = 0;
  for (size_t i = 0; i < n; i++) {
    g->off[i] = m;
    for (size_t j = 0; j < n; j++)
      if (j != i && edge(i, j, n))
        g->idx[m++] = j;
  }
  g->off[n] = m;
}
static int ring(size_t i, size_t j, size_t n) { return (i + 1) % n == j || (j + 1) % n == i; }
static int chain(size_t i, size_t j, size_t n) { (void)n; return i + 1 == j || j + 1 == i; }
static int all(size_t i, size_t j, size_t n) { (void)i; (void)j; (void)n; return 1; }
/* two rings of n/2 (positions interleaved: even ones form one island, odd ones the other) */
static int islands(size_t i, size_t j, size_t n) {
  if (i % 2 != j % 2)
    return 0;
  const size_t h = n / 2, a = i / 2, b = j / 2;
  return (a + 1) % h == b || (b + 1) % h == a;
}
static int grid8(size_t i, size_t j, size_t n) { /* an 8 x (n/8) lattice */
  (void)n;
  const size_t ri = i / 8, ci = i % 8, rj = j / 8, cj = j % 8;
  return (ri == rj && (ci + 1 == cj || cj + 1 == ci)) || (ci == cj && (ri + 1 == rj || rj + 1 == ri));
}

/* every slot in range, the block sizes floor/ceil(n/c) with the larger ones first */
static void check_sizes(const graph *g, unsigned c, const unsigned *slot, const char *what) {
  size_t count[64] = {0};
  int in_range = 1;
  for (size_t i = 0; i < g->n; i++) {
    if (slot[i] >= (c ? c : 1))
      in_range = 0;
    else
      count[slot[i]]++;
  }
  CHECK(in_range, "%s: a slot out of 0..%u", what, c - 1);
  const unsigned cc = c ? c : 1;
  for (unsigned b = 0; b < cc && b < 64; b++) {
    const size_t want = g->n / cc + (b < g->n % cc ? 1 : 0);
    CHECK(count[b] == want, "%s: block %u holds %zu nodes, want %zu", what, b, count[b], want);
  }
}

static size_t placed_cut(graph *g, unsigned c, unsigned *slot, const char *what) {
  CHECK(vsm_place(g->n, g->off, g->idx, c, slot) == 0, "%s: vsm_place failed", what);
  check_sizes(g, c, slot, what);
  return vsm_place_cut(g->n, g->off, g->idx, slot);
}

int main(void) {
  static graph g;
  unsigned slot[200];
  char what[64];

  const size_t ring_n[] = {3, 8, 24, 64, 118};
  for (size_t k = 0; k < sizeof ring_n / sizeof *ring_n; k++)
    for (unsigned c = 2; c <= 4; c++) {
      if (ring_n[k] < c)
        continue;
      build(&g, ring_n[k], ring);
      snprintf(what, sizeof what, "ring %zu on %u", ring_n[k], c);
      const size_t cut = placed_cut(&g, c, slot, what);
      /* c arcs: c cut edges (3 nodes on 2: the single arc {a,b} | {c} cuts 2) */
      CHECK(cut == c, "%s: %zu edges cut, want %u (contiguous arcs)", what, cut, c);
    }
  for (unsigned c = 2; c <= 5; c++) {
    build(&g, 40, chain);
    snprintf(what, sizeof what, "chain 40 on %u", c);
    const size_t cut = placed_cut(&g, c, slot, what);
    CHECK(cut == c - 1, "%s: %zu edges cut, want %u (segments)", what, cut, c - 1);
  }
  build(&g, 48, islands);
  CHECK(placed_cut(&g, 2, slot, "two islands of 24 on 2") == 0,
        "two islands on 2 cores: an island is split");
  CHECK(slot[0] != slot[1], "two islands on 2 cores: both on one core");
  build(&g, 64, grid8);
  {
    /* an 8 x 8 lattice cut in two: the best is 8 edges; Cuthill-McKee from a corner cuts
     * along an anti-diagonal, at most 2 x 8 */
    const size_t cut = placed_cut(&g, 2, slot, "8x8 lattice on 2");
    CHECK(cut <= 16, "8x8 lattice on 2: %zu edges cut, want <= 16", cut);
  }
  build(&g, 10, all);
  placed_cut(&g, 2, slot, "all-to-all 10 on 2");
  placed_cut(&g, 3, slot, "all-to-all 10 on 3");
  build(&g, 5, ring);
  placed_cut(&g, 8, slot, "ring 5 on 8"); /* more cores than nodes: one node each */
  for (size_t i = 0; i < 5; i++)
    CHECK(slot[i] < 5, "ring 5 on 8: node %zu in slot %u, want one of the first 5", i, slot[i]);
  build(&g, 7, ring);
  memset(slot, 0xff, sizeof slot);
  CHECK(vsm_place(g.n, g.off, g.idx, 1, slot) == 0, "one core: failed");
  for (size_t i = 0; i < 7; i++)
    CHECK(slot[i] == 0, "one core: node %zu in slot %u", i, slot[i]);
  memset(slot, 0xff, sizeof slot);
  CHECK(vsm_place(g.n, g.off, g.idx, 0, slot) == 0 && slot[3] == 0, "ncpu 0 is one core");
  /* a neighbour index outside 0..n-1 (a malformed graph) is ignored, not followed */
  graph bad = {.n = 3, .off = {0, 1, 2, 3}, .idx = {1, 99, 0}};
  CHECK(vsm_place(bad.n, bad.off, bad.idx, 2, slot) == 0, "out-of-range neighbour: failed");
  check_sizes(&bad, 2, slot, "out-of-range neighbour");
  /* how many blocks a launcher asks for: at most the CPUs, at least 2 nodes a block */
  const struct { size_t n; unsigned ncpu, want; } nb[] = {
      {3, 2, 2}, {2, 2, 1}, {3, 8, 2}, {4, 8, 2}, {5, 8, 2}, {8, 8, 4}, {64, 2, 2},
      {64, 128, 32}, {118, 4, 4}, {10, 1, 1}, {10, 0, 1}, {1, 4, 1}};
  for (size_t k = 0; k < sizeof nb / sizeof *nb; k++)
    CHECK(vsm_place_blocks(nb[k].n, nb[k].ncpu) == nb[k].want, "%zu nodes on %u CPUs: %u blocks, want %u",
          nb[k].n, nb[k].ncpu, vsm_place_blocks(nb[k].n, nb[k].ncpu), nb[k].want);
  /* blocks of given sizes (the hosts of run_scenario.sh --hosts): each block exactly its size,
   * and a ring still becomes arcs (one per block), a chain segments */
  {
    const size_t sz[][4] = {{50, 50, 50, 0}, {60, 40, 50, 0}, {100, 30, 20, 0}, {37, 38, 37, 38}};
    const unsigned nb[] = {3, 3, 3, 4};
    for (size_t k = 0; k < sizeof nb / sizeof *nb; k++) {
      for (int topo = 0; topo < 2; topo++) {
        build(&g, 150, topo ? chain : ring);
        snprintf(what, sizeof what, "%s 150 in blocks %zu,%zu,%zu,%zu", topo ? "chain" : "ring",
                 sz[k][0], sz[k][1], sz[k][2], sz[k][3]);
        CHECK(vsm_place_sized(g.n, g.off, g.idx, nb[k], sz[k], slot) == 0, "%s: failed", what);
        size_t count[4] = {0};
        for (size_t i = 0; i < g.n; i++)
          count[slot[i] < 4 ? slot[i] : 0] += slot[i] < nb[k] ? 1 : 1000;
        for (unsigned b = 0; b < nb[k]; b++)
          CHECK(count[b] == sz[k][b], "%s: block %u holds %zu nodes, want %zu", what, b, count[b], sz[k][b]);
        const size_t cut = vsm_place_cut(g.n, g.off, g.idx, slot);
        CHECK(cut == nb[k] - (size_t)topo, "%s: %zu edges cut, want %zu (arcs or segments)", what, cut,
              nb[k] - (size_t)topo);
      }
    }
  }
  return vsm_test_done();
}
