// hemosph render DUMP.vtp (or legacy .vtk) -o out.ppm, and the snapshots of `hemosph run --snapshot-every K`.
// Built with the renderer when OSMesa was found (HSPH_HAVE_RENDER); otherwise both say how to get it.
#define _POSIX_C_SOURCE 200809L

#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "hemosph/io.h"

#ifdef HSPH_HAVE_RENDER
#include "hemosph/render.h"
#include "hemosph/surface.h"
#endif

static const char no_render[] =
    "rendering is not available in this build: OSMesa was not found when hemosph was built.\n"
    "    Install it (Debian: sudo apt-get install libosmesa6-dev) and rebuild with 'make'.";

#ifdef HSPH_HAVE_RENDER

struct hsph_cli_snapshots {
	hsph_renderer *renderer;
	hsph_surface *surface;    // when the scene's [render] surface = true
	char *path;
	size_t path_size;
	const char *dir;
	unsigned frames;
};

int hsph_cli_snapshots_open(const hsph_render_settings *settings, const char *dir, hsph_cli_snapshots **out)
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
	char error[512];
	snprintf(s->path, s->path_size, "%s/frame_%06" PRIu64 ".ppm", s->dir, step);
	if (hsph_renderer_write_ppm(s->renderer, s->path, error, sizeof error) != HSPH_OK) {
		hsph_cli_error("%s", error);
		return -1;
	}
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
	const char *dump;
	const char *output;
	const char *scene;
	int have_radius;
	double radius;
	uint64_t width, height;
} render_options;

static int parse_render_options(int argc, char **argv, render_options *o)
{
	hsph_cli_args a = { argc, argv, 1, "render" };
	const char *name, *value;
	char name_buf[64];
	memset(o, 0, sizeof *o);
	while (hsph_cli_next(&a, &name, &value, name_buf, sizeof name_buf)) {
		if (name == NULL) {
			if (o->dump != NULL) {
				hsph_cli_error("render: more than one dump ('%s' and '%s')", o->dump, value);
				return HSPH_EXIT_USAGE;
			}
			o->dump = value;
			continue;
		}
		if (strcmp(name, "--help") == 0 || strcmp(name, "-h") == 0) {
			hsph_cli_usage("render", stdout);
			return -1;
		}
		int is_out = strcmp(name, "-o") == 0 || strcmp(name, "--output") == 0;
		int is_scene = strcmp(name, "--scene") == 0, is_radius = strcmp(name, "--radius") == 0;
		int is_width = strcmp(name, "--width") == 0, is_height = strcmp(name, "--height") == 0;
		if (!(is_out || is_scene || is_radius || is_width || is_height)) {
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
	if (o->dump == NULL || o->output == NULL) {
		hsph_cli_error("render: usage: hemosph render DUMP -o OUT.ppm [--scene SCENE]");
		return HSPH_EXIT_USAGE;
	}
	return HSPH_EXIT_OK;
}

// Without a scene: the box around the particles, grown by a tenth, and a radius of half the mean
// spacing of particles filling it (a guess; --radius or --scene give the real one).
static void frame_from_dump(const hsph_particle_dump *d, hsph_render_scene *sc)
{
	float lo[3] = { INFINITY, INFINITY, INFINITY }, hi[3] = { -INFINITY, -INFINITY, -INFINITY };
	for (size_t i = 0; i < d->count; ++i) {
		float p[3] = { d->x[i], d->y[i], d->z[i] };
		for (int a = 0; a < 3; ++a) {
			lo[a] = p[a] < lo[a] ? p[a] : lo[a];
			hi[a] = p[a] > hi[a] ? p[a] : hi[a];
		}
	}
	double volume = 1.0;
	for (int a = 0; a < 3; ++a) {
		if (!(hi[a] >= lo[a]))
			lo[a] = -0.5f, hi[a] = 0.5f;
		float pad = 0.1f * (hi[a] - lo[a]) + 1e-6f;
		sc->domain_min[a] = lo[a] - pad;
		sc->domain_max[a] = hi[a] + pad;
		volume *= (double)(hi[a] - lo[a]) + 1e-9;
	}
	sc->particle_radius = d->count > 0 ? (float)(0.5 * cbrt(volume / (double)d->count)) : 0.0f;
}

int hsph_cli_render(int argc, char **argv)
{
	render_options o;
	int status = parse_render_options(argc, argv, &o);
	if (status != HSPH_EXIT_OK)
		return status < 0 ? HSPH_EXIT_OK : status;
	hsph_render_settings settings;
	hsph_render_settings_init(&settings, sizeof settings);
	hsph_render_scene sc;
	memset(&sc, 0, sizeof sc);
	char error[1024];
	hsph_particle_dump dump;
	memset(&dump, 0, sizeof dump);
	if (hsph_read_particles(o.dump, &dump, error, sizeof error) != HSPH_OK) {
		hsph_cli_error("%s", error);
		return HSPH_EXIT_USAGE;
	}
	frame_from_dump(&dump, &sc);
	if (o.scene != NULL) {
		hsph_scene *scene = NULL;
		if (hsph_scene_load(o.scene, &scene, error, sizeof error) != HSPH_OK) {
			hsph_cli_error("%s", error);
			hsph_particle_dump_free(&dump);
			return HSPH_EXIT_USAGE;
		}
		hsph_scene_get_render_settings(scene, &settings, sizeof settings);
		const hsph_world_def *def = hsph_scene_world_def(scene);
		memcpy(sc.domain_min, def->domain_min, sizeof sc.domain_min);
		memcpy(sc.domain_max, def->domain_max, sizeof sc.domain_max);
		sc.particle_radius = settings.particle_radius > 0.0f ? settings.particle_radius : 0.5f * def->spacing;
		hsph_scene_destroy(scene);
	}
	if (o.have_radius)
		sc.particle_radius = (float)o.radius;
	if (o.width)
		settings.width = (int32_t)o.width;
	if (o.height)
		settings.height = (int32_t)o.height;
	sc.particle_count = dump.count;
	sc.x = dump.x, sc.y = dump.y, sc.z = dump.z;
	sc.vx = dump.vx, sc.vy = dump.vy, sc.vz = dump.vz;
	sc.time = dump.time;
	hsph_renderer *r = NULL;
	status = HSPH_EXIT_RUNTIME;
	if (hsph_renderer_create(&settings, &r, error, sizeof error) != HSPH_OK)
		hsph_cli_error("%s", error);
	else if (hsph_render_draw(r, &sc) != HSPH_OK)
		hsph_cli_error("render: drawing %s failed", o.dump);
	else if (hsph_renderer_write_ppm(r, o.output, error, sizeof error) != HSPH_OK)
		hsph_cli_error("%s", error);
	else
		status = HSPH_EXIT_OK;
	hsph_renderer_destroy(r);
	hsph_particle_dump_free(&dump);
	return status;
}

#else // no OSMesa

int hsph_cli_snapshots_open(const hsph_render_settings *settings, const char *dir, hsph_cli_snapshots **out)
{
	(void)settings;
	(void)dir;
	*out = NULL;
	hsph_cli_error("run: --snapshot-every: %s", no_render);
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
