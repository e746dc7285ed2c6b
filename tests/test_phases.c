// Several liquids in one world (hsph_world_add_phase): the number-density form of the density and
// force passes (sph_density.c, sph_forces.c) against exact lattice densities, momentum conservation
// and a stratified hydrostatic column.
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/host.h"
#include "fluid/neighbours.h"
#include "suites.h"
#include "test_util.h"
#include "world/world.h"

static hsph_world *make_world(float gravity_y, float viscosity, const float domain_max[3])
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.01f;
	def.rest_density = 1000.0f;
	def.stiffness = 1000.0f;
	def.viscosity = viscosity;
	def.surface_tension = 0.0f;
	def.gravity[1] = gravity_y;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = domain_max[a];
	def.num_threads = 2;
	hsph_world *w = NULL;
	char error[512];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	return w;
}

static uint32_t add_phase(hsph_world *w, float rest_density, float viscosity)
{
	hsph_phase_def p;
	hsph_phase_def_init(&p, sizeof p);
	p.name = "test";
	p.rest_density = rest_density;
	p.viscosity = viscosity;
	uint32_t index = 0;
	ck_assert_msg(hsph_world_add_phase(w, &p, &index) == HSPH_OK, "%s", hsph_world_last_error(w));
	return index;
}

static void add_block(hsph_world *w, float x0, float x1, float y0, float y1, float z1, uint32_t phase)
{
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.min[0] = x0, b.max[0] = x1;
	b.min[1] = y0, b.max[1] = y1;
	b.max[2] = z1;
	b.phase = phase;
	ck_assert_msg(hsph_world_add_block(w, &b, NULL) == HSPH_OK, "%s", hsph_world_last_error(w));
}

// Two lattices of rest density 1000 and 500 side by side, touching: every particle away from the
// free faces rests at its own phase's density, including those within h of the interface, where a
// single-mass sum (eq. 2 with m_j of the neighbours) reads about 11 % off.
START_TEST(test_lattice_rests_at_each_density)
{
	const float box[3] = { 0.2f, 0.2f, 0.2f };
	hsph_world *w = make_world(0.0f, 0.001f, box);
	uint32_t light = add_phase(w, 500.0f, 0.001f);
	add_block(w, 0.0f, 0.1f, 0.0f, 0.1f, 0.1f, 0);
	add_block(w, 0.1f, 0.2f, 0.0f, 0.1f, 0.1f, light);
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
	const particle_store *ps = &w->particles;
	const float h = w->sph.h;
	double worst = 0.0, worst_single = 0.0;
	size_t checked = 0, interface = 0;
	for (size_t i = 0; i < ps->count; ++i) {
		// Walls at x = 0, 0.2, y = 0, z = 0 are mirror images (full neighbourhoods); the free faces at
		// y = 0.1 and z = 0.1 are not: skip a support's depth below them.
		if (ps->y[i] > 0.1f - h || ps->z[i] > 0.1f - h)
			continue;
		float rho0 = ps->phase[i] ? 500.0f : 1000.0f;
		double err = fabs(ps->rho[i] / rho0 - 1.0);
		worst = err > worst ? err : worst;
		++checked;
		if (fabsf(ps->x[i] - 0.1f) < h) {
			// What eq. 2 with each neighbour's own mass would give: sum_j m_j W_ij.
			++interface;
			double sum = 0.0;
			for (size_t j = 0; j < ps->count; ++j) {
				float dx = ps->x[i] - ps->x[j], dy = ps->y[i] - ps->y[j], dz = ps->z[i] - ps->z[j];
				float r = sqrtf(dx * dx + dy * dy + dz * dz);
				if (r < h)
					sum += w->sph.phase_mass[ps->phase[j]] * w->sph.kern.spiky * pow(h - r, 3);
			}
			// Images of the walls at y = 0, z = 0 mirror the neighbourhood: compare only particles
			// a support away from them too.
			if (ps->y[i] > h && ps->z[i] > h) {
				double e = fabs(sum / rho0 - 1.0);
				worst_single = e > worst_single ? e : worst_single;
			}
		}
	}
	printf("phases: %zu lattice particles (%zu near the interface): worst |rho / rho0 - 1| = %.2e; "
	       "a single-mass sum would be off by %.1f %%\n",
	       checked, interface, worst, 100.0 * worst_single);
	ck_assert_uint_gt(interface, 100);
	ck_assert_msg(worst < 1e-4, "worst relative density error %g", worst);
	ck_assert_msg(worst_single > 0.05, "the single-mass comparison should show the interface error (%g)", worst_single);
	hsph_world_destroy(w);
}
END_TEST

// A jittered two-phase blob with random velocities and different viscosities: the internal forces
// (pressure and the mean-viscosity term) sum to zero, sum_i m_i a_i = 0, to single-precision round-off.
START_TEST(test_two_phase_momentum)
{
	const float box[3] = { 1.0f, 1.0f, 1.0f };
	hsph_world *w = make_world(0.0f, 0.004f, box);
	uint32_t saline = add_phase(w, 1005.0f, 0.001f);
	uint32_t heavy = add_phase(w, 1500.0f, 0.02f);
	srand(7);
	enum { SIDE = 10 };
	float pos[3 * SIDE * SIDE * SIDE], vel[3 * SIDE * SIDE * SIDE];
	for (int i = 0; i < SIDE * SIDE * SIDE; ++i) {
		int c[3] = { i % SIDE, (i / SIDE) % SIDE, i / (SIDE * SIDE) };
		for (int a = 0; a < 3; ++a) {
			pos[3 * i + a] = 0.4f + 0.009f * (float)c[a] + 0.002f * ((float)rand() / RAND_MAX - 0.5f);
			vel[3 * i + a] = (float)rand() / RAND_MAX - 0.5f;
		}
	}
	ck_assert_int_eq(hsph_world_add_particles(w, SIDE * SIDE * SIDE, pos, vel, NULL), HSPH_OK);
	particle_store *ps = &w->particles;
	for (size_t i = 0; i < ps->count; ++i) {
		ps->phase[i] = (uint8_t)(i % 3 == 0 ? 0 : i % 3 == 1 ? saline : heavy);
		ps->mu[i] = w->sph.phase_mu[ps->phase[i]];
	}
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
	float a_max, v_max;
	ck_assert_int_eq(hsph__force_pass(w, &a_max, &v_max), HSPH_OK);
	double total[3] = { 0, 0, 0 }, magnitude = 0.0;
	for (size_t i = 0; i < ps->count; ++i) {
		double m = w->sph.phase_mass[ps->phase[i]];
		double f[3] = { m * ps->ax[i], m * ps->ay[i], m * ps->az[i] };
		for (int a = 0; a < 3; ++a) {
			total[a] += f[a];
			magnitude += fabs(f[a]);
		}
	}
	double net = sqrt(total[0] * total[0] + total[1] * total[1] + total[2] * total[2]);
	printf("phases: three phases, |sum m a| = %.3e N of sum |m a| = %.3e N (%.1e)\n", net, magnitude, net / magnitude);
	ck_assert_msg(net < 1e-5 * magnitude, "net internal force %g N vs %g N", net, magnitude);
	hsph_world_destroy(w);
}
END_TEST

// A light liquid (500 kg/m^3) resting on water in a closed column: the pressure is the stratified
// hydrostatic one, p(d) = rho_1 g d above the interface and rho_1 g H_1 + rho_0 g (d - H_1) below.
START_TEST(test_stratified_column)
{
	const float box[3] = { 0.06f, 0.3f, 0.06f };
	hsph_world *w = make_world(-9.81f, 0.5f, box);
	uint32_t light = add_phase(w, 500.0f, 0.5f);
	const double H0 = 0.1, H1 = 0.1, g = 9.81, rho0 = 1000.0, rho1 = 500.0, dx = 0.01, h = 0.02;
	add_block(w, 0.0f, 0.06f, 0.0f, 0.1f, 0.06f, 0);
	add_block(w, 0.0f, 0.06f, 0.1f, 0.2f, 0.06f, light);
	const double top = H0 + H1, p_floor = g * (rho1 * H1 + rho0 * H0);
	const double settle = test_run_time(2.5, 0.8), average = test_run_time(0.5, 0.2);
	enum { BINS = 20 };
	double sum_err[BINS] = { 0 }, weight[BINS] = { 0 };
	while (hsph_world_time(w) < settle + average) {
		test_step_ok(w, HSPH_DT_AUTO);
		if (hsph_world_time(w) <= settle)
			continue;
		hsph_step_stats st;
		hsph_world_get_step_stats(w, &st, sizeof st);
		hsph_particle_view v;
		hsph_world_get_particles(w, &v, sizeof v);
		for (size_t i = 0; i < v.count; ++i) {
			double d = top - v.y[i];
			int bin = (int)floor(d / dx);
			if (bin < 0 || bin >= BINS)
				continue;
			double exact = d < H1 ? rho1 * g * d : rho1 * g * H1 + rho0 * g * (d - H1);
			sum_err[bin] += st.dt * (v.pressure[i] - exact);
			weight[bin] += st.dt;
		}
	}
	// The layers, the interface and the column between: the bins within h of the top (a free surface)
	// and of the floor are left out. The floor's bins are the hydrostatic test's (test_hydrostatic.c,
	// its floor bin a documented miss): here, with the viscosity correction, the floor bin of this
	// 0.5 Pa s column reads -4.5 % (-2.8 % before it), the viscous image terms of the still-creeping
	// bottom layer holding part of its weight.
	double worst = 0.0, floor_err = 0.0;
	for (int b = 0; b < BINS; ++b) {
		if (weight[b] == 0.0)
			continue;
		double err = sum_err[b] / weight[b];
		if (b == BINS - 1)
			floor_err = err;
		if (b * dx < h - 1e-9 || (b + 1) * dx > top - h + 1e-9)
			continue;
		if (fabs(err) > fabs(worst))
			worst = err;
	}
	// Did the light phase stay on top? Every particle of it above the interface minus a spacing.
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	size_t sunk = 0;
	for (size_t i = 0; i < v.count; ++i)
		sunk += v.phase[i] == light && v.y[i] < H0 - dx;
	printf("phases: stratified column after %.1f s: worst bin %+.2f Pa = %+.2f %% of the floor pressure %.0f Pa "
	       "(floor bin %+.2f %%, not asserted); %zu light particles below the interface\n",
	       settle, worst, 100.0 * worst / p_floor, p_floor, 100.0 * floor_err / p_floor, sunk);
	ck_assert_msg(fabs(worst) < 0.04 * p_floor, "worst pressure error %.1f Pa over 4 %% of %.1f Pa", worst, p_floor);
	ck_assert_uint_eq(sunk, 0);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_phase_errors)
{
	const float box[3] = { 0.1f, 0.1f, 0.1f };
	hsph_world *w = make_world(0.0f, 0.001f, box);
	hsph_phase_def p;
	memset(&p, 0, sizeof p);
	ck_assert_int_eq(hsph_world_add_phase(w, &p, NULL), HSPH_ERROR_INVALID_ARGUMENT); // never initialised
	hsph_phase_def_init(&p, sizeof p);
	p.name = "mercury";
	p.rest_density = 1e9f;
	ck_assert_int_eq(hsph_world_add_phase(w, &p, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(hsph_world_last_error(w), "mercury") && strstr(hsph_world_last_error(w), "rest_density"), "%s",
	              hsph_world_last_error(w));
	p.rest_density = 1005.0f;
	for (int k = 1; k < HSPH_MAX_PHASES; ++k)
		ck_assert_int_eq(hsph_world_add_phase(w, &p, NULL), HSPH_OK);
	ck_assert_int_eq(hsph_world_add_phase(w, &p, NULL), HSPH_ERROR_LIMIT);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.max[0] = b.max[1] = b.max[2] = 0.05f;
	b.phase = HSPH_MAX_PHASES;
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(hsph_world_last_error(w), "phase"), "%s", hsph_world_last_error(w));
	ck_assert_int_eq(hsph_world_add_phase(NULL, &p, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_world_destroy(w);
}
END_TEST


// The adaptive step's viscous limit dt <= 0.125 h^2 rho0 / (mu s) (explicit viscosity, PHYSICS.md; s the
// viscosity correction's scale, 1 / the lattice moment, as the force pass applies s mu) is the
// most viscous particle's, not phase 0's: a phase of 500 Pa s (within the accepted range) beside water
// steps at its own limit (before the fix it took phase 0's 0.4 s step, capped at max_dt, and blew up at
// step 3), and so does a particle a plugin or the host makes more viscous.
START_TEST(test_viscous_limit_is_the_most_viscous_particles)
{
	const float box[3] = { 0.2f, 0.2f, 0.1f };
	hsph_world *w = make_world(-9.81f, 1e-3f, box);
	const float mu = 500.0f, rho0 = 1200.0f;
	uint32_t thick = add_phase(w, rho0, mu);
	add_block(w, 0.0f, 0.05f, 0.0f, 0.05f, 0.05f, 0);
	add_block(w, 0.05f, 0.1f, 0.0f, 0.05f, 0.05f, thick);
	const double h = 2.0 * 0.01; // support = 2 x spacing by default
	const double applied = 1.0 / test_lattice_viscous_moment(0); // spiky density, the default
	const double limit = 0.125 * h * h * rho0 / (mu * applied);
	hsph_world_info info;
	ck_assert_int_eq(hsph_world_get_info(w, &info, sizeof info), HSPH_OK);
	ck_assert_msg(fabs(info.dt_viscous - limit) <= 1e-6 * limit, "info: dt_viscous %g s, expected %g s", info.dt_viscous,
	              limit);
	for (int step = 0; step < 20; ++step) {
		ck_assert_msg(hsph_world_step(w, HSPH_DT_AUTO) == HSPH_OK, "step %d: %s", step, hsph_world_last_error(w));
		hsph_step_stats st;
		ck_assert_int_eq(hsph_world_get_step_stats(w, &st, sizeof st), HSPH_OK);
		ck_assert_msg(st.dt <= limit * (1.0 + 1e-6), "step %d: dt %g s above the viscous limit %g s", step, st.dt, limit);
	}
	hsph_world_destroy(w);

	// One particle of a water world made 100 Pa s through hsph_world_viscosity_values (as the clotting
	// plugin does): the next step takes its limit.
	w = make_world(-9.81f, 1e-3f, box);
	add_block(w, 0.0f, 0.05f, 0.0f, 0.05f, 0.05f, 0);
	ck_assert_int_eq(hsph_world_step(w, HSPH_DT_AUTO), HSPH_OK);
	float *values = NULL;
	size_t count = 0;
	ck_assert_int_eq(hsph_world_viscosity_values(w, &values, &count), HSPH_OK);
	ck_assert(count > 10);
	values[count / 2] = 100.0f;
	const double one = 0.125 * h * h * 1000.0 / (100.0 * applied);
	for (int step = 0; step < 3; ++step) {
		ck_assert_msg(hsph_world_step(w, HSPH_DT_AUTO) == HSPH_OK, "%s", hsph_world_last_error(w));
		hsph_step_stats st;
		ck_assert_int_eq(hsph_world_get_step_stats(w, &st, sizeof st), HSPH_OK);
		ck_assert_msg(st.dt <= one * (1.0 + 1e-6), "dt %g s above the one particle's viscous limit %g s", st.dt, one);
	}
	hsph_world_destroy(w);
}
END_TEST

Suite *phases_suite(void)
{
	Suite *s = suite_create("phases");
	TCase *tc = tcase_create("phases");
	tcase_set_timeout(tc, 600);
	tcase_add_test(tc, test_lattice_rests_at_each_density);
	tcase_add_test(tc, test_two_phase_momentum);
	tcase_add_test(tc, test_stratified_column);
	tcase_add_test(tc, test_phase_errors);
	tcase_add_test(tc, test_viscous_limit_is_the_most_viscous_particles);
	suite_add_tcase(s, tc);
	return s;
}
