// hemosph bench: what its sections share. bench.c parses the options and runs the sections of the
// dam break, the surface, the FEM, the vessel scene and the renderer; bench_realtime.c the real-time
// table of the trainer scenes (issues 19 and 20).
#ifndef HSPH_CLI_BENCH_H
#define HSPH_CLI_BENCH_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "hemosph/hemosph.h"

// The dam break of the bench: a block a x 2a x a of about `particles` particles at the corner of a
// 4a x 2.5a x a box, spacing 0.01 m, water-like fluid, on `threads` threads with the given solver
// (hsph_solver) and surface tension on (the default sigma) or off. On failure the library's message
// is in `error` and the result is returned.
hsph_result hsph_cli_bench_dam_world(uint64_t particles, unsigned threads, int tension, int solver, hsph_world **out,
                                     char *error, size_t error_size);

// The phases of hsph_step_stats, summed over steps, then scaled into means per step (ms).
typedef struct hsph_cli_bench_phases {
	double grid_ms, density_ms, forces_ms, integrate_ms, fem_ms, sources_ms, coupling_ms;
} hsph_cli_bench_phases;
void hsph_cli_bench_phases_add(hsph_cli_bench_phases *p, const hsph_step_stats *st);
void hsph_cli_bench_phases_scale(hsph_cli_bench_phases *p, double factor);

// qsort's comparison of doubles, ascending.
int hsph_cli_bench_compare_double(const void *a, const void *b);

// The real-time table: every scene x solver x thread count, run for sim_time seconds of simulated
// time after warmup_time seconds that are not timed. A scene is a path to a scene file ("NAME" alone
// means scenes/NAME.ini) or "dam:N", the dam break of about N particles.
typedef struct hsph_cli_realtime_options {
	const char *const *scenes;
	size_t scene_count;
	const uint64_t *threads;
	size_t thread_count;
	const int *solvers;       // hsph_solver values
	size_t solver_count;
	double sim_time;          // s of simulated time per row
	double warmup_time;       // s of simulated time stepped before each row's timing
	FILE *csv;                // one CSV row per table row, or NULL
} hsph_cli_realtime_options;

// Prints the two tables and writes the CSV rows. Returns an exit status: HSPH_EXIT_OK when every row
// was measured or reported as unsupported, HSPH_EXIT_USAGE for a scene that does not parse,
// HSPH_EXIT_RUNTIME when a row failed (the table still goes on with the other rows).
int hsph_cli_bench_realtime(const hsph_cli_realtime_options *options);

// The CSV header of hsph_cli_bench_realtime's rows.
extern const char hsph_cli_realtime_csv_header[];

#endif
