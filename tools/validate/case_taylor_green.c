// Case 4 of docs/validation.md: the decaying Taylor-Green vortex (2D, Taylor & Green 1937), periodic
// in x, y and z (hsph_world_def.periodic_axes; the flow does not depend on z), from
//   u = U sin(k x) cos(k y),  v = -U cos(k x) sin(k y),  w = 0,  k = 2 pi / L,
// set particle by particle through hsph_world_add_particles(). The Navier-Stokes solution keeps that
// shape and decays as exp(-2 nu k^2 t), so the kinetic energy decays as E(t) = E0 exp(-4 nu k^2 t).
// The decay rate is fitted (least squares on ln E) over t in [T0, T1] and compared with 4 nu k^2:
// goal 2 %. The fit starts after T0 = 0.1 of the e-folding time 1 / (4 nu k^2): the start has the
// lattice at rest density, while the vortex needs its pressure p = rho U^2 / 4 (cos 2kx + cos 2ky)
// (relative to the mean), which the first sound waves build (weakly compressible) or the first solve
// gives (dfsph).
//
// The pressure has negative parts relative to the mean: with clamp_negative_pressure (the default,
// p >= 0) a fluid at rest density could not carry them, so the case turns the clamp off and the
// equation of state p = k (rho - rho0) takes both signs (a background pressure, the usual remedy of
// weakly compressible SPH against tensile instability and particle disorder in this flow, Adami et al.
// 2013, is not offered by the library; at Re = 1 the viscosity keeps the particles ordered).
#define _XOPEN_SOURCE 700
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "validate.h"

#define BOX_L 0.01        // m, the period
#define NU 1e-3           // m^2/s
#define RHO0 1000.0       // kg/m^3
#define SPEED 0.1         // m/s, U: Re = U L / nu = 1
#define SOUND 2.0         // m/s: Mach U / c = 0.05
#define GOAL_PERCENT 2.0
#define FIT_START 0.1     // of the e-folding time
#define FIT_END 1.0
#define SAMPLES 40
#define STEP_OF_VISCOUS 0.4 // see case_poiseuille.c: the library's viscous limit itself is unstable

static double kinetic_energy(const hsph_world *w, double mass)
{
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	double e = 0.0;
	for (size_t i = 0; i < v.count; ++i)
		e += 0.5 * mass * ((double)v.vx[i] * v.vx[i] + (double)v.vy[i] * v.vy[i] + (double)v.vz[i] * v.vz[i]);
	return e;
}

static void run(const hsph_validation_options *opts, hsph_validation_result *out)
{
	// Particles per period: quick 24, full 48 (docs/validation.md); 6 layers along z.
	const int n = opts->quick ? 24 : 48, nz = 6;
	const double dx = BOX_L / n, k = 2.0 * M_PI / BOX_L, rate = 4.0 * NU * k * k, t_e = 1.0 / rate;
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = (float)dx;
	def.rest_density = (float)RHO0;
	def.viscosity = (float)(NU * RHO0);
	def.stiffness = (float)(SOUND * SOUND);
	def.clamp_negative_pressure = 0; // the vortex's pressure has both signs (above)
	def.surface_tension = 0.0f;
	def.gravity[0] = def.gravity[1] = def.gravity[2] = 0.0f;
	def.solver = opts->solver;
	def.num_threads = opts->num_threads;
	def.periodic_axes = HSPH_PERIODIC_X | HSPH_PERIODIC_Y | HSPH_PERIODIC_Z;
	def.max_dt = (float)(STEP_OF_VISCOUS * 0.125 * (2.0 * dx) * (2.0 * dx) / NU);
	def.domain_max[0] = def.domain_max[1] = (float)BOX_L;
	def.domain_max[2] = (float)(nz * dx);
	hsph_world *w = NULL;
	char error[512];
	hsph_result r = hsph_world_create(&def, &w, error, sizeof error);
	if (r != HSPH_OK) {
		hsph_validation_fail(out, r == HSPH_ERROR_UNSUPPORTED ? HSPH_VALIDATION_UNSUPPORTED : HSPH_VALIDATION_FAILED,
		                     "%s", error);
		return;
	}
	const size_t count = (size_t)n * (size_t)n * (size_t)nz;
	float *pos = malloc(3 * count * sizeof *pos), *vel = malloc(3 * count * sizeof *vel);
	if (pos == NULL || vel == NULL) {
		free(pos);
		free(vel);
		hsph_world_destroy(w);
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "out of memory for %zu particles", count);
		return;
	}
	size_t i = 0;
	for (int c = 0; c < nz; ++c)
		for (int b = 0; b < n; ++b)
			for (int a = 0; a < n; ++a, ++i) {
				const double x = (a + 0.5) * dx, y = (b + 0.5) * dx, z = (c + 0.5) * dx;
				pos[3 * i] = (float)x, pos[3 * i + 1] = (float)y, pos[3 * i + 2] = (float)z;
				vel[3 * i] = (float)(SPEED * sin(k * x) * cos(k * y));
				vel[3 * i + 1] = (float)(-SPEED * cos(k * x) * sin(k * y));
				vel[3 * i + 2] = 0.0f;
			}
	r = hsph_world_add_particles(w, count, pos, vel, NULL);
	free(pos);
	free(vel);
	hsph_world_info info;
	hsph_world_get_info(w, &info, sizeof info);
	const double e0 = kinetic_energy(w, info.particle_mass);
	double ts[SAMPLES], es[SAMPLES], exact[SAMPLES];
	for (int s = 0; s < SAMPLES && r == HSPH_OK; ++s) {
		const double target = t_e * (FIT_START + (FIT_END - FIT_START) * s / (SAMPLES - 1));
		while (r == HSPH_OK && hsph_world_time(w) < target) {
			r = hsph_world_step_toward(w, target);
			out->steps++;
		}
		ts[s] = hsph_world_time(w);
		es[s] = kinetic_energy(w, info.particle_mass);
		exact[s] = e0 * exp(-rate * ts[s]);
	}
	if (r != HSPH_OK) {
		hsph_validation_fail(out, r == HSPH_ERROR_UNSUPPORTED ? HSPH_VALIDATION_UNSUPPORTED : HSPH_VALIDATION_FAILED,
		                     "%s", hsph_world_last_error(w));
		hsph_world_destroy(w);
		return;
	}
	hsph_world_destroy(w);
	if (opts->log)
		fprintf(opts->log, "taylor_green: %zu particles, %ld steps to t = %.3g s\n", count, out->steps, ts[SAMPLES - 1]);

	// ln E = a - lambda t by least squares.
	double st = 0.0, sl = 0.0, stt = 0.0, stl = 0.0;
	for (int s = 0; s < SAMPLES; ++s) {
		const double l = log(es[s]);
		st += ts[s], sl += l, stt += ts[s] * ts[s], stl += ts[s] * l;
	}
	const double fitted = -(SAMPLES * stl - st * sl) / (SAMPLES * stt - st * st);
	const hsph_validation_row *row =
	    hsph_validation_add_percent(out, "kinetic energy decay rate (fit)", fitted, rate, "1/s", rate, GOAL_PERCENT);
	// For the reader: the energy at the end against E0 exp(-4 nu k^2 t) (no goal of its own: the
	// start's transient enters it).
	hsph_validation_add_percent(out, "E(t_end) / E0 (no goal)", es[SAMPLES - 1] / e0, exact[SAMPLES - 1] / e0, "1",
	                            exact[SAMPLES - 1] / e0, NAN);
	if (row && !row->pass)
		snprintf(out->limited_by, sizeof out->limited_by,
		         "resolution and the particle disorder the vortex leaves (the viscosity's lattice sum is corrected, "
		         "docs/physics.md; before it the vortex decayed ~20 %% too slowly)");

	FILE *csv = hsph_validation_open_output(opts, "taylor_green_energy.csv");
	if (csv) {
		fprintf(csv, "t_s,E_over_E0,analytic_E_over_E0\n");
		for (int s = 0; s < SAMPLES; ++s)
			fprintf(csv, "%.9g,%.9g,%.9g\n", ts[s], es[s] / e0, exact[s] / e0);
		fclose(csv);
	}
	if (opts->out_dir) {
		double xs[SAMPLES], ym[SAMPLES], ya[SAMPLES];
		for (int s = 0; s < SAMPLES; ++s) {
			xs[s] = 1e3 * ts[s];
			ym[s] = es[s] / e0;
			ya[s] = exact[s] / e0;
		}
		const double *series[2] = { ym, ya };
		hsph_validation_plot(opts, "taylor_green_energy.png", xs, series, 2, SAMPLES);
	}
}

const hsph_validation_case hsph_validation_case_taylor_green = { "taylor_green",
	                                                               "Taylor-Green vortex, kinetic energy decay (2D, periodic)",
	                                                               run };
