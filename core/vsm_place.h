/* vsm_place: which CPU each node process runs on. Neighbours that share a core wake each
 * other without an inter-processor interrupt, and on a virtual machine that interrupt is the
 * most expensive part of a loopback datagram (bench/README.md, "CPU placement"). So the
 * coupling graph is cut into ncpu blocks of equal size by recursive bisection: each part is
 * put in a Cuthill-McKee order (breadth first from a pseudo-peripheral node, neighbours by
 * ascending degree) and split where its share of the blocks ends. A ring becomes ncpu arcs, a
 * chain ncpu segments; islands of a disconnected grid are taken one after another, so an island
 * stays whole when a block boundary falls between islands. */
#ifndef VSM_PLACE_H
#define VSM_PLACE_H

#include <stddef.h>

/* The graph is CSR: node i's neighbours are nb_idx[nb_off[i] .. nb_off[i+1]) (positions
 * 0..n-1; the coupling is symmetric, but an asymmetric graph is accepted and read as given).
 * Writes slot[i] in 0..ncpu-1; block b holds floor(n/ncpu) or one more nodes (the first
 * n % ncpu blocks one more). ncpu 0 is read as 1. Returns 0, or -1 if out of memory (slot
 * is then all 0). */
int vsm_place(size_t n, const size_t *nb_off, const size_t *nb_idx, unsigned ncpu,
              unsigned *slot);

/* As vsm_place, with blocks of given sizes: block b holds sizes[b] nodes (the sizes add up to
 * n), e.g. the nodes each host of a run across hosts takes (run_scenario.sh --hosts). The
 * bisection cuts each part where its blocks' share ends, so block b and b + 1 are neighbours
 * in the graph wherever the graph allows. Returns 0, or -1 if out of memory. */
int vsm_place_sized(size_t n, const size_t *nb_off, const size_t *nb_idx, unsigned nblocks,
                    const size_t *sizes, unsigned *slot);

/* How many blocks n nodes get on ncpu CPUs: at most ncpu and at least 2 nodes per block (a
 * node alone on a CPU wakes every neighbour across CPUs, and on a large machine small runs
 * would spread one node per core), but 2 blocks from 3 nodes up when there are 2 CPUs. 1 means
 * no placement. */
unsigned vsm_place_blocks(size_t n, unsigned ncpu);

/* Edges (i, j), i < j counted once per direction listed, whose ends have different slots. */
size_t vsm_place_cut(size_t n, const size_t *nb_off, const size_t *nb_idx, const unsigned *slot);

#endif
