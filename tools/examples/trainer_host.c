// A surgical trainer's use of hemosph, in C: the host owns the frame loop, a render thread (60 Hz), a
// haptics thread (1 kHz) and its own tissue model; the library owns the blood, and steps it beside the
// host's frame (hsph_world_advance_begin / hsph_world_step_end: the asynchronous step).
//
// - The stepping thread (main) hands each 1/60 s of simulated time to the world's own driver thread
//   with hsph_world_advance_begin(), and meanwhile runs the host's tissue model: a triangle sheet under
//   the pool, coupled to the fluid through hsph_world_add_host_surface(), each vertex on a damped
//   spring (the host's "FEM"). It steps the sheet under the forces the fluid exerted in the frame
//   before, and hands the new positions to the world after hsph_world_step_end(), before the next
//   frame: during the step no other call on the world is allowed, so the coupling lags one frame.
// - A render thread "draws" the latest completed state at 60 Hz: hsph_world_acquire_frame() gives a
//   copy of the particles that the step never writes while it is held (here: the bounds, centroid and
//   fastest particle of the blood), hsph_world_release_frame() gives it back.
// - A haptics thread reads the force on a spherical instrument tip at 1 kHz with
//   hsph_tool_get_feedback() (lock-free, never torn) and moves the instrument: it reads the "device"
//   (a scripted hand that dips into the pool and sweeps sideways, along simulated time so that the
//   run is the same however fast the machine is) and queues the pose. The world takes the pose in a
//   pre-step callback, which runs on the driver thread before every sub-step (hsph_tool_set_pose() is
//   callback-safe there, and refused from other threads during the step).
//
// It prints the frame times (p50 / p99 / max) of the three loops and the real-time factor (simulated
// s / wall s): paced, as a trainer runs (a frame never ahead of the wall clock), and of the steps
// alone. `make check` builds and runs it (and the TSan build, tests/soak/soak.mk); it exits 0.
//   trainer_host [FRAMES [--fast|--paced [THREADS]]]   default 24 frames (0.4 s), paced, 1 thread;
//                                                      --fast: no pacing; THREADS: the world's num_threads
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
#define FRAME_S (1.0 / 60.0)

// ---------------------------------------------------------------------------------------------------
// Timing samples (ms) and their percentiles.

typedef struct samples {
	double *v;
	size_t n, cap;
} samples;

static void sample_add(samples *s, double ms)
{
	if (s->n == s->cap) {
		size_t cap = s->cap ? 2 * s->cap : 1024;
		double *v = realloc(s->v, cap * sizeof *v);
		if (v == NULL)
			return; // drop the sample
		s->v = v, s->cap = cap;
	}
	s->v[s->n++] = ms;
}

static int compare_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

// "p50/p99/max" of the samples, nearest rank.
static const char *percentiles(samples *s, char *buf, size_t size)
{
	if (s->n == 0) {
		snprintf(buf, size, "-");
		return buf;
	}
	qsort(s->v, s->n, sizeof *s->v, compare_double);
	size_t p50 = (s->n - 1) / 2, p99 = (size_t)ceil(0.99 * (double)s->n) - 1;
	snprintf(buf, size, "%.2f/%.2f/%.2f", s->v[p50], s->v[p99], s->v[s->n - 1]);
	return buf;
}

static double seconds_now(void)
{
	struct timespec t;
	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void add_ns(struct timespec *t, long ns)
{
	t->tv_nsec += ns;
	while (t->tv_nsec >= 1000000000L) {
		t->tv_nsec -= 1000000000L;
		t->tv_sec++;
	}
}

// ---------------------------------------------------------------------------------------------------
// What the threads share. `lock` guards `running` and the queued pose; the world's calls from the
// render and haptics threads (acquire/release_frame, get_feedback) need no lock.

typedef struct trainer {
	const hsph_world *world;
	hsph_tool_id tool;
	pthread_mutex_t lock;
	int running;
	double pose_time;             // s, simulated: when the queued pose was read off the device
	float pose[3], velocity[3];   // the instrument, queued by the haptics thread
	long poses_queued, poses_taken;
	// haptics thread
	long reads, contacts;
	double max_force;             // N
	samples haptics_period;       // ms between reads
	// render thread
	long frames_drawn, frames_new;
	samples render_period, draw_time;
	double last_centroid_y;       // m
	double last_height, max_speed; // m, m/s
} trainer;

static int still_running(trainer *t)
{
	pthread_mutex_lock(&t->lock);
	int r = t->running;
	pthread_mutex_unlock(&t->lock);
	return r;
}

// The scripted hand at simulated time t: down into the pool (top at 32 mm) over the first 10 frames,
// then sweeping 2 cm to either side, a cycle every 0.5 s (0.25 m/s at most).
static void hand(double t, float pos[3], float vel[3])
{
	double dip = 10 * FRAME_S, depth = t < dip ? t / dip : 1.0, sweep = t < dip ? 0.0 : t - dip;
	pos[0] = (float)(0.04 + 0.02 * sin(2.0 * PI * sweep / 0.5));
	pos[1] = (float)(0.05 - 0.024 * depth);
	pos[2] = 0.04f;
	vel[0] = t < dip ? 0.0f : (float)(0.02 * 2.0 * PI / 0.5 * cos(2.0 * PI * sweep / 0.5));
	vel[1] = t < dip ? (float)(-0.024 / dip) : 0.0f;
	vel[2] = 0.0f;
}

static void *haptics_thread(void *arg)
{
	trainer *t = arg;
	// Absolute deadlines 1 ms apart: a late wake-up is made up by the next ones, so the mean rate
	// stays 1 kHz however the scheduler treats this thread.
	struct timespec next;
	clock_gettime(CLOCK_MONOTONIC, &next);
	double last = seconds_now();
	while (still_running(t)) {
		hsph_tool_feedback f;
		if (hsph_tool_get_feedback(t->world, t->tool, &f, sizeof f) == HSPH_OK) {
			double n = sqrt(f.force[0] * f.force[0] + f.force[1] * f.force[1] + f.force[2] * f.force[2]);
			t->max_force = n > t->max_force ? n : t->max_force; // a real trainer drives its device here
			t->reads++;
			t->contacts += n > 0.0;
			// The device's pose, queued for the next sub-step (the feedback's time: the end of the
			// last step, which is where the next one starts).
			float pos[3], vel[3];
			hand(f.time, pos, vel);
			pthread_mutex_lock(&t->lock);
			t->pose_time = f.time;
			memcpy(t->pose, pos, sizeof pos);
			memcpy(t->velocity, vel, sizeof vel);
			t->poses_queued++;
			pthread_mutex_unlock(&t->lock);
		}
		double now = seconds_now();
		sample_add(&t->haptics_period, 1e3 * (now - last));
		last = now;
		add_ns(&next, 1000000);
		clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
	}
	return NULL;
}

static void *render_thread(void *arg)
{
	trainer *t = arg;
	struct timespec next;
	clock_gettime(CLOCK_MONOTONIC, &next);
	double last = seconds_now();
	uint64_t last_step = UINT64_MAX;
	while (still_running(t)) {
		double start = seconds_now();
		hsph_particle_frame f;
		if (hsph_world_acquire_frame(t->world, &f, sizeof f) == HSPH_OK) {
			// "Drawing": one pass over the copy, as a renderer filling its vertex buffer would.
			float lo[3] = { INFINITY, INFINITY, INFINITY }, hi[3] = { -INFINITY, -INFINITY, -INFINITY };
			double c[3] = { 0, 0, 0 }, v2max = 0.0;
			for (size_t i = 0; i < f.count; ++i) {
				const float p[3] = { f.x[i], f.y[i], f.z[i] };
				for (int a = 0; a < 3; ++a) {
					lo[a] = p[a] < lo[a] ? p[a] : lo[a];
					hi[a] = p[a] > hi[a] ? p[a] : hi[a];
					c[a] += p[a];
				}
				double v2 = (double)f.vx[i] * f.vx[i] + (double)f.vy[i] * f.vy[i] + (double)f.vz[i] * f.vz[i];
				v2max = v2 > v2max ? v2 : v2max;
			}
			t->last_centroid_y = f.count ? c[1] / (double)f.count : 0.0;
			t->last_height = hi[1] - lo[1];
			t->max_speed = sqrt(v2max) > t->max_speed ? sqrt(v2max) : t->max_speed;
			t->frames_drawn++;
			t->frames_new += f.step != last_step;
			last_step = f.step;
			hsph_world_release_frame(t->world, &f);
		}
		double now = seconds_now();
		sample_add(&t->draw_time, 1e3 * (now - start));
		if (t->frames_drawn > 1)
			sample_add(&t->render_period, 1e3 * (start - last));
		last = start;
		add_ns(&next, 1000000000L / 60);
		clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
	}
	return NULL;
}

// Before every sub-step, on the world's driver thread: the latest queued pose of the instrument,
// carried forward along its velocity to the step's start (a haptics thread that lost its core for a
// while, or a sample a few sub-steps old, would otherwise make the tool jump when it catches up),
// at most 50 ms ahead.
static void take_pose(hsph_world *world, hsph_step_phase phase, double time, double dt, void *user)
{
	(void)phase, (void)dt;
	trainer *t = user;
	float pos[3], vel[3];
	pthread_mutex_lock(&t->lock);
	double ahead = time - t->pose_time;
	memcpy(pos, t->pose, sizeof pos);
	memcpy(vel, t->velocity, sizeof vel);
	t->poses_taken++;
	pthread_mutex_unlock(&t->lock);
	ahead = ahead < 0.0 ? 0.0 : ahead > 0.05 ? 0.05 : ahead;
	for (int a = 0; a < 3; ++a)
		pos[a] += (float)ahead * vel[a];
	hsph_tool_set_pose(world, t->tool, pos, NULL, vel, NULL);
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
	const int paced = !(argc > 2 && strcmp(argv[2], "--fast") == 0);
	const int threads = argc > 3 ? atoi(argv[3]) : 1;
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.004f;                      // 4 mm: about a thousand particles, a quick example
	def.num_threads = threads > 0 ? threads : 1; // 1: the driver thread alone, the other cores are the host's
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
	enum { NV = SHEET_N * SHEET_N };
	float rest[NV * 3], now[NV * 3], vel[NV * 3], force[NV * 3];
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
	memset(force, 0, sizeof force);
	hsph_host_surface_id sheet = { 0, 0 };
	if (!check(world, hsph_world_add_host_surface(world, NV, rest, nt, tris, &sheet), "add_host_surface"))
		return 1;

	hsph_tool_def tip;
	hsph_tool_def_init(&tip, sizeof tip);
	tip.shape = HSPH_TOOL_SPHERE;
	tip.radius = 0.006f;
	float start_velocity[3];
	hand(0.0, tip.position, start_velocity); // above the pool
	hsph_tool_id tool = { 0, 0 };
	if (!check(world, hsph_world_add_tool(world, &tip, &tool), "add_tool"))
		return 1;

	trainer tr;
	memset(&tr, 0, sizeof tr);
	tr.world = world;
	tr.tool = tool;
	tr.running = 1;
	hand(0.0, tr.pose, tr.velocity);
	pthread_mutex_init(&tr.lock, NULL);
	if (!check(world, hsph_world_add_step_callback(world, HSPH_STEP_PRE, take_pose, &tr, NULL), "add_step_callback"))
		return 1;
	// The tools and the callback exist before the threads start: from here on, the render and haptics
	// threads make only the calls that any thread may make.
	pthread_t haptics, render;
	if (pthread_create(&haptics, NULL, haptics_thread, &tr) != 0 || pthread_create(&render, NULL, render_thread, &tr) != 0) {
		fprintf(stderr, "trainer: cannot start the haptics and render threads\n");
		return 1;
	}

	// The host's "tissue model": each vertex (5 g) on a damped spring to its rest position, firm
	// tissue (0.1 N dents it by 1 mm), stepped by implicit Euler at the frame rate, which is stable
	// for any stiffness.
	const float spring = 2e4f;                // 1/s^2 (stiffness / mass)
	const float damping = 300.0f;             // 1/s
	const float vertex_mass = 5e-3f;          // kg
	samples sim_frame = { NULL, 0, 0 }, step_wall = { NULL, 0, 0 };
	double started = seconds_now(), stepping = 0.0, sheet_force_max = 0.0;
	int ok = 1, frames = 0;
	for (int f = 0; f < frame_count && ok; ++f, ++frames) {
		double t0 = seconds_now();
		ok = check(world, hsph_world_advance_begin(world, FRAME_S, 100000), "advance_begin");
		if (!ok)
			break;
		// Beside the step: the host's tissue under the fluid's forces of the frame before.
		double total[3] = { 0, 0, 0 };
		for (int k = 0; k < 3 * NV; ++k) {
			const float dt = (float)FRAME_S;
			vel[k] = (vel[k] + dt * (force[k] / vertex_mass - spring * (now[k] - rest[k]))) /
			         (1.0f + dt * damping + dt * dt * spring);
			now[k] += dt * vel[k];
			total[k % 3] += force[k];
		}
		double n = sqrt(total[0] * total[0] + total[1] * total[1] + total[2] * total[2]);
		sheet_force_max = n > sheet_force_max ? n : sheet_force_max;
		ok = check(world, hsph_world_step_end(world), "advance (asynchronous)");
		double t1 = seconds_now();
		stepping += t1 - t0;
		sample_add(&step_wall, 1e3 * (t1 - t0));

		// Between two frames the world takes every call: the fluid's forces on the sheet and its new
		// positions for the next frame.
		const float *fluid_force = NULL;
		size_t count = 0;
		ok = ok && check(world, hsph_host_surface_forces(world, sheet, &fluid_force, &count), "host_surface_forces");
		if (ok)
			memcpy(force, fluid_force, 3 * count * sizeof *force);
		ok = ok && check(world, hsph_host_surface_update(world, sheet, now, vel), "host_surface_update");
		if (paced) {
			// A trainer never runs ahead of the wall clock: wait for the frame's end.
			double ahead = started + (f + 1) * FRAME_S - seconds_now();
			if (ahead > 0.0) {
				struct timespec pause = { (time_t)ahead, (long)((ahead - floor(ahead)) * 1e9) };
				nanosleep(&pause, NULL);
			}
		}
		sample_add(&sim_frame, 1e3 * (seconds_now() - t0));
	}
	double wall = seconds_now() - started;

	pthread_mutex_lock(&tr.lock);
	tr.running = 0;
	pthread_mutex_unlock(&tr.lock);
	pthread_join(haptics, NULL);
	pthread_join(render, NULL);
	pthread_mutex_destroy(&tr.lock);

	hsph_tool_feedback last;
	hsph_tool_get_feedback(world, tool, &last, sizeof last);
	hsph_world_info info;
	hsph_world_get_info(world, &info, sizeof info);
	double simulated = hsph_world_time(world);
	char p_frame[64], p_step[64], p_render[64], p_draw[64], p_haptics[64];
	printf("trainer (C): %d frames of 1/60 s, %llu steps, %zu particles, %.2f s of wall time%s\n", frames,
	       (unsigned long long)info.steps, particles, wall, paced ? " (paced to the wall clock)" : " (unpaced)");
	printf("trainer (C): haptics read %ld times (%.0f Hz), %ld with contact, %ld poses queued and %ld taken by "
	       "sub-steps; peak tool force %.3g N, the last read from step %llu; render drew %ld frames (%ld new "
	       "states), blood centroid at y = %.1f mm, %.1f mm deep, fastest %.2f m/s; peak net force on the host's tissue %.3g N (the blood weighs %.3g N)\n",
	       tr.reads, (double)tr.reads / wall, tr.contacts, tr.poses_queued, tr.poses_taken, tr.max_force,
	       (unsigned long long)last.step, tr.frames_drawn, tr.frames_new, 1e3 * tr.last_centroid_y, 1e3 * tr.last_height,
	       tr.max_speed, sheet_force_max,
	       9.81 * (double)info.particle_mass * (double)particles);
	printf("trainer (C): frame times p50/p99/max (ms): frame %s, its step %s, render period %s (draw %s), "
	       "haptics period %s\n",
	       percentiles(&sim_frame, p_frame, sizeof p_frame), percentiles(&step_wall, p_step, sizeof p_step),
	       percentiles(&tr.render_period, p_render, sizeof p_render), percentiles(&tr.draw_time, p_draw, sizeof p_draw),
	       percentiles(&tr.haptics_period, p_haptics, sizeof p_haptics));
	printf("trainer (C): real-time factor %.2f (%.3f s simulated in %.3f s of wall time), %.2f for the steps alone\n",
	       simulated / wall, simulated, wall, stepping > 0.0 ? simulated / stepping : 0.0);
	free(sim_frame.v), free(step_wall.v), free(tr.haptics_period.v), free(tr.render_period.v), free(tr.draw_time.v);
	hsph_world_destroy(world);
	// A run of a tenth of a second or more has heard the haptics and drawn frames.
	ok = ok && frames == frame_count && tr.poses_taken > 0 && (wall < 0.1 || (tr.reads > 0 && tr.frames_drawn > 0));
	return ok ? 0 : 1;
}
