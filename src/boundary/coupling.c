// Fluid–tissue coupling (paper section 3.6). See coupling.h for where it sits in a step and
// docs/coupling.md for the force laws; the equations are repeated at the code that evaluates them.
#include "boundary/coupling.h"
#include "base/alloc.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tissue/fem.h"
#include "fluid/grid.h"
#include "hemosph/coupling.h"
#include "hemosph/host.h"
#include "world/params.h"
#include "base/parallel.h"
#include "base/simd.h"

// Per mesh: its settings, its wounds, its slice of the pseudo-particles and its statistics.
typedef struct mesh_coupling {
	hsph_coupling_def def;
	float *wounds;            // 6 per wound: min xyz, max xyz (rest positions), m
	size_t wound_count, wound_capacity;
	uint32_t first, count;    // pseudo-particles [first, first + count)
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
#define PLACE_STRIDE (PARALLEL_CACHE_LINE / sizeof(float))

typedef struct coupling_state {
	mesh_coupling *meshes;
	uint32_t mesh_count, mesh_capacity;
	host_surface *hosts;
	uint32_t host_count, host_capacity;
	surface_ref *refs;        // meshes, then host surfaces: what c->mesh[] indexes (rebuilt with them)
	uint32_t ref_capacity;
	uint32_t ref_count;
	int dirty;                // rebuild the pseudo-particles before the next step

	// Pseudo-particles (struct of arrays)
	size_t count, capacity;
	uint32_t *mesh;           // surface index (refs)
	uint32_t *nodes;          // 3 per: the triangle's nodes
	float *bary;              // 3 per: barycentric weights of the nodes
	float *share;             // fluid particles the pseudo-particle stands for (A_b g, coupling.h)
	float *density_share;     // share where the surface adds to the fluid's density (wall_density), else 0
	uint8_t *active;          // 0 inside a wound or on a mesh whose coupling is off
	// Records of 4 floats (simd.h reads them four pseudo-particles at a time): x y z (m) and
	// density_share, vx vy vz (m/s) and 0, both from the placement; share x repulsion, adhesion, share x friction
	// and 2 share where the surface has wall_density (else 0), from the build (pair_forces4).
	float *rec_pos, *rec_vel, *rec_par;
	// pos, vel and the coarse cells below hold the placement of the surfaces at `placed_version`
	// (placement_version): between two mesh steps (hsph_mesh_def.step_interval) nothing moves them.
	int placed;
	uint64_t placed_version;
	uint64_t host_updates;    // hsph_host_surface_update calls
	double pseudo_travel;     // m: sum over placements of the largest displacement of one of them
	float *place_max;         // per placement chunk (PLACE_STRIDE apart): largest displacement^2
	int place_chunks;
	int positions_valid;      // pos holds a placement (0 after a build)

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
	float wall_per_area;      // g of coupling.h, 1/m^2 (for the default pseudo spacing)
	float wall_spacing;       // the pseudo spacing wall_per_area was calibrated for, in fluid spacings
} coupling_state;

// ---------------------------------------------------------------------------------------------------
// Settings

void hsph_coupling_def_init(hsph_coupling_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_coupling_def, enabled))
		return;
	hsph_coupling_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	d.enabled = 1;
	// 0.7 fluid spacings: a fluid particle in the middle of four pseudo-particles on a flat wall is
	// 0.49 spacings from each, inside the repulsion range r0 = 0.5 spacings.
	d.pseudo_spacing = 0.7f;
	d.repulsion = 0.5f;
	d.adhesion = 0.05f;
	d.friction = 1.0f;
	d.wall_density = 1;
	memcpy(def, &d, d.struct_size);
}

double hsph__coupling_wall_density_per_area(const sph_settings *s, float pseudo_spacing)
{
	// Probe: a fluid particle at height dx/2 above the plane z = 0, the first layer of a lattice whose
	// layers sit at (l + 1/2) dx, l >= 0. Its fluid sum misses the half space below the wall; the
	// pseudo-particles of the plane (spacing sp, area sp^2 each) make up the difference.
	const float dx = s->dx, h = s->h, sp = pseudo_spacing * dx;
	const int poly6 = s->density_kernel == HSPH_DENSITY_POLY6;
	const int reach = (int)ceilf(h / dx) + 1;
	double fluid = 0.0;
	for (int i = -reach; i <= reach; ++i)
		for (int j = -reach; j <= reach; ++j)
			for (int l = 0; l <= reach; ++l)
				fluid += density_kernel_w(&s->kern, poly6, dx * sqrtf((float)(i * i + j * j + l * l)));
	double wall = 0.0;
	const int wall_reach = (int)ceilf(h / sp) + 1;
	for (int a = -wall_reach; a <= wall_reach; ++a)
		for (int b = -wall_reach; b <= wall_reach; ++b) {
			float r = sqrtf((float)(a * a + b * b) * sp * sp + 0.25f * dx * dx);
			wall += (double)sp * sp * density_kernel_w(&s->kern, poly6, r);
		}
	double missing = 1.0 / s->volume - fluid; // the lattice has exactly 1 / V0 = rho0 / m0 (world.c)
	return wall > 0.0 && missing > 0.0 ? missing / wall : 0.0;
}

static coupling_state *state_of(hsph_world *w)
{
	if (w->coupling == NULL) {
		coupling_state *c = hsph__mem_calloc(1, sizeof *c);
		if (c == NULL)
			return NULL;
		c->dirty = 1;
		c->r0 = 0.5f * w->sph.dx;
		c->r_adhesion = w->sph.dx;
		c->inv_adhesion_width = 1.0f / (c->r_adhesion - c->r0);
		w->coupling = c;
	}
	coupling_state *c = w->coupling;
	if (c->mesh_count < w->mesh_count) {
		if (w->mesh_count > c->mesh_capacity) {
			uint32_t cap = c->mesh_capacity ? 2 * c->mesh_capacity : 4;
			while (cap < w->mesh_count)
				cap *= 2;
			mesh_coupling *m = hsph__mem_realloc(c->meshes, cap * sizeof *m);
			if (m == NULL)
				return NULL;
			c->meshes = m;
			c->mesh_capacity = cap;
		}
		for (uint32_t k = c->mesh_count; k < w->mesh_count; ++k) {
			memset(&c->meshes[k], 0, sizeof c->meshes[k]);
			hsph_coupling_def_init(&c->meshes[k].def, sizeof c->meshes[k].def);
		}
		c->mesh_count = w->mesh_count;
		c->dirty = 1;
	}
	return c;
}

static void free_pairs(coupling_state *c)
{
	for (int k = 0; k < c->chunks; ++k) {
		hsph__mem_free(c->chunk_pairs[k].b);
		hsph__mem_free(c->chunk_pairs[k].i);
	}
	hsph__mem_free(c->chunk_pairs);
	c->chunk_pairs = NULL;
	c->chunks = 0;
}

void hsph__coupling_destroy(hsph_world *w)
{
	coupling_state *c = w->coupling;
	if (c == NULL)
		return;
	for (uint32_t k = 0; k < c->mesh_count; ++k)
		hsph__mem_free(c->meshes[k].wounds);
	hsph__mem_free(c->meshes);
	for (uint32_t k = 0; k < c->host_count; ++k) {
		host_surface *hs = &c->hosts[k];
		hsph__mem_free(hs->triangles);
		hsph__mem_free(hs->x0);
		hsph__mem_free(hs->x);
		hsph__mem_free(hs->v);
		hsph__mem_free(hs->force);
		hsph__mem_free(hs->force_out);
	}
	hsph__mem_free(c->hosts);
	hsph__mem_free(c->refs);
	hsph__mem_free(c->cell_start);
	hsph__mem_free(c->cell_items);
	hsph__mem_free(c->cell_x);
	hsph__mem_free(c->cell_y);
	hsph__mem_free(c->cell_z);
	hsph__mem_free(c->pseudo_cell);
	hsph__mem_free(c->mesh);
	hsph__mem_free(c->nodes);
	hsph__mem_free(c->bary);
	hsph__mem_free(c->share);
	hsph__mem_free(c->density_share);
	hsph__mem_free(c->active);
	hsph__mem_free(c->rec_pos);
	hsph__mem_free(c->rec_vel);
	hsph__mem_free(c->rec_par);
	hsph__mem_free(c->force);
	hsph__mem_free(c->force_upper);
	hsph__mem_free(c->touched);
	hsph__mem_free(c->touched_upper);
	hsph__mem_free(c->part_sums);
	free_pairs(c);
	hsph__mem_free(c->pair_b);
	hsph__mem_free(c->pair_i);
	hsph__mem_free(c->pair_force);
	hsph__mem_free(c->place_max);
	for (int k = 0; k < 2; ++k) {
		pair_cache *pc = &c->caches[k];
		hsph__mem_free(pc->id);
		hsph__mem_free(pc->first);
		hsph__mem_free(pc->count);
		hsph__mem_free(pc->ref);
		hsph__mem_free(pc->travel);
		hsph__mem_free(pc->chunk);
		for (int l = 0; l < pc->list_count; ++l)
			hsph__mem_free(pc->lists[l].b);
		hsph__mem_free(pc->lists);
	}
	hsph__mem_free(c);
	w->coupling = NULL;
}

// The mesh index of an id, or -1 after recording why.
static long mesh_index(hsph_world *w, hsph_mesh_id id, const char *who)
{
	if (id.index == 0 || id.index > w->mesh_count || id.generation != w->world_generation) {
		hsph__world_fail(w, HSPH_ERROR_NOT_FOUND, "%s: mesh id (%u, %u) is not a mesh of this world", who, id.index,
		                id.generation);
		return -1;
	}
	return (long)id.index - 1;
}

#define CHECK_WORLD(w)                                                                                 \
	do {                                                                                               \
		if ((w) == NULL || (w)->magic != WORLD_MAGIC)                                                  \
			return HSPH_ERROR_INVALID_ARGUMENT;                                                        \
		if ((w)->in_step)                                                                              \
			return hsph__world_fail((w), HSPH_ERROR_STATE, "%s is not allowed during a step", __func__); \
	} while (0)

static hsph_result rebuild(hsph_world *w, coupling_state *c);
static int collect_surfaces(hsph_world *w, coupling_state *c);
static int in_wound(const mesh_coupling *mc, const double p[3]);

hsph_result hsph_mesh_set_coupling(hsph_world *w, hsph_mesh_id id, const hsph_coupling_def *def)
{
	CHECK_WORLD(w);
	long k = mesh_index(w, id, __func__);
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	if (def == NULL || def->internal_cookie != HSPH_DEF_COOKIE || def->struct_size < offsetof(hsph_coupling_def, enabled))
		return hsph__world_def_misuse(w, __func__, "coupling", "hsph_coupling_def_init");
	hsph_coupling_def d;
	hsph_coupling_def_init(&d, sizeof d);
	memcpy(&d, def, def->struct_size < sizeof d ? def->struct_size : sizeof d);
	const char *bad = NULL;
	double value = 0.0;
	if (!(d.pseudo_spacing >= 0.1f && d.pseudo_spacing <= 2.0f))
		bad = "pseudo_spacing (fluid spacings, 0.1 to 2)", value = d.pseudo_spacing;
	else if (!(d.repulsion >= 0.0f && d.repulsion <= 100.0f))
		bad = "repulsion (units of k, 0 to 100)", value = d.repulsion;
	else if (!(d.adhesion >= 0.0f && d.adhesion <= 1.0f))
		bad = "adhesion (fraction of the repulsion, 0 to 1)", value = d.adhesion;
	else if (!(d.friction >= 0.0f && d.friction <= 100.0f))
		bad = "friction (multiple of the fluid viscosity, 0 to 100)", value = d.friction;
	if (bad)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "coupling of mesh %ld: %s is %g", k + 1, bad, value);
	coupling_state *c = state_of(w);
	if (c == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	c->meshes[k].def = d;
	c->meshes[k].def.struct_size = sizeof d;
	c->dirty = 1;
	return HSPH_OK;
}

// `active` of the pseudo-particles of surface k from their rest positions (through the weights they
// move with) and the surface's wounds; c->refs must be current (collect_surfaces).
static void apply_wounds(coupling_state *c, uint32_t k)
{
	const mesh_coupling *mc = c->refs[k].cfg;
	const double *x0 = c->refs[k].x0;
	for (uint32_t b = mc->first; b < mc->first + mc->count; ++b) {
		double rest[3] = { 0.0, 0.0, 0.0 };
		for (int n = 0; n < 3; ++n) {
			const double *p = x0 + 3 * (size_t)c->nodes[3 * (size_t)b + (size_t)n];
			for (int a = 0; a < 3; ++a)
				rest[a] += (double)c->bary[3 * (size_t)b + (size_t)n] * p[a];
		}
		c->active[b] = (uint8_t)(mc->def.enabled && !in_wound(mc, rest));
	}
	c->placed = 0;      // the coarse cells hold the active ones only
	c->cache_valid = 0; // and the cached pairs may reach switched-off ones
}

hsph_result hsph_mesh_open_wound(hsph_world *w, hsph_mesh_id id, const float min[3], const float max[3],
                                 size_t *out_count)
{
	CHECK_WORLD(w);
	if (out_count)
		*out_count = 0;
	long k = mesh_index(w, id, __func__);
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	if (min == NULL || max == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_mesh_open_wound: min or max is NULL");
	for (int a = 0; a < 3; ++a)
		if (!(isfinite(min[a]) && isfinite(max[a]) && max[a] >= min[a]))
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "wound box axis %d: [%g, %g] m is not a range", a,
			                       min[a], max[a]);
	coupling_state *c = state_of(w);
	if (c == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	mesh_coupling *mc = &c->meshes[k];
	if (mc->wound_count == mc->wound_capacity) {
		size_t cap = mc->wound_capacity ? 2 * mc->wound_capacity : 4;
		float *wd = hsph__mem_realloc(mc->wounds, cap * 6 * sizeof *wd);
		if (wd == NULL)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for a wound");
		mc->wounds = wd;
		mc->wound_capacity = cap;
	}
	memcpy(mc->wounds + 6 * mc->wound_count, min, 3 * sizeof *min);
	memcpy(mc->wounds + 6 * mc->wound_count + 3, max, 3 * sizeof *max);
	mc->wound_count++;
	// The sampling does not depend on the wounds: switch off what the new wound covers without
	// building it again (a build takes ~0.25 s on the vessel tube, a hitch a trainer would feel at
	// the cut). Before the first build, the build applies the wounds.
	if (!c->dirty) {
		if (!collect_surfaces(w, c))
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
		apply_wounds(c, (uint32_t)k);
	}
	if (out_count) {
		// Count now what the wound switches off (building the pseudo-particles first if needed).
		if (c->dirty) {
			hsph_result r = rebuild(w, c);
			if (r != HSPH_OK)
				return r;
		}
		size_t off = 0;
		for (uint32_t b = mc->first; b < mc->first + mc->count; ++b)
			off += !c->active[b];
		*out_count = off;
	}
	return HSPH_OK;
}

hsph_result hsph_mesh_get_coupling_stats(const hsph_world *w, hsph_mesh_id id, hsph_coupling_stats *stats,
                                         size_t stats_size)
{
	if (w == NULL || w->magic != WORLD_MAGIC || stats == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (id.index == 0 || id.index > w->mesh_count || id.generation != w->world_generation)
		return HSPH_ERROR_NOT_FOUND;
	hsph_coupling_stats s;
	memset(&s, 0, sizeof s);
	const coupling_state *c = w->coupling;
	if (c && id.index <= c->mesh_count)
		s = c->meshes[id.index - 1].stats;
	memcpy(stats, &s, stats_size < sizeof s ? stats_size : sizeof s);
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Pseudo-particles

// The capacity an array of `capacity` grows to for `needed` elements: doubled from 1024 or from what
// it was, so that growing element by element costs amortised O(1).
static size_t grown_capacity(size_t capacity, size_t needed)
{
	size_t cap = capacity ? capacity : 1024;
	while (cap < needed)
		cap *= 2;
	return cap;
}

static int reserve_pseudo(coupling_state *c, size_t n)
{
	if (n <= c->capacity)
		return 1;
	size_t cap = grown_capacity(c->capacity, n);
	if (cap > SIZE_MAX / (9 * sizeof(double)))
		return 0;
#define GROW(p, per)                                                  \
	do {                                                              \
		void *q = hsph__mem_realloc((p), cap * (per) * sizeof *(p));            \
		if (q == NULL)                                                \
			return 0;                                                 \
		(p) = q;                                                      \
	} while (0)
	GROW(c->mesh, 1);
	GROW(c->nodes, 3);
	GROW(c->bary, 3);
	GROW(c->share, 1);
	GROW(c->density_share, 1);
	GROW(c->active, 1);
	GROW(c->rec_pos, 4);
	GROW(c->rec_vel, 4);
	GROW(c->rec_par, 4);
	GROW(c->force, 3);
	GROW(c->force_upper, 3);
	GROW(c->touched, 1);
	GROW(c->touched_upper, 1);
	c->reaction_clean = 0;
#undef GROW
	c->capacity = cap;
	return 1;
}

static int in_wound(const mesh_coupling *mc, const double p[3])
{
	for (size_t k = 0; k < mc->wound_count; ++k) {
		const float *box = mc->wounds + 6 * k;
		if (p[0] >= box[0] && p[0] <= box[3] && p[1] >= box[1] && p[1] <= box[4] && p[2] >= box[2] && p[2] <= box[5])
			return 1;
	}
	return 0;
}

// The pseudo-particles of a surface sample it at near-uniform density with no hole wider than
// FILL_GAP x LATTICE_SPACING = 0.54 s (s = pseudo_spacing x dx), along shared edges included:
//   - one on every surface vertex (deduplicated by node),
//   - points along every edge (deduplicated by node pair: both triangles of an edge use the same
//     ones) at spacing <= l = LATTICE_SPACING x s,
//   - inside each triangle a hexagonal lattice of spacing l, rows parallel to its longest edge, kept
//     only where it does not crowd the edges (EDGE_CLEARANCE, POINT_CLEARANCE),
//   - where a hole remains (mostly in the strips between an edge and the lattice), points added at
//     the farthest spot until none is wider than FILL_GAP l.
// Each stands for the part of its triangles' rest area nearest to it (a Voronoi share, measured on
// a fine sub-triangle grid of each triangle), so the shares sum exactly to the surface area and a
// point squeezed between an edge and the lattice stands for less.
// What sets the numbers: the widest hole, not the mean density. The repulsion reaches r0 = dx/2 =
// 0.71 s; a fluid particle pushed into the middle of a hole of radius d meets it only as close as d,
// and the systolic peak of scenes/vessel_flow.ini pushed particles through holes of 0.59 s (lattice
// spacing s) and 0.65 s, not through 0.54 s (tests/test_coupling.c, test_vessel_flow_scene). The
// older scheme split every triangle into n x n similar sub-triangles with n = ceil(longest edge / s):
// holes below ~0.5 s, but 4-6x oversampled on a tube's long thin triangles (36 480 pseudo-particles
// on vessel_flow against 12 864 now). Without the shared edge points and the hole filling, a lattice
// per triangle leaves gaps up to 0.8 s along the edges and leaked in every containment test.

// A lattice point is dropped closer than these to an edge line / to a point of the triangle's edges
// (fractions of l): the strip this clears along an edge is then filled to FILL_GAP; smaller, and
// lattice points crowd the edge points (more pairs, no better containment).
#define EDGE_CLEARANCE 0.3
#define POINT_CLEARANCE 0.6
// The widest hole left, in lattice spacings: just above the hexagonal lattice's own holes
// (1/sqrt(3) = 0.577), so that filling adds points near the edges only.
#define FILL_GAP 0.6
// The lattice and edge spacing in pseudo spacings: 1.0 (holes up to 0.6 s) leaked on vessel_flow.
#define LATTICE_SPACING 0.9
// Sub-triangles per lattice spacing along the longest edge, for the hole search and the shares; at
// most SAMPLES_MAX along an edge (a triangle over ~85 spacings long is sampled more coarsely).
#define SAMPLES_PER_SPACING 6.0
#define SAMPLES_MAX 512
// Hole-filling points of one triangle at most (each costs a pass over its samples); only a triangle
// hundreds of spacings across comes near it.
#define MAX_FILL_POINTS 4096

// One edge of a triangle, keyed for sorting: the nodes (lo < hi), then the triangle and its corner
// (a total order: the same unique edges and the same order on every run).
typedef struct edge_key {
	uint32_t lo, hi, tri, corner;
} edge_key;

static int edge_key_cmp(const void *pa, const void *pb)
{
	const edge_key *a = pa, *b = pb;
	if (a->lo != b->lo)
		return a->lo < b->lo ? -1 : 1;
	if (a->hi != b->hi)
		return a->hi < b->hi ? -1 : 1;
	if (a->tri != b->tri)
		return a->tri < b->tri ? -1 : 1;
	return a->corner < b->corner ? -1 : a->corner > b->corner;
}

// A unique edge: its nodes, how many segments it is split into and its first inner point
// (points first .. first + segments - 2 sit at k / segments, k = 1 .. segments - 1, from lo).
typedef struct surface_edge {
	uint32_t lo, hi, segments, first;
} surface_edge;

// A triangle's lattice frame: origin at the first node of its longest edge, u along that edge, v
// in the plane towards the opposite corner; rows k = 1 .. rows at v = k l sqrt(3)/2, columns
// u = (i + (k odd) / 2) l, i = 0 .. cols - 1, for the lattice spacing l. corner[j] is the node index (0..2) of frame corner j:
// corners 0, 1 span the longest edge, 2 is the apex at (apex_u, height).
typedef struct tri_frame {
	double o[3], u[3], v[3];
	double length, apex_u, height, row_height;
	int corner[3];
	uint32_t rows, cols;
	size_t slot_first; // the triangle's rows x cols lattice slots in the slot table
	size_t fill_first, fill_count; // its points that fill holes, in the fill table
} tri_frame;

typedef struct surface_build {
	const double *x0;
	const uint32_t *triangles;
	uint32_t triangle_count;
	double spacing;           // the lattice spacing l, m
	uint32_t *vertex_point;   // per node: its pseudo-particle, UINT32_MAX if on no triangle
	surface_edge *edges;
	uint32_t edge_count;
	uint32_t *triangle_edges; // 3 per triangle: edge of corner k -> k + 1
	tri_frame *frames;
	uint32_t *slots;          // lattice points kept, UINT32_MAX where dropped
	size_t slot_count;
	uint32_t *fill_point;     // points that fill holes, by triangle, and their rest positions
	double *fill_x;
	size_t fill_count, fill_capacity;
	double *sample;           // scratch of one triangle: SAMPLE_STRIDE per sample (see fill_holes)
	uint32_t *sample_nearest; // and the pseudo-particle nearest to each
	uint32_t first;           // the surface's first pseudo-particle
	double *area;             // per pseudo-particle of the surface (from first): its rest area
	size_t area_capacity;
} surface_build;

static void free_build(surface_build *sb)
{
	hsph__mem_free(sb->vertex_point);
	hsph__mem_free(sb->edges);
	hsph__mem_free(sb->triangle_edges);
	hsph__mem_free(sb->frames);
	hsph__mem_free(sb->slots);
	hsph__mem_free(sb->fill_point);
	hsph__mem_free(sb->fill_x);
	hsph__mem_free(sb->sample);
	hsph__mem_free(sb->sample_nearest);
	hsph__mem_free(sb->area);
}

static const double *node_at(const surface_build *sb, uint32_t node)
{
	return sb->x0 + 3 * (size_t)node;
}

// Append one pseudo-particle on nodes n[0..2] with weights bw (unused slots: any node, weight 0).
// Active until apply_wounds has seen it.
static int add_point(coupling_state *c, uint32_t mesh, const uint32_t n[3], const double bw[3])
{
	if (!reserve_pseudo(c, c->count + 1))
		return 0;
	size_t b = c->count++;
	c->mesh[b] = mesh;
	for (int k = 0; k < 3; ++k) {
		c->nodes[3 * b + (size_t)k] = n[k];
		c->bary[3 * b + (size_t)k] = (float)bw[k];
	}
	c->share[b] = 0.0f;
	c->active[b] = 1;
	return 1;
}

// Point k of edge e (k = 0: node lo, k = segments: node hi), its pseudo-particle and rest position.
static uint32_t edge_point(const surface_build *sb, const surface_edge *e, uint32_t k, double x[3])
{
	const double *a = node_at(sb, e->lo), *b = node_at(sb, e->hi);
	double t = (double)k / e->segments;
	for (int ax = 0; ax < 3; ++ax)
		x[ax] = a[ax] + t * (b[ax] - a[ax]);
	if (k == 0)
		return sb->vertex_point[e->lo];
	if (k == e->segments)
		return sb->vertex_point[e->hi];
	return e->first + k - 1;
}

static double dist2(const double a[3], const double b[3])
{
	double d0 = a[0] - b[0], d1 = a[1] - b[1], d2 = a[2] - b[2];
	return d0 * d0 + d1 * d1 + d2 * d2;
}

// The point of edge e nearest to p (its index k along the edge) and the squared distance.
static double nearest_on_edge(const surface_build *sb, const surface_edge *e, const double p[3], uint32_t *out_k)
{
	const double *a = node_at(sb, e->lo), *b = node_at(sb, e->hi);
	double ab[3] = { b[0] - a[0], b[1] - a[1], b[2] - a[2] }, ap[3] = { p[0] - a[0], p[1] - a[1], p[2] - a[2] };
	double l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
	double t = l2 > 0.0 ? (ab[0] * ap[0] + ab[1] * ap[1] + ab[2] * ap[2]) / l2 : 0.0;
	double kk = floor(t * e->segments + 0.5);
	uint32_t k = kk <= 0.0 ? 0 : kk >= e->segments ? e->segments : (uint32_t)kk;
	double x[3];
	edge_point(sb, e, k, x);
	*out_k = k;
	return dist2(p, x);
}

static void frame_point(const tri_frame *f, double u, double v, double x[3])
{
	for (int ax = 0; ax < 3; ++ax)
		x[ax] = f->o[ax] + u * f->u[ax] + v * f->v[ax];
}

static double lattice_u(double spacing, uint32_t row, uint32_t col)
{
	return ((double)col + 0.5 * (double)(row & 1u)) * spacing;
}

// The frame of triangle t; 0 for a degenerate triangle (no lattice).
static int make_frame(const surface_build *sb, uint32_t t, tri_frame *f)
{
	const uint32_t *tri = sb->triangles + 3 * (size_t)t;
	double best = -1.0;
	int longest = 0;
	for (int k = 0; k < 3; ++k) {
		double l2 = dist2(node_at(sb, tri[k]), node_at(sb, tri[(k + 1) % 3]));
		if (l2 > best)
			best = l2, longest = k;
	}
	f->corner[0] = longest, f->corner[1] = (longest + 1) % 3, f->corner[2] = (longest + 2) % 3;
	const double *a = node_at(sb, tri[f->corner[0]]), *b = node_at(sb, tri[f->corner[1]]),
	             *apex = node_at(sb, tri[f->corner[2]]);
	f->length = sqrt(best);
	f->rows = f->cols = 0;
	f->row_height = sb->spacing * sqrt(3.0) / 2.0;
	memcpy(f->o, a, sizeof f->o);
	if (!(f->length > 0.0))
		return 0;
	double ap[3];
	for (int ax = 0; ax < 3; ++ax) {
		f->u[ax] = (b[ax] - a[ax]) / f->length;
		ap[ax] = apex[ax] - a[ax];
	}
	f->apex_u = ap[0] * f->u[0] + ap[1] * f->u[1] + ap[2] * f->u[2];
	for (int ax = 0; ax < 3; ++ax)
		f->v[ax] = ap[ax] - f->apex_u * f->u[ax];
	f->height = sqrt(f->v[0] * f->v[0] + f->v[1] * f->v[1] + f->v[2] * f->v[2]);
	if (!(f->height > 1e-9 * f->length))
		return 0;
	for (int ax = 0; ax < 3; ++ax)
		f->v[ax] /= f->height;
	double rows = floor(f->height / f->row_height), cols = floor(f->length / sb->spacing) + 1.0;
	if (rows < 1.0)
		return 0;
	// A triangle ~10^4 spacings across would need a slot table of gigabytes: no lattice, its
	// interior is left to fill_holes (coarsely: SAMPLES_MAX, MAX_FILL_POINTS).
	if (rows * cols > 1e8)
		return 0;
	f->rows = (uint32_t)rows, f->cols = (uint32_t)cols;
	return 1;
}

// Is the lattice point (u, v) of frame f inside its triangle, clear of the edge lines and of the
// points on the edges? Signed distances to the two slanted edges from their lines in the (u, v) plane.
static int lattice_kept(const surface_build *sb, uint32_t t, const tri_frame *f, double u, double v)
{
	const double s = sb->spacing, edge_gap = EDGE_CLEARANCE * s, point_gap2 = POINT_CLEARANCE * POINT_CLEARANCE * s * s;
	if (v < edge_gap)
		return 0;
	// Left edge from (0, 0) to (apex_u, height); right edge from (length, 0) to (apex_u, height).
	double left = hypot(f->apex_u, f->height), right = hypot(f->length - f->apex_u, f->height);
	double d_left = (f->height * u - f->apex_u * v) / left;
	double d_right = (f->height * (f->length - u) - (f->length - f->apex_u) * v) / right;
	if (d_left < edge_gap || d_right < edge_gap)
		return 0;
	double x[3];
	frame_point(f, u, v, x);
	for (int k = 0; k < 3; ++k) {
		uint32_t along;
		if (nearest_on_edge(sb, &sb->edges[sb->triangle_edges[3 * (size_t)t + (size_t)k]], x, &along) < point_gap2)
			return 0;
	}
	return 1;
}

// The pseudo-particle of triangle t nearest to x (its vertices, edge points and lattice points near
// x), and the squared distance.
static uint32_t nearest_point(const surface_build *sb, uint32_t t, const double x[3], double *out_d2)
{
	uint32_t best = UINT32_MAX;
	double best_d2 = INFINITY;
	for (int k = 0; k < 3; ++k) {
		const surface_edge *e = &sb->edges[sb->triangle_edges[3 * (size_t)t + (size_t)k]];
		uint32_t along;
		nearest_on_edge(sb, e, x, &along);
		// The nearest by projection, and its neighbours (the projection rounds along the line only).
		for (uint32_t j = along > 0 ? along - 1 : 0; j <= along + 1 && j <= e->segments; ++j) {
			double y[3];
			uint32_t b = edge_point(sb, e, j, y);
			double d2 = dist2(x, y);
			if (d2 < best_d2)
				best_d2 = d2, best = b;
		}
	}
	const tri_frame *f = &sb->frames[t];
	if (f->rows > 0) {
		double d[3] = { x[0] - f->o[0], x[1] - f->o[1], x[2] - f->o[2] };
		double u = d[0] * f->u[0] + d[1] * f->u[1] + d[2] * f->u[2], v = d[0] * f->v[0] + d[1] * f->v[1] + d[2] * f->v[2];
		long row = (long)floor(v / f->row_height + 0.5);
		for (long r = row - 1; r <= row + 1; ++r) {
			if (r < 1 || r > (long)f->rows)
				continue;
			long col = (long)floor(u / sb->spacing - 0.5 * (double)(r & 1) + 0.5);
			for (long q = col - 1; q <= col + 1; ++q) {
				if (q < 0 || q >= (long)f->cols)
					continue;
				uint32_t b = sb->slots[f->slot_first + (size_t)(r - 1) * f->cols + (size_t)q];
				if (b == UINT32_MAX)
					continue;
				double y[3];
				frame_point(f, lattice_u(sb->spacing, (uint32_t)r, (uint32_t)q), (double)r * f->row_height, y);
				double d2 = dist2(x, y);
				if (d2 < best_d2)
					best_d2 = d2, best = b;
			}
		}
	}
	for (size_t q = f->fill_first; q < f->fill_first + f->fill_count; ++q) {
		double d2 = dist2(x, sb->fill_x + 3 * q);
		if (d2 < best_d2)
			best_d2 = d2, best = sb->fill_point[q];
	}
	*out_d2 = best_d2;
	return best;
}

// The sub-triangles of triangle t for the hole search and the shares: n x n similar ones, about
// SAMPLES_PER_SPACING per lattice spacing along the longest edge; sample q (0 .. n^2 - 1) has the
// centroid with barycentric weights (1 - a - b, a, b).
static int sample_count_along(const surface_build *sb, uint32_t t)
{
	double n = ceil(SAMPLES_PER_SPACING * sb->frames[t].length / sb->spacing);
	return n < 1.0 ? 1 : n > SAMPLES_MAX ? SAMPLES_MAX : (int)n;
}

// Per sample: barycentric weights a, b of nodes 1, 2 (1 - a - b on node 0), the rest position, and
// the squared distance to the nearest pseudo-particle.
#define SAMPLE_STRIDE 6

// The samples of triangle t in a fixed order: rows i of up sub-triangles (i, j), (i+1, j), (i, j+1)
// in units of 1/n, each followed by the down one beside it; their centroids.
static size_t make_samples(const surface_build *sb, uint32_t t, double *sample)
{
	const int n = sample_count_along(sb, t);
	const uint32_t *tri = sb->triangles + 3 * (size_t)t;
	const double *p[3] = { node_at(sb, tri[0]), node_at(sb, tri[1]), node_at(sb, tri[2]) };
	size_t q = 0;
	for (int i = 0; i < n; ++i)
		for (int j = 0; i + j < n; ++j)
			for (int down = 0; down < 2; ++down) {
				if (down && i + j > n - 2)
					continue;
				double *smp = sample + SAMPLE_STRIDE * q++;
				double a = down ? (i + 2.0 / 3.0) / n : (i + 1.0 / 3.0) / n;
				double b = down ? (j + 2.0 / 3.0) / n : (j + 1.0 / 3.0) / n;
				smp[0] = a, smp[1] = b;
				for (int ax = 0; ax < 3; ++ax)
					smp[2 + ax] = (1.0 - a - b) * p[0][ax] + a * p[1][ax] + b * p[2][ax];
			}
	return q;
}

static double triangle_area(const surface_build *sb, uint32_t t)
{
	const uint32_t *tri = sb->triangles + 3 * (size_t)t;
	const double *p[3] = { node_at(sb, tri[0]), node_at(sb, tri[1]), node_at(sb, tri[2]) };
	double e1[3], e2[3];
	for (int ax = 0; ax < 3; ++ax)
		e1[ax] = p[1][ax] - p[0][ax], e2[ax] = p[2][ax] - p[0][ax];
	double cr[3] = { e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0] };
	return 0.5 * sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
}

// Room in sb->area for every pseudo-particle of the surface so far (new ones at zero area).
static int reserve_area(coupling_state *c, surface_build *sb)
{
	size_t n = c->count - sb->first;
	if (n <= sb->area_capacity)
		return 1;
	size_t cap = grown_capacity(sb->area_capacity, n);
	double *grown = hsph__mem_realloc(sb->area, cap * sizeof *grown);
	if (grown == NULL)
		return 0;
	memset(grown + sb->area_capacity, 0, (cap - sb->area_capacity) * sizeof *grown);
	sb->area = grown;
	sb->area_capacity = cap;
	return 1;
}

// Fill the holes of triangle t (after its lattice) by farthest-point insertion over its samples,
// then give each sample's area to the point nearest to it: a Voronoi share of the rest area, so the
// shares partition it exactly. Only the triangle's own points compete (its vertices, edge points,
// lattice and fillers): all exist once the triangle is done.
static int fill_holes(coupling_state *c, surface_build *sb, uint32_t t, uint32_t mesh)
{
	tri_frame *f = &sb->frames[t];
	f->fill_first = sb->fill_count;
	f->fill_count = 0;
	double *const smp = sb->sample;
	const size_t samples = make_samples(sb, t, smp);
	for (size_t q = 0; q < samples; ++q)
		sb->sample_nearest[q] = nearest_point(sb, t, smp + SAMPLE_STRIDE * q + 2, &smp[SAMPLE_STRIDE * q + 5]);
	const double gap2 = FILL_GAP * FILL_GAP * sb->spacing * sb->spacing;
	for (;;) {
		size_t far = 0;
		for (size_t q = 1; q < samples; ++q)
			if (smp[SAMPLE_STRIDE * q + 5] > smp[SAMPLE_STRIDE * far + 5])
				far = q;
		if (!(smp[SAMPLE_STRIDE * far + 5] > gap2) || f->fill_count == MAX_FILL_POINTS)
			break;
		if (sb->fill_count == sb->fill_capacity) {
			size_t cap = sb->fill_capacity ? 2 * sb->fill_capacity : 256;
			uint32_t *fp = hsph__mem_realloc(sb->fill_point, cap * sizeof *fp);
			if (fp == NULL)
				return 0;
			sb->fill_point = fp;
			double *fx = hsph__mem_realloc(sb->fill_x, 3 * cap * sizeof *fx);
			if (fx == NULL)
				return 0;
			sb->fill_x = fx;
			sb->fill_capacity = cap;
		}
		const double *a = smp + SAMPLE_STRIDE * far, bw[3] = { 1.0 - a[0] - a[1], a[0], a[1] };
		double x[3];
		memcpy(x, a + 2, sizeof x);
		const uint32_t b = (uint32_t)c->count;
		sb->fill_point[sb->fill_count] = b;
		memcpy(sb->fill_x + 3 * sb->fill_count, x, sizeof x);
		sb->fill_count++;
		f->fill_count++;
		if (!add_point(c, mesh, sb->triangles + 3 * (size_t)t, bw))
			return 0;
		// The filler is the last candidate nearest_point looks at: nearer only when strictly nearer.
		for (size_t q = 0; q < samples; ++q) {
			double d2 = dist2(x, smp + SAMPLE_STRIDE * q + 2);
			if (d2 < smp[SAMPLE_STRIDE * q + 5])
				smp[SAMPLE_STRIDE * q + 5] = d2, sb->sample_nearest[q] = b;
		}
	}
	if (!reserve_area(c, sb))
		return 0;
	const double piece = triangle_area(sb, t) / (double)samples;
	for (size_t q = 0; q < samples; ++q)
		sb->area[sb->sample_nearest[q] - sb->first] += piece;
	return 1;
}

// Vertices, edges and lattices of surface m as pseudo-particles; their shares are set afterwards.
static int place_surface_points(coupling_state *c, surface_build *sb, uint32_t mesh)
{
	const uint32_t *tris = sb->triangles;
	const size_t corners = 3 * (size_t)sb->triangle_count;
	uint32_t nodes = 0;
	for (size_t q = 0; q < corners; ++q)
		nodes = tris[q] + 1 > nodes ? tris[q] + 1 : nodes;
	sb->vertex_point = hsph__mem_alloc((nodes ? nodes : 1) * sizeof *sb->vertex_point);
	edge_key *keys = hsph__mem_alloc((corners ? corners : 1) * sizeof *keys);
	sb->triangle_edges = hsph__mem_alloc((corners ? corners : 1) * sizeof *sb->triangle_edges);
	sb->frames = hsph__mem_alloc((sb->triangle_count ? sb->triangle_count : 1) * sizeof *sb->frames);
	if (!sb->vertex_point || !keys || !sb->triangle_edges || !sb->frames) {
		hsph__mem_free(keys);
		return 0;
	}
	// Vertices, in node order.
	for (uint32_t n = 0; n < nodes; ++n)
		sb->vertex_point[n] = UINT32_MAX;
	for (size_t q = 0; q < corners; ++q)
		sb->vertex_point[tris[q]] = 0;
	for (uint32_t n = 0; n < nodes; ++n) {
		if (sb->vertex_point[n] == UINT32_MAX)
			continue;
		const uint32_t on[3] = { n, n, n };
		const double bw[3] = { 1.0, 0.0, 0.0 };
		sb->vertex_point[n] = (uint32_t)c->count;
		if (!add_point(c, mesh, on, bw)) {
			hsph__mem_free(keys);
			return 0;
		}
	}
	// Unique edges, in (lo, hi) order.
	for (uint32_t t = 0; t < sb->triangle_count; ++t)
		for (uint32_t k = 0; k < 3; ++k) {
			uint32_t a = tris[3 * (size_t)t + k], b = tris[3 * (size_t)t + (k + 1) % 3];
			edge_key e = { a < b ? a : b, a < b ? b : a, t, k };
			keys[3 * (size_t)t + k] = e;
		}
	qsort(keys, corners, sizeof *keys, edge_key_cmp);
	size_t unique = 0;
	for (size_t q = 0; q < corners; ++q)
		unique += q == 0 || keys[q].lo != keys[q - 1].lo || keys[q].hi != keys[q - 1].hi;
	sb->edges = hsph__mem_alloc((unique ? unique : 1) * sizeof *sb->edges);
	if (sb->edges == NULL) {
		hsph__mem_free(keys);
		return 0;
	}
	sb->edge_count = 0;
	for (size_t q = 0; q < corners; ++q) {
		if (q == 0 || keys[q].lo != keys[q - 1].lo || keys[q].hi != keys[q - 1].hi) {
			surface_edge *e = &sb->edges[sb->edge_count++];
			e->lo = keys[q].lo, e->hi = keys[q].hi;
			double segments = ceil(sqrt(dist2(node_at(sb, e->lo), node_at(sb, e->hi))) / sb->spacing);
			e->segments = segments < 1.0 ? 1u : segments > 1e6 ? 1000000u : (uint32_t)segments;
			e->first = (uint32_t)c->count;
			for (uint32_t k = 1; k < e->segments; ++k) {
				double t = (double)k / e->segments, x[3];
				const uint32_t on[3] = { e->lo, e->hi, e->lo };
				const double bw[3] = { 1.0 - t, t, 0.0 };
				edge_point(sb, e, k, x);
				if (!add_point(c, mesh, on, bw)) {
					hsph__mem_free(keys);
					return 0;
				}
			}
		}
		sb->triangle_edges[3 * (size_t)keys[q].tri + keys[q].corner] = sb->edge_count - 1;
	}
	hsph__mem_free(keys);
	// The lattices, triangle by triangle.
	size_t slots = 0;
	for (uint32_t t = 0; t < sb->triangle_count; ++t) {
		make_frame(sb, t, &sb->frames[t]);
		sb->frames[t].slot_first = slots;
		slots += (size_t)sb->frames[t].rows * sb->frames[t].cols;
	}
	size_t samples = 1; // the most samples of one triangle
	for (uint32_t t = 0; t < sb->triangle_count; ++t) {
		size_t n = (size_t)sample_count_along(sb, t);
		samples = n * n > samples ? n * n : samples;
	}
	sb->slots = hsph__mem_alloc((slots ? slots : 1) * sizeof *sb->slots);
	sb->sample = hsph__mem_alloc(SAMPLE_STRIDE * samples * sizeof *sb->sample);
	sb->sample_nearest = hsph__mem_alloc(samples * sizeof *sb->sample_nearest);
	if (sb->slots == NULL || sb->sample == NULL || sb->sample_nearest == NULL)
		return 0;
	sb->slot_count = slots;
	for (uint32_t t = 0; t < sb->triangle_count; ++t) {
		const tri_frame *f = &sb->frames[t];
		const uint32_t *tri = tris + 3 * (size_t)t;
		for (uint32_t row = 0; row < f->rows; ++row)
			for (uint32_t col = 0; col < f->cols; ++col) {
				uint32_t *slot = &sb->slots[f->slot_first + (size_t)row * f->cols + col];
				double u = lattice_u(sb->spacing, row + 1, col), v = (double)(row + 1) * f->row_height;
				*slot = UINT32_MAX;
				if (!lattice_kept(sb, t, f, u, v))
					continue;
				// Barycentric weights: v / height on the apex, the rest split along the base.
				double bw[3], w_apex = v / f->height, along = (u - f->apex_u * w_apex) / f->length;
				bw[f->corner[2]] = w_apex;
				bw[f->corner[1]] = along;
				bw[f->corner[0]] = 1.0 - w_apex - along;
				*slot = (uint32_t)c->count;
				if (!add_point(c, mesh, tri, bw))
					return 0;
			}
		if (!fill_holes(c, sb, t, mesh))
			return 0;
	}
	return 1;
}

// The pseudo-particles of surface k and their shares (fluid particles each stands for).
static int build_surface(coupling_state *c, const surface_ref *m, uint32_t k, double spacing, double per_area)
{
	surface_build sb;
	memset(&sb, 0, sizeof sb);
	sb.x0 = m->x0;
	sb.triangles = m->triangles;
	sb.triangle_count = m->triangle_count;
	sb.spacing = spacing * LATTICE_SPACING;
	sb.first = (uint32_t)c->count;
	int ok = place_surface_points(c, &sb, k) && reserve_area(c, &sb);
	if (ok)
		for (size_t b = sb.first; b < c->count; ++b)
			c->share[b] = (float)(sb.area[b - sb.first] * per_area);
	free_build(&sb);
	return ok;
}

// The surfaces in index order: the world's meshes, then the host's surfaces.
static int collect_surfaces(hsph_world *w, coupling_state *c)
{
	uint32_t n = c->mesh_count + c->host_count;
	// Refreshed every step (the meshes' arrays may have moved), reallocated only when the count grows:
	// no allocation in a steady step (tests/soak: the one allocation per step was this).
	if (c->refs == NULL || n > c->ref_capacity) {
		surface_ref *grown = hsph__mem_realloc(c->refs, (n ? n : 1) * sizeof *grown);
		if (grown == NULL)
			return 0;
		c->refs = grown;
		c->ref_capacity = n;
	}
	surface_ref *refs = c->refs;
	c->ref_count = n;
	for (uint32_t k = 0; k < c->mesh_count; ++k) {
		fem_mesh *m = w->meshes[k];
		surface_ref r = { m->x0, m->x, m->v, m->f_ext, m->triangles, m->triangle_count, m->name, &c->meshes[k],
			              (uint32_t)m->node_count };
		refs[k] = r;
	}
	for (uint32_t k = 0; k < c->host_count; ++k) {
		host_surface *hs = &c->hosts[k];
		surface_ref r = { hs->x0, hs->x, hs->v, hs->force, hs->triangles, hs->triangle_count, hs->name, &hs->cfg,
			              hs->vertex_count };
		refs[c->mesh_count + k] = r;
	}
	return 1;
}

static hsph_result rebuild(hsph_world *w, coupling_state *c)
{
	c->count = 0;
	if (!collect_surfaces(w, c))
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	for (uint32_t k = 0; k < c->ref_count; ++k) {
		const surface_ref *m = &c->refs[k];
		mesh_coupling *mc = m->cfg;
		mc->first = (uint32_t)c->count;
		float spacing = mc->def.pseudo_spacing * w->sph.dx;
		float per_area = (float)hsph__coupling_wall_density_per_area(&w->sph, mc->def.pseudo_spacing);
		if (!mc->def.wall_density)
			per_area = 1.0f / (w->sph.dx * w->sph.dx); // one fluid particle per dx^2 for the other forces
		if (!build_surface(c, m, k, spacing, per_area))
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the pseudo-particles of mesh %s",
			                       m->name);
		mc->count = (uint32_t)(c->count - mc->first);
		apply_wounds(c, k);
	}
	for (size_t b = 0; b < c->count; ++b) {
		const hsph_coupling_def *d = &c->refs[c->mesh[b]].cfg->def;
		c->density_share[b] = d->wall_density ? c->share[b] : 0.0f;
		float *par = c->rec_par + 4 * b; // (pair_forces4)
		par[0] = c->share[b] * d->repulsion;
		par[1] = d->adhesion;
		par[2] = c->share[b] * d->friction;
		par[3] = d->wall_density ? 2.0f * c->share[b] : 0.0f;
	}
	c->dirty = 0;
	c->placed = 0;
	c->positions_valid = 0;
	c->cache_valid = 0;
	return HSPH_OK;
}

// Changes whenever a surface may have moved: a mesh step or a host surface update.
static uint64_t placement_version(const hsph_world *w, const coupling_state *c)
{
	uint64_t v = c->host_updates;
	for (uint32_t k = 0; k < w->mesh_count; ++k)
		v += w->meshes[k]->step_count;
	return v;
}

// ---------------------------------------------------------------------------------------------------
// A step

// Coarse cell coordinate of p on axis a, clamped into the grid.
static int coarse_coord(const coupling_state *c, const float p[3], int a)
{
	// Compared in float before the conversion (a NaN or huge coordinate must not overflow the int);
	// truncation is floor for t >= 0, and cheaper than floorf without SSE4.1.
	float t = (p[a] - c->coarse_origin[a]) * c->coarse_inv;
	if (!(t >= 0.0f))
		return 0;
	return t >= (float)(c->coarse_dims[a] - 1) ? c->coarse_dims[a] - 1 : (int)t;
}

static int pair_push(pair_buffer *pb, uint32_t b, uint32_t i);

// Distance from t to the slab of coarse cell k along axis a; the border cells also hold what lies
// beyond them (coarse_coord clamps), so their slabs are open towards the outside.
static float coarse_slab_distance(const coupling_state *c, int a, int k, float t)
{
	const float side = c->coarse_side;
	float lo = k == 0 ? -INFINITY : c->coarse_origin[a] + (float)k * side;
	float hi = k == c->coarse_dims[a] - 1 ? INFINITY : c->coarse_origin[a] + (float)(k + 1) * side;
	return t < lo ? lo - t : (t > hi ? t - hi : 0.0f);
}

// Sort the active pseudo-particles into coarse cells (counting sort: stable, serial, deterministic).
// 0 when the domain needs too many cells or memory is short (the caller falls back).
static int sort_pseudo(hsph_world *w, coupling_state *c)
{
	// Cells of h / 2: the rows within reach of a fluid particle, each cut to the x span a sphere of
	// radius h leaves in it, read ~3x fewer candidates than the 27 cells of side h (measured on
	// scenes/vessel_flow.ini: see fluid_find_range).
	const float side = 0.5f * w->sph.h;
	size_t cells = 1;
	for (int a = 0; a < 3; ++a) {
		c->coarse_origin[a] = w->def.domain_min[a] - side;
		int n = (int)ceilf((w->def.domain_max[a] - w->def.domain_min[a]) / side) + 3;
		c->coarse_dims[a] = n;
		cells *= (size_t)n;
	}
	c->coarse_inv = 1.0f / side;
	c->coarse_side = side;
	if (cells > ((size_t)1 << 24))
		return 0;
	if (cells + 1 > c->coarse_capacity) {
		uint32_t *cs = hsph__mem_realloc(c->cell_start, (cells + 1) * sizeof *cs);
		if (cs == NULL)
			return 0;
		c->cell_start = cs;
		c->coarse_capacity = cells + 1;
	}
	if (c->count > c->items_capacity) {
		uint32_t *items = hsph__mem_realloc(c->cell_items, c->count * sizeof *items);
		if (items == NULL)
			return 0;
		c->cell_items = items;
		uint32_t *pc = hsph__mem_realloc(c->pseudo_cell, c->count * sizeof *pc);
		if (pc == NULL)
			return 0;
		c->pseudo_cell = pc;
		float *xyz[3] = { c->cell_x, c->cell_y, c->cell_z };
		for (int a = 0; a < 3; ++a) {
			float *grown = hsph__mem_realloc(xyz[a], c->count * sizeof *grown);
			if (grown == NULL)
				return 0;
			xyz[a] = grown;
			c->cell_x = xyz[0], c->cell_y = xyz[1], c->cell_z = xyz[2];
		}
		c->items_capacity = c->count;
	}
	c->coarse_cells = cells;
	memset(c->cell_start, 0, (cells + 1) * sizeof *c->cell_start);
	for (size_t b = 0; b < c->count; ++b) {
		if (!c->active[b]) {
			c->pseudo_cell[b] = UINT32_MAX;
			continue;
		}
		const float *p = c->rec_pos + 4 * b;
		int k[3] = { coarse_coord(c, p, 0), coarse_coord(c, p, 1), coarse_coord(c, p, 2) };
		uint32_t cell = (uint32_t)(((size_t)k[2] * (size_t)c->coarse_dims[1] + (size_t)k[1]) * (size_t)c->coarse_dims[0] +
		                           (size_t)k[0]);
		c->pseudo_cell[b] = cell;
		c->cell_start[cell + 1]++;
	}
	for (size_t k = 0; k < cells; ++k)
		c->cell_start[k + 1] += c->cell_start[k];
	// Each pseudo-particle goes to its cell's next free slot, in index order; cell_start[k] then
	// stands at the start of cell k + 1, so shift the table back by one cell afterwards.
	for (size_t b = 0; b < c->count; ++b)
		if (c->pseudo_cell[b] != UINT32_MAX) {
			uint32_t e = c->cell_start[c->pseudo_cell[b]]++;
			c->cell_items[e] = (uint32_t)b;
			c->cell_x[e] = c->rec_pos[4 * b];
			c->cell_y[e] = c->rec_pos[4 * b + 1];
			c->cell_z[e] = c->rec_pos[4 * b + 2];
		}
	for (size_t k = cells; k > 0; --k)
		c->cell_start[k] = c->cell_start[k - 1];
	c->cell_start[0] = 0;
	return 1;
}

static int pair_reserve(pair_buffer *pb, size_t needed)
{
	if (needed <= pb->capacity)
		return 1;
	size_t cap = grown_capacity(pb->capacity, needed);
	uint32_t *nb = hsph__mem_realloc(pb->b, cap * sizeof *nb);
	if (nb == NULL)
		return 0;
	pb->b = nb;
	uint32_t *ni = hsph__mem_realloc(pb->i, cap * sizeof *ni);
	if (ni == NULL)
		return 0;
	pb->i = ni;
	pb->capacity = cap;
	return 1;
}

static int reserve_cache(pair_cache *pc, size_t n, int chunks)
{
	if (chunks > pc->list_count) {
		skin_list *grown = hsph__mem_realloc(pc->lists, (size_t)chunks * sizeof *grown);
		if (grown == NULL)
			return 0;
		for (int k = pc->list_count; k < chunks; ++k)
			memset(&grown[k], 0, sizeof grown[k]);
		pc->lists = grown;
		pc->list_count = chunks;
	}
	if (n <= pc->capacity)
		return 1;
	size_t cap = grown_capacity(pc->capacity, n);
	uint32_t **u[4] = { &pc->id, &pc->first, &pc->count, &pc->chunk };
	for (int k = 0; k < 4; ++k) {
		uint32_t *grown = hsph__mem_realloc(*u[k], cap * sizeof *grown);
		if (grown == NULL)
			return 0;
		*u[k] = grown;
	}
	float *ref = hsph__mem_realloc(pc->ref, 3 * cap * sizeof *ref);
	if (ref == NULL)
		return 0;
	pc->ref = ref;
	double *travel = hsph__mem_realloc(pc->travel, cap * sizeof *travel);
	if (travel == NULL)
		return 0;
	pc->travel = travel;
	pc->capacity = cap;
	return 1;
}

// Search pass of fluid particle q: the pseudo-particles within `reach` in the coarse cells around
// it, in cell order, appended to out from n on as their cell slots (the caller turns them into
// pseudo-particle indices). The distance loop reads the cell-sorted copies of the positions and
// appends every candidate, advancing only past those in reach: branch-free, so it vectorises -- on
// scenes/vessel_flow.ini ~10 candidates are read per pair found, and the branchy loop that pushed
// pair by pair was a quarter of the whole step (perf, 1 thread). Returns the new count, or
// SIZE_MAX when memory ran out.
static size_t search_cells(const coupling_state *c, skin_list *out, size_t n, const float q[3], float reach)
{
	const int *dims = c->coarse_dims;
	const float *restrict cx = c->cell_x, *restrict cy = c->cell_y, *restrict cz = c->cell_z;
	const float reach2 = reach * reach;
	const f4 reach2_4 = f4_set1(reach2);
	const f4 qx = f4_set1(q[0]), qy = f4_set1(q[1]), qz = f4_set1(q[2]);
	const int span = (int)ceilf(reach * c->coarse_inv); // cells of h / 2: 3 for a reach up to 1.5 h
	int k[3] = { coarse_coord(c, q, 0), coarse_coord(c, q, 1), coarse_coord(c, q, 2) };
	for (int z = k[2] > span ? k[2] - span : 0; z <= k[2] + span && z < dims[2]; ++z) {
		float dz = coarse_slab_distance(c, 2, z, q[2]);
		for (int y = k[1] > span ? k[1] - span : 0; y <= k[1] + span && y < dims[1]; ++y) {
			float dy = coarse_slab_distance(c, 1, y, q[1]);
			float rest = reach2 - dy * dy - dz * dz;
			if (!(rest > 0.0f))
				continue; // no cell of this row comes within reach
			// The cells of a row are contiguous in cell_items; only those that the sphere reaches
			// in this row are read.
			float rx = sqrtf(rest);
			const float lo[3] = { q[0] - rx, 0.0f, 0.0f }, hi[3] = { q[0] + rx, 0.0f, 0.0f };
			int x0 = coarse_coord(c, lo, 0), x1 = coarse_coord(c, hi, 0);
			size_t row = ((size_t)z * (size_t)dims[1] + (size_t)y) * (size_t)dims[0];
			uint32_t e0 = c->cell_start[row + (size_t)x0], e1 = c->cell_start[row + (size_t)x1 + 1];
			if (e1 == e0)
				continue;
			if (!hsph__mem_reserve_u32(&out->b, &out->capacity, n + (e1 - e0)))
				return SIZE_MAX;
			uint32_t *restrict out_b = out->b;
			uint32_t e = e0;
			// Four candidates at a time (simd.h), the same test as the scalar tail.
			for (; e + SIMD_LANES <= e1; e += SIMD_LANES) {
				f4 ex = f4_sub(qx, f4_load(cx + e)), ey = f4_sub(qy, f4_load(cy + e));
				f4 ez = f4_sub(qz, f4_load(cz + e));
				f4 r2 = f4_add(f4_add(f4_mul(ex, ex), f4_mul(ey, ey)), f4_mul(ez, ez));
				n = simd_append_run(out_b, n, e, (unsigned)f4_movemask(f4_less(r2, reach2_4)));
			}
			for (; e < e1; ++e) {
				float ex = q[0] - cx[e], ey = q[1] - cy[e], ez = q[2] - cz[e];
				out_b[n] = e;
				n += (size_t)(ex * ex + ey * ey + ez * ez < reach2);
			}
		}
	}
	return n;
}

// The pairs of fluid particles [begin, end) within h, in fluid order, and the wall's share of each
// one's density (wall_delta, summed in pair order).
//
// They come from each particle's skin list: the pseudo-particles within h (1 + COUPLING_SKIN) of
// where it was at its last search. It keeps that list while |x - x_search| + (pseudo_travel -
// pseudo_travel_search) < COUPLING_SKIN h: a pseudo-particle within h now was then within h + |x -
// x_search| + its own displacement < h (1 + skin) of the particle, so it is in the list. The
// particle is found again through ps->origin, its index at the last step carried through every sort
// and compaction since, and its id must match (a particle added since has none). Near a no-slip
// wall the fluid is slow: on scenes/vessel_flow.ini 98.6 % of the particles keep their lists in
// a step, and the search had been a third of the step. Only the pairs within h go on to the forces.
static void fluid_find_range(void *context, size_t begin, size_t end, int chunk)
{
	void **ctx = context;
	const hsph_world *w = ctx[0];
	coupling_state *c = ctx[1];
	particle_store *ps = (particle_store *)&w->particles;
	pair_buffer *pb = &c->chunk_pairs[chunk];
	pb->count = 0;
	pb->failed = 0;
	pb->density = 0;
	pb->searched = 0;
	const float h = w->sph.h, h2 = w->sph.h2, reach = h * (1.0f + COUPLING_SKIN), skin = COUPLING_SKIN * h;
	const int poly6 = w->sph.density_kernel == HSPH_DENSITY_POLY6;
	const f4 h2_4 = f4_set1(h2), zero4 = f4_zero();
	const pair_cache *old = &c->caches[c->cache_from];
	pair_cache *next = &c->caches[1 - c->cache_from];
	skin_list *out = &next->lists[chunk];
	out->count = 0;
	const double travel = c->pseudo_travel;
	for (size_t i = begin; i < end; ++i) {
		const float q[3] = { ps->x[i], ps->y[i], ps->z[i] };
		const f4 qx4 = f4_set1(q[0]), qy4 = f4_set1(q[1]), qz4 = f4_set1(q[2]);
		const size_t first = out->count;
		size_t m = first;
		uint32_t j = c->cache_valid ? ps->origin[i] : UINT32_MAX;
		int keep = j < c->cache_count && old->id[j] == ps->id[i];
		if (keep) {
			const float *r = old->ref + 3 * (size_t)j;
			float dx = q[0] - r[0], dy = q[1] - r[1], dz = q[2] - r[2];
			keep = (double)sqrtf(dx * dx + dy * dy + dz * dz) + (travel - old->travel[j]) < (double)skin;
		}
		if (keep) {
			uint32_t count = old->count[j];
			if (!hsph__mem_reserve_u32(&out->b, &out->capacity, m + count)) {
				pb->failed = 1;
				return;
			}
			if (count > 0) // (an empty list may have no buffer at all)
				memcpy(out->b + m, old->lists[old->chunk[j]].b + old->first[j], count * sizeof *out->b);
			m += count;
			memcpy(next->ref + 3 * i, old->ref + 3 * (size_t)j, 3 * sizeof *next->ref);
			next->travel[i] = old->travel[j];
		} else {
			m = search_cells(c, out, m, q, reach);
			pb->searched++;
			if (m == SIZE_MAX) {
				pb->failed = 1;
				return;
			}
			for (size_t e = first; e < m; ++e)
				out->b[e] = c->cell_items[out->b[e]];
			memcpy(next->ref + 3 * i, q, 3 * sizeof *next->ref);
			next->travel[i] = travel;
		}
		out->count = m;
		next->id[i] = ps->id[i];
		next->chunk[i] = (uint32_t)chunk;
		next->first[i] = (uint32_t)first;
		next->count[i] = (uint32_t)(m - first);
		ps->origin[i] = (uint32_t)i;
		// The pairs within h, and the density share.
		size_t n = pb->count;
		if (!pair_reserve(pb, n + (m - first) + SIMD_LANES)) {
			pb->failed = 1;
			return;
		}
		// Four entries at a time (simd.h), branch-free (about half the skin list is within h): those
		// within h are appended (simd_append_kept), and every entry's share of the density is
		// computed, 0 beyond h and on surfaces without wall_density, and summed in lanes as the
		// fluid's density pass sums its list.
		f4 delta = zero4;
		unsigned density = 0;
		uint32_t *restrict out_b = pb->b, *restrict out_i = pb->i;
		const uint32_t *list = out->b + first;
		const uint32_t entries = (uint32_t)(m - first);
		for (uint32_t k = 0; k < entries; k += SIMD_LANES) {
			uint32_t bj[SIMD_LANES];
			f4 exists = simd_entries(list, k, entries, list[0], bj);
			f4 px, py, pz, dshare;
			f4_gather4(c->rec_pos, bj, &px, &py, &pz, &dshare);
			f4 dx = f4_sub(qx4, px), dy = f4_sub(qy4, py), dz = f4_sub(qz4, pz);
			f4 r2 = f4_add(f4_add(f4_mul(dx, dx), f4_mul(dy, dy)), f4_mul(dz, dz));
			f4 within = f4_and(f4_less(r2, h2_4), exists);
			f4 w_r = density_kernel_w4(&w->sph.kern, poly6, r2, f4_sqrt(r2));
			delta = f4_add(delta, f4_and(f4_mul(dshare, w_r), exists));
			density |= (unsigned)f4_movemask(f4_and(within, f4_less(zero4, dshare)));
			for (uint32_t l = 0; l < SIMD_LANES; ++l)
				out_i[n + l] = (uint32_t)i;
			n = simd_append_kept(out_b, n, bj, (unsigned)f4_movemask(within));
		}
		pb->density |= density != 0;
		ps->wall_delta[i] = f4_sum(delta);
		pb->count = n;
	}
}

typedef struct find_context {
	hsph_world *w;
	coupling_state *c;
	float reach;
} find_context;

static int pair_push(pair_buffer *pb, uint32_t b, uint32_t i)
{
	if (!pair_reserve(pb, pb->count + 1))
		return 0;
	pb->b[pb->count] = b;
	pb->i[pb->count] = i;
	pb->count++;
	return 1;
}

// Place the pseudo-particles of [begin, end) on their meshes and collect their fluid neighbours.
// The chunk also records the largest displacement^2 of its pseudo-particles since their last
// placement (for the pair cache), unless that placement was a build's (c->positions_valid == 0).
static void place_range(void *context, size_t begin, size_t end, int chunk)
{
	coupling_state *c = context;
	float moved2 = 0.0f;
	for (size_t b = begin; b < end; ++b) {
		const surface_ref *m = &c->refs[c->mesh[b]];
		double x[3] = { 0, 0, 0 }, v[3] = { 0, 0, 0 };
		for (int k = 0; k < 3; ++k) {
			size_t node = c->nodes[3 * b + (size_t)k];
			double wk = c->bary[3 * b + (size_t)k];
			for (int a = 0; a < 3; ++a) {
				x[a] += wk * m->x[3 * node + (size_t)a];
				v[a] += wk * m->v[3 * node + (size_t)a];
			}
		}
		float d2 = 0.0f;
		for (int a = 0; a < 3; ++a) {
			float d = (float)x[a] - c->rec_pos[4 * b + (size_t)a];
			d2 += d * d;
		}
		moved2 = c->positions_valid && d2 > moved2 ? d2 : moved2;
		for (int a = 0; a < 3; ++a) {
			c->rec_pos[4 * b + (size_t)a] = (float)x[a];
			c->rec_vel[4 * b + (size_t)a] = (float)v[a];
		}
		c->rec_pos[4 * b + 3] = c->density_share[b];
		c->rec_vel[4 * b + 3] = 0.0f;
	}
	c->place_max[(size_t)chunk * PLACE_STRIDE] = moved2;
}

// The fallback pair search: the fluid neighbours of pseudo-particles [begin, end) through the grid.
static void find_range(void *context, size_t begin, size_t end, int chunk)
{
	find_context *fc = context;
	hsph_world *w = fc->w;
	coupling_state *c = fc->c;
	const particle_store *ps = &w->particles;
	pair_buffer *pb = &c->chunk_pairs[chunk];
	pb->count = 0;
	pb->failed = 0;
	const float h2 = w->sph.h2;
	for (size_t b = begin; b < end; ++b) {
		if (!c->active[b] || ps->count == 0)
			continue;
		const float q[3] = { c->rec_pos[4 * b], c->rec_pos[4 * b + 1], c->rec_pos[4 * b + 2] };
		index_range ranges[GRID_MAX_RANGES];
		int nr = hsph__grid_ranges(&w->grid, q, fc->reach, ranges);
		for (int r = 0; r < nr; ++r) {
			for (uint32_t i = ranges[r].begin; i < ranges[r].end; ++i) {
				float dx = ps->x[i] - q[0], dy = ps->y[i] - q[1], dz = ps->z[i] - q[2];
				if (dx * dx + dy * dy + dz * dz < h2 && !pair_push(pb, (uint32_t)b, i)) {
					pb->failed = 1;
					return;
				}
			}
		}
	}
}

// Each chunk copies its pairs to their place in the merged list (in parallel: serial, the copy had
// been 2-3 % of a 2-thread vessel_flow step).
static void merge_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)begin;
	(void)end;
	coupling_state *c = context;
	const pair_buffer *pb = &c->chunk_pairs[chunk];
	if (pb->count == 0)
		return; // its arrays may not exist yet (memcpy must not see NULL)
	memcpy(c->pair_b + pb->offset, pb->b, pb->count * sizeof *pb->b);
	memcpy(c->pair_i + pb->offset, pb->i, pb->count * sizeof *pb->i);
}

hsph_result hsph__coupling_prepare(hsph_world *w)
{
	w->coupling_density = 0;
	if (w->mesh_count == 0 && w->coupling == NULL)
		return HSPH_OK;
	coupling_state *c = state_of(w);
	if (c == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	if (c->dirty) {
		hsph_result r = rebuild(w, c);
		if (r != HSPH_OK)
			return r;
	} else if (!collect_surfaces(w, c)) { // the meshes' arrays may have moved
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	}
	for (uint32_t k = 0; k < c->host_count; ++k)
		memset(c->hosts[k].force, 0, 3 * (size_t)c->hosts[k].vertex_count * sizeof(double));
	// Place the pseudo-particles; then find the pairs from the fluid side through the coarse cells,
	// or (a huge domain) from each pseudo-particle through the fluid grid.
	find_context fc = { w, c, w->sph.h + w->max_displacement };
	uint64_t version = placement_version(w, c);
	if (!c->placed || version != c->placed_version) {
		int place_chunks = hsph__parallel_chunk_count(c->count, w->workers);
		if (place_chunks > c->place_chunks) {
			float *pm = hsph__mem_realloc(c->place_max, (size_t)place_chunks * PLACE_STRIDE * sizeof *pm);
			if (pm == NULL)
				return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
			c->place_max = pm;
			c->place_chunks = place_chunks;
		}
		hsph__parallel_for(&w->exec, c->count, place_range, c);
		float moved2 = 0.0f;
		for (int k = 0; k < place_chunks; ++k)
			moved2 = c->place_max[(size_t)k * PLACE_STRIDE] > moved2 ? c->place_max[(size_t)k * PLACE_STRIDE] : moved2;
		if (!isfinite(moved2))
			c->cache_valid = 0; // (the recovery deals with a mesh gone bad)
		else
			c->pseudo_travel += sqrt((double)moved2);
		c->positions_valid = 1;
		c->use_cells = !c->force_fallback && sort_pseudo(w, c);
		c->placed = 1;
		c->placed_version = version;
	}
	size_t loop_count = c->use_cells ? w->particles.count : c->count;
	int chunks = hsph__parallel_chunk_count(loop_count, w->workers);
	if (chunks != c->chunks) {
		free_pairs(c);
		c->chunk_pairs = hsph__mem_calloc((size_t)chunks, sizeof *c->chunk_pairs);
		if (c->chunk_pairs == NULL)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling pairs");
		c->chunks = chunks;
	}
	if (c->use_cells) {
		if (!reserve_cache(&c->caches[1 - c->cache_from], w->particles.count, chunks))
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling's pair cache");
		void *ctx[2] = { w, c };
		hsph__parallel_for(&w->exec, w->particles.count, fluid_find_range, ctx);
	} else {
		// The grid was sorted at the last list build; particles have moved up to max_displacement since.
		hsph__parallel_for(&w->exec, c->count, find_range, &fc);
		c->cache_valid = 0;
	}
	size_t total = 0;
	for (int k = 0; k < chunks; ++k) {
		if (c->chunk_pairs[k].failed)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling pairs");
		total += c->chunk_pairs[k].count;
	}
	if (total > c->pair_capacity) {
		size_t cap = grown_capacity(c->pair_capacity, total);
		uint32_t *pb = hsph__mem_realloc(c->pair_b, cap * sizeof *pb);
		if (pb)
			c->pair_b = pb;
		uint32_t *pi = hsph__mem_realloc(c->pair_i, cap * sizeof *pi);
		if (pi)
			c->pair_i = pi;
		float *pf = hsph__mem_realloc(c->pair_force, 3 * cap * sizeof *pf);
		if (pf)
			c->pair_force = pf;
		if (!pb || !pi || !pf)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for %zu coupling pairs", total);
		c->pair_capacity = cap;
	}
	// Chunk order = fluid (or pseudo-particle) order: the same list for any thread count.
	c->pair_count = 0;
	c->searched = 0;
	int any = 0;
	for (int k = 0; k < chunks; ++k) {
		pair_buffer *pb = &c->chunk_pairs[k];
		c->searched += c->use_cells ? pb->searched : 0;
		pb->offset = c->pair_count;
		any |= c->use_cells && pb->density;
		c->pair_count += pb->count;
	}
	hsph__parallel_for(&w->exec, loop_count, merge_range, c);
	if (c->use_cells) { // fluid_find_range has summed the density share
		// This step's skin lists become the cache.
		c->cache_from = 1 - c->cache_from;
		c->cache_count = w->particles.count;
		c->cache_valid = 1;
		w->coupling_density = any;
		return HSPH_OK;
	}
	// The pseudo-particles' share of the fluid density (summed in pair order), from the density share
	// of their records (0 on surfaces without wall_density), as fluid_find_range takes it.
	particle_store *ps = &w->particles;
	if (ps->count > 0)
		memset(ps->wall_delta, 0, ps->count * sizeof *ps->wall_delta);
	const int poly6 = w->sph.density_kernel == HSPH_DENSITY_POLY6;
	for (size_t p = 0; p < c->pair_count; ++p) {
		uint32_t b = c->pair_b[p], i = c->pair_i[p];
		const float *pos = c->rec_pos + 4 * (size_t)b;
		if (!(pos[3] > 0.0f))
			continue;
		float dx = ps->x[i] - pos[0], dy = ps->y[i] - pos[1], dz = ps->z[i] - pos[2];
		ps->wall_delta[i] += pos[3] * density_kernel_w(&w->sph.kern, poly6, sqrtf(dx * dx + dy * dy + dz * dz));
		any = 1;
	}
	w->coupling_density = any;
	return HSPH_OK;
}

typedef struct force_context {
	hsph_world *w;
	coupling_state *c;
	size_t upper;         // first pair of the reaction's upper half (pair_split(c, 2, 1))
	int inline_reaction;  // fluid_force_range sums the reaction (one chunk per half at most)
} force_context;

// Where part k of `parts` of the merged pairs (in fluid order) begins: at the first particle's run
// that starts at or after k / parts of the pairs. The force pass splits its work there rather than
// by fluid particles: a chunk near a wall has far more pairs than one in the middle of the lumen,
// and the thread with fewer waited for the other (perf: 8 % of a 2-thread vessel_flow step). Each
// particle's pairs stay in one part, so its sums are the same however the pairs are split.
static size_t pair_split(const coupling_state *c, int parts, int k)
{
	size_t p = c->pair_count * (size_t)k / (size_t)parts;
	while (p > 0 && p < c->pair_count && c->pair_i[p] == c->pair_i[p - 1])
		++p;
	return p;
}

// Force of pseudo-particle b on fluid particle i (N):
//   repulsion/adhesion  m_i A D phi(r) / r n,  phi = (r0/r)^4 - (r0/r)^2  (Lennard-Jones-like, r < r0),
//                       times adhesion (r_a - r)/(r_a - r0) for r0 <= r < r_a (phi < 0 there: attraction),
//   mirrored pressure   -2 A p_i V_i^2 grad W_spiky(r)          (the pair force of eq. 8's symmetric form
//                                                                with p_b = p_i, V_b = V_i),
//   friction            f A mu_i V_i^2 (v_b - v_i) lap W_visc(r) (eq. 10 with the wall's velocity),
// with A the share of the pseudo-particle (fluid particles it stands for) and n = (x_i - x_b) / r.
//
// Four pairs at a time (simd.h): the fluid particles' factors in lanes (one particle broadcast, or
// four gathered), the pseudo-particles' from their packed records (rec_par holds A repulsion,
// adhesion, A friction and 2 A where the wall adds to the density, else 0); masks stand for the
// formula's branches. Every factor that belongs to one side only is multiplied out once, per fluid
// particle or per pseudo-particle at the build, and the constants are broadcast once per chunk.
typedef struct fluid_lanes {
	f4 x, y, z, vx, vy, vz;
	f4 lj;       // m_i k: with A repulsion, D m_i A (k the fluid's stiffness, m^2/s^2)
	f4 pressure; // p_i V_i^2
	f4 viscous;  // mu_i V_i^2
} fluid_lanes;

typedef struct pair_constants {
	f4 r0, r_adhesion, min_r, h, inv_adhesion_width, spiky_grad, visc_lap;
} pair_constants;

static pair_constants pair_constants_of(const coupling_state *c, const sph_settings *s)
{
	pair_constants k = { f4_set1(c->r0), f4_set1(c->r_adhesion), f4_set1(1e-3f * c->r0), f4_set1(s->kern.h),
		                 f4_set1(c->inv_adhesion_width), f4_set1(s->kern.spiky_grad), f4_set1(s->kern.visc_lap) };
	return k;
}

// The fluid factors of particle i.
static void fluid_factors(const particle_store *ps, const sph_settings *s, size_t i, float out[3])
{
	const float vol = ps->vol[i];
	out[0] = s->phase_mass[ps->phase[i]] * s->stiffness;
	out[1] = ps->p[i] * vol * vol;
	out[2] = ps->mu[i] * vol * vol;
}

static inline void pair_forces4(const coupling_state *c, const pair_constants *k, const fluid_lanes *fl,
                                const uint32_t bj[SIMD_LANES], float fx[SIMD_LANES], float fy[SIMD_LANES],
                                float fz[SIMD_LANES])
{
	const f4 zero = f4_zero(), one = f4_set1(1.0f);
	f4 px, py, pz, vx, vy, vz, unused, lj_b, adhesion, friction, pressure_b;
	f4_gather4(c->rec_pos, bj, &px, &py, &pz, &unused);
	f4_gather4(c->rec_vel, bj, &vx, &vy, &vz, &unused);
	f4_gather4(c->rec_par, bj, &lj_b, &adhesion, &friction, &pressure_b);
	f4 dx = f4_sub(fl->x, px), dy = f4_sub(fl->y, py), dz = f4_sub(fl->z, pz);
	f4 r = f4_sqrt(f4_add(f4_add(f4_mul(dx, dx), f4_mul(dy, dy)), f4_mul(dz, dz)));
	// One division per pair: the five of the formulas as written were a third of the pair's cost.
	f4 inv_r = f4_div(one, f4_select(f4_less(k->min_r, r), r, k->min_r));
	// Lennard-Jones-like repulsion, times the adhesion factor beyond r0, within r_a.
	f4 q = f4_mul(k->r0, inv_r), q2 = f4_mul(q, q);
	f4 phi = f4_sub(f4_mul(q2, q2), q2);
	f4 phi_adhesion = f4_mul(f4_mul(phi, adhesion), f4_mul(f4_sub(k->r_adhesion, r), k->inv_adhesion_width));
	phi = f4_select(f4_less(r, k->r0), phi, phi_adhesion);
	f4 radial = f4_and(f4_mul(f4_mul(f4_mul(fl->lj, lj_b), phi), inv_r), f4_less(r, k->r_adhesion));
	// Mirrored pressure and friction (spiky dW/dr and the viscosity Laplacian, 0 beyond h).
	f4 d = f4_sub(k->h, r), inside = f4_less(zero, d);
	f4 dwdr = f4_and(f4_mul(f4_mul(k->spiky_grad, d), d), inside);
	radial = f4_sub(radial, f4_mul(f4_mul(pressure_b, fl->pressure), dwdr));
	f4 lap = f4_and(f4_mul(k->visc_lap, d), inside);
	f4 visc = f4_mul(f4_mul(friction, fl->viscous), lap);
	f4 along = f4_mul(radial, inv_r); // radial n = radial (x_i - x_b) / r
	f4_store(fx, f4_add(f4_mul(along, dx), f4_mul(visc, f4_sub(vx, fl->vx))));
	f4_store(fy, f4_add(f4_mul(along, dy), f4_mul(visc, f4_sub(vy, fl->vy))));
	f4_store(fz, f4_add(f4_mul(along, dz), f4_mul(visc, f4_sub(vz, fl->vz))));
}

// The fallback's pairs [begin, end) (in pseudo-particle order, any fluid particle in any lane): their
// forces into pair_force, scattered to the fluid afterwards.
static void force_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	force_context *fc = context;
	const coupling_state *c = fc->c;
	const particle_store *ps = &fc->w->particles;
	const sph_settings *s = &fc->w->sph;
	const pair_constants k = pair_constants_of(c, s);
	for (size_t g = begin; g < end; g += SIMD_LANES) {
		uint32_t bj[SIMD_LANES], ij[SIMD_LANES];
		float factor[3][SIMD_LANES];
		for (size_t l = 0; l < SIMD_LANES; ++l) {
			size_t p = g + l < end ? g + l : end - 1; // missing lanes repeat the last pair
			bj[l] = c->pair_b[p];
			ij[l] = c->pair_i[p];
			float f[3];
			fluid_factors(ps, s, ij[l], f);
			for (int a = 0; a < 3; ++a)
				factor[a][l] = f[a];
		}
		const fluid_lanes fl = { f4_gather(ps->x, ij),  f4_gather(ps->y, ij),  f4_gather(ps->z, ij),
			                     f4_gather(ps->vx, ij), f4_gather(ps->vy, ij), f4_gather(ps->vz, ij),
			                     f4_load(factor[0]),    f4_load(factor[1]),    f4_load(factor[2]) };
		float fx[SIMD_LANES], fy[SIMD_LANES], fz[SIMD_LANES];
		pair_forces4(c, &k, &fl, bj, fx, fy, fz);
		for (size_t l = 0; l < SIMD_LANES && g + l < end; ++l) {
			float *f = c->pair_force + 3 * (g + l);
			f[0] = fx[l];
			f[1] = fy[l];
			f[2] = fz[l];
		}
	}
}

// The pairs of fluid chunk `chunk` (pairs in fluid order, chunk_pairs[chunk] of them from its
// offset): each particle's pairs are consecutive, so the chunk adds f / m_i to its own particles in
// pair order (the sums of the serial scatter, bit for bit) and takes their largest acceleration once
// the last pair of each is in. On scenes/vessel_flow.ini a fluid particle has ~20 pairs: the serial
// scatter and the per-pair maximum were a tenth of the step.
static void fluid_force_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)begin;
	(void)end;
	force_context *fc = context;
	const hsph_world *w = fc->w;
	coupling_state *c = fc->c;
	particle_store *ps = (particle_store *)&w->particles;
	const sph_settings *s = &w->sph;
	pair_buffer *pb = &c->chunk_pairs[chunk];
	const pair_constants k = pair_constants_of(c, s);
	const size_t p0 = pb->force_begin, p1 = pb->force_end;
	float a2 = 0.0f;
	pb->bad_pair = SIZE_MAX;
	for (size_t run = p0; run < p1;) {
		const uint32_t i = c->pair_i[run];
		size_t stop = run + 1;
		while (stop < p1 && c->pair_i[stop] == i)
			++stop;
		float factor[3];
		fluid_factors(ps, s, i, factor);
		const fluid_lanes fl = { f4_set1(ps->x[i]),  f4_set1(ps->y[i]),  f4_set1(ps->z[i]),
			                     f4_set1(ps->vx[i]), f4_set1(ps->vy[i]), f4_set1(ps->vz[i]),
			                     f4_set1(factor[0]), f4_set1(factor[1]), f4_set1(factor[2]) };
		const float inv_m = s->phase_inv_mass[ps->phase[i]];
		double *restrict reaction = run < fc->upper ? c->force : c->force_upper;
		uint8_t *restrict touched = run < fc->upper ? c->touched : c->touched_upper;
		f4 sum_x = f4_zero(), sum_y = f4_zero(), sum_z = f4_zero();
		for (size_t g = run; g < stop; g += SIMD_LANES) {
			uint32_t bj[SIMD_LANES];
			const f4 exists = simd_entries(c->pair_b + run, (uint32_t)(g - run), (uint32_t)(stop - run), c->pair_b[stop - 1], bj);
			float fx[SIMD_LANES], fy[SIMD_LANES], fz[SIMD_LANES];
			pair_forces4(c, &k, &fl, bj, fx, fy, fz);
			const size_t lanes = stop - g < SIMD_LANES ? stop - g : SIMD_LANES;
			if (fc->inline_reaction) {
				for (size_t l = 0; l < lanes; ++l) {
					double *fb = reaction + 3 * (size_t)bj[l];
					fb[0] -= fx[l];
					fb[1] -= fy[l];
					fb[2] -= fz[l];
					touched[bj[l]] = 1;
				}
			} else {
				for (size_t l = 0; l < lanes; ++l) {
					float *f = c->pair_force + 3 * (g + l);
					f[0] = fx[l];
					f[1] = fy[l];
					f[2] = fz[l];
				}
			}
			// The particle's own sums in lanes (simd.h), as the fluid's force pass sums its list.
			sum_x = f4_add(sum_x, f4_and(f4_load(fx), exists));
			sum_y = f4_add(sum_y, f4_and(f4_load(fy), exists));
			sum_z = f4_add(sum_z, f4_and(f4_load(fz), exists));
		}
		ps->ax[i] += f4_sum(sum_x) * inv_m;
		ps->ay[i] += f4_sum(sum_y) * inv_m;
		ps->az[i] += f4_sum(sum_z) * inv_m;
		float a = ps->ax[i] * ps->ax[i] + ps->ay[i] * ps->ay[i] + ps->az[i] * ps->az[i];
		if (!isfinite(a) && pb->bad_pair == SIZE_MAX)
			pb->bad_pair = run;
		a2 = a > a2 ? a : a2;
		run = stop;
	}
	pb->a_max2 = a2;
}

// Where surface k's node sums start in a part (its nodes, 3 doubles each, after those of the
// surfaces before it; the totals of all surfaces follow the last one).
static size_t part_node_offset(const coupling_state *c, uint32_t k)
{
	size_t offset = 0;
	for (uint32_t q = 0; q < k; ++q)
		offset += 3 * (size_t)c->refs[q].node_count;
	return offset;
}

// Part `part` of the pseudo-particles (the halves [count part / 2, count (part + 1) / 2) of every
// surface's range, two whatever the thread count): each one's reaction (its two sums added, and
// both emptied) with the barycentric weights into the part's node sums, in pseudo-particle order.
static void node_part_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	coupling_state *c = context;
	double *restrict lower = c->force, *restrict upper = c->force_upper;
	uint8_t *restrict touched = c->touched, *restrict touched_upper = c->touched_upper;
	const uint32_t *restrict nodes = c->nodes;
	const float *restrict bary = c->bary;
	const size_t nodes_total = part_node_offset(c, c->ref_count);
	for (size_t part = begin / PARALLEL_BLOCK; part * PARALLEL_BLOCK < end; ++part) {
		double *restrict sums = c->part_sums + part * c->part_stride;
		size_t offset = 0;
		for (uint32_t k = 0; k < c->ref_count; ++k) {
			const mesh_coupling *mc = c->refs[k].cfg;
			double *restrict node_sums = sums + offset, *restrict total = sums + nodes_total + 3 * (size_t)k;
			offset += 3 * (size_t)c->refs[k].node_count;
			const size_t b0 = mc->first + (size_t)mc->count * part / 2, b1 = mc->first + (size_t)mc->count * (part + 1) / 2;
			for (size_t b = b0; b < b1; ++b) {
				// Most pseudo-particles (a vessel's outer wall) have no pair: their flags are read, not
				// their sums (reading the 48 bytes of every one had been a third of this loop's cost).
				if (!(touched[b] | touched_upper[b]))
					continue;
				touched[b] = touched_upper[b] = 0;
				double *lo = lower + 3 * b, *up = upper + 3 * b;
				const double f[3] = { lo[0] + up[0], lo[1] + up[1], lo[2] + up[2] };
				lo[0] = lo[1] = lo[2] = up[0] = up[1] = up[2] = 0.0;
				if (f[0] == 0.0 && f[1] == 0.0 && f[2] == 0.0)
					continue;
				for (int a = 0; a < 3; ++a)
					total[a] += f[a];
				for (int q = 0; q < 3; ++q) {
					double *nf = node_sums + 3 * (size_t)nodes[3 * b + (size_t)q];
					const double wq = bary[3 * b + (size_t)q];
					nf[0] += wq * f[0];
					nf[1] += wq * f[1];
					nf[2] += wq * f[2];
				}
			}
		}
	}
}

// The reaction on the nodes: the two parts in parallel (node_part_range), then, per surface, their
// sums added to its nodes' external forces and its statistics (the fluid force is the negative of
// the total), the parts emptied for the next step. On vessel_flow the serial loop this replaces had
// been ~5 % of a 2-thread step.
static hsph_result reaction_to_nodes(hsph_world *w, coupling_state *c)
{
	const size_t stride = part_node_offset(c, c->ref_count) + 3 * (size_t)c->ref_count;
	if (stride != c->part_stride || c->part_sums == NULL) {
		if (2 * stride > c->part_capacity) {
			double *grown = hsph__mem_realloc(c->part_sums, 2 * stride * sizeof *grown);
			if (grown == NULL)
				return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling's reaction");
			c->part_sums = grown;
			c->part_capacity = 2 * stride;
		}
		c->part_stride = stride;
		memset(c->part_sums, 0, 2 * stride * sizeof *c->part_sums);
	}
	hsph__parallel_for(&w->exec, 2 * PARALLEL_BLOCK, node_part_range, c);
	double *first = c->part_sums, *second = c->part_sums + stride;
	const size_t nodes_total = part_node_offset(c, c->ref_count);
	size_t offset = 0;
	for (uint32_t k = 0; k < c->ref_count; ++k) {
		const surface_ref *m = &c->refs[k];
		double *restrict node_force = m->force;
		for (size_t q = 0; q < 3 * (size_t)m->node_count; ++q) {
			node_force[q] += first[offset + q] + second[offset + q];
			first[offset + q] = second[offset + q] = 0.0;
		}
		offset += 3 * (size_t)m->node_count;
		double *t0 = first + nodes_total + 3 * (size_t)k, *t1 = second + nodes_total + 3 * (size_t)k;
		for (int a = 0; a < 3; ++a) {
			const double total = t0[a] + t1[a];
			m->cfg->stats.force[a] = total;
			m->cfg->stats.fluid_force[a] = -total;
			t0[a] = t1[a] = 0.0;
		}
	}
	return HSPH_OK;
}

hsph_result hsph__coupling_forces(hsph_world *w, float *a_max)
{
	coupling_state *c = w->coupling;
	if (c == NULL || c->ref_count == 0)
		return HSPH_OK;
	for (uint32_t k = 0; k < c->ref_count; ++k) {
		mesh_coupling *mc = c->refs[k].cfg;
		memset(&mc->stats, 0, sizeof mc->stats);
		mc->stats.pseudo_particles = mc->count;
		for (uint32_t b = mc->first; b < mc->first + mc->count; ++b)
			mc->stats.active += c->active[b];
	}
	particle_store *ps = &w->particles;
	if (!c->reaction_clean && c->count > 0) {
		memset(c->force, 0, 3 * c->count * sizeof *c->force);
		memset(c->force_upper, 0, 3 * c->count * sizeof *c->force_upper);
		memset(c->touched, 0, c->count);
		memset(c->touched_upper, 0, c->count);
	}
	c->reaction_clean = 0; // until the sums have been taken out again below
	// Pairs in fluid order (the usual case) are computed and added to the fluid per part of the pairs
	// (pair_split); the fallback's pairs (in pseudo-particle order) are computed in parallel and
	// scattered here.
	const int by_fluid = c->use_cells && hsph__parallel_chunk_count(ps->count, w->workers) == c->chunks;
	force_context fc = { w, c, pair_split(c, 2, 1), by_fluid && c->chunks <= 2 };
	float a2 = *a_max * *a_max;
	size_t bad = SIZE_MAX;
	if (by_fluid) {
		for (int k = 0; k < c->chunks; ++k) {
			c->chunk_pairs[k].force_begin = pair_split(c, c->chunks, k);
			c->chunk_pairs[k].force_end = pair_split(c, c->chunks, k + 1);
		}
		hsph__parallel_for(&w->exec, ps->count, fluid_force_range, &fc);
		for (int k = 0; k < c->chunks && bad == SIZE_MAX; ++k) {
			bad = c->chunk_pairs[k].bad_pair;
			a2 = c->chunk_pairs[k].a_max2 > a2 ? c->chunk_pairs[k].a_max2 : a2;
		}
	} else {
		hsph__parallel_for(&w->exec, c->pair_count, force_range, &fc);
		for (size_t p = 0; p < c->pair_count; ++p) {
			uint32_t i = c->pair_i[p];
			const float *f = c->pair_force + 3 * p;
			float inv_m = w->sph.phase_inv_mass[ps->phase[i]];
			ps->ax[i] += f[0] * inv_m;
			ps->ay[i] += f[1] * inv_m;
			ps->az[i] += f[2] * inv_m;
		}
		for (size_t p = 0; p < c->pair_count && bad == SIZE_MAX; ++p) {
			uint32_t i = c->pair_i[p];
			float q = ps->ax[i] * ps->ax[i] + ps->ay[i] * ps->ay[i] + ps->az[i] * ps->az[i];
			if (!isfinite(q))
				bad = p;
			a2 = q > a2 ? q : a2;
		}
	}
	if (bad != SIZE_MAX) {
		uint32_t i = c->pair_i[bad];
		return hsph__world_fail(w, HSPH_ERROR_UNSTABLE,
		                       "simulation blew up at t = %.6g s: particle id %u has a non-finite acceleration "
		                       "from the wall of mesh %s (position %g %g %g m)",
		                       w->time, ps->id[i], c->refs[c->mesh[c->pair_b[bad]]].name, ps->x[i], ps->y[i], ps->z[i]);
	}
	*a_max = sqrtf(a2);
	// The reaction on the pseudo-particles, -f, summed in pair order within each half of the fluid
	// (deterministic), here unless fluid_force_range has done it: more than two chunks, or the
	// fallback's pairs (all into the lower half's sums: its pair order is the same for any chunking).
	const uint32_t *restrict pair_b = c->pair_b;
	if (!fc.inline_reaction) {
		const float *restrict pair_force = c->pair_force;
		for (size_t p = 0; p < c->pair_count; ++p) {
			const int upper = by_fluid && p >= fc.upper;
			double *fb = (upper ? c->force_upper : c->force) + 3 * (size_t)pair_b[p];
			const float *f = pair_force + 3 * p;
			fb[0] -= f[0];
			fb[1] -= f[1];
			fb[2] -= f[2];
			(upper ? c->touched_upper : c->touched)[pair_b[p]] = 1;
		}
	}
	if (c->ref_count == 1) {
		c->refs[0].cfg->stats.pairs = (uint32_t)c->pair_count;
	} else {
		for (size_t p = 0; p < c->pair_count; ++p)
			c->refs[c->mesh[pair_b[p]]].cfg->stats.pairs++;
	}
	hsph_result r = reaction_to_nodes(w, c);
	if (r != HSPH_OK)
		return r;
	c->reaction_clean = 1;
	for (uint32_t k = 0; k < c->host_count; ++k) {
		host_surface *hs = &c->hosts[k];
		for (size_t q = 0; q < 3 * (size_t)hs->vertex_count; ++q)
			hs->force_out[q] = (float)hs->force[q];
	}
	return HSPH_OK;
}

size_t hsph__coupling_count_pairs_brute(const hsph_world *w, size_t *listed, size_t *searched)
{
	const coupling_state *c = w->coupling;
	*listed = c ? c->pair_count : 0;
	*searched = c ? c->searched : 0;
	if (c == NULL)
		return 0;
	const particle_store *ps = &w->particles;
	size_t pairs = 0;
	for (size_t b = 0; b < c->count; ++b) {
		if (!c->active[b])
			continue;
		const float *pos = c->rec_pos + 4 * b;
		for (size_t i = 0; i < ps->count; ++i) {
			float dx = ps->x[i] - pos[0], dy = ps->y[i] - pos[1], dz = ps->z[i] - pos[2];
			pairs += dx * dx + dy * dy + dz * dz < w->sph.h2;
		}
	}
	return pairs;
}

void hsph__coupling_force_fallback(hsph_world *w, int on)
{
	coupling_state *c = state_of(w);
	if (c == NULL)
		return;
	c->force_fallback = on;
	c->placed = 0; // sort (or not) again at the next prepare
	c->cache_valid = 0;
}

// ---------------------------------------------------------------------------------------------------
// Host-owned surfaces (host.h)

static int finite_array(const float *v, size_t n)
{
	for (size_t k = 0; k < n; ++k)
		if (!isfinite(v[k]))
			return 0;
	return 1;
}

hsph_result hsph_world_add_host_surface(hsph_world *w, size_t vertex_count, const float *positions,
                                        size_t triangle_count, const uint32_t *triangles, uint32_t *out_surface)
{
	CHECK_WORLD(w);
	if (w->in_callback)
		return hsph__world_fail(w, HSPH_ERROR_STATE, "%s is not allowed inside a callback", __func__);
	if (vertex_count == 0 || vertex_count > UINT32_MAX / 3 || triangle_count == 0 || triangle_count > UINT32_MAX / 3 ||
	    positions == NULL || triangles == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "host surface: %zu vertices and %zu triangles, or NULL arrays",
		                       vertex_count, triangle_count);
	if (!finite_array(positions, 3 * vertex_count))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "host surface: a vertex position is not finite");
	for (size_t t = 0; t < 3 * triangle_count; ++t)
		if (triangles[t] >= vertex_count)
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "host surface: triangle %zu uses vertex %u of %zu", t / 3,
			                       triangles[t], vertex_count);
	coupling_state *c = state_of(w);
	if (c == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	if (c->host_count == c->host_capacity) {
		uint32_t cap = c->host_capacity ? 2 * c->host_capacity : 2;
		host_surface *h = hsph__mem_realloc(c->hosts, cap * sizeof *h);
		if (h == NULL)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for a host surface");
		c->hosts = h;
		c->host_capacity = cap;
	}
	host_surface *hs = &c->hosts[c->host_count];
	memset(hs, 0, sizeof *hs);
	size_t n3 = 3 * vertex_count;
	hs->triangles = hsph__mem_alloc(3 * triangle_count * sizeof *hs->triangles);
	hs->x0 = hsph__mem_alloc(n3 * sizeof *hs->x0);
	hs->x = hsph__mem_alloc(n3 * sizeof *hs->x);
	hs->v = hsph__mem_calloc(n3, sizeof *hs->v);
	hs->force = hsph__mem_calloc(n3, sizeof *hs->force);
	hs->force_out = hsph__mem_calloc(n3, sizeof *hs->force_out);
	if (!hs->triangles || !hs->x0 || !hs->x || !hs->v || !hs->force || !hs->force_out) {
		hsph__mem_free(hs->triangles);
		hsph__mem_free(hs->x0);
		hsph__mem_free(hs->x);
		hsph__mem_free(hs->v);
		hsph__mem_free(hs->force);
		hsph__mem_free(hs->force_out);
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for a host surface of %zu vertices", vertex_count);
	}
	memcpy(hs->triangles, triangles, 3 * triangle_count * sizeof *triangles);
	for (size_t q = 0; q < n3; ++q)
		hs->x0[q] = hs->x[q] = positions[q];
	hs->vertex_count = (uint32_t)vertex_count;
	hs->triangle_count = (uint32_t)triangle_count;
	hsph_coupling_def_init(&hs->cfg.def, sizeof hs->cfg.def);
	snprintf(hs->name, sizeof hs->name, "host surface %u", c->host_count);
	if (out_surface)
		*out_surface = c->host_count;
	c->host_count++;
	c->dirty = 1;
	return HSPH_OK;
}

hsph_result hsph_host_surface_update(hsph_world *w, uint32_t surface, const float *positions, const float *velocities)
{
	if (w == NULL || w->magic != WORLD_MAGIC)
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (w->in_step)
		return hsph__world_fail(w, HSPH_ERROR_STATE, "%s is not allowed during a step", __func__);
	coupling_state *c = w->coupling;
	if (c == NULL || surface >= c->host_count)
		return hsph__world_fail(w, HSPH_ERROR_NOT_FOUND, "host surface %u does not exist", surface);
	host_surface *hs = &c->hosts[surface];
	size_t n3 = 3 * (size_t)hs->vertex_count;
	if (positions == NULL || !finite_array(positions, n3) || (velocities && !finite_array(velocities, n3)))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "host surface %u: positions missing or not finite", surface);
	for (size_t q = 0; q < n3; ++q) {
		hs->x[q] = positions[q];
		hs->v[q] = velocities ? velocities[q] : 0.0;
	}
	c->host_updates++;
	return HSPH_OK;
}

hsph_result hsph_host_surface_forces(const hsph_world *w, uint32_t surface, const float **forces, size_t *vertex_count)
{
	if (w == NULL || w->magic != WORLD_MAGIC || forces == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	const coupling_state *c = w->coupling;
	if (c == NULL || surface >= c->host_count)
		return HSPH_ERROR_NOT_FOUND;
	*forces = c->hosts[surface].force_out;
	if (vertex_count)
		*vertex_count = c->hosts[surface].vertex_count;
	return HSPH_OK;
}
