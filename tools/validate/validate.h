// The validation cases of `hemosph validate` and of the Check suite `validation` (issue 22): flows and
// solids with exact answers, built through the public API only, as any host builds a world. Each case
// measures one or more quantities against the analytic value and reports them as rows of the table
// (docs/validation.md): what was measured, the analytic value, the error in the goal's unit, the goal
// fixed in the docs before tuning, and whether it was met. A case that misses its goal says what
// limits it (resolution, boundary model, kernel); the goal is never loosened to make it pass.
#ifndef HSPH_VALIDATE_H
#define HSPH_VALIDATE_H

#include <stdio.h>

#include "hemosph/hemosph.h"
#include "hemosph/mesh.h"

#define HSPH_VALIDATION_MAX_ROWS 16

typedef struct hsph_validation_options {
	int quick;                 // coarser and shorter: what `make check` runs (and `--quick`)
	hsph_solver solver;        // the pressure solver of the fluid cases (solid-only cases ignore it)
	int num_threads;           // hsph_world_set_num_threads(); 0: the library's default
	const char *out_dir;       // where to write NAME.csv (and NAME.png); NULL: write nothing
	FILE *log;                 // progress lines for a human (NULL: silent)
} hsph_validation_options;

typedef struct hsph_validation_row {
	char quantity[96];         // what was measured, e.g. "steady peak speed" or "Q at G = 50 Pa/m"
	double measured;           // in the unit of `unit`
	double analytic;
	char unit[16];             // of measured and analytic: "m/s", "um", "1/s", "deg"...
	double error;              // in the goal's unit (see error_unit); >= 0
	char error_unit[16];       // "%" (of `analytic`, or of the peak where the case says so), "deg"...
	double goal;               // the documented goal, same unit as error
	int pass;                  // error <= goal
	// A miss the docs record, with what limits it (out->limited_by), e.g. the default mesh's locking
	// that refinement removes: `make check` (the Check suite) then asserts only that the row was
	// measured (finite), and asserts the goal on the rows that meet it; the table still prints it as
	// MISSED. Set with hsph_validation_known_miss(); never to hide a row that used to pass.
	int known_miss;
} hsph_validation_row;

typedef enum hsph_validation_status {
	HSPH_VALIDATION_MEASURED = 0,     // rows are filled (each may pass or miss)
	HSPH_VALIDATION_UNSUPPORTED = 1,  // the library refused the world (e.g. a solver that cannot do it)
	HSPH_VALIDATION_FAILED = 2        // the world could not be built or stepped: `message` says why
} hsph_validation_status;

typedef struct hsph_validation_result {
	hsph_validation_status status;
	int row_count;
	hsph_validation_row rows[HSPH_VALIDATION_MAX_ROWS];
	char limited_by[256];      // for a missed goal: what limits it (empty when every row passes)
	char message[512];         // for UNSUPPORTED/FAILED: the library's message
	double wall_s;             // filled by hsph_validation_run_case()
	long steps;                // steps the case took (all its worlds)
} hsph_validation_result;

typedef void hsph_validation_case_fn(const hsph_validation_options *opts, hsph_validation_result *out);

typedef struct hsph_validation_case {
	const char *name;          // for --case: "poiseuille", "taylor_green", ...
	const char *title;         // one line for the table's header
	hsph_validation_case_fn *run;
} hsph_validation_case;

// The registered cases, in the table's order.
int hsph_validation_case_count(void);
const hsph_validation_case *hsph_validation_case_at(int index);
const hsph_validation_case *hsph_validation_case_find(const char *name);

// Runs one case (zeroes `out`, times it).
void hsph_validation_run_case(const hsph_validation_case *c, const hsph_validation_options *opts,
                              hsph_validation_result *out);

// Helpers for the cases -------------------------------------------------------------------------

// Appends a row; error = |measured - analytic| / |scale| * 100 in "%" (scale: the analytic value or
// the peak the goal is relative to). A NaN goal_percent makes a row with no goal (shown for the reader;
// it passes). Returns the row (NULL when the table is full).
hsph_validation_row *hsph_validation_add_percent(hsph_validation_result *out, const char *quantity,
                                                 double measured, double analytic, const char *unit,
                                                 double scale, double goal_percent);
// Appends a row whose error is |measured - analytic| in the row's own unit (e.g. a phase in degrees).
hsph_validation_row *hsph_validation_add_absolute(hsph_validation_result *out, const char *quantity,
                                                  double measured, double analytic, const char *unit,
                                                  double goal);
// Marks a missed row as a documented miss (see hsph_validation_row.known_miss); a row that passes is
// left as it is (a documented miss that now meets its goal is a pass).
void hsph_validation_known_miss(hsph_validation_row *row);
// Marks the result FAILED or UNSUPPORTED with a message (printf-style).
void hsph_validation_fail(hsph_validation_result *out, hsph_validation_status status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
// A mesh definition with the library's defaults and the nodes and tetrahedra of `data` (generated by
// hsph_mesh_generate_box/_tube), named `name`; the case sets its material or `rigid` on it.
hsph_mesh_def hsph_validation_mesh_def(const hsph_mesh_data *data, const char *name);
// Opens OUT_DIR/NAME (e.g. "poiseuille_profile.csv") for writing, or returns NULL when opts->out_dir
// is NULL; on an error it prints a line to opts->log and returns NULL.
FILE *hsph_validation_open_output(const hsph_validation_options *opts, const char *name);
// Writes a line plot of one or more series as a PNG (OUT_DIR/NAME): series k is ys[k][0..n-1] over
// xs[0..n-1]; the first series is drawn as points (measured), the others as lines (analytic).
// Does nothing when opts->out_dir is NULL. Returns 0 on success.
int hsph_validation_plot(const hsph_validation_options *opts, const char *name, const double *xs,
                         const double *const *ys, int series_count, int n);

#endif
