// Scene files: [plugin NAME] sections (docs/scene-format.md). `path` is the parser's; every other key
// is kept as text with its line for the plugin, which validates it when the world loads it.
#define _POSIX_C_SOURCE 200809L // stat under -std=c99
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "base/alloc.h"
#include "base/message.h"
#include "io/scene_internal.h"

int hsph__scene_begin_plugin(parser *p, const char *name)
{
	hsph_scene *s = p->scene;
	scene_plugin *items = hsph__scene_grow_items(p, s->plugins, s->plugin_count, &s->plugin_capacity, sizeof *items);
	if (items == NULL)
		return 0;
	s->plugins = items;
	scene_plugin *g = &items[s->plugin_count];
	memset(g, 0, sizeof *g);
	if ((g->name = hsph__scene_copy_string_n(name, strlen(name))) == NULL)
		return hsph__scene_fail_memory(p);
	g->line = p->line;
	s->plugin_count++;
	return 1;
}

// The install's plugin directory, the search path's second place: the Makefile compiles in its
// PLUGINDIR (make install puts the shipped plugins there). Builds that do not say (the fuzzers') get
// the default prefix's.
#ifndef HSPH_PLUGINDIR
#define HSPH_PLUGINDIR "/usr/local/lib/hemosph/plugins"
#endif

// `path = FILE`: with a '/', a file relative to the scene file's directory, like a mesh file (the
// loader takes explicit paths only, so a result without a '/' gets "./"); no search. Without a '/',
// the name of a plugin, searched for when the world loads it (find_plugin): NAME or NAME.so.
int hsph__scene_apply_plugin_path(parser *p, const key_spec *k, const char *value)
{
	(void)k;
	if (*value == '\0')
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE,
		                            "missing value (expected the plugin's name, e.g. windkessel, or its shared object)");
	scene_plugin *g = &p->scene->plugins[p->scene->plugin_count - 1];
	size_t n = strlen(value);
	char *path;
	if (strchr(value, '/') == NULL) {
		int suffix = n < 3 || strcmp(value + n - 3, ".so") != 0;
		if ((path = n < SIZE_MAX - 4 ? hsph__mem_alloc(n + 4) : NULL) == NULL)
			return hsph__scene_fail_memory(p);
		memcpy(path, value, n);
		memcpy(path + n, suffix ? ".so" : "", suffix ? 4 : 1);
		g->search = 1;
	} else {
		const char *slash = strrchr(p->file, '/');
		size_t dir = value[0] == '/' || slash == NULL ? 0 : (size_t)(slash - p->file) + 1;
		int dot = dir == 0 && value[0] != '/';
		if ((path = dir + n < SIZE_MAX - 3 ? hsph__mem_alloc(dir + n + 3) : NULL) == NULL)
			return hsph__scene_fail_memory(p);
		memcpy(path, dot ? "./" : p->file, dot ? 2 : dir);
		memcpy(path + (dot ? 2 : dir), value, n + 1);
		g->search = 0;
	}
	hsph__mem_free(g->path);
	g->path = path;
	g->path_line = p->line;
	return 1;
}

// One candidate of the search: DIR/FILE (DIR of length n, not terminated), or NULL without memory.
static char *join_path(const char *dir, size_t n, const char *file)
{
	size_t f = strlen(file);
	char *path = n < SIZE_MAX / 2 && f < SIZE_MAX / 2 ? hsph__mem_alloc(n + f + 2) : NULL;
	if (path != NULL) {
		memcpy(path, dir, n);
		path[n] = '/';
		memcpy(path + n + 1, file, f + 1);
	}
	return path;
}

// Appends ", PATH" (or "PATH" first) to the list of places searched, cut with "..." when it is full.
static void note_tried(char *tried, size_t size, const char *path)
{
	size_t used = strlen(tried);
	if (used + 4 >= size)
		return;
	hsph__message(tried + used, size - used, "%s%s", used ? ", " : "", path);
	if (strlen(tried) + 1 >= size)
		memcpy(tried + size - 4, "...", 4);
}

// The search path of a scene's bare plugin name (docs/embedding.md, "Where scenes find plugins"):
// the scene file's directory, then the install's plugin directory (HSPH_PLUGINDIR), then each
// directory of $HEMOSPH_PLUGIN_PATH (colon separated; empty entries are skipped, never the current
// directory). The first regular file of that name wins, even if it then fails to load: a broken
// plugin is reported, not silently passed over. Only scenes search; hsph_world_load_plugin() does not.
// *found is the path to load (the caller frees it), NULL when there is none; a message then names
// every place searched.
static hsph_result find_plugin(const hsph_scene *scene, const scene_plugin *g, char **found, char *error,
                               size_t error_size)
{
	*found = NULL;
	const char *slash = strrchr(scene->file, '/');
	const char *env = getenv("HEMOSPH_PLUGIN_PATH");
	char tried[1024] = "";
	for (int place = 0; place < 3; ++place) {
		const char *d = place == 0 ? (slash ? scene->file : ".") : place == 1 ? HSPH_PLUGINDIR : env;
		if (d == NULL)
			continue;
		const char *end = place == 0 ? (slash ? slash : d + 1) : d + strlen(d);
		const char *colon;
		do {
			colon = place == 2 ? memchr(d, ':', (size_t)(end - d)) : NULL;
			size_t n = colon ? (size_t)(colon - d) : (size_t)(end - d);
			if (n > 0 || place == 0) { // a scene in / has the directory ""
				char *path = join_path(d, n, g->path);
				if (path == NULL) {
					hsph__message(error, error_size, "%s: out of memory", scene->file);
					return HSPH_ERROR_OUT_OF_MEMORY;
				}
				struct stat st;
				if (stat(path, &st) == 0 && S_ISREG(st.st_mode)) {
					*found = path;
					return HSPH_OK;
				}
				note_tried(tried, sizeof tried, path);
				hsph__mem_free(path);
			}
			d += n + 1;
		} while (colon != NULL);
	}
	hsph__message(error, error_size,
	              "%s:%d: [plugin %s] path = %s: not on the plugin search path; looked for %s (the scene's "
	              "directory, the install's plugin directory, then $HEMOSPH_PLUGIN_PATH%s)",
	              scene->file, g->path_line, g->name, g->path, tried, env && *env ? "" : ", which is not set");
	return HSPH_ERROR_IO;
}

// Any other key of a [plugin NAME] section: kept as a string for the plugin, which validates it.
int hsph__scene_apply_plugin_setting(parser *p, const char *name, const char *value)
{
	scene_plugin *g = &p->scene->plugins[p->scene->plugin_count - 1];
	for (size_t i = 0; i < g->setting_count; ++i)
		if (strcmp(g->settings[i].key, name) == 0)
			return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "duplicate key (first set on line %d)", g->settings[i].line);
	hsph_plugin_setting *items = hsph__scene_grow_items(p, g->settings, g->setting_count, &g->setting_capacity, sizeof *items);
	if (items == NULL)
		return 0;
	g->settings = items;
	char *key = hsph__scene_copy_string_n(name, strlen(name));
	char *copy = hsph__scene_copy_string_n(value, strlen(value));
	if (key == NULL || copy == NULL) {
		hsph__mem_free(key);
		hsph__mem_free(copy);
		return hsph__scene_fail_memory(p);
	}
	items[g->setting_count].key = key;
	items[g->setting_count].value = copy;
	items[g->setting_count].line = p->line;
	g->setting_count++;
	return 1;
}

int hsph__scene_finish_plugin(parser *p)
{
	if (p->scene->plugins[p->scene->plugin_count - 1].path == NULL)
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, p->section_line,
		                 "[%s]: missing `path = NAME` (the plugin's name, found on the plugin search path, or its "
		                 "shared object relative to the scene's directory)",
		                 p->section_label);
	return 1;
}

// The [plugin NAME]s, last (a plugin may refer to anything above: an emitter, an attribute), in file
// order. A plugin may name the scene's emitters: emitter_ids[i] is the id hsph_world_add_emitter() gave
// the scene's emitter i (scene_world.c).
hsph_result hsph__scene_add_scene_plugins(const hsph_scene *scene, hsph_world *world, const hsph_emitter_id *emitter_ids,
                                          char *error, size_t error_size)
{
	if (scene->plugin_count == 0)
		return HSPH_OK;
	hsph_plugin_object *emitters = hsph__mem_calloc(scene->emitter_count ? scene->emitter_count : 1, sizeof *emitters);
	if (emitters == NULL) {
		hsph__message(error, error_size, "%s: out of memory", scene->file);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	for (size_t i = 0; i < scene->emitter_count; ++i) {
		emitters[i].name = scene->emitters[i].name;
		emitters[i].id = emitter_ids[i];
	}
	hsph_result r = HSPH_OK;
	for (size_t i = 0; i < scene->plugin_count && r == HSPH_OK; ++i) {
		const scene_plugin *g = &scene->plugins[i];
		hsph_plugin_config config;
		memset(&config, 0, sizeof config);
		config.struct_size = sizeof config;
		config.name = g->name;
		config.source = scene->file;
		config.line = g->line;
		config.settings = g->settings;
		config.setting_count = g->setting_count;
		config.emitters = emitters;
		config.emitter_count = scene->emitter_count;
		char *found = NULL;
		if (g->search && (r = find_plugin(scene, g, &found, error, error_size)) != HSPH_OK)
			break;
		r = hsph_world_load_plugin(world, found ? found : g->path, &config, NULL);
		if (r != HSPH_OK)
			hsph__message(error, error_size, "%s:%d: [plugin %s] path = %s: %s", scene->file, g->path_line, g->name,
			             g->path, hsph_world_last_error(world));
		hsph__mem_free(found);
	}
	hsph__mem_free(emitters);
	return r;
}
