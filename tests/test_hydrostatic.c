// A resting column (scenes/hydrostatic.ini) against the hydrostatic solution p = rho0 g d.
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "suites.h"
#include "test_util.h"

static int compare_float(const void *a, const void *b)
{
	float x = *(const float *)a, y = *(const float *)b;
	return (x > y) - (x < y);
}

START_TEST(test_hydrostatic_column)
{
	hsph_scene *scene = NULL;
	hsph_world *w = test_world_from_scene("hydrostatic.ini", &scene);
	const hsph_world_def *def = hsph_scene_world_def(scene);
	hsph_block_def column;
	ck_assert_int_eq(hsph_scene_get_block(scene, 0, &column, sizeof column, NULL), HSPH_OK);
	const double H = column.max[1] - column.min[1];             // m, fill height
	const double g = -def->gravity[1];                           // m/s^2
	const double rho0 = def->rest_density;
	const double dx = def->spacing, h = def->support > 0 ? def->support : 2 * def->spacing;
	const double p_scale = rho0 * g * H;                         // Pa, the pressure at the floor
	ck_assert(H >= 0.1 - 1e-6 && H <= 0.2 + 1e-6 && fabs(h - 2 * dx) < 1e-6 * dx); // the configuration asked for

	// Settle for 3 s, then average pressure - rho0 g depth over 0.5 s in depth bins of one spacing.
	const double settle = 3.0, average = 0.5;
	test_depth_bins bins_sum = { { 0 }, { 0 } };
	uint32_t crossings = 0;
	while (hsph_world_time(w) < settle + average) {
		test_step_ok(w, HSPH_DT_AUTO);
		hsph_step_stats st;
		hsph_world_get_step_stats(w, &st, sizeof st);
		crossings += st.wall_clamps;
		if (hsph_world_time(w) <= settle)
			continue;
		test_depth_bins_add(&bins_sum, w, column.max[1], dx, rho0, g, st.dt);
	}
	// Only the layer of thickness h under the surface is exempt (its pressure is clamped at zero).
	int bins = 0;
	double worst = test_depth_bins_worst(&bins_sum, dx, h, p_scale, "hydrostatic", &bins);
	ck_assert_int_ge(bins, (int)(H / dx) - 3);
	ck_assert_msg(fabs(worst) < 0.03 * p_scale, "worst pressure error %.1f Pa is over 3 %% of rho0 g H = %.1f Pa",
	              worst, p_scale);

	// At rest: the 99th percentile of speed under 1 % of sqrt(2 g H), the maximum under 5 %.
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	float *speed = malloc(v.count * sizeof *speed);
	for (size_t i = 0; i < v.count; ++i)
		speed[i] = sqrtf(v.vx[i] * v.vx[i] + v.vy[i] * v.vy[i] + v.vz[i] * v.vz[i]);
	qsort(speed, v.count, sizeof *speed, compare_float);
	double v_ref = sqrt(2.0 * g * H);
	double p99 = speed[(size_t)(0.99 * (double)(v.count - 1))], vmax = speed[v.count - 1];
	printf("hydrostatic: worst %.2f %% of rho0 g H; speed p99 %.2e m/s (%.2f %%), max %.2e m/s (%.2f %%); wall crossings %u\n",
	       100.0 * worst / p_scale, p99, 100.0 * p99 / v_ref, vmax, 100.0 * vmax / v_ref, crossings);
	ck_assert_msg(p99 < 0.01 * v_ref, "99th percentile speed %.3g m/s", p99);
	ck_assert_msg(vmax < 0.05 * v_ref, "maximum speed %.3g m/s", vmax);
	// The walls hold the column by themselves: no particle ever needed the last-resort clamp.
	ck_assert_uint_eq(crossings, 0);
	free(speed);
	hsph_world_destroy(w);
	hsph_scene_destroy(scene);
}
END_TEST

Suite *hydrostatic_suite(void)
{
	Suite *s = suite_create("hydrostatic");
	TCase *tc = tcase_create("hydrostatic");
	tcase_set_timeout(tc, 900);
	tcase_add_test(tc, test_hydrostatic_column);
	suite_add_tcase(s, tc);
	return s;
}
