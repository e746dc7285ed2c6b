// hemosph bench, section realtime: can the trainer scenes run in real time, and how evenly?
//
// Issue 19 asks for the real-time factor (simulated seconds per wall second), dt, the solver's
// iterations per step and the ms of each phase, for each scene, solver and thread count; issue 20
// (part 2) for the spread of the step's and the frame's wall time. One run of a scene gives both
// tables' rows:
// - the world is built from the scene file through the public scene API, with the solver set in the
//   scene's text (the public API gives the scene's definition read-only; see with_solver()), and its
//   thread count set with hsph_world_set_num_threads(), as `hemosph run --threads` does;
// - it is stepped, untimed, through `warmup_time` seconds of simulated time (the first steps grow
//   the buffers and start the threads), then through `sim_time` seconds, frame by frame, as a host
//   at 60 Hz would: each frame advances the world to the next 1/60 s of simulated time with
//   hsph_world_step_toward() (the adaptive step, shortened to land on the frame's end, as
//   hsph_world_advance() does; a scene with a fixed dt takes its dt, the last one of a frame shortened);
// - each step is timed with the bench's clock around the call (the host's view: it holds the
//   library's hsph_step_stats.wall_ms and the step callbacks); a frame's wall time is the sum of its
//   steps', i.e. what the host waits for to advance one 60 Hz frame of simulated time. A last frame
//   shorter than 1/60 s (sim_time not a multiple) counts in the step statistics, not in the frames'.
// So wall = the sum of the timed steps, RTF = simulated / wall, and ms per step = wall / steps:
// RTF = mean dt / (ms per step) exactly, which the CLI test checks on the printed numbers.
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "bench.h"
#include "cli.h"
#include "hemosph/scene.h"

#define FRAME_S (1.0 / 60.0)
#define FRAME_BUDGET_MS (1000.0 / 60.0)
#define LABEL_SIZE 64
#define MESSAGE_SIZE 1024

typedef enum row_status { ROW_OK, ROW_UNSUPPORTED, ROW_FAILED, ROW_MISSING } row_status;

// One scene x solver x thread count. Means are per step unless named otherwise.
typedef struct rt_row {
	char label[LABEL_SIZE];
	int solver;
	unsigned threads;
	row_status status;
	char message[MESSAGE_SIZE]; // the library's message for the rows that were not measured
	uint32_t particles;         // at the end
	uint64_t steps;
	uint64_t capped;            // steps with solver_capped set: a dfsph solve stopped before its tolerance
	double sim_s, wall_s, rtf, dt_mean;
	double density_iterations, divergence_iterations;
	double step_ms;
	hsph_cli_bench_phases phases;
	double step_p50, step_p99, step_max;
	double cpu_p50, cpu_p99, cpu_max; // the calling thread's CPU time per step (see print_cpu_row)
	size_t frames, frames_over;
	double frame_p50, frame_p99, frame_max, frame_mean;
} rt_row;

const char hsph_cli_realtime_csv_header[] =
    "scene,solver,threads,status,particles,steps,sim_s,wall_s,rtf,dt_mean_s,density_iterations,"
    "divergence_iterations,capped_steps,step_ms,grid_ms,density_ms,forces_ms,integrate_ms,fem_ms,sources_ms,"
    "coupling_ms,step_p50_ms,step_p99_ms,step_max_ms,frames,frame_mean_ms,frame_p50_ms,frame_p99_ms,frame_max_ms,"
    "frames_over_budget,cpu_p50_ms,cpu_p99_ms,cpu_max_ms,message\n";

static const char *solver_name(int solver)
{
	return solver == HSPH_SOLVER_DFSPH ? "dfsph" : "wcsph";
}

// A growing array of doubles (ms of each step, of each frame).
typedef struct sample_list {
	double *v;
	size_t count, capacity;
} sample_list;

static int samples_push(sample_list *s, double x)
{
	if (s->count == s->capacity) {
		size_t cap = s->capacity ? 2 * s->capacity : 1024;
		double *v = realloc(s->v, cap * sizeof *v);
		if (v == NULL)
			return -1;
		s->v = v;
		s->capacity = cap;
	}
	s->v[s->count++] = x;
	return 0;
}

// Nearest-rank percentile of sorted values: the smallest value with at least p of them at or below it.
static double percentile(const double *sorted, size_t n, double p)
{
	if (n == 0)
		return 0.0;
	double rank = ceil(p * (double)n);
	size_t k = rank < 1.0 ? 0 : (size_t)rank - 1;
	return sorted[k < n ? k : n - 1];
}

// The scene's text with `solver = WORD` in its [simulation] section. The public scene API hands out
// the parsed definition read-only (hsph_scene_world_def), so the override goes in before parsing,
// through hsph_scene_parse(), under the file's own name (messages and relative paths stay the file's):
// an existing `solver` key of the section is replaced; else the key takes the place of the section's
// first blank or comment-only line, so that the line numbers of the library's messages are still
// those of the file; else it goes right after the section's header, and *inserted_line is the line
// it became (the lines below it move down by one; 0 otherwise); a scene without a [simulation]
// section gets one appended. Returns a malloc'ed text.
static char *with_solver(const char *text, size_t n, const char *word, size_t *out_n, int *inserted_line)
{
	size_t header_end = SIZE_MAX, key_b = SIZE_MAX, key_e = 0, blank_b = SIZE_MAX, blank_e = 0;
	int in_simulation = 0, line = 0, header_line = 0;
	for (size_t b = 0; b < n; ++line) {
		const char *nl = memchr(text + b, '\n', n - b);
		size_t e = nl ? (size_t)(nl - text) : n, next = nl ? e + 1 : n;
		size_t s = b;
		while (s < e && (text[s] == ' ' || text[s] == '\t'))
			++s;
		size_t t = e;
		while (t > s && (text[t - 1] == ' ' || text[t - 1] == '\t' || text[t - 1] == '\r'))
			--t;
		if (s < t && text[s] == '[') {
			size_t k = s + 1;
			while (k < t && (text[k] == ' ' || text[k] == '\t'))
				++k;
			size_t kind = k;
			while (k < t && text[k] != ']' && text[k] != ' ' && text[k] != '\t')
				++k;
			in_simulation = k - kind == 10 && memcmp(text + kind, "simulation", 10) == 0;
			if (in_simulation && header_end == SIZE_MAX)
				header_end = next, header_line = line + 1;
		} else if (in_simulation && (s == t || text[s] == ';' || text[s] == '#')) {
			if (blank_b == SIZE_MAX)
				blank_b = b, blank_e = e;
		} else if (in_simulation) {
			size_t k = s;
			while (k < t && text[k] != '=' && text[k] != ':')
				++k;
			while (k > s && (text[k - 1] == ' ' || text[k - 1] == '\t'))
				--k;
			if (k - s == 6 && memcmp(text + s, "solver", 6) == 0)
				key_b = b, key_e = e;
		}
		b = next;
	}
	char key[64];
	size_t add = (size_t)snprintf(key, sizeof key, "solver = %s", word);
	// What goes before and after the key where it replaces text[cut_b, cut_e).
	const char *before = "", *after = "";
	size_t cut_b = n, cut_e = n;
	*inserted_line = 0;
	if (key_b != SIZE_MAX) {
		cut_b = key_b, cut_e = key_e;
	} else if (blank_b != SIZE_MAX) {
		cut_b = blank_b, cut_e = blank_e;
	} else if (header_end != SIZE_MAX) {
		cut_b = cut_e = header_end;
		*inserted_line = header_line + 1;
		// A header on the last line without a line ending needs one before the key instead.
		if (header_end == n && n > 0 && text[n - 1] != '\n')
			before = "\n";
		else
			after = "\n";
	} else {
		before = n > 0 && text[n - 1] != '\n' ? "\n[simulation]\n" : "[simulation]\n";
		after = "\n";
	}
	size_t nb = strlen(before), na = strlen(after);
	char *out = malloc(n - (cut_e - cut_b) + nb + add + na + 1);
	if (out == NULL)
		return NULL;
	size_t m = 0;
	memcpy(out, text, cut_b);
	m += cut_b;
	memcpy(out + m, before, nb);
	m += nb;
	memcpy(out + m, key, add);
	m += add;
	memcpy(out + m, after, na);
	m += na;
	memcpy(out + m, text + cut_e, n - cut_e);
	m += n - cut_e;
	*out_n = m;
	return out;
}

// The whole file, malloc'ed; NULL with errno set.
static char *read_text(const char *path, size_t *out_n)
{
	FILE *f = fopen(path, "rb");
	if (f == NULL)
		return NULL;
	size_t n = 0, cap = 4096;
	char *text = malloc(cap);
	while (text != NULL) {
		n += fread(text + n, 1, cap - n, f);
		if (n < cap || cap >= (8u << 20)) // 8 MiB: far above the parser's own limit, which then says so
			break;
		char *grown = realloc(text, 2 * cap);
		if (grown == NULL) {
			free(text);
			text = NULL;
			errno = ENOMEM;
			break;
		}
		text = grown;
		cap *= 2;
	}
	int bad = text != NULL && ferror(f);
	fclose(f);
	if (bad) {
		free(text);
		errno = EIO;
		return NULL;
	}
	*out_n = n;
	return text;
}

// "NAME" alone is scenes/NAME.ini; anything with a '/' or ending in ".ini" is a path.
static void scene_path(const char *item, char *path, size_t size)
{
	size_t n = strlen(item);
	if (strchr(item, '/') != NULL || (n >= 4 && strcmp(item + n - 4, ".ini") == 0))
		snprintf(path, size, "%s", item);
	else
		snprintf(path, size, "scenes/%s.ini", item);
}

// The row's label: the file name without ".ini", or the item itself ("dam:100000").
static void scene_label(const char *item, char *label, size_t size)
{
	if (strncmp(item, "dam:", 4) == 0) {
		snprintf(label, size, "%s", item);
		return;
	}
	const char *slash = strrchr(item, '/');
	const char *base = slash ? slash + 1 : item;
	size_t n = strlen(base);
	if (n >= 4 && strcmp(base + n - 4, ".ini") == 0)
		n -= 4;
	snprintf(label, size, "%.*s", (int)(n < size ? n : size - 1), base);
}

// Builds the row's world. 0: built; 1: the row is reported instead (unsupported, failed, or no such
// file); minus an exit status when the bench must stop (a scene file that does not parse).
static int build_world(const char *item, int solver, unsigned threads, rt_row *row, hsph_world **out_w, double *fixed_dt)
{
	*out_w = NULL;
	*fixed_dt = 0.0;
	hsph_result r;
	if (strncmp(item, "dam:", 4) == 0) {
		uint64_t n;
		if (hsph_cli_parse_u64(item + 4, "bench: --scenes dam:N", 1, 100000000, &n) != 0)
			return -HSPH_EXIT_USAGE;
		r = hsph_cli_bench_dam_world(n, threads, 1, solver, out_w, row->message, sizeof row->message);
		if (r == HSPH_OK)
			return 0;
		row->status = r == HSPH_ERROR_UNSUPPORTED ? ROW_UNSUPPORTED : ROW_FAILED;
		return 1;
	}
	char path[1024];
	scene_path(item, path, sizeof path);
	size_t n = 0;
	char *text = read_text(path, &n);
	if (text == NULL) {
		snprintf(row->message, sizeof row->message, "%.700s: %.200s (run from the source tree, or give the path)", path,
		         strerror(errno));
		row->status = ROW_MISSING;
		return 1;
	}
	// The file as it is first, so that its own errors name its own lines; then, where its solver is
	// not the row's, the text with the row's.
	hsph_scene *scene = NULL;
	char error[MESSAGE_SIZE] = "";
	int inserted_line = 0;
	r = hsph_scene_parse(text, n, path, &scene, error, sizeof error);
	if (r == HSPH_OK && hsph_scene_world_def(scene)->solver != solver) {
		hsph_scene_destroy(scene);
		scene = NULL;
		size_t m = 0;
		char *edited = with_solver(text, n, solver_name(solver), &m, &inserted_line);
		r = edited == NULL ? HSPH_ERROR_OUT_OF_MEMORY : hsph_scene_parse(edited, m, path, &scene, error, sizeof error);
		free(edited);
	}
	free(text);
	if (r != HSPH_OK) {
		hsph_cli_error("%s", error[0] ? error : hsph_result_string(r));
		return r == HSPH_ERROR_OUT_OF_MEMORY ? -HSPH_EXIT_RUNTIME : -HSPH_EXIT_USAGE;
	}
	if (hsph_scene_world_def(scene)->solver != solver) { // the override did not take: say so, do not mislabel
		hsph_cli_error("bench: %s: could not set solver = %s in its [simulation] section", path, solver_name(solver));
		hsph_scene_destroy(scene);
		return -HSPH_EXIT_RUNTIME;
	}
	hsph_run_settings rs;
	memset(&rs, 0, sizeof rs);
	hsph_scene_get_run_settings(scene, &rs, sizeof rs);
	*fixed_dt = rs.dt;
	r = hsph_scene_create_world(scene, out_w, row->message, sizeof row->message);
	hsph_scene_destroy(scene);
	if (r == HSPH_OK && hsph_world_set_num_threads(*out_w, (int)threads) != HSPH_OK) {
		snprintf(row->message, sizeof row->message, "%s", hsph_world_last_error(*out_w));
		hsph_world_destroy(*out_w);
		*out_w = NULL;
		r = HSPH_ERROR_INVALID_ARGUMENT;
	}
	if (r != HSPH_OK && inserted_line > 0) {
		size_t used = strlen(row->message);
		snprintf(row->message + used, sizeof row->message - used,
		         " (the bench inserted `solver = %s` as line %d: the line numbers after it are one more than the "
		         "file's)",
		         solver_name(solver), inserted_line);
	}
	if (r == HSPH_OK)
		return 0;
	// A world the scene cannot build (a plugin not built, a block outside the domain) is a failed
	// row, and the table goes on; the file's own errors stopped the bench above.
	if (row->message[0] == '\0')
		snprintf(row->message, sizeof row->message, "%s", hsph_result_string(r));
	row->status = r == HSPH_ERROR_UNSUPPORTED ? ROW_UNSUPPORTED : ROW_FAILED;
	return 1;
}

// Steps to simulated time `target`: adaptive steps land on it (hsph_world_step_toward), fixed ones
// take the scene's dt, the last shortened. Every step is timed into `steps` (when not NULL) and its
// statistics summed into the row; *frame_ms gets the sum of the steps' wall times.
static hsph_result step_to(hsph_world *w, double fixed_dt, double target, rt_row *row, sample_list *steps,
                           sample_list *cpu_steps, double *frame_ms)
{
	*frame_ms = 0.0;
	for (;;) {
		double left = target - hsph_world_time(w);
		if (fixed_dt > 0.0 ? !(left > 1e-9 * fixed_dt) : !(left > 0.0))
			return HSPH_OK;
		double t0 = hsph_cli_now(), c0 = hsph_cli_thread_cpu_now();
		hsph_result r = fixed_dt > 0.0 ? hsph_world_step(w, left < fixed_dt ? left : fixed_dt)
		                               : hsph_world_step_toward(w, target);
		double ms = (hsph_cli_now() - t0) * 1e3, cpu_ms = (hsph_cli_thread_cpu_now() - c0) * 1e3;
		if (r != HSPH_OK)
			return r;
		if (steps == NULL)
			continue;
		hsph_step_stats st;
		memset(&st, 0, sizeof st);
		hsph_world_get_step_stats(w, &st, sizeof st);
		if (samples_push(steps, ms) != 0 || samples_push(cpu_steps, cpu_ms) != 0)
			return HSPH_ERROR_OUT_OF_MEMORY;
		*frame_ms += ms;
		row->steps++;
		row->wall_s += ms * 1e-3;
		row->sim_s += st.dt;
		row->density_iterations += st.density_iterations;
		row->divergence_iterations += st.divergence_iterations;
		row->capped += st.solver_capped != 0;
		hsph_cli_bench_phases_add(&row->phases, &st);
	}
}

// Runs one row. Returns 0 (measured or reported) or a negative exit status.
static int measure_row(const char *item, int solver, unsigned threads, double warmup, double sim, rt_row *row)
{
	memset(row, 0, sizeof *row);
	scene_label(item, row->label, sizeof row->label);
	row->solver = solver;
	row->threads = threads;
	hsph_world *w;
	double fixed_dt;
	int built = build_world(item, solver, threads, row, &w, &fixed_dt);
	if (built != 0)
		return built < 0 ? built : 0;
	sample_list steps = { NULL, 0, 0 }, frames = { NULL, 0, 0 }, cpu_steps = { NULL, 0, 0 };
	double frame_ms;
	rt_row discard;
	const double start = hsph_world_time(w) + warmup, end = start + sim;
	hsph_result r = step_to(w, fixed_dt, start, &discard, NULL, NULL, &frame_ms);
	// Frame k ends at start + (k + 1) / 60 s; the last one at `end` (a frame end within rounding of
	// `end` is `end`, so that no sliver of a frame is left over).
	for (uint64_t k = 0; r == HSPH_OK; ++k) {
		double frame_end = start + (double)(k + 1) * FRAME_S;
		int whole = frame_end <= end + 1e-9 * FRAME_S, last = frame_end >= end - 1e-9 * FRAME_S;
		r = step_to(w, fixed_dt, last ? end : frame_end, row, &steps, &cpu_steps, &frame_ms);
		if (r == HSPH_OK && whole && samples_push(&frames, frame_ms) != 0)
			r = HSPH_ERROR_OUT_OF_MEMORY;
		if (last)
			break;
	}
	if (r != HSPH_OK) {
		row->status = r == HSPH_ERROR_UNSUPPORTED ? ROW_UNSUPPORTED : ROW_FAILED;
		if (r == HSPH_ERROR_UNSUPPORTED)
			snprintf(row->message, sizeof row->message, "%s", hsph_world_last_error(w));
		else
			snprintf(row->message, sizeof row->message, "at t = %.6g s (%s): %s", hsph_world_time(w),
			         hsph_result_string(r), hsph_world_last_error(w));
	} else {
		hsph_world_info info;
		memset(&info, 0, sizeof info);
		hsph_world_get_info(w, &info, sizeof info);
		row->particles = info.particles;
		double inv = row->steps ? 1.0 / (double)row->steps : 0.0;
		row->rtf = row->wall_s > 0.0 ? row->sim_s / row->wall_s : 0.0;
		row->dt_mean = row->sim_s * inv;
		row->step_ms = row->wall_s * 1e3 * inv;
		row->density_iterations *= inv;
		row->divergence_iterations *= inv;
		hsph_cli_bench_phases_scale(&row->phases, inv);
		if (steps.count > 0) // qsort's base may not be NULL, even for no elements
			qsort(steps.v, steps.count, sizeof *steps.v, hsph_cli_bench_compare_double);
		row->step_p50 = percentile(steps.v, steps.count, 0.50);
		row->step_p99 = percentile(steps.v, steps.count, 0.99);
		row->step_max = steps.count ? steps.v[steps.count - 1] : 0.0;
		if (cpu_steps.count > 0)
			qsort(cpu_steps.v, cpu_steps.count, sizeof *cpu_steps.v, hsph_cli_bench_compare_double);
		row->cpu_p50 = percentile(cpu_steps.v, cpu_steps.count, 0.50);
		row->cpu_p99 = percentile(cpu_steps.v, cpu_steps.count, 0.99);
		row->cpu_max = cpu_steps.count ? cpu_steps.v[cpu_steps.count - 1] : 0.0;
		row->frames = frames.count;
		for (size_t i = 0; i < frames.count; ++i) {
			row->frame_mean += frames.v[i];
			row->frames_over += frames.v[i] > FRAME_BUDGET_MS;
		}
		if (frames.count > 0)
			row->frame_mean /= (double)frames.count;
		if (frames.count > 0)
			qsort(frames.v, frames.count, sizeof *frames.v, hsph_cli_bench_compare_double);
		row->frame_p50 = percentile(frames.v, frames.count, 0.50);
		row->frame_p99 = percentile(frames.v, frames.count, 0.99);
		row->frame_max = frames.count ? frames.v[frames.count - 1] : 0.0;
	}
	free(steps.v);
	free(cpu_steps.v);
	free(frames.v);
	hsph_world_destroy(w);
	return 0;
}

static const char *status_word(row_status s)
{
	return s == ROW_UNSUPPORTED ? "unsupported" : s == ROW_FAILED ? "failed" : s == ROW_MISSING ? "not found" : "ok";
}

static void print_time_row(const rt_row *r)
{
	printf("%-16s %6s %7u ", r->label, solver_name(r->solver), r->threads);
	if (r->status != ROW_OK) {
		printf("%s: %s\n", status_word(r->status), r->message);
		return;
	}
	printf("%9" PRIu32 " %6" PRIu64 " %9.5g %9.5g %8.3f %7.2f %7.2f %6" PRIu64 " %9.5g %7.4f %7.4f %7.4f %7.4f %7.4f %7.4f %7.4f\n",
	       r->particles, r->steps, r->wall_s, r->rtf, r->dt_mean * 1e6, r->density_iterations, r->divergence_iterations,
	       r->capped, r->step_ms, r->phases.grid_ms, r->phases.density_ms, r->phases.forces_ms, r->phases.integrate_ms,
	       r->phases.fem_ms, r->phases.sources_ms, r->phases.coupling_ms);
}

// step_ok: p99 <= 2 x p50 per step. frame_ok: yes when no frame went over the budget; no when some
// did although the mean frame fits; slow when the mean frame itself is over (no frame can fit then);
// "-" without a whole frame.
static void print_spread_row(const rt_row *r)
{
	printf("%-16s %6s %7u ", r->label, solver_name(r->solver), r->threads);
	if (r->status != ROW_OK) {
		printf("%s: %s\n", status_word(r->status), r->message);
		return;
	}
	double ratio = r->step_p50 > 0.0 ? r->step_p99 / r->step_p50 : 0.0;
	printf("%6" PRIu64 " %9.5g %9.5g %9.5g %7.2f %7s ", r->steps, r->step_p50, r->step_p99, r->step_max, ratio,
	       ratio <= 2.0 ? "yes" : "no");
	if (r->frames == 0) {
		printf("%6u %8s %8s %8s %8s %5s %8s\n", 0u, "-", "-", "-", "-", "-", "-");
		return;
	}
	const char *ok = r->frame_mean > FRAME_BUDGET_MS ? "slow" : r->frames_over > 0 ? "no" : "yes";
	printf("%6zu %8.3f %8.3f %8.3f %8.3f %5zu %8s\n", r->frames, r->frame_mean, r->frame_p50, r->frame_p99, r->frame_max,
	       r->frames_over, ok);
}

// The calling thread's CPU time per step (CLOCK_THREAD_CPUTIME_ID): on one thread, the work of the
// step itself, whatever else the machine runs (a step descheduled for another process costs wall
// time, not CPU time), so its spread is the library's own (list rebuilds, the FEM steps) and can be
// judged on a shared host. On more threads it is the caller's share: its chunks, the serial parts
// and its spin-waits (30 us at most each), not its sleeps.
static void print_cpu_row(const rt_row *r)
{
	if (r->status != ROW_OK)
		return;
	double ratio = r->cpu_p50 > 0.0 ? r->cpu_p99 / r->cpu_p50 : 0.0;
	printf("%-16s %6s %7u %6" PRIu64 " %9.5g %9.5g %9.5g %7.2f %7s\n", r->label, solver_name(r->solver), r->threads,
	       r->steps, r->cpu_p50, r->cpu_p99, r->cpu_max, ratio, ratio <= 2.0 ? "yes" : "no");
}

static void csv_row(FILE *f, const rt_row *r)
{
	fprintf(f, "%s,%s,%u,%s,", r->label, solver_name(r->solver), r->threads,
	        r->status == ROW_MISSING ? "not_found" : status_word(r->status));
	if (r->status == ROW_OK)
		fprintf(f,
		        "%" PRIu32 ",%" PRIu64 ",%.9g,%.9g,%.9g,%.9g,%.6g,%.6g,%" PRIu64
		        ",%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%zu,",
		        r->particles, r->steps, r->sim_s, r->wall_s, r->rtf, r->dt_mean, r->density_iterations,
		        r->divergence_iterations, r->capped, r->step_ms, r->phases.grid_ms, r->phases.density_ms,
		        r->phases.forces_ms, r->phases.integrate_ms, r->phases.fem_ms, r->phases.sources_ms, r->phases.coupling_ms,
		        r->step_p50, r->step_p99, r->step_max, r->frames);
	else
		fputs(",,,,,,,,,,,,,,,,,,,,,", f);
	if (r->status == ROW_OK && r->frames > 0)
		fprintf(f, "%.6g,%.6g,%.6g,%.6g,%zu,", r->frame_mean, r->frame_p50, r->frame_p99, r->frame_max, r->frames_over);
	else
		fputs(",,,,,", f);
	if (r->status == ROW_OK)
		fprintf(f, "%.6g,%.6g,%.6g,", r->cpu_p50, r->cpu_p99, r->cpu_max);
	else
		fputs(",,,", f);
	// The message as one quoted field ("" for a quote).
	fputc('"', f);
	for (const char *c = r->message; *c; ++c) {
		if (*c == '"')
			fputc('"', f);
		fputc(*c == '\n' ? ' ' : *c, f);
	}
	fputs("\"\n", f);
}

// The CPU's model name (Linux: /proc/cpuinfo), for the table's header.
static void cpu_model(char *out, size_t size)
{
	snprintf(out, size, "unknown CPU");
	FILE *f = fopen("/proc/cpuinfo", "r");
	if (f == NULL)
		return;
	char line[512];
	while (fgets(line, sizeof line, f) != NULL) {
		if (strncmp(line, "model name", 10) != 0)
			continue;
		const char *v = strchr(line, ':');
		if (v == NULL)
			continue;
		++v;
		while (*v == ' ' || *v == '\t')
			++v;
		size_t n = strcspn(v, "\r\n");
		snprintf(out, size, "%.*s", (int)n, v);
		break;
	}
	fclose(f);
}

int hsph_cli_bench_realtime(const hsph_cli_realtime_options *o)
{
	char cpu[256];
	cpu_model(cpu, sizeof cpu);
	long online = -1;
#ifdef _SC_NPROCESSORS_ONLN
	online = sysconf(_SC_NPROCESSORS_ONLN);
#endif
	char load[64] = "";
	FILE *lf = fopen("/proc/loadavg", "r");
	if (lf != NULL) {
		double l1;
		if (fscanf(lf, "%lf", &l1) == 1)
			snprintf(load, sizeof load, "; load average %.2f at the start", l1);
		fclose(lf);
	}
	printf("\nreal time (issues 19 and 20) on %s (", cpu);
	if (online > 0)
		printf("%ld CPUs online", online);
	else
		printf("CPU count unknown");
	printf("%s)\n"
	       "Each row steps the scene %.6g s of simulated time untimed, then %.6g s timed, in 60 Hz frames of\n"
	       "simulated time (each frame: steps until hsph_world_step_toward() lands on the next 1/60 s).\n"
	       "wall_s: the sum of the steps' wall times (the bench's clock around each call); rtf = simulated s /\n"
	       "wall_s; dt_us: mean step; dens_it and div_it: mean iterations per step of dfsph's constant-density\n"
	       "and divergence-free solves (0 with wcsph); capped: steps where one stopped short of its tolerance\n"
	       "(hsph_step_stats.solver_capped); step_ms = wall_s / steps; then the mean ms per step of each phase\n"
	       "of hsph_step_stats (coupl is part of grid and forces; with dfsph the divergence-free solve is in\n"
	       "density, the constant-density solve in integr). The dam break has surface tension on; particles:\n"
	       "at the end of the row.\n\n",
	       load, o->warmup_time, o->sim_time);
	printf("%-16s %6s %7s %9s %6s %9s %9s %8s %7s %7s %6s %9s %7s %7s %7s %7s %7s %7s %7s\n", "scene", "solver", "threads",
	       "particles", "steps", "wall_s", "rtf", "dt_us", "dens_it", "div_it", "capped", "step_ms", "grid", "density",
	       "forces", "integr", "fem", "sources", "coupl");
	fflush(stdout);
	size_t nrows = o->scene_count * o->solver_count * o->thread_count;
	rt_row *rows = calloc(nrows ? nrows : 1, sizeof *rows);
	if (rows == NULL) {
		hsph_cli_error("bench: out of memory");
		return HSPH_EXIT_RUNTIME;
	}
	int status = HSPH_EXIT_OK;
	size_t done = 0, failed = 0;
	for (size_t i = 0; i < o->scene_count; ++i)
		for (size_t s = 0; s < o->solver_count; ++s)
			for (size_t j = 0; j < o->thread_count; ++j) {
				rt_row *r = &rows[done];
				int rc = measure_row(o->scenes[i], o->solvers[s], (unsigned)o->threads[j], o->warmup_time, o->sim_time, r);
				if (rc < 0) {
					status = -rc;
					goto out;
				}
				++done;
				print_time_row(r);
				fflush(stdout);
				if (r->status == ROW_FAILED) {
					status = HSPH_EXIT_RUNTIME;
					++failed;
				}
				if (o->csv != NULL)
					csv_row(o->csv, r);
			}
out:
	if (done > 0) {
		printf("\nstep and frame wall time of the same runs (issue 20): p50, p99 (nearest rank) and max ms of a\n"
		       "step; step_ok: p99 <= 2 x p50. A frame is the steps that advance one 1/60 s of simulated time (whole\n"
		       "frames only); its ms is the sum of theirs; over: frames above the %.3f ms budget; frame_ok: yes =\n"
		       "none over, no = some over although the mean fits, slow = the mean itself is over budget.\n\n",
		       FRAME_BUDGET_MS);
		printf("%-16s %6s %7s %6s %9s %9s %9s %7s %7s %6s %8s %8s %8s %8s %5s %8s\n", "scene", "solver", "threads", "steps",
		       "p50_ms", "p99_ms", "max_ms", "p99/p50", "step_ok", "frames", "f_mean", "f_p50", "f_p99", "f_max", "over",
		       "frame_ok");
		for (size_t k = 0; k < done; ++k)
			print_spread_row(&rows[k]);
		printf("\nCPU time of the calling thread per step, same runs: on 1 thread the step's own work, which a\n"
		       "busy host does not stretch (descheduled time is not counted), so its spread is the library's\n"
		       "(list rebuilds, FEM steps); on more threads the caller's share (its chunks, serial parts, spin-\n"
		       "waits). cpu_ok: p99 <= 2 x p50.\n\n");
		printf("%-16s %6s %7s %6s %9s %9s %9s %7s %7s\n", "scene", "solver", "threads", "steps", "cpu_p50", "cpu_p99",
		       "cpu_max", "p99/p50", "cpu_ok");
		for (size_t k = 0; k < done; ++k)
			print_cpu_row(&rows[k]);
		fflush(stdout);
	}
	free(rows);
	if (failed > 0)
		hsph_cli_error("bench: %zu row%s of the real-time table failed (their messages are in the table)", failed,
		               failed == 1 ? "" : "s");
	return status;
}
