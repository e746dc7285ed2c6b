// What tests/soak/determinism.c and tests/tsan/tsan_host_tasks.c share: a world from a scene file,
// the probe tool that both push through scenes/vessel_flow.ini, and a snapshot of a world's state
// (particles sorted by id, mesh nodes, tool feedback, volume bookkeeping, time) compared bitwise.
// A host: only the public headers.
#ifndef HSPH_TESTS_VESSEL_PROBE_H
#define HSPH_TESTS_VESSEL_PROBE_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/hemosph.h"
#include "hemosph/host.h"
#include "hemosph/mesh.h"
#include "hemosph/scene.h"
#include "hemosph/sources.h"

// The world of a scene file, or NULL after printing why (prefixed with `who`).
static hsph_world *probe_load_world(const char *path, const char *who)
{
	char error[1024] = "";
	hsph_scene *scene = NULL;
	hsph_world *world = NULL;
	if (hsph_scene_load(path, &scene, error, sizeof error) != HSPH_OK ||
	    hsph_scene_create_world(scene, &world, error, sizeof error) != HSPH_OK) {
		fprintf(stderr, "%s: %s\n", who, error);
		world = NULL;
	}
	hsph_scene_destroy(scene);
	return world;
}

// The probe: a 0.4 mm sphere in the gap between the square block of fluid and the round lumen of
// scenes/vessel_flow.ini (so it starts clear of the fluid), pushed 0.6 mm into the flow and back at
// 100 Hz.
#define PROBE_X 0.012f
#define PROBE_Y 0.005f
#define PROBE_Z 0.0076f
#define PROBE_AMPLITUDE 0.0006 // m
#define PROBE_FREQUENCY 100.0  // Hz

static hsph_result probe_add(hsph_world *world, hsph_tool_id *tool)
{
	hsph_tool_def def;
	hsph_tool_def_init(&def, sizeof def);
	def.shape = HSPH_TOOL_SPHERE;
	def.radius = 0.0004f;
	def.position[0] = PROBE_X, def.position[1] = PROBE_Y, def.position[2] = PROBE_Z;
	return hsph_world_add_tool(world, &def, tool);
}

// The probe's pose and velocity at the world's current time.
static hsph_result probe_move(hsph_world *world, hsph_tool_id tool)
{
	const double t = hsph_world_time(world), w = 2.0 * 3.141592653589793 * PROBE_FREQUENCY; // rad/s
	float pos[3] = { PROBE_X, PROBE_Y, PROBE_Z - (float)(PROBE_AMPLITUDE * sin(w * t)) };
	float vel[3] = { 0.0f, 0.0f, -(float)(PROBE_AMPLITUDE * w * cos(w * t)) };
	return hsph_tool_set_pose(world, tool, pos, NULL, vel, NULL);
}

typedef struct snapshot {
	size_t particles, nodes;
	uint32_t *ids;            // sorted
	float *state;             // 8 per particle (x y z vx vy vz density pressure), in id order
	float *mesh;              // 6 per node (position, velocity), meshes in order
	hsph_tool_feedback feedback;
	hsph_volume_stats volume;
	double time;
} snapshot;

static const uint32_t *snapshot_sort_ids;

static int snapshot_by_id(const void *a, const void *b)
{
	uint32_t x = snapshot_sort_ids[*(const size_t *)a], y = snapshot_sort_ids[*(const size_t *)b];
	return (x > y) - (x < y);
}

static size_t snapshot_node_count(const hsph_world *world)
{
	size_t nodes = 0;
	for (size_t k = 0; k < hsph_world_mesh_count(world); ++k) {
		hsph_mesh_view m;
		if (hsph_mesh_get_view(world, hsph_world_mesh_at(world, k), &m, sizeof m) == HSPH_OK)
			nodes += m.node_count;
	}
	return nodes;
}

static void snapshot_free(snapshot *s)
{
	free(s->ids);
	free(s->state);
	free(s->mesh);
	memset(s, 0, sizeof *s);
}

// 0, or -1 when out of memory (s is then empty).
static int snapshot_take(const hsph_world *world, hsph_tool_id tool, snapshot *s)
{
	memset(s, 0, sizeof *s);
	hsph_particle_view v;
	hsph_world_get_particles(world, &v, sizeof v);
	const size_t n = v.count, cap = n ? n : 1, nodes = snapshot_node_count(world);
	size_t *order = malloc(cap * sizeof *order);
	s->ids = malloc(cap * sizeof *s->ids);
	s->state = malloc(cap * 8 * sizeof *s->state);
	s->mesh = malloc((nodes ? nodes : 1) * 6 * sizeof *s->mesh);
	if (order == NULL || s->ids == NULL || s->state == NULL || s->mesh == NULL) {
		free(order);
		snapshot_free(s);
		return -1;
	}
	for (size_t i = 0; i < n; ++i)
		order[i] = i;
	snapshot_sort_ids = v.id;
	qsort(order, n, sizeof *order, snapshot_by_id);
	const float *arrays[8] = { v.x, v.y, v.z, v.vx, v.vy, v.vz, v.density, v.pressure };
	for (size_t i = 0; i < n; ++i) {
		s->ids[i] = v.id[order[i]];
		for (int c = 0; c < 8; ++c)
			s->state[8 * i + (size_t)c] = arrays[c][order[i]];
	}
	free(order);
	s->particles = n;
	size_t at = 0;
	for (size_t k = 0; k < hsph_world_mesh_count(world); ++k) {
		hsph_mesh_view m;
		if (hsph_mesh_get_view(world, hsph_world_mesh_at(world, k), &m, sizeof m) != HSPH_OK)
			continue;
		for (size_t j = 0; j < m.node_count; ++j) {
			memcpy(s->mesh + 6 * (at + j), m.positions + 3 * j, 3 * sizeof *m.positions);
			memcpy(s->mesh + 6 * (at + j) + 3, m.velocities + 3 * j, 3 * sizeof *m.velocities);
		}
		at += m.node_count;
	}
	s->nodes = at;
	hsph_tool_get_feedback(world, tool, &s->feedback, sizeof s->feedback);
	hsph_world_get_volume_stats(world, HSPH_ALL_PHASES, &s->volume, sizeof s->volume);
	s->time = hsph_world_time(world);
	return 0;
}

// The first difference between two snapshots, or NULL.
static const char *snapshot_differs(const snapshot *a, const snapshot *b)
{
	if (memcmp(&a->time, &b->time, sizeof a->time) != 0)
		return "simulated time (the adaptive steps)";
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

#endif
