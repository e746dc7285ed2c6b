// TetGen meshes: BASE.node and BASE.ele (http://tetgen.org, "File formats"), the subset documented
// in docs/fem.md. A file format module: public headers and message.h only.
//
// Each file is read whole (it is bounded, see TETGEN_MAX_BYTES) and parsed line by line; every
// count in a header is checked against what the file can hold before anything is allocated, so a
// hostile header cannot make us allocate more than a few times the file size.
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/mesh.h"
#include "base/alloc.h"
#include "base/message.h"

#define TETGEN_MAX_BYTES (1u << 30)
#define TETGEN_MAX_COUNT (1u << 26) // nodes or tetrahedra
#define MAX_FIELDS 64               // per line: index, 3 coordinates, attributes, marker

typedef struct text_file {
	char *path;
	char *data;
	size_t size, pos;
	int line;                 // of the line last returned
} text_file;

static hsph_result read_whole(const char *path, text_file *f, char *error, size_t error_size)
{
	memset(f, 0, sizeof *f);
	size_t n = strlen(path);
	f->path = hsph__mem_alloc(n + 1);
	if (f->path == NULL) {
		hsph__message(error, error_size, "%s: out of memory", path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	memcpy(f->path, path, n + 1);
	FILE *in = fopen(path, "rb");
	if (in == NULL) {
		hsph__message(error, error_size, "%s: cannot open: %s", path, strerror(errno));
		return HSPH_ERROR_IO;
	}
	size_t cap = 1 << 16, len = 0;
	char *buf = hsph__mem_alloc(cap + 1);
	hsph_result r = HSPH_OK;
	while (buf != NULL) {
		if (len == cap) {
			if (cap >= TETGEN_MAX_BYTES) {
				hsph__message(error, error_size, "%s: larger than %u bytes", path, TETGEN_MAX_BYTES);
				r = HSPH_ERROR_IO;
				break;
			}
			cap *= 2;
			char *b = hsph__mem_realloc(buf, cap + 1);
			if (b == NULL) {
				hsph__mem_free(buf);
				buf = NULL;
				break;
			}
			buf = b;
		}
		errno = 0;
		size_t got = fread(buf + len, 1, cap - len, in);
		len += got;
		if (got == 0) {
			if (ferror(in)) {
				hsph__message(error, error_size, "%s: cannot read: %s", path, strerror(errno ? errno : EIO));
				r = HSPH_ERROR_IO;
			}
			break;
		}
	}
	fclose(in);
	if (buf == NULL) {
		hsph__message(error, error_size, "%s: out of memory", path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	if (r != HSPH_OK) {
		hsph__mem_free(buf);
		return r;
	}
	buf[len] = '\0';
	f->data = buf;
	f->size = len;
	return HSPH_OK;
}

static void text_free(text_file *f)
{
	hsph__mem_free(f->path);
	hsph__mem_free(f->data);
	memset(f, 0, sizeof *f);
}

// The fields of the next line that holds any (comments after '#' and blank lines skipped). The line
// is cut into NUL-terminated fields in place. Returns the field count (> 0), 0 at the end of the
// file, -1 if the line holds more than MAX_FIELDS fields, -2 for a NUL byte.
static int next_fields(text_file *f, char *field[MAX_FIELDS])
{
	while (f->pos < f->size) {
		char *s = f->data + f->pos;
		char *nl = memchr(s, '\n', f->size - f->pos);
		size_t len = nl ? (size_t)(nl - s) : f->size - f->pos;
		f->pos += nl ? len + 1 : len;
		f->line++;
		if (memchr(s, '\0', len) != NULL)
			return -2;
		s[len] = '\0';
		char *hash = strchr(s, '#');
		if (hash)
			*hash = '\0';
		int n = 0;
		for (char *p = s;;) {
			while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\v' || *p == '\f')
				++p;
			if (*p == '\0')
				break;
			if (n == MAX_FIELDS)
				return -1;
			field[n++] = p;
			while (*p && *p != ' ' && *p != '\t' && *p != '\r' && *p != '\v' && *p != '\f')
				++p;
			if (*p)
				*p++ = '\0';
		}
		if (n > 0)
			return n;
	}
	return 0;
}

static hsph_result fail(const text_file *f, char *error, size_t error_size, const char *fmt, ...) HSPH_PRINTF_LIKE(4, 5);

static hsph_result fail(const text_file *f, char *error, size_t error_size, const char *fmt, ...)
{
	char what[512];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(what, sizeof what, fmt, ap);
	va_end(ap);
	if (f->line > 0)
		hsph__message(error, error_size, "%s:%d: %s", f->path, f->line, what);
	else // an empty file has no line to name
		hsph__message(error, error_size, "%s: %s", f->path, what);
	return HSPH_ERROR_PARSE;
}

// A non-negative decimal integer filling the whole field, at most max.
static int parse_count(const char *s, long long max, long long *out)
{
	if (*s < '0' || *s > '9')
		return 0;
	long long v = 0;
	for (; *s; ++s) {
		if (*s < '0' || *s > '9')
			return 0;
		int d = *s - '0';
		if (v > (max - d) / 10)
			return 0;
		v = v * 10 + d;
	}
	*out = v;
	return 1;
}

static int parse_real(const char *s, double *out)
{
	char *end;
	errno = 0;
	double v = strtod(s, &end);
	if (end == s || *end != '\0' || !isfinite(v) || fabs(v) > 3.0e38)
		return 0;
	*out = v;
	return 1;
}

// Reads one header line "COUNT A B C" with `want` fields (3 or 4); returns the numbers in h.
static hsph_result read_header(text_file *f, int want, const char *what, long long h[4], char *error, size_t error_size)
{
	char *field[MAX_FIELDS];
	int n = next_fields(f, field);
	if (n == 0)
		return fail(f, error, error_size, "the file has no header line (expected %s)", what);
	if (n == -2)
		return fail(f, error, error_size, "NUL byte (a TetGen file is text)");
	if (n != want)
		return fail(f, error, error_size, "header has %s%d fields, expected %d: %s", n < 0 ? "more than " : "",
		            n < 0 ? MAX_FIELDS : n, want, what);
	for (int k = 0; k < want; ++k)
		if (!parse_count(field[k], LLONG_MAX / 16, &h[k]))
			return fail(f, error, error_size, "header field %d '%.40s' is not a non-negative integer (%s)", k + 1,
			            field[k], what);
	return HSPH_OK;
}

static hsph_result read_nodes(text_file *f, hsph_mesh_data *out, long long *base, char *error, size_t error_size)
{
	long long h[4];
	hsph_result r = read_header(f, 4, "<#points> <dimension> <#attributes> <boundary marker 0|1>", h, error, error_size);
	if (r != HSPH_OK)
		return r;
	if (h[1] != 3)
		return fail(f, error, error_size, "dimension %lld is not supported (only 3)", h[1]);
	if (h[3] > 1)
		return fail(f, error, error_size, "boundary marker flag %lld must be 0 or 1", h[3]);
	if (h[0] < 4)
		return fail(f, error, error_size, "%lld points: a tetrahedron needs at least 4", h[0]);
	if (h[2] > MAX_FIELDS - 5)
		return fail(f, error, error_size, "%lld attributes per point: at most %d are supported", h[2], MAX_FIELDS - 5);
	// A node line holds at least 8 bytes ("0 0 0 0\n"): more nodes than that cannot be in the file.
	if (h[0] > TETGEN_MAX_COUNT || (unsigned long long)h[0] > f->size / 8)
		return fail(f, error, error_size, "%lld points: more than the file can hold or the limit of %u", h[0],
		            TETGEN_MAX_COUNT);
	const int fields = 4 + (int)h[2] + (int)h[3];
	size_t count = (size_t)h[0];
	out->nodes = hsph__mem_alloc(3 * count * sizeof *out->nodes);
	if (out->nodes == NULL) {
		hsph__message(error, error_size, "%s: out of memory for %zu points", f->path, count);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	out->node_count = count;
	char *field[MAX_FIELDS];
	for (size_t i = 0; i < count; ++i) {
		int n = next_fields(f, field);
		if (n == 0)
			return fail(f, error, error_size, "the file ends after %zu of %zu points", i, count);
		if (n == -2)
			return fail(f, error, error_size, "NUL byte (a TetGen file is text)");
		if (n != fields)
			return fail(f, error, error_size, "point line has %s%d fields, expected %d (index, x y z, %lld attributes%s)",
			            n < 0 ? "more than " : "", n < 0 ? MAX_FIELDS : n, fields, h[2], h[3] ? ", a boundary marker" : "");
		long long index;
		if (!parse_count(field[0], LLONG_MAX / 16, &index))
			return fail(f, error, error_size, "point index '%.40s' is not a non-negative integer", field[0]);
		if (i == 0) {
			if (index > 1)
				return fail(f, error, error_size, "the first point is numbered %lld; TetGen numbers from 0 or 1", index);
			*base = index;
		} else if (index != *base + (long long)i) {
			return fail(f, error, error_size, "point %lld follows point %lld; points must be numbered consecutively",
			            index, *base + (long long)i - 1);
		}
		for (int k = 0; k < 3; ++k) {
			double v;
			if (!parse_real(field[1 + k], &v))
				return fail(f, error, error_size, "point %lld: %c coordinate '%.40s' is not a finite number", index,
				            "xyz"[k], field[1 + k]);
			out->nodes[3 * i + (size_t)k] = (float)v;
		}
	}
	int n = next_fields(f, field);
	if (n != 0)
		return fail(f, error, error_size, "more lines than the %zu points the header declares", count);
	return HSPH_OK;
}

static double volume6(const float *nodes, const uint32_t *t, double *longest)
{
	double p[4][3];
	for (int a = 0; a < 4; ++a)
		for (int k = 0; k < 3; ++k)
			p[a][k] = nodes[3 * (size_t)t[a] + k];
	double L2 = 0.0;
	for (int a = 0; a < 4; ++a)
		for (int b = a + 1; b < 4; ++b) {
			double d = 0.0;
			for (int k = 0; k < 3; ++k)
				d += (p[b][k] - p[a][k]) * (p[b][k] - p[a][k]);
			if (d > L2)
				L2 = d;
		}
	*longest = sqrt(L2);
	double e[3][3];
	for (int a = 0; a < 3; ++a)
		for (int k = 0; k < 3; ++k)
			e[a][k] = p[a + 1][k] - p[0][k];
	return e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) - e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
	       e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
}

static hsph_result read_tets(text_file *f, hsph_mesh_data *out, long long base, char *error, size_t error_size)
{
	long long h[4]; // read_header's array; the .ele header fills three
	hsph_result r = read_header(f, 3, "<#tetrahedra> <nodes per tetrahedron 4> <region attribute 0|1>", h, error,
	                            error_size);
	if (r != HSPH_OK)
		return r;
	if (h[1] == 10)
		return fail(f, error, error_size, "10-node (quadratic, -o2) tetrahedra are not supported: mesh without -o2");
	if (h[1] != 4)
		return fail(f, error, error_size, "%lld nodes per tetrahedron: only 4 is supported", h[1]);
	if (h[2] > 1)
		return fail(f, error, error_size, "region attribute flag %lld must be 0 or 1", h[2]);
	if (h[0] < 1)
		return fail(f, error, error_size, "no tetrahedra");
	if (h[0] > TETGEN_MAX_COUNT || (unsigned long long)h[0] > f->size / 10)
		return fail(f, error, error_size, "%lld tetrahedra: more than the file can hold or the limit of %u", h[0],
		            TETGEN_MAX_COUNT);
	const int fields = 5 + (int)h[2];
	size_t count = (size_t)h[0];
	out->tets = hsph__mem_alloc(4 * count * sizeof *out->tets);
	if (out->tets == NULL) {
		hsph__message(error, error_size, "%s: out of memory for %zu tetrahedra", f->path, count);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	out->tet_count = count;
	char *field[MAX_FIELDS];
	long long first = 0;
	for (size_t t = 0; t < count; ++t) {
		int n = next_fields(f, field);
		if (n == 0)
			return fail(f, error, error_size, "the file ends after %zu of %zu tetrahedra", t, count);
		if (n == -2)
			return fail(f, error, error_size, "NUL byte (a TetGen file is text)");
		if (n != fields)
			return fail(f, error, error_size, "tetrahedron line has %s%d fields, expected %d (index, 4 nodes%s)",
			            n < 0 ? "more than " : "", n < 0 ? MAX_FIELDS : n, fields, h[2] ? ", a region attribute" : "");
		long long index;
		if (!parse_count(field[0], LLONG_MAX / 16, &index))
			return fail(f, error, error_size, "tetrahedron index '%.40s' is not a non-negative integer", field[0]);
		if (t == 0) {
			if (index > 1)
				return fail(f, error, error_size, "the first tetrahedron is numbered %lld; TetGen numbers from 0 or 1", index);
			first = index;
		} else if (index != first + (long long)t) {
			return fail(f, error, error_size,
			            "tetrahedron %lld follows tetrahedron %lld; tetrahedra must be numbered consecutively", index,
			            first + (long long)t - 1);
		}
		uint32_t *q = out->tets + 4 * t;
		for (int k = 0; k < 4; ++k) {
			long long v;
			if (!parse_count(field[1 + k], LLONG_MAX / 16, &v))
				return fail(f, error, error_size, "tetrahedron %lld: node '%.40s' is not a non-negative integer", index,
				            field[1 + k]);
			if (v < base || v - base >= (long long)out->node_count)
				return fail(f, error, error_size, "tetrahedron %lld: node %lld is out of range (the points are %lld to %lld)",
				            index, v, base, base + (long long)out->node_count - 1);
			q[k] = (uint32_t)(v - base);
		}
		for (int a = 0; a < 4; ++a)
			for (int b = a + 1; b < 4; ++b)
				if (q[a] == q[b])
					return fail(f, error, error_size, "tetrahedron %lld uses node %lld twice", index,
					            (long long)q[a] + base);
		// The same test as hsph_world_add_mesh: a tet flatter than float coordinates resolve is
		// degenerate; TetGen writes every tetrahedron with positive volume, so a negative one is
		// inverted (its nodes are out of order).
		double longest, v6 = volume6(out->nodes, q, &longest);
		double tiny = 1e-7 * longest * longest * longest;
		if (v6 < -tiny)
			return fail(f, error, error_size,
			            "tetrahedron %lld (nodes %lld %lld %lld %lld) is inverted: volume %.3g m^3 (TetGen orders the "
			            "nodes for a positive volume)",
			            index, q[0] + base, q[1] + base, q[2] + base, q[3] + base, v6 / 6.0);
		if (!(v6 > tiny))
			return fail(f, error, error_size,
			            "tetrahedron %lld (nodes %lld %lld %lld %lld) is degenerate: volume %.3g m^3 with a longest edge "
			            "of %.3g m",
			            index, q[0] + base, q[1] + base, q[2] + base, q[3] + base, v6 / 6.0, longest);
	}
	int n = next_fields(f, field);
	if (n != 0)
		return fail(f, error, error_size, "more lines than the %zu tetrahedra the header declares", count);
	return HSPH_OK;
}

hsph_result hsph_mesh_read_tetgen(const char *base_path, hsph_mesh_data *out, char *error, size_t error_size)
{
	hsph__message(error, error_size, "%s", "");
	if (out == NULL || base_path == NULL) {
		hsph__message(error, error_size, "hsph_mesh_read_tetgen: %s is NULL", out == NULL ? "out" : "base_path");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(out, 0, sizeof *out);
	size_t n = strlen(base_path);
	char *path = hsph__mem_alloc(n + 6); // ".node" or ".ele" and the terminator
	if (path == NULL) {
		hsph__message(error, error_size, "%s: out of memory", base_path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	text_file f;
	long long base = 0;
	snprintf(path, n + 6, "%s.node", base_path);
	hsph_result r = read_whole(path, &f, error, error_size);
	if (r == HSPH_OK)
		r = read_nodes(&f, out, &base, error, error_size);
	text_free(&f);
	if (r == HSPH_OK) {
		snprintf(path, n + 6, "%s.ele", base_path);
		r = read_whole(path, &f, error, error_size);
		if (r == HSPH_OK)
			r = read_tets(&f, out, base, error, error_size);
		text_free(&f);
	}
	hsph__mem_free(path);
	if (r != HSPH_OK)
		hsph_mesh_data_free(out);
	return r;
}
