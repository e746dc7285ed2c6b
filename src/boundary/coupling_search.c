// Fluid–tissue coupling: the pair search of a step (hsph__coupling_prepare). The active
// pseudo-particles counting-sorted into a coarse grid of their own, each fluid particle's skin list
// of pseudo-particles within reach kept between steps (the pair cache) or searched again in that
// grid, the pairs within h merged in fluid order, and the wall's share of the fluid density; for a
// domain too large for the grid, the fallback search from each pseudo-particle through the fluid's
// grid.
#include "boundary/coupling_internal.h"
#include "base/alloc.h"

#include <math.h>
#include <string.h>

#include "tissue/fem.h"
#include "fluid/grid.h"
#include "base/simd.h"

void hsph__coupling_free_pairs(coupling_state *c)
{
	for (int k = 0; k < c->chunks; ++k) {
		hsph__mem_free(c->chunk_pairs[k].b);
		hsph__mem_free(c->chunk_pairs[k].i);
	}
	hsph__mem_free(c->chunk_pairs);
	c->chunk_pairs = NULL;
	c->chunks = 0;
}

// Changes whenever a surface may have moved: a mesh step or a host surface update.
static uint64_t placement_version(const hsph_world *w, const coupling_state *c)
{
	uint64_t v = c->host_updates;
	for (uint32_t k = 0; k < w->mesh_count; ++k)
		v += w->meshes[k]->step_count;
	return v;
}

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
		// Along a periodic axis the images of the wall lie up to SEAM_IMAGE_BAND h beyond the faces.
		const float margin = (w->sph.walls.periodic >> a & 1u) ? SEAM_IMAGE_BAND * w->sph.h : 0.0f;
		c->coarse_origin[a] = w->def.domain_min[a] - margin - side;
		int n = (int)ceilf((w->def.domain_max[a] - w->def.domain_min[a] + 2.0f * margin) / side) + 3;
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
	size_t cap = hsph__grown_capacity(pb->capacity, needed, 1024, SIZE_MAX);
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
	size_t cap = hsph__grown_capacity(pc->capacity, n, 1024, SIZE_MAX);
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

// dfsph: the step's pairs grouped by fluid particle for the pressure solves (world.h, boundary_view),
// by a stable counting sort of the pair list (already in fluid order from the cells; in pseudo-
// particle order from the fallback), so each particle's pairs keep the list's order.
static hsph_result publish_boundary(hsph_world *w, coupling_state *c)
{
	boundary_view *bv = &w->boundary;
	bv->valid = 0;
	if (w->def.solver != HSPH_SOLVER_DFSPH)
		return HSPH_OK;
	const size_t n = w->particles.count, pairs = c->pair_count;
	if (!hsph__mem_reserve_u32(&bv->first, &bv->first_capacity, n + 1))
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the dfsph boundary pairs");
	void *arrays[] = { bv->point, bv->force };
	const size_t sizes[] = { sizeof *bv->point, 3 * sizeof *bv->force };
	const int ok = hsph__arrays_grow(&bv->pair_capacity, pairs, 1024, 2, arrays, sizes);
	bv->point = arrays[0], bv->force = arrays[1];
	if (!ok)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for %zu dfsph boundary pairs", pairs);
	memset(bv->first, 0, (n + 1) * sizeof *bv->first);
	for (size_t p = 0; p < pairs; ++p)
		bv->first[c->pair_i[p] + 1]++;
	for (size_t i = 0; i < n; ++i)
		bv->first[i + 1] += bv->first[i];
	for (size_t p = 0; p < pairs; ++p) {
		const uint32_t e = bv->first[c->pair_i[p]]++; // first[i] runs up to first[i + 1] ...
		bv->point[e] = c->pair_b[p];
	}
	for (size_t i = n; i > 0; --i) // ... and is moved back one particle
		bv->first[i] = bv->first[i - 1];
	bv->first[0] = 0;
	bv->pairs = pairs;
	bv->pos = c->rec_pos;
	bv->vel = c->rec_vel;
	bv->valid = 1;
	return HSPH_OK;
}

hsph_result hsph__coupling_prepare(hsph_world *w)
{
	w->coupling_density = 0;
	if (w->mesh_count == 0 && w->coupling == NULL)
		return HSPH_OK;
	coupling_state *c = hsph__coupling_state(w);
	if (c == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	// The periodic images were made for the domain's length (add_seam_images): a new domain
	// (hsph_world_set_domain) builds them again.
	for (int a = 0; a < 3; ++a)
		c->dirty |= (w->sph.walls.periodic >> a & 1u) && c->seam_length[a] != w->sph.walls.length[a];
	if (c->dirty) {
		hsph_result r = hsph__coupling_rebuild(w, c);
		if (r != HSPH_OK)
			return r;
	} else if (!hsph__coupling_collect_surfaces(w, c)) { // the meshes' arrays may have moved
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	}
	for (uint32_t k = 0; k < c->host_count; ++k)
		memset(c->hosts[k].force, 0, 3 * (size_t)c->hosts[k].vertex_count * sizeof(double));
	// Place the pseudo-particles; then find the pairs from the fluid side through the coarse cells,
	// or (a huge domain) from each pseudo-particle through the fluid grid.
	find_context fc = { w, c, w->sph.h + w->max_displacement };
	uint64_t version = placement_version(w, c);
	if (!c->placed || version != c->placed_version) {
		hsph_result r = hsph__coupling_place(w, c);
		if (r != HSPH_OK)
			return r;
		c->use_cells = !c->force_fallback && sort_pseudo(w, c);
		c->placed = 1;
		c->placed_version = version;
	}
	size_t loop_count = c->use_cells ? w->particles.count : c->count;
	int chunks = hsph__parallel_chunk_count(loop_count, w->workers);
	if (chunks != c->chunks) {
		hsph__coupling_free_pairs(c);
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
	void *arrays[] = { c->pair_b, c->pair_i, c->pair_force };
	const size_t sizes[] = { sizeof *c->pair_b, sizeof *c->pair_i, 3 * sizeof *c->pair_force };
	const int ok = hsph__arrays_grow(&c->pair_capacity, total, 1024, 3, arrays, sizes);
	c->pair_b = arrays[0], c->pair_i = arrays[1], c->pair_force = arrays[2];
	if (!ok)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for %zu coupling pairs", total);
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
		return publish_boundary(w, c);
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
	return publish_boundary(w, c);
}
