// Host hooks (include/hemosph/host.h): the per-world task system, step callbacks, acceleration field,
// attributes and viscosities, and queries. See host.h (private) for where a step calls them. The
// process-wide hooks are in base/ (alloc.c, hooks.c), the rigid tools in boundary/tools.c.
#include "world/host.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "base/alloc.h"
#include "boundary/tools.h"
#include "fluid/grid.h"
#include "tissue/fem.h"

// ---------------------------------------------------------------------------------------------------
// Per-world state

#define MAX_ATTRIBUTE_NAME 48

typedef struct step_callback {
	hsph_step_phase phase;
	hsph_step_fn *fn;
	void *user;
	uint32_t handle;
} step_callback;

typedef struct host_state {
	step_callback *callbacks;
	size_t callback_count, callback_capacity;
	uint32_t next_handle;
	hsph_field_fn *field;
	void *field_user;
	char attribute_names[PARTICLE_MAX_ATTRIBUTES][MAX_ATTRIBUTE_NAME];
} host_state;

static host_state *host_of(hsph_world *w)
{
	if (w->host == NULL)
		w->host = hsph__mem_calloc(1, sizeof(host_state));
	return w->host;
}

void hsph__host_destroy(hsph_world *w)
{
	hsph__parallel_exec_release(&w->exec); // the library's threads (base/pool.h), joined here
	host_state *h = w->host;
	if (h == NULL)
		return;
	hsph__mem_free(h->callbacks);
	hsph__mem_free(h);
	w->host = NULL;
}


hsph_result hsph_world_set_task_system(hsph_world *w, hsph_enqueue_fn *enqueue, hsph_finish_fn *finish, int workers,
                                       void *user)
{
	GUARD_MUTABLE(w);
	if (enqueue != NULL && (finish == NULL || workers < 1 || workers > 1024))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "hsph_world_set_task_system: finish is NULL or workers = %d is outside [1, 1024]", workers);
	w->exec.enqueue = enqueue;
	w->exec.finish = finish;
	w->exec.user = user;
	if (enqueue != NULL) {
		w->workers = workers;
		w->exec.workers = workers;
	}
	w->lists_valid = 0; // the chunking may have changed
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Callbacks

hsph_result hsph_world_add_step_callback(hsph_world *w, hsph_step_phase phase, hsph_step_fn *fn, void *user,
                                         uint32_t *out_handle)
{
	GUARD_MUTABLE(w);
	if (fn == NULL || (phase != HSPH_STEP_PRE && phase != HSPH_STEP_POST))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_add_step_callback: fn is NULL or phase %d is unknown",
		                       (int)phase);
	host_state *h = host_of(w);
	if (h == NULL)
		return WORLD_OUT_OF_MEMORY(w);
	step_callback *grown = hsph__array_grow(h->callbacks, &h->callback_capacity, h->callback_count + 1, sizeof *grown, 8);
	if (grown == NULL)
		return WORLD_OUT_OF_MEMORY(w);
	h->callbacks = grown;
	step_callback *c = &h->callbacks[h->callback_count++];
	c->phase = phase;
	c->fn = fn;
	c->user = user;
	c->handle = ++h->next_handle;
	if (out_handle)
		*out_handle = c->handle;
	return HSPH_OK;
}

hsph_result hsph_world_remove_step_callback(hsph_world *w, uint32_t handle)
{
	GUARD_MUTABLE(w);
	host_state *h = w->host;
	for (size_t k = 0; h && k < h->callback_count; ++k) {
		if (h->callbacks[k].handle == handle) {
			memmove(h->callbacks + k, h->callbacks + k + 1, (h->callback_count - k - 1) * sizeof *h->callbacks);
			h->callback_count--;
			return HSPH_OK;
		}
	}
	return hsph__world_fail(w, HSPH_ERROR_NOT_FOUND, "step callback %u is not registered", handle);
}

static void run_callbacks(hsph_world *w, hsph_step_phase phase, double time, double dt)
{
	host_state *h = w->host;
	if (h == NULL || h->callback_count == 0)
		return;
	w->in_callback = 1;
	// A callback cannot add or remove callbacks (GUARD_MUTABLE), so the array stays put.
	for (size_t k = 0; k < h->callback_count; ++k)
		if (h->callbacks[k].phase == phase)
			h->callbacks[k].fn(w, phase, time, dt, h->callbacks[k].user);
	w->in_callback = 0;
}

hsph_result hsph_world_set_acceleration_field(hsph_world *w, hsph_field_fn *fn, void *user)
{
	GUARD_MUTABLE(w);
	host_state *h = host_of(w);
	if (h == NULL)
		return WORLD_OUT_OF_MEMORY(w);
	h->field = fn;
	h->field_user = user;
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Attributes and viscosities

hsph_result hsph_world_add_attribute(hsph_world *w, const char *name, float initial, uint32_t *out_index)
{
	GUARD_MUTABLE(w);
	if (name == NULL || name[0] == '\0' || strlen(name) >= MAX_ATTRIBUTE_NAME || !isfinite(initial))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "hsph_world_add_attribute: the name must have 1 to %d characters and the initial value be finite",
		                       MAX_ATTRIBUTE_NAME - 1);
	host_state *h = host_of(w);
	if (h == NULL)
		return WORLD_OUT_OF_MEMORY(w);
	uint32_t found;
	if (hsph_world_find_attribute(w, name, &found) == HSPH_OK)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "attribute \"%s\" exists already (index %u)", name, found);
	particle_store *ps = &w->particles;
	if (ps->attribute_count >= PARTICLE_MAX_ATTRIBUTES)
		return hsph__world_fail(w, HSPH_ERROR_LIMIT, "attribute \"%s\": a world holds at most %d attributes", name,
		                       PARTICLE_MAX_ATTRIBUTES);
	uint32_t index = ps->attribute_count;
	if (hsph__particles_add_attribute(ps, initial) != 0)
		return WORLD_OUT_OF_MEMORY(w);
	snprintf(h->attribute_names[index], MAX_ATTRIBUTE_NAME, "%s", name);
	if (out_index)
		*out_index = index;
	return HSPH_OK;
}

hsph_result hsph_world_find_attribute(const hsph_world *w, const char *name, uint32_t *out_index)
{
	GUARD_WORLD(w);
	if (name == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	const host_state *h = w->host;
	for (uint32_t a = 0; h && a < w->particles.attribute_count; ++a) {
		if (strcmp(h->attribute_names[a], name) == 0) {
			if (out_index)
				*out_index = a;
			return HSPH_OK;
		}
	}
	return HSPH_ERROR_NOT_FOUND;
}

hsph_result hsph_world_attribute_values(hsph_world *w, uint32_t index, float **values, size_t *count)
{
	GUARD_OUTSIDE_STEP(w);
	if (index >= w->particles.attribute_count || values == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "attribute %u does not exist (the world has %u)", index,
		                       w->particles.attribute_count);
	*values = w->particles.attribute[index];
	if (count)
		*count = w->particles.count;
	return HSPH_OK;
}

hsph_result hsph_world_viscosity_values(hsph_world *w, float **values, size_t *count)
{
	GUARD_OUTSIDE_STEP(w);
	if (values == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_viscosity_values: values is NULL");
	*values = w->particles.mu;
	if (count)
		*count = w->particles.count;
	// The caller may write any value: the force pass takes the pair mean from now on.
	w->sph.uniform_viscosity = 0;
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Step hooks

hsph_result hsph__host_pre_step(hsph_world *w, double time, double dt)
{
	run_callbacks(w, HSPH_STEP_PRE, time, dt);
	return HSPH_OK;
}

hsph_result hsph__host_forces(hsph_world *w, float *a_max)
{
	host_state *h = w->host;
	if (w->particles.count == 0)
		return HSPH_OK;
	particle_store *ps = &w->particles;
	if (h != NULL && h->field != NULL) {
		hsph_field_batch batch = { ps->count, ps->x, ps->y, ps->z, ps->vx, ps->vy, ps->vz, ps->id,
		                           ps->ax, ps->ay, ps->az, w->time };
		h->field(&batch, h->field_user);
		float a2 = *a_max * *a_max;
		for (size_t i = 0; i < ps->count; ++i) {
			float q = ps->ax[i] * ps->ax[i] + ps->ay[i] * ps->ay[i] + ps->az[i] * ps->az[i];
			if (!isfinite(q))
				return hsph__world_fail(w, HSPH_ERROR_UNSTABLE,
				                       "the host's acceleration field gave particle id %u a non-finite acceleration", ps->id[i]);
			a2 = q > a2 ? q : a2;
		}
		*a_max = sqrtf(a2);
	}
	return hsph__tools_forces(w, a_max);
}

hsph_result hsph__host_post_step(hsph_world *w, double time, double dt)
{
	hsph__tools_publish(w, time + dt, w->step_count);
	run_callbacks(w, HSPH_STEP_POST, time, dt);
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Queries

hsph_result hsph_world_query_box(const hsph_world *w, const float min[3], const float max[3], uint32_t *ids,
                                 size_t capacity, size_t *out_count)
{
	GUARD_WORLD(w);
	if (min == NULL || max == NULL || out_count == NULL || (ids == NULL && capacity > 0))
		return HSPH_ERROR_INVALID_ARGUMENT;
	const particle_store *ps = &w->particles;
	size_t n = 0;
	for (size_t i = 0; i < ps->count; ++i) {
		if (ps->x[i] < min[0] || ps->x[i] > max[0] || ps->y[i] < min[1] || ps->y[i] > max[1] || ps->z[i] < min[2] ||
		    ps->z[i] > max[2])
			continue;
		if (n < capacity)
			ids[n] = ps->id[i];
		++n;
	}
	*out_count = n;
	return HSPH_OK;
}

hsph_result hsph_world_phase_summary(const hsph_world *w, uint32_t phase, hsph_phase_summary *summary,
                                     size_t summary_size)
{
	GUARD_WORLD(w);
	if (summary == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (phase >= w->sph.phase_count)
		return HSPH_ERROR_NOT_FOUND;
	const particle_store *ps = &w->particles;
	hsph_phase_summary s;
	memset(&s, 0, sizeof s);
	for (size_t i = 0; i < ps->count; ++i) {
		if (ps->phase[i] != phase)
			continue;
		s.particles++;
		s.mean_position[0] += ps->x[i];
		s.mean_position[1] += ps->y[i];
		s.mean_position[2] += ps->z[i];
	}
	if (s.particles > 0)
		for (int a = 0; a < 3; ++a)
			s.mean_position[a] /= (double)s.particles;
	s.volume = (double)s.particles * w->sph.volume;
	s.mass = (double)s.particles * w->sph.phase_mass[phase];
	memcpy(summary, &s, summary_size < sizeof s ? summary_size : sizeof s);
	return HSPH_OK;
}

// Is any fluid particle within `reach` of q? Uses the grid when it is sorted, else looks at all.
static int fluid_near(const hsph_world *w, const float q[3], float reach)
{
	const particle_store *ps = &w->particles;
	float r2 = reach * reach;
	if (w->lists_valid && reach + w->max_displacement <= 2.0f * w->grid.cell) {
		index_range ranges[GRID_MAX_RANGES];
		int nr = hsph__grid_ranges(&w->grid, q, reach + w->max_displacement, ranges);
		for (int r = 0; r < nr; ++r)
			for (uint32_t i = ranges[r].begin; i < ranges[r].end; ++i) {
				float dx = ps->x[i] - q[0], dy = ps->y[i] - q[1], dz = ps->z[i] - q[2];
				if (dx * dx + dy * dy + dz * dz < r2)
					return 1;
			}
		return 0;
	}
	for (size_t i = 0; i < ps->count; ++i) {
		float dx = ps->x[i] - q[0], dy = ps->y[i] - q[1], dz = ps->z[i] - q[2];
		if (dx * dx + dy * dy + dz * dz < r2)
			return 1;
	}
	return 0;
}

hsph_result hsph_mesh_wetted_area(const hsph_world *w, hsph_mesh_id mesh, float reach, double *out_area,
                                  double *out_total_area)
{
	GUARD_WORLD(w);
	if (out_area == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	long slot = WORLD_ID_SLOT(w, mesh, w->mesh_count);
	if (slot < 0)
		return HSPH_ERROR_NOT_FOUND;
	if (!(reach >= 0.0f) || !isfinite(reach))
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (reach == 0.0f)
		reach = 0.5f * w->sph.h;
	const fem_mesh *m = w->meshes[slot];
	double wet = 0.0, total = 0.0;
	for (uint32_t t = 0; t < m->triangle_count; ++t) {
		const uint32_t *tri = m->triangles + 3 * (size_t)t;
		const double *p[3] = { m->x + 3 * (size_t)tri[0], m->x + 3 * (size_t)tri[1], m->x + 3 * (size_t)tri[2] };
		double e1[3], e2[3];
		for (int a = 0; a < 3; ++a) {
			e1[a] = p[1][a] - p[0][a];
			e2[a] = p[2][a] - p[0][a];
		}
		double c[3] = { e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0] };
		double area = 0.5 * sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
		total += area;
		int touched = 0;
		for (int k = 0; k < 4 && !touched; ++k) {
			float q[3];
			for (int a = 0; a < 3; ++a)
				q[a] = (float)(k < 3 ? p[k][a] : (p[0][a] + p[1][a] + p[2][a]) / 3.0);
			touched = fluid_near(w, q, reach);
		}
		if (touched)
			wet += area;
	}
	*out_area = wet;
	if (out_total_area)
		*out_total_area = total;
	return HSPH_OK;
}
