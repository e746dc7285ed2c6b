// Plugin loader (include/hemosph/plugin.h), after SQLite's loadable extensions: the plugin gets a
// const table of library functions and never links against the library, so one plugin binary works
// with every library of the same ABI major, static or shared, whatever symbols the host exports.
//
// The version check comes before any plugin code can touch the world: the entry only returns a
// static descriptor, and `create` (the first call that gets the world) runs after the descriptor's
// ABI version was accepted. What `create` registered is undone when it fails, because the shared
// object is closed right after and a callback left behind would point into unmapped code.
#define _POSIX_C_SOURCE 200809L // stat, dlopen under -std=c99

#include "world/plugin.h"

#include <dlfcn.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "base/alloc.h"
#include "world/host.h"

#define PLUGIN_NAME_SIZE 64
#define PLUGIN_ERROR_SIZE 1024
// Descriptor fields every plugin fills (the layout of ABI 1.0, kept by 2.0; later minors only extend it).
#define DESCRIPTOR_V1_SIZE (offsetof(hsph_plugin_descriptor, get_value) + sizeof(hsph_plugin_value_fn *))

typedef struct plugin_instance {
	void *handle;                         // dlopen handle; NULL for a compiled-in plugin
	char *path;                           // as given, for messages; NULL for a compiled-in plugin
	const hsph_plugin_descriptor *descriptor;
	void *user;                           // what create returned
	char name[PLUGIN_NAME_SIZE];          // instance name: config->name or the descriptor's
	// Undo list of `create`: step callbacks it added and whether it set the acceleration field.
	uint32_t *callbacks;
	size_t callback_count, callback_capacity;
	int set_field;
	int record_failed;                    // a handle could not be recorded (out of memory)
} plugin_instance;

struct plugin_set {
	plugin_instance *items;
	uint32_t count;
	size_t capacity;
	plugin_instance *creating;            // the plugin whose create is running, or NULL
};

// ---------------------------------------------------------------------------------------------------
// Wrappers of the table: what create registers is recorded, so that a failed create can be undone.

static hsph_result plugin_add_step_callback(hsph_world *w, hsph_step_phase phase, hsph_step_fn *fn, void *user,
                                            uint32_t *out_handle)
{
	uint32_t handle = 0;
	hsph_result r = hsph_world_add_step_callback(w, phase, fn, user, &handle);
	if (out_handle)
		*out_handle = handle;
	plugin_instance *p = r == HSPH_OK && w->plugins ? w->plugins->creating : NULL;
	if (p == NULL)
		return r;
	{
		uint32_t *c = hsph__array_grow(p->callbacks, &p->callback_capacity, p->callback_count + 1, sizeof *c, 4);
		if (c == NULL) {
			// Without the record the callback could not be undone: take it back now and say so.
			hsph_world_remove_step_callback(w, handle);
			p->record_failed = 1;
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "plugin %s: out of memory", p->name);
		}
		p->callbacks = c;
	}
	p->callbacks[p->callback_count++] = handle;
	return r;
}

static hsph_result plugin_set_acceleration_field(hsph_world *w, hsph_field_fn *fn, void *user)
{
	hsph_result r = hsph_world_set_acceleration_field(w, fn, user);
	if (r == HSPH_OK && w->plugins && w->plugins->creating)
		w->plugins->creating->set_field = fn != NULL;
	return r;
}

static void plugin_log(hsph_log_level level, const char *message)
{
	char line[PLUGIN_ERROR_SIZE];
	snprintf(line, sizeof line, "plugin: %s", message ? message : "");
	hsph__log(level, line);
}

// ---------------------------------------------------------------------------------------------------
// Configuration helpers of the table

static const hsph_plugin_setting *find_setting(const hsph_plugin_config *c, const char *key)
{
	if (c == NULL || key == NULL || c->struct_size < offsetof(hsph_plugin_config, settings) + sizeof c->settings +
	                                                 sizeof c->setting_count)
		return NULL;
	for (size_t i = 0; i < c->setting_count; ++i)
		if (c->settings[i].key && strcmp(c->settings[i].key, key) == 0)
			return &c->settings[i];
	return NULL;
}

static const char *config_get(const hsph_plugin_config *c, const char *key)
{
	const hsph_plugin_setting *s = find_setting(c, key);
	return s ? (s->value ? s->value : "") : NULL;
}

static const char *config_name(const hsph_plugin_config *c)
{
	return c && c->struct_size >= offsetof(hsph_plugin_config, name) + sizeof c->name && c->name ? c->name : "plugin";
}

static const char *config_source(const hsph_plugin_config *c)
{
	return c && c->struct_size >= offsetof(hsph_plugin_config, source) + sizeof c->source ? c->source : NULL;
}

static void config_message(const hsph_plugin_config *c, const char *key, const char *message, char *error,
                           size_t error_size)
{
	if (error == NULL || error_size == 0)
		return;
	const hsph_plugin_setting *s = find_setting(c, key);
	const char *source = config_source(c);
	int line = s ? s->line
	             : c && c->struct_size >= offsetof(hsph_plugin_config, line) + sizeof c->line ? c->line : 0;
	char where[PLUGIN_ERROR_SIZE / 2] = "";
	if (source && line > 0)
		snprintf(where, sizeof where, "%s:%d: ", source, line);
	else if (source)
		snprintf(where, sizeof where, "%s: ", source);
	if (s)
		snprintf(error, error_size, "%s[plugin %s] %s = %s: %s", where, config_name(c), key, s->value ? s->value : "",
		         message);
	else if (key)
		snprintf(error, error_size, "%s[plugin %s] %s: %s", where, config_name(c), key, message);
	else
		snprintf(error, error_size, "%s[plugin %s]: %s", where, config_name(c), message);
}

static hsph_result config_get_double(const hsph_plugin_config *c, const char *key, double fallback, double min,
                                     double max, const char *unit, double *out, char *error, size_t error_size)
{
	const char *v = config_get(c, key);
	if (v == NULL) {
		*out = fallback;
		return HSPH_OK;
	}
	char *end = NULL;
	errno = 0;
	double d = strtod(v, &end);
	if (end == v || *end != '\0' || errno == ERANGE || d != d) {
		config_message(c, key, "not a number", error, error_size);
		return HSPH_ERROR_PARSE;
	}
	if (d < min || d > max) {
		char what[256];
		snprintf(what, sizeof what, "outside the accepted range [%g, %g]%s%s", min, max, unit ? " " : "",
		         unit ? unit : "");
		config_message(c, key, what, error, error_size);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	*out = d;
	return HSPH_OK;
}

static hsph_result config_check_keys(const hsph_plugin_config *c, const char *const *known, size_t known_count,
                                     char *error, size_t error_size)
{
	if (c == NULL || c->struct_size < offsetof(hsph_plugin_config, settings) + sizeof c->settings +
	                                  sizeof c->setting_count)
		return HSPH_OK;
	for (size_t i = 0; i < c->setting_count; ++i) {
		const char *key = c->settings[i].key ? c->settings[i].key : "";
		size_t k = 0;
		while (k < known_count && strcmp(known[k], key) != 0)
			++k;
		if (k < known_count)
			continue;
		char list[512] = "";
		size_t n = 0;
		for (size_t j = 0; j < known_count && n < sizeof list; ++j) {
			int m = snprintf(list + n, sizeof list - n, "%s%s", j ? ", " : "", known[j]);
			if (m < 0)
				break;
			n += (size_t)m;
		}
		char what[640];
		snprintf(what, sizeof what, "unknown key (expected one of: %s)", list);
		config_message(c, key, what, error, error_size);
		return HSPH_ERROR_PARSE;
	}
	return HSPH_OK;
}

static hsph_result config_find_emitter(const hsph_plugin_config *c, const char *key, hsph_emitter_id *out_id,
                                       char *error, size_t error_size)
{
	const char *v = config_get(c, key);
	if (v == NULL) {
		config_message(c, key, "missing (the NAME of an [emitter NAME] section)", error, error_size);
		return HSPH_ERROR_NOT_FOUND;
	}
	if (c->struct_size >= offsetof(hsph_plugin_config, emitter_count) + sizeof c->emitter_count)
		for (size_t i = 0; i < c->emitter_count; ++i)
			if (c->emitters[i].name && strcmp(c->emitters[i].name, v) == 0) {
				*out_id = c->emitters[i].id;
				return HSPH_OK;
			}
	// A plain number is no longer taken as the id (plugin ABI 2): an id carries the world's generation,
	// which only the config's objects know.
	config_message(c, key, "no emitter of that name", error, error_size);
	return HSPH_ERROR_NOT_FOUND;
}

// ---------------------------------------------------------------------------------------------------
// The table. Order and types are the ABI: append only (plugin.h).

static const hsph_plugin_api plugin_api = {
	sizeof(hsph_plugin_api),
	HSPH_PLUGIN_ABI_VERSION,
	hsph_result_string,
	hsph_world_last_error,
	plugin_log,
	hsph_world_time,
	hsph_world_get_info,
	hsph_world_get_particles,
	hsph_world_add_attribute,
	hsph_world_find_attribute,
	hsph_world_attribute_values,
	hsph_world_viscosity_values,
	plugin_add_step_callback,
	hsph_world_remove_step_callback,
	plugin_set_acceleration_field,
	hsph_world_add_particles,
	hsph_world_remove_particles,
	hsph_emitter_def_init,
	hsph_world_add_emitter,
	hsph_emitter_set_rate,
	hsph_emitter_get_stats,
	hsph_world_get_volume_stats,
	hsph_mesh_open_wound,
	config_get,
	config_get_double,
	config_check_keys,
	config_find_emitter,
	config_message,
	hsph__mem_alloc,
	hsph__mem_calloc,
	hsph__mem_free,
};

uint32_t hsph_plugin_abi_version(void)
{
	return HSPH_PLUGIN_ABI_VERSION;
}

// ---------------------------------------------------------------------------------------------------
// Loading

static int valid_name(const char *s)
{
	size_t n = 0;
	for (; s[n]; ++n)
		if (!((s[n] >= 'a' && s[n] <= 'z') || (s[n] >= 'A' && s[n] <= 'Z') || (s[n] >= '0' && s[n] <= '9') ||
		      s[n] == '_' || s[n] == '-'))
			return 0;
	return n > 0 && n < PLUGIN_NAME_SIZE;
}

static void close_handle(void *handle)
{
	if (handle)
		dlclose(handle);
}

// Undo what a failed create registered (callbacks point into the object that is about to be closed).
static void undo_registrations(hsph_world *w, plugin_instance *p)
{
	for (size_t k = p->callback_count; k-- > 0;)
		hsph_world_remove_step_callback(w, p->callbacks[k]);
	if (p->set_field)
		hsph_world_set_acceleration_field(w, NULL, NULL);
	hsph__mem_free(p->callbacks);
	p->callbacks = NULL;
	p->callback_count = p->callback_capacity = 0;
}

// Everything after the shared object is open: descriptor checks, create, registration. `label` names
// the plugin in messages (its path, or "compiled-in plugin"); `handle` is closed on failure.
static hsph_result set_up(hsph_world *w, hsph_plugin_entry_fn *entry, const char *path, void *handle,
                          const hsph_plugin_config *config, hsph_plugin_id *out_plugin)
{
	const char *label = path ? path : "compiled-in plugin";
	const uint32_t lib = HSPH_PLUGIN_ABI_VERSION;
	const hsph_plugin_descriptor *d = entry(&plugin_api);
	if (d == NULL) {
		close_handle(handle);
		return hsph__world_fail(w, HSPH_ERROR_UNSUPPORTED,
		                       "plugin %s: %s returned no descriptor: the plugin refused this library (plugin ABI %u.%u, "
		                       "table of %zu bytes)",
		                       label, HSPH_PLUGIN_ENTRY_SYMBOL, (unsigned)HSPH_PLUGIN_ABI_MAJOR_OF(lib),
		                       (unsigned)HSPH_PLUGIN_ABI_MINOR_OF(lib), sizeof plugin_api);
	}
	// Only struct_size and abi_version are read until the major version is known to match.
	uint32_t built = d->abi_version;
	if (HSPH_PLUGIN_ABI_MAJOR_OF(built) != HSPH_PLUGIN_ABI_MAJOR_OF(lib)) {
		close_handle(handle);
		return hsph__world_fail(w, HSPH_ERROR_UNSUPPORTED,
		                       "plugin %s was built for plugin ABI %u.%u, this library has plugin ABI %u.%u: the major "
		                       "versions differ, rebuild the plugin against this library's hemosph/plugin.h",
		                       label, (unsigned)HSPH_PLUGIN_ABI_MAJOR_OF(built), (unsigned)HSPH_PLUGIN_ABI_MINOR_OF(built),
		                       (unsigned)HSPH_PLUGIN_ABI_MAJOR_OF(lib), (unsigned)HSPH_PLUGIN_ABI_MINOR_OF(lib));
	}
	if (d->struct_size < DESCRIPTOR_V1_SIZE || d->create == NULL || d->name == NULL || !valid_name(d->name)) {
		close_handle(handle);
		return hsph__world_fail(w, HSPH_ERROR_UNSUPPORTED,
		                       "plugin %s (plugin ABI %u.%u, library %u.%u): malformed descriptor (%u bytes, at least %zu "
		                       "expected; create and a name of letters, digits, '_' and '-' are required)",
		                       label, (unsigned)HSPH_PLUGIN_ABI_MAJOR_OF(built), (unsigned)HSPH_PLUGIN_ABI_MINOR_OF(built),
		                       (unsigned)HSPH_PLUGIN_ABI_MAJOR_OF(lib), (unsigned)HSPH_PLUGIN_ABI_MINOR_OF(lib),
		                       (unsigned)d->struct_size, DESCRIPTOR_V1_SIZE);
	}
	const char *name = config_name(config);
	if (!(config && config->struct_size >= offsetof(hsph_plugin_config, name) + sizeof config->name && config->name))
		name = d->name;
	if (!valid_name(name)) {
		close_handle(handle);
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "plugin %s: instance name \"%s\" must be 1 to %d letters, digits, '_' or '-'", label, name,
		                       PLUGIN_NAME_SIZE - 1);
	}

	struct plugin_set *set = w->plugins;
	if (set == NULL && (set = w->plugins = hsph__mem_calloc(1, sizeof *set)) == NULL) {
		close_handle(handle);
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "plugin %s: out of memory", label);
	}
	for (uint32_t i = 0; i < set->count; ++i)
		if (strcmp(set->items[i].name, name) == 0) {
			close_handle(handle);
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
			                       "plugin %s: the world already has a plugin named \"%s\" (give this one another name "
			                       "through hsph_plugin_config.name)",
			                       label, name);
		}
	{
		plugin_instance *items = hsph__array_grow(set->items, &set->capacity, (size_t)set->count + 1, sizeof *items, 4);
		if (items == NULL) {
			close_handle(handle);
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "plugin %s: out of memory", label);
		}
		set->items = items;
	}
	plugin_instance *p = &set->items[set->count];
	memset(p, 0, sizeof *p);
	p->handle = handle;
	p->descriptor = d;
	snprintf(p->name, sizeof p->name, "%s", name);
	if (path && (p->path = hsph__mem_alloc(strlen(path) + 1)) == NULL) {
		close_handle(handle);
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "plugin %s: out of memory", label);
	}
	if (path)
		memcpy(p->path, path, strlen(path) + 1);

	char msg[PLUGIN_ERROR_SIZE] = "";
	void *user = NULL;
	set->creating = p;
	hsph_result r = d->create(&plugin_api, w, config, &user, msg, sizeof msg);
	set->creating = NULL;
	if (r == HSPH_OK && p->record_failed)
		r = HSPH_ERROR_OUT_OF_MEMORY;
	if (r != HSPH_OK) {
		undo_registrations(w, p);
		if (user && d->destroy)
			d->destroy(user);
		if (msg[0] == '\0')
			snprintf(msg, sizeof msg, "%s", hsph_world_last_error(w));
		// The descriptor's strings live in the object: the message is made before it is closed.
		hsph__world_fail(w, r, "plugin %s (%s %s): %s", label, d->name, d->version ? d->version : "",
		                msg[0] ? msg : hsph_result_string(r));
		close_handle(handle);
		hsph__mem_free(p->path);
		return r;
	}
	// What create registered stays for the world's life: the undo list is no longer needed.
	hsph__mem_free(p->callbacks);
	p->callbacks = NULL;
	p->callback_count = p->callback_capacity = 0;
	p->user = user;
	if (out_plugin)
		*out_plugin = WORLD_ID(hsph_plugin_id, w, set->count);
	set->count++;
	return HSPH_OK;
}

hsph_result hsph_world_load_plugin(hsph_world *w, const char *path, const hsph_plugin_config *config,
                                   hsph_plugin_id *out_plugin)
{
	GUARD_MUTABLE(w);
	if (path == NULL || *path == '\0')
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_load_plugin: path is NULL or empty");
	// A name without a '/' would make dlopen search LD_LIBRARY_PATH and the system paths, and a
	// host that passed a bare name from a scene would run whatever file of that name is found there.
	if (strchr(path, '/') == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "plugin %s: not an explicit path (no '/'); plugins are never searched for: write ./%s for "
		                       "a file in the current directory, or give the full path",
		                       path, path);
	struct stat st;
	if (stat(path, &st) != 0)
		return hsph__world_fail(w, HSPH_ERROR_IO, "plugin %s: cannot open: %s (library plugin ABI %u.%u)", path,
		                       strerror(errno), (unsigned)HSPH_PLUGIN_ABI_MAJOR, (unsigned)HSPH_PLUGIN_ABI_MINOR);
	if (!S_ISREG(st.st_mode))
		return hsph__world_fail(w, HSPH_ERROR_IO, "plugin %s: not a regular file", path);
	dlerror();
	void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
	if (handle == NULL) {
		const char *why = dlerror();
		return hsph__world_fail(w, HSPH_ERROR_IO, "plugin %s: not a loadable shared object: %s (library plugin ABI %u.%u)",
		                       path, why ? why : "dlopen failed", (unsigned)HSPH_PLUGIN_ABI_MAJOR,
		                       (unsigned)HSPH_PLUGIN_ABI_MINOR);
	}
	dlerror();
	void *symbol = dlsym(handle, HSPH_PLUGIN_ENTRY_SYMBOL);
	if (symbol == NULL) {
		dlclose(handle);
		return hsph__world_fail(w, HSPH_ERROR_NOT_FOUND,
		                       "plugin %s: no symbol %s: not a hemosph plugin (or its entry is not exported with "
		                       "HSPH_PLUGIN_EXPORT); library plugin ABI %u.%u",
		                       path, HSPH_PLUGIN_ENTRY_SYMBOL, (unsigned)HSPH_PLUGIN_ABI_MAJOR,
		                       (unsigned)HSPH_PLUGIN_ABI_MINOR);
	}
	// ISO C has no conversion from an object pointer to a function pointer; POSIX guarantees that
	// dlsym's result holds one, and copying the bits is the portable way to get it out.
	hsph_plugin_entry_fn *entry;
	memcpy(&entry, &symbol, sizeof entry);
	return set_up(w, entry, path, handle, config, out_plugin);
}

hsph_result hsph_world_add_plugin(hsph_world *w, hsph_plugin_entry_fn *entry, const hsph_plugin_config *config,
                                  hsph_plugin_id *out_plugin)
{
	GUARD_MUTABLE(w);
	if (entry == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_add_plugin: entry is NULL");
	return set_up(w, entry, NULL, NULL, config, out_plugin);
}

uint32_t hsph_world_plugin_count(const hsph_world *w)
{
	GUARD_WORLD_OR(w, 0);
	return w->plugins ? w->plugins->count : 0;
}

hsph_result hsph_world_plugin_info(const hsph_world *w, uint32_t index, const char **name, const char **version,
                                   uint32_t *abi_version)
{
	GUARD_WORLD(w);
	if (w->plugins == NULL || index >= w->plugins->count)
		return HSPH_ERROR_NOT_FOUND;
	const plugin_instance *p = &w->plugins->items[index];
	if (name)
		*name = p->name;
	if (version)
		*version = p->descriptor->version ? p->descriptor->version : "";
	if (abi_version)
		*abi_version = p->descriptor->abi_version;
	return HSPH_OK;
}

hsph_result hsph_world_plugin_value(hsph_world *w, const char *plugin, const char *name, double *out_value)
{
	GUARD_WORLD(w);
	if (plugin == NULL || name == NULL || out_value == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_plugin_value: plugin, name or out_value is NULL");
	for (uint32_t i = 0; w->plugins && i < w->plugins->count; ++i) {
		const plugin_instance *p = &w->plugins->items[i];
		if (strcmp(p->name, plugin) != 0)
			continue;
		hsph_result r = p->descriptor->get_value ? p->descriptor->get_value(p->user, name, out_value)
		                                         : HSPH_ERROR_NOT_FOUND;
		if (r == HSPH_ERROR_NOT_FOUND)
			return hsph__world_fail(w, r, "plugin %s has no value \"%s\"", plugin, name);
		return r;
	}
	return hsph__world_fail(w, HSPH_ERROR_NOT_FOUND, "no plugin named \"%s\" in this world", plugin);
}

void hsph__plugins_destroy(hsph_world *w)
{
	struct plugin_set *set = w->plugins;
	if (set == NULL)
		return;
	// Last loaded first: a later plugin may use what an earlier one made (an attribute, an emitter).
	for (uint32_t i = set->count; i-- > 0;) {
		plugin_instance *p = &set->items[i];
		if (p->descriptor->destroy)
			p->descriptor->destroy(p->user);
		close_handle(p->handle);
		hsph__mem_free(p->path);
	}
	hsph__mem_free(set->items);
	hsph__mem_free(set);
	w->plugins = NULL;
}
