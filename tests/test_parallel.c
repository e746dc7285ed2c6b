// The parallel loops (src/base/parallel.c) and the library's thread pool (src/base/pool.c): every chunk
// runs exactly once with its own bounds, whoever runs it; what the chunks wrote is visible when the
// loop returns; the pool's sleeps wake; it is joined at release and restarted after; a child of
// fork() does not wait for the parent's threads. Check runs each test in its own child, so the pools
// started here never exist in the runner's process.
#define _POSIX_C_SOURCE 200809L

#include <check.h>
#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "suites.h"
#include "base/parallel.h"
#include "base/pool.h"

static void pause_us(long us)
{
	struct timespec t = { 0, us * 1000 };
	nanosleep(&t, NULL);
}

typedef struct chunk_record {
	int runs[64];
	pthread_t by[64]; // the thread that ran each chunk
	long sleep_us;    // each chunk sleeps this long (0: none)
} chunk_record;

static void record_chunk(void *context, int chunk)
{
	chunk_record *r = context;
	r->runs[chunk]++; // plain: each chunk is run by one thread, and the caller reads after the join
	r->by[chunk] = pthread_self();
	if (r->sleep_us > 0)
		pause_us(r->sleep_us);
}

START_TEST(pool_runs_every_chunk_once)
{
	parallel_pool *pool = hsph__pool_create(3);
	ck_assert_ptr_nonnull(pool);
	ck_assert_int_eq(hsph__pool_threads(pool), 3);
	ck_assert(hsph__pool_is_ours(pool));
	chunk_record r;
	for (int k = 0; k < 3000; ++k) {
		int chunks = 1 + k % 9;
		memset(&r, 0, sizeof r);
		hsph__pool_run(pool, chunks, record_chunk, &r);
		for (int c = 0; c < 64; ++c)
			ck_assert_int_eq(r.runs[c], c < chunks ? 1 : 0);
		// Now and then outwait the spin (30 us), so that the threads and the caller sleep and are woken.
		if (k % 500 == 0)
			pause_us(2000);
	}
	// Chunks that take long: the caller finishes its own and sleeps until the others are done.
	memset(&r, 0, sizeof r);
	r.sleep_us = 3000;
	hsph__pool_run(pool, 4, record_chunk, &r);
	int others = 0; // chunks that the pool's threads ran (3 ms each: the caller cannot run them all first)
	for (int c = 0; c < 4; ++c) {
		ck_assert_int_eq(r.runs[c], 1);
		others += !pthread_equal(r.by[c], pthread_self());
	}
	ck_assert_int_ge(others, 1);
	hsph__pool_destroy(pool);
	hsph__pool_destroy(NULL);
}
END_TEST

typedef struct item_record {
	size_t count;
	int chunks;
	int *item_chunk; // which chunk ran each item (-1: none)
	int *item_runs;
} item_record;

static void record_range(void *context, size_t begin, size_t end, int chunk)
{
	item_record *r = context;
	size_t b, e;
	hsph__parallel_chunk_bounds(r->count, r->chunks, chunk, &b, &e);
	if (b != begin || e != end)
		r->item_chunk[0] = -2; // a chunk ran with bounds that are not its own
	for (size_t i = begin; i < end; ++i) {
		r->item_chunk[i] = chunk;
		r->item_runs[i]++;
	}
}

static void check_loop(const parallel_exec *exec, size_t count)
{
	item_record r = { count, hsph__parallel_chunk_count(count, exec->workers), NULL, NULL };
	r.item_chunk = malloc((count + 1) * sizeof *r.item_chunk);
	r.item_runs = calloc(count + 1, sizeof *r.item_runs);
	ck_assert(r.item_chunk != NULL && r.item_runs != NULL);
	for (size_t i = 0; i <= count; ++i)
		r.item_chunk[i] = -1;
	hsph__parallel_for(exec, count, record_range, &r);
	for (int c = 0; c < r.chunks; ++c) {
		size_t b, e;
		hsph__parallel_chunk_bounds(count, r.chunks, c, &b, &e);
		for (size_t i = b; i < e; ++i) {
			ck_assert_int_eq(r.item_runs[i], 1);
			ck_assert_int_eq(r.item_chunk[i], c);
		}
	}
	free(r.item_chunk);
	free(r.item_runs);
}

// A loop started from inside a chunk of another on the same pool runs (serially) and completes.
typedef struct nested_record {
	parallel_pool *pool;
	chunk_record inner[4];
} nested_record;

static void nested_chunk(void *context, int chunk)
{
	nested_record *n = context;
	hsph__pool_run(n->pool, 3, record_chunk, &n->inner[chunk]);
}

START_TEST(pool_nested_loop_runs)
{
	nested_record n;
	memset(&n, 0, sizeof n);
	n.pool = hsph__pool_create(2);
	ck_assert_ptr_nonnull(n.pool);
	hsph__pool_run(n.pool, 4, nested_chunk, &n);
	for (int c = 0; c < 4; ++c)
		for (int k = 0; k < 3; ++k)
			ck_assert_int_eq(n.inner[c].runs[k], 1);
	hsph__pool_destroy(n.pool);
}
END_TEST

START_TEST(parallel_for_chunks_whoever_runs_them)
{
	parallel_exec exec;
	memset(&exec, 0, sizeof exec);
	exec.workers = 3;
	const size_t counts[] = { 1, 255, 256, 257, 513, 768, 10000, 100003 };
	for (size_t k = 0; k < sizeof counts / sizeof counts[0]; ++k)
		check_loop(&exec, counts[k]);
	// Released (joined), then started again by the next loop; a changed thread count gets a new pool.
	hsph__parallel_exec_release(&exec);
	ck_assert_ptr_null(exec.pool);
	hsph__parallel_exec_release(&exec);
	check_loop(&exec, 5000);
	exec.workers = 2;
	check_loop(&exec, 5000);
	exec.workers = 4;
	check_loop(&exec, 5000);
	hsph__parallel_exec_release(&exec);
	ck_assert_ptr_null(exec.pool);
}
END_TEST

#ifndef HSPH_PARALLEL_OPENMP // libgomp's threads are not fork-safe: the OpenMP build has no such test
START_TEST(parallel_for_after_fork)
{
	parallel_exec exec;
	memset(&exec, 0, sizeof exec);
	exec.workers = 2;
	check_loop(&exec, 20000); // the pool now runs in this process
	pid_t child = fork();
	ck_assert_int_ge(child, 0);
	if (child == 0) {
		// The parent's threads do not exist here: the loop must start a pool of this process's own.
		check_loop(&exec, 20000);
		hsph__parallel_exec_release(&exec);
		_exit(0);
	}
	int status = 0;
	ck_assert_int_eq(waitpid(child, &status, 0), child);
	ck_assert(WIFEXITED(status) && WEXITSTATUS(status) == 0);
	check_loop(&exec, 20000);
	hsph__parallel_exec_release(&exec);
}
END_TEST
#endif

Suite *parallel_suite(void)
{
	Suite *s = suite_create("parallel");
	TCase *tc = tcase_create("pool");
	// 5 s alone; its 3000 loops wait for chunks that descheduled threads hold, so on a loaded machine
	// (load average 8 on 2 cores, twice in the tenth session) it took over 60 s.
	tcase_set_timeout(tc, 300);
	tcase_add_test(tc, pool_runs_every_chunk_once);
	tcase_add_test(tc, pool_nested_loop_runs);
	tcase_add_test(tc, parallel_for_chunks_whoever_runs_them);
#ifndef HSPH_PARALLEL_OPENMP
	tcase_add_test(tc, parallel_for_after_fork);
#endif
	suite_add_tcase(s, tc);
	return s;
}
