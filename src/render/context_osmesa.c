// The OSMesa back end of the renderer's context (context.h): OSMesa draws straight into a buffer of
// ours, so the pixels need no read-back.
#include <GL/osmesa.h>

#include <stdio.h>
#include <stdlib.h>

#include "render/context.h"

struct render_context {
	OSMesaContext context;
	int width, height;
	uint8_t *rgba;
};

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
	c->context = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, NULL);
	if (c->context == NULL) {
		hsph__render_context_destroy(c);
		snprintf(error, size, "render: OSMesa could not create an RGBA context with a 24-bit depth buffer");
		return NULL;
	}
	if (!hsph__render_context_make_current(c)) {
		hsph__render_context_destroy(c);
		snprintf(error, size, "render: OSMesa refused a frame of %d x %d pixels", width, height);
		return NULL;
	}
	return c;
}

int hsph__render_context_make_current(render_context *c)
{
	return OSMesaMakeCurrent(c->context, c->rgba, GL_UNSIGNED_BYTE, c->width, c->height) ? 1 : 0;
}

const uint8_t *hsph__render_context_pixels(render_context *c)
{
	return c->rgba; // OSMesa's rows run bottom to top, as glReadPixels' do
}

void hsph__render_context_destroy(render_context *c)
{
	if (c == NULL)
		return;
	if (c->context)
		OSMesaDestroyContext(c->context);
	free(c->rgba);
	free(c);
}

const char *hsph__render_context_backend(void)
{
	return "osmesa";
}
