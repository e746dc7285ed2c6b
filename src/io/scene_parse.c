// Scene files (docs/scene-format.md): INI text -> hsph_scene -> world; this file reads the text. This module drives the world only
// through the public API, like any host would, so that a scene can never do what a host cannot.
//
// inih splits `key = value` lines and strips inline comments. Our reader sits in front of it and frames
// the lines itself, because
// - the Debian build has INI_HANDLER_LINENO off: counting lines in the reader is the only way to know
//   which line the handler is looking at (inih handles one line completely before it reads the next);
// - inih splits a line longer than its buffer into pieces and parses each piece as a line;
// - inih reads a line only up to a NUL byte, silently; and it never calls the handler for a [section]
//   header, so empty or repeated sections would go unseen. The reader parses headers itself and hands
//   inih an empty line instead, which also keeps inih's 50-character section buffer out of the way;
// - an indented line would become a continuation of the previous value (INI_ALLOW_MULTILINE); the reader
//   strips leading blanks so that indented keys mean what they look like.
// Everything about a key lives in one table row, everything about a section in another: a new section
// or key is a few lines in the tables below.
#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <ini.h>

#include "base/alloc.h"
#include "base/message.h"
#include "io/scene_internal.h"

// Larger than any hand-written scene by far; keeps a wrong path (a particle dump, /dev/zero) from
// being read into memory whole.
#define SCENE_MAX_BYTES (1u << 20)

// ---------------------------------------------------------------------------------------------------
// Sections

static size_t seen_hash(size_t kind, const char *name)
{
	uint32_t h = 2166136261u ^ (uint32_t)kind; // FNV-1a
	for (; *name; ++name) {
		h ^= (unsigned char)*name;
		h *= 16777619u;
	}
	return h;
}

static int seen_grow(seen_table *t)
{
	size_t cap = t->capacity ? 2 * t->capacity : 64;
	if (cap > SIZE_MAX / sizeof(seen_entry))
		return 0;
	seen_entry *slots = hsph__mem_calloc(cap, sizeof *slots);
	if (slots == NULL)
		return 0;
	for (size_t i = 0; i < t->capacity; ++i) {
		if (t->slots[i].line == 0)
			continue;
		size_t j = seen_hash(t->slots[i].kind, t->slots[i].name) & (cap - 1);
		while (slots[j].line != 0)
			j = (j + 1) & (cap - 1);
		slots[j] = t->slots[i];
	}
	hsph__mem_free(t->slots);
	t->slots = slots;
	t->capacity = cap;
	return 1;
}

// Line on which (kind, name) was seen before, or 0 after recording it now at `line`; -1: out of memory.
static int seen_insert(seen_table *t, size_t kind, const char *name, int line)
{
	if (2 * (t->count + 1) > t->capacity && !seen_grow(t))
		return -1;
	size_t j = seen_hash(kind, name) & (t->capacity - 1);
	for (; t->slots[j].line != 0; j = (j + 1) & (t->capacity - 1))
		if (t->slots[j].kind == kind && strcmp(t->slots[j].name, name) == 0)
			return t->slots[j].line;
	t->slots[j].name = hsph__scene_copy_string_n(name, strlen(name));
	if (t->slots[j].name == NULL)
		return -1;
	t->slots[j].kind = kind;
	t->slots[j].line = line;
	t->count++;
	return 0;
}

static void seen_free(seen_table *t)
{
	for (size_t i = 0; i < t->capacity; ++i)
		hsph__mem_free(t->slots[i].name);
	hsph__mem_free(t->slots);
	t->slots = NULL;
	t->capacity = t->count = 0;
}

static int end_section(parser *p)
{
	const section_spec *s = p->section;
	p->section = NULL;
	return s == NULL || s->finish == NULL || s->finish(p);
}

static int valid_name_char(char c)
{
	return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
}

// `s` is a whole line without its ending and leading blanks, starting with '['.
static int read_section_header(parser *p, const char *s, size_t len)
{
	const char *close = memchr(s, ']', len);
	if (close == NULL)
		return hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line, "%.*s: section header is missing ']'", (int)len, s);
	for (const char *c = close + 1; c < s + len && *c != ';'; ++c)
		if (!hsph__scene_is_blank(*c))
			return hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line, "%.*s: unexpected text after the section header",
			                 (int)len, s);
	// The section before is complete: its cross-key checks come before anything on later lines.
	if (!end_section(p))
		return 0;

	const char *b = s + 1, *e = close;
	while (b < e && hsph__scene_is_blank(*b))
		++b;
	while (e > b && hsph__scene_is_blank(e[-1]))
		--e;
	const char *kind_end = b;
	while (kind_end < e && !hsph__scene_is_blank(*kind_end))
		++kind_end;
	const char *name = kind_end;
	while (name < e && hsph__scene_is_blank(*name))
		++name;
	size_t kind_len = (size_t)(kind_end - b), name_len = (size_t)(e - name);
	int inner = (int)(e - b);

	const section_spec *spec = NULL;
	for (size_t i = 0; i < hsph__scene_section_count && spec == NULL; ++i)
		if (strlen(hsph__scene_sections[i].name) == kind_len && memcmp(hsph__scene_sections[i].name, b, kind_len) == 0)
			spec = &hsph__scene_sections[i];
	if (spec == NULL) {
		char list[256];
		size_t n = 0;
		list[0] = '\0';
		for (size_t i = 0; i < hsph__scene_section_count && n < sizeof list; ++i) {
			int m = snprintf(list + n, sizeof list - n, "%s[%s%s]", i == 0 ? "" : i + 1 == hsph__scene_section_count ? " or " : ", ",
			                 hsph__scene_sections[i].name, hsph__scene_sections[i].named ? " NAME" : "");
			if (m < 0)
				break;
			n += (size_t)m;
		}
		return hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line, "[%.*s]: unknown section (expected %s)", inner, b, list);
	}
	if (spec->named && name_len == 0)
		return hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line, "[%.*s]: missing name (write [%s NAME])", inner, b, spec->name);
	if (!spec->named && name_len > 0)
		return hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line, "[%.*s]: [%s] takes no name", inner, b, spec->name);
	for (size_t i = 0; i < name_len; ++i)
		if (!valid_name_char(name[i]))
			return hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line,
			                 "[%.*s]: a name may only hold letters, digits, '_' and '-'", inner, b);

	char *name_copy = hsph__scene_copy_string_n(name, name_len);
	if (name_copy == NULL)
		return hsph__scene_fail_memory(p);
	int first = seen_insert(&p->seen, (size_t)(spec - hsph__scene_sections), name_copy, p->line);
	int ok = 1;
	if (first < 0)
		ok = hsph__scene_fail_memory(p);
	else if (first > 0)
		ok = hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line, "[%.*s]: duplicate section (first on line %d)", inner, b, first);
	if (ok) {
		snprintf(p->section_label, sizeof p->section_label, "%s%s%s", spec->name, name_len ? " " : "", name_copy);
		p->section_line = p->line;
		memset(p->key_line, 0, sizeof p->key_line);
		ok = spec->begin == NULL || spec->begin(p, name_copy);
		if (ok)
			p->section = spec;
	}
	hsph__mem_free(name_copy);
	return ok;
}

// ---------------------------------------------------------------------------------------------------
// inih callbacks

// Mirrors inih's search for the separator: '=' or ':' before any inline comment (';' after a blank).
static int has_separator(const char *s, size_t len)
{
	int was_space = 0;
	for (size_t i = 0; i < len; ++i) {
		if (s[i] == '=' || s[i] == ':')
			return 1;
		if (s[i] == ';' && was_space)
			return 0;
		was_space = isspace((unsigned char)s[i]);
	}
	return 0;
}

// ini_reader over the memory buffer: hands inih one line at a time, with a line ending, or NULL to stop.
static char *read_line(char *str, int num, void *stream)
{
	parser *p = stream;
	if (p->result != HSPH_OK || p->pos >= p->length)
		return NULL;
	if (num < 3) {
		hsph__scene_fail_line(p, HSPH_ERROR_PARSE, 0, "inih's line buffer holds only %d bytes", num);
		return NULL;
	}
	if (p->line == INT_MAX) {
		hsph__scene_fail_line(p, HSPH_ERROR_PARSE, 0, "more than %d lines", INT_MAX - 1);
		return NULL;
	}
	const char *line = p->text + p->pos;
	size_t rest = p->length - p->pos;
	const char *nl = memchr(line, '\n', rest);
	size_t len = nl ? (size_t)(nl - line) : rest;
	p->pos += nl ? len + 1 : len;
	p->line++;
	if (len > 0 && line[len - 1] == '\r')
		--len;
	// Room for the line, "\r\n" and the terminator in inih's buffer, as inih's own reader needs.
	size_t max = (size_t)num - 3;
	if (len > max) {
		hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line, "line is longer than %zu characters", max);
		return NULL;
	}
	const char *nul = memchr(line, '\0', len);
	if (nul) {
		hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line, "NUL byte in column %zu (a scene file is text)",
		          (size_t)(nul - line) + 1);
		return NULL;
	}
	if (p->line == 1 && len >= 3 && memcmp(line, "\xEF\xBB\xBF", 3) == 0) { // UTF-8 byte order mark
		line += 3;
		len -= 3;
	}
	while (len > 0 && hsph__scene_is_blank(*line)) {
		++line;
		--len;
	}
	if (len > 0 && *line == '[') {
		if (!read_section_header(p, line, len))
			return NULL;
		len = 0;
	} else if (len > 0 && (*line == ';' || *line == '#')) {
		len = 0; // a comment: inih would skip it too
	} else if (len > 0 && !has_separator(line, len)) {
		hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line, "%.*s: expected key = value, a [section] header or a comment",
		          (int)len, line);
		return NULL;
	}
	memcpy(str, line, len);
	str[len] = '\n';
	str[len + 1] = '\0';
	return str;
}

static int on_key(void *user, const char *section, const char *name, const char *value)
{
	parser *p = user;
	(void)section; // always "": the reader keeps headers from inih (see the top of this file)
	if (p->result != HSPH_OK)
		return 0;
	p->key = name;
	p->value = value ? value : "";
	if (value == NULL) // only if a host turned ini_allow_no_value on
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "expected key = value");
	if (p->section == NULL)
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "key outside any section (a scene starts with a [section] header)");
	if (*name == '\0')
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "missing key name");
	const section_spec *s = p->section;
	for (size_t i = 0; i < s->key_count; ++i) {
		const key_spec *k = &s->keys[i];
		if (strcmp(k->name, name) != 0)
			continue;
		// `fixed` adds a box each time it appears; every other key is set once.
		if (p->key_line[i] && k->apply != hsph__scene_apply_fixed_box)
			return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "duplicate key (first set on line %d)", p->key_line[i]);
		p->key_line[i] = p->line;
		return k->apply(p, k, value);
	}
	if (s->begin == hsph__scene_begin_plugin)
		return hsph__scene_apply_plugin_setting(p, name, value);
	char list[512];
	size_t n = 0;
	list[0] = '\0';
	for (size_t i = 0; i < s->key_count && n < sizeof list; ++i) {
		int m = snprintf(list + n, sizeof list - n, "%s%s", i ? ", " : "", s->keys[i].name);
		if (m < 0)
			break;
		n += (size_t)m;
	}
	return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "unknown key in [%s] (expected one of: %s)", s->name, list);
}

// ---------------------------------------------------------------------------------------------------
// Public API

static hsph_result parse_scene(const char *text, size_t length, const char *file, hsph_scene **out_scene,
                               char *error, size_t error_size)
{
	hsph_scene *scene = hsph__mem_calloc(1, sizeof *scene);
	char *file_copy = hsph__scene_copy_string_n(file, strlen(file));
	if (scene == NULL || file_copy == NULL) {
		hsph__mem_free(scene);
		hsph__mem_free(file_copy);
		hsph__message(error, error_size, "%s: out of memory", file);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	scene->file = file_copy;
	hsph_world_def_init(&scene->def, sizeof scene->def);
	scene->run.end_time = 1.0;
	scene->run.dt = HSPH_DT_AUTO;
	hsph_render_settings_init(&scene->render, sizeof scene->render);
	// A scene's pictures show the fluid; the surface is extracted only when asked for.
	scene->render.draw_surface = 0;

	parser *p = hsph__mem_calloc(1, sizeof *p);
	if (p == NULL) {
		hsph_scene_destroy(scene);
		hsph__message(error, error_size, "%s: out of memory", file);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	p->text = text;
	p->length = length;
	p->file = file;
	p->scene = scene;
	p->result = HSPH_OK;
	int rc = ini_parse_stream(read_line, p, on_key, p);
	if (p->result == HSPH_OK && rc == -2)
		hsph__scene_fail_line(p, HSPH_ERROR_OUT_OF_MEMORY, 0, "out of memory");
	else if (p->result == HSPH_OK && rc != 0) // inih found what the reader let through; not expected
		hsph__scene_fail_line(p, HSPH_ERROR_PARSE, rc > 0 ? rc : 0, "syntax error");
	if (p->result == HSPH_OK)
		end_section(p);
	if (p->result == HSPH_OK)
		hsph__scene_resolve_phases(p);
	seen_free(&p->seen);
	hsph_result result = p->result;
	if (result != HSPH_OK) {
		hsph__scene_copy_error(error, error_size, p->error);
		hsph_scene_destroy(scene);
		scene = NULL;
	}
	hsph__mem_free(p);
	*out_scene = scene;
	return result;
}

hsph_result hsph_scene_parse(const char *text, size_t length, const char *name, hsph_scene **out_scene,
                             char *error, size_t error_size)
{
	hsph__scene_copy_error(error, error_size, "");
	if (out_scene == NULL) {
		hsph__scene_copy_error(error, error_size, "hsph_scene_parse: out_scene is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	*out_scene = NULL;
	if (text == NULL && length > 0) {
		hsph__scene_copy_error(error, error_size, "hsph_scene_parse: text is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	return parse_scene(text ? text : "", length, name ? name : "<memory>", out_scene, error, error_size);
}

hsph_result hsph_scene_load(const char *path, hsph_scene **out_scene, char *error, size_t error_size)
{
	hsph__scene_copy_error(error, error_size, "");
	if (out_scene == NULL) {
		hsph__scene_copy_error(error, error_size, "hsph_scene_load: out_scene is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	*out_scene = NULL;
	if (path == NULL) {
		hsph__scene_copy_error(error, error_size, "hsph_scene_load: path is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	FILE *f = fopen(path, "rb");
	if (f == NULL) {
		hsph__message(error, error_size, "%s: cannot open: %s", path, strerror(errno));
		return HSPH_ERROR_IO;
	}
	char *text = hsph__mem_alloc(SCENE_MAX_BYTES + 1);
	if (text == NULL) {
		fclose(f);
		hsph__message(error, error_size, "%s: out of memory", path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	// One byte more than allowed tells a file at the limit from a larger one.
	errno = 0;
	size_t length = fread(text, 1, SCENE_MAX_BYTES + 1, f);
	int read_errno = errno;
	int failed = ferror(f);
	fclose(f);
	hsph_result r;
	if (failed) {
		hsph__message(error, error_size, "%s: cannot read: %s", path, strerror(read_errno ? read_errno : EIO));
		r = HSPH_ERROR_IO;
	} else if (length > SCENE_MAX_BYTES) {
		hsph__message(error, error_size, "%s: larger than %u bytes, the limit for a scene file", path, SCENE_MAX_BYTES);
		r = HSPH_ERROR_IO;
	} else {
		r = parse_scene(text, length, path, out_scene, error, error_size);
	}
	hsph__mem_free(text);
	return r;
}

void hsph_scene_destroy(hsph_scene *scene)
{
	if (scene == NULL)
		return;
	for (size_t i = 0; i < scene->block_count; ++i) {
		hsph__mem_free(scene->blocks[i].name);
		hsph__mem_free(scene->blocks[i].phase.name);
	}
	hsph__mem_free(scene->blocks);
	for (size_t i = 0; i < scene->phase_count; ++i)
		hsph__mem_free(scene->phases[i].name);
	hsph__mem_free(scene->phases);
	for (size_t i = 0; i < scene->emitter_count; ++i) {
		hsph__mem_free(scene->emitters[i].name);
		hsph__mem_free(scene->emitters[i].phase.name);
	}
	hsph__mem_free(scene->emitters);
	for (size_t i = 0; i < scene->outlet_count; ++i)
		hsph__mem_free(scene->outlets[i].name);
	hsph__mem_free(scene->outlets);
	for (size_t i = 0; i < scene->suction_count; ++i)
		hsph__mem_free(scene->suctions[i].name);
	hsph__mem_free(scene->suctions);
	for (size_t i = 0; i < scene->plugin_count; ++i) {
		scene_plugin *g = &scene->plugins[i];
		for (size_t k = 0; k < g->setting_count; ++k) {
			hsph__mem_free((char *)g->settings[k].key);
			hsph__mem_free((char *)g->settings[k].value);
		}
		hsph__mem_free(g->settings);
		hsph__mem_free(g->name);
		hsph__mem_free(g->path);
	}
	hsph__mem_free(scene->plugins);
	for (size_t i = 0; i < scene->mesh_count; ++i) {
		hsph__mem_free(scene->meshes[i].name);
		hsph__mem_free(scene->meshes[i].file);
		hsph__mem_free(scene->meshes[i].fixed);
	}
	hsph__mem_free(scene->meshes);
	hsph__mem_free(scene->file);
	hsph__mem_free(scene);
}

const hsph_world_def *hsph_scene_world_def(const hsph_scene *scene)
{
	return scene ? &scene->def : NULL;
}

hsph_result hsph_scene_get_run_settings(const hsph_scene *scene, hsph_run_settings *settings, size_t settings_size)
{
	if (scene == NULL || settings == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	memcpy(settings, &scene->run, settings_size < sizeof scene->run ? settings_size : sizeof scene->run);
	return HSPH_OK;
}

hsph_result hsph_scene_get_render_settings(const hsph_scene *scene, hsph_render_settings *settings,
                                          size_t settings_size)
{
	if (scene == NULL || settings == NULL || settings_size < offsetof(hsph_render_settings, eye))
		return HSPH_ERROR_INVALID_ARGUMENT;
	hsph_render_settings r = scene->render;
	if (!r.camera_auto && !scene->render_target_set)
		for (int a = 0; a < 3; ++a)
			r.target[a] = 0.5f * (scene->def.domain_min[a] + scene->def.domain_max[a]);
	r.struct_size = (uint32_t)(settings_size < sizeof r ? settings_size : sizeof r);
	memcpy(settings, &r, r.struct_size);
	return HSPH_OK;
}

size_t hsph_scene_block_count(const hsph_scene *scene)
{
	return scene ? scene->block_count : 0;
}

hsph_result hsph_scene_get_block(const hsph_scene *scene, size_t index, hsph_block_def *def, size_t def_size,
                                 const char **name)
{
	if (scene == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (index >= scene->block_count)
		return HSPH_ERROR_NOT_FOUND;
	const scene_block *b = &scene->blocks[index];
	if (def) {
		// A host's older, shorter struct gets its own size, so that it can hand the def back to the library.
		if (def_size < offsetof(hsph_block_def, min))
			return HSPH_ERROR_INVALID_ARGUMENT;
		hsph_block_def d = b->def;
		size_t n = def_size < sizeof d ? def_size : sizeof d;
		d.struct_size = (uint32_t)n;
		memcpy(def, &d, n);
	}
	if (name)
		*name = b->name;
	return HSPH_OK;
}
