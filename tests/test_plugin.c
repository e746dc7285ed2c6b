// Plugins (src/plugin.c, plugins/*.c): loading, every refusal of the loader with its message, the
// undo of a failed create, [plugin NAME] scene sections, and the physics of the two shipped plugins
// against closed-form solutions (windkessel: RC decay, haemorrhage bookkeeping; clotting: the
// viscosity law at given ages).
#define _XOPEN_SOURCE 700 // mkdtemp, symlink, chdir, realpath

#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "hemosph/host.h"
#include "hemosph/plugin.h"
#include "hemosph/sources.h"
#include "suites.h"
#include "test_util.h"

#define DX 0.004f // m; h = 8 mm: few particles, so each test runs in well under a second of CPU

// $HSPH_PLUGINS/NAME.so (set by `make check`), else build/plugins/NAME.so; same for the broken test
// plugins with $HSPH_TEST_PLUGINS.
static const char *plugin_path(const char *name, char *buf, size_t size)
{
	const char *dir = getenv("HSPH_PLUGINS");
	snprintf(buf, size, "%s/%s.so", dir && *dir ? dir : "build/plugins", name);
	return buf;
}

static const char *test_plugin_path(const char *name, char *buf, size_t size)
{
	const char *dir = getenv("HSPH_TEST_PLUGINS");
	snprintf(buf, size, "%s/%s.so", dir && *dir ? dir : "build/test-plugins", name);
	return buf;
}

static hsph_world *make_world(float gravity_y)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = DX;
	def.surface_tension = 0.0f;
	def.gravity[1] = gravity_y;
	def.num_threads = 1;
	hsph_world *w = NULL;
	char error[512];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	return w;
}

static hsph_plugin_config config_of(const char *name, const hsph_plugin_setting *settings, size_t count)
{
	hsph_plugin_config c;
	memset(&c, 0, sizeof c);
	c.struct_size = sizeof c;
	c.name = name;
	c.settings = settings;
	c.setting_count = count;
	return c;
}

static void load_ok(hsph_world *w, const char *path, const hsph_plugin_config *config)
{
	hsph_result r = hsph_world_load_plugin(w, path, config, NULL);
	ck_assert_msg(r == HSPH_OK, "%s: %s", hsph_result_string(r), hsph_world_last_error(w));
}

static double value_of(hsph_world *w, const char *plugin, const char *name)
{
	double v = NAN;
	hsph_result r = hsph_world_plugin_value(w, plugin, name, &v);
	ck_assert_msg(r == HSPH_OK, "%s", hsph_world_last_error(w));
	return v;
}

// "MAJOR.MINOR" of the library's plugin ABI, as the loader's messages name it.
static const char *library_abi(void)
{
	static char text[32];
	snprintf(text, sizeof text, "%d.%d", HSPH_PLUGIN_ABI_MAJOR, HSPH_PLUGIN_ABI_MINOR);
	return text;
}

// The loader's error: the expected code, and a message that holds every one of `parts`.
static void expect_refusal(hsph_world *w, const char *path, hsph_result expected, const char *const *parts,
                           size_t part_count)
{
	hsph_result r = hsph_world_load_plugin(w, path, NULL, NULL);
	const char *msg = hsph_world_last_error(w);
	printf("refused %s: %s: %s\n", path, hsph_result_string(r), msg);
	ck_assert_msg(r == expected, "%s gave %s, expected %s: %s", path, hsph_result_string(r),
	              hsph_result_string(expected), msg);
	for (size_t i = 0; i < part_count; ++i)
		ck_assert_msg(strstr(msg, parts[i]) != NULL, "message \"%s\" does not name \"%s\"", msg, parts[i]);
	ck_assert_uint_eq(hsph_world_plugin_count(w), 0);
}

// ---------------------------------------------------------------------------------------------------
// Loading and refusals

START_TEST(test_load_shipped_plugins)
{
	hsph_world *w = make_world(0.0f);
	char path[1024];
	load_ok(w, plugin_path("windkessel", path, sizeof path), NULL);
	load_ok(w, plugin_path("clotting", path, sizeof path), NULL);
	ck_assert_uint_eq(hsph_world_plugin_count(w), 2);
	const char *name = NULL, *version = NULL;
	uint32_t abi = 0;
	ck_assert_int_eq(hsph_world_plugin_info(w, 0, &name, &version, &abi), HSPH_OK);
	ck_assert_str_eq(name, "windkessel");
	ck_assert_str_eq(version, "1.0.0");
	ck_assert_uint_eq(abi, HSPH_PLUGIN_ABI_VERSION);
	ck_assert_int_eq(hsph_world_plugin_info(w, 1, &name, NULL, NULL), HSPH_OK);
	ck_assert_str_eq(name, "clotting");
	ck_assert_int_eq(hsph_world_plugin_info(w, 2, &name, NULL, NULL), HSPH_ERROR_NOT_FOUND);
	ck_assert_uint_eq(hsph_plugin_abi_version(), HSPH_PLUGIN_ABI_VERSION);
	// The same plugin twice needs a second instance name.
	ck_assert_int_eq(hsph_world_load_plugin(w, plugin_path("clotting", path, sizeof path), NULL, NULL),
	                 HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "already has a plugin named \"clotting\""));
	// Defaults of the windkessel (plugins/windkessel.c): 100 mmHg, RC = 1.5 ml/mmHg x 1 mmHg s/ml.
	ck_assert_double_eq_tol(value_of(w, "windkessel", "pressure_mmhg"), 100.0, 1e-9);
	ck_assert_double_eq_tol(value_of(w, "windkessel", "time_constant"), 1.5, 1e-12);
	double v;
	ck_assert_int_eq(hsph_world_plugin_value(w, "windkessel", "no_such_value", &v), HSPH_ERROR_NOT_FOUND);
	ck_assert_int_eq(hsph_world_plugin_value(w, "nobody", "pressure", &v), HSPH_ERROR_NOT_FOUND);
	test_step_ok(w, 1e-3);
	hsph_world_destroy(w); // unloads both: ASan/LSan see their memory freed
}
END_TEST

START_TEST(test_missing_file)
{
	hsph_world *w = make_world(0.0f);
	const char *path = "/nonexistent-hemosph-dir/windkessel.so";
	const char *parts[] = { path, "cannot open", library_abi() };
	expect_refusal(w, path, HSPH_ERROR_IO, parts, 3);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_not_a_shared_object)
{
	hsph_world *w = make_world(0.0f);
	char dir[] = "/tmp/hsph-plugin-XXXXXX";
	ck_assert_ptr_nonnull(mkdtemp(dir));
	char path[1024];
	snprintf(path, sizeof path, "%s/text.so", dir);
	FILE *f = fopen(path, "w");
	ck_assert_ptr_nonnull(f);
	fputs("this is a text file, not an ELF shared object\n", f);
	fclose(f);
	const char *parts[] = { path, "not a loadable shared object", library_abi() };
	expect_refusal(w, path, HSPH_ERROR_IO, parts, 3);
	remove(path);
	rmdir(dir);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_missing_entry_symbol)
{
	hsph_world *w = make_world(0.0f);
	char path[1024];
	test_plugin_path("no_entry", path, sizeof path);
	const char *parts[] = { path, "no symbol hsph_plugin_entry", library_abi() };
	expect_refusal(w, path, HSPH_ERROR_NOT_FOUND, parts, 3);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_wrong_abi_version)
{
	hsph_world *w = make_world(0.0f);
	char path[1024], built[32], ours[32];
	test_plugin_path("wrong_abi", path, sizeof path);
	// tests/plugins/wrong_abi.c claims major + 1, minor 3.
	snprintf(built, sizeof built, "plugin ABI %d.3", HSPH_PLUGIN_ABI_MAJOR + 1);
	snprintf(ours, sizeof ours, "plugin ABI %d.%d", HSPH_PLUGIN_ABI_MAJOR, HSPH_PLUGIN_ABI_MINOR);
	const char *parts[] = { path, built, ours, "major" };
	expect_refusal(w, path, HSPH_ERROR_UNSUPPORTED, parts, 4);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_null_descriptor)
{
	hsph_world *w = make_world(0.0f);
	char path[1024];
	test_plugin_path("null_descriptor", path, sizeof path);
	const char *parts[] = { path, "returned no descriptor", library_abi() };
	expect_refusal(w, path, HSPH_ERROR_UNSUPPORTED, parts, 3);
	hsph_world_destroy(w);
}
END_TEST

// A bare name is refused even where a file of that name is in the current directory: nothing is
// searched for, neither the current directory nor LD_LIBRARY_PATH.
START_TEST(test_bare_name_refused)
{
	hsph_world *w = make_world(0.0f);
	char path[1024];
	plugin_path("windkessel", path, sizeof path);
	char *slash = strrchr(path, '/');
	ck_assert_ptr_nonnull(slash);
	*slash = '\0';
	ck_assert_int_eq(chdir(path), 0); // Check runs each test in its own process
	ck_assert(access("windkessel.so", R_OK) == 0);
	// Only scenes search for plugins (test_scene_plugin_search): the API does not, whatever the path says.
	ck_assert_int_eq(setenv("HEMOSPH_PLUGIN_PATH", path, 1), 0);
	const char *parts[] = { "windkessel.so", "not an explicit path", "./windkessel.so" };
	expect_refusal(w, "windkessel.so", HSPH_ERROR_INVALID_ARGUMENT, parts, 3);
	load_ok(w, "./windkessel.so", NULL); // the explicit spelling of the same file
	ck_assert_int_eq(hsph_world_load_plugin(w, NULL, NULL, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_load_plugin(NULL, "./windkessel.so", NULL, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_world_destroy(w);
}
END_TEST

// create registers a step callback and fails: the error carries the plugin's message, the callback is
// gone before the object is closed (a step would otherwise call into unmapped code), destroy ran.
START_TEST(test_failed_create_is_undone)
{
	hsph_world *w = make_world(0.0f);
	char path[1024];
	test_plugin_path("failing_create", path, sizeof path);
	const hsph_plugin_setting settings[] = { { "level", "11", 7 } };
	hsph_plugin_config c = config_of("failing", settings, 1);
	c.source = "trainer.ini";
	hsph_result r = hsph_world_load_plugin(w, path, &c, NULL);
	const char *msg = hsph_world_last_error(w);
	printf("failed create: %s\n", msg);
	ck_assert_int_eq(r, HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(msg, path));
	ck_assert_ptr_nonnull(strstr(msg, "trainer.ini:7: [plugin failing] level = 11: refused on purpose"));
	ck_assert_uint_eq(hsph_world_plugin_count(w), 0);
	test_step_ok(w, 1e-3);
	test_step_ok(w, 1e-3);
	hsph_world_destroy(w);
}
END_TEST

// Loading from inside a step callback is refused (the world is mid-step): HSPH_ERROR_STATE.
static void load_from_callback(hsph_world *world, hsph_step_phase phase, double time, double dt, void *user)
{
	(void)phase, (void)time, (void)dt;
	char path[1024];
	*(hsph_result *)user = hsph_world_load_plugin(world, plugin_path("clotting", path, sizeof path), NULL, NULL);
}

START_TEST(test_load_refused_in_callback)
{
	hsph_world *w = make_world(0.0f);
	hsph_result inside = HSPH_OK;
	ck_assert_int_eq(hsph_world_add_step_callback(w, HSPH_STEP_POST, load_from_callback, &inside, NULL), HSPH_OK);
	test_step_ok(w, 1e-3);
	ck_assert_int_eq(inside, HSPH_ERROR_STATE);
	ck_assert_uint_eq(hsph_world_plugin_count(w), 0);
	hsph_world_destroy(w);
}
END_TEST

// A compiled-in plugin goes through the same descriptor checks.
static const hsph_plugin_descriptor *refusing_entry(const hsph_plugin_api *api)
{
	ck_assert_uint_eq(api->struct_size, sizeof(hsph_plugin_api));
	ck_assert(HSPH_PLUGIN_API_HAS(api, config_message));
	return NULL;
}

START_TEST(test_compiled_in_plugin)
{
	hsph_world *w = make_world(0.0f);
	ck_assert_int_eq(hsph_world_add_plugin(w, refusing_entry, NULL, NULL), HSPH_ERROR_UNSUPPORTED);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "compiled-in plugin"));
	ck_assert_int_eq(hsph_world_add_plugin(w, NULL, NULL, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_world_destroy(w);
}
END_TEST

// ABI 1.1: the table hands plugins the library's allocator, i.e. the host's hook. A compiled-in plugin
// allocates its state with it and the counting hook sees that block; with the shipped plugins loaded as
// well (they allocate the same way, plugins/*.c) every block the hook handed out is back when the world
// is destroyed.
static size_t hook_live, hook_sized;
static void *count_alloc(size_t size, void *user)
{
	(void)user;
	hook_live++;
	hook_sized += size == 4328;
	return malloc(size);
}
static void *count_realloc(void *ptr, size_t size, void *user)
{
	(void)user;
	hook_live += ptr == NULL;
	return realloc(ptr, size);
}
static void count_free(void *ptr, void *user)
{
	(void)user;
	hook_live -= ptr != NULL;
	free(ptr);
}

typedef struct block_plugin {
	const hsph_plugin_api *api;
	char payload[4328 - sizeof(const hsph_plugin_api *)]; // a size nothing else allocates
} block_plugin;

static const hsph_plugin_api *block_api;
static hsph_result block_create(const hsph_plugin_api *api, hsph_world *world, const hsph_plugin_config *config,
                                void **out_user, char *error, size_t error_size)
{
	(void)world, (void)config, (void)error, (void)error_size;
	block_plugin *b = api->mem_alloc(sizeof *b);
	if (b == NULL)
		return HSPH_ERROR_OUT_OF_MEMORY;
	b->api = api;
	*out_user = b;
	return HSPH_OK;
}
static void block_destroy(void *user)
{
	block_plugin *b = user;
	b->api->mem_free(b);
}
static const hsph_plugin_descriptor block_descriptor = {
	sizeof(hsph_plugin_descriptor), HSPH_PLUGIN_ABI_VERSION, "block", "1.0", block_create, block_destroy, NULL
};
static const hsph_plugin_descriptor *block_entry(const hsph_plugin_api *api)
{
	block_api = api;
	return HSPH_PLUGIN_API_HAS(api, mem_free) ? &block_descriptor : NULL;
}

START_TEST(test_plugin_memory_goes_through_the_host)
{
	ck_assert_uint_eq(sizeof(block_plugin), 4328);
	hsph_allocator a = { count_alloc, count_realloc, count_free, NULL };
	ck_assert_int_eq(hsph_set_allocator(&a), HSPH_OK);
	hook_live = hook_sized = 0;
	hsph_world *w = make_world(0.0f);
	ck_assert_int_eq(hsph_world_add_plugin(w, block_entry, NULL, NULL), HSPH_OK);
	ck_assert_uint_eq(hook_sized, 1);
	ck_assert_uint_ge(block_api->abi_version, (1u << 16) | 1u);
	char path[1024];
	size_t before = hook_live;
	load_ok(w, plugin_path("windkessel", path, sizeof path), NULL);
	load_ok(w, plugin_path("clotting", path, sizeof path), NULL);
	ck_assert_uint_gt(hook_live, before);
	test_step_ok(w, 1e-3);
	hsph_world_destroy(w);
	ck_assert_uint_eq(hook_live, 0);
	ck_assert_int_eq(hsph_set_allocator(NULL), HSPH_OK);
}
END_TEST

// ---------------------------------------------------------------------------------------------------
// Windkessel

// No heart, no wound: C dP/dt = -(P - P_v) / R, so P(t) = P_v + (P0 - P_v) exp(-t / RC). Within 1 %.
START_TEST(test_windkessel_rc_decay)
{
	hsph_world *w = make_world(0.0f);
	char path[1024];
	const double R = 1e8, C = 1e-8, P0 = 1e4, Pv = 1e3; // Pa s/m^3, m^3/Pa, Pa, Pa: RC = 1 s
	const hsph_plugin_setting settings[] = {
		{ "resistance", "1e8", 0 }, { "compliance", "1e-8", 0 }, { "initial_pressure", "1e4", 0 },
		{ "venous_pressure", "1e3", 0 }, { "heart_rate", "0", 0 },
	};
	hsph_plugin_config c = config_of("wk", settings, sizeof settings / sizeof settings[0]);
	load_ok(w, plugin_path("windkessel", path, sizeof path), &c);
	const double checks[] = { 0.25, 0.5, 1.0, 2.0 }; // s
	double worst = 0.0;
	for (size_t k = 0; k < sizeof checks / sizeof checks[0]; ++k) {
		while (hsph_world_time(w) < checks[k] - 1e-9)
			test_step_ok(w, 1e-3);
		double t = hsph_world_time(w);
		double expected = Pv + (P0 - Pv) * exp(-t / (R * C));
		double got = value_of(w, "wk", "pressure");
		double rel = fabs(got / expected - 1.0);
		worst = rel > worst ? rel : worst;
		printf("windkessel RC decay: t = %.3f s: P = %.2f Pa, analytic %.2f Pa (%+.2e)\n", t, got, expected,
		       got / expected - 1.0);
		ck_assert_msg(rel < 0.01, "t = %g s: P = %g Pa, analytic %g Pa", t, got, expected);
	}
	ck_assert(value_of(w, "wk", "lost_volume") == 0.0);
	hsph_world_destroy(w);
}
END_TEST

// Adaptive steps (the CFL limit at h = 8 mm and c = 10 m/s is 0.3 ms) ending exactly on t.
static void advance_to(hsph_world *w, double t)
{
	while (hsph_world_time(w) < t) {
		hsph_result r = hsph_world_step_toward(w, t);
		ck_assert_msg(r == HSPH_OK, "step failed: %s", hsph_world_last_error(w));
	}
}

static hsph_emitter_id add_wound_emitter(hsph_world *w, const char *name, float x)
{
	hsph_emitter_def e;
	hsph_emitter_def_init(&e, sizeof e);
	e.name = name;
	e.center[0] = x, e.center[1] = 0.08f, e.center[2] = 0.05f;
	e.direction[0] = 0.0f, e.direction[1] = -1.0f, e.direction[2] = 0.0f;
	e.radius = 2.5f * DX;
	e.rate = 1e-6f;
	hsph_emitter_id id = { 0, 0 };
	ck_assert_msg(hsph_world_add_emitter(w, &e, &id) == HSPH_OK, "%s", hsph_world_last_error(w));
	// The blood falls into an outlet below: the test is about volumes, not about a pool on the floor.
	hsph_outlet_def o;
	hsph_outlet_def_init(&o, sizeof o);
	o.name = "floor";
	o.min[0] = o.min[1] = o.min[2] = -1.0f;
	o.max[0] = o.max[2] = 1.0f;
	o.max[1] = 0.04f;
	ck_assert_msg(hsph_world_add_outlet(w, &o, NULL) == HSPH_OK, "%s", hsph_world_last_error(w));
	return id;
}

// A wound and no heart: C dP/dt = -P / R - P / R_w (P_v = P_out = 0), so P = P0 exp(-t / tau) with
// 1/tau = (1/R + 1/R_w) / C, and the volume bled is P0 tau / R_w (1 - exp(-t / tau)). Within 1 %;
// the emitter was asked for exactly that volume (its target, to 1e-6: it may keep rates as floats),
// and emitted it to within one layer of its disc (it emits whole layers).
START_TEST(test_windkessel_bleeds_through_emitter)
{
	hsph_world *w = make_world(-9.81f);
	const hsph_plugin_object wound_emitter = { "wound", add_wound_emitter(w, "wound", 0.05f) };
	const hsph_emitter_id id = wound_emitter.id;
	char path[1024];
	const double R = 1e9, Rw = 1e9, C = 1e-9, P0 = 1e4; // tau = 0.5 s; initial bleed 1e-5 m^3/s
	const hsph_plugin_setting settings[] = {
		{ "emitter", "wound", 0 }, { "resistance", "1e9", 0 }, { "wound_resistance", "1e9", 0 },
		{ "compliance", "1e-9", 0 }, { "initial_pressure", "1e4", 0 }, { "heart_rate", "0", 0 },
	};
	hsph_plugin_config c = config_of("wk", settings, sizeof settings / sizeof settings[0]);
	c.emitters = &wound_emitter;
	c.emitter_count = 1;
	load_ok(w, plugin_path("windkessel", path, sizeof path), &c);
	const double t_end = test_run_time(1.0, 0.3);
	advance_to(w, t_end);
	double t = hsph_world_time(w);
	double tau = C / (1.0 / R + 1.0 / Rw);
	double p_expected = P0 * exp(-t / tau);
	double lost_expected = P0 * tau / Rw * (1.0 - exp(-t / tau));
	double p = value_of(w, "wk", "pressure"), lost = value_of(w, "wk", "lost_volume");
	hsph_emitter_stats st;
	ck_assert_int_eq(hsph_emitter_get_stats(w, id, &st, sizeof st), HSPH_OK);
	printf("windkessel wound: t = %.3f s: P = %.2f Pa, analytic %.2f Pa (%+.2e); lost %.4g m^3, analytic %.4g m^3 "
	       "(%+.2e); emitter target %.4g m^3, emitted %.4g m^3 (layer %.3g m^3)\n",
	       t, p, p_expected, p / p_expected - 1.0, lost, lost_expected, lost / lost_expected - 1.0, st.target_volume,
	       st.emitted_volume, st.layer_volume);
	ck_assert_msg(fabs(p / p_expected - 1.0) < 0.01, "P = %g Pa, analytic %g Pa", p, p_expected);
	ck_assert_msg(fabs(lost / lost_expected - 1.0) < 0.01, "lost %g m^3, analytic %g m^3", lost, lost_expected);
	ck_assert_msg(fabs(st.target_volume - lost) <= 1e-6 * lost, "emitter target %g m^3, model lost %g m^3",
	              st.target_volume, lost);
	ck_assert_msg(fabs(st.emitted_volume - lost) <= st.layer_volume + st.dropped_volume,
	              "emitted %g m^3, lost %g m^3, one layer %g m^3", st.emitted_volume, lost, st.layer_volume);
	// The blood left is the default V_0 = 5 l (plugins/windkessel.c) less the analytic bleed, within
	// the same 1 % of the bleed (m^3).
	ck_assert_msg(fabs(value_of(w, "wk", "blood_volume") - (5e-3 - lost_expected)) < 0.01 * lost_expected,
	              "blood volume %.9g m^3, analytic %.9g m^3", value_of(w, "wk", "blood_volume"), 5e-3 - lost_expected);
	hsph_world_destroy(w);
}
END_TEST

// The haemorrhage loop: a beating heart (60/min, 100 ml a beat) and a circulation of 50 ml. Without a
// wound, integrating the ODE over a beat of the periodic state gives mean P = R x mean inflow =
// 1e8 Pa s/m^3 x 1e-4 m^3/s = 1e4 Pa exactly: each of the two beats is within 1 % of it (the run starts
// at 6893 Pa, the diastolic minimum of that state). With the wound the mean pressure of the second beat
// is more than 5 % below that of the first, because blood is lost and the cardiac output falls with
// the blood volume.
START_TEST(test_windkessel_haemorrhage_lowers_pressure)
{
	const double t_end = 2.0; // s: two whole beats, also in the sanitizer build (a few hundred particles)
	double mean[2][2] = { { 0, 0 }, { 0, 0 } }; // [wound][second half]
	double lost_end = 0.0;
	for (int wound = 0; wound < 2; ++wound) {
		hsph_world *w = make_world(-9.81f);
		const hsph_plugin_object wound_emitter = { "wound", add_wound_emitter(w, "wound", 0.05f) };
		char path[1024];
		const hsph_plugin_setting settings[] = {
			{ "emitter", "wound", 0 },          { "resistance", "1e8", 0 },      { "compliance", "1e-8", 0 },
			{ "heart_rate", "60", 0 },        { "stroke_volume", "1e-4", 0 },  { "initial_pressure", "6893", 0 },
			{ "wound_resistance", "1e9", 0 }, { "blood_volume", "5e-5", 0 },
		};
		hsph_plugin_config c = config_of("wk", settings, sizeof settings / sizeof settings[0]);
		c.emitters = &wound_emitter;
		c.emitter_count = 1;
		if (!wound) { // the same model without a wound: no emitter, full volume
			static const hsph_plugin_setting dry[] = {
				{ "resistance", "1e8", 0 }, { "compliance", "1e-8", 0 }, { "heart_rate", "60", 0 },
				{ "stroke_volume", "1e-4", 0 }, { "initial_pressure", "6893", 0 },
			};
			c = config_of("wk", dry, sizeof dry / sizeof dry[0]);
		}
		load_ok(w, plugin_path("windkessel", path, sizeof path), &c);
		// Time-weighted means (adaptive steps): sum P dt over each beat.
		double weight[2] = { 0.0, 0.0 }, pressure_time = 0.0; // Pa s
		double p_before = value_of(w, "wk", "pressure");
		while (hsph_world_time(w) < t_end - 1e-12) {
			double t0 = hsph_world_time(w);
			double t_next = t0 < 0.5 * t_end ? 0.5 * t_end : t_end;
			hsph_result r = hsph_world_step_toward(w, t_next);
			ck_assert_msg(r == HSPH_OK, "%s", hsph_world_last_error(w));
			int half = t0 >= 0.5 * t_end - 1e-12;
			double dt = hsph_world_time(w) - t0;
			// The integral of P dt by the trapezoidal rule, for the wound's outflow Q = P / R_wound below.
			double p_after = value_of(w, "wk", "pressure");
			pressure_time += 0.5 * (p_before + p_after) * dt;
			p_before = p_after;
			mean[wound][half] += p_after * dt;
			weight[half] += dt;
		}
		for (int h = 0; h < 2; ++h)
			mean[wound][h] /= weight[h];
		if (wound) {
			// The model's wound bleeds Q = (P - P_outside) / R_wound (plugins/windkessel.c; P_outside = 0,
			// R_wound = 1e9 Pa s/m^3 as set above), so what it lost is the integral of P / R_wound over the
			// run, from the pressures the test saw, and the blood left is V_0 = 5e-5 m^3 less that. The
			// model holds Q over a step, a relative error of order dt / (R_wound C) = 3e-5 at steps of
			// 0.3 ms (R_wound C = 10 s); 1e-3 of the bleed (m^3) bounds it.
			double bled = pressure_time / 1e9;
			lost_end = value_of(w, "wk", "lost_volume");
			ck_assert_msg(fabs(lost_end - bled) < 1e-3 * bled, "lost %.9g m^3, integral of P / R_wound %.9g m^3",
			              lost_end, bled);
			ck_assert_msg(fabs(value_of(w, "wk", "blood_volume") - (5e-5 - bled)) < 1e-3 * bled,
			              "blood volume %.9g m^3, 5e-5 m^3 - bled %.9g m^3", value_of(w, "wk", "blood_volume"),
			              5e-5 - bled);
		}
		hsph_world_destroy(w);
	}
	printf("windkessel haemorrhage: mean P without wound %.1f / %.1f Pa, with wound %.1f / %.1f Pa (first / second "
	       "half); %.3g m^3 of 5e-5 lost\n",
	       mean[0][0], mean[0][1], mean[1][0], mean[1][1], lost_end);
	for (int h = 0; h < 2; ++h)
		ck_assert_msg(fabs(mean[0][h] / 1e4 - 1.0) < 0.01, "no wound: beat %d: mean P = %g Pa, R x CO = 1e4 Pa", h + 1,
		              mean[0][h]);
	// With it: blood is lost and the pressure falls, by more than 5 % from one half to the next.
	ck_assert(lost_end > 0.0);
	ck_assert_msg(mean[1][1] < 0.95 * mean[1][0], "wound: %g -> %g Pa", mean[1][0], mean[1][1]);
	ck_assert(mean[1][1] > 0.0);
}
END_TEST

// ---------------------------------------------------------------------------------------------------
// Clotting

static size_t add_block(hsph_world *w, float x0, float x1)
{
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.min[0] = x0, b.min[1] = 0.0f, b.min[2] = 0.03f;
	b.max[0] = x1, b.max[1] = 0.02f, b.max[2] = 0.05f;
	size_t added = 0;
	ck_assert_msg(hsph_world_add_block(w, &b, &added) == HSPH_OK, "%s", hsph_world_last_error(w));
	return added;
}

// mu = mu0 (1 + (factor - 1) min(1, age / clot_time)) at ages 0.02, 0.05, 0.1 and 0.15 s (clot_time
// 0.1 s, factor 11: 3, 6, 11 and 11 mu0), and the age is the time since loading; within 1e-4 of mu0
// and 1e-6 s. Particles inside the vessel box keep age 0 and mu0.
START_TEST(test_clotting_viscosity_follows_age)
{
	hsph_world *w = make_world(0.0f);
	add_block(w, 0.02f, 0.04f);
	add_block(w, 0.06f, 0.08f); // inside the vessel below
	const float mu0 = 3.5e-3f; // the world's default viscosity, Pa s
	char path[1024];
	const hsph_plugin_setting settings[] = {
		{ "clot_time", "0.1", 0 }, { "factor", "11", 0 }, { "vessel_min", "0.05 -1 -1", 0 }, { "vessel_max", "1 1 1", 0 },
	};
	hsph_plugin_config c = config_of("clot", settings, sizeof settings / sizeof settings[0]);
	load_ok(w, plugin_path("clotting", path, sizeof path), &c);
	uint32_t age_index = 0;
	ck_assert_int_eq(hsph_world_find_attribute(w, "age", &age_index), HSPH_OK);
	const int steps_at[] = { 20, 50, 100, 150 };
	const double dt = 1e-3; // s
	int step = 0;
	for (size_t k = 0; k < sizeof steps_at / sizeof steps_at[0]; ++k) {
		for (; step < steps_at[k]; ++step)
			test_step_ok(w, dt);
		double age = steps_at[k] * dt;
		double expected = mu0 * (1.0 + 10.0 * fmin(1.0, age / 0.1));
		float *ages = NULL, *mu = NULL;
		size_t n_age = 0, n_mu = 0;
		ck_assert_int_eq(hsph_world_attribute_values(w, age_index, &ages, &n_age), HSPH_OK);
		ck_assert_int_eq(hsph_world_viscosity_values(w, &mu, &n_mu), HSPH_OK);
		hsph_particle_view view;
		hsph_world_get_particles(w, &view, sizeof view);
		ck_assert_uint_eq(n_age, view.count);
		ck_assert_uint_eq(n_mu, view.count);
		size_t outside = 0;
		double worst_mu = 0.0, worst_age = 0.0;
		for (size_t i = 0; i < view.count; ++i) {
			int in_vessel = view.x[i] >= 0.05f;
			double want_mu = in_vessel ? mu0 : expected, want_age = in_vessel ? 0.0 : age;
			worst_mu = fmax(worst_mu, fabs(mu[i] - want_mu) / mu0);
			worst_age = fmax(worst_age, fabs(ages[i] - want_age));
			outside += !in_vessel;
		}
		printf("clotting: age %.3f s: mu/mu0 expected %.3f, worst error %.2e mu0, worst age error %.2e s (%zu of %zu "
		       "particles outside the vessel)\n",
		       age, expected / mu0, worst_mu, worst_age, outside, view.count);
		ck_assert(outside > 0 && outside < view.count);
		ck_assert_msg(worst_mu < 1e-4, "viscosity off by %g mu0 at age %g s", worst_mu, age);
		ck_assert_msg(worst_age < 1e-6, "age off by %g s", worst_age);
	}
	hsph_world_destroy(w);
}
END_TEST

// The exponential law: mu = mu0 min(factor, exp(age / clot_time)); at 0.1 s with clot_time 0.1 s that is
// e mu0, at 0.3 s the cap (factor 5 < e^3).
START_TEST(test_clotting_exponential)
{
	hsph_world *w = make_world(0.0f);
	add_block(w, 0.02f, 0.04f);
	char path[1024];
	const hsph_plugin_setting settings[] = {
		{ "clot_time", "0.1", 0 }, { "factor", "5", 0 }, { "model", "exponential", 0 },
	};
	hsph_plugin_config c = config_of("clot", settings, sizeof settings / sizeof settings[0]);
	load_ok(w, plugin_path("clotting", path, sizeof path), &c);
	const double mu0 = 3.5e-3;
	const double want[2] = { exp(1.0), 5.0 };
	for (int k = 0; k < 2; ++k) {
		for (int s = 0; s < (k ? 200 : 100); ++s)
			test_step_ok(w, 1e-3);
		float *mu = NULL;
		size_t n = 0;
		ck_assert_int_eq(hsph_world_viscosity_values(w, &mu, &n), HSPH_OK);
		ck_assert_uint_gt(n, 0);
		for (size_t i = 0; i < n; ++i)
			ck_assert_msg(fabs(mu[i] / mu0 - want[k]) < 1e-4, "mu/mu0 = %g, expected %g", mu[i] / mu0, want[k]);
		printf("clotting exponential: t = %.2f s: mu/mu0 = %.5f, expected %.5f\n", hsph_world_time(w), mu[0] / mu0,
		       want[k]);
	}
	hsph_world_destroy(w);
}
END_TEST

// ---------------------------------------------------------------------------------------------------
// Scenes

static void write_file(const char *path, const char *text)
{
	FILE *f = fopen(path, "w");
	ck_assert_ptr_nonnull(f);
	fputs(text, f);
	fclose(f);
}

// A scene in a directory of its own, with the plugin beside it (a link): `path` is relative to the
// scene's directory, and the windkessel drives the emitter it names.
START_TEST(test_scene_plugin_section)
{
	char dir[] = "/tmp/hsph-scene-XXXXXX";
	ck_assert_ptr_nonnull(mkdtemp(dir));
	char target[1024], link[1100], scene_path[1100];
	plugin_path("windkessel", target, sizeof target);
	char *abs_target = realpath(target, NULL);
	ck_assert_ptr_nonnull(abs_target);
	snprintf(link, sizeof link, "%s/wk.so", dir);
	ck_assert_int_eq(symlink(abs_target, link), 0);
	free(abs_target);
	snprintf(scene_path, sizeof scene_path, "%s/bleed.ini", dir);
	write_file(scene_path, "[fluid]\n"
	                       "spacing = 0.004\n"
	                       "surface_tension = 0\n"
	                       "[emitter spare]\n"
	                       "center = 0.02 0.08 0.05\n"
	                       "direction = 0 -1 0\n"
	                       "radius = 0.01\n"
	                       "rate = 2e-6\n"
	                       "[emitter wound]\n"
	                       "center = 0.07 0.08 0.05\n"
	                       "direction = 0 -1 0\n"
	                       "radius = 0.01\n"
	                       "[plugin heart]\n"
	                       "path = wk.so\n"
	                       "emitter = wound\n"
	                       "initial_pressure = 1e4   ; Pa\n"
	                       "wound_resistance = 2e9\n");
	hsph_scene *scene = NULL;
	char error[1024];
	ck_assert_msg(hsph_scene_load(scene_path, &scene, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_world *w = NULL;
	ck_assert_msg(hsph_scene_create_world(scene, &w, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(hsph_world_plugin_count(w), 1);
	test_step_ok(w, 1e-3);
	hsph_emitter_stats spare, wound;
	ck_assert_int_eq(hsph_emitter_get_stats(w, hsph_world_emitter_at(w, 0), &spare, sizeof spare), HSPH_OK);
	ck_assert_int_eq(hsph_emitter_get_stats(w, hsph_world_emitter_at(w, 1), &wound, sizeof wound), HSPH_OK);
	// The first step bleeds at P0 / R_w = 5e-6 m^3/s; the spare emitter keeps its own 2e-6 m^3/s.
	ck_assert_double_eq_tol(wound.target_volume, 5e-6 * 1e-3, 1e-15);
	ck_assert_double_eq_tol(spare.target_volume, 2e-6 * 1e-3, 1e-15);
	ck_assert_double_eq_tol(value_of(w, "heart", "lost_volume"), 5e-6 * 1e-3, 1e-15);
	hsph_world_destroy(w);
	hsph_scene_destroy(scene);

	// The plugin validates its own keys; its errors name the scene file and the key's line.
	const struct { const char *text; const char *expect; } bad[] = {
		{ "[plugin heart]\npath = wk.so\ncompliance = -1\n", ":3: [plugin heart] compliance = -1: outside" },
		{ "[plugin heart]\npath = wk.so\n\nstroke = 1\n", ":4: [plugin heart] stroke = 1: unknown key" },
		{ "[plugin heart]\npath = wk.so\nheart_rate = fast\n", ":3: [plugin heart] heart_rate = fast: not a number" },
		{ "[plugin heart]\npath = wk.so\nemitter = nowhere\n", ":3: [plugin heart] emitter = nowhere: no emitter" },
		{ "[plugin heart]\nemitter = wound\n", ":1: [plugin heart]: missing `path" },
		{ "[plugin heart]\npath = missing.so\n", ":2: [plugin heart] path = " },
		{ "[plugin heart]\npath = wk.so\nfoo = 1\nfoo = 2\n", ":4: [plugin heart] foo = 2: duplicate key" },
	};
	for (size_t k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
		write_file(scene_path, bad[k].text);
		hsph_result r = hsph_scene_load(scene_path, &scene, error, sizeof error);
		if (r == HSPH_OK) {
			r = hsph_scene_create_world(scene, &w, error, sizeof error);
			hsph_scene_destroy(scene);
			ck_assert_ptr_null(w);
		}
		printf("scene plugin error: %s\n", error);
		ck_assert_int_ne(r, HSPH_OK);
		ck_assert_msg(strstr(error, scene_path) != NULL, "\"%s\" does not name the scene", error);
		ck_assert_msg(strstr(error, bad[k].expect) != NULL, "\"%s\" lacks \"%s\"", error, bad[k].expect);
	}
	remove(scene_path);
	remove(link);
	rmdir(dir);
}
END_TEST

// A bare `path = NAME` is searched for as NAME.so (NAME.so also works): the scene's directory first,
// then the install's plugin directory, then $HEMOSPH_PLUGIN_PATH in order, skipping empty entries. The
// first file found is the one loaded, even when it is broken; a miss names the scene, the line and every
// place searched. A path with a '/' is never searched.
START_TEST(test_scene_plugin_search)
{
	char dir[] = "/tmp/hsph-search-XXXXXX";
	ck_assert_ptr_nonnull(mkdtemp(dir));
	char buf[4096], link[1100], scene_path[1100], env[3000];
	char *plugins = realpath(test_plugin_path("no_entry", buf, sizeof buf), NULL);
	ck_assert_ptr_nonnull(plugins);
	*strrchr(plugins, '/') = '\0';
	snprintf(scene_path, sizeof scene_path, "%s/search.ini", dir);
	char error[2048];
	hsph_scene *scene = NULL;
	hsph_world *w = NULL;

	// Found on HEMOSPH_PLUGIN_PATH after a missing and an empty entry: the broken test plugin's own
	// refusal, naming the file the search found.
	snprintf(env, sizeof env, "/nonexistent/a::%s", plugins);
	ck_assert_int_eq(setenv("HEMOSPH_PLUGIN_PATH", env, 1), 0);
	const char *names[] = { "no_entry", "no_entry.so" };
	for (int k = 0; k < 2; ++k) {
		snprintf(buf, sizeof buf, "[plugin p]\npath = %s\n", names[k]);
		write_file(scene_path, buf);
		ck_assert_msg(hsph_scene_load(scene_path, &scene, error, sizeof error) == HSPH_OK, "%s", error);
		ck_assert_int_eq(hsph_scene_create_world(scene, &w, error, sizeof error), HSPH_ERROR_NOT_FOUND);
		hsph_scene_destroy(scene);
		ck_assert_ptr_null(w);
		snprintf(buf, sizeof buf, "%s:2: [plugin p] path = no_entry.so: plugin %s/no_entry.so: no symbol", scene_path,
		         plugins);
		ck_assert_msg(strstr(error, buf) != NULL, "\"%s\" lacks \"%s\"", error, buf);
	}

	// The scene's directory comes first: a working plugin of the same name beside the scene wins.
	char *target = realpath(plugin_path("clotting", buf, sizeof buf), NULL);
	ck_assert_ptr_nonnull(target);
	snprintf(link, sizeof link, "%s/no_entry.so", dir);
	ck_assert_int_eq(symlink(target, link), 0);
	free(target);
	ck_assert_msg(hsph_scene_load(scene_path, &scene, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_msg(hsph_scene_create_world(scene, &w, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(hsph_world_plugin_count(w), 1);
	hsph_world_destroy(w);
	hsph_scene_destroy(scene);
	remove(link);

	// Nowhere: the message names the scene, the line and every place, in the order searched.
	ck_assert_int_eq(setenv("HEMOSPH_PLUGIN_PATH", "/nonexistent/a::/nonexistent/b", 1), 0);
	write_file(scene_path, "[plugin p]\n\npath = hsph_nowhere\n");
	ck_assert_msg(hsph_scene_load(scene_path, &scene, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_int_eq(hsph_scene_create_world(scene, &w, error, sizeof error), HSPH_ERROR_IO);
	printf("scene plugin search: %s\n", error);
	snprintf(buf, sizeof buf, "%s:3: [plugin p] path = hsph_nowhere.so: not on the plugin search path; looked for "
	         "%s/hsph_nowhere.so, ", scene_path, dir);
	ck_assert_msg(strstr(error, buf) == error, "\"%s\" does not start with \"%s\"", error, buf);
	const char *install = strstr(error, "/hsph_nowhere.so, /nonexistent/a/hsph_nowhere.so, "
	                                    "/nonexistent/b/hsph_nowhere.so (the scene's directory, the install's plugin "
	                                    "directory, then $HEMOSPH_PLUGIN_PATH)");
	ck_assert_msg(install != NULL && install > error + strlen(buf), "%s", error);
	ck_assert_int_eq(unsetenv("HEMOSPH_PLUGIN_PATH"), 0);
	ck_assert_int_eq(hsph_scene_create_world(scene, &w, error, sizeof error), HSPH_ERROR_IO);
	ck_assert_msg(strstr(error, "(the scene's directory, the install's plugin directory, then $HEMOSPH_PLUGIN_PATH, "
	                            "which is not set)") != NULL, "%s", error);
	hsph_scene_destroy(scene);

	// A path with a '/' is the scene's, relative to its directory: not searched, even where it would be found.
	snprintf(env, sizeof env, "%s", plugins);
	ck_assert_int_eq(setenv("HEMOSPH_PLUGIN_PATH", env, 1), 0);
	write_file(scene_path, "[plugin p]\npath = sub/no_entry.so\n");
	ck_assert_msg(hsph_scene_load(scene_path, &scene, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_int_eq(hsph_scene_create_world(scene, &w, error, sizeof error), HSPH_ERROR_IO);
	snprintf(buf, sizeof buf, "path = %s/sub/no_entry.so: plugin %s/sub/no_entry.so", dir, dir);
	ck_assert_msg(strstr(error, buf) != NULL && strstr(error, "search path") == NULL, "%s", error);
	hsph_scene_destroy(scene);
	unsetenv("HEMOSPH_PLUGIN_PATH");

	free(plugins);
	remove(scene_path);
	rmdir(dir);
}
END_TEST

Suite *plugin_suite(void)
{
	Suite *s = suite_create("plugin");
	TCase *tc = tcase_create("plugin");
	tcase_set_timeout(tc, 120);
	tcase_add_test(tc, test_load_shipped_plugins);
	tcase_add_test(tc, test_missing_file);
	tcase_add_test(tc, test_not_a_shared_object);
	tcase_add_test(tc, test_missing_entry_symbol);
	tcase_add_test(tc, test_wrong_abi_version);
	tcase_add_test(tc, test_null_descriptor);
	tcase_add_test(tc, test_bare_name_refused);
	tcase_add_test(tc, test_failed_create_is_undone);
	tcase_add_test(tc, test_load_refused_in_callback);
	tcase_add_test(tc, test_compiled_in_plugin);
	tcase_add_test(tc, test_plugin_memory_goes_through_the_host);
	tcase_add_test(tc, test_windkessel_rc_decay);
	tcase_add_test(tc, test_windkessel_bleeds_through_emitter);
	tcase_add_test(tc, test_windkessel_haemorrhage_lowers_pressure);
	tcase_add_test(tc, test_clotting_viscosity_follows_age);
	tcase_add_test(tc, test_clotting_exponential);
	tcase_add_test(tc, test_scene_plugin_section);
	tcase_add_test(tc, test_scene_plugin_search);
	suite_add_tcase(s, tc);
	return s;
}
