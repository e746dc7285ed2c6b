/// @file io.h
/// @brief Output formats: particle and mesh dumps (XML VTK .vtp/.vtu with a .pvd index, or legacy VTK),
/// step statistics (CSV) and free-surface meshes (PLY), and the readers of the dumps and meshes (for
/// renderers and tools).
///
/// The formats are documented in docs/output-formats.md. These functions use only the public
/// particle view; they can be called by a host between steps.
#ifndef HEMOSPH_IO_H
#define HEMOSPH_IO_H

#include "base.h"
#include "mesh.h"
#include "surface.h"
#include "types.h"

HSPH_C_BEGIN

/// Write the world's particles as a legacy VTK POLYDATA file (binary, big-endian), with point arrays
/// `velocity` (3 components), `density`, `pressure`, `id` and the simulated time in a FIELD array `TIME`.
/// An empty world gives `POINTS 0 float` alone (no empty VERTICES or POINT_DATA blocks).
/// @note Legacy files carry no time that viewers animate by, and meshio reads no POLYDATA:
/// hsph_vtp_write_particles() (with an hsph_series index) is the default of `hemosph run`.
HSPH_API hsph_result hsph_vtk_write_particles(const hsph_world *world, const char *path, char *error,
                                              size_t error_size);

/// Write tissue mesh `mesh` (mesh.h) as a legacy VTK UNSTRUCTURED_GRID file (binary, big-endian):
/// POINTS at the current positions (m), one tetrahedron cell (VTK type 10) per element, point arrays
/// `displacement` (position - rest position, m), `velocity` (m/s) and `fixed` (unsigned char, 1 for a
/// constrained node), and the simulated time in a FIELD array `TIME`. Uses only the public mesh view;
/// written to a temporary file beside `path` and renamed into place.
HSPH_API hsph_result hsph_vtk_write_mesh(const hsph_world *world, hsph_mesh_id mesh, const char *path, char *error,
                                         size_t error_size);

/// Write the world's particles as an XML VTK PolyData file (.vtp): one vertex cell per particle, point
/// arrays `velocity` (3 components, m/s), `density` (kg/m^3), `pressure` (Pa), `id` (UInt32) and `phase`
/// (UInt8), and the simulated time (s) in the Float64 field array `TimeValue`, which ParaView, VTK and
/// meshio read as the dataset's time. All arrays are appended raw binary, little-endian whatever the
/// host, each after a UInt64 byte count (docs/output-formats.md). An empty world gives a valid file with
/// no points. Written to a temporary file beside `path` and renamed into place.
HSPH_API hsph_result hsph_vtp_write_particles(const hsph_world *world, const char *path, char *error,
                                              size_t error_size);

/// The particles as hsph_vtp_write_particles() writes them, but as an XML VTK UnstructuredGrid (.vtu)
/// of VTK_VERTEX cells (type 1), one per particle: for readers with no PolyData reader, such as meshio
/// (and through it Blender add-ons and format converters). Same point arrays and `TimeValue`.
HSPH_API hsph_result hsph_vtu_write_particles(const hsph_world *world, const char *path, char *error,
                                              size_t error_size);

/// Write tissue mesh `mesh` (mesh.h) as an XML VTK UnstructuredGrid file (.vtu), encoded like
/// hsph_vtp_write_particles(): points at the current positions (m), one tetrahedron cell (VTK type 10)
/// per element, point arrays `displacement` (position - rest position, m), `velocity` (m/s) and `fixed`
/// (UInt8, 1 for a constrained node), and the simulated time in `TimeValue`. Uses only the public mesh
/// view; written to a temporary file beside `path` and renamed into place.
HSPH_API hsph_result hsph_vtu_write_mesh(const hsph_world *world, hsph_mesh_id mesh, const char *path, char *error,
                                         size_t error_size);

/// The index of a time series of files: ParaView's .pvd (a VTK XML Collection, for .vtp/.vtu files) or
/// its .series JSON (for legacy .vtk files, e.g. `particles.vtk.series`), listing each file with its
/// simulated time, so that a viewer animates in seconds rather than by file index.
typedef struct hsph_series hsph_series;

/// Create (replace) the index `path`, chosen by its ending: `.pvd` or `.series`. It is written at once
/// with no entries, and again, whole, after each hsph_series_add(), under a temporary name renamed
/// into place: a run stopped at any moment leaves a valid index of the files written until then.
HSPH_API hsph_result hsph_series_open(const char *path, hsph_series **out_series, char *error, size_t error_size);

/// Add one file at simulated time `time` (s, finite) and rewrite the index. `file` is written as given:
/// name it relative to the index's directory (viewers resolve it from there). On failure the index on
/// disk and in memory keeps the entries before this one.
HSPH_API hsph_result hsph_series_add(hsph_series *series, double time, const char *file, char *error,
                                     size_t error_size);

/// Entries added so far (0 for NULL).
HSPH_API size_t hsph_series_count(const hsph_series *series);

/// Free the index (the file stays as last written). NULL is a no-op.
HSPH_API void hsph_series_close(hsph_series *series);

/// Particles read back from a dump; every array is owned by the struct (free with hsph_particle_dump_free).
typedef struct hsph_particle_dump {
	size_t count;             ///< particles
	double time;              ///< s; the TIME field (0 if absent)
	float *x, *y, *z;         ///< m
	float *vx, *vy, *vz;      ///< m/s (zero if the file has no `velocity` array)
	float *density;           ///< kg/m^3 (zero if absent)
	float *pressure;          ///< Pa (zero if absent)
	uint32_t *id;             ///< (0..count-1 if absent)
} hsph_particle_dump;

/// Read a particle dump written by hsph_vtk_write_particles() (or any legacy binary VTK POLYDATA with
/// float POINTS). Errors name the file and the byte offset.
HSPH_API hsph_result hsph_vtk_read_particles(const char *path, hsph_particle_dump *dump, char *error,
                                             size_t error_size);

/// Read a particle dump written by hsph_vtp_write_particles() or hsph_vtu_write_particles(): XML VTK
/// PolyData or UnstructuredGrid (whose cells are not read) whose arrays are all
/// appended raw binary (either byte order, UInt32 or UInt64 headers, no compression), with Float32 or
/// Float64 points. The time is the `TimeValue` field (0 if absent); arrays it does not know (`phase`)
/// are skipped. Errors name the file and the byte offset.
HSPH_API hsph_result hsph_vtp_read_particles(const char *path, hsph_particle_dump *dump, char *error,
                                             size_t error_size);

/// Read a particle dump in either format, chosen by the file's first bytes: legacy VTK
/// (hsph_vtk_read_particles()) or XML (hsph_vtp_read_particles()).
HSPH_API hsph_result hsph_read_particles(const char *path, hsph_particle_dump *dump, char *error,
                                         size_t error_size);

/// Free the arrays of a dump and zero it. NULL is a no-op.
HSPH_API void hsph_particle_dump_free(hsph_particle_dump *dump);

/// Read a tissue mesh written by hsph_vtk_write_mesh() (or any legacy binary VTK UNSTRUCTURED_GRID of
/// tetrahedra, VTK type 10, with float or double POINTS; 3.0 records or 5.x OFFSETS/CONNECTIVITY) into
/// `mesh`: the nodes at the positions of the file and the tetrahedra; point arrays are skipped. Free
/// with hsph_mesh_data_free(). `time` (may be NULL) gets the TIME field, 0 if absent. Errors name the
/// file and the byte offset; another cell type is refused by name.
HSPH_API hsph_result hsph_vtk_read_mesh(const char *path, hsph_mesh_data *mesh, double *time, char *error,
                                        size_t error_size);

/// Read a tissue mesh written by hsph_vtu_write_mesh() (an XML VTK UnstructuredGrid of tetrahedra,
/// appended raw binary, the default mesh dump of `hemosph run`) into `mesh`, like hsph_vtk_read_mesh():
/// the nodes and the tetrahedra; point arrays are skipped. `time` (may be NULL) gets TimeValue, 0 if
/// absent. A cell other than a tetrahedron, an index past the nodes or a cut file is refused with the
/// file and the byte offset named. Free with hsph_mesh_data_free().
HSPH_API hsph_result hsph_vtu_read_mesh(const char *path, hsph_mesh_data *mesh, double *time, char *error,
                                        size_t error_size);

/// Writer of per-step statistics as CSV (one header line, then one row per step).
typedef struct hsph_stats_csv hsph_stats_csv;

/// Create (truncate) a CSV file and write its header.
HSPH_API hsph_result hsph_stats_csv_open(const char *path, hsph_stats_csv **out_writer, char *error,
                                         size_t error_size);

/// Append the statistics of one step.
HSPH_API hsph_result hsph_stats_csv_write(hsph_stats_csv *writer, const hsph_step_stats *stats);

/// Flush and close. NULL is a no-op. Returns HSPH_ERROR_IO if a write failed at any point.
HSPH_API hsph_result hsph_stats_csv_close(hsph_stats_csv *writer);

/// Write an extracted free surface (hsph_world_extract_surface()) as a binary little-endian PLY file:
/// `vertex` elements with float x y z (m) and nx ny nz (unit outward normal), `face` elements with a
/// `vertex_indices` list (uchar count 3, uint indices), counter-clockwise seen from outside. Written to
/// a temporary file beside `path` and renamed into place. ParaView, Blender and MeshLab read it.
HSPH_API hsph_result hsph_ply_write_surface(const hsph_surface *surface, const char *path, char *error,
                                            size_t error_size);

/// A triangle mesh read back from a PLY file; every array is owned by the struct (free with
/// hsph_surface_dump_free()). hsph_surface_view can point into it.
typedef struct hsph_surface_dump {
	size_t vertex_count;
	float *positions;         ///< 3 * vertex_count, m
	float *normals;           ///< 3 * vertex_count (zeros when the file has no nx ny nz)
	size_t triangle_count;
	uint32_t *triangles;      ///< 3 * triangle_count vertex indices
} hsph_surface_dump;

/// Read a free surface written by hsph_ply_write_surface(), or any binary little-endian PLY whose
/// vertices have float x y z (optional nx ny nz; other scalar properties are skipped) and whose faces
/// are triangles in a `vertex_indices` list. Errors name the file and the header line or byte.
HSPH_API hsph_result hsph_ply_read_surface(const char *path, hsph_surface_dump *dump, char *error,
                                           size_t error_size);

/// Free the arrays of a surface dump and zero it. NULL is a no-op.
HSPH_API void hsph_surface_dump_free(hsph_surface_dump *dump);

HSPH_C_END

#endif
