// hemosph run SCENE: simulate a scene, with optional particle dumps, free-surface meshes and
// per-step statistics.
//
// Stepping: a scene with a fixed dt takes steps of dt, the last one shortened to end on the end
// time. An adaptive scene takes one hsph_world_step_toward(world, end) at a time: the library picks
// each step as hsph_world_step(HSPH_DT_AUTO) would, except that near the end it shortens the step
// (or splits the rest in two) so that the run lands exactly on the end time.
// Going one step per call keeps a statistics row and a dump opportunity for every step.
//
// Outputs by time (--dump-dt, --snapshot-dt, --surface-dt, --fps): each output has its next time
// k * DT, and the run steps toward the nearest of them (and the end), so that a step lands on it
// whatever the adaptive step would have been: frames evenly spaced in simulated time. Adaptive
// steps land exactly (hsph_world_step_toward()); a fixed-dt scene shortens the step that would pass
// the output time to what is left, landing there up to rounding.
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <dirent.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cli.h"
#include "hemosph/io.h"
#include "hemosph/plugin.h"
#include "hemosph/sources.h"

typedef struct run_options {
	const char *scene;
	int have_time;
	double time;              // s, overrides the scene's end_time
	int have_steps;
	uint64_t steps;
	int have_threads;
	uint64_t threads;
	const char *out_dir;
	const char *stats_path;
	uint64_t dump_every;      // 0: no dumps
	uint64_t snapshot_every;  // 0: no pictures
	uint64_t surface_every;   // 0: no free-surface meshes
	double dump_dt;           // s of simulated time between dumps; 0: none by time
	double snapshot_dt;       // s between pictures; 0: none by time (--fps alone sets it to 1/fps)
	double surface_dt;        // s between free-surface meshes; 0: none by time
	uint64_t fps;             // frames per second of the movie; 0: not given (25)
	int snapshot_format;      // hsph_cli_picture; PNG unless --snapshot-format ppm
	const char *movie;        // --movie: the frames assembled by ffmpeg into this file
	int legacy_vtk;           // --dump-format vtk: legacy .vtk dumps and .vtk.series indexes
	int particles_vtu;        // --dump-format vtu: particles as .vtu vertices (for meshio)
	int overwrite;            // --overwrite: remove an earlier run's files from --out first
	int quiet;
} run_options;

#define RUN_DEFAULT_FPS 25 // the movie's frame rate without --fps

// Most a step may land short of an output time, as a fraction of the output interval, and still
// count as landing on it: a fixed-dt run lands only up to rounding (in t + dt).
#define OUTPUT_TIME_SLACK 1e-6

// Set by SIGINT/SIGTERM: the run stops after the current step and still closes its files.
static volatile sig_atomic_t interrupted = 0;

static void on_signal(int sig)
{
	(void)sig;
	interrupted = 1;
}

static int parse_options(int argc, char **argv, run_options *o)
{
	hsph_cli_args a = { argc, argv, 1, "run" };
	const char *name, *value;
	char name_buf[64];
	memset(o, 0, sizeof *o);
	o->out_dir = "out";
	while (hsph_cli_next(&a, &name, &value, name_buf, sizeof name_buf)) {
		if (name == NULL) {
			if (o->scene != NULL) {
				hsph_cli_error("run: more than one scene ('%s' and '%s')", o->scene, value);
				return HSPH_EXIT_USAGE;
			}
			o->scene = value;
			continue;
		}
		if (strcmp(name, "--help") == 0 || strcmp(name, "-h") == 0) {
			hsph_cli_usage("run", stdout);
			return -1;
		}
		if (strcmp(name, "--quiet") == 0 || strcmp(name, "-q") == 0 || strcmp(name, "--overwrite") == 0) {
			if (value != NULL) {
				hsph_cli_error("run: %s takes no value", name);
				return HSPH_EXIT_USAGE;
			}
			if (strcmp(name, "--overwrite") == 0)
				o->overwrite = 1;
			else
				o->quiet = 1;
			continue;
		}
		if (strcmp(name, "--dump-format") == 0) {
			const char *v = hsph_cli_value(&a, name, value);
			if (v == NULL)
				return HSPH_EXIT_USAGE;
			if (strcmp(v, "vtp") != 0 && strcmp(v, "vtu") != 0 && strcmp(v, "vtk") != 0) {
				hsph_cli_error("run: --dump-format '%s': vtp (XML VTK: particles .vtp, meshes .vtu, a .pvd index), "
				               "vtu (the same with the particles as .vtu, for meshio) or vtk (legacy VTK, a "
				               ".vtk.series index)", v);
				return HSPH_EXIT_USAGE;
			}
			o->legacy_vtk = strcmp(v, "vtk") == 0;
			o->particles_vtu = strcmp(v, "vtu") == 0;
			continue;
		}
		int is_time = strcmp(name, "--time") == 0, is_steps = strcmp(name, "--steps") == 0;
		int is_threads = strcmp(name, "--threads") == 0, is_out = strcmp(name, "--out") == 0;
		int is_stats = strcmp(name, "--stats") == 0, is_dump = strcmp(name, "--dump-every") == 0;
		int is_snapshot = strcmp(name, "--snapshot-every") == 0, is_surface = strcmp(name, "--surface-every") == 0;
		int is_dump_dt = strcmp(name, "--dump-dt") == 0, is_snapshot_dt = strcmp(name, "--snapshot-dt") == 0;
		int is_surface_dt = strcmp(name, "--surface-dt") == 0, is_fps = strcmp(name, "--fps") == 0;
		int is_format = strcmp(name, "--snapshot-format") == 0, is_movie = strcmp(name, "--movie") == 0;
		if (!(is_time || is_steps || is_threads || is_out || is_stats || is_dump || is_snapshot || is_surface ||
		      is_dump_dt || is_snapshot_dt || is_surface_dt || is_fps || is_format || is_movie)) {
			hsph_cli_error("run: unknown option '%s' (try 'hemosph run --help')", name);
			return HSPH_EXIT_USAGE;
		}
		const char *v = hsph_cli_value(&a, name, value);
		if (v == NULL)
			return HSPH_EXIT_USAGE;
		int bad = 0;
		if (is_time) {
			bad = hsph_cli_parse_double(v, "run: --time", 1e-12, 1e9, &o->time);
			o->have_time = 1;
		} else if (is_steps) {
			bad = hsph_cli_parse_u64(v, "run: --steps", 0, UINT64_C(1000000000000), &o->steps);
			o->have_steps = 1;
		} else if (is_threads) {
			bad = hsph_cli_parse_u64(v, "run: --threads", 0, 1024, &o->threads);
			o->have_threads = 1;
		} else if (is_dump) {
			bad = hsph_cli_parse_u64(v, "run: --dump-every", 1, UINT32_MAX, &o->dump_every);
		} else if (is_snapshot) {
			bad = hsph_cli_parse_u64(v, "run: --snapshot-every", 1, UINT32_MAX, &o->snapshot_every);
		} else if (is_surface) {
			bad = hsph_cli_parse_u64(v, "run: --surface-every", 1, UINT32_MAX, &o->surface_every);
		} else if (is_dump_dt || is_snapshot_dt || is_surface_dt) {
			// From a nanosecond (below any step a scene takes) to the longest --time.
			double *dt = is_dump_dt ? &o->dump_dt : is_snapshot_dt ? &o->snapshot_dt : &o->surface_dt;
			char what[40];
			snprintf(what, sizeof what, "run: %s", name);
			bad = hsph_cli_parse_double(v, what, 1e-9, 1e9, dt);
		} else if (is_fps) {
			bad = hsph_cli_parse_u64(v, "run: --fps", 1, 1000, &o->fps);
		} else if (is_format) {
			if (strcmp(v, "png") == 0 || strcmp(v, "ppm") == 0) {
				o->snapshot_format = strcmp(v, "png") == 0 ? HSPH_CLI_PNG : HSPH_CLI_PPM;
			} else {
				hsph_cli_error("run: --snapshot-format: '%s' is not png or ppm", v);
				bad = 1;
			}
		} else if (v[0] == '\0') {
			hsph_cli_error("run: %s needs a non-empty path", name);
			bad = 1;
		} else if (is_out) {
			o->out_dir = v;
		} else if (is_movie) {
			o->movie = v;
		} else {
			o->stats_path = v;
		}
		if (bad)
			return HSPH_EXIT_USAGE;
	}
	if (o->scene == NULL) {
		hsph_cli_error("run: missing SCENE (usage: hemosph run SCENE [options])");
		return HSPH_EXIT_USAGE;
	}
	if (o->have_time && o->have_steps) {
		hsph_cli_error("run: --time and --steps cannot be used together");
		return HSPH_EXIT_USAGE;
	}
	static const char *const pairs[3][2] = { { "--dump-every", "--dump-dt" },
	                                         { "--snapshot-every", "--snapshot-dt" },
	                                         { "--surface-every", "--surface-dt" } };
	const int both[3] = { o->dump_every > 0 && o->dump_dt > 0.0, o->snapshot_every > 0 && o->snapshot_dt > 0.0,
	                      o->surface_every > 0 && o->surface_dt > 0.0 };
	for (int k = 0; k < 3; ++k) {
		if (both[k]) {
			hsph_cli_error("run: %s and %s cannot be used together (one counts steps, the other seconds)",
			               pairs[k][0], pairs[k][1]);
			return HSPH_EXIT_USAGE;
		}
	}
	// --fps (or --movie) without a picture interval: a picture every 1/fps s of simulated time, so
	// that the movie plays in real time.
	if ((o->fps > 0 || o->movie != NULL) && o->snapshot_every == 0 && o->snapshot_dt == 0.0)
		o->snapshot_dt = 1.0 / (double)(o->fps > 0 ? o->fps : RUN_DEFAULT_FPS);
	return HSPH_EXIT_OK;
}

// Progress on stderr. On a terminal: one line, redrawn at most ten times a second. Otherwise (a log
// file, a pipe, a batch job) a bar's carriage returns would pile up, so a plain line is written every
// `interval` seconds of wall time instead (5 s, or $HEMOSPH_PROGRESS_INTERVAL; 0: after every step).
typedef enum progress_mode { PROGRESS_OFF = 0, PROGRESS_BAR = 1, PROGRESS_LINES = 2 } progress_mode;

typedef struct progress {
	int mode;                 // progress_mode
	int drawn;
	double interval;          // s of wall time between lines (PROGRESS_LINES)
	double start, last;       // wall clock, s
} progress;

#define PROGRESS_DEFAULT_INTERVAL 5.0 // s

// The interval of the plain lines: $HEMOSPH_PROGRESS_INTERVAL when set (seconds, 0 to 1e6), else 5 s.
// Returns -1 after a message when the variable is set but not a number in range.
static int progress_interval(double *out)
{
	const char *v = getenv("HEMOSPH_PROGRESS_INTERVAL");
	*out = PROGRESS_DEFAULT_INTERVAL;
	if (v == NULL || v[0] == '\0')
		return 0;
	return hsph_cli_parse_double(v, "run: HEMOSPH_PROGRESS_INTERVAL", 0.0, 1e6, out);
}

static void progress_clear(progress *p)
{
	if (p->drawn) {
		fprintf(stderr, "\r%79s\r", "");
		fflush(stderr);
		p->drawn = 0;
	}
}

// "ETA 12 s" for the rest of the run at the pace so far, or "ETA ?" before there is a pace to go by.
static void format_eta(char *buf, size_t size, double fraction, double elapsed)
{
	if (fraction > 0.0 && elapsed > 0.0) {
		double eta = elapsed * (1.0 - fraction) / fraction;
		if (eta < 0.0)
			eta = 0.0;
		if (eta < 100.0)
			snprintf(buf, size, "ETA %.1f s", eta);
		else
			snprintf(buf, size, "ETA %.0f s", eta);
	} else {
		snprintf(buf, size, "ETA ? s");
	}
}

// `end` is the end time, or a negative value for a run of a given number of steps (then `planned`
// is that number).
static void progress_show(progress *p, double fraction, double t, double end, uint64_t steps, uint64_t planned,
                          int force)
{
	if (p->mode == PROGRESS_OFF)
		return;
	double now = hsph_cli_now();
	double wait = p->mode == PROGRESS_BAR ? 0.1 : p->interval;
	if (!force && now - p->last < wait)
		return;
	p->last = now;
	if (fraction < 0.0)
		fraction = 0.0;
	if (fraction > 1.0)
		fraction = 1.0;
	double elapsed = now - p->start;
	double rate = elapsed > 0.0 ? (double)steps / elapsed : 0.0;
	char eta[32];
	format_eta(eta, sizeof eta, fraction, elapsed);
	if (p->mode == PROGRESS_LINES) {
		if (end >= 0.0)
			fprintf(stderr, "hemosph: t = %.6g s of %.6g s, %" PRIu64 " steps, %.1f steps/s, %s\n", t, end, steps,
			        rate, eta);
		else
			fprintf(stderr, "hemosph: t = %.6g s, %" PRIu64 " of %" PRIu64 " steps, %.1f steps/s, %s\n", t, steps,
			        planned, rate, eta);
		fflush(stderr);
		return;
	}
	// Kept under 80 columns with its ETA (a 12-cell bar, 4 digits of time), so that the 79 blanks of
	// progress_clear() wipe it.
	char bar[13];
	int full = (int)(fraction * 12.0 + 0.5);
	for (int i = 0; i < 12; ++i)
		bar[i] = i < full ? '#' : '.';
	bar[12] = '\0';
	char end_text[32] = "";
	if (end >= 0.0)
		snprintf(end_text, sizeof end_text, " of %.4g", end);
	fprintf(stderr, "\rhemosph: [%s] %5.1f%% t = %.4g%s s, %.0f steps/s, %s ", bar, 100.0 * fraction, t, end_text,
	        rate, eta);
	fflush(stderr);
	p->drawn = 1;
}

// When one kind of output is written: every `every` steps, or at the times k * dt. Besides, each is
// written at step 0 and at the end.
typedef struct schedule {
	uint64_t every;           // steps; 0: not by steps
	double dt;                // s; 0: not by time
	double next;              // k of the next output time k * dt
} schedule;

static int schedule_on(const schedule *c)
{
	return c->every > 0 || c->dt > 0.0;
}

// k of the output time at t, or of the last one before it; a time that falls short of k * dt by at
// most OUTPUT_TIME_SLACK of the interval is k * dt.
static double time_index(const schedule *c, double t)
{
	return floor(t / c->dt + OUTPUT_TIME_SLACK);
}

static int schedule_due(const schedule *c, uint64_t steps, double t)
{
	if (c->every > 0)
		return steps % c->every == 0;
	return c->dt > 0.0 && time_index(c, t) >= c->next;
}

// After an output at t: the next one is at the next multiple of dt.
static void schedule_advance(schedule *c, double t)
{
	if (c->dt > 0.0)
		c->next = time_index(c, t) + 1.0;
}

// The next output time, s; INFINITY when the output is not by time.
static double schedule_time(const schedule *c)
{
	return c->dt > 0.0 ? c->next * c->dt : INFINITY;
}

typedef struct run_state {
	const run_options *o;
	hsph_world *world;
	schedule dump_when, snapshot_when, surface_when;
	int fluid;                // 0 for a scene that can have no fluid: no particle or surface files
	char *dump_path;          // buffer for DIR/particles_NNNNNN.vtp
	size_t dump_path_size;
	hsph_series *particle_series; // DIR/particles.pvd (or .vtk.series); NULL without fluid
	hsph_series **mesh_series;    // DIR/mesh_NAME.pvd, one per mesh (NULL entries for unreadable meshes)
	size_t meshes;
	uint64_t last_dump;       // step of the last dump, UINT64_MAX before the first
	unsigned dumps;
	unsigned particle_files, mesh_files; // of the dumps: the summary counts each kind
	hsph_cli_snapshots *snapshots; // NULL without --snapshot-every
	uint64_t last_snapshot;   // step of the last picture, UINT64_MAX before the first
	hsph_surface *surface;    // NULL without --surface-every; its buffers are reused frame to frame
	char *surface_path;       // buffer for DIR/surface_NNNNNN.ply
	size_t surface_path_size;
	uint64_t last_surface;    // step of the last mesh, UINT64_MAX before the first
	unsigned surfaces;
	progress bar;
} run_state;

// DIR/NAME: the file is written, then listed in its series index by NAME (relative to DIR).
static int dump_one(run_state *s, hsph_series *series, const char *name, const hsph_mesh_id *mesh)
{
	char error[1024];
	snprintf(s->dump_path, s->dump_path_size, "%s/%s", s->o->out_dir, name);
	hsph_result r;
	if (mesh != NULL)
		r = s->o->legacy_vtk ? hsph_vtk_write_mesh(s->world, *mesh, s->dump_path, error, sizeof error)
		                     : hsph_vtu_write_mesh(s->world, *mesh, s->dump_path, error, sizeof error);
	else if (s->o->legacy_vtk)
		r = hsph_vtk_write_particles(s->world, s->dump_path, error, sizeof error);
	else if (s->o->particles_vtu)
		r = hsph_vtu_write_particles(s->world, s->dump_path, error, sizeof error);
	else
		r = hsph_vtp_write_particles(s->world, s->dump_path, error, sizeof error);
	if (r == HSPH_OK && series != NULL)
		r = hsph_series_add(series, hsph_world_time(s->world), name, error, sizeof error);
	if (r != HSPH_OK) {
		progress_clear(&s->bar);
		hsph_cli_error("%s", error);
		return -1;
	}
	return 0;
}

static int write_dump(run_state *s, uint64_t step)
{
	if (!schedule_on(&s->dump_when) || s->last_dump == step)
		return 0;
	char name[128];
	if (s->fluid) {
		snprintf(name, sizeof name, "particles_%06" PRIu64 ".%s", step,
		         s->o->legacy_vtk ? "vtk" : s->o->particles_vtu ? "vtu" : "vtp");
		if (dump_one(s, s->particle_series, name, NULL) != 0)
			return -1;
		s->particle_files++;
	}
	// Every tissue mesh beside the particles: DIR/mesh_NAME_NNNNNN.vtu (names are [A-Za-z0-9_-]).
	for (size_t k = 0; k < hsph_world_mesh_count(s->world); ++k) {
		hsph_mesh_id id = hsph_world_mesh_at(s->world, k);
		hsph_mesh_view view;
		if (hsph_mesh_get_view(s->world, id, &view, sizeof view) != HSPH_OK)
			continue;
		snprintf(name, sizeof name, "mesh_%s_%06" PRIu64 ".%s", view.name, step, s->o->legacy_vtk ? "vtk" : "vtu");
		if (dump_one(s, k < s->meshes ? s->mesh_series[k] : NULL, name, &id) != 0)
			return -1;
		s->mesh_files++;
	}
	s->last_dump = step;
	s->dumps++;
	schedule_advance(&s->dump_when, hsph_world_time(s->world));
	return 0;
}

static int write_snapshot(run_state *s, uint64_t step)
{
	if (s->snapshots == NULL || s->last_snapshot == step)
		return 0;
	if (hsph_cli_snapshot(s->snapshots, s->world, step) != 0) {
		progress_clear(&s->bar);
		return -1;
	}
	s->last_snapshot = step;
	schedule_advance(&s->snapshot_when, hsph_world_time(s->world));
	return 0;
}

// The free surface at this step (default resolution and iso value) as DIR/surface_NNNNNN.ply.
static int write_surface(run_state *s, uint64_t step)
{
	if (s->surface == NULL || s->last_surface == step || !s->fluid)
		return 0;
	hsph_surface_def def;
	hsph_surface_def_init(&def, sizeof def);
	hsph_result r = hsph_world_extract_surface(s->world, &def, s->surface);
	if (r != HSPH_OK) {
		progress_clear(&s->bar);
		hsph_cli_error("step %" PRIu64 ": surface extraction failed (%s): %s", step, hsph_result_string(r),
		               hsph_world_last_error(s->world));
		return -1;
	}
	char error[1024];
	snprintf(s->surface_path, s->surface_path_size, "%s/surface_%06" PRIu64 ".ply", s->o->out_dir, step);
	if (hsph_ply_write_surface(s->surface, s->surface_path, error, sizeof error) != HSPH_OK) {
		progress_clear(&s->bar);
		hsph_cli_error("%s", error);
		return -1;
	}
	s->last_surface = step;
	s->surfaces++;
	schedule_advance(&s->surface_when, hsph_world_time(s->world));
	return 0;
}

// Like --out, the folder of an output file (--stats, --movie) is created if needed. 0, or -1 after
// a message.
static int make_parent_dir(const char *path)
{
	const char *slash = strrchr(path, '/');
	if (slash == NULL || slash == path)
		return 0;
	size_t n = (size_t)(slash - path);
	char *dir = malloc(n + 1);
	if (dir == NULL) {
		hsph_cli_error("out of memory");
		return -1;
	}
	memcpy(dir, path, n);
	dir[n] = '\0';
	int rc = hsph_cli_mkdir_p(dir);
	if (rc != 0)
		hsph_cli_error("%s: cannot create the directory: %s", dir, strerror(errno));
	free(dir);
	return rc;
}

// The full path of an executable `name` found on $PATH into buf; 0, or -1 when there is none.
static int find_on_path(const char *name, char *buf, size_t size)
{
	const char *path = getenv("PATH");
	if (path == NULL)
		return -1;
	while (*path) {
		const char *colon = strchr(path, ':');
		size_t n = colon ? (size_t)(colon - path) : strlen(path);
		// An empty entry is the current folder.
		int len = snprintf(buf, size, "%.*s%s%s", (int)n, path, n ? "/" : "", name);
		if (len > 0 && (size_t)len < size && access(buf, X_OK) == 0)
			return 0;
		if (colon == NULL)
			break;
		path = colon + 1;
	}
	return -1;
}

// --movie: ffmpeg assembles DIR/frame_*.EXT, in the order of their names (the step numbers), at the
// frame rate. ffmpeg is optional: without it on $PATH the run says the command that does it and
// succeeds (the frames are there). 0, or -1 after a message when ffmpeg ran and failed.
static int make_movie(const run_options *o)
{
	const unsigned fps = (unsigned)(o->fps > 0 ? o->fps : RUN_DEFAULT_FPS);
	size_t size = strlen(o->out_dir) + 32;
	char *pattern = malloc(size);
	if (pattern == NULL) {
		hsph_cli_error("out of memory");
		return -1;
	}
	snprintf(pattern, size, "%s/frame_*.%s", o->out_dir, o->snapshot_format == HSPH_CLI_PNG ? "png" : "ppm");
	char rate[24], ffmpeg[4096];
	snprintf(rate, sizeof rate, "%u", fps);
	// yuv420p, which every player reads, needs even sides: pad an odd one by a pixel.
	static const char pad[] = "pad=ceil(iw/2)*2:ceil(ih/2)*2";
	int rc = 0;
	if (find_on_path("ffmpeg", ffmpeg, sizeof ffmpeg) != 0) {
		hsph_cli_error("run: --movie: ffmpeg is not on PATH, so %s was not made; with ffmpeg installed this "
		               "makes it from the pictures:\n    ffmpeg -framerate %u -pattern_type glob -i '%s' "
		               "-vf '%s' -pix_fmt yuv420p '%s'",
		               o->movie, fps, pattern, pad, o->movie);
	} else if (make_parent_dir(o->movie) != 0) {
		rc = -1;
	} else {
		char *argv[] = { ffmpeg, "-y", "-loglevel", "error", "-framerate", rate, "-pattern_type", "glob", "-i",
		                 pattern, "-vf", (char *)pad, "-pix_fmt", "yuv420p", (char *)o->movie, NULL };
		fflush(stdout);
		fflush(stderr);
		pid_t pid = fork();
		if (pid == 0) {
			execv(ffmpeg, argv);
			_exit(127);
		}
		int wstatus = 0;
		pid_t w = pid;
		while (pid > 0 && (w = waitpid(pid, &wstatus, 0)) < 0 && errno == EINTR)
			;
		if (pid < 0 || w < 0 || !WIFEXITED(wstatus) || WEXITSTATUS(wstatus) != 0) {
			hsph_cli_error("run: --movie: %s failed (%s %d) making %s from %s", ffmpeg,
			               pid < 0 || w < 0 ? "error" : WIFEXITED(wstatus) ? "exit status" : "signal",
			               pid < 0 || w < 0 ? errno : WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : WTERMSIG(wstatus),
			               o->movie, pattern);
			rc = -1;
		}
	}
	free(pattern);
	return rc;
}

// The files a run writes into --out, by name: numbered ones, PREFIX_NNNNNN.EXT (6 digits or more;
// for meshes PREFIX is mesh_NAME), and the series indexes PREFIX.pvd and PREFIX.vtk.series. Two runs
// into one directory would mix their files in one series, so an earlier run's are refused, or removed
// with --overwrite, and nothing else in the directory is touched.
static const struct {
	const char *prefix;       // "mesh" also matches mesh_NAME
	const char *exts[3];
} run_files[] = {
	{ "particles", { "vtp", "vtu", "vtk" } },
	{ "mesh", { "vtu", "vtk", NULL } },
	{ "surface", { "ply", NULL, NULL } },
	{ "frame", { "ppm", "png", NULL } },
};

// 1 when name[0, n) is `prefix`, or for "mesh" is mesh_NAME with NAME of [A-Za-z0-9_-].
static int prefix_matches(const char *name, size_t n, const char *prefix)
{
	size_t m = strlen(prefix);
	if (strcmp(prefix, "mesh") != 0)
		return n == m && strncmp(name, prefix, m) == 0;
	if (n < 6 || strncmp(name, "mesh_", 5) != 0)
		return 0;
	for (size_t k = 5; k < n; ++k) {
		char c = name[k];
		if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-'))
			return 0;
	}
	return 1;
}

static int is_run_file(const char *name)
{
	size_t len = strlen(name);
	for (size_t k = 0; k < sizeof run_files / sizeof run_files[0]; ++k) {
		const char *prefix = run_files[k].prefix;
		int dumps = strcmp(prefix, "particles") == 0 || strcmp(prefix, "mesh") == 0;
		static const char *const index_ext[] = { ".pvd", ".vtk.series" };
		for (int i = 0; dumps && i < 2; ++i) {
			size_t el = strlen(index_ext[i]);
			if (len > el && strcmp(name + len - el, index_ext[i]) == 0 && prefix_matches(name, len - el, prefix))
				return 1;
		}
		const char *dot = strrchr(name, '.');
		if (dot == NULL)
			continue;
		int ext_ok = 0;
		for (int e = 0; e < 3 && run_files[k].exts[e] != NULL; ++e)
			ext_ok |= strcmp(dot + 1, run_files[k].exts[e]) == 0;
		size_t digits = 0, stem = (size_t)(dot - name);
		while (digits < stem && name[stem - 1 - digits] >= '0' && name[stem - 1 - digits] <= '9')
			++digits;
		if (ext_ok && digits >= 6 && stem > digits && name[stem - digits - 1] == '_' &&
		    prefix_matches(name, stem - digits - 1, prefix))
			return 1;
	}
	return 0;
}

// Refuse an --out directory that holds an earlier run's files, or remove exactly those with
// --overwrite. A directory that does not exist yet holds none. Returns an exit status.
static int check_earlier_run(const run_options *o)
{
	DIR *d = opendir(o->out_dir);
	if (d == NULL)
		return errno == ENOENT ? HSPH_EXIT_OK : (hsph_cli_error("%s: cannot read the output directory: %s",
		                                                        o->out_dir, strerror(errno)), HSPH_EXIT_RUNTIME);
	size_t found = 0, path_size = strlen(o->out_dir) + 2 + 256;
	char example[256] = "";
	char *path = malloc(path_size);
	int status = path == NULL ? HSPH_EXIT_RUNTIME : HSPH_EXIT_OK;
	if (path == NULL)
		hsph_cli_error("out of memory");
	struct dirent *e;
	while (status == HSPH_EXIT_OK && (e = readdir(d)) != NULL) {
		if (!is_run_file(e->d_name) || strlen(e->d_name) >= 256)
			continue;
		if (found++ == 0)
			snprintf(example, sizeof example, "%s", e->d_name);
		if (!o->overwrite)
			continue;
		snprintf(path, path_size, "%s/%s", o->out_dir, e->d_name);
		if (remove(path) != 0) {
			hsph_cli_error("%s: cannot remove the earlier run's file: %s", path, strerror(errno));
			status = HSPH_EXIT_RUNTIME;
		}
	}
	closedir(d);
	free(path);
	if (status == HSPH_EXIT_OK && found > 0 && !o->overwrite) {
		hsph_cli_error("run: %s holds %zu file%s of an earlier run (%s%s); one series must not mix two runs: "
		               "pass --overwrite to remove %s, or choose another --out",
		               o->out_dir, found, found == 1 ? "" : "s", example, found > 1 ? ", ..." : "",
		               found == 1 ? "it" : "them");
		status = HSPH_EXIT_USAGE;
	}
	return status;
}

// The series indexes of the dumps, DIR/particles.pvd and DIR/mesh_NAME.pvd (.vtk.series with
// --dump-format vtk), one per series rather than one for the run: a viewer then loads each as a plain
// PolyData or UnstructuredGrid, to which its filters apply, rather than as a multiblock of both.
static int open_series(run_state *s)
{
	const run_options *o = s->o;
	const char *ext = o->legacy_vtk ? "vtk.series" : "pvd";
	char error[1024];
	size_t n = hsph_world_mesh_count(s->world);
	if (n > 0 && (s->mesh_series = calloc(n, sizeof *s->mesh_series)) == NULL) {
		hsph_cli_error("out of memory");
		return -1;
	}
	s->meshes = n;
	if (s->fluid) {
		snprintf(s->dump_path, s->dump_path_size, "%s/particles.%s", o->out_dir, ext);
		if (hsph_series_open(s->dump_path, &s->particle_series, error, sizeof error) != HSPH_OK) {
			hsph_cli_error("%s", error);
			return -1;
		}
	}
	for (size_t k = 0; k < n; ++k) {
		hsph_mesh_view view;
		if (hsph_mesh_get_view(s->world, hsph_world_mesh_at(s->world, k), &view, sizeof view) != HSPH_OK)
			continue;
		snprintf(s->dump_path, s->dump_path_size, "%s/mesh_%s.%s", o->out_dir, view.name, ext);
		if (hsph_series_open(s->dump_path, &s->mesh_series[k], error, sizeof error) != HSPH_OK) {
			hsph_cli_error("%s", error);
			return -1;
		}
	}
	return 0;
}

int hsph_cli_run(int argc, char **argv)
{
	run_options o;
	int status = parse_options(argc, argv, &o);
	if (status != HSPH_EXIT_OK)
		return status < 0 ? HSPH_EXIT_OK : status;

	hsph_scene *scene;
	hsph_world *world;
	status = hsph_cli_load(o.scene, &scene, &world);
	if (status != HSPH_EXIT_OK)
		return status;
	hsph_run_settings settings;
	memset(&settings, 0, sizeof settings);
	hsph_scene_get_run_settings(scene, &settings, sizeof settings);
	hsph_render_settings render;
	hsph_render_settings_init(&render, sizeof render);
	hsph_scene_get_render_settings(scene, &render, sizeof render);
	// What the solver-cap warning below names, read before the scene goes (it used to be read from
	// the destroyed scene).
	const double step_budget_ms = (double)hsph_scene_world_def(scene)->step_budget_ms;
	const unsigned max_solver_iterations = (unsigned)hsph_scene_world_def(scene)->max_solver_iterations;
	// Fluid comes from blocks, emitters and plugins (which may add particles); a scene with none of
	// them is a mesh-only one, and empty particle and surface files would only clutter its series.
	hsph_world_info start_info;
	memset(&start_info, 0, sizeof start_info);
	hsph_world_get_info(world, &start_info, sizeof start_info);
	const int fluid = hsph_scene_block_count(scene) > 0 || hsph_world_emitter_at(world, 0).index != 0 ||
	                  hsph_world_plugin_count(world) > 0 || start_info.particles > 0;
	// One speed scale for every picture of the run, so that a colour means the same speed in each
	// (the legend says "fixed"); from the scene's gravity and domain, hence read before it goes.
	const char *scale_origin = NULL;
	const int snapshots_on = o.snapshot_every > 0 || o.snapshot_dt > 0.0;
	if (snapshots_on && render.color_by == HSPH_RENDER_COLOR_SPEED) {
		hsph_particle_view pv;
		memset(&pv, 0, sizeof pv);
		hsph_world_get_particles(world, &pv, sizeof pv);
		render.speed_max = (float)hsph_cli_speed_scale(&render, hsph_scene_world_def(scene),
		                                               hsph_cli_fastest(pv.count, pv.vx, pv.vy, pv.vz), &scale_origin);
	}
	hsph_scene_destroy(scene);

	run_state s;
	memset(&s, 0, sizeof s);
	s.o = &o;
	s.world = world;
	s.fluid = fluid;
	s.last_dump = UINT64_MAX;
	s.last_snapshot = UINT64_MAX;
	s.last_surface = UINT64_MAX;
	s.dump_when.every = o.dump_every, s.dump_when.dt = o.dump_dt;
	s.snapshot_when.every = o.snapshot_every, s.snapshot_when.dt = o.snapshot_dt;
	s.surface_when.every = o.surface_every, s.surface_when.dt = o.surface_dt;
	s.bar.mode = o.quiet ? PROGRESS_OFF : isatty(STDERR_FILENO) ? PROGRESS_BAR : PROGRESS_LINES;
	if (s.bar.mode == PROGRESS_LINES && progress_interval(&s.bar.interval) != 0) {
		status = HSPH_EXIT_USAGE;
		hsph_world_destroy(world);
		return status;
	}
	hsph_stats_csv *csv = NULL;
	status = HSPH_EXIT_RUNTIME;
	char error[1024];

	if (o.have_threads && hsph_world_set_num_threads(world, (int)o.threads) != HSPH_OK) {
		hsph_cli_error("run: %s", hsph_world_last_error(world));
		status = HSPH_EXIT_USAGE;
		goto done;
	}
	// Before anything is written: a refused run must leave the earlier run's files, its statistics
	// among them, as they were.
	if (schedule_on(&s.dump_when) || snapshots_on || schedule_on(&s.surface_when)) {
		int rc = check_earlier_run(&o);
		if (rc != HSPH_EXIT_OK) {
			status = rc;
			goto done;
		}
	}
	if (o.stats_path != NULL) {
		if (make_parent_dir(o.stats_path) != 0)
			goto done;
		if (hsph_stats_csv_open(o.stats_path, &csv, error, sizeof error) != HSPH_OK) {
			hsph_cli_error("%s", error);
			goto done;
		}
	}
	if (schedule_on(&s.dump_when) || snapshots_on) {
		if (hsph_cli_mkdir_p(o.out_dir) != 0) {
			hsph_cli_error("%s: cannot create the output directory: %s", o.out_dir, strerror(errno));
			goto done;
		}
		s.dump_path_size = strlen(o.out_dir) + 140; // room for mesh_NAME_ with a 64-character name
		if ((s.dump_path = malloc(s.dump_path_size)) == NULL) {
			hsph_cli_error("out of memory");
			goto done;
		}
		if (schedule_on(&s.dump_when) && open_series(&s) != 0)
			goto done;
	}

	if (snapshots_on &&
	    hsph_cli_snapshots_open(&render, o.out_dir, (hsph_cli_picture)o.snapshot_format, &s.snapshots) != 0)
		goto done;
	if (schedule_on(&s.surface_when) && !fluid && !o.quiet)
		hsph_cli_error("run: note: %s has no fluid (no block, emitter or plugin): --surface-every/--surface-dt writes no surface "
		               "files",
		               o.scene);
	if (schedule_on(&s.surface_when) && fluid) {
		if (hsph_cli_mkdir_p(o.out_dir) != 0) {
			hsph_cli_error("%s: cannot create the output directory: %s", o.out_dir, strerror(errno));
			goto done;
		}
		s.surface_path_size = strlen(o.out_dir) + 40;
		if ((s.surface_path = malloc(s.surface_path_size)) == NULL || hsph_surface_create(&s.surface) != HSPH_OK) {
			hsph_cli_error("out of memory");
			goto done;
		}
	}

	const double t0 = hsph_world_time(world);
	const double end = o.have_time ? o.time : settings.end_time;
	int warned_cap = 0; // dfsph: one warning per run when a solve stops at its iteration cap
	const double fixed_dt = settings.dt;
	// A fixed-dt run to an end time stops within this of it: what is left then is rounding, not a
	// step (the step before took it in).
	const double end_slack = 1e-9 * fixed_dt;

	struct sigaction sa;
	memset(&sa, 0, sizeof sa);
	sa.sa_handler = on_signal;
	sigemptyset(&sa.sa_mask);
	sigaction(SIGINT, &sa, NULL);
	sigaction(SIGTERM, &sa, NULL);

	double wall_start = hsph_cli_now();
	s.bar.start = s.bar.last = wall_start;
	double step_ms = 0.0, particle_steps = 0.0;
	uint64_t steps = 0;
	if (write_dump(&s, 0) != 0 || write_snapshot(&s, 0) != 0 || write_surface(&s, 0) != 0)
		goto done;

	for (;;) {
		if (interrupted)
			break;
		double t = hsph_world_time(world);
		if (o.have_steps ? steps >= o.steps : fixed_dt > 0.0 ? !(end - t > end_slack) : !(t < end))
			break;
		// The nearest of the end and the next output times: the step goes no further.
		double target = o.have_steps ? INFINITY : end;
		target = fmin(target, fmin(schedule_time(&s.dump_when),
		                           fmin(schedule_time(&s.snapshot_when), schedule_time(&s.surface_when))));
		hsph_result r;
		if (fixed_dt > 0.0) {
			// The step that reaches the target takes what is left: a hair more than dt (rounding in
			// the times) too, rather than leave a sliver step after it.
			double dt = fixed_dt, left = target - t;
			if (left <= fixed_dt * (1.0 + 1e-9))
				dt = left;
			r = hsph_world_step(world, dt);
		} else if (isfinite(target)) {
			r = hsph_world_step_toward(world, target);
		} else {
			r = hsph_world_step(world, HSPH_DT_AUTO);
		}
		if (r != HSPH_OK) {
			progress_clear(&s.bar);
			hsph_cli_error("step %" PRIu64 " at t = %.9g s failed (%s): %s", steps, hsph_world_time(world),
			               hsph_result_string(r), hsph_world_last_error(world));
			// Keep the state the failure left for diagnosis: the fluid as it was before the step after
			// a fluid failure; after a mesh failure the fluid has moved and the meshes have not.
			if (schedule_on(&s.dump_when) && s.last_dump != steps && write_dump(&s, steps) == 0)
				hsph_cli_error("wrote the state after the failed step to %s", s.dump_path);
			goto done;
		}
		++steps;
		hsph_step_stats st;
		memset(&st, 0, sizeof st);
		hsph_world_get_step_stats(world, &st, sizeof st);
		step_ms += st.wall_ms;
		particle_steps += st.particles;
		if (st.solver_capped != 0 && !warned_cap) {
			progress_clear(&s.bar);
			const int density = (st.solver_capped & 5u) != 0, budget = (st.solver_capped & 12u) != 0;
			char why[96];
			if (budget)
				snprintf(why, sizeof why, "by step_budget_ms = %g ms", step_budget_ms);
			else
				snprintf(why, sizeof why, "at max_solver_iterations = %u",
				         max_solver_iterations);
			hsph_cli_error("warning: at t = %.6g s the %s solve was stopped %s with an average density error of %.3g "
			               "(more steps may do the same; this is said once per run, the statistics' solver_capped "
			               "column has every one)",
			               st.time, density ? "constant-density" : "divergence-free", why,
			               (double)(density ? st.density_error_mean : st.divergence_error_mean));
			warned_cap = 1;
		}
		if (csv != NULL && hsph_stats_csv_write(csv, &st) != HSPH_OK) {
			progress_clear(&s.bar);
			hsph_cli_error("%s: writing the statistics failed", o.stats_path);
			goto done;
		}
		t = hsph_world_time(world);
		if (schedule_due(&s.dump_when, steps, t) && write_dump(&s, steps) != 0)
			goto done;
		if (schedule_due(&s.snapshot_when, steps, t) && write_snapshot(&s, steps) != 0)
			goto done;
		if (schedule_due(&s.surface_when, steps, t) && write_surface(&s, steps) != 0)
			goto done;
		double fraction = o.have_steps ? (o.steps ? (double)steps / (double)o.steps : 1.0)
		                               : (end > t0 ? (t - t0) / (end - t0) : 1.0);
		progress_show(&s.bar, fraction, t, o.have_steps ? -1.0 : end, steps, o.steps, 0);
	}
	if (write_dump(&s, steps) != 0 || write_snapshot(&s, steps) != 0 || write_surface(&s, steps) != 0)
		goto done;
	{
		hsph_stats_csv *c = csv;
		csv = NULL;
		if (hsph_stats_csv_close(c) != HSPH_OK) {
			progress_clear(&s.bar);
			hsph_cli_error("%s: writing the statistics failed", o.stats_path);
			goto done;
		}
	}
	progress_clear(&s.bar);
	double wall = hsph_cli_now() - wall_start;

	if (!o.quiet) {
		hsph_world_info info;
		memset(&info, 0, sizeof info);
		hsph_world_get_info(world, &info, sizeof info);
		double t = hsph_world_time(world);
		printf("run: %s: %" PRIu64 " steps%s, simulated %.6g s (t = %.6g to %.6g s) in %.3f s of wall time "
		       "(%.3f s stepping), ",
		       o.scene, steps, fixed_dt > 0.0 ? " of fixed dt" : " (adaptive)", t - t0, t0, t, wall, step_ms * 1e-3);
		if (particle_steps > 0.0)
			printf("%.1f ns per particle-step", step_ms * 1e6 / particle_steps);
		else
			printf("no particle-steps");
		if (o.have_threads)
			printf(" on %u thread%s", (unsigned)o.threads, o.threads == 1 ? "" : "s");
		printf("; %u particles at the end", (unsigned)info.particles);
		if (s.dumps > 0) {
			// Each kind of file by its count: the particle files, the mesh files (one per mesh and
			// dump), and the series indexes that list them.
			const char *ext = o.legacy_vtk ? "vtk" : o.particles_vtu ? "vtu" : "vtp";
			printf("; %u dumps in %s/: %u particle files (.%s)", s.dumps, o.out_dir, s.particle_files, ext);
			if (s.mesh_files > 0)
				printf(", %u mesh files (.%s)", s.mesh_files, o.legacy_vtk ? "vtk" : "vtu");
			unsigned indexes = (s.particle_files > 0) + (unsigned)(s.mesh_files > 0 ? s.meshes : 0);
			printf(", %u %s index%s", indexes, o.legacy_vtk ? ".vtk.series" : ".pvd", indexes == 1 ? "" : "es");
		}
		if (hsph_cli_snapshot_count(s.snapshots) > 0) {
			printf("; %u pictures (.%s) in %s/", hsph_cli_snapshot_count(s.snapshots),
			       o.snapshot_format == HSPH_CLI_PPM ? "ppm" : "png", o.out_dir);
			if (scale_origin != NULL)
				printf(" (speed colours 0 to %.3g m/s in every one: %s)", (double)render.speed_max, scale_origin);
		}
		if (s.surfaces > 0)
			printf("; %u surface meshes (.ply) in %s/", s.surfaces, o.out_dir);
		if (o.stats_path != NULL)
			printf("; statistics in %s", o.stats_path);
		printf(".\n");
		if (info.recovered_particles > 0) {
			hsph_failure_info f;
			memset(&f, 0, sizeof f);
			hsph_world_get_failure(world, &f, sizeof f);
			printf("run: on_instability = recover removed %" PRIu64 " blown-up particles in all; the last "
			       "recovery at t = %.6g s: %s\n",
			       info.recovered_particles, f.time, hsph_world_last_error(world));
		}
		if (fflush(stdout) != 0) {
			hsph_cli_error("run: writing to stdout failed");
			goto done;
		}
	}
	if (!interrupted && o.movie != NULL && make_movie(&o) != 0)
		goto done;
	if (interrupted) {
		hsph_cli_error("run: interrupted after %" PRIu64 " steps at t = %.9g s", steps, hsph_world_time(world));
		status = 128 + SIGINT;
		goto done;
	}
	status = HSPH_EXIT_OK;

done:
	progress_clear(&s.bar);
	if (csv != NULL)
		hsph_stats_csv_close(csv);
	free(s.dump_path);
	hsph_series_close(s.particle_series);
	for (size_t k = 0; k < s.meshes; ++k)
		hsph_series_close(s.mesh_series[k]);
	free(s.mesh_series);
	hsph_cli_snapshots_close(s.snapshots);
	hsph_surface_destroy(s.surface);
	free(s.surface_path);
	hsph_world_destroy(world);
	return status;
}
