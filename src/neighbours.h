// Neighbour lists with a skin (Verlet lists), built together with the cell sort.
//
// The lists hold every particle (and wall image) within h (1 + NEIGHBOUR_SKIN) of a particle and stay
// valid until some particle has moved NEIGHBOUR_SKIN h / 2 since the build: two particles then cannot
// have come within h unseen. Between builds the particles are not re-sorted (indices must stay
// valid; a removal renumbers the lists, hsph_neighbours_compact, an addition marks them stale) and
// the density and force passes read ~32-36 list entries per particle instead of scanning the ~216
// candidates of 27 cells of size h. Entries outside h contribute exactly zero (the kernels are
// clamped at the support), so the results do not depend on the skin beyond summation order, and the
// build schedule depends only on the particle state: bitwise the same for any thread count.
#ifndef HSPH_NEIGHBOURS_H
#define HSPH_NEIGHBOURS_H

#include "world.h"

// Skin as a fraction of h. Measured on the dam break (docs/performance.md): 0.05 and 0.1 cost the same
// per step, 0.15 and 0.2 twice as much (at h = 2 dx a reach past 1.118 h takes in the 24 lattice
// sites at sqrt(5) dx); 0.1 lets a particle move 0.05 h between builds.
#define NEIGHBOUR_SKIN 0.1f

// Sort the particles by cell and rebuild every list. HSPH_OK or HSPH_ERROR_OUT_OF_MEMORY.
hsph_result hsph_neighbours_build(hsph_world *w);

// Remove the particles flagged in `remove` (hsph_particles_compact) and keep the lists and the grid
// valid through it: each entry is renumbered to its particle's new index and those of removed
// particles are dropped, so the lists stay what they were (a superset of the pairs within h until
// the displacement rule says otherwise) without a build. Where that cannot be done (no valid
// lists, the chunk count changes, memory) the lists are only marked stale, as any removal did before.
void hsph_neighbours_compact(hsph_world *w, const uint8_t *remove);

// Whether the lists must be rebuilt before the next step (particles moved, added, removed...).
int hsph_neighbours_stale(const hsph_world *w);

#endif
