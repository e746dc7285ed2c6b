// Plugin set-up (src/plugin.c): what the library itself validates of a plugin, without dlopen() of
// fuzzed bytes (that would fuzz the dynamic loader, not us). Through hsph_world_add_plugin(), the
// same path as a loaded plugin after dlsym (set_up()):
// - the descriptor checks: struct_size, abi_version, name, create; the descriptor is allocated with
//   exactly the size it claims (at least its first two fields), so ASan sees a read past it;
// - the instance name of the config, duplicate names, a config of every struct_size;
// - the config helpers of the table (config_get, config_get_double, config_check_keys,
//   config_find_emitter, config_message) on settings and emitters made from the input, called by a
//   synthetic plugin and by the real plugins/windkessel.c and plugins/clotting.c, compiled into the
//   harness with their entry renamed (fuzz.mk);
// - the undo of a failed create (callbacks, acceleration field, destroy), and one step afterwards.
//
// Input: byte 0 picks the plugin (0: synthetic, 1: windkessel, 2: clotting); byte 1 flags (below);
// bytes 2-5 and 6-9 the descriptor's struct_size and abi_version (little-endian); byte 10 the
// config: 0 none at all, else struct_size = byte % 65 (64 = whole) and a source file when bit 7 is
// set; the rest is text, one item a line: the descriptor's name, the instance name (empty: NULL), then settings `key=value` (no '=': the value is NULL, a
// lone '!': the key is NULL) and emitters `@NAME` (ids 0, 1, ...).
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_common.h"
#include "hemosph/hemosph.h"
#include "hemosph/plugin.h"
#include "hemosph/sources.h"

const hsph_plugin_descriptor *hsph_fuzz_windkessel_entry(const hsph_plugin_api *api);
const hsph_plugin_descriptor *hsph_fuzz_clotting_entry(const hsph_plugin_api *api);

enum {
	FLAG_ENTRY_NULL = 1 << 0,   // the entry returns no descriptor
	FLAG_NO_CREATE = 1 << 1,    // descriptor.create = NULL
	FLAG_CREATE_FAILS = 1 << 2, // create registers things, then fails
	FLAG_REGISTER = 1 << 3,     // create adds a step callback and the acceleration field
	FLAG_USER = 1 << 4,         // create allocates its user data (freed by destroy)
	FLAG_TWICE = 1 << 5,        // add the plugin a second time (a duplicate name unless it failed)
	FLAG_STEP = 1 << 6,         // step the world once after a successful set-up
	FLAG_NAME_NULL = 1 << 7,    // descriptor.name = NULL
};

#define MAX_SETTINGS 64
#define MAX_EMITTERS 8

static hsph_plugin_descriptor *current;
static unsigned flags;
static hsph_plugin_setting settings[MAX_SETTINGS];
static size_t setting_count;

static const hsph_plugin_descriptor *fuzz_entry(const hsph_plugin_api *api)
{
	(void)api;
	return flags & FLAG_ENTRY_NULL ? NULL : current;
}

static void fuzz_step(hsph_world *world, hsph_step_phase phase, double time, double dt, void *user)
{
	(void)world, (void)phase, (void)time, (void)dt, (void)user;
}

static void fuzz_field(const hsph_field_batch *batch, void *user)
{
	(void)batch, (void)user;
}

static void fuzz_destroy(void *user)
{
	free(user);
}

static hsph_result fuzz_get_value(void *user, const char *name, double *out)
{
	(void)user;
	if (strcmp(name, "x") != 0)
		return HSPH_ERROR_NOT_FOUND;
	*out = 1.0;
	return HSPH_OK;
}

// A plugin that calls every config helper on every setting, as a careful plugin would.
static hsph_result fuzz_create(const hsph_plugin_api *api, hsph_world *world, const hsph_plugin_config *config,
                               void **out_user, char *error, size_t error_size)
{
	static const char *const known[] = { "rate", "scale", "emitter", "mode", "" };
	char msg[512];
	hsph_result r = api->config_check_keys(config, known, sizeof known / sizeof known[0], msg, sizeof msg);
	for (size_t i = 0; i < setting_count; ++i) {
		double v;
		api->config_get_double(config, settings[i].key, 0.5, i % 2 ? -1e300 : 0.0, i % 3 ? 1e300 : 1.0,
		                       i % 2 ? "m" : NULL, &v, msg, sizeof msg);
		(void)api->config_get(config, settings[i].key);
		api->config_message(config, settings[i].key, "fuzz", msg, i % 7 + 1);
	}
	hsph_emitter_id id;
	api->config_find_emitter(config, "emitter", &id, msg, sizeof msg);
	api->config_message(config, NULL, "the whole section", msg, sizeof msg);
	api->config_message(config, "absent", "an absent key", msg, sizeof msg);
	api->config_message(config, "rate", "no room", NULL, 0);
	if (flags & FLAG_REGISTER) {
		api->world_add_step_callback(world, HSPH_STEP_POST, fuzz_step, NULL, NULL);
		api->world_set_acceleration_field(world, fuzz_field, NULL);
	}
	if (flags & FLAG_USER)
		*out_user = malloc(16);
	if (flags & FLAG_CREATE_FAILS) {
		if (r == HSPH_OK)
			snprintf(error, error_size, "fuzz plugin refuses");
		return r == HSPH_OK ? HSPH_ERROR_INVALID_ARGUMENT : r;
	}
	return HSPH_OK;
}

static uint32_t get_le32(const uint8_t *p)
{
	return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static int one_pass(const uint8_t *data, size_t size)
{
	if (size < 11)
		return 0;
	unsigned which = data[0] % 3;
	flags = data[1];
	uint32_t claimed = get_le32(data + 2);

	// The text, cut into NUL-terminated lines in place.
	char *text = malloc(size - 11 + 1);
	if (text == NULL)
		return 0;
	memcpy(text, data + 11, size - 11);
	text[size - 11] = '\0';
	char *line[2 + MAX_SETTINGS + MAX_EMITTERS];
	size_t lines = 0;
	for (char *s = text; lines < sizeof line / sizeof line[0];) {
		line[lines++] = s;
		char *nl = strchr(s, '\n');
		if (nl == NULL)
			break;
		*nl = '\0';
		s = nl + 1;
	}
	hsph_plugin_object emitters[MAX_EMITTERS];
	size_t emitter_count = 0;
	setting_count = 0;
	for (size_t i = 2; i < lines; ++i) {
		if (line[i][0] == '@' && emitter_count < MAX_EMITTERS) {
			emitters[emitter_count].name = line[i][1] ? line[i] + 1 : NULL;
			emitters[emitter_count].id.index = (uint32_t)emitter_count + 1; // the generation: below
			++emitter_count;
		} else if (setting_count < MAX_SETTINGS) {
			hsph_plugin_setting *s = &settings[setting_count++];
			char *eq = strchr(line[i], '=');
			if (eq)
				*eq = '\0';
			s->key = strcmp(line[i], "!") == 0 ? NULL : line[i];
			s->value = eq ? eq + 1 : NULL;
			s->line = (int)i + 1;
		}
	}

	// The descriptor, as large as it claims (between its first two fields and the whole struct).
	size_t dsize = claimed < 2 * sizeof(uint32_t) ? 2 * sizeof(uint32_t) : claimed;
	if (dsize > sizeof(hsph_plugin_descriptor))
		dsize = sizeof(hsph_plugin_descriptor);
	hsph_plugin_descriptor full;
	memset(&full, 0, sizeof full);
	full.struct_size = claimed;
	full.abi_version = get_le32(data + 6);
	full.name = flags & FLAG_NAME_NULL ? NULL : line[0];
	full.version = lines > 1 ? "fuzz" : NULL;
	full.create = flags & FLAG_NO_CREATE ? NULL : fuzz_create;
	full.destroy = fuzz_destroy;
	full.get_value = fuzz_get_value;
	current = malloc(dsize);
	if (current == NULL) {
		free(text);
		return 0;
	}
	memcpy(current, &full, dsize);

	hsph_plugin_config config;
	memset(&config, 0, sizeof config);
	config.struct_size = data[10] % (sizeof config + 1);
	config.name = lines > 1 && line[1][0] ? line[1] : NULL;
	config.source = data[10] & 0x80 ? "fuzz/plugin.ini" : NULL;
	config.line = (int)(data[10] & 0x0f);
	config.settings = settings;
	config.setting_count = setting_count;
	config.emitters = emitters;
	config.emitter_count = emitter_count;

	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.num_threads = 1;
	for (int a = 0; a < 3; ++a) // a small domain: the grid is made and freed for every input
		def.domain_max[a] = 0.02f;
	hsph_world *world = NULL;
	char error[512];
	if (hsph_world_create(&def, &world, error, sizeof error) != HSPH_OK) {
		if (!fuzz_injecting())
			fuzz_fail("hsph_world_create", error);
		free(current);
		free(text);
		return 0;
	}
	hsph_emitter_def e;
	hsph_emitter_def_init(&e, sizeof e);
	e.name = "fuzz";
	e.center[0] = e.center[1] = e.center[2] = 0.01f;
	e.radius = 0.003f;
	e.rate = 1e-6f;
	hsph_emitter_id first = { 0, 0 };
	if (hsph_world_add_emitter(world, &e, &first) != HSPH_OK && !fuzz_injecting())
		fuzz_fail("hsph_world_add_emitter", hsph_world_last_error(world));
	// The first named object is the world's emitter; the others are ids past its count (refused).
	for (size_t i = 0; i < emitter_count; ++i)
		emitters[i].id.generation = first.generation;

	hsph_plugin_entry_fn *entry = which == 0 ? fuzz_entry : which == 1 ? hsph_fuzz_windkessel_entry
	                                                                   : hsph_fuzz_clotting_entry;
	const hsph_plugin_config *c = data[10] == 0 ? NULL : &config;
	for (int attempt = 0; attempt < (flags & FLAG_TWICE ? 2 : 1); ++attempt) {
		uint32_t before = hsph_world_plugin_count(world);
		hsph_plugin_id id = { UINT32_MAX, 0 };
		hsph_result r = hsph_world_add_plugin(world, entry, c, &id);
		uint32_t after = hsph_world_plugin_count(world);
		if (r != HSPH_OK) {
			if (after != before)
				fuzz_fail("hsph_world_add_plugin", "failed but kept the plugin");
			fuzz_expect_message(hsph_world_last_error(world), NULL, "hsph_world_add_plugin");
			continue;
		}
		if (after != before + 1 || id.index != before + 1)
			fuzz_fail("hsph_world_add_plugin", "succeeded without a new plugin");
		const char *name = NULL, *version = NULL;
		uint32_t abi = 0;
		if (hsph_world_plugin_info(world, id.index - 1, &name, &version, &abi) != HSPH_OK || name == NULL || version == NULL)
			fuzz_fail("hsph_world_plugin_info", hsph_world_last_error(world));
		for (size_t i = 0; i < setting_count; ++i) {
			double v;
			if (settings[i].key)
				hsph_world_plugin_value(world, name, settings[i].key, &v);
		}
	}
	if ((flags & FLAG_STEP) && hsph_world_plugin_count(world) > 0) {
		hsph_result r = hsph_world_step(world, 1e-4);
		if (r != HSPH_OK)
			fuzz_expect_message(hsph_world_last_error(world), NULL, "hsph_world_step");
	}
	hsph_world_destroy(world);
	free(current);
	current = NULL;
	free(text);
	return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	return fuzz_run(data, size, one_pass);
}
