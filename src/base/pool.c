// The library's thread pool (pool.h). C99 + POSIX threads + GCC's __atomic builtins.
#define _POSIX_C_SOURCE 200809L

#include "base/pool.h"

#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdint.h>
#include <time.h>
#include <unistd.h>

#include "base/alloc.h"
#include "base/clock.h"

// How long a thread spins before it sleeps, ns. Measured on the 2-core development machine
// (docs/performance.md): the gap between two loops of a step is a few microseconds, between steps
// of vessel_flow tens; a longer spin keeps a thread on a core that the host (or its partner) wants,
// a shorter one puts it to sleep between the loops of one step, and each wake-up costs the caller a
// system call and the thread ~10-50 us before it takes a chunk (the caller takes them meanwhile).
#define POOL_SPIN_NS 30000
// Then, up to this long since the wait began, it polls between sched_yield() calls before it sleeps:
// on a core nobody else wants the yield returns at once, so a thread between two loops of a step is
// still awake when the next comes and no wake-up is paid (measured in a quiet window, 31k dam break,
// 2 threads: 169 ns per particle-step against 232 with the sleep after 30 us, OpenMP's long spin 183);
// on a core the host wants each yield hands it over, as a sleep would (with a busy host thread,
// 2 threads / 1 thread stayed 0.77-0.83; docs/performance.md).
#define POOL_YIELD_NS 500000

// The job word: the job's generation in the high bits, the next chunk to take in the low ones. One
// compare-and-swap takes a chunk of one job, so a thread that read an older job's word cannot take a
// chunk of the next (its swap fails once the generation moved on).
#define CLAIM_CHUNK_BITS 24
#define CLAIM_CHUNK_MASK ((UINT64_C(1) << CLAIM_CHUNK_BITS) - 1)

struct parallel_pool {
	// Written by the caller for each job, read by the threads (atomically: a thread late from the
	// previous job may read them while they change; it then fails to take a chunk and reads again).
	pool_chunk_fn *fn;
	void *context;
	int chunks;
	uint64_t claim;      // generation << CLAIM_CHUNK_BITS | next chunk
	unsigned done;       // chunks of the current job that have run
	int stop;            // set once, at destroy
	int active;          // a loop runs (a loop started from inside one of its chunks runs serially)
	int sleepers;        // threads asleep (or about to be) on `work`
	int caller_asleep;   // the caller sleeps (or is about to) on `finished`
	pthread_mutex_t lock; // only for the sleeps: never held while a chunk runs
	pthread_cond_t work;
	pthread_cond_t finished;
	int threads;
	pthread_t *thread;
	pid_t owner;
};

static void cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
	__builtin_ia32_pause();
#elif defined(__aarch64__)
	__asm__ __volatile__("yield");
#endif
}


// Spin until ready(pool, arg) holds, then yield-poll, until POOL_YIELD_NS have passed; 1 if it holds.
static int spin_until(parallel_pool *p, int (*ready)(parallel_pool *, uint64_t), uint64_t arg)
{
	uint64_t start = 0;
	int yielding = 0;
	for (unsigned k = 0;; ++k) {
		if (ready(p, arg))
			return 1;
		if (yielding)
			sched_yield();
		else
			cpu_relax();
		if (yielding || (k & 63) == 63) {
			uint64_t t = hsph__clock_ns();
			if (start == 0)
				start = t;
			else if (t - start > POOL_YIELD_NS)
				return 0;
			else if (t - start > POOL_SPIN_NS)
				yielding = 1;
		}
	}
}

static int job_posted(parallel_pool *p, uint64_t seen_generation)
{
	return __atomic_load_n(&p->stop, __ATOMIC_ACQUIRE) ||
	       (__atomic_load_n(&p->claim, __ATOMIC_SEQ_CST) >> CLAIM_CHUNK_BITS) != seen_generation;
}

static int job_done(parallel_pool *p, uint64_t chunks)
{
	return __atomic_load_n(&p->done, __ATOMIC_SEQ_CST) == chunks;
}

// Take and run chunks of job `generation` until none is left (or the job is no longer current).
static void take_chunks(parallel_pool *p, uint64_t generation)
{
	uint64_t v = __atomic_load_n(&p->claim, __ATOMIC_ACQUIRE);
	pool_chunk_fn *fn = __atomic_load_n(&p->fn, __ATOMIC_RELAXED);
	void *context = __atomic_load_n(&p->context, __ATOMIC_RELAXED);
	uint64_t chunks = (uint64_t)__atomic_load_n(&p->chunks, __ATOMIC_RELAXED);
	for (;;) {
		if ((v >> CLAIM_CHUNK_BITS) != generation || (v & CLAIM_CHUNK_MASK) >= chunks)
			return;
		if (!__atomic_compare_exchange_n(&p->claim, &v, v + 1, 0, __ATOMIC_ACQ_REL, __ATOMIC_ACQUIRE))
			continue;
		// The swap succeeded, so the job was still current and not complete (this chunk had not been
		// taken): fn, context and chunks read above are this job's.
		fn(context, (int)(v & CLAIM_CHUNK_MASK));
		if (__atomic_add_fetch(&p->done, 1, __ATOMIC_SEQ_CST) == chunks &&
		    __atomic_load_n(&p->caller_asleep, __ATOMIC_SEQ_CST)) {
			pthread_mutex_lock(&p->lock);
			pthread_cond_signal(&p->finished);
			pthread_mutex_unlock(&p->lock);
		}
		v = __atomic_load_n(&p->claim, __ATOMIC_ACQUIRE);
	}
}

static void *pool_thread(void *arg)
{
	parallel_pool *p = arg;
	uint64_t seen = 0; // generation 0 is the pool's empty first job
	for (;;) {
		if (!spin_until(p, job_posted, seen)) {
			pthread_mutex_lock(&p->lock);
			// sleepers before the job word (both sequentially consistent), against the caller's job
			// word before sleepers: one of the two sees the other, so a posted job is never slept through.
			__atomic_add_fetch(&p->sleepers, 1, __ATOMIC_SEQ_CST);
			while (!job_posted(p, seen))
				pthread_cond_wait(&p->work, &p->lock);
			__atomic_sub_fetch(&p->sleepers, 1, __ATOMIC_SEQ_CST);
			pthread_mutex_unlock(&p->lock);
		}
		if (__atomic_load_n(&p->stop, __ATOMIC_ACQUIRE))
			return NULL;
		uint64_t generation = __atomic_load_n(&p->claim, __ATOMIC_ACQUIRE) >> CLAIM_CHUNK_BITS;
		take_chunks(p, generation);
		seen = generation;
	}
}

parallel_pool *hsph__pool_create(int threads)
{
	if (threads < 1)
		return NULL;
	parallel_pool *p = hsph__mem_calloc(1, sizeof *p);
	if (p == NULL)
		return NULL;
	p->thread = hsph__mem_calloc((size_t)threads, sizeof *p->thread);
	if (p->thread == NULL || pthread_mutex_init(&p->lock, NULL) != 0) {
		hsph__mem_free(p->thread);
		hsph__mem_free(p);
		return NULL;
	}
	int work_ok = pthread_cond_init(&p->work, NULL) == 0;
	if (!work_ok || pthread_cond_init(&p->finished, NULL) != 0) {
		if (work_ok)
			pthread_cond_destroy(&p->work);
		pthread_mutex_destroy(&p->lock);
		hsph__mem_free(p->thread);
		hsph__mem_free(p);
		return NULL;
	}
	p->owner = getpid();
	// The threads block every signal: a host's handlers run on the host's own threads, as without the pool.
	sigset_t all, old;
	sigfillset(&all);
	pthread_sigmask(SIG_SETMASK, &all, &old);
	for (int t = 0; t < threads; ++t) {
		if (pthread_create(&p->thread[t], NULL, pool_thread, p) != 0)
			break;
		p->threads++;
	}
	pthread_sigmask(SIG_SETMASK, &old, NULL);
	if (p->threads == 0) {
		hsph__pool_destroy(p);
		return NULL;
	}
	return p;
}

int hsph__pool_threads(const parallel_pool *pool)
{
	return pool->threads;
}

int hsph__pool_is_ours(const parallel_pool *pool)
{
	return pool->owner == getpid();
}

void hsph__pool_run(parallel_pool *p, int chunks, pool_chunk_fn *fn, void *context)
{
	if (__atomic_exchange_n(&p->active, 1, __ATOMIC_ACQUIRE)) {
		// Called from a chunk of the running loop (no loop of the library does today; OpenMP ran
		// nested regions on one thread too): the job word is taken, so these chunks run here.
		for (int c = 0; c < chunks; ++c)
			fn(context, c);
		return;
	}
	// Every chunk of the previous job has run (the caller waited for them), so no thread can take one
	// of its chunks any more and none writes `done`: the fields are the caller's to rewrite.
	uint64_t generation = (__atomic_load_n(&p->claim, __ATOMIC_RELAXED) >> CLAIM_CHUNK_BITS) + 1;
	__atomic_store_n(&p->fn, fn, __ATOMIC_RELAXED);
	__atomic_store_n(&p->context, context, __ATOMIC_RELAXED);
	__atomic_store_n(&p->chunks, chunks, __ATOMIC_RELAXED);
	__atomic_store_n(&p->done, 0u, __ATOMIC_RELAXED);
	__atomic_store_n(&p->claim, generation << CLAIM_CHUNK_BITS, __ATOMIC_SEQ_CST);
	if (__atomic_load_n(&p->sleepers, __ATOMIC_SEQ_CST) > 0) {
		pthread_mutex_lock(&p->lock);
		pthread_cond_broadcast(&p->work);
		pthread_mutex_unlock(&p->lock);
	}
	take_chunks(p, generation);
	if (spin_until(p, job_done, (uint64_t)chunks)) {
		__atomic_store_n(&p->active, 0, __ATOMIC_RELEASE);
		return;
	}
	pthread_mutex_lock(&p->lock);
	// caller_asleep before done, against the last chunk's done before caller_asleep (take_chunks).
	__atomic_store_n(&p->caller_asleep, 1, __ATOMIC_SEQ_CST);
	while (!job_done(p, (uint64_t)chunks))
		pthread_cond_wait(&p->finished, &p->lock);
	__atomic_store_n(&p->caller_asleep, 0, __ATOMIC_SEQ_CST);
	pthread_mutex_unlock(&p->lock);
	__atomic_store_n(&p->active, 0, __ATOMIC_RELEASE);
}

void hsph__pool_destroy(parallel_pool *p)
{
	if (p == NULL)
		return;
	pthread_mutex_lock(&p->lock);
	__atomic_store_n(&p->stop, 1, __ATOMIC_SEQ_CST);
	pthread_cond_broadcast(&p->work);
	pthread_mutex_unlock(&p->lock);
	for (int t = 0; t < p->threads; ++t)
		pthread_join(p->thread[t], NULL);
	pthread_cond_destroy(&p->finished);
	pthread_cond_destroy(&p->work);
	pthread_mutex_destroy(&p->lock);
	hsph__mem_free(p->thread);
	hsph__mem_free(p);
}
