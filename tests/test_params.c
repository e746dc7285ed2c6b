// The range table of every tunable (src/world/params.c, hsph_param) against its readers: the scene key
// tables (src/io/scene_keys.c), the validators of the API and the tables of docs/scene-format.md.
#define _POSIX_C_SOURCE 200809L

#include <check.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/sources.h"
#include "io/scene_internal.h"
#include "world/params.h"
#include "suites.h"
#include "test_util.h"

// Tunables that no scene key names: checked by the API only (say where).
static const hsph_param api_only[] = {
	HSPH_PARAM_SUPPORT_RATIO,         // [fluid] support is checked as support / spacing (finish_fluid)
	HSPH_PARAM_SURFACE_CELL_FRACTION, // hsph_world_extract_surface(); no scene key
	HSPH_PARAM_SURFACE_ISO,
	HSPH_PARAM_TOOL_RADIUS,           // hsph_world_add_tool(); tools have no scene section
	HSPH_PARAM_TOOL_HALF_LENGTH,
	HSPH_PARAM_TOOL_HALF_EXTENTS,
	HSPH_PARAM_TOOL_STIFFNESS,
};

static int is_api_only(hsph_param p)
{
	for (size_t i = 0; i < sizeof api_only / sizeof api_only[0]; ++i)
		if (api_only[i] == p)
			return 1;
	return 0;
}

// Keys whose apply function reads a number against a range (choices, names and paths have none).
static int has_range(const key_spec *k)
{
	return k->apply != hsph__scene_apply_enum && k->apply != hsph__scene_apply_phase_ref &&
	       k->apply != hsph__scene_apply_mesh_file && k->apply != hsph__scene_apply_plugin_path;
}

START_TEST(test_table_entries)
{
	for (int p = 0; p < HSPH_PARAM_COUNT; ++p) {
		hsph_param_info info;
		uint32_t flags = 99;
		ck_assert_int_eq(hsph_param_get_info((hsph_param)p, &info), HSPH_OK);
		ck_assert_int_eq(hsph_param_get_flags((hsph_param)p, &flags), HSPH_OK);
		ck_assert_msg(info.name && *info.name, "param %d has no name", p);
		ck_assert_msg(info.unit && *info.unit, "param %d (%s) has no unit", p, info.name);
		ck_assert_msg(info.min < info.max || (info.min == info.max && flags == 0), "param %d (%s): [%g, %g]", p,
		              info.name, info.min, info.max);
		ck_assert_uint_eq(flags & ~(HSPH_PARAM_MIN_OPEN | HSPH_PARAM_MAX_OPEN), 0);
	}
	uint32_t flags;
	ck_assert_int_eq(hsph_param_get_flags(HSPH_PARAM_COUNT, &flags), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_param_get_flags(HSPH_PARAM_CFL, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_param_get_flags(HSPH_PARAM_EMITTER_HEART_RATE, &flags), HSPH_OK);
	ck_assert_uint_eq(flags, HSPH_PARAM_MIN_OPEN);
}
END_TEST

// Every scene key with an hsph_param is named as the table names it (or is a position, whose range is
// the domain's); no key writes out a range of its own that the table holds under its name; every table
// entry is reached from a scene key or is in api_only.
START_TEST(test_scene_keys_against_table)
{
	int reached[HSPH_PARAM_COUNT] = { 0 };
	for (size_t s = 0; s < hsph__scene_section_count; ++s) {
		const section_spec *sec = &hsph__scene_sections[s];
		for (size_t i = 0; i < sec->key_count; ++i) {
			const key_spec *k = &sec->keys[i];
			if (k->param != NO_PARAM) {
				ck_assert_int_ge(k->param, 0);
				ck_assert_int_lt(k->param, HSPH_PARAM_COUNT);
				hsph_param_info info;
				ck_assert_int_eq(hsph_param_get_info((hsph_param)k->param, &info), HSPH_OK);
				// [simulation] threads is hsph_world_def.num_threads.
				int alias = k->param == HSPH_PARAM_NUM_THREADS && strcmp(k->name, "threads") == 0;
				ck_assert_msg(k->param == HSPH_PARAM_DOMAIN || alias || strcmp(info.name, k->name) == 0,
				              "[%s] %s takes the range of %s", sec->name, k->name, info.name);
				reached[k->param] = 1;
				continue;
			}
			if (!has_range(k))
				continue;
			for (int p = 0; p < HSPH_PARAM_COUNT; ++p) {
				hsph_param_info info;
				uint32_t flags;
				hsph_param_get_info((hsph_param)p, &info);
				hsph_param_get_flags((hsph_param)p, &flags);
				int same = info.min == k->range.min && info.max == k->range.max &&
				           ((flags & HSPH_PARAM_MIN_OPEN) != 0) == (k->range.min_open != 0) &&
				           ((flags & HSPH_PARAM_MAX_OPEN) != 0) == (k->range.max_open != 0);
				ck_assert_msg(!(same && strcmp(info.name, k->name) == 0),
				              "[%s] %s writes out the range of hsph_param %d: use PARAM()", sec->name, k->name, p);
			}
		}
	}
	for (int p = 0; p < HSPH_PARAM_COUNT; ++p) {
		hsph_param_info info;
		hsph_param_get_info((hsph_param)p, &info);
		ck_assert_msg(reached[p] != is_api_only((hsph_param)p), "hsph_param %d (%s): %s", p, info.name,
		              reached[p] ? "a scene key names it, but api_only lists it" : "no scene key, and not in api_only");
	}
}
END_TEST

// A value just outside each bound of every scalar scene key with a param: the parser refuses it with
// the key, the value and the range, and so does the library's check (hsph__param_check, which every
// validator calls), naming the same range.
static double outside(double bound, int open, double span, int below)
{
	if (open)
		return bound;
	double step = bound != 0.0 ? fabs(bound) * 1e-3 : span * 1e-3;
	return below ? bound - step : bound + step;
}

START_TEST(test_just_outside_is_refused_by_both)
{
	int tried = 0;
	for (size_t s = 0; s < hsph__scene_section_count; ++s) {
		const section_spec *sec = &hsph__scene_sections[s];
		for (size_t i = 0; i < sec->key_count; ++i) {
			const key_spec *k = &sec->keys[i];
			if (k->param == NO_PARAM || (k->apply != hsph__scene_apply_float && k->apply != hsph__scene_apply_int &&
			                             k->apply != hsph__scene_apply_uint))
				continue;
			value_range r = hsph__scene_range_of(k);
			for (int side = 0; side < 2; ++side) {
				double v = side == 0 ? outside(r.min, r.min_open, r.max - r.min, 1) : outside(r.max, r.max_open, r.max - r.min, 0);
				if (k->apply != hsph__scene_apply_float && v != floor(v))
					v = side == 0 ? floor(v) : ceil(v);
				if (k->apply == hsph__scene_apply_uint && v < 0.0)
					continue; // a negative count is refused as such
				char text[256], error[1024], value[64], api[512];
				snprintf(value, sizeof value, "%.17g", v);
				snprintf(text, sizeof text, "[%s%s]\n%s = %s\n", sec->name, sec->named ? " a" : "", k->name, value);
				hsph_scene *scene = NULL;
				hsph_result res = hsph_scene_parse(text, strlen(text), "t.ini", &scene, error, sizeof error);
				ck_assert_msg(res == HSPH_ERROR_INVALID_ARGUMENT, "%s: %s", text, error);
				char range[128];
				hsph__scene_describe_range(&r, range, sizeof range);
				ck_assert_msg(strncmp(error, "t.ini:2: ", 9) == 0 && strstr(error, k->name) && strstr(error, value) &&
				                  strstr(error, range),
				              "%s -> %s (range %s)", text, error, range);
				ck_assert_int_eq(hsph__param_check((hsph_param)k->param, v, api, sizeof api), -1);
				// Both name the same bounds, with the same brackets.
				char bounds[96];
				snprintf(bounds, sizeof bounds, "%c%g, %g%c", r.min_open ? '(' : '[', r.min, r.max, r.max_open ? ')' : ']');
				ck_assert_msg(strstr(api, bounds) && strstr(range, bounds), "%s / %s lack %s", api, range, bounds);
				ck_assert_msg(strstr(api, "is outside the accepted range"), "%s", api);
				++tried;
			}
		}
	}
	ck_assert_int_ge(tried, 2 * 30);
}
END_TEST

static void expect_refused(hsph_world *w, hsph_result r, const char *needle)
{
	ck_assert_int_eq(r, HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(hsph_world_last_error(w), needle), "%s lacks %s", hsph_world_last_error(w), needle);
}

// The same refusal through public functions, for a representative set of defs.
START_TEST(test_api_refuses_with_range)
{
	hsph_world_def wd;
	hsph_world_def_init(&wd, sizeof wd);
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&wd, &w, NULL, 0), HSPH_OK);
	hsph_emitter_def e;
	hsph_emitter_def_init(&e, sizeof e);
	e.center[0] = e.center[1] = e.center[2] = 0.05f;
	e.radius = 0.003f;
	e.heart_rate = 0.0f;
	expect_refused(w, hsph_world_add_emitter(w, &e, NULL), "heart_rate = 0 beats/min is outside the accepted range (0, 1000]");
	hsph_suction_def t;
	hsph_suction_def_init(&t, sizeof t);
	t.radius = 0.003f;
	t.draw_speed = 2e4f;
	expect_refused(w, hsph_world_add_suction(w, &t, NULL), "draw_speed = 20000 m/s is outside the accepted range [0, 10000]");
	hsph_phase_def ph;
	hsph_phase_def_init(&ph, sizeof ph);
	ph.name = "oil";
	ph.viscosity = -1.0f;
	expect_refused(w, hsph_world_add_phase(w, &ph, NULL), "phase oil: viscosity = -1 Pa s is outside the accepted range [0, 10000]");
	hsph_world_destroy(w);
	wd.cfl = 2.0f;
	char error[256];
	ck_assert_int_eq(hsph_world_create(&wd, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(error, "cfl = 2 is outside the accepted range [0.01, 1]"), "%s", error);
}
END_TEST

// Parses "[a, b]" or "(a, b)" (a, b numbers or inf) in a cell of the docs; 0 when the cell has none.
static int doc_range(const char *cell, double *lo, double *hi, int *lo_open, int *hi_open)
{
	for (const char *c = cell; *c; ++c) {
		if (*c != '[' && *c != '(')
			continue;
		char *end;
		const char *q = c + 1;
		double a = strncmp(q, "inf", 3) == 0 ? (end = (char *)q + 3, INFINITY) : strtod(q, &end);
		if (end == q || strncmp(end, ", ", 2) != 0)
			continue;
		q = end + 2;
		double b = strncmp(q, "inf", 3) == 0 ? (end = (char *)q + 3, INFINITY) : strtod(q, &end);
		if (end == q || (*end != ']' && *end != ')'))
			continue;
		*lo = a, *hi = b, *lo_open = *c == '(', *hi_open = *end == ')';
		return 1;
	}
	return 0;
}

// The tables of docs/scene-format.md: each key's "accepted range" column says what the parser takes.
START_TEST(test_doc_ranges_agree)
{
	char path[1024];
	const char *scenes = getenv("HSPH_SCENES");
	snprintf(path, sizeof path, "%s/../docs/scene-format.md", scenes && *scenes ? scenes : ".");
	FILE *f = fopen(path, "r");
	ck_assert_msg(f != NULL, "cannot open %s", path);
	char line[4096];
	const section_spec *sec = NULL;
	int range_column = -1, checked = 0;
	while (fgets(line, sizeof line, f)) {
		if (strncmp(line, "### `[", 6) == 0) {
			sec = NULL;
			range_column = -1;
			for (size_t s = 0; s < hsph__scene_section_count; ++s) {
				size_t n = strlen(hsph__scene_sections[s].name);
				if (strncmp(line + 6, hsph__scene_sections[s].name, n) == 0 && (line[6 + n] == ']' || line[6 + n] == ' '))
					sec = &hsph__scene_sections[s];
			}
			if (sec && sec->begin == hsph__scene_begin_plugin)
				sec = NULL; // the tables there are the shipped plugins' settings
			continue;
		}
		if (sec == NULL || line[0] != '|')
			continue;
		// Split the row into cells.
		char *cells[12];
		int nc = 0;
		for (char *c = strtok(line + 1, "|"); c && nc < 12; c = strtok(NULL, "|"))
			cells[nc++] = c;
		if (nc > 0 && strstr(cells[0], "key")) {
			for (int c = 0; c < nc; ++c)
				if (strstr(cells[c], "accepted range"))
					range_column = c;
			continue;
		}
		if (range_column < 0 || range_column >= nc || cells[0][0] != ' ' || cells[0][1] != '`')
			continue;
		double lo, hi;
		int lo_open, hi_open;
		if (!doc_range(cells[range_column], &lo, &hi, &lo_open, &hi_open))
			continue;
		// Every `key` named in the first cell ("`width`, `height`").
		for (char *k = strchr(cells[0], '`'); k; k = strchr(k, '`')) {
			char *e = strchr(k + 1, '`');
			if (e == NULL)
				break;
			*e = '\0';
			const key_spec *spec = NULL;
			for (size_t i = 0; i < sec->key_count; ++i)
				if (strcmp(sec->keys[i].name, k + 1) == 0)
					spec = &sec->keys[i];
			ck_assert_msg(spec != NULL, "docs: [%s] %s is not a key", sec->name, k + 1);
			value_range r = hsph__scene_range_of(spec);
			if (strcmp(spec->name, "support") == 0) { // "support / spacing in [1.5, 4]", checked when [fluid] ends
				hsph_param_info info;
				hsph_param_get_info(HSPH_PARAM_SUPPORT_RATIO, &info);
				r.min = info.min, r.max = info.max;
			}
			ck_assert_msg(r.min == lo && r.max == hi && (r.min_open != 0) == lo_open && (r.max_open != 0) == hi_open,
			              "docs: [%s] %s: %c%g, %g%c, the parser takes %c%g, %g%c", sec->name, k + 1, lo_open ? '(' : '[',
			              lo, hi, hi_open ? ')' : ']', r.min_open ? '(' : '[', r.min, r.max, r.max_open ? ')' : ']');
			++checked;
			k = e + 1;
		}
	}
	fclose(f);
	printf("docs/scene-format.md: %d key ranges agree with the parser\n", checked);
	ck_assert_int_ge(checked, 60);
}
END_TEST

Suite *params_suite(void)
{
	Suite *s = suite_create("params");
	TCase *tc = tcase_create("core");
	tcase_add_test(tc, test_table_entries);
	tcase_add_test(tc, test_scene_keys_against_table);
	tcase_add_test(tc, test_just_outside_is_refused_by_both);
	tcase_add_test(tc, test_api_refuses_with_range);
	tcase_add_test(tc, test_doc_ranges_agree);
	suite_add_tcase(s, tc);
	return s;
}
