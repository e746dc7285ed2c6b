// The library's own threads: a pool per world that runs the chunks of one parallel loop at a time
// (parallel.c), made for a host that shares its cores with the library (docs/performance.md,
// "Threads that share the cores").
//
// The caller of a loop is one of the runners: it publishes the job, then takes chunks itself, as the
// pool's threads do, from one atomic counter, until none is left, and then waits for the chunks that
// others took. A thread that lost its core therefore delays only the chunk it is running: the chunks
// it has not taken are run by whoever is awake, the caller included, so a loop never waits for a
// thread to be scheduled just to start. Which thread runs a chunk varies; what a chunk computes does
// not (parallel.h), so results are the same.
//
// Waiting is a short spin (POOL_SPIN_NS, tens of microseconds: the gap between two loops of a step
// is shorter, so a step's loops find their threads awake), then polls between sched_yield() calls
// (POOL_YIELD_NS, 0.5 ms: longer gaps, a step's serial parts, without a wake-up; the yield gives the
// core to anyone else who wants it), then a sleep on a condition variable, both for a pool thread
// that waits for work and for the caller that waits for the chunks. The spin is bounded in time, so a
// thread never burns more than that of a core its partner needs.
//
// POSIX threads only; parallel.c keeps OpenMP for the build without them (HSPH_PARALLEL_OPENMP).
#ifndef HSPH_POOL_H
#define HSPH_POOL_H

typedef struct parallel_pool parallel_pool;

typedef void pool_chunk_fn(void *context, int chunk);

// A pool with `threads` threads besides the caller (>= 1): NULL when out of memory or when not one
// thread could be started. The threads start now and sleep once their spin is over.
parallel_pool *hsph__pool_create(int threads);

// Threads of the pool besides the caller.
int hsph__pool_threads(const parallel_pool *pool);

// Whether the pool was created by this process: after fork() its threads exist only in the parent,
// so the child must neither use nor join them (parallel.c then abandons the pool and makes another).
int hsph__pool_is_ours(const parallel_pool *pool);

// Run fn(context, c) for every c in [0, chunks), each exactly once, on the pool's threads and the
// calling thread; returns when all have run (and everything they wrote is visible to the caller).
// One loop at a time per pool: the caller is the world's stepping thread.
void hsph__pool_run(parallel_pool *pool, int chunks, pool_chunk_fn *fn, void *context);

// Stop and join the threads, free the pool. NULL is a no-op.
void hsph__pool_destroy(parallel_pool *pool);

#endif
