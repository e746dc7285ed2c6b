/// @file io.h
/// @brief Output formats: particle dumps (legacy VTK), step statistics (CSV) and free-surface meshes (PLY),
/// and the readers of the dumps and meshes (for renderers and tools).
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
HSPH_API hsph_result hsph_vtk_write_particles(const hsph_world *world, const char *path, char *error,
                                              size_t error_size);

/// Write tissue mesh `mesh` (mesh.h) as a legacy VTK UNSTRUCTURED_GRID file (binary, big-endian):
/// POINTS at the current positions (m), one tetrahedron cell (VTK type 10) per element, point arrays
/// `displacement` (position - rest position, m), `velocity` (m/s) and `fixed` (unsigned char, 1 for a
/// constrained node), and the simulated time in a FIELD array `TIME`. Uses only the public mesh view;
/// written to a temporary file beside `path` and renamed into place.
HSPH_API hsph_result hsph_vtk_write_mesh(const hsph_world *world, hsph_mesh_id mesh, const char *path, char *error,
                                         size_t error_size);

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

/// Free the arrays of a dump and zero it. NULL is a no-op.
HSPH_API void hsph_particle_dump_free(hsph_particle_dump *dump);

/// Read a tissue mesh written by hsph_vtk_write_mesh() (or any legacy binary VTK UNSTRUCTURED_GRID of
/// tetrahedra, VTK type 10, with float or double POINTS; 3.0 records or 5.x OFFSETS/CONNECTIVITY) into
/// `mesh`: the nodes at the positions of the file and the tetrahedra; point arrays are skipped. Free
/// with hsph_mesh_data_free(). `time` (may be NULL) gets the TIME field, 0 if absent. Errors name the
/// file and the byte offset; another cell type is refused by name.
HSPH_API hsph_result hsph_vtk_read_mesh(const char *path, hsph_mesh_data *mesh, double *time, char *error,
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
