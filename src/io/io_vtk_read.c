// Particle dumps as legacy VTK POLYDATA and tissue meshes as UNSTRUCTURED_GRID of tetrahedra (binary,
// big-endian): the readers of hemosph/io.h (the writers are io_vtk_write.c). One parser serves both:
// the dataset kind decides which cell sections it takes.
//
// A format module: it uses only the public headers, like any host. The layout is documented in
// docs/output-formats.md. The reader is meant to survive hostile input (it is fuzzed): every header
// line is bounded, every count is checked against the bytes left in the file before anything is
// allocated, and every loop consumes input, so it cannot hang.
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

#include "hemosph/hemosph.h"
#include "base/alloc.h"
#include "hemosph/io.h"
#include "hemosph/mesh.h"
#include "io/io_file.h"
#include "base/message.h"

#define PRINTF_LIKE HSPH_PRINTF_LIKE

// ---------------------------------------------------------------------------------------------
// Reader
// ---------------------------------------------------------------------------------------------

#define IN_BUFFER 16384
// Longest header line accepted (VTK itself limits titles to 256 characters).
#define LINE_MAX_BYTES 1024
#define MAX_TOKENS 8

typedef struct vtk_in {
	FILE *f;
	const char *path;
	char *error;
	size_t error_size;
	uint64_t size;            // file size in bytes, taken once: nothing larger is ever allocated
	uint64_t offset;          // file offset of buf[pos]
	size_t pos, len;          // buf[pos, len) is read but not consumed
	int eof;                  // fread reached the end (or failed: see io_error)
	int io_error;             // errno of a failed read
	int version_major;        // 5 and later write cells as OFFSETS + CONNECTIVITY
	int unstructured;         // DATASET UNSTRUCTURED_GRID (a mesh), else POLYDATA (particles)
	unsigned char buf[IN_BUFFER];
} vtk_in;

static hsph_result PRINTF_LIKE(3, 4) fail_at(vtk_in *in, uint64_t offset, const char *fmt, ...)
{
	char what[512];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(what, sizeof what, fmt, ap);
	va_end(ap);
	if (in->io_error) {
		hsph__message(in->error, in->error_size, "%s: byte %llu: read error: %s", in->path, (unsigned long long)offset,
		          strerror(in->io_error));
		return HSPH_ERROR_IO;
	}
	hsph__message(in->error, in->error_size, "%s: byte %llu: %s", in->path, (unsigned long long)offset, what);
	return HSPH_ERROR_PARSE;
}

static uint64_t remaining(const vtk_in *in)
{
	return in->offset < in->size ? in->size - in->offset : 0;
}

// Make at least `need` (<= IN_BUFFER) bytes available in buf[pos...]; returns how many are.
static size_t fill(vtk_in *in, size_t need)
{
	if (in->len - in->pos >= need || in->eof)
		return in->len - in->pos;
	memmove(in->buf, in->buf + in->pos, in->len - in->pos);
	in->len -= in->pos;
	in->pos = 0;
	while (in->len < need && !in->eof) {
		size_t got = fread(in->buf + in->len, 1, IN_BUFFER - in->len, in->f);
		in->len += got;
		if (got == 0) {
			in->eof = 1;
			if (ferror(in->f))
				in->io_error = errno ? errno : EIO;
		}
	}
	return in->len - in->pos;
}

static void consume(vtk_in *in, size_t n)
{
	in->pos += n;
	in->offset += n;
}

// Skip the whitespace between sections. Returns 0 at the end of the file.
static int skip_space(vtk_in *in)
{
	for (;;) {
		if (fill(in, 1) == 0)
			return 0;
		unsigned char c = in->buf[in->pos];
		if (c != ' ' && c != '\t' && c != '\r' && c != '\n' && c != '\f' && c != '\v')
			return 1;
		consume(in, 1);
	}
}

// Read one header line (without '\n' and a trailing '\r') into `line`.
static hsph_result read_line(vtk_in *in, char *line, uint64_t *start)
{
	*start = in->offset;
	size_t n = 0;
	for (;;) {
		if (fill(in, 1) == 0)
			return fail_at(in, in->offset, n ? "unexpected end of file inside a header line"
			                                 : "unexpected end of file where a header line should be");
		unsigned char c = in->buf[in->pos];
		consume(in, 1);
		if (c == '\n')
			break;
		if (c == '\0')
			return fail_at(in, in->offset - 1, "NUL byte in a header line");
		if (n + 1 >= LINE_MAX_BYTES)
			return fail_at(in, *start, "header line longer than %d bytes", LINE_MAX_BYTES - 1);
		line[n++] = (char)c;
	}
	if (n > 0 && line[n - 1] == '\r')
		--n;
	line[n] = '\0';
	return HSPH_OK;
}

// Split a header line at blanks; at most MAX_TOKENS tokens (more is an error).
static int tokenize(char *line, char *tok[MAX_TOKENS])
{
	int n = 0;
	char *p = line;
	for (;;) {
		while (*p == ' ' || *p == '\t')
			++p;
		if (*p == '\0')
			return n;
		if (n == MAX_TOKENS)
			return -1;
		tok[n++] = p;
		while (*p && *p != ' ' && *p != '\t')
			++p;
		if (*p)
			*p++ = '\0';
	}
}

// A count: decimal digits only (no sign, no blanks), at most `max`.
static hsph_result parse_count(vtk_in *in, uint64_t at, const char *text, const char *what, uint64_t max,
                               uint64_t *out)
{
	if (text == NULL)
		return fail_at(in, at, "missing %s", what);
	uint64_t v = 0;
	const char *p = text;
	if (*p < '0' || *p > '9')
		return fail_at(in, at, "%s '%.40s' is not a non-negative integer", what, text);
	for (; *p; ++p) {
		if (*p < '0' || *p > '9')
			return fail_at(in, at, "%s '%.40s' is not a non-negative integer", what, text);
		unsigned d = (unsigned)(*p - '0');
		if (d > max || v > (max - d) / 10)
			return fail_at(in, at, "%s '%.40s' is too large (at most %llu)", what, text, (unsigned long long)max);
		v = v * 10 + d;
	}
	*out = v;
	return HSPH_OK;
}

typedef enum value_kind { KIND_FLOAT, KIND_SIGNED, KIND_UNSIGNED, KIND_BIT } value_kind;

typedef struct vtk_type {
	const char *name;
	unsigned size;            // bytes per value (bit arrays are packed, see data_bytes)
	value_kind kind;
} vtk_type;

static const vtk_type vtk_types[] = {
	{ "float", 4, KIND_FLOAT },         { "double", 8, KIND_FLOAT },
	{ "int", 4, KIND_SIGNED },          { "unsigned_int", 4, KIND_UNSIGNED },
	{ "char", 1, KIND_SIGNED },         { "unsigned_char", 1, KIND_UNSIGNED },
	{ "short", 2, KIND_SIGNED },        { "unsigned_short", 2, KIND_UNSIGNED },
	// Writers on LP64 systems store long as 8 bytes.
	{ "long", 8, KIND_SIGNED },         { "unsigned_long", 8, KIND_UNSIGNED },
	{ "vtktypeint64", 8, KIND_SIGNED }, { "vtktypeuint64", 8, KIND_UNSIGNED },
	{ "vtkIdType", 4, KIND_SIGNED },    { "bit", 1, KIND_BIT },
};

static hsph_result find_type(vtk_in *in, uint64_t at, const char *name, const vtk_type **out)
{
	if (name == NULL)
		return fail_at(in, at, "missing data type");
	for (size_t i = 0; i < sizeof vtk_types / sizeof vtk_types[0]; ++i)
		if (strcasecmp(name, vtk_types[i].name) == 0) {
			*out = &vtk_types[i];
			return HSPH_OK;
		}
	return fail_at(in, at, "unknown data type '%.40s'", name);
}

// Bytes of `values` values of type t, or an error if that does not fit in the rest of the file.
// Checking before any allocation bounds memory by the file size, whatever the header claims.
static hsph_result data_bytes(vtk_in *in, uint64_t at, const vtk_type *t, uint64_t tuples, uint64_t ncomp,
                              const char *what, uint64_t *out)
{
	uint64_t left = remaining(in);
	if (ncomp != 0 && tuples > UINT64_MAX / ncomp)
		return fail_at(in, at, "%s: %llu x %llu values overflow", what, (unsigned long long)tuples,
		               (unsigned long long)ncomp);
	uint64_t values = tuples * ncomp, bytes;
	if (t->kind == KIND_BIT)
		bytes = values / 8 + (values % 8 != 0);
	else if (values > UINT64_MAX / t->size)
		return fail_at(in, at, "%s: %llu values overflow", what, (unsigned long long)values);
	else
		bytes = values * t->size;
	if (bytes > left)
		return fail_at(in, at, "%s declares %llu bytes of data but only %llu bytes remain in the file", what,
		               (unsigned long long)bytes, (unsigned long long)left);
	*out = bytes;
	return HSPH_OK;
}

static hsph_result skip_bytes(vtk_in *in, uint64_t bytes, const char *what)
{
	uint64_t start = in->offset;
	while (bytes > 0) {
		size_t want = bytes < IN_BUFFER ? (size_t)bytes : IN_BUFFER;
		size_t have = fill(in, want);
		if (have == 0)
			return fail_at(in, start, "unexpected end of file in the data of %s", what);
		if (have > want)
			have = want;
		consume(in, have);
		bytes -= have;
	}
	return HSPH_OK;
}

static uint64_t get_be(const unsigned char *p, unsigned size)
{
	uint64_t u = 0;
	for (unsigned i = 0; i < size; ++i)
		u = u << 8 | p[i];
	return u;
}

static double decode(const vtk_type *t, const unsigned char *p)
{
	return hsph__io_decode_value(get_be(p, t->size), t->size, t->kind == KIND_FLOAT, t->kind == KIND_SIGNED);
}

// Where the values of an array go: component c of tuple i to f[c][i] (float) or, for ids, u[i].
// A NULL destination drops that component.
typedef struct array_sink {
	float *f[3];
	uint32_t *u;
	double *d;                // first value only (TIME)
} array_sink;

// Read `tuples` x `ncomp` values of type t (already checked by data_bytes) into the sink.
// Floats keep their exact bits; other types are converted through double.
static hsph_result read_values(vtk_in *in, const vtk_type *t, uint64_t tuples, unsigned ncomp, const array_sink *s,
                               const char *what)
{
	uint64_t total = tuples * ncomp, done = 0;
	uint64_t start = in->offset;
	if (t->kind == KIND_BIT)
		return fail_at(in, start, "%s: bit arrays are not supported here", what);
	while (done < total) {
		size_t have = fill(in, t->size);
		if (have < t->size)
			return fail_at(in, start, "unexpected end of file in the data of %s", what);
		size_t n = have / t->size;
		if (n > total - done)
			n = (size_t)(total - done);
		const unsigned char *p = in->buf + in->pos;
		for (size_t k = 0; k < n; ++k, p += t->size) {
			uint64_t v = done + k;
			size_t i = (size_t)(v / ncomp);
			unsigned c = (unsigned)(v % ncomp);
			if (s->d != NULL && v == 0)
				*s->d = decode(t, p);
			if (c < 3 && s->f[c] != NULL) {
				if (t->kind == KIND_FLOAT && t->size == 4) {
					uint32_t w = (uint32_t)get_be(p, 4);
					memcpy(&s->f[c][i], &w, 4);
				} else {
					s->f[c][i] = (float)decode(t, p);
				}
			}
			if (c == 0 && s->u != NULL) {
				double d = decode(t, p);
				if (!(d >= 0.0 && d <= 4294967295.0) || (double)(uint32_t)d != d)
					return fail_at(in, in->offset + k * t->size, "%s: value %g is not an unsigned 32-bit integer",
					               what, d);
				s->u[i] = (uint32_t)d;
			}
		}
		consume(in, n * t->size);
		done += n;
	}
	return HSPH_OK;
}

// The arrays being assembled; owned here until they are handed to the dump.
typedef struct dump_parts {
	int have_points;
	uint64_t count;
	float *x, *y, *z, *vx, *vy, *vz, *density, *pressure;
	uint32_t *id;
	int have_time;
	double time;
	// UNSTRUCTURED_GRID: the tetrahedra (4 node indices each) and whether CELL_TYPES said so.
	int have_cells, have_types;
	uint64_t tet_count;
	uint32_t *tets;
} dump_parts;

static void parts_free(dump_parts *p)
{
	hsph__mem_free(p->x);
	hsph__mem_free(p->y);
	hsph__mem_free(p->z);
	hsph__mem_free(p->vx);
	hsph__mem_free(p->vy);
	hsph__mem_free(p->vz);
	hsph__mem_free(p->density);
	hsph__mem_free(p->pressure);
	hsph__mem_free(p->id);
	hsph__mem_free(p->tets);
	memset(p, 0, sizeof *p);
}

static void *alloc_array(uint64_t count, size_t size)
{
	// One element even for an empty dump, so every pointer of a successful read is valid.
	return hsph__mem_calloc(count ? (size_t)count : 1, size);
}

// Allocate *slot for one recognised point array; refuses a second array of the same name.
static hsph_result claim_floats(vtk_in *in, uint64_t at, const char *name, uint64_t count, float **slot)
{
	if (*slot != NULL)
		return fail_at(in, at, "second point array '%s'", name);
	if ((*slot = alloc_array(count, sizeof(float))) == NULL) {
		hsph__message(in->error, in->error_size, "%s: byte %llu: out of memory for %llu values of '%s'", in->path,
		          (unsigned long long)at, (unsigned long long)count, name);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	return HSPH_OK;
}

// One array of point data (SCALARS, VECTORS or a FIELD array): the recognised names are read,
// anything else is skipped by size.
static hsph_result point_array(vtk_in *in, dump_parts *d, uint64_t at, const char *name, const vtk_type *t,
                               uint64_t ncomp, uint64_t bytes)
{
	array_sink s;
	memset(&s, 0, sizeof s);
	hsph_result r = HSPH_OK;
	if (strcmp(name, "velocity") == 0 && ncomp == 3 && t->kind != KIND_BIT) {
		if ((r = claim_floats(in, at, "velocity", d->count, &d->vx)) != HSPH_OK ||
		    (r = claim_floats(in, at, "velocity", d->count, &d->vy)) != HSPH_OK ||
		    (r = claim_floats(in, at, "velocity", d->count, &d->vz)) != HSPH_OK)
			return r;
		s.f[0] = d->vx;
		s.f[1] = d->vy;
		s.f[2] = d->vz;
	} else if ((strcmp(name, "density") == 0 || strcmp(name, "pressure") == 0) && ncomp == 1 && t->kind != KIND_BIT) {
		float **slot = name[0] == 'd' ? &d->density : &d->pressure;
		if ((r = claim_floats(in, at, name, d->count, slot)) != HSPH_OK)
			return r;
		s.f[0] = *slot;
	} else if (strcmp(name, "id") == 0 && ncomp == 1 && t->kind != KIND_BIT) {
		if (d->id != NULL)
			return fail_at(in, at, "second point array 'id'");
		if ((d->id = alloc_array(d->count, sizeof(uint32_t))) == NULL) {
			hsph__message(in->error, in->error_size, "%s: byte %llu: out of memory for %llu ids", in->path,
			          (unsigned long long)at, (unsigned long long)d->count);
			return HSPH_ERROR_OUT_OF_MEMORY;
		}
		s.u = d->id;
	} else {
		return skip_bytes(in, bytes, name);
	}
	return read_values(in, t, d->count, (unsigned)ncomp, &s, name);
}

typedef enum section { SECTION_DATASET, SECTION_POINT_DATA, SECTION_CELL_DATA } section;

// METADATA (VTK 4.2 and later): lines up to an empty line. Only skipped.
static hsph_result skip_metadata(vtk_in *in, char *line)
{
	for (;;) {
		if (fill(in, 1) == 0)
			return HSPH_OK;
		uint64_t at;
		hsph_result r = read_line(in, line, &at);
		if (r != HSPH_OK)
			return r;
		char *p = line;
		while (*p == ' ' || *p == '\t')
			++p;
		if (*p == '\0')
			return HSPH_OK;
	}
}

// FIELD NAME N, then N arrays `NAME NCOMP NTUPLES TYPE` with their data. In the dataset section
// only TIME is used; in POINT_DATA the recognised point arrays are.
static hsph_result read_field(vtk_in *in, dump_parts *d, section sec, uint64_t ntuples_expected, char *tok[],
                              int ntok, uint64_t at, char *line)
{
	if (ntok != 3)
		return fail_at(in, at, "FIELD needs a name and an array count");
	uint64_t arrays;
	hsph_result r = parse_count(in, at, tok[2], "FIELD array count", UINT32_MAX, &arrays);
	if (r != HSPH_OK)
		return r;
	// Each array consumes at least one line, so this loop is bounded by the file, not by `arrays`.
	for (uint64_t a = 0; a < arrays;) {
		if (!skip_space(in))
			return fail_at(in, in->offset, "unexpected end of file: FIELD declares %llu arrays, found %llu",
			               (unsigned long long)arrays, (unsigned long long)a);
		char *t[MAX_TOKENS];
		if ((r = read_line(in, line, &at)) != HSPH_OK)
			return r;
		int n = tokenize(line, t);
		if (n == 1 && strcasecmp(t[0], "METADATA") == 0) {
			if ((r = skip_metadata(in, line)) != HSPH_OK)
				return r;
			continue;
		}
		++a;
		if (n == 1 && strcasecmp(t[0], "NULL_ARRAY") == 0)
			continue;
		if (n != 4)
			return fail_at(in, at, "FIELD array header needs NAME NCOMP NTUPLES TYPE");
		uint64_t ncomp, ntuples, bytes;
		const vtk_type *type = NULL;
		if ((r = parse_count(in, at, t[1], "component count", UINT32_MAX, &ncomp)) != HSPH_OK ||
		    (r = parse_count(in, at, t[2], "tuple count", UINT64_MAX / 16, &ntuples)) != HSPH_OK ||
		    (r = find_type(in, at, t[3], &type)) != HSPH_OK)
			return r;
		if (ncomp == 0)
			return fail_at(in, at, "FIELD array '%.64s' has 0 components", t[0]);
		if ((r = data_bytes(in, at, type, ntuples, ncomp, t[0], &bytes)) != HSPH_OK)
			return r;
		if (sec == SECTION_DATASET && strcmp(t[0], "TIME") == 0 && ntuples * ncomp >= 1 && type->kind != KIND_BIT) {
			if (d->have_time)
				return fail_at(in, at, "second TIME array");
			array_sink s;
			memset(&s, 0, sizeof s);
			s.d = &d->time;
			if ((r = read_values(in, type, ntuples, (unsigned)ncomp, &s, "TIME")) != HSPH_OK)
				return r;
			d->have_time = 1;
		} else if (sec == SECTION_POINT_DATA && ntuples == ntuples_expected) {
			if ((r = point_array(in, d, at, t[0], type, ncomp, bytes)) != HSPH_OK)
				return r;
		} else if ((r = skip_bytes(in, bytes, t[0])) != HSPH_OK) {
			return r;
		}
	}
	return HSPH_OK;
}

// Cells (VERTICES, LINES, POLYGONS, TRIANGLE_STRIPS): not needed for particles, only skipped.
static hsph_result skip_cells(vtk_in *in, char *tok[], int ntok, uint64_t at, char *line)
{
	if (ntok != 3)
		return fail_at(in, at, "%s needs two counts", tok[0]);
	uint64_t cells, size, bytes;
	hsph_result r;
	if ((r = parse_count(in, at, tok[1], "cell count", UINT64_MAX / 16, &cells)) != HSPH_OK ||
	    (r = parse_count(in, at, tok[2], "cell list size", UINT64_MAX / 16, &size)) != HSPH_OK)
		return r;
	if (in->version_major < 5) {
		static const vtk_type int32 = { "int", 4, KIND_SIGNED };
		if ((r = data_bytes(in, at, &int32, size, 1, tok[0], &bytes)) != HSPH_OK)
			return r;
		return skip_bytes(in, bytes, tok[0]);
	}
	// 5.x: `OFFSETS type` with `cells` values, then `CONNECTIVITY type` with `size` values.
	static const char *const parts[2] = { "OFFSETS", "CONNECTIVITY" };
	for (int k = 0; k < 2; ++k) {
		if (!skip_space(in))
			return fail_at(in, in->offset, "unexpected end of file: %s expected", parts[k]);
		char *t[MAX_TOKENS];
		if ((r = read_line(in, line, &at)) != HSPH_OK)
			return r;
		int n = tokenize(line, t);
		const vtk_type *type = NULL;
		if (n != 2 || strcasecmp(t[0], parts[k]) != 0)
			return fail_at(in, at, "%s expected", parts[k]);
		if ((r = find_type(in, at, t[1], &type)) != HSPH_OK ||
		    (r = data_bytes(in, at, type, k == 0 ? cells : size, 1, parts[k], &bytes)) != HSPH_OK ||
		    (r = skip_bytes(in, bytes, parts[k])) != HSPH_OK)
			return r;
	}
	return HSPH_OK;
}

// The next `count` values of a cell array as unsigned 32-bit integers into out[0..count).
static hsph_result read_indices(vtk_in *in, const vtk_type *t, uint64_t count, uint32_t *out, const char *what)
{
	array_sink s;
	memset(&s, 0, sizeof s);
	s.u = out;
	return read_values(in, t, count, 1, &s, what);
}

// CELLS of an UNSTRUCTURED_GRID: only tetrahedra (4 nodes each), as hsph_vtk_write_mesh() writes.
// Before 5.0 `CELLS cells size` and a list of `4 a b c d` records; from 5.0 `CELLS offsets size`
// with OFFSETS (cells + 1 values, 4 apart) and CONNECTIVITY. Every index is checked against the
// points read before.
static hsph_result read_tets(vtk_in *in, dump_parts *d, char *tok[], int ntok, uint64_t at, char *line)
{
	if (ntok != 3)
		return fail_at(in, at, "CELLS needs two counts");
	if (d->have_cells)
		return fail_at(in, at, "second CELLS section");
	if (!d->have_points)
		return fail_at(in, at, "CELLS before POINTS");
	uint64_t cells, size, bytes;
	hsph_result r;
	if ((r = parse_count(in, at, tok[1], "cell count", UINT64_MAX / 16, &cells)) != HSPH_OK ||
	    (r = parse_count(in, at, tok[2], "cell list size", UINT64_MAX / 16, &size)) != HSPH_OK)
		return r;
	int legacy = in->version_major < 5;
	uint64_t offsets = cells;
	if (!legacy)
		cells = offsets > 0 ? offsets - 1 : 0;
	uint64_t want = legacy ? 5 * cells : 4 * cells;
	if (size != want)
		return fail_at(in, at, "CELLS %llu %llu: only tetrahedra are read (a list of %llu values for %llu cells)",
		               (unsigned long long)cells, (unsigned long long)size, (unsigned long long)want,
		               (unsigned long long)cells);
	static const vtk_type int32 = { "int", 4, KIND_SIGNED };
	const vtk_type *type = &int32;
	uint64_t offsets_at = at;
	if (!legacy) {
		// OFFSETS type: cells + 1 values, 0, 4, 8, ...
		char *t[MAX_TOKENS];
		if (!skip_space(in))
			return fail_at(in, in->offset, "unexpected end of file: OFFSETS expected");
		if ((r = read_line(in, line, &offsets_at)) != HSPH_OK)
			return r;
		if (tokenize(line, t) != 2 || strcasecmp(t[0], "OFFSETS") != 0)
			return fail_at(in, offsets_at, "OFFSETS expected");
		if ((r = find_type(in, offsets_at, t[1], &type)) != HSPH_OK)
			return r;
		if (offsets == 0) // no offsets at all: an empty grid
			return fail_at(in, at, "CELLS 0 in a 5.x file: OFFSETS needs at least one value");
	}
	// Room for the tets, and in the legacy layout for the records with their counts.
	if (cells > SIZE_MAX / 20)
		return fail_at(in, at, "%llu cells do not fit in memory", (unsigned long long)cells);
	uint64_t scratch_values = legacy ? size : offsets;
	if ((r = data_bytes(in, at, type, scratch_values, 1, legacy ? "CELLS" : "OFFSETS", &bytes)) != HSPH_OK)
		return r;
	uint32_t *scratch = alloc_array(scratch_values, sizeof(uint32_t));
	d->tets = alloc_array(4 * cells, sizeof(uint32_t));
	if (scratch == NULL || d->tets == NULL) {
		hsph__mem_free(scratch);
		hsph__message(in->error, in->error_size, "%s: byte %llu: out of memory for %llu cells", in->path,
		              (unsigned long long)at, (unsigned long long)cells);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	d->tet_count = cells;
	d->have_cells = 1;
	uint64_t data_at = in->offset;
	r = read_indices(in, type, scratch_values, scratch, legacy ? "CELLS" : "OFFSETS");
	for (uint64_t c = 0; c < cells && r == HSPH_OK; ++c) {
		if (legacy) {
			if (scratch[5 * c] != 4)
				r = fail_at(in, data_at, "cell %llu has %u nodes: only tetrahedra (4) are read",
				            (unsigned long long)c, (unsigned)scratch[5 * c]);
			else
				memcpy(d->tets + 4 * c, scratch + 5 * c + 1, 4 * sizeof(uint32_t));
		} else if (scratch[c] != 4 * c || scratch[c + 1] != 4 * (c + 1)) {
			r = fail_at(in, data_at, "cell %llu: OFFSETS %u to %u: only tetrahedra (4 nodes) are read",
			            (unsigned long long)c, (unsigned)scratch[c], (unsigned)scratch[c + 1]);
		}
	}
	hsph__mem_free(scratch);
	if (r == HSPH_OK && !legacy) {
		char *t[MAX_TOKENS];
		uint64_t conn_at;
		if (!skip_space(in))
			return fail_at(in, in->offset, "unexpected end of file: CONNECTIVITY expected");
		if ((r = read_line(in, line, &conn_at)) != HSPH_OK)
			return r;
		if (tokenize(line, t) != 2 || strcasecmp(t[0], "CONNECTIVITY") != 0)
			return fail_at(in, conn_at, "CONNECTIVITY expected");
		if ((r = find_type(in, conn_at, t[1], &type)) != HSPH_OK ||
		    (r = data_bytes(in, conn_at, type, size, 1, "CONNECTIVITY", &bytes)) != HSPH_OK)
			return r;
		data_at = in->offset;
		r = read_indices(in, type, size, d->tets, "CONNECTIVITY");
	}
	for (uint64_t k = 0; k < 4 * cells && r == HSPH_OK; ++k)
		if (d->tets[k] >= d->count)
			r = fail_at(in, data_at, "cell %llu: node %u is not below the point count %llu", (unsigned long long)(k / 4),
			            (unsigned)d->tets[k], (unsigned long long)d->count);
	return r;
}

// CELL_TYPES: one int32 per cell, each 10 (VTK_TETRA).
static hsph_result read_cell_types(vtk_in *in, dump_parts *d, char *tok[], int ntok, uint64_t at)
{
	if (ntok != 2)
		return fail_at(in, at, "CELL_TYPES needs a count");
	if (!d->have_cells || d->have_types)
		return fail_at(in, at, d->have_types ? "second CELL_TYPES section" : "CELL_TYPES before CELLS");
	uint64_t count, bytes;
	hsph_result r;
	if ((r = parse_count(in, at, tok[1], "cell count", UINT64_MAX / 16, &count)) != HSPH_OK)
		return r;
	if (count != d->tet_count)
		return fail_at(in, at, "CELL_TYPES %llu does not match CELLS %llu", (unsigned long long)count,
		               (unsigned long long)d->tet_count);
	static const vtk_type int32 = { "int", 4, KIND_SIGNED };
	if ((r = data_bytes(in, at, &int32, count, 1, "CELL_TYPES", &bytes)) != HSPH_OK)
		return r;
	uint32_t *types = alloc_array(count, sizeof(uint32_t));
	if (types == NULL) {
		hsph__message(in->error, in->error_size, "%s: byte %llu: out of memory for %llu cell types", in->path,
		              (unsigned long long)at, (unsigned long long)count);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	uint64_t data_at = in->offset;
	r = read_indices(in, &int32, count, types, "CELL_TYPES");
	for (uint64_t c = 0; c < count && r == HSPH_OK; ++c)
		if (types[c] != 10)
			r = fail_at(in, data_at + 4 * c, "cell %llu has type %u: only tetrahedra (10, VTK_TETRA) are read",
			            (unsigned long long)c, (unsigned)types[c]);
	hsph__mem_free(types);
	d->have_types = r == HSPH_OK;
	return r;
}

static hsph_result read_points(vtk_in *in, dump_parts *d, char *tok[], int ntok, uint64_t at)
{
	if (ntok != 3)
		return fail_at(in, at, "POINTS needs a count and a type");
	if (d->have_points)
		return fail_at(in, at, "second POINTS section");
	uint64_t count, bytes;
	const vtk_type *type = NULL;
	hsph_result r;
	if ((r = parse_count(in, at, tok[1], "point count", UINT64_MAX / 16, &count)) != HSPH_OK ||
	    (r = find_type(in, at, tok[2], &type)) != HSPH_OK)
		return r;
	if (type->kind != KIND_FLOAT)
		return fail_at(in, at, "POINTS of type '%s': only float and double are supported", tok[2]);
	if ((r = data_bytes(in, at, type, count, 3, "POINTS", &bytes)) != HSPH_OK)
		return r;
	if (count > SIZE_MAX / 16)
		return fail_at(in, at, "%llu points do not fit in memory", (unsigned long long)count);
	d->count = count;
	d->have_points = 1;
	if ((r = claim_floats(in, at, "x", count, &d->x)) != HSPH_OK ||
	    (r = claim_floats(in, at, "y", count, &d->y)) != HSPH_OK ||
	    (r = claim_floats(in, at, "z", count, &d->z)) != HSPH_OK)
		return r;
	array_sink s;
	memset(&s, 0, sizeof s);
	s.f[0] = d->x;
	s.f[1] = d->y;
	s.f[2] = d->z;
	return read_values(in, type, count, 3, &s, "POINTS");
}

// Attribute arrays of POINT_DATA or CELL_DATA that are not FIELDs.
static hsph_result read_attribute(vtk_in *in, dump_parts *d, section sec, uint64_t tuples, char *tok[], int ntok,
                                  uint64_t at, char *line)
{
	const char *key = tok[0];
	uint64_t ncomp = 0, bytes, extra;
	const vtk_type *type = NULL;
	hsph_result r;
	static const vtk_type uchar = { "unsigned_char", 1, KIND_UNSIGNED };
	if (ntok < 2)
		return fail_at(in, at, "%s needs a name", key);
	// The tokens live in `line`, which the LOOKUP_TABLE line below overwrites: keep the name.
	char name[LINE_MAX_BYTES];
	strcpy(name, tok[1]);

	if (strcasecmp(key, "SCALARS") == 0) {
		if (ntok != 3 && ntok != 4)
			return fail_at(in, at, "SCALARS needs NAME TYPE [NCOMP]");
		if ((r = find_type(in, at, tok[2], &type)) != HSPH_OK)
			return r;
		ncomp = 1;
		if (ntok == 4 && (r = parse_count(in, at, tok[3], "component count", 4, &ncomp)) != HSPH_OK)
			return r;
		if (ncomp == 0)
			return fail_at(in, at, "SCALARS with 0 components");
		// An optional LOOKUP_TABLE line; binary data never starts with this text in practice.
		if (fill(in, 12) >= 12 && strncasecmp((const char *)in->buf + in->pos, "LOOKUP_TABLE", 12) == 0) {
			char *t[MAX_TOKENS];
			uint64_t lut_at;
			if ((r = read_line(in, line, &lut_at)) != HSPH_OK)
				return r;
			if (tokenize(line, t) != 2)
				return fail_at(in, lut_at, "LOOKUP_TABLE after SCALARS needs one name");
		}
	} else if (strcasecmp(key, "VECTORS") == 0 || strcasecmp(key, "NORMALS") == 0 ||
	           strcasecmp(key, "TENSORS") == 0 || strcasecmp(key, "TENSORS6") == 0) {
		if (ntok != 3)
			return fail_at(in, at, "%s needs NAME TYPE", key);
		if ((r = find_type(in, at, tok[2], &type)) != HSPH_OK)
			return r;
		ncomp = strcasecmp(key, "TENSORS") == 0 ? 9 : strcasecmp(key, "TENSORS6") == 0 ? 6 : 3;
	} else if (strcasecmp(key, "TEXTURE_COORDINATES") == 0) {
		if (ntok != 4)
			return fail_at(in, at, "TEXTURE_COORDINATES needs NAME DIM TYPE");
		if ((r = parse_count(in, at, tok[2], "dimension", 3, &ncomp)) != HSPH_OK ||
		    (r = find_type(in, at, tok[3], &type)) != HSPH_OK)
			return r;
		if (ncomp == 0)
			return fail_at(in, at, "TEXTURE_COORDINATES of dimension 0");
	} else if (strcasecmp(key, "GLOBAL_IDS") == 0 || strcasecmp(key, "PEDIGREE_IDS") == 0) {
		if (ntok != 3)
			return fail_at(in, at, "%s needs NAME TYPE", key);
		if ((r = find_type(in, at, tok[2], &type)) != HSPH_OK)
			return r;
		ncomp = 1;
	} else if (strcasecmp(key, "COLOR_SCALARS") == 0) {
		// Binary colour scalars are unsigned chars, nValues per tuple.
		if (ntok != 3)
			return fail_at(in, at, "COLOR_SCALARS needs NAME NVALUES");
		if ((r = parse_count(in, at, tok[2], "value count", 4, &ncomp)) != HSPH_OK ||
		    (r = data_bytes(in, at, &uchar, tuples, ncomp, name, &bytes)) != HSPH_OK)
			return r;
		return skip_bytes(in, bytes, name);
	} else if (strcasecmp(key, "LOOKUP_TABLE") == 0) {
		// A table of its own: `size` RGBA entries of unsigned chars.
		if (ntok != 3)
			return fail_at(in, at, "LOOKUP_TABLE needs NAME SIZE");
		if ((r = parse_count(in, at, tok[2], "table size", UINT64_MAX / 16, &extra)) != HSPH_OK ||
		    (r = data_bytes(in, at, &uchar, extra, 4, name, &bytes)) != HSPH_OK)
			return r;
		return skip_bytes(in, bytes, name);
	} else {
		return fail_at(in, at, "unknown keyword '%.40s' in %s", key, sec == SECTION_POINT_DATA ? "POINT_DATA" : "CELL_DATA");
	}
	if ((r = data_bytes(in, at, type, tuples, ncomp, name, &bytes)) != HSPH_OK)
		return r;
	if (sec == SECTION_POINT_DATA)
		return point_array(in, d, at, name, type, ncomp, bytes);
	return skip_bytes(in, bytes, name);
}

static hsph_result read_header(vtk_in *in, char *line)
{
	uint64_t at;
	hsph_result r = read_line(in, line, &at);
	if (r != HSPH_OK)
		return r;
	static const char magic[] = "# vtk DataFile Version";
	if (strncmp(line, magic, sizeof magic - 1) != 0)
		return fail_at(in, at, "not a legacy VTK file (the first line must start with \"%s\")", magic);
	const char *v = line + sizeof magic - 1;
	while (*v == ' ')
		++v;
	in->version_major = 3;
	if (*v >= '0' && *v <= '9' && (v[1] == '.' || v[1] == '\0'))
		in->version_major = *v - '0';
	if ((r = read_line(in, line, &at)) != HSPH_OK) // title: free text
		return r;
	if ((r = read_line(in, line, &at)) != HSPH_OK)
		return r;
	char *tok[MAX_TOKENS];
	int n = tokenize(line, tok);
	if (n == 1 && strcasecmp(tok[0], "ASCII") == 0)
		return fail_at(in, at, "ASCII legacy VTK is not supported; only BINARY");
	if (n != 1 || strcasecmp(tok[0], "BINARY") != 0)
		return fail_at(in, at, "BINARY expected on the third line");
	if (!skip_space(in))
		return fail_at(in, in->offset, "unexpected end of file: DATASET expected");
	if ((r = read_line(in, line, &at)) != HSPH_OK)
		return r;
	n = tokenize(line, tok);
	if (n < 1 || strcasecmp(tok[0], "DATASET") != 0)
		return fail_at(in, at, "DATASET expected");
	const char *want = in->unstructured ? "UNSTRUCTURED_GRID" : "POLYDATA";
	if (n != 2 || strcasecmp(tok[1], want) != 0)
		return fail_at(in, at, "dataset '%.40s' is not supported here; only %s (%s)", n > 1 ? tok[1] : "", want,
		               in->unstructured ? "a tissue mesh" : "particles");
	return HSPH_OK;
}

static hsph_result read_body(vtk_in *in, dump_parts *d, char *line)
{
	section sec = SECTION_DATASET;
	uint64_t tuples = 0; // tuples of the current POINT_DATA / CELL_DATA
	hsph_result r;
	while (skip_space(in)) {
		uint64_t at;
		char *tok[MAX_TOKENS];
		if ((r = read_line(in, line, &at)) != HSPH_OK)
			return r;
		int n = tokenize(line, tok);
		if (n < 0)
			return fail_at(in, at, "too many words in a header line");
		if (n == 0)
			continue; // cannot happen after skip_space, kept for safety
		const char *key = tok[0];
		if (strcasecmp(key, "FIELD") == 0) {
			r = read_field(in, d, sec, tuples, tok, n, at, line);
		} else if (strcasecmp(key, "METADATA") == 0) {
			r = skip_metadata(in, line);
		} else if (strcasecmp(key, "POINT_DATA") == 0 || strcasecmp(key, "CELL_DATA") == 0) {
			int points = strcasecmp(key, "POINT_DATA") == 0;
			if (n != 2)
				return fail_at(in, at, "%s needs a count", key);
			if ((r = parse_count(in, at, tok[1], "tuple count", UINT64_MAX / 16, &tuples)) != HSPH_OK)
				return r;
			if (points && !d->have_points)
				return fail_at(in, at, "POINT_DATA before POINTS");
			if (points && tuples != d->count)
				return fail_at(in, at, "POINT_DATA %llu does not match POINTS %llu", (unsigned long long)tuples,
				               (unsigned long long)d->count);
			sec = points ? SECTION_POINT_DATA : SECTION_CELL_DATA;
		} else if (strcasecmp(key, "POINTS") == 0) {
			r = read_points(in, d, tok, n, at);
		} else if (!in->unstructured &&
		           (strcasecmp(key, "VERTICES") == 0 || strcasecmp(key, "LINES") == 0 ||
		            strcasecmp(key, "POLYGONS") == 0 || strcasecmp(key, "TRIANGLE_STRIPS") == 0)) {
			r = skip_cells(in, tok, n, at, line);
		} else if (in->unstructured && sec == SECTION_DATASET && strcasecmp(key, "CELLS") == 0) {
			r = read_tets(in, d, tok, n, at, line);
		} else if (in->unstructured && sec == SECTION_DATASET && strcasecmp(key, "CELL_TYPES") == 0) {
			r = read_cell_types(in, d, tok, n, at);
		} else if (sec != SECTION_DATASET) {
			r = read_attribute(in, d, sec, tuples, tok, n, at, line);
		} else {
			return fail_at(in, at, "unknown keyword '%.40s'", key);
		}
		if (r != HSPH_OK)
			return r;
	}
	if (in->io_error)
		return fail_at(in, in->offset, "read failed");
	if (!d->have_points)
		return fail_at(in, in->offset, "no POINTS section");
	if (in->unstructured && !(d->have_cells && d->have_types))
		return fail_at(in, in->offset, "no %s section", d->have_cells ? "CELL_TYPES" : "CELLS");
	return HSPH_OK;
}

// Open `path` and parse it whole into d (POLYDATA, or UNSTRUCTURED_GRID with `unstructured`); on
// failure d holds nothing. The file and the parser's buffers are closed and freed either way.
static hsph_result read_file(const char *path, int unstructured, dump_parts *d, char *error, size_t error_size)
{
	memset(d, 0, sizeof *d);
	FILE *f = fopen(path, "rb");
	if (f == NULL) {
		hsph__message(error, error_size, "%s: cannot open: %s", path, strerror(errno));
		return HSPH_ERROR_IO;
	}
	struct stat st;
	int stat_ok = fstat(fileno(f), &st) == 0;
	if (!stat_ok || !S_ISREG(st.st_mode)) {
		// The size bounds every allocation, so a stream of unknown length (pipe, device) is refused.
		hsph__message(error, error_size, "%s: %s", path, stat_ok ? "not a regular file" : strerror(errno));
		fclose(f);
		return HSPH_ERROR_IO;
	}
	vtk_in *in = hsph__mem_alloc(sizeof *in);
	char *line = hsph__mem_alloc(LINE_MAX_BYTES);
	if (in == NULL || line == NULL) {
		hsph__mem_free(in);
		hsph__mem_free(line);
		fclose(f);
		hsph__message(error, error_size, "%s: out of memory", path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	memset(in, 0, offsetof(vtk_in, buf));
	in->f = f;
	in->path = path;
	in->error = error;
	in->error_size = error_size;
	in->size = st.st_size > 0 ? (uint64_t)st.st_size : 0;
	in->unstructured = unstructured;
	hsph_result r = read_header(in, line);
	if (r == HSPH_OK)
		r = read_body(in, d, line);
	if (r != HSPH_OK)
		parts_free(d);
	fclose(f);
	hsph__mem_free(line);
	hsph__mem_free(in);
	return r;
}

hsph_result hsph_vtk_read_particles(const char *path, hsph_particle_dump *dump, char *error, size_t error_size)
{
	if (dump == NULL || path == NULL) {
		hsph__message(error, error_size, "hsph_vtk_read_particles: %s is NULL", path == NULL ? "path" : "dump");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(dump, 0, sizeof *dump);
	dump_parts d;
	hsph_result r = read_file(path, 0, &d, error, error_size);
	if (r == HSPH_OK) {
		dump->count = (size_t)d.count;
		dump->time = d.have_time ? d.time : 0.0;
		dump->x = d.x;
		dump->y = d.y;
		dump->z = d.z;
		dump->vx = d.vx;
		dump->vy = d.vy;
		dump->vz = d.vz;
		dump->density = d.density;
		dump->pressure = d.pressure;
		dump->id = d.id;
		hsph__mem_free(d.tets);
		if (hsph__io_dump_complete(dump) != 0) {
			hsph__message(error, error_size, "%s: out of memory for %llu particles", path, (unsigned long long)d.count);
			hsph_particle_dump_free(dump);
			r = HSPH_ERROR_OUT_OF_MEMORY;
		}
	} else {
		parts_free(&d);
	}
	return r;
}

hsph_result hsph_vtk_read_mesh(const char *path, hsph_mesh_data *mesh, double *time, char *error, size_t error_size)
{
	if (mesh == NULL || path == NULL) {
		hsph__message(error, error_size, "hsph_vtk_read_mesh: %s is NULL", path == NULL ? "path" : "mesh");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(mesh, 0, sizeof *mesh);
	if (time != NULL)
		*time = 0.0;
	dump_parts d;
	hsph_result r = read_file(path, 1, &d, error, error_size);
	if (r != HSPH_OK)
		return r;
	// hsph_mesh_data keeps the nodes interleaved (x y z per node).
	float *nodes = alloc_array(3 * d.count, sizeof(float));
	if (nodes == NULL) {
		parts_free(&d);
		hsph__message(error, error_size, "%s: out of memory for %llu nodes", path, (unsigned long long)d.count);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	for (uint64_t i = 0; i < d.count; ++i) {
		nodes[3 * i + 0] = d.x[i];
		nodes[3 * i + 1] = d.y[i];
		nodes[3 * i + 2] = d.z[i];
	}
	mesh->node_count = (size_t)d.count;
	mesh->nodes = nodes;
	mesh->tet_count = (size_t)d.tet_count;
	mesh->tets = d.tets;
	if (time != NULL)
		*time = d.have_time ? d.time : 0.0;
	d.tets = NULL;
	parts_free(&d);
	return HSPH_OK;
}

void hsph_particle_dump_free(hsph_particle_dump *dump)
{
	if (dump == NULL)
		return;
	hsph__mem_free(dump->x);
	hsph__mem_free(dump->y);
	hsph__mem_free(dump->z);
	hsph__mem_free(dump->vx);
	hsph__mem_free(dump->vy);
	hsph__mem_free(dump->vz);
	hsph__mem_free(dump->density);
	hsph__mem_free(dump->pressure);
	hsph__mem_free(dump->id);
	memset(dump, 0, sizeof *dump);
}
