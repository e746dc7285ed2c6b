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

// Who runs the chunks: OpenMP threads (enqueue NULL) or the host's task system (host.h). `workers`
// fixes the chunking, so the results are the same whoever runs them.
typedef struct parallel_exec {
	int workers;
	void *(*enqueue)(void (*task)(size_t begin, size_t end, int worker, void *task_context), size_t count,
	                 size_t min_range, void *task_context, void *user);
	void (*finish)(void *handle, void *user);
	void *user;
} parallel_exec;

// Number of chunks a loop over `count` items is cut into with `workers` workers (at least 1).
int hsph__parallel_chunk_count(size_t count, int workers);

// Bounds of chunk `chunk` of `chunks`.
void hsph__parallel_chunk_bounds(size_t count, int chunks, int chunk, size_t *begin, size_t *end);

// Run fn over [0, count) in chunks: on exec->workers OpenMP threads (num_threads clause only; the
// process-wide OpenMP settings are never touched), or through the host's enqueue/finish. One chunk
// runs in the calling thread.
void hsph__parallel_for(const parallel_exec *exec, size_t count, parallel_range_fn *fn, void *context);

// OpenMP's default thread count (OMP_NUM_THREADS or the number of cores), read without changing it.
int hsph__parallel_default_workers(void);

#endif
