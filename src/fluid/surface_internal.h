// The free surface's private state (src/fluid/surface.c and surface_bricks.c; the public API is
// hemosph/surface.h): the brick lattice's constants, the surface object with its mesh and scratch,
// the context of an extraction, the lattice's corner ranges (inline: the registration and the
// scatter must agree on them bit for bit), and the calls surface.c makes into surface_bricks.c.
// surface_bricks.c calls nothing of surface.c.
#ifndef HSPH_SURFACE_INTERNAL_H
#define HSPH_SURFACE_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include "hemosph/surface.h"
#include "fluid/marching_tets.h"
#include "fluid/walls.h"
#include "world/world.h"

// Bricks of 16 x 8 x 8 corners. Long in x, the direction of the rows the summation runs along: a
// particle's rows are split between two bricks less often, and there are 20 % fewer particle-brick
// pairs than with 8 x 8 x 8 bricks (the summation of the 30k dam break took 9.5 instead of 12.3 ms),
// while a brick stays small for isolated droplets (16 kB of field; 16^3 corners would be 64 kB).
#define BRICK_BITS_X 4
#define BRICK_BITS_Y 3
#define BRICK_BITS_Z 3
#define BRICK_NX (1 << BRICK_BITS_X)   // corners per axis
#define BRICK_NY (1 << BRICK_BITS_Y)
#define BRICK_NZ (1 << BRICK_BITS_Z)
#define BRICK_CORNERS (BRICK_NX * BRICK_NY * BRICK_NZ)
#define BRICK_FLOATS (4 * BRICK_CORNERS) // c, then the three gradient components

// Brick keys pack three signed brick coordinates, offset to be non-negative, into 21 bits each.
// A brick's +1 neighbours must still fit, hence the margin of 2.
#define KEY_BITS 21
#define KEY_OFFSET (INT64_C(1) << 20)
#define BRICK_COORD_MAX (KEY_OFFSET - 2)
#define EMPTY_KEY UINT64_MAX

typedef struct brick {
	uint64_t key;
	int64_t corner[3];        // lattice index of its first corner (8 * brick coordinate)
	uint32_t list_begin, list_end;
	uint32_t nb[8];           // bricks at +x | +y << 1 | +z << 2 (nb[0] is itself); the zero brick if absent
	uint32_t vertex_base, vertex_count;
	uint32_t triangle_base, triangle_count;
} brick;

typedef struct key_id {
	uint64_t key;
	uint32_t id;
} key_id;

struct hsph_surface {
	uint32_t magic;
	mt_tables tables;

	// The extracted mesh.
	float *positions, *normals;
	size_t vertex_count, vertex_capacity;
	uint32_t *triangles;
	size_t triangle_count, triangle_capacity;

	// Scratch of an extraction, kept so that similar frames do not allocate.
	brick *bricks;             // sorted by key; index brick_count is the zero brick
	size_t brick_count, brick_capacity;
	float *brick_data;         // BRICK_FLOATS per brick
	uint8_t *brick_mask;       // per corner: inside bits of the cube that starts there
	uint16_t *brick_first;     // per corner: first vertex of its cut edges, within the brick (< 7 * 1024)
	size_t brick_data_capacity;
	key_id *seen;              // bricks in order of first registration
	size_t seen_capacity;
	uint32_t *remap;           // registration order -> key order
	uint64_t *hash_keys;
	uint32_t *hash_ids;
	size_t hash_capacity;      // power of two
	unsigned hash_bits;
	uint32_t *pair_brick, *pair_source; // (brick, source) registrations in particle order
	size_t pair_count, pair_capacity;
	uint32_t *list;            // sources of each brick, in registration order
	size_t list_capacity;
	float *weight;             // per particle: m / rho_j * 315 / (64 pi h^3)
	size_t weight_capacity;
};

// Everything the parallel passes read.
typedef struct extract_ctx {
	hsph_surface *s;
	const particle_store *ps;
	wall_box walls;
	double domain_min[3], domain_max[3]; // m
	double origin[3];         // position of lattice corner 0, m: domain_min + s / 2
	double cell[3], inv_cell[3]; // s_a and 1 / s_a, m and 1/m
	double reach[3];          // h / s_a: the kernel support in lattice cells
	int64_t corners[3];       // n_a: corners 0 .. n_a - 1 are inside the domain
	float sigma[3];           // s_a / h
	double inv_h;             // 1/m
	float iso;
} extract_ctx;

// ---------------------------------------------------------------------------------------------
// Corner ranges, shared by the registration (surface_bricks.c) and the scatter (surface.c)
// ---------------------------------------------------------------------------------------------

// Position of a point in lattice cells from corner 0. The same expression everywhere, so the
// registration and the scatter agree on every corner range bit for bit.
static inline double lattice_coord(float coordinate, const extract_ctx *x, int axis)
{
	return ((double)coordinate - x->origin[axis]) * x->inv_cell[axis];
}

// Corner bits of a brick per axis (a brick spans 1 << brick_bits[a] corners of axis a).
static const int brick_bits[3] = { BRICK_BITS_X, BRICK_BITS_Y, BRICK_BITS_Z };

// floor() and ceil() of a value the caller has bounded (|v| < 2^52), without a libm call: the
// summation computes six of them per particle and brick.
static inline int64_t floor_to_int64(double v)
{
	int64_t i = (int64_t)v;
	return i - ((double)i > v);
}

static inline int64_t ceil_to_int64(double v)
{
	int64_t i = (int64_t)v;
	return i + ((double)i < v);
}

// The corners [lo, hi] of axis `axis` within h of coordinate p, clipped to the corners inside
// the domain (the others are never evaluated). Returns 0 if none is left.
static inline int corner_range(const extract_ctx *x, float p, int axis, int64_t *lo, int64_t *hi)
{
	double g = lattice_coord(p, x, axis);
	// Far outside (a particle the walls did not hold, or a huge coordinate): no corner, and no
	// conversion of an out-of-range double to an integer.
	*lo = 0;
	*hi = -1;
	if (!(g > -x->reach[axis] - 1.0 && g < (double)x->corners[axis] + x->reach[axis] + 1.0))
		return 0;
	int64_t l = floor_to_int64(g - x->reach[axis]), u = ceil_to_int64(g + x->reach[axis]);
	*lo = l < 0 ? 0 : l;
	*hi = u > x->corners[axis] - 1 ? x->corners[axis] - 1 : u;
	return *lo <= *hi;
}

// ---------------------------------------------------------------------------------------------
// surface_bricks.c: buffers, the brick map, the registration
// ---------------------------------------------------------------------------------------------

// Grow *p to hold `need` elements of `size` bytes (base/alloc.h's rule, from 64; never shrinks). 0 or -1.
int hsph__surface_grow(void **p, size_t *capacity, size_t need, size_t size);

// Register every particle and its images with the bricks it reaches (x->s's pairs, hash map and
// seen list); *out_bricks is how many bricks exist. Fails through the world.
hsph_result hsph__surface_register_particles(hsph_world *w, const extract_ctx *x, size_t *out_bricks);

// Sort the bricks by key, give each its particle list (in particle order) and its neighbours.
hsph_result hsph__surface_build_bricks(hsph_world *w, hsph_surface *s, size_t count);

#endif
