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
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "vessel_probe.h"

typedef struct result {
	snapshot state;
	uint64_t contact_steps;   // steps with a nonzero tool force
	double wall;              // s
} result;

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int run(const char *path, int threads, int steps, result *out)
{
	memset(out, 0, sizeof *out);
	hsph_world *world = probe_load_world(path, "determinism");
	if (world == NULL)
		return -1;
	hsph_tool_id tool = { 0, 0 };
	int status = hsph_world_set_num_threads(world, threads) == HSPH_OK && probe_add(world, &tool) == HSPH_OK ? 0 : -1;
	double t0 = now_s();
	for (int s = 0; s < steps && status == 0; ++s) {
		if (probe_move(world, tool) != HSPH_OK || hsph_world_step(world, HSPH_DT_AUTO) != HSPH_OK)
			status = -1;
		hsph_tool_feedback f;
		if (status == 0 && hsph_tool_get_feedback(world, tool, &f, sizeof f) == HSPH_OK &&
		    (f.force[0] != 0.0 || f.force[1] != 0.0 || f.force[2] != 0.0))
			out->contact_steps++;
	}
	out->wall = now_s() - t0;
	if (status != 0)
		fprintf(stderr, "determinism: %d threads: %s\n", threads, hsph_world_last_error(world));
	else if (snapshot_take(world, tool, &out->state) != 0)
		status = -1;
	hsph_world_destroy(world);
	return status;
}

// First difference between two runs, or NULL.
static const char *differs(const result *a, const result *b)
{
	if (a->contact_steps != b->contact_steps)
		return "steps with tool contact";
	return snapshot_differs(&a->state, &b->state);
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
	       scene, steps, base.state.time, base.state.particles, base.state.volume.emitted_particles,
	       base.state.volume.outlet_particles, base.state.nodes, base.contact_steps);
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
		snapshot_free(&other.state);
	}
	snapshot_free(&base.state);
	printf("determinism: %s (%.1f s)\n", ok ? "passed" : "FAILED", now_s() - t0);
	return ok ? 0 : 1;
}
