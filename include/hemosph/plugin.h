/// @file plugin.h
/// @brief The plugin ABI: shared objects loaded at run time that add behaviour to a world (a
/// Windkessel pressure model, clotting, ...), after SQLite's loadable extensions.
///
/// A plugin is a shared object that exports one function, `hsph_plugin_entry` (HSPH_PLUGIN_ENTRY_SYMBOL).
/// It never links against the library: everything it may call reaches it through the `const`
/// function table hsph_plugin_api, which the loader passes to the entry function. The entry returns a
/// descriptor (name, version, the ABI version the plugin was built for, create/destroy functions);
/// the loader checks the ABI version before any other plugin code runs, then calls `create` once per
/// world.
///
/// A minimal plugin (docs/embedding.md explains it line by line):
/// @code
/// #include <hemosph/plugin.h>
/// static const hsph_plugin_api *api;
/// static void on_step(hsph_world *w, hsph_step_phase phase, double time, double dt, void *user)
/// { (void)phase; (void)time; (void)dt; (void)user; api->log(HSPH_LOG_INFO, "stepped"); (void)w; }
/// static hsph_result create(const hsph_plugin_api *a, hsph_world *w, const hsph_plugin_config *config,
///                           void **out_user, char *error, size_t error_size)
/// {
///     (void)config; (void)error; (void)error_size;
///     *out_user = NULL;
///     return a->world_add_step_callback(w, HSPH_STEP_POST, on_step, NULL, NULL);
/// }
/// static void destroy(void *user) { (void)user; }
/// static const hsph_plugin_descriptor descriptor = {
///     sizeof(hsph_plugin_descriptor), HSPH_PLUGIN_ABI_VERSION, "hello", "1.0", create, destroy, NULL
/// };
/// HSPH_PLUGIN_EXPORT const hsph_plugin_descriptor *hsph_plugin_entry(const hsph_plugin_api *a)
/// {
///     if (!HSPH_PLUGIN_API_HAS(a, log))
///         return NULL;                      // a library older than this plugin needs
///     api = a;
///     return &descriptor;
/// }
/// @endcode
///
/// ABI rules (they keep old plugins loadable by new libraries and say clearly when they are not):
/// - The first two fields of hsph_plugin_api and of hsph_plugin_descriptor (`struct_size`,
///   `abi_version`) never move or change type, in any version.
/// - Both structs are append-only: new functions go at the end and raise HSPH_PLUGIN_ABI_MINOR. A
///   plugin that uses a function added after the minor version it requires checks for it with
///   HSPH_PLUGIN_API_HAS(api, field) (which reads `struct_size`) before calling it.
/// - Removing or changing anything raises HSPH_PLUGIN_ABI_MAJOR. The loader refuses a plugin whose
///   major version differs from the library's (HSPH_ERROR_UNSUPPORTED, the message names the file and
///   both versions), and a plugin whose descriptor is shorter than the version-1.0 descriptor.
/// - History: 1.0 the first table; 1.1 appended mem_alloc, mem_calloc, mem_free; 2.0 (library 0.2.0)
///   typed the emitter ids (hsph_emitter_id of id.h: world_add_emitter, emitter_set_rate,
///   emitter_get_stats, config_find_emitter, hsph_plugin_object.id), so 1.x plugins are refused.
/// - A plugin's create/destroy/get_value and every callback it registers run on the thread that
///   called the load or step function; the rules of host.h for callbacks apply to them.
///
/// @warning A plugin is native code: it runs in the host's process with the host's privileges and can
/// do anything the host can. Load only plugins you would link into the host yourself. The loader takes
/// explicit paths only (it never searches the current directory, LD_LIBRARY_PATH or the system paths),
/// so that a file planted in the working directory is not picked up by name. Only the scene loader
/// searches, for a scene's bare plugin names, along a short path of its own (scene.h).
#ifndef HEMOSPH_PLUGIN_H
#define HEMOSPH_PLUGIN_H

#include "base.h"
#include "coupling.h"
#include "host.h"
#include "mesh.h"
#include "sources.h"
#include "types.h"

HSPH_C_BEGIN

/// @defgroup plugin_abi Plugin ABI
/// @{

/// ABI version of the plugin interface: a plugin is accepted when its major equals the library's.
#define HSPH_PLUGIN_ABI_MAJOR 2
#define HSPH_PLUGIN_ABI_MINOR 0
/// (major << 16) | minor, as stored in `abi_version`.
#define HSPH_PLUGIN_ABI_VERSION ((uint32_t)((HSPH_PLUGIN_ABI_MAJOR << 16) | HSPH_PLUGIN_ABI_MINOR))
#define HSPH_PLUGIN_ABI_MAJOR_OF(version) ((uint32_t)(version) >> 16)
#define HSPH_PLUGIN_ABI_MINOR_OF(version) ((uint32_t)(version) & 0xffffu)

/// Name of the function every plugin exports (type hsph_plugin_entry_fn).
#define HSPH_PLUGIN_ENTRY_SYMBOL "hsph_plugin_entry"

/// Mark the entry function exported (plugins are built with -fvisibility=hidden like the library).
/// A plugin written in C++ also declares its entry `extern "C"`.
#if defined(_WIN32)
#define HSPH_PLUGIN_EXPORT __declspec(dllexport)
#elif defined(__GNUC__)
#define HSPH_PLUGIN_EXPORT __attribute__((visibility("default")))
#else
#define HSPH_PLUGIN_EXPORT
#endif

/// Nonzero when the table `api` (as the loaded library filled it) holds the function `field`.
#define HSPH_PLUGIN_API_HAS(api, field)                                                                      \
	((api) != NULL && (api)->struct_size >= offsetof(hsph_plugin_api, field) + sizeof((api)->field) &&      \
	 (api)->field != NULL)

/// One `key = value` setting of a plugin (a line of its `[plugin NAME]` scene section).
typedef struct hsph_plugin_setting {
	const char *key;
	const char *value;        ///< as written, blanks trimmed; the plugin parses it
	int line;                 ///< line in `source`, or 0 when not from a file
} hsph_plugin_setting;

/// A name the plugin may refer to, resolved by whoever loads it (the scene: its `[emitter NAME]`s).
typedef struct hsph_plugin_object {
	const char *name;
	hsph_emitter_id id;       ///< the emitter's id of hsph_world_add_emitter()
} hsph_plugin_object;

/// What a plugin is configured with. Everything is owned by the caller of the load function and is
/// valid only while `create` runs: a plugin copies what it keeps. Every field may be zero/NULL.
typedef struct hsph_plugin_config {
	uint32_t struct_size;     ///< sizeof(hsph_plugin_config) as the caller compiled it
	const char *name;         ///< instance name (the NAME of `[plugin NAME]`); NULL: the descriptor's name
	const char *source;       ///< file the settings come from, for messages (the scene file); NULL: none
	int line;                 ///< line of the `[plugin NAME]` header in `source`, or 0
	const hsph_plugin_setting *settings;
	size_t setting_count;
	const hsph_plugin_object *emitters; ///< emitters the plugin may name (scene: every [emitter NAME])
	size_t emitter_count;
} hsph_plugin_config;

/// The functions a plugin may call. Filled by the library; `const` for the plugin. Append-only.
/// Each member has the signature and the rules of the public function of the same name (after the
/// `hsph_` prefix); the `config_*` helpers are documented here.
typedef struct hsph_plugin_api {
	uint32_t struct_size;     ///< sizeof(hsph_plugin_api) of the library: how many members it filled
	uint32_t abi_version;     ///< HSPH_PLUGIN_ABI_VERSION of the library

	// --- ABI 2.0 (1.0 and 1.1's members, with the typed ids of id.h) --------------------------------
	const char *(*result_string)(hsph_result result);
	const char *(*world_last_error)(const hsph_world *world);
	/// Through the host's log sink (hsph_set_log); the message is prefixed with "plugin: ".
	void (*log)(hsph_log_level level, const char *message);

	double (*world_time)(const hsph_world *world);
	hsph_result (*world_get_info)(const hsph_world *world, hsph_world_info *info, size_t info_size);
	hsph_result (*world_get_particles)(const hsph_world *world, hsph_particle_view *view, size_t view_size);

	hsph_result (*world_add_attribute)(hsph_world *world, const char *name, float initial, uint32_t *out_index);
	hsph_result (*world_find_attribute)(const hsph_world *world, const char *name, uint32_t *out_index);
	hsph_result (*world_attribute_values)(hsph_world *world, uint32_t index, float **values, size_t *count);
	hsph_result (*world_viscosity_values)(hsph_world *world, float **values, size_t *count);

	/// Callbacks added while `create` runs are removed by the loader if `create` fails.
	hsph_result (*world_add_step_callback)(hsph_world *world, hsph_step_phase phase, hsph_step_fn *fn, void *user,
	                                       uint32_t *out_handle);
	hsph_result (*world_remove_step_callback)(hsph_world *world, uint32_t handle);
	/// The world has one acceleration field: a plugin that sets it replaces the host's.
	hsph_result (*world_set_acceleration_field)(hsph_world *world, hsph_field_fn *fn, void *user);

	hsph_result (*world_add_particles)(hsph_world *world, size_t count, const float *positions,
	                                   const float *velocities, uint32_t *out_ids);
	hsph_result (*world_remove_particles)(hsph_world *world, size_t count, const uint32_t *ids);

	void (*emitter_def_init)(hsph_emitter_def *def, size_t struct_size);
	hsph_result (*world_add_emitter)(hsph_world *world, const hsph_emitter_def *def, hsph_emitter_id *out_id);
	hsph_result (*emitter_set_rate)(hsph_world *world, hsph_emitter_id id, double rate);
	hsph_result (*emitter_get_stats)(const hsph_world *world, hsph_emitter_id id, hsph_emitter_stats *stats,
	                                 size_t stats_size);
	hsph_result (*world_get_volume_stats)(const hsph_world *world, uint32_t phase, hsph_volume_stats *stats,
	                                      size_t stats_size);
	hsph_result (*mesh_open_wound)(hsph_world *world, hsph_mesh_id mesh, const float min[3], const float max[3],
	                               size_t *out_count);

	/// The value of `key` in the plugin's settings, or NULL when absent.
	const char *(*config_get)(const hsph_plugin_config *config, const char *key);
	/// A number: `*out` = `fallback` when the key is absent. HSPH_ERROR_PARSE (not a number) or
	/// HSPH_ERROR_INVALID_ARGUMENT (outside [min, max]) with a message in `error` that names the
	/// file, line, section, key, value, unit and range, as every scene error does.
	hsph_result (*config_get_double)(const hsph_plugin_config *config, const char *key, double fallback, double min,
	                                 double max, const char *unit, double *out, char *error, size_t error_size);
	/// HSPH_ERROR_PARSE naming the first setting that is not one of `known` (and listing them).
	hsph_result (*config_check_keys)(const hsph_plugin_config *config, const char *const *known, size_t known_count,
	                                 char *error, size_t error_size);
	/// The id of the emitter the setting `key` names (through config->emitters: the NAME of its
	/// `[emitter NAME]`); HSPH_ERROR_NOT_FOUND with a message when absent or unknown. (Up to ABI 1.1 a
	/// plain number was taken as the id; a typed id carries the world's generation, which only
	/// config->emitters knows.)
	hsph_result (*config_find_emitter)(const hsph_plugin_config *config, const char *key, hsph_emitter_id *out_id,
	                                   char *error, size_t error_size);
	/// Writes "FILE:LINE: [plugin NAME] KEY = VALUE: message" (or as much of it as is known) to `error`.
	void (*config_message)(const hsph_plugin_config *config, const char *key, const char *message, char *error,
	                       size_t error_size);

	/// The library's allocator (the host's hook, hsph_set_allocator): a plugin's memory is the host's
	/// to account for like the library's own. mem_calloc returns NULL when count * size overflows.
	void *(*mem_alloc)(size_t size);
	void *(*mem_calloc)(size_t count, size_t size);
	void (*mem_free)(void *ptr);
} hsph_plugin_api;

/// Set up the plugin for `world` from `config`; `*out_user` is handed to destroy and get_value. On
/// failure return an error code and write a message to `error` (use config_message for settings):
/// the loader removes the step callbacks it added, calls destroy(*out_user) when *out_user is not
/// NULL, and unloads the plugin.
typedef hsph_result hsph_plugin_create_fn(const hsph_plugin_api *api, hsph_world *world,
                                          const hsph_plugin_config *config, void **out_user, char *error,
                                          size_t error_size);
/// Free what create made. Called once when the world is destroyed (before its particles and
/// callbacks are freed: the world may still be read), then the shared object is closed.
typedef void hsph_plugin_destroy_fn(void *user);
/// A named output of the plugin (e.g. the arterial pressure); HSPH_ERROR_NOT_FOUND for an unknown name.
typedef hsph_result hsph_plugin_value_fn(void *user, const char *name, double *out_value);

/// What the entry returns. Static storage in the plugin (it must outlive the plugin's use).
typedef struct hsph_plugin_descriptor {
	uint32_t struct_size;     ///< sizeof(hsph_plugin_descriptor) as the plugin compiled it
	uint32_t abi_version;     ///< HSPH_PLUGIN_ABI_VERSION the plugin was built against
	// --- ABI 1.0 (unchanged in 2.0) -------------------------------------------------------------
	const char *name;         ///< e.g. "windkessel"; letters, digits, '_' and '-'
	const char *version;      ///< the plugin's own version, e.g. "1.0.0"
	hsph_plugin_create_fn *create;   ///< required
	hsph_plugin_destroy_fn *destroy; ///< may be NULL
	hsph_plugin_value_fn *get_value; ///< may be NULL
} hsph_plugin_descriptor;

/// The exported entry: check the table (HSPH_PLUGIN_API_HAS), keep the pointer, return the descriptor,
/// or NULL to refuse this library. Must not touch any world.
typedef const hsph_plugin_descriptor *hsph_plugin_entry_fn(const hsph_plugin_api *api);

/// @}

/// @defgroup plugin_host Loading plugins (host side)
/// @{

/// Load the shared object at `path` and set it up for `world` with `config` (may be NULL: no settings).
/// Only an explicit path is accepted: one without a '/' is refused (write `./name.so` for the current
/// directory); nothing is searched for. The plugin stays loaded until the world is destroyed.
/// Errors, each with a message in hsph_world_last_error() that names the file:
/// HSPH_ERROR_INVALID_ARGUMENT (bare name, NULL path), HSPH_ERROR_IO (missing or unreadable file, not a
/// shared object), HSPH_ERROR_NOT_FOUND (no entry symbol), HSPH_ERROR_UNSUPPORTED (ABI major mismatch,
/// the plugin refused the library, or a malformed descriptor; the message names both versions), or the
/// error the plugin's create returned (with its message). Not callback-safe.
/// @param out_plugin id of the plugin in the world (may be NULL); its index - 1 is the plugin's position for
/// hsph_world_plugin_info().
HSPH_API hsph_result hsph_world_load_plugin(hsph_world *world, const char *path, const hsph_plugin_config *config,
                                            hsph_plugin_id *out_plugin);

/// A plugin compiled into the host: the same descriptor and checks as a loaded one, without a file.
HSPH_API hsph_result hsph_world_add_plugin(hsph_world *world, hsph_plugin_entry_fn *entry,
                                           const hsph_plugin_config *config, hsph_plugin_id *out_plugin);

/// Number of plugins set up on the world.
HSPH_API uint32_t hsph_world_plugin_count(const hsph_world *world);

/// Name (the instance name), version and ABI version of plugin `index`, a position in the world's list
/// (0 to hsph_world_plugin_count() - 1, in the order they were set up; hsph_plugin_id.index - 1), kept as
/// a plain index because it enumerates the list, as hsph_world_mesh_at() does. Outputs may be NULL;
/// strings are owned by the world.
HSPH_API hsph_result hsph_world_plugin_info(const hsph_world *world, uint32_t index, const char **name,
                                            const char **version, uint32_t *abi_version);

/// Read a named output of the plugin whose instance name is `plugin` (e.g. "pressure" of a windkessel).
HSPH_API hsph_result hsph_world_plugin_value(hsph_world *world, const char *plugin, const char *name,
                                             double *out_value);

/// The ABI version of the loaded library's plugin interface (HSPH_PLUGIN_ABI_VERSION it was built with).
HSPH_API uint32_t hsph_plugin_abi_version(void);

/// @}

HSPH_C_END

#endif
