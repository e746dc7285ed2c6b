// The EGL back end of the renderer's context (context.h), for systems whose Mesa has no OSMesa (it was
// dropped in Mesa 25): Mesa's surfaceless platform (EGL_MESA_platform_surfaceless: no display, no
// GPU needed, llvmpipe), a pbuffer of the frame's size, desktop OpenGL with a legacy context (no
// version asked for, so the fixed-function pipeline render.c uses is there), and glReadPixels after
// each frame.
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/gl.h>

#include <stdio.h>
#include <stdlib.h>

#include "render/context.h"

struct render_context {
	EGLDisplay display;
	EGLSurface surface;
	EGLContext context;
	int width, height;
	uint8_t *rgba;
};

// The surfaceless display, through eglGetPlatformDisplayEXT (EGL_EXT_platform_base), which Mesa has
// had longer than EGL 1.5's eglGetPlatformDisplay.
static EGLDisplay surfaceless_display(void)
{
	PFNEGLGETPLATFORMDISPLAYEXTPROC get_display =
	    (PFNEGLGETPLATFORMDISPLAYEXTPROC)eglGetProcAddress("eglGetPlatformDisplayEXT");
	if (get_display == NULL)
		return EGL_NO_DISPLAY;
	return get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, NULL);
}

render_context *hsph__render_context_create(int width, int height, char *error, size_t size)
{
	render_context *c = calloc(1, sizeof *c);
	uint8_t *rgba = malloc(4 * (size_t)width * (size_t)height);
	if (c == NULL || rgba == NULL) {
		free(c);
		free(rgba);
		snprintf(error, size, "render: out of memory for a frame of %d x %d pixels", width, height);
		return NULL;
	}
	c->width = width;
	c->height = height;
	c->rgba = rgba;
	c->surface = EGL_NO_SURFACE;
	c->context = EGL_NO_CONTEXT;
	c->display = surfaceless_display();
	EGLint major = 0, minor = 0;
	if (c->display == EGL_NO_DISPLAY || !eglInitialize(c->display, &major, &minor)) {
		c->display = EGL_NO_DISPLAY;
		hsph__render_context_destroy(c);
		snprintf(error, size, "render: EGL has no surfaceless display (EGL_MESA_platform_surfaceless; error 0x%x)",
		         (unsigned)eglGetError());
		return NULL;
	}
	const EGLint config_attributes[] = { EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8,
		                             EGL_BLUE_SIZE, 8, EGL_ALPHA_SIZE, 8, EGL_DEPTH_SIZE, 24,
		                             EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE };
	EGLConfig config;
	EGLint configs = 0;
	if (!eglChooseConfig(c->display, config_attributes, &config, 1, &configs) || configs < 1) {
		hsph__render_context_destroy(c);
		snprintf(error, size, "render: EGL has no RGBA8 pbuffer configuration with a 24-bit depth buffer for OpenGL");
		return NULL;
	}
	const EGLint pbuffer_attributes[] = { EGL_WIDTH, width, EGL_HEIGHT, height, EGL_NONE };
	c->surface = eglCreatePbufferSurface(c->display, config, pbuffer_attributes);
	if (c->surface == EGL_NO_SURFACE || !eglBindAPI(EGL_OPENGL_API)) {
		hsph__render_context_destroy(c);
		snprintf(error, size, "render: EGL refused a pbuffer of %d x %d pixels for OpenGL (error 0x%x)", width, height,
		         (unsigned)eglGetError());
		return NULL;
	}
	c->context = eglCreateContext(c->display, config, EGL_NO_CONTEXT, NULL);
	if (c->context == EGL_NO_CONTEXT || !hsph__render_context_make_current(c)) {
		hsph__render_context_destroy(c);
		snprintf(error, size, "render: EGL could not create an OpenGL context (error 0x%x)", (unsigned)eglGetError());
		return NULL;
	}
	return c;
}

int hsph__render_context_make_current(render_context *c)
{
	return eglMakeCurrent(c->display, c->surface, c->surface, c->context) ? 1 : 0;
}

const uint8_t *hsph__render_context_pixels(render_context *c)
{
	glPixelStorei(GL_PACK_ALIGNMENT, 1);
	glReadPixels(0, 0, c->width, c->height, GL_RGBA, GL_UNSIGNED_BYTE, c->rgba); // rows bottom to top
	return c->rgba;
}

void hsph__render_context_destroy(render_context *c)
{
	if (c == NULL)
		return;
	if (c->display != EGL_NO_DISPLAY) {
		eglMakeCurrent(c->display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
		if (c->context != EGL_NO_CONTEXT)
			eglDestroyContext(c->display, c->context);
		if (c->surface != EGL_NO_SURFACE)
			eglDestroySurface(c->display, c->surface);
		// The display is not terminated: EGL displays are per process and shared by every renderer of
		// it (eglTerminate would pull the display from under another renderer's context).
	}
	free(c->rgba);
	free(c);
}

const char *hsph__render_context_backend(void)
{
	return "egl";
}
