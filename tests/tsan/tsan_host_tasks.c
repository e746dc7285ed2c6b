// ThreadSanitizer test of the host task system (issue 9), built by `make check-tsan` against a copy
// of the library compiled with -fsanitize=thread and without OpenMP (tests/soak/soak.mk).
//
// A host in the manner of Box2D v3's samples: its own pool of pthreads runs the world's parallel
// loops through hsph_world_set_task_system(). The world is scenes/vessel_flow.ini (fluid with
// surface tension, a coupled FEM vessel, a pulsatile emitter and an outlet) plus a rigid sphere tool
// that the host moves through the lumen every step, while a reader thread (a haptics loop) polls the
// tool's force feedback lock-free the whole time.
//
// The same run is made with pools of 1, 2, 3 and 4 workers; the particle state sorted by id, the
// mesh node positions and the tool feedback must be bitwise identical. TSan (TSAN_OPTIONS=
// halt_on_error=1) must find no race.
//
//   tsan_host_tasks [STEPS [SCENE]]     default 40 steps of scenes/vessel_flow.ini
#define _POSIX_C_SOURCE 200809L

#include <inttypes.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../soak/vessel_probe.h"

// ---------------------------------------------------------------------------------------------------
// The host's thread pool. enqueue() cuts [0, count) into ranges of at least min_range items (about
// two per worker, so the workers race for them and which thread runs which range varies from run to
// run), publishes them as one job and returns; finish() waits until every range has run. The
// stepping thread only waits: every task runs on a pool thread.
//
// Synchronisation is deliberately minimal, so that TSan sees exactly the ordering the library may
// rely on (host.h: what happens before enqueue happens before the tasks, and the tasks before finish
// returns) and nothing more: the workers take ranges with a relaxed atomic counter and report them
// with a release increment, and there is no lock among them. A mutex handing out the ranges (the
// obvious pool) would order the ranges of one job one after another whenever they happen not to
// overlap in time, and hide a race between two chunks of a library loop. Idle workers poll (with a
// short sleep) instead of waiting on a condition variable for the same reason. Every worker
// acknowledges every job, so the job's fields are never rewritten while a late worker reads them.

#define MAX_WORKERS 4
#define MAX_RANGES 64

typedef struct pool {
	// Written by the stepping thread before it publishes `generation`, read-only for the workers.
	hsph_task_fn *task;
	void *context;
	size_t begin[MAX_RANGES], end[MAX_RANGES];
	size_t ranges;
	// Atomics.
	uint64_t generation;      // bumped (release) to publish a job
	size_t next;              // next range to take (relaxed)
	size_t done;              // ranges finished (release by the workers, acquire by finish)
	uint64_t ack[MAX_WORKERS];// the last generation each worker has finished with (release)
	int stop;
	// The workers and their statistics (each worker writes only its own slot).
	pthread_t threads[MAX_WORKERS];
	int workers;
	uint64_t enqueues;
	uint64_t ranges_by_worker[MAX_WORKERS];
	uint64_t ran[MAX_WORKERS];// the last generation in which each worker ran a range
	uint64_t shared_jobs;     // jobs whose ranges ran on more than one worker
} pool;

typedef struct worker_arg {
	pool *p;
	int index;
} worker_arg;

static void short_pause(void)
{
	struct timespec pause = { 0, 10000 }; // 10 us
	nanosleep(&pause, NULL);
}

static void *pool_worker(void *arg)
{
	worker_arg *wa = arg;
	pool *p = wa->p;
	uint64_t seen = 0;
	while (!__atomic_load_n(&p->stop, __ATOMIC_ACQUIRE)) {
		uint64_t g = __atomic_load_n(&p->generation, __ATOMIC_ACQUIRE);
		if (g == seen) {
			short_pause();
			continue;
		}
		for (;;) {
			size_t r = __atomic_fetch_add(&p->next, 1, __ATOMIC_RELAXED);
			if (r >= p->ranges)
				break;
			p->task(p->begin[r], p->end[r], wa->index, p->context);
			p->ranges_by_worker[wa->index]++;
			p->ran[wa->index] = g;
			__atomic_fetch_add(&p->done, 1, __ATOMIC_RELEASE);
		}
		seen = g;
		__atomic_store_n(&p->ack[wa->index], g, __ATOMIC_RELEASE);
	}
	return NULL;
}

static void *pool_enqueue(hsph_task_fn *task, size_t count, size_t min_range, void *task_context, void *user)
{
	pool *p = user;
	if (count == 0)
		return NULL;
	if (min_range < 1)
		min_range = 1;
	size_t want = 2 * (size_t)p->workers;
	size_t size = (count + want - 1) / want;
	if (size < min_range)
		size = min_range;
	while ((count + size - 1) / size > MAX_RANGES)
		++size;
	// The previous job was finished (finish waited for every worker), so the fields are free.
	p->task = task;
	p->context = task_context;
	p->ranges = 0;
	for (size_t b = 0; b < count; b += size) {
		p->begin[p->ranges] = b;
		p->end[p->ranges] = b + size < count ? b + size : count;
		p->ranges++;
	}
	__atomic_store_n(&p->next, 0, __ATOMIC_RELAXED);
	__atomic_store_n(&p->done, 0, __ATOMIC_RELAXED);
	p->enqueues++;
	__atomic_store_n(&p->generation, p->enqueues, __ATOMIC_RELEASE);
	return p;
}

static void pool_finish(void *handle, void *user)
{
	pool *p = user;
	(void)handle;
	while (__atomic_load_n(&p->done, __ATOMIC_ACQUIRE) < p->ranges)
		short_pause();
	int ran = 0;
	for (int k = 0; k < p->workers; ++k) {
		while (__atomic_load_n(&p->ack[k], __ATOMIC_ACQUIRE) != p->enqueues)
			short_pause();
		ran += p->ran[k] == p->enqueues;
	}
	p->shared_jobs += ran > 1;
}

static worker_arg worker_args[MAX_WORKERS];

static int pool_start(pool *p, int workers)
{
	memset(p, 0, sizeof *p);
	p->workers = workers;
	for (int k = 0; k < workers; ++k) {
		worker_args[k].p = p;
		worker_args[k].index = k;
		if (pthread_create(&p->threads[k], NULL, pool_worker, &worker_args[k]) != 0)
			return -1;
	}
	return 0;
}

static uint64_t pool_ranges_run(const pool *p)
{
	uint64_t n = 0;
	for (int k = 0; k < p->workers; ++k)
		n += p->ranges_by_worker[k];
	return n;
}

static void pool_stop(pool *p)
{
	__atomic_store_n(&p->stop, 1, __ATOMIC_RELEASE);
	for (int k = 0; k < p->workers; ++k)
		pthread_join(p->threads[k], NULL);
}

// ---------------------------------------------------------------------------------------------------
// The haptics reader: polls the tool feedback as fast as it can until told to stop. `stop` is the
// only thing it shares with the main thread besides the world (an atomic flag).

typedef struct reader {
	const hsph_world *world;
	hsph_tool_id tool;
	int stop;                 // atomic
	uint64_t reads, nonzero, backwards, non_finite;
	double max_force;         // N
} reader;

static void *reader_thread(void *arg)
{
	reader *r = arg;
	uint64_t last_step = 0;
	while (!__atomic_load_n(&r->stop, __ATOMIC_ACQUIRE)) {
		hsph_tool_feedback f;
		if (hsph_tool_get_feedback(r->world, r->tool, &f, sizeof f) != HSPH_OK)
			continue;
		r->reads++;
		if (f.step < last_step)
			r->backwards++;
		last_step = f.step;
		double n = 0.0;
		for (int a = 0; a < 3; ++a) {
			if (!isfinite(f.force[a]) || !isfinite(f.torque[a]))
				r->non_finite++;
			n += f.force[a] * f.force[a];
		}
		n = sqrt(n);
		r->nonzero += n > 0.0;
		if (n > r->max_force)
			r->max_force = n;
		// A pause of 20 us (a haptics loop runs at 1 kHz): enough reads to overlap every publication,
		// without taking a core from the pool on a small machine.
		struct timespec pause = { 0, 20000 };
		nanosleep(&pause, NULL);
	}
	return NULL;
}

// ---------------------------------------------------------------------------------------------------

static int fail(const char *what, hsph_world *w)
{
	fprintf(stderr, "tsan_host_tasks: %s: %s\n", what, w ? hsph_world_last_error(w) : "");
	return -1;
}

// library_pool: no task system; the world's loops run on the library's own threads (src/base/pool.h,
// num_threads = workers), which this build compiles as it does the default one.
static int run(const char *scene_path, int workers, int library_pool, int steps, snapshot *out)
{
	memset(out, 0, sizeof *out);
	hsph_world *world = probe_load_world(scene_path, "tsan_host_tasks");
	if (world == NULL)
		return -1;

	// Three times the scene's heart output, so that the emitter (the scene's first) emits within the
	// first few dozen steps and its path runs under TSan too.
	if (hsph_emitter_set_rate(world, hsph_world_emitter_at(world, 0), 1.2e-5) != HSPH_OK)
		return fail("emitter_set_rate", world);

	pool p;
	if (library_pool) {
		memset(&p, 0, sizeof p);
		if (hsph_world_set_num_threads(world, workers) != HSPH_OK)
			return fail("set_num_threads", world);
	} else {
		if (pool_start(&p, workers) != 0)
			return fail("cannot start the pool", world);
		if (hsph_world_set_task_system(world, pool_enqueue, pool_finish, workers, &p) != HSPH_OK)
			return fail("set_task_system", world);
	}

	hsph_tool_id tool = { 0, 0 };
	if (probe_add(world, &tool) != HSPH_OK)
		return fail("add_tool", world);

	reader rd;
	memset(&rd, 0, sizeof rd);
	rd.world = world;
	rd.tool = tool;
	pthread_t reader_tid;
	if (pthread_create(&reader_tid, NULL, reader_thread, &rd) != 0)
		return fail("cannot start the reader", world);

	int status = 0;
	for (int s = 0; s < steps && status == 0; ++s) {
		if (probe_move(world, tool) != HSPH_OK)
			status = fail("tool_set_pose", world);
		else if (hsph_world_step(world, HSPH_DT_AUTO) != HSPH_OK)
			status = fail("step", world);
	}

	__atomic_store_n(&rd.stop, 1, __ATOMIC_RELEASE);
	pthread_join(reader_tid, NULL);
	if (!library_pool)
		pool_stop(&p);

	if (status == 0 && library_pool) {
		if (snapshot_take(world, tool, out) != 0)
			return fail("out of memory", world);
		printf("  %d thread%s of the library's pool: %d steps to t = %.6f s, %zu particles; reader: %" PRIu64
		       " reads, step %" PRIu64 "\n",
		       workers, workers == 1 ? " " : "s", steps, out->time, out->particles, rd.reads, out->feedback.step);
		if (rd.backwards != 0 || rd.non_finite != 0) {
			fprintf(stderr, "tsan_host_tasks: the reader saw %" PRIu64 " steps going back and %" PRIu64
			                " non-finite values\n", rd.backwards, rd.non_finite);
			status = -1;
		}
	} else if (status == 0) {
		if (snapshot_take(world, tool, out) != 0)
			return fail("out of memory", world);
		printf("  %d worker%s: %d steps to t = %.6f s, %zu particles (%" PRIu64 " emitted, %" PRIu64
		       " removed), %zu mesh nodes; pool: %" PRIu64 " jobs (%" PRIu64 " shared by several workers), %" PRIu64
		       " ranges (",
		       workers, workers == 1 ? " " : "s", steps, out->time, out->particles, out->volume.emitted_particles,
		       out->volume.outlet_particles, out->nodes, p.enqueues, p.shared_jobs, pool_ranges_run(&p));
		for (int k = 0; k < workers; ++k)
			printf("%s%" PRIu64, k ? " " : "", p.ranges_by_worker[k]);
		printf(" per worker); reader: %" PRIu64 " reads, %" PRIu64 " with a force, max %.3g N, step %" PRIu64 "\n",
		       rd.reads, rd.nonzero, rd.max_force, out->feedback.step);
		if (rd.backwards != 0 || rd.non_finite != 0) {
			fprintf(stderr, "tsan_host_tasks: the reader saw %" PRIu64 " steps going back and %" PRIu64
			                " non-finite values\n", rd.backwards, rd.non_finite);
			status = -1;
		}
		if (workers > 1 && p.enqueues == 0) {
			fprintf(stderr, "tsan_host_tasks: the library never used the task system with %d workers\n", workers);
			status = -1;
		}
	}
	hsph_world_destroy(world);
	return status;
}

static int same(const snapshot *a, const snapshot *b, int workers)
{
	const char *what = snapshot_differs(a, b);
	if (what != NULL) {
		fprintf(stderr, "tsan_host_tasks: %s differs between 1 and %d workers\n", what, workers);
		return 0;
	}
	return 1;
}

// `tsan_host_tasks race`: a deliberate race through the pool (every range increments one plain
// counter), to show that this build's TSan does report races: it must fail.
static long racy_counter;

static void racy_task(size_t begin, size_t end, int worker, void *context)
{
	(void)worker;
	(void)context;
	for (size_t i = begin; i < end; ++i)
		racy_counter++;
	// Hold the range 1 ms, as a chunk of a library loop would, so that several workers join the job.
	struct timespec pause = { 0, 1000000 };
	nanosleep(&pause, NULL);
}

static int race_control(void)
{
	pool p;
	if (pool_start(&p, 4) != 0)
		return 1;
	for (int k = 0; k < 20; ++k) {
		void *h = pool_enqueue(racy_task, 1000, 1, NULL, &p);
		pool_finish(h, &p);
	}
	pool_stop(&p);
	printf("tsan_host_tasks race: counter %ld, %" PRIu64 " of 20 jobs shared by several workers (TSan should have "
	       "reported a race)\n", racy_counter, p.shared_jobs);
	return 0;
}

int main(int argc, char **argv)
{
	if (argc > 1 && strcmp(argv[1], "race") == 0)
		return race_control();
	int steps = argc > 1 ? atoi(argv[1]) : 40;
	const char *scene = argc > 2 ? argv[2] : "scenes/vessel_flow.ini";
	if (steps < 1 || steps > 1000000) {
		fprintf(stderr, "usage: tsan_host_tasks [STEPS [SCENE]]\n");
		return 2;
	}
	struct timespec t0, t1;
	clock_gettime(CLOCK_MONOTONIC, &t0);
	printf("tsan_host_tasks: %s, %d steps, pools of 1..%d workers, a feedback reader thread\n", scene, steps,
	       MAX_WORKERS);
	snapshot base, other;
	if (run(scene, 1, 0, steps, &base) != 0)
		return 1;
	int ok = 1;
	for (int w = 2; w <= MAX_WORKERS && ok; ++w) {
		if (run(scene, w, 0, steps, &other) != 0)
			ok = 0;
		else
			ok = same(&base, &other, w);
		snapshot_free(&other);
	}
	// Then the library's own pool (no task system), 2..4 threads, against the same 1-worker run.
	for (int w = 2; w <= MAX_WORKERS && ok; ++w) {
		if (run(scene, w, 1, steps, &other) != 0)
			ok = 0;
		else
			ok = same(&base, &other, w);
		snapshot_free(&other);
	}
	snapshot_free(&base);
	clock_gettime(CLOCK_MONOTONIC, &t1);
	double wall = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
	printf("tsan_host_tasks: %s (%.1f s)\n", ok ? "bitwise identical for 1..4 workers of the host's pool and 2..4 threads of the library's, no failure" : "FAILED", wall);
	return ok ? 0 : 1;
}
