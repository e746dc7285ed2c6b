#include "fluid/particles.h"
#include "base/alloc.h"

#include <stdlib.h>
#include <string.h>

// Which permutations carry an array: none (scratch, or rebuilt after every sort), every one (the
// particle's state), or only a compaction that keeps the neighbour lists (the lists' own per-particle
// fields: a sort rebuilds them, so it need not move them).
enum { CARRY_NEVER, CARRY_ALWAYS, CARRY_WITH_LISTS };

// One row per array: where the pointer lives in the store, the element size, and which permutations
// carry it. Adding a per-particle array is one line here.
typedef struct particle_field {
	size_t offset;
	size_t elem_size;
	int carried;
} particle_field;

#define FIELD(name, type, carried) { offsetof(particle_store, name), sizeof(type), carried }
static const particle_field particle_fields[] = {
	FIELD(x, float, 1), FIELD(y, float, 1), FIELD(z, float, 1),
	FIELD(vx, float, 1), FIELD(vy, float, 1), FIELD(vz, float, 1),
	FIELD(vhx, float, 1), FIELD(vhy, float, 1), FIELD(vhz, float, 1),
	FIELD(id, uint32_t, 1), FIELD(flags, uint8_t, 1), FIELD(phase, uint8_t, 1), FIELD(mu, float, 1),
	FIELD(origin, uint32_t, 1), FIELD(kappa, float, 1), FIELD(kappa_v, float, 1),
	FIELD(ax, float, 0), FIELD(ay, float, 0), FIELD(az, float, 0),
	FIELD(rho, float, 0), FIELD(p, float, 0), FIELD(inv_rho, float, 0), FIELD(vol, float, 0),
	FIELD(p_term, float, 0), FIELD(wall_delta, float, 0), FIELD(visc_scale, float, 0),
	FIELD(normal_x, float, 0), FIELD(normal_y, float, 0), FIELD(normal_z, float, 0),
	FIELD(normal_len, float, 0), FIELD(color_lap, float, 0), FIELD(curvature, float, 0),
	FIELD(dfsph_alpha, float, 0), FIELD(dfsph_rho_adv, float, 0),
	FIELD(pos_vol, float[4], 0), FIELD(vel_pterm, float[4], 0),
	FIELD(nbr_offset, uint32_t, 2), FIELD(nbr_count, uint32_t, 2), FIELD(nbr_images, uint32_t, 2),
	FIELD(cell, uint32_t, 0), FIELD(order, uint32_t, 0),
	FIELD(x_ref, float, 2), FIELD(y_ref, float, 2), FIELD(z_ref, float, 2), FIELD(wall_sides, uint8_t, 2),
	{ offsetof(particle_store, scratch), 4, 0 },
};
#undef FIELD
#define FIELD_COUNT (sizeof particle_fields / sizeof particle_fields[0])

static void **field_ptr(particle_store *ps, const particle_field *f)
{
	return (void **)((char *)ps + f->offset);
}

void hsph__particles_free(particle_store *ps)
{
	for (size_t i = 0; i < FIELD_COUNT; ++i) {
		void **p = field_ptr(ps, &particle_fields[i]);
		hsph__mem_free(*p);
		*p = NULL;
	}
	for (uint32_t a = 0; a < ps->attribute_count; ++a) {
		hsph__mem_free(ps->attribute[a]);
		ps->attribute[a] = NULL;
	}
	ps->attribute_count = 0;
	ps->count = ps->capacity = 0;
}

int hsph__particles_add_attribute(particle_store *ps, float initial)
{
	if (ps->attribute_count >= PARTICLE_MAX_ATTRIBUTES)
		return -1;
	float *values = hsph__mem_alloc((ps->capacity ? ps->capacity : 1) * sizeof *values);
	if (values == NULL)
		return -1;
	for (size_t i = 0; i < ps->count; ++i)
		values[i] = initial;
	ps->attribute[ps->attribute_count] = values;
	ps->attribute_initial[ps->attribute_count] = initial;
	ps->attribute_count++;
	return 0;
}

int hsph__particles_reserve(particle_store *ps, size_t capacity)
{
	if (capacity <= ps->capacity)
		return 0;
	// realloc leaves the old block valid on failure, so a failed reserve keeps the store usable: the
	// arrays that did grow are merely larger than `capacity` says.
	for (size_t i = 0; i < FIELD_COUNT; ++i) {
		void **p = field_ptr(ps, &particle_fields[i]);
		void *grown = hsph__mem_realloc(*p, capacity * particle_fields[i].elem_size);
		if (grown == NULL)
			return -1;
		*p = grown;
	}
	for (uint32_t a = 0; a < ps->attribute_count; ++a) {
		float *grown = hsph__mem_realloc(ps->attribute[a], capacity * sizeof *grown);
		if (grown == NULL)
			return -1;
		ps->attribute[a] = grown;
	}
	ps->capacity = capacity;
	return 0;
}

static void permute_fields(particle_store *ps, int with_lists)
{
	const uint32_t *order = ps->order;
	size_t n = ps->count;
	for (size_t f = 0; f < FIELD_COUNT; ++f) {
		const particle_field *pf = &particle_fields[f];
		if (pf->carried == CARRY_NEVER || (pf->carried == CARRY_WITH_LISTS && !with_lists))
			continue;
		void **p = field_ptr(ps, pf);
		if (pf->elem_size == 4) {
			const uint32_t *src = *p;
			uint32_t *dst = ps->scratch;
			for (size_t i = 0; i < n; ++i)
				dst[i] = src[order[i]];
			// Swap the buffers instead of copying back: both hold capacity 4-byte elements.
			ps->scratch = *p;
			*p = dst;
		} else {
			const uint8_t *src = *p;
			uint8_t *dst = ps->scratch;
			for (size_t i = 0; i < n; ++i)
				dst[i] = src[order[i]];
			memcpy(*p, dst, n);
		}
	}
	for (uint32_t a = 0; a < ps->attribute_count; ++a) {
		const float *src = ps->attribute[a];
		float *dst = ps->scratch;
		for (size_t i = 0; i < n; ++i)
			dst[i] = src[order[i]];
		ps->scratch = ps->attribute[a];
		ps->attribute[a] = dst;
	}
}

void hsph__particles_permute(particle_store *ps)
{
	permute_fields(ps, 0);
}

size_t hsph__particles_compact(particle_store *ps, const uint8_t *remove, int keep_lists)
{
	size_t kept = 0;
	for (size_t i = 0; i < ps->count; ++i)
		if (!remove[i])
			ps->order[kept++] = (uint32_t)i;
	ps->count = kept;
	permute_fields(ps, keep_lists);
	return kept;
}

size_t hsph__particles_bytes_per_particle(const particle_store *ps)
{
	size_t bytes = ps->attribute_count * sizeof(float);
	for (size_t i = 0; i < FIELD_COUNT; ++i)
		bytes += particle_fields[i].elem_size;
	return bytes;
}
