// The hemosph command line tool: shared helpers of its commands. Like any host, the tool sees only
// the public headers (the Makefile compiles tools/ with -Iinclude alone).
#ifndef HSPH_CLI_H
#define HSPH_CLI_H

#include <stddef.h>
#include <stdint.h>

#include "hemosph/hemosph.h"
#include "hemosph/scene.h"

#if defined(__GNUC__)
#define HSPH_CLI_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define HSPH_CLI_PRINTF(f, a)
#endif

// Exit statuses: documented in the usage text.
enum {
	HSPH_EXIT_OK = 0,
	HSPH_EXIT_RUNTIME = 1,    // a step failed, output could not be written
	HSPH_EXIT_USAGE = 2,      // bad arguments or bad input (scene errors)
	HSPH_EXIT_MISSED = 3      // hemosph validate: every case ran, some goal was missed
};

// The commands; argv[0] is the command name.
int hsph_cli_run(int argc, char **argv);
int hsph_cli_info(int argc, char **argv);
int hsph_cli_bench(int argc, char **argv);
int hsph_cli_render(int argc, char **argv);
int hsph_cli_validate(int argc, char **argv);

// Picture files: PNG (the tools' one PNG writer, tools/png/) or binary PPM (the renderer's writer).
typedef enum hsph_cli_picture { HSPH_CLI_PNG = 0, HSPH_CLI_PPM = 1 } hsph_cli_picture;
// The format a path names by its extension (.png or .ppm, any case); -1 for another.
int hsph_cli_picture_of(const char *path);

// The fastest of n velocities (m/s); 0 for none or NULL arrays.
double hsph_cli_fastest(size_t n, const float *vx, const float *vy, const float *vz);
// The fixed top of the speed colour ramp (m/s) of a run's pictures, the one rule for `hemosph run`
// and `hemosph render --scene`: the scene's [render] speed_max when set; else the speed of a free
// fall across the domain along gravity, sqrt(2 |g| L); else (no gravity) the fastest particle of
// the first frame, `first_vmax`; else 1 m/s. *origin says which, for messages.
double hsph_cli_speed_scale(const hsph_render_settings *settings, const hsph_world_def *def, double first_vmax,
                            const char **origin);

// Snapshots of a run (render_cmd.c): DIR/frame_NNNNNN.png (or .ppm). Without OSMesa in the build,
// open fails with a message that says how to get rendering. Each function prints its own errors; 0
// or -1.
typedef struct hsph_cli_snapshots hsph_cli_snapshots;
int hsph_cli_snapshots_open(const hsph_render_settings *settings, const char *dir, hsph_cli_picture format,
                            hsph_cli_snapshots **out);
int hsph_cli_snapshot(hsph_cli_snapshots *s, hsph_world *world, uint64_t step);
unsigned hsph_cli_snapshot_count(const hsph_cli_snapshots *s);
void hsph_cli_snapshots_close(hsph_cli_snapshots *s);
// 1 when this build can render.
int hsph_cli_render_available(void);

// Usage of one command (NULL: all of them) on `out`.
void hsph_cli_usage(const char *command, void *out);

// A message on stderr, prefixed "hemosph: ".
void hsph_cli_error(const char *fmt, ...) HSPH_CLI_PRINTF(1, 2);

// Command line scanning: `--name value` and `--name=value`.
typedef struct hsph_cli_args {
	int argc;
	char **argv;
	int next;                 // index of the next argument
	const char *command;      // for messages
} hsph_cli_args;

// The next argument: returns 1 with *name set to an option name ("--steps") and *value to its
// inline value (after '=') or NULL, or with *name NULL and *value a positional argument; 0 at the end.
int hsph_cli_next(hsph_cli_args *a, const char **name, const char **value, char *name_buf, size_t name_size);
// The value of an option that takes one: the inline value, or the next argument. Prints an error and
// returns NULL if there is none.
const char *hsph_cli_value(hsph_cli_args *a, const char *name, const char *inline_value);

// Strict number parsers: the whole text must be the number. Print an error naming `what` and
// return -1 on failure.
int hsph_cli_parse_u64(const char *text, const char *what, uint64_t min, uint64_t max, uint64_t *out);
int hsph_cli_parse_double(const char *text, const char *what, double min, double max, double *out);
// A comma-separated list split in a malloc'ed copy of the text: (*items)[i] point into *copy, and
// both are the caller's to free. With `what` (for the message), an empty item is refused.
int hsph_cli_split_list(const char *text, const char *what, char **copy, char ***items, size_t *count);
// A comma-separated list of integers in [min, max]; *out is malloc'ed.
int hsph_cli_parse_list(const char *text, const char *what, uint64_t min, uint64_t max, uint64_t **out,
                        size_t *count);

// mkdir -p. Returns 0, or -1 with errno set.
int hsph_cli_mkdir_p(const char *path);

// Monotonic wall clock, seconds.
double hsph_cli_now(void);
// CPU time of the calling thread, seconds (0 where the system has no per-thread clock).
double hsph_cli_thread_cpu_now(void);

// Load a scene and build its world; on failure print the library's message and return the exit
// status (HSPH_EXIT_USAGE for bad input, HSPH_EXIT_RUNTIME otherwise).
int hsph_cli_load(const char *path, hsph_scene **out_scene, hsph_world **out_world);

#endif
