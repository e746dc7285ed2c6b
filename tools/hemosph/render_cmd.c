// hemosph render DUMP.vtp (or .vtu, legacy .vtk) -o out.png, and the snapshots of `hemosph run --snapshot-every K`.
// Built with the renderer when OSMesa or EGL was found (HSPH_HAVE_RENDER); otherwise both say how to get it.
#define _POSIX_C_SOURCE 200809L

#include <ctype.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "hemosph/io.h"
#include "../png/png_write.h"

#ifdef HSPH_HAVE_RENDER
#include "hemosph/render.h"
#include "hemosph/surface.h"
#endif

int hsph_cli_picture_of(const char *path)
{
	size_t n = strlen(path);
	if (n < 4 || path[n - 4] != '.')
		return -1;
	char ext[4];
	for (int k = 0; k < 3; ++k)
		ext[k] = (char)tolower((unsigned char)path[n - 3 + (size_t)k]);
	ext[3] = '\0';
	return strcmp(ext, "png") == 0 ? HSPH_CLI_PNG : strcmp(ext, "ppm") == 0 ? HSPH_CLI_PPM : -1;
}

double hsph_cli_fastest(size_t n, const float *vx, const float *vy, const float *vz)
{
	double vmax = 0.0;
	for (size_t i = 0; i < n && vx != NULL && vy != NULL && vz != NULL; ++i) {
		double v = sqrt((double)vx[i] * vx[i] + (double)vy[i] * vy[i] + (double)vz[i] * vz[i]);
		vmax = v > vmax ? v : vmax;
	}
	return vmax;
}

double hsph_cli_speed_scale(const hsph_render_settings *settings, const hsph_world_def *def, double first_vmax,
                            const char **origin)
{
	if (settings->speed_max > 0.0f) {
		*origin = "[render] speed_max";
		return settings->speed_max;
	}
	// |g| L with L the domain's extent along g: the sum of |extent_a g_a| over the axes. A flow driven
	// by gravity alone gets no faster than a fall across the whole domain, so the ramp's yellow end
	// is within reach but rarely passed (pumped inflows can pass it: set speed_max for those).
	double gl = 0.0;
	for (int a = 0; a < 3; ++a)
		gl += fabs((double)(def->domain_max[a] - def->domain_min[a]) * (double)def->gravity[a]);
	if (gl > 0.0 && isfinite(gl)) {
		*origin = "free fall across the domain";
		return sqrt(2.0 * gl);
	}
	if (first_vmax > 0.0 && isfinite(first_vmax)) {
		*origin = "the first frame's fastest particle";
		return first_vmax;
	}
	*origin = "no gravity and nothing moving at the start";
	return 1.0;
}

static const char no_render[] =
    "rendering is not available in this build: neither OSMesa nor EGL was found when hemosph was built.\n"
    "    Install one (Debian: sudo apt-get install libosmesa6-dev, or libegl-dev libgl-dev) and rebuild with\n"
    "    'make'.";

#ifdef HSPH_HAVE_RENDER

struct hsph_cli_snapshots {
	hsph_renderer *renderer;
	hsph_surface *surface;    // when the scene's [render] surface = true
	char *path;
	size_t path_size;
	const char *dir;
	hsph_cli_picture format;
	unsigned frames;
};

// The renderer's last frame as `path`, in `format`: PNG through the tools' writer, PPM through the
// renderer's own. 0, or -1 after a message.
static int write_picture(const hsph_renderer *r, const char *path, hsph_cli_picture format)
{
	char error[1024];
	int ok;
	if (format == HSPH_CLI_PNG) {
		int w = 0, h = 0;
		const uint8_t *rgb = hsph_renderer_pixels(r, &w, &h);
		ok = hsph_png_write(path, rgb, w, h, error, sizeof error) == 0;
	} else {
		ok = hsph_renderer_write_ppm(r, path, error, sizeof error) == HSPH_OK;
	}
	if (!ok)
		hsph_cli_error("%s", error);
	return ok ? 0 : -1;
}

int hsph_cli_snapshots_open(const hsph_render_settings *settings, const char *dir, hsph_cli_picture format,
                            hsph_cli_snapshots **out)
{
	*out = NULL;
	hsph_cli_snapshots *s = calloc(1, sizeof *s);
	if (s == NULL) {
		hsph_cli_error("out of memory");
		return -1;
	}
	char error[512];
	if (hsph_renderer_create(settings, &s->renderer, error, sizeof error) != HSPH_OK) {
		hsph_cli_error("%s", error);
		free(s);
		return -1;
	}
	if (settings->draw_surface && hsph_surface_create(&s->surface) != HSPH_OK) {
		hsph_cli_error("out of memory");
		hsph_cli_snapshots_close(s);
		return -1;
	}
	s->dir = dir;
	s->format = format;
	s->path_size = strlen(dir) + 40;
	s->path = malloc(s->path_size);
	if (s->path == NULL) {
		hsph_cli_error("out of memory");
		hsph_cli_snapshots_close(s);
		return -1;
	}
	*out = s;
	return 0;
}

int hsph_cli_snapshot(hsph_cli_snapshots *s, hsph_world *world, uint64_t step)
{
	hsph_surface_view view, *surface = NULL;
	if (s->surface != NULL) {
		hsph_surface_def def;
		hsph_surface_def_init(&def, sizeof def);
		if (hsph_world_extract_surface(world, &def, s->surface) != HSPH_OK ||
		    hsph_surface_get_view(s->surface, &view, sizeof view) != HSPH_OK) {
			hsph_cli_error("snapshot at step %" PRIu64 ": surface extraction failed: %s", step,
			               hsph_world_last_error(world));
			return -1;
		}
		surface = &view;
	}
	hsph_result r = hsph_render_world(s->renderer, world, surface);
	if (r != HSPH_OK) {
		hsph_cli_error("snapshot at step %" PRIu64 ": rendering failed (%s)", step, hsph_result_string(r));
		return -1;
	}
	snprintf(s->path, s->path_size, "%s/frame_%06" PRIu64 ".%s", s->dir, step,
	         s->format == HSPH_CLI_PNG ? "png" : "ppm");
	if (write_picture(s->renderer, s->path, s->format) != 0)
		return -1;
	s->frames++;
	return 0;
}

unsigned hsph_cli_snapshot_count(const hsph_cli_snapshots *s)
{
	return s ? s->frames : 0;
}

void hsph_cli_snapshots_close(hsph_cli_snapshots *s)
{
	if (s == NULL)
		return;
	hsph_renderer_destroy(s->renderer);
	hsph_surface_destroy(s->surface);
	free(s->path);
	free(s);
}

typedef struct render_options {
	const char **inputs;      // the files to draw, in the order given (argv's strings)
	size_t input_count;
	const char *output;
	const char *scene;
	int have_radius;
	double radius;
	double speed_max;         // m/s, 0: the rule of hsph_cli_speed_scale() with --scene, else per frame
	uint64_t width, height;
	hsph_cli_picture format;  // from the output's extension
} render_options;

static int parse_render_options(int argc, char **argv, render_options *o)
{
	hsph_cli_args a = { argc, argv, 1, "render" };
	const char *name, *value;
	char name_buf[64];
	memset(o, 0, sizeof *o);
	o->inputs = malloc((size_t)(argc > 0 ? argc : 1) * sizeof *o->inputs);
	if (o->inputs == NULL) {
		hsph_cli_error("out of memory");
		return HSPH_EXIT_RUNTIME;
	}
	while (hsph_cli_next(&a, &name, &value, name_buf, sizeof name_buf)) {
		if (name == NULL) {
			o->inputs[o->input_count++] = value;
			continue;
		}
		if (strcmp(name, "--help") == 0 || strcmp(name, "-h") == 0) {
			hsph_cli_usage("render", stdout);
			return -1;
		}
		int is_out = strcmp(name, "-o") == 0 || strcmp(name, "--output") == 0;
		int is_scene = strcmp(name, "--scene") == 0, is_radius = strcmp(name, "--radius") == 0;
		int is_width = strcmp(name, "--width") == 0, is_height = strcmp(name, "--height") == 0;
		int is_speed = strcmp(name, "--speed-max") == 0;
		if (!(is_out || is_scene || is_radius || is_width || is_height || is_speed)) {
			hsph_cli_error("render: unknown option '%s' (try 'hemosph render --help')", name);
			return HSPH_EXIT_USAGE;
		}
		const char *v = hsph_cli_value(&a, name, value);
		if (v == NULL)
			return HSPH_EXIT_USAGE;
		int bad = 0;
		if (is_radius) {
			bad = hsph_cli_parse_double(v, "render: --radius", 1e-9, 1e3, &o->radius);
			o->have_radius = 1;
		} else if (is_speed) {
			// The scene key's range (docs/scene-format.md), without its 0 ("per frame": leave it out).
			bad = hsph_cli_parse_double(v, "render: --speed-max", 1e-9, 1e6, &o->speed_max);
		} else if (is_width) {
			bad = hsph_cli_parse_u64(v, "render: --width", 16, 8192, &o->width);
		} else if (is_height) {
			bad = hsph_cli_parse_u64(v, "render: --height", 16, 8192, &o->height);
		} else if (v[0] == '\0') {
			hsph_cli_error("render: %s needs a non-empty path", name);
			bad = 1;
		} else if (is_out) {
			o->output = v;
		} else {
			o->scene = v;
		}
		if (bad)
			return HSPH_EXIT_USAGE;
	}
	if ((o->input_count == 0 && o->scene == NULL) || o->output == NULL) {
		hsph_cli_error("render: usage: hemosph render [DUMP.vtp] [MESH.vtk ...] [SURFACE.ply] -o OUT.png "
		               "[--scene SCENE]");
		return HSPH_EXIT_USAGE;
	}
	int format = hsph_cli_picture_of(o->output);
	if (format < 0) {
		hsph_cli_error("render: -o %s: the picture's name must end in .png or .ppm", o->output);
		return HSPH_EXIT_USAGE;
	}
	o->format = (hsph_cli_picture)format;
	return HSPH_EXIT_OK;
}

// What a file to draw holds, by its name and, for VTK, its DATASET line.
typedef enum input_kind { INPUT_PARTICLES, INPUT_MESH, INPUT_SURFACE, INPUT_UNKNOWN } input_kind;

static int ends_with(const char *s, const char *tail)
{
	size_t n = strlen(s), m = strlen(tail);
	if (n < m)
		return 0;
	for (size_t k = 0; k < m; ++k)
		if (tolower((unsigned char)s[n - m + k]) != tail[k])
			return 0;
	return 1;
}

// The first size - 1 bytes of a file as a string (NULs made spaces, so that strstr sees past them);
// "" for a file that cannot be read (its reader then names it).
static void read_head(const char *path, char *head, size_t size)
{
	FILE *f = fopen(path, "rb");
	size_t n = f ? fread(head, 1, size - 1, f) : 0;
	if (f)
		fclose(f);
	head[n] = '\0';
	for (size_t i = 0; i < n; ++i)
		if (head[i] == '\0')
			head[i] = ' ';
}

static input_kind input_kind_of(const char *path)
{
	if (ends_with(path, ".ply"))
		return INPUT_SURFACE;
	if (ends_with(path, ".vtp"))
		return INPUT_PARTICLES;
	if (ends_with(path, ".vtu")) {
		// An XML UnstructuredGrid is a particle dump (vertex cells, --dump-format vtu) or a tissue mesh
		// (tetrahedra): the dumps hemosph writes tell them apart in their XML header, before the
		// binary data: particles carry a point array "density", meshes do not.
		char head[4096];
		read_head(path, head, sizeof head);
		return strstr(head, "Name=\"density\"") ? INPUT_PARTICLES : INPUT_MESH;
	}
	if (!ends_with(path, ".vtk"))
		return INPUT_UNKNOWN;
	// The DATASET line comes within the first few hundred bytes of a legacy file (its title is at
	// most 256); the readers check everything else. An unreadable file goes to the particle reader,
	// whose message names it.
	char head[1024];
	read_head(path, head, sizeof head);
	return strstr(head, "\nDATASET UNSTRUCTURED_GRID") ? INPUT_MESH : INPUT_PARTICLES;
}

// Everything a render reads, owned here until it is drawn.
typedef struct render_inputs {
	hsph_particle_dump dump;
	int have_dump;
	hsph_surface_dump surface;
	hsph_surface_view surface_view;
	int have_surface;
	hsph_mesh_data *meshes;   // one per mesh file
	uint32_t **triangles;
	size_t mesh_count;
	hsph_mesh_view *views;    // the mesh files', then the scene's
	size_t view_count;
	hsph_world *world;        // --scene without mesh files: the scene's meshes at rest
	hsph_particle_view start; // --scene and no file at all: the scene's particles at the start
	double time;              // s: the particles', else a mesh's
} render_inputs;

static void render_inputs_free(render_inputs *in)
{
	hsph_particle_dump_free(&in->dump);
	hsph_surface_dump_free(&in->surface);
	for (size_t k = 0; k < in->mesh_count; ++k) {
		hsph_mesh_data_free(&in->meshes[k]);
		free(in->triangles[k]);
	}
	free(in->meshes);
	free(in->triangles);
	free(in->views);
	hsph_world_destroy(in->world);
}

// A mesh file as a view the renderer draws: its nodes and the boundary of its tetrahedra (the
// library's rule, hsph_mesh_boundary()).
static int read_mesh_input(render_inputs *in, const char *path)
{
	char error[1024];
	size_t k = in->mesh_count;
	double time = 0.0;
	hsph_result read = ends_with(path, ".vtu") ? hsph_vtu_read_mesh(path, &in->meshes[k], &time, error, sizeof error)
	                                           : hsph_vtk_read_mesh(path, &in->meshes[k], &time, error, sizeof error);
	if (read != HSPH_OK) {
		hsph_cli_error("%s", error);
		return -1;
	}
	in->mesh_count++;
	hsph_mesh_data *m = &in->meshes[k];
	in->triangles[k] = malloc((m->tet_count ? 12 * m->tet_count : 1) * sizeof(uint32_t));
	if (in->triangles[k] == NULL) {
		hsph_cli_error("out of memory");
		return -1;
	}
	hsph_mesh_view *v = &in->views[in->view_count++];
	memset(v, 0, sizeof *v);
	if (hsph_mesh_boundary(m, in->triangles[k], &v->triangle_count, error, sizeof error) != HSPH_OK) {
		hsph_cli_error("%s: %s", path, error);
		return -1;
	}
	v->node_count = m->node_count;
	v->positions = m->nodes;
	v->tet_count = m->tet_count;
	v->tets = m->tets;
	v->triangles = in->triangles[k];
	v->name = path;
	if (!in->have_dump)
		in->time = time;
	return 0;
}

static int read_inputs(const render_options *o, render_inputs *in)
{
	char error[1024];
	in->meshes = calloc(o->input_count + 1, sizeof *in->meshes);
	in->triangles = calloc(o->input_count + 1, sizeof *in->triangles);
	if (in->meshes == NULL || in->triangles == NULL) {
		hsph_cli_error("out of memory");
		return HSPH_EXIT_RUNTIME;
	}
	size_t meshes = 0;
	for (size_t i = 0; i < o->input_count; ++i)
		meshes += input_kind_of(o->inputs[i]) == INPUT_MESH;
	// The views: the mesh files, then (with --scene and no mesh file) the scene's meshes.
	size_t scene_meshes = 0;
	if (o->scene != NULL && meshes == 0) {
		hsph_scene *scene = NULL;
		int status = hsph_cli_load(o->scene, &scene, &in->world);
		if (status != HSPH_EXIT_OK)
			return status;
		hsph_scene_destroy(scene);
		scene_meshes = hsph_world_mesh_count(in->world);
	}
	in->views = calloc(meshes + scene_meshes + 1, sizeof *in->views);
	if (in->views == NULL) {
		hsph_cli_error("out of memory");
		return HSPH_EXIT_RUNTIME;
	}
	for (size_t i = 0; i < o->input_count; ++i) {
		const char *path = o->inputs[i];
		switch (input_kind_of(path)) {
		case INPUT_PARTICLES:
			if (in->have_dump) {
				hsph_cli_error("render: more than one particle dump ('%s' is the second)", path);
				return HSPH_EXIT_USAGE;
			}
			if (hsph_read_particles(path, &in->dump, error, sizeof error) != HSPH_OK) {
				hsph_cli_error("%s", error);
				return HSPH_EXIT_USAGE;
			}
			in->have_dump = 1;
			in->time = in->dump.time;
			break;
		case INPUT_MESH:
			if (read_mesh_input(in, path) != 0)
				return HSPH_EXIT_USAGE;
			break;
		case INPUT_SURFACE:
			if (in->have_surface) {
				hsph_cli_error("render: more than one surface ('%s' is the second)", path);
				return HSPH_EXIT_USAGE;
			}
			if (hsph_ply_read_surface(path, &in->surface, error, sizeof error) != HSPH_OK) {
				hsph_cli_error("%s", error);
				return HSPH_EXIT_USAGE;
			}
			in->have_surface = 1;
			in->surface_view.vertex_count = in->surface.vertex_count;
			in->surface_view.positions = in->surface.positions;
			in->surface_view.normals = in->surface.normals;
			in->surface_view.triangle_count = in->surface.triangle_count;
			in->surface_view.triangles = in->surface.triangles;
			break;
		default:
			hsph_cli_error("render: %s: not a file it draws (particle dumps: .vtp, .vtu, legacy .vtk; tissue meshes: "
			               ".vtu, legacy .vtk; free surfaces: .ply)", path);
			return HSPH_EXIT_USAGE;
		}
	}
	if (in->world != NULL && o->input_count == 0)
		hsph_world_get_particles(in->world, &in->start, sizeof in->start);
	for (size_t k = 0; k < scene_meshes; ++k) {
		hsph_mesh_view *v = &in->views[in->view_count];
		if (hsph_mesh_get_view(in->world, hsph_world_mesh_at(in->world, k), v, sizeof *v) == HSPH_OK)
			in->view_count++;
	}
	return HSPH_EXIT_OK;
}

static void grow_box(float lo[3], float hi[3], const float p[3])
{
	for (int a = 0; a < 3; ++a) {
		lo[a] = p[a] < lo[a] ? p[a] : lo[a];
		hi[a] = p[a] > hi[a] ? p[a] : hi[a];
	}
}

// Without a scene: the box around everything drawn, grown by a tenth, and a particle radius of
// half the mean spacing of the particles filling their own box (a guess; --radius or --scene give
// the real one).
static void frame_from_inputs(const render_inputs *in, hsph_render_scene *sc)
{
	float lo[3] = { INFINITY, INFINITY, INFINITY }, hi[3] = { -INFINITY, -INFINITY, -INFINITY };
	const hsph_particle_dump *d = &in->dump;
	for (size_t i = 0; i < d->count; ++i) {
		float p[3] = { d->x[i], d->y[i], d->z[i] };
		grow_box(lo, hi, p);
	}
	double volume = 1.0;
	for (int a = 0; a < 3; ++a)
		volume *= hi[a] >= lo[a] ? (double)(hi[a] - lo[a]) + 1e-9 : 1.0;
	sc->particle_radius = d->count > 0 ? (float)(0.5 * cbrt(volume / (double)d->count)) : 0.0f;
	for (size_t k = 0; k < in->view_count; ++k)
		for (size_t i = 0; i < in->views[k].node_count; ++i)
			grow_box(lo, hi, in->views[k].positions + 3 * i);
	for (size_t i = 0; i < in->surface.vertex_count; ++i)
		grow_box(lo, hi, in->surface.positions + 3 * i);
	for (int a = 0; a < 3; ++a) {
		if (!(hi[a] >= lo[a]))
			lo[a] = -0.5f, hi[a] = 0.5f;
		float pad = 0.1f * (hi[a] - lo[a]) + 1e-6f;
		sc->domain_min[a] = lo[a] - pad;
		sc->domain_max[a] = hi[a] + pad;
	}
}

int hsph_cli_render(int argc, char **argv)
{
	render_options o;
	render_inputs in;
	memset(&in, 0, sizeof in);
	int status = parse_render_options(argc, argv, &o);
	if (status == HSPH_EXIT_OK)
		status = read_inputs(&o, &in);
	if (status != HSPH_EXIT_OK) {
		render_inputs_free(&in);
		free(o.inputs);
		return status < 0 ? HSPH_EXIT_OK : status;
	}
	hsph_render_settings settings;
	hsph_render_settings_init(&settings, sizeof settings);
	hsph_render_scene sc;
	memset(&sc, 0, sizeof sc);
	char error[1024];
	frame_from_inputs(&in, &sc);
	if (o.scene != NULL) {
		hsph_scene *scene = NULL;
		if (hsph_scene_load(o.scene, &scene, error, sizeof error) != HSPH_OK) {
			hsph_cli_error("%s", error);
			render_inputs_free(&in);
			free(o.inputs);
			return HSPH_EXIT_USAGE;
		}
		hsph_scene_get_render_settings(scene, &settings, sizeof settings);
		const hsph_world_def *def = hsph_scene_world_def(scene);
		memcpy(sc.domain_min, def->domain_min, sizeof sc.domain_min);
		memcpy(sc.domain_max, def->domain_max, sizeof sc.domain_max);
		sc.particle_radius = settings.particle_radius > 0.0f ? settings.particle_radius : 0.5f * def->spacing;
		// The scale a run of this scene gives its pictures, so that a dump drawn again matches them;
		// the dump stands for the first frame (only a scene without gravity uses it).
		if (settings.color_by == HSPH_RENDER_COLOR_SPEED && o.speed_max <= 0.0) {
			const char *origin;
			settings.speed_max = (float)hsph_cli_speed_scale(
			    &settings, def, hsph_cli_fastest(in.dump.count, in.dump.vx, in.dump.vy, in.dump.vz), &origin);
		}
		hsph_scene_destroy(scene);
	}
	if (o.have_radius)
		sc.particle_radius = (float)o.radius;
	if (o.speed_max > 0.0)
		settings.speed_max = (float)o.speed_max;
	if (o.width)
		settings.width = (int32_t)o.width;
	if (o.height)
		settings.height = (int32_t)o.height;
	if (in.have_dump) {
		sc.particle_count = in.dump.count;
		sc.x = in.dump.x, sc.y = in.dump.y, sc.z = in.dump.z;
		sc.vx = in.dump.vx, sc.vy = in.dump.vy, sc.vz = in.dump.vz;
	} else {
		sc.particle_count = in.start.count;
		sc.x = in.start.x, sc.y = in.start.y, sc.z = in.start.z;
		sc.vx = in.start.vx, sc.vy = in.start.vy, sc.vz = in.start.vz;
	}
	sc.surface = in.have_surface ? &in.surface_view : NULL;
	sc.meshes = in.views;
	sc.mesh_count = in.view_count;
	sc.time = in.time;
	hsph_renderer *r = NULL;
	status = HSPH_EXIT_RUNTIME;
	if (hsph_renderer_create(&settings, &r, error, sizeof error) != HSPH_OK)
		hsph_cli_error("%s", error);
	else if (hsph_render_draw(r, &sc) != HSPH_OK)
		hsph_cli_error("render: drawing %s failed", o.input_count ? o.inputs[0] : o.scene);
	else if (write_picture(r, o.output, o.format) == 0)
		status = HSPH_EXIT_OK;
	hsph_renderer_destroy(r);
	render_inputs_free(&in);
	free(o.inputs);
	return status;
}

#else // no renderer

int hsph_cli_snapshots_open(const hsph_render_settings *settings, const char *dir, hsph_cli_picture format,
                            hsph_cli_snapshots **out)
{
	(void)settings;
	(void)dir;
	(void)format;
	*out = NULL;
	hsph_cli_error("run: snapshots (--snapshot-every, --snapshot-dt, --fps): %s", no_render);
	return -1;
}

int hsph_cli_snapshot(hsph_cli_snapshots *s, hsph_world *world, uint64_t step)
{
	(void)s;
	(void)world;
	(void)step;
	return -1;
}

unsigned hsph_cli_snapshot_count(const hsph_cli_snapshots *s)
{
	(void)s;
	return 0;
}

void hsph_cli_snapshots_close(hsph_cli_snapshots *s)
{
	(void)s;
}

int hsph_cli_render(int argc, char **argv)
{
	(void)argc;
	(void)argv;
	hsph_cli_error("render: %s", no_render);
	return HSPH_EXIT_RUNTIME;
}

#endif

int hsph_cli_render_available(void)
{
	(void)no_render;
#ifdef HSPH_HAVE_RENDER
	return 1;
#else
	return 0;
#endif
}
