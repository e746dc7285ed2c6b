// Rigid tools (include/hemosph/host.h: hsph_tool_def_init, hsph_world_add_tool, hsph_tool_set_pose,
// hsph_tool_get_feedback): their distance fields, the wall tables that make a tool act as the fluid it
// displaces, and the forces between tools and fluid. The step's host hooks (world/host.c) call the
// functions of tools.h at their fixed points.
#include "boundary/tools.h"

#include <math.h>
#include <string.h>

#include "base/alloc.h"
#include "base/parallel.h"
#include "fluid/kernels.h"

// Feedback of a tool, published with a sequence lock so another thread can read it at any time
// without blocking the step: the writer makes `seq` odd, stores the words, makes it even again; a
// reader retries while seq is odd or changed. The payload is kept as 64-bit words stored and loaded
// atomically (relaxed), so there is no data race even on a torn read.
enum { FEEDBACK_WORDS = 8 };

// Entries of the tools' wall tables over [0, h].
#define TOOL_TABLE 64

typedef struct rigid_tool {
	hsph_tool_def def;
	// The tool's wall as seen by a fluid particle at distance d from its surface (tool_tables): its
	// share of the number density (1/m^3) and of the pressure gradient (1/m^4), at d = j h / TOOL_TABLE.
	float wall_density[TOOL_TABLE + 1];
	float wall_gradient[TOOL_TABLE + 1];
	// Its share of the viscosity Laplacian sum (1/m^5), the displaced fluid's velocity extrapolated
	// (tool_tables: Morris et al. 1997) so that the fluid sticks to the tool's surface.
	float wall_viscous[TOOL_TABLE + 1];
	float velocity[3], angular_velocity[3];
	double force[3], torque[3]; // accumulated by the step
	uint64_t seq;
	uint64_t words[FEEDBACK_WORDS];
} rigid_tool;

static void tool_tables(const hsph_world *w, rigid_tool *t);

// A contact found by one chunk: particle, tool, force on the particle (N), contact point (m).
typedef struct tool_contact {
	uint32_t i, tool;
	float f[3], at[3];
} tool_contact;

typedef struct contact_buffer {
	tool_contact *items;
	size_t count, capacity;
	int failed;
	char pad[PARALLEL_CACHE_LINE]; // a chunk's count changes per contact (parallel.h)
} contact_buffer;

// The tools of a world (w->tools), NULL until the first is added.
typedef struct tool_set {
	rigid_tool *tools;
	uint32_t tool_count;
	size_t tool_capacity;
	contact_buffer *contacts; // one per chunk of the last force pass
	int contact_chunks;
} tool_set;

static tool_set *set_of(hsph_world *w)
{
	if (w->tools == NULL)
		w->tools = hsph__mem_calloc(1, sizeof(tool_set));
	return w->tools;
}

void hsph__tools_destroy(hsph_world *w)
{
	tool_set *ts = w->tools;
	if (ts == NULL)
		return;
	hsph__mem_free(ts->tools);
	for (int c = 0; c < ts->contact_chunks; ++c)
		hsph__mem_free(ts->contacts[c].items);
	hsph__mem_free(ts->contacts);
	hsph__mem_free(ts);
	w->tools = NULL;
}

static int finite_n(const float *v, int n)
{
	for (int k = 0; k < n; ++k)
		if (!isfinite(v[k]))
			return 0;
	return 1;
}

static void normalize_quaternion(float q[4])
{
	float l = sqrtf(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
	if (l > 0.0f)
		for (int k = 0; k < 4; ++k)
			q[k] /= l;
	else
		q[0] = q[1] = q[2] = 0.0f, q[3] = 1.0f;
}

hsph_result hsph_world_add_tool(hsph_world *w, const hsph_tool_def *def, hsph_tool_id *out_tool)
{
	GUARD_MUTABLE(w);
	GUARD_DEF(w, def, offsetof(hsph_tool_def, shape), "tool", "hsph_tool_def_init");
	hsph_result refused = hsph__world_refuse_dfsph(w, __func__, "rigid tools");
	if (refused != HSPH_OK)
		return refused;
	hsph_tool_def d;
	hsph_tool_def_init(&d, sizeof d);
	memcpy(&d, def, def->struct_size < sizeof d ? def->struct_size : sizeof d);
	if (d.shape < HSPH_TOOL_SPHERE || d.shape > HSPH_TOOL_BOX)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "tool: shape = %d is not a hsph_tool_shape", (int)d.shape);
	if (!finite_n(d.position, 3) || !finite_n(d.orientation, 4))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "tool: position or orientation is not finite");
	hsph_result r;
	if ((r = hsph__param_check_world(w, "tool", HSPH_PARAM_TOOL_RADIUS, d.radius)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, "tool", HSPH_PARAM_TOOL_HALF_LENGTH, d.half_length)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, "tool", HSPH_PARAM_TOOL_STIFFNESS, d.stiffness)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, "tool", HSPH_PARAM_COUPLING_FRICTION, d.friction)) != HSPH_OK)
		return r;
	for (int a = 0; a < 3; ++a)
		if ((r = hsph__param_check_world(w, "tool", HSPH_PARAM_TOOL_HALF_EXTENTS, d.half_extents[a])) != HSPH_OK)
			return r;
	normalize_quaternion(d.orientation);
	tool_set *ts = set_of(w);
	if (ts == NULL)
		return WORLD_OUT_OF_MEMORY(w);
	rigid_tool *grown = hsph__array_grow(ts->tools, &ts->tool_capacity, (size_t)ts->tool_count + 1, sizeof *grown, 4);
	if (grown == NULL)
		return WORLD_OUT_OF_MEMORY(w);
	ts->tools = grown;
	rigid_tool *t = &ts->tools[ts->tool_count];
	memset(t, 0, sizeof *t);
	t->def = d;
	tool_tables(w, t);
	if (out_tool)
		*out_tool = WORLD_ID(hsph_tool_id, w, ts->tool_count);
	ts->tool_count++;
	return HSPH_OK;
}

hsph_result hsph_tool_set_pose(hsph_world *w, hsph_tool_id tool, const float position[3], const float orientation[4],
                               const float velocity[3], const float angular_velocity[3])
{
	GUARD_OUTSIDE_STEP(w);
	tool_set *ts = w->tools;
	long k = WORLD_FIND_ID(w, tool, ts ? ts->tool_count : 0u, __func__, "tool");
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	if (position == NULL || !finite_n(position, 3) || (orientation && !finite_n(orientation, 4)) ||
	    (velocity && !finite_n(velocity, 3)) || (angular_velocity && !finite_n(angular_velocity, 3)))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "tool %u: position missing or a value not finite",
		                        tool.index);
	rigid_tool *t = &ts->tools[k];
	memcpy(t->def.position, position, sizeof t->def.position);
	if (orientation) {
		memcpy(t->def.orientation, orientation, sizeof t->def.orientation);
		normalize_quaternion(t->def.orientation);
	}
	for (int a = 0; a < 3; ++a) {
		t->velocity[a] = velocity ? velocity[a] : 0.0f;
		t->angular_velocity[a] = angular_velocity ? angular_velocity[a] : 0.0f;
	}
	return HSPH_OK;
}

hsph_result hsph_tool_get_feedback(const hsph_world *w, hsph_tool_id tool, hsph_tool_feedback *feedback,
                                   size_t feedback_size)
{
	GUARD_WORLD(w);
	if (feedback == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	const tool_set *ts = w->tools;
	long slot = WORLD_ID_SLOT(w, tool, ts ? ts->tool_count : 0u);
	if (slot < 0)
		return HSPH_ERROR_NOT_FOUND;
	const rigid_tool *t = &ts->tools[slot];
	uint64_t words[FEEDBACK_WORDS];
	for (;;) {
		uint64_t s0 = __atomic_load_n(&t->seq, __ATOMIC_ACQUIRE);
		if (s0 & 1u)
			continue; // a write is under way
		for (int k = 0; k < FEEDBACK_WORDS; ++k)
			words[k] = __atomic_load_n(&t->words[k], __ATOMIC_RELAXED);
		__atomic_thread_fence(__ATOMIC_ACQUIRE);
		if (__atomic_load_n(&t->seq, __ATOMIC_RELAXED) == s0)
			break;
	}
	hsph_tool_feedback f;
	memcpy(f.force, words, 3 * sizeof(double));
	memcpy(f.torque, words + 3, 3 * sizeof(double));
	memcpy(&f.time, words + 6, sizeof(double));
	f.step = words[7];
	memcpy(feedback, &f, feedback_size < sizeof f ? feedback_size : sizeof f);
	return HSPH_OK;
}

static void publish_feedback(rigid_tool *t, double time, uint64_t step)
{
	uint64_t words[FEEDBACK_WORDS];
	memcpy(words, t->force, 3 * sizeof(double));
	memcpy(words + 3, t->torque, 3 * sizeof(double));
	memcpy(words + 6, &time, sizeof(double));
	words[7] = step;
	uint64_t s = __atomic_load_n(&t->seq, __ATOMIC_RELAXED);
	__atomic_store_n(&t->seq, s + 1, __ATOMIC_RELAXED);
	__atomic_thread_fence(__ATOMIC_RELEASE);
	for (int k = 0; k < FEEDBACK_WORDS; ++k)
		__atomic_store_n(&t->words[k], words[k], __ATOMIC_RELAXED);
	__atomic_store_n(&t->seq, s + 2, __ATOMIC_RELEASE);
}

// Rotate v by the unit quaternion q (x, y, z, w); conj = 1 rotates by its inverse.
static void rotate(const float q[4], const float v[3], int conj, float out[3])
{
	float x = conj ? -q[0] : q[0], y = conj ? -q[1] : q[1], z = conj ? -q[2] : q[2], s = q[3];
	// t = 2 q_vec x v; out = v + s t + q_vec x t
	float t[3] = { 2.0f * (y * v[2] - z * v[1]), 2.0f * (z * v[0] - x * v[2]), 2.0f * (x * v[1] - y * v[0]) };
	out[0] = v[0] + s * t[0] + (y * t[2] - z * t[1]);
	out[1] = v[1] + s * t[1] + (z * t[0] - x * t[2]);
	out[2] = v[2] + s * t[2] + (x * t[1] - y * t[0]);
}

// Signed distance (m) from p to the tool's surface and the outward unit normal there.
static float tool_distance(const hsph_tool_def *d, const float p[3], float n[3])
{
	float rel[3] = { p[0] - d->position[0], p[1] - d->position[1], p[2] - d->position[2] };
	if (d->shape == HSPH_TOOL_SPHERE || d->shape == HSPH_TOOL_CAPSULE) {
		if (d->shape == HSPH_TOOL_CAPSULE) {
			float axis[3], ex[3] = { 1.0f, 0.0f, 0.0f };
			rotate(d->orientation, ex, 0, axis);
			float s = rel[0] * axis[0] + rel[1] * axis[1] + rel[2] * axis[2];
			s = s < -d->half_length ? -d->half_length : s > d->half_length ? d->half_length : s;
			for (int a = 0; a < 3; ++a)
				rel[a] -= s * axis[a];
		}
		float r = sqrtf(rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]);
		if (r > 0.0f)
			for (int a = 0; a < 3; ++a)
				n[a] = rel[a] / r;
		else
			n[0] = 0.0f, n[1] = 1.0f, n[2] = 0.0f;
		return r - d->radius;
	}
	// Box, in its own frame.
	float u[3], q[3], nl[3] = { 0.0f, 0.0f, 0.0f };
	rotate(d->orientation, rel, 1, u);
	float outside2 = 0.0f, inside = -INFINITY;
	int inside_axis = 0;
	for (int a = 0; a < 3; ++a) {
		q[a] = fabsf(u[a]) - d->half_extents[a];
		if (q[a] > 0.0f) {
			outside2 += q[a] * q[a];
			nl[a] = u[a] > 0.0f ? q[a] : -q[a];
		}
		if (q[a] > inside) {
			inside = q[a];
			inside_axis = a;
		}
	}
	float dist;
	if (outside2 > 0.0f) {
		dist = sqrtf(outside2);
		for (int a = 0; a < 3; ++a)
			nl[a] /= dist;
	} else {
		dist = inside;
		nl[inside_axis] = u[inside_axis] >= 0.0f ? 1.0f : -1.0f;
	}
	rotate(d->orientation, nl, 0, n);
	return dist;
}

static float tool_bound(const hsph_tool_def *d)
{
	if (d->shape == HSPH_TOOL_SPHERE)
		return d->radius;
	if (d->shape == HSPH_TOOL_CAPSULE)
		return d->radius + d->half_length;
	const float *e = d->half_extents;
	return sqrtf(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
}

typedef struct tool_context {
	hsph_world *w;
	tool_set *ts;
	float contact;          // m: particles closer than this to a tool's surface are pushed out
	float strength;         // m/s^2 at full penetration, before the tool's stiffness
} tool_context;

// Integrals of a kernel over the tool's volume for a particle at distance d from its surface, in
// shells of radius r around the particle: the part of a shell inside the tool has area A(r), and the
// mean of the shell's normal component over that part is c(r):
//   density   H(d) = int_0^h W(r) A(r) dr,
//   gradient  G(d) = int_0^h -W'(r) A(r) c(r) dr        (along the surface normal).
// For a flat wall (a box's face) A = 2 pi r (r - d) and c = (1 + d / r) / 2 for r > d; for a sphere of
// radius R, with D = R + d the distance to its centre, A = pi r (R^2 - (D - r)^2) / D on
// D - R < r < D + R and c = (1 + cos t) / 2, cos t = (D^2 + r^2 - R^2) / (2 D r). A capsule is curved
// in one direction only: half the sphere's deviation from the flat wall (curvature 1 / (2R) instead
// of 1 / R). Simpson's rule on 256 intervals: far below the lattice's own discreteness.
static double shell_integral(const kernel_coeffs *k, int poly6, int gradient, double d, double radius)
{
	const int n = 256;
	double step = k->h / n, sum = 0.0;
	for (int j = 0; j <= n; ++j) {
		double r = j * step, area = 0.0, cosine = 1.0;
		if (radius > 0.0) {
			double D = radius + d;
			if (r > D - radius && r < D + radius && r > 0.0) {
				area = M_PI * r * (radius * radius - (D - r) * (D - r)) / D;
				cosine = (D * D + r * r - radius * radius) / (2.0 * D * r);
			}
		} else if (r > d) {
			area = 2.0 * M_PI * r * (r - d);
			cosine = d / r;
		}
		double f = gradient ? -spiky_dwdr(k, (float)r) * area * 0.5 * (1.0 + cosine)
		                    : density_kernel_w(k, poly6, (float)r) * area;
		sum += f * (j == 0 || j == n ? 1.0 : (j % 2 ? 4.0 : 2.0));
	}
	return sum * step / 3.0;
}

// No-slip: the velocity of the fluid the tool displaces, at depth s inside the surface, is extrapolated
// from the particle's, at distance d outside, so that it is the wall's at the surface, as Morris, Fox
// and Zhu (1997, J. Comput. Phys. 136) do for their boundary particles: v_b - v_i = beta (v_w - v_i),
// beta = 1 + s / d, capped at 1.5 as theirs (beyond it the term grows without bound as d -> 0 and
// limits the step).
#define NO_SLIP_BETA_MAX 1.5

static double no_slip_beta(double s, double d)
{
	if (s <= 0.0)
		return 0.0;
	double beta = d > 0.0 ? 1.0 + s / d : NO_SLIP_BETA_MAX;
	return beta < NO_SLIP_BETA_MAX ? beta : NO_SLIP_BETA_MAX;
}

// The viscous share of the tool: L(d) = int_tool beta(s, d) lap W_visc(r) dV over the tool's volume for
// a particle at distance d from its surface, s the depth of the volume element below the surface. In
// shells of radius r around the particle, cosine c of the angle to the inward normal: for a flat wall
// s = r c - d; for a sphere of radius R, centre at D = R + d, s = R - sqrt(D^2 + r^2 - 2 D r c).
// Simpson's rule on 256 x 64 intervals.
static double viscous_integral(const kernel_coeffs *k, double d, double radius)
{
	const int nr = 256, nc = 64;
	double step = k->h / nr, cstep = 2.0 / nc, sum = 0.0;
	for (int j = 1; j <= nr; ++j) {
		double r = j * step, shell = 0.0;
		for (int q = 0; q <= nc; ++q) {
			double c = -1.0 + q * cstep, s;
			if (radius > 0.0) {
				double D = radius + d, rho2 = D * D + r * r - 2.0 * D * r * c;
				s = radius - sqrt(rho2 > 0.0 ? rho2 : 0.0);
			} else {
				s = r * c - d;
			}
			shell += no_slip_beta(s, d) * (q == 0 || q == nc ? 1.0 : (q % 2 ? 4.0 : 2.0));
		}
		shell *= cstep / 3.0;
		double f = visc_lap(k, (float)r) * 2.0 * M_PI * r * r * shell;
		sum += f * (j == nr ? 1.0 : (j % 2 ? 4.0 : 2.0));
	}
	return sum * step / 3.0;
}

// The same quantities summed over the lattice sites beyond a flat face, for the particle of the
// first layer (dx/2 from the face): what a resting layer next to a wall is missing.
static void lattice_deficit(const kernel_coeffs *k, int poly6, float dx, double *density, double *gradient,
                            double *viscous)
{
	int reach = (int)ceilf(k->h / dx);
	*density = *gradient = *viscous = 0.0;
	for (int i = -reach; i <= reach; ++i)
		for (int l = 1; l <= reach; ++l)
			for (int j = -reach; j <= reach; ++j) {
				float r = dx * sqrtf((float)(i * i + l * l + j * j));
				*density += density_kernel_w(k, poly6, r);
				if (r > 0.0f)
					*gradient += -spiky_dwdr(k, r) * (float)l * dx / r;
				// The site's depth below the face is (l - 1/2) dx.
				*viscous += no_slip_beta((l - 0.5) * dx, 0.5 * dx) * visc_lap(k, r);
			}
}

// The tool's wall acts as the fluid it displaces (the mirrored-pressure boundary of docs/coupling.md
// with the volume integrated instead of sampled): it adds H(d) / dx^3 to a nearby particle's number
// density, so that pressure does not drop next to a tool, and pushes with 2 p_i V_i^2 G(d) / dx^3, the
// symmetric pressure pair force with the wall taking the particle's pressure. Both are scaled so that
// a lattice layer dx/2 from a flat face gets exactly the lattice sums it misses.
static void tool_tables(const hsph_world *w, rigid_tool *t)
{
	const kernel_coeffs *k = &w->sph.kern;
	const int poly6 = w->sph.density_kernel == HSPH_DENSITY_POLY6;
	const double dx = w->sph.dx, v0 = dx * dx * dx;
	double lat_density, lat_gradient, lat_viscous;
	lattice_deficit(k, poly6, (float)dx, &lat_density, &lat_gradient, &lat_viscous);
	double scale_density = lat_density * v0 / shell_integral(k, poly6, 0, 0.5 * dx, 0.0);
	double scale_gradient = lat_gradient * v0 / shell_integral(k, poly6, 1, 0.5 * dx, 0.0);
	double scale_viscous = t->def.friction > 0.0f ? lat_viscous * v0 / viscous_integral(k, 0.5 * dx, 0.0) : 0.0;
	const double radius = t->def.shape == HSPH_TOOL_BOX ? 0.0 : t->def.radius;
	const double curved = t->def.shape == HSPH_TOOL_SPHERE ? 1.0 : t->def.shape == HSPH_TOOL_CAPSULE ? 0.5 : 0.0;
	for (int j = 0; j <= TOOL_TABLE; ++j) {
		double d = (double)k->h * j / TOOL_TABLE;
		double hd = shell_integral(k, poly6, 0, d, 0.0), gd = shell_integral(k, poly6, 1, d, 0.0);
		if (curved > 0.0) {
			hd += curved * (shell_integral(k, poly6, 0, d, radius) - hd);
			gd += curved * (shell_integral(k, poly6, 1, d, radius) - gd);
		}
		double ld = 0.0;
		if (t->def.friction > 0.0f) {
			ld = viscous_integral(k, d, 0.0);
			if (curved > 0.0)
				ld += curved * (viscous_integral(k, d, radius) - ld);
		}
		t->wall_density[j] = (float)(scale_density * hd / v0);
		t->wall_gradient[j] = (float)(scale_gradient * gd / v0);
		t->wall_viscous[j] = (float)(t->def.friction * scale_viscous * ld / v0);
	}
}

static float table_at(const float *table, float d, float inv_step)
{
	float u = (d > 0.0f ? d : 0.0f) * inv_step;
	if (!(u < (float)TOOL_TABLE))
		return 0.0f;
	int j = (int)u;
	float t = u - (float)j;
	return table[j] + t * (table[j + 1] - table[j]);
}

// Squared radius around a tool's position beyond which no point is within `reach` of its surface.
static float tool_reach2(const hsph_tool_def *d, float reach)
{
	float bound = tool_bound(d) + reach;
	return bound * bound;
}

// Is p closer than `reach` to the tool's surface? Then its distance (negative inside) and the outward
// normal there.
static int near_tool(const hsph_tool_def *d, const float p[3], float bound2, float reach, float n[3], float *dist)
{
	float dx = p[0] - d->position[0], dy = p[1] - d->position[1], dz = p[2] - d->position[2];
	if (dx * dx + dy * dy + dz * dz > bound2)
		return 0;
	*dist = tool_distance(d, p, n);
	return *dist < reach;
}

static void tool_density_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	hsph_world *w = context;
	const tool_set *ts = w->tools;
	particle_store *ps = &w->particles;
	const float reach = w->sph.h, inv_step = (float)TOOL_TABLE / w->sph.h;
	for (uint32_t k = 0; k < ts->tool_count; ++k) {
		const hsph_tool_def *d = &ts->tools[k].def;
		float bound2 = tool_reach2(d, reach);
		for (size_t i = begin; i < end; ++i) {
			float p[3] = { ps->x[i], ps->y[i], ps->z[i] }, n[3], dist;
			if (near_tool(d, p, bound2, reach, n, &dist))
				ps->wall_delta[i] += table_at(ts->tools[k].wall_density, dist, inv_step);
		}
	}
}

hsph_result hsph__tools_prepare_density(hsph_world *w)
{
	tool_set *ts = w->tools;
	if (ts == NULL || ts->tool_count == 0 || w->particles.count == 0)
		return HSPH_OK;
	particle_store *ps = &w->particles;
	// The coupling (run just before) has written every particle's share when it set coupling_density;
	// otherwise the array holds an old step's values.
	if (!w->coupling_density)
		memset(ps->wall_delta, 0, ps->count * sizeof *ps->wall_delta);
	hsph__parallel_for(&w->exec, ps->count, tool_density_range, w);
	w->coupling_density = 1;
	return HSPH_OK;
}

// A particle at distance d < h from a tool's surface gets the mirrored pressure
// 2 p_i V_i^2 G(d) / dx^3 along the surface normal (tool_tables) and, closer than c = dx / 2 (where a
// resting fluid layer sits), the penalty acceleration stiffness * (k / h) * ((c - d) / c)^2 that keeps
// it out; and, for a tool with friction > 0, the viscous pair force of eq. 10 (sph_forces.c:
// mu V_i V_j (v_j - v_i) lap W) with the displaced fluid, friction mu_i V_i^2 L(d) (v_w - v_i), v_w the
// tool's rigid velocity at the surface point: no slip at friction 1, as the box walls' images give
// (free-slip, a sphere dragged through a viscous pool felt 0.30 of the drag, docs/validation.md
// section 7). The fluid exerts minus the force on the tool at the surface point.
static void tool_range(void *context, size_t begin, size_t end, int chunk)
{
	tool_context *tc = context;
	hsph_world *w = tc->w;
	tool_set *ts = tc->ts;
	particle_store *ps = &w->particles;
	contact_buffer *cb = &ts->contacts[chunk];
	cb->count = 0;
	cb->failed = 0;
	const float reach = w->sph.h, inv_step = (float)TOOL_TABLE / w->sph.h;
	for (uint32_t k = 0; k < ts->tool_count; ++k) {
		const rigid_tool *t = &ts->tools[k];
		const hsph_tool_def *d = &t->def;
		float bound2 = tool_reach2(d, reach);
		for (size_t i = begin; i < end; ++i) {
			float p[3] = { ps->x[i], ps->y[i], ps->z[i] }, n[3], dist;
			if (!near_tool(d, p, bound2, reach, n, &dist))
				continue;
			float m = w->sph.phase_mass[ps->phase[i]];
			float radial = 2.0f * w->gradient_scale * ps->p[i] * ps->vol[i] * ps->vol[i] * table_at(t->wall_gradient, dist, inv_step);
			if (dist < tc->contact) {
				float depth = (tc->contact - dist) / tc->contact;
				radial += m * d->stiffness * tc->strength * depth * depth;
			}
			float at[3], fv[3] = { 0.0f, 0.0f, 0.0f };
			for (int ax = 0; ax < 3; ++ax)
				at[ax] = p[ax] - dist * n[ax];
			const int viscous = d->friction > 0.0f;
			if (viscous) {
				float visc = ps->mu[i] * ps->vol[i] * ps->vol[i] * table_at(t->wall_viscous, dist, inv_step);
				float arm[3] = { at[0] - d->position[0], at[1] - d->position[1], at[2] - d->position[2] }, vw[3];
				const float *om = t->angular_velocity;
				vw[0] = t->velocity[0] + om[1] * arm[2] - om[2] * arm[1];
				vw[1] = t->velocity[1] + om[2] * arm[0] - om[0] * arm[2];
				vw[2] = t->velocity[2] + om[0] * arm[1] - om[1] * arm[0];
				fv[0] = visc * (vw[0] - ps->vx[i]);
				fv[1] = visc * (vw[1] - ps->vy[i]);
				fv[2] = visc * (vw[2] - ps->vz[i]);
			}
			if (!(radial > 0.0f)) {
				if (!viscous)
					continue; // at zero pressure beyond the contact distance: nothing to exchange
				radial = 0.0f; // no tension: the wall only pushes
			}
			tool_contact *grown = hsph__array_grow(cb->items, &cb->capacity, cb->count + 1, sizeof *grown, 256);
			if (grown == NULL) {
				cb->failed = 1;
				return;
			}
			cb->items = grown;
			tool_contact *c = &cb->items[cb->count++];
			c->i = (uint32_t)i;
			c->tool = k;
			for (int ax = 0; ax < 3; ++ax) {
				c->f[ax] = viscous ? radial * n[ax] + fv[ax] : radial * n[ax];
				c->at[ax] = at[ax];
			}
		}
	}
}

hsph_result hsph__tools_forces(hsph_world *w, float *a_max)
{
	tool_set *ts = w->tools;
	if (ts == NULL || ts->tool_count == 0)
		return HSPH_OK;
	int chunks = hsph__parallel_chunk_count(w->particles.count, w->workers);
	if (chunks != ts->contact_chunks) {
		for (int c = 0; c < ts->contact_chunks; ++c)
			hsph__mem_free(ts->contacts[c].items);
		hsph__mem_free(ts->contacts);
		ts->contact_chunks = 0;
		ts->contacts = hsph__mem_calloc((size_t)chunks, sizeof *ts->contacts);
		if (ts->contacts == NULL)
			return WORLD_OUT_OF_MEMORY(w);
		ts->contact_chunks = chunks;
	}
	tool_context tc = { w, ts, 0.5f * w->sph.dx, w->sph.stiffness / w->sph.h };
	hsph__parallel_for(&w->exec, w->particles.count, tool_range, &tc);
	for (uint32_t k = 0; k < ts->tool_count; ++k) {
		rigid_tool *t = &ts->tools[k];
		memset(t->force, 0, sizeof t->force);
		memset(t->torque, 0, sizeof t->torque);
	}
	// In chunk order, i.e. particle order: the same sums for any thread count.
	particle_store *ps = &w->particles;
	float a2 = *a_max * *a_max;
	for (int c = 0; c < chunks; ++c) {
		const contact_buffer *cb = &ts->contacts[c];
		if (cb->failed)
			return WORLD_OUT_OF_MEMORY(w);
		for (size_t k = 0; k < cb->count; ++k) {
			const tool_contact *ct = &cb->items[k];
			uint32_t i = ct->i;
			float inv_m = w->sph.phase_inv_mass[ps->phase[i]];
			ps->ax[i] += ct->f[0] * inv_m;
			ps->ay[i] += ct->f[1] * inv_m;
			ps->az[i] += ct->f[2] * inv_m;
			float q = ps->ax[i] * ps->ax[i] + ps->ay[i] * ps->ay[i] + ps->az[i] * ps->az[i];
			a2 = q > a2 ? q : a2;
			rigid_tool *t = &ts->tools[ct->tool];
			double r[3] = { (double)ct->at[0] - t->def.position[0], (double)ct->at[1] - t->def.position[1],
			                (double)ct->at[2] - t->def.position[2] };
			double f[3] = { -(double)ct->f[0], -(double)ct->f[1], -(double)ct->f[2] };
			for (int a = 0; a < 3; ++a)
				t->force[a] += f[a];
			t->torque[0] += r[1] * f[2] - r[2] * f[1];
			t->torque[1] += r[2] * f[0] - r[0] * f[2];
			t->torque[2] += r[0] * f[1] - r[1] * f[0];
		}
	}
	*a_max = sqrtf(a2);
	return HSPH_OK;
}

void hsph__tools_publish(hsph_world *w, double time, uint64_t step)
{
	tool_set *ts = w->tools;
	for (uint32_t k = 0; ts != NULL && k < ts->tool_count; ++k)
		publish_feedback(&ts->tools[k], time, step);
}
