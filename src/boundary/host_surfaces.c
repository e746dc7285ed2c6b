// Host-owned surfaces (include/hemosph/host.h): triangle surfaces whose vertices the host moves,
// coupled to the fluid as the meshes are (their pseudo-particles are built, placed and pushed by the
// other coupling files); the public functions that add and update them and hand back their forces.
#include "boundary/coupling_internal.h"
#include "base/alloc.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hemosph/host.h"

static int finite_array(const float *v, size_t n)
{
	for (size_t k = 0; k < n; ++k)
		if (!isfinite(v[k]))
			return 0;
	return 1;
}

void hsph__host_surface_free(host_surface *hs)
{
	hsph__mem_free(hs->triangles);
	hsph__mem_free(hs->x0);
	hsph__mem_free(hs->x);
	hsph__mem_free(hs->v);
	hsph__mem_free(hs->force);
	hsph__mem_free(hs->force_out);
	hsph__mem_free(hs->cfg.coupled_triangles);
}

hsph_result hsph_world_add_host_surface(hsph_world *w, size_t vertex_count, const float *positions,
                                        size_t triangle_count, const uint32_t *triangles,
                                        hsph_host_surface_id *out_surface)
{
	GUARD_MUTABLE(w);
	if (vertex_count == 0 || vertex_count > UINT32_MAX / 3 || triangle_count == 0 || triangle_count > UINT32_MAX / 3 ||
	    positions == NULL || triangles == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "host surface: %zu vertices and %zu triangles, or NULL arrays",
		                       vertex_count, triangle_count);
	if (!finite_array(positions, 3 * vertex_count))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "host surface: a vertex position is not finite");
	for (size_t t = 0; t < 3 * triangle_count; ++t)
		if (triangles[t] >= vertex_count)
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "host surface: triangle %zu uses vertex %u of %zu", t / 3,
			                       triangles[t], vertex_count);
	coupling_state *c = hsph__coupling_state(w);
	if (c == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	host_surface *grown = hsph__array_grow(c->hosts, &c->host_capacity, (size_t)c->host_count + 1, sizeof *grown, 2);
	if (grown == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for a host surface");
	c->hosts = grown;
	host_surface *hs = &c->hosts[c->host_count];
	memset(hs, 0, sizeof *hs);
	size_t n3 = 3 * vertex_count;
	hs->triangles = hsph__mem_alloc(3 * triangle_count * sizeof *hs->triangles);
	hs->x0 = hsph__mem_alloc(n3 * sizeof *hs->x0);
	hs->x = hsph__mem_alloc(n3 * sizeof *hs->x);
	hs->v = hsph__mem_calloc(n3, sizeof *hs->v);
	hs->force = hsph__mem_calloc(n3, sizeof *hs->force);
	hs->force_out = hsph__mem_calloc(n3, sizeof *hs->force_out);
	if (!hs->triangles || !hs->x0 || !hs->x || !hs->v || !hs->force || !hs->force_out) {
		hsph__host_surface_free(hs);
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for a host surface of %zu vertices", vertex_count);
	}
	memcpy(hs->triangles, triangles, 3 * triangle_count * sizeof *triangles);
	for (size_t q = 0; q < n3; ++q)
		hs->x0[q] = hs->x[q] = positions[q];
	hs->vertex_count = (uint32_t)vertex_count;
	hs->triangle_count = (uint32_t)triangle_count;
	hsph_coupling_def_init(&hs->cfg.def, sizeof hs->cfg.def);
	snprintf(hs->name, sizeof hs->name, "host surface %u", c->host_count);
	if (out_surface)
		*out_surface = WORLD_ID(hsph_host_surface_id, w, c->host_count);
	c->host_count++;
	c->dirty = 1;
	return HSPH_OK;
}

hsph_result hsph_host_surface_update(hsph_world *w, hsph_host_surface_id surface, const float *positions,
                                     const float *velocities)
{
	GUARD_OUTSIDE_STEP(w);
	coupling_state *c = w->coupling;
	long k = WORLD_FIND_ID(w, surface, c ? c->host_count : 0u, __func__, "host surface");
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	host_surface *hs = &c->hosts[k];
	size_t n3 = 3 * (size_t)hs->vertex_count;
	if (positions == NULL || !finite_array(positions, n3) || (velocities && !finite_array(velocities, n3)))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: positions missing or not finite", hs->name);
	for (size_t q = 0; q < n3; ++q) {
		hs->x[q] = positions[q];
		hs->v[q] = velocities ? velocities[q] : 0.0;
	}
	c->host_updates++;
	return HSPH_OK;
}

hsph_result hsph_host_surface_forces(const hsph_world *w, hsph_host_surface_id surface, const float **forces,
                                     size_t *vertex_count)
{
	GUARD_WORLD(w);
	if (forces == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	const coupling_state *c = w->coupling;
	long k = WORLD_ID_SLOT(w, surface, c ? c->host_count : 0u);
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	*forces = c->hosts[k].force_out;
	if (vertex_count)
		*vertex_count = c->hosts[k].vertex_count;
	return HSPH_OK;
}
