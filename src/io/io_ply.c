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
