/// @file surface.h
/// @brief The free surface of the fluid: the iso-surface of the colour field (paper eq. 11,
/// c(x) = sum_j m_j / rho_j W_poly6(x - x_j)) by marching tetrahedra in the cubes of a lattice
/// (docs/surface.md), for hosts that render it themselves.
#ifndef HEMOSPH_SURFACE_H
#define HEMOSPH_SURFACE_H

#include "base.h"
#include "types.h"

HSPH_C_BEGIN

/// A triangle mesh owned by the library, reused from frame to frame (its buffers only grow).
typedef struct hsph_surface hsph_surface;

/// How to extract the surface. Initialise with hsph_surface_def_init(&def, sizeof def).
typedef struct hsph_surface_def {
	uint32_t struct_size;     ///< sizeof(hsph_surface_def) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_surface_def_init()
	float cell_fraction;      ///< lattice cell size as a fraction of the support h, [0.1, 1]; default 0.5.
	                          ///< Adjusted per axis to divide the domain exactly (docs/surface.md).
	float iso;                ///< iso value of the colour field, [0, 1); default 0: calibrated per world so
	                          ///< that a flat face of the rest lattice has its surface half a spacing beyond
	                          ///< the last particle layer (hsph_world_get_surface_iso() says the value).
	                          ///< The field is ~0.82 inside the fluid with the spiky density kernel, 1 with poly6.
} hsph_surface_def;

/// Read-only view of an extracted surface, valid until the next extraction into the same surface.
typedef struct hsph_surface_view {
	size_t vertex_count;
	const float *positions;   ///< 3 * vertex_count, m
	const float *normals;     ///< 3 * vertex_count unit outward normals (minus the colour-field gradient)
	size_t triangle_count;
	const uint32_t *triangles;///< 3 * triangle_count vertex indices, counter-clockwise seen from outside
} hsph_surface_view;

HSPH_API void hsph_surface_def_init(hsph_surface_def *def, size_t struct_size);

/// Create an empty surface. Free with hsph_surface_destroy().
HSPH_API hsph_result hsph_surface_create(hsph_surface **out_surface);

/// Free a surface. NULL is a no-op.
HSPH_API void hsph_surface_destroy(hsph_surface *surface);

/// Extract the fluid's free surface into `surface` (replacing what it held). Uses the densities of
/// the last step (a world that has not stepped yet uses the rest density). Deterministic: the same
/// particles give bitwise the same mesh for any thread count. The walls of the domain act as mirrors
/// for the colour field, and the surface closes along them exactly at the wall planes, so the mesh
/// is closed wherever the fluid touches a wall. Callback-safe.
HSPH_API hsph_result hsph_world_extract_surface(hsph_world *world, const hsph_surface_def *def,
                                                hsph_surface *surface);

/// The iso value that hsph_surface_def's default (iso = 0) uses for this world: the mean colour field
/// half a spacing above a flat face of the rest lattice, from the world's kernels and spacing.
HSPH_API hsph_result hsph_world_get_surface_iso(const hsph_world *world, float *out_iso);

/// View of the surface's vertices and triangles. @param view_size sizeof(hsph_surface_view).
HSPH_API hsph_result hsph_surface_get_view(const hsph_surface *surface, hsph_surface_view *view, size_t view_size);

HSPH_C_END

#endif
