// A surgical trainer's use of hemosph, in C: the host owns the frame loop (60 Hz), a haptics thread
// (1 kHz) and its own tissue model; the library owns the blood.
//
// - A pool of blood rests on the host's tissue: a triangle sheet that the host deforms with its own
//   (here: a spring per vertex) model, coupled to the fluid through hsph_world_add_host_surface(). Each
//   frame the host reads the fluid's force on every vertex and moves the sheet.
// - A spherical instrument tip sweeps through the pool along a path the host sets each frame.
// - A haptics thread reads the force on the tip at 1 kHz with hsph_tool_get_feedback(), which never
//   blocks the step and never returns a torn value; it is the only call made from that thread.
// `make check` builds and runs it; it prints a summary and exits 0. `trainer_host [FRAMES]`.
#define _POSIX_C_SOURCE 200809L // clock_nanosleep, clock_gettime

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <hemosph/hemosph.h>
#include <hemosph/host.h>

#define FRAMES 24                 // 0.4 s of 60 Hz frames, unless the command line asks for fewer or more
#define SHEET_N 9                 // vertices per side of the tissue sheet
#define PI 3.14159265358979323846

typedef struct haptics {
	const hsph_world *world;
	hsph_tool_id tool;
	pthread_mutex_t lock;         // guards `running` only: the feedback read itself needs no lock
	int running;
	long reads, contacts;         // reads, and reads with a nonzero force
	double max_force;             // N
} haptics;

static int still_running(haptics *h)
{
	pthread_mutex_lock(&h->lock);
	int r = h->running;
	pthread_mutex_unlock(&h->lock);
	return r;
}

static void *haptics_thread(void *arg)
{
	haptics *h = arg;
	// Absolute deadlines 1 ms apart: a late wake-up is made up by the next ones, so the mean rate
	// stays 1 kHz however the scheduler treats this thread.
	struct timespec next;
	clock_gettime(CLOCK_MONOTONIC, &next);
	while (still_running(h)) {
		hsph_tool_feedback f;
		if (hsph_tool_get_feedback(h->world, h->tool, &f, sizeof f) == HSPH_OK) {
			double n = sqrt(f.force[0] * f.force[0] + f.force[1] * f.force[1] + f.force[2] * f.force[2]);
			h->max_force = n > h->max_force ? n : h->max_force; // a real trainer drives its device here
			h->reads++;
			h->contacts += n > 0.0;
		}
		next.tv_nsec += 1000000;
		if (next.tv_nsec >= 1000000000L) {
			next.tv_nsec -= 1000000000L;
			next.tv_sec++;
		}
		clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
	}
	return NULL;
}

static double seconds_now(void)
{
	struct timespec t;
	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int check(hsph_world *world, hsph_result r, const char *what)
{
	if (r != HSPH_OK)
		fprintf(stderr, "trainer: %s: %s: %s\n", what, hsph_result_string(r), hsph_world_last_error(world));
	return r == HSPH_OK;
}

int main(int argc, char **argv)
{
	int frame_count = argc > 1 ? atoi(argv[1]) : FRAMES;
	if (frame_count < 1)
		frame_count = FRAMES;
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.004f;                      // 4 mm: about a thousand particles, a quick example
	def.num_threads = 1;                       // leave the other cores to the haptics and render threads
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = 0.08f;
	hsph_world *world = NULL;
	char error[256];
	if (hsph_world_create(&def, &world, error, sizeof error) != HSPH_OK) {
		fprintf(stderr, "trainer: %s\n", error);
		return 1;
	}
	hsph_block_def block;
	hsph_block_def_init(&block, sizeof block);
	block.min[0] = 0.015f, block.min[1] = 0.012f, block.min[2] = 0.015f; // m, above the sheet
	block.max[0] = 0.065f, block.max[1] = 0.032f, block.max[2] = 0.065f;
	size_t particles = 0;
	if (!check(world, hsph_world_add_block(world, &block, &particles), "add_block"))
		return 1;

	// The host's tissue: a flat sheet at y = 8 mm, two triangles per cell, at rest positions `rest`.
	float rest[SHEET_N * SHEET_N * 3], now[SHEET_N * SHEET_N * 3], vel[SHEET_N * SHEET_N * 3];
	uint32_t tris[(SHEET_N - 1) * (SHEET_N - 1) * 6];
	size_t nt = 0;
	for (int j = 0; j < SHEET_N; ++j)
		for (int i = 0; i < SHEET_N; ++i) {
			float *v = &rest[3 * (j * SHEET_N + i)];
			v[0] = 0.005f + 0.07f * (float)i / (SHEET_N - 1);
			v[1] = 0.008f;
			v[2] = 0.005f + 0.07f * (float)j / (SHEET_N - 1);
			if (i + 1 < SHEET_N && j + 1 < SHEET_N) {
				uint32_t a = (uint32_t)(j * SHEET_N + i), b = a + 1, c = a + SHEET_N, d = c + 1;
				uint32_t t[6] = { a, c, b, b, c, d };
				memcpy(&tris[3 * nt], t, sizeof t);
				nt += 2;
			}
		}
	memcpy(now, rest, sizeof now);
	memset(vel, 0, sizeof vel);
	hsph_host_surface_id sheet = { 0, 0 };
	if (!check(world, hsph_world_add_host_surface(world, SHEET_N * SHEET_N, rest, nt, tris, &sheet), "add_host_surface"))
		return 1;

	hsph_tool_def tip;
	hsph_tool_def_init(&tip, sizeof tip);
	tip.shape = HSPH_TOOL_SPHERE;
	tip.radius = 0.006f;
	tip.position[0] = 0.04f, tip.position[1] = 0.05f, tip.position[2] = 0.04f; // above the pool
	hsph_tool_id tool = { 0, 0 };
	if (!check(world, hsph_world_add_tool(world, &tip, &tool), "add_tool"))
		return 1;

	// Tools exist before the reader starts: from here on, only the feedback is read from that thread.
	haptics h;
	memset(&h, 0, sizeof h);
	h.world = world;
	h.tool = tool;
	h.running = 1;
	pthread_mutex_init(&h.lock, NULL);
	pthread_t reader;
	if (pthread_create(&reader, NULL, haptics_thread, &h) != 0) {
		fprintf(stderr, "trainer: cannot start the haptics thread\n");
		return 1;
	}

	const double frame = 1.0 / 60.0;
	// The host's "tissue model": each vertex (5 g) on a damped spring to its rest position, firm
	// tissue (0.1 N dents it by 1 mm), stepped by implicit Euler at the frame rate, which is stable
	// for any stiffness.
	const float spring = 2e4f;                // 1/s^2 (stiffness / mass)
	const float damping = 300.0f;             // 1/s
	const float vertex_mass = 5e-3f;          // kg
	double started = seconds_now(), sheet_force_max = 0.0;
	uint32_t steps = 0;
	int ok = 1, frames = 0;
	for (int f = 0; f < frame_count && ok; ++f, ++frames) {
		// The instrument's path: down into the pool (top at 32 mm) during the first 10 frames, then
		// sweeping 2 cm to either side, a cycle every 0.5 s (0.25 m/s at most). Pose at the frame's end.
		double t = (f + 1) * frame, depth = t < 10 * frame ? t / (10 * frame) : 1.0;
		double sweep = t < 10 * frame ? 0.0 : t - 10 * frame;
		float pos[3] = { (float)(0.04 + 0.02 * sin(2.0 * PI * sweep / 0.5)), (float)(0.05 - 0.024 * depth), 0.04f };
		float v[3] = { t < 10 * frame ? 0.0f : (float)(0.02 * 2.0 * PI / 0.5 * cos(2.0 * PI * sweep / 0.5)),
		               t < 10 * frame ? (float)(-0.024 / (10 * frame)) : 0.0f, 0.0f };
		ok = check(world, hsph_tool_set_pose(world, tool, pos, NULL, v, NULL), "tool_set_pose");

		uint32_t taken = 0;
		ok = ok && check(world, hsph_world_advance(world, frame, 100000, &taken), "advance");
		steps += taken;

		// The host's own tissue step: each vertex is pulled back to rest and pushed by the fluid.
		const float *force = NULL;
		size_t count = 0;
		ok = ok && check(world, hsph_host_surface_forces(world, sheet, &force, &count), "host_surface_forces");
		double total[3] = { 0, 0, 0 };
		for (size_t k = 0; ok && k < 3 * count; ++k) {
			const float dt = (float)frame;
			vel[k] = (vel[k] + dt * (force[k] / vertex_mass - spring * (now[k] - rest[k]))) /
			         (1.0f + dt * damping + dt * dt * spring);
			now[k] += dt * vel[k];
			total[k % 3] += force[k];
		}
		double n = sqrt(total[0] * total[0] + total[1] * total[1] + total[2] * total[2]);
		sheet_force_max = n > sheet_force_max ? n : sheet_force_max;
		ok = ok && check(world, hsph_host_surface_update(world, sheet, now, vel), "host_surface_update");

		hsph_particle_view view; // what a renderer would draw this frame
		ok = ok && check(world, hsph_world_get_particles(world, &view, sizeof view), "get_particles");
	}
	double wall = seconds_now() - started;

	pthread_mutex_lock(&h.lock);
	h.running = 0;
	pthread_mutex_unlock(&h.lock);
	pthread_join(reader, NULL);
	pthread_mutex_destroy(&h.lock);

	hsph_tool_feedback last;
	hsph_tool_get_feedback(world, tool, &last, sizeof last);
	hsph_world_info info;
	hsph_world_get_info(world, &info, sizeof info);
	printf("trainer (C): %d frames of 1/60 s, %u steps, %zu particles, %.2f s of wall time\n", frames, steps,
	       particles, wall);
	printf("trainer (C): haptics read %ld times (%.0f Hz), %ld with contact; peak tool force %.3g N, the last read "
	       "from step %llu; peak net force on the host's tissue %.3g N (the blood weighs %.3g N)\n",
	       h.reads, (double)h.reads / wall, h.contacts, h.max_force, (unsigned long long)last.step, sheet_force_max,
	       9.81 * (double)info.particle_mass * (double)particles);
	hsph_world_destroy(world);
	return ok ? 0 : 1;
}
