/// @file render.h
/// @brief Off-screen rendering with OSMesa (libhemosph_render): PPM snapshots of particles, the free
/// surface and tissue meshes. A separate library so that the core never depends on OpenGL: hosts that
/// render themselves link only libhemosph. It reads the core's public views and nothing private.
///
/// Link with `-lhemosph_render -lhemosph` (pkg-config `hemosph-render`). docs/rendering.md describes
/// what is drawn and how.
///
/// Threads: a renderer owns an OSMesa context, which is made current on the calling thread by each
/// draw call; use one renderer from one thread at a time (different renderers may run on different
/// threads). Rendering a world reads it: do not step that world during the call.
#ifndef HEMOSPH_RENDER_H
#define HEMOSPH_RENDER_H

#include "base.h"
#include "types.h"

HSPH_C_BEGIN

typedef struct hsph_renderer hsph_renderer;
struct hsph_surface_view;
struct hsph_mesh_view;

/// Everything one frame shows, as plain arrays (a host can fill it without a world; see
/// hsph_render_world() for the usual case). Any pointer may be NULL when its count is 0.
typedef struct hsph_render_scene {
	size_t particle_count;
	const float *x, *y, *z;      ///< m
	const float *vx, *vy, *vz;   ///< m/s (speed colouring); NULL: all at rest
	const uint8_t *phase;        ///< per particle, 0 = blood, 1 = saline (phase colouring); NULL: all 0
	float particle_radius;       ///< m; overrides the settings when > 0
	const struct hsph_surface_view *surface; ///< free surface, or NULL
	const struct hsph_mesh_view *meshes;     ///< tissue meshes
	size_t mesh_count;
	float domain_min[3], domain_max[3];      ///< m; the box outline and the automatic camera
	double time;                 ///< s; printed in the corner
} hsph_render_scene;

/// Is rendering available in this build? The render library always is; this answers for hosts that
/// load it optionally. Returns 1.
HSPH_API int hsph_render_available(void);

/// The off-screen OpenGL this render library was built on: "osmesa" or "egl" (Mesa's surfaceless EGL,
/// for systems without OSMesa; docs/rendering.md). A static string.
HSPH_API const char *hsph_render_backend(void);

/// Create a renderer for frames of settings->width x settings->height. HSPH_ERROR_INVALID_ARGUMENT for
/// bad settings (the message names the field), HSPH_ERROR_UNSUPPORTED when no OSMesa context can be made.
HSPH_API hsph_result hsph_renderer_create(const hsph_render_settings *settings, hsph_renderer **out_renderer,
                                          char *error, size_t error_size);

/// Free a renderer. NULL is a no-op.
HSPH_API void hsph_renderer_destroy(hsph_renderer *renderer);

/// Draw a frame into the renderer's image.
HSPH_API hsph_result hsph_render_draw(hsph_renderer *renderer, const hsph_render_scene *scene);

/// Draw a world's particles and meshes (and `surface` when not NULL) at the world's time.
HSPH_API hsph_result hsph_render_world(hsph_renderer *renderer, const hsph_world *world,
                                       const struct hsph_surface_view *surface);

/// The last frame: `width * height * 3` bytes of RGB, rows top to bottom; valid until the next draw.
HSPH_API const uint8_t *hsph_renderer_pixels(const hsph_renderer *renderer, int *width, int *height);

/// Write the last frame as a binary PPM (P6), through a temporary file renamed into place.
HSPH_API hsph_result hsph_renderer_write_ppm(const hsph_renderer *renderer, const char *path, char *error,
                                             size_t error_size);

/// The colour of speed `speed` on the ramp that ends at `speed_max`: red (0) through orange to yellow
/// (>= speed_max), RGB in [0, 1]. What the particles are painted with, for legends and tests.
HSPH_API void hsph_render_speed_color(float speed, float speed_max, float rgb[3]);

HSPH_C_END

#endif
