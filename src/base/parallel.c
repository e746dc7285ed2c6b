#include "base/parallel.h"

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
#ifdef _OPENMP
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
