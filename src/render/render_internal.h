// State of a renderer, shared by the files of libhemosph_render (never by the core).
#ifndef HSPH_RENDER_INTERNAL_H
#define HSPH_RENDER_INTERNAL_H

#include <GL/gl.h>

#include "hemosph/hemosph.h"
#include "hemosph/render.h"
#include "render/context.h"

#if defined(__GNUC__)
#define HSPH_RENDER_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define HSPH_RENDER_PRINTF(f, a)
#endif

struct hsph_renderer {
	hsph_render_settings settings;
	int width, height;
	render_context *context; // the off-screen GL context of the build's back end (context.h)
	uint8_t *rgb;         // the finished image, rows top to bottom
	GLuint sphere_texture;
	// Vertex arrays of a frame, grown as needed and kept.
	size_t vertex_capacity;
	float *vertices, *normals, *colors, *texcoords;
};

// Particle colours by phase: blood, saline (colors.c).
extern const float hsph__render_phase_colors[2][3];
// Top of the speed colour ramp for a frame (render.c).
float hsph__render_frame_speed_max(const hsph_renderer *rd, const hsph_render_scene *scene);
// The simulated time and the colour legend, drawn into rd->rgb (legend.c).
void hsph__render_draw_legend(hsph_renderer *rd, const hsph_render_scene *scene, float speed_max);

#endif
