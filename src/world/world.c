// World life cycle, particle management and the step driver (the public functions of hemosph.h).
// The order of a step is fixed: grid sort -> density -> forces -> integrate.
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "boundary/coupling.h"
#include "boundary/tools.h"
#include "base/alloc.h"
#include "world/host.h"
#include "world/plugin.h"
#include "tissue/fem.h"
#include "sources/sources.h"
#include "fluid/dfsph.h"
#include "fluid/neighbours.h"
#include "base/clock.h"
#include "base/parallel.h"
#include "world/params.h"
#include "world/recovery.h"
#include "fluid/sph_tension.h"
#include "world/world.h"


static float density_kernel_at(const kernel_coeffs *k, int density_kernel, float r)
{
	return density_kernel_w(k, density_kernel == HSPH_DENSITY_POLY6, r);
}

static void derive_settings(hsph_world *w)
{
	const hsph_world_def *d = &w->def;
	sph_settings *s = &w->sph;
	s->h = d->support;
	s->h2 = d->support * d->support;
	s->dx = d->spacing;
	s->kern = kernel_coeffs_make(d->support);
	s->rho0 = d->rest_density;
	s->stiffness = d->stiffness;
	s->viscosity = d->viscosity;
	s->sound_speed = sqrtf(d->stiffness);
	s->density_kernel = d->density_kernel;
	s->pressure_form = d->pressure_form;
	s->gradient_correction = d->gradient_correction != 0;
	s->clamp_negative_pressure = d->clamp_negative_pressure != 0;
	s->surface_tension = d->surface_tension;
	s->tension_model = d->surface_tension_model;
	s->tension_threshold = d->surface_threshold / d->support;
	s->mass = hsph__lattice_mass(&s->kern, s->density_kernel, s->dx, s->rho0);
	s->volume = s->mass / s->rho0;
	// Phase 0 is the world's fluid; phases added later keep their entries (set_domain derives again).
	if (s->phase_count == 0)
		s->phase_count = 1;
	s->phase_rho0[0] = s->rho0;
	s->phase_mass[0] = s->mass;
	s->phase_inv_mass[0] = 1.0f / s->mass;
	s->phase_mu[0] = s->viscosity;
	s->w_self = density_kernel_at(&s->kern, s->density_kernel, 0.0f);
	s->tension_band = hsph__surface_band_integral(&s->kern, s->dx, s->volume, s->tension_threshold);
	s->visc_lap = s->kern.visc_lap *
	              (d->viscosity_correction ? hsph__lattice_viscosity_scale(&s->kern, s->dx, s->volume) : 1.0f);
	s->visc_local = d->viscosity_correction != 0;
	s->visc_trace_lattice = hsph__lattice_viscosity_trace(&s->kern, s->dx, s->volume);
	memcpy(s->gravity, d->gravity, sizeof s->gravity);
	memcpy(s->walls.min, d->domain_min, sizeof s->walls.min);
	memcpy(s->walls.max, d->domain_max, sizeof s->walls.max);
	s->walls.h = s->h;
	s->walls.periodic = d->periodic_axes;
	for (int a = 0; a < 3; ++a) {
		const int seam = (d->periodic_axes >> a & 1u) != 0;
		s->walls.length[a] = d->domain_max[a] - d->domain_min[a];
		// A seam has nothing to clamp at: the list build wraps the position instead (neighbours.c).
		s->walls.clamp_min[a] = seam ? -INFINITY : d->domain_min[a];
		s->walls.clamp_max[a] = seam ? INFINITY : d->domain_max[a];
		s->energy_gravity[a] = seam ? 0.0f : d->gravity[a];
	}
	s->force_pressure = d->solver == HSPH_SOLVER_DFSPH ? 0.0f : 1.0f;
}

static void copy_error(char *error, size_t size, const char *msg)
{
	if (error && size) {
		strncpy(error, msg, size - 1);
		error[size - 1] = '\0';
	}
}

hsph_result hsph_world_create(const hsph_world_def *def, hsph_world **out_world, char *error, size_t error_size)
{
	char msg[WORLD_ERROR_SIZE];
	if (out_world == NULL) {
		copy_error(error, error_size, "hsph_world_create: out_world is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	*out_world = NULL;
	hsph_world_def d;
	hsph_result r = hsph__world_def_copy(def, &d, msg, sizeof msg);
	if (r != HSPH_OK) {
		copy_error(error, error_size, msg);
		return r;
	}
	hsph_world *w = hsph__mem_calloc(1, sizeof *w);
	if (w == NULL) {
		copy_error(error, error_size, "out of memory allocating the world");
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	w->def = d;
	w->sph.uniform_viscosity = 1;
	derive_settings(w);
	w->workers = d.num_threads > 0 ? d.num_threads : hsph__parallel_default_workers();
	w->exec.workers = w->workers;
	int g = hsph__grid_init(&w->grid, d.domain_min, d.domain_max, d.support * (1.0f + NEIGHBOUR_SKIN_MAX));
	if (g != 0) {
		snprintf(msg, sizeof msg, g == -2 ? "domain / support gives more than %u grid cells; enlarge the support or shrink the domain"
		                                  : "out of memory allocating the grid (%u cells max)",
		         GRID_MAX_CELLS);
		copy_error(error, error_size, msg);
		hsph__grid_free(&w->grid);
		hsph__mem_free(w);
		return g == -2 ? HSPH_ERROR_LIMIT : HSPH_ERROR_OUT_OF_MEMORY;
	}
	w->gradient_scale = 1.0f;
	hsph__failure_reset(&w->failure);
	// The generation of every object id the world hands out (id.h, world.h: hsph__world_id_slot), so
	// that an id of one world is refused by another. Live worlds lie at different addresses, but a world
	// made after another was destroyed often gets the freed address: a count of the worlds made in the
	// process (atomic: hosts may create worlds on several threads) tells the two apart.
	static uint32_t worlds_made;
	uint32_t made = __atomic_add_fetch(&worlds_made, 1u, __ATOMIC_RELAXED);
	w->world_generation = ((uint32_t)(((uintptr_t)w >> 4) * 2654435761u) ^ (made * 0x9e3779b9u)) | 1u;
	w->magic = WORLD_MAGIC;
	*out_world = w;
	return HSPH_OK;
}

void hsph_world_destroy(hsph_world *w)
{
	if (w == NULL || w->magic != WORLD_MAGIC)
		return;
	if (!hsph__world_async_settle(w))
		return; // from a callback of its asynchronous step: refused (reported), as below
	if (w->in_step || w->in_callback) {
		// Freeing the world under the step that is using it would crash the host: refuse.
		hsph__misuse(__func__, "a world cannot be destroyed during its own step or from a step callback");
		return;
	}
	// Plugins first, while everything they might read is still there.
	hsph__plugins_destroy(w);
	hsph__world_async_free(w); // the driver thread and the frames (async.c)
	hsph__host_destroy(w);
	hsph__tools_destroy(w);
	hsph__coupling_destroy(w);
	hsph__fem_destroy_all(w);
	hsph__sources_destroy(w);
	hsph__particles_free(&w->particles);
	hsph__grid_free(&w->grid);
	for (int c = 0; c < w->nbr_buffer_count; ++c) {
		hsph__mem_free(w->nbr_buffers[c].data);
		hsph__mem_free(w->nbr_buffers[c].near);
	}
	hsph__mem_free(w->nbr_buffers);
	hsph__mem_free(w->kept_before);
	hsph__mem_free(w->chunk_results);
	hsph__mem_free(w->blocks);
	void *dfsph_arrays[] = { w->boundary.first, w->boundary.point, w->boundary.force,
		                     w->dfsph.first, w->dfsph.fluid, w->dfsph.images, w->dfsph.boundary, w->dfsph.entry,
		                     w->dfsph.gx, w->dfsph.gy, w->dfsph.gz, w->dfsph.hydro };
	for (size_t k = 0; k < sizeof dfsph_arrays / sizeof *dfsph_arrays; ++k)
		hsph__mem_free(dfsph_arrays[k]);
	w->magic = WORLD_DEAD_MAGIC;
	hsph__mem_free(w);
}

const char *hsph_world_last_error(const hsph_world *w)
{
	hsph_result g = hsph__world_check(w, __func__);
	if (g != HSPH_OK) // a refusal during an asynchronous step is recorded when it ends (async.c)
		return g == HSPH_ERROR_STATE ? "hsph_world_last_error is not allowed during an asynchronous step"
		                             : "invalid world handle";
	return w->last_error;
}

hsph_result hsph_world_set_num_threads(hsph_world *w, int num_threads)
{
	GUARD_MUTABLE(w);
	if (num_threads < 0 || num_threads > 1024)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "num_threads = %d is outside [0, 1024]", num_threads);
	w->def.num_threads = num_threads;
	w->workers = num_threads > 0 ? num_threads : hsph__parallel_default_workers();
	w->exec.workers = w->workers;
	w->lists_valid = 0; // the lists are stored per chunk, and the chunks follow the thread count
	return HSPH_OK;
}

hsph_result hsph_world_set_domain(hsph_world *w, const float min[3], const float max[3])
{
	GUARD_MUTABLE(w);
	if (min == NULL || max == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_set_domain: NULL corner");
	if (hsph__check_domain(min, max, w->sph.h * (1.0f + NEIGHBOUR_SKIN_MAX), w->last_error, sizeof w->last_error) != 0)
		return HSPH_ERROR_INVALID_ARGUMENT;
	cell_grid g;
	int rc = hsph__grid_init(&g, min, max, w->sph.h * (1.0f + NEIGHBOUR_SKIN_MAX));
	if (rc != 0) {
		hsph__grid_free(&g);
		return hsph__world_fail(w, rc == -2 ? HSPH_ERROR_LIMIT : HSPH_ERROR_OUT_OF_MEMORY,
		                       "domain / support gives more than %u grid cells", GRID_MAX_CELLS);
	}
	hsph__grid_free(&w->grid);
	w->grid = g;
	memcpy(w->def.domain_min, min, sizeof w->def.domain_min);
	memcpy(w->def.domain_max, max, sizeof w->def.domain_max);
	derive_settings(w);
	w->lists_valid = 0;
	return HSPH_OK;
}

static int inside_domain(const hsph_world *w, float x, float y, float z)
{
	const float *lo = w->def.domain_min, *hi = w->def.domain_max;
	return x >= lo[0] && x <= hi[0] && y >= lo[1] && y <= hi[1] && z >= lo[2] && z <= hi[2];
}

hsph_result hsph_world_add_block(hsph_world *w, const hsph_block_def *def, size_t *out_added)
{
	GUARD_MUTABLE(w);
	if (out_added)
		*out_added = 0;
	GUARD_DEF(w, def, offsetof(hsph_block_def, min), "block", "hsph_block_def_init");
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	memcpy(&b, def, def->struct_size < sizeof b ? def->struct_size : sizeof b);
	if (b.phase >= w->sph.phase_count)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "block phase %u does not exist (the world has %u phases)",
		                       b.phase, w->sph.phase_count);
	float dx = w->sph.dx;
	size_t n[3];
	for (int a = 0; a < 3; ++a) {
		if (!(isfinite(b.min[a]) && isfinite(b.max[a]) && isfinite(b.velocity[a])))
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "block has a non-finite corner or velocity");
		if (b.max[a] < b.min[a])
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "block max[%d] = %g is below min[%d] = %g", a,
			                       b.max[a], a, b.min[a]);
		if (b.min[a] < w->def.domain_min[a] || b.max[a] > w->def.domain_max[a])
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
			                       "block [%g %g %g]-[%g %g %g] m reaches outside the domain [%g %g %g]-[%g %g %g] m",
			                       b.min[0], b.min[1], b.min[2], b.max[0], b.max[1], b.max[2], w->def.domain_min[0],
			                       w->def.domain_min[1], w->def.domain_min[2], w->def.domain_max[0],
			                       w->def.domain_max[1], w->def.domain_max[2]);
		// Whole lattice cells that fit; the small tolerance keeps 0.2 / 0.01 from becoming 19.
		double cells = floor(((double)b.max[a] - b.min[a]) / dx + 1e-4);
		if (cells > (double)UINT32_MAX)
			return hsph__world_fail(w, HSPH_ERROR_LIMIT, "block has too many particles");
		n[a] = (size_t)cells;
	}
	double total = (double)n[0] * (double)n[1] * (double)n[2];
	if (total > (double)UINT32_MAX)
		return hsph__world_fail(w, HSPH_ERROR_LIMIT, "block would hold %.0f particles", total);
	hsph_result r = hsph__world_reserve_particles(w, (size_t)total);
	if (r != HSPH_OK)
		return r;
	for (size_t k = 0; k < n[2]; ++k)
		for (size_t j = 0; j < n[1]; ++j)
			for (size_t i = 0; i < n[0]; ++i)
				hsph__world_append_particle(w, b.min[0] + ((float)i + 0.5f) * dx, b.min[1] + ((float)j + 0.5f) * dx,
				                b.min[2] + ((float)k + 0.5f) * dx, b.velocity[0], b.velocity[1], b.velocity[2], b.phase);
	w->ledger[b.phase].initial += (uint64_t)total;
	if (out_added)
		*out_added = (size_t)total;
	return HSPH_OK;
}

hsph_result hsph_world_add_phase(hsph_world *w, const hsph_phase_def *def, uint32_t *out_phase)
{
	GUARD_MUTABLE(w);
	GUARD_DEF(w, def, offsetof(hsph_phase_def, viscosity) + sizeof def->viscosity, "phase", "hsph_phase_def_init");
	sph_settings *s = &w->sph;
	const char *name = def->name ? def->name : "(unnamed)";
	if (s->phase_count >= HSPH_MAX_PHASES)
		return hsph__world_fail(w, HSPH_ERROR_LIMIT, "phase %s: a world holds at most %d phases", name, HSPH_MAX_PHASES);
	char who[256];
	snprintf(who, sizeof who, "phase %s", name);
	hsph_result r = hsph__param_check_world(w, who, HSPH_PARAM_REST_DENSITY, def->rest_density);
	if (r == HSPH_OK)
		r = hsph__param_check_world(w, who, HSPH_PARAM_VISCOSITY, def->viscosity);
	if (r != HSPH_OK)
		return r;
	uint32_t k = s->phase_count++;
	s->phase_rho0[k] = def->rest_density;
	s->phase_mass[k] = def->rest_density * s->volume;
	s->phase_inv_mass[k] = 1.0f / s->phase_mass[k];
	s->phase_mu[k] = def->viscosity;
	if (def->viscosity != s->viscosity)
		s->uniform_viscosity = 0;
	w->lists_valid = 0;
	if (out_phase)
		*out_phase = k;
	return HSPH_OK;
}

hsph_result hsph_world_add_particles(hsph_world *w, size_t count, const float *positions, const float *velocities,
                                     uint32_t *out_ids)
{
	GUARD_MUTABLE(w);
	if (count == 0)
		return HSPH_OK;
	if (positions == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_add_particles: positions is NULL");
	for (size_t i = 0; i < count; ++i) {
		const float *p = positions + 3 * i;
		if (!inside_domain(w, p[0], p[1], p[2]))
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
			                       "particle %zu at (%g, %g, %g) m is not finite or outside the domain", i, p[0], p[1], p[2]);
		if (velocities && !(isfinite(velocities[3 * i]) && isfinite(velocities[3 * i + 1]) && isfinite(velocities[3 * i + 2])))
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "particle %zu has a non-finite velocity", i);
	}
	hsph_result r = hsph__world_reserve_particles(w, count);
	if (r != HSPH_OK)
		return r;
	for (size_t i = 0; i < count; ++i) {
		const float *p = positions + 3 * i;
		const float *v = velocities ? velocities + 3 * i : NULL;
		if (out_ids)
			out_ids[i] = w->next_id;
		hsph__world_append_particle(w, p[0], p[1], p[2], v ? v[0] : 0.0f, v ? v[1] : 0.0f, v ? v[2] : 0.0f, 0);
	}
	w->ledger[0].initial += count;
	return HSPH_OK;
}

static int compare_u32(const void *a, const void *b)
{
	uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
	return (x > y) - (x < y);
}

hsph_result hsph_world_remove_particles(hsph_world *w, size_t count, const uint32_t *ids)
{
	GUARD_MUTABLE(w);
	if (count == 0)
		return HSPH_OK;
	if (ids == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_remove_particles: ids is NULL");
	particle_store *ps = &w->particles;
	// sorted[0, count) holds the requested ids, hit[count, 2 count) marks the ones present.
	uint32_t *sorted = hsph__mem_alloc(2 * count * sizeof *sorted);
	uint8_t *remove = hsph__mem_calloc(ps->count ? ps->count : 1, 1);
	if (sorted == NULL || remove == NULL || count > SIZE_MAX / 8) {
		hsph__mem_free(sorted);
		hsph__mem_free(remove);
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory removing %zu particles", count);
	}
	memcpy(sorted, ids, count * sizeof *sorted);
	qsort(sorted, count, sizeof *sorted, compare_u32);
	size_t unique = 0;
	for (size_t i = 0; i < count; ++i)
		if (unique == 0 || sorted[unique - 1] != sorted[i])
			sorted[unique++] = sorted[i];
	uint32_t *hit = sorted + count;
	memset(hit, 0, unique * sizeof *hit);
	for (size_t i = 0; i < ps->count; ++i) {
		const uint32_t *at = bsearch(&ps->id[i], sorted, unique, sizeof *sorted, compare_u32);
		if (at) {
			remove[i] = 1;
			hit[at - sorted] = 1;
		}
	}
	hsph_result r = HSPH_OK;
	for (size_t k = 0; k < unique; ++k)
		if (!hit[k]) {
			r = hsph__world_fail(w, HSPH_ERROR_NOT_FOUND, "no particle with id %u; nothing removed", sorted[k]);
			break;
		}
	if (r == HSPH_OK) {
		for (size_t i = 0; i < ps->count; ++i)
			w->ledger[ps->phase[i]].host_removed += remove[i];
		hsph__neighbours_compact(w, remove);
	}
	hsph__mem_free(sorted);
	hsph__mem_free(remove);
	return r;
}

hsph_result hsph_world_get_particles(const hsph_world *w, hsph_particle_view *view, size_t view_size)
{
	GUARD_WORLD(w);
	if (view == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	const particle_store *ps = &w->particles;
	hsph_particle_view v;
	v.count = ps->count;
	v.x = ps->x;
	v.y = ps->y;
	v.z = ps->z;
	v.vx = ps->vx;
	v.vy = ps->vy;
	v.vz = ps->vz;
	v.density = ps->rho;
	v.pressure = ps->p;
	v.id = ps->id;
	v.phase = ps->phase;
	memcpy(view, &v, view_size < sizeof v ? view_size : sizeof v);
	return HSPH_OK;
}

hsph_result hsph_world_wrap_points(const hsph_world *w, float *xyz, size_t count)
{
	GUARD_WORLD(w);
	if (xyz == NULL && count > 0)
		return HSPH_ERROR_INVALID_ARGUMENT; // (a const world records nothing, as hsph_world_get_particles)
	const wall_box *wb = &w->sph.walls;
	for (int a = 0; a < 3; ++a)
		if (wb->periodic >> a & 1u)
			for (size_t i = 0; i < count; ++i)
				xyz[3 * i + (size_t)a] = wall_wrap(wb, a, xyz[3 * i + (size_t)a]);
	return HSPH_OK;
}

// The explicit viscosity's limit dt <= 0.125 h^2 rho0 / mu (PHYSICS.md) of the most viscous particle:
// with one viscosity for all (every phase's, none changed) that of the lightest phase; else the
// largest mu_i / rho0_i the last force pass saw, or any phase's before the first step. Infinite
// without viscosity. A phase, a clotting plugin or a host may make some particles far more viscous
// than phase 0: a step from phase 0's viscosity alone blew up at step 3 with one phase of 500 Pa s.
// The limit is of the viscosity the force pass applies: with the viscosity correction (lattice.h)
// that is mu times the correction's scale (1.25 at h = 2 dx), so the step keeps the margin it had
// against the uncorrected sum (whose fluid acted as 0.80 mu).
static double viscous_dt(const hsph_world *w)
{
	const sph_settings *s = &w->sph;
	// The per-particle correction (sph_density.c) may raise a particle's factor above the lattice's:
	// the largest of the last density pass, never below the lattice's (before the first pass).
	const float scale_max = w->visc_scale_max > s->visc_lap ? w->visc_scale_max : s->visc_lap;
	const double applied = (double)scale_max / (double)s->kern.visc_lap;
	if (s->uniform_viscosity) {
		float rho0 = s->rho0;
		for (uint32_t k = 1; k < s->phase_count; ++k)
			rho0 = s->phase_rho0[k] < rho0 ? s->phase_rho0[k] : rho0;
		return s->viscosity > 0.0f ? 0.125 * s->h2 * rho0 / (s->viscosity * applied) : INFINITY;
	}
	float nu = w->nu_max;
	for (uint32_t k = 0; k < s->phase_count; ++k) {
		float nu_k = s->phase_mu[k] / s->phase_rho0[k];
		nu = w->step_count == 0 && nu_k > nu ? nu_k : nu;
	}
	return nu > 0.0f ? 0.125 * s->h2 / (nu * applied) : INFINITY;
}

// Adaptive step (section 3.7 and PHYSICS.md): CFL, force and viscous limits, capped by max_dt.
// wcsph: the CFL limit of the sound, cfl h / (c + v_max). dfsph: that of the flow, cfl dx / v*_max
// (PHYSICS.md: the pressure solve needs no sound speed), with v*_max <= v_max + dt a_max bounding
// the predicted velocities of the step; at rest the force limit keeps it from max_dt blindly.
static double choose_dt(const hsph_world *w, float a_max, float v_max, int *limit)
{
	const sph_settings *s = &w->sph;
	double dt = w->def.max_dt;
	*limit = HSPH_DT_LIMIT_MAX;
	double cfl;
	if (w->def.solver == HSPH_SOLVER_DFSPH) {
		double force = a_max > 0.0f ? 0.25 * sqrt(s->h / a_max) : INFINITY;
		double first = force < dt ? force : dt;
		double v_pred = v_max + first * a_max;
		cfl = v_pred > 0.0 ? w->def.cfl * s->dx / v_pred : INFINITY;
	} else {
		// The corrected pressure force is alpha times stiffer: its sound speed is sqrt(alpha k).
		double sound = s->sound_speed * sqrt(w->gradient_scale);
		cfl = w->def.cfl * s->h / (sound + v_max);
	}
	if (cfl < dt) {
		dt = cfl;
		*limit = HSPH_DT_LIMIT_CFL;
	}
	if (a_max > 0.0f) {
		double force = 0.25 * sqrt(s->h / a_max);
		if (force < dt) {
			dt = force;
			*limit = HSPH_DT_LIMIT_FORCE;
		}
	}
	double visc = viscous_dt(w);
	if (visc < dt) {
		dt = visc;
		*limit = HSPH_DT_LIMIT_VISCOUS;
	}
	if (s->surface_tension > 0.0f) {
		// Capillary waves of the shortest resolved length (PHYSICS.md).
		double capillary = sqrt(s->rho0 * s->h2 * s->h / (2.0 * M_PI * s->surface_tension));
		if (capillary < dt) {
			dt = capillary;
			*limit = HSPH_DT_LIMIT_CAPILLARY;
		}
	}
	return dt;
}

// Lists, densities and every force of the step (fluid, coupling, host), timed into the stats.
typedef struct force_timing {
	double t_grid, t_density, coupling_ms;
	dfsph_solve_result divergence; // dfsph: the divergence-free solve of the step
} force_timing;

static hsph_result compute_forces(hsph_world *w, float *a_max, float *v_max, int *source, force_timing *tm)
{
	hsph_result r = HSPH_OK;
	*source = RECOVERY_SOURCE_FLUID;
	*a_max = *v_max = 0.0f;
	w->coupling_density = 0; // set again by whoever writes this step's ps->wall_delta
	w->boundary.valid = 0;   // and the boundary pairs of dfsph by the coupling's prepare
	if (hsph__neighbours_stale(w))
		r = hsph__neighbours_build(w);
	if (r == HSPH_OK && (w->mesh_count > 0 || w->coupling != NULL)) {
		double t_prepare = hsph__clock_ms();
		r = hsph__coupling_prepare(w);
		tm->coupling_ms += hsph__clock_ms() - t_prepare; // inside grid_ms too: the bench subtracts it once
	}
	if (r == HSPH_OK && w->tools != NULL)
		r = hsph__tools_prepare_density(w);
	tm->t_grid = hsph__clock_ms();
	if (r == HSPH_OK)
		r = hsph__density_pass(w);
	// dfsph: alpha, the divergence-free velocities and no pressure in the force pass (dfsph.h).
	if (r == HSPH_OK && w->def.solver == HSPH_SOLVER_DFSPH)
		r = hsph__dfsph_prepare(w, &tm->divergence);
	tm->t_density = hsph__clock_ms();
	// With surface tension the force pass also sums the colour-field normals in its neighbour loop
	// and then runs the curvature of the surface particles (sph_tension.h), so its time includes them.
	if (r == HSPH_OK)
		r = hsph__force_pass(w, a_max, v_max);
	double t_coupling = hsph__clock_ms();
	if (r == HSPH_OK && w->coupling != NULL) {
		r = hsph__coupling_forces(w, a_max);
		*source = RECOVERY_SOURCE_COUPLING;
	}
	if (r == HSPH_OK && (w->host != NULL || w->tools != NULL)) {
		r = hsph__host_forces(w, a_max);
		*source = RECOVERY_SOURCE_COUPLING;
	}
	tm->coupling_ms += hsph__clock_ms() - t_coupling;
	return r;
}

// One step. dt > 0: that step; dt == 0: adaptive, no longer than `remaining` (advance's target).
static hsph_result world_step(hsph_world *w, double dt, double remaining)
{
	particle_store *ps = &w->particles;
	hsph_step_stats *st = &w->stats;
	hsph__host_pre_step(w, w->time, dt);
	double t0 = hsph__clock_ms();
	w->step_started_ms = t0;
	w->in_step = 1;
	force_timing tm;
	memset(&tm, 0, sizeof tm);
	tm.t_grid = tm.t_density = t0;
	int limit = HSPH_DT_LIMIT_FIXED;
	hsph_result r = HSPH_OK;
	st->recovered_removed = st->recovered_clamped = st->recovered_meshes = 0;

	float a_max = 0.0f, v_max = 0.0f;
	// A blow-up is found by the passes of this step, before anything moves; the recovery repairs the
	// particles and the forces are computed again (at most RECOVERY_MAX_ATTEMPTS times).
	for (int attempt = 0; ps->count > 0; ++attempt) {
		int source = RECOVERY_SOURCE_FLUID;
		r = compute_forces(w, &a_max, &v_max, &source, &tm);
		if (r != HSPH_ERROR_UNSTABLE)
			break;
		r = hsph__recover_particles(w, r, attempt, source);
		if (r != HSPH_OK)
			break;
	}
	double t_forces = hsph__clock_ms();
	uint32_t recovered_removed = st->recovered_removed, recovered_clamped = st->recovered_clamped;
	if (r != HSPH_OK) {
		w->in_step = 0;
		return r;
	}
	if (ps->count > 0) {
		if (dt <= 0.0)
			dt = choose_dt(w, a_max, v_max, &limit);
	} else if (dt <= 0.0) {
		dt = w->def.max_dt;
		limit = HSPH_DT_LIMIT_MAX;
	}
	if (remaining > 0.0 && dt >= remaining) {
		dt = remaining;
		limit = HSPH_DT_LIMIT_TARGET;
	} else if (remaining > 0.0 && dt < remaining && remaining < 2.0 * dt) {
		// Split what is left in two equal steps rather than leave a sliver for the last one.
		dt = 0.5 * remaining;
		limit = HSPH_DT_LIMIT_TARGET;
	}

	if (ps->count > 0 && w->def.solver == HSPH_SOLVER_DFSPH) {
		hsph__dfsph_advance(w, dt, &tm.divergence);
		double t_contact = hsph__clock_ms();
		const uint32_t contacts = hsph__coupling_contact(w, dt);
		tm.coupling_ms += hsph__clock_ms() - t_contact; // inside integrate_ms too
		hsph__integrate_drift(w, dt);
		st->surface_contacts = contacts;
		double t_reaction = hsph__clock_ms();
		r = hsph__coupling_pressure_reaction(w);
		tm.coupling_ms += hsph__clock_ms() - t_reaction;
		if (r != HSPH_OK) {
			w->in_step = 0;
			return r;
		}
	} else if (ps->count > 0)
		hsph__integrate_pass(w, dt);
	else
		memset(st, 0, sizeof *st);
	double t_fluid = hsph__clock_ms();
	// Tissue after the fluid (the data flow of a step: fluid -> FEM/coupling -> sources/sinks).
	if (w->mesh_count > 0) {
		r = hsph__fem_step(w, dt);
		if (r != HSPH_OK) {
			w->in_step = 0;
			return r;
		}
	}
	double t_fem = hsph__clock_ms();
	// Sources and sinks last: what they add or remove is what the host sees after the step.
	if (w->sources != NULL) {
		r = hsph__sources_step(w, dt);
		if (r != HSPH_OK) {
			w->in_step = 0;
			return r;
		}
	}
	double t_end = hsph__clock_ms();

	st->step = w->step_count;
	st->time = w->time;
	st->dt = dt;
	st->dt_limit = limit;
	st->wall_ms = t_end - t0;
	st->grid_ms = tm.t_grid - t0;
	st->density_ms = tm.t_density - tm.t_grid;
	st->forces_ms = t_forces - tm.t_density;
	st->integrate_ms = t_fluid - t_forces;
	st->fem_ms = t_fem - t_fluid;
	st->sources_ms = t_end - t_fem;
	st->coupling_ms = tm.coupling_ms;
	st->recovered_removed = recovered_removed;
	st->recovered_clamped = recovered_clamped;

	double t_start = w->time;
	w->time += dt;
	w->step_count++;
	w->dt_prev = dt;
	w->in_step = 0;
	return hsph__host_post_step(w, t_start, dt);
}

hsph_result hsph_world_step(hsph_world *w, double dt)
{
	GUARD_MUTABLE(w);
	if (!(dt >= 0.0 && dt <= 1.0))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "dt = %g s is outside [0, 1] (0 = adaptive)", dt);
	hsph_result r = world_step(w, dt, 0.0);
	hsph__world_publish_frame(w); // the state it ended in, for other threads (async.c)
	return r;
}

// One adaptive step toward `target`, landing on it exactly when it is reached.
static hsph_result step_toward(hsph_world *w, double target)
{
	hsph_result r = world_step(w, 0.0, target - w->time);
	if (r == HSPH_OK && w->stats.dt_limit == HSPH_DT_LIMIT_TARGET && w->stats.dt == target - w->stats.time)
		w->time = target; // despite rounding in time + dt
	hsph__world_publish_frame(w); // the state it ended in, for other threads (async.c)
	return r;
}

hsph_result hsph_world_step_toward(hsph_world *w, double end_time)
{
	GUARD_MUTABLE(w);
	if (!(end_time < 1e12)) // also rejects NaN
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "end_time = %g s is not a finite time", end_time);
	if (w->time >= end_time)
		return HSPH_OK;
	return step_toward(w, end_time);
}

hsph_result hsph_world_advance(hsph_world *w, double duration, uint32_t max_steps, uint32_t *out_steps)
{
	GUARD_MUTABLE(w);
	if (out_steps)
		*out_steps = 0;
	if (!(duration >= 0.0 && duration < 1e9))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "duration = %g s is not a finite non-negative time", duration);
	double target = w->time + duration;
	uint32_t steps = 0;
	while (w->time < target) {
		if (steps >= max_steps)
			return hsph__world_fail(w, HSPH_ERROR_LIMIT, "advance stopped after max_steps = %u steps at t = %g s of %g s",
			                       max_steps, w->time, target);
		hsph_result r = step_toward(w, target);
		if (r != HSPH_OK)
			return r;
		++steps;
		if (out_steps)
			*out_steps = steps;
	}
	return HSPH_OK;
}

double hsph_world_time(const hsph_world *w)
{
	GUARD_WORLD_OR(w, 0.0);
	return w->time;
}

hsph_result hsph_world_get_step_stats(const hsph_world *w, hsph_step_stats *stats, size_t stats_size)
{
	GUARD_WORLD(w);
	if (stats == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	memcpy(stats, &w->stats, stats_size < sizeof w->stats ? stats_size : sizeof w->stats);
	return HSPH_OK;
}

hsph_result hsph_world_get_info(const hsph_world *w, hsph_world_info *info, size_t info_size)
{
	GUARD_WORLD(w);
	if (info == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	const sph_settings *s = &w->sph;
	hsph_world_info in;
	memset(&in, 0, sizeof in);
	in.particles = (uint32_t)w->particles.count;
	in.particle_mass = s->mass;
	in.spacing = s->dx;
	in.support = s->h;
	in.sound_speed = s->sound_speed;
	in.expected_neighbours = (float)hsph__lattice_neighbours(s->h, s->dx);
	in.dt_cfl_at_rest = w->def.cfl * s->h / s->sound_speed;
	in.dt_viscous = viscous_dt(w);
	in.max_dt = w->def.max_dt;
	in.time = w->time;
	in.steps = w->step_count;
	for (int a = 0; a < 3; ++a) {
		in.domain_min[a] = w->def.domain_min[a];
		in.domain_max[a] = w->def.domain_max[a];
	}
	in.memory_bytes = hsph__world_memory_bytes(w);
	in.recovered_particles = w->recovered_particles;
	in.solver = w->def.solver;
	memcpy(info, &in, info_size < sizeof in ? info_size : sizeof in);
	return HSPH_OK;
}
