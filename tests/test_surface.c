// Tests of src/fluid/surface.c and surface_bricks.c (free surface by marching tetrahedra) and src/io/io_ply.c: the geometry and
// topology of the extracted mesh checked against the fluid it should bound (closed 2-manifold,
// Euler characteristic, enclosed volume against the fluid volume N dx^3, outward normals, the flat
// face at the nominal boundary, walls), determinism across thread counts, misuse, and the PLY file.
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "hemosph/hemosph.h"
#include "hemosph/io.h"
#include "hemosph/surface.h"
#include "suites.h"
#include "test_util.h"
#include "world/world.h"

// ---------------------------------------------------------------------------------------------
// Worlds
// ---------------------------------------------------------------------------------------------

#define DX 0.001f // the library's default spacing, h = 2 dx

static hsph_world *make_world(float gravity, int threads)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.gravity[1] = gravity;
	def.num_threads = threads;
	for (int a = 0; a < 3; ++a) {
		def.domain_min[a] = 0.0f;
		def.domain_max[a] = 0.05f;
	}
	hsph_world *w = NULL;
	char error[512];
	hsph_result r = hsph_world_create(&def, &w, error, sizeof error);
	ck_assert_msg(r == HSPH_OK, "%s", error);
	return w;
}

// Lattice points of spacing DX within `radius` of `centre`; returns how many were added.
static size_t add_ball(hsph_world *w, const float centre[3], float radius)
{
	int n = (int)ceilf(radius / DX) + 1;
	size_t cap = (size_t)(2 * n + 1) * (size_t)(2 * n + 1) * (size_t)(2 * n + 1);
	float *p = malloc(3 * cap * sizeof *p);
	ck_assert_ptr_nonnull(p);
	size_t count = 0;
	for (int k = -n; k <= n; ++k)
		for (int j = -n; j <= n; ++j)
			for (int i = -n; i <= n; ++i) {
				float d[3] = { (float)i * DX, (float)j * DX, (float)k * DX };
				if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > radius * radius)
					continue;
				for (int a = 0; a < 3; ++a)
					p[3 * count + a] = centre[a] + d[a];
				++count;
			}
	ck_assert_int_eq(hsph_world_add_particles(w, count, p, NULL, NULL), HSPH_OK);
	free(p);
	return count;
}

// One short step with the world's gravity: the densities become the SPH sums (the colour field
// divides by them), the particles barely move.
static void settle_densities(hsph_world *w)
{
	test_step_ok(w, 1e-6);
}

// The volume the particles fill: N dx^3, each lattice site owning a cube of side dx (a block of
// n^3 particles fills exactly its n dx cube). Not N m / rho0: the mass is calibrated so that the
// lattice sums to rho0 with the spiky density kernel, which makes m / rho0 = 0.81 dx^3 at h = 2 dx.
static double fluid_volume(const hsph_world *w)
{
	hsph_world_info info;
	memset(&info, 0, sizeof info);
	ck_assert_int_eq(hsph_world_get_info(w, &info, sizeof info), HSPH_OK);
	return (double)info.particles * (double)DX * DX * DX;
}

static hsph_surface *extract(hsph_world *w, float cell_fraction, hsph_surface_view *view)
{
	hsph_surface *s = NULL;
	ck_assert_int_eq(hsph_surface_create(&s), HSPH_OK);
	hsph_surface_def def;
	hsph_surface_def_init(&def, sizeof def);
	if (cell_fraction > 0.0f)
		def.cell_fraction = cell_fraction;
	hsph_result r = hsph_world_extract_surface(w, &def, s);
	ck_assert_msg(r == HSPH_OK, "extract: %s: %s", hsph_result_string(r), hsph_world_last_error(w));
	ck_assert_int_eq(hsph_surface_get_view(s, view, sizeof *view), HSPH_OK);
	return s;
}

// ---------------------------------------------------------------------------------------------
// Mesh analysis (independent of the extraction code: only the view's arrays)
// ---------------------------------------------------------------------------------------------

typedef struct component {
	size_t vertices, triangles;
	long euler;               // V - E + F
	double volume;            // m^3, divergence theorem, positive for outward orientation
	double centre[3];         // mean of its vertices
} component;

typedef struct mesh_report {
	size_t bad_directed;      // directed edges used twice, or without their reverse
	size_t bad_fans;          // vertices whose triangles do not form a single fan (pinched, open)
	size_t unused_vertices;
	size_t bad_indices;
	size_t degenerate;        // triangles of (near) zero area
	double min_area;          // m^2
	double min_vertex_distance; // m, between distinct vertices
	size_t bad_normals;       // not unit length
	size_t components;
	component comp[8];
	long euler;
	double volume;
} mesh_report;

typedef struct half_edge {
	uint64_t key;             // from << 32 | to
	uint32_t triangle;
} half_edge;

static int compare_half_edge(const void *a, const void *b)
{
	uint64_t x = ((const half_edge *)a)->key, y = ((const half_edge *)b)->key;
	return (x > y) - (x < y);
}

static const half_edge *find_half_edge(const half_edge *h, size_t n, uint64_t key)
{
	size_t lo = 0, hi = n;
	while (lo < hi) {
		size_t mid = lo + (hi - lo) / 2;
		if (h[mid].key < key)
			lo = mid + 1;
		else
			hi = mid;
	}
	return lo < n && h[lo].key == key ? &h[lo] : NULL;
}

static uint32_t find_root(uint32_t *parent, uint32_t v)
{
	while (parent[v] != v) {
		parent[v] = parent[parent[v]];
		v = parent[v];
	}
	return v;
}

static const float *sort_x; // for compare_by_x
static int compare_by_x(const void *a, const void *b)
{
	float x = sort_x[3 * *(const uint32_t *)a], y = sort_x[3 * *(const uint32_t *)b];
	return (x > y) - (x < y);
}

static void analyse(const hsph_surface_view *v, mesh_report *m)
{
	memset(m, 0, sizeof *m);
	const size_t nv = v->vertex_count, nt = v->triangle_count;
	m->min_area = INFINITY;
	m->min_vertex_distance = INFINITY;
	if (nv == 0 && nt == 0)
		return;
	half_edge *he = malloc(3 * nt * sizeof *he + 1);
	uint32_t *degree = calloc(nv + 1, sizeof *degree);
	uint32_t *some_triangle = malloc((nv + 1) * sizeof *some_triangle);
	uint32_t *parent = malloc((nv + 1) * sizeof *parent);
	uint32_t *order = malloc((nv + 1) * sizeof *order);
	ck_assert(he && degree && some_triangle && parent && order);
	for (size_t i = 0; i < nv; ++i)
		parent[i] = (uint32_t)i;
	const uint32_t *t = v->triangles;
	const float *p = v->positions;
	for (size_t f = 0; f < nt; ++f) {
		for (int k = 0; k < 3; ++k)
			if (t[3 * f + k] >= nv)
				m->bad_indices++;
		if (m->bad_indices)
			continue;
		for (int k = 0; k < 3; ++k) {
			uint32_t a = t[3 * f + k], b = t[3 * f + (k + 1) % 3];
			he[3 * f + k].key = (uint64_t)a << 32 | b;
			he[3 * f + k].triangle = (uint32_t)f;
			degree[a]++;
			some_triangle[a] = (uint32_t)f;
			uint32_t ra = find_root(parent, a), rb = find_root(parent, b);
			if (ra != rb)
				parent[ra] = rb;
		}
		double e1[3], e2[3];
		for (int a = 0; a < 3; ++a) {
			e1[a] = (double)p[3 * t[3 * f + 1] + a] - p[3 * t[3 * f] + a];
			e2[a] = (double)p[3 * t[3 * f + 2] + a] - p[3 * t[3 * f] + a];
		}
		double c[3] = { e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0] };
		double area = 0.5 * sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
		if (area < m->min_area)
			m->min_area = area;
		if (!(area > 1e-16)) // (1e-8 m)^2: far below a cell of 5e-4 m
			m->degenerate++;
	}
	if (m->bad_indices)
		goto done;
	qsort(he, 3 * nt, sizeof *he, compare_half_edge);
	for (size_t e = 0; e < 3 * nt; ++e) {
		if (e > 0 && he[e].key == he[e - 1].key)
			m->bad_directed++;
		uint64_t rev = (he[e].key << 32) | (he[e].key >> 32);
		if (find_half_edge(he, 3 * nt, rev) == NULL)
			m->bad_directed++;
	}
	// Walk the fan of triangles around each vertex: in triangle (v, a, b) the next triangle around v
	// holds the half-edge v -> b. A manifold vertex comes back after exactly `degree` steps.
	for (size_t vi = 0; vi < nv; ++vi) {
		if (degree[vi] == 0) {
			m->unused_vertices++;
			continue;
		}
		uint32_t f = some_triangle[vi], steps = 0;
		do {
			int k = t[3 * f] == vi ? 0 : t[3 * f + 1] == vi ? 1 : 2;
			uint32_t prev = t[3 * f + (k + 2) % 3];
			const half_edge *next = find_half_edge(he, 3 * nt, (uint64_t)vi << 32 | prev);
			if (next == NULL)
				break;
			f = next->triangle;
			++steps;
		} while (f != some_triangle[vi] && steps <= degree[vi]);
		if (f != some_triangle[vi] || steps != degree[vi])
			m->bad_fans++;
	}
	// Components, each with its Euler characteristic and volume.
	uint32_t roots[8];
	for (size_t vi = 0; vi < nv; ++vi) {
		if (degree[vi] == 0)
			continue;
		uint32_t r = find_root(parent, (uint32_t)vi);
		size_t c = 0;
		while (c < m->components && roots[c] != r)
			++c;
		if (c == m->components) {
			if (m->components == 8)
				continue;
			roots[m->components++] = r;
		}
		m->comp[c].vertices++;
		for (int a = 0; a < 3; ++a)
			m->comp[c].centre[a] += p[3 * vi + a];
	}
	for (size_t f = 0; f < nt; ++f) {
		uint32_t r = find_root(parent, t[3 * f]);
		size_t c = 0;
		while (c < m->components && roots[c] != r)
			++c;
		if (c == m->components)
			continue;
		const float *a = p + 3 * t[3 * f], *b = p + 3 * t[3 * f + 1], *d = p + 3 * t[3 * f + 2];
		double vol = (double)a[0] * ((double)b[1] * d[2] - (double)b[2] * d[1]) -
		             (double)a[1] * ((double)b[0] * d[2] - (double)b[2] * d[0]) +
		             (double)a[2] * ((double)b[0] * d[1] - (double)b[1] * d[0]);
		m->comp[c].volume += vol / 6.0;
		m->comp[c].triangles++;
	}
	for (size_t c = 0; c < m->components; ++c) {
		// Closed: every edge is in two triangles, so E = 3 F / 2.
		m->comp[c].euler = (long)m->comp[c].vertices - (long)(3 * m->comp[c].triangles / 2) + (long)m->comp[c].triangles;
		for (int a = 0; a < 3; ++a)
			m->comp[c].centre[a] /= (double)m->comp[c].vertices;
		m->euler += m->comp[c].euler;
		m->volume += m->comp[c].volume;
	}
	// Duplicate vertices: sort by x and compare neighbours within the smallest distance so far.
	for (size_t i = 0; i < nv; ++i)
		order[i] = (uint32_t)i;
	sort_x = p;
	qsort(order, nv, sizeof *order, compare_by_x);
	for (size_t i = 0; i < nv; ++i)
		for (size_t j = i + 1; j < nv; ++j) {
			double dx = (double)p[3 * order[j]] - p[3 * order[i]];
			if (dx >= m->min_vertex_distance || dx > 1e-5)
				break;
			double d2 = 0.0;
			for (int a = 0; a < 3; ++a) {
				double e = (double)p[3 * order[j] + a] - p[3 * order[i] + a];
				d2 += e * e;
			}
			if (sqrt(d2) < m->min_vertex_distance)
				m->min_vertex_distance = sqrt(d2);
		}
	for (size_t i = 0; i < nv; ++i) {
		const float *n = v->normals + 3 * i;
		double len = sqrt((double)n[0] * n[0] + (double)n[1] * n[1] + (double)n[2] * n[2]);
		if (!(fabs(len - 1.0) < 1e-5))
			m->bad_normals++;
	}
done:
	free(he);
	free(degree);
	free(some_triangle);
	free(parent);
	free(order);
}

// The properties every extracted surface must have: a closed, consistently oriented 2-manifold
// with shared vertices, unit normals and no degenerate triangles.
static void assert_closed_manifold(const mesh_report *m)
{
	ck_assert_uint_eq(m->bad_indices, 0);
	ck_assert_msg(m->bad_directed == 0, "%zu directed edges unpaired or used twice", m->bad_directed);
	ck_assert_msg(m->bad_fans == 0, "%zu vertices are not manifold", m->bad_fans);
	ck_assert_uint_eq(m->unused_vertices, 0);
	ck_assert_msg(m->degenerate == 0, "%zu degenerate triangles (smallest area %g m^2)", m->degenerate, m->min_area);
	// No two vertices in one place (1e-7 m = 1e-4 of a cell).
	ck_assert_msg(m->min_vertex_distance > 1e-7, "two vertices %g m apart", m->min_vertex_distance);
	ck_assert_uint_eq(m->bad_normals, 0);
}

// How well the vertex normals (from the colour-field gradient) agree with the geometry: for every
// corner of every triangle, the cosine between the vertex normal and the triangle's own normal
// (p1 - p0) x (p2 - p0), which counter-clockwise orientation makes outward.
typedef struct normal_report {
	size_t disagree;          // corners whose cosine is <= 0
	double min_cos, mean_cos;
} normal_report;

static void compare_normals(const hsph_surface_view *v, normal_report *r)
{
	r->disagree = 0;
	r->min_cos = 1.0;
	r->mean_cos = 0.0;
	for (size_t f = 0; f < v->triangle_count; ++f) {
		const uint32_t *t = v->triangles + 3 * f;
		double e1[3], e2[3];
		for (int a = 0; a < 3; ++a) {
			e1[a] = (double)v->positions[3 * t[1] + a] - v->positions[3 * t[0] + a];
			e2[a] = (double)v->positions[3 * t[2] + a] - v->positions[3 * t[0] + a];
		}
		double n[3] = { e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0] };
		double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
		for (int k = 0; k < 3; ++k) {
			const float *vn = v->normals + 3 * t[k];
			double cosine = (n[0] * vn[0] + n[1] * vn[1] + n[2] * vn[2]) / len;
			r->disagree += !(cosine > 0.0);
			if (cosine < r->min_cos)
				r->min_cos = cosine;
			r->mean_cos += cosine;
		}
	}
	if (v->triangle_count > 0)
		r->mean_cos /= 3.0 * (double)v->triangle_count;
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

// A ball of ~900 particles (radius 6 dx): one closed sphere (chi = 2) enclosing the fluid volume
// N dx^3 within 10 %, with the normals pointing away from the centre. Both resolutions.
START_TEST(test_ball_is_a_closed_sphere)
{
	hsph_world *w = make_world(0.0f, 2);
	const float centre[3] = { 0.025f, 0.025f, 0.025f };
	const float radius = 6.0f * DX;
	size_t n = add_ball(w, centre, radius);
	ck_assert_uint_gt(n, 800);
	settle_densities(w);
	const double fluid = fluid_volume(w);
	const double r_fluid = cbrt(3.0 * fluid / (4.0 * M_PI));
	const float fractions[2] = { 0.5f, 0.25f };
	for (int f = 0; f < 2; ++f) {
		hsph_surface_view v;
		hsph_surface *s = extract(w, fractions[f], &v);
		mesh_report m;
		analyse(&v, &m);
		assert_closed_manifold(&m);
		ck_assert_uint_eq(m.components, 1);
		ck_assert_int_eq(m.euler, 2);
		double err = m.volume / fluid - 1.0;
		fprintf(stderr, "surface: ball of %zu particles, cell %.2f h: %zu vertices, %zu triangles, volume %+.2f %%\n", n,
		        fractions[f], v.vertex_count, v.triangle_count, 100.0 * err);
		ck_assert_msg(fabs(err) < 0.10, "enclosed volume %g m^3 vs fluid volume %g m^3", m.volume, fluid);
		// Outward normals, and vertices on the sphere of the fluid's volume (within a lattice spacing).
		size_t inward = 0, off_sphere = 0;
		for (size_t i = 0; i < v.vertex_count; ++i) {
			double d[3], r = 0.0, dot = 0.0;
			for (int a = 0; a < 3; ++a) {
				d[a] = (double)v.positions[3 * i + a] - centre[a];
				r += d[a] * d[a];
				dot += d[a] * v.normals[3 * i + a];
			}
			r = sqrt(r);
			inward += !(dot > 0.0);
			off_sphere += !(fabs(r - r_fluid) < DX);
		}
		ck_assert_msg(inward == 0, "%zu normals point inward", inward);
		ck_assert_msg(off_sphere == 0, "%zu vertices farther than dx from the sphere of radius %g m", off_sphere, r_fluid);
		// Every triangle faces away from the centre, and the gradient normals agree with the faces.
		size_t inward_faces = 0;
		for (size_t tri = 0; tri < v.triangle_count; ++tri) {
			const uint32_t *t = v.triangles + 3 * tri;
			double e1[3], e2[3], c[3];
			for (int a = 0; a < 3; ++a) {
				e1[a] = (double)v.positions[3 * t[1] + a] - v.positions[3 * t[0] + a];
				e2[a] = (double)v.positions[3 * t[2] + a] - v.positions[3 * t[0] + a];
				c[a] = ((double)v.positions[3 * t[0] + a] + v.positions[3 * t[1] + a] + v.positions[3 * t[2] + a]) / 3.0 -
				       centre[a];
			}
			double fn[3] = { e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
				             e1[0] * e2[1] - e1[1] * e2[0] };
			inward_faces += !(fn[0] * c[0] + fn[1] * c[1] + fn[2] * c[2] > 0.0);
		}
		ck_assert_msg(inward_faces == 0, "%zu triangles face the centre", inward_faces);
		normal_report nr;
		compare_normals(&v, &nr);
		fprintf(stderr, "surface: ball, cell %.2f h: vertex vs face normal cosine min %.3f, mean %.4f\n", fractions[f],
		        nr.min_cos, nr.mean_cos);
		ck_assert_msg(nr.disagree == 0, "%zu vertex normals disagree with their triangle (min cosine %g)", nr.disagree,
		              nr.min_cos);
		// The faces of marching tetrahedra zigzag across the lattice's diagonals by up to ~50 degrees at
		// cells of h / 2; the gradient normals are the smooth ones.
		ck_assert_msg(nr.mean_cos > 0.9, "vertex normals agree with the faces only to a mean cosine of %g", nr.mean_cos);
		hsph_surface_destroy(s);
	}
	hsph_world_destroy(w);
}
END_TEST

// Two balls 6 h apart: two closed components, each a sphere with its own volume.
START_TEST(test_two_blobs_two_components)
{
	hsph_world *w = make_world(0.0f, 2);
	const float c1[3] = { 0.015f, 0.025f, 0.025f }, c2[3] = { 0.035f, 0.025f, 0.025f };
	size_t n1 = add_ball(w, c1, 4.0f * DX);
	size_t n2 = add_ball(w, c2, 4.0f * DX);
	settle_densities(w);
	hsph_surface_view v;
	hsph_surface *s = extract(w, 0.0f, &v);
	mesh_report m;
	analyse(&v, &m);
	assert_closed_manifold(&m);
	ck_assert_uint_eq(m.components, 2);
	double each = fluid_volume(w) / (double)(n1 + n2) * (double)n1;
	for (size_t c = 0; c < 2; ++c) {
		ck_assert_int_eq(m.comp[c].euler, 2);
		fprintf(stderr, "surface: two blobs of %zu and %zu particles: component %zu, volume %+.2f %%\n", n1, n2, c,
		        100.0 * (m.comp[c].volume / each - 1.0));
		ck_assert_msg(fabs(m.comp[c].volume / each - 1.0) < 0.10, "component %zu: volume %g vs %g m^3", c,
		              m.comp[c].volume, each);
	}
	// One around each centre.
	int near1 = 0, near2 = 0;
	for (size_t c = 0; c < 2; ++c) {
		near1 += fabs(m.comp[c].centre[0] - c1[0]) < 0.5 * DX;
		near2 += fabs(m.comp[c].centre[0] - c2[0]) < 0.5 * DX;
	}
	ck_assert_int_eq(near1, 1);
	ck_assert_int_eq(near2, 1);
	hsph_surface_destroy(s);
	hsph_world_destroy(w);
}
END_TEST

// A block resting in the corner of the domain (three walls) under gravity, after some steps: the
// walls mirror the colour field and the surface closes along them at the wall planes, around the
// fluid volume N dx^3 (the block's own cube: its first layer is dx / 2 from each wall).
START_TEST(test_block_on_walls_closes)
{
	hsph_world *w = make_world(-9.81f, 2);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.max[0] = 10 * DX;
	b.max[1] = 16 * DX;
	b.max[2] = 10 * DX;
	size_t n = 0;
	ck_assert_int_eq(hsph_world_add_block(w, &b, &n), HSPH_OK);
	for (int i = 0; i < 20; ++i)
		test_step_ok(w, HSPH_DT_AUTO);
	const float fractions[2] = { 0.5f, 0.25f };
	for (int f = 0; f < 2; ++f) {
		hsph_surface_view v;
		hsph_surface *s = extract(w, fractions[f], &v);
		mesh_report m;
		analyse(&v, &m);
		assert_closed_manifold(&m);
		ck_assert_uint_eq(m.components, 1);
		ck_assert_int_eq(m.euler, 2);
		double err = m.volume / fluid_volume(w) - 1.0;
		normal_report nr;
		compare_normals(&v, &nr);
		// The vertices with a wall's normal lie on that wall's plane, exactly.
		size_t on_walls = 0, off_plane = 0;
		for (size_t i = 0; i < v.vertex_count; ++i)
			for (int a = 0; a < 3; ++a)
				if (v.normals[3 * i + a] == -1.0f) {
					++on_walls;
					off_plane += v.positions[3 * i + a] != 0.0f;
				}
		fprintf(stderr,
		        "surface: block of %zu particles on three walls, cell %.2f h: volume %+.2f %%, %zu vertices on the walls, "
		        "normal cosine min %.3f mean %.4f\n",
		        n, fractions[f], 100.0 * err, on_walls, nr.min_cos, nr.mean_cos);
		ck_assert_msg(fabs(err) < 0.10, "volume %g vs %g m^3", m.volume, fluid_volume(w));
		ck_assert_uint_gt(on_walls, 100);
		ck_assert_uint_eq(off_plane, 0);
		// At the rim, where the free surface meets a wall at a right angle, the rim triangles lean
		// between the wall's normal and the free surface's, at up to ~70 degrees from either.
		ck_assert_msg(nr.disagree == 0, "%zu vertex normals disagree with their triangle (min cosine %g)", nr.disagree,
		              nr.min_cos);
		ck_assert_msg(nr.mean_cos > 0.9, "mean vertex/face normal cosine %g", nr.mean_cos);
		hsph_surface_destroy(s);
	}
	hsph_world_destroy(w);
}
END_TEST

// A slab covering the floor of a small box, at rest without gravity: its flat top face lies half a
// spacing above the top particle layer (where the lattice's volume ends; the calibration of the
// default iso value aims there), the five walls close it, and it encloses N dx^3.
START_TEST(test_flat_face_at_nominal_boundary)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.gravity[1] = 0.0f;
	def.num_threads = 2;
	const float size[3] = { 12 * DX, 30 * DX, 12 * DX };
	for (int a = 0; a < 3; ++a) {
		def.domain_min[a] = 0.0f;
		def.domain_max[a] = size[a];
	}
	hsph_world *w = NULL;
	char error[512];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.max[0] = size[0];
	b.max[1] = 8 * DX;
	b.max[2] = size[2];
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
	settle_densities(w);
	const float fractions[2] = { 0.5f, 0.25f };
	for (int f = 0; f < 2; ++f) {
		hsph_surface_view v;
		hsph_surface *s = extract(w, fractions[f], &v);
		mesh_report m;
		analyse(&v, &m);
		assert_closed_manifold(&m);
		ck_assert_uint_eq(m.components, 1);
		ck_assert_int_eq(m.euler, 2);
		// The top face: the vertices that face up, away from the walls' rims.
		double sum = 0.0, lo = INFINITY, hi = -INFINITY;
		size_t top = 0;
		for (size_t i = 0; i < v.vertex_count; ++i) {
			const float *p = v.positions + 3 * i;
			if (!(v.normals[3 * i + 1] > 0.9f && p[1] > 4 * DX))
				continue;
			++top;
			sum += p[1];
			lo = p[1] < lo ? p[1] : lo;
			hi = p[1] > hi ? p[1] : hi;
		}
		ck_assert_uint_gt(top, 100);
		const double mean = sum / (double)top, nominal = 8 * DX;
		double err = m.volume / fluid_volume(w) - 1.0;
		fprintf(stderr,
		        "surface: flat face, cell %.2f h: top at %+.3f dx from the nominal boundary (range %+.3f .. %+.3f dx), "
		        "volume %+.2f %%\n",
		        fractions[f], (mean - nominal) / DX, (lo - nominal) / DX, (hi - nominal) / DX, 100.0 * err);
		ck_assert_msg(fabs(mean - nominal) < 0.05 * DX, "the top face is at %g m, the nominal boundary at %g m", mean,
		              nominal);
		ck_assert_msg(fabs(err) < 0.02, "volume %g vs %g m^3", m.volume, fluid_volume(w));
		hsph_surface_destroy(s);
	}
	hsph_world_destroy(w);
}
END_TEST

static void assert_same_view(const hsph_surface_view *a, const hsph_surface_view *b)
{
	ck_assert_uint_eq(a->vertex_count, b->vertex_count);
	ck_assert_uint_eq(a->triangle_count, b->triangle_count);
	ck_assert(memcmp(a->positions, b->positions, 3 * a->vertex_count * sizeof *a->positions) == 0);
	ck_assert(memcmp(a->normals, b->normals, 3 * a->vertex_count * sizeof *a->normals) == 0);
	ck_assert(memcmp(a->triangles, b->triangles, 3 * a->triangle_count * sizeof *a->triangles) == 0);
}

// A collapsing dam of ~4000 particles: the same particles give bitwise the same mesh on 1, 2 and 3
// threads, at both resolutions.
START_TEST(test_deterministic_across_threads)
{
	hsph_world *w = make_world(-9.81f, 2);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.max[0] = 12 * DX;
	b.max[1] = 24 * DX;
	b.max[2] = 14 * DX;
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
	for (int i = 0; i < 60; ++i)
		test_step_ok(w, HSPH_DT_AUTO);
	const float fractions[2] = { 0.5f, 0.25f };
	for (int f = 0; f < 2; ++f) {
		hsph_surface_view ref;
		ck_assert_int_eq(hsph_world_set_num_threads(w, 1), HSPH_OK);
		hsph_surface *s1 = extract(w, fractions[f], &ref);
		ck_assert_uint_gt(ref.triangle_count, 1000);
		for (int threads = 2; threads <= 3; ++threads) {
			ck_assert_int_eq(hsph_world_set_num_threads(w, threads), HSPH_OK);
			hsph_surface_view v;
			hsph_surface *s = extract(w, fractions[f], &v);
			assert_same_view(&ref, &v);
			hsph_surface_destroy(s);
		}
		hsph_surface_destroy(s1);
	}
	hsph_world_destroy(w);
}
END_TEST

// Extracting the same frame again reuses the buffers (no allocation) and gives the same mesh.
START_TEST(test_buffers_are_reused)
{
	hsph_world *w = make_world(0.0f, 2);
	const float centre[3] = { 0.02f, 0.02f, 0.02f };
	add_ball(w, centre, 5.0f * DX);
	settle_densities(w);
	hsph_surface_view a, b;
	hsph_surface *s = extract(w, 0.0f, &a);
	hsph_surface_def def;
	hsph_surface_def_init(&def, sizeof def);
	ck_assert_int_eq(hsph_world_extract_surface(w, &def, s), HSPH_OK);
	ck_assert_int_eq(hsph_surface_get_view(s, &b, sizeof b), HSPH_OK);
	ck_assert_ptr_eq(a.positions, b.positions);
	ck_assert_ptr_eq(a.normals, b.normals);
	ck_assert_ptr_eq(a.triangles, b.triangles);
	ck_assert_uint_eq(a.triangle_count, b.triangle_count);
	hsph_surface_destroy(s);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_empty_world_gives_empty_surface)
{
	hsph_world *w = make_world(-9.81f, 1);
	hsph_surface_view v;
	hsph_surface *s = extract(w, 0.0f, &v);
	ck_assert_uint_eq(v.vertex_count, 0);
	ck_assert_uint_eq(v.triangle_count, 0);
	// A world that had fluid and lost it all.
	const float centre[3] = { 0.02f, 0.02f, 0.02f };
	add_ball(w, centre, 3.0f * DX);
	hsph_surface_def def;
	hsph_surface_def_init(&def, sizeof def);
	ck_assert_int_eq(hsph_world_extract_surface(w, &def, s), HSPH_OK);
	ck_assert_int_eq(hsph_surface_get_view(s, &v, sizeof v), HSPH_OK);
	ck_assert_uint_gt(v.triangle_count, 0);
	hsph_particle_view pv;
	ck_assert_int_eq(hsph_world_get_particles(w, &pv, sizeof pv), HSPH_OK);
	uint32_t *ids = malloc(pv.count * sizeof *ids);
	ck_assert_ptr_nonnull(ids);
	memcpy(ids, pv.id, pv.count * sizeof *ids);
	ck_assert_int_eq(hsph_world_remove_particles(w, pv.count, ids), HSPH_OK);
	free(ids);
	ck_assert_int_eq(hsph_world_extract_surface(w, &def, s), HSPH_OK);
	ck_assert_int_eq(hsph_surface_get_view(s, &v, sizeof v), HSPH_OK);
	ck_assert_uint_eq(v.vertex_count, 0);
	ck_assert_uint_eq(v.triangle_count, 0);
	hsph_surface_destroy(s);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_misuse_is_rejected)
{
	hsph_world *w = make_world(0.0f, 1);
	hsph_surface *s = NULL;
	ck_assert_int_eq(hsph_surface_create(NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_surface_create(&s), HSPH_OK);
	hsph_surface_def def;
	hsph_surface_def_init(&def, sizeof def);
	ck_assert_float_eq(def.cell_fraction, 0.5f);
	ck_assert_float_eq(def.iso, 0.0f); // calibrated per world
	hsph_surface_def_init(NULL, sizeof def); // no-op
	ck_assert_int_eq(hsph_world_extract_surface(NULL, &def, s), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_extract_surface(w, NULL, s), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_extract_surface(w, &def, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_surface_view v;
	ck_assert_int_eq(hsph_surface_get_view(NULL, &v, sizeof v), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_surface_get_view(s, NULL, sizeof v), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_surface_destroy(NULL);
	// A definition that never saw hsph_surface_def_init().
	hsph_surface_def raw;
	memset(&raw, 0, sizeof raw);
	raw.cell_fraction = 0.5f;
	raw.iso = 0.5f;
	ck_assert_int_eq(hsph_world_extract_surface(w, &raw, s), HSPH_ERROR_INVALID_ARGUMENT);
	// Out-of-range values are named with their range.
	hsph_surface_def bad = def;
	bad.cell_fraction = 0.05f;
	ck_assert_int_eq(hsph_world_extract_surface(w, &bad, s), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "cell_fraction"));
	bad = def;
	bad.iso = NAN;
	ck_assert_int_eq(hsph_world_extract_surface(w, &bad, s), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "iso"));
	bad.iso = 1.0f;
	ck_assert_int_eq(hsph_world_extract_surface(w, &bad, s), HSPH_ERROR_INVALID_ARGUMENT);
	bad.iso = -0.1f;
	ck_assert_int_eq(hsph_world_extract_surface(w, &bad, s), HSPH_ERROR_INVALID_ARGUMENT);
	// During a step (as from a callback): refused with HSPH_ERROR_STATE.
	w->in_step = 1;
	ck_assert_int_eq(hsph_world_extract_surface(w, &def, s), HSPH_ERROR_STATE);
	w->in_step = 0;
	// An older, shorter definition gets the defaults for what it lacks.
	hsph_surface_def old;
	hsph_surface_def_init(&old, offsetof(hsph_surface_def, iso));
	ck_assert_uint_eq(old.struct_size, offsetof(hsph_surface_def, iso));
	ck_assert_int_eq(hsph_world_extract_surface(w, &old, s), HSPH_OK);
	// The calibrated iso value: misuse, and a value inside the fluid's range.
	float iso = 0.0f;
	ck_assert_int_eq(hsph_world_get_surface_iso(NULL, &iso), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_get_surface_iso(w, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_get_surface_iso(w, &iso), HSPH_OK);
	ck_assert(iso > 0.0f && iso < 1.0f);
	// The PLY writer.
	char error[256];
	ck_assert_int_eq(hsph_ply_write_surface(NULL, "/tmp/x.ply", error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_ply_write_surface(s, NULL, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_ply_write_surface(s, "/nonexistent-dir/x.ply", error, sizeof error), HSPH_ERROR_IO);
	ck_assert_ptr_nonnull(strstr(error, "/nonexistent-dir/x.ply"));
	hsph_surface_destroy(s);
	hsph_world_destroy(w);
}
END_TEST

static uint32_t get_le32(const unsigned char *p)
{
	return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static float get_float(const unsigned char *p)
{
	uint32_t u = get_le32(p);
	float f;
	memcpy(&f, &u, 4);
	return f;
}

// The PLY file: the header a reader expects, the counts of the view, and the body read back
// byte for byte (little-endian whatever the host).
START_TEST(test_ply_round_trip)
{
	hsph_world *w = make_world(0.0f, 2);
	const float centre[3] = { 0.02f, 0.02f, 0.02f };
	add_ball(w, centre, 4.0f * DX);
	settle_densities(w);
	hsph_surface_view v;
	hsph_surface *s = extract(w, 0.0f, &v);
	ck_assert_uint_gt(v.triangle_count, 0);
	char dir[64] = "/tmp/hsph_ply_XXXXXX", path[128], error[512];
	ck_assert_ptr_nonnull(mkdtemp(dir));
	snprintf(path, sizeof path, "%s/surface.ply", dir);
	ck_assert_msg(hsph_ply_write_surface(s, path, error, sizeof error) == HSPH_OK, "%s", error);

	FILE *f = fopen(path, "rb");
	ck_assert_ptr_nonnull(f);
	fseek(f, 0, SEEK_END);
	long size = ftell(f);
	fseek(f, 0, SEEK_SET);
	unsigned char *data = malloc((size_t)size + 1);
	ck_assert_ptr_nonnull(data);
	ck_assert_uint_eq(fread(data, 1, (size_t)size, f), (size_t)size);
	fclose(f);
	data[size] = '\0';
	const char *end = strstr((const char *)data, "end_header\n");
	ck_assert_ptr_nonnull(end);
	size_t header = (size_t)(end - (const char *)data) + strlen("end_header\n");
	char expect[128];
	ck_assert(strncmp((const char *)data, "ply\nformat binary_little_endian 1.0\n", 36) == 0);
	snprintf(expect, sizeof expect, "\nelement vertex %zu\n", v.vertex_count);
	ck_assert_ptr_nonnull(strstr((const char *)data, expect));
	snprintf(expect, sizeof expect, "\nelement face %zu\n", v.triangle_count);
	ck_assert_ptr_nonnull(strstr((const char *)data, expect));
	ck_assert_ptr_nonnull(strstr((const char *)data, "property float x\nproperty float y\nproperty float z\n"
	                                                  "property float nx\nproperty float ny\nproperty float nz\n"));
	ck_assert_ptr_nonnull(strstr((const char *)data, "property list uchar uint vertex_indices\n"));
	ck_assert_uint_eq((size_t)size, header + 24 * v.vertex_count + 13 * v.triangle_count);
	size_t mismatches = 0;
	const unsigned char *p = data + header;
	for (size_t i = 0; i < v.vertex_count; ++i, p += 24)
		for (int k = 0; k < 3; ++k)
			mismatches += get_float(p + 4 * k) != v.positions[3 * i + k] ||
			              get_float(p + 12 + 4 * k) != v.normals[3 * i + k];
	for (size_t t = 0; t < v.triangle_count; ++t, p += 13) {
		mismatches += p[0] != 3;
		for (int k = 0; k < 3; ++k)
			mismatches += get_le32(p + 1 + 4 * k) != v.triangles[3 * t + k];
	}
	ck_assert_uint_eq(mismatches, 0);
	// Read back (hsph_ply_read_surface): the same vertices, normals and triangles, bit for bit.
	hsph_surface_dump back;
	ck_assert_msg(hsph_ply_read_surface(path, &back, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(back.vertex_count, v.vertex_count);
	ck_assert_uint_eq(back.triangle_count, v.triangle_count);
	ck_assert(memcmp(back.positions, v.positions, 3 * v.vertex_count * sizeof(float)) == 0);
	ck_assert(memcmp(back.normals, v.normals, 3 * v.vertex_count * sizeof(float)) == 0);
	ck_assert(memcmp(back.triangles, v.triangles, 3 * v.triangle_count * sizeof(uint32_t)) == 0);
	hsph_surface_dump_free(&back);
	hsph_surface_dump_free(NULL);
	// Damaged copies fail with a message naming the file: cut short, a quad, a vertex out of range,
	// another format.
	char bad[160];
	snprintf(bad, sizeof bad, "%s/bad.ply", dir);
	for (int k = 0; k < 4; ++k) {
		unsigned char *copy = malloc((size_t)size);
		ck_assert_ptr_nonnull(copy);
		memcpy(copy, data, (size_t)size);
		size_t len = (size_t)size, face0 = header + 24 * v.vertex_count;
		const char *why = NULL;
		if (k == 0)
			len -= 7, why = "do not fit";
		else if (k == 1)
			copy[face0] = 4, why = "only triangles";
		else if (k == 2)
			copy[face0 + 4] = 0x7f, why = "not below the vertex count";
		else
			memcpy(copy + 11, "ascii", 5), why = "only binary_little_endian";
		FILE *g = fopen(bad, "wb");
		ck_assert_ptr_nonnull(g);
		ck_assert_uint_eq(fwrite(copy, 1, len, g), len);
		fclose(g);
		free(copy);
		hsph_result r = hsph_ply_read_surface(bad, &back, error, sizeof error);
		ck_assert_int_eq(r, HSPH_ERROR_PARSE);
		ck_assert_msg(strstr(error, why) != NULL && strstr(error, bad) != NULL, "case %d: %s", k, error);
		ck_assert_ptr_null(back.positions);
	}
	ck_assert_int_eq(unlink(bad), 0);
	ck_assert_int_eq(hsph_ply_read_surface("/nonexistent/s.ply", &back, error, sizeof error), HSPH_ERROR_IO);
	free(data);
	// No temporary file left behind.
	ck_assert_int_eq(unlink(path), 0);
	ck_assert_int_eq(rmdir(dir), 0);
	hsph_surface_destroy(s);
	hsph_world_destroy(w);
}
END_TEST

Suite *surface_suite(void)
{
	Suite *s = suite_create("surface");
	TCase *tc = tcase_create("surface");
	tcase_set_timeout(tc, 300);
	tcase_add_test(tc, test_ball_is_a_closed_sphere);
	tcase_add_test(tc, test_two_blobs_two_components);
	tcase_add_test(tc, test_block_on_walls_closes);
	tcase_add_test(tc, test_flat_face_at_nominal_boundary);
	tcase_add_test(tc, test_deterministic_across_threads);
	tcase_add_test(tc, test_buffers_are_reused);
	tcase_add_test(tc, test_empty_world_gives_empty_surface);
	tcase_add_test(tc, test_misuse_is_rejected);
	tcase_add_test(tc, test_ply_round_trip);
	suite_add_tcase(s, tc);
	return s;
}
