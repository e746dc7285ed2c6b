// Tests of the off-screen renderer (src/render/). Its own runner: the render library is optional and
// links OSMesa or EGL, which the core tests must not need.
#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/hemosph.h"
#include "hemosph/io.h"
#include "hemosph/mesh.h"
#include "hemosph/render.h"
#include "hemosph/surface.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846 // not in C99 <math.h>
#endif

// Settings with a fixed camera on the +z axis looking at the origin, no text and no box.
static hsph_render_settings plain_settings(int width, int height)
{
	hsph_render_settings s;
	hsph_render_settings_init(&s, sizeof s);
	s.width = width;
	s.height = height;
	s.camera_auto = 0;
	s.eye[2] = 1.0f;
	s.fov = 40.0f;
	s.draw_box = 0;
	s.draw_text = 0;
	return s;
}

static hsph_renderer *make_renderer(const hsph_render_settings *s)
{
	hsph_renderer *r = NULL;
	char error[256] = "";
	ck_assert_msg(hsph_renderer_create(s, &r, error, sizeof error) == HSPH_OK, "%s", error);
	return r;
}

static const uint8_t *pixel(const hsph_renderer *r, int x, int y)
{
	int w, h;
	const uint8_t *rgb = hsph_renderer_pixels(r, &w, &h);
	return rgb + 3 * ((size_t)y * (size_t)w + (size_t)x);
}

static hsph_render_scene unit_scene(void)
{
	hsph_render_scene sc;
	memset(&sc, 0, sizeof sc);
	for (int a = 0; a < 3; ++a) {
		sc.domain_min[a] = -0.5f;
		sc.domain_max[a] = 0.5f;
	}
	return sc;
}

// A slow particle in front of a fast one on the line of sight: the centre shows the slow colour
// (red), and with the two swapped the fast one (yellow). Depth, not drawing order, decides.
START_TEST(test_depth_order)
{
	hsph_render_settings s = plain_settings(160, 120);
	s.speed_max = 1.0f;
	hsph_renderer *r = make_renderer(&s);
	for (int swap = 0; swap < 2; ++swap) {
		float x[2] = { 0, 0 }, y[2] = { 0, 0 }, z[2] = { 0.1f, -0.1f };
		float vx[2] = { 0.0f, 1.0f }, vy[2] = { 0, 0 }, vz[2] = { 0, 0 };
		if (swap) {
			z[0] = -0.1f;
			z[1] = 0.1f;
		}
		hsph_render_scene sc = unit_scene();
		sc.particle_count = 2;
		sc.x = x, sc.y = y, sc.z = z, sc.vx = vx, sc.vy = vy, sc.vz = vz;
		sc.particle_radius = 0.05f;
		ck_assert_int_eq(hsph_render_draw(r, &sc), HSPH_OK);
		const uint8_t *c = pixel(r, 80, 60);
		double green_over_red = (double)c[1] / (double)c[0];
		printf("render: depth order %s: centre pixel %u %u %u\n", swap ? "fast in front" : "slow in front", c[0], c[1], c[2]);
		ck_assert_msg(c[0] > 100, "centre pixel red %u: no particle drawn", c[0]);
		if (swap)
			ck_assert_msg(green_over_red > 0.9, "fast particle in front should be yellow, g/r = %g", green_over_red);
		else
			ck_assert_msg(green_over_red < 0.1, "slow particle in front should be red, g/r = %g", green_over_red);
	}
	hsph_renderer_destroy(r);
}
END_TEST

// Speeds map onto the red-to-yellow ramp: 0 red, speed_max yellow, half way half the green; the same
// holds for the rendered colour at the centre of each particle (lighting scales all channels alike).
START_TEST(test_speed_ramp)
{
	float rgb[3];
	hsph_render_speed_color(0.0f, 2.0f, rgb);
	ck_assert(rgb[0] == 1.0f && rgb[1] == 0.0f && rgb[2] == 0.0f);
	hsph_render_speed_color(2.0f, 2.0f, rgb);
	ck_assert(rgb[0] == 1.0f && rgb[1] == 1.0f && rgb[2] < 0.1f);
	hsph_render_speed_color(5.0f, 2.0f, rgb); // above the top: clamped to yellow
	ck_assert(rgb[1] == 1.0f);
	hsph_render_speed_color(1.0f, 2.0f, rgb);
	ck_assert(fabsf(rgb[1] - 0.5f) < 1e-6f);
	hsph_render_speed_color(NAN, 2.0f, rgb); // never NaN colours
	ck_assert(rgb[1] == 0.0f);

	hsph_render_settings s = plain_settings(240, 80);
	s.speed_max = 1.0f;
	hsph_renderer *r = make_renderer(&s);
	float x[3] = { -0.25f, 0.0f, 0.25f }, y[3] = { 0, 0, 0 }, z[3] = { 0, 0, 0 };
	float vx[3] = { 0.0f, 0.5f, 1.0f }, zero[3] = { 0, 0, 0 };
	hsph_render_scene sc = unit_scene();
	sc.particle_count = 3;
	sc.x = x, sc.y = y, sc.z = z, sc.vx = vx, sc.vy = zero, sc.vz = zero;
	sc.particle_radius = 0.04f;
	ck_assert_int_eq(hsph_render_draw(r, &sc), HSPH_OK);
	// Where particle k lands: x / (z_eye tan(fov/2)) of the half-height, from the centre.
	double half_h = 40.0, t = tan(20.0 * M_PI / 180.0);
	for (int k = 0; k < 3; ++k) {
		int px = (int)lround(120.0 + x[k] / t * half_h);
		const uint8_t *c = pixel(r, px, 40);
		double ratio = (double)c[1] / (double)c[0];
		printf("render: speed %.1f m/s: pixel %u %u %u, g/r %.3f\n", (double)vx[k], c[0], c[1], c[2], ratio);
		ck_assert_msg(fabs(ratio - vx[k]) < 0.05, "speed %g: g/r %g", (double)vx[k], ratio);
	}
	hsph_renderer_destroy(r);
}
END_TEST

// A fixed scale (speed_max > 0, what hemosph run sets for a run's pictures): the same speed gets the
// same colour in two frames whose fastest particles differ. With the scale from each frame
// (speed_max = 0) it does not, which is why runs fix it.
START_TEST(test_fixed_scale)
{
	uint8_t centre[2][2][3]; // [fixed][frame]
	for (int fixed = 0; fixed < 2; ++fixed) {
		hsph_render_settings s = plain_settings(160, 120);
		s.speed_max = fixed ? 2.0f : 0.0f;
		hsph_renderer *r = make_renderer(&s);
		for (int frame = 0; frame < 2; ++frame) {
			// The particle at the centre moves at 1 m/s in both frames; the other at 0.2 m/s in the
			// first, 1.8 m/s in the second.
			float x[2] = { 0.0f, 0.3f }, y[2] = { 0, 0 }, z[2] = { 0, 0 };
			float vx[2] = { 1.0f, frame == 0 ? 0.2f : 1.8f }, zero[2] = { 0, 0 };
			hsph_render_scene sc = unit_scene();
			sc.particle_count = 2;
			sc.x = x, sc.y = y, sc.z = z, sc.vx = vx, sc.vy = zero, sc.vz = zero;
			sc.particle_radius = 0.05f;
			ck_assert_int_eq(hsph_render_draw(r, &sc), HSPH_OK);
			memcpy(centre[fixed][frame], pixel(r, 80, 60), 3);
			printf("render: %s scale, frame %d: 1 m/s at the centre is %u %u %u\n", fixed ? "fixed" : "per-frame",
			       frame, centre[fixed][frame][0], centre[fixed][frame][1], centre[fixed][frame][2]);
		}
		hsph_renderer_destroy(r);
	}
	ck_assert_msg(memcmp(centre[1][0], centre[1][1], 3) == 0, "fixed scale: the same speed got two colours");
	ck_assert_msg(centre[1][0][0] > 100 && abs((int)centre[1][0][1] - (int)centre[1][0][0] / 2) < 15,
	              "fixed scale: 1 of 2 m/s should be half way up the ramp (g = r / 2)");
	ck_assert_msg(memcmp(centre[0][0], centre[0][1], 3) != 0, "per-frame scale: expected the colours to differ");
}
END_TEST

static size_t count_non_background(const hsph_renderer *r, const hsph_render_settings *s)
{
	int w, h;
	const uint8_t *rgb = hsph_renderer_pixels(r, &w, &h);
	uint8_t bg[3];
	for (int a = 0; a < 3; ++a)
		bg[a] = (uint8_t)(s->background[a] * 255.0f + 0.5f);
	size_t n = 0;
	for (size_t i = 0; i < (size_t)w * (size_t)h; ++i)
		n += memcmp(rgb + 3 * i, bg, 3) != 0;
	return n;
}

// One particle of radius R at distance D covers a disc of R / (D tan(fov/2)) half-heights: the
// fraction of lit pixels is pi r^2 / (w h) (perspective enlarges a sphere's outline by D/sqrt(D^2-R^2),
// 0.1 % here; the impostor is a flat disc, so the analytic disc is the expectation).
START_TEST(test_coverage_fraction)
{
	hsph_render_settings s = plain_settings(320, 240);
	hsph_renderer *r = make_renderer(&s);
	float zero = 0.0f;
	hsph_render_scene sc = unit_scene();
	sc.particle_count = 1;
	sc.x = &zero, sc.y = &zero, sc.z = &zero;
	sc.particle_radius = 0.1f;
	ck_assert_int_eq(hsph_render_draw(r, &sc), HSPH_OK);
	double radius_px = 0.1 / (1.0 * tan(20.0 * M_PI / 180.0)) * 120.0;
	double expected = M_PI * radius_px * radius_px / (320.0 * 240.0);
	double measured = (double)count_non_background(r, &s) / (320.0 * 240.0);
	printf("render: coverage of one particle %.4f, disc %.4f\n", measured, expected);
	ck_assert_msg(fabs(measured - expected) < 0.05 * expected, "coverage %g vs %g", measured, expected);
	// The same particle twice as far away: a quarter of the pixels.
	float back = -1.0f;
	sc.z = &back;
	ck_assert_int_eq(hsph_render_draw(r, &sc), HSPH_OK);
	double far = (double)count_non_background(r, &s) / (320.0 * 240.0);
	ck_assert_msg(fabs(far - 0.25 * expected) < 0.08 * 0.25 * expected, "coverage at 2 m %g vs %g", far, 0.25 * expected);
	hsph_renderer_destroy(r);
}
END_TEST

static unsigned char *read_file(const char *path, size_t *size)
{
	FILE *f = fopen(path, "rb");
	ck_assert_msg(f != NULL, "cannot open %s", path);
	fseek(f, 0, SEEK_END);
	long n = ftell(f);
	fseek(f, 0, SEEK_SET);
	unsigned char *b = malloc((size_t)n + 1);
	ck_assert(b != NULL);
	ck_assert(fread(b, 1, (size_t)n, f) == (size_t)n);
	fclose(f);
	*size = (size_t)n;
	return b;
}

static hsph_world *make_block_world(void)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.004f;
	def.num_threads = 1;
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.max[0] = 0.04f, b.max[1] = 0.06f, b.max[2] = 0.1f;
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
	for (int i = 0; i < 20; ++i)
		ck_assert_int_eq(hsph_world_step(w, 5e-4), HSPH_OK);
	return w;
}

// Pixels that read as tissue pink (r above g and b, g and b close) or as blood red (g and b dark).
static void count_colours(const hsph_renderer *r, size_t *pink, size_t *red)
{
	int w, h;
	const uint8_t *rgb = hsph_renderer_pixels(r, &w, &h);
	*pink = *red = 0;
	for (size_t i = 0; i < (size_t)w * (size_t)h; ++i) {
		int cr = rgb[3 * i], cg = rgb[3 * i + 1], cb = rgb[3 * i + 2];
		*pink += cr > 90 && cg > 50 && cr > cg + 15 && abs(cg - cb) < 25;
		*red += cr > 60 && cg < 25 && cb < 25;
	}
}

// What hemosph render does with files: a tissue mesh written as VTK and a free surface written as
// PLY, read back (hsph_vtk_read_mesh, hsph_mesh_boundary, hsph_ply_read_surface) and drawn: the
// picture has pixels of the tissue's pink and of the surface's blood red, which an empty frame of
// the same domain has not.
START_TEST(test_mesh_and_surface_files)
{
	hsph_world *w = make_block_world();
	char error[512];
	hsph_box_mesh_params bp = { { 0.06f, 0.0f, 0.03f }, { 0.09f, 0.03f, 0.07f }, { 3, 3, 4 } };
	hsph_mesh_data d;
	ck_assert_msg(hsph_mesh_generate_box(&bp, &d, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_mesh_def md;
	hsph_mesh_def_init(&md, sizeof md);
	md.name = "slab";
	md.node_count = d.node_count, md.nodes = d.nodes, md.tet_count = d.tet_count, md.tets = d.tets;
	hsph_mesh_id id;
	ck_assert_int_eq(hsph_world_add_mesh(w, &md, &id), HSPH_OK);
	hsph_mesh_data_free(&d);
	hsph_surface *surface = NULL;
	hsph_surface_def sd;
	hsph_surface_def_init(&sd, sizeof sd);
	ck_assert_int_eq(hsph_surface_create(&surface), HSPH_OK);
	ck_assert_int_eq(hsph_world_extract_surface(w, &sd, surface), HSPH_OK);
	const char *mesh_path = "render_test_mesh.vtk", *ply_path = "render_test_surface.ply";
	ck_assert_msg(hsph_vtk_write_mesh(w, id, mesh_path, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_msg(hsph_ply_write_surface(surface, ply_path, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_world_info info;
	ck_assert_int_eq(hsph_world_get_info(w, &info, sizeof info), HSPH_OK);
	hsph_surface_destroy(surface);
	hsph_world_destroy(w);

	hsph_mesh_data mesh;
	hsph_surface_dump sf;
	ck_assert_msg(hsph_vtk_read_mesh(mesh_path, &mesh, NULL, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_msg(hsph_ply_read_surface(ply_path, &sf, error, sizeof error) == HSPH_OK, "%s", error);
	uint32_t *tri = malloc(12 * mesh.tet_count * sizeof *tri);
	ck_assert_ptr_nonnull(tri);
	hsph_mesh_view mv;
	memset(&mv, 0, sizeof mv);
	ck_assert_msg(hsph_mesh_boundary(&mesh, tri, &mv.triangle_count, error, sizeof error) == HSPH_OK, "%s", error);
	mv.node_count = mesh.node_count, mv.positions = mesh.nodes, mv.triangles = tri;
	hsph_surface_view sv = { sf.vertex_count, sf.positions, sf.normals, sf.triangle_count, sf.triangles };

	hsph_render_settings s;
	hsph_render_settings_init(&s, sizeof s);
	s.width = 320, s.height = 240;
	s.mesh_opacity = 1.0f;
	s.draw_text = 0;
	hsph_renderer *r = make_renderer(&s);
	hsph_render_scene sc;
	memset(&sc, 0, sizeof sc);
	for (int a = 0; a < 3; ++a)
		sc.domain_min[a] = info.domain_min[a], sc.domain_max[a] = info.domain_max[a];
	size_t pink0, red0, pink, red;
	ck_assert_int_eq(hsph_render_draw(r, &sc), HSPH_OK);
	count_colours(r, &pink0, &red0);
	sc.meshes = &mv, sc.mesh_count = 1, sc.surface = &sv;
	ck_assert_int_eq(hsph_render_draw(r, &sc), HSPH_OK);
	count_colours(r, &pink, &red);
	printf("render: mesh %zu triangles, surface %zu triangles from files: %zu pink and %zu red pixels (empty "
	       "frame %zu, %zu)\n", mv.triangle_count, sv.triangle_count, pink, red, pink0, red0);
	ck_assert_uint_eq(pink0 + red0, 0);
	ck_assert_msg(pink > 500, "the mesh drew %zu pink pixels", pink);
	ck_assert_msg(red > 500, "the surface drew %zu red pixels", red);
	hsph_renderer_destroy(r);
	free(tri);
	hsph_mesh_data_free(&mesh);
	hsph_surface_dump_free(&sf);
	remove(mesh_path);
	remove(ply_path);
}
END_TEST

// A P6 header with the right size, the pixels that follow it, and the same bytes from a second
// renderer drawing the same world (a fresh context each: nothing carries over between frames).
START_TEST(test_ppm_and_reproducible)
{
	hsph_world *w = make_block_world();
	hsph_render_settings s;
	hsph_render_settings_init(&s, sizeof s);
	unsigned char *image[2];
	size_t size[2];
	char path[2][64];
	for (int k = 0; k < 2; ++k) {
		hsph_renderer *r = make_renderer(&s);
		ck_assert_int_eq(hsph_render_world(r, w, NULL), HSPH_OK);
		if (k == 0) {
			// The known scene: a block filling 0.4 x 0.6 x 1 of the domain's sides covers a good part
			// of the frame but not all of it.
			double fraction = (double)count_non_background(r, &s) / (640.0 * 480.0);
			printf("render: dam-break block covers %.3f of the frame\n", fraction);
			ck_assert_msg(fraction > 0.08 && fraction < 0.6, "coverage %g", fraction);
		}
		snprintf(path[k], sizeof path[k], "render_test_%d.ppm", k);
		char error[256];
		ck_assert_msg(hsph_renderer_write_ppm(r, path[k], error, sizeof error) == HSPH_OK, "%s", error);
		image[k] = read_file(path[k], &size[k]);
		hsph_renderer_destroy(r);
	}
	const char header[] = "P6\n640 480\n255\n";
	ck_assert_uint_eq(size[0], strlen(header) + 3u * 640u * 480u);
	ck_assert(memcmp(image[0], header, strlen(header)) == 0);
	ck_assert_uint_eq(size[0], size[1]);
	ck_assert_msg(memcmp(image[0], image[1], size[0]) == 0, "two renders of the same world differ");
	for (int k = 0; k < 2; ++k) {
		free(image[k]);
		remove(path[k]);
	}
	hsph_world_destroy(w);
}
END_TEST

// A triangle surface in front of the camera is drawn lit and opaque, a translucent mesh blends.
START_TEST(test_meshes_and_surface)
{
	hsph_render_settings s = plain_settings(100, 100);
	s.mesh_opacity = 0.5f;
	hsph_renderer *r = make_renderer(&s);
	// One tetrahedron around the origin and its four outward faces.
	static const float nodes[12] = { -0.2f, -0.2f, -0.2f, 0.2f, -0.2f, -0.2f, 0.0f, 0.2f, -0.2f, 0.0f, 0.0f, 0.2f };
	static const uint32_t tris[12] = { 0, 2, 1, 0, 1, 3, 1, 2, 3, 2, 0, 3 };
	hsph_mesh_view m;
	memset(&m, 0, sizeof m);
	m.node_count = 4;
	m.positions = nodes;
	m.triangle_count = 4;
	m.triangles = tris;
	hsph_render_scene sc = unit_scene();
	sc.meshes = &m;
	sc.mesh_count = 1;
	ck_assert_int_eq(hsph_render_draw(r, &sc), HSPH_OK);
	const uint8_t *c = pixel(r, 50, 55);
	uint8_t bg[3] = { (uint8_t)(s.background[0] * 255 + 0.5f), (uint8_t)(s.background[1] * 255 + 0.5f),
	                  (uint8_t)(s.background[2] * 255 + 0.5f) };
	printf("render: translucent tissue pixel %u %u %u over background %u %u %u\n", c[0], c[1], c[2], bg[0], bg[1], bg[2]);
	ck_assert_msg(c[0] > bg[0] + 20 && c[0] > c[2], "tissue should be pinkish: %u %u %u", c[0], c[1], c[2]);
	// Opaque: brighter than the half-transparent one.
	uint8_t half = c[0];
	hsph_renderer_destroy(r);
	s.mesh_opacity = 1.0f;
	r = make_renderer(&s);
	ck_assert_int_eq(hsph_render_draw(r, &sc), HSPH_OK);
	ck_assert_msg(pixel(r, 50, 55)[0] > half, "opaque tissue %u not above translucent %u", pixel(r, 50, 55)[0], half);
	hsph_renderer_destroy(r);
}
END_TEST

// The same pictures on either back end (docs/rendering.md): a frame of the block world with the box
// and the legend, and the tissue scene of test_meshes_and_surface, written as PPM to
// $HSPH_RENDER_FRAMES_OUT when it is set, and compared with the frames in $HSPH_RENDER_FRAMES_REF when
// that is set (`make check` renders them with OSMesa, then with an EGL build of the same tests:
// check-render-backends). The tolerance, fixed before the first comparison: at most 1 % of the
// pixels may differ by more than 16 in some channel, and the mean difference over all channels be at
// most 1 (rasterisers may round an edge pixel differently; a wrong colour, transform or depth test
// would differ in far more).
static void backend_frame(int k, hsph_renderer **out, hsph_world **world)
{
	*world = NULL;
	if (k == 0) {
		hsph_render_settings s;
		hsph_render_settings_init(&s, sizeof s);
		s.width = 320;
		s.height = 240;
		*out = make_renderer(&s);
		*world = make_block_world();
		ck_assert_int_eq(hsph_render_world(*out, *world, NULL), HSPH_OK);
		return;
	}
	hsph_render_settings s = plain_settings(120, 100);
	s.mesh_opacity = 0.6f;
	*out = make_renderer(&s);
	static const float nodes[12] = { -0.2f, -0.2f, -0.2f, 0.2f, -0.2f, -0.2f, 0.0f, 0.2f, -0.2f, 0.0f, 0.0f, 0.2f };
	static const uint32_t tris[12] = { 0, 2, 1, 0, 1, 3, 1, 2, 3, 2, 0, 3 };
	hsph_mesh_view m;
	memset(&m, 0, sizeof m);
	m.node_count = 4;
	m.positions = nodes;
	m.triangle_count = 4;
	m.triangles = tris;
	hsph_render_scene sc = unit_scene();
	sc.meshes = &m;
	sc.mesh_count = 1;
	ck_assert_int_eq(hsph_render_draw(*out, &sc), HSPH_OK);
}

START_TEST(test_same_pictures_on_every_backend)
{
	const char *out_dir = getenv("HSPH_RENDER_FRAMES_OUT"), *ref_dir = getenv("HSPH_RENDER_FRAMES_REF");
	printf("render: back end %s\n", hsph_render_backend());
	ck_assert(strcmp(hsph_render_backend(), "osmesa") == 0 || strcmp(hsph_render_backend(), "egl") == 0);
	for (int k = 0; k < 2; ++k) {
		hsph_renderer *r;
		hsph_world *w;
		backend_frame(k, &r, &w);
		char path[4096], error[256];
		if (out_dir) {
			snprintf(path, sizeof path, "%s/frame_%d.ppm", out_dir, k);
			ck_assert_msg(hsph_renderer_write_ppm(r, path, error, sizeof error) == HSPH_OK, "%s", error);
		}
		if (ref_dir) {
			snprintf(path, sizeof path, "%s/frame_%d.ppm", ref_dir, k);
			size_t size = 0;
			unsigned char *ref = read_file(path, &size);
			ck_assert_msg(ref != NULL, "no reference frame %s", path);
			int width = 0, height = 0;
			const uint8_t *px = hsph_renderer_pixels(r, &width, &height);
			char header[64];
			int header_len = snprintf(header, sizeof header, "P6\n%d %d\n255\n", width, height);
			ck_assert_uint_eq(size, (size_t)header_len + 3u * (size_t)width * (size_t)height);
			ck_assert(memcmp(ref, header, (size_t)header_len) == 0);
			size_t n = 3u * (size_t)width * (size_t)height, far = 0;
			double sum = 0.0;
			for (size_t i = 0; i < n; i += 3) {
				int worst = 0;
				for (int c = 0; c < 3; ++c) {
					int d = abs((int)px[i + c] - (int)ref[header_len + i + c]);
					sum += d;
					worst = d > worst ? d : worst;
				}
				far += worst > 16;
			}
			double far_fraction = (double)far / (double)(n / 3), mean = sum / (double)n;
			printf("render: frame %d on %s against %s: %.4f of the pixels differ by > 16, mean difference %.3f\n", k,
			       hsph_render_backend(), ref_dir, far_fraction, mean);
			ck_assert_msg(far_fraction <= 0.01 && mean <= 1.0, "frame %d: %.4f of the pixels differ by > 16, mean %.3f",
			              k, far_fraction, mean);
			free(ref);
		}
		hsph_renderer_destroy(r);
		if (w)
			hsph_world_destroy(w);
	}
}
END_TEST

START_TEST(test_bad_settings)
{
	hsph_render_settings s;
	hsph_render_settings_init(&s, sizeof s);
	s.width = 3;
	hsph_renderer *r = (hsph_renderer *)&s;
	char error[256] = "";
	ck_assert_int_eq(hsph_renderer_create(&s, &r, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert(r == NULL);
	ck_assert_msg(strstr(error, "width") && strstr(error, "3"), "%s", error);
	hsph_render_settings_init(&s, sizeof s);
	s.fov = NAN;
	ck_assert_int_eq(hsph_renderer_create(&s, &r, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(error, "fov"), "%s", error);
	memset(&s, 0, sizeof s); // never initialised
	ck_assert_int_eq(hsph_renderer_create(&s, &r, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(error, "hsph_render_settings_init"), "%s", error);
	ck_assert_int_eq(hsph_renderer_create(NULL, &r, NULL, 0), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_render_draw(NULL, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_renderer_destroy(NULL);
	ck_assert(hsph_renderer_pixels(NULL, NULL, NULL) == NULL);
}
END_TEST

int main(void)
{
	Suite *s = suite_create("render");
	TCase *tc = tcase_create("render");
	tcase_set_timeout(tc, 120);
	tcase_add_test(tc, test_depth_order);
	tcase_add_test(tc, test_speed_ramp);
	tcase_add_test(tc, test_fixed_scale);
	tcase_add_test(tc, test_coverage_fraction);
	tcase_add_test(tc, test_ppm_and_reproducible);
	tcase_add_test(tc, test_meshes_and_surface);
	tcase_add_test(tc, test_mesh_and_surface_files);
	tcase_add_test(tc, test_bad_settings);
	tcase_add_test(tc, test_same_pictures_on_every_backend);
	suite_add_tcase(s, tc);
	SRunner *runner = srunner_create(s);
	srunner_run_all(runner, CK_NORMAL);
	int failed = srunner_ntests_failed(runner);
	srunner_free(runner);
	return failed == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}
