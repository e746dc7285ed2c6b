// Fluid–tissue coupling: the pseudo-particles. Their sampling of each surface (vertices, edge points,
// a lattice per triangle, hole filling, Voronoi shares of the rest area), the build of every
// surface's pseudo-particles (hsph__coupling_rebuild) and their placement each step on the moved
// surfaces (hsph__coupling_place).
#include "boundary/coupling_internal.h"
#include "base/alloc.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tissue/fem.h"

// ---------------------------------------------------------------------------------------------------
// Pseudo-particles

double hsph__coupling_wall_density_per_area(const sph_settings *s, float pseudo_spacing)
{
	// Probe: a fluid particle at height dx/2 above the plane z = 0, the first layer of a lattice whose
	// layers sit at (l + 1/2) dx, l >= 0. Its fluid sum misses the half space below the wall; the
	// pseudo-particles of the plane (spacing sp, area sp^2 each) make up the difference.
	const float dx = s->dx, h = s->h, sp = pseudo_spacing * dx;
	const int poly6 = s->density_kernel == HSPH_DENSITY_POLY6;
	const int reach = (int)ceilf(h / dx) + 1;
	double fluid = 0.0;
	for (int i = -reach; i <= reach; ++i)
		for (int j = -reach; j <= reach; ++j)
			for (int l = 0; l <= reach; ++l)
				fluid += density_kernel_w(&s->kern, poly6, dx * sqrtf((float)(i * i + j * j + l * l)));
	double wall = 0.0;
	const int wall_reach = (int)ceilf(h / sp) + 1;
	for (int a = -wall_reach; a <= wall_reach; ++a)
		for (int b = -wall_reach; b <= wall_reach; ++b) {
			float r = sqrtf((float)(a * a + b * b) * sp * sp + 0.25f * dx * dx);
			wall += (double)sp * sp * density_kernel_w(&s->kern, poly6, r);
		}
	double missing = 1.0 / s->volume - fluid; // the lattice has exactly 1 / V0 = rho0 / m0 (world.c)
	return wall > 0.0 && missing > 0.0 ? missing / wall : 0.0;
}

double hsph__coupling_wall_friction_per_area(const sph_settings *s, float pseudo_spacing)
{
	// Probe: the layers of a lattice at heights y_l = (l + 1/2) dx above the plane z = 0, sheared,
	// v = gamma y. The wall's friction pushes on layer l with f A mu V^2 (0 - gamma y_l) lap W per
	// pseudo-particle (coupling_forces.c); the lattice continued below the plane, with the velocity
	// continued too (v = -gamma s at depth s: Morris, Fox & Zhu 1997's no-slip extrapolation), would
	// push with mu V^2 gamma (-(y_l + s_j)) lap W per missing particle. The shear stress these carry
	// into the wall, summed over the layers within reach, must be equal: then a linear profile that
	// vanishes on the pseudo-particles' plane is what the wall sustains (no slip there). Independent
	// of mu, gamma and the kernel's scale; lap W_visc is h - r within h.
	const double dx = s->dx, h = s->h, sp = (double)pseudo_spacing * dx;
	const int reach = (int)ceil(h / dx) + 1, wall_reach = (int)ceil(h / sp) + 1;
	double missing = 0.0, wall = 0.0;
	for (int l = 0; (l + 0.5) * dx < h; ++l) {
		const double y = (l + 0.5) * dx;
		for (int i = -reach; i <= reach; ++i)
			for (int j = -reach; j <= reach; ++j)
				for (int m = 0; m <= reach; ++m) {
					const double depth = (m + 0.5) * dx, dz = y + depth;
					const double r = sqrt((double)(i * i + j * j) * dx * dx + dz * dz);
					missing += r < h ? dz * (h - r) : 0.0;
				}
		for (int a = -wall_reach; a <= wall_reach; ++a)
			for (int b = -wall_reach; b <= wall_reach; ++b) {
				const double r = sqrt((double)(a * a + b * b) * sp * sp + y * y);
				wall += r < h ? sp * sp * y * (h - r) : 0.0;
			}
	}
	return wall > 0.0 ? missing / wall : 0.0;
}

static int reserve_pseudo(coupling_state *c, size_t n)
{
	if (n <= c->capacity)
		return 1;
	size_t cap = hsph__grown_capacity(c->capacity, n, 1024, SIZE_MAX);
	if (cap > SIZE_MAX / (9 * sizeof(double)))
		return 0;
#define GROW(p, per)                                                  \
	do {                                                              \
		void *q = hsph__mem_realloc((p), cap * (per) * sizeof *(p));            \
		if (q == NULL)                                                \
			return 0;                                                 \
		(p) = q;                                                      \
	} while (0)
	GROW(c->mesh, 1);
	GROW(c->nodes, 3);
	GROW(c->bary, 3);
	GROW(c->share, 1);
	GROW(c->density_share, 1);
	GROW(c->active, 1);
	GROW(c->image, 1);
	GROW(c->rec_pos, 4);
	GROW(c->rec_vel, 4);
	GROW(c->rec_par, 4);
	GROW(c->normal, 3);
	GROW(c->edge_face, 2);
	GROW(c->force, 3);
	GROW(c->force_upper, 3);
	GROW(c->touched, 1);
	GROW(c->touched_upper, 1);
	c->reaction_clean = 0;
#undef GROW
	c->capacity = cap;
	return 1;
}

// The pseudo-particles of a surface sample it at near-uniform density with no hole wider than
// FILL_GAP x LATTICE_SPACING = 0.54 s (s = pseudo_spacing x dx), along shared edges included:
//   - one on every surface vertex (deduplicated by node),
//   - points along every edge (deduplicated by node pair: both triangles of an edge use the same
//     ones) at spacing <= l = LATTICE_SPACING x s,
//   - inside each triangle a hexagonal lattice of spacing l, rows parallel to its longest edge, kept
//     only where it does not crowd the edges (EDGE_CLEARANCE, POINT_CLEARANCE),
//   - where a hole remains (mostly in the strips between an edge and the lattice), points added at
//     the farthest spot until none is wider than FILL_GAP l.
// Each stands for the part of its triangles' rest area nearest to it (a Voronoi share, measured on
// a fine sub-triangle grid of each triangle), so the shares sum exactly to the surface area and a
// point squeezed between an edge and the lattice stands for less.
// What sets the numbers: the widest hole, not the mean density. The repulsion reaches r0 = dx/2 =
// 0.71 s; a fluid particle pushed into the middle of a hole of radius d meets it only as close as d,
// and the systolic peak of scenes/vessel_flow.ini pushed particles through holes of 0.59 s (lattice
// spacing s) and 0.65 s, not through 0.54 s (tests/test_coupling.c, test_vessel_flow_scene). The
// older scheme split every triangle into n x n similar sub-triangles with n = ceil(longest edge / s):
// holes below ~0.5 s, but 4-6x oversampled on a tube's long thin triangles (36 480 pseudo-particles
// on vessel_flow against 12 864 now). Without the shared edge points and the hole filling, a lattice
// per triangle leaves gaps up to 0.8 s along the edges and leaked in every containment test.

// A lattice point is dropped closer than these to an edge line / to a point of the triangle's edges
// (fractions of l): the strip this clears along an edge is then filled to FILL_GAP; smaller, and
// lattice points crowd the edge points (more pairs, no better containment).
#define EDGE_CLEARANCE 0.3
#define POINT_CLEARANCE 0.6
// The widest hole left, in lattice spacings: just above the hexagonal lattice's own holes
// (1/sqrt(3) = 0.577), so that filling adds points near the edges only.
#define FILL_GAP 0.6
// The lattice and edge spacing in pseudo spacings: 1.0 (holes up to 0.6 s) leaked on vessel_flow.
#define LATTICE_SPACING 0.9
// Sub-triangles per lattice spacing along the longest edge, for the hole search and the shares; at
// most SAMPLES_MAX along an edge (a triangle over ~85 spacings long is sampled more coarsely).
#define SAMPLES_PER_SPACING 6.0
#define SAMPLES_MAX 512
// Hole-filling points of one triangle at most (each costs a pass over its samples); only a triangle
// hundreds of spacings across comes near it.
#define MAX_FILL_POINTS 4096

// One edge of a triangle, keyed for sorting: the nodes (lo < hi), then the triangle and its corner
// (a total order: the same unique edges and the same order on every run).
typedef struct edge_key {
	uint32_t lo, hi, tri, corner;
} edge_key;

static int edge_key_cmp(const void *pa, const void *pb)
{
	const edge_key *a = pa, *b = pb;
	if (a->lo != b->lo)
		return a->lo < b->lo ? -1 : 1;
	if (a->hi != b->hi)
		return a->hi < b->hi ? -1 : 1;
	if (a->tri != b->tri)
		return a->tri < b->tri ? -1 : 1;
	return a->corner < b->corner ? -1 : a->corner > b->corner;
}

// A unique edge: its nodes, how many segments it is split into and its first inner point
// (points first .. first + segments - 2 sit at k / segments, k = 1 .. segments - 1, from lo).
typedef struct surface_edge {
	uint32_t lo, hi, segments, first;
} surface_edge;

// A triangle's lattice frame: origin at the first node of its longest edge, u along that edge, v
// in the plane towards the opposite corner; rows k = 1 .. rows at v = k l sqrt(3)/2, columns
// u = (i + (k odd) / 2) l, i = 0 .. cols - 1, for the lattice spacing l. corner[j] is the node index (0..2) of frame corner j:
// corners 0, 1 span the longest edge, 2 is the apex at (apex_u, height).
typedef struct tri_frame {
	double o[3], u[3], v[3];
	double length, apex_u, height, row_height;
	int corner[3];
	uint32_t rows, cols;
	size_t slot_first; // the triangle's rows x cols lattice slots in the slot table
	size_t fill_first, fill_count; // its points that fill holes, in the fill table
} tri_frame;

typedef struct surface_build {
	const double *x0;
	const uint32_t *triangles;
	uint32_t triangle_count;
	double spacing;           // the lattice spacing l, m
	uint32_t *vertex_point;   // per node: its pseudo-particle, UINT32_MAX if on no triangle
	surface_edge *edges;
	uint32_t edge_count;
	uint32_t *triangle_edges; // 3 per triangle: edge of corner k -> k + 1
	tri_frame *frames;
	uint32_t *slots;          // lattice points kept, UINT32_MAX where dropped
	size_t slot_count;
	uint32_t *fill_point;     // points that fill holes, by triangle, and their rest positions
	double *fill_x;
	size_t fill_count, fill_capacity;
	double *sample;           // scratch of one triangle: SAMPLE_STRIDE per sample (see fill_holes)
	uint32_t *sample_nearest; // and the pseudo-particle nearest to each
	uint32_t first;           // the surface's first pseudo-particle
	double *area;             // per pseudo-particle of the surface (from first): its rest area
	size_t area_capacity;
} surface_build;

static void free_build(surface_build *sb)
{
	hsph__mem_free(sb->vertex_point);
	hsph__mem_free(sb->edges);
	hsph__mem_free(sb->triangle_edges);
	hsph__mem_free(sb->frames);
	hsph__mem_free(sb->slots);
	hsph__mem_free(sb->fill_point);
	hsph__mem_free(sb->fill_x);
	hsph__mem_free(sb->sample);
	hsph__mem_free(sb->sample_nearest);
	hsph__mem_free(sb->area);
}

static const double *node_at(const surface_build *sb, uint32_t node)
{
	return sb->x0 + 3 * (size_t)node;
}

// Append one pseudo-particle on nodes n[0..2] with weights bw (unused slots: any node, weight 0).
// Active until hsph__coupling_apply_wounds has seen it.
static int add_point(coupling_state *c, uint32_t mesh, const uint32_t n[3], const double bw[3])
{
	if (!reserve_pseudo(c, c->count + 1))
		return 0;
	size_t b = c->count++;
	c->mesh[b] = mesh;
	for (int k = 0; k < 3; ++k) {
		c->nodes[3 * b + (size_t)k] = n[k];
		c->bary[3 * b + (size_t)k] = (float)bw[k];
	}
	c->share[b] = 0.0f;
	c->active[b] = 1;
	c->image[b] = 0;
	return 1;
}

// Point k of edge e (k = 0: node lo, k = segments: node hi), its pseudo-particle and rest position.
static uint32_t edge_point(const surface_build *sb, const surface_edge *e, uint32_t k, double x[3])
{
	const double *a = node_at(sb, e->lo), *b = node_at(sb, e->hi);
	double t = (double)k / e->segments;
	for (int ax = 0; ax < 3; ++ax)
		x[ax] = a[ax] + t * (b[ax] - a[ax]);
	if (k == 0)
		return sb->vertex_point[e->lo];
	if (k == e->segments)
		return sb->vertex_point[e->hi];
	return e->first + k - 1;
}

static double dist2(const double a[3], const double b[3])
{
	double d0 = a[0] - b[0], d1 = a[1] - b[1], d2 = a[2] - b[2];
	return d0 * d0 + d1 * d1 + d2 * d2;
}

// The point of edge e nearest to p (its index k along the edge) and the squared distance.
static double nearest_on_edge(const surface_build *sb, const surface_edge *e, const double p[3], uint32_t *out_k)
{
	const double *a = node_at(sb, e->lo), *b = node_at(sb, e->hi);
	double ab[3] = { b[0] - a[0], b[1] - a[1], b[2] - a[2] }, ap[3] = { p[0] - a[0], p[1] - a[1], p[2] - a[2] };
	double l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
	double t = l2 > 0.0 ? (ab[0] * ap[0] + ab[1] * ap[1] + ab[2] * ap[2]) / l2 : 0.0;
	double kk = floor(t * e->segments + 0.5);
	uint32_t k = kk <= 0.0 ? 0 : kk >= e->segments ? e->segments : (uint32_t)kk;
	double x[3];
	edge_point(sb, e, k, x);
	*out_k = k;
	return dist2(p, x);
}

static void frame_point(const tri_frame *f, double u, double v, double x[3])
{
	for (int ax = 0; ax < 3; ++ax)
		x[ax] = f->o[ax] + u * f->u[ax] + v * f->v[ax];
}

static double lattice_u(double spacing, uint32_t row, uint32_t col)
{
	return ((double)col + 0.5 * (double)(row & 1u)) * spacing;
}

// The frame of triangle t; 0 for a degenerate triangle (no lattice).
static int make_frame(const surface_build *sb, uint32_t t, tri_frame *f)
{
	const uint32_t *tri = sb->triangles + 3 * (size_t)t;
	double best = -1.0;
	int longest = 0;
	for (int k = 0; k < 3; ++k) {
		double l2 = dist2(node_at(sb, tri[k]), node_at(sb, tri[(k + 1) % 3]));
		if (l2 > best)
			best = l2, longest = k;
	}
	f->corner[0] = longest, f->corner[1] = (longest + 1) % 3, f->corner[2] = (longest + 2) % 3;
	const double *a = node_at(sb, tri[f->corner[0]]), *b = node_at(sb, tri[f->corner[1]]),
	             *apex = node_at(sb, tri[f->corner[2]]);
	f->length = sqrt(best);
	f->rows = f->cols = 0;
	f->row_height = sb->spacing * sqrt(3.0) / 2.0;
	memcpy(f->o, a, sizeof f->o);
	if (!(f->length > 0.0))
		return 0;
	double ap[3];
	for (int ax = 0; ax < 3; ++ax) {
		f->u[ax] = (b[ax] - a[ax]) / f->length;
		ap[ax] = apex[ax] - a[ax];
	}
	f->apex_u = ap[0] * f->u[0] + ap[1] * f->u[1] + ap[2] * f->u[2];
	for (int ax = 0; ax < 3; ++ax)
		f->v[ax] = ap[ax] - f->apex_u * f->u[ax];
	f->height = sqrt(f->v[0] * f->v[0] + f->v[1] * f->v[1] + f->v[2] * f->v[2]);
	if (!(f->height > 1e-9 * f->length))
		return 0;
	for (int ax = 0; ax < 3; ++ax)
		f->v[ax] /= f->height;
	double rows = floor(f->height / f->row_height), cols = floor(f->length / sb->spacing) + 1.0;
	if (rows < 1.0)
		return 0;
	// A triangle ~10^4 spacings across would need a slot table of gigabytes: no lattice, its
	// interior is left to fill_holes (coarsely: SAMPLES_MAX, MAX_FILL_POINTS).
	if (rows * cols > 1e8)
		return 0;
	f->rows = (uint32_t)rows, f->cols = (uint32_t)cols;
	return 1;
}

// Is the lattice point (u, v) of frame f inside its triangle, clear of the edge lines and of the
// points on the edges? Signed distances to the two slanted edges from their lines in the (u, v) plane.
static int lattice_kept(const surface_build *sb, uint32_t t, const tri_frame *f, double u, double v)
{
	const double s = sb->spacing, edge_gap = EDGE_CLEARANCE * s, point_gap2 = POINT_CLEARANCE * POINT_CLEARANCE * s * s;
	if (v < edge_gap)
		return 0;
	// Left edge from (0, 0) to (apex_u, height); right edge from (length, 0) to (apex_u, height).
	double left = hypot(f->apex_u, f->height), right = hypot(f->length - f->apex_u, f->height);
	double d_left = (f->height * u - f->apex_u * v) / left;
	double d_right = (f->height * (f->length - u) - (f->length - f->apex_u) * v) / right;
	if (d_left < edge_gap || d_right < edge_gap)
		return 0;
	double x[3];
	frame_point(f, u, v, x);
	for (int k = 0; k < 3; ++k) {
		uint32_t along;
		if (nearest_on_edge(sb, &sb->edges[sb->triangle_edges[3 * (size_t)t + (size_t)k]], x, &along) < point_gap2)
			return 0;
	}
	return 1;
}

// The pseudo-particle of triangle t nearest to x (its vertices, edge points and lattice points near
// x), and the squared distance.
static uint32_t nearest_point(const surface_build *sb, uint32_t t, const double x[3], double *out_d2)
{
	uint32_t best = UINT32_MAX;
	double best_d2 = INFINITY;
	for (int k = 0; k < 3; ++k) {
		const surface_edge *e = &sb->edges[sb->triangle_edges[3 * (size_t)t + (size_t)k]];
		uint32_t along;
		nearest_on_edge(sb, e, x, &along);
		// The nearest by projection, and its neighbours (the projection rounds along the line only).
		for (uint32_t j = along > 0 ? along - 1 : 0; j <= along + 1 && j <= e->segments; ++j) {
			double y[3];
			uint32_t b = edge_point(sb, e, j, y);
			double d2 = dist2(x, y);
			if (d2 < best_d2)
				best_d2 = d2, best = b;
		}
	}
	const tri_frame *f = &sb->frames[t];
	if (f->rows > 0) {
		double d[3] = { x[0] - f->o[0], x[1] - f->o[1], x[2] - f->o[2] };
		double u = d[0] * f->u[0] + d[1] * f->u[1] + d[2] * f->u[2], v = d[0] * f->v[0] + d[1] * f->v[1] + d[2] * f->v[2];
		long row = (long)floor(v / f->row_height + 0.5);
		for (long r = row - 1; r <= row + 1; ++r) {
			if (r < 1 || r > (long)f->rows)
				continue;
			long col = (long)floor(u / sb->spacing - 0.5 * (double)(r & 1) + 0.5);
			for (long q = col - 1; q <= col + 1; ++q) {
				if (q < 0 || q >= (long)f->cols)
					continue;
				uint32_t b = sb->slots[f->slot_first + (size_t)(r - 1) * f->cols + (size_t)q];
				if (b == UINT32_MAX)
					continue;
				double y[3];
				frame_point(f, lattice_u(sb->spacing, (uint32_t)r, (uint32_t)q), (double)r * f->row_height, y);
				double d2 = dist2(x, y);
				if (d2 < best_d2)
					best_d2 = d2, best = b;
			}
		}
	}
	for (size_t q = f->fill_first; q < f->fill_first + f->fill_count; ++q) {
		double d2 = dist2(x, sb->fill_x + 3 * q);
		if (d2 < best_d2)
			best_d2 = d2, best = sb->fill_point[q];
	}
	*out_d2 = best_d2;
	return best;
}

// The sub-triangles of triangle t for the hole search and the shares: n x n similar ones, about
// SAMPLES_PER_SPACING per lattice spacing along the longest edge; sample q (0 .. n^2 - 1) has the
// centroid with barycentric weights (1 - a - b, a, b).
static int sample_count_along(const surface_build *sb, uint32_t t)
{
	double n = ceil(SAMPLES_PER_SPACING * sb->frames[t].length / sb->spacing);
	return n < 1.0 ? 1 : n > SAMPLES_MAX ? SAMPLES_MAX : (int)n;
}

// Per sample: barycentric weights a, b of nodes 1, 2 (1 - a - b on node 0), the rest position, and
// the squared distance to the nearest pseudo-particle.
#define SAMPLE_STRIDE 6

// The samples of triangle t in a fixed order: rows i of up sub-triangles (i, j), (i+1, j), (i, j+1)
// in units of 1/n, each followed by the down one beside it; their centroids.
static size_t make_samples(const surface_build *sb, uint32_t t, double *sample)
{
	const int n = sample_count_along(sb, t);
	const uint32_t *tri = sb->triangles + 3 * (size_t)t;
	const double *p[3] = { node_at(sb, tri[0]), node_at(sb, tri[1]), node_at(sb, tri[2]) };
	size_t q = 0;
	for (int i = 0; i < n; ++i)
		for (int j = 0; i + j < n; ++j)
			for (int down = 0; down < 2; ++down) {
				if (down && i + j > n - 2)
					continue;
				double *smp = sample + SAMPLE_STRIDE * q++;
				double a = down ? (i + 2.0 / 3.0) / n : (i + 1.0 / 3.0) / n;
				double b = down ? (j + 2.0 / 3.0) / n : (j + 1.0 / 3.0) / n;
				smp[0] = a, smp[1] = b;
				for (int ax = 0; ax < 3; ++ax)
					smp[2 + ax] = (1.0 - a - b) * p[0][ax] + a * p[1][ax] + b * p[2][ax];
			}
	return q;
}

static double triangle_area(const surface_build *sb, uint32_t t)
{
	const uint32_t *tri = sb->triangles + 3 * (size_t)t;
	const double *p[3] = { node_at(sb, tri[0]), node_at(sb, tri[1]), node_at(sb, tri[2]) };
	double e1[3], e2[3];
	for (int ax = 0; ax < 3; ++ax)
		e1[ax] = p[1][ax] - p[0][ax], e2[ax] = p[2][ax] - p[0][ax];
	double cr[3] = { e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0] };
	return 0.5 * sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
}

// Room in sb->area for every pseudo-particle of the surface so far (new ones at zero area).
static int reserve_area(coupling_state *c, surface_build *sb)
{
	size_t n = c->count - sb->first;
	if (n <= sb->area_capacity)
		return 1;
	size_t cap = hsph__grown_capacity(sb->area_capacity, n, 1024, SIZE_MAX);
	double *grown = hsph__mem_realloc(sb->area, cap * sizeof *grown);
	if (grown == NULL)
		return 0;
	memset(grown + sb->area_capacity, 0, (cap - sb->area_capacity) * sizeof *grown);
	sb->area = grown;
	sb->area_capacity = cap;
	return 1;
}

// Fill the holes of triangle t (after its lattice) by farthest-point insertion over its samples,
// then give each sample's area to the point nearest to it: a Voronoi share of the rest area, so the
// shares partition it exactly. Only the triangle's own points compete (its vertices, edge points,
// lattice and fillers): all exist once the triangle is done.
static int fill_holes(coupling_state *c, surface_build *sb, uint32_t t, uint32_t mesh)
{
	tri_frame *f = &sb->frames[t];
	f->fill_first = sb->fill_count;
	f->fill_count = 0;
	double *const smp = sb->sample;
	const size_t samples = make_samples(sb, t, smp);
	for (size_t q = 0; q < samples; ++q)
		sb->sample_nearest[q] = nearest_point(sb, t, smp + SAMPLE_STRIDE * q + 2, &smp[SAMPLE_STRIDE * q + 5]);
	const double gap2 = FILL_GAP * FILL_GAP * sb->spacing * sb->spacing;
	for (;;) {
		size_t far = 0;
		for (size_t q = 1; q < samples; ++q)
			if (smp[SAMPLE_STRIDE * q + 5] > smp[SAMPLE_STRIDE * far + 5])
				far = q;
		if (!(smp[SAMPLE_STRIDE * far + 5] > gap2) || f->fill_count == MAX_FILL_POINTS)
			break;
		if (sb->fill_count == sb->fill_capacity) {
			size_t cap = hsph__grown_capacity(sb->fill_capacity, sb->fill_count + 1, 256, SIZE_MAX);
			uint32_t *fp = cap <= SIZE_MAX / (3 * sizeof(double)) ? hsph__mem_realloc(sb->fill_point, cap * sizeof *fp) : NULL;
			if (fp == NULL)
				return 0;
			sb->fill_point = fp;
			double *fx = hsph__mem_realloc(sb->fill_x, 3 * cap * sizeof *fx);
			if (fx == NULL)
				return 0;
			sb->fill_x = fx;
			sb->fill_capacity = cap;
		}
		const double *a = smp + SAMPLE_STRIDE * far, bw[3] = { 1.0 - a[0] - a[1], a[0], a[1] };
		double x[3];
		memcpy(x, a + 2, sizeof x);
		const uint32_t b = (uint32_t)c->count;
		sb->fill_point[sb->fill_count] = b;
		memcpy(sb->fill_x + 3 * sb->fill_count, x, sizeof x);
		sb->fill_count++;
		f->fill_count++;
		if (!add_point(c, mesh, sb->triangles + 3 * (size_t)t, bw))
			return 0;
		// The filler is the last candidate nearest_point looks at: nearer only when strictly nearer.
		for (size_t q = 0; q < samples; ++q) {
			double d2 = dist2(x, smp + SAMPLE_STRIDE * q + 2);
			if (d2 < smp[SAMPLE_STRIDE * q + 5])
				smp[SAMPLE_STRIDE * q + 5] = d2, sb->sample_nearest[q] = b;
		}
	}
	if (!reserve_area(c, sb))
		return 0;
	const double piece = triangle_area(sb, t) / (double)samples;
	for (size_t q = 0; q < samples; ++q)
		sb->area[sb->sample_nearest[q] - sb->first] += piece;
	return 1;
}

// Vertices, edges and lattices of surface m as pseudo-particles; their shares are set afterwards.
static int place_surface_points(coupling_state *c, surface_build *sb, uint32_t mesh)
{
	const uint32_t *tris = sb->triangles;
	const size_t corners = 3 * (size_t)sb->triangle_count;
	uint32_t nodes = 0;
	for (size_t q = 0; q < corners; ++q)
		nodes = tris[q] + 1 > nodes ? tris[q] + 1 : nodes;
	sb->vertex_point = hsph__mem_alloc((nodes ? nodes : 1) * sizeof *sb->vertex_point);
	edge_key *keys = hsph__mem_alloc((corners ? corners : 1) * sizeof *keys);
	sb->triangle_edges = hsph__mem_alloc((corners ? corners : 1) * sizeof *sb->triangle_edges);
	sb->frames = hsph__mem_alloc((sb->triangle_count ? sb->triangle_count : 1) * sizeof *sb->frames);
	if (!sb->vertex_point || !keys || !sb->triangle_edges || !sb->frames) {
		hsph__mem_free(keys);
		return 0;
	}
	// Vertices, in node order.
	for (uint32_t n = 0; n < nodes; ++n)
		sb->vertex_point[n] = UINT32_MAX;
	for (size_t q = 0; q < corners; ++q)
		sb->vertex_point[tris[q]] = 0;
	for (uint32_t n = 0; n < nodes; ++n) {
		if (sb->vertex_point[n] == UINT32_MAX)
			continue;
		const uint32_t on[3] = { n, n, n };
		const double bw[3] = { 1.0, 0.0, 0.0 };
		sb->vertex_point[n] = (uint32_t)c->count;
		if (!add_point(c, mesh, on, bw)) {
			hsph__mem_free(keys);
			return 0;
		}
	}
	// Unique edges, in (lo, hi) order.
	for (uint32_t t = 0; t < sb->triangle_count; ++t)
		for (uint32_t k = 0; k < 3; ++k) {
			uint32_t a = tris[3 * (size_t)t + k], b = tris[3 * (size_t)t + (k + 1) % 3];
			edge_key e = { a < b ? a : b, a < b ? b : a, t, k };
			keys[3 * (size_t)t + k] = e;
		}
	qsort(keys, corners, sizeof *keys, edge_key_cmp);
	size_t unique = 0;
	for (size_t q = 0; q < corners; ++q)
		unique += q == 0 || keys[q].lo != keys[q - 1].lo || keys[q].hi != keys[q - 1].hi;
	sb->edges = hsph__mem_alloc((unique ? unique : 1) * sizeof *sb->edges);
	if (sb->edges == NULL) {
		hsph__mem_free(keys);
		return 0;
	}
	sb->edge_count = 0;
	for (size_t q = 0; q < corners; ++q) {
		if (q == 0 || keys[q].lo != keys[q - 1].lo || keys[q].hi != keys[q - 1].hi) {
			surface_edge *e = &sb->edges[sb->edge_count++];
			e->lo = keys[q].lo, e->hi = keys[q].hi;
			double segments = ceil(sqrt(dist2(node_at(sb, e->lo), node_at(sb, e->hi))) / sb->spacing);
			e->segments = segments < 1.0 ? 1u : segments > 1e6 ? 1000000u : (uint32_t)segments;
			e->first = (uint32_t)c->count;
			for (uint32_t k = 1; k < e->segments; ++k) {
				double t = (double)k / e->segments, x[3];
				const uint32_t on[3] = { e->lo, e->hi, e->lo };
				const double bw[3] = { 1.0 - t, t, 0.0 };
				edge_point(sb, e, k, x);
				if (!add_point(c, mesh, on, bw)) {
					hsph__mem_free(keys);
					return 0;
				}
			}
		}
		sb->triangle_edges[3 * (size_t)keys[q].tri + keys[q].corner] = sb->edge_count - 1;
	}
	hsph__mem_free(keys);
	// The lattices, triangle by triangle.
	size_t slots = 0;
	for (uint32_t t = 0; t < sb->triangle_count; ++t) {
		make_frame(sb, t, &sb->frames[t]);
		sb->frames[t].slot_first = slots;
		slots += (size_t)sb->frames[t].rows * sb->frames[t].cols;
	}
	size_t samples = 1; // the most samples of one triangle
	for (uint32_t t = 0; t < sb->triangle_count; ++t) {
		size_t n = (size_t)sample_count_along(sb, t);
		samples = n * n > samples ? n * n : samples;
	}
	sb->slots = hsph__mem_alloc((slots ? slots : 1) * sizeof *sb->slots);
	sb->sample = hsph__mem_alloc(SAMPLE_STRIDE * samples * sizeof *sb->sample);
	sb->sample_nearest = hsph__mem_alloc(samples * sizeof *sb->sample_nearest);
	if (sb->slots == NULL || sb->sample == NULL || sb->sample_nearest == NULL)
		return 0;
	sb->slot_count = slots;
	for (uint32_t t = 0; t < sb->triangle_count; ++t) {
		const tri_frame *f = &sb->frames[t];
		const uint32_t *tri = tris + 3 * (size_t)t;
		for (uint32_t row = 0; row < f->rows; ++row)
			for (uint32_t col = 0; col < f->cols; ++col) {
				uint32_t *slot = &sb->slots[f->slot_first + (size_t)row * f->cols + col];
				double u = lattice_u(sb->spacing, row + 1, col), v = (double)(row + 1) * f->row_height;
				*slot = UINT32_MAX;
				if (!lattice_kept(sb, t, f, u, v))
					continue;
				// Barycentric weights: v / height on the apex, the rest split along the base.
				double bw[3], w_apex = v / f->height, along = (u - f->apex_u * w_apex) / f->length;
				bw[f->corner[2]] = w_apex;
				bw[f->corner[1]] = along;
				bw[f->corner[0]] = 1.0 - w_apex - along;
				*slot = (uint32_t)c->count;
				if (!add_point(c, mesh, tri, bw))
					return 0;
			}
		if (!fill_holes(c, sb, t, mesh))
			return 0;
	}
	return 1;
}

// The pseudo-particles of surface k and their shares (fluid particles each stands for).
// The two triangles on each side of the edge samples of the surface just built (edge_face, 2 per
// pseudo-particle; UINT32_MAX for the others and for an edge with one triangle): place_range gives
// an edge sample the mean of their normals. A sample on a rim (vessel_flow's inlet, where the inner
// surface meets the end face at 90 degrees) then leans 45 degrees, one on a flat quad's diagonal not
// at all; interpolated from the nodes' normals, a diagonal's samples next to the rim leaned ~25
// degrees and let particles slide out along them.
static void edge_faces(coupling_state *c, const surface_build *sb)
{
	for (size_t b = sb->first; b < c->count; ++b)
		c->edge_face[2 * b] = c->edge_face[2 * b + 1] = UINT32_MAX;
	for (uint32_t t = 0; t < sb->triangle_count; ++t)
		for (int q = 0; q < 3; ++q) {
			const surface_edge *e = &sb->edges[sb->triangle_edges[3 * (size_t)t + (size_t)q]];
			for (uint32_t k = 1; k < e->segments; ++k) {
				uint32_t *slot = c->edge_face + 2 * (size_t)(e->first + k - 1);
				slot[slot[0] == UINT32_MAX ? 0 : 1] = t;
			}
		}
}

static int build_surface(coupling_state *c, const surface_ref *m, uint32_t k, double spacing, double per_area)
{
	surface_build sb;
	memset(&sb, 0, sizeof sb);
	sb.x0 = m->x0;
	sb.triangles = m->triangles;
	sb.triangle_count = m->triangle_count;
	sb.spacing = spacing * LATTICE_SPACING;
	sb.first = (uint32_t)c->count;
	int ok = place_surface_points(c, &sb, k) && reserve_area(c, &sb);
	if (ok)
		for (size_t b = sb.first; b < c->count; ++b)
			c->share[b] = (float)(sb.area[b - sb.first] * per_area);
	if (ok)
		edge_faces(c, &sb);
	free_build(&sb);
	return ok;
}

// The surfaces in index order: the world's meshes, then the host's surfaces.
int hsph__coupling_collect_surfaces(hsph_world *w, coupling_state *c)
{
	uint32_t n = c->mesh_count + c->host_count;
	// Refreshed every step (the meshes' arrays may have moved), reallocated only when the count grows:
	// no allocation in a steady step (tests/soak: the one allocation per step was this).
	if (c->refs == NULL || n > c->ref_capacity) {
		surface_ref *grown = hsph__mem_realloc(c->refs, (n ? n : 1) * sizeof *grown);
		if (grown == NULL)
			return 0;
		c->refs = grown;
		c->ref_capacity = n;
	}
	surface_ref *refs = c->refs;
	c->ref_count = n;
	for (uint32_t k = 0; k < c->mesh_count; ++k) {
		fem_mesh *m = w->meshes[k];
		surface_ref r = { m->x0, m->x, m->v, m->f_ext, m->triangles, m->triangle_count, m->name, &c->meshes[k],
			              (uint32_t)m->node_count };
		refs[k] = r;
	}
	for (uint32_t k = 0; k < c->host_count; ++k) {
		host_surface *hs = &c->hosts[k];
		surface_ref r = { hs->x0, hs->x, hs->v, hs->force, hs->triangles, hs->triangle_count, hs->name, &hs->cfg,
			              hs->vertex_count };
		refs[c->mesh_count + k] = r;
	}
	for (uint32_t k = 0; k < n; ++k)
		if (refs[k].cfg->coupled_triangles != NULL) {
			refs[k].triangles = refs[k].cfg->coupled_triangles;
			refs[k].triangle_count = refs[k].cfg->coupled_triangle_count;
		}
	return 1;
}

// Periodic worlds (walls.h): a surface triangle with its three rest nodes in the plane of a seam's
// face is where a mesh was cut to fit the periodic cell (a tube periodic along its axis: its annular
// end faces). The fluid crosses that plane, so it is no wall: mc->coupled_triangles gets the others,
// and the images of the pseudo-particles near the seam (add_seam_images) join the two cut ends.
// Within SEAM_PLANE_TOLERANCE dx of the face (a mesh generated in double for a domain in float).
#define SEAM_PLANE_TOLERANCE 1e-3
static int seam_triangles(const hsph_world *w, mesh_coupling *mc, const surface_ref *m)
{
	hsph__mem_free(mc->coupled_triangles);
	mc->coupled_triangles = NULL;
	mc->coupled_triangle_count = 0;
	const wall_box *wb = &w->sph.walls;
	if (wb->periodic == 0)
		return 1;
	const double tolerance = SEAM_PLANE_TOLERANCE * w->sph.dx;
	uint32_t kept = 0;
	uint32_t *list = NULL;
	for (int pass = 0; pass < 2; ++pass) {
		kept = 0;
		for (uint32_t t = 0; t < m->triangle_count; ++t) {
			const uint32_t *tri = m->triangles + 3 * (size_t)t;
			int on_seam = 0;
			for (int a = 0; a < 3 && !on_seam; ++a) {
				if (!(wb->periodic >> a & 1u))
					continue;
				for (int side = 0; side < 2 && !on_seam; ++side) {
					const double face = side ? wb->max[a] : wb->min[a];
					int in_plane = 1;
					for (int q = 0; q < 3; ++q)
						in_plane &= fabs(m->x0[3 * (size_t)tri[q] + (size_t)a] - face) <= tolerance;
					on_seam = in_plane;
				}
			}
			if (!on_seam && list != NULL)
				memcpy(list + 3 * (size_t)kept, tri, 3 * sizeof *tri);
			kept += (uint32_t)!on_seam;
		}
		if (pass == 1 || kept == m->triangle_count)
			break;
		list = hsph__mem_alloc((kept ? 3 * (size_t)kept : 1) * sizeof *list);
		if (list == NULL)
			return 0;
	}
	mc->coupled_triangles = list;
	mc->coupled_triangle_count = list ? kept : 0;
	return 1;
}

// Periodic worlds: a copy of each pseudo-particle of surface k within SEAM_IMAGE_BAND h of a periodic
// face (at the surface's present positions), shifted by the domain's length beyond the opposite face
// (c->image says how; near an edge of two seams also the diagonal copy). The copy keeps the
// original's nodes, weights, share and edge triangles: the fluid near the far face sees it as it
// sees the wall on its own side (density, forces, contact, the dfsph boundary), and the reaction
// reaches the original's nodes. A surface that moves farther than the band beyond a face between two
// builds leaves the fluid near the other face without that part of the wall (docs/coupling.md).
static int add_seam_images(const hsph_world *w, coupling_state *c, const surface_ref *m, size_t first)
{
	const wall_box *wb = &w->sph.walls;
	const float band = SEAM_IMAGE_BAND * w->sph.h;
	const size_t end = c->count;
	for (size_t b = first; b < end && wb->periodic != 0; ++b) {
		double x[3] = { 0.0, 0.0, 0.0 };
		for (int k = 0; k < 3; ++k)
			for (int a = 0; a < 3; ++a)
				x[a] += c->bary[3 * b + (size_t)k] * m->x[3 * (size_t)c->nodes[3 * b + (size_t)k] + (size_t)a];
		unsigned axes = 0, negative = 0; // near the face at max: the image goes below min (-L)
		for (int a = 0; a < 3; ++a) {
			if (!(wb->periodic >> a & 1u))
				continue;
			if (x[a] - wb->min[a] < band)
				axes |= 1u << a;
			else if (wb->max[a] - x[a] < band)
				axes |= 1u << a, negative |= 1u << a;
		}
		for (unsigned code = 1; code < 8; ++code) {
			if (code & ~axes)
				continue;
			if (!reserve_pseudo(c, c->count + 1))
				return 0;
			const size_t q = c->count++;
			c->mesh[q] = c->mesh[b];
			memcpy(c->nodes + 3 * q, c->nodes + 3 * b, 3 * sizeof *c->nodes);
			memcpy(c->bary + 3 * q, c->bary + 3 * b, 3 * sizeof *c->bary);
			memcpy(c->edge_face + 2 * q, c->edge_face + 2 * b, 2 * sizeof *c->edge_face);
			c->share[q] = c->share[b];
			c->active[q] = 1;
			c->image[q] = (uint8_t)(code | (negative & code) << 3);
		}
	}
	return 1;
}

// The side of a tissue mesh's surface triangles: the surface of a mesh of tetrahedra is closed, and
// the volume it encloses, sum over its triangles of x0 . (x1 x x2) / 6 at rest, is positive when
// their normals point out of the tissue. The fluid is outside the tissue (the contact constraint,
// coupling_contact.c). A host's surface may be open and have no inside: the contact treats it as
// two-sided (mesh_coupling.two_sided).
static float tissue_side_sign(const surface_ref *m)
{
	double volume = 0.0;
	for (uint32_t t = 0; t < m->triangle_count; ++t) {
		const double *a = m->x0 + 3 * (size_t)m->triangles[3 * (size_t)t], *b = m->x0 + 3 * (size_t)m->triangles[3 * (size_t)t + 1],
		             *q = m->x0 + 3 * (size_t)m->triangles[3 * (size_t)t + 2];
		volume += a[0] * (b[1] * q[2] - b[2] * q[1]) + a[1] * (b[2] * q[0] - b[0] * q[2]) + a[2] * (b[0] * q[1] - b[1] * q[0]);
	}
	return volume >= 0.0 ? 1.0f : -1.0f;
}

hsph_result hsph__coupling_rebuild(hsph_world *w, coupling_state *c)
{
	c->count = 0;
	for (uint32_t k = 0; k < c->mesh_count; ++k) // every triangle first: the tissue's side needs them all
		hsph__mem_free(c->meshes[k].coupled_triangles), c->meshes[k].coupled_triangles = NULL;
	for (uint32_t k = 0; k < c->host_count; ++k)
		hsph__mem_free(c->hosts[k].cfg.coupled_triangles), c->hosts[k].cfg.coupled_triangles = NULL;
	if (!hsph__coupling_collect_surfaces(w, c))
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
	memcpy(c->seam_length, w->sph.walls.length, sizeof c->seam_length);
	for (uint32_t k = 0; k < c->ref_count; ++k) {
		surface_ref *m = &c->refs[k];
		mesh_coupling *mc = m->cfg;
		mc->normal_sign = k < c->mesh_count ? tissue_side_sign(m) : 1.0f;
		if (!seam_triangles(w, mc, m))
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
		if (mc->coupled_triangles != NULL) {
			m->triangles = mc->coupled_triangles;
			m->triangle_count = mc->coupled_triangle_count;
		}
		mc->first = (uint32_t)c->count;
		float spacing = mc->def.pseudo_spacing * w->sph.dx;
		float per_area = (float)hsph__coupling_wall_density_per_area(&w->sph, mc->def.pseudo_spacing);
		if (!mc->def.wall_density)
			per_area = 1.0f / (w->sph.dx * w->sph.dx); // one fluid particle per dx^2 for the other forces
		// The friction per pseudo-particle: its area times the no-slip calibration (with the
		// viscosity_correction, the default); the paper's model takes the share of the other forces,
		// whose wall slips by ~1 dx (plane Poiseuille between tissue slabs: 29 % fast at 16 layers,
		// 16 % at 32; calibrated 5.2 % and 1.6 % slow: docs/validation.md, 1).
		mc->friction_scale = w->def.viscosity_correction
		                         ? (float)(hsph__coupling_wall_friction_per_area(&w->sph, mc->def.pseudo_spacing) / per_area)
		                         : 1.0f;
		if (!build_surface(c, m, k, spacing, per_area) || !add_seam_images(w, c, m, mc->first))
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the pseudo-particles of mesh %s",
			                       m->name);
		mc->count = (uint32_t)(c->count - mc->first);
		mc->two_sided = k >= c->mesh_count;
		hsph__coupling_apply_wounds(c, k);
	}
	for (size_t b = 0; b < c->count; ++b) {
		const hsph_coupling_def *d = &c->refs[c->mesh[b]].cfg->def;
		c->density_share[b] = d->wall_density ? c->share[b] : 0.0f;
		float *par = c->rec_par + 4 * b; // (pair_forces4)
		par[0] = c->share[b] * d->repulsion;
		par[1] = d->adhesion;
		par[2] = c->share[b] * d->friction * c->refs[c->mesh[b]].cfg->friction_scale;
		par[3] = d->wall_density ? 2.0f * c->share[b] : 0.0f;
	}
	c->dirty = 0;
	c->placed = 0;
	c->positions_valid = 0;
	c->cache_valid = 0;
	return HSPH_OK;
}

// (x1 - x0) x (x2 - x0) of triangle tri at positions x: twice its area along its normal.
static void triangle_area_vector(const double *x, const uint32_t tri[3], double a[3])
{
	const double *p0 = x + 3 * (size_t)tri[0], *p1 = x + 3 * (size_t)tri[1], *p2 = x + 3 * (size_t)tri[2];
	const double e1[3] = { p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2] };
	const double e2[3] = { p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2] };
	a[0] = e1[1] * e2[2] - e1[2] * e2[1];
	a[1] = e1[2] * e2[0] - e1[0] * e2[2];
	a[2] = e1[0] * e2[1] - e1[1] * e2[0];
}

// Place the pseudo-particles of [begin, end) on their meshes and collect their fluid neighbours.
// The chunk also records the largest displacement^2 of its pseudo-particles since their last
// placement (for the pair cache), unless that placement was a build's (c->positions_valid == 0).
static void place_range(void *context, size_t begin, size_t end, int chunk)
{
	coupling_state *c = context;
	float moved2 = 0.0f;
	for (size_t b = begin; b < end; ++b) {
		const surface_ref *m = &c->refs[c->mesh[b]];
		double x[3] = { 0, 0, 0 }, v[3] = { 0, 0, 0 };
		for (int k = 0; k < 3; ++k) {
			size_t node = c->nodes[3 * b + (size_t)k];
			double wk = c->bary[3 * b + (size_t)k];
			for (int a = 0; a < 3; ++a) {
				x[a] += wk * m->x[3 * node + (size_t)a];
				v[a] += wk * m->v[3 * node + (size_t)a];
			}
		}
		const unsigned image = c->image[b];
		for (int a = 0; a < 3; ++a) // a periodic image (add_seam_images)
			if (image >> a & 1u)
				x[a] += (image >> (3 + a) & 1u) ? -(double)c->seam_length[a] : (double)c->seam_length[a];
		float d2 = 0.0f;
		for (int a = 0; a < 3; ++a) {
			float d = (float)x[a] - c->rec_pos[4 * b + (size_t)a];
			d2 += d * d;
		}
		moved2 = c->positions_valid && d2 > moved2 ? d2 : moved2;
		for (int a = 0; a < 3; ++a) {
			c->rec_pos[4 * b + (size_t)a] = (float)x[a];
			c->rec_vel[4 * b + (size_t)a] = (float)v[a];
		}
		c->rec_pos[4 * b + 3] = c->density_share[b];
		c->rec_vel[4 * b + 3] = 0.0f;
		// The unit normal here, out of the tissue: its triangle's; on an edge the mean of the two
		// triangles' unit normals (edge_faces); on a corner the node's (node_normals).
		double nrm[3] = { 0.0, 0.0, 0.0 };
		const uint32_t *nb = c->nodes + 3 * b, *faces = c->edge_face + 2 * b;
		if (nb[0] == nb[1] && nb[1] == nb[2]) {
			const double *nn = c->node_normal + 3 * ((size_t)c->node_offset_of[c->mesh[b]] + nb[0]);
			nrm[0] = nn[0], nrm[1] = nn[1], nrm[2] = nn[2];
		} else if (nb[0] == nb[2]) {
			for (int q = 0; q < 2; ++q)
				if (faces[q] != UINT32_MAX) {
					double a[3];
					triangle_area_vector(m->x, m->triangles + 3 * (size_t)faces[q], a);
					const double la = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
					for (int d = 0; d < 3; ++d)
						nrm[d] += la > 0.0 ? a[d] / la : 0.0;
				}
		} else {
			triangle_area_vector(m->x, nb, nrm);
		}
		const double len = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
		for (int a = 0; a < 3; ++a)
			c->normal[3 * b + (size_t)a] = len > 0.0 ? (float)(m->cfg->normal_sign * nrm[a] / len) : 0.0f;
	}
	c->place_max[(size_t)chunk * PLACE_STRIDE] = moved2;
}

// Each surface's node normals now: the sum of the area vectors (x1 - x0) x (x2 - x0) of the triangles
// around the node, in triangle order (the same for any thread count), not normalized (place_range
// normalizes what it interpolates).
static int node_normals(coupling_state *c)
{
	size_t total = 0;
	for (uint32_t k = 0; k < c->ref_count; ++k) {
		c->node_offset_of[k] = (uint32_t)total;
		total += c->refs[k].node_count;
	}
	if (3 * total > c->node_normal_capacity) {
		double *grown = hsph__mem_realloc(c->node_normal, 3 * total * sizeof *grown);
		if (grown == NULL)
			return 0;
		c->node_normal = grown;
		c->node_normal_capacity = 3 * total;
	}
	memset(c->node_normal, 0, 3 * total * sizeof *c->node_normal);
	for (uint32_t k = 0; k < c->ref_count; ++k) {
		const surface_ref *m = &c->refs[k];
		double *nn = c->node_normal + 3 * (size_t)c->node_offset_of[k];
		for (uint32_t t = 0; t < m->triangle_count; ++t) {
			const uint32_t *tri = m->triangles + 3 * (size_t)t;
			double a[3];
			triangle_area_vector(m->x, tri, a);
			for (int q = 0; q < 3; ++q)
				for (int d = 0; d < 3; ++d)
					nn[3 * (size_t)tri[q] + (size_t)d] += a[d];
		}
	}
	return 1;
}

hsph_result hsph__coupling_place(hsph_world *w, coupling_state *c)
{
	if (c->ref_count > c->node_offset_capacity) {
		uint32_t *grown = hsph__mem_realloc(c->node_offset_of, c->ref_count * sizeof *grown);
		if (grown == NULL)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
		c->node_offset_of = grown;
		c->node_offset_capacity = c->ref_count;
	}
	if (!node_normals(c))
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling's surface normals");
	int place_chunks = hsph__parallel_chunk_count(c->count, w->workers);
	if (place_chunks > c->place_chunks) {
		float *pm = hsph__mem_realloc(c->place_max, (size_t)place_chunks * PLACE_STRIDE * sizeof *pm);
		if (pm == NULL)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling");
		c->place_max = pm;
		c->place_chunks = place_chunks;
	}
	hsph__parallel_for(&w->exec, c->count, place_range, c);
	float moved2 = 0.0f;
	for (int k = 0; k < place_chunks; ++k)
		moved2 = c->place_max[(size_t)k * PLACE_STRIDE] > moved2 ? c->place_max[(size_t)k * PLACE_STRIDE] : moved2;
	if (!isfinite(moved2))
		c->cache_valid = 0; // (the recovery deals with a mesh gone bad)
	else
		c->pseudo_travel += sqrt((double)moved2);
	c->positions_valid = 1;
	return HSPH_OK;
}
