/* vsm_place: CPU slots for the node processes (vsm_place.h). */
#include "vsm_place.h"

#include <stdlib.h>
#include <string.h>

static size_t degree(const size_t *nb_off, size_t i) { return nb_off[i + 1] - nb_off[i]; }

/* Breadth-first order of the component of `start` within the subset `in`, appended to order[*len..], neighbours
 * by ascending (degree, position). Returns the first node of smallest degree in the deepest
 * level (the next start of a pseudo-peripheral search). */
static size_t bfs(size_t start, const size_t *nb_off, const size_t *nb_idx,
                  const unsigned char *in, unsigned char *seen, size_t *order, size_t *len,
                  size_t *tmp, size_t n) {
  size_t head = *len, level_start = *len;
  order[(*len)++] = start;
  seen[start] = 1;
  while (head < *len) {
    const size_t level_end = *len;
    level_start = head;
    for (; head < level_end; head++) {
      const size_t i = order[head];
      size_t m = 0;
      for (size_t e = nb_off[i]; e < nb_off[i + 1]; e++) {
        const size_t j = nb_idx[e];
        if (j < n && in[j] && !seen[j]) {
          seen[j] = 1;
          tmp[m++] = j;
        }
      }
      for (size_t a = 1; a < m; a++) { /* insertion sort by (degree, position) */
        const size_t v = tmp[a];
        size_t b = a;
        while (b > 0 && (degree(nb_off, tmp[b - 1]) > degree(nb_off, v) ||
                         (degree(nb_off, tmp[b - 1]) == degree(nb_off, v) && tmp[b - 1] > v))) {
          tmp[b] = tmp[b - 1];
          b--;
        }
        tmp[b] = v;
      }
      for (size_t a = 0; a < m; a++)
        order[(*len)++] = tmp[a];
    }
  }
  size_t best = order[level_start];
  for (size_t k = level_start; k < *len; k++)
    if (degree(nb_off, order[k]) < degree(nb_off, best))
      best = order[k];
  return best;
}

/* Orders the m nodes of `set` (a subset, marked in `in`) breadth first within the subset:
 * each of its components from a pseudo-peripheral node. */
static void order_subset(const size_t *set, size_t m, const size_t *nb_off, const size_t *nb_idx,
                         const unsigned char *in, unsigned char *seen, size_t *order, size_t *tmp,
                         size_t n) {
  size_t len = 0;
  for (;;) {
    size_t start = n; /* the unordered node of smallest degree (the earliest in set on ties) */
    for (size_t k = 0; k < m; k++)
      if (!seen[set[k]] && (start == n || degree(nb_off, set[k]) < degree(nb_off, start)))
        start = set[k];
    if (start == n)
      break;
    /* one pseudo-peripheral refinement: restart from the far end of a first search */
    const size_t mark = len;
    const size_t far = bfs(start, nb_off, nb_idx, in, seen, order, &len, tmp, n);
    for (size_t k = mark; k < len; k++)
      seen[order[k]] = 0;
    len = mark;
    bfs(far, nb_off, nb_idx, in, seen, order, &len, tmp, n);
  }
}

/* Recursive bisection: the subset's order is cut where blocks [b0, b0 + c/2 rounded up) end,
 * and each side is ordered again within itself, so that a ring gives arcs, not the two
 * flanks of a breadth-first front. */
static void bisect(size_t *set, size_t m, unsigned b0, unsigned c, const size_t *sizes,
                   const size_t *nb_off, const size_t *nb_idx, unsigned char *in,
                   unsigned char *seen, size_t *order, size_t *tmp, size_t n, unsigned *slot) {
  if (c == 1 || m == 0) {
    for (size_t k = 0; k < m; k++)
      slot[set[k]] = b0;
    return;
  }
  const unsigned c1 = (c + 1) / 2;
  size_t m1 = 0;
  for (unsigned b = b0; b < b0 + c1; b++)
    m1 += sizes[b];
  if (m1 > m)
    m1 = m;
  for (size_t k = 0; k < m; k++)
    in[set[k]] = 1;
  order_subset(set, m, nb_off, nb_idx, in, seen, order, tmp, n);
  for (size_t k = 0; k < m; k++) {
    in[set[k]] = 0;
    seen[set[k]] = 0;
  }
  memcpy(set, order, m * sizeof *set);
  bisect(set, m1, b0, c1, sizes, nb_off, nb_idx, in, seen, order, tmp, n, slot);
  bisect(set + m1, m - m1, b0 + c1, c - c1, sizes, nb_off, nb_idx, in, seen, order, tmp, n, slot);
}

int vsm_place_sized(size_t n, const size_t *nb_off, const size_t *nb_idx, unsigned nblocks,
                    const size_t *sizes, unsigned *slot) {
  if (n == 0)
    return 0;
  memset(slot, 0, n * sizeof *slot);
  if (nblocks <= 1)
    return 0;
  size_t *set = malloc(n * sizeof *set), *order = malloc(n * sizeof *order),
         *tmp = malloc(n * sizeof *tmp);
  unsigned char *in = calloc(n, 1), *seen = calloc(n, 1);
  if (!set || !order || !tmp || !in || !seen) {
    free(set);
    free(order);
    free(tmp);
    free(in);
    free(seen);
    return -1;
  }
  for (size_t i = 0; i < n; i++)
    set[i] = i;
  bisect(set, n, 0, nblocks, sizes, nb_off, nb_idx, in, seen, order, tmp, n, slot);
  free(set);
  free(order);
  free(tmp);
  free(in);
  free(seen);
  return 0;
}

int vsm_place(size_t n, const size_t *nb_off, const size_t *nb_idx, unsigned ncpu,
              unsigned *slot) {
  if (n == 0)
    return 0;
  if (ncpu <= 1) {
    memset(slot, 0, n * sizeof *slot);
    return 0;
  }
  size_t *sizes = malloc(ncpu * sizeof *sizes);
  if (!sizes) {
    memset(slot, 0, n * sizeof *slot);
    return -1;
  }
  for (unsigned b = 0; b < ncpu; b++) /* equal blocks, the first n % ncpu one node more */
    sizes[b] = n / ncpu + (b < n % ncpu ? 1 : 0);
  const int rc = vsm_place_sized(n, nb_off, nb_idx, ncpu, sizes, slot);
  free(sizes);
  return rc;
}

unsigned vsm_place_blocks(size_t n, unsigned ncpu) {
  if (ncpu < 2 || n < 3)
    return 1;
  const size_t half = n / 2 < 2 ? 2 : n / 2;
  return half < ncpu ? (unsigned)half : ncpu;
}

size_t vsm_place_cut(size_t n, const size_t *nb_off, const size_t *nb_idx, const unsigned *slot) {
  size_t cut = 0;
  for (size_t i = 0; i < n; i++)
    for (size_t e = nb_off[i]; e < nb_off[i + 1]; e++)
      if (nb_idx[e] > i && nb_idx[e] < n && slot[nb_idx[e]] != slot[i])
        cut++;
  return cut;
}
