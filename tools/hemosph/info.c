// hemosph info SCENE: validate a scene and print what it will simulate.
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "hemosph/mesh.h"

int hsph_cli_info(int argc, char **argv)
{
	hsph_cli_args a = { argc, argv, 1, "info" };
	const char *name, *value, *scene_path = NULL;
	char name_buf[64];
	while (hsph_cli_next(&a, &name, &value, name_buf, sizeof name_buf)) {
		if (name == NULL) {
			if (scene_path != NULL) {
				hsph_cli_error("info: more than one scene ('%s' and '%s')", scene_path, value);
				return HSPH_EXIT_USAGE;
			}
			scene_path = value;
		} else if (strcmp(name, "--help") == 0 || strcmp(name, "-h") == 0) {
			hsph_cli_usage("info", stdout);
			return HSPH_EXIT_OK;
		} else {
			hsph_cli_error("info: unknown option '%s' (try 'hemosph --help')", name);
			return HSPH_EXIT_USAGE;
		}
	}
	if (scene_path == NULL) {
		hsph_cli_error("info: missing SCENE (usage: hemosph info SCENE)");
		return HSPH_EXIT_USAGE;
	}
	hsph_scene *scene;
	hsph_world *world;
	int status = hsph_cli_load(scene_path, &scene, &world);
	if (status != HSPH_EXIT_OK)
		return status;
	hsph_world_info info;
	hsph_run_settings run;
	memset(&info, 0, sizeof info);
	memset(&run, 0, sizeof run);
	if (hsph_world_get_info(world, &info, sizeof info) != HSPH_OK ||
	    hsph_scene_get_run_settings(scene, &run, sizeof run) != HSPH_OK) {
		hsph_cli_error("%s: cannot read the world's information: %s", scene_path, hsph_world_last_error(world));
		hsph_world_destroy(world);
		hsph_scene_destroy(scene);
		return HSPH_EXIT_RUNTIME;
	}
	const hsph_world_def *def = hsph_scene_world_def(scene);

	printf("solver: %s\n", info.solver == HSPH_SOLVER_DFSPH ? "dfsph" : "wcsph");
	printf("particles: %u\n", (unsigned)info.particles);
	printf("particle_mass: %.6g kg\n", (double)info.particle_mass);
	printf("support_h: %.6g m\n", (double)info.support);
	printf("spacing: %.6g m\n", (double)info.spacing);
	printf("sound_speed: %.6g m/s\n", (double)info.sound_speed);
	printf("expected_neighbours: %.6g\n", (double)info.expected_neighbours);
	if (info.solver == HSPH_SOLVER_DFSPH) // its CFL limit follows the flow: none at rest
		printf("dt_cfl: %.6g s per (m/s) of the fastest particle (cfl dx / v_max)\n", (double)def->cfl * info.spacing);
	else
		printf("dt_cfl: %.6g s\n", info.dt_cfl_at_rest);
	if (isfinite(info.dt_viscous))
		printf("dt_viscous: %.6g s\n", info.dt_viscous);
	else
		printf("dt_viscous: none (no viscosity)\n");
	printf("max_dt: %.6g s\n", info.max_dt);
	printf("end_time: %.6g s\n", run.end_time);
	if (run.dt > 0.0)
		printf("dt: %.6g s\n", run.dt);
	else
		printf("dt: auto\n");
	printf("blocks: %zu\n", hsph_scene_block_count(scene));
	printf("meshes: %zu\n", hsph_world_mesh_count(world));
	for (size_t k = 0; k < hsph_world_mesh_count(world); ++k) {
		hsph_mesh_view view;
		if (hsph_mesh_get_view(world, hsph_world_mesh_at(world, k), &view, sizeof view) != HSPH_OK)
			continue;
		size_t fixed = 0;
		for (size_t i = 0; i < view.node_count; ++i)
			fixed += view.fixed[i] != 0;
		printf("mesh %s: %zu nodes (%zu fixed), %zu tetrahedra, %zu boundary triangles\n", view.name, view.node_count,
		       fixed, view.tet_count, view.triangle_count);
	}
	if (def != NULL)
		printf("domain: %g %g %g to %g %g %g m\n", (double)def->domain_min[0], (double)def->domain_min[1],
		       (double)def->domain_min[2], (double)def->domain_max[0], (double)def->domain_max[1],
		       (double)def->domain_max[2]);
	hsph_world_destroy(world);
	hsph_scene_destroy(scene);
	if (fflush(stdout) != 0) {
		hsph_cli_error("info: writing to stdout failed");
		return HSPH_EXIT_RUNTIME;
	}
	return HSPH_EXIT_OK;
}
