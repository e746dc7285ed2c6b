// hemosph bench: the timing harness. A dam break is built through the public API for each size and
// thread count, warmed up, then timed step by step with the per-phase timings of hsph_step_stats.
// Then the other sections (--section picks some): the free surface, the FEM, the vessel scene, the
// renderer, and the real-time table of the trainer scenes (bench_realtime.c).
// _GNU_SOURCE for pthread_setaffinity_np, which pins --host-load's busy thread (Linux only).
#if defined(__linux__)
#define _GNU_SOURCE
#else
#define _POSIX_C_SOURCE 200809L
#endif

#include <errno.h>
#include <pthread.h>
#if defined(__linux__)
#include <sched.h>
#endif
#include <stddef.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "cli.h"
#include "hemosph/scene.h"
#ifdef HSPH_HAVE_RENDER
#include "hemosph/render.h"
#endif
#include "hemosph/host.h"
#include "hemosph/mesh.h"
#include "hemosph/surface.h"

// Bytes the library holds, counted through the allocator hook (host.h): every block carries its size
// in a 16-byte header (which keeps malloc's alignment). The library grows the neighbour buffers inside
// its parallel loops, so the counters are atomic where the compiler offers it.
typedef struct alloc_counter {
	size_t live, peak;
} alloc_counter;
static alloc_counter bench_bytes;
#define ALLOC_HEADER 16

static void count_bytes(ptrdiff_t delta)
{
#if defined(__GNUC__)
	size_t live = __atomic_add_fetch(&bench_bytes.live, (size_t)delta, __ATOMIC_RELAXED);
	size_t peak = __atomic_load_n(&bench_bytes.peak, __ATOMIC_RELAXED);
	while (live > peak && !__atomic_compare_exchange_n(&bench_bytes.peak, &peak, live, 1, __ATOMIC_RELAXED,
	                                                    __ATOMIC_RELAXED))
		;
#else
	bench_bytes.live += (size_t)delta;
	if (bench_bytes.live > bench_bytes.peak)
		bench_bytes.peak = bench_bytes.live;
#endif
}

static void *counting_alloc(size_t size, void *user)
{
	(void)user;
	char *p = malloc(size + ALLOC_HEADER);
	if (p == NULL)
		return NULL;
	memcpy(p, &size, sizeof size);
	count_bytes((ptrdiff_t)size);
	return p + ALLOC_HEADER;
}

static void *counting_realloc(void *ptr, size_t size, void *user)
{
	if (ptr == NULL)
		return counting_alloc(size, user);
	char *base = (char *)ptr - ALLOC_HEADER;
	size_t old;
	memcpy(&old, base, sizeof old);
	char *p = realloc(base, size + ALLOC_HEADER);
	if (p == NULL)
		return NULL;
	memcpy(p, &size, sizeof size);
	count_bytes((ptrdiff_t)size - (ptrdiff_t)old);
	return p + ALLOC_HEADER;
}

static void counting_free(void *ptr, void *user)
{
	(void)user;
	if (ptr == NULL)
		return;
	char *base = (char *)ptr - ALLOC_HEADER;
	size_t old;
	memcpy(&old, base, sizeof old);
	count_bytes(-(ptrdiff_t)old);
	free(base);
}

// One measurement: ns_per_particle_step is the mean cost (total step time / particle-steps: steps that
// rebuild the neighbour lists are part of the price), ns_median the median step (robust to the odd
// slow step from the OS); the phase times are means per step.
typedef struct bench_row {
	uint32_t particles;
	unsigned threads;
	int tension;          // surface tension on (the default sigma) or off
	uint64_t steps;
	double ns_per_particle_step;
	double ns_median;
	double steps_per_s;
	double neighbours;
	double grid_ms, density_ms, forces_ms, integrate_ms, step_ms;
	double bytes_per_particle; // bytes the library holds after the run, per particle
	double peak_per_particle;  // the most it held at any time (creation included), per particle
} bench_row;

int hsph_cli_bench_compare_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

void hsph_cli_bench_phases_add(hsph_cli_bench_phases *p, const hsph_step_stats *st)
{
	p->grid_ms += st->grid_ms;
	p->density_ms += st->density_ms;
	p->forces_ms += st->forces_ms;
	p->integrate_ms += st->integrate_ms;
	p->fem_ms += st->fem_ms;
	p->sources_ms += st->sources_ms;
	p->coupling_ms += st->coupling_ms;
}

void hsph_cli_bench_phases_scale(hsph_cli_bench_phases *p, double factor)
{
	p->grid_ms *= factor;
	p->density_ms *= factor;
	p->forces_ms *= factor;
	p->integrate_ms *= factor;
	p->fem_ms *= factor;
	p->sources_ms *= factor;
	p->coupling_ms *= factor;
}

// The dam break of the brief: a block a x 2a x a at the corner of a 4a x 2.5a x a box, spacing
// 0.01 m, water-like fluid. a is a whole number of spacings so the lattice fills the block exactly.
hsph_result hsph_cli_bench_dam_world(uint64_t n, unsigned threads, int tension, int solver, hsph_world **out,
                                     char *error, size_t error_size)
{
	const float dx = 0.01f;
	double cells = round(cbrt((double)n / 2.0));
	if (cells < 1.0)
		cells = 1.0;
	float a = dx * (float)cells;
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = dx;
	def.support = 0.0f; // 2 dx
	def.rest_density = 1000.0f;
	def.stiffness = 1000.0f;
	def.viscosity = 0.001f;
	def.gravity[0] = 0.0f;
	def.gravity[1] = -9.81f;
	def.gravity[2] = 0.0f;
	def.num_threads = (int)threads;
	def.solver = solver;
	if (!tension)
		def.surface_tension = 0.0f; // 0 turns the colour-field passes off
	float extent[3] = { 4.0f * a, 2.5f * a, a };
	for (int k = 0; k < 3; ++k) {
		def.domain_min[k] = 0.0f;
		// The library needs every side at least 2 h = 4 dx; tiny sizes get a little room.
		def.domain_max[k] = extent[k] > 4.5f * dx ? extent[k] : 4.5f * dx;
	}
	hsph_result r = hsph_world_create(&def, out, error, error_size);
	if (r != HSPH_OK)
		return r;
	hsph_block_def block;
	hsph_block_def_init(&block, sizeof block);
	block.max[0] = a;
	block.max[1] = 2.0f * a;
	block.max[2] = a;
	r = hsph_world_add_block(*out, &block, NULL);
	if (r != HSPH_OK) {
		snprintf(error, error_size, "cannot add the block: %s", hsph_world_last_error(*out));
		hsph_world_destroy(*out);
		*out = NULL;
	}
	return r;
}

static int make_world(uint64_t n, unsigned threads, int tension, hsph_world **out)
{
	char error[512];
	if (hsph_cli_bench_dam_world(n, threads, tension, HSPH_SOLVER_WCSPH, out, error, sizeof error) != HSPH_OK) {
		hsph_cli_error("bench: cannot create a world for %" PRIu64 " particles: %s", n, error);
		return -1;
	}
	return 0;
}

static int step_once(hsph_world *w, hsph_step_stats *st)
{
	hsph_result r = hsph_world_step(w, HSPH_DT_AUTO);
	if (r != HSPH_OK) {
		hsph_cli_error("bench: step failed (%s): %s", hsph_result_string(r), hsph_world_last_error(w));
		return -1;
	}
	memset(st, 0, sizeof *st);
	hsph_world_get_step_stats(w, st, sizeof *st);
	return 0;
}

// *steps == 0: choose the count from the warm-up (about 2 s of stepping) and return it, so the other
// thread counts of the same size time the very same steps (the results are bitwise the same for any
// thread count, so every row of a size covers the same stretch of the flow).
static int measure(uint64_t size, unsigned threads, int tension, uint64_t warmup, uint64_t *steps_io, bench_row *row)
{
	hsph_world *w;
	size_t live0 = bench_bytes.live;
	bench_bytes.peak = live0;
	if (make_world(size, threads, tension, &w) != 0)
		return -1;
	hsph_step_stats st;
	double warm_ms = 0.0;
	uint64_t warm_counted = 0;
	for (uint64_t i = 0; i < warmup; ++i) {
		if (step_once(w, &st) != 0)
			goto fail;
		// The first steps grow buffers; the second half of the warm-up predicts the steady cost.
		if (2 * i >= warmup) {
			warm_ms += st.wall_ms;
			++warm_counted;
		}
	}
	uint64_t steps = *steps_io;
	if (steps == 0) {
		double per_step = warm_counted ? warm_ms / (double)warm_counted : 0.0;
		if (per_step <= 0.0 && step_once(w, &st) == 0)
			per_step = st.wall_ms;
		double target = per_step > 0.0 ? 2000.0 / per_step : 1000.0;
		// At least 30 steps: the lists are rebuilt every few steps, and a shorter window at the
		// largest sizes could hold no rebuild at all and look cheaper than it is.
		steps = target < 30.0 ? 30 : target > 1e6 ? 1000000 : (uint64_t)target;
		*steps_io = steps;
	}
	double *ns = malloc(steps * sizeof *ns);
	if (ns == NULL) {
		hsph_cli_error("bench: out of memory");
		goto fail;
	}
	memset(row, 0, sizeof *row);
	row->threads = threads;
	row->tension = tension;
	row->steps = steps;
	for (uint64_t i = 0; i < steps; ++i) {
		if (step_once(w, &st) != 0) {
			free(ns);
			goto fail;
		}
		ns[i] = st.particles ? st.wall_ms * 1e6 / st.particles : 0.0;
		row->particles = st.particles;
		row->neighbours += st.neighbours_mean;
		row->grid_ms += st.grid_ms;
		row->density_ms += st.density_ms;
		row->forces_ms += st.forces_ms;
		row->integrate_ms += st.integrate_ms;
		row->step_ms += st.wall_ms;
	}
	qsort(ns, steps, sizeof *ns, hsph_cli_bench_compare_double);
	row->ns_median = steps % 2 ? ns[steps / 2] : 0.5 * (ns[steps / 2 - 1] + ns[steps / 2]);
	free(ns);
	row->ns_per_particle_step = row->particles ? row->step_ms * 1e6 / ((double)steps * row->particles) : 0.0;
	row->steps_per_s = row->step_ms > 0.0 ? 1e3 * (double)steps / row->step_ms : 0.0;
	double inv = 1.0 / (double)steps;
	row->neighbours *= inv;
	row->grid_ms *= inv;
	row->density_ms *= inv;
	row->forces_ms *= inv;
	row->integrate_ms *= inv;
	row->step_ms *= inv;
	if (row->particles > 0) {
		row->bytes_per_particle = (double)(bench_bytes.live - live0) / row->particles;
		row->peak_per_particle = (double)(bench_bytes.peak - live0) / row->particles;
	}
	hsph_world_destroy(w);
	return 0;
fail:
	hsph_world_destroy(w);
	return -1;
}

// Free-surface extraction (hsph_world_extract_surface) on a dam break after `settle` steps: the
// median of repeated extractions of the same frame (the first one, which grows the buffers, is not
// counted), for each resolution.
typedef struct surface_row {
	uint32_t particles;
	unsigned threads;
	float cell_fraction;
	unsigned repeats;
	double ms_median, ms_min;
	size_t vertices, triangles;
} surface_row;

static int measure_surface(uint64_t size, unsigned threads, uint64_t settle, float cell_fraction, surface_row *row)
{
	hsph_world *w;
	if (make_world(size, threads, 1, &w) != 0)
		return -1;
	hsph_surface *surface = NULL;
	double *ms = NULL;
	hsph_step_stats st;
	for (uint64_t i = 0; i < settle; ++i)
		if (step_once(w, &st) != 0)
			goto fail;
	if (hsph_surface_create(&surface) != HSPH_OK) {
		hsph_cli_error("bench: out of memory");
		goto fail;
	}
	hsph_surface_def def;
	hsph_surface_def_init(&def, sizeof def);
	def.cell_fraction = cell_fraction;
	enum { max_repeats = 200 };
	if ((ms = malloc(max_repeats * sizeof *ms)) == NULL) {
		hsph_cli_error("bench: out of memory");
		goto fail;
	}
	memset(row, 0, sizeof *row);
	double spent = 0.0;
	unsigned n = 0;
	// At least 5 timed extractions, then until about half a second has gone.
	for (int k = -1; k < max_repeats && (n < 5 || spent < 500.0); ++k) {
		double t0 = hsph_cli_now();
		hsph_result r = hsph_world_extract_surface(w, &def, surface);
		double t = (hsph_cli_now() - t0) * 1e3;
		if (r != HSPH_OK) {
			hsph_cli_error("bench: surface extraction failed (%s): %s", hsph_result_string(r), hsph_world_last_error(w));
			goto fail;
		}
		if (k >= 0) {
			ms[n++] = t;
			spent += t;
		}
	}
	qsort(ms, n, sizeof *ms, hsph_cli_bench_compare_double);
	hsph_surface_view view;
	memset(&view, 0, sizeof view);
	hsph_surface_get_view(surface, &view, sizeof view);
	hsph_world_info info;
	memset(&info, 0, sizeof info);
	hsph_world_get_info(w, &info, sizeof info);
	row->particles = info.particles;
	row->threads = threads;
	row->cell_fraction = cell_fraction;
	row->repeats = n;
	row->ms_median = n % 2 ? ms[n / 2] : 0.5 * (ms[n / 2 - 1] + ms[n / 2]);
	row->ms_min = ms[0];
	row->vertices = view.vertex_count;
	row->triangles = view.triangle_count;
	free(ms);
	hsph_surface_destroy(surface);
	hsph_world_destroy(w);
	return 0;
fail:
	free(ms);
	hsph_surface_destroy(surface);
	hsph_world_destroy(w);
	return -1;
}

// The tissue FEM (mesh.h) on the vessel of scenes/vessel.ini: a tube of 12 x 8 x 1 cells = 576
// tetrahedra (the paper's vessel had 560), both ends fixed, no fluid. Two cases: sagging under gravity
// at dt = 10 ms (scenes/vessel.ini), and the wall of scenes/vessel_flow.ini (E = 50 kPa) at its haptic
// step of 1 ms under a pressure on its inner wall as the blood's (1 kPa +- 50 % at 72 beats/min, +- 20 %
// from node to node and step to step), which keeps the solver busy as the coupled scene does. Mean ms
// per step of each phase (hsph_mesh_stats) and of the whole FEM (hsph_step_stats.fem_ms), the median
// FEM step, CG iterations per step, and the volume at the end against the rest volume.
typedef struct fem_row {
	size_t tets;
	int rotation;
	uint64_t steps;
	double rotation_ms, assembly_ms, solve_ms, fem_ms, fem_median, iterations, volume_ratio;
} fem_row;

typedef struct fem_case {
	const char *name;
	double dt;       // s
	float young;     // Pa
	int pulsing;     // the pressure load on the inner wall
} fem_case;

// The pressure of the pulsing case at step s on the inner nodes (normal: their outward unit normals).
static void fem_pressure(uint64_t s, double dt, size_t count, const float *normal, uint32_t *noise, float *force)
{
	const double pi = 3.14159265358979323846;
	const double area = 2.0 * pi * 0.003 * 0.024 / (double)count, p = 1e3 * (1.0 + 0.5 * sin(2.0 * pi * 1.2 * s * dt));
	for (size_t k = 0; k < count; ++k) {
		*noise = *noise * 1664525u + 1013904223u;
		double uneven = 1.0 + 0.4 * ((double)(*noise >> 8) / 16777216.0 - 0.5);
		for (int a = 0; a < 3; ++a)
			force[3 * k + a] = (float)(p * area * uneven * normal[3 * k + a]);
	}
}

static int measure_fem(const fem_case *fc, int rotation, uint64_t warmup, uint64_t steps, fem_row *row)
{
	char error[512];
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.num_threads = 1;
	hsph_world *w = NULL;
	if (hsph_world_create(&def, &w, error, sizeof error) != HSPH_OK) {
		hsph_cli_error("bench: cannot create a world: %s", error);
		return -1;
	}
	hsph_tube_mesh_params tube = { { 0.038f, 0.05f, 0.05f }, 0.003f, 0.0015f, 0.024f, 12, 8, 1 };
	hsph_mesh_data data;
	if (hsph_mesh_generate_tube(&tube, &data, error, sizeof error) != HSPH_OK) {
		hsph_cli_error("bench: %s", error);
		hsph_world_destroy(w);
		return -1;
	}
	hsph_mesh_def md;
	hsph_mesh_def_init(&md, sizeof md);
	md.name = "vessel";
	md.rotation = rotation;
	md.young = fc->young;
	md.node_count = data.node_count;
	md.nodes = data.nodes;
	md.tet_count = data.tet_count;
	md.tets = data.tets;
	hsph_mesh_id id;
	hsph_result r = hsph_world_add_mesh(w, &md, &id);
	hsph_mesh_data_free(&data);
	const float lo0[3] = { 0.0379f, 0.0f, 0.0f }, hi0[3] = { 0.0381f, 0.1f, 0.1f };
	const float lo1[3] = { 0.0619f, 0.0f, 0.0f }, hi1[3] = { 0.0621f, 0.1f, 0.1f };
	if (r == HSPH_OK)
		r = hsph_mesh_fix_nodes_in_box(w, id, lo0, hi0, 1, NULL);
	if (r == HSPH_OK)
		r = hsph_mesh_fix_nodes_in_box(w, id, lo1, hi1, 1, NULL);
	double *ms = malloc(steps * sizeof *ms);
	// The inner wall's nodes (radius 3 mm about the axis y = z = 0.05 m) and their outward normals.
	hsph_mesh_view view;
	size_t inner_count = 0;
	uint32_t *inner = NULL, noise = 12345u;
	float *normal = NULL, *force = NULL;
	if (r == HSPH_OK)
		r = hsph_mesh_get_view(w, id, &view, sizeof view);
	if (r == HSPH_OK && fc->pulsing) {
		inner = malloc(view.node_count * sizeof *inner);
		normal = malloc(3 * view.node_count * sizeof *normal);
		force = malloc(3 * view.node_count * sizeof *force);
		for (size_t i = 0; inner && normal && force && i < view.node_count; ++i) {
			const float *q = view.rest_positions + 3 * i;
			double y = q[1] - 0.05, z = q[2] - 0.05, rad = sqrt(y * y + z * z);
			if (rad < 0.0031) {
				inner[inner_count] = (uint32_t)i;
				normal[3 * inner_count] = 0.0f;
				normal[3 * inner_count + 1] = (float)(y / rad);
				normal[3 * inner_count + 2] = (float)(z / rad);
				inner_count++;
			}
		}
	}
	if (r != HSPH_OK || ms == NULL || (fc->pulsing && (!inner || !normal || !force))) {
		hsph_cli_error("bench: cannot set up the vessel: %s", r != HSPH_OK ? hsph_world_last_error(w) : "out of memory");
		free(ms);
		free(inner);
		free(normal);
		free(force);
		hsph_world_destroy(w);
		return -1;
	}
	memset(row, 0, sizeof *row);
	row->tets = md.tet_count;
	row->rotation = rotation;
	row->steps = steps;
	for (uint64_t i = 0; i < warmup + steps; ++i) {
		if (fc->pulsing) {
			fem_pressure(i, fc->dt, inner_count, normal, &noise, force);
			r = hsph_mesh_add_node_forces(w, id, inner_count, inner, force);
		}
		if (r == HSPH_OK)
			r = hsph_world_step(w, fc->dt);
		if (r != HSPH_OK) {
			hsph_cli_error("bench: FEM step failed (%s): %s", hsph_result_string(r), hsph_world_last_error(w));
			free(ms);
			free(inner);
			free(normal);
			free(force);
			hsph_world_destroy(w);
			return -1;
		}
		if (i < warmup)
			continue;
		hsph_step_stats st;
		hsph_mesh_stats ms_stats;
		memset(&st, 0, sizeof st);
		memset(&ms_stats, 0, sizeof ms_stats);
		hsph_world_get_step_stats(w, &st, sizeof st);
		hsph_mesh_get_stats(w, id, &ms_stats, sizeof ms_stats);
		row->rotation_ms += ms_stats.rotation_ms;
		row->assembly_ms += ms_stats.assembly_ms;
		row->solve_ms += ms_stats.solve_ms;
		row->iterations += ms_stats.cg_iterations;
		row->fem_ms += st.fem_ms;
		ms[i - warmup] = st.fem_ms;
	}
	hsph_mesh_stats end_stats;
	memset(&end_stats, 0, sizeof end_stats);
	hsph_mesh_get_stats(w, id, &end_stats, sizeof end_stats);
	row->volume_ratio = end_stats.rest_volume > 0.0 ? end_stats.volume / end_stats.rest_volume : 0.0;
	qsort(ms, steps, sizeof *ms, hsph_cli_bench_compare_double);
	row->fem_median = steps % 2 ? ms[steps / 2] : 0.5 * (ms[steps / 2 - 1] + ms[steps / 2]);
	double inv = 1.0 / (double)steps;
	row->rotation_ms *= inv;
	row->assembly_ms *= inv;
	row->solve_ms *= inv;
	row->iterations *= inv;
	row->fem_ms *= inv;
	free(ms);
	free(inner);
	free(normal);
	free(force);
	hsph_world_destroy(w);
	return 0;
}

// A whole scene (scenes/vessel_flow.ini: fluid, FEM, coupling, sources) stepped with its own settings:
// ms per world step (mean, median) and per phase, and the real-time factor (simulated / wall time).
typedef struct scene_row {
	unsigned threads;
	uint64_t steps;
	uint32_t particles;
	double step_ms, median_ms, fluid_ms, realtime;
	hsph_cli_bench_phases phases; // as hsph_step_stats has them
} scene_row;

static int measure_scene(const char *path, unsigned threads, uint64_t warmup, uint64_t steps, scene_row *row)
{
	hsph_scene *scene = NULL;
	hsph_world *w = NULL;
	char error[1024];
	if (hsph_scene_load(path, &scene, error, sizeof error) != HSPH_OK ||
	    hsph_scene_create_world(scene, &w, error, sizeof error) != HSPH_OK) {
		hsph_cli_error("bench: %s", error);
		hsph_scene_destroy(scene);
		return -1;
	}
	hsph_run_settings rs;
	hsph_scene_get_run_settings(scene, &rs, sizeof rs);
	hsph_scene_destroy(scene);
	hsph_world_set_num_threads(w, (int)threads);
	double *ms = malloc(steps * sizeof *ms);
	if (ms == NULL) {
		hsph_world_destroy(w);
		return -1;
	}
	memset(row, 0, sizeof *row);
	row->threads = threads;
	row->steps = steps;
	double simulated = 0.0, wall = 0.0;
	for (uint64_t i = 0; i < warmup + steps; ++i) {
		hsph_result r = hsph_world_step(w, rs.dt > 0.0 ? rs.dt : HSPH_DT_AUTO);
		if (r != HSPH_OK) {
			hsph_cli_error("bench: %s: step %" PRIu64 " failed (%s): %s", path, i, hsph_result_string(r),
			               hsph_world_last_error(w));
			free(ms);
			hsph_world_destroy(w);
			return -1;
		}
		if (i < warmup)
			continue;
		hsph_step_stats st;
		memset(&st, 0, sizeof st);
		hsph_world_get_step_stats(w, &st, sizeof st);
		ms[i - warmup] = st.wall_ms;
		wall += st.wall_ms * 1e-3;
		simulated += st.dt;
		row->step_ms += st.wall_ms;
		row->fluid_ms += st.grid_ms + st.density_ms + st.forces_ms + st.integrate_ms - st.coupling_ms;
		// The coupling's pair search runs inside grid_ms and its forces inside forces_ms (world.c):
		// the two parts are not told apart, so both columns are shown without the coupling.
		hsph_cli_bench_phases_add(&row->phases, &st);
		row->particles = st.particles;
	}
	qsort(ms, steps, sizeof *ms, hsph_cli_bench_compare_double);
	row->median_ms = ms[steps / 2];
	double inv = 1.0 / (double)steps;
	row->step_ms *= inv;
	row->fluid_ms *= inv;
	hsph_cli_bench_phases_scale(&row->phases, inv);
	row->realtime = wall > 0.0 ? simulated / wall : 0.0;
	free(ms);
	hsph_world_destroy(w);
	return 0;
}

#ifdef HSPH_HAVE_RENDER
// ms per 640 x 480 frame (particles as impostor spheres, the box and the text) of the dam break.
static int measure_render(uint64_t size, double *ms_out, uint32_t *particles)
{
	hsph_world *w;
	if (make_world(size, 1, 1, &w) != 0)
		return -1;
	for (int i = 0; i < 20; ++i)
		hsph_world_step(w, HSPH_DT_AUTO);
	hsph_render_settings rs;
	hsph_render_settings_init(&rs, sizeof rs);
	hsph_renderer *r = NULL;
	char error[512];
	if (hsph_renderer_create(&rs, &r, error, sizeof error) != HSPH_OK) {
		hsph_cli_error("bench: %s", error);
		hsph_world_destroy(w);
		return -1;
	}
	hsph_render_world(r, w, NULL); // warm-up: the first frame compiles the rasteriser's shaders
	const int frames = 10;
	double t0 = hsph_cli_now();
	for (int f = 0; f < frames; ++f)
		hsph_render_world(r, w, NULL);
	*ms_out = (hsph_cli_now() - t0) * 1e3 / frames;
	hsph_world_info info;
	hsph_world_get_info(w, &info, sizeof info);
	*particles = info.particles;
	hsph_renderer_destroy(r);
	hsph_world_destroy(w);
	return 0;
}
#endif

// One CSV row per run: size, thread count and surface tension (on or off, as --tension asked), then
// its columns. (Until the tenth session a row held both settings, the off run in off_* columns, so a
// run with --tension off left the main columns empty; tools/plot_bench.py reads both layouts.)
#define CSV_COLUMNS "steps,ns_per_particle_step,ns_median,steps_per_s,neighbours_mean,grid_ms,density_ms,forces_ms," \
                    "integrate_ms,step_ms,bytes_per_particle,peak_bytes_per_particle"
static const char csv_header[] = "particles,threads,tension," CSV_COLUMNS "\n";

static void csv_fields(FILE *csv, const bench_row *r)
{
	fprintf(csv, "%" PRIu64 ",%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g", r->steps, r->ns_per_particle_step,
	        r->ns_median, r->steps_per_s, r->neighbours, r->grid_ms, r->density_ms, r->forces_ms, r->integrate_ms,
	        r->step_ms, r->bytes_per_particle, r->peak_per_particle);
}

// Of `repeats` measurements of the same thing, the one with the median ns per particle-step: the
// machine's noise (other processes, frequency changes) only ever makes a run slower.
static int measure_median(uint64_t size, unsigned threads, int tension, uint64_t warmup, uint64_t *steps,
                          unsigned repeats, bench_row *out)
{
	bench_row runs[16];
	if (repeats > 16)
		repeats = 16;
	for (unsigned k = 0; k < repeats; ++k)
		if (measure(size, threads, tension, warmup, steps, &runs[k]) != 0)
			return -1;
	for (unsigned k = 1; k < repeats; ++k) // insertion sort by cost
		for (unsigned m = k; m > 0 && runs[m].ns_per_particle_step < runs[m - 1].ns_per_particle_step; --m) {
			bench_row t = runs[m];
			runs[m] = runs[m - 1];
			runs[m - 1] = t;
		}
	*out = runs[repeats / 2];
	return 0;
}

static void print_row(const bench_row *r)
{
	printf("%9" PRIu32 " %7u %7s %6" PRIu64 " %9.1f %7.1f %9.1f %6.2f %8.3f %9.3f %9.3f %9.3f %9.3f %7.0f\n", r->particles,
	       r->threads, r->tension ? "on" : "off", r->steps, r->ns_per_particle_step, r->ns_median, r->steps_per_s,
	       r->neighbours, r->grid_ms, r->density_ms, r->forces_ms, r->integrate_ms, r->step_ms, r->bytes_per_particle);
	fflush(stdout);
}

// The scaling table: ns per particle-step of every size for each thread count, the speed-up of the
// last thread count over the first, the cost relative to the size nearest 30000 (flat is 1.00) and
// the memory.
static void print_scaling(const bench_row *rows, const uint64_t *sizes, size_t nsizes, size_t nthreads, int tension,
                          size_t tension_index, size_t ntension)
{
	size_t ref = 0;
	for (size_t i = 1; i < nsizes; ++i)
		if (fabs(log((double)sizes[i] / 30000.0)) < fabs(log((double)sizes[ref] / 30000.0)))
			ref = i;
#define ROW(i, t, j) (&rows[((i) * (ntension) + (t)) * (nthreads) + (j)])
	printf("\nscaling, surface tension %s: ns per particle-step for each thread count; speedup = first / last\n"
	       "thread count; vs_%" PRIu32 " = ns at this size / ns at %" PRIu32 " particles (last thread count);\n"
	       "MiB and bytes/p: what the library holds after the run.\n\n",
	       tension ? "on" : "off", ROW(ref, tension_index, 0)->particles, ROW(ref, tension_index, 0)->particles);
	printf("%9s", "particles");
	for (size_t j = 0; j < nthreads; ++j)
		printf(" %6uthr", ROW(0, tension_index, j)->threads);
	printf(" %8s %8s %8s %8s\n", "speedup", "vs_ref", "MiB", "bytes/p");
	double ref_ns = ROW(ref, tension_index, nthreads - 1)->ns_per_particle_step;
	for (size_t i = 0; i < nsizes; ++i) {
		const bench_row *first = ROW(i, tension_index, 0), *last = ROW(i, tension_index, nthreads - 1);
		printf("%9" PRIu32, first->particles);
		for (size_t j = 0; j < nthreads; ++j)
			printf(" %9.1f", ROW(i, tension_index, j)->ns_per_particle_step);
		printf(" %8.2f %8.2f %8.1f %8.0f\n",
		       last->ns_per_particle_step > 0.0 ? first->ns_per_particle_step / last->ns_per_particle_step : 0.0,
		       ref_ns > 0.0 ? last->ns_per_particle_step / ref_ns : 0.0,
		       last->bytes_per_particle * last->particles / (1024.0 * 1024.0), last->bytes_per_particle);
	}
#undef ROW
	fflush(stdout);
}

// --host-load: a thread that spins for the whole run, as a trainer's render or haptics thread keeps
// a core busy next to the library. It is pinned to the last core this process may run on (only this
// thread: the bench's and the library's threads keep their affinity), so that one core is shared
// with it and the others are free, as on a host that busies one core; where it cannot be pinned it
// just spins. The flag is atomic: the spinning thread reads it, the bench's thread clears it.
typedef struct host_load {
	pthread_t thread;
	int running;
	int stop;
	int pinned_cpu; // -1: not pinned
} host_load;

static void *host_load_spin(void *arg)
{
	host_load *h = arg;
	volatile unsigned long sink = 0;
	while (!__atomic_load_n(&h->stop, __ATOMIC_RELAXED))
		for (int k = 0; k < 1000; ++k)
			sink = sink + (unsigned long)k;
	return NULL;
}

static int host_load_start(host_load *h)
{
	h->stop = 0;
	h->pinned_cpu = -1;
	if (pthread_create(&h->thread, NULL, host_load_spin, h) != 0)
		return -1;
	h->running = 1;
#if defined(__linux__)
	cpu_set_t allowed;
	if (sched_getaffinity(0, sizeof allowed, &allowed) == 0) {
		int last = -1;
		for (int c = 0; c < CPU_SETSIZE; ++c)
			if (CPU_ISSET(c, &allowed))
				last = c;
		cpu_set_t one;
		CPU_ZERO(&one);
		if (last >= 0) {
			CPU_SET(last, &one);
			if (pthread_setaffinity_np(h->thread, sizeof one, &one) == 0)
				h->pinned_cpu = last;
		}
	}
#endif
	return 0;
}

static void host_load_stop(host_load *h)
{
	if (!h->running)
		return;
	__atomic_store_n(&h->stop, 1, __ATOMIC_RELAXED);
	pthread_join(h->thread, NULL);
	h->running = 0;
}

// The sections of the bench, in the order they run (--section picks some; the default is all).
enum {
	SECTION_DAM = 1u << 0,      // the dam break table and the scaling tables
	SECTION_SURFACE = 1u << 1,  // free-surface extraction
	SECTION_FEM = 1u << 2,      // the tissue FEM alone
	SECTION_SCENE = 1u << 3,    // scenes/vessel_flow.ini with its phases
	SECTION_RENDER = 1u << 4,   // the renderer (builds with OSMesa or EGL)
	SECTION_REALTIME = 1u << 5, // the real-time table of the trainer scenes (bench_realtime.c)
	SECTION_ALL = (1u << 6) - 1
};

static const struct {
	const char *name;
	unsigned bit;
} section_names[] = {
	{ "dam", SECTION_DAM },       { "surface", SECTION_SURFACE },   { "fem", SECTION_FEM },
	{ "scene", SECTION_SCENE },   { "render", SECTION_RENDER },     { "realtime", SECTION_REALTIME },
	{ "all", SECTION_ALL },
};

static int parse_sections(const char *text, unsigned *out)
{
	char *copy = NULL, **items = NULL;
	size_t n = 0;
	int bad = hsph_cli_split_list(text, "bench: --section", &copy, &items, &n);
	*out = 0;
	for (size_t i = 0; i < n && !bad; ++i) {
		size_t k = 0;
		while (k < sizeof section_names / sizeof section_names[0] && strcmp(items[i], section_names[k].name) != 0)
			++k;
		if (k == sizeof section_names / sizeof section_names[0]) {
			hsph_cli_error("bench: --section: unknown section '%s' (dam, surface, fem, scene, render, realtime or all)",
			               items[i]);
			bad = 1;
		} else {
			*out |= section_names[k].bit;
		}
	}
	free(copy);
	free(items);
	return bad;
}

int hsph_cli_bench(int argc, char **argv)
{
	hsph_cli_args a = { argc, argv, 1, "bench" };
	const char *name, *value, *csv_path = NULL;
	char name_buf[64];
	uint64_t *sizes = NULL, *threads = NULL, *surface_sizes = NULL, steps = 0, warmup = 20, repeats = 1;
	int warmup_given = 0; // --warmup applies to the fem and scene sections only when given (their defaults differ)
	size_t nsizes = 0, nthreads = 0, nsurface = 0;
	int status = HSPH_EXIT_USAGE, want_scene = 1, want_load = 0;
	host_load load = { 0 };
	int tensions[2] = { 1, 0 };
	size_t ntension = 2;
	FILE *csv = NULL, *rt_csv = NULL;
	bench_row *rows = NULL;
	unsigned sections = SECTION_ALL;
	int sections_given = 0;
	const char *rt_csv_path = NULL;
	char *scene_list = NULL, **scene_items = NULL;
	size_t nscene_items = 0;
	int solvers[2] = { HSPH_SOLVER_WCSPH, HSPH_SOLVER_DFSPH };
	size_t nsolvers = 2;
	double sim_time = 0.05, sim_warmup = 0.005;
	while (hsph_cli_next(&a, &name, &value, name_buf, sizeof name_buf)) {
		if (name == NULL) {
			hsph_cli_error("bench: unexpected argument '%s'", value);
			goto done;
		}
		if (strcmp(name, "--help") == 0 || strcmp(name, "-h") == 0) {
			hsph_cli_usage("bench", stdout);
			status = HSPH_EXIT_OK;
			goto done;
		}
		if (strcmp(name, "--no-scene") == 0) {
			want_scene = 0;
			continue;
		}
		if (strcmp(name, "--host-load") == 0) {
			want_load = 1;
			continue;
		}
		int is_sizes = strcmp(name, "--sizes") == 0, is_threads = strcmp(name, "--threads") == 0;
		int is_steps = strcmp(name, "--steps") == 0, is_warmup = strcmp(name, "--warmup") == 0;
		int is_csv = strcmp(name, "--csv") == 0, is_surface = strcmp(name, "--surface-sizes") == 0;
		int is_tension = strcmp(name, "--tension") == 0, is_repeats = strcmp(name, "--repeats") == 0;
		int is_section = strcmp(name, "--section") == 0, is_solver = strcmp(name, "--solver") == 0;
		int is_sim_time = strcmp(name, "--sim-time") == 0, is_sim_warmup = strcmp(name, "--sim-warmup") == 0;
		int is_scenes = strcmp(name, "--scenes") == 0, is_rt_csv = strcmp(name, "--realtime-csv") == 0;
		if (!(is_sizes || is_threads || is_steps || is_warmup || is_csv || is_surface || is_tension || is_repeats ||
		      is_section || is_solver || is_sim_time || is_sim_warmup || is_scenes || is_rt_csv)) {
			hsph_cli_error("bench: unknown option '%s' (try 'hemosph bench --help')", name);
			goto done;
		}
		const char *v = hsph_cli_value(&a, name, value);
		if (v == NULL)
			goto done;
		int bad = 0;
		if (is_section) {
			bad = parse_sections(v, &sections);
			sections_given = 1;
		} else if (is_solver) {
			if (strcmp(v, "wcsph") == 0)
				nsolvers = 1, solvers[0] = HSPH_SOLVER_WCSPH;
			else if (strcmp(v, "dfsph") == 0)
				nsolvers = 1, solvers[0] = HSPH_SOLVER_DFSPH;
			else if (strcmp(v, "both") == 0)
				nsolvers = 2, solvers[0] = HSPH_SOLVER_WCSPH, solvers[1] = HSPH_SOLVER_DFSPH;
			else {
				hsph_cli_error("bench: --solver must be wcsph, dfsph or both, not '%s'", v);
				bad = 1;
			}
		} else if (is_sim_time) {
			bad = hsph_cli_parse_double(v, "bench: --sim-time", 1e-6, 1e4, &sim_time);
		} else if (is_sim_warmup) {
			bad = hsph_cli_parse_double(v, "bench: --sim-warmup", 0.0, 1e4, &sim_warmup);
		} else if (is_scenes) {
			free(scene_list);
			free(scene_items);
			bad = hsph_cli_split_list(v, "bench: --scenes", &scene_list, &scene_items, &nscene_items);
		} else if (is_rt_csv) {
			if (v[0] == '\0') {
				hsph_cli_error("bench: --realtime-csv needs a non-empty path");
				bad = 1;
			}
			rt_csv_path = v;
		} else if (is_sizes) {
			free(sizes);
			bad = hsph_cli_parse_list(v, "bench: --sizes", 1, 100000000, &sizes, &nsizes);
		} else if (is_surface) {
			free(surface_sizes);
			surface_sizes = NULL;
			nsurface = 0;
			// "none" skips the surface table.
			if (strcmp(v, "none") != 0)
				bad = hsph_cli_parse_list(v, "bench: --surface-sizes", 1, 100000000, &surface_sizes, &nsurface);
			else if ((surface_sizes = malloc(sizeof *surface_sizes)) == NULL) {
				hsph_cli_error("bench: out of memory");
				bad = 1;
			}
		} else if (is_threads) {
			free(threads);
			bad = hsph_cli_parse_list(v, "bench: --threads", 1, 1024, &threads, &nthreads);
		} else if (is_steps) {
			bad = hsph_cli_parse_u64(v, "bench: --steps", 1, 1000000000, &steps);
		} else if (is_warmup) {
			bad = hsph_cli_parse_u64(v, "bench: --warmup", 0, 1000000000, &warmup);
			warmup_given = 1;
		} else if (is_repeats) {
			bad = hsph_cli_parse_u64(v, "bench: --repeats", 1, 16, &repeats);
		} else if (is_tension) {
			if (strcmp(v, "on") == 0)
				ntension = 1, tensions[0] = 1;
			else if (strcmp(v, "off") == 0)
				ntension = 1, tensions[0] = 0;
			else if (strcmp(v, "both") == 0)
				ntension = 2, tensions[0] = 1, tensions[1] = 0;
			else {
				hsph_cli_error("bench: --tension must be on, off or both, not '%s'", v);
				bad = 1;
			}
		} else if (v[0] == '\0') {
			hsph_cli_error("bench: --csv needs a non-empty path");
			bad = 1;
		} else {
			csv_path = v;
		}
		if (bad)
			goto done;
	}
	if (sizes == NULL &&
	    hsph_cli_parse_list("3000,30000,100000,300000,1000000", "sizes", 1, 100000000, &sizes, &nsizes) != 0)
		goto done;
	if (threads == NULL && hsph_cli_parse_list("1,2", "threads", 1, 1024, &threads, &nthreads) != 0)
		goto done;
	if (surface_sizes == NULL) {
		// By default the sizes of --sizes up to 30000 (3000 and 30000 by default): the surface is
		// timed where the solver runs at interactive rates.
		if ((surface_sizes = malloc(nsizes * sizeof *surface_sizes + 1)) == NULL) {
			hsph_cli_error("bench: out of memory");
			goto done;
		}
		for (size_t i = 0; i < nsizes; ++i)
			if (sizes[i] <= 30000)
				surface_sizes[nsurface++] = sizes[i];
	}
	if (!want_scene)
		sections &= ~(unsigned)SECTION_SCENE;
	if (nsurface == 0)
		sections &= ~(unsigned)SECTION_SURFACE;
	if (csv_path != NULL && !(sections & SECTION_DAM)) {
		hsph_cli_error("bench: --csv writes the dam break table: add dam to --section");
		goto done;
	}
	if (rt_csv_path != NULL && !(sections & SECTION_REALTIME)) {
		hsph_cli_error("bench: --realtime-csv writes the realtime table: add realtime to --section");
		goto done;
	}
	if (scene_items == NULL &&
	    hsph_cli_split_list("vessel_flow,injured_vessel,suction,haemorrhage,dam:100000", "bench: --scenes", &scene_list,
	                        &scene_items, &nscene_items) != 0)
		goto done;
	status = HSPH_EXIT_RUNTIME;
	if ((rows = calloc(nsizes * ntension * nthreads, sizeof *rows)) == NULL) {
		hsph_cli_error("bench: out of memory");
		goto done;
	}
	// Count the library's bytes. Set before the first world (the hook is process-wide).
	hsph_allocator counting = { counting_alloc, counting_realloc, counting_free, NULL };
	if (hsph_set_allocator(&counting) != HSPH_OK) {
		hsph_cli_error("bench: cannot set the counting allocator");
		goto done;
	}
	if (csv_path != NULL && ((csv = fopen(csv_path, "w")) == NULL || fputs(csv_header, csv) == EOF)) {
		hsph_cli_error("%s: cannot write: %s", csv_path, strerror(errno));
		goto done;
	}
	if (rt_csv_path != NULL &&
	    ((rt_csv = fopen(rt_csv_path, "w")) == NULL || fputs(hsph_cli_realtime_csv_header, rt_csv) == EOF)) {
		hsph_cli_error("%s: cannot write: %s", rt_csv_path, strerror(errno));
		goto done;
	}

	if (want_load) {
		if (host_load_start(&load) != 0) {
			hsph_cli_error("bench: cannot start the --host-load thread");
			goto done;
		}
		if (load.pinned_cpu >= 0)
			printf("host load: a busy thread pinned to cpu %d runs during every timing below\n\n", load.pinned_cpu);
		else
			printf("host load: a busy thread (not pinned) runs during every timing below\n\n");
	}
	if (sections & SECTION_DAM) {
		printf("dam break, dx = 0.01 m, adaptive steps, %" PRIu64 " warm-up steps per measurement%s; every thread\n"
		       "count of a size times the same steps. ns/p-step: total step time / particle-steps; median: the\n"
		       "median step; steps/s: steps / total step time; the phase columns are mean ms per step\n"
		       "(grid = cell sort and neighbour-list build, on the steps that rebuild; forces includes the\n"
		       "colour field and curvature of the surface tension when it is on); bytes/p: bytes the library holds\n"
		       "after the run per particle (counted through the allocator hook).\n\n",
		       warmup, repeats > 1 ? ", median of several runs" : "");
		printf("%9s %7s %7s %6s %9s %7s %9s %6s %8s %9s %9s %9s %9s %7s\n", "particles", "threads", "tension", "steps",
		       "ns/p-step", "median", "steps/s", "neigh", "grid_ms", "density", "forces", "integrate", "step_ms", "bytes/p");
		fflush(stdout);
		for (size_t i = 0; i < nsizes; ++i)
			for (size_t t = 0; t < ntension; ++t) {
				uint64_t size_steps = steps;
				for (size_t j = 0; j < nthreads; ++j) {
					bench_row *r = &rows[(i * ntension + t) * nthreads + j];
					if (measure_median(sizes[i], (unsigned)threads[j], tensions[t], warmup, &size_steps,
					                   (unsigned)repeats, r) != 0)
						goto done;
					print_row(r);
				}
			}
		if (csv != NULL)
			for (size_t i = 0; i < nsizes; ++i)
				for (size_t j = 0; j < nthreads; ++j)
					for (size_t t = 0; t < ntension; ++t) {
						const bench_row *r = &rows[(i * ntension + t) * nthreads + j];
						fprintf(csv, "%" PRIu32 ",%u,%s,", r->particles, r->threads, r->tension ? "on" : "off");
						csv_fields(csv, r);
						fputc('\n', csv);
					}
		for (size_t t = 0; t < ntension; ++t)
			print_scaling(rows, sizes, nsizes, nthreads, tensions[t], t, ntension);
	}
	if (sections & SECTION_SURFACE) {
		// The dam after this many steps (t ~ 0.02 s at dx = 0.01 m: the block has begun to slump).
		const uint64_t settle = 100;
		const float fractions[2] = { 0.5f, 0.25f };
		printf("\nfree surface (hsph_world_extract_surface, default iso) of the dam break after %" PRIu64
		       " steps: ms per\nextraction (median and fastest of the repeats), vertices and triangles of the mesh.\n\n",
		       settle);
		printf("%9s %7s %6s %7s %9s %9s %9s %9s\n", "particles", "threads", "cell/h", "repeats", "ms", "ms_min",
		       "vertices", "triangles");
		fflush(stdout);
		for (size_t i = 0; i < nsurface; ++i)
			for (size_t f = 0; f < 2; ++f)
				for (size_t j = 0; j < nthreads; ++j) {
					surface_row r;
					if (measure_surface(surface_sizes[i], (unsigned)threads[j], settle, fractions[f], &r) != 0)
						goto done;
					printf("%9" PRIu32 " %7u %6.2f %7u %9.3f %9.3f %9zu %9zu\n", r.particles, r.threads,
					       (double)r.cell_fraction, r.repeats, r.ms_median, r.ms_min, r.vertices, r.triangles);
					fflush(stdout);
				}
	}
	if (sections & SECTION_FEM) {
		const uint64_t fem_warmup = warmup_given ? warmup : 50, fem_steps = steps ? steps : 500;
		printf("\ntissue FEM (mesh.h): the vessel tube of scenes/vessel.ini, ends fixed: 'sag' under gravity at\n"
		       "dt = 10 ms (E = 100 kPa); 'pulse' the wall of scenes/vessel_flow.ini (E = 50 kPa) at its 1 ms step\n"
		       "under a pulsing, uneven 1 kPa on its inner wall, as the blood loads it. One core, %" PRIu64
		       " steps after\n%" PRIu64 " warm-up steps: mean ms per step of each phase, of the whole FEM step and"
		       " its median, CG\niterations per step, and the volume at the end / rest volume (none = plain linear"
		       " FEM, for\ncomparison: no rotations, ghost forces of its rotated parts).\n\n",
		       fem_steps, fem_warmup);
		printf("%5s %8s %9s %9s %9s %9s %9s %8s %9s %6s\n", "tets", "rotation", "rotate", "assemble", "cg", "fem_ms",
		       "median", "cg_iter", "volume", "case");
		const char *mode_names[3] = { "element", "vertex", "none" };
		const int modes[3] = { HSPH_FEM_ROTATION_ELEMENT, HSPH_FEM_ROTATION_VERTEX, HSPH_FEM_ROTATION_NONE };
		const fem_case cases[2] = { { "sag", 0.01, 1e5f, 0 }, { "pulse", 0.001, 5e4f, 1 } };
		for (int c = 0; c < 2; ++c)
			for (int mode = 0; mode < 3; ++mode) {
				fem_row r;
				if (measure_fem(&cases[c], modes[mode], fem_warmup, fem_steps, &r) != 0)
					goto done;
				printf("%5zu %8s %9.4f %9.4f %9.4f %9.4f %9.4f %8.1f %9.6f %6s\n", r.tets, mode_names[mode],
				       r.rotation_ms, r.assembly_ms, r.solve_ms, r.fem_ms, r.fem_median, r.iterations, r.volume_ratio,
				       cases[c].name);
				fflush(stdout);
			}
	}
	if (sections & SECTION_SCENE) {
		const char *vessel = "scenes/vessel_flow.ini";
		FILE *probe = fopen(vessel, "r");
		if (probe == NULL) {
			printf("\n(%s not found from this directory: the scene timing is skipped; run from the source tree)\n",
			       vessel);
		} else {
			fclose(probe);
			const uint64_t scene_warmup = warmup_given ? warmup : 200, scene_steps = steps ? steps : 1000;
			printf("\nwhole scene %s (fluid, FEM, coupling, emitter and outlet) with its own time step: %" PRIu64
			       " steps after %" PRIu64 " warm-up steps; mean and median ms per world step, mean ms of each part,\n"
			       "and the real-time factor (simulated seconds per wall second).\n\n",
			       vessel, scene_steps, scene_warmup);
			printf("fluid = grid + density + forces + integrate - coupling: grid (cell sort, lists) and forces below\n"
			       "still hold the coupling's pair search and forces.\n\n");
			printf("%9s %7s %8s %8s %8s %9s %8s %8s %9s %8s %8s %8s %9s\n", "particles", "threads", "step_ms", "median",
			       "fluid", "coupling", "fem", "sources", "realtime", "grid", "density", "forces", "integrate");
			for (size_t j = 0; j < nthreads; ++j) {
				scene_row r;
				if (measure_scene(vessel, (unsigned)threads[j], scene_warmup, scene_steps, &r) != 0)
					goto done;
				printf("%9" PRIu32 " %7u %8.3f %8.3f %8.3f %9.3f %8.3f %8.3f %9.4f %8.3f %8.3f %8.3f %9.3f\n", r.particles,
				       r.threads, r.step_ms, r.median_ms, r.fluid_ms, r.phases.coupling_ms, r.phases.fem_ms,
				       r.phases.sources_ms, r.realtime, r.phases.grid_ms, r.phases.density_ms, r.phases.forces_ms,
				       r.phases.integrate_ms);
				fflush(stdout);
			}
		}
	}
#ifdef HSPH_HAVE_RENDER
	(void)sections_given;
	if (sections & SECTION_RENDER) {
		printf("\nrendering (libhemosph_render, %s) of the dam break at 640 x 480: ms per frame, mean of 10.\n\n", hsph_render_backend());
		printf("%9s %9s\n", "particles", "ms");
		const uint64_t render_sizes[2] = { 3000, 30000 };
		for (int k = 0; k < 2; ++k) {
			double ms;
			uint32_t particles;
			if (measure_render(render_sizes[k], &ms, &particles) != 0)
				goto done;
			printf("%9" PRIu32 " %9.2f\n", particles, ms);
			fflush(stdout);
		}
	}
#else
	if ((sections & SECTION_RENDER) && sections_given)
		printf("\n(rendering: this build has neither OSMesa nor EGL, the render section is skipped)\n");
#endif
	if (sections & SECTION_REALTIME) {
		fflush(stdout);
		hsph_cli_realtime_options ro = { (const char *const *)scene_items, nscene_items, threads, nthreads, solvers, nsolvers,
		                                 sim_time, sim_warmup, rt_csv };
		status = hsph_cli_bench_realtime(&ro);
		if (status != HSPH_EXIT_OK)
			goto done;
	}
	status = HSPH_EXIT_OK;
done:
	host_load_stop(&load);
	if (csv != NULL) {
		int bad = ferror(csv);
		if (fclose(csv) != 0 || bad) {
			hsph_cli_error("%s: writing the benchmark table failed", csv_path);
			status = HSPH_EXIT_RUNTIME;
		}
	}
	if (rt_csv != NULL) {
		int bad = ferror(rt_csv);
		if (fclose(rt_csv) != 0 || bad) {
			hsph_cli_error("%s: writing the realtime table failed", rt_csv_path);
			status = HSPH_EXIT_RUNTIME;
		}
	}
	free(sizes);
	free(threads);
	free(surface_sizes);
	free(rows);
	free(scene_list);
	free(scene_items);
	return status;
}
