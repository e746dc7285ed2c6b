// Force pass (src/sph_forces.c) and density pass (src/sph_density.c): conservation of momentum, the
// pressure gradient on a lattice (the symmetric form with the correction is exact, eq. 8 gives half),
// rest density on a lattice with walls.
#include <check.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "fluid/neighbours.h"
#include "base/parallel.h"
#include "suites.h"
#include "test_util.h"
#include "world/world.h"

static uint64_t rng_state = 88172645463325252ull;

static double uniform(void)
{
	rng_state ^= rng_state << 13;
	rng_state ^= rng_state >> 7;
	rng_state ^= rng_state << 17;
	return (double)(rng_state >> 11) / 9007199254740992.0;
}

static hsph_world *make_world(int pressure_form, int density_kernel, float gravity_y)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.01f;
	def.rest_density = 1000.0f;
	def.stiffness = 1000.0f;
	def.viscosity = 0.01f;
	def.gravity[1] = gravity_y;
	def.pressure_form = pressure_form;
	def.density_kernel = density_kernel;
	def.clamp_negative_pressure = 0;
	// These tests call the density and force passes directly, without the colour-field pass that
	// surface tension needs; they check pressure and viscosity only.
	def.surface_tension = 0.0f;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = 1.0f;
	def.num_threads = 2;
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	return w;
}

// A jittered, compressed blob with random velocities, far from every wall.
static void add_blob(hsph_world *w, int n_side)
{
	size_t n = (size_t)n_side * n_side * n_side;
	float *pos = malloc(3 * n * sizeof *pos), *vel = malloc(3 * n * sizeof *vel);
	size_t k = 0;
	for (int i = 0; i < n_side; ++i)
		for (int j = 0; j < n_side; ++j)
			for (int l = 0; l < n_side; ++l, ++k) {
				int idx[3] = { i, j, l };
				for (int a = 0; a < 3; ++a) {
					pos[3 * k + a] = 0.4f + 0.009f * ((float)idx[a] + 0.3f * (float)(uniform() - 0.5));
					vel[3 * k + a] = (float)(uniform() - 0.5);
				}
			}
	ck_assert_int_eq(hsph_world_add_particles(w, n, pos, vel, NULL), HSPH_OK);
	free(pos);
	free(vel);
}

static void compute_forces(hsph_world *w)
{
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
	float a_max, v_max;
	ck_assert_int_eq(hsph__force_pass(w, &a_max, &v_max), HSPH_OK);
}

static void check_momentum(int pressure_form, int density_kernel)
{
	hsph_world *w = make_world(pressure_form, density_kernel, 0.0f);
	add_blob(w, 12);
	compute_forces(w);
	const particle_store *ps = &w->particles;
	double total[3] = { 0, 0, 0 }, magnitude = 0.0;
	// The jittered blob's particles have viscous factors of their own (sph_density.c: viscous_scale),
	// so the pairs' mean of two different factors is what cancels here.
	float scale_min = INFINITY, scale_max = 0.0f;
	for (size_t i = 0; i < ps->count; ++i) {
		scale_min = ps->visc_scale[i] < scale_min ? ps->visc_scale[i] : scale_min;
		scale_max = ps->visc_scale[i] > scale_max ? ps->visc_scale[i] : scale_max;
	}
	ck_assert_msg(scale_max > 1.02f * scale_min, "viscous factors %g .. %g", scale_min, scale_max);
	for (size_t i = 0; i < ps->count; ++i) {
		double f[3] = { ps->ax[i], ps->ay[i], ps->az[i] }; // equal masses: sum of m a = m sum of a
		for (int a = 0; a < 3; ++a) {
			total[a] += f[a];
			magnitude += fabs(f[a]);
		}
	}
	// The internal forces cancel in pairs: the sum is round-off of single precision (~1e-7 per term,
	// here bounded by 1e-5 of the sum of magnitudes), and the forces themselves are far from zero.
	ck_assert(magnitude > 1e3);
	for (int a = 0; a < 3; ++a)
		ck_assert_msg(fabs(total[a]) < 1e-5 * magnitude, "axis %d: sum %g of magnitude %g", a, total[a], magnitude);
	hsph_world_destroy(w);
}

START_TEST(test_momentum_conserved_symmetric)
{
	check_momentum(HSPH_PRESSURE_SYMMETRIC, HSPH_DENSITY_SPIKY);
}
END_TEST

START_TEST(test_momentum_conserved_paper)
{
	check_momentum(HSPH_PRESSURE_PAPER, HSPH_DENSITY_POLY6);
}
END_TEST

// Acceleration of the centre particle of a lattice block under a linear pressure field p = G y,
// divided by the exact -G / rho0.
static double lattice_gradient_ratio(int pressure_form, int corrected)
{
	hsph_world *w = make_world(pressure_form, HSPH_DENSITY_SPIKY, 0.0f);
	w->sph.viscosity = 0.0f;
	w->sph.gradient_correction = corrected;
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	for (int a = 0; a < 3; ++a) {
		b.min[a] = 0.4f;
		b.max[a] = 0.51f;
	}
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
	particle_store *ps = &w->particles;
	const float G = 1e4f; // Pa/m
	size_t centre = 0;
	for (size_t i = 0; i < ps->count; ++i) {
		ps->p[i] = G * ps->y[i];
		ps->rho[i] = w->sph.rho0;
		ps->inv_rho[i] = 1.0f / w->sph.rho0;
		ps->vol[i] = w->sph.mass / w->sph.rho0;
		ps->p_term[i] = ps->p[i] * ps->vol[i] * ps->vol[i];
		if (fabsf(ps->x[i] - 0.455f) < 1e-4f && fabsf(ps->y[i] - 0.455f) < 1e-4f && fabsf(ps->z[i] - 0.455f) < 1e-4f)
			centre = i;
	}
	ck_assert(fabsf(ps->x[centre] - 0.455f) < 1e-4f);
	hsph__density_pack(w);
	float a_max, v_max;
	ck_assert_int_eq(hsph__force_pass(w, &a_max, &v_max), HSPH_OK);
	double exact = -G / w->sph.rho0;
	double ratio = ps->ay[centre] / exact;
	ck_assert(fabsf(ps->ax[centre]) < 1e-3f * fabsf((float)exact));
	hsph_world_destroy(w);
	return ratio;
}

// tr(A) / 3 of an interior particle of the cubic lattice at support h = ratio dx, in double from the
// kernel of eq. 14 (PHYSICS.md), independently of the code. sph_density.c's moment is
// A = sum_j V_j (x_j - x_i) (x) grad_i W_ij, so tr(A) = sum_j V_j |dW/dr|(r_ij) r_ij; V_j = m / rho0
// with the calibrated mass m = rho0 / sum_j W_ij (the sum over the lattice, self included), so
// tr(A) / 3 = sum_j |dW/dr| r / (3 sum_j W). Dimensionless; dx = 1 without loss of generality.
static double lattice_moment_third(double ratio)
{
	const double h = ratio, cw = 15.0 / (M_PI * pow(h, 6)), cg = 45.0 / (M_PI * pow(h, 6));
	const int reach = (int)ceil(h);
	double sum_w = 0.0, sum_moment = 0.0;
	for (int i = -reach; i <= reach; ++i)
		for (int j = -reach; j <= reach; ++j)
			for (int l = -reach; l <= reach; ++l) {
				double r = sqrt((double)(i * i + j * j + l * l));
				if (r >= h)
					continue;
				sum_w += cw * pow(h - r, 3);
				sum_moment += cg * pow(h - r, 2) * r;
			}
	return sum_moment / (3.0 * sum_w);
}

START_TEST(test_lattice_pressure_gradient)
{
	double symmetric = lattice_gradient_ratio(HSPH_PRESSURE_SYMMETRIC, 1);
	double uncorrected = lattice_gradient_ratio(HSPH_PRESSURE_SYMMETRIC, 0);
	double paper = lattice_gradient_ratio(HSPH_PRESSURE_PAPER, 0);
	// The corrected symmetric form recovers -grad p / rho exactly on a lattice (within 1 %).
	ck_assert_double_eq_tol(symmetric, 1.0, 0.01);
	// Uncorrected, the spiky gradient with the calibrated mass sums to A_yy = tr(A) / 3 < 1 (0.77 at
	// h = 2 dx): computed below from the lattice, within 1 %.
	double moment = lattice_moment_third(2.0);
	ck_assert_msg(fabs(uncorrected - moment) < 0.01 * moment, "uncorrected %.5f, lattice tr(A) / 3 = %.5f",
	              uncorrected, moment);
	// Eq. 8 recovers exactly half of what the symmetric form gives (the p_i part sums to zero).
	ck_assert_double_eq_tol(paper / uncorrected, 0.5, 0.005);
}
END_TEST

// Acceleration of the centre particle of a lattice block under the shear flow v_x = C (y - y_c)^2,
// no pressure, divided by the exact nu lap v_x = 2 nu C (the viscous operator of eq. 10 on the
// lattice; the calibrated volumes of the density pass).
// corrected: 0 eq. 10 as printed, 1 the default (the lattice scale and each particle's own moment),
// 2 the lattice scale alone. shear: the lattice's layers y = k dx moved along x by shear k dx, as
// layers sliding past each other leave it (docs/validation.md, case 1).
static double lattice_viscous_ratio(int density_kernel, int corrected, float shear)
{
	hsph_world *w = make_world(HSPH_PRESSURE_SYMMETRIC, density_kernel, 0.0f);
	if (corrected == 0)
		w->sph.visc_lap = w->sph.kern.visc_lap; // eq. 10 as printed
	w->sph.visc_local = corrected == 1;
	enum { SIDE = 11 };
	float pos[3 * SIDE * SIDE * SIDE];
	size_t n = 0;
	for (int i = 0; i < SIDE; ++i)
		for (int j = 0; j < SIDE; ++j)
			for (int l = 0; l < SIDE; ++l, ++n) {
				// The block's own lattice (hsph_world_add_block's: 0.4 + (k + 1/2) dx), layer j sheared.
				pos[3 * n] = 0.4f + 0.01f * ((float)i + 0.5f + shear * (float)(j - SIDE / 2));
				pos[3 * n + 1] = 0.4f + 0.01f * ((float)j + 0.5f);
				pos[3 * n + 2] = 0.4f + 0.01f * ((float)l + 0.5f);
			}
	ck_assert_int_eq(hsph_world_add_particles(w, n, pos, NULL, NULL), HSPH_OK);
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
	particle_store *ps = &w->particles;
	const float C = 100.0f; // 1/(m s)
	size_t centre = SIZE_MAX;
	for (size_t i = 0; i < ps->count; ++i) {
		float dy = ps->y[i] - 0.455f;
		ps->vx[i] = C * dy * dy;
		ps->vy[i] = ps->vz[i] = 0.0f;
		ps->p[i] = 0.0f;
		ps->p_term[i] = 0.0f;
		if (fabsf(ps->x[i] - 0.455f) < 1e-4f && fabsf(dy) < 1e-4f && fabsf(ps->z[i] - 0.455f) < 1e-4f)
			centre = i;
	}
	ck_assert(centre != SIZE_MAX);
	hsph__density_pack(w);
	float a_max, v_max;
	ck_assert_int_eq(hsph__force_pass(w, &a_max, &v_max), HSPH_OK);
	double exact = 2.0 * (w->sph.viscosity / w->sph.rho0) * C;
	double ratio = ps->ax[centre] / exact;
	hsph_world_destroy(w);
	return ratio;
}

START_TEST(test_lattice_viscous_laplacian)
{
	// Corrected (the default), eq. 10's sum gives nu lap v on the lattice within 1 %, with either
	// density kernel; as printed it gives the lattice moment computed here (0.80 with spiky, 0.98 with
	// poly6), within 1 %: the fluid's viscosity would be that fraction of mu (docs/physics.md).
	for (int poly6 = 0; poly6 <= 1; ++poly6) {
		int kernel = poly6 ? HSPH_DENSITY_POLY6 : HSPH_DENSITY_SPIKY;
		double corrected = lattice_viscous_ratio(kernel, 1, 0.0f), printed = lattice_viscous_ratio(kernel, 0, 0.0f);
		double moment = test_lattice_viscous_moment(poly6);
		printf("viscous sum on the lattice, %s density: %.5f corrected, %.5f as printed (moment %.5f)\n",
		       poly6 ? "poly6" : "spiky", corrected, printed, moment);
		ck_assert_msg(fabs(corrected - 1.0) < 0.01, "corrected %.5f", corrected);
		ck_assert_msg(fabs(printed - moment) < 0.01 * moment, "printed %.5f, moment %.5f", printed, moment);
	}
}
END_TEST

// The lattice sheared by 0.3 and 0.5 dx per layer (a particle's neighbours at the strains of case 1's
// channel near its walls by t = L^2 / nu): with the lattice scale alone the sum is no longer nu lap v
// (measured 0.958 and 0.940, spiky density); with the particle's own moment 1.0055 and 1.011. What
// is left is the moment's anisotropy, which a scalar factor of the trace cannot follow (the sheared
// lattice's yy moment is above its mean over the axes): asserted within 1.5 %, and at most a quarter
// of the lattice scale's error.
START_TEST(test_sheared_lattice_viscous_laplacian)
{
	const float shears[2] = { 0.3f, 0.5f };
	for (int k = 0; k < 2; ++k) {
		double own = lattice_viscous_ratio(HSPH_DENSITY_SPIKY, 1, shears[k]);
		double lattice = lattice_viscous_ratio(HSPH_DENSITY_SPIKY, 2, shears[k]);
		printf("viscous sum on the lattice sheared by %.1f dx per layer: %.5f with the particle's moment, %.5f "
		       "with the lattice's\n", (double)shears[k], own, lattice);
		ck_assert_msg(fabs(own - 1.0) < 0.015, "own moment %.5f", own);
		ck_assert_msg(fabs(own - 1.0) < 0.25 * fabs(lattice - 1.0), "own %.5f, lattice %.5f", own, lattice);
	}
}
END_TEST

START_TEST(test_lattice_rest_density_with_walls)
{
	// A block filling a box corner: every particle, including those beside walls, edges and the
	// corner, has exactly rest density (walls by mirror images continue the lattice). The top and
	// open faces are away from the walls and have less.
	hsph_world *w = make_world(HSPH_PRESSURE_SYMMETRIC, HSPH_DENSITY_SPIKY, 0.0f);
	float lo[3] = { 0, 0, 0 }, hi[3] = { 0.1f, 0.1f, 0.1f };
	ck_assert_int_eq(hsph_world_set_domain(w, lo, hi), HSPH_OK);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	for (int a = 0; a < 3; ++a)
		b.max[a] = 0.1f;
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	ck_assert_int_eq(hsph__density_pass(w), HSPH_OK);
	const particle_store *ps = &w->particles;
	for (size_t i = 0; i < ps->count; ++i)
		ck_assert_msg(fabsf(ps->rho[i] - 1000.0f) < 0.01f, "particle at %g %g %g: rho = %g kg/m^3", ps->x[i],
		              ps->y[i], ps->z[i], ps->rho[i]);
	hsph_world_destroy(w);
}
END_TEST

Suite *forces_suite(void)
{
	Suite *s = suite_create("forces");
	TCase *tc = tcase_create("forces");
	tcase_set_timeout(tc, 60);
	tcase_add_test(tc, test_momentum_conserved_symmetric);
	tcase_add_test(tc, test_momentum_conserved_paper);
	tcase_add_test(tc, test_lattice_pressure_gradient);
	tcase_add_test(tc, test_lattice_viscous_laplacian);
	tcase_add_test(tc, test_sheared_lattice_viscous_laplacian);
	tcase_add_test(tc, test_lattice_rest_density_with_walls);
	suite_add_tcase(s, tc);
	return s;
}
