// Tetrahedral meshes without a world: the built-in box and tube generators, boundary triangles, and
// the mesh data life cycle (include/hemosph/mesh.h).
//
// Both generators lay out hexahedral cells on a structured grid of nodes and split every cell into
// the 6 tetrahedra of the Kuhn (Freudenthal) subdivision: one tet per ordering of the three axes, all
// sharing the cell's diagonal from corner (0,0,0) to (1,1,1). The subdivision is the same in every
// cell, so neighbouring cells split their shared face along the same diagonal (the mesh is
// conforming) with no parity rule - also across the seam where the tube closes on itself.
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tissue/fem_mesh.h"
#include "base/alloc.h"
#include "tissue/fem_math.h"
#include "base/message.h"

// Largest mesh a generator builds: far beyond real time, and small enough that no count overflows.
#define GENERATOR_MAX_TETS (1u << 24)

void hsph_mesh_data_free(hsph_mesh_data *data)
{
	if (data == NULL)
		return;
	hsph__mem_free(data->nodes);
	hsph__mem_free(data->tets);
	memset(data, 0, sizeof *data);
}

static double signed_volume6(const float *nodes, const uint32_t *t)
{
	double p[4][3];
	for (int a = 0; a < 4; ++a)
		for (int k = 0; k < 3; ++k)
			p[a][k] = nodes[3 * (size_t)t[a] + k];
	double e1[3], e2[3], e3[3], c[3];
	for (int k = 0; k < 3; ++k) {
		e1[k] = p[1][k] - p[0][k];
		e2[k] = p[2][k] - p[0][k];
		e3[k] = p[3][k] - p[0][k];
	}
	v3_cross(e2, e3, c);
	return v3_dot(e1, c);
}

// The 6 Kuhn tets of a cell whose 8 corner nodes are corner[bx + 2 by + 4 bz], positively oriented.
// Returns 0, or -1 if a tet came out flat (a cell too distorted to split).
static int kuhn_cell(const float *nodes, const uint32_t corner[8], uint32_t *out)
{
	static const int perm[6][3] = { { 0, 1, 2 }, { 0, 2, 1 }, { 1, 0, 2 }, { 1, 2, 0 }, { 2, 0, 1 }, { 2, 1, 0 } };
	for (int k = 0; k < 6; ++k) {
		int c1 = 1 << perm[k][0], c2 = c1 | 1 << perm[k][1];
		uint32_t *t = out + 4 * k;
		t[0] = corner[0];
		t[1] = corner[c1];
		t[2] = corner[c2];
		t[3] = corner[7];
		double v = signed_volume6(nodes, t);
		if (v < 0.0) { // odd permutations (and orientation-reversing maps) come out negative
			uint32_t s = t[1];
			t[1] = t[2];
			t[2] = s;
			v = -v;
		}
		if (!(v > 0.0))
			return -1;
	}
	return 0;
}

static hsph_result alloc_mesh(hsph_mesh_data *out, size_t nodes, size_t tets, char *error, size_t error_size)
{
	out->nodes = hsph__mem_alloc(3 * nodes * sizeof *out->nodes);
	out->tets = hsph__mem_alloc(4 * tets * sizeof *out->tets);
	if (out->nodes == NULL || out->tets == NULL) {
		hsph_mesh_data_free(out);
		hsph__message(error, error_size, "out of memory for a mesh of %zu nodes and %zu tetrahedra", nodes, tets);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	out->node_count = nodes;
	out->tet_count = tets;
	return HSPH_OK;
}

// 6 * a * b * c tets within the limit (a, b, c >= 1).
static int cells_fit(uint32_t a, uint32_t b, uint32_t c)
{
	double tets = 6.0 * a * (double)b * c;
	return tets <= GENERATOR_MAX_TETS;
}

hsph_result hsph_mesh_generate_box(const hsph_box_mesh_params *params, hsph_mesh_data *out, char *error,
                                   size_t error_size)
{
	hsph__message(error, error_size, "%s", "");
	if (out == NULL || params == NULL) {
		hsph__message(error, error_size, "hsph_mesh_generate_box: %s is NULL", out == NULL ? "out" : "params");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(out, 0, sizeof *out);
	static const char axis[3] = { 'x', 'y', 'z' };
	for (int a = 0; a < 3; ++a) {
		if (!(isfinite(params->min[a]) && isfinite(params->max[a]) && params->max[a] > params->min[a])) {
			hsph__message(error, error_size, "box: %c: max %g m must be finite and above min %g m", axis[a],
			             (double)params->max[a], (double)params->min[a]);
			return HSPH_ERROR_INVALID_ARGUMENT;
		}
		if (params->cells[a] < 1) {
			hsph__message(error, error_size, "box: cells along %c = 0; at least 1 is needed", axis[a]);
			return HSPH_ERROR_INVALID_ARGUMENT;
		}
	}
	const uint32_t cx = params->cells[0], cy = params->cells[1], cz = params->cells[2];
	if (!cells_fit(cx, cy, cz)) {
		hsph__message(error, error_size, "box: %u x %u x %u cells give more than %u tetrahedra", cx, cy, cz,
		             GENERATOR_MAX_TETS);
		return HSPH_ERROR_LIMIT;
	}
	const size_t nx = (size_t)cx + 1, ny = (size_t)cy + 1, nz = (size_t)cz + 1;
	hsph_result r = alloc_mesh(out, nx * ny * nz, 6 * (size_t)cx * cy * cz, error, error_size);
	if (r != HSPH_OK)
		return r;
	for (size_t k = 0; k < nz; ++k)
		for (size_t j = 0; j < ny; ++j)
			for (size_t i = 0; i < nx; ++i) {
				float *p = out->nodes + 3 * (i + nx * (j + ny * k));
				// Ends exactly on max; in double so that the interior nodes are the nearest floats.
				const size_t idx[3] = { i, j, k }, cnt[3] = { cx, cy, cz };
				for (int a = 0; a < 3; ++a)
					p[a] = idx[a] == cnt[a] ? params->max[a]
					                        : (float)(params->min[a] + ((double)params->max[a] - params->min[a]) *
					                                                       (double)idx[a] / (double)cnt[a]);
			}
	uint32_t *t = out->tets;
	for (size_t k = 0; k < cz; ++k)
		for (size_t j = 0; j < cy; ++j)
			for (size_t i = 0; i < cx; ++i, t += 24) {
				uint32_t corner[8];
				for (int c = 0; c < 8; ++c)
					corner[c] = (uint32_t)((i + (c & 1)) + nx * ((j + (c >> 1 & 1)) + ny * (k + (c >> 2 & 1))));
				if (kuhn_cell(out->nodes, corner, t) != 0) {
					hsph__message(error, error_size, "box: cell (%zu, %zu, %zu) is too thin to split into tetrahedra in float",
					             i, j, k);
					hsph_mesh_data_free(out);
					return HSPH_ERROR_INVALID_ARGUMENT;
				}
			}
	return HSPH_OK;
}

hsph_result hsph_mesh_generate_tube(const hsph_tube_mesh_params *params, hsph_mesh_data *out, char *error,
                                    size_t error_size)
{
	hsph__message(error, error_size, "%s", "");
	if (out == NULL || params == NULL) {
		hsph__message(error, error_size, "hsph_mesh_generate_tube: %s is NULL", out == NULL ? "out" : "params");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(out, 0, sizeof *out);
	const hsph_tube_mesh_params *p = params;
	for (int a = 0; a < 3; ++a)
		if (!isfinite(p->origin[a])) {
			hsph__message(error, error_size, "tube: origin is not finite");
			return HSPH_ERROR_INVALID_ARGUMENT;
		}
	struct { const char *name; float value; } len[3] = {
		{ "inner_radius", p->inner_radius }, { "wall_thickness", p->wall_thickness }, { "length", p->length }
	};
	for (int k = 0; k < 3; ++k)
		if (!(len[k].value > 0.0f && len[k].value < 1e6f)) {
			hsph__message(error, error_size, "tube: %s = %g m must be in (0, 1e6) m", len[k].name, (double)len[k].value);
			return HSPH_ERROR_INVALID_ARGUMENT;
		}
	// Three segments make a triangular prism, the fewest that enclose the axis.
	if (p->segments_around < 3 || p->segments_along < 1 || p->layers < 1) {
		hsph__message(error, error_size,
		             "tube: segments_around = %u, segments_along = %u, layers = %u: at least 3, 1 and 1 are needed",
		             p->segments_around, p->segments_along, p->layers);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	const uint32_t A = p->segments_around, S = p->segments_along, L = p->layers;
	if (!cells_fit(A, S, L)) {
		hsph__message(error, error_size, "tube: %u x %u x %u cells give more than %u tetrahedra", A, S, L,
		             GENERATOR_MAX_TETS);
		return HSPH_ERROR_LIMIT;
	}
	const size_t nl = (size_t)L + 1, ring = nl * A;
	hsph_result r = alloc_mesh(out, ring * ((size_t)S + 1), 6 * (size_t)A * S * L, error, error_size);
	if (r != HSPH_OK)
		return r;
	const double two_pi = 6.283185307179586;
	for (size_t k = 0; k <= S; ++k)
		for (size_t j = 0; j < A; ++j)
			for (size_t l = 0; l <= L; ++l) {
				float *q = out->nodes + 3 * (l + nl * (j + A * k));
				double rad = p->inner_radius + (double)p->wall_thickness * (double)l / (double)L;
				double th = two_pi * (double)j / (double)A;
				q[0] = (float)(p->origin[0] + (double)p->length * (double)k / (double)S);
				q[1] = (float)(p->origin[1] + rad * cos(th));
				q[2] = (float)(p->origin[2] + rad * sin(th));
			}
	uint32_t *t = out->tets;
	for (size_t k = 0; k < S; ++k)
		for (size_t j = 0; j < A; ++j)
			for (size_t l = 0; l < L; ++l, t += 24) {
				// Index axes: layer (radial), segment around (closing on itself), segment along.
				uint32_t corner[8];
				for (int c = 0; c < 8; ++c) {
					size_t cl = l + (c & 1), cj = (j + (c >> 1 & 1)) % A, ck = k + (c >> 2 & 1);
					corner[c] = (uint32_t)(cl + nl * (cj + A * ck));
				}
				if (kuhn_cell(out->nodes, corner, t) != 0) {
					hsph__message(error, error_size, "tube: cell (layer %zu, around %zu, along %zu) is too thin to split into tetrahedra",
					             l, j, k);
					hsph_mesh_data_free(out);
					return HSPH_ERROR_INVALID_ARGUMENT;
				}
			}
	return HSPH_OK;
}

// A face of a tet: its nodes sorted (the key) and in outward order.
typedef struct face {
	uint32_t key[3];
	uint32_t node[3];
	uint32_t tet;
} face;

static int compare_face(const void *pa, const void *pb)
{
	const face *a = pa, *b = pb;
	for (int k = 0; k < 3; ++k)
		if (a->key[k] != b->key[k])
			return a->key[k] < b->key[k] ? -1 : 1;
	return (a->tet > b->tet) - (a->tet < b->tet); // a total order: the result does not depend on qsort
}

int hsph__mesh_boundary(const uint32_t *tets, size_t tet_count, uint32_t **out, size_t *out_count, size_t *bad_tet)
{
	// Outward faces of a positively oriented tet (0 1 2 3): the one opposite node k is listed k-th.
	static const int local[4][3] = { { 1, 2, 3 }, { 0, 3, 2 }, { 0, 1, 3 }, { 0, 2, 1 } };
	*out = NULL;
	*out_count = 0;
	size_t nf = 4 * tet_count;
	face *f = hsph__mem_alloc((nf ? nf : 1) * sizeof *f);
	if (f == NULL)
		return -1;
	for (size_t t = 0; t < tet_count; ++t)
		for (int k = 0; k < 4; ++k) {
			face *q = f + 4 * t + k;
			for (int i = 0; i < 3; ++i)
				q->node[i] = q->key[i] = tets[4 * t + local[k][i]];
			q->tet = (uint32_t)t;
			for (int i = 0; i < 2; ++i) // sort the three keys
				for (int j = i + 1; j < 3; ++j)
					if (q->key[j] < q->key[i]) {
						uint32_t s = q->key[i];
						q->key[i] = q->key[j];
						q->key[j] = s;
					}
		}
	qsort(f, nf, sizeof *f, compare_face);
	size_t count = 0;
	for (size_t i = 0; i < nf;) {
		size_t j = i + 1;
		while (j < nf && memcmp(f[j].key, f[i].key, sizeof f[i].key) == 0)
			++j;
		if (j - i == 1) {
			f[count++] = f[i];
		} else if (j - i > 2) { // a face shared by three or more tets: not a solid
			*bad_tet = f[i + 2].tet;
			hsph__mem_free(f);
			return -2;
		} else {
			// Two tets on opposite sides list the face in opposite orders, i.e. as an odd permutation
			// of each other; the same order means they overlap (e.g. the same tet twice).
			const uint32_t *a = f[i].node, *b = f[i + 1].node;
			int k = b[0] == a[0] ? 0 : b[0] == a[1] ? 1 : 2;
			if (b[1] == a[(k + 1) % 3]) {
				*bad_tet = f[i + 1].tet;
				hsph__mem_free(f);
				return -2;
			}
		}
		i = j;
	}
	uint32_t *tri = hsph__mem_alloc((count ? count : 1) * 3 * sizeof *tri);
	if (tri == NULL) {
		hsph__mem_free(f);
		return -1;
	}
	for (size_t k = 0; k < count; ++k)
		memcpy(tri + 3 * k, f[k].node, sizeof f[k].node);
	hsph__mem_free(f);
	*out = tri;
	*out_count = count;
	return 0;
}

hsph_result hsph_mesh_boundary(const hsph_mesh_data *data, uint32_t *triangles, size_t *triangle_count, char *error,
                               size_t error_size)
{
	hsph__message(error, error_size, "%s", "");
	if (data == NULL || triangles == NULL || triangle_count == NULL || (data->tet_count > 0 && data->tets == NULL)) {
		hsph__message(error, error_size, "hsph_mesh_boundary: %s is NULL",
		              data == NULL ? "data" : triangles == NULL ? "triangles" : triangle_count == NULL ? "triangle_count"
		                                                                                               : "data->tets");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	*triangle_count = 0;
	for (size_t k = 0; k < 4 * data->tet_count; ++k)
		if (data->tets[k] >= data->node_count) {
			hsph__message(error, error_size, "tetrahedron %zu: node %u is not below the node count %zu", k / 4,
			              (unsigned)data->tets[k], data->node_count);
			return HSPH_ERROR_INVALID_ARGUMENT;
		}
	// The one boundary rule of the library (the meshes a world adds use it too).
	uint32_t *tri = NULL;
	size_t count = 0, bad_tet = 0;
	int rc = hsph__mesh_boundary(data->tets, data->tet_count, &tri, &count, &bad_tet);
	if (rc == -1) {
		hsph__message(error, error_size, "out of memory for the boundary of %zu tetrahedra", data->tet_count);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	if (rc == -2) {
		hsph__message(error, error_size, "tetrahedron %zu: the tetrahedra do not form a solid (a face shared by "
		              "three, or two on the same side of a face)", bad_tet);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memcpy(triangles, tri, 3 * count * sizeof *tri);
	*triangle_count = count;
	hsph__mem_free(tri);
	return HSPH_OK;
}
