// The free surface (hemosph/surface.h): the iso-surface c = iso of the colour field
// c(x) = sum_j m / rho_j W_poly6(x - x_j) (paper eq. 11 and section 4), by marching tetrahedra on
// the Kuhn split of the cubes of a lattice of cell size ~ cell_fraction h (marching_tets.h: the
// ambiguity-free variant of marching cubes, so the mesh is closed). docs/surface.md has the why.
//
// Lattice and walls. Corner i of axis a sits at domain_min + (i + 1/2) s_a, with s_a = L_a / n_a the
// cell size closest to cell_fraction h that divides the domain's length L_a: every wall lies exactly
// half-way between two corner layers. Only the n_a corners inside the domain are evaluated, with
// the wall's mirror images (walls.h) added to the field as the density pass adds them, so fluid
// against a wall has its interior value up to the wall and a free surface meets a wall at a right
// angle. Corners outside the domain count as outside the fluid, and a lattice edge that leaves the
// domain with its inside corner is cut at its midpoint, which is on the wall plane: the surface
// closes along the walls exactly at the wall planes, with the wall's outward normal.
//
// Sparsity. The lattice is never stored densely: it is cut into bricks of 16 x 8 x 8 corners, only
// the bricks near particles exist, and each has the list of the particles (and images) that reach
// it, in particle order (surface_bricks.c: the bricks, their hash map, the registration). c and its
// gradient are then summed corner by corner inside each brick (scatter from the brick's list: every
// pair of a particle and a corner within h is visited once, with contiguous rows of corners that
// vectorise), so each corner is evaluated once.
//
// Kernel. W_poly6(r) = 315 / (64 pi h^9) (h^2 - r^2)^3 (eq. 13, kernels.h) is evaluated as
// 315 / (64 pi h^3) (1 - |u|^2)^3 with u = (x - x_j) / h: the same function, with values of order
// one where the SI form multiplies ~h^6 by ~h^-9 (which overflows float for h below ~10 um).
//
// Normals. The gradient of c is summed at the corners analytically together with c (the poly6
// gradient, never a finite difference), interpolated linearly along the cut edge to the vertex
// and normalised; -grad c points out of the fluid.
//
// Vertices and degeneracy. One vertex per cut lattice edge, so triangles share vertices. A corner
// is inside when c > iso (so a value equal to iso counts as outside, deterministically), and the
// cut point is kept at least 1/1024 of the edge away from both corners: vertices on different
// edges never coincide (distinct edges of the split meet only at corners), and as each triangle
// has its corners on three different edges of a convex tetrahedron, none is degenerate.
//
// Iso value. The default (def.iso = 0) is calibrated from the kernel for the world's spacing, so
// that a flat face of the rest lattice has its surface half a spacing beyond the last particle
// layer, where the lattice's volume N dx^3 ends (calibrated_iso below).
//
// Determinism. The bricks are processed in the order of their keys, and every per-brick result
// (corner sums in registration order, vertices and triangles in corner order, output offsets from
// a serial prefix sum over bricks) is independent of which thread handled the brick: bitwise the
// same mesh for any thread count.
//
// This file has the passes over the bricks (scatter of the colour field, classification of the
// cubes, vertices, triangles), the default iso value, the extraction driver and the public API;
// surface_bricks.c the sparse lattice's bookkeeping it calls, surface_internal.h what both share.
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fluid/surface_internal.h"
#include "base/alloc.h"
#include "base/parallel.h"
#include "world/params.h"
#include "world/world.h"

#define SURFACE_MAGIC 0x53555246u      // "SURF"
#define SURFACE_DEAD_MAGIC 0x44454144u // "DEAD"

// Cut points stay this fraction of the edge away from its corners (see the top of the file).
#define CUT_T_MIN (1.0f / 1024.0f)

// ---------------------------------------------------------------------------------------------
// Parallel passes, one brick per work item
// ---------------------------------------------------------------------------------------------

// hsph__parallel_for cuts at multiples of PARALLEL_BLOCK items; a brick (1024 corners, tens to
// hundreds of particles) is worth about that many particles of work, so it counts as a block.
static void run_bricks(const hsph_world *w, size_t bricks, parallel_range_fn *fn, extract_ctx *x)
{
	if (bricks > 0)
		hsph__parallel_for(&w->exec, bricks * PARALLEL_BLOCK, fn, x);
}

// Add a * (1 - |u|^2)^3 to c and a * (1 - |u|^2)^2 u to g along one row of corners, where u is the
// offset from the particle in units of h. g is -grad c / 6 in units of 1/h: it points outward.
static void scatter_row(float *restrict c, float *restrict gx, float *restrict gy, float *restrict gz, int i0, int i1,
                        float a, float ux0, float sigma, float uy, float uz, float ryz)
{
	for (int i = i0; i <= i1; ++i) {
		float ux = ux0 + (float)i * sigma;
		float d = 1.0f - ryz - ux * ux;
		d = d > 0.0f ? d : 0.0f;
		float ad2 = a * d * d;
		c[i] += ad2 * d;
		gx[i] += ad2 * ux;
		gy[i] += ad2 * uy;
		gz[i] += ad2 * uz;
	}
}

static int clamp_corner(int64_t v, int axis)
{
	const int64_t last = (INT64_C(1) << brick_bits[axis]) - 1;
	return v < 0 ? 0 : v > last ? (int)last : (int)v;
}

// Position of a source (a particle or one of its images), as the registration computed it.
static void source_position(const extract_ctx *x, uint32_t source, float p[3])
{
	const particle_store *ps = x->ps;
	const uint32_t j = source & WALL_INDEX_MASK;
	const unsigned code = source >> WALL_IMAGE_SHIFT;
	const float q[3] = { ps->x[j], ps->y[j], ps->z[j] };
	if (code == 0) {
		memcpy(p, q, sizeof q);
		return;
	}
	const wall_frame frame = wall_frame_of(&x->walls, wall_near_sides(&x->walls, q, x->walls.h));
	wall_query(&frame, code, q, p);
}

static void scatter_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	extract_ctx *x = context;
	hsph_surface *s = x->s;
	for (size_t b = begin / PARALLEL_BLOCK; b < end / PARALLEL_BLOCK; ++b) {
		const brick *br = &s->bricks[b];
		float *c = s->brick_data + b * BRICK_FLOATS;
		float *gx = c + BRICK_CORNERS, *gy = gx + BRICK_CORNERS, *gz = gy + BRICK_CORNERS;
		memset(c, 0, BRICK_FLOATS * sizeof *c);
		double base[3];
		for (int a = 0; a < 3; ++a)
			base[a] = x->origin[a] + x->cell[a] * (double)br->corner[a];
		for (uint32_t e = br->list_begin; e < br->list_end; ++e) {
			const uint32_t source = s->list[e];
			float p[3];
			source_position(x, source, p);
			int lo[3], hi[3];
			float u0[3];
			int empty = 0;
			for (int a = 0; a < 3; ++a) {
				int64_t l, u;
				empty |= !corner_range(x, p[a], a, &l, &u);
				l -= br->corner[a];
				u -= br->corner[a];
				empty |= l > (INT64_C(1) << brick_bits[a]) - 1 || u < 0;
				lo[a] = clamp_corner(l, a);
				hi[a] = clamp_corner(u, a);
				u0[a] = (float)((base[a] - (double)p[a]) * x->inv_h);
			}
			if (empty) // registered only for the corners one step below this brick
				continue;
			const float a = s->weight[source & WALL_INDEX_MASK];
			for (int k = lo[2]; k <= hi[2]; ++k) {
				float uz = u0[2] + (float)k * x->sigma[2];
				for (int jy = lo[1]; jy <= hi[1]; ++jy) {
					float uy = u0[1] + (float)jy * x->sigma[1];
					float ryz = uy * uy + uz * uz;
					if (ryz >= 1.0f)
						continue;
					int row = (k * BRICK_NY + jy) * BRICK_NX;
					scatter_row(c + row, gx + row, gy + row, gz + row, lo[0], hi[0], a, u0[0], x->sigma[0], uy, uz, ryz);
				}
			}
		}
	}
}

// Index of corner (i, j, k) within its brick, x fastest.
static unsigned corner_index(int i, int j, int k)
{
	return ((unsigned)k << (BRICK_BITS_X + BRICK_BITS_Y)) | ((unsigned)j << BRICK_BITS_X) | (unsigned)i;
}

// Corner (i, j, k) of brick `br`, with i in [0, BRICK_NX] and so on: BRICK_NX is the first corner of
// the next brick.
static size_t corner_at(const brick *br, int i, int j, int k)
{
	unsigned slot =
	    (unsigned)(i >> BRICK_BITS_X) | ((unsigned)(j >> BRICK_BITS_Y) << 1) | ((unsigned)(k >> BRICK_BITS_Z) << 2);
	unsigned local = corner_index(i & (BRICK_NX - 1), j & (BRICK_NY - 1), k & (BRICK_NZ - 1));
	return (size_t)br->nb[slot] * BRICK_CORNERS + local;
}

static unsigned popcount7(unsigned v)
{
	v = (v & 0x55u) + ((v >> 1) & 0x55u);
	v = (v & 0x33u) + ((v >> 2) & 0x33u);
	return (v & 0x0fu) + (v >> 4);
}

// Cut edges of the corner whose cube has inside bits `mask`: edge d - 1 joins corner 0 to corner d.
static unsigned cut_edges(unsigned mask)
{
	return ((mask >> 1) ^ ((mask & 1u) ? 0x7fu : 0u)) & 0x7fu;
}

static void classify_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	extract_ctx *x = context;
	hsph_surface *s = x->s;
	const float iso = x->iso;
	for (size_t b = begin / PARALLEL_BLOCK; b < end / PARALLEL_BLOCK; ++b) {
		brick *br = &s->bricks[b];
		uint8_t *mask = s->brick_mask + b * BRICK_CORNERS;
		uint16_t *first = s->brick_first + b * BRICK_CORNERS;
		unsigned vertices = 0, triangles = 0;
		// Inside bits of every corner of the brick and of the corners one past it (+x, +y, +z):
		// corners outside the domain were never summed into (c = 0), so they are outside.
		uint8_t inside[BRICK_NZ + 1][BRICK_NY + 1][BRICK_NX + 1];
		for (int k = 0; k <= BRICK_NZ; ++k)
			for (int j = 0; j <= BRICK_NY; ++j)
				for (int i = 0; i <= BRICK_NX; ++i) {
					size_t at = corner_at(br, i, j, k);
					inside[k][j][i] = s->brick_data[(at / BRICK_CORNERS) * BRICK_FLOATS + at % BRICK_CORNERS] > iso;
				}
		for (int k = 0; k < BRICK_NZ; ++k)
			for (int j = 0; j < BRICK_NY; ++j)
				for (int i = 0; i < BRICK_NX; ++i) {
					unsigned m = 0;
					for (unsigned v = 0; v < 8; ++v)
						m |= (unsigned)inside[k + (int)(v >> 2)][j + (int)((v >> 1) & 1u)][i + (int)(v & 1u)] << v;
					unsigned q = corner_index(i, j, k);
					mask[q] = (uint8_t)m;
					first[q] = (uint16_t)vertices;
					vertices += popcount7(cut_edges(m));
					triangles += s->tables.cube_triangles[m];
				}
		br->vertex_count = vertices;
		br->triangle_count = triangles;
	}
}

// c and the gradient at a global corner slot (brick * BRICK_CORNERS + local).
static void corner_values(const hsph_surface *s, size_t at, float *c, float g[3])
{
	const float *d = s->brick_data + (at / BRICK_CORNERS) * BRICK_FLOATS + at % BRICK_CORNERS;
	*c = d[0];
	g[0] = d[BRICK_CORNERS];
	g[1] = d[2 * BRICK_CORNERS];
	g[2] = d[3 * BRICK_CORNERS];
}

// The vertex on the cut edge from global corner `corner` in direction (di, dj, dk).
static void edge_vertex(const extract_ctx *x, const int64_t corner[3], const int d[3], float c0, const float g0[3],
                        float c1, const float g1[3], float *position, float *normal)
{
	// An edge that leaves the domain (one corner on each side of a wall; the outer one is outside
	// the fluid): cut at its midpoint, on the wall plane, with the wall's outward normal.
	double wall_normal[3] = { 0.0, 0.0, 0.0 };
	int at_wall = 0;
	for (int a = 0; a < 3; ++a)
		if (d[a] && (corner[a] == -1 || corner[a] == x->corners[a] - 1)) {
			wall_normal[a] = corner[a] == -1 ? -1.0 : 1.0;
			at_wall = 1;
		}
	float t;
	float n[3];
	if (at_wall) {
		t = 0.5f;
		for (int a = 0; a < 3; ++a)
			n[a] = (float)wall_normal[a];
	} else {
		// c0 != c1: one is above iso, the other not.
		t = (x->iso - c0) / (c1 - c0);
		t = t < CUT_T_MIN ? CUT_T_MIN : t > 1.0f - CUT_T_MIN ? 1.0f - CUT_T_MIN : t;
		for (int a = 0; a < 3; ++a)
			n[a] = g0[a] + t * (g1[a] - g0[a]);
	}
	double len2 = 0.0;
	for (int a = 0; a < 3; ++a) {
		if (wall_normal[a] != 0.0)
			position[a] = (float)(wall_normal[a] < 0.0 ? x->domain_min[a] : x->domain_max[a]);
		else
			position[a] = (float)(x->domain_min[a] + x->cell[a] * ((double)corner[a] + 0.5 + (double)t * d[a]));
		len2 += (double)n[a] * n[a];
	}
	if (!(len2 > 1e-30)) {
		// A stationary point of c on the surface (symmetric configurations): fall back to the
		// direction of the edge, from inside to outside.
		const float sign = c0 > x->iso ? 1.0f : -1.0f;
		len2 = 0.0;
		for (int a = 0; a < 3; ++a) {
			n[a] = sign * (float)d[a];
			len2 += (double)d[a];
		}
	}
	const float inv = (float)(1.0 / sqrt(len2));
	for (int a = 0; a < 3; ++a)
		normal[a] = n[a] * inv;
}

static void vertices_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	extract_ctx *x = context;
	hsph_surface *s = x->s;
	for (size_t b = begin / PARALLEL_BLOCK; b < end / PARALLEL_BLOCK; ++b) {
		const brick *br = &s->bricks[b];
		const uint8_t *mask = s->brick_mask + b * BRICK_CORNERS;
		size_t out = br->vertex_base;
		for (int k = 0; k < BRICK_NZ; ++k)
			for (int j = 0; j < BRICK_NY; ++j)
				for (int i = 0; i < BRICK_NX; ++i) {
					unsigned q = corner_index(i, j, k);
					unsigned cut = cut_edges(mask[q]);
					if (cut == 0)
						continue;
					const int64_t corner[3] = { br->corner[0] + i, br->corner[1] + j, br->corner[2] + k };
					float c0, g0[3];
					corner_values(s, b * BRICK_CORNERS + q, &c0, g0);
					for (unsigned dir = 1; dir < 8; ++dir) {
						if (!(cut & (1u << (dir - 1))))
							continue;
						const int d[3] = { (int)(dir & 1u), (int)((dir >> 1) & 1u), (int)(dir >> 2) };
						float c1, g1[3];
						corner_values(s, corner_at(br, i + d[0], j + d[1], k + d[2]), &c1, g1);
						edge_vertex(x, corner, d, c0, g0, c1, g1, s->positions + 3 * out, s->normals + 3 * out);
						++out;
					}
				}
	}
}

// Global index of the vertex on cut edge `edge` (marching_tets.h) of the cube at (i, j, k) of br.
static uint32_t vertex_of(const hsph_surface *s, const brick *br, int i, int j, int k, unsigned edge)
{
	unsigned low = MT_EDGE_LOW(edge), dir = MT_EDGE_DIR(edge);
	size_t at = corner_at(br, i + (int)(low & 1u), j + (int)((low >> 1) & 1u), k + (int)(low >> 2));
	size_t owner = at / BRICK_CORNERS;
	unsigned cut = cut_edges(s->brick_mask[at]);
	return s->bricks[owner].vertex_base + s->brick_first[at] + popcount7(cut & ((1u << (dir - 1)) - 1u));
}

static double distance2(const float *positions, uint32_t a, uint32_t b)
{
	double d = 0.0;
	for (int k = 0; k < 3; ++k) {
		double e = (double)positions[3 * a + k] - positions[3 * b + k];
		d += e * e;
	}
	return d;
}

static void triangles_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	extract_ctx *x = context;
	hsph_surface *s = x->s;
	const mt_tables *tab = &s->tables;
	for (size_t b = begin / PARALLEL_BLOCK; b < end / PARALLEL_BLOCK; ++b) {
		const brick *br = &s->bricks[b];
		const uint8_t *mask = s->brick_mask + b * BRICK_CORNERS;
		uint32_t *out = s->triangles + 3 * (size_t)br->triangle_base;
		for (int k = 0; k < BRICK_NZ; ++k)
			for (int j = 0; j < BRICK_NY; ++j)
				for (int i = 0; i < BRICK_NX; ++i) {
					unsigned m = mask[corner_index(i, j, k)];
					if (m == 0 || m == 255)
						continue;
					for (int t = 0; t < MT_TETS; ++t) {
						unsigned tm = 0;
						for (int v = 0; v < 4; ++v)
							tm |= ((m >> tab->tet[t][v]) & 1u) << v;
						const mt_case *mc = &tab->cases[t][tm];
						if (mc->count == 0)
							continue;
						uint32_t v[4] = { 0, 0, 0, 0 };
						for (unsigned e = 0; e < mc->count; ++e)
							v[e] = vertex_of(s, br, i, j, k, mc->edge[e]);
						if (mc->count == 3) {
							out[0] = v[0];
							out[1] = v[1];
							out[2] = v[2];
							out += 3;
							continue;
						}
						// A quadrilateral: split along its shorter diagonal (better shaped triangles;
						// either diagonal lies inside the tetrahedron, so the mesh stays a manifold).
						int d13 = distance2(s->positions, v[1], v[3]) < distance2(s->positions, v[0], v[2]);
						const unsigned r = d13 ? 1u : 0u;
						out[0] = v[r];
						out[1] = v[r + 1];
						out[2] = v[r + 2];
						out[3] = v[r];
						out[4] = v[r + 2];
						out[5] = v[(r + 3) & 3u];
						out += 6;
					}
				}
	}
}

// ---------------------------------------------------------------------------------------------
// The default iso value
// ---------------------------------------------------------------------------------------------

// The iso value at which a flat face of the rest lattice has its surface half a spacing beyond the
// last particle layer, where the lattice's volume N dx^3 ends (docs/surface.md).
//
// The half-space lattice has layers l = 0, 1, ... at depth l dx below its face. Each layer's density
// is the SPH sum over the half-space, rho_l = m S_l (the density pass, with the world's density
// kernel; the layers within h of the face have less than rho0), so its particles weigh
// m / rho_l = 1 / S_l in the colour field. Averaged over the plane at height y above the face, a
// lattice plane of spacing dx at distance d contributes (1 / S_l) / dx^2 times the plane integral of
// poly6, 2 pi int_0^sqrt(h^2 - d^2) 315 / (64 pi h^9) (h^2 - d^2 - r^2)^3 r dr
// = 315 (h^2 - d^2)^4 / (256 h^9). The calibrated iso is that mean at y = dx / 2. It depends only
// on h / dx and the density kernel (the mass cancels).
static double calibrated_iso(const sph_settings *sph)
{
	const double dx = sph->dx, h = sph->h;
	const int reach = (int)ceil(h / dx);
	double mean = 0.0;
	for (int layer = 0; (layer + 0.5) * dx < h; ++layer) {
		double sum = 0.0; // S_l, 1/m^3
		for (int i = -reach; i <= reach; ++i)
			for (int b = 0; b <= layer + reach; ++b)
				for (int k = -reach; k <= reach; ++k) {
					const double r2 = dx * dx * ((double)i * i + (double)(b - layer) * (b - layer) + (double)k * k);
					if (r2 >= h * h)
						continue;
					if (sph->density_kernel == HSPH_DENSITY_POLY6) {
						const double e = h * h - r2;
						sum += 315.0 / (64.0 * M_PI * pow(h, 9)) * e * e * e;
					} else {
						const double e = h - sqrt(r2);
						sum += 15.0 / (M_PI * pow(h, 6)) * e * e * e;
					}
				}
		const double d = (layer + 0.5) * dx;
		const double e = h * h - d * d;
		mean += (1.0 / sum) / (dx * dx) * 315.0 * e * e * e * e / (256.0 * pow(h, 9));
	}
	return mean;
}

// ---------------------------------------------------------------------------------------------
// Public functions
// ---------------------------------------------------------------------------------------------

hsph_result hsph_surface_create(hsph_surface **out_surface)
{
	if (out_surface == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	hsph_surface *s = hsph__mem_calloc(1, sizeof *s);
	*out_surface = s;
	if (s == NULL)
		return HSPH_ERROR_OUT_OF_MEMORY;
	s->magic = SURFACE_MAGIC;
	hsph__mt_tables_build(&s->tables);
	return HSPH_OK;
}

void hsph_surface_destroy(hsph_surface *s)
{
	if (s == NULL || s->magic != SURFACE_MAGIC)
		return;
	hsph__mem_free(s->positions);
	hsph__mem_free(s->normals);
	hsph__mem_free(s->triangles);
	hsph__mem_free(s->bricks);
	hsph__mem_free(s->brick_data);
	hsph__mem_free(s->brick_mask);
	hsph__mem_free(s->brick_first);
	hsph__mem_free(s->seen);
	hsph__mem_free(s->remap);
	hsph__mem_free(s->hash_keys);
	hsph__mem_free(s->hash_ids);
	hsph__mem_free(s->pair_brick);
	hsph__mem_free(s->pair_source);
	hsph__mem_free(s->list);
	hsph__mem_free(s->weight);
	s->magic = SURFACE_DEAD_MAGIC;
	hsph__mem_free(s);
}

static hsph_result copy_def(hsph_world *w, const hsph_surface_def *in, hsph_surface_def *out)
{
	hsph_surface_def_init(out, sizeof *out);
	memcpy(out, in, in->struct_size < sizeof *out ? in->struct_size : sizeof *out);
	hsph_result r = hsph__param_check_world(w, NULL, HSPH_PARAM_SURFACE_CELL_FRACTION, out->cell_fraction);
	if (r == HSPH_OK)
		r = hsph__param_check_world(w, NULL, HSPH_PARAM_SURFACE_ISO, out->iso);
	return r;
}

// The lattice of axis a: n_a cells of s_a = L_a / n_a, the size closest to cell_fraction h that
// divides the domain (so both walls lie half-way between corner layers).
static hsph_result set_up_lattice(hsph_world *w, const hsph_surface_def *def, extract_ctx *x)
{
	const double h = w->sph.h, target = (double)def->cell_fraction * h;
	x->inv_h = 1.0 / h;
	for (int a = 0; a < 3; ++a) {
		x->domain_min[a] = w->def.domain_min[a];
		x->domain_max[a] = w->def.domain_max[a];
		const double length = x->domain_max[a] - x->domain_min[a];
		double cells = floor(length / target + 0.5);
		if (cells < 1.0)
			cells = 1.0;
		const double max_cells = (double)(INT64_C(1) << brick_bits[a]) * (double)(BRICK_COORD_MAX - 1);
		if (cells > max_cells)
			return hsph__world_fail(w, HSPH_ERROR_LIMIT,
			                       "surface: %.0f lattice cells across the domain on axis %d are more than the %.0f "
			                       "supported (raise cell_fraction)",
			                       cells, a, max_cells);
		x->corners[a] = (int64_t)cells;
		x->cell[a] = length / cells;
		x->inv_cell[a] = 1.0 / x->cell[a];
		x->origin[a] = x->domain_min[a] + 0.5 * x->cell[a];
		x->reach[a] = h * x->inv_cell[a];
		x->sigma[a] = (float)(x->cell[a] * x->inv_h);
	}
	x->walls = w->sph.walls;
	x->iso = def->iso > 0.0f ? def->iso : (float)calibrated_iso(&w->sph);
	return HSPH_OK;
}

static hsph_result extract(hsph_world *w, const hsph_surface_def *def, hsph_surface *s)
{
	extract_ctx x;
	memset(&x, 0, sizeof x);
	x.s = s;
	x.ps = &w->particles;
	hsph_result r = set_up_lattice(w, def, &x);
	if (r != HSPH_OK)
		return r;

	size_t bricks = 0;
	r = hsph__surface_register_particles(w, &x, &bricks);
	if (r != HSPH_OK)
		return r;
	if (bricks == 0)
		return HSPH_OK;
	r = hsph__surface_build_bricks(w, s, bricks);
	if (r != HSPH_OK)
		return r;
	run_bricks(w, bricks, scatter_range, &x);
	run_bricks(w, bricks, classify_range, &x);
	size_t vertices = 0, triangles = 0;
	for (size_t b = 0; b < bricks; ++b) {
		s->bricks[b].vertex_base = (uint32_t)vertices;
		s->bricks[b].triangle_base = (uint32_t)triangles;
		vertices += s->bricks[b].vertex_count;
		triangles += s->bricks[b].triangle_count;
		if (vertices > UINT32_MAX || triangles > UINT32_MAX)
			return hsph__world_fail(w, HSPH_ERROR_LIMIT, "the surface has more than %u vertices or triangles", UINT32_MAX);
	}
	// positions and normals share one capacity (in floats).
	size_t cap = s->vertex_capacity, cap2 = s->vertex_capacity;
	if (hsph__surface_grow((void **)&s->positions, &cap, 3 * vertices, sizeof *s->positions) != 0 ||
	    hsph__surface_grow((void **)&s->normals, &cap2, 3 * vertices, sizeof *s->normals) != 0)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for %zu surface vertices", vertices);
	s->vertex_capacity = cap;
	if (hsph__surface_grow((void **)&s->triangles, &s->triangle_capacity, 3 * triangles, sizeof *s->triangles) != 0)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for %zu surface triangles", triangles);
	run_bricks(w, bricks, vertices_range, &x);
	run_bricks(w, bricks, triangles_range, &x);
	s->vertex_count = vertices;
	s->triangle_count = triangles;
	return HSPH_OK;
}

hsph_result hsph_world_extract_surface(hsph_world *w, const hsph_surface_def *def, hsph_surface *s)
{
	GUARD_OUTSIDE_STEP(w);
	if (s == NULL || s->magic != SURFACE_MAGIC)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_extract_surface: invalid surface handle");
	GUARD_DEF(w, def, offsetof(hsph_surface_def, cell_fraction), "surface", "hsph_surface_def_init");
	hsph_surface_def d;
	hsph_result r = copy_def(w, def, &d);
	if (r != HSPH_OK)
		return r;
	s->vertex_count = 0;
	s->triangle_count = 0;
	r = extract(w, &d, s);
	if (r != HSPH_OK) {
		// Never leave a half-built mesh behind.
		s->vertex_count = 0;
		s->triangle_count = 0;
	}
	return r;
}

hsph_result hsph_world_get_surface_iso(const hsph_world *w, float *out_iso)
{
	GUARD_WORLD(w);
	if (out_iso == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	*out_iso = (float)calibrated_iso(&w->sph);
	return HSPH_OK;
}

hsph_result hsph_surface_get_view(const hsph_surface *s, hsph_surface_view *view, size_t view_size)
{
	if (s == NULL || s->magic != SURFACE_MAGIC || view == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	hsph_surface_view v;
	v.vertex_count = s->vertex_count;
	v.positions = s->positions;
	v.normals = s->normals;
	v.triangle_count = s->triangle_count;
	v.triangles = s->triangles;
	memcpy(view, &v, view_size < sizeof v ? view_size : sizeof v);
	return HSPH_OK;
}
