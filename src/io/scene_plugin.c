// Scene files: [plugin NAME] sections (docs/scene-format.md). `path` is the parser's; every other key
// is kept as text with its line for the plugin, which validates it when the world loads it.
#include <stdint.h>
#include <string.h>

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

// `path = FILE`: relative to the scene file's directory, like a mesh file. The loader takes explicit
// paths only (no search), so a result without a '/' (a scene in the current directory) gets "./".
int hsph__scene_apply_plugin_path(parser *p, const key_spec *k, const char *value)
{
	(void)k;
	if (*value == '\0')
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "missing value (expected the plugin's shared object, e.g. windkessel.so)");
	const char *slash = strrchr(p->file, '/');
	size_t dir = value[0] == '/' || slash == NULL ? 0 : (size_t)(slash - p->file) + 1;
	size_t n = strlen(value);
	int dot = dir == 0 && value[0] != '/';
	char *path = dir + n < SIZE_MAX - 3 ? hsph__mem_alloc(dir + n + 3) : NULL;
	if (path == NULL)
		return hsph__scene_fail_memory(p);
	memcpy(path, dot ? "./" : p->file, dot ? 2 : dir);
	memcpy(path + (dot ? 2 : dir), value, n + 1);
	scene_plugin *g = &p->scene->plugins[p->scene->plugin_count - 1];
	hsph__mem_free(g->path);
	g->path = path;
	g->path_line = p->line;
	return 1;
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
		                 "[%s]: missing `path = FILE` (the plugin's shared object, relative to the scene's directory)",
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
		r = hsph_world_load_plugin(world, g->path, &config, NULL);
		if (r != HSPH_OK)
			hsph__message(error, error_size, "%s:%d: [plugin %s] path = %s: %s", scene->file, g->path_line, g->name,
			             g->path, hsph_world_last_error(world));
	}
	hsph__mem_free(emitters);
	return r;
}
