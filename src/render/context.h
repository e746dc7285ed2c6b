// The renderer's off-screen OpenGL context, one back end per build (Makefile: RENDER=osmesa|egl):
// context_osmesa.c (OSMesa renders into memory we own) or context_egl.c (EGL on Mesa's surfaceless
// platform, a pbuffer, read back with glReadPixels: for distributions whose Mesa no longer ships
// OSMesa). Both give a legacy (compatibility) context: render.c draws with fixed-function GL 1.x.
#ifndef HSPH_RENDER_CONTEXT_H
#define HSPH_RENDER_CONTEXT_H

#include <stddef.h>
#include <stdint.h>

typedef struct render_context render_context;

// A context with an RGBA colour buffer and a 24-bit depth buffer of width x height, made current.
// NULL with a message in error[size] when the system cannot give one.
render_context *hsph__render_context_create(int width, int height, char *error, size_t size);
// Makes the context current on the calling thread (before each frame). 0 on failure.
int hsph__render_context_make_current(render_context *c);
// After a frame's glFinish(): its pixels, RGBA, rows bottom to top (OpenGL's order), owned by the
// context and valid until the next frame.
const uint8_t *hsph__render_context_pixels(render_context *c);
void hsph__render_context_destroy(render_context *c);
// "osmesa" or "egl": the back end this library was built with.
const char *hsph__render_context_backend(void);

#endif
