// Scene files (src/io/scene_*.c): the built-in scenes, every key and its range, every error path with its
// result code, file, line and key, the line framing in front of inih, and the world built from a scene.
#define _POSIX_C_SOURCE 200809L // mkstemp, mkdtemp

#include <check.h>

#include "hemosph/coupling.h"
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "suites.h"
#include "test_util.h"

#define NAME "t.ini"

// Relative tolerance for floats read back from a scene: they went through strtod and one rounding
// to float, so they agree to float precision (unit: that of the quantity compared).
#define ck_assert_near(a, b) ck_assert_double_eq_tol((double)(a), (double)(b), 1e-6 * fmax(1.0, fabs((double)(b))))

static hsph_scene *parse_ok(const char *text)
{
	char error[1024];
	hsph_scene *s = NULL;
	hsph_result r = hsph_scene_parse(text, strlen(text), NAME, &s, error, sizeof error);
	ck_assert_msg(r == HSPH_OK, "%s: %s\n--- scene:\n%s", hsph_result_string(r), error, text);
	ck_assert_ptr_nonnull(s);
	ck_assert_str_eq(error, "");
	return s;
}

// Parsing fails with `expect`; the message starts with NAME:LINE: and contains `needle`.
static void expect_error_n(const char *text, size_t length, hsph_result expect, int line, const char *needle)
{
	char error[1024], at[64];
	hsph_scene *s = (hsph_scene *)error; // must be reset to NULL
	hsph_result r = hsph_scene_parse(text, length, NAME, &s, error, sizeof error);
	ck_assert_msg(r == expect, "result %s, expected %s; message: %s\n--- scene:\n%s", hsph_result_string(r),
	              hsph_result_string(expect), error, text);
	ck_assert_ptr_null(s);
	snprintf(at, sizeof at, NAME ":%d: ", line);
	ck_assert_msg(strncmp(error, at, strlen(at)) == 0, "message does not start with \"%s\": %s", at, error);
	ck_assert_msg(strstr(error, needle) != NULL, "message lacks \"%s\": %s", needle, error);
}

static void expect_error(const char *text, hsph_result expect, int line, const char *needle)
{
	expect_error_n(text, strlen(text), expect, line, needle);
}

static void range_text(hsph_param param, char *buf, size_t size)
{
	hsph_param_info info;
	ck_assert_int_eq(hsph_param_get_info(param, &info), HSPH_OK);
	snprintf(buf, size, "accepted range [%g, %g]", info.min, info.max);
}

static hsph_scene *load_builtin(const char *name)
{
	char path[1024], error[1024];
	hsph_scene *s = NULL;
	hsph_result r = hsph_scene_load(test_scene_path(name, path, sizeof path), &s, error, sizeof error);
	ck_assert_msg(r == HSPH_OK, "%s", error);
	return s;
}

START_TEST(test_load_dam_break)
{
	hsph_scene *s = load_builtin("dam_break.ini");
	const hsph_world_def *d = hsph_scene_world_def(s);
	ck_assert_ptr_nonnull(d);
	hsph_run_settings run;
	ck_assert_int_eq(hsph_scene_get_run_settings(s, &run, sizeof run), HSPH_OK);
	ck_assert_near(run.end_time, 1.0);
	ck_assert(run.dt == HSPH_DT_AUTO);
	ck_assert_near(d->cfl, 0.4);
	ck_assert_near(d->gravity[0], 0.0);
	ck_assert_near(d->gravity[1], -9.81);
	ck_assert_near(d->gravity[2], 0.0);
	ck_assert_near(d->rest_density, 1000.0);
	ck_assert_near(d->stiffness, 1000.0);
	ck_assert_near(d->viscosity, 0.001);
	ck_assert_near(d->spacing, 0.01);
	ck_assert_near(d->support, 0.02);
	ck_assert_near(d->domain_max[0], 1.0);
	ck_assert_near(d->domain_max[1], 1.0);
	ck_assert_near(d->domain_max[2], 0.2);
	// Not in the file: the defaults of hsph_world_def_init().
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	ck_assert_near(d->max_dt, def.max_dt);
	ck_assert_int_eq(d->num_threads, def.num_threads);
	ck_assert_int_eq(d->density_kernel, def.density_kernel);
	ck_assert_int_eq(d->gradient_correction, def.gradient_correction);

	ck_assert_uint_eq(hsph_scene_block_count(s), 1);
	hsph_block_def b;
	const char *name = NULL;
	ck_assert_int_eq(hsph_scene_get_block(s, 0, &b, sizeof b, &name), HSPH_OK);
	ck_assert_str_eq(name, "water");
	ck_assert_near(b.min[1], 0.0);
	ck_assert_near(b.max[0], 0.2);
	ck_assert_near(b.max[1], 0.4);
	ck_assert_near(b.max[2], 0.2);
	ck_assert_near(b.velocity[1], 0.0);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_load_hydrostatic)
{
	hsph_scene *s = load_builtin("hydrostatic.ini");
	const hsph_world_def *d = hsph_scene_world_def(s);
	hsph_run_settings run;
	ck_assert_int_eq(hsph_scene_get_run_settings(s, &run, sizeof run), HSPH_OK);
	ck_assert_near(run.end_time, 3.5);
	ck_assert(run.dt == HSPH_DT_AUTO);
	ck_assert_near(d->viscosity, 0.5);
	ck_assert_near(d->domain_max[0], 0.06);
	ck_assert_near(d->domain_max[1], 0.3);
	ck_assert_uint_eq(hsph_scene_block_count(s), 1);
	hsph_block_def b;
	const char *name = NULL;
	ck_assert_int_eq(hsph_scene_get_block(s, 0, &b, sizeof b, &name), HSPH_OK);
	ck_assert_str_eq(name, "column");
	ck_assert_near(b.max[1], 0.2);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_create_world_from_builtin_scene)
{
	hsph_scene *s = NULL;
	hsph_world *w = test_world_from_scene("dam_break.ini", &s);
	hsph_world_info info;
	ck_assert_int_eq(hsph_world_get_info(w, &info, sizeof info), HSPH_OK);
	ck_assert_uint_eq(info.particles, 20 * 40 * 20); // 0.2 x 0.4 x 0.2 m at 0.01 m
	ck_assert_near(info.support, 0.02);
	hsph_world_destroy(w);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_parse_from_memory)
{
	// BOM, CRLF, indentation, comments of both kinds, ':' separator, no newline at the end.
	static const char text[] = "\xEF\xBB\xBF; scene from memory\r\n"
	                           "[simulation]\r\n"
	                           "  end_time = 2.5   ; s\r\n"
	                           "\tdt = 0.0005\r\n"
	                           "# full-line comment\r\n"
	                           "    threads = 3\r\n"
	                           "max_dt: 0.002\r\n"
	                           "[fluid]\n"
	                           "viscosity = 0\n"
	                           "clamp_negative_pressure = Off\n"
	                           "[domain]\n"
	                           "min = -1 -2 -3\n"
	                           "max = 1e0 2 +3\n"
	                           "  [block b-2_x]\n"
	                           "velocity = 0.5 -0.25 1\n"
	                           "[block a]\n"
	                           "max = 0.1 0.1 0.1";
	hsph_scene *s = parse_ok(text);
	const hsph_world_def *d = hsph_scene_world_def(s);
	hsph_run_settings run;
	hsph_scene_get_run_settings(s, &run, sizeof run);
	ck_assert_near(run.end_time, 2.5);
	ck_assert_near(run.dt, 0.0005);
	ck_assert_int_eq(d->num_threads, 3);
	ck_assert_near(d->max_dt, 0.002);
	ck_assert_near(d->viscosity, 0.0);
	ck_assert_int_eq(d->clamp_negative_pressure, 0);
	ck_assert_near(d->domain_min[1], -2.0);
	ck_assert_near(d->domain_max[2], 3.0);
	ck_assert_uint_eq(hsph_scene_block_count(s), 2);
	const char *name = NULL;
	hsph_block_def b;
	ck_assert_int_eq(hsph_scene_get_block(s, 0, &b, sizeof b, &name), HSPH_OK);
	ck_assert_str_eq(name, "b-2_x");
	ck_assert_near(b.velocity[1], -0.25);
	ck_assert_near(b.max[0], 0.0); // default block: empty box at the origin
	ck_assert_int_eq(hsph_scene_get_block(s, 1, &b, sizeof b, &name), HSPH_OK);
	ck_assert_str_eq(name, "a");
	ck_assert_near(b.max[2], 0.1);
	hsph_scene_destroy(s);

	// A name of NULL is allowed and still named in messages.
	char error[256];
	ck_assert_int_eq(hsph_scene_parse("[x]", 3, NULL, &s, error, sizeof error), HSPH_ERROR_PARSE);
	ck_assert_msg(strstr(error, ":1: [x]") != NULL, "%s", error);
}
END_TEST

START_TEST(test_empty_input_gives_defaults)
{
	static const char *const inputs[] = { "", "\n\n", "; only a comment\n# another\n", "   \t\r\n" };
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	for (size_t i = 0; i < sizeof inputs / sizeof inputs[0]; ++i) {
		hsph_scene *s = parse_ok(inputs[i]);
		ck_assert(memcmp(hsph_scene_world_def(s), &def, sizeof def) == 0);
		hsph_run_settings run;
		ck_assert_int_eq(hsph_scene_get_run_settings(s, &run, sizeof run), HSPH_OK);
		ck_assert_near(run.end_time, 1.0);
		ck_assert(run.dt == HSPH_DT_AUTO);
		ck_assert_uint_eq(hsph_scene_block_count(s), 0);
		hsph_scene_destroy(s);
	}
	// NULL text of length 0 is empty input too, and an empty section is allowed.
	hsph_scene *s = NULL;
	ck_assert_int_eq(hsph_scene_parse(NULL, 0, NAME, &s, NULL, 0), HSPH_OK);
	hsph_scene_destroy(s);
	s = parse_ok("[simulation]\n[fluid]\n[domain]\n[block empty]\n");
	ck_assert_uint_eq(hsph_scene_block_count(s), 1);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_message_format)
{
	char expected[512], range[128], error[512];
	range_text(HSPH_PARAM_STIFFNESS, range, sizeof range);
	snprintf(expected, sizeof expected, NAME ":3: [fluid] stiffness = -5: value out of range (%s m^2/s^2)", range);
	hsph_scene *s = NULL;
	const char *text = "; comment\n[fluid]\nstiffness = -5   ; inline comment\n";
	ck_assert_int_eq(hsph_scene_parse(text, strlen(text), NAME, &s, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_str_eq(error, expected);
	// Dimensionless ranges carry no unit.
	range_text(HSPH_PARAM_CFL, range, sizeof range);
	snprintf(expected, sizeof expected, NAME ":2: [simulation] cfl = 3: value out of range (%s)", range);
	text = "[simulation]\ncfl = 3\n";
	ck_assert_int_eq(hsph_scene_parse(text, strlen(text), NAME, &s, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_str_eq(error, expected);
}
END_TEST

START_TEST(test_unknown_section)
{
	expect_error("[simulation]\nend_time = 1\n[renderer]\n", HSPH_ERROR_PARSE, 3, "[renderer]: unknown section");
	expect_error("[Fluid]\n", HSPH_ERROR_PARSE, 1, "[Fluid]: unknown section"); // names are case-sensitive
	expect_error("\n[]\n", HSPH_ERROR_PARSE, 2, "[]: unknown section");
	// An unknown section is an error even with no keys in it (inih never reports headers).
	expect_error("[fluid]\n\n[nothing here]\n", HSPH_ERROR_PARSE, 3, "[nothing here]: unknown section");
}
END_TEST

// [render]: defaults where absent, the keys where given, a hand-placed camera looking at the domain
// centre unless a target is given, and range errors naming the key.
START_TEST(test_render_section)
{
	hsph_scene *sc = parse_ok("[domain]\nmin = 0 0 0\nmax = 0.2 0.4 0.6\n");
	hsph_render_settings r;
	ck_assert_int_eq(hsph_scene_get_render_settings(sc, &r, sizeof r), HSPH_OK);
	ck_assert_int_eq(r.width, 640);
	ck_assert_int_eq(r.height, 480);
	ck_assert_int_eq(r.camera_auto, 1);
	ck_assert_int_eq(r.draw_surface, 0);
	hsph_scene_destroy(sc);
	sc = parse_ok("[domain]\nmin = 0 0 0\nmax = 0.2 0.4 0.6\n[render]\nwidth = 320\nheight = 200\neye = 1 2 3\n"
	              "color_by = phase\nsurface = yes\nmesh_opacity = 0.25\n");
	ck_assert_int_eq(hsph_scene_get_render_settings(sc, &r, sizeof r), HSPH_OK);
	ck_assert_int_eq(r.width, 320);
	ck_assert_int_eq(r.height, 200);
	ck_assert_int_eq(r.camera_auto, 0);
	ck_assert(r.eye[0] == 1.0f && r.eye[1] == 2.0f && r.eye[2] == 3.0f);
	ck_assert(r.target[0] == 0.1f && r.target[1] == 0.2f && r.target[2] == 0.3f);
	ck_assert_int_eq(r.color_by, HSPH_RENDER_COLOR_PHASE);
	ck_assert_int_eq(r.draw_surface, 1);
	ck_assert(r.mesh_opacity == 0.25f);
	hsph_scene_destroy(sc);
	expect_error("[render]\nwidth = 8\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "[render] width = 8: value out of range");
	expect_error("[render]\nup = 0 0 0\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "not a direction");
	expect_error("[render]\ncolor_by = density\n", HSPH_ERROR_PARSE, 2, "expected one of: speed, phase");
	expect_error("[render]\nfov = 180\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "[render] fov");
}
END_TEST

// [mesh] coupling keys: a wound that opens part of a tube, adhesion off; a wound box that misses the
// mesh is an error naming its line.
START_TEST(test_mesh_wound_and_coupling)
{
	static const char tube[] = "[domain]\nmin = 0 0 0\nmax = 0.02 0.01 0.01\n"
	                           "[mesh v]\ngenerator = tube\norigin = 0 0.005 0.005\ninner_radius = 0.003\n"
	                           "wall_thickness = 0.001\nlength = 0.02\nadhesion = 0\nfriction = 0.5\n";
	char text[1024], error[1024];
	snprintf(text, sizeof text, "%swound = 0.008 0 0  0.012 0.003 0.01\n", tube);
	hsph_scene *s = parse_ok(text);
	hsph_world *w = NULL;
	ck_assert_msg(hsph_scene_create_world(s, &w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_coupling_stats cs;
	ck_assert_int_eq(hsph_mesh_get_coupling_stats(w, hsph_world_mesh_at(w, 0), &cs, sizeof cs), HSPH_OK);
	hsph_world_destroy(w);
	hsph_scene_destroy(s);
	snprintf(text, sizeof text, "%swound = 0.5 0.5 0.5  0.6 0.6 0.6\n", tube);
	s = parse_ok(text);
	ck_assert_int_eq(hsph_scene_create_world(s, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(error, ":12: [mesh v] wound") != NULL, "%s", error);
	hsph_scene_destroy(s);
	expect_error("[mesh v]\ngenerator = tube\nadhesion = 2\n", HSPH_ERROR_INVALID_ARGUMENT, 3, "[mesh v] adhesion = 2");
	// rigid = true: every node fixed, the world's mesh stats show no FEM; a `fixed` box on it is refused
	// at its line, a wound is not; rigid takes only the bool words.
	snprintf(text, sizeof text, "%srigid = true\nwound = 0.008 0 0  0.012 0.003 0.01\n", tube);
	s = parse_ok(text);
	ck_assert_msg(hsph_scene_create_world(s, &w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_mesh_view mv;
	ck_assert_int_eq(hsph_mesh_get_view(w, hsph_world_mesh_at(w, 0), &mv, sizeof mv), HSPH_OK);
	for (size_t i = 0; i < mv.node_count; ++i)
		ck_assert_uint_eq(mv.fixed[i], 1);
	hsph_world_destroy(w);
	hsph_scene_destroy(s);
	snprintf(text, sizeof text, "%srigid = yes\nfixed = 0 0 0  0.001 0.01 0.01\n", tube);
	expect_error(text, HSPH_ERROR_INVALID_ARGUMENT, 13, "[mesh v] fixed: the mesh is rigid (line 12)");
	expect_error("[mesh v]\ngenerator = tube\nrigid = 2\n", HSPH_ERROR_PARSE, 3, "[mesh v] rigid = 2: expected one of: true");
}
END_TEST

// [simulation] on_instability / max_particles / max_memory_mib, and the caps of a host that loads a
// scene it does not trust (hsph_scene_create_world_limited).
START_TEST(test_limits_and_instability_policy)
{
	hsph_scene *s = parse_ok("[simulation]\non_instability = recover\nmax_particles = 5000\nmax_memory_mib = 64\n");
	const hsph_world_def *def = hsph_scene_world_def(s);
	ck_assert_int_eq(def->on_instability, HSPH_INSTABILITY_RECOVER);
	ck_assert_uint_eq(def->max_particles, 5000);
	ck_assert_uint_eq(def->max_memory_mib, 64);
	hsph_scene_destroy(s);
	s = parse_ok("");
	ck_assert_int_eq(hsph_scene_world_def(s)->on_instability, HSPH_INSTABILITY_STOP);
	hsph_scene_destroy(s);
	expect_error("[simulation]\non_instability = maybe\n", HSPH_ERROR_PARSE, 2, "on_instability = maybe");
	expect_error("[simulation]\n\nmax_particles = -1\n", HSPH_ERROR_INVALID_ARGUMENT, 3, "max_particles = -1");

	// A block of 10 x 10 x 10 = 1000 particles (defaults: 1 mm lattice in a 10 cm box).
	static const char block[] = "[block b]\nmin = 0 0 0\nmax = 0.01 0.01 0.01\n"
	                            "[mesh m]\ngenerator = box\nmin = 0.05 0.05 0.05\nmax = 0.06 0.06 0.06\ncells = 2 2 2\n"
	                            "[plugin p]\npath = /nonexistent/p.so\n";
	s = parse_ok(block);
	char error[1024];
	hsph_world *w = (hsph_world *)error;
	hsph_scene_limits limits;
	hsph_scene_limits_init(&limits, sizeof limits);
	ck_assert_int_eq(limits.allow_plugins, 1);
	limits.max_particles = 999;
	ck_assert_int_eq(hsph_scene_create_world_limited(s, &limits, &w, error, sizeof error), HSPH_ERROR_LIMIT);
	ck_assert_ptr_null(w);
	ck_assert_msg(strstr(error, NAME ":1: [block b]") && strstr(error, "max_particles = 999"), "%s", error);
	limits.max_particles = 0;
	limits.max_mesh_tets = 47; // the 2 x 2 x 2 box has 8 x 6 = 48
	ck_assert_int_eq(hsph_scene_create_world_limited(s, &limits, &w, error, sizeof error), HSPH_ERROR_LIMIT);
	ck_assert_msg(strstr(error, NAME ":4: [mesh m]") && strstr(error, "48 tetrahedra"), "%s", error);
	limits.max_mesh_tets = 48;
	limits.allow_plugins = 0;
	ck_assert_int_eq(hsph_scene_create_world_limited(s, &limits, &w, error, sizeof error), HSPH_ERROR_LIMIT);
	ck_assert_msg(strstr(error, NAME ":9: [plugin p]") && strstr(error, "does not allow"), "%s", error);
	hsph_scene_limits raw;
	memset(&raw, 0, sizeof raw);
	ck_assert_int_eq(hsph_scene_create_world_limited(s, &raw, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(error, "hsph_scene_limits_init") != NULL, "%s", error);
	hsph_scene_destroy(s);
	// Without the plugin the same limits build the world, and the world carries the cap.
	s = parse_ok("[simulation]\nmax_particles = 5000\n[block b]\nmin = 0 0 0\nmax = 0.01 0.01 0.01\n");
	limits.max_particles = 2000;
	ck_assert_msg(hsph_scene_create_world_limited(s, &limits, &w, error, sizeof error) == HSPH_OK, "%s", error);
	uint32_t ids[1];
	float p[3] = { 0.05f, 0.05f, 0.05f };
	for (int k = 0; k < 1000; ++k)
		ck_assert_int_eq(hsph_world_add_particles(w, 1, p, NULL, ids), HSPH_OK);
	ck_assert_int_eq(hsph_world_add_particles(w, 1, p, NULL, ids), HSPH_ERROR_LIMIT);
	hsph_world_destroy(w);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_unknown_key)
{
	expect_error("[fluid]\nspacing = 0.01\nstifness = 5\n", HSPH_ERROR_PARSE, 3, "[fluid] stifness = 5: unknown key");
	expect_error("[simulation]\nEnd_time = 1\n", HSPH_ERROR_PARSE, 2, "End_time");
	expect_error("[domain]\nvelocity = 0 0 0\n", HSPH_ERROR_PARSE, 2, "[domain] velocity");
	expect_error("[block a]\ngravity = 0 0 0\n", HSPH_ERROR_PARSE, 2, "[block a] gravity");
	expect_error("[fluid]\n= 5\n", HSPH_ERROR_PARSE, 2, "missing key name");
}
END_TEST

START_TEST(test_duplicate_key)
{
	expect_error("[fluid]\nstiffness = 5\nspacing = 0.01\nstiffness = 6\n", HSPH_ERROR_PARSE, 4,
	             "[fluid] stiffness = 6: duplicate key (first set on line 2)");
	expect_error("[block a]\nmin = 0 0 0\nmin = 0 0 0\n", HSPH_ERROR_PARSE, 3, "[block a] min");
	// The same key in two different blocks is not a duplicate.
	hsph_scene *s = parse_ok("[block a]\nmax = 1 1 1\n[block b]\nmax = 1 1 1\n");
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_duplicate_section)
{
	expect_error("[fluid]\nstiffness = 5\n[domain]\n[fluid]\n", HSPH_ERROR_PARSE, 4,
	             "[fluid]: duplicate section (first on line 1)");
	expect_error("[simulation]\n[simulation]\n", HSPH_ERROR_PARSE, 2, "[simulation]: duplicate section");
	expect_error("[block water]\n[block air]\n[block water]\n", HSPH_ERROR_PARSE, 3,
	             "[block water]: duplicate section (first on line 1)");
}
END_TEST

START_TEST(test_bad_block_names)
{
	expect_error("[block]\nmin = 0 0 0\n", HSPH_ERROR_PARSE, 1, "[block]: missing name");
	expect_error("\n[block   ]\n", HSPH_ERROR_PARSE, 2, "missing name");
	expect_error("[block a*b]\n", HSPH_ERROR_PARSE, 1, "[block a*b]: a name may only hold");
	expect_error("[block two words]\n", HSPH_ERROR_PARSE, 1, "[block two words]");
	expect_error("[fluid blood]\n", HSPH_ERROR_PARSE, 1, "[fluid blood]: [fluid] takes no name");
}
END_TEST

START_TEST(test_bad_section_headers)
{
	expect_error("[fluid]\n[domain\nmin = 0 0 0\n", HSPH_ERROR_PARSE, 2, "[domain: section header is missing ']'");
	expect_error("[fluid] stiffness = 5\n", HSPH_ERROR_PARSE, 1, "unexpected text after the section header");
	hsph_scene *s = parse_ok("[fluid] ; a comment after the header\n[ domain ]\n");
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_key_outside_section)
{
	expect_error("; header missing\nstiffness = 5\n[fluid]\n", HSPH_ERROR_PARSE, 2,
	             "stiffness = 5: key outside any section");
}
END_TEST

START_TEST(test_line_without_separator)
{
	expect_error("[fluid]\nstiffness 5\n", HSPH_ERROR_PARSE, 2, "stiffness 5: expected key = value");
	expect_error("[fluid]\n\nstiffness ; = 5\n", HSPH_ERROR_PARSE, 3, "expected key = value");
}
END_TEST

START_TEST(test_malformed_numbers)
{
	expect_error("[fluid]\nstiffness = 12abc\n", HSPH_ERROR_PARSE, 2, "[fluid] stiffness = 12abc: unexpected \"abc\"");
	expect_error("[fluid]\nstiffness =\n", HSPH_ERROR_PARSE, 2, "[fluid] stiffness = : missing value");
	expect_error("[fluid]\nstiffness = nan\n", HSPH_ERROR_PARSE, 2, "stiffness = nan: not a finite number");
	expect_error("[fluid]\nstiffness = inf\n", HSPH_ERROR_PARSE, 2, "stiffness = inf: not a finite number");
	expect_error("[fluid]\nstiffness = -Infinity\n", HSPH_ERROR_PARSE, 2, "not a finite number");
	expect_error("[fluid]\nstiffness = soft\n", HSPH_ERROR_PARSE, 2, "stiffness = soft: not a number (expected a number)");
	expect_error("[fluid]\nstiffness = 1 000\n", HSPH_ERROR_PARSE, 2, "stiffness = 1 000");
	// Only a ';' after a blank starts an inline comment.
	expect_error("[fluid]\nstiffness = 5;soft\n", HSPH_ERROR_PARSE, 2, "stiffness = 5;soft");
	expect_error("[simulation]\nend_time = 1 # s\n", HSPH_ERROR_PARSE, 2, "end_time = 1 # s");
	expect_error("[block a]\nmax = 1 x 1\n", HSPH_ERROR_PARSE, 2, "[block a] max = 1 x 1: y component is not a number");
	expect_error("[block a]\nmax = 1 1 nan\n", HSPH_ERROR_PARSE, 2, "z component is not a finite number");
}
END_TEST

START_TEST(test_huge_numbers)
{
	// Overflow is out of range (it names the range); underflow gives 0, also out of range here.
	expect_error("[fluid]\nstiffness = 1e999\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "stiffness = 1e999: value out of range");
	expect_error("[fluid]\nstiffness = 1e-999\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "stiffness = 1e-999");
	expect_error("[simulation]\nend_time = 1e400\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "accepted range (0, inf) s");
	expect_error("[simulation]\nthreads = 1e300\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "threads = 1e300");
	expect_error("[block a]\nvelocity = 0 1e39 0\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "y component 1e+39 out of range");
	expect_error("[domain]\nmax = 1 1 -1e999\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "z component -inf out of range");
}
END_TEST

START_TEST(test_vector_length)
{
	expect_error("[simulation]\ngravity = 0 -9.81\n", HSPH_ERROR_PARSE, 2,
	             "gravity = 0 -9.81: expected 3 numbers (x y z), got 2");
	expect_error("[domain]\nmax = 1 1 1 1\n", HSPH_ERROR_PARSE, 2,
	             "[domain] max = 1 1 1 1: expected 3 numbers (x y z), got 4");
	expect_error("[domain]\nmin =\n", HSPH_ERROR_PARSE, 2, "got 0");
	expect_error("[block a]\nmin = 0,0,0\n", HSPH_ERROR_PARSE, 2, "got 1");
	expect_error("[block a]\nmin = 0 1-2 3\n", HSPH_ERROR_PARSE, 2, "y component is not a number");
	hsph_scene *s = parse_ok("[simulation]\ngravity =   1\t-2   3   \n");
	ck_assert_near(hsph_scene_world_def(s)->gravity[1], -2.0);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_out_of_range)
{
	static const struct {
		const char *section, *key, *value;
		hsph_param param;
	} bad[] = {
		{ "simulation", "cfl", "0", HSPH_PARAM_CFL },
		{ "simulation", "max_dt", "2", HSPH_PARAM_MAX_DT },
		{ "simulation", "gravity", "0 -2e4 0", HSPH_PARAM_GRAVITY },
		{ "simulation", "threads", "-1", HSPH_PARAM_NUM_THREADS },
		{ "simulation", "threads", "5000", HSPH_PARAM_NUM_THREADS },
		{ "fluid", "rest_density", "0.5", HSPH_PARAM_REST_DENSITY },
		{ "fluid", "stiffness", "-5", HSPH_PARAM_STIFFNESS },
		{ "fluid", "viscosity", "-0.001", HSPH_PARAM_VISCOSITY },
		{ "fluid", "spacing", "0", HSPH_PARAM_SPACING },
		{ "fluid", "spacing", "11", HSPH_PARAM_SPACING },
		{ "domain", "min", "-2e6 0 0", HSPH_PARAM_DOMAIN },
		{ "domain", "max", "1 1 2e6", HSPH_PARAM_DOMAIN },
		{ "block b", "min", "0 -1e7 0", HSPH_PARAM_DOMAIN },
		{ "block b", "max", "1e7 0 0", HSPH_PARAM_DOMAIN },
	};
	for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
		char text[256], needle[256], range[128];
		snprintf(text, sizeof text, "; line 1\n[%s]\n\n%s = %s\n", bad[i].section, bad[i].key, bad[i].value);
		snprintf(needle, sizeof needle, "[%s] %s = %s: ", bad[i].section, bad[i].key, bad[i].value);
		expect_error(text, HSPH_ERROR_INVALID_ARGUMENT, 4, needle);
		range_text(bad[i].param, range, sizeof range);
		expect_error(text, HSPH_ERROR_INVALID_ARGUMENT, 4, range);
	}
}
END_TEST

START_TEST(test_integers)
{
	expect_error("[simulation]\nthreads = 2.5\n", HSPH_ERROR_PARSE, 2, "threads = 2.5: not an integer");
	expect_error("[simulation]\nthreads = four\n", HSPH_ERROR_PARSE, 2, "expected an integer");
	hsph_scene *s = parse_ok("[simulation]\nthreads = 1024\n");
	ck_assert_int_eq(hsph_scene_world_def(s)->num_threads, 1024);
	hsph_scene_destroy(s);
	s = parse_ok("[simulation]\nthreads = 4.0\n");
	ck_assert_int_eq(hsph_scene_world_def(s)->num_threads, 4);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_time_settings)
{
	hsph_run_settings run;
	hsph_scene *s = parse_ok("[simulation]\ndt = AUTO\nend_time = 1e-3\n");
	hsph_scene_get_run_settings(s, &run, sizeof run);
	ck_assert(run.dt == HSPH_DT_AUTO);
	ck_assert_near(run.end_time, 1e-3);
	hsph_scene_destroy(s);
	s = parse_ok("[simulation]\ndt = 1\n");
	hsph_scene_get_run_settings(s, &run, sizeof run);
	ck_assert_near(run.dt, 1.0);
	hsph_scene_destroy(s);
	expect_error("[simulation]\ndt = 0\n", HSPH_ERROR_INVALID_ARGUMENT, 2,
	             "dt = 0: value out of range (accepted range (0, 1] s)");
	expect_error("[simulation]\ndt = 1.5\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "(0, 1] s");
	expect_error("[simulation]\ndt = -1e-4\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "dt = -1e-4");
	expect_error("[simulation]\ndt = fast\n", HSPH_ERROR_PARSE, 2, "dt = fast: not a number (expected auto or a number)");
	expect_error("[simulation]\ndt = nan\n", HSPH_ERROR_PARSE, 2, "dt = nan: not a finite number");
	expect_error("[simulation]\nend_time = 0\n", HSPH_ERROR_INVALID_ARGUMENT, 2,
	             "end_time = 0: value out of range (accepted range (0, inf) s)");
	expect_error("[simulation]\nend_time = -1\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "end_time = -1");
}
END_TEST

START_TEST(test_bools_and_enums)
{
	static const struct { const char *word; int value; } words[] = {
		{ "true", 1 }, { "false", 0 }, { "yes", 1 }, { "no", 0 }, { "on", 1 },
		{ "off", 0 }, { "1", 1 }, { "0", 0 }, { "TRUE", 1 }, { "No", 0 },
	};
	for (size_t i = 0; i < sizeof words / sizeof words[0]; ++i) {
		char text[256];
		snprintf(text, sizeof text, "[fluid]\nclamp_negative_pressure = %s\ngradient_correction = %s\n", words[i].word,
		         words[i].word);
		hsph_scene *s = parse_ok(text);
		ck_assert_int_eq(hsph_scene_world_def(s)->clamp_negative_pressure, words[i].value);
		ck_assert_int_eq(hsph_scene_world_def(s)->gradient_correction, words[i].value);
		hsph_scene_destroy(s);
	}
	expect_error("[fluid]\ngradient_correction = maybe\n", HSPH_ERROR_PARSE, 2,
	             "[fluid] gradient_correction = maybe: expected one of: true, false, yes, no, on, off, 1, 0");
	expect_error("[fluid]\nclamp_negative_pressure = 2\n", HSPH_ERROR_PARSE, 2, "clamp_negative_pressure = 2");

	hsph_scene *s = parse_ok("[fluid]\ndensity_kernel = poly6\npressure_form = paper\n");
	ck_assert_int_eq(hsph_scene_world_def(s)->density_kernel, HSPH_DENSITY_POLY6);
	ck_assert_int_eq(hsph_scene_world_def(s)->pressure_form, HSPH_PRESSURE_PAPER);
	hsph_scene_destroy(s);
	s = parse_ok("[fluid]\ndensity_kernel = Spiky\npressure_form = symmetric\n");
	ck_assert_int_eq(hsph_scene_world_def(s)->density_kernel, HSPH_DENSITY_SPIKY);
	ck_assert_int_eq(hsph_scene_world_def(s)->pressure_form, HSPH_PRESSURE_SYMMETRIC);
	hsph_scene_destroy(s);
	expect_error("[fluid]\ndensity_kernel = cubic\n", HSPH_ERROR_PARSE, 2,
	             "density_kernel = cubic: expected one of: spiky, poly6");
	expect_error("[fluid]\npressure_form = 1\n", HSPH_ERROR_PARSE, 2, "pressure_form = 1: expected one of: symmetric, paper");
	expect_error("[fluid]\nmodel = sph\n", HSPH_ERROR_PARSE, 2, "model = sph: expected one of: default, paper");
}
END_TEST

START_TEST(test_model_shorthand)
{
	hsph_scene *s = parse_ok("[fluid]\nmodel = paper\n");
	const hsph_world_def *d = hsph_scene_world_def(s);
	ck_assert_int_eq(d->density_kernel, HSPH_DENSITY_POLY6);
	ck_assert_int_eq(d->pressure_form, HSPH_PRESSURE_PAPER);
	ck_assert_int_eq(d->gradient_correction, 0);
	ck_assert_int_eq(d->viscosity_correction, 0);
	hsph_scene_destroy(s);
	s = parse_ok("[fluid]\nviscosity_correction = yes\nmodel = paper\n");
	ck_assert_int_eq(hsph_scene_world_def(s)->viscosity_correction, 1);
	hsph_scene_destroy(s);
	s = parse_ok("[fluid]\nviscosity_correction = off\n");
	ck_assert_int_eq(hsph_scene_world_def(s)->viscosity_correction, 0);
	hsph_scene_destroy(s);
	expect_error("[fluid]\nviscosity_correction = 2\n", HSPH_ERROR_PARSE, 2,
	             "[fluid] viscosity_correction = 2: expected one of: true, false, yes, no, on, off, 1, 0");

	// Explicit keys win whether they come before or after the shorthand.
	s = parse_ok("[fluid]\ngradient_correction = on\nmodel = paper\n");
	d = hsph_scene_world_def(s);
	ck_assert_int_eq(d->density_kernel, HSPH_DENSITY_POLY6);
	ck_assert_int_eq(d->gradient_correction, 1);
	hsph_scene_destroy(s);
	s = parse_ok("[fluid]\nmodel = paper\ndensity_kernel = spiky\n");
	d = hsph_scene_world_def(s);
	ck_assert_int_eq(d->density_kernel, HSPH_DENSITY_SPIKY);
	ck_assert_int_eq(d->pressure_form, HSPH_PRESSURE_PAPER);
	ck_assert_int_eq(d->gradient_correction, 0);
	hsph_scene_destroy(s);

	s = parse_ok("[fluid]\nmodel = default\npressure_form = paper\n");
	d = hsph_scene_world_def(s);
	ck_assert_int_eq(d->density_kernel, HSPH_DENSITY_SPIKY);
	ck_assert_int_eq(d->pressure_form, HSPH_PRESSURE_PAPER);
	ck_assert_int_eq(d->gradient_correction, 1);
	hsph_scene_destroy(s);
	expect_error("[fluid]\nmodel = paper\nmodel = default\n", HSPH_ERROR_PARSE, 3, "model = default: duplicate key");
}
END_TEST

START_TEST(test_support_ratio)
{
	char range[128];
	range_text(HSPH_PARAM_SUPPORT_RATIO, range, sizeof range);
	// Checked once the section is complete: support may come before spacing; the line is support's.
	expect_error("[fluid]\nsupport = 0.05\nspacing = 0.01\n", HSPH_ERROR_INVALID_ARGUMENT, 2,
	             "[fluid] support = 0.05: support / spacing = 5 with spacing = 0.01 m (line 3)");
	expect_error("[fluid]\nsupport = 0.05\nspacing = 0.01\n", HSPH_ERROR_INVALID_ARGUMENT, 2, range);
	expect_error("[fluid]\n\nsupport = 0.0011\n[domain]\n", HSPH_ERROR_INVALID_ARGUMENT, 3, "spacing = 0.001 m (default)");
	expect_error("[fluid]\nsupport = 0\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "support = 0:");
	expect_error("[fluid]\nsupport = -0.002\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "support = -0.002:");

	// Absent: 0, which the library reads as 2 x spacing.
	hsph_scene *s = parse_ok("[fluid]\nspacing = 0.01\n");
	ck_assert(hsph_scene_world_def(s)->support == 0.0f);
	hsph_scene_destroy(s);

	// A ratio written exactly on the bound is accepted here and by the library, although
	// 0.0015f / 0.001f = 1.49999994 (the library checks the ratio of the floats).
	s = parse_ok("[fluid]\nspacing = 0.001\nsupport = 0.0015\n[block b]\nmax = 0.004 0.004 0.004\n");
	ck_assert((double)hsph_scene_world_def(s)->support / hsph_scene_world_def(s)->spacing >= 1.5);
	hsph_world *w = NULL;
	char error[512];
	ck_assert_msg(hsph_scene_create_world(s, &w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_world_destroy(w);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_values_on_float_bounds)
{
	// 1e-9 and 0.01 have no exact float; a value on the bound must still be accepted by the library.
	hsph_scene *s = parse_ok("[simulation]\nmax_dt = 1e-9\ncfl = 0.01\n[fluid]\nstiffness = 1e-3\n[block b]\n"
	                         "max = 0.004 0.004 0.004\n");
	hsph_world *w = NULL;
	char error[512];
	ck_assert_msg(hsph_scene_create_world(s, &w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_world_destroy(w);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_domain_corners)
{
	expect_error("[simulation]\n[domain]\nmin = 0 0 0\nmax = 1 0 1\n", HSPH_ERROR_INVALID_ARGUMENT, 2,
	             "[domain]: y: max 0 m (line 4) must be above min 0 m (line 3)");
	expect_error("[domain]\nmax = 1 1 1\nmin = 0 0 2\n", HSPH_ERROR_INVALID_ARGUMENT, 1, "z: max 1 m (line 2)");
	expect_error("\n[domain]\nmin = 0.5 0 0\n[fluid]\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "max 0.1 m (default)");
}
END_TEST

START_TEST(test_block_corners)
{
	expect_error("[domain]\nmax = 1 1 1\n[block water]\nmax = 0.2 0.3 0.2\nmin = 0 0.5 0\n",
	             HSPH_ERROR_INVALID_ARGUMENT, 3, "[block water]: y: max 0.3 m (line 4) must be at least min 0.5 m (line 5)");
	expect_error("[block a]\n[block b]\nmax = -1 0 0\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "min 0 m (default)");
	// A flat block (min = max) is allowed: it holds no particles.
	hsph_scene *s = parse_ok("[block flat]\nmin = 0 0 0\nmax = 0 1 1\n");
	hsph_scene_destroy(s);
}
END_TEST

static char *repeat(char c, size_t n)
{
	char *s = malloc(n + 1);
	ck_assert_ptr_nonnull(s);
	memset(s, c, n);
	s[n] = '\0';
	return s;
}

START_TEST(test_long_lines)
{
	// inih's buffer is 200 bytes: 197 characters, "\r\n" and the terminator.
	char text[1024];
	char *comment = repeat('x', 196);
	snprintf(text, sizeof text, "[fluid]\n;%s\nstiffness = 5\n", comment); // 197 characters: fits
	hsph_scene *s = parse_ok(text);
	hsph_scene_destroy(s);
	snprintf(text, sizeof text, "[fluid]\n;%s\r\nstiffness = 5\r\n", comment); // CRLF does not count
	s = parse_ok(text);
	hsph_scene_destroy(s);

	snprintf(text, sizeof text, "[fluid]\nstiffness = 5\n;%sx\nspacing = 0.01\n", comment); // 198: too long
	expect_error(text, HSPH_ERROR_PARSE, 3, "line is longer than 197 characters");
	free(comment);

	// A long value: not split into a key and a second line by inih.
	char *digits = repeat('1', 400);
	snprintf(text, sizeof text, "[fluid]\nstiffness = %s\n", digits);
	expect_error(text, HSPH_ERROR_PARSE, 2, "line is longer than 197 characters");
	// At the end of the input, without a newline.
	snprintf(text, sizeof text, "[fluid]\n\nstiffness = %s", digits);
	expect_error(text, HSPH_ERROR_PARSE, 3, "line is longer than");
	free(digits);
}
END_TEST

START_TEST(test_nul_byte)
{
	static const char text[] = "[fluid]\nstiffness = 5\0 garbage\nspacing = 0.01\n";
	expect_error_n(text, sizeof text - 1, HSPH_ERROR_PARSE, 2, "NUL byte in column 14");
	static const char only[] = "\0";
	expect_error_n(only, 1, HSPH_ERROR_PARSE, 1, "NUL byte");
	// The length given is what is parsed: a NUL after it is not read.
	static const char cut[] = "[fluid]\nstiffness = 5\n\0\0";
	hsph_scene *s = NULL;
	ck_assert_int_eq(hsph_scene_parse(cut, strlen(cut), NAME, &s, NULL, 0), HSPH_OK);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_first_error_only)
{
	expect_error("[fluid]\nstiffness = -5\nviscosity = soft\n[nope]\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "stiffness");
	expect_error("[fluid]\nbogus = 1\nstiffness = -5\n", HSPH_ERROR_PARSE, 2, "bogus");
}
END_TEST

START_TEST(test_error_buffer)
{
	const char *text = "[fluid]\nstiffness = -5\n";
	hsph_scene *s = NULL;
	ck_assert_int_eq(hsph_scene_parse(text, strlen(text), NAME, &s, NULL, 0), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(s);
	char small[8];
	memset(small, 'z', sizeof small);
	ck_assert_int_eq(hsph_scene_parse(text, strlen(text), NAME, &s, small, sizeof small), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_str_eq(small, "t.ini:2"); // truncated, terminated
	small[0] = 'z';
	ck_assert_int_eq(hsph_scene_parse(text, strlen(text), NAME, &s, small, 0), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert(small[0] == 'z'); // size 0: untouched
	// Success clears the buffer.
	char error[64] = "stale";
	ck_assert_int_eq(hsph_scene_parse("", 0, NAME, &s, error, sizeof error), HSPH_OK);
	ck_assert_str_eq(error, "");
	hsph_scene_destroy(s);
}
END_TEST

// A file under a fresh temporary directory; returns its path in `path`.
static void write_file(char *dir, size_t dir_size, char *path, size_t path_size, const char *data, size_t length)
{
	snprintf(dir, dir_size, "/tmp/hsph-scene-XXXXXX");
	ck_assert_ptr_nonnull(mkdtemp(dir));
	snprintf(path, path_size, "%s/scene.ini", dir);
	FILE *f = fopen(path, "wb");
	ck_assert_ptr_nonnull(f);
	ck_assert_uint_eq(fwrite(data, 1, length, f), length);
	ck_assert_int_eq(fclose(f), 0);
}

static void remove_file(const char *dir, const char *path)
{
	remove(path);
	rmdir(dir);
}

START_TEST(test_load_reports_path_and_line)
{
	char dir[64], path[128], error[512], needle[256];
	const char *text = "[simulation]\nend_time = 1\n\n[fluid]\nstiffness = 5\nvicosity = 1\n";
	write_file(dir, sizeof dir, path, sizeof path, text, strlen(text));
	hsph_scene *s = (hsph_scene *)error;
	ck_assert_int_eq(hsph_scene_load(path, &s, error, sizeof error), HSPH_ERROR_PARSE);
	ck_assert_ptr_null(s);
	snprintf(needle, sizeof needle, "%s:6: [fluid] vicosity = 1: unknown key", path);
	ck_assert_msg(strncmp(error, needle, strlen(needle)) == 0, "%s", error);
	remove_file(dir, path);
}
END_TEST

START_TEST(test_load_io_errors)
{
	char error[512], dir[64], path[128];
	hsph_scene *s = (hsph_scene *)error;
	ck_assert_int_eq(hsph_scene_load("/nonexistent/dir/scene.ini", &s, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_ptr_null(s);
	ck_assert_msg(strstr(error, "/nonexistent/dir/scene.ini: cannot open") != NULL, "%s", error);

	// A directory opens but cannot be read.
	write_file(dir, sizeof dir, path, sizeof path, "", 0);
	ck_assert_int_eq(hsph_scene_load(dir, &s, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_msg(strstr(error, dir) == error, "%s", error);
	remove_file(dir, path);

	// 1 MiB is the limit: at it the file loads (a million empty lines), one byte more and it does not.
	size_t limit = 1u << 20;
	char *big = repeat('\n', limit + 1);
	write_file(dir, sizeof dir, path, sizeof path, big, limit);
	ck_assert_msg(hsph_scene_load(path, &s, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_scene_destroy(s);
	remove_file(dir, path);
	write_file(dir, sizeof dir, path, sizeof path, big, limit + 1);
	ck_assert_int_eq(hsph_scene_load(path, &s, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_ptr_null(s);
	ck_assert_msg(strstr(error, path) == error && strstr(error, "limit") != NULL, "%s", error);
	remove_file(dir, path);
	free(big);
}
END_TEST

START_TEST(test_create_world_block_outside_domain)
{
	const char *text = "[fluid]\nspacing = 0.01\n[domain]\nmax = 1 1 1\n[block inside]\nmax = 0.5 0.5 0.5\n"
	                   "\n[block spill]\nmin = 0.5 0.5 0.5\nmax = 1.5 1 1\n";
	hsph_scene *s = parse_ok(text);
	char error[512];
	hsph_world *w = (hsph_world *)error;
	ck_assert_int_eq(hsph_scene_create_world(s, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(w);
	ck_assert_msg(strncmp(error, NAME ":8: [block spill]: ", strlen(NAME ":8: [block spill]: ")) == 0, "%s", error);
	ck_assert_msg(strstr(error, "outside the domain") != NULL, "%s", error);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_create_world_empty_scene)
{
	// Nothing that makes fluid or tissue: refused, naming the file. An outlet alone only removes.
	hsph_scene *s = parse_ok("[simulation]\nend_time = 0.1\n[fluid]\nspacing = 0.01\n[outlet drain]\nmin = 0 0 0\n"
	                         "max = 0.1 0.1 0.1\n");
	char error[512];
	hsph_world *w = (hsph_world *)error;
	ck_assert_int_eq(hsph_scene_create_world(s, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(w);
	ck_assert_msg(strncmp(error, NAME ": the scene creates nothing", strlen(NAME ": the scene creates nothing")) == 0,
	              "%s", error);
	hsph_scene_destroy(s);
	// One emitter is enough: it makes fluid as the run goes.
	s = parse_ok("[fluid]\nspacing = 0.01\n[domain]\nmax = 0.2 0.2 0.2\n[emitter e]\ncenter = 0.1 0.1 0.1\n"
	             "radius = 0.02\nrate = 1e-6\n");
	ck_assert_msg(hsph_scene_create_world(s, &w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_world_destroy(w);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_create_world_rejected_definition)
{
	// Each value is in range, but the domain is narrower than 2 h: only the library can tell.
	hsph_scene *s = parse_ok("[fluid]\nspacing = 0.05\n[domain]\nmax = 0.1 0.1 0.1\n");
	char error[512];
	hsph_world *w = (hsph_world *)error;
	ck_assert_int_eq(hsph_scene_create_world(s, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(w);
	ck_assert_msg(strncmp(error, NAME ": ", strlen(NAME ": ")) == 0 && strstr(error, "domain") != NULL, "%s", error);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_null_arguments)
{
	char error[256];
	hsph_scene *s = NULL;
	ck_assert_int_eq(hsph_scene_load(NULL, &s, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(s);
	ck_assert_int_eq(hsph_scene_load("x.ini", NULL, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert(strlen(error) > 0);
	ck_assert_int_eq(hsph_scene_parse("", 0, NAME, NULL, NULL, 0), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_scene_parse(NULL, 5, NAME, &s, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(s);
	hsph_scene_destroy(NULL);
	ck_assert_ptr_null(hsph_scene_world_def(NULL));
	hsph_run_settings run;
	ck_assert_int_eq(hsph_scene_get_run_settings(NULL, &run, sizeof run), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_uint_eq(hsph_scene_block_count(NULL), 0);
	ck_assert_int_eq(hsph_scene_get_block(NULL, 0, NULL, 0, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_world *w = (hsph_world *)error;
	ck_assert_int_eq(hsph_scene_create_world(NULL, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(w);
	s = parse_ok("[block a]\n");
	ck_assert_int_eq(hsph_scene_create_world(s, NULL, NULL, 0), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_scene_get_run_settings(s, NULL, sizeof run), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_getter_sizes)
{
	hsph_scene *s = parse_ok("[simulation]\nend_time = 7\ndt = 0.01\n"
	                         "[block a]\nmin = 1 2 3\nmax = 2 3 4\nvelocity = 4 5 6\n");
	// An older host's shorter struct: only that many bytes are written.
	unsigned char buf[sizeof(hsph_run_settings) + 8];
	memset(buf, 0x5a, sizeof buf);
	ck_assert_int_eq(hsph_scene_get_run_settings(s, (hsph_run_settings *)buf, sizeof(double)), HSPH_OK);
	double end_time;
	memcpy(&end_time, buf, sizeof end_time);
	ck_assert_near(end_time, 7.0);
	ck_assert(buf[sizeof(double)] == 0x5a);

	size_t old_size = offsetof(hsph_block_def, velocity);
	unsigned char bbuf[sizeof(hsph_block_def) + 8];
	memset(bbuf, 0x5a, sizeof bbuf);
	hsph_block_def *b = (hsph_block_def *)bbuf;
	ck_assert_int_eq(hsph_scene_get_block(s, 0, b, old_size, NULL), HSPH_OK);
	ck_assert_uint_eq(b->struct_size, old_size);
	ck_assert_near(b->min[2], 3.0);
	ck_assert(bbuf[old_size] == 0x5a);
	ck_assert_int_eq(hsph_scene_get_block(s, 0, b, 4, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_scene_get_block(s, 1, NULL, 0, NULL), HSPH_ERROR_NOT_FOUND);
	const char *name = NULL;
	ck_assert_int_eq(hsph_scene_get_block(s, 0, NULL, 0, &name), HSPH_OK);
	ck_assert_str_eq(name, "a");
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_many_blocks)
{
	// Duplicate names are found through a hash set: many thousand blocks stay fast.
	size_t n = 50000;
	size_t size = n * 24 + 64;
	char *text = malloc(size);
	ck_assert_ptr_nonnull(text);
	size_t len = 0;
	for (size_t i = 0; i < n; ++i)
		len += (size_t)snprintf(text + len, size - len, "[block b%zu]\n", i);
	hsph_scene *s = parse_ok(text);
	ck_assert_uint_eq(hsph_scene_block_count(s), n);
	hsph_scene_destroy(s);
	snprintf(text + len, size - len, "[block b123]\n");
	expect_error(text, HSPH_ERROR_PARSE, (int)n + 1, "[block b123]: duplicate section (first on line 124)");
	free(text);
}
END_TEST

static uint32_t lcg(uint32_t *state)
{
	*state = *state * 1664525u + 1013904223u;
	return *state >> 8;
}

static void parse_anything(const char *text, size_t length)
{
	char error[256];
	hsph_scene *s = NULL;
	hsph_result r = hsph_scene_parse(text, length, "fuzz.ini", &s, error, sizeof error);
	if (r == HSPH_OK) {
		ck_assert_ptr_nonnull(s);
		hsph_scene_destroy(s);
		return;
	}
	ck_assert_ptr_null(s);
	ck_assert_msg(r == HSPH_ERROR_PARSE || r == HSPH_ERROR_INVALID_ARGUMENT, "%s: %s", hsph_result_string(r), error);
	ck_assert_msg(strncmp(error, "fuzz.ini:", 9) == 0, "%s", error);
}

START_TEST(test_random_input_is_safe)
{
	// Not a fuzzer, but the fuzzer's first hours: random INI-ish bytes, and mutations of a real scene.
	static const char alphabet[] = "[]=:;# \t\r\n\n\n0123456789.e-+xyzabcdefgiklmnoprstuvw_\0\xEF\xBB\xBF";
	uint32_t state = 12345;
	char buf[600];
	for (int i = 0; i < 20000; ++i) {
		size_t n = lcg(&state) % sizeof buf;
		for (size_t j = 0; j < n; ++j)
			buf[j] = alphabet[lcg(&state) % (sizeof alphabet - 1)];
		parse_anything(buf, n);
	}
	char path[1024];
	FILE *f = fopen(test_scene_path("dam_break.ini", path, sizeof path), "rb");
	ck_assert_ptr_nonnull(f);
	char scene[4096];
	size_t length = fread(scene, 1, sizeof scene, f);
	fclose(f);
	char *copy = malloc(length + 64);
	ck_assert_ptr_nonnull(copy);
	for (int i = 0; i < 20000; ++i) {
		memcpy(copy, scene, length);
		size_t n = length;
		for (int m = 0, count = 1 + (int)(lcg(&state) % 4); m < count; ++m) {
			size_t at = lcg(&state) % n;
			switch (lcg(&state) % 3) {
			case 0: copy[at] = (char)lcg(&state); break;
			case 1: copy[at] = alphabet[lcg(&state) % (sizeof alphabet - 1)]; break;
			default: n = at; break; // truncate
			}
			if (n == 0)
				break;
		}
		parse_anything(copy, n);
	}
	free(copy);
}
END_TEST

// ---------------------------------------------------------------------------------------------------
// [mesh NAME] sections (tissue meshes, docs/fem.md)

#include "hemosph/mesh.h"

static hsph_world *world_of(const hsph_scene *s)
{
	char error[1024];
	hsph_world *w = NULL;
	hsph_result r = hsph_scene_create_world(s, &w, error, sizeof error);
	ck_assert_msg(r == HSPH_OK, "%s", error);
	return w;
}

static size_t fixed_nodes(const hsph_mesh_view *v)
{
	size_t n = 0;
	for (size_t i = 0; i < v->node_count; ++i)
		n += v->fixed[i] != 0;
	return n;
}

START_TEST(test_mesh_sections)
{
	hsph_scene *s = parse_ok("[simulation]\ndt = 0.01\n"
	                         "[mesh beam]\ngenerator = box\nmin = 0 0 0\nmax = 0.1 0.02 0.02\ncells = 5 1 1\n"
	                         "young = 2e4\npoisson = 0.3\ndensity = 1000\ndamping_mass = 0\ndamping_stiffness = 0.02\n"
	                         "rotation = vertex\ncg_tolerance = 1e-6\ncg_max_iterations = 50\n"
	                         "fixed = -1 -1 -1 0.001 1 1\nfixed = 0.099 -1 -1 1 1 1\n"
	                         "[mesh vessel]\ngenerator = tube\ninner_radius = 0.003\nwall_thickness = 0.001\n"
	                         "length = 0.02\nsegments_around = 8\nsegments_along = 4\nlayers = 2\norigin = 0 0.05 0.05\n");
	ck_assert_uint_eq(hsph_scene_mesh_count(s), 2);
	hsph_world *w = world_of(s);
	ck_assert_uint_eq(hsph_world_mesh_count(w), 2);
	hsph_mesh_view v;
	ck_assert_int_eq(hsph_mesh_get_view(w, hsph_world_mesh_at(w, 0), &v, sizeof v), HSPH_OK);
	ck_assert_str_eq(v.name, "beam");
	ck_assert_uint_eq(v.tet_count, 30);
	ck_assert_uint_eq(fixed_nodes(&v), 8); // both end faces: two fixed boxes
	ck_assert_int_eq(hsph_mesh_get_view(w, hsph_world_mesh_at(w, 1), &v, sizeof v), HSPH_OK);
	ck_assert_str_eq(v.name, "vessel");
	ck_assert_uint_eq(v.tet_count, 6 * 8 * 4 * 2);
	ck_assert_uint_eq(fixed_nodes(&v), 0);
	ck_assert_near(v.rest_positions[1], 0.05 + 0.003); // layer 0 at angle 0: (0, r, 0) from the origin
	test_step_ok(w, 0.01); // meshes without fluid step
	hsph_world_destroy(w);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_mesh_section_errors)
{
	expect_error("[mesh a]\nyoung = 1e5\n", HSPH_ERROR_INVALID_ARGUMENT, 1, "[mesh a]: missing `file = BASE`");
	expect_error("[mesh a]\nfile = m\ngenerator = box\n", HSPH_ERROR_INVALID_ARGUMENT, 3, "both given");
	expect_error("[mesh a]\ngenerator = sphere\n", HSPH_ERROR_PARSE, 2,
	             "[mesh a] generator = sphere: expected one of: box, tube");
	expect_error("[mesh a]\ngenerator = box\nmin = 0 0 0\nmax = 1 1 1\n", HSPH_ERROR_INVALID_ARGUMENT, 1,
	             "generator = box needs `cells`");
	expect_error("[mesh a]\ngenerator = tube\ninner_radius = 0.01\nlength = 1\n", HSPH_ERROR_INVALID_ARGUMENT, 1,
	             "generator = tube needs `wall_thickness`");
	expect_error("[mesh a]\ngenerator = box\nmin = 0 0 0\nmax = 1 1 1\ncells = 1 1 1\ninner_radius = 1\n",
	             HSPH_ERROR_INVALID_ARGUMENT, 6, "[mesh a] inner_radius: a key of generator = tube, but the mesh is a box");
	expect_error("[mesh a]\nfile = m\ncells = 1 1 1\n", HSPH_ERROR_INVALID_ARGUMENT, 3, "is read from a file");
	expect_error("[mesh a]\ngenerator = box\nmin = 0 0 0\nmax = 1 0 1\ncells = 1 1 1\n", HSPH_ERROR_INVALID_ARGUMENT, 1,
	             "y: max 0 m (line 4) must be above min 0 m (line 3)");
	expect_error("[mesh a]\ncells = 1 0 1\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "y component 0 out of range");
	expect_error("[mesh a]\ncells = 1 1.5 1\n", HSPH_ERROR_PARSE, 2, "y component is not an integer");
	expect_error("[mesh a]\ncells = 1 1\n", HSPH_ERROR_PARSE, 2, "expected 3 numbers (x y z), got 2");
	expect_error("[mesh a]\nsegments_around = 2\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "accepted range [3, 10000]");
	expect_error("[mesh a]\nfixed = 0 0 0 1 1\n", HSPH_ERROR_PARSE, 2, "expected 6 numbers");
	expect_error("[mesh a]\nfixed = 0 0 0 1 -1 1\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "y: max -1 m is below min 0 m");
	expect_error("[mesh a]\nfixed = 0 0 0 1 one 1\n", HSPH_ERROR_PARSE, 2, "number 5 of 6");
	expect_error("[mesh a]\npoisson = 0.5\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "[mesh a] poisson = 0.5: value out of range");
	expect_error("[mesh a]\nyoung = 0\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "accepted range [1, 1e+12] Pa");
	expect_error("[mesh a]\nrotation = warped\n", HSPH_ERROR_PARSE, 2, "expected one of: element, vertex, none");
	expect_error("[mesh a]\nyoung = 1e5\nyoung = 2e5\n", HSPH_ERROR_PARSE, 3, "duplicate key (first set on line 2)");
	expect_error("[mesh a]\nfile =\n", HSPH_ERROR_PARSE, 2, "missing value");
	expect_error("[mesh a]\nshape = round\n", HSPH_ERROR_PARSE, 2, "unknown key in [mesh]");
	expect_error("[mesh]\n", HSPH_ERROR_PARSE, 1, "missing name");
	expect_error("[mesh a]\nfile = m\n[mesh a]\n", HSPH_ERROR_PARSE, 3, "duplicate section (first on line 1)");
}
END_TEST

START_TEST(test_mesh_create_world_errors)
{
	// A fixed box that holds no node, a file that is not there, a generator refusing its parameters:
	// each names the scene file, the line and the mesh.
	const char *text = "[mesh a]\ngenerator = box\nmin = 0 0 0\nmax = 1 1 1\ncells = 2 2 2\nfixed = 5 5 5 6 6 6\n";
	hsph_scene *s = parse_ok(text);
	char error[1024];
	hsph_world *w = (hsph_world *)error;
	ck_assert_int_eq(hsph_scene_create_world(s, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(w);
	ck_assert_msg(strstr(error, NAME ":6: [mesh a] fixed = 5 5 5 6 6 6: the box holds no node") == error, "%s", error);
	hsph_scene_destroy(s);

	s = parse_ok("[mesh a]\n\nfile = /nonexistent/m\n");
	ck_assert_int_eq(hsph_scene_create_world(s, &w, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_msg(strstr(error, NAME ":3: [mesh a]: /nonexistent/m.node: cannot open") == error, "%s", error);
	hsph_scene_destroy(s);

	s = parse_ok("[mesh a]\ngenerator = box\nmin = 0 0 0\nmax = 1 1 1\ncells = 1000 1000 1000\n");
	ck_assert_int_eq(hsph_scene_create_world(s, &w, error, sizeof error), HSPH_ERROR_LIMIT);
	ck_assert_msg(strstr(error, NAME ":1: [mesh a]: box: 1000 x 1000 x 1000 cells") == error, "%s", error);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_mesh_file_relative_to_scene)
{
	char dir[64], path[128], node[160], ele[160], error[1024];
	const char *text = "[mesh pair]\nfile = pair\nfixed = -0.1 -0.1 -0.1 0.1 0.1 0.1\n";
	write_file(dir, sizeof dir, path, sizeof path, text, strlen(text));
	snprintf(node, sizeof node, "%s/pair.node", dir);
	snprintf(ele, sizeof ele, "%s/pair.ele", dir);
	FILE *f = fopen(node, "wb");
	ck_assert_ptr_nonnull(f);
	fputs("5 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 1\n", f);
	fclose(f);
	f = fopen(ele, "wb");
	ck_assert_ptr_nonnull(f);
	fputs("2 4 0\n1 1 2 3 4\n2 2 3 4 5\n", f);
	fclose(f);
	hsph_scene *s = NULL;
	ck_assert_msg(hsph_scene_load(path, &s, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_world *w = world_of(s);
	hsph_mesh_view v;
	ck_assert_int_eq(hsph_mesh_get_view(w, hsph_world_mesh_at(w, 0), &v, sizeof v), HSPH_OK);
	ck_assert_uint_eq(v.tet_count, 2);
	ck_assert_uint_eq(fixed_nodes(&v), 1); // node 1 at the origin
	hsph_world_destroy(w);
	hsph_scene_destroy(s);
	remove(node);
	remove(ele);
	remove_file(dir, path);
}
END_TEST

START_TEST(test_mesh_only_scenes_run)
{
	// No fluid at all: the world takes the scene's fixed step and steps the meshes alone.
	const char *names[2] = { "vessel.ini", "cantilever.ini" };
	for (int k = 0; k < 2; ++k) {
		hsph_scene *scene = NULL;
		hsph_world *w = test_world_from_scene(names[k], &scene);
		hsph_run_settings run;
		ck_assert_int_eq(hsph_scene_get_run_settings(scene, &run, sizeof run), HSPH_OK);
		ck_assert_double_eq(run.dt, 0.01);
		hsph_world_info info;
		ck_assert_int_eq(hsph_world_get_info(w, &info, sizeof info), HSPH_OK);
		ck_assert_uint_eq(info.particles, 0);
		ck_assert_uint_eq(hsph_world_mesh_count(w), 1);
		for (int s = 0; s < 50; ++s)
			test_step_ok(w, run.dt);
		hsph_step_stats st;
		ck_assert_int_eq(hsph_world_get_step_stats(w, &st, sizeof st), HSPH_OK);
		ck_assert_double_eq(st.dt, 0.01);
		hsph_mesh_stats ms;
		ck_assert_int_eq(hsph_mesh_get_stats(w, hsph_world_mesh_at(w, 0), &ms, sizeof ms), HSPH_OK);
		ck_assert_uint_eq(ms.inverted_tets, 0);
		ck_assert_double_eq_tol(ms.volume / ms.rest_volume, 1.0, 0.05);
		// An adaptive step with no fluid is max_dt.
		ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
		ck_assert_int_eq(hsph_world_get_step_stats(w, &st, sizeof st), HSPH_OK);
		ck_assert_double_eq_tol(st.dt, info.max_dt, 1e-12);
		hsph_world_destroy(w);
		hsph_scene_destroy(scene);
	}
}
END_TEST

// ---------------------------------------------------------------------------------------------------
// [phase NAME], `phase = NAME`, [emitter NAME], [outlet NAME], [suction NAME] (docs/sources.md)

#include "hemosph/sources.h"

START_TEST(test_source_sections)
{
	// The [phase] comes after the sections that name it: names are resolved once the file is read.
	const char *text = "[domain]\nmax = 0.06 0.06 0.06\n"
	                   "[fluid]\nspacing = 0.004\n"
	                   "[block pool]\nmax = 0.06 0.02 0.06\nphase = saline\n"
	                   "[block blood]\nmin = 0 0.02 0\nmax = 0.02 0.03 0.02\nphase = fluid\n"
	                   "[emitter bleed]\ncenter = 0.03 0.05 0.03\ndirection = 0 -2 0\nradius = 0.01\nrate = 1e-4\n"
	                   "waveform = pulsatile\nheart_rate = 90\nsystolic_ratio = 4\nsystolic_fraction = 0.4\n"
	                   "speed = 0.5\nstart_time = 0.001\nstop_time = 2\nphase = saline\n"
	                   "[outlet drain]\nmin = 0 0 0\nmax = 0.01 0.01 0.01\n"
	                   "[outlet hole]\nshape = sphere\ncenter = 0.06 0 0.06\nradius = 0.008\n"
	                   "[suction tip]\nposition = 0.03 0.02 0.03\nvelocity = 0.1 0 0\nradius = 0.005\n"
	                   "influence_radius = 0.012\nmax_rate = 1e-5\ndraw_speed = 0.2\nrelaxation_time = 0.01\n"
	                   "motion_amplitude = 0.01 0 0\nmotion_frequency = 0\nactive = yes\n"
	                   "[phase saline]\nrest_density = 1005\nviscosity = 0.001\n";
	hsph_scene *s = parse_ok(text);
	hsph_block_def b;
	ck_assert_int_eq(hsph_scene_get_block(s, 0, &b, sizeof b, NULL), HSPH_OK);
	ck_assert_uint_eq(b.phase, 1);
	ck_assert_int_eq(hsph_scene_get_block(s, 1, &b, sizeof b, NULL), HSPH_OK);
	ck_assert_uint_eq(b.phase, 0);
	hsph_world *w = world_of(s);
	hsph_volume_stats v;
	ck_assert_int_eq(hsph_world_get_volume_stats(w, 1, &v, sizeof v), HSPH_OK);
	ck_assert_uint_eq(v.initial_particles, 15 * 5 * 15);
	ck_assert_int_eq(hsph_world_get_volume_stats(w, 2, &v, sizeof v), HSPH_ERROR_INVALID_ARGUMENT); // two phases
	hsph_emitter_stats es;
	ck_assert_int_eq(hsph_emitter_get_stats(w, hsph_world_emitter_at(w, 0), &es, sizeof es), HSPH_OK);
	ck_assert_uint_eq(es.layer_sites, 21); // radius 2.5 spacings
	ck_assert_int_eq(hsph_emitter_get_stats(w, hsph_world_emitter_at(w, 1), &es, sizeof es), HSPH_ERROR_NOT_FOUND);
	hsph_sink_stats ss;
	ck_assert_int_eq(hsph_outlet_get_stats(w, hsph_world_outlet_at(w, 1), HSPH_ALL_PHASES, &ss, sizeof ss), HSPH_OK);
	ck_assert_int_eq(hsph_outlet_get_stats(w, hsph_world_outlet_at(w, 2), HSPH_ALL_PHASES, &ss, sizeof ss),
	                 HSPH_ERROR_NOT_FOUND);
	ck_assert_int_eq(hsph_suction_get_stats(w, hsph_world_suction_at(w, 0), HSPH_ALL_PHASES, &ss, sizeof ss), HSPH_OK);
	ck_assert_near(ss.position[0], 0.03);
	ck_assert_near(ss.velocity[0], 0.1);
	ck_assert_int_eq(hsph_suction_get_stats(w, hsph_world_suction_at(w, 1), HSPH_ALL_PHASES, &ss, sizeof ss),
	                 HSPH_ERROR_NOT_FOUND);
	// The emitter gives saline at 0.5 m/s, straight down (the direction is normalised).
	for (int k = 0; k < 200; ++k)
		test_step_ok(w, 2e-4);
	ck_assert_int_eq(hsph_emitter_get_stats(w, hsph_world_emitter_at(w, 0), &es, sizeof es), HSPH_OK);
	ck_assert(es.emitted_particles > 0);
	ck_assert_near(es.speed, 0.5);
	hsph_particle_view view;
	hsph_world_get_particles(w, &view, sizeof view);
	int seen = 0;
	for (size_t i = 0; i < view.count; ++i)
		if (view.y[i] > 0.032f) { // above both blocks: emitted
			ck_assert_uint_eq(view.phase[i], 1);
			seen = 1;
		}
	ck_assert(seen);
	hsph_world_destroy(w);
	hsph_scene_destroy(s);
}
END_TEST

START_TEST(test_source_section_errors)
{
	char range[128];
	expect_error("[block a]\nmax = 1 1 1\nphase = salty\n", HSPH_ERROR_PARSE, 3,
	             "[block a] phase = salty: no [phase salty] section");
	expect_error("[emitter e]\nradius = 1\nphase = x\n[phase y]\n", HSPH_ERROR_PARSE, 3, "[emitter e] phase = x: no [phase x]");
	expect_error("[block a]\nphase = two words\n", HSPH_ERROR_PARSE, 2, "[block a] phase = two words: a phase name");
	expect_error("[phase fluid]\n", HSPH_ERROR_PARSE, 1, "choose another name");
	expect_error("[phase a]\n[phase b]\n[phase c]\n[phase d]\n[phase e]\n[phase f]\n[phase g]\n[phase h]\n",
	             HSPH_ERROR_INVALID_ARGUMENT, 8, "at most 8 phases");
	expect_error("[phase a]\n[phase a]\n", HSPH_ERROR_PARSE, 2, "duplicate section (first on line 1)");
	range_text(HSPH_PARAM_REST_DENSITY, range, sizeof range);
	expect_error("[phase a]\nrest_density = 0\n", HSPH_ERROR_INVALID_ARGUMENT, 2, range);
	expect_error("[emitter e]\nrate = 1\n", HSPH_ERROR_INVALID_ARGUMENT, 1, "[emitter e]: missing `radius`");
	expect_error("[emitter e]\nradius = 0\n", HSPH_ERROR_INVALID_ARGUMENT, 2, "[emitter e] radius = 0: value out of range");
	expect_error("[emitter e]\nradius = 1\nwaveform = wobbly\n", HSPH_ERROR_PARSE, 3, "expected one of: fixed, pulsatile");
	expect_error("[emitter e]\nradius = 1\ndirection = 0 0 0\n", HSPH_ERROR_INVALID_ARGUMENT, 3, "not a direction");
	expect_error("[emitter e]\nradius = 1\nstart_time = 2\nstop_time = 1\n", HSPH_ERROR_INVALID_ARGUMENT, 4,
	             "must be after start_time = 2 s (line 3)");
	expect_error("[emitter e]\nradius = 1\nsystolic_ratio = 0.5\n", HSPH_ERROR_INVALID_ARGUMENT, 3, "accepted range [1, 1000]");
	expect_error("[emitter e]\nradius = 1\nheart_rate = 0\n", HSPH_ERROR_INVALID_ARGUMENT, 3, "(0, 1000] beats/min");
	expect_error("[emitter e]\nradius = 1\nflow = 1\n", HSPH_ERROR_PARSE, 3, "unknown key in [emitter] (expected one of: center");
	expect_error("[outlet o]\n", HSPH_ERROR_INVALID_ARGUMENT, 1, "[outlet o]: shape = box needs `min`");
	expect_error("[outlet o]\nshape = sphere\nmin = 0 0 0\n", HSPH_ERROR_INVALID_ARGUMENT, 3,
	             "[outlet o] min: a key of shape = box, but the outlet is a sphere");
	expect_error("[outlet o]\nshape = sphere\ncenter = 0 0 0\n", HSPH_ERROR_INVALID_ARGUMENT, 1, "needs `radius`");
	expect_error("[outlet o]\nmin = 1 1 1\nmax = 0 1 1\n", HSPH_ERROR_INVALID_ARGUMENT, 1, "x: max 0 m (line 3) must be at least min 1 m");
	expect_error("[outlet o]\nshape = cube\n", HSPH_ERROR_PARSE, 2, "expected one of: box, sphere");
	expect_error("[suction s]\nmax_rate = 1\n", HSPH_ERROR_INVALID_ARGUMENT, 1, "[suction s]: missing `radius`");
	expect_error("[suction s]\nradius = 0.01\ninfluence_radius = 0.01\n", HSPH_ERROR_INVALID_ARGUMENT, 3,
	             "must be above radius = 0.01 m (line 2)");
	expect_error("[suction s]\nradius = 0.01\nrelaxation_time = 0\n", HSPH_ERROR_INVALID_ARGUMENT, 3, "value out of range");
	expect_error("[suction s]\nradius = 0.01\nactive = maybe\n", HSPH_ERROR_PARSE, 3, "expected one of: true");

	// Errors the world finds name the section's header line.
	const char *outside = "[domain]\nmax = 0.1 0.1 0.1\n[emitter far]\ncenter = 1 1 1\nradius = 0.01\n";
	hsph_scene *s = parse_ok(outside);
	char error[1024];
	hsph_world *w = (hsph_world *)error;
	ck_assert_int_eq(hsph_scene_create_world(s, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(w);
	ck_assert_msg(strstr(error, NAME ":3: [emitter far]: emitter far: center = (1, 1, 1) m") == error, "%s", error);
	hsph_scene_destroy(s);
}
END_TEST

Suite *scene_suite(void)
{
	Suite *s = suite_create("scene");
	TCase *tc = tcase_create("scene");
	tcase_set_timeout(tc, 60);
	tcase_add_test(tc, test_load_dam_break);
	tcase_add_test(tc, test_load_hydrostatic);
	tcase_add_test(tc, test_create_world_from_builtin_scene);
	tcase_add_test(tc, test_parse_from_memory);
	tcase_add_test(tc, test_empty_input_gives_defaults);
	tcase_add_test(tc, test_message_format);
	tcase_add_test(tc, test_unknown_section);
	tcase_add_test(tc, test_unknown_key);
	tcase_add_test(tc, test_render_section);
	tcase_add_test(tc, test_mesh_wound_and_coupling);
	tcase_add_test(tc, test_limits_and_instability_policy);
	tcase_add_test(tc, test_duplicate_key);
	tcase_add_test(tc, test_duplicate_section);
	tcase_add_test(tc, test_bad_block_names);
	tcase_add_test(tc, test_bad_section_headers);
	tcase_add_test(tc, test_key_outside_section);
	tcase_add_test(tc, test_line_without_separator);
	tcase_add_test(tc, test_malformed_numbers);
	tcase_add_test(tc, test_huge_numbers);
	tcase_add_test(tc, test_vector_length);
	tcase_add_test(tc, test_out_of_range);
	tcase_add_test(tc, test_integers);
	tcase_add_test(tc, test_time_settings);
	tcase_add_test(tc, test_bools_and_enums);
	tcase_add_test(tc, test_model_shorthand);
	tcase_add_test(tc, test_support_ratio);
	tcase_add_test(tc, test_values_on_float_bounds);
	tcase_add_test(tc, test_domain_corners);
	tcase_add_test(tc, test_block_corners);
	tcase_add_test(tc, test_long_lines);
	tcase_add_test(tc, test_nul_byte);
	tcase_add_test(tc, test_first_error_only);
	tcase_add_test(tc, test_error_buffer);
	tcase_add_test(tc, test_load_reports_path_and_line);
	tcase_add_test(tc, test_load_io_errors);
	tcase_add_test(tc, test_create_world_block_outside_domain);
	tcase_add_test(tc, test_create_world_empty_scene);
	tcase_add_test(tc, test_create_world_rejected_definition);
	tcase_add_test(tc, test_null_arguments);
	tcase_add_test(tc, test_getter_sizes);
	tcase_add_test(tc, test_many_blocks);
	tcase_add_test(tc, test_random_input_is_safe);
	tcase_add_test(tc, test_mesh_sections);
	tcase_add_test(tc, test_mesh_section_errors);
	tcase_add_test(tc, test_mesh_create_world_errors);
	tcase_add_test(tc, test_mesh_file_relative_to_scene);
	tcase_add_test(tc, test_mesh_only_scenes_run);
	tcase_add_test(tc, test_source_sections);
	tcase_add_test(tc, test_source_section_errors);
	suite_add_tcase(s, tc);
	return s;
}
