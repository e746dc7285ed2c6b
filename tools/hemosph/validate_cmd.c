// hemosph validate: the flows and solids with exact answers (tools/validate/, docs/validation.md),
// as a table: case, quantity, measured, analytic, error, goal, pass.
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "../validate/validate.h"

static void print_result(const hsph_validation_case *c, const hsph_validation_result *r, FILE *csv,
                         const char *solver_name)
{
	if (r->status != HSPH_VALIDATION_MEASURED) {
		const char *what = r->status == HSPH_VALIDATION_UNSUPPORTED ? "unsupported" : "failed";
		printf("%-14s %s: %s\n", c->name, what, r->message);
		if (csv)
			fprintf(csv, "%s,%s,%s,,,,,,,,\"%s\"\n", c->name, solver_name, what, r->message);
		return;
	}
	for (int i = 0; i < r->row_count; ++i) {
		const hsph_validation_row *row = &r->rows[i];
		char goal[16] = "-";
		if (!isnan(row->goal))
			snprintf(goal, sizeof goal, "%.3g", row->goal);
		printf("%-14s %-44s %12.5g %12.5g %-6s %8.3g %-3s %6s  %s\n", i == 0 ? c->name : "", row->quantity,
		       row->measured, row->analytic, row->unit, row->error, row->error_unit, goal,
		       isnan(row->goal) ? "(no goal)" : row->pass ? "pass" : row->known_miss ? "MISSED (documented)" : "MISSED");
		if (csv)
			fprintf(csv, "%s,%s,%s,\"%s\",%.9g,%.9g,%s,%.6g,%s,%.6g,%s\n", c->name, solver_name,
			        row->pass ? "pass" : row->known_miss ? "missed_documented" : "missed", row->quantity, row->measured, row->analytic, row->unit,
			        row->error, row->error_unit, row->goal, "");
	}
	if (r->limited_by[0])
		printf("%-14s limited by: %s\n", "", r->limited_by);
	printf("%-14s (%ld steps, %.1f s)\n", "", r->steps, r->wall_s);
}

int hsph_cli_validate(int argc, char **argv)
{
	hsph_cli_args args = { argc, argv, 1, "validate" };
	hsph_validation_options opts;
	memset(&opts, 0, sizeof opts);
	opts.solver = HSPH_SOLVER_WCSPH;
	opts.log = stderr;
	const char *only = NULL;
	const char *name, *value;
	char name_buf[64];
	while (hsph_cli_next(&args, &name, &value, name_buf, sizeof name_buf)) {
		if (!name) {
			hsph_cli_error("validate: unexpected argument '%s'", value);
			return HSPH_EXIT_USAGE;
		}
		if (strcmp(name, "--quick") == 0) {
			opts.quick = 1;
		} else if (strcmp(name, "--quiet") == 0) {
			opts.log = NULL;
		} else if (strcmp(name, "--case") == 0) {
			if (!(only = hsph_cli_value(&args, name, value)))
				return HSPH_EXIT_USAGE;
			if (!hsph_validation_case_find(only)) {
				hsph_cli_error("validate: no case '%s' (the cases: see 'hemosph validate --list')", only);
				return HSPH_EXIT_USAGE;
			}
		} else if (strcmp(name, "--solver") == 0) {
			const char *s = hsph_cli_value(&args, name, value);
			if (!s)
				return HSPH_EXIT_USAGE;
			if (strcmp(s, "wcsph") == 0)
				opts.solver = HSPH_SOLVER_WCSPH;
			else if (strcmp(s, "dfsph") == 0)
				opts.solver = HSPH_SOLVER_DFSPH;
			else {
				hsph_cli_error("validate: --solver '%s': wcsph or dfsph", s);
				return HSPH_EXIT_USAGE;
			}
		} else if (strcmp(name, "--threads") == 0) {
			const char *s = hsph_cli_value(&args, name, value);
			uint64_t n = 0;
			if (!s || hsph_cli_parse_u64(s, "--threads", 0, 1024, &n) != 0)
				return HSPH_EXIT_USAGE;
			opts.num_threads = (int)n;
		} else if (strcmp(name, "--out") == 0) {
			if (!(opts.out_dir = hsph_cli_value(&args, name, value)))
				return HSPH_EXIT_USAGE;
		} else if (strcmp(name, "--list") == 0) {
			for (int i = 0; i < hsph_validation_case_count(); ++i)
				printf("%-14s %s\n", hsph_validation_case_at(i)->name, hsph_validation_case_at(i)->title);
			return HSPH_EXIT_OK;
		} else {
			hsph_cli_error("validate: unknown option '%s'", name);
			hsph_cli_usage("validate", stderr);
			return HSPH_EXIT_USAGE;
		}
	}
	if (opts.out_dir && hsph_cli_mkdir_p(opts.out_dir) != 0) {
		hsph_cli_error("validate: cannot create the directory '%s'", opts.out_dir);
		return HSPH_EXIT_RUNTIME;
	}
	const char *solver_name = opts.solver == HSPH_SOLVER_DFSPH ? "dfsph" : "wcsph";
	FILE *csv = NULL;
	if (opts.out_dir) {
		csv = hsph_validation_open_output(&opts, "validation.csv");
		if (!csv)
			return HSPH_EXIT_RUNTIME;
		fprintf(csv, "case,solver,status,quantity,measured,analytic,unit,error,error_unit,goal,message\n");
	}
	printf("hemosph validate: solver %s, %s (hemosph %s)\n", solver_name, opts.quick ? "quick" : "full",
	       hsph_version_string());
	printf("%-14s %-44s %12s %12s %-6s %8s %-3s %6s  %s\n", "case", "quantity", "measured", "analytic", "unit",
	       "error", "", "goal", "result");
	int missed = 0, failed = 0;
	for (int i = 0; i < hsph_validation_case_count(); ++i) {
		const hsph_validation_case *c = hsph_validation_case_at(i);
		if (only && strcmp(only, c->name) != 0)
			continue;
		if (opts.log)
			fprintf(opts.log, "validate: %s (%s)...\n", c->name, c->title);
		hsph_validation_result r;
		hsph_validation_run_case(c, &opts, &r);
		print_result(c, &r, csv, solver_name);
		if (r.status == HSPH_VALIDATION_FAILED)
			++failed;
		for (int k = 0; k < r.row_count; ++k)
			missed += !r.rows[k].pass;
	}
	if (csv)
		fclose(csv);
	printf("%d goal(s) missed, %d case(s) failed\n", missed, failed);
	if (failed)
		return HSPH_EXIT_RUNTIME;
	return missed ? HSPH_EXIT_MISSED : HSPH_EXIT_OK;
}
