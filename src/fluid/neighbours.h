// Neighbour lists with a skin (Verlet lists), built together with the cell sort.
//
// The lists hold every particle (and wall image) within h (1 + skin) of a particle and stay valid
// until some particle has moved skin h / 2 since the build: two particles then cannot have come
// within h unseen. Between builds the particles are not re-sorted (indices must stay
// valid; a removal renumbers the lists, hsph__neighbours_compact, an addition marks them stale) and
// the density pass reads ~32-36 list entries per particle (small skin) instead of scanning the ~216
// candidates of 27 cells of size h. Entries outside h contribute exactly zero (the kernels are
// clamped at the support), so the results do not depend on the skin beyond summation order, and the
// build schedule depends only on the particle state: bitwise the same for any thread count.
//
// Near lists, with the large skin (world.near_lists): the density pass, which computes every
// entry's distance anyway, also writes the entries that give a term (r < h or r^2 < h^2, the
// kernels' own tests) to its chunk's near buffer (neighbour_buffer.near), particle after particle in
// the chunk's order: the count of fluid entries, the count of images, then those entries in list
// order. The force pass and the curvature walk them (neighbour_walk) and skip the skin's ~40 % of
// the entries, which gave exactly zero there. Valid from a density pass to the end of the force
// pass that follows it (world.near_valid). With the small skin the skin holds ~1/4 of the entries
// and writing the near lists cost the density pass more than it saved the force pass (100k dam
// break, docs/performance.md): the force pass then reads the lists themselves.
#ifndef HSPH_NEIGHBOURS_H
#define HSPH_NEIGHBOURS_H

#include "world/world.h"

// Skins as fractions of h, one chosen at each build (hsph__neighbours_build, world.skin). A build
// costs ~10 list entries' worth of the density pass per particle, and each step's density pass
// reads the whole list, whose length grows as (1 + skin)^3; the force pass and the curvature read
// only the near lists (within h), whatever the skin. So the small skin wins while the lists last
// many steps (a dam break rebuilds every ~20 steps at 100k; on the initial lattice a reach past
// 1.118 h also takes in the 24 sites at sqrt(5) dx: 0.15 and 0.2 made its density pass twice as
// slow), the large one where the flow rebuilds them every step or two (scenes/vessel_flow.ini, whose
// fastest particles move 0.03 h per step). The choice is from the largest displacement per step
// since the last build, with some hysteresis (docs/performance.md), and so depends only on the
// particle state: the same for any thread count. The large skin holds more memory (longer lists and
// the near lists): it is not taken where that would pass max_memory_mib, and a build whose lists
// with it would not fit is done again with the small skin (neighbours.c).
#define NEIGHBOUR_SKIN_SMALL 0.1f
#define NEIGHBOUR_SKIN_LARGE 0.2f
#define NEIGHBOUR_SKIN_MAX NEIGHBOUR_SKIN_LARGE // what the grid's cells and the domain check allow for
// The large skin when the small one would last fewer steps than this, the small one again when it
// would last more than NEIGHBOUR_SKIN_BACK_STEPS.
#define NEIGHBOUR_SKIN_LARGE_STEPS 4.0f
#define NEIGHBOUR_SKIN_BACK_STEPS 8.0f

// The lists of a chunk's particles one after the other, as the force pass and the curvature read
// them: the near lists of the density pass where there are some, else the lists themselves.
typedef struct neighbour_walk {
	const uint32_t *near; // the next particle's near list, or NULL
	const uint32_t *data; // the chunk's lists
} neighbour_walk;

static inline neighbour_walk neighbour_walk_of(const hsph_world *w, int chunk)
{
	const neighbour_buffer *nb = &w->nbr_buffers[chunk];
	neighbour_walk walk = { w->near_lists ? nb->near : NULL, nb->data };
	return walk;
}

// Particle i's entries (the next particle of the walk): `fluid` fluid entries, then `images` images.
static inline const uint32_t *neighbour_walk_next(neighbour_walk *walk, const particle_store *ps, size_t i,
                                                  uint32_t *fluid, uint32_t *images)
{
	if (walk->near == NULL) {
		*fluid = ps->nbr_count[i];
		*images = ps->nbr_images[i];
		return walk->data + ps->nbr_offset[i];
	}
	const uint32_t *list = walk->near + 2;
	*fluid = walk->near[0];
	*images = walk->near[1];
	walk->near = list + *fluid + *images;
	return list;
}

// Entries each of `chunks` list buffers (near = 0) or near-list buffers (near = 1) may double up to:
// its share of the room max_memory_mib leaves the lists, less what the other kind already holds;
// SIZE_MAX without a limit.
size_t hsph__neighbours_share(const hsph_world *w, int chunks, int near);

// Sort the particles by cell and rebuild every list. HSPH_OK or HSPH_ERROR_OUT_OF_MEMORY.
hsph_result hsph__neighbours_build(hsph_world *w);

// Remove the particles flagged in `remove` (hsph__particles_compact) and keep the lists and the grid
// valid through it: each entry is renumbered to its particle's new index and those of removed
// particles are dropped, so the lists stay what they were (a superset of the pairs within h until
// the displacement rule says otherwise) without a build. Where that cannot be done (no valid
// lists, the chunk count changes, memory) the lists are only marked stale, as any removal did before.
void hsph__neighbours_compact(hsph_world *w, const uint8_t *remove);

// Whether the lists must be rebuilt before the next step (particles moved, added, removed...).
int hsph__neighbours_stale(const hsph_world *w);

#endif
