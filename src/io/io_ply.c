// Free-surface meshes as binary little-endian PLY (Turk's polygon file format), the function
// hsph_ply_write_surface() of hemosph/io.h.
//
// A format module: it sees the surface only through the public view (hemosph/surface.h). The layout
// is documented in docs/output-formats.md. Values are converted to little-endian byte by byte, so the
// file is the same on any host.
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <unistd.h>

#include "hemosph/io.h"
#include "base/alloc.h"
#include "hemosph/surface.h"
#include "io/io_file.h"
#include "base/message.h"

// Records are assembled in this buffer and written in large pieces.
#define OUT_BUFFER 8192

typedef struct ply_out {
	FILE *f;
	int err;                  // errno of the first failed write, 0 while all is well
	unsigned char buf[OUT_BUFFER];
	size_t used;
} ply_out;

static void out_flush(ply_out *o)
{
	if (o->err == 0 && o->used > 0) {
		errno = 0;
		if (fwrite(o->buf, 1, o->used, o->f) != o->used)
			o->err = errno ? errno : EIO;
	}
	o->used = 0;
}

// Room for `n` more bytes in the buffer.
static unsigned char *out_reserve(ply_out *o, size_t n)
{
	if (o->used + n > OUT_BUFFER)
		out_flush(o);
	unsigned char *p = o->buf + o->used;
	o->used += n;
	return p;
}

static void put_le32(unsigned char *p, uint32_t u)
{
	p[0] = (unsigned char)u;
	p[1] = (unsigned char)(u >> 8);
	p[2] = (unsigned char)(u >> 16);
	p[3] = (unsigned char)(u >> 24);
}

static void put_float(unsigned char *p, float v)
{
	uint32_t u;
	memcpy(&u, &v, 4);
	put_le32(p, u);
}

hsph_result hsph_ply_write_surface(const hsph_surface *surface, const char *path, char *error, size_t error_size)
{
	if (path == NULL) {
		hsph__message(error, error_size, "hsph_ply_write_surface: path is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	hsph_surface_view v;
	memset(&v, 0, sizeof v);
	if (hsph_surface_get_view(surface, &v, sizeof v) != HSPH_OK) {
		hsph__message(error, error_size, "%s: invalid surface handle", path);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	// PLY counts are read as (at least) 32-bit integers by every reader we target.
	if (v.vertex_count > UINT32_MAX || v.triangle_count > UINT32_MAX) {
		hsph__message(error, error_size, "%s: %zu vertices / %zu triangles do not fit the 32-bit counts of PLY", path,
		             v.vertex_count, v.triangle_count);
		return HSPH_ERROR_LIMIT;
	}

	size_t tmp_size = strlen(path) + 48;
	char *tmp = hsph__mem_alloc(tmp_size);
	ply_out *o = hsph__mem_alloc(sizeof *o);
	if (tmp == NULL || o == NULL) {
		hsph__mem_free(tmp);
		hsph__mem_free(o);
		hsph__message(error, error_size, "%s: out of memory", path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	o->err = 0;
	o->used = 0;
	o->f = hsph__io_open_temp(path, tmp, tmp_size, &o->err);
	if (o->f == NULL) {
		hsph__message(error, error_size, "%s: cannot create temporary file %s: %s", path, tmp, strerror(o->err));
		hsph__mem_free(tmp);
		hsph__mem_free(o);
		return HSPH_ERROR_IO;
	}

	// The header is ASCII, one item per line ending in '\n'; the body follows "end_header\n" directly.
	char header[512];
	int len = snprintf(header, sizeof header,
	                   "ply\n"
	                   "format binary_little_endian 1.0\n"
	                   "comment hemosph %s free surface (iso-surface of the colour field), SI units\n"
	                   "element vertex %zu\n"
	                   "property float x\nproperty float y\nproperty float z\n"
	                   "property float nx\nproperty float ny\nproperty float nz\n"
	                   "element face %zu\n"
	                   "property list uchar uint vertex_indices\n"
	                   "end_header\n",
	                   hsph_version_string(), v.vertex_count, v.triangle_count);
	memcpy(out_reserve(o, (size_t)len), header, (size_t)len);
	for (size_t i = 0; i < v.vertex_count && !o->err; ++i) {
		unsigned char *p = out_reserve(o, 24);
		for (int k = 0; k < 3; ++k) {
			put_float(p + 4 * k, v.positions[3 * i + k]);
			put_float(p + 12 + 4 * k, v.normals[3 * i + k]);
		}
	}
	for (size_t t = 0; t < v.triangle_count && !o->err; ++t) {
		unsigned char *p = out_reserve(o, 13);
		p[0] = 3;
		for (int k = 0; k < 3; ++k)
			put_le32(p + 1 + 4 * k, v.triangles[3 * t + k]);
	}
	out_flush(o);

	hsph_result r = hsph__io_commit_temp(o->f, o->err, tmp, path, error, error_size);
	hsph__mem_free(tmp);
	hsph__mem_free(o);
	return r;
}

// ---------------------------------------------------------------------------------------------
// Reader: binary little-endian PLY with a vertex element (float x y z, optional nx ny nz, other
// scalar properties skipped) and a face element of triangles (`property list uchar uint
// vertex_indices`, or int/uint8 variants). The file is read whole (its size bounds every count
// before anything else is allocated), so hostile headers cannot make it allocate more than the file.
// ---------------------------------------------------------------------------------------------

typedef struct ply_type {
	const char *name, *alias;
	unsigned size;
	int is_float, is_signed;
} ply_type;

static const ply_type ply_types[] = {
	{ "char", "int8", 1, 0, 1 },    { "uchar", "uint8", 1, 0, 0 },   { "short", "int16", 2, 0, 1 },
	{ "ushort", "uint16", 2, 0, 0 }, { "int", "int32", 4, 0, 1 },    { "uint", "uint32", 4, 0, 0 },
	{ "float", "float32", 4, 1, 1 }, { "double", "float64", 8, 1, 1 },
};

static const ply_type *ply_find_type(const char *name)
{
	for (size_t k = 0; k < sizeof ply_types / sizeof ply_types[0]; ++k)
		if (strcmp(name, ply_types[k].name) == 0 || strcmp(name, ply_types[k].alias) == 0)
			return &ply_types[k];
	return NULL;
}

static uint64_t get_le(const unsigned char *p, unsigned size)
{
	uint64_t u = 0;
	for (unsigned i = size; i-- > 0;)
		u = u << 8 | p[i];
	return u;
}

static double ply_decode(const ply_type *t, const unsigned char *p)
{
	uint64_t u = get_le(p, t->size);
	if (t->is_float) {
		if (t->size == 4) {
			uint32_t w = (uint32_t)u;
			float f;
			memcpy(&f, &w, 4);
			return f;
		}
		double d;
		memcpy(&d, &u, 8);
		return d;
	}
	if (t->is_signed && (u >> (8 * t->size - 1)) != 0)
		return (double)u - (double)(UINT64_C(1) << (8 * t->size));
	return (double)u;
}

#define PLY_MAX_PROPS 32

typedef struct ply_header {
	uint64_t vertices, faces;
	unsigned stride;                 // bytes per vertex
	int offset[6];                   // byte offset of x y z nx ny nz in a vertex, -1 if absent
	const ply_type *xyz_type[6];
	const ply_type *count_type, *index_type; // the face list
	size_t body;                     // offset of the first vertex
} ply_header;

// The next header line of buf[*pos...] (without '\n' and '\r'), at most 255 characters.
static int ply_line(const unsigned char *buf, size_t size, size_t *pos, char line[256])
{
	size_t n = 0;
	while (*pos < size && buf[*pos] != '\n') {
		if (n + 1 >= 256 || buf[*pos] == '\0')
			return -1;
		line[n++] = (char)buf[(*pos)++];
	}
	if (*pos >= size)
		return -1;
	++*pos;
	if (n > 0 && line[n - 1] == '\r')
		--n;
	line[n] = '\0';
	return 0;
}

static hsph_result ply_parse_header(const char *path, const unsigned char *buf, size_t size, ply_header *h,
                                    char *error, size_t error_size)
{
	static const char *const names[6] = { "x", "y", "z", "nx", "ny", "nz" };
	memset(h, 0, sizeof *h);
	for (int k = 0; k < 6; ++k)
		h->offset[k] = -1;
	size_t pos = 0;
	char line[256];
	int element = 0; // 1 vertex, 2 face
	int lines = 0;
	if (ply_line(buf, size, &pos, line) != 0 || strcmp(line, "ply") != 0) {
		hsph__message(error, error_size, "%s: not a PLY file (the first line must be \"ply\")", path);
		return HSPH_ERROR_PARSE;
	}
	for (;;) {
		++lines;
		if (ply_line(buf, size, &pos, line) != 0) {
			hsph__message(error, error_size, "%s: header line %d: too long, or no end_header", path, lines + 1);
			return HSPH_ERROR_PARSE;
		}
		char w[4][64];
		int n = sscanf(line, "%63s %63s %63s %63s", w[0], w[1], w[2], w[3]);
		if (n <= 0)
			continue;
		if (strcmp(w[0], "end_header") == 0)
			break;
		if (strcmp(w[0], "comment") == 0 || strcmp(w[0], "obj_info") == 0)
			continue;
		if (strcmp(w[0], "format") == 0) {
			if (n < 3 || strcmp(w[1], "binary_little_endian") != 0 || strcmp(w[2], "1.0") != 0) {
				hsph__message(error, error_size, "%s: header line %d: format '%s': only binary_little_endian 1.0 is read",
				              path, lines + 1, n > 1 ? w[1] : "");
				return HSPH_ERROR_PARSE;
			}
			continue;
		}
		if (strcmp(w[0], "element") == 0 && n == 3) {
			char *end;
			unsigned long long count = strtoull(w[2], &end, 10);
			if (*end != '\0' || w[2][0] == '-' || count > size) { // every item takes a byte at least
				hsph__message(error, error_size, "%s: header line %d: element count '%s' is not possible in %zu bytes",
				              path, lines + 1, w[2], size);
				return HSPH_ERROR_PARSE;
			}
			if (strcmp(w[1], "vertex") == 0 && element == 0) {
				element = 1;
				h->vertices = count;
			} else if (strcmp(w[1], "face") == 0 && element == 1) {
				element = 2;
				h->faces = count;
			} else {
				hsph__message(error, error_size, "%s: header line %d: element '%s': only vertex, then face, are read",
				              path, lines + 1, w[1]);
				return HSPH_ERROR_PARSE;
			}
			continue;
		}
		if (strcmp(w[0], "property") == 0 && element == 1 && n == 3) {
			const ply_type *t = ply_find_type(w[1]);
			if (t == NULL) {
				hsph__message(error, error_size, "%s: header line %d: unknown type '%s'", path, lines + 1, w[1]);
				return HSPH_ERROR_PARSE;
			}
			for (int k = 0; k < 6; ++k)
				if (strcmp(w[2], names[k]) == 0 && h->offset[k] < 0 && t->is_float) {
					h->offset[k] = (int)h->stride;
					h->xyz_type[k] = t;
				}
			if (h->stride > 8 * PLY_MAX_PROPS) {
				hsph__message(error, error_size, "%s: header line %d: too many vertex properties", path, lines + 1);
				return HSPH_ERROR_PARSE;
			}
			h->stride += t->size;
			continue;
		}
		if (strcmp(w[0], "property") == 0 && element == 2 && n == 4 && strcmp(w[1], "list") == 0) {
			// w[2] is the count type, w[3] the index type; the name is the fifth word.
			char name[64] = "";
			if (sscanf(line, "%*s %*s %*s %*s %63s", name) != 1 || strcmp(name, "vertex_indices") != 0 ||
			    h->count_type != NULL) {
				hsph__message(error, error_size, "%s: header line %d: the face list must be one vertex_indices", path,
				              lines + 1);
				return HSPH_ERROR_PARSE;
			}
			h->count_type = ply_find_type(w[2]);
			h->index_type = ply_find_type(w[3]);
			if (h->count_type == NULL || h->index_type == NULL || h->count_type->is_float || h->index_type->is_float) {
				hsph__message(error, error_size, "%s: header line %d: vertex_indices needs integer types", path,
				              lines + 1);
				return HSPH_ERROR_PARSE;
			}
			continue;
		}
		hsph__message(error, error_size, "%s: header line %d: '%.60s' is not read here", path, lines + 1, line);
		return HSPH_ERROR_PARSE;
	}
	if (h->offset[0] < 0 || h->offset[1] < 0 || h->offset[2] < 0) {
		hsph__message(error, error_size, "%s: the vertices have no float x, y and z", path);
		return HSPH_ERROR_PARSE;
	}
	if (h->faces > 0 && h->count_type == NULL) {
		hsph__message(error, error_size, "%s: the faces have no vertex_indices list", path);
		return HSPH_ERROR_PARSE;
	}
	h->body = pos;
	return HSPH_OK;
}

hsph_result hsph_ply_read_surface(const char *path, hsph_surface_dump *dump, char *error, size_t error_size)
{
	if (path == NULL || dump == NULL) {
		hsph__message(error, error_size, "hsph_ply_read_surface: %s is NULL", path == NULL ? "path" : "dump");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(dump, 0, sizeof *dump);
	FILE *f = fopen(path, "rb");
	if (f == NULL) {
		hsph__message(error, error_size, "%s: cannot open: %s", path, strerror(errno));
		return HSPH_ERROR_IO;
	}
	// The size bounds every count, so it must be known: a regular file.
	long size = -1;
	if (fseek(f, 0, SEEK_END) == 0)
		size = ftell(f);
	if (size < 0 || fseek(f, 0, SEEK_SET) != 0) {
		hsph__message(error, error_size, "%s: not a regular file (its size cannot be read)", path);
		fclose(f);
		return HSPH_ERROR_IO;
	}
	unsigned char *buf = hsph__mem_alloc(size > 0 ? (size_t)size : 1);
	if (buf == NULL) {
		fclose(f);
		hsph__message(error, error_size, "%s: out of memory for %ld bytes", path, size);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	size_t got = fread(buf, 1, (size_t)size, f);
	int read_error = ferror(f) ? (errno ? errno : EIO) : 0;
	fclose(f);
	if (got != (size_t)size) {
		hsph__message(error, error_size, "%s: read error: %s", path, read_error ? strerror(read_error) : "short read");
		hsph__mem_free(buf);
		return HSPH_ERROR_IO;
	}
	ply_header h;
	hsph_result r = ply_parse_header(path, buf, (size_t)size, &h, error, error_size);
	size_t left = (size_t)size - (r == HSPH_OK ? h.body : 0);
	if (r == HSPH_OK && (h.stride == 0 || h.vertices > left / h.stride)) {
		hsph__message(error, error_size, "%s: %llu vertices of %u bytes do not fit in the %zu bytes after the header",
		              path, (unsigned long long)h.vertices, h.stride, left);
		r = HSPH_ERROR_PARSE;
	}
	size_t face_bytes = r == HSPH_OK && h.count_type ? h.count_type->size + 3 * h.index_type->size : 1;
	if (r == HSPH_OK && h.faces > (left - (size_t)h.vertices * h.stride) / face_bytes) {
		hsph__message(error, error_size, "%s: %llu triangles do not fit in the bytes after the vertices", path,
		              (unsigned long long)h.faces);
		r = HSPH_ERROR_PARSE;
	}
	float *pos = NULL, *nrm = NULL;
	uint32_t *tri = NULL;
	if (r == HSPH_OK) {
		pos = hsph__mem_calloc(3 * (size_t)h.vertices + 1, sizeof(float));
		nrm = hsph__mem_calloc(3 * (size_t)h.vertices + 1, sizeof(float));
		tri = hsph__mem_calloc(3 * (size_t)h.faces + 1, sizeof(uint32_t));
		if (pos == NULL || nrm == NULL || tri == NULL) {
			hsph__message(error, error_size, "%s: out of memory for %llu vertices and %llu triangles", path,
			              (unsigned long long)h.vertices, (unsigned long long)h.faces);
			r = HSPH_ERROR_OUT_OF_MEMORY;
		}
	}
	const unsigned char *p = buf + (r == HSPH_OK ? h.body : 0);
	for (uint64_t i = 0; i < h.vertices && r == HSPH_OK; ++i, p += h.stride)
		for (int k = 0; k < 6; ++k)
			if (h.offset[k] >= 0)
				(k < 3 ? pos : nrm)[3 * i + (uint64_t)(k % 3)] = (float)ply_decode(h.xyz_type[k], p + h.offset[k]);
	for (uint64_t t = 0; t < h.faces && r == HSPH_OK; ++t) {
		size_t at = (size_t)(p - buf);
		// A polygon of another size could be longer than the bound above: check before reading it.
		double count = ply_decode(h.count_type, p);
		if (count != 3.0) {
			hsph__message(error, error_size, "%s: byte %zu: face %llu has %g vertices: only triangles are read", path, at,
			              (unsigned long long)t, count);
			r = HSPH_ERROR_PARSE;
			break;
		}
		p += h.count_type->size;
		for (int k = 0; k < 3; ++k, p += h.index_type->size) {
			double v = ply_decode(h.index_type, p);
			if (!(v >= 0.0 && v < (double)h.vertices)) {
				hsph__message(error, error_size, "%s: byte %zu: face %llu: vertex %g is not below the vertex count %llu",
				              path, at, (unsigned long long)t, v, (unsigned long long)h.vertices);
				r = HSPH_ERROR_PARSE;
				break;
			}
			tri[3 * t + (uint64_t)k] = (uint32_t)v;
		}
	}
	hsph__mem_free(buf);
	if (r != HSPH_OK) {
		hsph__mem_free(pos);
		hsph__mem_free(nrm);
		hsph__mem_free(tri);
		return r;
	}
	dump->vertex_count = (size_t)h.vertices;
	dump->positions = pos;
	dump->normals = nrm;
	dump->triangle_count = (size_t)h.faces;
	dump->triangles = tri;
	return HSPH_OK;
}

void hsph_surface_dump_free(hsph_surface_dump *dump)
{
	if (dump == NULL)
		return;
	hsph__mem_free(dump->positions);
	hsph__mem_free(dump->normals);
	hsph__mem_free(dump->triangles);
	memset(dump, 0, sizeof *dump);
}
