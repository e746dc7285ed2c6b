// The off-screen renderer (hemosph/render.h, docs/rendering.md), on OSMesa or EGL (context.h).
// Fixed-function OpenGL 1.x, which every Mesa build has: particles are camera-facing quads textured with a lit sphere (impostors: one quad
// per particle instead of ~100 triangles, so 30k particles cost what 60k triangles do), the free
// surface and the tissue are lit triangle meshes, the box is lines, and text is drawn on the CPU after
// read-back (overlay.c).
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/mesh.h"
#include "hemosph/render.h"
#include "hemosph/surface.h"
#include "render/overlay.h"
#include "render/render_internal.h"

#define SPHERE_TEXTURE_SIZE 64

static void set_error(char *error, size_t size, const char *fmt, ...) HSPH_RENDER_PRINTF(3, 4);
static void set_error(char *error, size_t size, const char *fmt, ...)
{
	if (error && size) {
		va_list ap;
		va_start(ap, fmt);
		vsnprintf(error, size, fmt, ap);
		va_end(ap);
	}
}

int hsph_render_available(void)
{
	return 1;
}

const char *hsph_render_backend(void)
{
	return hsph__render_context_backend();
}

static int finite3(const float v[3])
{
	return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

// Checks every field a frame depends on; the message names the field and its value.
// A value against the library's range table (hsph_param_get_info, the one place the ranges are
// written): 1 if accepted, else 0 with a message naming the setting, the value and the range.
static int in_range(hsph_param param, double value, char *error, size_t size)
{
	hsph_param_info info;
	uint32_t flags = 0;
	if (hsph_param_get_info(param, &info) != HSPH_OK || hsph_param_get_flags(param, &flags) != HSPH_OK)
		return 1;
	int low_ok = flags & HSPH_PARAM_MIN_OPEN ? value > info.min : value >= info.min;
	int high_ok = flags & HSPH_PARAM_MAX_OPEN ? value < info.max : value <= info.max;
	if (low_ok && high_ok) // false for NaN
		return 1;
	set_error(error, size, "render settings: %s = %g %s is outside the accepted range %c%g, %g%c", info.name, value,
	          info.unit, flags & HSPH_PARAM_MIN_OPEN ? '(' : '[', info.min, info.max,
	          flags & HSPH_PARAM_MAX_OPEN ? ')' : ']');
	return 0;
}

static hsph_result check_settings(const hsph_render_settings *s, char *error, size_t size)
{
	if (s == NULL || s->struct_size < offsetof(hsph_render_settings, eye)) {
		set_error(error, size, "render settings: not initialised (struct_size %u); call hsph_render_settings_init()",
		          s ? (unsigned)s->struct_size : 0u);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	static const struct {
		hsph_param param;
		size_t offset;
		int is_int;
	} ranged[] = {
		{ HSPH_PARAM_RENDER_WIDTH, offsetof(hsph_render_settings, width), 1 },
		{ HSPH_PARAM_RENDER_HEIGHT, offsetof(hsph_render_settings, height), 1 },
		{ HSPH_PARAM_RENDER_FOV, offsetof(hsph_render_settings, fov), 0 },
		{ HSPH_PARAM_RENDER_AMBIENT, offsetof(hsph_render_settings, ambient), 0 },
		{ HSPH_PARAM_RENDER_MESH_OPACITY, offsetof(hsph_render_settings, mesh_opacity), 0 },
		{ HSPH_PARAM_RENDER_SPEED_MAX, offsetof(hsph_render_settings, speed_max), 0 },
		{ HSPH_PARAM_RENDER_PARTICLE_RADIUS, offsetof(hsph_render_settings, particle_radius), 0 },
	};
	for (size_t k = 0; k < sizeof ranged / sizeof ranged[0]; ++k) {
		const char *field = (const char *)s + ranged[k].offset;
		double value = ranged[k].is_int ? (double)*(const int *)(const void *)field : (double)*(const float *)(const void *)field;
		if (!in_range(ranged[k].param, value, error, size))
			return HSPH_ERROR_INVALID_ARGUMENT;
	}
	const char *bad = NULL;
	double value = 0.0;
	if (!finite3(s->eye) || !finite3(s->target) || !finite3(s->up) || !finite3(s->background) ||
	    !finite3(s->light_direction))
		bad = "eye, target, up, background or light_direction (not finite)", value = NAN;
	else if (s->color_by != HSPH_RENDER_COLOR_SPEED && s->color_by != HSPH_RENDER_COLOR_PHASE)
		bad = "color_by (0 speed, 1 phase)", value = s->color_by;
	if (bad) {
		set_error(error, size, "render settings: %s is %g", bad, value);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	return HSPH_OK;
}

// A lit unit sphere seen from the front, as luminance with an alpha mask: the particle colour
// multiplies it (GL_MODULATE). The light direction is in camera space, so the texture never changes
// with the view.
static void make_sphere_texture(const hsph_render_settings *s, uint8_t *texels)
{
	float l[3] = { s->light_direction[0], s->light_direction[1], s->light_direction[2] };
	float len = sqrtf(l[0] * l[0] + l[1] * l[1] + l[2] * l[2]);
	for (int a = 0; a < 3; ++a)
		l[a] = len > 0.0f ? l[a] / len : (a == 2 ? 1.0f : 0.0f);
	for (int j = 0; j < SPHERE_TEXTURE_SIZE; ++j) {
		for (int i = 0; i < SPHERE_TEXTURE_SIZE; ++i) {
			float u = (2.0f * (float)i + 1.0f) / SPHERE_TEXTURE_SIZE - 1.0f;
			float v = (2.0f * (float)j + 1.0f) / SPHERE_TEXTURE_SIZE - 1.0f;
			float r2 = u * u + v * v;
			uint8_t *t = texels + 4 * (j * SPHERE_TEXTURE_SIZE + i);
			if (r2 > 1.0f) {
				t[0] = t[1] = t[2] = t[3] = 0;
				continue;
			}
			float nz = sqrtf(1.0f - r2);
			float diffuse = u * l[0] + v * l[1] + nz * l[2];
			float shade = s->ambient + (1.0f - s->ambient) * (diffuse > 0.0f ? diffuse : 0.0f);
			uint8_t b = (uint8_t)(255.0f * (shade > 1.0f ? 1.0f : shade) + 0.5f);
			t[0] = t[1] = t[2] = b;
			t[3] = 255;
		}
	}
}

hsph_result hsph_renderer_create(const hsph_render_settings *settings, hsph_renderer **out, char *error, size_t size)
{
	if (out == NULL) {
		set_error(error, size, "hsph_renderer_create: out_renderer is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	*out = NULL;
	hsph_result r = check_settings(settings, error, size);
	if (r != HSPH_OK)
		return r;
	hsph_renderer *rd = calloc(1, sizeof *rd);
	if (rd == NULL)
		return HSPH_ERROR_OUT_OF_MEMORY;
	hsph_render_settings_init(&rd->settings, sizeof rd->settings);
	memcpy(&rd->settings, settings, settings->struct_size < sizeof rd->settings ? settings->struct_size
	                                                                              : sizeof rd->settings);
	rd->settings.struct_size = sizeof rd->settings;
	rd->width = settings->width;
	rd->height = settings->height;
	size_t pixels = (size_t)rd->width * (size_t)rd->height;
	rd->rgb = calloc(3, pixels);
	if (rd->rgb == NULL) {
		hsph_renderer_destroy(rd);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	rd->context = hsph__render_context_create(rd->width, rd->height, error, size);
	if (rd->context == NULL) {
		hsph_renderer_destroy(rd);
		return HSPH_ERROR_UNSUPPORTED;
	}
	uint8_t texels[4 * SPHERE_TEXTURE_SIZE * SPHERE_TEXTURE_SIZE];
	make_sphere_texture(&rd->settings, texels);
	glGenTextures(1, &rd->sphere_texture);
	glBindTexture(GL_TEXTURE_2D, rd->sphere_texture);
	glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
	glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
	glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP);
	glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP);
	glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA, SPHERE_TEXTURE_SIZE, SPHERE_TEXTURE_SIZE, 0, GL_RGBA, GL_UNSIGNED_BYTE,
	             texels);
	*out = rd;
	return HSPH_OK;
}

void hsph_renderer_destroy(hsph_renderer *rd)
{
	if (rd == NULL)
		return;
	hsph__render_context_destroy(rd->context);
	free(rd->rgb);
	free(rd->vertices);
	free(rd->colors);
	free(rd->texcoords);
	free(rd->normals);
	free(rd);
}

static int grow(void **p, size_t *capacity, size_t needed, size_t elem)
{
	if (needed <= *capacity)
		return 1;
	size_t cap = *capacity ? *capacity : 1024;
	while (cap < needed)
		cap *= 2;
	if (cap > SIZE_MAX / elem)
		return 0;
	void *q = realloc(*p, cap * elem);
	if (q == NULL)
		return 0;
	*p = q;
	*capacity = cap;
	return 1;
}

// Work arrays of a frame: vertices/normals 3 floats, colours 4 floats, texcoords 2 floats per vertex.
static int reserve_vertices(hsph_renderer *rd, size_t count)
{
	size_t c1 = rd->vertex_capacity, c2 = rd->vertex_capacity, c3 = rd->vertex_capacity,
	       c4 = rd->vertex_capacity;
	int ok = grow((void **)&rd->vertices, &c1, count, 3 * sizeof(float)) &&
	         grow((void **)&rd->normals, &c2, count, 3 * sizeof(float)) &&
	         grow((void **)&rd->colors, &c3, count, 4 * sizeof(float)) &&
	         grow((void **)&rd->texcoords, &c4, count, 2 * sizeof(float));
	if (ok)
		rd->vertex_capacity = c1;
	return ok;
}

static void normalize3(float v[3])
{
	float l = sqrtf(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
	if (l > 0.0f)
		for (int a = 0; a < 3; ++a)
			v[a] /= l;
}

static void cross3(const float a[3], const float b[3], float out[3])
{
	out[0] = a[1] * b[2] - a[2] * b[1];
	out[1] = a[2] * b[0] - a[0] * b[2];
	out[2] = a[0] * b[1] - a[1] * b[0];
}

// The camera of a frame: eye, target and an orthonormal basis (right, up, back = towards the eye).
typedef struct camera {
	float eye[3], target[3];
	float right[3], up[3], back[3];
	float near_plane, far_plane;
} camera;

static void frame_camera(const hsph_render_settings *s, const hsph_render_scene *scene, camera *c)
{
	float centre[3], radius = 0.0f;
	for (int a = 0; a < 3; ++a) {
		float e = scene->domain_max[a] - scene->domain_min[a];
		centre[a] = 0.5f * (scene->domain_max[a] + scene->domain_min[a]);
		radius += 0.25f * e * e;
	}
	radius = sqrtf(radius);
	if (!(radius > 0.0f))
		radius = 1.0f;
	if (s->camera_auto) {
		// A three-quarter view from the front right and a little above, far enough that the bounding
		// sphere of the domain fits the vertical field of view.
		float dir[3] = { 0.55f, 0.42f, 1.0f };
		normalize3(dir);
		float dist = 1.08f * radius / sinf(0.5f * s->fov * 3.14159265f / 180.0f);
		for (int a = 0; a < 3; ++a) {
			c->target[a] = centre[a];
			c->eye[a] = centre[a] + dist * dir[a];
		}
	} else {
		memcpy(c->eye, s->eye, sizeof c->eye);
		memcpy(c->target, s->target, sizeof c->target);
	}
	float dist = 0.0f;
	for (int a = 0; a < 3; ++a) {
		c->back[a] = c->eye[a] - c->target[a];
		float d = c->eye[a] - centre[a];
		dist += d * d;
	}
	dist = sqrtf(dist);
	normalize3(c->back);
	float up[3] = { s->up[0], s->up[1], s->up[2] };
	cross3(up, c->back, c->right);
	if (!(c->right[0] * c->right[0] + c->right[1] * c->right[1] + c->right[2] * c->right[2] > 1e-12f)) {
		// up parallel to the view direction: any perpendicular will do
		float alt[3] = { 0.0f, 0.0f, 1.0f };
		if (fabsf(c->back[2]) > 0.9f)
			alt[1] = 1.0f, alt[2] = 0.0f;
		cross3(alt, c->back, c->right);
	}
	normalize3(c->right);
	cross3(c->back, c->right, c->up);
	// Depth range around the domain, with room for a camera inside it.
	c->far_plane = dist + 2.0f * radius;
	c->near_plane = dist - 2.0f * radius;
	if (c->near_plane < 1e-3f * c->far_plane)
		c->near_plane = 1e-3f * c->far_plane;
}

static void load_matrices(const hsph_render_settings *s, const camera *c, int width, int height)
{
	float f = 1.0f / tanf(0.5f * s->fov * 3.14159265f / 180.0f);
	float aspect = (float)width / (float)height;
	float n = c->near_plane, fa = c->far_plane;
	GLfloat proj[16] = { f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (fa + n) / (n - fa), -1, 0, 0, 2 * fa * n / (n - fa), 0 };
	glMatrixMode(GL_PROJECTION);
	glLoadMatrixf(proj);
	// World to camera: rows are the basis, then the eye moved to the origin (column-major for GL).
	GLfloat view[16];
	for (int a = 0; a < 3; ++a) {
		view[4 * a + 0] = c->right[a];
		view[4 * a + 1] = c->up[a];
		view[4 * a + 2] = c->back[a];
		view[4 * a + 3] = 0.0f;
	}
	view[12] = -(c->right[0] * c->eye[0] + c->right[1] * c->eye[1] + c->right[2] * c->eye[2]);
	view[13] = -(c->up[0] * c->eye[0] + c->up[1] * c->eye[1] + c->up[2] * c->eye[2]);
	view[14] = -(c->back[0] * c->eye[0] + c->back[1] * c->eye[1] + c->back[2] * c->eye[2]);
	view[15] = 1.0f;
	glMatrixMode(GL_MODELVIEW);
	glLoadIdentity();
	// The light is given in camera space: set it before the view matrix.
	GLfloat light[4] = { s->light_direction[0], s->light_direction[1], s->light_direction[2], 0.0f };
	glLightfv(GL_LIGHT0, GL_POSITION, light);
	glLoadMatrixf(view);
}

static void setup_lighting(const hsph_render_settings *s)
{
	GLfloat ambient[4] = { s->ambient, s->ambient, s->ambient, 1.0f };
	GLfloat diffuse[4] = { 1.0f - s->ambient, 1.0f - s->ambient, 1.0f - s->ambient, 1.0f };
	GLfloat specular[4] = { 0.35f, 0.35f, 0.35f, 1.0f };
	GLfloat none[4] = { 0.0f, 0.0f, 0.0f, 1.0f };
	glLightModelfv(GL_LIGHT_MODEL_AMBIENT, none);
	glLightfv(GL_LIGHT0, GL_AMBIENT, ambient);
	glLightfv(GL_LIGHT0, GL_DIFFUSE, diffuse);
	glLightfv(GL_LIGHT0, GL_SPECULAR, specular);
	glEnable(GL_LIGHT0);
	glEnable(GL_NORMALIZE);
	glShadeModel(GL_SMOOTH);
}

static void set_material(float r, float g, float b, float alpha, float shininess)
{
	GLfloat color[4] = { r, g, b, alpha };
	GLfloat specular[4] = { 0.5f, 0.5f, 0.5f, 1.0f };
	glMaterialfv(GL_FRONT_AND_BACK, GL_AMBIENT_AND_DIFFUSE, color);
	glMaterialfv(GL_FRONT_AND_BACK, GL_SPECULAR, specular);
	glMaterialf(GL_FRONT_AND_BACK, GL_SHININESS, shininess);
}

static void draw_box(const hsph_render_scene *scene)
{
	const float *lo = scene->domain_min, *hi = scene->domain_max;
	glDisable(GL_LIGHTING);
	glColor3f(0.62f, 0.64f, 0.70f);
	glBegin(GL_LINES);
	for (int edge = 0; edge < 12; ++edge) {
		// Edge `edge` runs along axis edge / 4; the other two axes take the corners of edge % 4.
		int axis = edge / 4, u = (axis + 1) % 3, v = (axis + 2) % 3;
		float p[3];
		p[u] = (edge & 1) ? hi[u] : lo[u];
		p[v] = (edge & 2) ? hi[v] : lo[v];
		p[axis] = lo[axis];
		glVertex3fv(p);
		p[axis] = hi[axis];
		glVertex3fv(p);
	}
	glEnd();
}

static float particle_speed(const hsph_render_scene *scene, size_t i)
{
	if (scene->vx == NULL || scene->vy == NULL || scene->vz == NULL)
		return 0.0f;
	return sqrtf(scene->vx[i] * scene->vx[i] + scene->vy[i] * scene->vy[i] + scene->vz[i] * scene->vz[i]);
}

// Top of the speed ramp of this frame: the setting, or the fastest particle (never 0).
float hsph__render_frame_speed_max(const hsph_renderer *rd, const hsph_render_scene *scene)
{
	if (rd->settings.speed_max > 0.0f)
		return rd->settings.speed_max;
	float vmax = 0.0f;
	for (size_t i = 0; i < scene->particle_count; ++i) {
		float v = particle_speed(scene, i);
		if (v > vmax)
			vmax = v;
	}
	return vmax > 0.0f ? vmax : 1.0f;
}

static int draw_particles(hsph_renderer *rd, const hsph_render_scene *scene, const camera *c, float speed_max)
{
	size_t n = scene->particle_count;
	if (n == 0)
		return 1;
	if (n > SIZE_MAX / 4 || !reserve_vertices(rd, 4 * n))
		return 0;
	float radius = scene->particle_radius > 0.0f ? scene->particle_radius : rd->settings.particle_radius;
	static const float corner[4][2] = { { -1, -1 }, { 1, -1 }, { 1, 1 }, { -1, 1 } };
	for (size_t i = 0; i < n; ++i) {
		float rgb[3];
		if (rd->settings.color_by == HSPH_RENDER_COLOR_PHASE) {
			int phase = scene->phase ? (scene->phase[i] != 0) : 0;
			memcpy(rgb, hsph__render_phase_colors[phase], sizeof rgb);
		} else {
			hsph_render_speed_color(particle_speed(scene, i), speed_max, rgb);
		}
		float p[3] = { scene->x[i], scene->y[i], scene->z[i] };
		for (int k = 0; k < 4; ++k) {
			size_t v = 4 * i + (size_t)k;
			for (int a = 0; a < 3; ++a)
				rd->vertices[3 * v + (size_t)a] =
				    p[a] + radius * (corner[k][0] * c->right[a] + corner[k][1] * c->up[a]);
			rd->colors[4 * v + 0] = rgb[0];
			rd->colors[4 * v + 1] = rgb[1];
			rd->colors[4 * v + 2] = rgb[2];
			rd->colors[4 * v + 3] = 1.0f;
			rd->texcoords[2 * v + 0] = 0.5f * (corner[k][0] + 1.0f);
			rd->texcoords[2 * v + 1] = 0.5f * (corner[k][1] + 1.0f);
		}
	}
	glDisable(GL_LIGHTING);
	glEnable(GL_TEXTURE_2D);
	glBindTexture(GL_TEXTURE_2D, rd->sphere_texture);
	glTexEnvi(GL_TEXTURE_ENV, GL_TEXTURE_ENV_MODE, GL_MODULATE);
	// The corners of the quad outside the sphere are not drawn, and do not hide what is behind.
	glEnable(GL_ALPHA_TEST);
	glAlphaFunc(GL_GREATER, 0.5f);
	glEnableClientState(GL_VERTEX_ARRAY);
	glEnableClientState(GL_COLOR_ARRAY);
	glEnableClientState(GL_TEXTURE_COORD_ARRAY);
	glVertexPointer(3, GL_FLOAT, 0, rd->vertices);
	glColorPointer(4, GL_FLOAT, 0, rd->colors);
	glTexCoordPointer(2, GL_FLOAT, 0, rd->texcoords);
	// GL takes an int count: draw in batches.
	const size_t batch = (size_t)1 << 24;
	for (size_t first = 0; first < 4 * n; first += batch)
		glDrawArrays(GL_QUADS, (GLint)first, (GLsizei)(4 * n - first < batch ? 4 * n - first : batch));
	glDisableClientState(GL_TEXTURE_COORD_ARRAY);
	glDisableClientState(GL_COLOR_ARRAY);
	glDisableClientState(GL_VERTEX_ARRAY);
	glDisable(GL_ALPHA_TEST);
	glDisable(GL_TEXTURE_2D);
	return 1;
}

static void draw_surface(const hsph_surface_view *sv)
{
	if (sv == NULL || sv->triangle_count == 0 || sv->triangle_count > (size_t)INT32_MAX / 3)
		return;
	glEnable(GL_LIGHTING);
	glLightModeli(GL_LIGHT_MODEL_TWO_SIDE, GL_FALSE);
	set_material(0.62f, 0.03f, 0.03f, 1.0f, 40.0f); // blood red
	glEnableClientState(GL_VERTEX_ARRAY);
	glEnableClientState(GL_NORMAL_ARRAY);
	glVertexPointer(3, GL_FLOAT, 0, sv->positions);
	glNormalPointer(GL_FLOAT, 0, sv->normals);
	glDrawElements(GL_TRIANGLES, (GLsizei)(3 * sv->triangle_count), GL_UNSIGNED_INT, sv->triangles);
	glDisableClientState(GL_NORMAL_ARRAY);
	glDisableClientState(GL_VERTEX_ARRAY);
}

// Area-weighted vertex normals of a mesh's boundary triangles into rd->normals.
static int mesh_normals(hsph_renderer *rd, const hsph_mesh_view *m)
{
	if (!reserve_vertices(rd, m->node_count))
		return 0;
	memset(rd->normals, 0, 3 * m->node_count * sizeof(float));
	for (size_t t = 0; t < m->triangle_count; ++t) {
		const uint32_t *tri = m->triangles + 3 * t;
		const float *a = m->positions + 3 * tri[0], *b = m->positions + 3 * tri[1], *c = m->positions + 3 * tri[2];
		float e1[3] = { b[0] - a[0], b[1] - a[1], b[2] - a[2] }, e2[3] = { c[0] - a[0], c[1] - a[1], c[2] - a[2] };
		float n[3];
		cross3(e1, e2, n); // length = twice the area: the weighting
		for (int k = 0; k < 3; ++k)
			for (int ax = 0; ax < 3; ++ax)
				rd->normals[3 * tri[k] + (size_t)ax] += n[ax];
	}
	return 1;
}

static int draw_meshes(hsph_renderer *rd, const hsph_render_scene *scene)
{
	float opacity = rd->settings.mesh_opacity;
	if (scene->mesh_count == 0 || opacity <= 0.0f)
		return 1;
	glEnable(GL_LIGHTING);
	glLightModeli(GL_LIGHT_MODEL_TWO_SIDE, GL_TRUE); // the inside of a vessel is lit too
	set_material(0.86f, 0.52f, 0.50f, opacity, 20.0f); // tissue pink
	if (opacity < 1.0f) {
		glEnable(GL_BLEND);
		glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
		glDepthMask(GL_FALSE);
		glEnable(GL_CULL_FACE);
	}
	for (size_t k = 0; k < scene->mesh_count; ++k) {
		const hsph_mesh_view *m = &scene->meshes[k];
		if (m->triangle_count == 0 || m->triangle_count > (size_t)INT32_MAX / 3)
			continue;
		if (!mesh_normals(rd, m))
			return 0;
		glEnableClientState(GL_VERTEX_ARRAY);
		glEnableClientState(GL_NORMAL_ARRAY);
		glVertexPointer(3, GL_FLOAT, 0, m->positions);
		glNormalPointer(GL_FLOAT, 0, rd->normals);
		// Translucent: far faces first, then near ones, so the blend is ordered for a convex-ish shell.
		int passes = opacity < 1.0f ? 2 : 1;
		for (int pass = 0; pass < passes; ++pass) {
			if (passes == 2)
				glCullFace(pass == 0 ? GL_FRONT : GL_BACK);
			glDrawElements(GL_TRIANGLES, (GLsizei)(3 * m->triangle_count), GL_UNSIGNED_INT, m->triangles);
		}
		glDisableClientState(GL_NORMAL_ARRAY);
		glDisableClientState(GL_VERTEX_ARRAY);
	}
	glDisable(GL_CULL_FACE);
	glDepthMask(GL_TRUE);
	glDisable(GL_BLEND);
	return 1;
}

static int scene_is_valid(const hsph_render_scene *scene)
{
	if (scene->particle_count > 0 && (scene->x == NULL || scene->y == NULL || scene->z == NULL))
		return 0;
	if (scene->mesh_count > 0 && scene->meshes == NULL)
		return 0;
	return finite3(scene->domain_min) && finite3(scene->domain_max);
}

hsph_result hsph_render_draw(hsph_renderer *rd, const hsph_render_scene *scene)
{
	if (rd == NULL || scene == NULL || !scene_is_valid(scene))
		return HSPH_ERROR_INVALID_ARGUMENT;
	const hsph_render_settings *s = &rd->settings;
	if (!hsph__render_context_make_current(rd->context))
		return HSPH_ERROR_UNSUPPORTED;
	camera c;
	frame_camera(s, scene, &c);
	glViewport(0, 0, rd->width, rd->height);
	glClearColor(s->background[0], s->background[1], s->background[2], 1.0f);
	glClearDepth(1.0);
	glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
	glEnable(GL_DEPTH_TEST);
	glDepthFunc(GL_LESS);
	setup_lighting(s);
	load_matrices(s, &c, rd->width, rd->height);
	float speed_max = hsph__render_frame_speed_max(rd, scene);
	if (s->draw_box)
		draw_box(scene);
	if (s->draw_particles && !draw_particles(rd, scene, &c, speed_max))
		return HSPH_ERROR_OUT_OF_MEMORY;
	if (s->draw_surface)
		draw_surface(scene->surface);
	if (s->draw_meshes && !draw_meshes(rd, scene))
		return HSPH_ERROR_OUT_OF_MEMORY;
	glFinish();
	// GL's rows run bottom to top; the image's top to bottom.
	const uint8_t *rgba = hsph__render_context_pixels(rd->context);
	for (int y = 0; y < rd->height; ++y) {
		const uint8_t *src = rgba + 4 * (size_t)(rd->height - 1 - y) * (size_t)rd->width;
		uint8_t *dst = rd->rgb + 3 * (size_t)y * (size_t)rd->width;
		for (int x = 0; x < rd->width; ++x)
			memcpy(dst + 3 * x, src + 4 * x, 3);
	}
	if (s->draw_text)
		hsph__render_draw_legend(rd, scene, speed_max);
	return HSPH_OK;
}

const uint8_t *hsph_renderer_pixels(const hsph_renderer *rd, int *width, int *height)
{
	if (rd == NULL)
		return NULL;
	if (width)
		*width = rd->width;
	if (height)
		*height = rd->height;
	return rd->rgb;
}

hsph_result hsph_renderer_write_ppm(const hsph_renderer *rd, const char *path, char *error, size_t size)
{
	if (rd == NULL || path == NULL) {
		set_error(error, size, "hsph_renderer_write_ppm: NULL renderer or path");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	size_t n = strlen(path);
	char *tmp = malloc(n + 8);
	if (tmp == NULL)
		return HSPH_ERROR_OUT_OF_MEMORY;
	memcpy(tmp, path, n);
	memcpy(tmp + n, ".tmp", 5);
	FILE *f = fopen(tmp, "wb");
	int ok = f != NULL;
	if (ok) {
		ok = fprintf(f, "P6\n%d %d\n255\n", rd->width, rd->height) > 0;
		size_t bytes = 3 * (size_t)rd->width * (size_t)rd->height;
		ok = ok && fwrite(rd->rgb, 1, bytes, f) == bytes;
		ok = (fclose(f) == 0) && ok;
		ok = ok && rename(tmp, path) == 0;
		if (!ok)
			remove(tmp);
	}
	free(tmp);
	if (!ok) {
		set_error(error, size, "%s: cannot write the image", path);
		return HSPH_ERROR_IO;
	}
	return HSPH_OK;
}
