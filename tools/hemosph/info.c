// hemosph info SCENE: validate a scene and print what it will simulate.
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "hemosph/mesh.h"
#include "hemosph/plugin.h"
#include "hemosph/sources.h"

// The world's emitters, outlets, suction tools and plugins, as far as the public API can read them
// from a world the tool did not build (hsph_scene_create_world() built it). That is, for now: an
// emitter's layer of lattice sites (hsph_emitter_get_stats), a suction tool's pose
// (hsph_suction_get_stats) and a plugin's instance name, version and ABI (hsph_world_plugin_info).
// The names, positions, rates and regions given in the scene are kept in the world but no public
// function returns them, so they are not printed; the printout says so rather than guess.
static void print_sources(hsph_world *world)
{
	size_t emitters = 0;
	while (hsph_world_emitter_at(world, emitters).index != 0)
		++emitters;
	printf("emitters: %zu\n", emitters);
	for (size_t k = 0; k < emitters; ++k) {
		hsph_emitter_stats st;
		memset(&st, 0, sizeof st);
		if (hsph_emitter_get_stats(world, hsph_world_emitter_at(world, k), &st, sizeof st) != HSPH_OK)
			continue;
		printf("emitter %zu: %u lattice sites per layer, %.6g m^3 per layer\n", k + 1, (unsigned)st.layer_sites,
		       st.layer_volume);
	}
	size_t outlets = 0;
	while (hsph_world_outlet_at(world, outlets).index != 0)
		++outlets;
	printf("outlets: %zu\n", outlets);
	for (size_t k = 0; k < outlets; ++k)
		printf("outlet %zu\n", k + 1);
	size_t suctions = 0;
	while (hsph_world_suction_at(world, suctions).index != 0)
		++suctions;
	printf("suction_tools: %zu\n", suctions);
	for (size_t k = 0; k < suctions; ++k) {
		hsph_sink_stats st;
		memset(&st, 0, sizeof st);
		if (hsph_suction_get_stats(world, hsph_world_suction_at(world, k), HSPH_ALL_PHASES, &st, sizeof st) != HSPH_OK)
			continue;
		printf("suction %zu: at %g %g %g m, moving at %g %g %g m/s\n", k + 1, (double)st.position[0],
		       (double)st.position[1], (double)st.position[2], (double)st.velocity[0], (double)st.velocity[1],
		       (double)st.velocity[2]);
	}
	// Rigid tools (host.h) are added by a host, never by a scene, and the API has no way to list them.
	printf("tools: none (a scene cannot add rigid tools)\n");
	uint32_t plugins = hsph_world_plugin_count(world);
	printf("plugins: %u\n", (unsigned)plugins);
	for (uint32_t k = 0; k < plugins; ++k) {
		const char *name = NULL, *version = NULL;
		uint32_t abi = 0;
		if (hsph_world_plugin_info(world, k, &name, &version, &abi) != HSPH_OK)
			continue;
		printf("plugin %s: version %s, ABI %u.%u\n", name != NULL ? name : "?", version != NULL ? version : "?",
		       (unsigned)(abi >> 16), (unsigned)(abi & 0xffffu));
	}
	if (emitters + outlets + suctions > 0)
		printf("note: the names, positions, rates and regions of emitters and outlets (and the names and radii "
		       "of suction tools) are in the scene file; the library does not return them yet\n");
}

// --estimate: a few trial steps of the scene's own stepping (its dt, or adaptive), after two untimed
// ones, then the run's
// steps and wall time at that rate. The trial is the run's start: where the flow speeds up (dfsph's
// step follows it), emitters add particles or tissue starts to move, later steps differ; the
// printout says so. The world is the one info described, so it is built once.
static void print_estimate(hsph_world *world, const hsph_run_settings *run, int threads, unsigned trial_steps)
{
	const double trial_wall_limit_s = 5.0; // a slow scene's trial stops here, whatever trial_steps says
	// Two untimed steps first: the first steps grow the buffers, start the threads and factor the
	// tissue's preconditioner, which a long run pays once.
	const double run_start = hsph_world_time(world);
	for (int k = 0; k < 2; ++k)
		if (hsph_world_step(world, run->dt > 0.0 ? run->dt : HSPH_DT_AUTO) != HSPH_OK) {
			printf("estimate: the first steps failed: %s\n", hsph_world_last_error(world));
			return;
		}
	double wall = 0.0, start_time = hsph_world_time(world);
	unsigned steps = 0;
	while (steps < trial_steps && wall < trial_wall_limit_s) {
		double t0 = hsph_cli_now();
		hsph_result r = hsph_world_step(world, run->dt > 0.0 ? run->dt : HSPH_DT_AUTO);
		wall += hsph_cli_now() - t0;
		if (r != HSPH_OK) {
			printf("estimate: the trial step %u failed (%s): %s\n", steps + 1, hsph_result_string(r),
			       hsph_world_last_error(world));
			return;
		}
		++steps;
	}
	double simulated = hsph_world_time(world) - start_time;
	if (steps == 0 || !(simulated > 0.0) || !(wall > 0.0)) {
		printf("estimate: none (no trial step)\n");
		return;
	}
	double dt = simulated / steps, step_s = wall / steps, left = run->end_time - run_start;
	double run_steps = left > 0.0 ? ceil(left / dt - 1e-6) : 0.0; // a whole number of steps, not one more for rounding
	char on[48];
	if (threads > 0)
		snprintf(on, sizeof on, "%d thread%s", threads, threads == 1 ? "" : "s");
	else
		snprintf(on, sizeof on, "the default threads");
	printf("estimate: %u trial steps on %s: dt %.6g s, %.4g ms per step, real-time factor %.4g\n", steps, on, dt,
	       step_s * 1e3, dt / step_s);
	printf("estimate: to end_time %.6g s: about %.0f steps and %.3g s of wall time (the trial's rate: the step "
	       "follows the flow, and emitters or moving tissue change its cost later in the run)\n",
	       run->end_time, run_steps, run_steps * step_s);
}

int hsph_cli_info(int argc, char **argv)
{
	hsph_cli_args a = { argc, argv, 1, "info" };
	const char *name, *value, *scene_path = NULL;
	int estimate = 0;
	uint64_t threads = 0, trial_steps = 20;
	char name_buf[64];
	while (hsph_cli_next(&a, &name, &value, name_buf, sizeof name_buf)) {
		if (name == NULL) {
			if (scene_path != NULL) {
				hsph_cli_error("info: more than one scene ('%s' and '%s')", scene_path, value);
				return HSPH_EXIT_USAGE;
			}
			scene_path = value;
		} else if (strcmp(name, "--estimate") == 0) {
			estimate = 1;
		} else if (strcmp(name, "--threads") == 0 || strcmp(name, "--trial-steps") == 0) {
			const char *text = hsph_cli_value(&a, name, value);
			int is_threads = strcmp(name, "--threads") == 0;
			if (text == NULL || hsph_cli_parse_u64(text, name, is_threads ? 0 : 1, is_threads ? 1024 : 100000,
			                                       is_threads ? &threads : &trial_steps) != 0)
				return HSPH_EXIT_USAGE;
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
	for (size_t k = 0; k < hsph_scene_block_count(scene); ++k) {
		hsph_block_def block;
		const char *block_name = NULL;
		if (hsph_scene_get_block(scene, k, &block, sizeof block, &block_name) != HSPH_OK)
			continue;
		printf("block %s: %g %g %g to %g %g %g m, phase %u\n", block_name != NULL ? block_name : "?",
		       (double)block.min[0], (double)block.min[1], (double)block.min[2], (double)block.max[0],
		       (double)block.max[1], (double)block.max[2], (unsigned)block.phase);
	}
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
	print_sources(world);
	if (def != NULL) {
		printf("domain: %g %g %g to %g %g %g m", (double)def->domain_min[0], (double)def->domain_min[1],
		       (double)def->domain_min[2], (double)def->domain_max[0], (double)def->domain_max[1],
		       (double)def->domain_max[2]);
		if (def->periodic_axes != 0) // (walls on every face otherwise, and the line as it always was)
			printf(", periodic along%s%s%s", def->periodic_axes & HSPH_PERIODIC_X ? " x" : "",
			       def->periodic_axes & HSPH_PERIODIC_Y ? " y" : "", def->periodic_axes & HSPH_PERIODIC_Z ? " z" : "");
		printf("\n");
	}
	if (estimate) {
		if (threads > 0 && hsph_world_set_num_threads(world, (int)threads) != HSPH_OK) {
			hsph_cli_error("info: --threads %u: %s", (unsigned)threads, hsph_world_last_error(world));
			hsph_world_destroy(world);
			hsph_scene_destroy(scene);
			return HSPH_EXIT_USAGE;
		}
		print_estimate(world, &run, (int)threads, (unsigned)trial_steps);
	}
	hsph_world_destroy(world);
	hsph_scene_destroy(scene);
	if (fflush(stdout) != 0) {
		hsph_cli_error("info: writing to stdout failed");
		return HSPH_EXIT_RUNTIME;
	}
	return HSPH_EXIT_OK;
}
