// Scene files: a world from a parsed scene, through the public API only, in a fixed order: the world,
// its phases, blocks, meshes (read or generated, fixed nodes, wounds), sources, then plugins. Every
// error names the scene file, the line of the section and the library's message.
#include <string.h>

#include "base/alloc.h"
#include "base/message.h"
#include "io/scene_internal.h"

// Reads or generates the mesh of a [mesh NAME] section, adds it to the world and fixes its nodes.
static hsph_result add_scene_mesh(const hsph_scene *scene, const scene_mesh *sm, const hsph_scene_limits *limits,
                                  hsph_world *world, char *error, size_t error_size)
{
	char msg[ERROR_SIZE] = "";
	hsph_mesh_data data;
	hsph_result r;
	if (sm->file)
		r = hsph_mesh_read_tetgen(sm->file, &data, msg, sizeof msg);
	else if (sm->generator == GENERATOR_BOX)
		r = hsph_mesh_generate_box(&sm->box, &data, msg, sizeof msg);
	else
		r = hsph_mesh_generate_tube(&sm->tube, &data, msg, sizeof msg);
	if (r != HSPH_OK) {
		hsph__message(error, error_size, "%s:%d: [mesh %s]: %s", scene->file, sm->file ? sm->file_line : sm->line,
		             sm->name, msg);
		return r;
	}
	if ((limits->max_mesh_nodes && data.node_count > limits->max_mesh_nodes) ||
	    (limits->max_mesh_tets && data.tet_count > limits->max_mesh_tets)) {
		hsph__message(error, error_size,
		             "%s:%d: [mesh %s]: %zu nodes and %zu tetrahedra exceed the host's limits of %u nodes and %u "
		             "tetrahedra per mesh (0 = none)",
		             scene->file, sm->file ? sm->file_line : sm->line, sm->name, data.node_count, data.tet_count,
		             limits->max_mesh_nodes, limits->max_mesh_tets);
		hsph_mesh_data_free(&data);
		return HSPH_ERROR_LIMIT;
	}
	hsph_mesh_def def = sm->def;
	def.name = sm->name;
	def.node_count = data.node_count;
	def.nodes = data.nodes;
	def.tet_count = data.tet_count;
	def.tets = data.tets;
	hsph_mesh_id id;
	r = hsph_world_add_mesh(world, &def, &id);
	hsph_mesh_data_free(&data);
	if (r != HSPH_OK) {
		hsph__message(error, error_size, "%s:%d: [mesh %s]: %s", scene->file, sm->line, sm->name,
		             hsph_world_last_error(world));
		return r;
	}
	r = hsph_mesh_set_coupling(world, id, &sm->coupling);
	if (r != HSPH_OK) {
		hsph__message(error, error_size, "%s:%d: [mesh %s]: %s", scene->file, sm->line, sm->name, hsph_world_last_error(world));
		return r;
	}
	for (size_t k = 0; k < sm->fixed_count; ++k) {
		const scene_fixed_box *b = &sm->fixed[k];
		const char *key = b->wound ? "wound" : "fixed";
		size_t count = 0;
		r = b->wound ? hsph_mesh_open_wound(world, id, b->min, b->max, &count)
		             : hsph_mesh_fix_nodes_in_box(world, id, b->min, b->max, 1, &count);
		if (r != HSPH_OK) {
			hsph__message(error, error_size, "%s:%d: [mesh %s] %s: %s", scene->file, b->line, sm->name, key,
			             hsph_world_last_error(world));
			return r;
		}
		// A box that catches nothing is a mistake in the coordinates, not a wish.
		if (count == 0) {
			hsph__message(error, error_size, "%s:%d: [mesh %s] %s = %g %g %g %g %g %g: the box holds no %s", scene->file,
			             b->line, sm->name, key, (double)b->min[0], (double)b->min[1], (double)b->min[2],
			             (double)b->max[0], (double)b->max[1], (double)b->max[2],
			             b->wound ? "point of the mesh's surface that couples to the fluid"
			                      : "node of the mesh that is not fixed already");
			return HSPH_ERROR_INVALID_ARGUMENT;
		}
	}
	return HSPH_OK;
}

size_t hsph_scene_mesh_count(const hsph_scene *scene)
{
	return scene ? scene->mesh_count : 0;
}

// The phases of the [phase NAME] sections, before any block can name them (file order: phase 1, 2, ...).
static hsph_result add_scene_phases(const hsph_scene *scene, hsph_world *world, char *error, size_t error_size)
{
	for (size_t i = 0; i < scene->phase_count; ++i) {
		const scene_phase *ph = &scene->phases[i];
		hsph_phase_def def = ph->def;
		def.name = ph->name;
		hsph_result r = hsph_world_add_phase(world, &def, NULL);
		if (r != HSPH_OK) {
			hsph__message(error, error_size, "%s:%d: [phase %s]: %s", scene->file, ph->line, ph->name,
			             hsph_world_last_error(world));
			return r;
		}
	}
	return HSPH_OK;
}

// Emitters, outlets and suction tools (sources.h), after the fluid and the meshes, each in file order.
// The emitters' ids go to `emitter_ids` (scene->emitter_count of them), for the plugins to name.
static hsph_result add_scene_sources(const hsph_scene *scene, hsph_world *world, hsph_emitter_id *emitter_ids,
                                     char *error, size_t error_size)
{
	hsph_result r = HSPH_OK;
	const char *kind = NULL, *name = NULL;
	int line = 0;
	for (size_t i = 0; i < scene->emitter_count && r == HSPH_OK; ++i) {
		hsph_emitter_def def = scene->emitters[i].def;
		def.name = scene->emitters[i].name;
		r = hsph_world_add_emitter(world, &def, &emitter_ids[i]);
		kind = "emitter", name = def.name, line = scene->emitters[i].line;
	}
	for (size_t i = 0; i < scene->outlet_count && r == HSPH_OK; ++i) {
		hsph_outlet_def def = scene->outlets[i].def;
		def.name = scene->outlets[i].name;
		r = hsph_world_add_outlet(world, &def, NULL);
		kind = "outlet", name = def.name, line = scene->outlets[i].line;
	}
	for (size_t i = 0; i < scene->suction_count && r == HSPH_OK; ++i) {
		hsph_suction_def def = scene->suctions[i].def;
		def.name = scene->suctions[i].name;
		r = hsph_world_add_suction(world, &def, NULL);
		kind = "suction", name = def.name, line = scene->suctions[i].line;
	}
	if (r != HSPH_OK)
		hsph__message(error, error_size, "%s:%d: [%s %s]: %s", scene->file, line, kind, name, hsph_world_last_error(world));
	return r;
}

// Marks limits that went through hsph_scene_limits_init() (the scene module keeps to the public API, so
// it has its own cookie rather than the core's).
#define SCENE_LIMITS_COOKIE 0x6c696d74u // "limt"

void hsph_scene_limits_init(hsph_scene_limits *limits, size_t struct_size)
{
	if (limits == NULL || struct_size < offsetof(hsph_scene_limits, max_particles))
		return;
	hsph_scene_limits d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = SCENE_LIMITS_COOKIE;
	d.allow_plugins = 1;
	memcpy(limits, &d, d.struct_size);
}

// A cap of 0 is no cap; a value of 0 is unlimited, so the cap wins.
static uint32_t capped(uint32_t value, uint32_t cap)
{
	return cap == 0 ? value : value == 0 || value > cap ? cap : value;
}

hsph_result hsph_scene_create_world(const hsph_scene *scene, hsph_world **out_world, char *error, size_t error_size)
{
	return hsph_scene_create_world_limited(scene, NULL, out_world, error, error_size);
}

hsph_result hsph_scene_create_world_limited(const hsph_scene *scene, const hsph_scene_limits *limits_in,
                                            hsph_world **out_world, char *error, size_t error_size)
{
	hsph__scene_copy_error(error, error_size, "");
	if (out_world == NULL) {
		hsph__scene_copy_error(error, error_size, "hsph_scene_create_world: out_world is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	*out_world = NULL;
	if (scene == NULL) {
		hsph__scene_copy_error(error, error_size, "hsph_scene_create_world: scene is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	hsph_scene_limits limits;
	hsph_scene_limits_init(&limits, sizeof limits);
	if (limits_in != NULL) {
		if (limits_in->internal_cookie != SCENE_LIMITS_COOKIE ||
		    limits_in->struct_size < offsetof(hsph_scene_limits, max_particles)) {
			hsph__scene_copy_error(error, error_size,
			           "hsph_scene_create_world_limited: limits were not initialised with hsph_scene_limits_init()");
			return HSPH_ERROR_INVALID_ARGUMENT;
		}
		memcpy(&limits, limits_in, limits_in->struct_size < sizeof limits ? limits_in->struct_size : sizeof limits);
	}
	hsph_world_def def = scene->def;
	def.max_particles = capped(def.max_particles, limits.max_particles);
	def.max_memory_mib = capped(def.max_memory_mib, limits.max_memory_mib);
	char msg[ERROR_SIZE] = "";
	hsph_world *world = NULL;
	hsph_result r = hsph_world_create(&def, &world, msg, sizeof msg);
	if (r != HSPH_OK) {
		hsph__message(error, error_size, "%s: %s", scene->file, msg);
		return r;
	}
	// A scene with nothing that makes fluid or tissue would run an empty world to its end time without a
	// word: almost always a scene whose sections were misspelt or left out. Outlets and suction tools
	// only remove; a plugin may add fluid of its own, so a scene with one is let through. Checked after
	// the world definition, so that a bad domain or fluid is reported first.
	if (scene->block_count == 0 && scene->mesh_count == 0 && scene->emitter_count == 0 && scene->plugin_count == 0) {
		hsph__message(error, error_size,
		             "%s: the scene creates nothing: it has no [block NAME], [mesh NAME], [emitter NAME] or "
		             "[plugin NAME] section, so its world would hold no fluid and no tissue",
		             scene->file);
		hsph_world_destroy(world);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	r = add_scene_phases(scene, world, error, error_size);
	if (r != HSPH_OK) {
		hsph_world_destroy(world);
		return r;
	}
	for (size_t i = 0; i < scene->block_count; ++i) {
		const scene_block *b = &scene->blocks[i];
		r = hsph_world_add_block(world, &b->def, NULL);
		if (r != HSPH_OK) {
			hsph__message(error, error_size, "%s:%d: [block %s]: %s", scene->file, b->line, b->name,
			             hsph_world_last_error(world));
			hsph_world_destroy(world);
			return r;
		}
	}
	for (size_t i = 0; i < scene->mesh_count; ++i) {
		r = add_scene_mesh(scene, &scene->meshes[i], &limits, world, error, error_size);
		if (r != HSPH_OK) {
			hsph_world_destroy(world);
			return r;
		}
	}
	hsph_emitter_id *emitter_ids = hsph__mem_calloc(scene->emitter_count ? scene->emitter_count : 1, sizeof *emitter_ids);
	if (emitter_ids == NULL) {
		hsph__message(error, error_size, "%s: out of memory", scene->file);
		hsph_world_destroy(world);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	r = add_scene_sources(scene, world, emitter_ids, error, error_size);
	if (r != HSPH_OK) {
		hsph__mem_free(emitter_ids);
		hsph_world_destroy(world);
		return r;
	}
	if (scene->plugin_count > 0 && !limits.allow_plugins) {
		hsph__message(error, error_size, "%s:%d: [plugin %s]: the host does not allow this scene to load plugins",
		             scene->file, scene->plugins[0].line, scene->plugins[0].name);
		hsph__mem_free(emitter_ids);
		hsph_world_destroy(world);
		return HSPH_ERROR_LIMIT;
	}
	r = hsph__scene_add_scene_plugins(scene, world, emitter_ids, error, error_size);
	hsph__mem_free(emitter_ids);
	if (r != HSPH_OK) {
		hsph_world_destroy(world);
		return r;
	}
	*out_world = world;
	return HSPH_OK;
}
