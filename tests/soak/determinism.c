// Bitwise determinism across OpenMP thread counts (issue 9), run by `make check-determinism`.
//
// tests/test_world.c compares 1, 2 and 3 threads on a small dam break (fluid only). This runs
// scenes/vessel_flow.ini — fluid with surface tension, a coupled FEM vessel, a pulsatile emitter and
// an outlet — plus a rigid sphere tool pushed in and out of the flow, with num_threads = 1, 2, 3, 4
// (hsph_world_set_num_threads), and compares bitwise: the particle state sorted by id (position,
// velocity, density, pressure), the mesh node positions and velocities, the tool feedback, the
// volume bookkeeping and the simulated time (every step is adaptive, so dt must agree too).
//
// A host: only the public headers.
//
//   determinism [--steps N] [--scene PATH] [--max-threads N]
#define _POSIX_C_SOURCE 200809L

#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hemosph/hemosph.h"
#include "hemosph/host.h"
#include "hemosph/mesh.h"
#include "hemosph/scene.h"
#include "hemosph/sources.h"

typedef struct result {
	size_t particles, nodes;
	uint32_t *ids;            // sorted
	float *state;             // 8 per particle, in id order
	float *mesh;              // 6 per node: position, velocity; meshes in order
	hsph_tool_feedback feedback;
	hsph_volume_stats volume;
	double time;
	uint64_t steps;
	uint64_t contact_steps;   // steps with a nonzero tool force
	double wall;              // s
} result;

static const uint32_t *sort_ids;

static int by_id(const void *a, const void *b)
{
	uint32_t x = sort_ids[*(const size_t *)a], y = sort_ids[*(const size_t *)b];
	return (x > y) - (x < y);
}

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int run(const char *path, int threads, int steps, result *out)
{
	char error[1024] = "";
	hsph_scene *scene = NULL;
	hsph_world *world = NULL;
	memset(out, 0, sizeof *out);
	if (hsph_scene_load(path, &scene, error, sizeof error) != HSPH_OK ||
	    hsph_scene_create_world(scene, &world, error, sizeof error) != HSPH_OK) {
		fprintf(stderr, "determinism: %s\n", error);
		hsph_scene_destroy(scene);
		return -1;
	}
	hsph_scene_destroy(scene);
	int status = 0;
	if (hsph_world_set_num_threads(world, threads) != HSPH_OK)
		status = -1;
	// The tool of tests/tsan/tsan_host_tasks.c: a 0.4 mm sphere in the gap between the square block of
	// fluid and the round lumen, pushed 0.6 mm into the flow and back at 100 Hz.
	hsph_tool_def def;
	hsph_tool_def_init(&def, sizeof def);
	def.shape = HSPH_TOOL_SPHERE;
	def.radius = 0.0004f;
	def.position[0] = 0.012f, def.position[1] = 0.005f, def.position[2] = 0.0076f;
	uint32_t tool = 0;
	if (status == 0 && hsph_world_add_tool(world, &def, &tool) != HSPH_OK)
		status = -1;
	double t0 = now_s();
	for (int s = 0; s < steps && status == 0; ++s) {
		double t = hsph_world_time(world);
		const double a = 0.0006, w = 2.0 * 3.141592653589793 * 100.0; // m, rad/s
		float pos[3] = { 0.012f, 0.005f, 0.0076f - (float)(a * sin(w * t)) };
		float vel[3] = { 0.0f, 0.0f, -(float)(a * w * cos(w * t)) };
		if (hsph_tool_set_pose(world, tool, pos, NULL, vel, NULL) != HSPH_OK ||
		    hsph_world_step(world, HSPH_DT_AUTO) != HSPH_OK)
			status = -1;
		hsph_tool_feedback f;
		if (status == 0 && hsph_tool_get_feedback(world, tool, &f, sizeof f) == HSPH_OK &&
		    (f.force[0] != 0.0 || f.force[1] != 0.0 || f.force[2] != 0.0))
			out->contact_steps++;
	}
	out->wall = now_s() - t0;
	if (status != 0) {
		fprintf(stderr, "determinism: %d threads: %s\n", threads, hsph_world_last_error(world));
		hsph_world_destroy(world);
		return -1;
	}

	hsph_particle_view v;
	hsph_world_get_particles(world, &v, sizeof v);
	size_t n = v.count, cap = n ? n : 1;
	size_t *order = malloc(cap * sizeof *order);
	out->ids = malloc(cap * sizeof *out->ids);
	out->state = malloc(cap * 8 * sizeof *out->state);
	size_t nodes = 0;
	for (size_t k = 0; k < hsph_world_mesh_count(world); ++k) {
		hsph_mesh_view m;
		if (hsph_mesh_get_view(world, hsph_world_mesh_at(world, k), &m, sizeof m) == HSPH_OK)
			nodes += m.node_count;
	}
	out->mesh = malloc((nodes ? nodes : 1) * 6 * sizeof *out->mesh);
	if (order == NULL || out->ids == NULL || out->state == NULL || out->mesh == NULL) {
		free(order);
		hsph_world_destroy(world);
		return -1;
	}
	for (size_t i = 0; i < n; ++i)
		order[i] = i;
	sort_ids = v.id;
	qsort(order, n, sizeof *order, by_id);
	const float *arrays[8] = { v.x, v.y, v.z, v.vx, v.vy, v.vz, v.density, v.pressure };
	for (size_t i = 0; i < n; ++i) {
		out->ids[i] = v.id[order[i]];
		for (int c = 0; c < 8; ++c)
			out->state[8 * i + (size_t)c] = arrays[c][order[i]];
	}
	free(order);
	out->particles = n;
	out->nodes = nodes;
	nodes = 0;
	for (size_t k = 0; k < hsph_world_mesh_count(world); ++k) {
		hsph_mesh_view m;
		if (hsph_mesh_get_view(world, hsph_world_mesh_at(world, k), &m, sizeof m) != HSPH_OK)
			continue;
		for (size_t j = 0; j < m.node_count; ++j) {
			memcpy(out->mesh + 6 * (nodes + j), m.positions + 3 * j, 3 * sizeof *m.positions);
			memcpy(out->mesh + 6 * (nodes + j) + 3, m.velocities + 3 * j, 3 * sizeof *m.velocities);
		}
		nodes += m.node_count;
	}
	hsph_tool_get_feedback(world, tool, &out->feedback, sizeof out->feedback);
	hsph_world_get_volume_stats(world, HSPH_ALL_PHASES, &out->volume, sizeof out->volume);
	out->time = hsph_world_time(world);
	out->steps = (uint64_t)steps;
	hsph_world_destroy(world);
	return 0;
}

static void result_free(result *r)
{
	free(r->ids);
	free(r->state);
	free(r->mesh);
}

// First difference between two runs, or NULL.
static const char *differs(const result *a, const result *b)
{
	if (memcmp(&a->time, &b->time, sizeof a->time) != 0)
		return "simulated time (the adaptive steps)";
	if (a->contact_steps != b->contact_steps)
		return "steps with tool contact";
	if (a->particles != b->particles || a->nodes != b->nodes)
		return "particle or node count";
	if (memcmp(&a->volume, &b->volume, sizeof a->volume) != 0)
		return "volume bookkeeping";
	if (memcmp(a->ids, b->ids, a->particles * sizeof *a->ids) != 0)
		return "particle ids";
	if (memcmp(a->state, b->state, a->particles * 8 * sizeof *a->state) != 0)
		return "particle state";
	if (memcmp(a->mesh, b->mesh, a->nodes * 6 * sizeof *a->mesh) != 0)
		return "mesh nodes";
	if (memcmp(a->feedback.force, b->feedback.force, sizeof a->feedback.force) != 0 ||
	    memcmp(a->feedback.torque, b->feedback.torque, sizeof a->feedback.torque) != 0)
		return "tool feedback";
	return NULL;
}

int main(int argc, char **argv)
{
	const char *scene = "scenes/vessel_flow.ini";
	int steps = 300, max_threads = 4;
	for (int i = 1; i + 1 < argc; i += 2) {
		if (strcmp(argv[i], "--steps") == 0)
			steps = atoi(argv[i + 1]);
		else if (strcmp(argv[i], "--scene") == 0)
			scene = argv[i + 1];
		else if (strcmp(argv[i], "--max-threads") == 0)
			max_threads = atoi(argv[i + 1]);
		else
			steps = -1;
	}
	if (steps < 1 || max_threads < 2 || max_threads > 64 || argc % 2 == 0) {
		fprintf(stderr, "usage: determinism [--steps N] [--scene PATH] [--max-threads N (2..64)]\n");
		return 2;
	}
	double t0 = now_s();
	result base, other;
	if (run(scene, 1, steps, &base) != 0)
		return 1;
	printf("determinism: %s, %d steps to t = %.6f s: %zu particles (%" PRIu64 " emitted, %" PRIu64
	       " removed), %zu mesh nodes, the tool in contact in %" PRIu64 " steps\n",
	       scene, steps, base.time, base.particles, base.volume.emitted_particles, base.volume.outlet_particles,
	       base.nodes, base.contact_steps);
	printf("  1 thread : %.2f s\n", base.wall);
	int ok = 1;
	for (int t = 2; t <= max_threads && ok; ++t) {
		if (run(scene, t, steps, &other) != 0) {
			ok = 0;
		} else {
			const char *d = differs(&base, &other);
			printf("  %d threads: %.2f s, %s\n", t, other.wall, d ? "DIFFERS" : "bitwise identical");
			if (d != NULL) {
				fprintf(stderr, "determinism: %s differs between 1 and %d threads\n", d, t);
				ok = 0;
			}
		}
		result_free(&other);
	}
	result_free(&base);
	printf("determinism: %s (%.1f s)\n", ok ? "passed" : "FAILED", now_s() - t0);
	return ok ? 0 : 1;
}
