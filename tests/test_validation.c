// The validation cases (tools/validate/, docs/validation.md) at --quick, one Check test per case:
// each row must meet the goal it states (its error in the goal's unit, fixed in the docs before the
// numbers were tuned). A case the library refuses (UNSUPPORTED) is not a failure of the suite; a case
// that cannot run is.
#include <check.h>
#include <math.h>
#include <stdio.h>

#include "suites.h"
#include "../tools/validate/validate.h"

static void run_quick(const hsph_validation_case *c, hsph_solver solver)
{
	hsph_validation_options opts = { 0 };
	opts.quick = 1;
	opts.solver = solver;
	opts.log = NULL;
	hsph_validation_result r;
	hsph_validation_run_case(c, &opts, &r);
	ck_assert_msg(r.status != HSPH_VALIDATION_FAILED, "%s: %s", c->name, r.message);
	if (r.status == HSPH_VALIDATION_UNSUPPORTED)
		return;
	ck_assert_msg(r.row_count > 0, "%s measured nothing", c->name);
	for (int i = 0; i < r.row_count; ++i) {
		const hsph_validation_row *row = &r.rows[i];
		printf("validation %s: %s = %g %s (analytic %g): error %.3g %s, goal %g\n", c->name, row->quantity,
		       row->measured, row->unit, row->analytic, row->error, row->error_unit, row->goal);
		if (row->known_miss) { // documented in docs/validation.md with what limits it
			ck_assert_msg(isfinite(row->measured), "%s: %s was not measured (%g)", c->name, row->quantity,
			              row->measured);
			continue;
		}
		ck_assert_msg(row->pass, "%s: %s = %g %s against %g: error %.3g %s over the goal %g (%s)", c->name,
		              row->quantity, row->measured, row->unit, row->analytic, row->error, row->error_unit,
		              row->goal, r.limited_by);
	}
}

START_TEST(test_validation_case_wcsph)
{
	run_quick(hsph_validation_case_at(_i), HSPH_SOLVER_WCSPH);
}
END_TEST

START_TEST(test_validation_case_dfsph)
{
	run_quick(hsph_validation_case_at(_i), HSPH_SOLVER_DFSPH);
}
END_TEST

START_TEST(test_validation_rows)
{
	// The rows' arithmetic: a percent error of the scale, an absolute one in the row's unit, a NaN
	// measurement never passing.
	hsph_validation_result r = { 0 };
	hsph_validation_row *a = hsph_validation_add_percent(&r, "a", 1.01, 1.0, "m/s", 2.0, 1.0);
	ck_assert_double_eq_tol(a->error, 0.5, 1e-12);
	ck_assert_int_eq(a->pass, 1);
	hsph_validation_row *b = hsph_validation_add_absolute(&r, "phase", 10.0, 4.0, "deg", 5.0);
	ck_assert_double_eq_tol(b->error, 6.0, 1e-12);
	ck_assert_int_eq(b->pass, 0);
	hsph_validation_row *c = hsph_validation_add_percent(&r, "nan", 0.0 / 0.0, 1.0, "m/s", 1.0, 1e30);
	ck_assert_int_eq(c->pass, 0);
	ck_assert_int_eq(r.row_count, 3);
	// A documented miss: only a missed row becomes one.
	hsph_validation_known_miss(a);
	hsph_validation_known_miss(b);
	ck_assert_int_eq(a->known_miss, 0);
	ck_assert_int_eq(b->known_miss, 1);
	for (int i = 0; i < hsph_validation_case_count(); ++i)
		ck_assert_ptr_eq(hsph_validation_case_find(hsph_validation_case_at(i)->name), hsph_validation_case_at(i));
	ck_assert_ptr_null(hsph_validation_case_find("no such case"));
}
END_TEST

Suite *validation_suite(void)
{
	Suite *s = suite_create("validation");
	TCase *rows = tcase_create("rows");
	tcase_add_test(rows, test_validation_rows);
	suite_add_tcase(s, rows);
	TCase *cases = tcase_create("cases");
	tcase_set_timeout(cases, 600);
	int n = hsph_validation_case_count();
	if (n > 0) {
		tcase_add_loop_test(cases, test_validation_case_wcsph, 0, n);
		tcase_add_loop_test(cases, test_validation_case_dfsph, 0, n);
	}
	suite_add_tcase(s, cases);
	return s;
}
