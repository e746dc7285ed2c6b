// The free surface's sparse lattice (surface_internal.h): the growth of the surface's buffers, the
// hash map of the bricks on their packed coordinates, the registration of the particles and their
// wall images with the bricks they reach, and the sorting of the bricks with their particle lists
// and neighbours. The passes over the bricks and the public API are in surface.c, which calls this
// file (never the other way).
//
// Sparsity. The lattice is never stored densely. It is cut into bricks of 16 x 8 x 8 corners, and
// only the bricks near particles exist: each particle (and each of its images) registers with every
// brick that holds a corner within h of it, plus the corners one step below those on each axis, so
// the cube and the 7 edges hanging off any corner next to a non-zero value belong to an existing
// brick (a corner in a missing brick has c = 0 exactly, which is outside for any iso > 0). Bricks
// live in a hash map on their packed coordinates; per brick the particles that register with it
// form a list in particle order, from which surface.c sums the field brick by brick.
// The world's neighbour grid is dense over the domain box (a start index per cell), so walking its
// cells would be the dense pass over the domain this avoids; what is used of it is its order: the
// particles are sorted by cell, so consecutive particles reach the same bricks (registration
// caches the last brick range).
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fluid/surface_internal.h"
#include "base/alloc.h"
#include "fluid/walls.h"
#include "world/world.h"

// Most bricks one particle image registers with: at cell_fraction >= 0.1 a particle spans at most
// 23 lattice corners per axis, i.e. 4 bricks.
#define MAX_PARTICLE_BRICKS 64
// A particle and its images (walls.h): at most 8 sources of the field.
#define MAX_IMAGES 8

// A source of the field: a particle index with its image code (walls.h) in the top bits.
static uint32_t source_of(size_t particle, unsigned image)
{
	return (uint32_t)particle | ((uint32_t)image << WALL_IMAGE_SHIFT);
}

// ---------------------------------------------------------------------------------------------
// Buffers
// ---------------------------------------------------------------------------------------------

// Grow *p to hold `need` elements of `size` bytes (base/alloc.h's rule, from 64; never shrinks). 0 or -1.
int hsph__surface_grow(void **p, size_t *capacity, size_t need, size_t size)
{
	if (need <= *capacity)
		return 0;
	void *q = hsph__array_grow(*p, capacity, need, size, 64);
	if (q == NULL)
		return -1;
	*p = q;
	return 0;
}

// Several arrays that share one capacity: grow them all or report failure (the ones grown
// already keep their larger size, which is harmless).
static int grow_bricks(hsph_surface *s, size_t bricks)
{
	size_t need = bricks + 1; // the zero brick
	if (need <= s->brick_data_capacity)
		return 0;
	size_t cap = s->brick_data_capacity ? s->brick_data_capacity : 64;
	while (cap < need)
		cap *= 2;
	brick *b = hsph__mem_realloc(s->bricks, cap * sizeof *b);
	if (b == NULL)
		return -1;
	s->bricks = b;
	float *d = hsph__mem_realloc(s->brick_data, cap * BRICK_FLOATS * sizeof *d);
	if (d == NULL)
		return -1;
	s->brick_data = d;
	uint8_t *m = hsph__mem_realloc(s->brick_mask, cap * BRICK_CORNERS);
	if (m == NULL)
		return -1;
	s->brick_mask = m;
	uint16_t *f = hsph__mem_realloc(s->brick_first, cap * BRICK_CORNERS * sizeof *f);
	if (f == NULL)
		return -1;
	s->brick_first = f;
	uint32_t *r = hsph__mem_realloc(s->remap, cap * sizeof *r);
	if (r == NULL)
		return -1;
	s->remap = r;
	s->brick_data_capacity = s->brick_capacity = cap;
	return 0;
}

// The two registration arrays share one capacity.
static int grow_pairs(hsph_surface *s, size_t need)
{
	size_t cap = s->pair_capacity, cap2 = s->pair_capacity;
	if (hsph__surface_grow((void **)&s->pair_brick, &cap, need, sizeof *s->pair_brick) != 0 ||
	    hsph__surface_grow((void **)&s->pair_source, &cap2, need, sizeof *s->pair_source) != 0)
		return -1;
	s->pair_capacity = cap;
	return 0;
}

// ---------------------------------------------------------------------------------------------
// Brick map
// ---------------------------------------------------------------------------------------------

static uint64_t pack_key(const int64_t b[3])
{
	return ((uint64_t)(b[2] + KEY_OFFSET) << (2 * KEY_BITS)) | ((uint64_t)(b[1] + KEY_OFFSET) << KEY_BITS) |
	       (uint64_t)(b[0] + KEY_OFFSET);
}

// Key of the neighbour at +x (bit 0), +y (bit 1), +z (bit 2).
static uint64_t neighbour_key(uint64_t key, unsigned slot)
{
	return key + (uint64_t)(slot & 1u) + ((uint64_t)((slot >> 1) & 1u) << KEY_BITS) +
	       ((uint64_t)(slot >> 2) << (2 * KEY_BITS));
}

static size_t hash_slot(uint64_t key, unsigned bits)
{
	return (size_t)((key * UINT64_C(0x9E3779B97F4A7C15)) >> (64 - bits));
}

static int hash_reset(hsph_surface *s, size_t expected)
{
	size_t cap = 256;
	unsigned bits = 8;
	while (cap < 2 * expected) {
		cap *= 2;
		++bits;
	}
	if (cap > s->hash_capacity) {
		uint64_t *k = hsph__mem_realloc(s->hash_keys, cap * sizeof *k);
		if (k == NULL)
			return -1;
		s->hash_keys = k;
		uint32_t *v = hsph__mem_realloc(s->hash_ids, cap * sizeof *v);
		if (v == NULL)
			return -1;
		s->hash_ids = v;
		s->hash_capacity = cap;
	}
	// Use the whole table that is there: fewer collisions, and it was cleared anyway.
	while (((size_t)1 << bits) < s->hash_capacity)
		++bits;
	s->hash_bits = bits;
	memset(s->hash_keys, 0xff, s->hash_capacity * sizeof *s->hash_keys);
	return 0;
}

static uint32_t hash_find(const hsph_surface *s, uint64_t key)
{
	size_t mask = s->hash_capacity - 1;
	for (size_t i = hash_slot(key, s->hash_bits);; i = (i + 1) & mask) {
		if (s->hash_keys[i] == key)
			return s->hash_ids[i];
		if (s->hash_keys[i] == EMPTY_KEY)
			return UINT32_MAX;
	}
}

static void hash_put(hsph_surface *s, uint64_t key, uint32_t id)
{
	size_t mask = s->hash_capacity - 1;
	size_t i = hash_slot(key, s->hash_bits);
	while (s->hash_keys[i] != EMPTY_KEY && s->hash_keys[i] != key)
		i = (i + 1) & mask;
	s->hash_keys[i] = key;
	s->hash_ids[i] = id;
}

// Double the table and re-insert the bricks seen so far.
static int hash_grow(hsph_surface *s, size_t bricks)
{
	if (hash_reset(s, 2 * s->hash_capacity) != 0)
		return -1;
	for (size_t k = 0; k < bricks; ++k)
		hash_put(s, s->seen[k].key, s->seen[k].id);
	return 0;
}

// Id of the brick with `key`, registering it if new; UINT32_MAX if out of memory.
static uint32_t brick_lookup(hsph_surface *s, uint64_t key, size_t *bricks)
{
	uint32_t id = hash_find(s, key);
	if (id != UINT32_MAX)
		return id;
	if (2 * (*bricks + 1) > s->hash_capacity && hash_grow(s, *bricks) != 0)
		return UINT32_MAX;
	if (*bricks >= UINT32_MAX - 1 || hsph__surface_grow((void **)&s->seen, &s->seen_capacity, *bricks + 1, sizeof *s->seen) != 0)
		return UINT32_MAX;
	id = (uint32_t)*bricks;
	s->seen[id].key = key;
	s->seen[id].id = id;
	hash_put(s, key, id);
	++*bricks;
	return id;
}

static int compare_key_id(const void *a, const void *b)
{
	uint64_t x = ((const key_id *)a)->key, y = ((const key_id *)b)->key;
	return (x > y) - (x < y);
}

// ---------------------------------------------------------------------------------------------
// Registration: which bricks each particle reaches
// ---------------------------------------------------------------------------------------------

// The brick coordinate of corner v of axis `axis`.
static int64_t floor_div_brick(int64_t v, int axis)
{
	const int64_t n = INT64_C(1) << brick_bits[axis];
	return v >= 0 ? v / n : -((-v + n - 1) / n);
}

// The particle and its mirror images within h of the walls (walls.h), with their image codes:
// the same images the density pass sees. Returns how many (1 .. 8).
static unsigned particle_images(const extract_ctx *x, const float p[3], float img[MAX_IMAGES][3],
                                unsigned code[MAX_IMAGES])
{
	const unsigned sides = wall_near_sides(&x->walls, p, x->walls.h);
	const wall_frame frame = wall_frame_of(&x->walls, sides);
	unsigned n = 0;
	for (unsigned c = 0; c < 8; ++c) {
		if ((c & sides & 7u) != c)
			continue;
		wall_query(&frame, c, p, img[n]); // (p's own image: across a seam, p moved to the far side)
		code[n++] = c;
	}
	return n;
}

hsph_result hsph__surface_register_particles(hsph_world *w, const extract_ctx *x, size_t *out_bricks)
{
	hsph_surface *s = x->s;
	const particle_store *ps = x->ps;
	const size_t n = ps->count;
	const double coef = 315.0 / (64.0 * M_PI) * x->inv_h * x->inv_h * x->inv_h;
	const double mass = w->sph.mass;
	size_t bricks = 0;
	s->pair_count = 0;
	if (n > WALL_MAX_PARTICLES)
		return hsph__world_fail(w, HSPH_ERROR_LIMIT, "surface: %zu particles are more than the %u supported", n,
		                       (unsigned)WALL_MAX_PARTICLES);
	if (hsph__surface_grow((void **)&s->weight, &s->weight_capacity, n, sizeof *s->weight) != 0 || hash_reset(s, n / 8 + 64) != 0)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory extracting the surface of %zu particles", n);

	// Consecutive particles are sorted by cell, so they mostly reach the same bricks: remember the
	// last range of each image code and its ids.
	int64_t last[MAX_IMAGES][6];
	uint32_t ids[MAX_IMAGES][MAX_PARTICLE_BRICKS];
	unsigned nids[MAX_IMAGES];
	for (unsigned c = 0; c < MAX_IMAGES; ++c) {
		const int64_t none[6] = { 1, 0, 1, 0, 1, 0 };
		memcpy(last[c], none, sizeof none);
		nids[c] = 0;
	}
	for (size_t i = 0; i < n; ++i) {
		const float p[3] = { ps->x[i], ps->y[i], ps->z[i] };
		const float rho = ps->rho[i];
		if (!(isfinite(p[0]) && isfinite(p[1]) && isfinite(p[2]) && rho > 0.0f && isfinite(rho)))
			return hsph__world_fail(w, HSPH_ERROR_UNSTABLE,
			                       "surface: particle %u has position (%g, %g, %g) m and density %g kg/m^3",
			                       ps->id[i], p[0], p[1], p[2], rho);
		s->weight[i] = (float)(mass / rho * coef);
		float img[MAX_IMAGES][3];
		unsigned code[MAX_IMAGES];
		const unsigned images = particle_images(x, p, img, code);
		for (unsigned m = 0; m < images; ++m) {
			const unsigned c = code[m];
			int64_t range[6];
			int reaches = 1;
			for (int a = 0; a < 3; ++a) {
				int64_t lo, hi;
				reaches &= corner_range(x, img[m][a], a, &lo, &hi);
				// One corner more below: the cube and edges starting there touch this source's corners.
				range[2 * a] = floor_div_brick(lo - 1, a);
				range[2 * a + 1] = floor_div_brick(hi, a);
			}
			if (!reaches) // a particle more than h outside the domain (the walls keep them in)
				continue;
			if (memcmp(range, last[c], sizeof range) != 0) {
				nids[c] = 0;
				int64_t b[3];
				for (b[2] = range[4]; b[2] <= range[5]; ++b[2])
					for (b[1] = range[2]; b[1] <= range[3]; ++b[1])
						for (b[0] = range[0]; b[0] <= range[1]; ++b[0]) {
							uint32_t id = brick_lookup(s, pack_key(b), &bricks);
							if (id == UINT32_MAX)
								return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the surface bricks");
							ids[c][nids[c]++] = id;
						}
				memcpy(last[c], range, sizeof range);
			}
			// The brick lists index the registrations with 32 bits.
			if (s->pair_count + nids[c] > UINT32_MAX)
				return hsph__world_fail(w, HSPH_ERROR_LIMIT, "surface: more than %u particle-brick pairs", UINT32_MAX);
			if (s->pair_count + nids[c] > s->pair_capacity && grow_pairs(s, s->pair_count + nids[c]) != 0)
				return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the surface bricks");
			for (unsigned k = 0; k < nids[c]; ++k) {
				s->pair_brick[s->pair_count] = ids[c][k];
				s->pair_source[s->pair_count] = source_of(i, c);
				++s->pair_count;
			}
		}
	}
	*out_bricks = bricks;
	return HSPH_OK;
}

// Sort the bricks by key, give each its particle list (in particle order) and its neighbours.
hsph_result hsph__surface_build_bricks(hsph_world *w, hsph_surface *s, size_t count)
{
	if (grow_bricks(s, count) != 0 ||
	    hsph__surface_grow((void **)&s->list, &s->list_capacity, s->pair_count > 0 ? s->pair_count : 1, sizeof *s->list) != 0)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for %zu surface bricks", count);
	qsort(s->seen, count, sizeof *s->seen, compare_key_id);
	for (size_t b = 0; b < count; ++b) {
		s->remap[s->seen[b].id] = (uint32_t)b;
		brick *br = &s->bricks[b];
		memset(br, 0, sizeof *br);
		br->key = s->seen[b].key;
		for (int a = 0; a < 3; ++a) {
			int64_t c = (int64_t)((br->key >> (a * KEY_BITS)) & ((UINT64_C(1) << KEY_BITS) - 1)) - KEY_OFFSET;
			br->corner[a] = c * (INT64_C(1) << brick_bits[a]);
		}
	}
	for (size_t i = 0; i < s->hash_capacity; ++i)
		if (s->hash_keys[i] != EMPTY_KEY)
			s->hash_ids[i] = s->remap[s->hash_ids[i]];
	// Counting sort of the registrations by brick; stable, so each list stays in particle order.
	for (size_t k = 0; k < s->pair_count; ++k)
		s->bricks[s->remap[s->pair_brick[k]]].list_end++;
	uint32_t start = 0;
	for (size_t b = 0; b < count; ++b) {
		uint32_t c = s->bricks[b].list_end;
		s->bricks[b].list_begin = s->bricks[b].list_end = start;
		start += c;
	}
	for (size_t k = 0; k < s->pair_count; ++k)
		s->list[s->bricks[s->remap[s->pair_brick[k]]].list_end++] = s->pair_source[k];
	const uint32_t zero = (uint32_t)count;
	for (size_t b = 0; b < count; ++b)
		for (unsigned slot = 0; slot < 8; ++slot) {
			uint32_t id = slot == 0 ? (uint32_t)b : hash_find(s, neighbour_key(s->bricks[b].key, slot));
			s->bricks[b].nb[slot] = id == UINT32_MAX ? zero : id;
		}
	// The zero brick: c = 0 and no cut edges, read wherever a neighbour is missing.
	memset(&s->bricks[zero], 0, sizeof s->bricks[zero]);
	memset(s->brick_data + (size_t)zero * BRICK_FLOATS, 0, BRICK_FLOATS * sizeof *s->brick_data);
	memset(s->brick_mask + (size_t)zero * BRICK_CORNERS, 0, BRICK_CORNERS);
	memset(s->brick_first + (size_t)zero * BRICK_CORNERS, 0, BRICK_CORNERS * sizeof *s->brick_first);
	s->brick_count = count;
	return HSPH_OK;
}
