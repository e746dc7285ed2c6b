// Case 2 of docs/validation.md: Hagen-Poiseuille flow from rest in the vessel's rigid tube, periodic
// along its axis (tube_flow.h), driven by a uniform pressure gradient G (as the acceleration G / rho
// along the axis). The start-up flow (Szymanski 1932) is
//   u(r, t) = G / (4 mu) (R^2 - r^2) - sum_n 2 G R^2 / (mu l_n^3 J1(l_n)) J0(l_n r / R) exp(-l_n^2 nu t / R^2)
// (l_n the zeros of J0; the series is the steady parabola's Fourier-Bessel series, so u = 0 at t = 0),
// and the steady flow rate Q = pi R^4 G / (8 mu). Measured: the profile in rings of one spacing at
// t = 0.05, 0.1 and 0.2 R^2 / nu and at 1.5 R^2 / nu (steady: the slowest mode is then
// e^-8.7 = 2e-4 of its start), worst ring against the same ring's particles' mean of u(r, t), in % of
// the steady peak speed G R^2 / (4 mu); and Q (the lumen's area times the particles' mean speed,
// against the mean of the steady u(r) over the same particles' radii). Goal 3 % for both. This checks
// the no-slip condition through the pseudo-particles of a curved tissue wall, at the trainer's
// spacing (quick: 0.6 mm, R = 5 dx) and at half of it (full).
#define _XOPEN_SOURCE 700
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tube_flow.h"

#define PEAK 0.01           // m/s, the steady centre-line speed G R^2 / (4 mu): Re = 2 R u_mean / nu = 0.3
#define GOAL_PERCENT 3.0
#define TIMES 4
#define MODES 60

static const double time_fractions[TIMES] = { 0.05, 0.1, 0.2, 1.5 }; // of R^2 / nu

typedef struct startup {
	double radius, gradient, mu, t; // m, Pa/m, Pa s, s
	double zeros[MODES];
} startup;

// The first MODES zeros of J0, by Newton's method (J0' = -J1) from McMahon's (n - 1/4) pi.
static void bessel_zeros(double *zeros)
{
	for (int n = 0; n < MODES; ++n) {
		double x = (n + 0.75) * M_PI;
		for (int it = 0; it < 20; ++it)
			x += j0(x) / j1(x);
		zeros[n] = x;
	}
}

static double startup_u(double r, void *user)
{
	const startup *s = user;
	const double R = s->radius, nu = s->mu / TUBE_RHO;
	double u = s->gradient / (4.0 * s->mu) * (R * R - r * r);
	if (r >= R)
		return 0.0;
	for (int n = 0; n < MODES; ++n) {
		const double l = s->zeros[n];
		u -= 2.0 * s->gradient * R * R / (s->mu * l * l * l * j1(l)) * j0(l * r / R) * exp(-l * l * nu * s->t / (R * R));
	}
	return u;
}

// The driving acceleration G / rho along the axis.
static double drive(double t, void *user)
{
	(void)t;
	const startup *s = user;
	return s->gradient / TUBE_RHO;
}

static void run(const hsph_validation_options *opts, hsph_validation_result *out)
{
	const double dx = opts->quick ? 0.0006 : 0.0003;
	tube_flow tf;
	startup s;
	memset(&s, 0, sizeof s);
	s.radius = tube_flow_radius();
	s.mu = TUBE_NU * TUBE_RHO;
	s.gradient = 4.0 * s.mu * PEAK / (s.radius * s.radius);
	const double t_end = time_fractions[TIMES - 1] * s.radius * s.radius / TUBE_NU;
	const int created = tube_flow_create(opts, dx, drive, &s, &tf, out);
	if (created != 0) {
		if (created > 0)
			tube_flow_blew_up(out, -TUBE_SETTLE, t_end);
		return;
	}
	bessel_zeros(s.zeros);
	const double t_visc = tf.radius * tf.radius / TUBE_NU;
	const int rings = tube_flow_rings(&tf);
	double *u = calloc((size_t)rings * TIMES, sizeof *u), *ua = calloc((size_t)rings * TIMES, sizeof *ua),
	       *r = calloc((size_t)rings * TIMES, sizeof *r);
	double whole[2] = { 0.0, 0.0 };
	int missed = 0;
	for (int k = 0; k < TIMES; ++k) {
		s.t = time_fractions[k] * t_visc;
		const int advanced = u && ua && r ? tube_flow_advance(&tf, s.t, out) : -1;
		if (advanced > 0)
			tube_flow_blew_up(out, tube_flow_time(&tf), t_end);
		if (advanced != 0)
			break;
		s.t = tube_flow_time(&tf);
		tube_flow_profile(&tf, startup_u, &s, u + (size_t)k * rings, ua + (size_t)k * rings, r + (size_t)k * rings, whole);
		if (opts->log)
			fprintf(opts->log, "hagen_poiseuille: t = %.4g s, %ld steps, mean speed %.4g mm/s (analytic %.4g)\n", s.t,
			        out->steps, 1e3 * whole[0], 1e3 * whole[1]);
		int worst = 0;
		double worst_error = -1.0;
		for (int b = 0; b < rings; ++b) {
			const double e = fabs(u[k * rings + b] - ua[k * rings + b]);
			if (r[k * rings + b] > 0.0 && e > worst_error)
				worst_error = e, worst = b;
		}
		char what[96];
		snprintf(what, sizeof what, "u(r) worst ring, t = %.2g R^2/nu%s", time_fractions[k], k == TIMES - 1 ? " (steady)" : "");
		hsph_validation_row *row = hsph_validation_add_percent(out, what, 1e3 * u[k * rings + worst],
		                                                       1e3 * ua[k * rings + worst], "mm/s", 1e3 * PEAK, GOAL_PERCENT);
		missed |= row && !row->pass;
		hsph_validation_known_miss(row); // docs/validation.md, 2: every row, both resolutions
	}
	const int complete = out->status == HSPH_VALIDATION_MEASURED && out->row_count == TIMES;
	if (complete) {
		// The steady flow rate: the lumen's area times the mean speed, measured and analytic.
		const double area = M_PI * tf.radius * tf.radius;
		hsph_validation_row *row = hsph_validation_add_percent(out, "flow rate Q (steady)", 1e9 * area * whole[0],
		                                                       1e9 * area * whole[1], "mm^3/s", 1e9 * area * whole[1],
		                                                       GOAL_PERCENT);
		missed |= row && !row->pass;
		hsph_validation_known_miss(row);
		// For the reader: pi R^4 G / (8 mu) itself (the particles' radii are not the continuum's).
		hsph_validation_add_percent(out, "Q against pi R^4 G / (8 mu) (no goal)", 1e9 * area * whole[0],
		                            1e9 * M_PI * pow(tf.radius, 4) * s.gradient / (8.0 * s.mu), "mm^3/s",
		                            1e9 * M_PI * pow(tf.radius, 4) * s.gradient / (8.0 * s.mu), NAN);
		// For the reader: where the steady flow's no-slip wall is, from u = c - a r^2 fitted to the rings.
		const double *us = u + (size_t)(TIMES - 1) * rings, *rs = r + (size_t)(TIMES - 1) * rings;
		double n = 0.0, sx = 0.0, sy = 0.0, sxx = 0.0, sxy = 0.0;
		for (int b = 0; b < rings; ++b)
			if (rs[b] > 0.0) {
				const double x = rs[b] * rs[b];
				n += 1.0, sx += x, sy += us[b], sxx += x * x, sxy += x * us[b];
			}
		const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx), intercept = (sy - slope * sx) / n;
		const double wall = slope < 0.0 && intercept > 0.0 ? sqrt(-intercept / slope) : NAN;
		hsph_validation_add_percent(out, "no-slip radius of the steady profile (fit, no goal)", 1e3 * wall, 1e3 * tf.radius,
		                            "mm", 1e3 * tf.radius, NAN);
		if (missed)
			snprintf(out->limited_by, sizeof out->limited_by,
			         "the tissue wall's grip on the fluid's first layer: it slides in the start-up and sticks in the "
			         "steady flow, whose no-slip wall lies %.2f mm (%.2f dx) inside the tube (docs/validation.md, 2)",
			         1e3 * (tf.radius - wall), (tf.radius - wall) / dx);
	}
	tube_flow_destroy(&tf);

	FILE *csv = complete ? hsph_validation_open_output(opts, "hagen_poiseuille_profile.csv") : NULL;
	if (csv) {
		fprintf(csv, "r_m");
		for (int k = 0; k < TIMES; ++k)
			fprintf(csv, ",u_t%.2f_m_s,u_analytic_t%.2f_m_s", time_fractions[k], time_fractions[k]);
		fprintf(csv, "\n");
		for (int b = 0; b < rings; ++b) {
			fprintf(csv, "%.9g", r[(TIMES - 1) * rings + b]);
			for (int k = 0; k < TIMES; ++k)
				fprintf(csv, ",%.9g,%.9g", u[k * rings + b], ua[k * rings + b]);
			fprintf(csv, "\n");
		}
		fclose(csv);
	}
	if (opts->out_dir && complete) {
		// One picture per time: the rings' mean speed (points) and the start-up flow (line), mm/s over r in mm.
		double xs[64], ym[64], ya[64];
		const int n = rings < 64 ? rings : 64;
		for (int k = 0; k < TIMES; ++k) {
			for (int b = 0; b < n; ++b) {
				xs[b] = 1e3 * r[k * rings + b];
				ym[b] = 1e3 * u[k * rings + b];
				ya[b] = 1e3 * ua[k * rings + b];
			}
			const double *series[2] = { ym, ya };
			char name[64];
			snprintf(name, sizeof name, "hagen_poiseuille_t%.2f.png", time_fractions[k]);
			hsph_validation_plot(opts, name, xs, series, 2, n);
		}
	}
	free(u);
	free(ua);
	free(r);
}

const hsph_validation_case hsph_validation_case_hagen_poiseuille = {
	"hagen_poiseuille", "Hagen-Poiseuille flow from rest in the rigid vessel tube (periodic)", run
};
