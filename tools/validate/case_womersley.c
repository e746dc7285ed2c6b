// Case 3 of docs/validation.md: Womersley flow (Womersley 1955) in the vessel's rigid periodic tube
// (tube_flow.h), driven by an oscillating pressure gradient G(t) = G0 cos(omega t) (as the
// acceleration G / rho along the axis) at the Womersley number alpha = R sqrt(omega / nu) = 4: a
// heart rate of 56 beats/min through a vessel of 3 mm radius with blood's viscosity (here omega and nu
// are both 30x blood's: the flow depends on alpha only, its size on G0). The periodic state is
//   u(r, t) = Re{ G0 / (i omega rho) [1 - J0(L r / R) / J0(L)] e^{i omega t} },  L = i^{3/2} alpha,
// and the flow rate's amplitude is that of the mean over the lumen, [1 - 2 J1(L) / (L J0(L))].
// Measured after the start-up has decayed (1.5 R^2 / nu: its slowest mode is then e^-8.7), over two
// periods: the amplitude and phase of the centre-line speed (the mean u_x of the particles within dx
// of the axis, by least squares to A cos + B sin + C) and of the mean speed over the lumen, against
// the same means of the analytic u over the same particles' radii. Goal 5 % and 5 degrees.
#define _XOPEN_SOURCE 700
#define _POSIX_C_SOURCE 200809L

#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tube_flow.h"

#define ALPHA 4.0
#define CENTRE_AMPLITUDE 0.01 // m/s, the centre-line speed's amplitude G0 sets
#define GOAL_PERCENT 5.0
#define GOAL_DEGREES 5.0
#define PERIODS 2
#define START_OF_VISCOUS 1.5  // the measurement starts at this many R^2 / nu

typedef struct womersley {
	double radius, omega, g0; // m, 1/s, Pa/m
	int imaginary;            // which part analytic() returns
} womersley;

// J0 by its power series sum_k (-z^2/4)^k / (k!)^2: |z| <= ALPHA = 4 here, where 40 terms leave
// less than 1e-20 of the sum.
static double complex bessel_j0(double complex z)
{
	const double complex q = -z * z / 4.0;
	double complex term = 1.0, sum = 1.0;
	for (int k = 1; k < 40; ++k) {
		term *= q / ((double)k * (double)k);
		sum += term;
	}
	return sum;
}

static double complex lambda(void)
{
	return ALPHA * cexp(I * 0.75 * M_PI); // i^{3/2} alpha
}

// The complex amplitude of u at radius r, m/s.
static double complex amplitude(const womersley *wo, double r)
{
	const double complex l = lambda();
	return wo->g0 / (I * wo->omega * TUBE_RHO) * (1.0 - bessel_j0(l * r / wo->radius) / bessel_j0(l));
}

static double analytic(double r, void *user)
{
	const womersley *wo = user;
	const double complex a = amplitude(wo, r);
	return wo->imaginary ? cimag(a) : creal(a);
}

static double drive(double t, void *user)
{
	const womersley *wo = user;
	return wo->g0 / TUBE_RHO * cos(wo->omega * t);
}

// u = A cos(omega t) + B sin(omega t) + C by least squares; returns A - i B, the complex amplitude
// whose real part times e^{i omega t} is u.
static double complex fit(const double *t, const double *u, int n, double omega)
{
	double m[3][4] = { { 0 } };
	for (int k = 0; k < n; ++k) {
		const double f[3] = { cos(omega * t[k]), sin(omega * t[k]), 1.0 };
		for (int a = 0; a < 3; ++a) {
			for (int b = 0; b < 3; ++b)
				m[a][b] += f[a] * f[b];
			m[a][3] += f[a] * u[k];
		}
	}
	for (int c = 0; c < 3; ++c) // Gauss-Jordan; the normal matrix is positive definite over two periods
		for (int a = 0; a < 3; ++a)
			if (a != c) {
				const double q = m[a][c] / m[c][c];
				for (int b = 0; b < 4; ++b)
					m[a][b] -= q * m[c][b];
			}
	return m[0][3] / m[0][0] - I * (m[1][3] / m[1][1]);
}

static double phase_degrees(double complex z)
{
	return carg(z) * 180.0 / M_PI;
}

// The phase of z in degrees, within 180 degrees of the phase of `near` (the error is then the
// difference itself, not a whole turn).
static double phase_near(double complex z, double complex near)
{
	const double p = phase_degrees(near);
	double d = phase_degrees(z) - p;
	while (d > 180.0)
		d -= 360.0;
	while (d < -180.0)
		d += 360.0;
	return p + d;
}

static void run(const hsph_validation_options *opts, hsph_validation_result *out)
{
	const double dx = opts->quick ? 0.0006 : 0.0003;
	womersley wo;
	memset(&wo, 0, sizeof wo);
	wo.radius = tube_flow_radius();
	wo.omega = ALPHA * ALPHA * TUBE_NU / (wo.radius * wo.radius);
	wo.g0 = 1.0;
	wo.g0 = CENTRE_AMPLITUDE / cabs(amplitude(&wo, 0.0)); // amplitude() is linear in g0
	const double period = 2.0 * M_PI / wo.omega, t1 = START_OF_VISCOUS * wo.radius * wo.radius / TUBE_NU;
	const double t_end = t1 + PERIODS * period;
	tube_flow tf;
	const int created = tube_flow_create(opts, dx, drive, &wo, &tf, out);
	if (created != 0) {
		if (created > 0)
			tube_flow_blew_up(out, -TUBE_SETTLE, t_end);
		return;
	}
	const int rings = tube_flow_rings(&tf);
	double *u = calloc((size_t)rings, sizeof *u), *ua = calloc((size_t)rings, sizeof *ua), *r = calloc((size_t)rings, sizeof *r);
	const int capacity = (int)(PERIODS * period / 1e-6) + 16; // steps of at least 1 us
	double *ts = malloc((size_t)capacity * sizeof *ts), *centre = malloc((size_t)capacity * sizeof *centre),
	       *mean = malloc((size_t)capacity * sizeof *mean);
	int n = 0, advanced = u && ua && r && ts && centre && mean ? tube_flow_advance(&tf, t1, out) : -1;
	double complex centre_exact = 0.0, mean_exact = 0.0;
	if (advanced == 0) {
		// The analytic means over the particles near the axis and over all, at their radii now (they
		// move along the axis, not across it).
		double whole[2];
		wo.imaginary = 0;
		tube_flow_profile(&tf, analytic, &wo, u, ua, r, whole);
		centre_exact = ua[0], mean_exact = whole[1];
		wo.imaginary = 1;
		tube_flow_profile(&tf, analytic, &wo, u, ua, r, whole);
		centre_exact += I * ua[0], mean_exact += I * whole[1];
	}
	while (advanced == 0 && tube_flow_time(&tf) < t_end && n < capacity) {
		hsph_result rs = hsph_world_step(tf.w, HSPH_DT_AUTO);
		out->steps++;
		if (rs != HSPH_OK) {
			advanced = rs == HSPH_ERROR_UNSTABLE ? 1 : -1;
			if (advanced < 0)
				hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "womersley: %s", hsph_world_last_error(tf.w));
			else
				snprintf(out->limited_by, sizeof out->limited_by, "flow: %s", hsph_world_last_error(tf.w));
			break;
		}
		double whole[2];
		tube_flow_profile(&tf, NULL, NULL, u, ua, r, whole);
		ts[n] = tube_flow_time(&tf);
		centre[n] = u[0];
		mean[n] = whole[0];
		++n;
	}
	if (advanced > 0)
		tube_flow_blew_up(out, tube_flow_time(&tf), t_end);
	if (advanced == 0 && n > 16) {
		const double complex centre_fit = fit(ts, centre, n, wo.omega), mean_fit = fit(ts, mean, n, wo.omega);
		if (opts->log)
			fprintf(opts->log, "womersley: alpha = %.1f, omega = %.1f 1/s (period %.1f ms), G0 = %.1f Pa/m; %d samples\n",
			        ALPHA, wo.omega, 1e3 * period, wo.g0, n);
		hsph_validation_add_percent(out, "centre-line speed amplitude", 1e3 * cabs(centre_fit), 1e3 * cabs(centre_exact),
		                            "mm/s", 1e3 * cabs(centre_exact), GOAL_PERCENT);
		hsph_validation_add_absolute(out, "centre-line speed phase (to G)", phase_near(centre_fit, centre_exact),
		                             phase_degrees(centre_exact), "deg", GOAL_DEGREES);
		hsph_validation_add_percent(out, "mean speed (flow rate / area) amplitude", 1e3 * cabs(mean_fit),
		                            1e3 * cabs(mean_exact), "mm/s", 1e3 * cabs(mean_exact), GOAL_PERCENT);
		hsph_validation_add_absolute(out, "mean speed phase (to G)", phase_near(mean_fit, mean_exact),
		                             phase_degrees(mean_exact), "deg", GOAL_DEGREES);
		// Documented misses (docs/validation.md, 3): at the trainer's spacing (quick) the phases and the
		// mean speed, which the wall's first layer carries too little of (as in case 2); at 0.3 mm
		// every row meets its goal.
		int missed = 0;
		for (int k = out->row_count - 4; k < out->row_count; ++k) {
			missed |= !out->rows[k].pass;
			if (opts->quick && k > out->row_count - 4)
				hsph_validation_known_miss(&out->rows[k]);
		}
		if (missed)
			snprintf(out->limited_by, sizeof out->limited_by,
			         "the tissue wall's grip on the fluid's first layer (case 2) at R = %.0f dx: the centre-line "
			         "amplitude is met, the flow near the wall lags and carries too little (docs/validation.md, 3)",
			         wo.radius / dx);
		FILE *csv = hsph_validation_open_output(opts, "womersley_centre.csv");
		if (csv) {
			fprintf(csv, "t_s,u_centre_m_s,u_centre_analytic_m_s,u_mean_m_s,u_mean_analytic_m_s\n");
			for (int k = 0; k < n; ++k) {
				const double complex e = cexp(I * wo.omega * ts[k]);
				fprintf(csv, "%.9g,%.9g,%.9g,%.9g,%.9g\n", ts[k], centre[k], creal(centre_exact * e), mean[k],
				        creal(mean_exact * e));
			}
			fclose(csv);
		}
		if (opts->out_dir) {
			double *xs = malloc((size_t)n * sizeof *xs), *ya = malloc((size_t)n * sizeof *ya), *ym = malloc((size_t)n * sizeof *ym);
			if (xs && ya && ym) {
				for (int k = 0; k < n; ++k) {
					xs[k] = 1e3 * ts[k];
					ym[k] = 1e3 * centre[k];
					ya[k] = 1e3 * creal(centre_exact * cexp(I * wo.omega * ts[k]));
				}
				const double *series[2] = { ym, ya };
				hsph_validation_plot(opts, "womersley_centre.png", xs, series, 2, n);
			}
			free(xs);
			free(ya);
			free(ym);
		}
	}
	tube_flow_destroy(&tf);
	free(u);
	free(ua);
	free(r);
	free(ts);
	free(centre);
	free(mean);
}

const hsph_validation_case hsph_validation_case_womersley = {
	"womersley", "Womersley flow at alpha = 4 in the rigid vessel tube (periodic)", run
};
