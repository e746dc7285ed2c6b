// Fluid–tissue coupling (src/boundary/coupling*.c): the wall's share of the density, momentum exchange,
// the weight a vessel carries, containment, wounds, and a pressurised tube against Lamé.
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "boundary/coupling_internal.h"
#include "tissue/fem.h"
#include "hemosph/coupling.h"
#include "hemosph/sources.h"
#include "fluid/neighbours.h"
#include "suites.h"
#include "test_util.h"
#include "world/world.h"

static hsph_world *make_world_tension(float spacing, float gravity_y, const float lo[3], const float hi[3],
                                      float viscosity, float surface_tension)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = spacing;
	def.gravity[1] = gravity_y;
	def.viscosity = viscosity;
	def.surface_tension = surface_tension;
	def.num_threads = 2;
	for (int a = 0; a < 3; ++a) {
		def.domain_min[a] = lo[a];
		def.domain_max[a] = hi[a];
	}
	hsph_world *w = NULL;
	char error[512];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	return w;
}

static hsph_world *make_world(float spacing, float gravity_y, const float lo[3], const float hi[3], float viscosity)
{
	return make_world_tension(spacing, gravity_y, lo, hi, viscosity, 0.0f);
}

static hsph_mesh_id add_mesh_stepped(hsph_world *w, const hsph_mesh_data *md, float young, const char *name,
                                     float damping_mass, float cg_tolerance, float step_interval)
{
	hsph_mesh_def m;
	hsph_mesh_def_init(&m, sizeof m);
	m.name = name;
	m.node_count = md->node_count;
	m.nodes = md->nodes;
	m.tet_count = md->tet_count;
	m.tets = md->tets;
	m.young = young;
	m.damping_mass = damping_mass;
	m.cg_tolerance = cg_tolerance;
	m.step_interval = step_interval;
	hsph_mesh_id id;
	ck_assert_msg(hsph_world_add_mesh(w, &m, &id) == HSPH_OK, "%s", hsph_world_last_error(w));
	return id;
}

static hsph_mesh_id add_mesh_damped(hsph_world *w, const hsph_mesh_data *md, float young, const char *name,
                                    float damping_mass, float cg_tolerance)
{
	return add_mesh_stepped(w, md, young, name, damping_mass, cg_tolerance, 0.0f);
}

static hsph_mesh_id add_mesh(hsph_world *w, const hsph_mesh_data *md, float young, const char *name)
{
	hsph_mesh_def m;
	hsph_mesh_def_init(&m, sizeof m);
	return add_mesh_damped(w, md, young, name, m.damping_mass, m.cg_tolerance);
}

// A tube along +x from (0, 0, 0): inner radius R, wall t, length L.
static void make_tube(float R, float t, float L, uint32_t around, uint32_t along, hsph_mesh_data *md)
{
	hsph_tube_mesh_params tp;
	memset(&tp, 0, sizeof tp);
	tp.inner_radius = R;
	tp.wall_thickness = t;
	tp.length = L;
	tp.segments_around = around;
	tp.segments_along = along;
	tp.layers = 1;
	char error[256];
	ck_assert_msg(hsph_mesh_generate_tube(&tp, md, error, sizeof error) == HSPH_OK, "%s", error);
}

// Fluid on the lattice of the world spacing inside the tube, up to half a spacing from the wall.
static size_t fill_tube(hsph_world *w, float dx, float R, float L, float vx)
{
	size_t cap = (size_t)(L / dx + 2) * (size_t)(2 * R / dx + 2) * (size_t)(2 * R / dx + 2);
	float *pos = malloc(3 * cap * sizeof *pos), *vel = malloc(3 * cap * sizeof *vel);
	size_t n = 0;
	int half = (int)(R / dx);
	for (int i = 0; (i + 0.5f) * dx < L; ++i)
		for (int j = -half; j <= half; ++j)
			for (int k = -half; k <= half; ++k) {
				float y = (float)j * dx, z = (float)k * dx;
				if (y * y + z * z >= (R - 0.5f * dx) * (R - 0.5f * dx))
					continue;
				float p[3] = { ((float)i + 0.5f) * dx, y, z }, v[3] = { vx, 0.0f, 0.0f };
				memcpy(pos + 3 * n, p, sizeof p);
				memcpy(vel + 3 * n, v, sizeof v);
				++n;
			}
	ck_assert_int_eq(hsph_world_add_particles(w, n, pos, vel, NULL), HSPH_OK);
	free(pos);
	free(vel);
	return n;
}

static void fix_ends(hsph_world *w, hsph_mesh_id id, float L)
{
	float lo[3] = { -1.0f, -1.0f, -1.0f }, hi[3] = { 1e-5f, 1.0f, 1.0f };
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(w, id, lo, hi, 1, NULL), HSPH_OK);
	lo[0] = L - 1e-5f;
	hi[0] = 1.0f;
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(w, id, lo, hi, 1, NULL), HSPH_OK);
}

// Is p inside one of the mesh's tetrahedra (at the mesh's current positions)? Then a fluid particle
// has entered the tissue.
static int inside_tissue(const hsph_mesh_view *m, const float p[3], double margin)
{
	for (size_t t = 0; t < m->tet_count; ++t) {
		const float *x[4];
		for (int k = 0; k < 4; ++k)
			x[k] = m->positions + 3 * (size_t)m->tets[4 * t + (size_t)k];
		double e[3][3], d[3];
		for (int a = 0; a < 3; ++a) {
			for (int k = 0; k < 3; ++k)
				e[k][a] = (double)x[k + 1][a] - x[0][a];
			d[a] = (double)p[a] - x[0][a];
		}
		// Quick reject: farther than the longest edge from the first corner.
		double d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2], l2 = 0.0;
		for (int k = 0; k < 3; ++k)
			l2 = fmax(l2, e[k][0] * e[k][0] + e[k][1] * e[k][1] + e[k][2] * e[k][2]);
		if (d2 > l2)
			continue;
		// Barycentric coordinates by Cramer's rule.
		double det = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) - e[1][0] * (e[0][1] * e[2][2] - e[0][2] * e[2][1]) +
		             e[2][0] * (e[0][1] * e[1][2] - e[0][2] * e[1][1]);
		double b[3];
		for (int k = 0; k < 3; ++k) {
			double c[3][3];
			memcpy(c, e, sizeof c);
			for (int a = 0; a < 3; ++a)
				c[k][a] = d[a];
			b[k] = (c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1]) - c[1][0] * (c[0][1] * c[2][2] - c[0][2] * c[2][1]) +
			        c[2][0] * (c[0][1] * c[1][2] - c[0][2] * c[1][1])) / det;
		}
		if (b[0] > margin && b[1] > margin && b[2] > margin && 1.0 - b[0] - b[1] - b[2] > margin)
			return 1;
	}
	return 0;
}

// A fluid lattice resting half a spacing above the flat top of a tissue block, without gravity: the
// pseudo-particles' share makes the first layer's density the rest density (the calibration of
// hsph__coupling_wall_density_per_area on the real triangles of a mesh), where without it the layer
// misses the half of its neighbourhood below the wall.
// A fixed tissue floor (y from 2 to 5 mm, 10 x 2 x 10 box cells) under a fluid lattice that fills
// the 2 cm box from its top to y = 12 mm (the box walls close the sides: their images fill the colour
// field), no gravity, dx = 1 mm; the lists built, the coupling prepared and the density pass run.
static hsph_world *tissue_floor(float surface_tension, hsph_mesh_data *md)
{
	const float dx = 0.001f, lo[3] = { 0, 0, 0 }, hi[3] = { 0.02f, 0.02f, 0.02f };
	hsph_world *w = make_world_tension(dx, 0.0f, lo, hi, 0.001f, surface_tension);
	hsph_box_mesh_params bp;
	memset(&bp, 0, sizeof bp);
	bp.min[0] = 0.0f, bp.max[0] = 0.02f;
	bp.min[1] = 0.002f, bp.max[1] = 0.005f;
	bp.min[2] = 0.0f, bp.max[2] = 0.02f;
	bp.cells[0] = 10, bp.cells[1] = 2, bp.cells[2] = 10;
	char error[256];
	ck_assert_msg(hsph_mesh_generate_box(&bp, md, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_mesh_id id = add_mesh(w, md, 1e6f, "floor");
	float all_lo[3] = { -1, -1, -1 }, all_hi[3] = { 1, 1, 1 };
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(w, id, all_lo, all_hi, 1, NULL), HSPH_OK);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.min[0] = 0.0f, b.max[0] = 0.02f;
	b.min[1] = 0.005f, b.max[1] = 0.012f;
	b.min[2] = 0.0f, b.max[2] = 0.02f;
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	ck_assert_int_eq(hsph__coupling_prepare(w), HSPH_OK);
	ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
	return w;
}

START_TEST(test_wall_density)
{
	hsph_mesh_data md;
	hsph_world *w = tissue_floor(0.0f, &md);
	const particle_store *ps = &w->particles;
	double sum = 0.0, worst = 0.0, without = 0.0;
	size_t n = 0;
	for (size_t i = 0; i < ps->count; ++i) {
		if (fabsf(ps->y[i] - 0.0055f) > 1e-5f)
			continue; // the first layer only
		double rel = ps->rho[i] / w->sph.rho0 - 1.0;
		sum += rel;
		worst = fmax(worst, fabs(rel));
		without += (ps->rho[i] - w->sph.phase_mass[0] * ps->wall_delta[i]) / w->sph.rho0 - 1.0;
		++n;
	}
	printf("coupling: first layer over a tissue floor (%zu particles): density %+.2f %% mean, worst %.2f %%; "
	       "without the wall's share %+.1f %%\n",
	       n, 100.0 * sum / (double)n, 100.0 * worst, 100.0 * without / (double)n);
	ck_assert_uint_eq(n, 400);
	ck_assert_msg(fabs(sum / (double)n) < 0.01, "mean density error %g", sum / (double)n);
	ck_assert_msg(worst < 0.03, "worst density error %g", worst);
	ck_assert_msg(without / (double)n < -0.05, "without the wall the layer should lack density (%g)", without / (double)n);
	hsph_mesh_data_free(&md);
	hsph_world_destroy(w);
}
END_TEST

// Surface tension next to tissue (sph_forces.c): the colour field sees no fluid beyond the tissue,
// so the first layer on a tissue floor has a colour gradient as large as at a free surface; the
// floor's pseudo-particles fill in its density, and it must not be taken for a surface particle
// (no curvature, no tension force), while the free top of the same layer is.
START_TEST(test_tissue_is_not_a_free_surface)
{
	hsph_mesh_data md;
	hsph_world *w = tissue_floor(0.055f, &md);
	float a_max, v_max;
	ck_assert_int_eq(hsph__force_pass(w, &a_max, &v_max), HSPH_OK);
	const particle_store *ps = &w->particles;
	const float threshold = w->sph.tension_threshold, h2 = w->sph.h2;
	size_t floor_layer = 0, floor_surface = 0, top_layer = 0, top_surface = 0;
	double floor_raw = 0.0; // the largest colour gradient of the floor layer from the fluid alone
	for (size_t i = 0; i < ps->count; ++i) {
		const int surface = ps->normal_len[i] > threshold;
		if (fabsf(ps->y[i] - 0.0055f) < 1e-5f) {
			++floor_layer;
			floor_surface += (size_t)surface;
			ck_assert_float_eq(ps->curvature[i], 0.0f);
			ck_assert_float_gt(ps->wall_delta[i], 0.0f);
			double n[3] = { 0, 0, 0 };
			for (size_t j = 0; j < ps->count; ++j) {
				const double d[3] = { ps->x[i] - ps->x[j], ps->y[i] - ps->y[j], ps->z[i] - ps->z[j] };
				const double r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
				if (j == i || r2 >= h2)
					continue;
				const double g = ps->vol[j] * w->sph.kern.poly6_grad * (h2 - r2) * (h2 - r2);
				for (int a = 0; a < 3; ++a)
					n[a] += g * d[a];
			}
			// Away from the side walls (whose images add to the colour field).
			if (ps->x[i] > 0.004f && ps->x[i] < 0.016f && ps->z[i] > 0.004f && ps->z[i] < 0.016f)
				floor_raw = fmax(floor_raw, fabs(n[1]));
		} else if (fabsf(ps->y[i] - 0.0115f) < 1e-5f) {
			++top_layer;
			top_surface += (size_t)surface;
			ck_assert_float_eq(ps->wall_delta[i], 0.0f);
		}
	}
	printf("coupling: a layer on a tissue floor: %zu of %zu floor-layer particles at a surface (|grad c| from the "
	       "fluid alone up to %.2f/h against the threshold %.2f/h), %zu of %zu at the free top\n",
	       floor_surface, floor_layer, floor_raw * w->sph.h, threshold * w->sph.h, top_surface, top_layer);
	ck_assert_uint_eq(floor_layer, 400);
	ck_assert_uint_eq(top_layer, 400);
	ck_assert_msg(floor_raw > 2.0 * threshold, "the floor layer's own colour gradient %g is no surface-like one", floor_raw);
	ck_assert_uint_eq(floor_surface, 0);
	ck_assert_uint_eq(top_surface, top_layer);
	hsph_mesh_data_free(&md);
	hsph_world_destroy(w);
}
END_TEST

// Total momentum of the fluid (half-step velocities: the leap-frog state) and of the mesh nodes, with
// the impulses a mesh with a step interval has received since its last step and not yet applied.
static void momentum(const hsph_world *w, double p[3])
{
	const particle_store *ps = &w->particles;
	p[0] = p[1] = p[2] = 0.0;
	for (size_t i = 0; i < ps->count; ++i) {
		double m = w->sph.phase_mass[ps->phase[i]];
		p[0] += m * ps->vhx[i];
		p[1] += m * ps->vhy[i];
		p[2] += m * ps->vhz[i];
	}
	for (uint32_t k = 0; k < w->mesh_count; ++k) {
		const fem_mesh *m = w->meshes[k];
		for (uint32_t n = 0; n < m->node_count; ++n)
			for (int a = 0; a < 3; ++a)
				p[a] += m->mass[n] * m->v[3 * (size_t)n + (size_t)a] + m->impulse[3 * (size_t)n + (size_t)a];
	}
}

// A blob of fluid thrown at a free-floating block, no gravity, far from the domain walls: the momentum
// of fluid plus tissue stays what it was (the pair forces are applied equal and opposite, the mesh's
// elastic forces sum to zero with element rotations), while a large part of it changes hands. Run
// twice: the block stepping with every fluid step, and every 10 fluid steps (step_interval), where
// the impulses it has not applied yet are counted with it.
static void momentum_exchange(float step_interval)
{
	const float dx = 0.001f, lo[3] = { 0, 0, 0 }, hi[3] = { 0.04f, 0.03f, 0.03f };
	hsph_world *w = make_world(dx, 0.0f, lo, hi, 0.01f);
	hsph_box_mesh_params bp;
	memset(&bp, 0, sizeof bp);
	bp.min[0] = 0.022f, bp.max[0] = 0.028f;
	bp.min[1] = 0.01f, bp.max[1] = 0.02f;
	bp.min[2] = 0.01f, bp.max[2] = 0.02f;
	bp.cells[0] = 3, bp.cells[1] = 5, bp.cells[2] = 5;
	hsph_mesh_data md;
	char error[256];
	ck_assert_msg(hsph_mesh_generate_box(&bp, &md, error, sizeof error) == HSPH_OK, "%s", error);
	// No mass-proportional damping: it is a drag against the world frame and would take momentum out.
	// A tight CG tolerance: the implicit solve conserves momentum only to its residual (measured: the
	// default 1e-4 lets the total drift by ~1 % of the block's momentum over this run).
	add_mesh_stepped(w, &md, 5e4f, "block", 0.0f, 1e-10f, step_interval);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.min[0] = 0.012f, b.max[0] = 0.019f;
	b.min[1] = 0.012f, b.max[1] = 0.018f;
	b.min[2] = 0.012f, b.max[2] = 0.018f;
	b.velocity[0] = 0.5f;
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
	// A fixed step: the leap-frog kick of step n is (dt_{n-1} + dt_n) / 2 times a_n, the mesh's impulse
	// dt_n f_n, so only with equal steps do the two sides exchange exactly the same impulse.
	const double dt = 2e-5;
	test_step_ok(w, dt); // the first step turns the start velocities into leap-frog state
	double p0[3], fluid0 = 0.0;
	momentum(w, p0);
	for (size_t i = 0; i < w->particles.count; ++i)
		fluid0 += w->sph.mass * w->particles.vhx[i];
	const double end = test_run_time(0.016, 0.01); // the blob splashes off the block, short of the walls
	double worst = 0.0;
	while (hsph_world_time(w) < end) {
		test_step_ok(w, dt);
		double p[3];
		momentum(w, p);
		double err = sqrt((p[0] - p0[0]) * (p[0] - p0[0]) + (p[1] - p0[1]) * (p[1] - p0[1]) + (p[2] - p0[2]) * (p[2] - p0[2]));
		worst = fmax(worst, err);
	}
	double fluid = 0.0;
	for (size_t i = 0; i < w->particles.count; ++i)
		fluid += w->sph.mass * w->particles.vhx[i];
	hsph_coupling_stats cs;
	ck_assert_int_eq(hsph_mesh_get_coupling_stats(w, hsph_world_mesh_at(w, 0), &cs, sizeof cs), HSPH_OK);
	printf("coupling: blob hits a free block (mesh step interval %g s): fluid x-momentum %.3e -> %.3e kg m/s; total "
	       "drifted at most %.2e kg m/s (%.1e of the start)\n",
	       step_interval, fluid0, fluid, worst, worst / fabs(p0[0]));
	ck_assert_msg(fluid < 0.8 * fluid0, "the block should have taken momentum (%g of %g)", fluid, fluid0);
	ck_assert_msg(worst < 1e-4 * fabs(p0[0]), "momentum drift %g kg m/s of %g", worst, p0[0]);
	hsph_mesh_data_free(&md);
	hsph_world_destroy(w);
}

START_TEST(test_momentum_exchange)
{
	momentum_exchange(0.0f);
	momentum_exchange(2e-4f); // the block steps every 10 fluid steps of 20 us
}
END_TEST

// Blood at rest in a horizontal tube held at both ends: averaged over time, the fluid pushes down on
// the tube with its own weight (the vertical momentum balance of the fluid), and none of it enters
// the wall.
START_TEST(test_vessel_carries_weight)
{
	const float dx = 0.001f, R = 0.003f, L = 0.024f;
	const float lo[3] = { 0.0f, -0.008f, -0.008f }, hi[3] = { L, 0.008f, 0.008f };
	hsph_world *w = make_world(dx, -9.81f, lo, hi, 0.05f);
	hsph_mesh_data md;
	make_tube(R, 0.0015f, L, 12, 8, &md);
	hsph_mesh_id id = add_mesh(w, &md, 1e5f, "vessel");
	fix_ends(w, id, L);
	size_t n = fill_tube(w, dx, R, L, 0.0f);
	const double weight = (double)n * w->sph.mass * 9.81;
	const double settle = test_run_time(0.1, 0.03), average = test_run_time(0.1, 0.02);
	double force_dt = 0.0, time = 0.0;
	size_t entered = 0;
	uint64_t steps = 0;
	while (hsph_world_time(w) < settle + average) {
		test_step_ok(w, HSPH_DT_AUTO);
		hsph_step_stats st;
		hsph_world_get_step_stats(w, &st, sizeof st);
		hsph_coupling_stats cs;
		hsph_mesh_get_coupling_stats(w, id, &cs, sizeof cs);
		if (hsph_world_time(w) > settle) {
			force_dt += cs.force[1] * st.dt;
			time += st.dt;
		}
		if (++steps % 25 == 0) {
			hsph_mesh_view mv;
			hsph_particle_view pv;
			hsph_mesh_get_view(w, id, &mv, sizeof mv);
			hsph_world_get_particles(w, &pv, sizeof pv);
			for (size_t i = 0; i < pv.count; ++i) {
				float p[3] = { pv.x[i], pv.y[i], pv.z[i] };
				if (p[1] * p[1] + p[2] * p[2] > 0.8f * R * R && inside_tissue(&mv, p, 0.0))
					++entered;
			}
		}
	}
	double mean = -force_dt / time;
	printf("coupling: %zu particles at rest in a tube: mean downward force on it %.4e N vs weight %.4e N (%+.1f %%); "
	       "%zu particle sightings inside the wall\n",
	       n, mean, weight, 100.0 * (mean / weight - 1.0), entered);
	ck_assert_msg(fabs(mean / weight - 1.0) < 0.05, "mean force %g N vs weight %g N", mean, weight);
	ck_assert_uint_eq(entered, 0);
	hsph_mesh_data_free(&md);
	hsph_world_destroy(w);
}
END_TEST

// Blood thrown along a closed tube at 0.5 m/s slams into the end wall and sloshes back: checked every
// few steps, no particle is inside the tissue and none has left the lumen.
START_TEST(test_no_crossing)
{
	const float dx = 0.001f, R = 0.003f, L = 0.024f;
	const float lo[3] = { 0.0f, -0.008f, -0.008f }, hi[3] = { L, 0.008f, 0.008f };
	hsph_world *w = make_world(dx, -9.81f, lo, hi, 0.0035f);
	hsph_mesh_data md;
	make_tube(R, 0.0015f, L, 12, 8, &md);
	hsph_mesh_id id = add_mesh(w, &md, 1e5f, "vessel");
	fix_ends(w, id, L);
	size_t n = fill_tube(w, dx, R, 0.6f * L, 0.5f);
	const double end = test_run_time(0.25, 0.05);
	size_t entered = 0, outside = 0, checks = 0;
	uint64_t steps = 0;
	double r_max = 0.0;
	while (hsph_world_time(w) < end) {
		test_step_ok(w, HSPH_DT_AUTO);
		if (++steps % 5 != 0)
			continue;
		hsph_mesh_view mv;
		hsph_particle_view pv;
		hsph_mesh_get_view(w, id, &mv, sizeof mv);
		hsph_world_get_particles(w, &pv, sizeof pv);
		ck_assert_uint_eq(pv.count, n);
		for (size_t i = 0; i < pv.count; ++i) {
			float p[3] = { pv.x[i], pv.y[i], pv.z[i] };
			double r = sqrt((double)p[1] * p[1] + (double)p[2] * p[2]);
			r_max = fmax(r_max, r);
			if (r > 0.9 * R && inside_tissue(&mv, p, 0.0))
				++entered;
			if (r > R + 0.0015)
				++outside;
		}
		++checks;
	}
	printf("coupling: sloshing in a closed tube, %zu checks of %zu particles: %zu inside the wall, %zu outside; "
	       "largest radius %.3f mm (wall at %.1f mm)\n",
	       checks, n, entered, outside, 1e3 * r_max, 1e3 * R);
	ck_assert_uint_eq(entered, 0);
	ck_assert_uint_eq(outside, 0);
	hsph_mesh_data_free(&md);
	hsph_world_destroy(w);
}
END_TEST

// A wound in the underside of a horizontal tube: blood falls out under gravity, and every particle
// that leaves the lumen does so through the wound. Where it left is where it was first seen 0.5 mm
// into the wall's thickness (only the wound's hole lets fluid there), not where it was first seen
// clear of the tube: a drop that leaves through the hole may run along the tube's underside, beyond
// the wound, before it falls (measured: one of 190 ran 3 mm past it, at 4.5-5 mm from the axis,
// with the per-particle viscosity correction).
START_TEST(test_wound)
{
	const float dx = 0.001f, R = 0.003f, L = 0.024f;
	const float lo[3] = { 0.0f, -0.02f, -0.008f }, hi[3] = { L, 0.008f, 0.008f };
	hsph_world *w = make_world(dx, -9.81f, lo, hi, 0.0035f);
	hsph_mesh_data md;
	make_tube(R, 0.0015f, L, 12, 8, &md);
	hsph_mesh_id id = add_mesh(w, &md, 1e5f, "vessel");
	fix_ends(w, id, L);
	size_t n = fill_tube(w, dx, R, L, 0.0f);
	// The wound: the bottom of the wall over x in [9, 15] mm.
	const float wmin[3] = { 0.009f, -1.0f, -0.0025f }, wmax[3] = { 0.015f, -0.002f, 0.0025f };
	size_t off = 0;
	ck_assert_int_eq(hsph_mesh_open_wound(w, id, wmin, wmax, &off), HSPH_OK);
	ck_assert_uint_gt(off, 0);
	uint8_t *left = calloc(n + 1, 1), *through = calloc(n + 1, 1);
	const double end = test_run_time(0.2, 0.06);
	size_t escaped = 0, elsewhere = 0;
	uint64_t steps = 0;
	while (hsph_world_time(w) < end) {
		test_step_ok(w, HSPH_DT_AUTO);
		if (++steps % 5 != 0)
			continue;
		hsph_particle_view pv;
		hsph_world_get_particles(w, &pv, sizeof pv);
		for (size_t i = 0; i < pv.count; ++i) {
			double r = sqrt((double)pv.y[i] * pv.y[i] + (double)pv.z[i] * pv.z[i]);
			if (r > R + 0.0005 && !through[pv.id[i]]) {
				through[pv.id[i]] = 1; // first seen inside the wall's thickness: where?
				if (!(pv.x[i] > wmin[0] - 0.002f && pv.x[i] < wmax[0] + 0.002f && pv.y[i] < 0.0f))
					++elsewhere;
			}
			if (r < R + 0.002 || left[pv.id[i]])
				continue;
			left[pv.id[i]] = 1; // clear of the tube
			++escaped;
		}
	}
	printf("coupling: wound of %zu pseudo-particles: %zu of %zu particles left the vessel, %zu of them elsewhere\n", off,
	       escaped, n, elsewhere);
	ck_assert_msg(escaped > n / 50, "only %zu particles left through the wound", escaped);
	ck_assert_uint_eq(elsewhere, 0);
	free(left);
	free(through);
	hsph_mesh_data_free(&md);
	hsph_world_destroy(w);
}
END_TEST

// A wound cut while the simulation runs switches off the same pseudo-particles as one opened before
// the first step (it does not build the pseudo-particles again: that would stall a trainer at the cut).
START_TEST(test_wound_during_run)
{
	const float dx = 0.001f, R = 0.003f, L = 0.024f;
	const float lo[3] = { 0.0f, -0.02f, -0.008f }, hi[3] = { L, 0.008f, 0.008f };
	const float wmin[3] = { 0.009f, -1.0f, -0.0025f }, wmax[3] = { 0.015f, -0.002f, 0.0025f };
	size_t off[2] = { 0, 0 }, active[2] = { 0, 0 };
	for (int late = 0; late < 2; ++late) {
		hsph_world *w = make_world(dx, -9.81f, lo, hi, 0.0035f);
		hsph_mesh_data md;
		make_tube(R, 0.0015f, L, 12, 8, &md);
		hsph_mesh_id id = add_mesh(w, &md, 1e5f, "vessel");
		fix_ends(w, id, L);
		fill_tube(w, dx, R, L, 0.0f);
		if (late)
			test_step_ok(w, HSPH_DT_AUTO); // builds the pseudo-particles
		ck_assert_int_eq(hsph_mesh_open_wound(w, id, wmin, wmax, &off[late]), HSPH_OK);
		test_step_ok(w, HSPH_DT_AUTO);
		hsph_coupling_stats cs;
		ck_assert_int_eq(hsph_mesh_get_coupling_stats(w, id, &cs, sizeof cs), HSPH_OK);
		active[late] = cs.active;
		hsph_mesh_data_free(&md);
		hsph_world_destroy(w);
	}
	printf("coupling: wound before the run: %zu pseudo-particles off (%zu active); cut during the run: %zu off (%zu "
	       "active)\n", off[0], active[0], off[1], active[1]);
	ck_assert_uint_gt(off[0], 0);
	ck_assert_uint_eq(off[1], off[0]);
	ck_assert_uint_eq(active[1], active[0]);
}
END_TEST

// The fluid-pseudo pairs within h, counted by brute force over every active pseudo-particle and
// fluid particle at their current positions; *listed gets the pairs of the last
// hsph__coupling_prepare() and *searched how many fluid particles it searched again (the others
// kept their skin lists).
static size_t count_pairs_brute(const hsph_world *w, size_t *listed, size_t *searched)
{
	const coupling_state *c = w->coupling;
	*listed = c ? c->pair_count : 0;
	*searched = c ? c->searched : 0;
	if (c == NULL)
		return 0;
	const particle_store *ps = &w->particles;
	size_t pairs = 0;
	for (size_t b = 0; b < c->count; ++b) {
		if (!c->active[b])
			continue;
		const float *pos = c->rec_pos + 4 * b;
		for (size_t i = 0; i < ps->count; ++i) {
			float dx = ps->x[i] - pos[0], dy = ps->y[i] - pos[1], dz = ps->z[i] - pos[2];
			pairs += dx * dx + dy * dy + dz * dz < w->sph.h2;
		}
	}
	return pairs;
}

// With `on`, the pairs are found from each pseudo-particle through the fluid's grid, as when the
// domain is too large for the coupling's cell table.
static void force_fallback(hsph_world *w, int on)
{
	coupling_state *c = hsph__coupling_state(w);
	if (c == NULL)
		return;
	c->force_fallback = on;
	c->placed = 0; // sort (or not) again at the next prepare
	c->cache_valid = 0;
}

// The pair cache of the coupling (coupling_search.c, fluid_find_range): a fluid particle keeps its skin list
// of pseudo-particles for as long as nothing it has not seen can have come within h, through the list
// rebuilds (sorts), the outlet's removals and the inlet's additions of scenes/vessel_flow.ini. Every
// 10 steps the pairs of a fresh prepare are counted against a brute-force count over all fluid and
// pseudo-particles: they must be the same (a list holds each pseudo-particle once, and only those
// within h become pairs), and most particles must have kept their lists.
START_TEST(test_pair_cache_misses_no_pair)
{
	hsph_scene *scene = NULL;
	hsph_world *w = test_world_from_scene("vessel_flow.ini", &scene);
	hsph_scene_destroy(scene);
	const int steps = (int)test_run_time(300.0, 60.0);
	size_t checks = 0, searched_sum = 0, fluid_sum = 0, pairs_sum = 0;
	for (int s = 1; s <= steps; ++s) {
		test_step_ok(w, HSPH_DT_AUTO);
		if (s % 10 != 0)
			continue;
		if (hsph__neighbours_stale(w))
			ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
		ck_assert_int_eq(hsph__coupling_prepare(w), HSPH_OK);
		size_t listed, searched, brute = count_pairs_brute(w, &listed, &searched);
		ck_assert_msg(listed == brute, "step %d: %zu pairs listed, %zu within h by brute force", s, listed, brute);
		ck_assert_uint_gt(brute, 0);
		++checks;
		searched_sum += searched;
		fluid_sum += w->particles.count;
		pairs_sum += brute;
	}
	printf("coupling: pair cache on vessel_flow.ini, %zu checks over %d steps: pairs as by brute force (%.0f per "
	       "check); %.1f %% of the fluid particles searched again per prepare\n",
	       checks, steps, (double)pairs_sum / (double)checks, 100.0 * (double)searched_sum / (double)fluid_sum);
	ck_assert_msg(searched_sum * 2 < fluid_sum, "%zu of %zu particles searched again: the cache is not used",
	              searched_sum, fluid_sum);
	hsph_world_destroy(w);
}
END_TEST

// The passes of one step's forces on the world as it is (nothing moves): lists, coupling pairs,
// density, forces, coupling forces. The fluid accelerations go to `a` (3 per particle), the
// coupling's force on the mesh to `mesh_force` (3 doubles).
static void coupled_forces(hsph_world *w, float *a, double mesh_force[3])
{
	fem_mesh *m = w->meshes[0];
	memset(m->f_ext, 0, 3 * (size_t)m->node_count * sizeof *m->f_ext);
	if (hsph__neighbours_stale(w))
		ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	ck_assert_int_eq(hsph__coupling_prepare(w), HSPH_OK);
	ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
	float a_max = 0.0f, v_max = 0.0f;
	ck_assert_int_eq(hsph__force_pass(w, &a_max, &v_max), HSPH_OK);
	ck_assert_int_eq(hsph__coupling_forces(w, &a_max), HSPH_OK);
	const particle_store *ps = &w->particles;
	for (size_t i = 0; i < ps->count; ++i) {
		a[3 * i] = ps->ax[i];
		a[3 * i + 1] = ps->ay[i];
		a[3 * i + 2] = ps->az[i];
	}
	mesh_force[0] = mesh_force[1] = mesh_force[2] = 0.0;
	for (uint32_t n = 0; n < m->node_count; ++n)
		for (int k = 0; k < 3; ++k)
			mesh_force[k] += m->f_ext[3 * (size_t)n + (size_t)k];
}

// The fallback pair search (from each pseudo-particle through the fluid grid, for domains too large
// for the coupling's cell table) against the cell search, on the same state of scenes/vessel_flow.ini
// after 100 steps: the same pairs in another order, so the accelerations agree to float round-off
// (a pair missing or a force formula of its own would be off by percent) and the mesh feels the same
// force.
START_TEST(test_fallback_search_gives_the_same_forces)
{
	hsph_scene *scene = NULL;
	hsph_world *w = test_world_from_scene("vessel_flow.ini", &scene);
	hsph_scene_destroy(scene);
	for (int s = 0; s < 100; ++s)
		test_step_ok(w, HSPH_DT_AUTO);
	const size_t n = w->particles.count;
	float *a_cells = malloc(3 * n * sizeof *a_cells), *a_fallback = malloc(3 * n * sizeof *a_fallback);
	ck_assert_ptr_nonnull(a_cells);
	ck_assert_ptr_nonnull(a_fallback);
	double f_cells[3], f_fallback[3];
	coupled_forces(w, a_cells, f_cells);
	size_t pairs_cells, pairs_fallback, searched;
	count_pairs_brute(w, &pairs_cells, &searched);
	force_fallback(w, 1);
	coupled_forces(w, a_fallback, f_fallback);
	count_pairs_brute(w, &pairs_fallback, &searched);
	double a_scale = 0.0, a_diff = 0.0;
	for (size_t k = 0; k < 3 * n; ++k) {
		a_scale = fmax(a_scale, fabs(a_cells[k]));
		a_diff = fmax(a_diff, fabs((double)a_cells[k] - a_fallback[k]));
	}
	double f_scale = sqrt(f_cells[0] * f_cells[0] + f_cells[1] * f_cells[1] + f_cells[2] * f_cells[2]);
	double f_diff = sqrt((f_cells[0] - f_fallback[0]) * (f_cells[0] - f_fallback[0]) +
	                     (f_cells[1] - f_fallback[1]) * (f_cells[1] - f_fallback[1]) +
	                     (f_cells[2] - f_fallback[2]) * (f_cells[2] - f_fallback[2]));
	printf("coupling: fallback search vs cells on vessel_flow.ini: %zu vs %zu pairs; accelerations differ by at most "
	       "%.3g m/s^2 (largest %.3g m/s^2); force on the vessel %.6g vs %.6g N in x, difference %.3g N\n",
	       pairs_fallback, pairs_cells, a_diff, a_scale, f_cells[0], f_fallback[0], f_diff);
	ck_assert_uint_eq(pairs_fallback, pairs_cells);
	ck_assert_msg(a_diff < 1e-4 * a_scale, "accelerations differ by %g m/s^2 (largest %g)", a_diff, a_scale);
	ck_assert_msg(f_diff < 1e-4 * f_scale, "force on the vessel differs by %g N of %g N", f_diff, f_scale);
	free(a_cells);
	free(a_fallback);
	hsph_world_destroy(w);
}
END_TEST

// scenes/vessel_flow.ini as it ships (pulsatile inlet, outlet, 576-tet vessel): checked every 5
// steps, no particle is inside the tissue and none outside the lumen, and every particle that left the
// world left through the outlet (the volume bookkeeping adds up exactly with outlet removals only).
// The lumen is the one the wall has now: the pulse widens it by micrometres, so a particle at the
// wall may lie beyond the rest radius R; outside means beyond the largest radius an inner-wall node
// has at that moment (the inner surface, a polygon through those nodes, lies within it).
// The issue asks for 2 s; the suite runs to just past the first systolic peak (0.15 s; the peak inflow
// is at 0.14 s), and
// the longer run is in the issue note.
START_TEST(test_vessel_flow_scene)
{
	hsph_scene *scene = NULL;
	hsph_world *w = test_world_from_scene("vessel_flow.ini", &scene);
	hsph_scene_destroy(scene);
	hsph_mesh_id id = hsph_world_mesh_at(w, 0);
	hsph_mesh_view mv;
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &mv, sizeof mv), HSPH_OK);
	const double R = 0.003, cy = 0.005, cz = 0.005;
	const double end = test_run_time(0.15, 0.02);
	size_t entered = 0, outside = 0, checks = 0;
	double widest = R; // m: the largest inner-wall radius seen
	uint64_t steps = 0;
	double pairs = 0.0;
	hsph_coupling_stats cs;
	memset(&cs, 0, sizeof cs);
	while (hsph_world_time(w) < end) {
		test_step_ok(w, HSPH_DT_AUTO);
		ck_assert_int_eq(hsph_mesh_get_coupling_stats(w, id, &cs, sizeof cs), HSPH_OK);
		pairs += cs.pairs;
		if (++steps % 5 != 0)
			continue;
		hsph_particle_view pv;
		hsph_mesh_get_view(w, id, &mv, sizeof mv);
		hsph_world_get_particles(w, &pv, sizeof pv);
		double lumen = R;
		for (size_t k = 0; k < mv.node_count; ++k) {
			const float *x0 = mv.rest_positions + 3 * k, *x = mv.positions + 3 * k;
			double r0 = sqrt(((double)x0[1] - cy) * (x0[1] - cy) + ((double)x0[2] - cz) * (x0[2] - cz));
			double r = sqrt(((double)x[1] - cy) * (x[1] - cy) + ((double)x[2] - cz) * (x[2] - cz));
			if (fabs(r0 - R) < 1e-6 && r > lumen)
				lumen = r;
		}
		widest = lumen > widest ? lumen : widest;
		for (size_t i = 0; i < pv.count; ++i) {
			float p[3] = { pv.x[i], pv.y[i], pv.z[i] };
			double r = sqrt(((double)p[1] - cy) * (p[1] - cy) + ((double)p[2] - cz) * (p[2] - cz));
			if (r > 0.85 * R && inside_tissue(&mv, p, 0.0))
				++entered;
			if (r > lumen)
				++outside;
		}
		++checks;
	}
	hsph_volume_stats vs;
	ck_assert_int_eq(hsph_world_get_volume_stats(w, 0, &vs, sizeof vs), HSPH_OK);
	printf("coupling: vessel_flow.ini for %.2f s (%llu steps, %zu checks): %zu sightings inside the wall, %zu outside "
	       "the lumen; %llu initial + %llu emitted = %llu present + %llu through the outlet\n",
	       hsph_world_time(w), (unsigned long long)steps, checks, entered, outside,
	       (unsigned long long)vs.initial_particles, (unsigned long long)vs.emitted_particles,
	       (unsigned long long)vs.present_particles, (unsigned long long)vs.outlet_particles);
	printf("coupling: vessel_flow.ini: %u pseudo-particles, %.0f fluid-pseudo pairs per step; the inner wall widened "
	       "by up to %.2f um\n",
	       cs.pseudo_particles, pairs / (double)steps, (widest - R) * 1e6);
	// The sampling of docs/coupling.md puts 12 864 on this tube (the n x n sub-triangles before it
	// 36 480, ~3.4x the pairs): a guard against oversampling creeping back.
	ck_assert_uint_lt(cs.pseudo_particles, 16000);
	ck_assert_uint_eq(entered, 0);
	ck_assert_uint_eq(outside, 0);
	ck_assert_uint_gt(vs.emitted_particles, 0);
	ck_assert_uint_eq(vs.initial_particles + vs.emitted_particles, vs.present_particles + vs.outlet_particles);
	ck_assert_uint_eq(vs.suction_particles + vs.host_removed_particles, 0);
	hsph_world_destroy(w);
}
END_TEST

// scenes/vessel_flow.ini's text with `mesh_extra` inserted after its [mesh vessel] line, `sim_extra`
// after its [simulation] line (either may be NULL) and, when drop_fixed is set, its `fixed =` lines
// removed; parsed into a world.
static hsph_world *vessel_flow_variant(const char *sim_extra, const char *mesh_extra, int drop_fixed)
{
	char path[1024], error[1024];
	FILE *f = fopen(test_scene_path("vessel_flow.ini", path, sizeof path), "r");
	ck_assert_msg(f != NULL, "cannot open %s", path);
	size_t cap = 1 << 16, len = 0;
	char *text = malloc(cap), line[1024];
	text[0] = '\0';
	while (fgets(line, sizeof line, f)) {
		if (drop_fixed && strncmp(line, "fixed", 5) == 0)
			continue;
		const char *extra = strcmp(line, "[simulation]\n") == 0 ? sim_extra
		                    : strcmp(line, "[mesh vessel]\n") == 0 ? mesh_extra : NULL;
		size_t n = strlen(line), m = extra ? strlen(extra) : 0;
		ck_assert(len + n + m + 1 < cap);
		memcpy(text + len, line, n);
		if (m > 0)
			memcpy(text + len + n, extra, m);
		len += n + m;
		text[len] = '\0';
	}
	fclose(f);
	hsph_scene *scene = NULL;
	ck_assert_msg(hsph_scene_parse(text, len, "vessel_flow_variant.ini", &scene, error, sizeof error) == HSPH_OK, "%s",
	              error);
	free(text);
	hsph_world *w = NULL;
	ck_assert_msg(hsph_scene_create_world(scene, &w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_scene_destroy(scene);
	return w;
}

// A rigid copy of scenes/vessel_flow.ini's vessel (`rigid = true`, its `fixed` boxes removed), with
// each solver: while the pulsatile inflow runs through it, every node stays bitwise at its rest
// position, every node is fixed, the FEM is not run (0 iterations, 0 ms in the mesh's statistics),
// and the fluid's force on the wall is still reported (finite, equal and opposite to the wall's on
// the fluid, nonzero, and after 150 steps downward: gravity presses the blood on its floor).
static void rigid_vessel(hsph_solver solver)
{
	hsph_world *w = vessel_flow_variant(solver == HSPH_SOLVER_DFSPH ? "solver = dfsph\n" : NULL, "rigid = true\n", 1);
	hsph_world_info info;
	ck_assert_int_eq(hsph_world_get_info(w, &info, sizeof info), HSPH_OK);
	ck_assert_int_eq(info.solver, (int32_t)solver);
	hsph_mesh_id id = hsph_world_mesh_at(w, 0);
	hsph_mesh_view mv;
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &mv, sizeof mv), HSPH_OK);
	size_t fixed = 0;
	for (size_t i = 0; i < mv.node_count; ++i)
		fixed += mv.fixed[i] != 0;
	ck_assert_uint_eq(fixed, mv.node_count);
	const float lo[3] = { -1, -1, -1 }, hi[3] = { 1, 1, 1 };
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(w, id, lo, hi, 0, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "rigid"));
	const int steps = (int)test_run_time(150, 20);
	double force_x = 0.0, force_y = 0.0;
	float v_max = 0.0f;
	for (int s = 0; s < steps; ++s) {
		test_step_ok(w, HSPH_DT_AUTO);
		ck_assert_int_eq(hsph_mesh_get_view(w, id, &mv, sizeof mv), HSPH_OK);
		ck_assert_int_eq(memcmp(mv.positions, mv.rest_positions, 3 * mv.node_count * sizeof(float)), 0);
		for (size_t k = 0; k < 3 * mv.node_count; ++k)
			ck_assert(mv.velocities[k] == 0.0f);
		hsph_mesh_stats ms;
		ck_assert_int_eq(hsph_mesh_get_stats(w, id, &ms, sizeof ms), HSPH_OK);
		ck_assert_uint_eq(ms.cg_iterations, 0);
		ck_assert(ms.rotation_ms == 0.0 && ms.assembly_ms == 0.0 && ms.solve_ms == 0.0);
		ck_assert(ms.elastic_energy == 0.0 && ms.kinetic_energy == 0.0);
		hsph_coupling_stats cs;
		ck_assert_int_eq(hsph_mesh_get_coupling_stats(w, id, &cs, sizeof cs), HSPH_OK);
		for (int a = 0; a < 3; ++a) {
			ck_assert(isfinite(cs.force[a]));
			ck_assert(cs.force[a] == -cs.fluid_force[a]);
		}
		ck_assert_uint_gt(cs.pairs, 0);
		force_x += cs.force[0];
		force_y += cs.force[1];
		hsph_step_stats st;
		ck_assert_int_eq(hsph_world_get_step_stats(w, &st, sizeof st), HSPH_OK);
		v_max = st.v_max > v_max ? st.v_max : v_max;
	}
	printf("coupling: rigid vessel (%s), %d steps to t = %.4f s: nodes unmoved, mean fluid force on it (%.3g, %.3g) N, "
	       "v_max %.3f m/s\n",
	       solver == HSPH_SOLVER_DFSPH ? "dfsph" : "wcsph", steps, hsph_world_time(w), force_x / steps, force_y / steps,
	       (double)v_max);
	ck_assert(v_max > 0.01f); // the blood flows (the mean inflow is 0.14 m/s)
	// The wall feels the fluid: in the first steps the start-up pressure waves, after 150 steps (6 ms
	// with wcsph) the blood's weight (7e-3 N in all) settling on the floor of the tube.
	ck_assert(fabs(force_x) + fabs(force_y) > 1e-6 * steps);
	if (steps >= 150)
		ck_assert(force_y / steps < 0.0);
	hsph_world_destroy(w);
}

START_TEST(test_rigid_vessel)
{
	rigid_vessel(_i == 0 ? HSPH_SOLVER_WCSPH : HSPH_SOLVER_DFSPH);
}
END_TEST

// `rigid = false` is the default: the shipped scene and the one that says so step bitwise alike
// (particles and mesh).
START_TEST(test_rigid_false_is_the_default)
{
	hsph_world *a = vessel_flow_variant(NULL, NULL, 0);
	hsph_world *b = vessel_flow_variant(NULL, "rigid = false\n", 0);
	for (int s = 0; s < 40; ++s) { // ~1.5 ms: the tissue steps every 1 ms (step_interval)
		test_step_ok(a, HSPH_DT_AUTO);
		test_step_ok(b, HSPH_DT_AUTO);
	}
	hsph_particle_view pa, pb;
	ck_assert_int_eq(hsph_world_get_particles(a, &pa, sizeof pa), HSPH_OK);
	ck_assert_int_eq(hsph_world_get_particles(b, &pb, sizeof pb), HSPH_OK);
	ck_assert_uint_eq(pa.count, pb.count);
	ck_assert_int_eq(memcmp(pa.x, pb.x, pa.count * sizeof *pa.x), 0);
	ck_assert_int_eq(memcmp(pa.vy, pb.vy, pa.count * sizeof *pa.vy), 0);
	hsph_mesh_view ma, mb;
	ck_assert_int_eq(hsph_mesh_get_view(a, hsph_world_mesh_at(a, 0), &ma, sizeof ma), HSPH_OK);
	ck_assert_int_eq(hsph_mesh_get_view(b, hsph_world_mesh_at(b, 0), &mb, sizeof mb), HSPH_OK);
	ck_assert_int_eq(memcmp(ma.positions, mb.positions, 3 * ma.node_count * sizeof(float)), 0);
	ck_assert_int_ne(memcmp(ma.positions, ma.rest_positions, 3 * ma.node_count * sizeof(float)), 0); // tissue moves
	hsph_world_destroy(a);
	hsph_world_destroy(b);
}
END_TEST

// A tube under static internal pressure p against the Lame thick-walled cylinder (plane strain):
// u_r(a) = (1 + nu) p a^2 / (E (b^2 - a^2)) [(1 - 2 nu) a + b^2 / a]. The pressure is the load the
// fluid puts on the wall (applied here as node forces p A n on the inner triangles, the way the
// coupling returns forces to the nodes); the ends are held, so the middle of a tube ten outer radii
// long is close to plane strain. Linear tetrahedra three across the wall are stiff in this bending-free
// but curved state: the tolerance is 10 % (measured -3.4 % with two layers, -1.2 % with three), and
// the error must shrink as the mesh refines.
static double lame_error(uint32_t layers, uint32_t around)
{
	const double a = 0.002, b = 0.0025, E = 1e6, nu = 0.45, p = 1330.0, L = 0.025;
	const float lo[3] = { -0.001f, -0.004f, -0.004f }, hi[3] = { 0.026f, 0.004f, 0.004f };
	hsph_world *w = make_world(0.001f, 0.0f, lo, hi, 0.001f);
	hsph_tube_mesh_params tp;
	memset(&tp, 0, sizeof tp);
	tp.inner_radius = (float)a;
	tp.wall_thickness = (float)(b - a);
	tp.length = (float)L;
	tp.segments_around = around;
	tp.segments_along = 20;
	tp.layers = layers;
	hsph_mesh_data md;
	char error[256];
	ck_assert_msg(hsph_mesh_generate_tube(&tp, &md, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_mesh_def m;
	hsph_mesh_def_init(&m, sizeof m);
	m.node_count = md.node_count;
	m.nodes = md.nodes;
	m.tet_count = md.tet_count;
	m.tets = md.tets;
	m.young = (float)E;
	m.poisson = (float)nu;
	m.cg_tolerance = 1e-8f;
	m.cg_max_iterations = 2000;
	hsph_mesh_id id;
	ck_assert_int_eq(hsph_world_add_mesh(w, &m, &id), HSPH_OK);
	fix_ends(w, id, (float)L);
	hsph_mesh_view mv;
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &mv, sizeof mv), HSPH_OK);
	// Node forces of the pressure: p A against the solid's outward normal, a third to each corner.
	size_t n = mv.node_count;
	float *force = calloc(3 * n, sizeof *force);
	uint32_t *nodes = malloc(n * sizeof *nodes);
	for (size_t i = 0; i < n; ++i)
		nodes[i] = (uint32_t)i;
	for (size_t t = 0; t < mv.triangle_count; ++t) {
		const uint32_t *tri = mv.triangles + 3 * t;
		int inner = 1;
		for (int k = 0; k < 3; ++k) {
			const float *x = mv.rest_positions + 3 * (size_t)tri[k];
			inner &= fabs(hypot(x[1], x[2]) - a) < 1e-6;
		}
		if (!inner)
			continue;
		const float *x0 = mv.rest_positions + 3 * (size_t)tri[0], *x1 = mv.rest_positions + 3 * (size_t)tri[1],
		            *x2 = mv.rest_positions + 3 * (size_t)tri[2];
		double e1[3] = { x1[0] - x0[0], x1[1] - x0[1], x1[2] - x0[2] }, e2[3] = { x2[0] - x0[0], x2[1] - x0[1], x2[2] - x0[2] };
		double an[3] = { 0.5 * (e1[1] * e2[2] - e1[2] * e2[1]), 0.5 * (e1[2] * e2[0] - e1[0] * e2[2]),
		                 0.5 * (e1[0] * e2[1] - e1[1] * e2[0]) }; // area times the outward normal
		for (int k = 0; k < 3; ++k)
			for (int c = 0; c < 3; ++c)
				force[3 * (size_t)tri[k] + (size_t)c] -= (float)(p * an[c] / 3.0);
	}
	// Implicit Euler with large steps and damping relaxes to the static state.
	double u_prev = 0.0, u = 0.0;
	for (int step = 0; step < 400; ++step) {
		ck_assert_int_eq(hsph_mesh_add_node_forces(w, id, n, nodes, force), HSPH_OK);
		test_step_ok(w, 0.01);
		ck_assert_int_eq(hsph_mesh_get_view(w, id, &mv, sizeof mv), HSPH_OK);
		// Mean radial displacement of the inner nodes in the middle fifth of the tube.
		double sum = 0.0;
		int count = 0;
		for (size_t i = 0; i < n; ++i) {
			const float *x0 = mv.rest_positions + 3 * i, *x = mv.positions + 3 * i;
			if (fabs(hypot(x0[1], x0[2]) - a) > 1e-6 || fabs(x0[0] - 0.5 * L) > 0.1 * L)
				continue;
			sum += hypot(x[1], x[2]) - a;
			++count;
		}
		u = sum / count;
		if (step > 20 && fabs(u - u_prev) < 1e-5 * fabs(u))
			break;
		u_prev = u;
	}
	double exact = (1.0 + nu) * p * a * a / (E * (b * b - a * a)) * ((1.0 - 2.0 * nu) * a + b * b / a);
	printf("coupling: pressurised tube, %u layers x %u around (%zu tets): inner wall moves %.4e m, Lame %.4e m (%+.1f %%)\n",
	       layers, around, md.tet_count, u, exact, 100.0 * (u / exact - 1.0));
	free(force);
	free(nodes);
	hsph_mesh_data_free(&md);
	hsph_world_destroy(w);
	return u / exact - 1.0;
}

START_TEST(test_lame_cylinder)
{
	// The sanitizer build (HSPH_SHORT_TESTS) runs smaller meshes of the same check.
	int full = test_run_time(1.0, 0.0) > 0.5;
	double coarse = full ? lame_error(2, 24) : lame_error(1, 12);
	double fine = full ? lame_error(3, 36) : lame_error(2, 16);
	ck_assert_msg(fabs(fine) < 0.10, "finer mesh: %+.1f %% from Lame", 100.0 * fine);
	ck_assert_msg(fabs(fine) < fabs(coarse), "refining did not approach Lame (%g, %g)", coarse, fine);
}
END_TEST

START_TEST(test_coupling_errors)
{
	const float lo[3] = { 0, 0, 0 }, hi[3] = { 0.02f, 0.02f, 0.02f };
	hsph_world *w = make_world(0.001f, 0.0f, lo, hi, 0.001f);
	hsph_coupling_def d;
	hsph_coupling_def_init(&d, sizeof d);
	hsph_mesh_id none = { 1, 0 };
	ck_assert_int_eq(hsph_mesh_set_coupling(w, none, &d), HSPH_ERROR_NOT_FOUND);
	hsph_mesh_data md;
	make_tube(0.003f, 0.001f, 0.01f, 8, 4, &md);
	hsph_mesh_id id = add_mesh(w, &md, 1e5f, "tube");
	d.adhesion = 2.0f;
	ck_assert_int_eq(hsph_mesh_set_coupling(w, id, &d), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(hsph_world_last_error(w), "adhesion"), "%s", hsph_world_last_error(w));
	hsph_coupling_def raw;
	memset(&raw, 0, sizeof raw);
	ck_assert_int_eq(hsph_mesh_set_coupling(w, id, &raw), HSPH_ERROR_INVALID_ARGUMENT);
	float a[3] = { 0, 0, 0 }, b[3] = { -1, 0, 0 };
	ck_assert_int_eq(hsph_mesh_open_wound(w, id, a, b, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_mesh_open_wound(w, id, NULL, b, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_coupling_stats cs;
	ck_assert_int_eq(hsph_mesh_get_coupling_stats(NULL, id, &cs, sizeof cs), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_mesh_get_coupling_stats(w, id, &cs, sizeof cs), HSPH_OK);
	hsph_mesh_data_free(&md);
	hsph_world_destroy(w);
}
END_TEST

Suite *coupling_suite(void)
{
	Suite *s = suite_create("coupling");
	TCase *tc = tcase_create("coupling");
	tcase_set_timeout(tc, 600);
	tcase_add_test(tc, test_wall_density);
	tcase_add_test(tc, test_tissue_is_not_a_free_surface);
	tcase_add_test(tc, test_momentum_exchange);
	tcase_add_test(tc, test_vessel_carries_weight);
	tcase_add_test(tc, test_no_crossing);
	tcase_add_test(tc, test_wound);
	tcase_add_test(tc, test_wound_during_run);
	tcase_add_test(tc, test_vessel_flow_scene);
	tcase_add_test(tc, test_pair_cache_misses_no_pair);
	tcase_add_test(tc, test_fallback_search_gives_the_same_forces);
	tcase_add_test(tc, test_lame_cylinder);
	tcase_add_test(tc, test_coupling_errors);
	suite_add_tcase(s, tc);
	TCase *rigid = tcase_create("rigid"); // rigid meshes (hsph_mesh_def.rigid)
	tcase_set_timeout(rigid, 600);
	tcase_add_loop_test(rigid, test_rigid_vessel, 0, 2);
	tcase_add_test(rigid, test_rigid_false_is_the_default);
	suite_add_tcase(s, rigid);
	return s;
}
