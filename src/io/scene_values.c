// Scene files: the values of keys (numbers, integers, vectors, choices, paths, phase names) and their
// ranges. A key with an hsph_param takes the library's range (hsph_param_get_info/flags), so that a
// value the parser accepts is one the library accepts; the others carry their own (scene_keys.c).
// Errors name FILE:LINE, the key, the value and the accepted range.
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "base/alloc.h"
#include "io/scene_internal.h"

value_range hsph__scene_range_of(const key_spec *k)
{
	if (k->param == NO_PARAM)
		return k->range;
	value_range r = { 0.0, 0.0, NULL, 0, 0 };
	hsph_param_info info;
	uint32_t flags = 0;
	if (hsph_param_get_info((hsph_param)k->param, &info) == HSPH_OK &&
	    hsph_param_get_flags((hsph_param)k->param, &flags) == HSPH_OK) {
		r.min = info.min;
		r.max = info.max;
		r.unit = info.unit;
		r.min_open = (flags & HSPH_PARAM_MIN_OPEN) != 0;
		r.max_open = (flags & HSPH_PARAM_MAX_OPEN) != 0;
	}
	return r;
}

int hsph__scene_in_range(double v, const value_range *r)
{
	int above = r->min_open ? v > r->min : v >= r->min;
	int below = r->max_open ? v < r->max : v <= r->max;
	return above && below;
}

// "accepted range [a, b] UNIT"
const char *hsph__scene_describe_range(const value_range *r, char *buf, size_t size)
{
	int unit = r->unit && strcmp(r->unit, "1") != 0;
	snprintf(buf, size, "accepted range %c%g, %g%c%s%s", r->min_open ? '(' : '[', r->min, r->max,
	         r->max_open ? ')' : ']', unit ? " " : "", unit ? r->unit : "");
	return buf;
}

static int fail_range(parser *p, const value_range *r, const char *what)
{
	char range[128];
	return hsph__scene_fail_key(p, HSPH_ERROR_INVALID_ARGUMENT, "%s out of range (%s)", what, hsph__scene_describe_range(r, range, sizeof range));
}

// The float nearest to v that is still inside r: a bound such as 1e-9 has no float, and the library
// checks the float it is given, so that a value written exactly on a bound must round inwards.
static float float_within(double v, const value_range *r)
{
	float f = (float)v;
	for (int i = 0; i < 4 && !hsph__scene_in_range((double)f, r); ++i)
		f = nextafterf(f, (double)f < v ? INFINITY : -INFINITY);
	return f;
}

// ---------------------------------------------------------------------------------------------------
// Values

// strtod, rejecting what it accepts but a scene must not hold: "inf", "nan". An overflow (1e999) is
// kept as +-inf so that the range check names the accepted range.
// 1: a number; 0: no number at all; -1: a non-finite one spelled out.
static int scan_number(const char *s, char **end, double *out)
{
	errno = 0;
	double v = strtod(s, end);
	if (*end == s)
		return 0;
	if (!isfinite(v) && errno != ERANGE)
		return -1;
	*out = v;
	return 1;
}

// One number filling the whole value; reports what is wrong, `expected` naming what would be right.
static int parse_scalar(parser *p, const char *value, const char *expected, double *out)
{
	char *end;
	*out = 0.0;
	if (*value == '\0')
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "missing value (expected %s)", expected);
	int scanned = scan_number(value, &end, out);
	if (scanned <= 0)
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "not a %snumber (expected %s)", scanned < 0 ? "finite " : "", expected);
	if (*end != '\0')
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "unexpected \"%s\" after the number (expected %s)", end, expected);
	return 1;
}

static void *target_of(parser *p, const key_spec *k)
{
	char *base;
	switch (k->target) {
	case TARGET_DEF: base = (char *)&p->scene->def; break;
	case TARGET_RUN: base = (char *)&p->scene->run; break;
	case TARGET_BLOCK: base = (char *)&p->scene->blocks[p->scene->block_count - 1].def; break;
	case TARGET_MESH: base = (char *)&p->scene->meshes[p->scene->mesh_count - 1]; break;
	case TARGET_SCENE_BLOCK: base = (char *)&p->scene->blocks[p->scene->block_count - 1]; break;
	case TARGET_PHASE: base = (char *)&p->scene->phases[p->scene->phase_count - 1]; break;
	case TARGET_EMITTER: base = (char *)&p->scene->emitters[p->scene->emitter_count - 1]; break;
	case TARGET_OUTLET: base = (char *)&p->scene->outlets[p->scene->outlet_count - 1]; break;
	case TARGET_SUCTION: base = (char *)&p->scene->suctions[p->scene->suction_count - 1]; break;
	case TARGET_RENDER: base = (char *)&p->scene->render; break;
	default: base = (char *)p; break;
	}
	return base + k->offset;
}

int hsph__scene_apply_float(parser *p, const key_spec *k, const char *value)
{
	double v;
	if (!parse_scalar(p, value, "a number", &v))
		return 0;
	value_range r = hsph__scene_range_of(k);
	if (!hsph__scene_in_range(v, &r))
		return fail_range(p, &r, "value");
	*(float *)target_of(p, k) = float_within(v, &r);
	p->key_value[k - p->section->keys] = v;
	return 1;
}

int hsph__scene_apply_double(parser *p, const key_spec *k, const char *value)
{
	double v;
	if (!parse_scalar(p, value, "a number", &v))
		return 0;
	value_range r = hsph__scene_range_of(k);
	if (!hsph__scene_in_range(v, &r))
		return fail_range(p, &r, "value");
	*(double *)target_of(p, k) = v;
	return 1;
}

// `auto` (stored as 0, HSPH_DT_AUTO) or a fixed step.
int hsph__scene_apply_dt(parser *p, const key_spec *k, const char *value)
{
	if (hsph__scene_word_equals(value, "auto")) {
		*(double *)target_of(p, k) = HSPH_DT_AUTO;
		return 1;
	}
	double v;
	if (!parse_scalar(p, value, "auto or a number", &v))
		return 0;
	value_range r = hsph__scene_range_of(k);
	if (!hsph__scene_in_range(v, &r))
		return fail_range(p, &r, "value");
	*(double *)target_of(p, k) = v;
	return 1;
}

int hsph__scene_apply_int(parser *p, const key_spec *k, const char *value)
{
	double v;
	if (!parse_scalar(p, value, "an integer", &v))
		return 0;
	if (v != floor(v))
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "not an integer");
	value_range r = hsph__scene_range_of(k);
	if (!hsph__scene_in_range(v, &r))
		return fail_range(p, &r, "value");
	*(int32_t *)target_of(p, k) = (int32_t)v; // in range, so it fits
	return 1;
}

// Exactly three blank-separated numbers: x y z.
int hsph__scene_apply_vec3(parser *p, const key_spec *k, const char *value)
{
	static const char axis[3] = { 'x', 'y', 'z' };
	int tokens = 0;
	for (const char *s = value; *s;) {
		while (hsph__scene_is_blank(*s))
			++s;
		if (*s == '\0')
			break;
		++tokens;
		while (*s && !hsph__scene_is_blank(*s))
			++s;
	}
	if (tokens != 3)
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "expected 3 numbers (x y z), got %d", tokens);
	double v[3];
	const char *s = value;
	for (int a = 0; a < 3; ++a) {
		char *end;
		while (hsph__scene_is_blank(*s))
			++s;
		int scanned = scan_number(s, &end, &v[a]);
		if (scanned <= 0 || (*end && !hsph__scene_is_blank(*end)))
			return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "%c component is not a %snumber", axis[a], scanned < 0 ? "finite " : "");
		s = end;
	}
	value_range r = hsph__scene_range_of(k);
	for (int a = 0; a < 3; ++a) {
		if (!hsph__scene_in_range(v[a], &r)) {
			char what[64];
			snprintf(what, sizeof what, "%c component %g", axis[a], v[a]);
			return fail_range(p, &r, what);
		}
	}
	float *out = target_of(p, k);
	for (int a = 0; a < 3; ++a)
		out[a] = float_within(v[a], &r);
	return 1;
}

int hsph__scene_apply_enum(parser *p, const key_spec *k, const char *value)
{
	for (const enum_word *w = k->words; w->word; ++w) {
		if (hsph__scene_word_equals(value, w->word)) {
			*(int32_t *)target_of(p, k) = w->value;
			return 1;
		}
	}
	char list[256];
	size_t n = 0;
	list[0] = '\0';
	for (const enum_word *w = k->words; w->word && n < sizeof list; ++w) {
		int m = snprintf(list + n, sizeof list - n, "%s%s", n ? ", " : "", w->word);
		if (m < 0)
			break;
		n += (size_t)m;
	}
	return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "expected one of: %s", list);
}

// A whole non-negative integer for a uint32_t field.
int hsph__scene_apply_uint(parser *p, const key_spec *k, const char *value)
{
	double v;
	if (!parse_scalar(p, value, "an integer", &v))
		return 0;
	if (v != floor(v))
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "not an integer");
	value_range r = hsph__scene_range_of(k);
	if (!hsph__scene_in_range(v, &r))
		return fail_range(p, &r, "value");
	*(uint32_t *)target_of(p, k) = (uint32_t)v; // in range, so it fits
	return 1;
}

// Exactly n blank-separated numbers into out; `names` says what they are in messages.
static int parse_list(parser *p, const char *value, int n, const char *names, double *out)
{
	int tokens = 0;
	for (const char *s = value; *s;) {
		while (hsph__scene_is_blank(*s))
			++s;
		if (*s == '\0')
			break;
		++tokens;
		while (*s && !hsph__scene_is_blank(*s))
			++s;
	}
	if (tokens != n)
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "expected %d numbers (%s), got %d", n, names, tokens);
	const char *s = value;
	for (int a = 0; a < n; ++a) {
		char *end;
		while (hsph__scene_is_blank(*s))
			++s;
		int scanned = scan_number(s, &end, &out[a]);
		if (scanned <= 0 || (*end && !hsph__scene_is_blank(*end)))
			return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "number %d of %d (%s) is not a %snumber", a + 1, n, names,
			                scanned < 0 ? "finite " : "");
		s = end;
	}
	return 1;
}

// A set of axes, `x`, `x z`, `x y z` (blank-separated, each once) or `none`, as a uint32_t mask of
// bit 0 x, 1 y, 2 z (hsph_world_def.periodic_axes).
int hsph__scene_apply_axes(parser *p, const key_spec *k, const char *value)
{
	uint32_t mask = 0;
	int words = 0, none = 0;
	for (const char *s = value; *s;) {
		while (hsph__scene_is_blank(*s))
			++s;
		if (*s == '\0')
			break;
		const char *end = s;
		while (*end && !hsph__scene_is_blank(*end))
			++end;
		const size_t len = (size_t)(end - s);
		++words;
		char word[8] = "";
		if (len < sizeof word)
			memcpy(word, s, len);
		if (len == 4 && hsph__scene_word_equals(word, "none"))
			none = 1;
		else if (len == 1 && (*s == 'x' || *s == 'y' || *s == 'z' || *s == 'X' || *s == 'Y' || *s == 'Z')) {
			const uint32_t bit = 1u << ((*s | 0x20) - 'x');
			if (mask & bit)
				return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "axis %c is named twice", *s | 0x20);
			mask |= bit;
		} else
			return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "\"%.*s\" is not an axis: expected x, y and z "
			                            "(blank-separated, e.g. \"x z\") or none", (int)(len < 40 ? len : 40), s);
		s = end;
	}
	if (words == 0 || (none && words > 1))
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "expected x, y and z (blank-separated, e.g. \"x z\") or none");
	*(uint32_t *)target_of(p, k) = mask;
	return 1;
}

// Three whole numbers (cells along x y z) for a uint32_t[3] field.
int hsph__scene_apply_uint3(parser *p, const key_spec *k, const char *value)
{
	double v[3];
	if (!parse_list(p, value, 3, "x y z", v))
		return 0;
	value_range r = hsph__scene_range_of(k);
	for (int a = 0; a < 3; ++a) {
		if (v[a] != floor(v[a]))
			return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "%c component is not an integer", "xyz"[a]);
		if (!hsph__scene_in_range(v[a], &r)) {
			char what[64];
			snprintf(what, sizeof what, "%c component %g", "xyz"[a], v[a]);
			return fail_range(p, &r, what);
		}
	}
	uint32_t *out = target_of(p, k);
	for (int a = 0; a < 3; ++a)
		out[a] = (uint32_t)v[a];
	return 1;
}

// `fixed = xmin ymin zmin xmax ymax zmax`: one more box of fixed nodes, `wound = ...`: one more
// opening of the wall (both keys may repeat).
int hsph__scene_apply_fixed_box(parser *p, const key_spec *k, const char *value)
{
	double v[6];
	if (!parse_list(p, value, 6, "xmin ymin zmin xmax ymax zmax", v))
		return 0;
	value_range r = hsph__scene_range_of(k);
	for (int a = 0; a < 6; ++a)
		if (!hsph__scene_in_range(v[a], &r)) {
			char what[64];
			snprintf(what, sizeof what, "number %d (%g)", a + 1, v[a]);
			return fail_range(p, &r, what);
		}
	for (int a = 0; a < 3; ++a)
		if (!(v[3 + a] >= v[a]))
			return hsph__scene_fail_key(p, HSPH_ERROR_INVALID_ARGUMENT, "%c: max %g m is below min %g m", "xyz"[a], v[3 + a], v[a]);
	scene_mesh *m = target_of(p, k);
	{
		scene_fixed_box *grown = hsph__array_grow(m->fixed, &m->fixed_capacity, m->fixed_count + 1, sizeof *grown, 4);
		if (grown == NULL)
			return hsph__scene_fail_memory(p);
		m->fixed = grown;
	}
	scene_fixed_box *b = &m->fixed[m->fixed_count++];
	b->wound = strcmp(k->name, "wound") == 0;
	for (int a = 0; a < 3; ++a) {
		b->min[a] = (float)v[a];
		b->max[a] = (float)v[3 + a];
	}
	b->line = p->line;
	return 1;
}

// `file = BASE`: a TetGen mesh BASE.node / BASE.ele, relative to the scene file's directory.
int hsph__scene_apply_mesh_file(parser *p, const key_spec *k, const char *value)
{
	if (*value == '\0')
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "missing value (expected the TetGen base path, without .node/.ele)");
	const char *slash = strrchr(p->file, '/');
	size_t dir = value[0] == '/' || slash == NULL ? 0 : (size_t)(slash - p->file) + 1;
	size_t n = strlen(value);
	char *path = dir + n < SIZE_MAX - 1 ? hsph__mem_alloc(dir + n + 1) : NULL;
	if (path == NULL)
		return hsph__scene_fail_memory(p);
	memcpy(path, p->file, dir);
	memcpy(path + dir, value, n + 1);
	char **file = target_of(p, k);
	hsph__mem_free(*file);
	*file = path;
	p->scene->meshes[p->scene->mesh_count - 1].file_line = p->line;
	return 1;
}

// `phase = NAME`: kept as a name (with its line) until the whole file is read, see resolve_phases().
int hsph__scene_apply_phase_ref(parser *p, const key_spec *k, const char *value)
{
	if (*value == '\0')
		return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "missing value (expected the NAME of a [phase NAME] section, or fluid)");
	for (const char *c = value; *c; ++c)
		if (!((*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') || (*c >= '0' && *c <= '9') || *c == '_' || *c == '-'))
			return hsph__scene_fail_key(p, HSPH_ERROR_PARSE, "a phase name may only hold letters, digits, '_' and '-'");
	phase_ref *ref = target_of(p, k);
	char *name = hsph__scene_copy_string_n(value, strlen(value));
	if (name == NULL)
		return hsph__scene_fail_memory(p);
	hsph__mem_free(ref->name);
	ref->name = name;
	ref->line = p->line;
	return 1;
}
