// The world's hub: what every layer below the step driver may call on a world (world.h). Error
// recording, the guards of the public entry points, memory accounting, particle reserve and append,
// and the record of a mesh failure. It calls nothing of world/ above it (the step driver, recovery,
// host callbacks, plugins), so fluid/, tissue/fem.c, boundary/ and sources/ can use it without a
// circle through the step.
#include <stdio.h>
#include <string.h>

#include "base/alloc.h"
#include "base/driver.h"
#include "base/frames.h"
#include "base/hooks.h"
#include "fluid/neighbours.h"
#include "world/world.h"

// ---------------------------------------------------------------------------------------------------
// Errors and guards

hsph_result hsph__world_fail(hsph_world *w, hsph_result result, const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(w->last_error, sizeof w->last_error, fmt, ap);
	va_end(ap);
	hsph__log(HSPH_LOG_ERROR, w->last_error);
	return result;
}

hsph_result hsph__world_def_misuse(hsph_world *w, const char *function, const char *what, const char *init)
{
	char msg[160];
	snprintf(msg, sizeof msg, "%s definition is NULL or was not initialised with %s()", what, init);
	hsph__misuse(function, msg);
	return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s", msg);
}

int hsph__world_usable(const hsph_world *w, const char *function)
{
	if (w != NULL && w->magic == WORLD_MAGIC)
		return 1;
	hsph__misuse(function, "NULL or destroyed world handle");
	return 0;
}

// The calls an asynchronous step allows on other threads besides those of async.c (which check the
// handle only): the feedback, lock-free and meant for a haptics thread (include/hemosph/host.h).
static const char *const async_allowed[] = { "hsph_tool_get_feedback" };

hsph_result hsph__world_check(const hsph_world *w, const char *function)
{
	if (!hsph__world_usable(w, function))
		return HSPH_ERROR_INVALID_ARGUMENT;
	// active is set (release) after the driver is made, and cleared only after the step was waited for.
	if (!__atomic_load_n(&w->async.active, __ATOMIC_ACQUIRE) || hsph__driver_is_current(w->async.driver))
		return HSPH_OK;
	for (size_t k = 0; k < sizeof async_allowed / sizeof *async_allowed; ++k)
		if (strcmp(function, async_allowed[k]) == 0)
			return HSPH_OK;
	hsph__misuse(function, "not allowed during an asynchronous step (between hsph_world_step_begin and "
	                       "hsph_world_step_end): only hsph_world_step_end, hsph_world_acquire_frame, "
	                       "hsph_world_release_frame and hsph_tool_get_feedback are");
	// The one field a refused call writes, atomically (the world is const here: the getters' guard).
	// __func__ is a static string, so the pointer stays valid for hsph_world_step_end.
	hsph_world *mut = (hsph_world *)w;
	__atomic_store_n(&mut->async.refused, function, __ATOMIC_RELAXED);
	return HSPH_ERROR_STATE;
}

hsph_result hsph__world_refuse_busy(hsph_world *w, const char *function, int callbacks)
{
	if (!callbacks) {
		hsph__misuse(function, "not allowed during a step");
		return hsph__world_fail(w, HSPH_ERROR_STATE, "%s is not allowed during a step", function);
	}
	hsph__misuse(function, "not allowed during a step or inside a step callback");
	return hsph__world_fail(w, HSPH_ERROR_STATE, "%s is not allowed during a step or a callback", function);
}

// ---------------------------------------------------------------------------------------------------
// Object ids

long hsph__world_id_slot(const hsph_world *w, uint32_t index, uint32_t generation, uint32_t count)
{
	if (index == 0 || index > count || generation != w->world_generation)
		return -1;
	return (long)index - 1;
}

long hsph__world_find_id(hsph_world *w, uint32_t index, uint32_t generation, uint32_t count, const char *who,
                         const char *kind)
{
	long slot = hsph__world_id_slot(w, index, generation, count);
	if (slot < 0)
		hsph__world_fail(w, HSPH_ERROR_NOT_FOUND, "%s: %s id (%u, %u) is not a %s of this world", who, kind, index,
		                 generation, kind);
	return slot;
}

// ---------------------------------------------------------------------------------------------------
// Memory and particles

// Bytes of what grows with the fluid besides the neighbour lists: the particle arrays with room for
// `capacity` particles, the grid's cell starts and the block sums.
static uint64_t arrays_for(const hsph_world *w, size_t capacity)
{
	uint64_t bytes = (uint64_t)capacity * hsph__particles_bytes_per_particle(&w->particles);
	bytes += (uint64_t)(w->grid.cell_count + 1) * sizeof *w->grid.cell_start;
	bytes += (uint64_t)w->block_capacity * sizeof *w->blocks;
	return bytes;
}

uint64_t hsph__world_list_bytes(const hsph_world *w)
{
	uint64_t entries = 0;
	for (int c = 0; c < w->nbr_buffer_count; ++c)
		entries += w->nbr_buffers[c].capacity + w->nbr_buffers[c].near_capacity;
	return entries * sizeof(uint32_t);
}

// Bytes of what grows with the fluid: the particle arrays, the neighbour lists and the grid. With
// `capacity` particles the lists are estimated from the lattice neighbours within the list reach
// (h (1 + skin)) plus the images of the walls, until a build has measured them.
static uint64_t memory_for(const hsph_world *w, size_t capacity)
{
	const uint64_t lists = hsph__world_list_bytes(w);
	// The lists of the first build (the small skin, no near lists: neighbours.h).
	float reach = w->sph.h * (1.0f + NEIGHBOUR_SKIN_SMALL);
	uint64_t estimate = (uint64_t)capacity * sizeof(uint32_t) * (uint64_t)(hsph__lattice_neighbours(reach, w->sph.dx) + 8);
	return arrays_for(w, capacity) + (lists > estimate ? lists : estimate);
}

uint64_t hsph__world_memory_bytes(const hsph_world *w)
{
	return memory_for(w, w->particles.capacity);
}

uint64_t hsph__world_list_room(const hsph_world *w)
{
	if (w->def.max_memory_mib == 0)
		return UINT64_MAX;
	const uint64_t limit = (uint64_t)w->def.max_memory_mib << 20, arrays = arrays_for(w, w->particles.capacity);
	return limit > arrays ? limit - arrays : 0;
}

// Grows geometrically.
hsph_result hsph__world_reserve_particles(hsph_world *w, size_t extra)
{
	particle_store *ps = &w->particles;
	size_t need = ps->count + extra;
	if (need < ps->count || need > WALL_MAX_PARTICLES)
		return hsph__world_fail(w, HSPH_ERROR_LIMIT, "more than %u particles", WALL_MAX_PARTICLES);
	if (w->def.max_particles && need > w->def.max_particles)
		return hsph__world_fail(w, HSPH_ERROR_LIMIT, "adding %zu particles to %zu would exceed max_particles = %u",
		                       extra, ps->count, w->def.max_particles);
	if (need <= ps->capacity)
		return HSPH_OK;
	// The growth rule of base/alloc.h, no further than max_particles (need is within it).
	size_t cap = hsph__grown_capacity(ps->capacity, need, 1024, w->def.max_particles ? w->def.max_particles : SIZE_MAX);
	if (w->def.max_memory_mib) {
		// The arrays grow geometrically; near the limit take just what is needed.
		const uint64_t limit = (uint64_t)w->def.max_memory_mib << 20;
		if (memory_for(w, cap) > limit)
			cap = need;
		if (memory_for(w, cap) > limit)
			return hsph__world_fail(w, HSPH_ERROR_LIMIT,
			                       "adding %zu particles to %zu would take the world to %.1f MiB, above "
			                       "max_memory_mib = %u",
			                       extra, ps->count, (double)memory_for(w, cap) / 1048576.0, w->def.max_memory_mib);
	}
	if (hsph__particles_reserve(ps, cap) != 0)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for %zu particles", cap);
	size_t blocks = (cap + PARALLEL_BLOCK - 1) / PARALLEL_BLOCK;
	if (blocks > w->block_capacity) {
		block_stats *b = hsph__mem_realloc(w->blocks, blocks * sizeof *b);
		if (b == NULL)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for statistics blocks");
		w->blocks = b;
		w->block_capacity = blocks;
	}
	return HSPH_OK;
}

hsph_result hsph__world_refuse_dfsph(hsph_world *w, const char *func, const char *what)
{
	if (w->def.solver != HSPH_SOLVER_DFSPH)
		return HSPH_OK;
	return hsph__world_fail(w, HSPH_ERROR_UNSUPPORTED,
	                       "%s: solver = dfsph does not yet take part with %s (only the box walls are in its pressure "
	                       "solve); use solver = wcsph for this scene",
	                       func, what);
}

void hsph__world_append_particle(hsph_world *w, float x, float y, float z, float vx, float vy, float vz, uint32_t phase)
{
	particle_store *ps = &w->particles;
	size_t i = ps->count++;
	ps->x[i] = x;
	ps->y[i] = y;
	ps->z[i] = z;
	ps->vx[i] = ps->vhx[i] = vx;
	ps->vy[i] = ps->vhy[i] = vy;
	ps->vz[i] = ps->vhz[i] = vz;
	ps->id[i] = w->next_id++;
	ps->origin[i] = UINT32_MAX;
	ps->kappa[i] = ps->kappa_v[i] = 0.0f;
	ps->flags[i] = PARTICLE_FRESH;
	ps->phase[i] = (uint8_t)phase;
	for (uint32_t a = 0; a < ps->attribute_count; ++a)
		ps->attribute[a][i] = ps->attribute_initial[a];
	ps->mu[i] = w->sph.phase_mu[phase];
	ps->rho[i] = w->sph.phase_rho0[phase];
	ps->p[i] = 0.0f;
	w->lists_valid = 0;
}

// ---------------------------------------------------------------------------------------------------
// Failures

void hsph__failure_reset(hsph_failure_info *f)
{
	memset(f, 0, sizeof *f);
	f->particle_id = UINT32_MAX;
	f->mesh_index = -1;
	f->element = UINT32_MAX;
	f->node = UINT32_MAX;
}

void hsph__failure_record_mesh(hsph_world *w, hsph_result result, int kind, int mesh_index, uint32_t element,
                              uint32_t node, const double position[3], double value, uint32_t count, int recovered)
{
	hsph_failure_info *f = &w->failure;
	hsph__failure_reset(f);
	f->result = result;
	f->kind = kind;
	f->step = w->step_count;
	f->time = w->time;
	f->mesh_index = mesh_index;
	f->element = element;
	f->node = node;
	for (int a = 0; a < 3; ++a)
		f->position[a] = (float)position[a];
	f->value = (float)value;
	f->count = count;
	f->recovered = recovered;
}

// ---------------------------------------------------------------------------------------------------
// The asynchronous step's frames and driver (world.h)

void hsph__world_publish_frame(hsph_world *w)
{
	async_state *a = &w->async;
	const particle_store *ps = &w->particles;
	if (a->frames == NULL)
		return;
	if (a->published && a->published_step == w->step_count && a->published_count == ps->count &&
	    a->published_next_id == w->next_id)
		return;
	frame_data src = { ps->count, w->step_count, w->time, ps->x, ps->y, ps->z, ps->vx, ps->vy, ps->vz,
		                 ps->id, ps->phase };
	if (hsph__frames_publish(a->frames, &src) != 0) {
		a->published = 0; // skipped (every other copy held) or out of memory: try again next time
		return;
	}
	a->published = 1;
	a->published_step = w->step_count;
	a->published_count = ps->count;
	a->published_next_id = w->next_id;
}

int hsph__world_async_settle(hsph_world *w)
{
	async_state *a = &w->async;
	if (!__atomic_load_n(&a->active, __ATOMIC_ACQUIRE))
		return 1;
	if (hsph__driver_is_current(a->driver)) {
		hsph__misuse("hsph_world_destroy", "a world cannot be destroyed from a callback of its own asynchronous step");
		return 0;
	}
	hsph__misuse("hsph_world_destroy", "called during an asynchronous step: waits for the step to end (its "
	                                   "result is lost), then destroys the world");
	hsph__driver_wait(a->driver);
	__atomic_store_n(&a->active, 0, __ATOMIC_RELEASE);
	return 1;
}

void hsph__world_async_free(hsph_world *w)
{
	hsph__driver_destroy(w->async.driver);
	w->async.driver = NULL;
	hsph__frames_destroy(w->async.frames);
	w->async.frames = NULL;
}
