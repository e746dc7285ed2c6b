// hsph_render_world(): a frame from a world's public views (particles, meshes) and an optional surface.
#include <stdlib.h>

#include "hemosph/mesh.h"
#include "hemosph/surface.h"
#include "render/render_internal.h"

hsph_result hsph_render_world(hsph_renderer *rd, const hsph_world *world, const hsph_surface_view *surface)
{
	if (rd == NULL || world == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	hsph_world_info info;
	hsph_particle_view pv;
	hsph_result r = hsph_world_get_info(world, &info, sizeof info);
	if (r == HSPH_OK)
		r = hsph_world_get_particles(world, &pv, sizeof pv);
	if (r != HSPH_OK)
		return r;
	hsph_render_scene scene = { 0 };
	scene.particle_count = pv.count;
	scene.x = pv.x;
	scene.y = pv.y;
	scene.z = pv.z;
	scene.vx = pv.vx;
	scene.vy = pv.vy;
	scene.vz = pv.vz;
	if (rd->settings.particle_radius <= 0.0f)
		scene.particle_radius = 0.5f * info.spacing;
	scene.surface = surface;
	for (int a = 0; a < 3; ++a) {
		scene.domain_min[a] = info.domain_min[a];
		scene.domain_max[a] = info.domain_max[a];
	}
	scene.time = info.time;
	size_t meshes = hsph_world_mesh_count(world);
	hsph_mesh_view *views = NULL;
	if (meshes > 0) {
		views = calloc(meshes, sizeof *views);
		if (views == NULL)
			return HSPH_ERROR_OUT_OF_MEMORY;
		for (size_t k = 0; k < meshes && r == HSPH_OK; ++k)
			r = hsph_mesh_get_view(world, hsph_world_mesh_at(world, k), &views[k], sizeof views[k]);
	}
	scene.meshes = views;
	scene.mesh_count = meshes;
	if (r == HSPH_OK)
		r = hsph_render_draw(rd, &scene);
	free(views);
	return r;
}
