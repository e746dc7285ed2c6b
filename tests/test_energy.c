// The closed dam break (scenes/dam_break.ini): energy never grows, the run is stable to 1 s, no particle
// leaves the box, the mass is the lattice-calibrated mass of the column and is unchanged.
#include <check.h>
#include <math.h>

#include "suites.h"
#include "test_util.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

START_TEST(test_dam_break_energy_and_stability)
{
	hsph_scene *scene = NULL;
	hsph_world *w = test_world_from_scene("dam_break.ini", &scene);
	const hsph_world_def *def = hsph_scene_world_def(scene);
	hsph_run_settings run;
	ck_assert_int_eq(hsph_scene_get_run_settings(scene, &run, sizeof run), HSPH_OK);
	ck_assert(run.end_time >= 1.0);
	ck_assert(def->viscosity > 0.0f);

	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	const size_t count0 = v.count;
	// The scene's water column, [0, 0.2] x [0, 0.4] x [0, 0.2] m at dx = 0.01 m: one particle per
	// lattice cell, 20 x 40 x 20.
	ck_assert_uint_eq(count0, 20 * 40 * 20);
	// Its mass, from the calibration m = rho0 / sum_j W(x_i - x_j) (PHYSICS.md: a resting lattice has
	// exactly rho0), the sum of the spiky kernel (eq. 14) over the cubic lattice done here in double.
	ck_assert_int_eq(def->density_kernel, HSPH_DENSITY_SPIKY);
	const double dx = def->spacing, h = def->support, cw = 15.0 / (M_PI * pow(h, 6));
	double lattice_sum = 0.0; // 1/m^3
	for (int i = -3; i <= 3; ++i)
		for (int j = -3; j <= 3; ++j)
			for (int l = -3; l <= 3; ++l) {
				double r = dx * sqrt((double)(i * i + j * j + l * l));
				lattice_sum += r < h ? cw * pow(h - r, 3) : 0.0;
			}
	ck_assert(h <= 3.0 * dx);
	const double mass_expected = (double)count0 * def->rest_density / lattice_sum; // kg; 12.95 kg at h = 2 dx
	double e0 = 0.0, pe0 = 0.0, worst_gain = -INFINITY, next_report = 0.0;
	uint64_t crossings = 0;
	const double end_time = test_run_time(1.0, 0.2);
	while (hsph_world_time(w) < end_time) {
		test_step_ok(w, run.dt); // the scene's own step (adaptive)
		hsph_step_stats st;
		hsph_world_get_step_stats(w, &st, sizeof st);
		crossings += st.wall_clamps;
		// Energy per unit mass of the state at the start of the step: kinetic + gravitational + the
		// equation of state's internal energy of compression.
		double e = (st.e_kin + st.e_pot + st.e_int) / st.mass;
		if (st.step == 0) {
			e0 = e;
			pe0 = st.e_pot / st.mass;
			ck_assert(pe0 > 0.0);
			// The particle mass is a float: 1e-6 of the total covers its rounding (6e-8).
			ck_assert_msg(fabs(st.mass - mass_expected) < 1e-6 * mass_expected, "mass %.7g kg, lattice %.7g kg",
			              st.mass, mass_expected);
		}
		double gain = (e - e0) / pe0;
		worst_gain = gain > worst_gain ? gain : worst_gain;
		ck_assert_msg(e <= e0 + 0.02 * pe0, "t = %.3f s: energy %.5f J/kg exceeds the start %.5f J/kg by %.2f %% of PE0",
		              st.time, e, e0, 100.0 * gain);
		// Mass is conserved: the count is checked below after every step, each particle's mass is fixed.
		if (st.time >= next_report) {
			printf("dam break: t %.2f s  E/m %.5f J/kg  (E - E0) / PE0 = %+.3f %%  v_max %.2f m/s\n", st.time, e,
			       100.0 * gain, st.v_max);
			next_report += 0.1;
		}
		// Every particle finite and inside the box after every step. (One assertion per step: in
		// fork mode every Check assertion is a write to the parent.)
		hsph_world_get_particles(w, &v, sizeof v);
		ck_assert_uint_eq(v.count, count0);
		size_t bad = v.count;
		for (size_t i = 0; i < v.count && bad == v.count; ++i) {
			int ok = isfinite(v.vx[i]) && isfinite(v.vy[i]) && isfinite(v.vz[i]) &&
			         v.x[i] >= def->domain_min[0] && v.x[i] <= def->domain_max[0] &&
			         v.y[i] >= def->domain_min[1] && v.y[i] <= def->domain_max[1] &&
			         v.z[i] >= def->domain_min[2] && v.z[i] <= def->domain_max[2]; // false for NaN
			if (!ok)
				bad = i;
		}
		ck_assert_msg(bad == v.count, "t = %.4f s: particle id %u at (%g, %g, %g) is outside the box or not finite",
		              st.time, bad < v.count ? v.id[bad] : 0, bad < v.count ? v.x[bad] : 0.0f,
		              bad < v.count ? v.y[bad] : 0.0f, bad < v.count ? v.z[bad] : 0.0f);
	}
	printf("dam break: largest energy gain %+.3f %% of PE0 over %.1f s; %llu last-resort wall clamps\n",
	       100.0 * worst_gain, end_time, (unsigned long long)crossings);
	hsph_world_destroy(w);
	hsph_scene_destroy(scene);
}
END_TEST

Suite *energy_suite(void)
{
	Suite *s = suite_create("energy");
	TCase *tc = tcase_create("energy");
	tcase_set_timeout(tc, 900);
	tcase_add_test(tc, test_dam_break_energy_and_stability);
	suite_add_tcase(s, tc);
	return s;
}
