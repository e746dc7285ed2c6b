// Tissue meshes of a world: their life cycle, the public functions of mesh.h, and the step driver.
//
// A step of one mesh (Mueller, Dorsey, McMillan, Jagnow, Cutler 2002, section 4; docs/fem.md):
//   1. rotations R at the current positions x (per element or per vertex, fem_rotation.c);
//   2. warped elastic forces f_el = -(K' x + f0') (fem_element.c) and the system matrix
//      A = M (1 + dt alpha) + (dt beta + dt^2) K' (fem_solver.c);
//   3. implicit Euler, linearised at x: A v+ = M v + dt (f_el + f_ext + M g), by conjugate gradients
//      warm-started from v, with the velocities of fixed nodes prescribed;
//   4. x+ = x + dt v+, checked (finite, no inverted tetrahedron) before anything is committed.
// Every mesh is solved before any is committed, so a failed step leaves every mesh as it was.
// A rigid mesh (hsph_mesh_def.rigid) skips 1-4: all its nodes are fixed, so the step is its targets
// (rigid_commit).
// The FEM is serial: a 560-tet vessel takes well under a millisecond, and a serial loop is bitwise
// the same for any thread count.
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tissue/fem.h"
#include "base/alloc.h"
#include "base/clock.h"
#include "base/hooks.h"
#include "tissue/fem_math.h"
#include "world/params.h"

// Tets are < 2^28 so that 16 blocks per tet fit the uint32 indices of the pattern (fem_solver.c).
#define FEM_MAX_TETS (1u << 26)
#define FEM_MAX_NODES (1u << 26)
#define FEM_MAX_NAME 64


// ---------------------------------------------------------------------------------------------
// Definitions

// Copies and checks the material and solver settings of def (already widened to the full struct).
static hsph_result params_from_def(hsph_world *w, const char *who, const hsph_mesh_def *d, fem_params *p)
{
	const struct {
		hsph_param param;
		double value;
	} checks[] = {
		{ HSPH_PARAM_MESH_YOUNG, d->young },
		{ HSPH_PARAM_MESH_POISSON, d->poisson },
		{ HSPH_PARAM_MESH_DENSITY, d->density },
		{ HSPH_PARAM_MESH_DAMPING_MASS, d->damping_mass },
		{ HSPH_PARAM_MESH_DAMPING_STIFFNESS, d->damping_stiffness },
		{ HSPH_PARAM_MESH_CG_TOLERANCE, d->cg_tolerance },
		{ HSPH_PARAM_MESH_CG_MAX_ITERATIONS, d->cg_max_iterations },
		{ HSPH_PARAM_MESH_PLASTIC_YIELD, d->plastic_yield },
		{ HSPH_PARAM_MESH_PLASTIC_CREEP, d->plastic_creep },
		{ HSPH_PARAM_MESH_PLASTIC_MAX, d->plastic_max },
		{ HSPH_PARAM_MESH_STEP_INTERVAL, d->step_interval },
	};
	for (size_t k = 0; k < sizeof checks / sizeof checks[0]; ++k)
		if (hsph__param_check_world(w, who, checks[k].param, checks[k].value) != HSPH_OK)
			return HSPH_ERROR_INVALID_ARGUMENT;
	if (d->rotation != HSPH_FEM_ROTATION_ELEMENT && d->rotation != HSPH_FEM_ROTATION_VERTEX &&
	    d->rotation != HSPH_FEM_ROTATION_NONE)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: rotation = %d is not a hsph_fem_rotation", who,
		                       (int)d->rotation);
	p->young = d->young;
	p->poisson = d->poisson;
	p->density = d->density;
	p->alpha = d->damping_mass;
	p->beta = d->damping_stiffness;
	p->rotation = d->rotation;
	p->cg_tolerance = d->cg_tolerance;
	p->cg_max_iterations = d->cg_max_iterations;
	p->plastic_yield = d->plastic_yield;
	p->plastic_creep = d->plastic_creep;
	p->plastic_max = d->plastic_max;
	p->step_interval = d->step_interval;
	return HSPH_OK;
}

// The host's def over the defaults, reading only the bytes its struct_size says it has.
static hsph_result widen_def(hsph_world *w, const char *who, const hsph_mesh_def *def, hsph_mesh_def *out)
{
	if (!DEF_VALID(def, offsetof(hsph_mesh_def, young)))
		return hsph__world_def_misuse(w, who, "mesh", "hsph_mesh_def_init");
	hsph_mesh_def_init(out, sizeof *out);
	memcpy(out, def, def->struct_size < sizeof *out ? def->struct_size : sizeof *out);
	out->struct_size = sizeof *out;
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------
// Life cycle

static void mesh_free(fem_mesh *m)
{
	if (m == NULL)
		return;
	hsph__fem_free_pattern(m);
	hsph__fem_factor_free(&m->factor);
	void *arrays[] = { m->name, m->tets, m->x0, m->grad, m->vol0, m->mass, m->vertex_sinv, m->x, m->v,
	                   m->f_ext, m->target, m->fixed, m->eps_pl, m->eps_new, m->rot, m->rhs, m->res, m->dir,
	                   m->aux, m->zvec, m->pre, m->x_new, m->v_new, m->xf, m->vf, m->x0f, m->triangles,
	                   m->force, m->impulse };
	for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; ++i)
		hsph__mem_free(arrays[i]);
	hsph__mem_free(m);
}

void hsph__fem_destroy_all(hsph_world *w)
{
	for (uint32_t i = 0; i < w->mesh_count; ++i)
		mesh_free(w->meshes[i]);
	hsph__mem_free(w->meshes);
	w->meshes = NULL;
	w->mesh_count = w->mesh_capacity = 0;
}

// Node arrays of the mesh; 0 or -1 (out of memory).
static int mesh_alloc(fem_mesh *m)
{
	size_t n = m->node_count, t = m->tet_count, r = n > t ? n : t;
	m->x0 = hsph__mem_alloc(3 * n * sizeof *m->x0);
	m->grad = hsph__mem_alloc(12 * t * sizeof *m->grad);
	m->vol0 = hsph__mem_alloc(t * sizeof *m->vol0);
	m->mass = hsph__mem_alloc(n * sizeof *m->mass);
	m->vertex_sinv = hsph__mem_alloc(9 * n * sizeof *m->vertex_sinv);
	m->x = hsph__mem_alloc(3 * n * sizeof *m->x);
	m->v = hsph__mem_calloc(3 * n, sizeof *m->v);
	m->f_ext = hsph__mem_calloc(3 * n, sizeof *m->f_ext);
	m->impulse = hsph__mem_calloc(3 * n, sizeof *m->impulse);
	m->target = hsph__mem_alloc(3 * n * sizeof *m->target);
	m->fixed = hsph__mem_calloc(n, sizeof *m->fixed);
	m->eps_pl = hsph__mem_calloc(6 * t, sizeof *m->eps_pl);
	m->eps_new = hsph__mem_calloc(6 * t, sizeof *m->eps_new);
	m->rot = hsph__mem_alloc(9 * r * sizeof *m->rot); // per tet or per node, whichever the mode needs
	m->force = hsph__mem_alloc(3 * n * sizeof *m->force);
	double **work[] = { &m->rhs, &m->res, &m->dir, &m->aux, &m->zvec, &m->x_new, &m->v_new };
	int failed = 0;
	for (size_t i = 0; i < sizeof work / sizeof work[0]; ++i) {
		*work[i] = hsph__mem_calloc(3 * n, sizeof **work[i]);
		failed |= *work[i] == NULL;
	}
	m->pre = hsph__mem_calloc(9 * n, sizeof *m->pre);
	failed |= m->pre == NULL;
	m->xf = hsph__mem_alloc(3 * n * sizeof *m->xf);
	m->vf = hsph__mem_calloc(3 * n, sizeof *m->vf);
	m->x0f = hsph__mem_alloc(3 * n * sizeof *m->x0f);
	failed |= !m->x0 || !m->grad || !m->vol0 || !m->mass || !m->vertex_sinv || !m->x || !m->v || !m->f_ext ||
	          !m->impulse || !m->target || !m->fixed || !m->eps_pl || !m->eps_new || !m->rot || !m->force ||
	          !m->xf || !m->vf || !m->x0f;
	return failed ? -1 : 0;
}

static void update_view(fem_mesh *m)
{
	for (size_t k = 0; k < 3 * (size_t)m->node_count; ++k) {
		m->xf[k] = (float)m->x[k];
		m->vf[k] = (float)m->v[k];
	}
}

static int valid_name(const char *s)
{
	size_t n = strlen(s);
	if (n == 0 || n > FEM_MAX_NAME)
		return 0;
	for (; *s; ++s)
		if (!((*s >= 'a' && *s <= 'z') || (*s >= 'A' && *s <= 'Z') || (*s >= '0' && *s <= '9') || *s == '_' ||
		      *s == '-'))
			return 0;
	return 1;
}

// Six times the signed volume of tet t of float nodes, and its longest edge.
static double tet_volume6(const float *nodes, const uint32_t *t, double *longest)
{
	double p[4][3];
	for (int a = 0; a < 4; ++a)
		for (int k = 0; k < 3; ++k)
			p[a][k] = nodes[3 * (size_t)t[a] + k];
	double L2 = 0.0;
	for (int a = 0; a < 4; ++a)
		for (int b = a + 1; b < 4; ++b) {
			double d = 0.0;
			for (int k = 0; k < 3; ++k)
				d += (p[b][k] - p[a][k]) * (p[b][k] - p[a][k]);
			L2 = d > L2 ? d : L2;
		}
	*longest = sqrt(L2);
	double e1[3], e2[3], e3[3], c[3];
	for (int k = 0; k < 3; ++k) {
		e1[k] = p[1][k] - p[0][k];
		e2[k] = p[2][k] - p[0][k];
		e3[k] = p[3][k] - p[0][k];
	}
	v3_cross(e2, e3, c);
	return v3_dot(e1, c);
}

// Checks the geometry of def; HSPH_OK or an error naming the node or the element.
static hsph_result check_geometry(hsph_world *w, const char *name, const hsph_mesh_def *d)
{
	if (d->node_count < 4 || d->tet_count < 1)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "mesh %s: %zu nodes and %zu tetrahedra; at least 4 and 1 are needed", name, d->node_count,
		                       d->tet_count);
	if (d->node_count > FEM_MAX_NODES || d->tet_count > FEM_MAX_TETS)
		return hsph__world_fail(w, HSPH_ERROR_LIMIT, "mesh %s: %zu nodes and %zu tetrahedra; at most %u of each", name,
		                       d->node_count, d->tet_count, FEM_MAX_TETS);
	if (d->nodes == NULL || d->tets == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "mesh %s: %s is NULL", name,
		                       d->nodes == NULL ? "nodes" : "tets");
	for (size_t i = 0; i < d->node_count; ++i) {
		const float *p = d->nodes + 3 * i;
		if (!(isfinite(p[0]) && isfinite(p[1]) && isfinite(p[2]) && fabsf(p[0]) < 1e6f && fabsf(p[1]) < 1e6f &&
		      fabsf(p[2]) < 1e6f))
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
			                       "mesh %s: node %zu at (%g, %g, %g) m is not finite or beyond 1e6 m", name, i,
			                       (double)p[0], (double)p[1], (double)p[2]);
	}
	for (size_t t = 0; t < d->tet_count; ++t) {
		const uint32_t *q = d->tets + 4 * t;
		for (int a = 0; a < 4; ++a) {
			if (q[a] >= d->node_count)
				return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
				                       "mesh %s: tetrahedron %zu: node %u is out of range (%zu nodes)", name, t, q[a],
				                       d->node_count);
			for (int b = 0; b < a; ++b)
				if (q[a] == q[b])
					return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "mesh %s: tetrahedron %zu uses node %u twice",
					                       name, t, q[a]);
		}
		// Flatter than float coordinates resolve (the same test as the TetGen reader): degenerate.
		double longest, v6 = tet_volume6(d->nodes, q, &longest), tiny = 1e-7 * longest * longest * longest;
		if (v6 < -tiny)
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
			                       "mesh %s: tetrahedron %zu (nodes %u %u %u %u) is inverted: volume %.3g m^3 (the "
			                       "nodes must be ordered for a positive volume)",
			                       name, t, q[0], q[1], q[2], q[3], v6 / 6.0);
		if (!(v6 > tiny))
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
			                       "mesh %s: tetrahedron %zu (nodes %u %u %u %u) is degenerate: volume %.3g m^3 with a "
			                       "longest edge of %.3g m",
			                       name, t, q[0], q[1], q[2], q[3], v6 / 6.0, longest);
	}
	// A node of no tetrahedron has no mass and no stiffness: the system would be singular there.
	uint8_t *used = hsph__mem_calloc(d->node_count, 1);
	if (used == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory checking mesh %s", name);
	for (size_t k = 0; k < 4 * d->tet_count; ++k)
		used[d->tets[k]] = 1;
	size_t unused = 0;
	while (unused < d->node_count && used[unused])
		++unused;
	hsph__mem_free(used);
	if (unused < d->node_count)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "mesh %s: node %zu belongs to no tetrahedron (remove unused nodes)", name, unused);
	return HSPH_OK;
}

// Periodic axes (walls.h): the coupling continues a mesh across a seam (the images of its
// pseudo-particles, coupling_sampling.c), but the FEM does not join its elements there, so a tissue
// mesh cut at a seam would have two free ends. Only a rigid mesh (nothing to solve) may reach a
// periodic face; a tissue mesh must lie strictly inside along every periodic axis.
static hsph_result check_seams(hsph_world *w, const char *who, const hsph_mesh_def *d)
{
	const unsigned periodic = w->def.periodic_axes;
	if (periodic == 0 || d->rigid)
		return HSPH_OK;
	for (size_t n = 0; n < d->node_count; ++n)
		for (int a = 0; a < 3; ++a) {
			const float x = d->nodes[3 * n + (size_t)a];
			if ((periodic >> a & 1u) && !(x > w->def.domain_min[a] && x < w->def.domain_max[a]))
				return hsph__world_fail(w, HSPH_ERROR_UNSUPPORTED,
				                       "%s: node %zu at %c = %g m reaches the seam of the periodic %c axis ([%g, %g] m); "
				                       "the FEM does not join a mesh across a seam: make it rigid (rigid = true) or keep "
				                       "it inside",
				                       who, n, "xyz"[a], x, "xyz"[a], w->def.domain_min[a], w->def.domain_max[a]);
		}
	return HSPH_OK;
}

hsph_result hsph_world_add_mesh(hsph_world *w, const hsph_mesh_def *def, hsph_mesh_id *out_id)
{
	GUARD_MUTABLE(w);
	if (out_id)
		memset(out_id, 0, sizeof *out_id);
	hsph_mesh_def d;
	hsph_result r = widen_def(w, "hsph_world_add_mesh", def, &d);
	if (r != HSPH_OK)
		return r;
	const char *name = d.name ? d.name : "mesh";
	if (!valid_name(name))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "hsph_world_add_mesh: name \"%.80s\" must be 1 to %d letters, digits, '_' or '-' (it "
		                       "names output files)",
		                       name, FEM_MAX_NAME);
	for (uint32_t i = 0; i < w->mesh_count; ++i)
		if (strcmp(w->meshes[i]->name, name) == 0)
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_add_mesh: a mesh named %s exists", name);
	char who[FEM_MAX_NAME + 8] = "mesh ";
	strcat(who, name); // valid_name: at most FEM_MAX_NAME characters
	fem_params params;
	if ((r = params_from_def(w, who, &d, &params)) != HSPH_OK || (r = check_geometry(w, name, &d)) != HSPH_OK)
		return r;
	if (d.rigid != 0 && d.rigid != 1)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: rigid = %d must be 0 (tissue) or 1 (rigid)", who,
		                       (int)d.rigid);
	if ((r = check_seams(w, who, &d)) != HSPH_OK)
		return r;

	// Mesh ids are 32-bit; a million meshes is far beyond any scene.
	fem_mesh **grown = w->mesh_count < (1u << 20)
	                       ? hsph__array_grow(w->meshes, &w->mesh_capacity, w->mesh_count + 1, sizeof *grown, 4)
	                       : NULL;
	if (grown == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for mesh %s", name);
	w->meshes = grown;
	fem_mesh *m = hsph__mem_calloc(1, sizeof *m);
	if (m == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for mesh %s", name);
	m->node_count = (uint32_t)d.node_count;
	m->tet_count = (uint32_t)d.tet_count;
	m->params = params;
	m->name = hsph__mem_alloc(strlen(name) + 1);
	m->tets = hsph__mem_alloc(4 * d.tet_count * sizeof *m->tets);
	if (m->name == NULL || m->tets == NULL || mesh_alloc(m) != 0) {
		mesh_free(m);
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for mesh %s (%zu nodes, %zu tetrahedra)",
		                       name, d.node_count, d.tet_count);
	}
	strcpy(m->name, name);
	memcpy(m->tets, d.tets, 4 * d.tet_count * sizeof *m->tets);
	size_t boundary_count = 0, bad_tet = 0;
	int b = hsph__mesh_boundary(m->tets, m->tet_count, &m->triangles, &boundary_count, &bad_tet);
	if (b != 0) {
		mesh_free(m);
		if (b == -1)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the boundary of mesh %s", name);
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "mesh %s: tetrahedron %zu overlaps another (a face shared by more than two "
		                       "tetrahedra, or two on the same side of a face): the tetrahedra do not form a solid",
		                       name, bad_tet);
	}
	m->triangle_count = (uint32_t)boundary_count;
	for (size_t k = 0; k < 3 * d.node_count; ++k) {
		m->x0[k] = m->x[k] = m->target[k] = d.nodes[k];
		m->x0f[k] = d.nodes[k];
	}
	// A rigid mesh holds every node at its target (its rest position until a host moves it).
	m->rigid = d.rigid;
	if (m->rigid)
		memset(m->fixed, 1, d.node_count);
	hsph__fem_rest_shape(m);
	hsph__fem_derive_params(m);
	if (hsph__fem_build_pattern(m) != 0) {
		mesh_free(m);
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the stiffness pattern of mesh %s", name);
	}
	hsph__fem_vertex_setup(m);
	for (size_t k = 0; k < 9 * (size_t)(m->node_count > m->tet_count ? m->node_count : m->tet_count); k += 9)
		m3_identity(m->rot + k);
	update_view(m);
	m->stats.volume = m->stats.rest_volume = m->rest_volume;

	w->meshes[w->mesh_count++] = m;
	if (out_id)
		*out_id = WORLD_ID(hsph_mesh_id, w, w->mesh_count - 1);
	return HSPH_OK;
}

size_t hsph_world_mesh_count(const hsph_world *w)
{
	GUARD_WORLD_OR(w, 0);
	return w->mesh_count;
}

hsph_mesh_id hsph_world_mesh_at(const hsph_world *w, size_t index)
{
	GUARD_WORLD_OR(w, ((hsph_mesh_id){ 0, 0 }));
	return WORLD_ID_AT(hsph_mesh_id, w, index, w->mesh_count);
}

// The mesh of an id, or NULL after recording why.
static fem_mesh *find_mesh(hsph_world *w, hsph_mesh_id id, const char *who)
{
	long k = WORLD_FIND_ID(w, id, w->mesh_count, who, "mesh");
	return k < 0 ? NULL : w->meshes[k];
}

static const fem_mesh *find_mesh_const(const hsph_world *w, hsph_mesh_id id)
{
	long k = WORLD_ID_SLOT(w, id, w->mesh_count);
	return k < 0 ? NULL : w->meshes[k];
}

hsph_result hsph_mesh_fix_nodes_in_box(hsph_world *w, hsph_mesh_id id, const float min[3], const float max[3],
                                       int fixed, size_t *out_count)
{
	GUARD_OUTSIDE_STEP(w);
	if (out_count)
		*out_count = 0;
	fem_mesh *m = find_mesh(w, id, __func__);
	if (m == NULL)
		return HSPH_ERROR_NOT_FOUND;
	if (min == NULL || max == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: NULL corner", __func__);
	for (int a = 0; a < 3; ++a)
		if (!(isfinite(min[a]) && isfinite(max[a]) && max[a] >= min[a]))
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
			                       "%s: box [%g %g %g]-[%g %g %g] m is not finite or has max below min", __func__,
			                       (double)min[0], (double)min[1], (double)min[2], (double)max[0], (double)max[1],
			                       (double)max[2]);
	if (m->rigid && !fixed)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "%s: mesh %s is rigid (hsph_mesh_def.rigid): its nodes are always fixed", __func__,
		                       m->name);
	size_t changed = 0;
	uint8_t flag = fixed ? 1 : 0;
	for (uint32_t i = 0; i < m->node_count; ++i) {
		const double *p = m->x + 3 * (size_t)i;
		int inside = 1;
		for (int a = 0; a < 3; ++a)
			inside &= p[a] >= min[a] && p[a] <= max[a];
		if (!inside || m->fixed[i] == flag)
			continue;
		m->fixed[i] = flag;
		// A node that becomes fixed stays where it is until the host moves it.
		memcpy(m->target + 3 * (size_t)i, p, 3 * sizeof *p);
		++changed;
	}
	if (out_count)
		*out_count = changed;
	return HSPH_OK;
}

// Checks a list of node indices and its per-node vectors (finite, at most `limit` in size).
static hsph_result check_node_list(hsph_world *w, const fem_mesh *m, const char *who, size_t count, const uint32_t *nodes,
                                   const float *values, double limit, const char *unit, int must_be_fixed)
{
	if (count > 0 && (nodes == NULL || values == NULL))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: %s is NULL", who, nodes == NULL ? "nodes" : "values");
	for (size_t k = 0; k < count; ++k) {
		const float *q = values + 3 * k;
		if (nodes[k] >= m->node_count)
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: mesh %s: node %u is out of range (%u nodes)", who,
			                       m->name, nodes[k], m->node_count);
		if (must_be_fixed && !m->fixed[nodes[k]])
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
			                       "%s: mesh %s: node %u is not fixed (fix it with hsph_mesh_fix_nodes_in_box first)",
			                       who, m->name, nodes[k]);
		if (!(fabsf(q[0]) < limit && fabsf(q[1]) < limit && fabsf(q[2]) < limit)) // also NaN
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
			                       "%s: mesh %s: node %u: (%g, %g, %g) %s is not finite or beyond %g", who, m->name,
			                       nodes[k], (double)q[0], (double)q[1], (double)q[2], unit, limit);
	}
	return HSPH_OK;
}

hsph_result hsph_mesh_move_fixed_nodes(hsph_world *w, hsph_mesh_id id, size_t count, const uint32_t *nodes,
                                       const float *positions)
{
	GUARD_OUTSIDE_STEP(w);
	fem_mesh *m = find_mesh(w, id, __func__);
	if (m == NULL)
		return HSPH_ERROR_NOT_FOUND;
	hsph_result r = check_node_list(w, m, __func__, count, nodes, positions, 1e6, "m", 1);
	if (r != HSPH_OK)
		return r;
	for (size_t k = 0; k < count; ++k)
		for (int a = 0; a < 3; ++a)
			m->target[3 * (size_t)nodes[k] + a] = positions[3 * k + a];
	return HSPH_OK;
}

hsph_result hsph_mesh_add_node_forces(hsph_world *w, hsph_mesh_id id, size_t count, const uint32_t *nodes,
                                      const float *forces)
{
	GUARD_OUTSIDE_STEP(w);
	fem_mesh *m = find_mesh(w, id, __func__);
	if (m == NULL)
		return HSPH_ERROR_NOT_FOUND;
	hsph_result r = check_node_list(w, m, __func__, count, nodes, forces, 1e12, "N", 0);
	if (r != HSPH_OK)
		return r;
	for (size_t k = 0; k < count; ++k)
		for (int a = 0; a < 3; ++a)
			m->f_ext[3 * (size_t)nodes[k] + a] += forces[3 * k + a];
	return HSPH_OK;
}

hsph_result hsph_mesh_set_parameters(hsph_world *w, hsph_mesh_id id, const hsph_mesh_def *def)
{
	GUARD_OUTSIDE_STEP(w);
	fem_mesh *m = find_mesh(w, id, __func__);
	if (m == NULL)
		return HSPH_ERROR_NOT_FOUND;
	hsph_mesh_def d;
	char who[FEM_MAX_NAME + 8] = "mesh ";
	strcat(who, m->name);
	fem_params p;
	hsph_result r = widen_def(w, __func__, def, &d);
	if (r == HSPH_OK)
		r = params_from_def(w, who, &d, &p);
	if (r != HSPH_OK)
		return r;
	if (p.rotation != m->params.rotation) { // the rotations of the last step are of the other kind
		for (size_t k = 0; k < 9 * (size_t)(m->node_count > m->tet_count ? m->node_count : m->tet_count); k += 9)
			m3_identity(m->rot + k);
		m->rot_current = 0;
	}
	m->params = p;
	hsph__fem_derive_params(m); // Lame constants and masses follow E, nu and the density
	return HSPH_OK;
}

hsph_result hsph_mesh_get_view(const hsph_world *w, hsph_mesh_id id, hsph_mesh_view *view, size_t view_size)
{
	GUARD_WORLD(w);
	if (view == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	const fem_mesh *m = find_mesh_const(w, id);
	if (m == NULL)
		return HSPH_ERROR_NOT_FOUND;
	hsph_mesh_view v;
	v.node_count = m->node_count;
	v.positions = m->xf;
	v.velocities = m->vf;
	v.rest_positions = m->x0f;
	v.fixed = m->fixed;
	v.tet_count = m->tet_count;
	v.tets = m->tets;
	v.triangle_count = m->triangle_count;
	v.triangles = m->triangles;
	v.name = m->name;
	memcpy(view, &v, view_size < sizeof v ? view_size : sizeof v);
	return HSPH_OK;
}

hsph_result hsph_mesh_get_stats(const hsph_world *w, hsph_mesh_id id, hsph_mesh_stats *stats, size_t stats_size)
{
	GUARD_WORLD(w);
	if (stats == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	const fem_mesh *m = find_mesh_const(w, id);
	if (m == NULL)
		return HSPH_ERROR_NOT_FOUND;
	memcpy(stats, &m->stats, stats_size < sizeof m->stats ? stats_size : sizeof m->stats);
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------
// The step

void hsph__fem_rotations(fem_mesh *m, const double *x)
{
	if (m->params.rotation == HSPH_FEM_ROTATION_ELEMENT)
		hsph__fem_element_rotations(m, x, m->rot);
	else if (m->params.rotation == HSPH_FEM_ROTATION_VERTEX)
		hsph__fem_vertex_rotations(m, x, m->rot);
}

// Solves one mesh into x_new, v_new (nothing committed). HSPH_OK or an error naming mesh and node/element.
// HSPH_INSTABILITY_RECOVER after a failed mesh step: the mesh keeps its pose (fixed nodes included)
// at rest, a pose that was valid at the start of the step, and the world goes on.
static hsph_result hold_mesh(hsph_world *w, fem_mesh *m)
{
	const size_t n = m->node_count;
	memcpy(m->x_new, m->x, 3 * n * sizeof *m->x_new);
	memset(m->v_new, 0, 3 * n * sizeof *m->v_new);
	m->stats.inverted_tets = 0;
	w->stats.recovered_meshes++;
	char msg[WORLD_ERROR_SIZE + 64];
	snprintf(msg, sizeof msg, "recovered: mesh %s held at its pose, at rest, after: %s", m->name, w->last_error);
	hsph__log(HSPH_LOG_WARNING, msg);
	return HSPH_OK;
}

static hsph_result solve_mesh(hsph_world *w, fem_mesh *m, int mesh_index, double dt)
{
	const int recover = w->def.on_instability == HSPH_INSTABILITY_RECOVER;
	const fem_params *p = &m->params;
	const size_t n = m->node_count;
	const double g[3] = { w->def.gravity[0], w->def.gravity[1], w->def.gravity[2] };
	const int plastic = p->plastic_yield > 0.0 && p->plastic_creep > 0.0 && p->plastic_max > 0.0;
	hsph_mesh_stats *st = &m->stats;

	double t0 = hsph__clock_ms();
	// Element rotations at x were computed with the energy at the end of the last step (commit_mesh);
	// x has not moved since (hosts move fixed nodes through their targets).
	if (!(p->rotation == HSPH_FEM_ROTATION_ELEMENT && m->rot_current))
		hsph__fem_rotations(m, m->x);
	double t1 = hsph__clock_ms();
	hsph__fem_elastic_forces(m, m->x, m->rot, p->rotation, plastic ? m->eps_pl : NULL, m->force);
	// The CG's preconditioner factors the system at rest, refactored only when the fixed set, the
	// material or dt (beyond a drift) changed; it counts into assembly_ms. Out of memory it stays with
	// block Jacobi, which solves the same system.
	if (m->precond == FEM_PRECOND_FACTORED && hsph__fem_factor_due(m, dt)) {
		const int was_short = m->factor.state == FEM_FACTOR_NO_MEMORY;
		hsph__fem_assemble(m, NULL, HSPH_FEM_ROTATION_NONE, dt);
		if (hsph__fem_factor(m, dt) != 0 && !was_short) { // said once, not at every step it is retried
			char msg[FEM_MAX_NAME + 96];
			snprintf(msg, sizeof msg, "mesh %s: out of memory for the CG's factor: block Jacobi instead", m->name);
			hsph__log(HSPH_LOG_WARNING, msg);
		}
	}
	hsph__fem_assemble(m, m->rot, p->rotation, dt);
	// b = M v + dt (f_el + f_ext + M g); the force scale is the reference of the CG tolerance where
	// b itself vanishes (a mesh at rest under balanced loads).
	double force2 = 0.0;
	for (size_t i = 0; i < n; ++i) {
		double *b = m->rhs + 3 * i, *v = m->v_new + 3 * i;
		const double *f = m->force + 3 * i, *fe = m->f_ext + 3 * i, *vi = m->v + 3 * i, *xi = m->x + 3 * i;
		for (int a = 0; a < 3; ++a) {
			double load = fe[a] + m->mass[i] * g[a];
			b[a] = m->mass[i] * vi[a] + dt * (f[a] + load);
			if (!m->fixed[i])
				force2 += dt * dt * (f[a] * f[a] + load * load);
			// Fixed nodes: the velocity that takes them to their target; free: warm start.
			v[a] = m->fixed[i] ? (m->target[3 * i + a] - xi[a]) / dt : vi[a];
		}
	}
	double t2 = hsph__clock_ms();
	double residual = 0.0;
	uint32_t iterations = hsph__fem_solve(m, m->rot, p->rotation, m->v_new, force2, &residual);
	double t3 = hsph__clock_ms();

	uint32_t inverted = 0, first_inverted = 0, runaway = 0;
	size_t first_runaway = 0, last_runaway = 0;
	for (size_t k = 0; k < 3 * n; ++k) {
		size_t i = k / 3;
		m->x_new[k] = m->fixed[i] ? m->target[k] : m->x[k] + dt * m->v_new[k];
		if (!(isfinite(m->v_new[k]) && isfinite(m->x_new[k]) && fabs(m->x_new[k]) < 1e7) &&
		    (runaway == 0 || last_runaway != i)) { // each node once
			if (runaway++ == 0)
				first_runaway = i;
			last_runaway = i;
		}
	}
	if (runaway > 0) {
		hsph_result r = hsph__world_fail(w, HSPH_ERROR_UNSTABLE,
		                                "mesh %s: node %zu: the step of %g s at t = %g s gave a non-finite or runaway "
		                                "position or velocity (CG: %u iterations, residual %.3g); reduce dt or stiffen "
		                                "the solver tolerance",
		                                m->name, first_runaway, dt, w->time, iterations, residual);
		const double *v = m->v_new + 3 * first_runaway;
		hsph__failure_record_mesh(w, r, HSPH_FAILURE_MESH_NODE, mesh_index, UINT32_MAX, (uint32_t)first_runaway,
		                         m->x + 3 * first_runaway, sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]),
		                         runaway, recover);
		return recover ? hold_mesh(w, m) : r;
	}
	double volume = 0.0;
	for (uint32_t t = 0; t < m->tet_count; ++t) {
		double vt = hsph__fem_tet_volume(m, m->x_new, t);
		volume += vt;
		if (!(vt > 0.0) && inverted++ == 0)
			first_inverted = t;
	}
	st->inverted_tets = inverted;
	if (inverted > 0) {
		const uint32_t *q = m->tets + 4 * (size_t)first_inverted;
		hsph_result r = hsph__world_fail(w, HSPH_ERROR_UNSTABLE,
		                                "mesh %s: the step of %g s at t = %g s inverts %u tetrahedra, first tetrahedron "
		                                "%u (nodes %u %u %u %u, rest volume %.3g m^3); reduce dt, soften the loads or "
		                                "stiffen the material",
		                                m->name, dt, w->time, inverted, first_inverted, q[0], q[1], q[2], q[3],
		                                m->vol0[first_inverted]);
		double centroid[3] = { 0.0, 0.0, 0.0 };
		for (int c = 0; c < 4; ++c)
			for (int a = 0; a < 3; ++a)
				centroid[a] += 0.25 * m->x_new[3 * (size_t)q[c] + a];
		hsph__failure_record_mesh(w, r, HSPH_FAILURE_INVERTED_ELEMENT, mesh_index, first_inverted, UINT32_MAX,
		                         centroid, hsph__fem_tet_volume(m, m->x_new, first_inverted), inverted, recover);
		return recover ? hold_mesh(w, m) : r;
	}
	if (plastic)
		hsph__fem_update_plasticity(m, m->x_new, NULL, HSPH_FEM_ROTATION_ELEMENT, dt, m->eps_pl, m->eps_new);
	st->cg_iterations = iterations;
	st->cg_residual = (float)residual;
	st->volume = volume;
	st->rest_volume = m->rest_volume;
	st->rotation_ms = t1 - t0; // commit_mesh adds the rotations it computes for the next step
	st->assembly_ms = t2 - t1;
	st->solve_ms = t3 - t2;
	return HSPH_OK;
}

static void commit_mesh(fem_mesh *m)
{
	const size_t n = m->node_count;
	memcpy(m->x, m->x_new, 3 * n * sizeof *m->x);
	memcpy(m->v, m->v_new, 3 * n * sizeof *m->v);
	memset(m->f_ext, 0, 3 * n * sizeof *m->f_ext);
	m->step_count++;
	if (m->params.plastic_yield > 0.0 && m->params.plastic_creep > 0.0 && m->params.plastic_max > 0.0)
		memcpy(m->eps_pl, m->eps_new, 6 * (size_t)m->tet_count * sizeof *m->eps_pl);
	double kinetic = 0.0;
	for (size_t i = 0; i < n; ++i) {
		const double *v = m->v + 3 * i;
		kinetic += 0.5 * m->mass[i] * v3_dot(v, v);
	}
	m->stats.kinetic_energy = kinetic;
	// The energy needs each element's rotation at the new positions, which element mode needs at the
	// start of the next step as well: compute them once, here.
	double t0 = hsph__clock_ms();
	const int element = m->params.rotation == HSPH_FEM_ROTATION_ELEMENT;
	if (element)
		hsph__fem_element_rotations(m, m->x, m->rot);
	m->rot_current = element;
	m->stats.rotation_ms += hsph__clock_ms() - t0;
	m->stats.elastic_energy = hsph__fem_elastic_energy(m, m->x, element ? m->rot : NULL, m->params.rotation);
	update_view(m);
}

// The step of a rigid mesh: no FEM. Every node is fixed, so the implicit solve would only prescribe
// v = (target - x) / dt and x+ = target; this is that, without the solve. An unmoved mesh keeps its
// step count, so the coupling keeps its pseudo-particles where they are (placement_version); a moved
// one (a host's hsph_mesh_move_fixed_nodes) counts a step, and so does the step that brings it to
// rest again, so that the pseudo-particles take its new velocity. The forces on it (f_ext: the
// coupling's, the host's) were summed into the coupling's statistics already; a rigid body takes them
// up, so they are dropped.
static void rigid_commit(fem_mesh *m, double dt)
{
	const size_t n3 = 3 * (size_t)m->node_count;
	int moved = 0;
	for (size_t k = 0; k < n3 && !moved; ++k)
		moved = m->target[k] != m->x[k];
	memset(m->f_ext, 0, n3 * sizeof *m->f_ext);
	memset(m->impulse, 0, n3 * sizeof *m->impulse);
	m->pending_dt = 0.0;
	hsph_mesh_stats *st = &m->stats;
	st->cg_iterations = 0;
	st->cg_residual = 0.0f;
	st->inverted_tets = 0;
	st->elastic_energy = 0.0; // no strain: the mesh has no elasticity
	st->rotation_ms = st->assembly_ms = st->solve_ms = 0.0;
	if (!moved && !m->rigid_moving)
		return;
	double kinetic = 0.0;
	for (size_t i = 0; i < m->node_count; ++i)
		for (int a = 0; a < 3; ++a) {
			size_t k = 3 * i + (size_t)a;
			m->v[k] = (m->target[k] - m->x[k]) / dt;
			m->x[k] = m->target[k];
			kinetic += 0.5 * m->mass[i] * m->v[k] * m->v[k];
		}
	double volume = 0.0;
	for (uint32_t t = 0; t < m->tet_count; ++t)
		volume += hsph__fem_tet_volume(m, m->x, t);
	st->volume = volume;
	st->kinetic_energy = kinetic;
	m->rigid_moving = moved;
	m->rot_current = 0;
	m->step_count++;
	update_view(m);
}

// Whether mesh m takes a step at the end of this world step of dt, and of how long (*mesh_dt). With a
// step interval the forces of the world steps since its last step are kept as impulses, f_ext dt,
// and the step applies their sum over its own duration: the momentum the coupling gave the fluid
// (-f dt every world step) reaches the mesh in full, only later.
static int mesh_step_due(fem_mesh *m, double dt, double *mesh_dt)
{
	const size_t n = 3 * (size_t)m->node_count;
	*mesh_dt = dt;
	if (m->pending_dt == 0.0 && !(m->params.step_interval > dt))
		return 1; // the plain case: f_ext is this step's force as it is
	for (size_t k = 0; k < n; ++k) {
		m->impulse[k] += dt * m->f_ext[k];
		m->f_ext[k] = 0.0;
	}
	m->pending_dt += dt;
	// A relative margin above float rounding (the interval comes as a float), so that steps summing
	// to the interval make it due.
	if (m->pending_dt < m->params.step_interval * (1.0 - 1e-6))
		return 0;
	*mesh_dt = m->pending_dt;
	for (size_t k = 0; k < n; ++k) {
		m->f_ext[k] = m->impulse[k] / m->pending_dt;
		m->impulse[k] = 0.0;
	}
	m->pending_dt = 0.0;
	return 1;
}

hsph_result hsph__fem_step(hsph_world *w, double dt)
{
	if (!(dt > 0.0))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "FEM step of %g s: dt must be positive", dt);
	// All meshes are solved before any is committed, so a failure leaves every mesh where it was.
	for (uint32_t i = 0; i < w->mesh_count; ++i) {
		fem_mesh *m = w->meshes[i];
		if (m->rigid)
			continue; // rigid_commit, below: it cannot fail
		double mesh_dt;
		m->step_due = mesh_step_due(m, dt, &mesh_dt);
		if (!m->step_due)
			continue;
		hsph_result r = solve_mesh(w, m, (int)i, mesh_dt);
		if (r != HSPH_OK)
			return r;
	}
	for (uint32_t i = 0; i < w->mesh_count; ++i)
		if (w->meshes[i]->rigid)
			rigid_commit(w->meshes[i], dt);
		else if (w->meshes[i]->step_due)
			commit_mesh(w->meshes[i]);
	return HSPH_OK;
}
