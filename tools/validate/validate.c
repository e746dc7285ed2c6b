// The registry of validation cases, the rows' arithmetic and the outputs (CSV files are the cases'
// own; the plot is here). docs/validation.md describes the cases and their goals.
#define _POSIX_C_SOURCE 200809L

#include "validate.h"

#include <math.h>
#include <stdarg.h>
#include <string.h>
#include <time.h>

#include "cases.h"

// The table's order: the numbering (docs/validation.md). A new case adds its line here and
// its declaration in cases.h.
static const hsph_validation_case *const registered_cases[] = {
	HSPH_VALIDATION_CASE_LIST
};

int hsph_validation_case_count(void)
{
	return (int)(sizeof registered_cases / sizeof registered_cases[0]) - 1; // the list ends in NULL
}

const hsph_validation_case *hsph_validation_case_at(int index)
{
	if (index < 0 || index >= hsph_validation_case_count())
		return NULL;
	return registered_cases[index];
}

const hsph_validation_case *hsph_validation_case_find(const char *name)
{
	for (int i = 0; i < hsph_validation_case_count(); ++i)
		if (strcmp(registered_cases[i]->name, name) == 0)
			return registered_cases[i];
	return NULL;
}

static double seconds_now(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void hsph_validation_run_case(const hsph_validation_case *c, const hsph_validation_options *opts,
                              hsph_validation_result *out)
{
	memset(out, 0, sizeof *out);
	double start = seconds_now();
	c->run(opts, out);
	out->wall_s = seconds_now() - start;
}

static hsph_validation_row *add_row(hsph_validation_result *out, const char *quantity, double measured,
                                    double analytic, const char *unit)
{
	if (out->row_count >= HSPH_VALIDATION_MAX_ROWS)
		return NULL;
	hsph_validation_row *row = &out->rows[out->row_count++];
	memset(row, 0, sizeof *row);
	snprintf(row->quantity, sizeof row->quantity, "%s", quantity);
	snprintf(row->unit, sizeof row->unit, "%s", unit);
	row->measured = measured;
	row->analytic = analytic;
	return row;
}

hsph_validation_row *hsph_validation_add_percent(hsph_validation_result *out, const char *quantity,
                                                 double measured, double analytic, const char *unit,
                                                 double scale, double goal_percent)
{
	hsph_validation_row *row = add_row(out, quantity, measured, analytic, unit);
	if (!row)
		return NULL;
	// A NaN measurement (a blow-up) is an error of +inf: it never passes.
	double error = fabs(measured - analytic) / fabs(scale) * 100.0;
	row->error = isfinite(error) ? error : INFINITY;
	snprintf(row->error_unit, sizeof row->error_unit, "%%");
	row->goal = goal_percent;
	// A NaN goal: a row for the reader with no goal of its own (printed "-", never a miss).
	row->pass = isnan(goal_percent) || row->error <= goal_percent;
	return row;
}

hsph_validation_row *hsph_validation_add_absolute(hsph_validation_result *out, const char *quantity,
                                                  double measured, double analytic, const char *unit,
                                                  double goal)
{
	hsph_validation_row *row = add_row(out, quantity, measured, analytic, unit);
	if (!row)
		return NULL;
	double error = fabs(measured - analytic);
	row->error = isfinite(error) ? error : INFINITY;
	snprintf(row->error_unit, sizeof row->error_unit, "%s", unit);
	row->goal = goal;
	row->pass = row->error <= goal;
	return row;
}

void hsph_validation_known_miss(hsph_validation_row *row)
{
	if (row != NULL && !row->pass)
		row->known_miss = 1;
}

void hsph_validation_fail(hsph_validation_result *out, hsph_validation_status status, const char *fmt, ...)
{
	out->status = status;
	va_list args;
	va_start(args, fmt);
	vsnprintf(out->message, sizeof out->message, fmt, args);
	va_end(args);
}

hsph_mesh_def hsph_validation_mesh_def(const hsph_mesh_data *data, const char *name)
{
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.name = name;
	def.node_count = data->node_count;
	def.nodes = data->nodes;
	def.tet_count = data->tet_count;
	def.tets = data->tets;
	return def;
}

FILE *hsph_validation_open_output(const hsph_validation_options *opts, const char *name)
{
	if (!opts->out_dir)
		return NULL;
	char path[4096];
	snprintf(path, sizeof path, "%s/%s", opts->out_dir, name);
	FILE *f = fopen(path, "w");
	if (!f && opts->log)
		fprintf(opts->log, "validate: cannot write %s\n", path);
	return f;
}
