// The asynchronous step (src/world/async.c; include/hemosph/hemosph.h, "Asynchronous steps"): it gives
// bitwise the particles of the synchronous step (1 and 2 threads, fixed and adaptive steps, advance),
// a reader thread never sees a torn frame, and misuse during it is reported by name and leaves the
// world usable. The refusal of every public function during an asynchronous step is in
// tests/test_guards.c (its table of every function).
#define _POSIX_C_SOURCE 200809L

#include <check.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hemosph/hemosph.h"
#include "hemosph/host.h"
#include "suites.h"
#include "test_util.h"

#define DX 0.003f

// The sphere tool's path, set from a pre-step callback (on the driver thread during an asynchronous
// step): down into the pool and sideways, at the start of each step.
static void move_tool(hsph_world *w, hsph_step_phase phase, double time, double dt, void *user)
{
	(void)phase, (void)dt;
	const hsph_tool_id *tool = user;
	float pos[3] = { 0.03f + 0.01f * (float)(time / 0.05), 0.04f - 0.2f * (float)time, 0.03f };
	float vel[3] = { 0.2f, -0.2f, 0.0f };
	ck_assert_int_eq(hsph_tool_set_pose(w, *tool, pos, NULL, vel, NULL), HSPH_OK);
}

typedef struct scene {
	hsph_world *w;
	hsph_tool_id tool;
} scene;

// A pool of ~1350 particles (six blocks of 256: two chunks on 2 threads) and a tool moved by a callback.
static void scene_make(scene *s, int threads)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = DX;
	def.num_threads = threads;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = 0.06f;
	char error[512];
	ck_assert_msg(hsph_world_create(&def, &s->w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.min[0] = 0.01f, b.min[1] = 0.005f, b.min[2] = 0.01f;
	b.max[0] = 0.05f, b.max[1] = 0.03f, b.max[2] = 0.05f;
	size_t n = 0;
	ck_assert_int_eq(hsph_world_add_block(s->w, &b, &n), HSPH_OK);
	ck_assert_uint_gt(n, 1024);
	hsph_tool_def t;
	hsph_tool_def_init(&t, sizeof t);
	t.radius = 0.005f;
	t.position[0] = 0.03f, t.position[1] = 0.04f, t.position[2] = 0.03f;
	ck_assert_int_eq(hsph_world_add_tool(s->w, &t, &s->tool), HSPH_OK);
	ck_assert_int_eq(hsph_world_add_step_callback(s->w, HSPH_STEP_PRE, move_tool, &s->tool, NULL), HSPH_OK);
}

// The two worlds hold bitwise the same particles, time, step count and tool feedback.
static void assert_same(const scene *a, const scene *b, const char *what)
{
	hsph_particle_view va, vb;
	ck_assert_int_eq(hsph_world_get_particles(a->w, &va, sizeof va), HSPH_OK);
	ck_assert_int_eq(hsph_world_get_particles(b->w, &vb, sizeof vb), HSPH_OK);
	ck_assert_uint_eq(va.count, vb.count);
	size_t n = va.count;
	const void *pa[] = { va.x, va.y, va.z, va.vx, va.vy, va.vz, va.density, va.pressure, va.id };
	const void *pb[] = { vb.x, vb.y, vb.z, vb.vx, vb.vy, vb.vz, vb.density, vb.pressure, vb.id };
	for (size_t k = 0; k < sizeof pa / sizeof *pa; ++k)
		ck_assert_msg(memcmp(pa[k], pb[k], n * 4) == 0, "%s: array %zu differs", what, k);
	ck_assert(memcmp(va.phase, vb.phase, n) == 0);
	double ta = hsph_world_time(a->w), tb = hsph_world_time(b->w);
	ck_assert_msg(memcmp(&ta, &tb, sizeof ta) == 0, "%s: time %.17g against %.17g", what, ta, tb);
	hsph_world_info ia, ib;
	hsph_world_get_info(a->w, &ia, sizeof ia);
	hsph_world_get_info(b->w, &ib, sizeof ib);
	ck_assert_uint_eq(ia.steps, ib.steps);
	hsph_tool_feedback fa, fb;
	ck_assert_int_eq(hsph_tool_get_feedback(a->w, a->tool, &fa, sizeof fa), HSPH_OK);
	ck_assert_int_eq(hsph_tool_get_feedback(b->w, b->tool, &fb, sizeof fb), HSPH_OK);
	ck_assert_msg(memcmp(fa.force, fb.force, sizeof fa.force) == 0, "%s: tool force differs", what);
}

// Steps of 1e-4 s, then adaptive ones, then an advance: synchronously in one world, asynchronously in
// the other (the host thread reading the frame and the feedback meanwhile).
static void run_pair(int threads)
{
	scene sync, async;
	scene_make(&sync, threads);
	scene_make(&async, threads);
	for (int k = 0; k < 16; ++k) {
		double dt = k < 8 ? 1e-4 : HSPH_DT_AUTO;
		test_step_ok(sync.w, dt);
		ck_assert_int_eq(hsph_world_step_begin(async.w, dt), HSPH_OK);
		hsph_particle_frame f;
		ck_assert_int_eq(hsph_world_acquire_frame(async.w, &f, sizeof f), HSPH_OK);
		ck_assert(f.step == (uint64_t)k || f.step == (uint64_t)k + 1); // its start, or its end once done
		ck_assert_int_eq(hsph_world_release_frame(async.w, &f), HSPH_OK);
		hsph_tool_feedback fb;
		ck_assert_int_eq(hsph_tool_get_feedback(async.w, async.tool, &fb, sizeof fb), HSPH_OK);
		hsph_result r = hsph_world_step_end(async.w);
		ck_assert_msg(r == HSPH_OK, "step_end: %s: %s", hsph_result_string(r), hsph_world_last_error(async.w));
		assert_same(&sync, &async, k < 8 ? "fixed step" : "adaptive step");
	}
	uint32_t steps = 0;
	ck_assert_int_eq(hsph_world_advance(sync.w, 2e-3, 1000, &steps), HSPH_OK);
	ck_assert_int_eq(hsph_world_advance_begin(async.w, 2e-3, 1000), HSPH_OK);
	ck_assert_int_eq(hsph_world_step_end(async.w), HSPH_OK);
	assert_same(&sync, &async, "advance");
	ck_assert_uint_gt(steps, 1);
	// advance_begin stops at max_steps as advance does, with the same error.
	hsph_result rs = hsph_world_advance(sync.w, 1e-2, 2, NULL);
	ck_assert_int_eq(hsph_world_advance_begin(async.w, 1e-2, 2), HSPH_OK);
	hsph_result ra = hsph_world_step_end(async.w);
	ck_assert_int_eq(rs, HSPH_ERROR_LIMIT);
	ck_assert_int_eq(ra, rs);
	ck_assert_str_eq(hsph_world_last_error(async.w), hsph_world_last_error(sync.w));
	assert_same(&sync, &async, "advance to max_steps");
	printf("async: %d thread%s: 16 steps, an advance of %u steps and one stopped by max_steps, bitwise the same\n",
	       threads, threads == 1 ? "" : "s", steps);
	hsph_world_destroy(sync.w);
	hsph_world_destroy(async.w);
}

START_TEST(test_async_bitwise_one_thread)
{
	run_pair(1);
}
END_TEST

START_TEST(test_async_bitwise_two_threads)
{
	run_pair(2);
}
END_TEST

// ---------------------------------------------------------------------------------------------------
// Frames are never torn: a reader thread acquires frames as fast as it can while the world steps
// asynchronously, and checks every one against a checksum of the same step taken synchronously in
// another world (the two are bitwise the same, so frame k must hash to the state after k steps).

#define TORN_STEPS 24

static uint64_t hash_bytes(uint64_t h, const void *data, size_t n)
{
	const unsigned char *p = data;
	for (size_t i = 0; i < n; ++i)
		h = (h ^ p[i]) * 1099511628211u; // FNV-1a
	return h;
}

static uint64_t hash_state(size_t n, const float *x, const float *y, const float *z, const float *vx,
                           const float *vy, const float *vz, const uint32_t *id, const uint8_t *phase)
{
	uint64_t h = 1469598103934665603u;
	h = hash_bytes(h, &n, sizeof n);
	const float *a[] = { x, y, z, vx, vy, vz };
	for (int k = 0; k < 6; ++k)
		h = hash_bytes(h, a[k], n * sizeof(float));
	h = hash_bytes(h, id, n * sizeof *id);
	return hash_bytes(h, phase, n);
}

typedef struct torn_reader {
	const hsph_world *w;
	const uint64_t *expected; // per step
	int stop;                 // atomic
	long reads, torn, ahead, distinct;
	uint64_t last_step;
} torn_reader;

static void *read_frames(void *arg)
{
	torn_reader *r = arg;
	uint64_t seen = UINT64_MAX;
	while (!__atomic_load_n(&r->stop, __ATOMIC_ACQUIRE)) {
		hsph_particle_frame f;
		hsph_result res = hsph_world_acquire_frame(r->w, &f, sizeof f);
		if (res == HSPH_ERROR_NOT_FOUND)
			continue; // before the first begin
		if (res != HSPH_OK) {
			r->torn++;
			break;
		}
		r->reads++;
		if (f.step > TORN_STEPS)
			r->ahead++;
		else if (hash_state(f.count, f.x, f.y, f.z, f.vx, f.vy, f.vz, f.id, f.phase) != r->expected[f.step])
			r->torn++;
		if (f.step != seen)
			r->distinct++;
		seen = r->last_step = f.step;
		hsph_world_release_frame(r->w, &f);
	}
	return NULL;
}

static uint64_t hash_world(const hsph_world *w)
{
	hsph_particle_view v;
	ck_assert_int_eq(hsph_world_get_particles(w, &v, sizeof v), HSPH_OK);
	return hash_state(v.count, v.x, v.y, v.z, v.vx, v.vy, v.vz, v.id, v.phase);
}

START_TEST(test_async_frames_not_torn)
{
	uint64_t expected[TORN_STEPS + 1];
	scene ref;
	scene_make(&ref, 2);
	expected[0] = hash_world(ref.w);
	for (int k = 1; k <= TORN_STEPS; ++k) {
		test_step_ok(ref.w, 1e-4);
		expected[k] = hash_world(ref.w);
	}
	hsph_world_destroy(ref.w);

	scene s;
	scene_make(&s, 2);
	hsph_particle_frame none;
	ck_assert_int_eq(hsph_world_acquire_frame(s.w, &none, sizeof none), HSPH_ERROR_NOT_FOUND);
	torn_reader r;
	memset(&r, 0, sizeof r);
	r.w = s.w;
	r.expected = expected;
	pthread_t thread;
	ck_assert_int_eq(pthread_create(&thread, NULL, read_frames, &r), 0);
	long host_reads = 0;
	for (int k = 0; k < TORN_STEPS; ++k) {
		ck_assert_int_eq(hsph_world_step_begin(s.w, 1e-4), HSPH_OK);
		// The host thread reads too, during the step: the frame is this step's start or, once the step
		// is done, its end.
		for (int j = 0; j < 20; ++j) {
			hsph_particle_frame f;
			ck_assert_int_eq(hsph_world_acquire_frame(s.w, &f, sizeof f), HSPH_OK);
			ck_assert(f.step == (uint64_t)k || f.step == (uint64_t)k + 1);
			ck_assert(hash_state(f.count, f.x, f.y, f.z, f.vx, f.vy, f.vz, f.id, f.phase) == expected[f.step]);
			ck_assert_int_eq(hsph_world_release_frame(s.w, &f), HSPH_OK);
			ck_assert_uint_eq(f.internal_held, 0); // zeroed by the release
			++host_reads;
		}
		ck_assert_int_eq(hsph_world_step_end(s.w), HSPH_OK);
	}
	// Synchronous steps publish too, once frames exist: the frame is the state after the last step.
	hsph_particle_frame f;
	ck_assert_int_eq(hsph_world_acquire_frame(s.w, &f, sizeof f), HSPH_OK);
	ck_assert_uint_eq(f.step, TORN_STEPS);
	ck_assert(f.time == hsph_world_time(s.w));
	ck_assert_int_eq(hsph_world_release_frame(s.w, &f), HSPH_OK);
	ck_assert_int_eq(hsph_world_release_frame(s.w, &f), HSPH_OK); // zeroed: a no-op
	__atomic_store_n(&r.stop, 1, __ATOMIC_RELEASE);
	pthread_join(thread, NULL);
	printf("async frames: the reader thread took %ld frames of %ld distinct steps (last %llu), the host %ld; "
	       "%ld torn, %ld ahead\n",
	       r.reads, r.distinct, (unsigned long long)r.last_step, host_reads, r.torn, r.ahead);
	ck_assert_int_eq(r.torn, 0);
	ck_assert_int_eq(r.ahead, 0);
	ck_assert_int_gt(r.reads, 0);
	hsph_world_destroy(s.w);
}
END_TEST

// Three copies: with readers holding both older frames a step has no copy to write and publishes
// nothing (the latest frame lags, and says so by its step); once one is released, the next step does.
START_TEST(test_async_frames_held)
{
	scene s;
	scene_make(&s, 1);
	ck_assert_int_eq(hsph_world_step_begin(s.w, 1e-4), HSPH_OK); // publishes step 0, then 1
	ck_assert_int_eq(hsph_world_step_end(s.w), HSPH_OK);
	hsph_particle_frame a, b, c;
	ck_assert_int_eq(hsph_world_acquire_frame(s.w, &a, sizeof a), HSPH_OK);
	ck_assert_uint_eq(a.step, 1);
	test_step_ok(s.w, 1e-4);
	ck_assert_int_eq(hsph_world_acquire_frame(s.w, &b, sizeof b), HSPH_OK);
	ck_assert_uint_eq(b.step, 2);
	test_step_ok(s.w, 1e-4); // step 3 into the third copy
	test_step_ok(s.w, 1e-4); // step 4: 1 and 2 held, 3 the latest: nothing to write
	ck_assert_int_eq(hsph_world_acquire_frame(s.w, &c, sizeof c), HSPH_OK);
	ck_assert_uint_eq(c.step, 3);
	ck_assert_uint_eq(a.step, 1); // the held copies are as they were
	ck_assert_int_eq(hsph_world_release_frame(s.w, &c), HSPH_OK);
	ck_assert_int_eq(hsph_world_release_frame(s.w, &a), HSPH_OK);
	test_step_ok(s.w, 1e-4);
	ck_assert_int_eq(hsph_world_acquire_frame(s.w, &c, sizeof c), HSPH_OK);
	ck_assert_uint_eq(c.step, 5);
	ck_assert_int_eq(hsph_world_release_frame(s.w, &c), HSPH_OK);
	ck_assert_int_eq(hsph_world_release_frame(s.w, &b), HSPH_OK);
	hsph_world_destroy(s.w);
}
END_TEST

// ---------------------------------------------------------------------------------------------------
// Misuse

typedef struct heard_log {
	int calls;
	char function[96];
	char message[512];
} heard_log;

static heard_log heard; // written by the misuse handler, on whichever thread misused

static void on_misuse(const char *function, const char *message, void *user)
{
	(void)user;
	heard.calls++;
	snprintf(heard.function, sizeof heard.function, "%s", function);
	snprintf(heard.message, sizeof heard.message, "%s", message);
}

static void expect_misuse(const char *function, const char *words)
{
	ck_assert_msg(heard.calls == 1, "%s: the misuse handler was called %d times", function, heard.calls);
	ck_assert_str_eq(heard.function, function);
	ck_assert_msg(strstr(heard.message, words) != NULL, "%s: \"%s\" does not say \"%s\"", function, heard.message, words);
	memset(&heard, 0, sizeof heard);
}

START_TEST(test_async_misuse)
{
	scene s;
	scene_make(&s, 1);
	hsph_set_misuse_handler(on_misuse, NULL);
	memset(&heard, 0, sizeof heard);

	// step_end without begin.
	ck_assert_int_eq(hsph_world_step_end(s.w), HSPH_ERROR_STATE);
	expect_misuse("hsph_world_step_end", "no asynchronous step");
	ck_assert(strstr(hsph_world_last_error(s.w), "hsph_world_step_end") != NULL);
	// A dt that hsph_world_step refuses starts nothing.
	ck_assert_int_eq(hsph_world_step_begin(s.w, -1.0), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_advance_begin(s.w, -1.0, 10), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(heard.calls, 0);
	ck_assert_int_eq(hsph_world_step_end(s.w), HSPH_ERROR_STATE);
	expect_misuse("hsph_world_step_end", "no asynchronous step");

	// During an asynchronous step: begin twice, a mutating call, a getter; the exceptions work.
	ck_assert_int_eq(hsph_world_step_begin(s.w, 1e-4), HSPH_OK);
	ck_assert_int_eq(hsph_world_step_begin(s.w, 1e-4), HSPH_ERROR_STATE);
	expect_misuse("hsph_world_step_begin", "asynchronous step");
	ck_assert_int_eq(hsph_world_advance_begin(s.w, 1e-3, 10), HSPH_ERROR_STATE);
	expect_misuse("hsph_world_advance_begin", "asynchronous step");
	ck_assert_int_eq(hsph_world_step(s.w, 1e-4), HSPH_ERROR_STATE);
	expect_misuse("hsph_world_step", "asynchronous step");
	float p[3] = { 0.02f, 0.05f, 0.02f };
	ck_assert_int_eq(hsph_world_add_particles(s.w, 1, p, NULL, NULL), HSPH_ERROR_STATE);
	expect_misuse("hsph_world_add_particles", "asynchronous step");
	ck_assert_int_eq(hsph_tool_set_pose(s.w, s.tool, p, NULL, NULL, NULL), HSPH_ERROR_STATE);
	expect_misuse("hsph_tool_set_pose", "asynchronous step");
	hsph_particle_view v;
	ck_assert_int_eq(hsph_world_get_particles(s.w, &v, sizeof v), HSPH_ERROR_STATE);
	expect_misuse("hsph_world_get_particles", "asynchronous step");
	ck_assert(hsph_world_time(s.w) == 0.0);
	expect_misuse("hsph_world_time", "asynchronous step");
	ck_assert(strstr(hsph_world_last_error(s.w), "asynchronous step") != NULL);
	expect_misuse("hsph_world_last_error", "asynchronous step");
	hsph_tool_feedback fb;
	ck_assert_int_eq(hsph_tool_get_feedback(s.w, s.tool, &fb, sizeof fb), HSPH_OK);
	hsph_particle_frame f;
	ck_assert_int_eq(hsph_world_acquire_frame(s.w, &f, sizeof f), HSPH_OK);
	ck_assert_int_eq(hsph_world_release_frame(s.w, &f), HSPH_OK);
	ck_assert_int_eq(heard.calls, 0);
	// The step itself was not disturbed; the last refusal is in last_error once it has ended.
	ck_assert_int_eq(hsph_world_step_end(s.w), HSPH_OK);
	ck_assert_int_eq(heard.calls, 0);
	ck_assert_msg(strstr(hsph_world_last_error(s.w), "hsph_world_last_error is not allowed during an asynchronous step"),
	              "last_error: %s", hsph_world_last_error(s.w));
	ck_assert_int_eq(hsph_world_step_end(s.w), HSPH_ERROR_STATE); // ended already
	expect_misuse("hsph_world_step_end", "no asynchronous step");

	// A frame released twice, or one of another world, is misuse.
	ck_assert_int_eq(hsph_world_acquire_frame(s.w, &f, sizeof f), HSPH_OK);
	hsph_particle_frame copy = f;
	ck_assert_int_eq(hsph_world_release_frame(s.w, &f), HSPH_OK);
	ck_assert_int_eq(hsph_world_release_frame(s.w, &copy), HSPH_ERROR_INVALID_ARGUMENT);
	expect_misuse("hsph_world_release_frame", "not acquired");
	ck_assert_int_eq(hsph_world_acquire_frame(s.w, &f, sizeof f - 1), HSPH_ERROR_INVALID_ARGUMENT);
	expect_misuse("hsph_world_acquire_frame", "frame_size");

	// The world is usable after: it steps, both ways, and takes what was refused.
	test_step_ok(s.w, 1e-4);
	ck_assert_int_eq(hsph_world_add_particles(s.w, 1, p, NULL, NULL), HSPH_OK);
	ck_assert_int_eq(hsph_world_step_begin(s.w, HSPH_DT_AUTO), HSPH_OK);
	ck_assert_int_eq(hsph_world_step_end(s.w), HSPH_OK);
	ck_assert_int_eq(heard.calls, 0);
	hsph_world_info info;
	ck_assert_int_eq(hsph_world_get_info(s.w, &info, sizeof info), HSPH_OK);
	ck_assert_uint_eq(info.steps, 3);

	// Destroy during an asynchronous step: reported, waits for the step, destroys (no leak: ASan).
	ck_assert_int_eq(hsph_world_step_begin(s.w, 1e-4), HSPH_OK);
	hsph_world_destroy(s.w);
	expect_misuse("hsph_world_destroy", "waits for the step");
	hsph_set_misuse_handler(NULL, NULL);
}
END_TEST

// From a callback of the asynchronous step (on the driver thread): the callback-safe calls work,
// step_end, begin and destroy are refused.
typedef struct inside {
	int done;
	hsph_result pose, end, begin, get;
	int destroy_heard;
	hsph_tool_id tool;
} inside;

static void call_inside(hsph_world *w, hsph_step_phase phase, double time, double dt, void *user)
{
	(void)phase, (void)time, (void)dt;
	inside *in = user;
	if (in->done++)
		return;
	float p[3] = { 0.03f, 0.045f, 0.03f };
	in->pose = hsph_tool_set_pose(w, in->tool, p, NULL, NULL, NULL);
	hsph_particle_view v;
	in->get = hsph_world_get_particles(w, &v, sizeof v);
	in->end = hsph_world_step_end(w);
	in->begin = hsph_world_step_begin(w, 1e-4);
	int before = heard.calls;
	hsph_world_destroy(w);
	in->destroy_heard = heard.calls - before;
}

START_TEST(test_async_callbacks)
{
	scene s;
	scene_make(&s, 2);
	inside in;
	memset(&in, 0, sizeof in);
	in.tool = s.tool;
	ck_assert_int_eq(hsph_world_add_step_callback(s.w, HSPH_STEP_PRE, call_inside, &in, NULL), HSPH_OK);
	hsph_set_misuse_handler(on_misuse, NULL);
	memset(&heard, 0, sizeof heard);
	ck_assert_int_eq(hsph_world_step_begin(s.w, 1e-4), HSPH_OK);
	ck_assert_int_eq(hsph_world_step_end(s.w), HSPH_OK);
	hsph_set_misuse_handler(NULL, NULL);
	ck_assert_int_eq(in.done, 1);
	ck_assert_int_eq(in.pose, HSPH_OK);
	ck_assert_int_eq(in.get, HSPH_OK);
	ck_assert_int_eq(in.end, HSPH_ERROR_STATE);
	ck_assert_int_eq(in.begin, HSPH_ERROR_STATE);
	ck_assert_int_eq(in.destroy_heard, 1);
	ck_assert_int_eq(heard.calls, 3); // end, begin, destroy
	test_step_ok(s.w, 1e-4);
	hsph_world_destroy(s.w);
}
END_TEST

Suite *async_suite(void)
{
	Suite *s = suite_create("async");
	TCase *tc = tcase_create("async");
	tcase_set_timeout(tc, 120);
	tcase_add_test(tc, test_async_bitwise_one_thread);
	tcase_add_test(tc, test_async_bitwise_two_threads);
	tcase_add_test(tc, test_async_frames_not_torn);
	tcase_add_test(tc, test_async_frames_held);
	tcase_add_test(tc, test_async_misuse);
	tcase_add_test(tc, test_async_callbacks);
	suite_add_tcase(s, tc);
	return s;
}
