// Meshes without a world (src/mesh.c, src/mesh_tetgen.c): the box and tube generators (orientation,
// volume, boundary orientation and closure), the TetGen reader and every one of its error paths, and
// the VTK output of a mesh.
#define _POSIX_C_SOURCE 200809L // mkdtemp

#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "tissue/fem.h"
#include "hemosph/io.h"
#include "hemosph/mesh.h"
#include "suites.h"
#include "test_util.h"

static double tet_volume(const hsph_mesh_data *d, size_t t)
{
	const uint32_t *q = d->tets + 4 * t;
	double e[3][3];
	for (int a = 0; a < 3; ++a)
		for (int k = 0; k < 3; ++k)
			e[a][k] = (double)d->nodes[3 * q[a + 1] + k] - d->nodes[3 * q[0] + k];
	return (e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) - e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
	        e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0])) /
	       6.0;
}

static int compare_edge(const void *a, const void *b)
{
	const uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
	return (x > y) - (x < y);
}

// Checks a generated mesh: every tet positively oriented, total volume `expected` (m^3, to a
// relative 1e-5 for float coordinates), boundary outward (divergence theorem: the sum over boundary
// triangles of (x . n) A / 3 is the volume) and a closed 2-manifold (every directed edge of a
// boundary triangle appears once, and its reverse once).
static void check_solid(const char *what, const hsph_mesh_data *d, double expected)
{
	double volume = 0.0, smallest = INFINITY;
	for (size_t t = 0; t < d->tet_count; ++t) {
		double v = tet_volume(d, t);
		smallest = v < smallest ? v : smallest;
		volume += v;
	}
	ck_assert_msg(smallest > 0.0, "%s: a tetrahedron has volume %g m^3", what, smallest);
	uint32_t *tri = NULL;
	size_t count = 0, bad = 0;
	ck_assert_int_eq(hsph__mesh_boundary(d->tets, d->tet_count, &tri, &count, &bad), 0);
	double flux = 0.0;
	uint64_t *edges = malloc(3 * count * sizeof *edges);
	for (size_t k = 0; k < count; ++k) {
		const float *p[3];
		for (int i = 0; i < 3; ++i)
			p[i] = d->nodes + 3 * tri[3 * k + i];
		double a[3], b[3], n[3];
		for (int i = 0; i < 3; ++i) {
			a[i] = (double)p[1][i] - p[0][i];
			b[i] = (double)p[2][i] - p[0][i];
		}
		n[0] = a[1] * b[2] - a[2] * b[1];
		n[1] = a[2] * b[0] - a[0] * b[2];
		n[2] = a[0] * b[1] - a[1] * b[0];
		// |n| = 2 A: (x . n_unit) A / 3 = (x . n) / 6.
		flux += (p[0][0] * n[0] + p[0][1] * n[1] + p[0][2] * n[2]) / 6.0;
		for (int i = 0; i < 3; ++i)
			edges[3 * k + i] = (uint64_t)tri[3 * k + i] << 32 | tri[3 * k + (i + 1) % 3];
	}
	qsort(edges, 3 * count, sizeof *edges, compare_edge);
	for (size_t k = 0; k < 3 * count; ++k) {
		ck_assert_msg(k == 0 || edges[k] != edges[k - 1], "%s: a directed boundary edge appears twice", what);
		uint64_t reverse = edges[k] << 32 | edges[k] >> 32;
		ck_assert_msg(bsearch(&reverse, edges, 3 * count, sizeof *edges, compare_edge) != NULL,
		              "%s: boundary edge %u-%u has no opposite: the surface is not closed", what,
		              (unsigned)(edges[k] >> 32), (unsigned)edges[k]);
	}
	printf("%s: %zu nodes, %zu tets, %zu boundary triangles; volume %.6e m^3 (expected %.6e), divergence %.6e m^3\n",
	       what, d->node_count, d->tet_count, count, volume, expected, flux);
	ck_assert_msg(fabs(volume - expected) < 1e-5 * expected, "%s: volume %g m^3, expected %g", what, volume, expected);
	ck_assert_msg(fabs(flux - volume) < 1e-5 * volume, "%s: boundary flux %g m^3 is not the volume %g: not outward",
	              what, flux, volume);
	free(edges);
	free(tri);
}

START_TEST(test_box_generator)
{
	hsph_box_mesh_params p = { { -0.01f, 0.0f, 0.02f }, { 0.09f, 0.02f, 0.05f }, { 5, 2, 3 } };
	hsph_mesh_data d;
	char error[256];
	ck_assert_msg(hsph_mesh_generate_box(&p, &d, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(d.node_count, 6 * 3 * 4);
	ck_assert_uint_eq(d.tet_count, 6 * 5 * 2 * 3);
	check_solid("box 5 x 2 x 3", &d, 0.1 * 0.02 * 0.03);
	hsph_mesh_data_free(&d);
	hsph_mesh_data_free(&d); // zeroed: a second free is harmless
	hsph_mesh_data_free(NULL);

	p.cells[1] = 0;
	ck_assert_int_eq(hsph_mesh_generate_box(&p, &d, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(error, "cells along y"));
	p.cells[1] = 2;
	p.max[2] = p.min[2];
	ck_assert_int_eq(hsph_mesh_generate_box(&p, &d, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(error, "z: max"));
	p.max[2] = 1.0f;
	p.cells[0] = p.cells[1] = p.cells[2] = 1000;
	ck_assert_int_eq(hsph_mesh_generate_box(&p, &d, error, sizeof error), HSPH_ERROR_LIMIT);
	ck_assert_int_eq(hsph_mesh_generate_box(NULL, &d, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
}
END_TEST

START_TEST(test_tube_generator)
{
	const uint32_t A = 12, S = 8, L = 2;
	hsph_tube_mesh_params p = { { 0.01f, 0.02f, 0.03f }, 0.003f, 0.0015f, 0.024f, A, S, L };
	hsph_mesh_data d;
	char error[256];
	ck_assert_msg(hsph_mesh_generate_tube(&p, &d, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(d.node_count, (size_t)(L + 1) * A * (S + 1));
	ck_assert_uint_eq(d.tet_count, 6 * A * S * L);
	// The rings are regular A-gons: area (A / 2) r^2 sin(2 pi / A) between the two radii.
	double ro = 0.0045, ri = 0.003;
	double expected = 0.024 * 0.5 * A * sin(2.0 * M_PI / A) * (ro * ro - ri * ri);
	check_solid("tube 12 x 8 x 2", &d, expected);
	hsph_mesh_data_free(&d);

	p.segments_around = 2;
	ck_assert_int_eq(hsph_mesh_generate_tube(&p, &d, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(error, "segments_around = 2"));
	p.segments_around = 12;
	p.wall_thickness = -1.0f;
	ck_assert_int_eq(hsph_mesh_generate_tube(&p, &d, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(error, "wall_thickness"));
}
END_TEST

START_TEST(test_vessel_scene_has_the_papers_size)
{
	hsph_world *w = test_world_from_scene("vessel.ini", NULL);
	ck_assert_uint_eq(hsph_world_mesh_count(w), 1);
	hsph_mesh_view v;
	ck_assert_int_eq(hsph_mesh_get_view(w, hsph_world_mesh_at(w, 0), &v, sizeof v), HSPH_OK);
	printf("vessel scene: %zu tetrahedra (the paper's vessel had 560), %zu nodes, %zu boundary triangles\n",
	       v.tet_count, v.node_count, v.triangle_count);
	ck_assert_msg(v.tet_count >= 500 && v.tet_count <= 620, "%zu tets", v.tet_count);
	size_t fixed = 0;
	for (size_t i = 0; i < v.node_count; ++i)
		fixed += v.fixed[i] != 0;
	ck_assert_uint_eq(fixed, 2 * 2 * 12); // both end rings, inner and outer
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_boundary_rejects_overlaps)
{
	uint32_t *tri = NULL;
	size_t count = 0, bad = 0;
	const uint32_t same_side[8] = { 0, 1, 2, 3, 0, 1, 2, 4 }; // both on the same side of face 0 1 2
	ck_assert_int_eq(hsph__mesh_boundary(same_side, 2, &tri, &count, &bad), -2);
	ck_assert_uint_eq(bad, 1);
	ck_assert_ptr_null(tri);
	const uint32_t three[12] = { 0, 1, 2, 3, 0, 2, 1, 4, 0, 1, 2, 5 }; // face 0 1 2 in three tets
	ck_assert_int_eq(hsph__mesh_boundary(three, 3, &tri, &count, &bad), -2);
	const uint32_t pair[8] = { 0, 1, 2, 3, 0, 2, 1, 4 };
	ck_assert_int_eq(hsph__mesh_boundary(pair, 2, &tri, &count, &bad), 0);
	ck_assert_uint_eq(count, 6);
	free(tri);
}
END_TEST

// ---------------------------------------------------------------------------------------------
// TetGen

typedef struct tetgen_dir {
	char dir[64];
	char base[96];
} tetgen_dir;

static void write_text(const char *path, const char *text)
{
	FILE *f = fopen(path, "wb");
	ck_assert_ptr_nonnull(f);
	ck_assert_uint_eq(fwrite(text, 1, strlen(text), f), strlen(text));
	ck_assert_int_eq(fclose(f), 0);
}

// BASE.node and BASE.ele (either NULL: not written) in a fresh directory.
static void write_tetgen(tetgen_dir *t, const char *node, const char *ele)
{
	snprintf(t->dir, sizeof t->dir, "/tmp/hsph-mesh-XXXXXX");
	ck_assert_ptr_nonnull(mkdtemp(t->dir));
	snprintf(t->base, sizeof t->base, "%s/m", t->dir);
	char path[128];
	if (node) {
		snprintf(path, sizeof path, "%s.node", t->base);
		write_text(path, node);
	}
	if (ele) {
		snprintf(path, sizeof path, "%s.ele", t->base);
		write_text(path, ele);
	}
}

static void remove_tetgen(const tetgen_dir *t)
{
	char path[128];
	snprintf(path, sizeof path, "%s.node", t->base);
	remove(path);
	snprintf(path, sizeof path, "%s.ele", t->base);
	remove(path);
	rmdir(t->dir);
}

// Two tets sharing face 1 2 3, numbered from 0, with an attribute and boundary markers.
static const char *good_node = "# two tetrahedra\n5 3 1 1\n"
                               "0  0 0 0  7  1\n1  1 0 0  7  1\n2  0 1 0  7  1\n3  0 0 1  7 1\n4  1 1 1  7  1 # apex\n";
static const char *good_ele = "2 4 1\n0  0 1 2 3  5\n\n1  1 2 3 4  5\n";

START_TEST(test_tetgen_reads_a_mesh)
{
	tetgen_dir t;
	write_tetgen(&t, good_node, good_ele);
	hsph_mesh_data d;
	char error[512];
	ck_assert_msg(hsph_mesh_read_tetgen(t.base, &d, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(d.node_count, 5);
	ck_assert_uint_eq(d.tet_count, 2);
	ck_assert_float_eq(d.nodes[3 * 4 + 2], 1.0f);
	ck_assert_uint_eq(d.tets[4 + 3], 4);
	hsph_mesh_data_free(&d);
	remove_tetgen(&t);

	// Numbered from 1 (TetGen's default without -z): indices shift down by one.
	write_tetgen(&t, "5 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 1\n", "2 4 0\n1 1 2 3 4\n2 2 3 4 5\n");
	ck_assert_msg(hsph_mesh_read_tetgen(t.base, &d, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(d.tets[0], 0);
	ck_assert_uint_eq(d.tets[7], 4);
	// ... and the world takes it.
	hsph_world_def wd;
	hsph_world_def_init(&wd, sizeof wd);
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&wd, &w, error, sizeof error), HSPH_OK);
	hsph_mesh_def md;
	hsph_mesh_def_init(&md, sizeof md);
	md.node_count = d.node_count;
	md.nodes = d.nodes;
	md.tet_count = d.tet_count;
	md.tets = d.tets;
	ck_assert_msg(hsph_world_add_mesh(w, &md, NULL) == HSPH_OK, "%s", hsph_world_last_error(w));
	hsph_world_destroy(w);
	hsph_mesh_data_free(&d);
	remove_tetgen(&t);
}
END_TEST

// Reading fails with `expect`; the message names BASE.EXT, LINE (0: no line) and contains `needle`.
static void expect_tetgen_error(const char *node, const char *ele, hsph_result expect, const char *ext, int line,
                                const char *needle)
{
	tetgen_dir t;
	write_tetgen(&t, node, ele);
	hsph_mesh_data d;
	memset(&d, 0xab, sizeof d);
	char error[512], at[160];
	hsph_result r = hsph_mesh_read_tetgen(t.base, &d, error, sizeof error);
	ck_assert_msg(r == expect, "result %s, expected %s: %s", hsph_result_string(r), hsph_result_string(expect), error);
	ck_assert_ptr_null(d.nodes);
	ck_assert_ptr_null(d.tets);
	if (line > 0)
		snprintf(at, sizeof at, "%s.%s:%d: ", t.base, ext, line);
	else
		snprintf(at, sizeof at, "%s.%s: ", t.base, ext);
	ck_assert_msg(strncmp(error, at, strlen(at)) == 0, "message does not start with \"%s\": %s", at, error);
	ck_assert_msg(strstr(error, needle) != NULL, "message lacks \"%s\": %s", needle, error);
	remove_tetgen(&t);
}

START_TEST(test_tetgen_error_paths)
{
	const char *node = good_node, *ele = good_ele;
	// Missing files.
	expect_tetgen_error(NULL, ele, HSPH_ERROR_IO, "node", 0, "cannot open");
	expect_tetgen_error(node, NULL, HSPH_ERROR_IO, "ele", 0, "cannot open");
	// Headers.
	expect_tetgen_error("", ele, HSPH_ERROR_PARSE, "node", 0, "no header line");
	expect_tetgen_error("# only a comment\n", ele, HSPH_ERROR_PARSE, "node", 1, "no header line");
	expect_tetgen_error("5 3 0\n", ele, HSPH_ERROR_PARSE, "node", 1, "header has 3 fields, expected 4");
	expect_tetgen_error("5 2 0 0\n", ele, HSPH_ERROR_PARSE, "node", 1, "dimension 2");
	expect_tetgen_error("five 3 0 0\n", ele, HSPH_ERROR_PARSE, "node", 1, "'five' is not a non-negative integer");
	expect_tetgen_error("5 3 0 2\n", ele, HSPH_ERROR_PARSE, "node", 1, "boundary marker flag 2");
	expect_tetgen_error("3 3 0 0\n", ele, HSPH_ERROR_PARSE, "node", 1, "at least 4");
	expect_tetgen_error("99999999 3 0 0\n", ele, HSPH_ERROR_PARSE, "node", 1, "more than the file can hold");
	expect_tetgen_error(node, "2 10 0\n", HSPH_ERROR_PARSE, "ele", 1, "10-node");
	expect_tetgen_error(node, "2 4\n", HSPH_ERROR_PARSE, "ele", 1, "header has 2 fields");
	expect_tetgen_error(node, "0 4 0\n", HSPH_ERROR_PARSE, "ele", 1, "no tetrahedra");
	// Truncated files.
	// (A comment pads each, or the header check sees that 5 points cannot fit in so few bytes.)
	expect_tetgen_error("5 3 0 0\n0 0 0 0\n1 1 0 0\n# cut off here ..........\n", ele, HSPH_ERROR_PARSE, "node", 4,
	                    "ends after 2 of 5 points");
	expect_tetgen_error(node, "2 4 1\n0 0 1 2 3 5\n# cut off here\n", HSPH_ERROR_PARSE, "ele", 3,
	                    "ends after 1 of 2 tetrahedra");
	// Non-numeric and malformed lines.
	expect_tetgen_error("5 3 0 0\n0 0 0 0\n1 1 x 0\n2 0 1 0\n3 0 0 1\n4 1 1 1\n", ele, HSPH_ERROR_PARSE, "node", 3,
	                    "point 1: y coordinate 'x' is not a finite number");
	expect_tetgen_error("5 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 nan\n3 0 0 1\n4 1 1 1\n", ele, HSPH_ERROR_PARSE, "node", 4,
	                    "z coordinate 'nan'");
	expect_tetgen_error("5 3 0 0\n0 0 0 0\n1 1 0\n2 0 1 0\n3 0 0 1\n4 1 1 1\n", ele, HSPH_ERROR_PARSE, "node", 3, "point line has 3 fields");
	expect_tetgen_error(node, "2 4 1\n0 0 1 2 3 5\n1 1 two 3 4 5\n", HSPH_ERROR_PARSE, "ele", 3,
	                    "node 'two' is not a non-negative integer");
	expect_tetgen_error("5 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n4 1 1 1\n5 2 2 2\n", ele, HSPH_ERROR_PARSE,
	                    "node", 7, "more lines than the 5 points");
	// Numbering: duplicate or skipped indices, a start other than 0 or 1.
	expect_tetgen_error("5 3 0 0\n0 0 0 0\n1 1 0 0\n1 0 1 0\n3 0 0 1\n4 1 1 1\n", ele, HSPH_ERROR_PARSE, "node", 4,
	                    "point 1 follows point 1");
	expect_tetgen_error("5 3 0 0\n2 0 0 0\n3 1 0 0\n4 0 1 0\n5 0 0 1\n6 1 1 1\n", ele, HSPH_ERROR_PARSE, "node", 2,
	                    "numbered 2");
	expect_tetgen_error(node, "2 4 1\n0 0 1 2 3 5\n0 1 2 3 4 5\n", HSPH_ERROR_PARSE, "ele", 3,
	                    "tetrahedron 0 follows tetrahedron 0");
	// Out-of-range and repeated node indices.
	expect_tetgen_error(node, "2 4 1\n0 0 1 2 3 5\n1 1 2 3 5 5\n", HSPH_ERROR_PARSE, "ele", 3,
	                    "tetrahedron 1: node 5 is out of range (the points are 0 to 4)");
	expect_tetgen_error("5 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 1\n", "1 4 0\n1 0 1 2 3\n",
	                    HSPH_ERROR_PARSE, "ele", 2, "node 0 is out of range (the points are 1 to 5)");
	expect_tetgen_error(node, "2 4 1\n0 0 1 2 3 5\n1 1 2 3 3 5\n", HSPH_ERROR_PARSE, "ele", 3, "uses node 3 twice");
	// Degenerate (flat) and inverted tetrahedra.
	expect_tetgen_error("5 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 1 1 0\n4 1 1 1\n", "1 4 0\n0 0 1 2 3\n",
	                    HSPH_ERROR_PARSE, "ele", 2, "tetrahedron 0 (nodes 0 1 2 3) is degenerate");
	expect_tetgen_error(node, "2 4 1\n0 0 1 2 3 5\n1 1 3 2 4 5\n", HSPH_ERROR_PARSE, "ele", 3,
	                    "tetrahedron 1 (nodes 1 3 2 4) is inverted");
}
END_TEST

START_TEST(test_tetgen_rejects_nul_bytes)
{
	tetgen_dir t;
	write_tetgen(&t, NULL, good_ele);
	char path[128];
	snprintf(path, sizeof path, "%s.node", t.base);
	FILE *f = fopen(path, "wb");
	ck_assert_ptr_nonnull(f);
	const char junk[] = "5 3 0 0\n0 0 0\0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n4 1 1 1\n";
	fwrite(junk, 1, sizeof junk - 1, f);
	fclose(f);
	hsph_mesh_data d;
	char error[512];
	ck_assert_int_eq(hsph_mesh_read_tetgen(t.base, &d, error, sizeof error), HSPH_ERROR_PARSE);
	ck_assert_msg(strstr(error, ".node:2: NUL byte") != NULL, "%s", error);
	ck_assert_int_eq(hsph_mesh_read_tetgen(NULL, &d, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	remove_tetgen(&t);
}
END_TEST

// ---------------------------------------------------------------------------------------------
// VTK output of a mesh (src/io/io_vtk_write.c, hsph_vtk_write_mesh)

static uint32_t be32(const unsigned char *p)
{
	return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
}

static float be_float(const unsigned char *p)
{
	uint32_t u = be32(p);
	float f;
	memcpy(&f, &u, sizeof f);
	return f;
}

// The bytes after the first occurrence of `header` (a line of the file, with its newline).
static const unsigned char *after(const unsigned char *data, size_t size, const char *header)
{
	size_t n = strlen(header);
	for (size_t i = 0; i + n <= size; ++i)
		if (memcmp(data + i, header, n) == 0)
			return data + i + n;
	return NULL;
}

START_TEST(test_vtk_mesh_output)
{
	hsph_world_def wd;
	hsph_world_def_init(&wd, sizeof wd);
	hsph_world *w = NULL;
	char error[512];
	ck_assert_int_eq(hsph_world_create(&wd, &w, error, sizeof error), HSPH_OK);
	hsph_box_mesh_params bp = { { 0, 0, 0 }, { 0.04f, 0.02f, 0.02f }, { 2, 1, 1 } };
	hsph_mesh_data d;
	ck_assert_int_eq(hsph_mesh_generate_box(&bp, &d, error, sizeof error), HSPH_OK);
	hsph_mesh_def md;
	hsph_mesh_def_init(&md, sizeof md);
	md.name = "slab";
	md.node_count = d.node_count;
	md.nodes = d.nodes;
	md.tet_count = d.tet_count;
	md.tets = d.tets;
	hsph_mesh_id id;
	ck_assert_int_eq(hsph_world_add_mesh(w, &md, &id), HSPH_OK);
	hsph_mesh_data_free(&d);
	const float lo[3] = { -1, -1, -1 }, hi[3] = { 1e-6f, 1, 1 };
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(w, id, lo, hi, 1, NULL), HSPH_OK);
	test_step_ok(w, 0.01);
	hsph_mesh_view v;
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &v, sizeof v), HSPH_OK);

	char dir[64], path[128];
	snprintf(dir, sizeof dir, "/tmp/hsph-vtk-XXXXXX");
	ck_assert_ptr_nonnull(mkdtemp(dir));
	snprintf(path, sizeof path, "%s/mesh_slab_000001.vtk", dir);
	ck_assert_msg(hsph_vtk_write_mesh(w, id, path, error, sizeof error) == HSPH_OK, "%s", error);
	FILE *f = fopen(path, "rb");
	ck_assert_ptr_nonnull(f);
	static unsigned char data[1 << 16];
	size_t size = fread(data, 1, sizeof data, f);
	fclose(f);
	const size_t n = v.node_count, t = v.tet_count;
	ck_assert_uint_eq(n, 12);
	ck_assert_uint_eq(t, 12);
	ck_assert(after(data, size, "# vtk DataFile Version 3.0\n") == data + 27);
	ck_assert_ptr_nonnull(after(data, size, "BINARY\nDATASET UNSTRUCTURED_GRID\n"));
	const unsigned char *points = after(data, size, "POINTS 12 float\n");
	const unsigned char *cells = after(data, size, "CELLS 12 60\n");
	const unsigned char *types = after(data, size, "CELL_TYPES 12\n");
	const unsigned char *disp = after(data, size, "POINT_DATA 12\nVECTORS displacement float\n");
	const unsigned char *vel = after(data, size, "VECTORS velocity float\n");
	const unsigned char *fixed = after(data, size, "SCALARS fixed unsigned_char 1\nLOOKUP_TABLE default\n");
	ck_assert(points && cells && types && disp && vel && fixed);
	for (size_t k = 0; k < 3 * n; ++k) {
		ck_assert_float_eq(be_float(points + 4 * k), v.positions[k]);
		ck_assert_float_eq(be_float(disp + 4 * k), v.positions[k] - v.rest_positions[k]);
		ck_assert_float_eq(be_float(vel + 4 * k), v.velocities[k]);
	}
	for (size_t c = 0; c < t; ++c) {
		ck_assert_uint_eq(be32(cells + 20 * c), 4);
		for (int a = 0; a < 4; ++a)
			ck_assert_uint_eq(be32(cells + 20 * c + 4 + 4 * (size_t)a), v.tets[4 * c + (size_t)a]);
		ck_assert_uint_eq(be32(types + 4 * c), 10);
	}
	for (size_t i = 0; i < n; ++i)
		ck_assert_uint_eq(fixed[i], v.fixed[i] ? 1 : 0);
	ck_assert(fixed + n + 1 == data + size); // the file ends with the last array and a newline
	ck_assert_float_lt(be_float(disp + 4 * (3 * 11 + 1)), 0.0f); // the free end fell under gravity

	// Read back (hsph_vtk_read_mesh): the nodes bit for bit, the tets, the time; and the boundary of
	// what was read (hsph_mesh_boundary) is the world's own boundary of the mesh.
	hsph_mesh_data back;
	double time = -1.0;
	ck_assert_msg(hsph_vtk_read_mesh(path, &back, &time, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(back.node_count, n);
	ck_assert_uint_eq(back.tet_count, t);
	ck_assert(memcmp(back.nodes, v.positions, 3 * n * sizeof(float)) == 0);
	ck_assert(memcmp(back.tets, v.tets, 4 * t * sizeof(uint32_t)) == 0);
	ck_assert(time == hsph_world_time(w));
	uint32_t *tri = malloc(12 * t * sizeof *tri);
	size_t tri_count = 0;
	ck_assert_ptr_nonnull(tri);
	ck_assert_msg(hsph_mesh_boundary(&back, tri, &tri_count, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(tri_count, v.triangle_count);
	ck_assert(memcmp(tri, v.triangles, 3 * tri_count * sizeof *tri) == 0);
	// A node index past the nodes, and a tet listed twice, are refused by name.
	back.tets[5] = (uint32_t)n;
	ck_assert_int_eq(hsph_mesh_boundary(&back, tri, &tri_count, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(error, "tetrahedron 1"));
	memcpy(back.tets + 4, back.tets, 4 * sizeof(uint32_t));
	ck_assert_int_eq(hsph_mesh_boundary(&back, tri, &tri_count, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(error, "do not form a solid"));
	free(tri);
	hsph_mesh_data_free(&back);
	// A cell that is not a tetrahedron: the type is named. The first cell type is at `types`.
	char bad_path[160];
	snprintf(bad_path, sizeof bad_path, "%s/triangle_cell.vtk", dir);
	unsigned char *copy = malloc(size);
	ck_assert_ptr_nonnull(copy);
	memcpy(copy, data, size);
	copy[(size_t)(types - data) + 3] = 5; // VTK_TRIANGLE
	f = fopen(bad_path, "wb");
	ck_assert_ptr_nonnull(f);
	ck_assert_uint_eq(fwrite(copy, 1, size, f), size);
	fclose(f);
	free(copy);
	ck_assert_int_eq(hsph_vtk_read_mesh(bad_path, &back, NULL, error, sizeof error), HSPH_ERROR_PARSE);
	ck_assert_msg(strstr(error, "cell 0 has type 5") && strstr(error, bad_path), "%s", error);
	ck_assert_ptr_null(back.nodes);
	// A particle dump is not a mesh, and the particle reader does not take a mesh.
	hsph_particle_dump pd;
	ck_assert_int_eq(hsph_vtk_read_particles(path, &pd, error, sizeof error), HSPH_ERROR_PARSE);
	ck_assert_ptr_nonnull(strstr(error, "only POLYDATA"));
	unlink(bad_path);

	hsph_mesh_id none = { 7, id.generation };
	ck_assert_int_eq(hsph_vtk_write_mesh(w, none, path, error, sizeof error), HSPH_ERROR_NOT_FOUND);
	ck_assert_int_eq(hsph_vtk_write_mesh(w, id, "/nonexistent/dir/m.vtk", error, sizeof error), HSPH_ERROR_IO);
	ck_assert_ptr_nonnull(strstr(error, "/nonexistent/dir/m.vtk"));
	remove(path);
	rmdir(dir);
	hsph_world_destroy(w);
}
END_TEST

Suite *mesh_suite(void)
{
	Suite *s = suite_create("mesh");
	TCase *tc = tcase_create("mesh");
	tcase_set_timeout(tc, 60);
	tcase_add_test(tc, test_box_generator);
	tcase_add_test(tc, test_tube_generator);
	tcase_add_test(tc, test_vessel_scene_has_the_papers_size);
	tcase_add_test(tc, test_boundary_rejects_overlaps);
	tcase_add_test(tc, test_tetgen_reads_a_mesh);
	tcase_add_test(tc, test_tetgen_error_paths);
	tcase_add_test(tc, test_tetgen_rejects_nul_bytes);
	tcase_add_test(tc, test_vtk_mesh_output);
	suite_add_tcase(s, tc);
	return s;
}
