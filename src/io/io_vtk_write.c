// Particle and mesh dumps as legacy VTK POLYDATA / UNSTRUCTURED_GRID (binary, big-endian): the writers
// of hemosph/io.h (the reader is io_vtk_read.c).
//
// A format module: it sees the world only through the public API (hemosph.h), like any host.
// The layout is documented in docs/output-formats.md.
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
// Writer
// ---------------------------------------------------------------------------------------------

// The writer (io_file.h); values are converted to big-endian in its buffer.
#define OUT_BUFFER HSPH_IO_OUT_BUFFER
typedef hsph__io_out vtk_out;

static void put_be32(unsigned char *p, uint32_t u)
{
	p[0] = (unsigned char)(u >> 24);
	p[1] = (unsigned char)(u >> 16);
	p[2] = (unsigned char)(u >> 8);
	p[3] = (unsigned char)u;
}

// Interleave up to three float arrays (tuples of `ncomp`) as big-endian 32-bit words.
static void out_floats(vtk_out *o, size_t count, int ncomp, const float *a, const float *b, const float *c)
{
	const float *src[3] = { a, b, c };
	size_t per = OUT_BUFFER / (4 * (size_t)ncomp), i = 0;
	while (i < count && !o->err) {
		size_t n = count - i < per ? count - i : per;
		unsigned char *p = o->buf;
		for (size_t k = 0; k < n; ++k)
			for (int m = 0; m < ncomp; ++m, p += 4) {
				uint32_t u;
				memcpy(&u, &src[m][i + k], 4);
				put_be32(p, u);
			}
		hsph__io_out_bytes(o, o->buf, (size_t)(p - o->buf));
		i += n;
	}
}

// The positions, wrapped into the domain along its periodic axes (hsph_world_wrap_points: between
// list builds a particle may lie a little beyond a seam); on other axes the values as they are.
static void out_positions(vtk_out *o, const hsph_world *world, size_t count, const float *x, const float *y,
                          const float *z)
{
	float p[OUT_BUFFER / 12][3];
	const size_t per = sizeof p / sizeof p[0];
	size_t i = 0;
	while (i < count && !o->err) {
		size_t n = count - i < per ? count - i : per;
		for (size_t k = 0; k < n; ++k) {
			p[k][0] = x[i + k];
			p[k][1] = y[i + k];
			p[k][2] = z[i + k];
		}
		hsph_world_wrap_points(world, &p[0][0], n);
		for (size_t k = 0; k < n; ++k)
			for (int m = 0; m < 3; ++m) {
				uint32_t u;
				memcpy(&u, &p[k][m], 4);
				put_be32(o->buf + 12 * k + 4 * (size_t)m, u);
			}
		hsph__io_out_bytes(o, o->buf, 12 * n);
		i += n;
	}
}

static void out_u32(vtk_out *o, size_t count, const uint32_t *v)
{
	size_t per = OUT_BUFFER / 4, i = 0;
	while (i < count && !o->err) {
		size_t n = count - i < per ? count - i : per;
		for (size_t k = 0; k < n; ++k)
			put_be32(o->buf + 4 * k, v[i + k]);
		hsph__io_out_bytes(o, o->buf, 4 * n);
		i += n;
	}
}

// VERTICES: one cell per point, written as the pairs (1, i) of the 3.0 cell format.
static void out_vertices(vtk_out *o, size_t count)
{
	size_t per = OUT_BUFFER / 8, i = 0;
	while (i < count && !o->err) {
		size_t n = count - i < per ? count - i : per;
		for (size_t k = 0; k < n; ++k) {
			put_be32(o->buf + 8 * k, 1u);
			put_be32(o->buf + 8 * k + 4, (uint32_t)(i + k));
		}
		hsph__io_out_bytes(o, o->buf, 8 * n);
		i += n;
	}
}

static void out_double(vtk_out *o, double v)
{
	uint64_t u;
	memcpy(&u, &v, 8);
	unsigned char b[8];
	put_be32(b, (uint32_t)(u >> 32));
	put_be32(b + 4, (uint32_t)u);
	hsph__io_out_bytes(o, b, 8);
}

hsph_result hsph_vtk_write_particles(const hsph_world *world, const char *path, char *error, size_t error_size)
{
	if (path == NULL) {
		hsph__message(error, error_size, "hsph_vtk_write_particles: path is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	hsph_particle_view v;
	memset(&v, 0, sizeof v);
	if (hsph_world_get_particles(world, &v, sizeof v) != HSPH_OK) {
		hsph__message(error, error_size, "%s: invalid world handle", path);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	// The 3.0 cell format stores 2 N int32 values and the point indices as int32.
	if (v.count > (size_t)INT32_MAX / 2) {
		hsph__message(error, error_size, "%s: %zu particles do not fit the int32 indices of legacy VTK", path, v.count);
		return HSPH_ERROR_LIMIT;
	}
	double time = hsph_world_time(world);

	vtk_out *o;
	hsph_result opened = hsph__io_out_open(path, &o, error, error_size);
	if (opened != HSPH_OK)
		return opened;

	size_t n = v.count;
	hsph__io_out_text(o, "# vtk DataFile Version 3.0\n");
	// The title is for people; readers take the time from the TIME field below.
	hsph__io_out_text(o, "hemosph %s particles, time %.17g s\n", hsph_version_string(), time);
	hsph__io_out_text(o, "BINARY\nDATASET POLYDATA\n");
	hsph__io_out_text(o, "FIELD FieldData 1\nTIME 1 1 double\n");
	out_double(o, time);
	hsph__io_out_text(o, "\nPOINTS %zu float\n", n);
	out_positions(o, world, n, v.x, v.y, v.z);
	// An empty world: no VERTICES and no POINT_DATA, whose empty binary blocks some VTK versions
	// report as "Error reading vertices"; POINTS 0 alone is a valid empty dataset.
	if (n == 0)
		goto commit;
	hsph__io_out_text(o, "\nVERTICES %zu %zu\n", n, 2 * n);
	out_vertices(o, n);
	hsph__io_out_text(o, "\nPOINT_DATA %zu\nVECTORS velocity float\n", n);
	out_floats(o, n, 3, v.vx, v.vy, v.vz);
	hsph__io_out_text(o, "\nSCALARS density float 1\nLOOKUP_TABLE default\n");
	out_floats(o, n, 1, v.density, NULL, NULL);
	hsph__io_out_text(o, "\nSCALARS pressure float 1\nLOOKUP_TABLE default\n");
	out_floats(o, n, 1, v.pressure, NULL, NULL);
	hsph__io_out_text(o, "\nSCALARS id unsigned_int 1\nLOOKUP_TABLE default\n");
	out_u32(o, n, v.id);
commit:
	hsph__io_out_text(o, "\n");

	return hsph__io_out_close(o, path, error, error_size);
}

// Tissue meshes (mesh.h) as legacy VTK UNSTRUCTURED_GRID, binary big-endian like the particle dumps:
// POINTS (current positions), CELLS of 4 int32 node indices with CELL_TYPES 10 (VTK_TETRA), and
// point arrays `displacement` (position - rest position), `velocity` and `fixed`.
hsph_result hsph_vtk_write_mesh(const hsph_world *world, hsph_mesh_id mesh, const char *path, char *error,
                                size_t error_size)
{
	if (path == NULL) {
		hsph__message(error, error_size, "hsph_vtk_write_mesh: path is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	hsph_mesh_view v;
	memset(&v, 0, sizeof v);
	hsph_result vr = hsph_mesh_get_view(world, mesh, &v, sizeof v);
	if (vr != HSPH_OK) {
		hsph__message(error, error_size, "%s: %s", path,
		             vr == HSPH_ERROR_NOT_FOUND ? "no such mesh in this world" : "invalid world handle");
		return vr;
	}
	// Legacy VTK's CELLS size (5 int32 per tet) and point indices are int32.
	if (v.tet_count > (size_t)INT32_MAX / 5 || v.node_count > (size_t)INT32_MAX) {
		hsph__message(error, error_size, "%s: mesh %s is too large for the int32 indices of legacy VTK", path, v.name);
		return HSPH_ERROR_LIMIT;
	}
	const size_t n = v.node_count, t = v.tet_count;
	float *disp = hsph__mem_alloc((n > 0 ? 3 * n : 1) * sizeof *disp);
	if (disp == NULL) {
		hsph__message(error, error_size, "%s: out of memory", path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	vtk_out *o;
	hsph_result opened = hsph__io_out_open(path, &o, error, error_size);
	if (opened != HSPH_OK) {
		hsph__mem_free(disp);
		return opened;
	}
	for (size_t k = 0; k < 3 * n; ++k)
		disp[k] = v.positions[k] - v.rest_positions[k];
	double time = hsph_world_time(world);
	hsph__io_out_text(o, "# vtk DataFile Version 3.0\n");
	hsph__io_out_text(o, "hemosph %s mesh %s, time %.17g s\n", hsph_version_string(), v.name, time);
	hsph__io_out_text(o, "BINARY\nDATASET UNSTRUCTURED_GRID\n");
	hsph__io_out_text(o, "FIELD FieldData 1\nTIME 1 1 double\n");
	out_double(o, time);
	hsph__io_out_text(o, "\nPOINTS %zu float\n", n);
	out_floats(o, 3 * n, 1, v.positions, NULL, NULL);
	hsph__io_out_text(o, "\nCELLS %zu %zu\n", t, 5 * t);
	for (size_t c = 0; c < t && !o->err; ++c) {
		unsigned char cell[20];
		put_be32(cell, 4u);
		for (int a = 0; a < 4; ++a)
			put_be32(cell + 4 + 4 * a, v.tets[4 * c + (size_t)a]);
		hsph__io_out_bytes(o, cell, sizeof cell);
	}
	hsph__io_out_text(o, "\nCELL_TYPES %zu\n", t);
	for (size_t c = 0; c < t && !o->err; ++c) {
		unsigned char type[4];
		put_be32(type, 10u); // VTK_TETRA
		hsph__io_out_bytes(o, type, sizeof type);
	}
	hsph__io_out_text(o, "\nPOINT_DATA %zu\nVECTORS displacement float\n", n);
	out_floats(o, 3 * n, 1, disp, NULL, NULL);
	hsph__io_out_text(o, "\nVECTORS velocity float\n");
	out_floats(o, 3 * n, 1, v.velocities, NULL, NULL);
	hsph__io_out_text(o, "\nSCALARS fixed unsigned_char 1\nLOOKUP_TABLE default\n");
	hsph__io_out_bytes(o, v.fixed, n);
	hsph__io_out_text(o, "\n");
	hsph__mem_free(disp);

	return hsph__io_out_close(o, path, error, error_size);
}
