// The coupling's state, shared by the files of src/boundary/ that implement it (coupling.h lists
// them) and by tests/test_coupling.c; the world sees only coupling.h. Also the calls between those
// files: each is defined in the file named beside it.
#ifndef HSPH_COUPLING_INTERNAL_H
#define HSPH_COUPLING_INTERNAL_H

#include "boundary/coupling.h"

#include <stddef.h>
#include <stdint.h>

#include "base/parallel.h"
#include "hemosph/coupling.h"
#include "world/world.h"

// Per mesh: its settings, its wounds, its slice of the pseudo-particles and its statistics.
typedef struct mesh_coupling {
	hsph_coupling_def def;
	float *wounds;            // 6 per wound: min xyz, max xyz (rest positions), m
	size_t wound_count, wound_capacity;
	uint32_t first, count;    // pseudo-particles [first, first + count)
	float normal_sign;        // +1 or -1: the triangles' normals times this point away from the tissue (coupling_sampling.c)
	float friction_scale;     // the friction's share per unit share of the other forces (hsph__coupling_rebuild)
	int two_sided;            // a host's surface: no known tissue side, the contact keeps each particle on its own
	// In a world with periodic axes, the surface's triangles less those lying in the plane of a seam
	// (coupling_sampling.c, seam_triangles): a mesh cut at the seam is continued across it by the
	// images of its pseudo-particles, and its cut faces are no wall. NULL: every triangle.
	uint32_t *coupled_triangles;
	uint32_t coupled_triangle_count;
	hsph_coupling_stats stats;
} mesh_coupling;

// A triangle surface the fluid couples to: a FEM mesh of the world, or a surface the host owns
// (host.h). Positions and velocities are read, forces added; all 3 doubles per vertex.
typedef struct surface_ref {
	const double *x0, *x, *v; // rest and current positions (m), velocities (m/s)
	double *force;            // N, accumulated for the vertex's owner
	const uint32_t *triangles;
	uint32_t triangle_count;
	const char *name;
	mesh_coupling *cfg;
	uint32_t node_count;      // vertices of the surface's owner (force has 3 per)
} surface_ref;

// A host-owned surface (hsph_world_add_host_surface).
typedef struct host_surface {
	uint32_t vertex_count, triangle_count;
	uint32_t *triangles;
	double *x0, *x, *v, *force;
	float *force_out;         // the last step's forces as handed to the host, N
	mesh_coupling cfg;
	char name[32];
} host_surface;

// Fluid–pseudo pairs found by one chunk (of fluid particles, or of pseudo-particles in the fallback),
// and what the force pass of that chunk found.
typedef struct pair_buffer {
	uint32_t *b, *i;
	size_t count, capacity;
	int failed;
	int density;              // some pair added to wall_delta
	size_t offset;            // where the chunk's pairs start in the merged list
	float a_max2;             // force pass: largest |a|^2 of the chunk's coupled particles
	size_t searched;          // fluid particles whose skin list was searched again (pair cache)
	size_t bad_pair;          // force pass: first pair of a particle with a non-finite a, or SIZE_MAX
	size_t force_begin, force_end; // force pass: the merged pairs this chunk computes (pair_split)
	char pad[PARALLEL_CACHE_LINE]; // a chunk's count changes per particle (parallel.h)
} pair_buffer;

// The pseudo-particles within h (1 + COUPLING_SKIN) of the fluid particles of one chunk, particle
// after particle (fluid_find_range).
typedef struct skin_list {
	uint32_t *b;
	size_t count, capacity;
	char pad[PARALLEL_CACHE_LINE];
} skin_list;

// The skin lists of each fluid particle, by its index at the last step (fluid_find_range).
typedef struct pair_cache {
	size_t capacity;
	uint32_t *id;             // the particle's id
	uint32_t *chunk;          // the skin_list that holds its list
	uint32_t *first, *count;  // where in it
	float *ref;               // 3 per: its position when its list was searched, m
	double *travel;           // pseudo_travel then, m
	skin_list *lists;         // one per chunk of that step
	int list_count;
} pair_cache;

// Pairs are searched within h (1 + COUPLING_SKIN) and a particle keeps its pairs while it has moved
// less than COUPLING_SKIN h, less what the pseudo-particles have moved since (fluid_find_range).
#define COUPLING_SKIN 0.2f
// A pseudo-particle within SEAM_IMAGE_BAND h of a periodic face at the build gets an image beyond the
// opposite face: the pair reach h (1 + COUPLING_SKIN), the fluid's overshoot of the face between two
// list builds (at most its skin, NEIGHBOUR_SKIN_LARGE h / 2) and room for the surface to move.
#define SEAM_IMAGE_BAND 2.0f
#define PLACE_STRIDE (PARALLEL_CACHE_LINE / sizeof(float))

typedef struct coupling_state {
	mesh_coupling *meshes;
	uint32_t mesh_count;
	size_t mesh_capacity;
	host_surface *hosts;
	uint32_t host_count;
	size_t host_capacity;
	surface_ref *refs;        // meshes, then host surfaces: what c->mesh[] indexes (rebuilt with them)
	uint32_t ref_capacity;
	uint32_t ref_count;
	int dirty;                // rebuild the pseudo-particles before the next step

	// Pseudo-particles (struct of arrays)
	size_t count, capacity;
	uint32_t *mesh;           // surface index (refs)
	uint32_t *nodes;          // 3 per: the triangle's nodes
	float *bary;              // 3 per: barycentric weights of the nodes
	float *share;             // fluid particles the pseudo-particle stands for (A_b g, hsph__coupling_wall_density_per_area)
	float *density_share;     // share where the surface adds to the fluid's density (wall_density), else 0
	uint8_t *active;          // 0 inside a wound or on a mesh whose coupling is off
	// Periodic images (coupling_sampling.c, add_seam_images): 0 for a sampled pseudo-particle; for a
	// copy of one near a seam, bit a set where it is shifted along periodic axis a, by -L_a if bit 3 + a
	// is set, else by +L_a. A copy has the same nodes and weights, so what the fluid does to it reaches
	// the same nodes: the fluid near one face meets the wall near the other at its minimum image.
	uint8_t *image;
	// Records of 4 floats (simd.h reads them four pseudo-particles at a time): x y z (m) and
	// density_share, vx vy vz (m/s) and 0, both from the placement; share x repulsion, adhesion, share x friction
	// and 2 share where the surface has wall_density (else 0), from the build (pair_forces4).
	float *rec_pos, *rec_vel, *rec_par;
	float *normal;            // 3 per: its unit normal at the placement, out of the tissue (coupling_contact.c)
	uint32_t *edge_face;      // 2 per: an edge sample's triangles on either side (coupling_sampling.c)
	double *node_normal;      // 3 per node of every surface (one after the other): the placement's scratch
	size_t node_normal_capacity;
	uint32_t *node_offset_of; // per surface: its first node in node_normal
	uint32_t node_offset_capacity;
	// pos, vel and the coarse cells below hold the placement of the surfaces at `placed_version`
	// (placement_version): between two mesh steps (hsph_mesh_def.step_interval) nothing moves them.
	int placed;
	uint64_t placed_version;
	uint64_t host_updates;    // hsph_host_surface_update calls
	double pseudo_travel;     // m: sum over placements of the largest displacement of one of them
	float *place_max;         // per placement chunk (PLACE_STRIDE apart): largest displacement^2
	int place_chunks;
	int positions_valid;      // pos holds a placement (0 after a build)
	float seam_length[3];     // m: the shift of a periodic image along each axis (the domain's length)

	// The pair cache: caches[cache_from] holds the last step's pairs of each fluid particle, the
	// other one receives this step's. Valid for cache_count fluid indices, when cache_valid.
	pair_cache caches[2];
	int cache_from, cache_valid;
	size_t cache_count;
	size_t searched;          // fluid particles searched again in the last prepare
	// The reaction of the fluid on each, N, 3 per, summed in two halves of the fluid: force gets the
	// pairs of fluid particles below the half's boundary, force_upper the rest, each in pair order,
	// and the step adds the two. Two halves whatever the thread count (the same sums for any), so
	// that two threads can sum them while they compute the pair forces; with more threads a serial
	// loop after them does it. Both are zero between steps (reaction_clean: since their last growth),
	// and so are the flags of which pseudo-particles each half has touched.
	double *force, *force_upper;
	uint8_t *touched, *touched_upper; // 1 where the half has added to it this step
	int reaction_clean;
	// The reaction on the nodes, in two fixed parts of the pseudo-particles (reaction_to_nodes): per
	// part 3 doubles per node of every surface (the surfaces one after the other) and then 3 per
	// surface for its total; zero between steps.
	double *part_sums;
	size_t part_stride, part_capacity; // doubles per part, and allocated for both

	// Pairs of the step, in pseudo-particle order
	pair_buffer *chunk_pairs;
	int chunks;
	size_t pair_count, pair_capacity;
	uint32_t *pair_b, *pair_i;
	float *pair_force;        // 3 per: force on the fluid particle, N

	// The active pseudo-particles counting-sorted into coarse cells of side h, rebuilt every step:
	// each fluid particle then looks at the 27 cells around it. Searching from the fluid side visits
	// only the wall near the fluid (a vessel's outer surface never); a domain too large for the cell
	// table falls back to a search from each pseudo-particle through the fluid grid.
	uint32_t *cell_start;     // coarse_cells + 1
	uint32_t *cell_items;     // pseudo-particle indices by cell
	float *cell_x, *cell_y, *cell_z; // their positions in the same order, read contiguously
	uint32_t *pseudo_cell;    // coarse cell of each pseudo-particle (UINT32_MAX: inactive)
	size_t coarse_cells, coarse_capacity, items_capacity;
	int coarse_dims[3];
	float coarse_origin[3], coarse_inv, coarse_side;
	int use_cells;
	int force_fallback;       // tests: the fallback search even where the cells would do

	float r0, r_adhesion;     // m: repulsion range and adhesion cut-off
	float inv_adhesion_width; // 1 / (r_adhesion - r0), 1/m
	float wall_per_area;      // g of hsph__coupling_wall_density_per_area, 1/m^2 (for the default pseudo spacing)
	float wall_spacing;       // the pseudo spacing wall_per_area was calibrated for, in fluid spacings
} coupling_state;

// coupling.c: the world's coupling state, created on first use and grown to the world's meshes
// (NULL when memory is short).
coupling_state *hsph__coupling_state(hsph_world *w);

// coupling.c: `active` of the pseudo-particles of surface k from its wounds and whether its
// coupling is on.
void hsph__coupling_apply_wounds(coupling_state *c, uint32_t k);

// host_surfaces.c: what a host surface holds, let go (the surface itself is an element of c->hosts).
void hsph__host_surface_free(host_surface *hs);

// coupling_sampling.c: c->refs, the surfaces in index order (the world's meshes, then the host's
// surfaces); 0 when memory is short.
int hsph__coupling_collect_surfaces(hsph_world *w, coupling_state *c);

// coupling_sampling.c: the pseudo-particles of every surface built again (sampling, shares, wounds,
// the records of the force pass).
hsph_result hsph__coupling_rebuild(hsph_world *w, coupling_state *c);

// coupling_sampling.c: the pseudo-particles placed on their surfaces at the surfaces' current
// positions and velocities, and pseudo_travel advanced by the largest displacement (the pair cache).
hsph_result hsph__coupling_place(hsph_world *w, coupling_state *c);

// coupling_sampling.c: wall density per unit pseudo-particle area, 1/m^2: a pseudo-particle of area
// A stands for A g fluid particles. Calibrated so that the first layer of a lattice half a spacing
// from a flat wall of pseudo-particles at spacing `pseudo_spacing` has exactly the rest density.
double hsph__coupling_wall_density_per_area(const sph_settings *s, float pseudo_spacing);

// coupling_sampling.c: wall friction per unit pseudo-particle area, 1/m^2: a pseudo-particle of area
// A has the friction of A g fluid particles, so that a shear flow has no slip at the pseudo-particles'
// plane (the lattice continued beneath it, with the velocity continued, carries the same stress).
double hsph__coupling_wall_friction_per_area(const sph_settings *s, float pseudo_spacing);

// coupling_search.c: the per-chunk pair buffers let go (they are made again for a new chunk count).
void hsph__coupling_free_pairs(coupling_state *c);

#endif
