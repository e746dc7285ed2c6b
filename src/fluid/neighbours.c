#include "fluid/neighbours.h"
#include "base/alloc.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "base/parallel.h"
#include "base/simd.h"

static int buffer_reserve(neighbour_buffer *nb, size_t needed)
{
	return hsph__mem_reserve_u32_within(&nb->data, &nb->capacity, needed, nb->grow_most) ? 0 : -1;
}

// Append the particles within `reach` of the point q (the particle itself for code 0, else its
// reflection across the faces in `code`) to the list, images tagged with their code.
// The candidates of a row of cells are contiguous: their squared distances four at a time (simd.h),
// then a branch-free append of those in reach (simd_append_run) -- about 5 in 6 candidates are
// rejected, so a branch would mispredict often. The rows are short (a
// few particles each), which is why this is not left to the compiler's vectoriser: a tile of
// distances stored and read back cost ~4 ns per candidate.
static int gather(hsph_world *w, neighbour_buffer *nb, const float q[3], unsigned code, size_t self, float reach,
                  uint32_t *count_io)
{
	const particle_store *ps = &w->particles;
	index_range ranges[GRID_MAX_RANGES];
	int nranges = hsph__grid_ranges(&w->grid, q, reach, ranges);
	size_t upper = 0;
	for (int r = 0; r < nranges; ++r)
		upper += ranges[r].end - ranges[r].begin;
	if (buffer_reserve(nb, nb->size + *count_io + upper + SIMD_LANES) != 0)
		return -1;
	uint32_t *list = nb->data + nb->size;
	const uint32_t tag = (uint32_t)code << WALL_IMAGE_SHIFT;
	// A particle is not its own neighbour, but it does see its own image.
	const uint32_t skip = code == 0 ? (uint32_t)self : UINT32_MAX;
	const float qx = q[0], qy = q[1], qz = q[2], reach2 = reach * reach;
	const f4 qx4 = f4_set1(qx), qy4 = f4_set1(qy), qz4 = f4_set1(qz), reach2_4 = f4_set1(reach2);
	const float *px = ps->x, *py = ps->y, *pz = ps->z;
	const size_t total = ps->count;
	uint32_t n = *count_io;
	for (int r = 0; r < nranges; ++r) {
		const uint32_t e = ranges[r].end;
		uint32_t k = ranges[r].begin;
		// Four at a time; the row's last 1-3 candidates too, as lanes masked off past the row (rows
		// are ~5-7 long, so a scalar tail took half of them), wherever four particles follow: the
		// lanes past the row read particles that exist.
		for (; k < e && k + SIMD_LANES <= total; k += SIMD_LANES) {
			f4 dx = f4_sub(qx4, f4_load(px + k)), dy = f4_sub(qy4, f4_load(py + k)), dz = f4_sub(qz4, f4_load(pz + k));
			f4 r2 = f4_add(f4_add(f4_mul(dx, dx), f4_mul(dy, dy)), f4_mul(dz, dz));
			unsigned in_row = e - k >= SIMD_LANES ? 0xfu : (1u << (e - k)) - 1u;
			unsigned not_self = skip - k < SIMD_LANES ? ~(1u << (skip - k)) : ~0u;
			unsigned keep = (unsigned)f4_movemask(f4_less(r2, reach2_4)) & in_row & not_self;
			// (k + l) | tag = (k | tag) + l: indices stay below the tag's bits.
			n = (uint32_t)simd_append_run(list, n, k | tag, keep);
		}
		for (; k < e; ++k) {
			float dx = qx - px[k], dy = qy - py[k], dz = qz - pz[k];
			float r2 = dx * dx + dy * dy + dz * dz;
			list[n] = k | tag;
			n += (uint32_t)(r2 < reach2) & (uint32_t)(k != skip);
		}
	}
	*count_io = n;
	return 0;
}

// The images of a particle near a wall, when every particle is inside the box: with p and every x_j on
// the inner side of the faces in `code`, each reflected axis gives |x_j,a - p_a| <= |x_j,a - q_a|, so
// |x_j - p| <= |x_j - q| and the particles within reach of the reflection q are among those within
// reach of p -- its fluid list, list[0, fluid), plus p itself (it sees its own image). Filtering that
// list (~35 entries) replaces a second grid search (~80-110 candidates and the row lookups); near
// the corners of a small box most particles need one to three of them. The fluid list is in
// ascending index order (hsph__grid_ranges yields the rows in cell order) and self is tested at its
// place in that order, so the image entries come out as the grid search would give them.
static int filter_images(neighbour_buffer *nb, const particle_store *ps, uint32_t fluid, const float q[3],
                         unsigned code, size_t self, float reach, uint32_t *count)
{
	if (buffer_reserve(nb, nb->size + *count + fluid + 1) != 0)
		return -1;
	uint32_t *list = nb->data + nb->size;
	const uint32_t tag = (uint32_t)code << WALL_IMAGE_SHIFT;
	const float qx = q[0], qy = q[1], qz = q[2], reach2 = reach * reach;
	const float *px = ps->x, *py = ps->y, *pz = ps->z;
	uint32_t n = *count, m = 0;
	for (int part = 0; part < 2; ++part) {
		// part 0: the entries below self, then self; part 1: the rest.
		const uint32_t stop = part == 0 ? (uint32_t)self : UINT32_MAX;
		for (; m < fluid && list[m] < stop; ++m) {
			uint32_t j = list[m];
			float dx = qx - px[j], dy = qy - py[j], dz = qz - pz[j];
			list[n] = j | tag;
			n += (uint32_t)(dx * dx + dy * dy + dz * dz < reach2);
		}
		if (part == 0) {
			float dx = qx - px[self], dy = qy - py[self], dz = qz - pz[self];
			list[n] = (uint32_t)self | tag;
			n += (uint32_t)(dx * dx + dy * dy + dz * dz < reach2);
		}
	}
	*count = n;
	return 0;
}

// Whether every particle lies in the closed box of the walls (filter_images needs it; the integrator
// keeps them there, but a host or tool may have moved one outside since).
static int all_inside_walls(const particle_store *ps, const wall_box *wb)
{
	const float *px = ps->x, *py = ps->y, *pz = ps->z;
	unsigned outside = 0;
	for (size_t i = 0; i < ps->count; ++i)
		outside |= (unsigned)!(px[i] >= wb->min[0] && px[i] <= wb->max[0]) |
		           (unsigned)!(py[i] >= wb->min[1] && py[i] <= wb->max[1]) |
		           (unsigned)!(pz[i] >= wb->min[2] && pz[i] <= wb->max[2]);
	return outside == 0;
}

static void build_range(void *context, size_t begin, size_t end, int chunk)
{
	hsph_world *w = context;
	particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	neighbour_buffer *nb = &w->nbr_buffers[chunk];
	const float reach = s->h * (1.0f + w->skin);

	nb->size = 0;
	nb->failed = 0;
	for (size_t i = begin; i < end; ++i) {
		const float p[3] = { ps->x[i], ps->y[i], ps->z[i] };
		ps->x_ref[i] = p[0];
		ps->y_ref[i] = p[1];
		ps->z_ref[i] = p[2];
		uint32_t count = 0;
		int failed = gather(w, nb, p, 0, i, reach, &count);
		uint32_t fluid = count;
		unsigned sides = wall_near_sides(&s->walls, p, reach);
		const wall_frame frame = wall_frame_of(&s->walls, sides);
		for (unsigned code = 1; code < 8 && !failed; ++code) {
			if (code & ~sides)
				continue;
			float q[3];
			wall_query(&frame, code, p, q);
			// Across a seam the images are particles near the far face, not in p's own list.
			failed = w->lists_inside_walls && !(code & s->walls.periodic)
			             ? filter_images(nb, ps, fluid, q, code, i, reach, &count)
			             : gather(w, nb, q, code, i, reach, &count);
		}
		if (failed) {
			nb->failed = 1;
			ps->nbr_count[i] = ps->nbr_images[i] = 0;
			continue;
		}
		ps->wall_sides[i] = (uint8_t)sides;
		ps->nbr_offset[i] = (uint32_t)nb->size;
		ps->nbr_count[i] = fluid;
		ps->nbr_images[i] = count - fluid;
		nb->size += count;
	}
}

static int ensure_chunks(hsph_world *w, int chunks)
{
	if (chunks <= w->nbr_buffer_count)
		return 0;
	neighbour_buffer *nb = hsph__mem_realloc(w->nbr_buffers, (size_t)chunks * sizeof *nb);
	if (nb == NULL)
		return -1;
	for (int c = w->nbr_buffer_count; c < chunks; ++c)
		memset(&nb[c], 0, sizeof nb[c]);
	w->nbr_buffers = nb;
	chunk_result *cr = hsph__mem_realloc(w->chunk_results, (size_t)chunks * sizeof *cr);
	if (cr == NULL)
		return -1;
	w->chunk_results = cr;
	w->nbr_buffer_count = chunks;
	return 0;
}

// Whether the large skin's lists stay under max_memory_mib: lists (1.2 / 1.1)^3 as long and near
// lists of ~0.8 of the present ones, so at most 1.5x the present lists more, counted generously.
static int large_skin_fits(const hsph_world *w)
{
	if (w->def.max_memory_mib == 0)
		return 1;
	uint64_t lists = 0;
	for (int c = 0; c < w->nbr_buffer_count; ++c)
		lists += (uint64_t)w->nbr_buffers[c].capacity * sizeof *w->nbr_buffers[c].data;
	const uint64_t limit = (uint64_t)w->def.max_memory_mib << 20;
	return hsph__world_memory_bytes(w) + lists + lists / 2 <= limit;
}

// The skin of the next build (neighbours.h): from the largest displacement per step since the last
// build, how many steps the small skin would last (2 d >= skin h rebuilds).
static float choose_skin(const hsph_world *w)
{
	const float current = w->skin > 0.0f ? w->skin : NEIGHBOUR_SKIN_SMALL;
	const uint64_t steps = w->step_count - w->build_step;
	if (w->list_builds == 0 || steps == 0 || !(w->max_displacement > 0.0f))
		return current;
	const float per_step = w->max_displacement / (float)steps;
	const float small_lasts = NEIGHBOUR_SKIN_SMALL * w->sph.h / (2.0f * per_step);
	if (small_lasts < NEIGHBOUR_SKIN_LARGE_STEPS)
		return current == NEIGHBOUR_SKIN_LARGE || large_skin_fits(w) ? NEIGHBOUR_SKIN_LARGE : current;
	if (small_lasts > NEIGHBOUR_SKIN_BACK_STEPS)
		return NEIGHBOUR_SKIN_SMALL;
	return current;
}

size_t hsph__neighbours_share(const hsph_world *w, int chunks, int near)
{
	const uint64_t room = hsph__world_list_room(w);
	if (room == UINT64_MAX)
		return SIZE_MAX;
	uint64_t entries = room / sizeof(uint32_t), other = 0;
	for (int c = 0; c < w->nbr_buffer_count; ++c)
		other += near ? w->nbr_buffers[c].capacity : w->nbr_buffers[c].near_capacity;
	entries = entries > other ? entries - other : 0;
	return (size_t)(entries / (uint64_t)chunks);
}

// Each list buffer's share of the room, so that their doubling does not take the world past its limit.
static void bound_growth(hsph_world *w, int chunks)
{
	const size_t most = hsph__neighbours_share(w, chunks, 0);
	for (int c = 0; c < w->nbr_buffer_count; ++c)
		w->nbr_buffers[c].grow_most = most;
}

static void free_lists(hsph_world *w)
{
	for (int c = 0; c < w->nbr_buffer_count; ++c) {
		neighbour_buffer *nb = &w->nbr_buffers[c];
		hsph__mem_free(nb->data);
		hsph__mem_free(nb->near);
		nb->data = nb->near = NULL;
		nb->size = nb->capacity = nb->near_capacity = 0;
	}
}

// After a build that fits: buffers whose capacity (grown earlier, for a larger skin or a denser
// fluid) would keep the world above its limit are let go or cut to what they hold, so that
// hsph__world_memory_bytes stays under max_memory_mib.
static void trim_to_room(hsph_world *w, int chunks, uint64_t room)
{
	if (hsph__world_list_bytes(w) <= room)
		return;
	for (int c = 0; c < w->nbr_buffer_count; ++c) {
		neighbour_buffer *nb = &w->nbr_buffers[c];
		if (!w->near_lists || c >= chunks) { // not read before the next build
			hsph__mem_free(nb->near);
			nb->near = NULL;
			nb->near_capacity = 0;
		}
		if (c >= chunks) {
			hsph__mem_free(nb->data);
			nb->data = NULL;
			nb->capacity = 0;
		} else if (nb->capacity > nb->size + SIMD_LANES) {
			uint32_t *cut = hsph__mem_realloc(nb->data, (nb->size + SIMD_LANES) * sizeof *cut);
			if (cut != NULL) { // (else it keeps its room)
				nb->data = cut;
				nb->capacity = nb->size + SIMD_LANES;
			}
		}
	}
}

// Bytes the lists of this build need, with the near lists the density pass writes from them: counted
// in entries, not in the buffers' capacities, so the same for any thread count.
static uint64_t list_need(const hsph_world *w, int chunks, uint64_t *entries_out)
{
	uint64_t entries = 0;
	for (int c = 0; c < chunks; ++c)
		entries += w->nbr_buffers[c].size;
	*entries_out = entries;
	return (entries + (w->near_lists ? entries + 2 * (uint64_t)w->particles.count : 0)) * sizeof(uint32_t);
}

// Lists that do not fit in the room max_memory_mib leaves them: the buffers are let go (the world is
// back under its limit) and the step fails with HSPH_ERROR_LIMIT: a fluid compressed far beyond its
// rest density (a blow-up under way, particles pushed together by a tool) or a limit set too tight.
static hsph_result lists_too_large(hsph_world *w, uint64_t need, uint64_t entries, uint64_t room)
{
	const uint64_t count = w->particles.count;
	free_lists(w);
	const double mib = 1048576.0;
	return hsph__world_fail(w, HSPH_ERROR_LIMIT,
	                       "the neighbour lists of %llu particles need %.1f MiB (%.1f entries per particle), "
	                       "more than the %.1f MiB that max_memory_mib = %u leaves them beside the particle "
	                       "arrays and the grid: the fluid is compressed far beyond its rest density, or the "
	                       "limit is too tight",
	                       (unsigned long long)count, (double)need / mib, count ? (double)entries / (double)count : 0.0,
	                       (double)room / mib, w->def.max_memory_mib);
}

// Positions back into [min, max) along the periodic axes (walls.h, wall_wrap), before the sort: only
// here, so that the lists, whose images were chosen from the positions at their build, stay valid
// until the next one (a particle then lies at most skin h / 2 beyond a seam).
static void wrap_periodic(particle_store *ps, const wall_box *wb)
{
	float *axis[3] = { ps->x, ps->y, ps->z };
	for (int a = 0; a < 3; ++a) {
		if (!(wb->periodic >> a & 1u))
			continue;
		float *x = axis[a];
		for (size_t i = 0; i < ps->count; ++i)
			x[i] = wall_wrap(wb, a, x[i]);
	}
}

hsph_result hsph__neighbours_build(hsph_world *w)
{
	particle_store *ps = &w->particles;
	int chunks = hsph__parallel_chunk_count(ps->count, w->workers);
	w->lists_valid = 0;
	w->near_valid = 0;
	w->skin = choose_skin(w);
	w->near_lists = w->skin > NEIGHBOUR_SKIN_SMALL;
	if (ensure_chunks(w, chunks) != 0)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for %d neighbour buffers", chunks);
	const uint64_t room = hsph__world_list_room(w); // UINT64_MAX without a limit
	bound_growth(w, chunks);
	wrap_periodic(ps, &w->sph.walls);
	hsph__grid_sort(&w->grid, ps);
	w->lists_inside_walls = all_inside_walls(ps, &w->sph.walls);
	w->nbr_chunks = chunks;
	uint64_t need, entries;
	for (;;) {
		hsph__parallel_for(&w->exec, ps->count, build_range, w);
		for (int c = 0; c < chunks; ++c)
			if (w->nbr_buffers[c].failed)
				return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory growing the neighbour lists");
		need = list_need(w, chunks, &entries);
		if (need <= room || !w->near_lists)
			break;
		// The large skin's longer lists and its near lists do not fit (the fluid grew, or the limit
		// came down, since it was taken): the small skin's may.
		w->skin = NEIGHBOUR_SKIN_SMALL;
		w->near_lists = 0;
		bound_growth(w, chunks);
	}
	if (need > room)
		return lists_too_large(w, need, entries, room);
	trim_to_room(w, chunks, room);
	w->lists_valid = 1;
	w->max_displacement = 0.0f;
	w->build_step = w->step_count;
	w->list_builds++;
	return HSPH_OK;
}

// Renumber the lists of [begin, end) in place after a compaction: entry j becomes kept_before[j],
// the entries of removed particles are dropped (branch-free: written, and passed over). The order is
// kept, so each list stays ascending in its fluid part and its images stay in their order.
static void renumber_range(void *context, size_t begin, size_t end, int chunk)
{
	void **ctx = context;
	hsph_world *w = ctx[0];
	const uint8_t *remove = ctx[1];
	particle_store *ps = &w->particles;
	const uint32_t *kept_before = w->kept_before;
	for (size_t i = begin; i < end; ++i) {
		const uint32_t fluid = ps->nbr_count[i], total = fluid + ps->nbr_images[i];
		if (total == 0)
			continue; // (an empty chunk may have no buffer at all)
		uint32_t *list = w->nbr_buffers[chunk].data + ps->nbr_offset[i];
		uint32_t n = 0, e = 0;
		for (; e < fluid; ++e) {
			const uint32_t j = list[e];
			list[n] = kept_before[j];
			n += (uint32_t)!remove[j];
		}
		const uint32_t kept_fluid = n;
		for (; e < total; ++e) {
			const uint32_t entry = list[e], j = entry & WALL_INDEX_MASK;
			list[n] = kept_before[j] | (entry & ~WALL_INDEX_MASK);
			n += (uint32_t)!remove[j];
		}
		ps->nbr_count[i] = kept_fluid;
		ps->nbr_images[i] = n - kept_fluid;
	}
}

// A particle's list must lie in the buffer of the chunk that runs it (the passes read
// nbr_buffers[chunk]); the compaction moves indices down, so the first particles of a chunk can
// belong to the one before it now. Their lists are copied to the end of that chunk's buffer.
static int move_lists_across_chunks(hsph_world *w, size_t old_count, int chunks)
{
	particle_store *ps = &w->particles;
	int from = 0;
	size_t from_begin, from_end;
	hsph__parallel_chunk_bounds(old_count, chunks, from, &from_begin, &from_end);
	for (int k = 0; k < chunks; ++k) {
		size_t begin, end;
		hsph__parallel_chunk_bounds(ps->count, chunks, k, &begin, &end);
		neighbour_buffer *to = &w->nbr_buffers[k];
		for (size_t i = begin; i < end; ++i) {
			const size_t old = ps->order[i]; // (hsph__particles_compact: the old index of new i)
			while (old >= from_end && from + 1 < chunks)
				hsph__parallel_chunk_bounds(old_count, chunks, ++from, &from_begin, &from_end);
			if (from == k)
				continue;
			const uint32_t entries = ps->nbr_count[i] + ps->nbr_images[i];
			if (buffer_reserve(to, to->size + entries) != 0)
				return -1;
			if (entries > 0)
				memcpy(to->data + to->size, w->nbr_buffers[from].data + ps->nbr_offset[i], entries * sizeof *to->data);
			ps->nbr_offset[i] = (uint32_t)to->size;
			to->size += entries;
		}
	}
	return 0;
}

void hsph__neighbours_compact(hsph_world *w, const uint8_t *remove)
{
	particle_store *ps = &w->particles;
	const size_t old_count = ps->count;
	const int chunks = w->nbr_chunks;
	w->near_valid = 0;
	int keep = w->lists_valid && old_count < WALL_INDEX_MASK;
	if (keep && w->kept_before_capacity < old_count + 1) {
		uint32_t *grown = hsph__mem_realloc(w->kept_before, (old_count + 1) * sizeof *grown);
		if (grown != NULL) {
			w->kept_before = grown;
			w->kept_before_capacity = old_count + 1;
		}
		keep = grown != NULL;
	}
	if (keep) {
		uint32_t kept = 0;
		for (size_t o = 0; o < old_count; ++o) {
			w->kept_before[o] = kept;
			kept += (uint32_t)!remove[o];
		}
		w->kept_before[old_count] = kept;
	}
	hsph__particles_compact(ps, remove, keep);
	w->lists_valid = 0;
	if (!keep || hsph__parallel_chunk_count(ps->count, w->workers) != chunks)
		return; // the next step builds them again
	// The grid: the cells keep their order and each keeps the survivors of its range.
	for (size_t c = 0; c <= w->grid.cell_count; ++c)
		w->grid.cell_start[c] = w->kept_before[w->grid.cell_start[c]];
	if (move_lists_across_chunks(w, old_count, chunks) != 0)
		return;
	void *ctx[2] = { w, (void *)remove };
	hsph__parallel_for(&w->exec, ps->count, renumber_range, ctx);
	w->lists_valid = 1;
	w->list_compactions++;
}

int hsph__neighbours_stale(const hsph_world *w)
{
	if (!w->lists_valid || w->nbr_chunks != hsph__parallel_chunk_count(w->particles.count, w->workers))
		return 1;
	// Two particles approach by at most twice the largest displacement since the build.
	return 2.0f * w->max_displacement >= w->skin * w->sph.h;
}
