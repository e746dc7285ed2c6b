// Surface tension (src/sph_tension.c): a cube relaxes to a sphere, a drop carries the Laplace pressure
// 2 sigma / R, a drop does not drift, a flat face feels no force.
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fluid/neighbours.h"
#include "fluid/sph_tension.h"
#include "suites.h"
#include "test_util.h"
#include "world/world.h"

// Water-like drop at 2 mm spacing without gravity. The sound speed c = 2 m/s is 25 times the capillary
// velocity sqrt(sigma / (rho R)) ~ 0.08 m/s; mu = 0.3 Pa s damps the l = 2 shape mode (rate
// 5 nu / R^2 ~ 4-10 1/s) within the run.
static const float spacing = 0.002f, sigma = 0.072f, rho0 = 1000.0f;

static hsph_world *drop_world(int model, float tension, int threads)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = spacing;
	def.rest_density = rho0;
	def.stiffness = 4.0f;
	def.viscosity = 0.3f;
	def.surface_tension = tension;
	def.surface_tension_model = model;
	def.gravity[1] = 0.0f;
	def.num_threads = threads;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = 0.1f;
	hsph_world *w = NULL;
	char error[256];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	return w;
}

// Uniform in [-0.5, 0.5) (xorshift): every shape gets the same sequence from the same seed.
static float jitter(uint64_t *rng)
{
	*rng ^= *rng << 13;
	*rng ^= *rng >> 7;
	*rng ^= *rng << 17;
	return (float)((double)(*rng >> 11) / 9007199254740992.0 - 0.5);
}

// A cube of side `side` (shape 0) or a ball of radius `side` (shape 1) of lattice particles centred at
// 5 cm, each coordinate jittered by `jit` spacings. Returns the particle count.
static size_t add_shape(hsph_world *w, int shape, float side, float jit)
{
	uint64_t rng = 0x9e3779b97f4a7c15ull;
	int k = (int)(side / spacing) + 1;
	float *pos = malloc(3 * (size_t)(2 * k) * (size_t)(2 * k) * (size_t)(2 * k) * sizeof *pos);
	size_t n = 0;
	for (int i = -k; i < k; ++i)
		for (int j = -k; j < k; ++j)
			for (int l = -k; l < k; ++l) {
				float p[3] = { ((float)i + 0.5f) * spacing, ((float)j + 0.5f) * spacing, ((float)l + 0.5f) * spacing };
				int inside = shape == 0 ? fabsf(p[0]) < side / 2 && fabsf(p[1]) < side / 2 && fabsf(p[2]) < side / 2
				                        : p[0] * p[0] + p[1] * p[1] + p[2] * p[2] < side * side;
				if (!inside)
					continue;
				for (int a = 0; a < 3; ++a)
					pos[3 * n + a] = 0.05f + p[a] + jit * spacing * jitter(&rng);
				++n;
			}
	ck_assert_int_eq(hsph_world_add_particles(w, n, pos, NULL, NULL), HSPH_OK);
	free(pos);
	return n;
}

typedef struct drop_shape {
	double centre[3];
	double radius;        // mean over directions of the outermost particle distance, m
	double spread;        // standard deviation of that distance over directions / radius
	double moment_ratio;  // largest / smallest principal second moment
} drop_shape;

// Largest and smallest eigenvalue of a symmetric 3x3 matrix (xx yy zz xy xz yz), by Jacobi rotations.
static void eigen_range(const double in[6], double *lo, double *hi)
{
	double m[3][3] = { { in[0], in[3], in[4] }, { in[3], in[1], in[5] }, { in[4], in[5], in[2] } };
	for (int sweep = 0; sweep < 50; ++sweep) {
		int p = 0, q = 1;
		if (fabs(m[0][2]) > fabs(m[p][q]))
			p = 0, q = 2;
		if (fabs(m[1][2]) > fabs(m[p][q]))
			p = 1, q = 2;
		if (fabs(m[p][q]) < 1e-30)
			break;
		double theta = 0.5 * atan2(2 * m[p][q], m[q][q] - m[p][p]), c = cos(theta), s = sin(theta);
		for (int r = 0; r < 3; ++r) { // m = R^T m R with the rotation in the (p, q) plane
			double mp = m[r][p], mq = m[r][q];
			m[r][p] = c * mp - s * mq;
			m[r][q] = s * mp + c * mq;
		}
		for (int r = 0; r < 3; ++r) {
			double mp = m[p][r], mq = m[q][r];
			m[p][r] = c * mp - s * mq;
			m[q][r] = s * mp + c * mq;
		}
	}
	*lo = fmin(m[0][0], fmin(m[1][1], m[2][2]));
	*hi = fmax(m[0][0], fmax(m[1][1], m[2][2]));
}

// The shape of the fluid: the outermost particle distance from the centre of mass in each of 64
// evenly spread (Fibonacci) directions, and the principal second moments.
static drop_shape measure_shape(const hsph_world *w)
{
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	drop_shape d;
	memset(&d, 0, sizeof d);
	for (size_t i = 0; i < v.count; ++i) {
		d.centre[0] += v.x[i] / (double)v.count;
		d.centre[1] += v.y[i] / (double)v.count;
		d.centre[2] += v.z[i] / (double)v.count;
	}
	double dirs[64][3], outer[64] = { 0 }, moments[6] = { 0 };
	for (int q = 0; q < 64; ++q) {
		double z = 1.0 - (q + 0.5) * 2.0 / 64.0, rq = sqrt(1.0 - z * z), phi = q * 2.399963229728653;
		dirs[q][0] = rq * cos(phi);
		dirs[q][1] = rq * sin(phi);
		dirs[q][2] = z;
	}
	for (size_t i = 0; i < v.count; ++i) {
		double x = v.x[i] - d.centre[0], y = v.y[i] - d.centre[1], z = v.z[i] - d.centre[2];
		double r = sqrt(x * x + y * y + z * z);
		moments[0] += x * x, moments[1] += y * y, moments[2] += z * z;
		moments[3] += x * y, moments[4] += x * z, moments[5] += y * z;
		int best = 0;
		double best_dot = -2.0;
		for (int q = 0; q < 64; ++q) {
			double dot = x * dirs[q][0] + y * dirs[q][1] + z * dirs[q][2];
			if (dot > best_dot)
				best_dot = dot, best = q;
		}
		outer[best] = r > outer[best] ? r : outer[best];
	}
	double sum = 0.0, sum2 = 0.0;
	for (int q = 0; q < 64; ++q)
		sum += outer[q], sum2 += outer[q] * outer[q];
	d.radius = sum / 64.0;
	d.spread = sqrt(fmax(0.0, sum2 / 64.0 - d.radius * d.radius)) / d.radius;
	double lo, hi;
	eigen_range(moments, &lo, &hi);
	d.moment_ratio = hi / lo;
	return d;
}

static void run_to(hsph_world *w, double t)
{
	while (hsph_world_time(w) < t)
		test_step_ok(w, HSPH_DT_AUTO);
}

START_TEST(test_cube_relaxes_to_sphere)
{
	// A 2 cm cube of 1000 particles. The shape criterion: the outermost-particle distance varies
	// over directions by less than 10 % of the mean radius (a cube: 14 %), and the principal second
	// moments stay within a factor 1.3 (no swinging).
	hsph_world *w = drop_world(HSPH_TENSION_MORRIS, sigma, 2);
	add_shape(w, 0, 0.02f, 0.0f);
	drop_shape start = measure_shape(w);
	run_to(w, test_run_time(1.0, 0.5));
	drop_shape end = measure_shape(w);
	printf("tension: cube -> drop: spread %.3f -> %.3f of R, moment ratio %.3f\n", start.spread, end.spread,
	       end.moment_ratio);
	ck_assert(start.spread > 0.1);
	ck_assert_msg(end.spread < 0.1, "spread %.3f", end.spread);
	ck_assert_msg(end.moment_ratio < 1.3, "moment ratio %.3f", end.moment_ratio);
	hsph_world_destroy(w);

	// Without surface tension nothing pulls the cube together: it stays a cube.
	w = drop_world(HSPH_TENSION_MORRIS, 0.0f, 2);
	add_shape(w, 0, 0.02f, 0.0f);
	run_to(w, test_run_time(1.0, 0.5));
	end = measure_shape(w);
	printf("tension: sigma = 0: cube spread %.3f -> %.3f of R\n", start.spread, end.spread);
	ck_assert_msg(end.spread > 0.1, "without tension the spread became %.3f", end.spread);
	hsph_world_destroy(w);
}
END_TEST

// Mean pressure of the particles deeper than 2 h under the surface, averaged over `duration`.
static double interior_pressure(hsph_world *w, double duration, double *radius)
{
	double sum = 0.0, weight = 0.0, t_end = hsph_world_time(w) + duration;
	while (hsph_world_time(w) < t_end) {
		test_step_ok(w, HSPH_DT_AUTO);
		drop_shape d = measure_shape(w);
		*radius = d.radius;
		hsph_particle_view v;
		hsph_world_get_particles(w, &v, sizeof v);
		for (size_t i = 0; i < v.count; ++i) {
			double x = v.x[i] - d.centre[0], y = v.y[i] - d.centre[1], z = v.z[i] - d.centre[2];
			if (sqrt(x * x + y * y + z * z) < d.radius - 4.0 * spacing) {
				sum += v.pressure[i];
				weight += 1.0;
			}
		}
	}
	return sum / weight;
}

START_TEST(test_drop_laplace_pressure)
{
	// A ball of radius 2 cm (4169 particles, jittered by 0.2 spacings) relaxes for 0.6 s; then its
	// interior pressure over 0.4 s against the Laplace jump 2 sigma / R, R from the fluid volume
	// N dx^3. The free surface is at p = 0 (the clamped equation of state), so the jump is the interior
	// pressure itself. Measured: +6.1 %; the tolerance of 15 % covers the surface band of width ~h = R / 10
	// over which CSF smears the jump.
	hsph_world *w = drop_world(HSPH_TENSION_MORRIS, sigma, 2);
	size_t n = add_shape(w, 1, 0.02f, 0.2f);
	double radius = cbrt(3.0 * (double)n * spacing * spacing * spacing / (4.0 * M_PI));
	double laplace = 2.0 * sigma / radius, outer;
	run_to(w, test_run_time(0.6, 0.3));
	double p = interior_pressure(w, test_run_time(0.4, 0.1), &outer);
	printf("tension: drop R = %.2f mm: interior pressure %.2f Pa, 2 sigma / R = %.2f Pa (%+.1f %%)\n", 1e3 * radius, p,
	       laplace, 100.0 * (p / laplace - 1.0));
	ck_assert_msg(fabs(p - laplace) < 0.15 * laplace, "interior %.2f Pa vs Laplace %.2f Pa", p, laplace);
	hsph_world_destroy(w);

	// Eq. 12 as printed (curvature from the poly6 Laplacian): the sign is right, the size is not.
	w = drop_world(HSPH_TENSION_PAPER, sigma, 2);
	add_shape(w, 1, 0.02f, 0.2f);
	run_to(w, test_run_time(0.6, 0.3));
	p = interior_pressure(w, test_run_time(0.4, 0.1), &outer);
	printf("tension: paper model (eq. 12): interior pressure %.2f Pa = %.1f x 2 sigma / R\n", p, p / laplace);
	ck_assert(p > 0.0);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_drop_does_not_drift)
{
	// A jittered ball at rest: surface tension alone must not move its centre of mass. The discrete
	// CSF force has a net residual (uncorrected it moved this drop 1.6 mm in 0.9 s); the default
	// removes it, leaving single-precision round-off: under 1e-6 m against R = 12 mm.
	hsph_world *w = drop_world(HSPH_TENSION_MORRIS, sigma, 2);
	add_shape(w, 1, 0.012f, 0.2f);
	drop_shape start = measure_shape(w);
	run_to(w, test_run_time(1.0, 0.3));
	drop_shape end = measure_shape(w);
	double drift = sqrt(pow(end.centre[0] - start.centre[0], 2) + pow(end.centre[1] - start.centre[1], 2) +
	                    pow(end.centre[2] - start.centre[2], 2));
	printf("tension: centre of mass moved %.2e m\n", drift);
	ck_assert_msg(drift < 1e-6, "drift %.3g m", drift);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_flat_face_feels_no_force)
{
	// A flat face has zero curvature. Morris' divergence of the unit normal gives exactly that on a
	// lattice block; eq. 12's poly6 Laplacian pulls the face layer inwards.
	for (int model = 0; model < 2; ++model) {
		hsph_world *w = drop_world(model, sigma, 1);
		float lo[3] = { 0, 0, 0 }, hi[3] = { 0.1f, 0.1f, 0.1f };
		ck_assert_int_eq(hsph_world_set_domain(w, lo, hi), HSPH_OK);
		hsph_block_def b;
		hsph_block_def_init(&b, sizeof b);
		b.max[0] = b.max[2] = 0.1f; // fills the box across: only the top face is free
		b.max[1] = 0.04f;
		ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
		ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
		ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
		float a_max, v_max; // the force pass computes the normals and curvatures
		ck_assert_int_eq(hsph__force_pass(w, &a_max, &v_max), HSPH_OK);
		const particle_store *ps = &w->particles;
		double top = 0.0;
		int count = 0;
		for (size_t i = 0; i < ps->count; ++i) {
			if (ps->y[i] < 0.04f - spacing)
				continue;
			float a[3];
			hsph__tension_acceleration(w, i, a);
			top += a[1];
			++count;
		}
		top /= count;
		printf("tension: flat face, %s: mean acceleration of the face layer %.3g m/s^2\n",
		       model == HSPH_TENSION_MORRIS ? "Morris" : "eq. 12", top);
		if (model == HSPH_TENSION_MORRIS)
			ck_assert_msg(fabs(top) < 1e-6, "Morris: flat face pulled by %g m/s^2", top);
		else // measured -20.1 m/s^2 here (dx = 2 mm; -0.8 at 1 cm: it grows as 1 / dx^2)
			ck_assert_msg(top < -0.1, "eq. 12 on a flat face: %g m/s^2", top);
		hsph_world_destroy(w);
	}
}
END_TEST

START_TEST(test_tension_deterministic)
{
	float *state[2];
	size_t n = 0;
	for (int t = 0; t < 2; ++t) {
		hsph_world *w = drop_world(HSPH_TENSION_MORRIS, sigma, t + 1);
		add_shape(w, 1, 0.012f, 0.2f);
		for (int s = 0; s < 100; ++s)
			test_step_ok(w, HSPH_DT_AUTO);
		hsph_particle_view v;
		hsph_world_get_particles(w, &v, sizeof v);
		n = v.count;
		state[t] = malloc(6 * n * sizeof(float));
		const float *arrays[6] = { v.x, v.y, v.z, v.vx, v.vy, v.vz };
		for (int a = 0; a < 6; ++a)
			memcpy(state[t] + a * n, arrays[a], n * sizeof(float));
		hsph_world_destroy(w);
	}
	ck_assert(memcmp(state[0], state[1], 6 * n * sizeof(float)) == 0);
	free(state[0]);
	free(state[1]);
}
END_TEST

Suite *tension_suite(void)
{
	Suite *s = suite_create("tension");
	TCase *tc = tcase_create("tension");
	tcase_set_timeout(tc, 600);
	tcase_add_test(tc, test_cube_relaxes_to_sphere);
	tcase_add_test(tc, test_drop_laplace_pressure);
	tcase_add_test(tc, test_drop_does_not_drift);
	tcase_add_test(tc, test_flat_face_feels_no_force);
	tcase_add_test(tc, test_tension_deterministic);
	suite_add_tcase(s, tc);
	return s;
}
