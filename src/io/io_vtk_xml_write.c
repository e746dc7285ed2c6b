// Particle and mesh dumps as XML VTK: PolyData (.vtp) for the particles (or an UnstructuredGrid of
// vertices, .vtu, for meshio), UnstructuredGrid (.vtu) for the tissue meshes; the writers
// hsph_vtp_write_particles(), hsph_vtu_write_particles() and hsph_vtu_write_mesh() of hemosph/io.h
// (the reader is io_vtk_xml_read.c, the legacy format io_vtk_write.c).
//
// A format module: it sees the world only through the public API, like any host. The layout is
// documented in docs/output-formats.md. Why XML and not only legacy VTK: meshio and other readers
// reject legacy POLYDATA, and legacy files carry no time that ParaView uses, while the XML readers
// take the time from the `TimeValue` field and a .pvd index (io_series.c) lists the files with it.
//
// Every array goes in one appended block of raw binary (`encoding="raw"`), little-endian whatever the
// host, each array preceded by a UInt64 byte count (`header_type="UInt64"`): the smallest files VTK,
// ParaView and meshio read without a decoder for base64 or zlib, and one that a reader can check
// against the file size before it allocates anything.
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <inttypes.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/hemosph.h"
#include "base/alloc.h"
#include "hemosph/io.h"
#include "hemosph/mesh.h"
#include "io/io_file.h"
#include "base/message.h"

#define PRINTF_LIKE HSPH_PRINTF_LIKE

// The writer (io_file.h); values are converted to little-endian in its buffer.
#define OUT_BUFFER HSPH_IO_OUT_BUFFER
typedef hsph__io_out xml_out;

static void put_le(unsigned char *p, uint64_t u, unsigned size)
{
	for (unsigned i = 0; i < size; ++i, u >>= 8)
		p[i] = (unsigned char)u;
}

// Where the values of one array come from; the writer never copies a whole array.
typedef enum src_kind {
	SRC_F32,       // float: a[0..2] are the component arrays of a 3-component tuple, or a[0] alone holds
	               // ncomp values per tuple, one after the other
	SRC_F32_DIFF,  // float: a[0][k] - a[1][k] (mesh displacement = position - rest position)
	SRC_U32,       // uint32_t from a[0]
	SRC_U32_TETS,  // connectivity: the uint32_t a[0] written as integers of value_size bytes
	SRC_U8,        // uint8_t from a[0]; a NULL a[0] gives zeros
	SRC_F64,       // the double `value`, once
	SRC_RANGE,     // integers start + k * step, of value_size bytes
	SRC_FILL       // the integer `start` in every value, of value_size bytes
} src_kind;

// The sections an array can be in, in the order VTK's XML format has them in a Piece.
typedef enum xml_section { SEC_FIELD, SEC_POINT_DATA, SEC_POINTS, SEC_VERTS, SEC_CELLS } xml_section;

typedef struct xml_array {
	xml_section section;
	const char *name;
	const char *type;         // the XML type name: Float32, Float64, UInt8, UInt32, Int32, Int64
	unsigned value_size;      // bytes per value
	unsigned ncomp;           // components per tuple
	size_t tuples;
	src_kind kind;
	const void *a[3];
	double value;             // SRC_F64
	uint64_t start, step;     // SRC_RANGE, SRC_FILL
} xml_array;

static uint64_t array_bytes(const xml_array *a)
{
	return (uint64_t)a->tuples * a->ncomp * a->value_size;
}

// Value number v (tuple v / ncomp, component v % ncomp) of an array, as the bits to store.
static uint64_t array_value(const xml_array *a, size_t v)
{
	uint32_t w;
	float f;
	switch (a->kind) {
	case SRC_F32:
		if (a->a[1] != NULL)
			f = ((const float *)a->a[v % 3])[v / 3];
		else
			f = ((const float *)a->a[0])[v];
		memcpy(&w, &f, 4);
		return w;
	case SRC_F32_DIFF:
		f = ((const float *)a->a[0])[v] - ((const float *)a->a[1])[v];
		memcpy(&w, &f, 4);
		return w;
	case SRC_U32:
	case SRC_U32_TETS:
		return ((const uint32_t *)a->a[0])[v];
	case SRC_U8:
		return a->a[0] != NULL ? ((const uint8_t *)a->a[0])[v] : 0u;
	case SRC_F64: {
		uint64_t u;
		memcpy(&u, &a->value, 8);
		return u;
	}
	case SRC_RANGE:
		return a->start + (uint64_t)v * a->step;
	case SRC_FILL:
		return a->start;
	}
	return 0;
}

// One array's block of the appended data: its byte count, then its values.
static void out_array_data(xml_out *o, const xml_array *a)
{
	unsigned char head[8];
	put_le(head, array_bytes(a), 8);
	hsph__io_out_bytes(o, head, 8);
	size_t total = a->tuples * a->ncomp, per = OUT_BUFFER / a->value_size, v = 0;
	while (v < total && !o->err) {
		size_t n = total - v < per ? total - v : per;
		for (size_t k = 0; k < n; ++k)
			put_le(o->buf + k * a->value_size, array_value(a, v + k), a->value_size);
		hsph__io_out_bytes(o, o->buf, n * a->value_size);
		v += n;
	}
}

static const char *const section_tag[] = {
	[SEC_FIELD] = "FieldData", [SEC_POINT_DATA] = "PointData", [SEC_POINTS] = "Points",
	[SEC_VERTS] = "Verts",     [SEC_CELLS] = "Cells",
};

// The whole file: the header that lists every array with its offset in the appended data, then the
// data. `dataset` is PolyData or UnstructuredGrid, `piece` the attributes of its Piece element and
// `point_data` those of its PointData element (the default Scalars and Vectors). Arrays come sorted by
// section, the field data first (it belongs to the dataset, not to the Piece).
static void out_file(xml_out *o, const char *dataset, const char *comment, const char *piece,
                     const char *point_data, const xml_array *arr, size_t count)
{
	hsph__io_out_text(o, "<?xml version=\"1.0\"?>\n");
	// For people; readers take the time from TimeValue.
	hsph__io_out_text(o, "<!-- %s -->\n", comment);
	hsph__io_out_text(o, "<VTKFile type=\"%s\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n", dataset);
	hsph__io_out_text(o, "  <%s>\n", dataset);
	uint64_t offset = 0;
	int open = -1, in_piece = 0;
	for (size_t k = 0; k < count; ++k) {
		const xml_array *a = &arr[k];
		if ((int)a->section != open) {
			const char *indent = in_piece ? "      " : "    ";
			if (open >= 0)
				hsph__io_out_text(o, "%s</%s>\n", indent, section_tag[open]);
			if (a->section != SEC_FIELD && !in_piece) {
				hsph__io_out_text(o, "    <Piece %s>\n", piece);
				in_piece = 1;
			}
			indent = in_piece ? "      " : "    ";
			hsph__io_out_text(o, "%s<%s%s%s>\n", indent, section_tag[a->section], a->section == SEC_POINT_DATA ? " " : "",
			         a->section == SEC_POINT_DATA ? point_data : "");
			open = (int)a->section;
		}
		hsph__io_out_text(o, "%s<DataArray type=\"%s\" Name=\"%s\"", in_piece ? "        " : "      ", a->type, a->name);
		if (a->ncomp != 1)
			hsph__io_out_text(o, " NumberOfComponents=\"%u\"", a->ncomp);
		if (a->section == SEC_FIELD)
			hsph__io_out_text(o, " NumberOfTuples=\"%zu\"", a->tuples);
		hsph__io_out_text(o, " format=\"appended\" offset=\"%" PRIu64 "\"/>\n", offset);
		offset += 8 + array_bytes(a);
	}
	if (open >= 0)
		hsph__io_out_text(o, "%s</%s>\n", in_piece ? "      " : "    ", section_tag[open]);
	if (in_piece)
		hsph__io_out_text(o, "    </Piece>\n");
	hsph__io_out_text(o, "  </%s>\n", dataset);
	// The data starts after the underscore; the newline after it is where meshio looks for the end.
	hsph__io_out_text(o, "  <AppendedData encoding=\"raw\">\n   _");
	for (size_t k = 0; k < count; ++k)
		out_array_data(o, &arr[k]);
	hsph__io_out_text(o, "\n  </AppendedData>\n</VTKFile>\n");
}

// Open the temporary file, write, commit: the part both writers share.
static hsph_result write_xml_file(const char *path, const char *dataset, const char *comment, const char *piece,
                                  const char *point_data, const xml_array *arr, size_t count, char *error,
                                  size_t error_size)
{
	xml_out *o;
	hsph_result opened = hsph__io_out_open(path, &o, error, error_size);
	if (opened != HSPH_OK)
		return opened;
	out_file(o, dataset, comment, piece, point_data, arr, count);
	return hsph__io_out_close(o, path, error, error_size);
}

// Cell indices and offsets: Int32 while they fit (half the bytes), Int64 beyond.
static void index_type(uint64_t largest, const char **type, unsigned *size)
{
	int wide = largest > (uint64_t)INT32_MAX;
	*type = wide ? "Int64" : "Int32";
	*size = wide ? 8u : 4u;
}

// The particles as PolyData with one vertex cell each (.vtp), or as an UnstructuredGrid of VTK_VERTEX
// cells (.vtu) for readers that have no PolyData reader (meshio): the same point data either way.
static hsph_result write_particles(const hsph_world *world, const char *path, int unstructured, char *error,
                                   size_t error_size)
{
	if (path == NULL) {
		hsph__message(error, error_size, "%s: path is NULL",
		              unstructured ? "hsph_vtu_write_particles" : "hsph_vtp_write_particles");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	hsph_particle_view v;
	memset(&v, 0, sizeof v);
	if (hsph_world_get_particles(world, &v, sizeof v) != HSPH_OK) {
		hsph__message(error, error_size, "%s: invalid world handle", path);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	const size_t n = v.count;
	const double time = hsph_world_time(world);
	const char *itype;
	unsigned isize;
	index_type(n, &itype, &isize);
	// Point data as in the legacy dump, plus the phase (which liquid).
	const xml_array arr[] = {
		{ SEC_FIELD, "TimeValue", "Float64", 8, 1, 1, SRC_F64, { NULL, NULL, NULL }, time, 0, 0 },
		{ SEC_POINT_DATA, "velocity", "Float32", 4, 3, n, SRC_F32, { v.vx, v.vy, v.vz }, 0, 0, 0 },
		{ SEC_POINT_DATA, "density", "Float32", 4, 1, n, SRC_F32, { v.density, NULL, NULL }, 0, 0, 0 },
		{ SEC_POINT_DATA, "pressure", "Float32", 4, 1, n, SRC_F32, { v.pressure, NULL, NULL }, 0, 0, 0 },
		{ SEC_POINT_DATA, "id", "UInt32", 4, 1, n, SRC_U32, { v.id, NULL, NULL }, 0, 0, 0 },
		{ SEC_POINT_DATA, "phase", "UInt8", 1, 1, n, SRC_U8, { v.phase, NULL, NULL }, 0, 0, 0 },
		{ SEC_POINTS, "Points", "Float32", 4, 3, n, SRC_F32, { v.x, v.y, v.z }, 0, 0, 0 },
		// One vertex cell per particle, so that ParaView draws the points without a filter.
		{ unstructured ? SEC_CELLS : SEC_VERTS, "connectivity", itype, isize, 1, n, SRC_RANGE, { NULL, NULL, NULL },
		  0, 0, 1 },
		{ unstructured ? SEC_CELLS : SEC_VERTS, "offsets", itype, isize, 1, n, SRC_RANGE, { NULL, NULL, NULL }, 0, 1,
		  1 },
		{ SEC_CELLS, "types", "UInt8", 1, 1, n, SRC_FILL, { NULL, NULL, NULL }, 0, 1, 0 }, // VTK_VERTEX
	};
	char piece[160], comment[160];
	if (unstructured)
		snprintf(piece, sizeof piece, "NumberOfPoints=\"%zu\" NumberOfCells=\"%zu\"", n, n);
	else
		snprintf(piece, sizeof piece,
		         "NumberOfPoints=\"%zu\" NumberOfVerts=\"%zu\" NumberOfLines=\"0\" NumberOfStrips=\"0\" "
		         "NumberOfPolys=\"0\"",
		         n, n);
	char t[40];
	hsph__io_format_double(t, sizeof t, time);
	snprintf(comment, sizeof comment, "hemosph %s particles, time %s s", hsph_version_string(), t);
	// PolyData has no cell types: its arrays end before `types`.
	size_t count = sizeof arr / sizeof arr[0] - (unstructured ? 0 : 1);
	return write_xml_file(path, unstructured ? "UnstructuredGrid" : "PolyData", comment, piece,
	                      "Scalars=\"density\" Vectors=\"velocity\"", arr, count, error, error_size);
}

hsph_result hsph_vtp_write_particles(const hsph_world *world, const char *path, char *error, size_t error_size)
{
	return write_particles(world, path, 0, error, error_size);
}

hsph_result hsph_vtu_write_particles(const hsph_world *world, const char *path, char *error, size_t error_size)
{
	return write_particles(world, path, 1, error, error_size);
}

hsph_result hsph_vtu_write_mesh(const hsph_world *world, hsph_mesh_id mesh, const char *path, char *error,
                                size_t error_size)
{
	if (path == NULL) {
		hsph__message(error, error_size, "hsph_vtu_write_mesh: path is NULL");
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
	const size_t n = v.node_count, t = v.tet_count;
	if (t > SIZE_MAX / 4) {
		hsph__message(error, error_size, "%s: mesh %s: %zu tetrahedra overflow the connectivity", path, v.name, t);
		return HSPH_ERROR_LIMIT;
	}
	const double time = hsph_world_time(world);
	const char *itype;
	unsigned isize;
	index_type(4 * (uint64_t)t > n ? 4 * (uint64_t)t : n, &itype, &isize);
	const xml_array arr[] = {
		{ SEC_FIELD, "TimeValue", "Float64", 8, 1, 1, SRC_F64, { NULL, NULL, NULL }, time, 0, 0 },
		{ SEC_POINT_DATA, "displacement", "Float32", 4, 3, n, SRC_F32_DIFF, { v.positions, v.rest_positions, NULL }, 0,
		  0, 0 },
		{ SEC_POINT_DATA, "velocity", "Float32", 4, 3, n, SRC_F32, { v.velocities, NULL, NULL }, 0, 0, 0 },
		{ SEC_POINT_DATA, "fixed", "UInt8", 1, 1, n, SRC_U8, { v.fixed, NULL, NULL }, 0, 0, 0 },
		{ SEC_POINTS, "Points", "Float32", 4, 3, n, SRC_F32, { v.positions, NULL, NULL }, 0, 0, 0 },
		{ SEC_CELLS, "connectivity", itype, isize, 1, 4 * t, SRC_U32_TETS, { v.tets, NULL, NULL }, 0, 0, 0 },
		{ SEC_CELLS, "offsets", itype, isize, 1, t, SRC_RANGE, { NULL, NULL, NULL }, 0, 4, 4 },
		{ SEC_CELLS, "types", "UInt8", 1, 1, t, SRC_FILL, { NULL, NULL, NULL }, 0, 10, 0 }, // VTK_TETRA
	};
	char piece[96], comment[200];
	snprintf(piece, sizeof piece, "NumberOfPoints=\"%zu\" NumberOfCells=\"%zu\"", n, t);
	char tt[40];
	hsph__io_format_double(tt, sizeof tt, time);
	// Mesh names are [A-Za-z0-9_-] (scene files), but a host may name a mesh anything: only a name
	// that cannot end the comment goes into it.
	const char *name = v.name != NULL && strstr(v.name, "--") == NULL && strlen(v.name) < 80 ? v.name : "";
	snprintf(comment, sizeof comment, "hemosph %s mesh %s, time %s s", hsph_version_string(), name, tt);
	return write_xml_file(path, "UnstructuredGrid", comment, piece, "Vectors=\"displacement\"", arr,
	                      sizeof arr / sizeof arr[0], error, error_size);
}
