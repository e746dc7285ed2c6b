// Helpers shared by the test files.
#ifndef HSPH_TEST_UTIL_H
#define HSPH_TEST_UTIL_H

#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "hemosph/hemosph.h"
#include "hemosph/scene.h"

// Path of a built-in scene: $HSPH_SCENES/NAME (set by `make check`), else scenes/NAME.
static inline const char *test_scene_path(const char *name, char *buf, size_t size)
{
	const char *dir = getenv("HSPH_SCENES");
	snprintf(buf, size, "%s/%s", dir && *dir ? dir : "scenes", name);
	return buf;
}

// Load a built-in scene and create its world; fails the test with the library's message otherwise.
static inline hsph_world *test_world_from_scene(const char *name, hsph_scene **out_scene)
{
	char path[1024], error[1024];
	hsph_scene *scene = NULL;
	hsph_result r = hsph_scene_load(test_scene_path(name, path, sizeof path), &scene, error, sizeof error);
	ck_assert_msg(r == HSPH_OK, "%s", error);
	hsph_world *world = NULL;
	r = hsph_scene_create_world(scene, &world, error, sizeof error);
	ck_assert_msg(r == HSPH_OK, "%s", error);
	if (out_scene)
		*out_scene = scene;
	else
		hsph_scene_destroy(scene);
	return world;
}

// Simulated time of the long physics runs. The sanitizer build (make check-sanitize sets
// HSPH_SHORT_TESTS=1) looks for memory errors and undefined behaviour, for which a fraction of the run
// covers the same code; `make check` runs them in full and holds the physics tolerances there.
// The lattice second moment of eq. 10's viscous sum with the calibrated volumes, at h = 2 dx, in
// double from eq. 16 and the density kernel (eq. 13 or 14), independently of the library's code:
// sum_j V x_j^2 lap W(r_j) / 2 with V = 1 / sum_j W (dx = 1). Eq. 10 as printed gives this fraction
// of nu lap v on the lattice; the viscosity correction scales by its inverse (docs/physics.md).
static inline double test_lattice_viscous_moment(int poly6)
{
	const double h = 2.0, cl = 45.0 / (3.14159265358979323846 * pow(h, 6));
	double sum_w = 0.0, moment = 0.0;
	for (int i = -2; i <= 2; ++i)
		for (int j = -2; j <= 2; ++j)
			for (int l = -2; l <= 2; ++l) {
				double r2 = (double)(i * i + j * j + l * l), r = sqrt(r2);
				if (r >= h)
					continue;
				sum_w += poly6 ? 315.0 / (64.0 * 3.14159265358979323846 * pow(h, 9)) * pow(h * h - r2, 3)
				               : 15.0 / (3.14159265358979323846 * pow(h, 6)) * pow(h - r, 3);
				moment += (double)(i * i) * cl * (h - r);
			}
	return moment / sum_w / 2.0;
}

static inline double test_run_time(double full, double short_run)
{
	const char *s = getenv("HSPH_SHORT_TESTS");
	return s && *s == '1' ? short_run : full;
}

static inline void test_step_ok(hsph_world *world, double dt)
{
	hsph_result r = hsph_world_step(world, dt);
	ck_assert_msg(r == HSPH_OK, "step failed: %s: %s", hsph_result_string(r), hsph_world_last_error(world));
}

// Pressure against the hydrostatic rho0 g d in depth bins of one spacing under a free surface at
// `top` (m), each sample weighted by its step dt (tests/test_hydrostatic.c, tests/test_dfsph.c).
#define TEST_DEPTH_BINS 64
typedef struct test_depth_bins {
	double sum_err[TEST_DEPTH_BINS]; // Pa s
	double weight[TEST_DEPTH_BINS];  // s
} test_depth_bins;

static inline void test_depth_bins_add(test_depth_bins *b, const hsph_world *world, double top, double dx, double rho0,
                                       double g, double dt)
{
	hsph_particle_view v;
	hsph_world_get_particles(world, &v, sizeof v);
	for (size_t i = 0; i < v.count; ++i) {
		double depth = top - v.y[i];
		int bin = (int)floor(depth / dx);
		if (bin < 0 || bin >= TEST_DEPTH_BINS)
			continue;
		b->sum_err[bin] += dt * (v.pressure[i] - rho0 * g * depth);
		b->weight[bin] += dt;
	}
}

// The largest mean error of the bins deeper than `exempt` (m), printed bin by bin as a share of
// p_scale (Pa); *out_bins counts the bins.
static inline double test_depth_bins_worst(const test_depth_bins *b, double dx, double exempt, double p_scale,
                                           const char *who, int *out_bins)
{
	double worst = 0.0;
	int bins = 0;
	for (int k = 0; k < TEST_DEPTH_BINS; ++k) {
		if (b->weight[k] == 0.0 || k * dx < exempt - 1e-9)
			continue;
		double err = b->sum_err[k] / b->weight[k];
		printf("%s: depth %.3f m  mean p - rho0 g d = %+7.2f Pa  (%+.2f %% of rho0 g H)\n", who, (k + 0.5) * dx, err,
		       100.0 * err / p_scale);
		if (fabs(err) > fabs(worst))
			worst = err;
		++bins;
	}
	*out_bins = bins;
	return worst;
}

#endif
