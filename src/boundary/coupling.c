// Fluid–tissue coupling (paper section 3.6): the settings and wounds of each surface, the public API of
// include/hemosph/coupling.h and the coupling state's life cycle. See coupling.h for where the coupling
// sits in a step and which file holds which job, and docs/coupling.md for the force laws; the
// equations are repeated at the code that evaluates them.
#include "boundary/coupling_internal.h"
#include "base/alloc.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "world/params.h"

// ---------------------------------------------------------------------------------------------------
// Settings

void hsph__coupling_destroy(hsph_world *w)
{
	coupling_state *c = w->coupling;
	if (c == NULL)
		return;
	for (uint32_t k = 0; k < c->mesh_count; ++k) {
		hsph__mem_free(c->meshes[k].wounds);
		hsph__mem_free(c->meshes[k].coupled_triangles);
	}
	hsph__mem_free(c->meshes);
	for (uint32_t k = 0; k < c->host_count; ++k)
		hsph__host_surface_free(&c->hosts[k]);
	hsph__mem_free(c->hosts);
	hsph__mem_free(c->refs);
	hsph__mem_free(c->cell_start);
	hsph__mem_free(c->cell_items);
	hsph__mem_free(c->cell_x);
	hsph__mem_free(c->cell_y);
	hsph__mem_free(c->cell_z);
	hsph__mem_free(c->pseudo_cell);
	hsph__mem_free(c->mesh);
	hsph__mem_free(c->nodes);
	hsph__mem_free(c->bary);
	hsph__mem_free(c->share);
	hsph__mem_free(c->density_share);
	hsph__mem_free(c->normal);
	hsph__mem_free(c->node_normal);
	hsph__mem_free(c->edge_face);
	hsph__mem_free(c->node_offset_of);
	hsph__mem_free(c->active);
	hsph__mem_free(c->image);
	hsph__mem_free(c->rec_pos);
	hsph__mem_free(c->rec_vel);
	hsph__mem_free(c->rec_par);
	hsph__mem_free(c->force);
	hsph__mem_free(c->force_upper);
	hsph__mem_free(c->touched);
	hsph__mem_free(c->touched_upper);
	hsph__mem_free(c->part_sums);
	hsph__coupling_free_pairs(c);
	hsph__mem_free(c->pair_b);
	hsph__mem_free(c->pair_i);
	hsph__mem_free(c->pair_force);
	hsph__mem_free(c->place_max);
	for (int k = 0; k < 2; ++k) {
		pair_cache *pc = &c->caches[k];
		hsph__mem_free(pc->id);
		hsph__mem_free(pc->first);
		hsph__mem_free(pc->count);
		hsph__mem_free(pc->ref);
		hsph__mem_free(pc->travel);
		hsph__mem_free(pc->chunk);
		for (int l = 0; l < pc->list_count; ++l)
			hsph__mem_free(pc->lists[l].b);
		hsph__mem_free(pc->lists);
	}
	hsph__mem_free(c);
	w->coupling = NULL;
}

// The mesh index of an id, or -1 after recording why.
static long mesh_index(hsph_world *w, hsph_mesh_id id, const char *who)
{
	return WORLD_FIND_ID(w, id, w->mesh_count, who, "mesh");
}

hsph_result hsph_mesh_set_coupling(hsph_world *w, hsph_mesh_id id, const hsph_coupling_def *def)
{
	GUARD_OUTSIDE_STEP(w);
	long k = mesh_index(w, id, __func__);
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	GUARD_DEF(w, def, offsetof(hsph_coupling_def, enabled), "coupling", "hsph_coupling_def_init");
	hsph_coupling_def d;
	hsph_coupling_def_init(&d, sizeof d);
	memcpy(&d, def, def->struct_size < sizeof d ? def->struct_size : sizeof d);
	char who[48];
	snprintf(who, sizeof who, "coupling of mesh %ld", k + 1);
	hsph_result r;
	if ((r = hsph__param_check_world(w, who, HSPH_PARAM_COUPLING_PSEUDO_SPACING, d.pseudo_spacing)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, who, HSPH_PARAM_COUPLING_REPULSION, d.repulsion)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, who, HSPH_PARAM_COUPLING_ADHESION, d.adhesion)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, who, HSPH_PARAM_COUPLING_FRICTION, d.friction)) != HSPH_OK)
		return r;
	coupling_state *c = hsph__coupling_state(w);
	if (c == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	c->meshes[k].def = d;
	c->meshes[k].def.struct_size = sizeof d;
	c->dirty = 1;
	return HSPH_OK;
}

hsph_result hsph_mesh_open_wound(hsph_world *w, hsph_mesh_id id, const float min[3], const float max[3],
                                 size_t *out_count)
{
	GUARD_OUTSIDE_STEP(w);
	if (out_count)
		*out_count = 0;
	long k = mesh_index(w, id, __func__);
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	if (min == NULL || max == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_mesh_open_wound: min or max is NULL");
	for (int a = 0; a < 3; ++a)
		if (!(isfinite(min[a]) && isfinite(max[a]) && max[a] >= min[a]))
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "wound box axis %d: [%g, %g] m is not a range", a,
			                       min[a], max[a]);
	coupling_state *c = hsph__coupling_state(w);
	if (c == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	mesh_coupling *mc = &c->meshes[k];
	float *wd = hsph__array_grow(mc->wounds, &mc->wound_capacity, mc->wound_count + 1, 6 * sizeof *wd, 4);
	if (wd == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for a wound");
	mc->wounds = wd;
	memcpy(mc->wounds + 6 * mc->wound_count, min, 3 * sizeof *min);
	memcpy(mc->wounds + 6 * mc->wound_count + 3, max, 3 * sizeof *max);
	mc->wound_count++;
	// The sampling does not depend on the wounds: switch off what the new wound covers without
	// building it again (a build takes ~0.25 s on the vessel tube, a hitch a trainer would feel at
	// the cut). Before the first build, the build applies the wounds.
	if (!c->dirty) {
		if (!hsph__coupling_collect_surfaces(w, c))
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
		hsph__coupling_apply_wounds(c, (uint32_t)k);
	}
	if (out_count) {
		// Count now what the wound switches off (building the pseudo-particles first if needed).
		if (c->dirty) {
			hsph_result r = hsph__coupling_rebuild(w, c);
			if (r != HSPH_OK)
				return r;
		}
		size_t off = 0;
		for (uint32_t b = mc->first; b < mc->first + mc->count; ++b)
			off += !c->active[b];
		*out_count = off;
	}
	return HSPH_OK;
}

hsph_result hsph_mesh_get_coupling_stats(const hsph_world *w, hsph_mesh_id id, hsph_coupling_stats *stats,
                                         size_t stats_size)
{
	GUARD_WORLD(w);
	if (stats == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	long k = WORLD_ID_SLOT(w, id, w->mesh_count);
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	hsph_coupling_stats s;
	memset(&s, 0, sizeof s);
	const coupling_state *c = w->coupling;
	if (c && (uint32_t)k < c->mesh_count)
		s = c->meshes[k].stats;
	memcpy(stats, &s, stats_size < sizeof s ? stats_size : sizeof s);
	return HSPH_OK;
}
