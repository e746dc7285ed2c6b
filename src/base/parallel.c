#include "base/parallel.h"

// Who runs the chunks when the host has no task system: the library's pool (pool.h) where POSIX
// threads are, OpenMP otherwise or when built with -DHSPH_PARALLEL_OPENMP (make PARALLEL=openmp).
// The pool is the default because libgomp's threads spin at its barriers (up to GOMP_SPINCOUNT,
// milliseconds) while their partner has lost its core to the host, which made 2 threads 2-10x slower
// than 1 on a shared 2-core machine; the only cure there is OMP_WAIT_POLICY, process-wide and an
// environment variable (docs/performance.md, "Threads that share the cores").
#if !defined(HSPH_PARALLEL_OPENMP) && (defined(__unix__) || defined(__APPLE__))
#define PARALLEL_POOL 1
#include "base/pool.h"
#else
#define PARALLEL_POOL 0
#endif

#ifdef _OPENMP
#include <omp.h>
#endif

int hsph__parallel_chunk_count(size_t count, int workers)
{
	size_t blocks = (count + PARALLEL_BLOCK - 1) / PARALLEL_BLOCK;
	if (workers < 1)
		workers = 1;
	if (blocks < (size_t)workers)
		return blocks > 0 ? (int)blocks : 1;
	return workers;
}

void hsph__parallel_chunk_bounds(size_t count, int chunks, int chunk, size_t *begin, size_t *end)
{
	size_t blocks = (count + PARALLEL_BLOCK - 1) / PARALLEL_BLOCK;
	size_t b0 = blocks * (size_t)chunk / (size_t)chunks;
	size_t b1 = blocks * (size_t)(chunk + 1) / (size_t)chunks;
	*begin = b0 * PARALLEL_BLOCK < count ? b0 * PARALLEL_BLOCK : count;
	*end = b1 * PARALLEL_BLOCK < count ? b1 * PARALLEL_BLOCK : count;
}

typedef struct host_job {
	parallel_range_fn *fn;
	void *context;
	size_t count;
	int chunks;
} host_job;

// A range of chunks, as the host's task system hands it out.
static void run_chunks(size_t begin, size_t end, int worker, void *task_context)
{
	(void)worker;
	const host_job *job = task_context;
	for (size_t c = begin; c < end; ++c) {
		size_t b, e;
		hsph__parallel_chunk_bounds(job->count, job->chunks, (int)c, &b, &e);
		job->fn(job->context, b, e, (int)c);
	}
}

#if PARALLEL_POOL
static void run_chunk(void *task_context, int chunk)
{
	const host_job *job = task_context;
	size_t b, e;
	hsph__parallel_chunk_bounds(job->count, job->chunks, chunk, &b, &e);
	job->fn(job->context, b, e, chunk);
}

// The exec's pool, with workers - 1 threads, started now if it is not yet. The exec is the world's
// (never a const object: the const of hsph__parallel_for is for the loops' callers, which only read
// the exec); only the stepping thread gets here, one loop at a time.
static parallel_pool *exec_pool(parallel_exec *exec)
{
	parallel_pool *pool = exec->pool;
	if (pool != NULL && !hsph__pool_is_ours(pool)) {
		// A child after fork(): the threads are the parent's. Their pool is left as it is (its locks
		// may be held by threads that do not exist here) and this process starts its own.
		pool = exec->pool = NULL;
	}
	if (pool != NULL && hsph__pool_threads(pool) != exec->workers - 1) {
		hsph__pool_destroy(pool); // the thread count changed (hsph_world_set_num_threads)
		pool = exec->pool = NULL;
	}
	if (pool == NULL)
		pool = exec->pool = hsph__pool_create(exec->workers - 1);
	return pool;
}
#endif

void hsph__parallel_exec_release(parallel_exec *exec)
{
#if PARALLEL_POOL
	if (exec->pool != NULL && hsph__pool_is_ours(exec->pool))
		hsph__pool_destroy(exec->pool);
#endif
	exec->pool = NULL;
}

void hsph__parallel_for(const parallel_exec *exec, size_t count, parallel_range_fn *fn, void *context)
{
	int chunks = hsph__parallel_chunk_count(count, exec->workers);
	if (chunks == 1) {
		fn(context, 0, count, 0);
		return;
	}
	if (exec->enqueue != NULL) {
		host_job job = { fn, context, count, chunks };
		void *handle = exec->enqueue(run_chunks, (size_t)chunks, 1, &job, exec->user);
		if (handle != NULL && exec->finish != NULL)
			exec->finish(handle, exec->user);
		return;
	}
#if PARALLEL_POOL
	parallel_pool *pool = exec_pool((parallel_exec *)exec);
	if (pool != NULL) {
		host_job job = { fn, context, count, chunks };
		hsph__pool_run(pool, chunks, run_chunk, &job);
		return;
	}
#elif defined(_OPENMP)
#pragma omp parallel for num_threads(chunks) schedule(static, 1)
#endif
	for (int c = 0; c < chunks; ++c) {
		size_t begin, end;
		hsph__parallel_chunk_bounds(count, chunks, c, &begin, &end);
		fn(context, begin, end, c);
	}
}

int hsph__parallel_default_workers(void)
{
#ifdef _OPENMP
	return omp_get_max_threads();
#else
	return 1;
#endif
}
