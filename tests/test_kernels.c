// Kernels (src/kernels.h): normalisation, derivatives against finite differences, compact support.
#include <check.h>
#include <math.h>

#include "fluid/kernels.h"
#include "suites.h"

static const double support = 0.02; // m

// 4 pi integral of W(r) r^2 dr over [0, h] by the midpoint rule in double; 20000 panels resolve the
// polynomial kernels to ~1e-8 and the 1/r singularity of the viscosity kernel well enough.
static double radial_integral(float (*w)(const kernel_coeffs *, float), const kernel_coeffs *k)
{
	const int n = 20000;
	double sum = 0.0, dr = support / n;
	for (int i = 0; i < n; ++i) {
		double r = (i + 0.5) * dr;
		sum += (double)w(k, (float)r) * r * r;
	}
	return 4.0 * M_PI * sum * dr;
}

static float poly6_of_r(const kernel_coeffs *k, float r)
{
	return poly6_w(k, r * r);
}

START_TEST(test_normalisation)
{
	kernel_coeffs k = kernel_coeffs_make(support);
	// The integral of each kernel over its support is 1 (dimensionless), to 1e-3.
	ck_assert_double_eq_tol(radial_integral(poly6_of_r, &k), 1.0, 1e-3);
	ck_assert_double_eq_tol(radial_integral(spiky_w, &k), 1.0, 1e-3);
	ck_assert_double_eq_tol(radial_integral(visc_w, &k), 1.0, 1e-3);
}
END_TEST

START_TEST(test_gradients_match_finite_differences)
{
	kernel_coeffs k = kernel_coeffs_make(support);
	const double eps = 1e-6; // m
	for (int i = 1; i < 20; ++i) {
		double r = support * i / 20.0;
		// Finite differences in double of the exact formulas (eqs. 13, 14), against the float code.
		double c6 = 315.0 / (64.0 * M_PI * pow(support, 9));
		double dp = c6 * (pow(support * support - (r + eps) * (r + eps), 3) - pow(support * support - (r - eps) * (r - eps), 3)) / (2 * eps);
		double cs = 15.0 / (M_PI * pow(support, 6));
		double ds = cs * (pow(support - r - eps, 3) - pow(support - r + eps, 3)) / (2 * eps);
		double scale_p = fabs(dp) + 1e-3 * cs * pow(support, 2); // relative tolerance, floor near r = h
		ck_assert_double_eq_tol(poly6_grad_scale(&k, (float)(r * r)) * r, dp, 1e-4 * scale_p);
		ck_assert_double_eq_tol(spiky_dwdr(&k, (float)r), ds, 1e-4 * (fabs(ds) + 1e-3 * cs * support * support));
	}
}
END_TEST

// Laplacian of a radial function: f'' + 2 f' / r, by central differences in double.
static double radial_laplacian(double (*f)(double), double r, double eps)
{
	double fp = (f(r + eps) - f(r - eps)) / (2 * eps);
	double fpp = (f(r + eps) - 2 * f(r) + f(r - eps)) / (eps * eps);
	return fpp + 2 * fp / r;
}

static double poly6_exact(double r)
{
	double d = support * support - r * r;
	return 315.0 / (64.0 * M_PI * pow(support, 9)) * d * d * d;
}

static double visc_exact(double r)
{
	double q = r / support;
	return 15.0 / (2.0 * M_PI * pow(support, 3)) * (-0.5 * q * q * q + q * q + 0.5 / q - 1.0);
}

START_TEST(test_laplacians_match_finite_differences)
{
	kernel_coeffs k = kernel_coeffs_make(support);
	const double eps = 2e-5;
	for (int i = 1; i < 19; ++i) {
		double r = support * i / 20.0;
		double lp = radial_laplacian(poly6_exact, r, eps);
		double lv = radial_laplacian(visc_exact, r, eps);
		double scale = 45.0 / (M_PI * pow(support, 5)); // size of eq. 16 at r = 0
		ck_assert_double_eq_tol(poly6_lap(&k, (float)(r * r)), lp, 1e-3 * scale);
		// Eq. 16 is the Laplacian of eq. 15.
		ck_assert_double_eq_tol(visc_lap(&k, (float)r), lv, 1e-3 * scale);
		ck_assert(visc_lap(&k, (float)r) > 0.0f); // positive everywhere inside (section 3.5)
	}
}
END_TEST

START_TEST(test_zero_outside_support)
{
	kernel_coeffs k = kernel_coeffs_make(support);
	const float outside[] = { (float)support, (float)support * 1.0001f, (float)support * 2.0f, 1e6f };
	for (size_t i = 0; i < sizeof outside / sizeof outside[0]; ++i) {
		float r = outside[i];
		ck_assert(poly6_w(&k, r * r) == 0.0f);
		ck_assert(poly6_grad_scale(&k, r * r) == 0.0f);
		ck_assert(poly6_lap(&k, r * r) == 0.0f);
		ck_assert(spiky_w(&k, r) == 0.0f);
		ck_assert(spiky_dwdr(&k, r) == 0.0f);
		ck_assert(visc_w(&k, r) == 0.0f);
		ck_assert(visc_lap(&k, r) == 0.0f);
	}
	// Spiky keeps a non-vanishing gradient at the centre (the repulsion the paper wants); poly6 does not.
	ck_assert(spiky_dwdr(&k, 0.0f) < 0.0f);
	// Poly6: grad W = -945 / (32 pi h^9) (h^2 - r^2)^2 r (PHYSICS.md), so the scale at r = 0 is finite,
	// -945 / (32 pi h^5) (1/m^5): to 1e-5 of it (a few float roundings)...
	const double h = support, c_grad = 945.0 / (32.0 * M_PI * pow(h, 9));
	const double scale0 = -c_grad * pow(h, 4);
	ck_assert_double_eq_tol(poly6_grad_scale(&k, 0.0f), scale0, 1e-5 * fabs(scale0));
	// ... and the gradient vector |scale| r vanishes linearly at the centre. Its largest size is at
	// r = h / sqrt(5): c_grad (4 h^2 / 5)^2 h / sqrt(5) (1/m^4); at r = 1e-4 h it is 1e-4 h |scale0| =
	// 3.49e-4 of that maximum. Bound it by 1e-3 of the maximum (spiky, with its finite gradient at the
	// centre, gives 5.3 there).
	const double grad_max = c_grad * pow(0.8 * h * h, 2) * h / sqrt(5.0);
	const float r_small = (float)(1e-4 * h);
	double grad_small = fabs((double)poly6_grad_scale(&k, r_small * r_small)) * r_small;
	ck_assert_msg(grad_small < 1e-3 * grad_max, "|grad W| at 1e-4 h is %g of its maximum", grad_small / grad_max);
}
END_TEST

Suite *kernels_suite(void)
{
	Suite *s = suite_create("kernels");
	TCase *tc = tcase_create("kernels");
	tcase_add_test(tc, test_normalisation);
	tcase_add_test(tc, test_gradients_match_finite_differences);
	tcase_add_test(tc, test_laplacians_match_finite_differences);
	tcase_add_test(tc, test_zero_outside_support);
	suite_add_tcase(s, tc);
	return s;
}
