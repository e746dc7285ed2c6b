// The one place where loops are spread over threads.
//
// A loop over `count` items is cut into chunks whose boundaries are multiples of PARALLEL_BLOCK
// items, one chunk per worker. Each item is processed by exactly one chunk, and the work for an item
// never depends on which chunk or thread ran it (gather, not scatter), so results are bitwise the
// same for any thread count. Per-block partial sums (see stats in integrator.c) are combined in block
// order for the same reason.
#ifndef HSPH_PARALLEL_H
#define HSPH_PARALLEL_H

#include <stddef.h>

#define PARALLEL_BLOCK 256

// Per-chunk state that a chunk updates item by item (maxima, counts) ends with this much padding, so
// that the hot fields of two chunks never share a cache line: one shared line made each of 2 threads
// ~1.5x slower per particle in the force pass (docs/performance.md).
#define PARALLEL_CACHE_LINE 64

typedef void parallel_range_fn(void *context, size_t begin, size_t end, int chunk);

struct parallel_pool;

// Who runs the chunks: the library's own threads (enqueue NULL: the world's pool, pool.h, or OpenMP
// threads in the HSPH_PARALLEL_OPENMP build) or the host's task system (host.h). `workers` fixes the
// chunking, so the results are the same whoever runs them.
typedef struct parallel_exec {
	int workers;
	// The library's threads, started by the first loop that has more than one chunk to run (never
	// before: Check forks a child per test, and no process may fork with them running, STYLE.md) and
	// stopped by hsph__parallel_exec_release. NULL until then (the world is zeroed at creation).
	struct parallel_pool *pool;
	void *(*enqueue)(void (*task)(size_t begin, size_t end, int worker, void *task_context), size_t count,
	                 size_t min_range, void *task_context, void *user);
	void (*finish)(void *handle, void *user);
	void *user;
} parallel_exec;

// Number of chunks a loop over `count` items is cut into with `workers` workers (at least 1).
int hsph__parallel_chunk_count(size_t count, int workers);

// Bounds of chunk `chunk` of `chunks`.
void hsph__parallel_chunk_bounds(size_t count, int chunks, int chunk, size_t *begin, size_t *end);

// Run fn over [0, count) in chunks: on the world's pool of exec->workers - 1 threads and the calling
// thread (pool.h; started here on first use), on exec->workers OpenMP threads in the
// HSPH_PARALLEL_OPENMP build (num_threads clause only; the process-wide OpenMP settings are never
// touched), or through the host's enqueue/finish. The calling thread runs chunks too. Where the pool
// cannot be started (no memory, no threads) the chunks run one after another in the calling thread:
// the same results.
void hsph__parallel_for(const parallel_exec *exec, size_t count, parallel_range_fn *fn, void *context);

// Stop and join the library's threads of this exec (world destroy); the next loop would start them again.
void hsph__parallel_exec_release(parallel_exec *exec);

// OpenMP's default thread count (OMP_NUM_THREADS or the number of cores), read without changing it.
int hsph__parallel_default_workers(void);

#endif
