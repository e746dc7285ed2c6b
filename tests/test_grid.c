// Grid (src/grid.c) and the neighbour lists of the density pass: both must find exactly the
// brute-force neighbour set, at cell borders, domain edges, in empty and crowded cells.
#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "suites.h"
#include "hemosph/sources.h"
#include "fluid/neighbours.h"
#include "base/parallel.h"
#include "fluid/walls.h"
#include "world/world.h"

// Deterministic pseudo-random numbers in [0, 1) (xorshift), so a failure reproduces.
static double next_uniform(uint64_t *state)
{
	*state ^= *state << 13;
	*state ^= *state >> 7;
	*state ^= *state << 17;
	return (double)(*state >> 11) / 9007199254740992.0;
}

// Particles spread over the whole domain, a crowded clump, and some exactly on cell borders and walls.
static hsph_world *random_world(size_t n, float h, int threads, uint64_t seed)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = h / 2.0f;
	def.gravity[1] = 0.0f;
	for (int a = 0; a < 3; ++a) {
		def.domain_min[a] = -0.05f;
		def.domain_max[a] = 0.05f + 0.01f * (float)a; // not a multiple of h on every axis
	}
	def.num_threads = threads;
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	float *pos = malloc(3 * n * sizeof *pos);
	for (size_t i = 0; i < n; ++i) {
		for (int a = 0; a < 3; ++a) {
			double lo = def.domain_min[a], hi = def.domain_max[a];
			double u = next_uniform(&seed);
			if (i % 5 == 0) // clump in one corner region
				u *= 0.15;
			double x = lo + u * (hi - lo);
			if (i % 17 == 0) // exactly on a cell border
				x = lo + h * floor((x - lo) / h);
			if (i % 29 == 0) // exactly on a wall
				x = (i % 2) ? lo : hi;
			pos[3 * i + a] = (float)x;
		}
	}
	ck_assert_int_eq(hsph_world_add_particles(w, n, pos, NULL, NULL), HSPH_OK);
	free(pos);
	return w;
}

static int compare_u32(const void *a, const void *b)
{
	uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
	return (x > y) - (x < y);
}

START_TEST(test_ranges_match_brute_force)
{
	const float h = 0.01f;
	hsph_world *w = random_world(3000, h, 1, 12345);
	particle_store *ps = &w->particles;
	hsph__grid_sort(&w->grid, ps);
	// Sorted by cell: the cell index never decreases.
	for (size_t i = 1; i < ps->count; ++i)
		ck_assert_uint_le(ps->cell[i - 1], ps->cell[i]);
	uint32_t *found = malloc(ps->count * sizeof *found);
	for (size_t i = 0; i < ps->count; ++i) {
		index_range ranges[GRID_MAX_RANGES];
		const float q[3] = { ps->x[i], ps->y[i], ps->z[i] };
		int nr = hsph__grid_ranges(&w->grid, q, h, ranges);
		size_t nfound = 0;
		for (int r = 0; r < nr; ++r)
			for (uint32_t j = ranges[r].begin; j < ranges[r].end; ++j) {
				float dx = ps->x[i] - ps->x[j], dy = ps->y[i] - ps->y[j], dz = ps->z[i] - ps->z[j];
				if (j != i && dx * dx + dy * dy + dz * dz < h * h)
					found[nfound++] = j;
			}
		qsort(found, nfound, sizeof *found, compare_u32);
		size_t brute = 0;
		for (size_t j = 0; j < ps->count; ++j) {
			float dx = ps->x[i] - ps->x[j], dy = ps->y[i] - ps->y[j], dz = ps->z[i] - ps->z[j];
			if (j != i && dx * dx + dy * dy + dz * dz < h * h) {
				uint32_t key = (uint32_t)j;
				++brute;
				ck_assert_msg(bsearch(&key, found, nfound, sizeof *found, compare_u32) != NULL,
				              "particle %zu: neighbour %zu missed by the grid", i, j);
			}
		}
		ck_assert_uint_eq(nfound, brute);
	}
	free(found);
	hsph_world_destroy(w);
}
END_TEST

// The neighbour lists (fluid part, and wall images) for several thread counts against brute force:
// exactly the particles and images within the list reach h (1 + skin) at the build.
static void check_world_lists(hsph_world *w, int threads)
{
	const float h = 0.01f, reach = h * (1.0f + w->skin);
	particle_store *ps = &w->particles;
	int chunks = w->nbr_chunks;
	ck_assert_int_eq(chunks, hsph__parallel_chunk_count(ps->count, threads));
	for (int c = 0; c < chunks; ++c) {
		size_t begin, end;
		hsph__parallel_chunk_bounds(ps->count, chunks, c, &begin, &end);
		const uint32_t *data = w->nbr_buffers[c].data;
		for (size_t i = begin; i < end; ++i) {
			const uint32_t *list = data + ps->nbr_offset[i];
			uint32_t nf = ps->nbr_count[i], ni = ps->nbr_images[i];
			size_t brute = 0, brute_images = 0;
			const float p[3] = { ps->x[i], ps->y[i], ps->z[i] };
			unsigned sides = wall_near_sides(&w->sph.walls, p, reach);
			const wall_frame frame = wall_frame_of(&w->sph.walls, sides);
			ck_assert_uint_eq(ps->wall_sides[i], sides);
			for (size_t j = 0; j < ps->count; ++j) {
				float dx = p[0] - ps->x[j], dy = p[1] - ps->y[j], dz = p[2] - ps->z[j];
				if (j != i && dx * dx + dy * dy + dz * dz < reach * reach)
					++brute;
				// Every image of j across the faces near i that lies within reach.
				for (unsigned code = 1; code < 8; ++code) {
					if (code & ~sides)
						continue;
					float pj[3] = { ps->x[j], ps->y[j], ps->z[j] }, g[3];
					wall_image(&frame, code, pj, g);
					float ex = p[0] - g[0], ey = p[1] - g[1], ez = p[2] - g[2];
					if (ex * ex + ey * ey + ez * ez < reach * reach)
						++brute_images;
				}
			}
			ck_assert_uint_eq(nf, brute);
			ck_assert_uint_eq(ni, brute_images);
			for (uint32_t k = 0; k < nf; ++k) {
				uint32_t j = list[k];
				ck_assert(j < ps->count && j != i);
				float dx = p[0] - ps->x[j], dy = p[1] - ps->y[j], dz = p[2] - ps->z[j];
				ck_assert(dx * dx + dy * dy + dz * dz < reach * reach);
				ck_assert(k == 0 || list[k - 1] < j); // ascending
			}
		}
	}
}

static void check_lists(int threads)
{
	hsph_world *w = random_world(4000, 0.01f, threads, 777);
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	check_world_lists(w, threads);
	hsph_world_destroy(w);
}

START_TEST(test_neighbour_lists_match_brute_force)
{
	check_lists(1);
	check_lists(3);
}
END_TEST

// Removing particles keeps the lists (hsph__neighbours_compact): with nothing moved they must be
// exactly the lists of a new build -- every pair within reach, nothing else, in ascending order --
// and the grid's cells must hold the survivors. The removals are every 7th particle and a run at
// the front, so that the chunk boundaries move (3 threads: lists change buffers) and the block count
// drops.
static void check_compaction(int threads)
{
	const float h = 0.01f;
	hsph_world *w = random_world(4000, h, threads, 4711);
	particle_store *ps = &w->particles;
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	uint8_t *remove = calloc(ps->count, 1);
	size_t removed = 0;
	for (size_t i = 0; i < ps->count; ++i) {
		remove[i] = (uint8_t)(i % 7 == 3 || (i >= 200 && i < 900));
		removed += remove[i];
	}
	const size_t before = ps->count;
	uint64_t builds = w->list_builds;
	hsph__neighbours_compact(w, remove);
	free(remove);
	ck_assert_uint_eq(ps->count, before - removed);
	ck_assert_msg(w->lists_valid, "the lists were not kept");
	ck_assert_uint_eq(w->list_builds, builds);
	check_world_lists(w, threads);
	// The grid: every particle lies in its cell's range, and the ranges still find every neighbour.
	for (size_t c = 0; c < w->grid.cell_count; ++c)
		for (uint32_t i = w->grid.cell_start[c]; i < w->grid.cell_start[c + 1]; ++i) {
			int cc[3];
			hsph__grid_cell_coords(&w->grid, ps->x[i], ps->y[i], ps->z[i], cc);
			ck_assert_uint_eq(((size_t)cc[2] * (size_t)w->grid.dims[1] + (size_t)cc[1]) * (size_t)w->grid.dims[0] +
			                      (size_t)cc[0],
			                  c);
		}
	ck_assert_uint_eq(w->grid.cell_start[w->grid.cell_count], ps->count);
	hsph_world_destroy(w);
}

START_TEST(test_lists_kept_through_removal)
{
	check_compaction(1);
	check_compaction(3);
}
END_TEST

// The contract of the lists while particles move and an outlet removes some in most steps: whenever
// hsph__neighbours_stale says they may be used, every pair within h at the current positions is in
// them (brute force over all pairs). A dam break runs into an outlet over the far third of the
// floor; 3 threads, so that removals move lists across chunks.
START_TEST(test_lists_hold_every_pair_through_removals)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.01f;
	def.num_threads = 3;
	def.surface_tension = 0.0f;
	const float extent[3] = { 0.4f, 0.2f, 0.08f };
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = extent[a];
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	hsph_block_def block;
	hsph_block_def_init(&block, sizeof block);
	block.max[0] = 0.12f;
	block.max[1] = 0.15f;
	block.max[2] = 0.08f;
	ck_assert_int_eq(hsph_world_add_block(w, &block, NULL), HSPH_OK);
	hsph_outlet_def outlet;
	hsph_outlet_def_init(&outlet, sizeof outlet);
	outlet.min[0] = 0.14f;
	outlet.max[0] = 0.4f;
	outlet.max[1] = 0.2f;
	outlet.max[2] = 0.08f;
	ck_assert_int_eq(hsph_world_add_outlet(w, &outlet, NULL), HSPH_OK);
	const particle_store *ps = &w->particles;
	const float h2 = w->sph.h2;
	uint8_t *listed = calloc(ps->count, 1);
	int checked = 0, kept = 0;
	for (int step = 0; step < 400 && ps->count > 0; ++step) {
		uint64_t compactions = w->list_compactions;
		ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
		if (w->list_compactions == compactions || hsph__neighbours_stale(w))
			continue; // only the lists kept through this step's removal, and still in use
		++kept;
		for (int c = 0; c < w->nbr_chunks; ++c) {
			size_t begin, end;
			hsph__parallel_chunk_bounds(ps->count, w->nbr_chunks, c, &begin, &end);
			for (size_t i = begin; i < end; ++i) {
				const uint32_t *list = w->nbr_buffers[c].data + ps->nbr_offset[i];
				for (uint32_t k = 0; k < ps->nbr_count[i]; ++k) {
					ck_assert_uint_lt(list[k], ps->count);
					listed[list[k]] = 1;
				}
				for (size_t j = 0; j < ps->count; ++j) {
					float dx = ps->x[i] - ps->x[j], dy = ps->y[i] - ps->y[j], dz = ps->z[i] - ps->z[j];
					if (j != i && dx * dx + dy * dy + dz * dz < h2) {
						ck_assert_msg(listed[j], "step %d: particle %zu misses its neighbour %zu", step, i, j);
						++checked;
					}
				}
				for (uint32_t k = 0; k < ps->nbr_count[i]; ++k)
					listed[list[k]] = 0;
			}
		}
	}
	printf("grid: %d steps used lists kept through a removal; %d pairs within h checked against them\n", kept, checked);
	ck_assert_msg(kept >= 10, "only %d steps kept their lists through a removal", kept);
	ck_assert_int_gt(checked, 0);
	free(listed);
	hsph_world_destroy(w);
}
END_TEST

// The near lists of particle chunk after chunk (neighbours.h), walked as the force pass walks them,
// against brute force on the current positions: exactly the particles within h, in list order.
static void check_near_lists(const hsph_world *w)
{
	const particle_store *ps = &w->particles;
	const float h = w->sph.h, h2 = w->sph.h2;
	for (int c = 0; c < w->nbr_chunks; ++c) {
		size_t begin, end;
		hsph__parallel_chunk_bounds(ps->count, w->nbr_chunks, c, &begin, &end);
		neighbour_walk walk = neighbour_walk_of(w, c);
		ck_assert_ptr_nonnull(walk.near);
		for (size_t i = begin; i < end; ++i) {
			uint32_t fluid, images;
			const uint32_t *list = neighbour_walk_next(&walk, ps, i, &fluid, &images);
			ck_assert_uint_eq(images, 0); // no particle near a wall here
			uint32_t k = 0;
			for (size_t j = 0; j < ps->count; ++j) {
				float dx = ps->x[i] - ps->x[j], dy = ps->y[i] - ps->y[j], dz = ps->z[i] - ps->z[j];
				float r2 = dx * dx + dy * dy + dz * dz;
				if (j == i || !(r2 < h2 || sqrtf(r2) < h))
					continue;
				ck_assert_msg(k < fluid && list[k] == j, "particle %zu: neighbour %zu at %g h missing from its near list",
				              i, j, (double)(sqrtf(r2) / h));
				++k;
			}
			ck_assert_uint_eq(k, fluid);
		}
	}
}

// A block from (0.05, 0.03, 0.03) m to `hi` moving at 1 m/s along x without gravity, in a box 1 m
// long and `side` across, spacing 0.01 m: with a sound speed of 10 m/s the CFL step moves it
// ~0.035 h per step, which the small skin would last under two steps.
static hsph_world *moving_block(float side, const float hi[3], float surface_tension)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.01f;
	def.num_threads = 2;
	def.gravity[1] = 0.0f;
	def.stiffness = 100.0f;
	def.surface_tension = surface_tension;
	def.domain_max[0] = 1.0f;
	def.domain_max[1] = def.domain_max[2] = side;
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	hsph_block_def block;
	hsph_block_def_init(&block, sizeof block);
	const float lo[3] = { 0.05f, 0.03f, 0.03f };
	for (int a = 0; a < 3; ++a) {
		block.min[a] = lo[a];
		block.max[a] = hi[a];
	}
	block.velocity[0] = 1.0f;
	ck_assert_int_eq(hsph_world_add_block(w, &block, NULL), HSPH_OK);
	return w;
}

// The skin follows the flow (neighbours.h): a block carried at ~0.035 h per step, which the small
// skin would last under two steps, gets the large skin and near lists at its next build; slowed
// down 50 times, the small skin again. With near lists the force pass gives the accelerations of
// the whole lists (the entries beyond h give exactly zero there) up to the order of the sums.
START_TEST(test_skin_follows_the_flow)
{
	const float hi[3] = { 0.25f, 0.09f, 0.09f };
	hsph_world *w = moving_block(0.12f, hi, 0.0728f);
	particle_store *ps = &w->particles;
	int step = 0;
	for (; step < 20 && w->skin != NEIGHBOUR_SKIN_LARGE; ++step)
		ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
	ck_assert_msg(w->skin == NEIGHBOUR_SKIN_LARGE, "skin %g h after %d steps at 1 m/s", (double)w->skin, step);
	printf("grid: the large skin after %d steps at %.3f h per step (%llu builds)\n", step,
	       (double)(1.0 * w->stats.dt / w->sph.h), (unsigned long long)w->list_builds);

	// The near lists and the forces they give, on the state between two steps.
	if (hsph__neighbours_stale(w))
		ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	ck_assert(w->near_lists);
	ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
	check_near_lists(w);
	float a_max, v_max;
	ck_assert_int_eq(hsph__force_pass(w, &a_max, &v_max), HSPH_OK);
	const size_t n = ps->count;
	float *a_near = malloc(3 * n * sizeof *a_near);
	for (size_t i = 0; i < n; ++i) {
		a_near[3 * i] = ps->ax[i];
		a_near[3 * i + 1] = ps->ay[i];
		a_near[3 * i + 2] = ps->az[i];
	}
	w->near_lists = 0; // the whole lists, as with the small skin
	ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
	ck_assert_int_eq(hsph__force_pass(w, &a_max, &v_max), HSPH_OK);
	w->near_lists = 1;
	double largest = 0.0, worst = 0.0;
	size_t surface = 0;
	for (size_t i = 0; i < n; ++i) {
		const float a[3] = { ps->ax[i], ps->ay[i], ps->az[i] };
		for (int k = 0; k < 3; ++k) {
			largest = fmax(largest, fabs((double)a[k]));
			worst = fmax(worst, fabs((double)a[k] - (double)a_near[3 * i + k]));
		}
		surface += ps->curvature[i] != 0.0f;
	}
	free(a_near);
	printf("grid: near lists against whole lists: accelerations differ by %.3g m/s^2 at most (largest %.3g m/s^2, "
	       "%zu surface particles with a curvature)\n",
	       worst, largest, surface);
	ck_assert_double_gt(largest, 0.1); // the block's surface is pulled in (pressure and tension)
	ck_assert_uint_gt(surface, 0);
	ck_assert_double_le(worst, 1e-5 * largest);

	// 50 times slower: the small skin lasts ~70 steps, and the next build but one at the latest takes it.
	for (size_t i = 0; i < n; ++i) {
		ps->vx[i] *= 0.02f;
		ps->vhx[i] *= 0.02f;
	}
	int slow = 0;
	for (; slow < 400 && w->skin != NEIGHBOUR_SKIN_SMALL; ++slow)
		ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
	ck_assert_msg(w->skin == NEIGHBOUR_SKIN_SMALL, "skin %g h after %d slow steps", (double)w->skin, slow);
	ck_assert(!w->near_lists);
	printf("grid: the small skin again %d steps after the slow-down\n", slow);
	hsph_world_destroy(w);
}
END_TEST

// A moving block in a box 0.2 m wide after its first step, which builds the lists on the small skin.
static hsph_world *moving_block_first_step(const float hi[3])
{
	hsph_world *w = moving_block(0.2f, hi, 0.0f);
	ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
	ck_assert(w->skin == NEIGHBOUR_SKIN_SMALL);
	return w;
}

// The large skin holds longer lists and the near lists: where that would pass max_memory_mib the
// lists keep the small skin, and the world steps on.
START_TEST(test_large_skin_within_memory_limit)
{
	// 7200 particles, so that the large skin's lists take more than a whole MiB beyond the small one's.
	const float hi[3] = { 0.55f, 0.15f, 0.15f };
	hsph_world *w = moving_block_first_step(hi);
	uint64_t lists = 0;
	for (int c = 0; c < w->nbr_buffer_count; ++c)
		lists += (uint64_t)w->nbr_buffers[c].capacity * sizeof(uint32_t);
	const uint64_t bytes = hsph__world_memory_bytes(w), mib = 1u << 20;
	// A limit above what the world holds but below what the large skin would take.
	const uint64_t limit = (bytes + lists + lists / 2 - 1) / mib;
	ck_assert_msg(limit * mib >= bytes, "no whole MiB between %llu and %llu bytes", (unsigned long long)bytes,
	              (unsigned long long)(bytes + lists + lists / 2));
	w->def.max_memory_mib = (uint32_t)limit;
	for (int step = 0; step < 12; ++step) {
		ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
		ck_assert_msg(w->skin == NEIGHBOUR_SKIN_SMALL, "step %d: skin %g h under a limit of %llu MiB", step,
		              (double)w->skin, (unsigned long long)limit);
	}
	ck_assert_uint_ge(w->list_builds, 5); // rebuilt every ~2 steps: the large skin was asked for
	ck_assert_uint_le(hsph__world_memory_bytes(w), limit * mib);
	printf("grid: %zu particles at %.2f MiB, lists %.2f MiB: the small skin kept under max_memory_mib = %llu "
	       "(%llu builds in 13 steps)\n",
	       w->particles.count, (double)bytes / (double)mib, (double)lists / (double)mib, (unsigned long long)limit,
	       (unsigned long long)w->list_builds);
	w->def.max_memory_mib = 0; // no limit: the large skin at the next build
	for (int step = 0; step < 4 && w->skin != NEIGHBOUR_SKIN_LARGE; ++step)
		ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
	ck_assert(w->skin == NEIGHBOUR_SKIN_LARGE);
	hsph_world_destroy(w);
}
END_TEST

// Entries in the lists of the last build, all chunks.
static uint64_t list_entries(const hsph_world *w)
{
	uint64_t entries = 0;
	for (int c = 0; c < w->nbr_chunks; ++c)
		entries += w->nbr_buffers[c].size;
	return entries;
}

// The lists grow with the fluid's compression at their builds. Under max_memory_mib a build whose
// lists would not fit fails with HSPH_ERROR_LIMIT, says so with the limit, and leaves the world
// under it; with the limit lifted the same build goes through, and its lists are larger than the
// room the limit left (so the refusal was needed).
START_TEST(test_list_growth_within_memory_limit)
{
	const float hi[3] = { 0.55f, 0.15f, 0.15f };
	hsph_world *w = moving_block_first_step(hi);
	const uint64_t mib = 1u << 20, bytes = hsph__world_memory_bytes(w);
	const uint32_t limit = (uint32_t)(bytes / mib + 1);
	// The block squeezed to half its size about its centre: eight times the neighbours per particle.
	particle_store *ps = &w->particles;
	const float centre[3] = { 0.3f, 0.09f, 0.09f };
	for (size_t i = 0; i < ps->count; ++i) {
		ps->x[i] = centre[0] + 0.5f * (ps->x[i] - centre[0]);
		ps->y[i] = centre[1] + 0.5f * (ps->y[i] - centre[1]);
		ps->z[i] = centre[2] + 0.5f * (ps->z[i] - centre[2]);
	}
	w->lists_valid = 0; // (moved behind the step's back: the lists must be built again)
	w->def.max_memory_mib = limit;
	hsph_result squeezed = hsph_world_step(w, HSPH_DT_AUTO);
	ck_assert_msg(squeezed == HSPH_ERROR_LIMIT, "%d: %s", (int)squeezed, hsph_world_last_error(w));
	char expected[64];
	snprintf(expected, sizeof expected, "max_memory_mib = %u", limit);
	ck_assert_msg(strstr(hsph_world_last_error(w), "neighbour lists") != NULL &&
	                  strstr(hsph_world_last_error(w), expected) != NULL,
	              "message: %s", hsph_world_last_error(w));
	ck_assert_uint_le(hsph__world_memory_bytes(w), (uint64_t)limit * mib);
	const uint64_t room = hsph__world_list_room(w);
	printf("grid: %s\n", hsph_world_last_error(w));
	w->def.max_memory_mib = 0;
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	ck_assert_uint_gt(list_entries(w) * sizeof(uint32_t), room);
	hsph_world_destroy(w);
}
END_TEST

// A world on the large skin whose lists no longer fit in what a lowered max_memory_mib leaves them
// takes the small skin at its next build, whose lists do fit, and steps on.
START_TEST(test_large_skin_gives_way_under_memory_limit)
{
	const float hi[3] = { 0.95f, 0.15f, 0.15f };
	hsph_world *w = moving_block_first_step(hi);
	const uint64_t small = list_entries(w) * sizeof(uint32_t);
	for (int step = 0; step < 20 && w->skin != NEIGHBOUR_SKIN_LARGE; ++step)
		ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
	ck_assert(w->skin == NEIGHBOUR_SKIN_LARGE);
	// With its near lists: no more entries than the lists, and two counts per particle.
	const uint64_t large = (2 * list_entries(w) + 2 * w->particles.count) * sizeof(uint32_t);
	// The largest whole MiB that leaves the lists less room than the large skin needs; it must leave
	// the small skin's lists 10 % more than they took.
	uint32_t limit = (uint32_t)(hsph__world_memory_bytes(w) >> 20) + 1;
	for (w->def.max_memory_mib = limit; limit > 1 && hsph__world_list_room(w) >= large;)
		w->def.max_memory_mib = --limit;
	const uint64_t room = hsph__world_list_room(w);
	ck_assert_msg(room < large && room >= small + small / 10,
	              "no whole MiB between the small skin's %llu and the large skin's %llu bytes of lists",
	              (unsigned long long)small, (unsigned long long)large);
	w->lists_valid = 0; // the next step builds
	ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
	ck_assert(w->skin == NEIGHBOUR_SKIN_SMALL && !w->near_lists);
	ck_assert_uint_le(hsph__world_memory_bytes(w), (uint64_t)limit << 20);
	printf("grid: the large skin (%.2f MiB of lists) gave way to the small one (%.2f MiB) under max_memory_mib = %u\n",
	       (double)large / 1048576.0, (double)small / 1048576.0, limit);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_ranges_for_points_outside)
{
	// Reflected query points lie outside the box, and a particle can be outside it for a step: the
	// ranges must still hold every particle within reach.
	const float h = 0.01f, reach = 0.011f;
	hsph_world *w = random_world(3000, h, 1, 4242);
	particle_store *ps = &w->particles;
	uint64_t seed = 5;
	for (size_t i = 0; i < ps->count; i += 7) // push some particles just outside a face
		ps->y[i] = w->def.domain_min[1] - (float)(0.5 * reach * next_uniform(&seed));
	hsph__grid_sort(&w->grid, ps);
	for (int t = 0; t < 2000; ++t) {
		float q[3];
		for (int a = 0; a < 3; ++a)
			q[a] = w->def.domain_min[a] - reach +
			       (float)next_uniform(&seed) * (w->def.domain_max[a] - w->def.domain_min[a] + 2 * reach);
		index_range ranges[GRID_MAX_RANGES];
		int nr = hsph__grid_ranges(&w->grid, q, reach, ranges);
		size_t in_ranges = 0, brute = 0;
		for (int r = 0; r < nr; ++r)
			for (uint32_t j = ranges[r].begin; j < ranges[r].end; ++j) {
				float dx = q[0] - ps->x[j], dy = q[1] - ps->y[j], dz = q[2] - ps->z[j];
				in_ranges += dx * dx + dy * dy + dz * dz < reach * reach;
			}
		for (size_t j = 0; j < ps->count; ++j) {
			float dx = q[0] - ps->x[j], dy = q[1] - ps->y[j], dz = q[2] - ps->z[j];
			brute += dx * dx + dy * dy + dz * dz < reach * reach;
		}
		ck_assert_msg(in_ranges == brute, "query (%g %g %g): %zu of %zu found", q[0], q[1], q[2], in_ranges, brute);
	}
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_sort_keeps_identity)
{
	// After the sort every carried array still belongs to the same id.
	hsph_world *w = random_world(2000, 0.01f, 1, 99);
	particle_store *ps = &w->particles;
	float *x_by_id = malloc(ps->count * sizeof *x_by_id);
	float *vy_by_id = malloc(ps->count * sizeof *vy_by_id);
	for (size_t i = 0; i < ps->count; ++i) {
		ps->vy[i] = 0.5f * ps->x[i] + (float)ps->id[i];
		x_by_id[ps->id[i]] = ps->x[i];
		vy_by_id[ps->id[i]] = ps->vy[i];
	}
	hsph__grid_sort(&w->grid, ps);
	for (size_t i = 0; i < ps->count; ++i) {
		ck_assert(ps->x[i] == x_by_id[ps->id[i]]);
		ck_assert(ps->vy[i] == vy_by_id[ps->id[i]]);
	}
	free(x_by_id);
	free(vy_by_id);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_empty_and_far_outside)
{
	// A grid over a small box; a NaN and far-away coordinates land in border cells, never outside.
	cell_grid g;
	float lo[3] = { 0, 0, 0 }, hi[3] = { 0.1f, 0.1f, 0.1f };
	ck_assert_int_eq(hsph__grid_init(&g, lo, hi, 0.04f), 0);
	int c[3];
	hsph__grid_cell_coords(&g, NAN, -1e30f, 1e30f, c);
	for (int a = 0; a < 3; ++a)
		ck_assert(c[a] >= 0 && c[a] < g.dims[a]);
	hsph__grid_free(&g);
	ck_assert_int_eq(hsph__grid_init(&g, lo, (float[3]){ 1e4f, 1e4f, 1e4f }, 1e-3f), -2); // too many cells
	hsph__grid_free(&g);
}
END_TEST

Suite *grid_suite(void)
{
	Suite *s = suite_create("grid");
	TCase *tc = tcase_create("grid");
	tcase_set_timeout(tc, 120);
	tcase_add_test(tc, test_ranges_match_brute_force);
	tcase_add_test(tc, test_neighbour_lists_match_brute_force);
	tcase_add_test(tc, test_lists_kept_through_removal);
	tcase_add_test(tc, test_lists_hold_every_pair_through_removals);
	tcase_add_test(tc, test_skin_follows_the_flow);
	tcase_add_test(tc, test_large_skin_within_memory_limit);
	tcase_add_test(tc, test_list_growth_within_memory_limit);
	tcase_add_test(tc, test_large_skin_gives_way_under_memory_limit);
	tcase_add_test(tc, test_ranges_for_points_outside);
	tcase_add_test(tc, test_sort_keeps_identity);
	tcase_add_test(tc, test_empty_and_far_outside);
	suite_add_tcase(s, tc);
	return s;
}
