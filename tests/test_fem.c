// The tissue FEM (src/fem*.c): warping against rigid motion, a cantilever against Euler-Bernoulli,
// large-deflection stability, energy and momentum of the implicit Euler step, fixed nodes, the API's
// checks and failure reports. Physical tolerances have units; every reference is analytic.
#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tissue/fem.h"
#include "hemosph/mesh.h"
#include "suites.h"
#include "test_util.h"

static hsph_world *empty_world(float gravity_y)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.gravity[1] = gravity_y;
	hsph_world *w = NULL;
	char error[256];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	return w;
}

// A beam [0, L] x [0, h] x [0, h] of cx x cy x cz cells.
static hsph_mesh_data beam(float L, float h, uint32_t cx, uint32_t cy, uint32_t cz)
{
	hsph_box_mesh_params bp = { { 0.0f, 0.0f, 0.0f }, { L, h, h }, { cx, cy, cz } };
	hsph_mesh_data data;
	char error[256];
	ck_assert_msg(hsph_mesh_generate_box(&bp, &data, error, sizeof error) == HSPH_OK, "%s", error);
	return data;
}

static hsph_mesh_id add(hsph_world *w, const hsph_mesh_data *data, hsph_mesh_def *def)
{
	def->node_count = data->node_count;
	def->nodes = data->nodes;
	def->tet_count = data->tet_count;
	def->tets = data->tets;
	hsph_mesh_id id;
	hsph_result r = hsph_world_add_mesh(w, def, &id);
	ck_assert_msg(r == HSPH_OK, "%s", hsph_world_last_error(w));
	return id;
}

// Fix the nodes of the x = 0 face (a clamped end).
static void clamp_x0(hsph_world *w, hsph_mesh_id id)
{
	const float lo[3] = { -1.0f, -1.0f, -1.0f }, hi[3] = { 1e-6f, 1.0f, 1.0f };
	size_t count = 0;
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(w, id, lo, hi, 1, &count), HSPH_OK);
	ck_assert_uint_gt(count, 0);
}

static fem_mesh *mesh_of(hsph_world *w, hsph_mesh_id id)
{
	return w->meshes[id.index - 1];
}

// Rotation matrix about the unit axis u by angle a (Rodrigues).
static void rotation(const double u[3], double a, double R[9])
{
	double c = cos(a), s = sin(a), t = 1.0 - c;
	R[0] = c + u[0] * u[0] * t;
	R[1] = u[0] * u[1] * t - u[2] * s;
	R[2] = u[0] * u[2] * t + u[1] * s;
	R[3] = u[1] * u[0] * t + u[2] * s;
	R[4] = c + u[1] * u[1] * t;
	R[5] = u[1] * u[2] * t - u[0] * s;
	R[6] = u[2] * u[0] * t - u[1] * s;
	R[7] = u[2] * u[1] * t + u[0] * s;
	R[8] = c + u[2] * u[2] * t;
}

static double max_force(const fem_mesh *m, const double *f)
{
	double worst = 0.0;
	for (uint32_t i = 0; i < m->node_count; ++i) {
		const double *q = f + 3 * (size_t)i;
		double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
		worst = n > worst ? n : worst;
	}
	return worst;
}

START_TEST(test_rigid_rotation_has_no_elastic_force)
{
	// Rest-shape forces vanish; a rigid rotation must too when warped (Mueller 2002, section 4). The
	// force scale of an element under a unit strain is E h^2 (stress E on a face of area ~h^2).
	const float L = 0.1f, h = 0.02f;
	const double E = 1e5, scale = E * (double)h * h;
	hsph_world *w = empty_world(0.0f);
	hsph_mesh_data data = beam(L, h, 5, 1, 1);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.young = (float)E;
	fem_mesh *m = mesh_of(w, add(w, &data, &def));
	double *x = malloc(3 * m->node_count * sizeof *x), *f = malloc(3 * m->node_count * sizeof *f);
	const double z_axis[3] = { 0, 0, 1 }, diagonal[3] = { 0.6, 0.8, 0.0 };
	struct { const double *axis; double angle; } cases[] = { { z_axis, M_PI / 2 }, { diagonal, M_PI } };
	const int modes[3] = { HSPH_FEM_ROTATION_ELEMENT, HSPH_FEM_ROTATION_VERTEX, HSPH_FEM_ROTATION_NONE };
	const char *names[3] = { "element", "vertex", "none" };
	for (size_t c = 0; c < 2; ++c) {
		double R[9];
		rotation(cases[c].axis, cases[c].angle, R);
		for (uint32_t i = 0; i < m->node_count; ++i) { // rotate about the beam's centre and shift it
			const double *p = m->x0 + 3 * (size_t)i;
			double d[3] = { p[0] - 0.05, p[1] - 0.01, p[2] - 0.01 };
			for (int r = 0; r < 3; ++r)
				x[3 * (size_t)i + r] = 0.3 + R[3 * r] * d[0] + R[3 * r + 1] * d[1] + R[3 * r + 2] * d[2];
		}
		for (int k = 0; k < 3; ++k) {
			m->params.rotation = modes[k];
			hsph__fem_rotations(m, x);
			hsph__fem_elastic_forces(m, x, m->rot, modes[k], NULL, f);
			double fmax = max_force(m, f);
			printf("rigid rotation %3.0f deg, %-7s: max |f| = %.3e N = %.2e E h^2\n", cases[c].angle * 180 / M_PI,
			       names[k], fmax, fmax / scale);
			if (modes[k] == HSPH_FEM_ROTATION_NONE)
				ck_assert_msg(fmax > 0.1 * scale, "plain linear FEM: %g N, expected ghost forces > 0.1 E h^2", fmax);
			else
				ck_assert_msg(fmax < 1e-12 * scale, "%s warping: %g N is not round-off (< 1e-12 E h^2 = %g N)", names[k],
				              fmax, 1e-12 * scale);
		}
	}
	free(x);
	free(f);
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);
}
END_TEST

// Mean y displacement of the nodes of the free end face (x = L), m.
static double tip_deflection(const fem_mesh *m, double L)
{
	double sum = 0.0;
	int count = 0;
	for (uint32_t i = 0; i < m->node_count; ++i)
		if (m->x0[3 * (size_t)i] > L - 1e-6) {
			sum += m->x[3 * (size_t)i + 1] - m->x0[3 * (size_t)i + 1];
			++count;
		}
	return sum / count;
}

// Static tip deflection of a clamped beam under gravity, by implicit Euler steps long enough
// (omega dt >> 1) that each step nearly reaches equilibrium; runs until the tip stops moving.
static double cantilever_deflection(uint32_t cells_along, uint32_t cells_across, int *steps, uint32_t *iterations)
{
	const float L = 0.2f, h = 0.02f;
	hsph_world *w = empty_world(-9.81f);
	hsph_mesh_data data = beam(L, h, cells_along, cells_across, cells_across);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.young = 3e8f;
	def.poisson = 0.0f; // Euler-Bernoulli has no lateral contraction
	def.density = 1000.0f;
	def.cg_tolerance = 1e-9f;
	def.cg_max_iterations = 20000;
	hsph_mesh_id id = add(w, &data, &def);
	clamp_x0(w, id);
	fem_mesh *m = mesh_of(w, id);
	double last = 0.0, tip = 0.0;
	*iterations = 0;
	for (*steps = 1; *steps <= 30; ++*steps) {
		test_step_ok(w, 0.1);
		tip = tip_deflection(m, L);
		*iterations += m->stats.cg_iterations;
		if (fabs(tip - last) < 1e-5 * fabs(tip))
			break;
		last = tip;
	}
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);
	return -tip;
}

START_TEST(test_cantilever_matches_euler_bernoulli)
{
	// delta = q L^4 / (8 E I), q = rho g h^2, I = h^4 / 12: delta = 3 rho g L^4 / (2 E h^2).
	const double L = 0.2, h = 0.02, E = 3e8, rho = 1000.0, g = 9.81;
	const double exact = 1.5 * rho * g * pow(L, 4) / (E * h * h);
	// Linear tetrahedra are too stiff in bending (the error falls as the mesh refines): 10 % needs
	// about 6 cells through the thickness.
	const uint32_t along[3] = { 20, 40, 60 }, across[3] = { 2, 4, 6 };
	int levels = (int)test_run_time(3.0, 2.0);
	double previous_error = INFINITY;
	for (int k = 0; k < levels; ++k) {
		int steps;
		uint32_t iterations;
		double delta = cantilever_deflection(along[k], across[k], &steps, &iterations);
		double error = fabs(delta - exact) / exact;
		printf("cantilever %2u x %u x %u cells (%5u tets): tip %.4e m, Euler-Bernoulli %.4e m, error %5.2f %% "
		       "(%d steps, %u CG iterations)\n",
		       along[k], across[k], across[k], 6 * along[k] * across[k] * across[k], delta, exact, 100.0 * error, steps,
		       iterations);
		ck_assert_msg(error < previous_error, "error %g did not fall below %g as the mesh refined", error,
		              previous_error);
		previous_error = error;
		if (k == 2)
			ck_assert_msg(error < 0.10, "tip deflection %g m is %.1f %% off %g m", delta, 100 * error, exact);
	}
}
END_TEST

START_TEST(test_soft_beam_large_deflection_is_stable)
{
	// E = 2e4 Pa: linear theory would put the tip two lengths down; at dt = 10 ms for 10 s.
	const float L = 0.1f, h = 0.02f;
	hsph_world *w = empty_world(-9.81f);
	hsph_mesh_data data = beam(L, h, 10, 2, 2);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.young = 2e4f;
	hsph_mesh_id id = add(w, &data, &def);
	clamp_x0(w, id);
	fem_mesh *m = mesh_of(w, id);
	const int steps = (int)test_run_time(1000, 100);
	double worst_volume = 0.0, lowest_tip = 0.0;
	uint32_t max_iterations = 0;
	for (int s = 0; s < steps; ++s) {
		test_step_ok(w, 0.01);
		hsph_mesh_stats st;
		ck_assert_int_eq(hsph_mesh_get_stats(w, id, &st, sizeof st), HSPH_OK);
		ck_assert_uint_eq(st.inverted_tets, 0);
		double dv = fabs(st.volume / st.rest_volume - 1.0);
		worst_volume = dv > worst_volume ? dv : worst_volume;
		max_iterations = st.cg_iterations > max_iterations ? st.cg_iterations : max_iterations;
		double tip = tip_deflection(m, L);
		lowest_tip = tip < lowest_tip ? tip : lowest_tip;
	}
	double final_tip = tip_deflection(m, L);
	printf("soft beam %d steps of 10 ms: tip %.4f m (lowest %.4f m) of L = %.2f m, worst volume change %.2f %%, "
	       "at most %u CG iterations\n",
	       steps, final_tip, lowest_tip, (double)L, 100 * worst_volume, max_iterations);
	ck_assert_msg(worst_volume < 0.05, "volume changed by %.2f %%", 100 * worst_volume);
	ck_assert_msg(lowest_tip < -0.2 * L, "tip %g m: not a large deflection", lowest_tip);
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);
}
END_TEST

// Total mechanical energy of a mesh without gravity, J.
static double energy(const fem_mesh *m)
{
	return m->stats.kinetic_energy + m->stats.elastic_energy;
}

// A clamped beam swinging in its first bending mode: velocity v_y = v0 phi(x / L), the
// Euler-Bernoulli mode shape (beta L = 1.8751).
static fem_mesh *swinging_beam(hsph_world *w, hsph_mesh_def *def, float L, double v0, hsph_mesh_data *data)
{
	hsph_mesh_id id = add(w, data, def);
	clamp_x0(w, id);
	fem_mesh *m = mesh_of(w, id);
	const double bl = 1.8751, sigma = 0.7341;
	for (uint32_t i = 0; i < m->node_count; ++i) {
		double s = bl * m->x0[3 * (size_t)i] / L;
		double phi = cosh(s) - cos(s) - sigma * (sinh(s) - sin(s));
		m->v[3 * (size_t)i + 1] = m->fixed[i] ? 0.0 : 0.5 * v0 * phi;
	}
	return m;
}

START_TEST(test_damped_oscillation_loses_energy_monotonically)
{
	// A clamped beam swinging in its first mode (Euler-Bernoulli period 0.32 s) with Rayleigh damping,
	// at dt = 1 ms so that it swings a few times before the damping has taken the energy: kinetic and
	// elastic energy trade places every quarter period, their sum must fall at every step.
	hsph_world *w = empty_world(0.0f);
	hsph_mesh_data data = beam(0.1f, 0.02f, 10, 2, 2);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.damping_mass = 0.5f;
	def.damping_stiffness = 0.001f;
	def.cg_tolerance = 1e-10f;
	fem_mesh *m = swinging_beam(w, &def, 0.1f, 0.2, &data);
	const double dt = 0.001;
	test_step_ok(w, dt);
	double first = energy(m), previous = first, last_v = 0.0;
	int steps = (int)test_run_time(1000, 200), swings = 0;
	for (int s = 0; s < steps; ++s) {
		test_step_ok(w, dt);
		double e = energy(m);
		ck_assert_msg(e <= previous * (1.0 + 1e-9), "step %d: energy rose from %.9g J to %.9g J", s, previous, e);
		previous = e;
		double v = m->v[3 * (size_t)(m->node_count - 1) + 1];
		swings += s > 0 && (v > 0.0) != (last_v > 0.0);
		last_v = v;
	}
	printf("damped oscillation (alpha 0.5 1/s, beta 0.001 s), %d steps of 1 ms: energy %.4e J -> %.4e J (%.3g), never "
	       "rising, %d sign changes of the tip velocity\n",
	       steps, first, previous, previous / first, swings);
	ck_assert_msg(swings >= (steps >= 1000 ? 5 : 1), "the beam did not oscillate (%d sign changes)", swings);
	// Rayleigh damping of the first mode (w ~ 30 1/s): energy falls as exp(-(alpha + beta w^2) t),
	// about exp(-1.4 t); after 1 s well below half (numerical damping adds to it).
	if (steps >= 1000)
		ck_assert_msg(previous < 0.5 * first, "damping removed too little: %g of %g J", previous, first);
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);
}
END_TEST

// Energy of an undamped swinging beam after `periods` of its first mode, relative to the start.
static double undamped_energy_ratio(double dt, double duration, double *max_ratio, double *period)
{
	hsph_world *w = empty_world(0.0f);
	hsph_mesh_data data = beam(0.1f, 0.02f, 5, 1, 1);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.damping_mass = 0.0f;
	def.damping_stiffness = 0.0f;
	def.cg_tolerance = 1e-10f;
	fem_mesh *m = swinging_beam(w, &def, 0.1f, 0.05, &data);
	double e0 = 0.0, peak = 0.0, last_tip_v = 0.0, first_crossing = -1.0, last_crossing = -1.0;
	int crossings = 0;
	long steps = lround(duration / dt);
	for (long s = 0; s < steps; ++s) {
		test_step_ok(w, dt);
		double e = energy(m);
		if (s == 0)
			e0 = e;
		peak = e > peak ? e : peak;
		// Period from the sign changes of the tip velocity.
		double tip_v = m->v[3 * (size_t)(m->node_count - 1) + 1];
		if (s > 0 && (tip_v > 0.0) != (last_tip_v > 0.0)) {
			if (first_crossing < 0.0)
				first_crossing = s * dt;
			last_crossing = s * dt;
			++crossings;
		}
		last_tip_v = tip_v;
	}
	*period = crossings > 1 ? 2.0 * (last_crossing - first_crossing) / (crossings - 1) : INFINITY;
	*max_ratio = peak / e0;
	double ratio = energy(m) / e0;
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);
	return ratio;
}

START_TEST(test_undamped_oscillation_keeps_its_energy)
{
	// Implicit Euler damps a mode of frequency w by (1 + w^2 dt^2)^-1 in energy per step, 2 pi w dt per
	// period: at the trainer's 10 ms the first mode of this beam (w ~ 140 1/s) is gone within a period.
	// The test takes dt = 2e-6 s (w dt = 2.2e-4, a loss of 0.14 % per period) and holds the energy to 3 % over
	// 10 periods.
	double peak, period;
	double at_10ms = undamped_energy_ratio(0.01, 0.5, &peak, &period);
	printf("undamped oscillation at dt = 10 ms: energy after 0.5 s is %.3g of the start (implicit Euler's "
	       "numerical damping)\n",
	       at_10ms);
	double dt = 2e-6, duration = test_run_time(0.7, 0.1);
	double ratio = undamped_energy_ratio(dt, duration, &peak, &period);
	printf("undamped oscillation at dt = %g s: period %.4f s, %.3g s = %.1f periods: energy %.4f of the start, "
	       "peak %.5f\n",
	       dt, period, duration, duration / period, ratio, peak);
	ck_assert_msg(fabs(ratio - 1.0) < 0.03, "energy ratio %g after %g s", ratio, duration);
	ck_assert_msg(peak < 1.005, "energy rose to %g of the start", peak);
}
END_TEST

static void momentum(const fem_mesh *m, double P[3], double *scale)
{
	P[0] = P[1] = P[2] = 0.0;
	*scale = 0.0;
	for (uint32_t i = 0; i < m->node_count; ++i)
		for (int a = 0; a < 3; ++a) {
			P[a] += m->mass[i] * m->v[3 * (size_t)i + a];
			*scale += m->mass[i] * fabs(m->v[3 * (size_t)i + a]);
		}
}

START_TEST(test_free_mesh_conserves_momentum)
{
	// No gravity, no fixed nodes, no mass damping (alpha M damps absolute velocity, i.e. momentum):
	// the internal forces of element rotations sum to zero, and so do the columns of K'.
	const int modes[2] = { HSPH_FEM_ROTATION_ELEMENT, HSPH_FEM_ROTATION_VERTEX };
	for (int k = 0; k < 2; ++k) {
		hsph_world *w = empty_world(0.0f);
		hsph_mesh_data data = beam(0.1f, 0.02f, 6, 2, 2);
		hsph_mesh_def def;
		hsph_mesh_def_init(&def, sizeof def);
		def.damping_mass = 0.0f;
		def.rotation = modes[k];
		def.cg_tolerance = 1e-12f;
		def.cg_max_iterations = 2000;
		fem_mesh *m = mesh_of(w, add(w, &data, &def));
		// A spin about z, a drift, and a twist that deforms it.
		for (uint32_t i = 0; i < m->node_count; ++i) {
			const double *p = m->x0 + 3 * (size_t)i;
			double *v = m->v + 3 * (size_t)i;
			v[0] = 0.1 - 5.0 * (p[1] - 0.01);
			v[1] = 5.0 * (p[0] - 0.05);
			v[2] = 20.0 * (p[0] - 0.05) * (p[1] - 0.01);
		}
		double P0[3], scale, P[3], drift = 0.0, scale_now;
		momentum(m, P0, &scale);
		for (int s = 0; s < 100; ++s) {
			test_step_ok(w, 0.01);
			momentum(m, P, &scale_now);
			for (int a = 0; a < 3; ++a)
				drift = fmax(drift, fabs(P[a] - P0[a]));
		}
		double total = sqrt(P0[0] * P0[0] + P0[1] * P0[1] + P0[2] * P0[2]);
		printf("momentum, %s rotations, 100 steps of 10 ms: largest change %.3e kg m/s of %.3e kg m/s "
		       "(sum m |v| = %.3e kg m/s)\n",
		       k == 0 ? "element" : "vertex", drift, total, scale);
		if (modes[k] == HSPH_FEM_ROTATION_ELEMENT) {
			ck_assert_msg(drift < 1e-9 * total, "momentum drifted by %g of %g kg m/s", drift, total);
		} else {
			// Per-vertex rotations leave ghost forces (PHYSICS.md): the R_i of neighbouring vertices
			// differ, so the warped forces no longer sum to zero, and the net force is of the order of
			// the elastic forces times those differences, which no analytic number bounds here. The
			// bound is a requirement instead: a free piece of tissue must not propel itself, so over
			// this 1 s run the momentum may change by at most 1e-4 of the test's momentum scale
			// sum m |v| = 9.6e-3 kg m/s (the centre of mass gains at most 1e-4 of the mean node speed,
			// 0.23 m/s here: about 20 um/s). Measured: 6.6e-6 of it (6.4e-8 kg m/s, as in docs/fem.md).
			ck_assert_msg(drift < 1e-4 * scale,
			              "vertex rotations: momentum drifted by %g kg m/s, %g of sum m |v| = %g kg m/s", drift,
			              drift / scale, scale);
		}
		hsph_mesh_data_free(&data);
		hsph_world_destroy(w);
	}
}
END_TEST

// hsph_mesh_def.step_interval: a free mesh stepped every 4 world steps under a host force that
// changes every world step. Between its steps it does not move; at each of them its momentum is the
// impulse of all the forces so far, sum F_k dt (element rotations conserve momentum exactly, so
// nothing else changes it), as it is when the mesh steps with every world step.
START_TEST(test_step_interval_keeps_the_impulse)
{
	hsph_world *w = empty_world(0.0f);
	hsph_mesh_data data = beam(0.1f, 0.02f, 6, 2, 2);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.damping_mass = 0.0f;
	def.cg_tolerance = 1e-12f;
	def.cg_max_iterations = 2000;
	const double dt = 1e-3;
	def.step_interval = 4e-3f; // 4 world steps
	hsph_mesh_id id = add(w, &data, &def);
	fem_mesh *m = mesh_of(w, id);
	const size_t n3 = 3 * (size_t)m->node_count;
	double *held = malloc(n3 * sizeof *held);
	ck_assert_ptr_nonnull(held);
	memcpy(held, m->x, n3 * sizeof *held);
	double J[3] = { 0.0, 0.0, 0.0 }, worst = 0.0, scale;
	int mesh_steps = 0;
	const uint32_t node = 5;
	for (int k = 1; k <= 40; ++k) {
		const float F[3] = { 0.3f + 0.1f * (float)k, -0.2f, 0.05f * (float)(k % 7) }; // N
		ck_assert_int_eq(hsph_mesh_add_node_forces(w, id, 1, &node, F), HSPH_OK);
		for (int a = 0; a < 3; ++a)
			J[a] += (double)F[a] * dt;
		test_step_ok(w, dt);
		if (k % 4 != 0) {
			ck_assert_msg(memcmp(held, m->x, n3 * sizeof *held) == 0, "the mesh moved at world step %d", k);
			continue;
		}
		ck_assert_msg(memcmp(held, m->x, n3 * sizeof *held) != 0, "the mesh did not step at world step %d", k);
		memcpy(held, m->x, n3 * sizeof *held);
		++mesh_steps;
		double P[3];
		momentum(m, P, &scale);
		for (int a = 0; a < 3; ++a)
			worst = fmax(worst, fabs(P[a] - J[a]));
	}
	double Jn = sqrt(J[0] * J[0] + J[1] * J[1] + J[2] * J[2]);
	printf("step interval 4 ms, world steps of 1 ms: %d mesh steps; momentum - impulse at most %.3e of %.3e kg m/s\n",
	       mesh_steps, worst, Jn);
	ck_assert_int_eq(mesh_steps, 10);
	ck_assert_msg(worst < 1e-9 * Jn, "momentum differs from the impulse by %g kg m/s (impulse %g kg m/s)", worst, Jn);
	free(held);
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_fixed_nodes_follow_their_targets)
{
	hsph_world *w = empty_world(-9.81f);
	hsph_mesh_data data = beam(0.1f, 0.02f, 5, 1, 1);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	hsph_mesh_id id = add(w, &data, &def);
	clamp_x0(w, id);
	hsph_mesh_view view;
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &view, sizeof view), HSPH_OK);
	uint32_t dragged[8];
	float to[24];
	size_t n = 0;
	for (uint32_t i = 0; i < view.node_count; ++i)
		if (view.fixed[i]) {
			dragged[n] = i;
			for (int a = 0; a < 3; ++a)
				to[3 * n + a] = view.positions[3 * i + a] + (a == 1 ? 0.005f : 0.0f);
			++n;
		}
	ck_assert_uint_eq(n, 4);
	ck_assert_int_eq(hsph_mesh_move_fixed_nodes(w, id, n, dragged, to), HSPH_OK);
	test_step_ok(w, 0.01);
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &view, sizeof view), HSPH_OK);
	for (size_t k = 0; k < n; ++k) {
		const uint32_t i = dragged[k];
		ck_assert_float_eq(view.positions[3 * i + 1], to[3 * k + 1]);
		ck_assert_float_eq_tol(view.velocities[3 * i + 1], 0.5f, 1e-4f); // 5 mm in 10 ms
	}
	test_step_ok(w, 0.01);
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &view, sizeof view), HSPH_OK);
	ck_assert_float_eq(view.velocities[3 * dragged[0] + 1], 0.0f); // resting at the target
	// Free nodes cannot be moved, and moving one is refused naming it.
	uint32_t free_node = (uint32_t)view.node_count - 1;
	ck_assert_int_eq(hsph_mesh_move_fixed_nodes(w, id, 1, &free_node, to), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "is not fixed"));
	// Freeing them again.
	const float lo[3] = { -1, -1, -1 }, hi[3] = { 1, 1, 1 };
	size_t changed = 0;
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(w, id, lo, hi, 0, &changed), HSPH_OK);
	ck_assert_uint_eq(changed, 4);
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);
}
END_TEST

// hsph_mesh_def.rigid: every node fixed from the start, no FEM (no rotations, factor or CG: 0
// iterations, 0 ms), unmoved under gravity and host forces; a host may move it as a kinematic body
// (the nodes reach their targets, v = (target - x) / dt, then rest again); its nodes cannot be freed
// and rigid must be 0 or 1.
START_TEST(test_rigid_mesh_is_held_without_fem)
{
	hsph_world *w = empty_world(-9.81f);
	hsph_mesh_data data = beam(0.1f, 0.02f, 5, 1, 1);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	ck_assert_int_eq(def.rigid, 0);
	def.rigid = 2;
	def.node_count = data.node_count;
	def.nodes = data.nodes;
	def.tet_count = data.tet_count;
	def.tets = data.tets;
	hsph_mesh_id id;
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "rigid = 2"));
	def.rigid = 1;
	id = add(w, &data, &def);
	fem_mesh *m = mesh_of(w, id);
	hsph_mesh_view view;
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &view, sizeof view), HSPH_OK);
	for (size_t i = 0; i < view.node_count; ++i)
		ck_assert_uint_eq(view.fixed[i], 1);
	const size_t n3 = 3 * view.node_count;
	uint32_t *all = malloc(view.node_count * sizeof *all);
	float *push = malloc(n3 * sizeof *push), *to = malloc(n3 * sizeof *to);
	for (size_t i = 0; i < view.node_count; ++i) {
		all[i] = (uint32_t)i;
		for (int a = 0; a < 3; ++a) {
			push[3 * i + (size_t)a] = a == 1 ? 5.0f : 0.0f;                                // N, upwards
			to[3 * i + (size_t)a] = view.rest_positions[3 * i + (size_t)a] + (a == 0 ? 0.002f : 0.0f); // 2 mm along x
		}
	}
	for (int s = 0; s < 5; ++s) {
		ck_assert_int_eq(hsph_mesh_add_node_forces(w, id, view.node_count, all, push), HSPH_OK);
		test_step_ok(w, 0.01);
		ck_assert_int_eq(hsph_mesh_get_view(w, id, &view, sizeof view), HSPH_OK);
		ck_assert_int_eq(memcmp(view.positions, view.rest_positions, n3 * sizeof(float)), 0);
		hsph_mesh_stats st;
		ck_assert_int_eq(hsph_mesh_get_stats(w, id, &st, sizeof st), HSPH_OK);
		ck_assert_uint_eq(st.cg_iterations, 0);
		ck_assert(st.rotation_ms == 0.0 && st.assembly_ms == 0.0 && st.solve_ms == 0.0);
	}
	ck_assert_uint_eq(m->step_count, 0);       // unmoved: the coupling keeps its pseudo-particles
	ck_assert_uint_eq(m->factor.count, 0);     // never factored: no FEM
	// A kinematic move.
	ck_assert_int_eq(hsph_mesh_move_fixed_nodes(w, id, view.node_count, all, to), HSPH_OK);
	test_step_ok(w, 0.01);
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &view, sizeof view), HSPH_OK);
	ck_assert_int_eq(memcmp(view.positions, to, n3 * sizeof(float)), 0);
	for (size_t i = 0; i < view.node_count; ++i)
		ck_assert_float_eq_tol(view.velocities[3 * i], 0.2f, 1e-4f); // 2 mm in 10 ms
	ck_assert_uint_eq(m->step_count, 1);
	test_step_ok(w, 0.01);
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &view, sizeof view), HSPH_OK);
	ck_assert_int_eq(memcmp(view.positions, to, n3 * sizeof(float)), 0);
	for (size_t k = 0; k < n3; ++k)
		ck_assert(view.velocities[k] == 0.0f); // at rest again
	ck_assert_uint_eq(m->step_count, 2);
	const float lo[3] = { -1, -1, -1 }, hi[3] = { 1, 1, 1 };
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(w, id, lo, hi, 0, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "is rigid"));
	free(all);
	free(push);
	free(to);
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_add_mesh_refuses_bad_input)
{
	hsph_world *w = empty_world(-9.81f);
	const float nodes[15] = { 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1 };
	uint32_t tets[8] = { 0, 1, 2, 3, 1, 3, 2, 4 };
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.name = "tissue";
	def.node_count = 5;
	def.nodes = nodes;
	def.tet_count = 2;
	def.tets = tets;
	hsph_mesh_id id;
	// tet 1 = (1 3 2 4) is negatively oriented.
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "tetrahedron 1"));
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "inverted"));
	ck_assert_uint_eq(id.index, 0);
	tets[5] = 2, tets[6] = 3; // (1 2 3 4): positive
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_OK);
	ck_assert_uint_eq(id.index, 1);

	def.name = "other";
	tets[7] = 7; // out of range
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "tetrahedron 1: node 7 is out of range"));
	tets[7] = 3; // repeated node
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "uses node 3 twice"));
	float flat[15];
	memcpy(flat, nodes, sizeof flat);
	flat[14] = 0.0f, flat[11] = 0.0f, flat[9] = 0.5f; // node 3 into the plane z = 0: tet 0 is flat
	tets[7] = 4;
	def.nodes = flat;
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "tetrahedron 0"));
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "degenerate"));
	def.nodes = nodes;
	def.tets = NULL;
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	def.tets = tets;
	def.node_count = 6; // node 5 is in no tetrahedron
	const float six[18] = { 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2 };
	def.nodes = six;
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "node 5 belongs to no tetrahedron"));
	def.node_count = 5;
	def.nodes = nodes;
	uint32_t twice[8] = { 0, 1, 2, 3, 0, 1, 2, 3 }; // the same tet twice: overlapping
	def.tets = twice;
	def.node_count = 4;
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "do not form a solid"));
	def.node_count = 5;
	def.tets = tets;
	def.name = "tissue"; // taken
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	def.name = "bad/name";
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	def.name = "other";
	def.poisson = 0.5f;
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "poisson"));
	def.poisson = 0.45f;
	def.young = NAN;
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	def.young = 1e5f;
	def.step_interval = -1e-3f;
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "step_interval = -0.001 s"));
	def.step_interval = 0.0f;
	def.rotation = 7;
	ck_assert_int_eq(hsph_world_add_mesh(w, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_add_mesh(w, NULL, &id), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_mesh_def raw;
	memset(&raw, 0, sizeof raw); // never initialised
	ck_assert_int_eq(hsph_world_add_mesh(w, &raw, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_add_mesh(NULL, &def, &id), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_uint_eq(hsph_world_mesh_count(w), 1);

	// Ids: a zero id, one past the end and one of another world are refused.
	hsph_mesh_view view;
	hsph_mesh_id none = { 0, 0 }, past = { 2, id.generation };
	hsph_mesh_id good = hsph_world_mesh_at(w, 0);
	ck_assert_int_eq(hsph_mesh_get_view(w, good, &view, sizeof view), HSPH_OK);
	ck_assert_str_eq(view.name, "tissue");
	ck_assert_uint_eq(view.triangle_count, 6);
	ck_assert_int_eq(hsph_mesh_get_view(w, none, &view, sizeof view), HSPH_ERROR_NOT_FOUND);
	ck_assert_int_eq(hsph_mesh_get_view(w, past, &view, sizeof view), HSPH_ERROR_NOT_FOUND);
	hsph_world *other = empty_world(0.0f);
	ck_assert_int_eq(hsph_mesh_get_view(other, good, &view, sizeof view), HSPH_ERROR_NOT_FOUND);
	const uint32_t node = 9;
	const float force[3] = { 1, 0, 0 };
	ck_assert_int_eq(hsph_mesh_add_node_forces(w, good, 1, &node, force), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "node 9 is out of range"));
	const float bad_force[3] = { NAN, 0, 0 };
	const uint32_t node0 = 0;
	ck_assert_int_eq(hsph_mesh_add_node_forces(w, good, 1, &node0, bad_force), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_mesh_def p;
	hsph_mesh_def_init(&p, sizeof p);
	p.density = -1.0f;
	ck_assert_int_eq(hsph_mesh_set_parameters(w, good, &p), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_nonnull(strstr(hsph_world_last_error(w), "density"));
	p.density = 2000.0f;
	ck_assert_int_eq(hsph_mesh_set_parameters(w, good, &p), HSPH_OK);
	ck_assert_double_eq_tol(mesh_of(w, good)->total_mass, 2000.0 * (1.0 / 6 + 1.0 / 3), 1e-9);
	// An older, shorter view struct gets only its own bytes.
	size_t short_size = offsetof(hsph_mesh_view, tet_count);
	memset(&view, 0xcd, sizeof view);
	ck_assert_int_eq(hsph_mesh_get_view(w, good, &view, short_size), HSPH_OK);
	ck_assert_uint_eq(view.node_count, 5);
	ck_assert_uint_eq(((const unsigned char *)&view)[short_size], 0xcd);
	hsph_world_destroy(other);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_failed_step_names_mesh_and_element)
{
	// A force of 1 MN on one node of a soft beam crushes its elements in one step.
	hsph_world *w = empty_world(0.0f);
	hsph_mesh_data data = beam(0.1f, 0.02f, 5, 1, 1);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.name = "liver";
	def.young = 2e4f;
	hsph_mesh_id id = add(w, &data, &def);
	clamp_x0(w, id);
	hsph_mesh_view view;
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &view, sizeof view), HSPH_OK);
	float before[3];
	const uint32_t node = (uint32_t)view.node_count - 1;
	memcpy(before, view.positions + 3 * node, sizeof before);
	const float force[3] = { -1e6f, 0.0f, 0.0f };
	ck_assert_int_eq(hsph_mesh_add_node_forces(w, id, 1, &node, force), HSPH_OK);
	hsph_result r = hsph_world_step(w, 0.01);
	const char *msg = hsph_world_last_error(w);
	printf("failed step: %s: %s\n", hsph_result_string(r), msg);
	ck_assert_int_eq(r, HSPH_ERROR_UNSTABLE);
	ck_assert_ptr_nonnull(strstr(msg, "mesh liver"));
	ck_assert_ptr_nonnull(strstr(msg, "tetrahedr"));
	ck_assert_int_eq(hsph_mesh_get_view(w, id, &view, sizeof view), HSPH_OK);
	ck_assert(memcmp(before, view.positions + 3 * node, sizeof before) == 0); // nothing moved
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);
}
END_TEST

// Hash of the positions of every mesh after `steps` steps of the vessel scene.
static uint64_t vessel_hash(int threads, int steps)
{
	hsph_world *w = test_world_from_scene("vessel.ini", NULL);
	ck_assert_int_eq(hsph_world_set_num_threads(w, threads), HSPH_OK);
	for (int s = 0; s < steps; ++s)
		test_step_ok(w, 0.01);
	uint64_t h = 1469598103934665603ull;
	for (size_t k = 0; k < hsph_world_mesh_count(w); ++k) {
		hsph_mesh_view v;
		ck_assert_int_eq(hsph_mesh_get_view(w, hsph_world_mesh_at(w, k), &v, sizeof v), HSPH_OK);
		const unsigned char *b = (const unsigned char *)v.positions;
		for (size_t i = 0; i < 3 * v.node_count * sizeof(float); ++i)
			h = (h ^ b[i]) * 1099511628211ull;
	}
	hsph_world_destroy(w);
	return h;
}

START_TEST(test_meshes_are_deterministic_across_thread_counts)
{
	uint64_t one = vessel_hash(1, 50), two = vessel_hash(2, 50);
	ck_assert_msg(one == two, "1 thread %016llx, 2 threads %016llx", (unsigned long long)one, (unsigned long long)two);
}
END_TEST

// Tip deflection (m) of a clamped beam after being pushed down for 1 s and released for 3 s.
static double deflection_after_release(float yield, float creep, float max, double *loaded)
{
	hsph_world *w = empty_world(0.0f);
	hsph_mesh_data data = beam(0.1f, 0.02f, 10, 2, 2);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.young = 2e4f;
	def.damping_mass = 2.0f;
	def.plastic_yield = yield;
	def.plastic_creep = creep;
	def.plastic_max = max;
	hsph_mesh_id id = add(w, &data, &def);
	clamp_x0(w, id);
	fem_mesh *m = mesh_of(w, id);
	uint32_t tip[16];
	float push[48];
	size_t n = 0;
	for (uint32_t i = 0; i < m->node_count && n < 16; ++i)
		if (m->x0[3 * (size_t)i] > 0.1 - 1e-6) {
			tip[n] = i;
			push[3 * n] = 0.0f, push[3 * n + 1] = -0.02f, push[3 * n + 2] = 0.0f; // N
			++n;
		}
	for (int s = 0; s < 400; ++s) {
		if (s < 100)
			ck_assert_int_eq(hsph_mesh_add_node_forces(w, id, n, tip, push), HSPH_OK);
		test_step_ok(w, 0.01);
		if (s == 99)
			*loaded = tip_deflection(m, 0.1);
	}
	double after = tip_deflection(m, 0.1);
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);
	return after;
}

START_TEST(test_plasticity_keeps_a_permanent_set)
{
	// Mueller & Gross 2004: strain above the yield creeps into the plastic strain, so a beam bent
	// past its yield stays bent when let go; an elastic one springs back.
	double loaded_elastic, loaded_plastic;
	double elastic = deflection_after_release(0.0f, 0.0f, 0.0f, &loaded_elastic);
	double plastic = deflection_after_release(0.01f, 5.0f, 0.5f, &loaded_plastic);
	printf("plasticity: tip under load %.4f m (elastic) / %.4f m (plastic); 3 s after release %.2e m / %.4f m\n",
	       loaded_elastic, loaded_plastic, elastic, plastic);
	ck_assert_msg(fabs(elastic) < 0.01 * fabs(loaded_elastic), "elastic beam kept %g m of %g m", elastic,
	              loaded_elastic);
	ck_assert_msg(plastic < 0.3 * loaded_plastic, "plastic beam kept only %g m of %g m", plastic, loaded_plastic);
}
END_TEST

// The vessel of scenes/vessel_flow.ini (12 x 8 x 1 cells, E = 50 kPa, both end rings held) at its
// haptic step of 1 ms, loaded as the blood loads it: a pressure of ~1 kPa on the inner wall, pulsing
// with the heart beat and uneven from node to node and step to step as the pseudo-particles' forces are.
typedef struct pulsed_vessel {
	hsph_world *w;
	hsph_mesh_id id;
	fem_mesh *m;
	uint32_t inner[512];
	float normal[3 * 512];
	size_t inner_count;
	uint32_t noise;
} pulsed_vessel;

static void pulsed_vessel_make(pulsed_vessel *pv, int rotation)
{
	memset(pv, 0, sizeof *pv);
	pv->w = empty_world(-9.81f);
	hsph_tube_mesh_params tube = { { 0.0f, 0.005f, 0.005f }, 0.003f, 0.0015f, 0.024f, 12, 8, 1 };
	hsph_mesh_data data;
	char error[256];
	ck_assert_msg(hsph_mesh_generate_tube(&tube, &data, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.young = 5e4f;
	def.rotation = rotation;
	pv->id = add(pv->w, &data, &def);
	hsph_mesh_data_free(&data);
	const float lo0[3] = { -1, -1, -1 }, hi0[3] = { 0.0001f, 1, 1 }, lo1[3] = { 0.0239f, -1, -1 }, hi1[3] = { 1, 1, 1 };
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(pv->w, pv->id, lo0, hi0, 1, NULL), HSPH_OK);
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(pv->w, pv->id, lo1, hi1, 1, NULL), HSPH_OK);
	pv->m = mesh_of(pv->w, pv->id);
	for (uint32_t i = 0; i < pv->m->node_count; ++i) {
		const double *p = pv->m->x0 + 3 * (size_t)i;
		double y = p[1] - 0.005, z = p[2] - 0.005, r = sqrt(y * y + z * z);
		if (r < 0.0031 && pv->inner_count < 512) {
			pv->inner[pv->inner_count] = i;
			pv->normal[3 * pv->inner_count + 1] = (float)(y / r);
			pv->normal[3 * pv->inner_count + 2] = (float)(z / r);
			pv->inner_count++;
		}
	}
	ck_assert_uint_eq(pv->inner_count, 12 * 9); // the inner ring of every cross-section
	pv->noise = 12345u;
}

// One world step of dt under the pulsing pressure at time t.
static void pulsed_vessel_step(pulsed_vessel *pv, double t, double dt)
{
	// 1 kPa +- 50 % at 72 beats/min, on the node's share of the inner wall (2 pi r L / 108), +- 20 %.
	const double area = 2.0 * M_PI * 0.003 * 0.024 / 108.0, pressure = 1e3 * (1.0 + 0.5 * sin(2.0 * M_PI * 1.2 * t));
	float force[3 * 512];
	for (size_t k = 0; k < pv->inner_count; ++k) {
		pv->noise = pv->noise * 1664525u + 1013904223u;
		double uneven = 1.0 + 0.4 * ((double)(pv->noise >> 8) / 16777216.0 - 0.5);
		for (int a = 0; a < 3; ++a)
			force[3 * k + a] = (float)(pressure * area * uneven * pv->normal[3 * k + a]);
	}
	ck_assert_int_eq(hsph_mesh_add_node_forces(pv->w, pv->id, pv->inner_count, pv->inner, force), HSPH_OK);
	test_step_ok(pv->w, dt);
}

// The implicit Euler system of the mesh's next step of dt, as solve_mesh builds it (fem.c), with the
// free nodes' warm start v and the fixed nodes' prescribed velocity (0: they stay) in m->v_new.
static void build_system(fem_mesh *m, double dt)
{
	hsph__fem_rotations(m, m->x);
	hsph__fem_elastic_forces(m, m->x, m->rot, m->params.rotation, NULL, m->force);
	hsph__fem_assemble(m, m->rot, m->params.rotation, dt);
	for (size_t k = 0; k < 3 * (size_t)m->node_count; ++k) {
		double load = (k % 3 == 1 ? -9.81 : 0.0) * m->mass[k / 3];
		m->rhs[k] = m->mass[k / 3] * m->v[k] + dt * (m->force[k] + load);
		m->v_new[k] = m->fixed[k / 3] ? 0.0 : m->v[k];
	}
}

// |b - A v| over the free nodes relative to |b| there (the fixed nodes' velocities are 0).
static double true_residual(fem_mesh *m, const double *v)
{
	const size_t n = 3 * (size_t)m->node_count;
	double *Av = malloc(n * sizeof *Av), rr = 0.0, bb = 0.0;
	hsph__fem_multiply(&m->K, v, Av);
	for (size_t k = 0; k < n; ++k)
		if (!m->fixed[k / 3]) {
			rr += (m->rhs[k] - Av[k]) * (m->rhs[k] - Av[k]);
			bb += m->rhs[k] * m->rhs[k];
		}
	free(Av);
	return sqrt(rr / bb);
}

START_TEST(test_warped_factor_converges_in_few_iterations)
{
	// P = R A0^-1 R^T (fem_factor.c). In vertex and plain mode A = R A0 R^T exactly, so P A = I and CG
	// stops after one iteration. In element mode P A = I + E, with E of the order of the spread of the
	// element rotations around a node theta, here ~1e-2 rad at most (the hoop strain p r / (E t) = 4 %
	// bulges the wall by ~0.1 mm over its 12 mm half-length): kappa(P A) <= (1 + 2 theta) / (1 - 2 theta),
	// so CG gains about two digits an iteration, and the 1e-4 tolerance takes ~3 (with CG's factor 2 of
	// its bound); 8 leaves room.
	// Block Jacobi needs ~100: kappa ~ dt beta |K| / m ~ 1e4 at dt = 1 ms.
	const int modes[3] = { HSPH_FEM_ROTATION_ELEMENT, HSPH_FEM_ROTATION_VERTEX, HSPH_FEM_ROTATION_NONE };
	const char *names[3] = { "element", "vertex", "none" };
	const uint32_t most[3] = { 8, 1, 1 };
	const double dt = 0.001;
	for (int mode = 0; mode < 3; ++mode) {
		pulsed_vessel pv;
		pulsed_vessel_make(&pv, modes[mode]);
		fem_mesh *m = pv.m;
		uint32_t worst = 0, total = 0;
		for (int s = 0; s < 200; ++s) {
			pulsed_vessel_step(&pv, s * dt, dt);
			worst = m->stats.cg_iterations > worst ? m->stats.cg_iterations : worst;
			total += m->stats.cg_iterations;
		}
		ck_assert_uint_eq(m->factor.state, FEM_FACTOR_READY);
		ck_assert_uint_eq(m->factor.count, 1); // dt, the material and the fixed set never changed

		// The next step's system, solved from the same warm start by the factor, block Jacobi and plain CG.
		const size_t n = 3 * (size_t)m->node_count;
		double *v_factor = malloc(n * sizeof *v_factor), *v_tight = malloc(n * sizeof *v_tight), residual;
		build_system(m, dt);
		uint32_t it_factor = hsph__fem_solve(m, m->rot, modes[mode], m->v_new, 0.0, &residual);
		memcpy(v_factor, m->v_new, n * sizeof *v_factor);
		double r_factor = true_residual(m, v_factor);
		m->precond = FEM_PRECOND_BLOCK_JACOBI;
		build_system(m, dt);
		uint32_t it_jacobi = hsph__fem_solve(m, m->rot, modes[mode], m->v_new, 0.0, &residual);
		double r_jacobi = true_residual(m, m->v_new), size = 0.0, jacobi_diff = 0.0, diff = 0.0;
		for (size_t k = 0; k < n; ++k) {
			size = fmax(size, fabs(v_factor[k]));
			jacobi_diff = fmax(jacobi_diff, fabs(v_factor[k] - m->v_new[k]));
		}
		m->params.cg_tolerance = 1e-12;
		m->params.cg_max_iterations = 100000;
		m->precond = FEM_PRECOND_FACTORED;
		build_system(m, dt);
		uint32_t it_tight = hsph__fem_solve(m, m->rot, modes[mode], m->v_new, 0.0, &residual);
		memcpy(v_tight, m->v_new, n * sizeof *v_tight);
		m->precond = FEM_PRECOND_NONE;
		build_system(m, dt);
		uint32_t it_plain = hsph__fem_solve(m, m->rot, modes[mode], m->v_new, 0.0, &residual);
		for (size_t k = 0; k < n; ++k)
			diff = fmax(diff, fabs(v_tight[k] - m->v_new[k]));
		printf("warped factor, %-7s rotations, 200 steps of 1 ms: CG iterations at most %u (mean %.2f); next "
		       "step to 1e-4: factor %u (residual %.1e), block Jacobi %u (%.1e, |dv| %.1e); to 1e-12: factor %u, "
		       "unpreconditioned %u, |dv| %.1e of %.1e m/s\n",
		       names[mode], worst, total / 200.0, it_factor, r_factor, it_jacobi, r_jacobi, jacobi_diff, it_tight,
		       it_plain, diff, size);
		ck_assert_msg(worst <= most[mode], "%s: %u CG iterations in a step, expected at most %u", names[mode], worst,
		              most[mode]);
		ck_assert_msg(it_jacobi > 10 * most[mode], "%s: block Jacobi took only %u iterations", names[mode],
		              it_jacobi);
		// Converged within the tolerance (the true residual, not CG's recurrence), as block Jacobi is, and
		// to the solution unpreconditioned CG finds when both are driven to round-off.
		ck_assert_msg(r_factor <= 1e-4 && r_jacobi <= 1e-4, "%s: residuals %g (factor), %g (Jacobi) above 1e-4",
		              names[mode], r_factor, r_jacobi);
		ck_assert_msg(diff <= 1e-8 * size, "%s: factored and plain CG differ by %g m/s (of %g)", names[mode], diff,
		              size);
		free(v_factor);
		free(v_tight);
		hsph_world_destroy(pv.w);
	}
}
END_TEST

START_TEST(test_factor_follows_dt_material_and_fixed_nodes)
{
	// The factor is of the rest system for one dt, material and fixed set: each change refactors it (a
	// stale one would still converge, slower), a small drift of dt does not.
	pulsed_vessel pv;
	pulsed_vessel_make(&pv, HSPH_FEM_ROTATION_ELEMENT);
	fem_mesh *m = pv.m;
	double t = 0.0;
	pulsed_vessel_step(&pv, t, 0.001);
	ck_assert_uint_eq(m->factor.count, 1);
	uint32_t free_rows = m->factor.n;
	pulsed_vessel_step(&pv, t += 0.001, 0.00105); // 5 %: kept
	ck_assert_uint_eq(m->factor.count, 1);
	pulsed_vessel_step(&pv, t += 0.00105, 0.0005); // half: refactored
	ck_assert_uint_eq(m->factor.count, 2);
	ck_assert_uint_le(m->stats.cg_iterations, 8);
	// A middle ring held as well (a clamp): fewer free rows, and they stay put.
	const float lo[3] = { 0.0119f, -1, -1 }, hi[3] = { 0.0121f, 1, 1 };
	size_t clamped = 0;
	ck_assert_int_eq(hsph_mesh_fix_nodes_in_box(pv.w, pv.id, lo, hi, 1, &clamped), HSPH_OK);
	ck_assert_uint_eq(clamped, 24);
	double held[3 * 24];
	size_t h = 0;
	for (uint32_t i = 0; i < m->node_count; ++i)
		if (fabs(m->x0[3 * (size_t)i] - 0.012) < 1e-4)
			for (int a = 0; a < 3; ++a)
				held[h++] = m->x[3 * (size_t)i + a];
	pulsed_vessel_step(&pv, t += 0.0005, 0.0005);
	ck_assert_uint_eq(m->factor.count, 3);
	ck_assert_uint_eq(m->factor.n, free_rows - 3 * 24);
	ck_assert_uint_le(m->stats.cg_iterations, 8);
	h = 0;
	for (uint32_t i = 0; i < m->node_count; ++i)
		if (fabs(m->x0[3 * (size_t)i] - 0.012) < 1e-4)
			for (int a = 0; a < 3; ++a, ++h)
				ck_assert_msg(m->x[3 * (size_t)i + a] == held[h], "clamped node %u moved", i);
	// A stiffer wall.
	hsph_mesh_def def;
	hsph_mesh_def_init(&def, sizeof def);
	def.young = 1e5f;
	ck_assert_int_eq(hsph_mesh_set_parameters(pv.w, pv.id, &def), HSPH_OK);
	pulsed_vessel_step(&pv, t += 0.0005, 0.0005);
	ck_assert_uint_eq(m->factor.count, 4);
	ck_assert_uint_le(m->stats.cg_iterations, 8);
	hsph_world_destroy(pv.w);
}
END_TEST

// One case per test, so that `check_hemosph fem NAME` runs one of them.
static void add_case(Suite *s, const char *name, const TTest *test)
{
	TCase *tc = tcase_create(name);
	tcase_set_timeout(tc, 300);
	tcase_add_test(tc, test);
	suite_add_tcase(s, tc);
}

Suite *fem_suite(void)
{
	Suite *s = suite_create("fem");
	add_case(s, "rigid_rotation", test_rigid_rotation_has_no_elastic_force);
	add_case(s, "cantilever", test_cantilever_matches_euler_bernoulli);
	add_case(s, "large_deflection", test_soft_beam_large_deflection_is_stable);
	add_case(s, "damped", test_damped_oscillation_loses_energy_monotonically);
	add_case(s, "undamped", test_undamped_oscillation_keeps_its_energy);
	add_case(s, "momentum", test_free_mesh_conserves_momentum);
	add_case(s, "step_interval", test_step_interval_keeps_the_impulse);
	add_case(s, "fixed_nodes", test_fixed_nodes_follow_their_targets);
	add_case(s, "rigid", test_rigid_mesh_is_held_without_fem);
	add_case(s, "bad_input", test_add_mesh_refuses_bad_input);
	add_case(s, "failed_step", test_failed_step_names_mesh_and_element);
	add_case(s, "threads", test_meshes_are_deterministic_across_thread_counts);
	add_case(s, "plasticity", test_plasticity_keeps_a_permanent_set);
	add_case(s, "warped_factor", test_warped_factor_converges_in_few_iterations);
	add_case(s, "factor_refresh", test_factor_follows_dt_material_and_fixed_nodes);
	return s;
}
