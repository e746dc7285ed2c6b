/// @file scene.h
/// @brief Scene files (INI): parse a scene, then build a world from it through the public API.
///
/// The format is documented in docs/scene-format.md. Every error names the file, the line and the
/// key, e.g. `scenes/dam.ini:12: [fluid] stiffness = -5: ...`.
#ifndef HEMOSPH_SCENE_H
#define HEMOSPH_SCENE_H

#include "base.h"
#include "types.h"

HSPH_C_BEGIN

/// A parsed scene: a world definition, fluid blocks and run settings. Immutable once parsed.
typedef struct hsph_scene hsph_scene;

/// How the scene asks to be run (the `[simulation]` section).
typedef struct hsph_run_settings {
	double end_time;          ///< s; simulated time to run to; default 1
	double dt;                ///< s; fixed step, or 0 for adaptive steps (`dt = auto`, the default)
} hsph_run_settings;

/// Parse a scene file. On failure `*out_scene` is NULL and `error` (if not NULL) receives a message
/// naming file, line and key. Result: HSPH_ERROR_IO (cannot read), HSPH_ERROR_PARSE (syntax, unknown
/// section or key, malformed number) or HSPH_ERROR_INVALID_ARGUMENT (value out of range).
HSPH_API hsph_result hsph_scene_load(const char *path, hsph_scene **out_scene, char *error, size_t error_size);

/// Parse a scene from memory; `name` is used as the file name in messages.
HSPH_API hsph_result hsph_scene_parse(const char *text, size_t length, const char *name, hsph_scene **out_scene,
                                      char *error, size_t error_size);

/// Free a scene. NULL is a no-op.
HSPH_API void hsph_scene_destroy(hsph_scene *scene);

/// The world definition the scene describes (owned by the scene).
HSPH_API const hsph_world_def *hsph_scene_world_def(const hsph_scene *scene);

/// Run settings of the scene.
/// @param settings_size sizeof(hsph_run_settings) as the caller compiled it.
HSPH_API hsph_result hsph_scene_get_run_settings(const hsph_scene *scene, hsph_run_settings *settings,
                                                 size_t settings_size);

/// Create a world from the scene's definition and add, each kind in file order, its `[phase NAME]`
/// liquids, `[block NAME]`s, `[mesh NAME]`es, and the `[emitter NAME]`, `[outlet NAME]` and
/// `[suction NAME]` objects of sources.h, and last loads its `[plugin NAME]`s (plugin.h: native code
/// that runs with the host's privileges). A scene with no block, mesh, emitter or plugin (nothing that
/// makes fluid or tissue) is refused with HSPH_ERROR_INVALID_ARGUMENT and a message naming the file.
/// A plugin's `path` with a '/' is a file relative to the scene
/// file's directory; without, a name looked for as NAME.so in the scene file's directory, then the
/// install's plugin directory (compiled in), then each directory of $HEMOSPH_PLUGIN_PATH
/// (docs/embedding.md, "Where scenes find plugins"). Errors found only now (e.g. a block outside the
/// domain, a plugin that cannot be found, loaded or refuses its keys) name the file and the line of the
/// section or key; a plugin not found also names every place searched.
HSPH_API hsph_result hsph_scene_create_world(const hsph_scene *scene, hsph_world **out_world, char *error,
                                             size_t error_size);

/// Caps a host puts on what a scene may build, for scenes from sources it does not control (a trainee's
/// file, a download): 0 = no cap. A scene's own `max_particles` / `max_memory_mib` are lowered to the
/// caps; a mesh with more nodes or tetrahedra than allowed is refused before it is added. Plugins are
/// loaded only when `allow_plugins` is nonzero (a plugin is native code: docs/robustness.md).
/// Initialise with hsph_scene_limits_init(&limits, sizeof limits).
typedef struct hsph_scene_limits {
	uint32_t struct_size;     ///< sizeof(hsph_scene_limits) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_scene_limits_init()
	uint32_t max_particles;   ///< default 0 (no cap)
	uint32_t max_memory_mib;  ///< cap on the world's hsph_world_def.max_memory_mib; default 0 (no cap)
	uint32_t max_mesh_nodes;  ///< per mesh; default 0 (no cap)
	uint32_t max_mesh_tets;   ///< per mesh; default 0 (no cap)
	int32_t allow_plugins;    ///< default 1
} hsph_scene_limits;

HSPH_API void hsph_scene_limits_init(hsph_scene_limits *limits, size_t struct_size);

/// hsph_scene_create_world() under `limits` (NULL: none). A cap that stops the scene gives
/// HSPH_ERROR_LIMIT with the file, line and the number that was too large.
HSPH_API hsph_result hsph_scene_create_world_limited(const hsph_scene *scene, const hsph_scene_limits *limits,
                                                     hsph_world **out_world, char *error, size_t error_size);

/// Renderer settings of the `[render]` section (defaults where it is absent; `surface` defaults to
/// off). A camera given by `eye` without `target` looks at the centre of the domain.
/// @param settings_size sizeof(hsph_render_settings) as the caller compiled it.
HSPH_API hsph_result hsph_scene_get_render_settings(const hsph_scene *scene, hsph_render_settings *settings,
                                                    size_t settings_size);

/// Number of `[mesh NAME]` sections (tissue meshes, mesh.h); hsph_scene_create_world() adds them in file
/// order, after the blocks.
HSPH_API size_t hsph_scene_mesh_count(const hsph_scene *scene);

/// Number of `[block NAME]` sections.
HSPH_API size_t hsph_scene_block_count(const hsph_scene *scene);

/// The block definition and name of block `index` (in file order). Either output may be NULL.
HSPH_API hsph_result hsph_scene_get_block(const hsph_scene *scene, size_t index, hsph_block_def *def,
                                          size_t def_size, const char **name);

HSPH_C_END

#endif
