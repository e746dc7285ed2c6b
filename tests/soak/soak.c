// Soak test (issue 9): run a scene with sources and sinks for a long time and check that nothing
// drifts: the library's live heap (counted exactly through hsph_set_allocator), the process RSS, the
// particle bookkeeping, the particle count, and the finiteness of the state. tests/soak/README.md
// gives the tolerances and the numbers measured.
//
// A host: only the public headers, linked against the static library.
//
//   soak [--scene PATH] [--steps N] [--every N] [--threads N] [--csv PATH] [--quiet]
//
// Exit status 0 when every check passes, 1 when one fails, 2 on a usage or set-up error.
#define _POSIX_C_SOURCE 200809L

#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "hemosph/hemosph.h"
#include "hemosph/host.h"
#include "hemosph/mesh.h"
#include "hemosph/scene.h"
#include "hemosph/sources.h"

// ---------------------------------------------------------------------------------------------------
// Counting allocator. Each block carries a header with its size, so frees and reallocs are counted
// exactly. The header is as large as the strictest alignment malloc guarantees, so the pointer the
// library gets is aligned as malloc's would be. The counters are updated atomically: the library may
// allocate on worker threads.

typedef union block_header {
	size_t size;
	long double ld;
	long long ll;
	void *p;
	double d;
} block_header;

typedef struct alloc_counters {
	size_t live_bytes;
	size_t live_blocks;
	size_t peak_bytes;
	uint64_t calls;           // alloc + realloc calls
	uint64_t failures;        // frees of pointers the hook did not hand out (never expected)
} alloc_counters;

static alloc_counters counters;

static void count_add(size_t bytes, int blocks)
{
	size_t live = __atomic_add_fetch(&counters.live_bytes, bytes, __ATOMIC_RELAXED);
	if (blocks)
		__atomic_add_fetch(&counters.live_blocks, 1, __ATOMIC_RELAXED);
	size_t peak = __atomic_load_n(&counters.peak_bytes, __ATOMIC_RELAXED);
	while (live > peak &&
	       !__atomic_compare_exchange_n(&counters.peak_bytes, &peak, live, 1, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
	}
}

static void count_sub(size_t bytes, int blocks)
{
	__atomic_sub_fetch(&counters.live_bytes, bytes, __ATOMIC_RELAXED);
	if (blocks)
		__atomic_sub_fetch(&counters.live_blocks, 1, __ATOMIC_RELAXED);
}

static void *hook_alloc(size_t size, void *user)
{
	(void)user;
	block_header *h = malloc(sizeof *h + size);
	if (h == NULL)
		return NULL;
	h->size = size;
	__atomic_add_fetch(&counters.calls, 1, __ATOMIC_RELAXED);
	count_add(size, 1);
	return h + 1;
}

static void hook_free(void *ptr, void *user)
{
	(void)user;
	if (ptr == NULL)
		return;
	block_header *h = (block_header *)ptr - 1;
	count_sub(h->size, 1);
	free(h);
}

static void *hook_realloc(void *ptr, size_t size, void *user)
{
	if (ptr == NULL)
		return hook_alloc(size, user);
	block_header *h = (block_header *)ptr - 1;
	size_t old = h->size;
	block_header *g = realloc(h, sizeof *g + size);
	if (g == NULL)
		return NULL; // the old block stays valid and counted
	g->size = size;
	__atomic_add_fetch(&counters.calls, 1, __ATOMIC_RELAXED);
	if (size >= old)
		count_add(size - old, 0);
	else
		count_sub(old - size, 0);
	return g + 1;
}

static size_t live_bytes(void)
{
	return __atomic_load_n(&counters.live_bytes, __ATOMIC_RELAXED);
}

// Resident set size from /proc/self/statm (second field, in pages); 0 where unavailable.
static size_t rss_bytes(void)
{
	FILE *f = fopen("/proc/self/statm", "r");
	if (f == NULL)
		return 0;
	unsigned long size = 0, resident = 0;
	int n = fscanf(f, "%lu %lu", &size, &resident);
	fclose(f);
	long page = sysconf(_SC_PAGESIZE);
	return n == 2 && page > 0 ? (size_t)resident * (size_t)page : 0;
}

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

// ---------------------------------------------------------------------------------------------------

typedef struct sample {
	uint64_t step;
	double time;              // s, simulated
	size_t live_bytes, live_blocks, peak_bytes, rss;
	uint64_t alloc_calls;
	size_t particles;         // count of the particle view
	size_t particles_high;    // the largest particle count seen so far (capacity high-water mark)
	hsph_volume_stats volume; // all phases
} sample;

typedef struct options {
	const char *scene;
	uint64_t steps;
	uint64_t every;
	int threads;              // 0: the library's default
	const char *csv;
	int quiet;
} options;

static int parse_u64(const char *s, uint64_t lo, uint64_t hi, uint64_t *out)
{
	char *end;
	if (s == NULL || *s == '\0' || *s == '-')
		return -1;
	unsigned long long v = strtoull(s, &end, 10);
	if (*end != '\0' || v < lo || v > hi)
		return -1;
	*out = v;
	return 0;
}

static int parse_options(int argc, char **argv, options *o)
{
	o->scene = "scenes/vessel_flow.ini";
	o->steps = 100000;
	o->every = 0;
	o->threads = 0;
	o->csv = NULL;
	o->quiet = 0;
	const char *env = getenv("SOAK_STEPS");
	if (env != NULL && *env != '\0' && parse_u64(env, 1, UINT64_C(1000000000), &o->steps) != 0) {
		fprintf(stderr, "soak: SOAK_STEPS='%s' is not a step count in [1, 1e9]\n", env);
		return -1;
	}
	for (int i = 1; i < argc; ++i) {
		const char *a = argv[i];
		const char *v = i + 1 < argc ? argv[i + 1] : NULL;
		uint64_t n;
		if (strcmp(a, "--quiet") == 0) {
			o->quiet = 1;
			continue;
		}
		if (v == NULL) {
			fprintf(stderr, "soak: '%s' is not an option or needs a value\n", a);
			return -1;
		}
		++i;
		if (strcmp(a, "--scene") == 0) {
			o->scene = v;
		} else if (strcmp(a, "--csv") == 0) {
			o->csv = v;
		} else if (strcmp(a, "--steps") == 0 && parse_u64(v, 1, UINT64_C(1000000000), &n) == 0) {
			o->steps = n;
		} else if (strcmp(a, "--every") == 0 && parse_u64(v, 1, UINT64_C(1000000000), &n) == 0) {
			o->every = n;
		} else if (strcmp(a, "--threads") == 0 && parse_u64(v, 0, 1024, &n) == 0) {
			o->threads = (int)n;
		} else {
			fprintf(stderr, "soak: bad option '%s %s'\n", a, v);
			return -1;
		}
	}
	if (o->every == 0)
		o->every = o->steps >= 400 ? o->steps / 200 : 1; // ~200 samples
	return 0;
}

// Count of non-finite particle positions/velocities and mesh node positions.
static size_t count_non_finite(const hsph_world *world, size_t *particles_out)
{
	size_t bad = 0;
	hsph_particle_view v;
	memset(&v, 0, sizeof v);
	if (hsph_world_get_particles(world, &v, sizeof v) != HSPH_OK)
		return (size_t)-1;
	for (size_t i = 0; i < v.count; ++i) {
		float s = v.x[i] + v.y[i] + v.z[i] + v.vx[i] + v.vy[i] + v.vz[i];
		if (!isfinite(s) || !isfinite(v.x[i]) || !isfinite(v.y[i]) || !isfinite(v.z[i]))
			++bad;
	}
	*particles_out = v.count;
	for (size_t k = 0; k < hsph_world_mesh_count(world); ++k) {
		hsph_mesh_view m;
		if (hsph_mesh_get_view(world, hsph_world_mesh_at(world, k), &m, sizeof m) != HSPH_OK)
			return (size_t)-1;
		for (size_t j = 0; j < 3 * m.node_count; ++j)
			if (!isfinite(m.positions[j]))
				++bad;
	}
	return bad;
}

static double mean_particles(const sample *s, size_t from, size_t to)
{
	double sum = 0.0;
	for (size_t i = from; i < to; ++i)
		sum += (double)s[i].particles;
	return to > from ? sum / (double)(to - from) : 0.0;
}

#define MIB (1024.0 * 1024.0)

int main(int argc, char **argv)
{
	options o;
	if (parse_options(argc, argv, &o) != 0)
		return 2;

	// Before anything allocates: the library must never free a block the hook did not allocate.
	hsph_allocator hook = { hook_alloc, hook_realloc, hook_free, NULL };
	if (hsph_set_allocator(&hook) != HSPH_OK) {
		fprintf(stderr, "soak: hsph_set_allocator failed\n");
		return 2;
	}

	char error[1024] = "";
	hsph_scene *scene = NULL;
	hsph_world *world = NULL;
	if (hsph_scene_load(o.scene, &scene, error, sizeof error) != HSPH_OK) {
		fprintf(stderr, "soak: %s\n", error);
		return 2;
	}
	if (hsph_scene_create_world(scene, &world, error, sizeof error) != HSPH_OK) {
		fprintf(stderr, "soak: %s\n", error);
		hsph_scene_destroy(scene);
		return 2;
	}
	hsph_run_settings settings;
	memset(&settings, 0, sizeof settings);
	hsph_scene_get_run_settings(scene, &settings, sizeof settings);
	hsph_scene_destroy(scene);
	if (o.threads > 0 && hsph_world_set_num_threads(world, o.threads) != HSPH_OK) {
		fprintf(stderr, "soak: %s\n", hsph_world_last_error(world));
		hsph_world_destroy(world);
		return 2;
	}
	const double dt = settings.dt > 0.0 ? settings.dt : HSPH_DT_AUTO;

	size_t max_samples = (size_t)(o.steps / o.every) + 2;
	sample *samples = calloc(max_samples, sizeof *samples);
	if (samples == NULL) {
		fprintf(stderr, "soak: out of memory\n");
		hsph_world_destroy(world);
		return 2;
	}
	FILE *csv = NULL;
	if (o.csv != NULL) {
		if ((csv = fopen(o.csv, "w")) == NULL) {
			perror(o.csv);
			free(samples);
			hsph_world_destroy(world);
			return 2;
		}
		fprintf(csv, "step,time,live_bytes,live_blocks,peak_bytes,rss_bytes,alloc_calls,particles,particles_high,"
		             "initial,emitted,outlet,suction,host_removed,present\n");
	}

	int failed = 0;
	size_t n = 0, high = 0, bookkeeping_errors = 0, non_finite_total = 0;
	hsph_result step_error = HSPH_OK;
	uint64_t steps = 0;
	double wall0 = now_s();
	if (!o.quiet)
		printf("soak: %s, %" PRIu64 " steps, a sample every %" PRIu64 "\n", o.scene, o.steps, o.every);
	for (;;) {
		if (steps % o.every == 0 || steps == o.steps) {
			sample *s = &samples[n++];
			memset(s, 0, sizeof *s);
			s->step = steps;
			s->time = hsph_world_time(world);
			size_t nf = count_non_finite(world, &s->particles);
			if (nf != 0) {
				fprintf(stderr, "soak: step %" PRIu64 ": %zu non-finite particle or node values\n", steps, nf);
				non_finite_total += nf;
			}
			if (s->particles > high)
				high = s->particles;
			s->particles_high = high;
			s->live_bytes = live_bytes();
			s->live_blocks = __atomic_load_n(&counters.live_blocks, __ATOMIC_RELAXED);
			s->peak_bytes = __atomic_load_n(&counters.peak_bytes, __ATOMIC_RELAXED);
			s->alloc_calls = __atomic_load_n(&counters.calls, __ATOMIC_RELAXED);
			s->rss = rss_bytes();
			if (hsph_world_get_volume_stats(world, HSPH_ALL_PHASES, &s->volume, sizeof s->volume) != HSPH_OK) {
				fprintf(stderr, "soak: hsph_world_get_volume_stats: %s\n", hsph_world_last_error(world));
				++bookkeeping_errors;
			}
			const hsph_volume_stats *v = &s->volume;
			uint64_t in = v->initial_particles + v->emitted_particles;
			uint64_t out = v->present_particles + v->outlet_particles + v->suction_particles + v->host_removed_particles;
			if (in != out || v->present_particles != s->particles) {
				fprintf(stderr,
				        "soak: step %" PRIu64 ": bookkeeping: initial %" PRIu64 " + emitted %" PRIu64 " = %" PRIu64
				        " but present %" PRIu64 " + outlet %" PRIu64 " + suction %" PRIu64 " + host %" PRIu64
				        " = %" PRIu64 " (view: %zu particles)\n",
				        steps, v->initial_particles, v->emitted_particles, in, v->present_particles,
				        v->outlet_particles, v->suction_particles, v->host_removed_particles, out, s->particles);
				++bookkeeping_errors;
			}
			if (csv != NULL) {
				fprintf(csv,
				        "%" PRIu64 ",%.9g,%zu,%zu,%zu,%zu,%" PRIu64 ",%zu,%zu,%" PRIu64 ",%" PRIu64 ",%" PRIu64 ",%" PRIu64
				        ",%" PRIu64 ",%" PRIu64 "\n",
				        s->step, s->time, s->live_bytes, s->live_blocks, s->peak_bytes, s->rss, s->alloc_calls,
				        s->particles, s->particles_high, v->initial_particles, v->emitted_particles,
				        v->outlet_particles, v->suction_particles, v->host_removed_particles, v->present_particles);
				fflush(csv); // a long run can be watched (and a killed one still leaves its samples)
			}
			if (!o.quiet && (n % 20 == 1 || steps == o.steps)) {
				printf("  step %8" PRIu64 "  t %8.4f s  particles %5zu  live %8.3f MiB (%6zu blocks)  rss %7.2f MiB"
				       "  %6.1f s\n",
				       steps, s->time, s->particles, (double)s->live_bytes / MIB, s->live_blocks,
				       (double)s->rss / MIB, now_s() - wall0);
				fflush(stdout);
			}
		}
		if (steps == o.steps || step_error != HSPH_OK)
			break;
		hsph_result r = hsph_world_step(world, dt);
		if (r != HSPH_OK) {
			fprintf(stderr, "soak: step %" PRIu64 " at t = %.9g s failed (%s): %s\n", steps, hsph_world_time(world),
			        hsph_result_string(r), hsph_world_last_error(world));
			step_error = r;
			break;
		}
		++steps;
	}
	double wall = now_s() - wall0;

	// ---- the checks ----
	// Warm-up: the first 10% of the steps (at least one sample). Reference: the first sample after it.
	size_t w = 0;
	while (w + 1 < n && samples[w].step < o.steps / 10)
		++w;
	const sample *ref = &samples[w], *last = &samples[n - 1];
	size_t live_max = 0, rss_max = 0, rss_min = SIZE_MAX, changes = 0;
	for (size_t i = w; i < n; ++i) {
		if (samples[i].live_bytes > live_max)
			live_max = samples[i].live_bytes;
		if (samples[i].rss > rss_max)
			rss_max = samples[i].rss;
		if (samples[i].rss < rss_min)
			rss_min = samples[i].rss;
		if (i > w && samples[i].live_bytes != samples[i - 1].live_bytes)
			++changes;
	}

	// (a) The library's buffers only grow to high-water marks (capacity doubling), so after the
	// warm-up the live heap may grow only while the particle high-water mark rises. Bound: 1 MiB or 5%
	// of the reference, whichever is larger; when the high-water mark did rise after the warm-up, the
	// bytes per high-water particle may at most double (one more doubling of every particle array).
	double live_slack = fmax(1.0 * MIB, 0.05 * (double)ref->live_bytes);
	double live_bound = (double)ref->live_bytes + live_slack;
	int high_grew = last->particles_high > ref->particles_high;
	if (high_grew)
		live_bound = fmax(live_bound, 2.0 * (double)ref->live_bytes * (double)last->particles_high /
		                                  (double)(ref->particles_high ? ref->particles_high : 1));
	int ok_live = (double)live_max <= live_bound;

	// (b) RSS: flat after the warm-up within 4 MiB or 10% of the reference, whichever is larger (malloc
	// keeps freed pages and maps arenas per thread, so RSS is coarser than the exact live count), on
	// top of what the live heap itself grew by (the growth that (a) accepted).
	double rss_slack = fmax(4.0 * MIB, 0.10 * (double)ref->rss);
	double heap_growth = live_max > ref->live_bytes ? (double)(live_max - ref->live_bytes) : 0.0;
	int ok_rss = ref->rss == 0 || (double)rss_max <= (double)ref->rss + heap_growth + rss_slack;

	// (c) bookkeeping at every sample (counted above).
	int ok_book = bookkeeping_errors == 0;

	// (d) particle count: the mean over the last quarter of the samples against the second quarter.
	size_t q = n / 4;
	double mean2 = q > 0 ? mean_particles(samples, q, 2 * q) : (double)last->particles;
	double mean4 = q > 0 ? mean_particles(samples, n - q, n) : (double)last->particles;
	double drift = mean2 > 0.0 ? (mean4 - mean2) / mean2 : 0.0;
	size_t pmin = SIZE_MAX, pmax = 0;
	for (size_t i = w; i < n; ++i) {
		if (samples[i].particles < pmin)
			pmin = samples[i].particles;
		if (samples[i].particles > pmax)
			pmax = samples[i].particles;
	}
	const double drift_tolerance = 0.10;
	int ok_count = fabs(drift) <= drift_tolerance && last->particles > 0;

	// (e) every step succeeded and the state stayed finite.
	int ok_state = step_error == HSPH_OK && non_finite_total == 0 && steps == o.steps;

	failed = !(ok_live && ok_rss && ok_book && ok_count && ok_state);
	const hsph_volume_stats *v = &last->volume;
	printf("\nsoak summary: %s, %" PRIu64 " of %" PRIu64 " steps, t = %.4f s simulated, %.1f s wall (%.2f ms/step), "
	       "%zu samples, warm-up until step %" PRIu64 "\n",
	       o.scene, steps, o.steps, last->time, wall, steps ? 1e3 * wall / (double)steps : 0.0, n, ref->step);
	printf("  %-34s %-44s %s\n", "check", "measured", "result");
	char m[128];
	snprintf(m, sizeof m, "%.3f -> max %.3f MiB (+%.1f KiB, bound +%.1f KiB)", (double)ref->live_bytes / MIB,
	         (double)live_max / MIB, ((double)live_max - (double)ref->live_bytes) / 1024.0,
	         (live_bound - (double)ref->live_bytes) / 1024.0);
	printf("  %-34s %-44s %s\n", "(a) live heap after warm-up", m, ok_live ? "ok" : "FAIL");
	snprintf(m, sizeof m, "%zu changes in %zu samples; peak %.3f MiB; %zu blocks; %.0f B per high-water particle",
	         changes, n - w, (double)last->peak_bytes / MIB, last->live_blocks,
	         (double)live_max / (double)(last->particles_high ? last->particles_high : 1));
	printf("  %-34s %-44s\n", "    live heap detail", m);
	snprintf(m, sizeof m, "%.2f -> [%.2f, %.2f] MiB (bound +%.2f MiB)", (double)ref->rss / MIB, (double)rss_min / MIB,
	         (double)rss_max / MIB, (heap_growth + rss_slack) / MIB);
	printf("  %-34s %-44s %s\n", "(b) RSS after warm-up", m, ok_rss ? "ok" : "FAIL");
	snprintf(m, sizeof m, "%" PRIu64 " + %" PRIu64 " = %" PRIu64 " + %" PRIu64 " + %" PRIu64 " + %" PRIu64,
	         v->initial_particles, v->emitted_particles, v->present_particles, v->outlet_particles,
	         v->suction_particles, v->host_removed_particles);
	printf("  %-34s %-44s %s\n", "(c) init+emit = present+removed", m, ok_book ? "ok" : "FAIL");
	snprintf(m, sizeof m, "%zu errors in %zu samples", bookkeeping_errors, n);
	printf("  %-34s %-44s\n", "    at every sample", m);
	snprintf(m, sizeof m, "Q2 %.1f, Q4 %.1f (%+.2f%%, bound %.0f%%)", mean2, mean4, 100.0 * drift,
	         100.0 * drift_tolerance);
	printf("  %-34s %-44s %s\n", "(d) particle count drift", m, ok_count ? "ok" : "FAIL");
	snprintf(m, sizeof m, "range [%zu, %zu] after warm-up, high-water %zu", pmin, pmax, last->particles_high);
	printf("  %-34s %-44s\n", "    particle count", m);
	snprintf(m, sizeof m, "%s; %zu non-finite values", step_error == HSPH_OK ? "all steps ok" : hsph_result_string(step_error),
	         non_finite_total);
	printf("  %-34s %-44s %s\n", "(e) steps and finite state", m, ok_state ? "ok" : "FAIL");
	double steps_after = (double)(last->step - ref->step);
	snprintf(m, sizeof m, "%.1f allocations per step after warm-up",
	         steps_after > 0 ? (double)(last->alloc_calls - ref->alloc_calls) / steps_after : 0.0);
	printf("  %-34s %-44s\n", "    allocation churn", m);
	printf("soak: %s\n", failed ? "FAILED" : "passed");

	if (csv != NULL && fclose(csv) != 0) {
		perror(o.csv);
		failed = 1;
	}
	free(samples);
	hsph_world_destroy(world);
	// After destroy, the library must hold nothing.
	if (live_bytes() != 0) {
		fprintf(stderr, "soak: %zu bytes in %zu blocks still allocated after hsph_world_destroy\n", live_bytes(),
		        __atomic_load_n(&counters.live_blocks, __ATOMIC_RELAXED));
		failed = 1;
	}
	return failed ? 1 : 0;
}
