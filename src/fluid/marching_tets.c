// Derivation of the marching-tetrahedra tables (marching_tets.h).
#include "fluid/marching_tets.h"

#include <string.h>

// Twice the position of the midpoint of the edge (a, b) of the unit cube: exact small integers,
// so the orientation test below is exact.
static void midpoint2(unsigned a, unsigned b, int m[3])
{
	for (int axis = 0; axis < 3; ++axis)
		m[axis] = (int)((a >> axis) & 1u) + (int)((b >> axis) & 1u);
}

static uint8_t edge_of(unsigned a, unsigned b)
{
	// Corners of a tetrahedron of the split are ordered componentwise, so one is a subset of the
	// other's bits and the difference is the direction mask.
	unsigned low = a < b ? a : b, high = a < b ? b : a;
	return MT_EDGE(low, high ^ low);
}

// Whether the triangle on the midpoints of edges e[0..2] has its normal (p1 - p0) x (p2 - p0)
// pointing from the inside corners towards the outside ones. At the midpoints the triangle (or
// quadrilateral) is a section of the tetrahedron that separates the two groups, and its orientation
// cannot change as the cut points move inside their edges (it never degenerates), so the midpoints
// decide it for every field.
static int points_outside(const unsigned pa[3], const unsigned pb[3], const unsigned *in, int nin,
                          const unsigned *out, int nout)
{
	int p[3][3];
	for (int k = 0; k < 3; ++k)
		midpoint2(pa[k], pb[k], p[k]);
	int u[3], v[3];
	for (int a = 0; a < 3; ++a) {
		u[a] = p[1][a] - p[0][a];
		v[a] = p[2][a] - p[0][a];
	}
	int n[3] = { u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0] };
	// nin * sum(out) - nout * sum(in) is a positive multiple of centroid(out) - centroid(in).
	int d[3] = { 0, 0, 0 };
	for (int a = 0; a < 3; ++a) {
		for (int k = 0; k < nout; ++k)
			d[a] += nin * (int)((out[k] >> a) & 1u);
		for (int k = 0; k < nin; ++k)
			d[a] -= nout * (int)((in[k] >> a) & 1u);
	}
	return n[0] * d[0] + n[1] * d[1] + n[2] * d[2] > 0;
}

static void build_case(const uint8_t tet[4], unsigned mask, mt_case *c)
{
	unsigned in[4], out[4];
	int nin = 0, nout = 0;
	for (int k = 0; k < 4; ++k) {
		if (mask & (1u << k))
			in[nin++] = tet[k];
		else
			out[nout++] = tet[k];
	}
	memset(c, 0, sizeof *c);
	if (nin == 0 || nout == 0)
		return;
	if (nin == 1 || nout == 1) {
		// One corner apart: the triangle on its three edges.
		unsigned lone = nin == 1 ? in[0] : out[0];
		const unsigned *rest = nin == 1 ? out : in;
		unsigned pa[3] = { lone, lone, lone }, pb[3] = { rest[0], rest[1], rest[2] };
		if (!points_outside(pa, pb, in, nin, out, nout)) {
			unsigned t = pb[1];
			pb[1] = pb[2];
			pb[2] = t;
		}
		c->count = 3;
		for (int k = 0; k < 3; ++k)
			c->edge[k] = edge_of(pa[k], pb[k]);
		return;
	}
	// Two and two (in a, b; out c, d): the quadrilateral ac, cb, bd, da; consecutive edges share a
	// corner, so this is its boundary in order. Orient it by its first three points.
	unsigned pa[4] = { in[0], out[0], in[1], out[1] }, pb[4] = { out[0], in[1], out[1], in[0] };
	if (!points_outside(pa, pb, in, nin, out, nout)) {
		// Reverse the cycle: ad, db, bc, ca.
		unsigned ra[4] = { in[0], out[1], in[1], out[0] }, rb[4] = { out[1], in[1], out[0], in[0] };
		memcpy(pa, ra, sizeof pa);
		memcpy(pb, rb, sizeof pb);
	}
	c->count = 4;
	for (int k = 0; k < 4; ++k)
		c->edge[k] = edge_of(pa[k], pb[k]);
}

void hsph__mt_tables_build(mt_tables *t)
{
	memset(t, 0, sizeof *t);
	// One tetrahedron per ordering (a, b, c) of the axes: 0 -> e_a -> e_a + e_b -> (1,1,1).
	static const int orders[MT_TETS][3] = { { 0, 1, 2 }, { 0, 2, 1 }, { 1, 0, 2 },
	                                        { 1, 2, 0 }, { 2, 0, 1 }, { 2, 1, 0 } };
	for (int k = 0; k < MT_TETS; ++k) {
		unsigned v1 = 1u << orders[k][0];
		unsigned v2 = v1 | (1u << orders[k][1]);
		t->tet[k][0] = 0;
		t->tet[k][1] = (uint8_t)v1;
		t->tet[k][2] = (uint8_t)v2;
		t->tet[k][3] = 7;
		for (unsigned mask = 0; mask < 16; ++mask)
			build_case(t->tet[k], mask, &t->cases[k][mask]);
	}
	for (unsigned cube = 0; cube < 256; ++cube) {
		unsigned triangles = 0;
		for (int k = 0; k < MT_TETS; ++k) {
			unsigned mask = 0;
			for (int v = 0; v < 4; ++v)
				mask |= ((cube >> t->tet[k][v]) & 1u) << v;
			triangles += t->cases[k][mask].count == 3 ? 1u : t->cases[k][mask].count == 4 ? 2u : 0u;
		}
		t->cube_triangles[cube] = (uint8_t)triangles;
	}
}
