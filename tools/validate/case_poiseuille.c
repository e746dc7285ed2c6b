// Case 1 of docs/validation.md: plane Poiseuille flow from rest (Morris, Fox & Zhu 1997, J. Comput.
// Phys. 136, 214-226, eq. 22). The box walls at y = 0 and y = L (mirror images, no-slip), a body force
// F per unit mass along x (the world's gravity), periodic along x and z (hsph_world_def.periodic_axes).
// The transient profile
//   u(y, t) = F / (2 nu) y (L - y) - sum_n 4 F L^2 / (nu pi^3 (2n+1)^3) sin((2n+1) pi y / L)
//             exp(-(2n+1)^2 pi^2 nu t / L^2)
// (eq. 22 written with u >= 0 for F > 0: its steady part is F / (2 nu) y (L - y), and the series is
// that parabola's sine series, so u = 0 at t = 0) is compared at t = 0.1, 0.2 and 0.4 of L^2 / nu and
// at L^2 / nu (steady: the slowest mode is then e^-pi^2 = 5e-5 of its start), bin by bin (one lattice
// layer each, the mean u_x of its particles): goal 2 % of the steady peak speed F L^2 / (8 nu) for the
// worst bin; and the steady centre-line speed of a parabola fitted to the bins, goal 2 %.
// Then the same channel between two rigid tissue slabs (hsph_mesh_def.rigid, box meshes spanning
// both periodic axes, coupled through their pseudo-particles across the seams) instead of the box's
// mirror walls: the no-slip of a flat tissue wall, rows marked "slabs:".
#define _XOPEN_SOURCE 700
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "validate.h"
#include "hemosph/mesh.h"

// The channel (Morris et al. use L = 1 mm, nu = 1e-6 m^2/s, F = 1e-4 m/s^2, Re = 0.0125): the same
// Reynolds number order with a stiffness the library's range allows that keeps the float rounding of
// the pressure (c^2 * 1e-6 / h) below 1e-3 of F. Re = u0 L / nu = 0.1, Mach u0 / c = 0.01.
#define CHANNEL_L 0.01     // m
#define NU 1e-3            // m^2/s
#define RHO0 1000.0        // kg/m^3
#define PEAK 0.01          // m/s, F L^2 / (8 nu)
#define SOUND 1.0          // m/s
#define GOAL_PERCENT 2.0
#define STEP_OF_VISCOUS 0.4
#define TIMES 4

static const double time_fractions[TIMES] = { 0.1, 0.2, 0.4, 1.0 }; // of L^2 / nu

static double body_force(void)
{
	return 8.0 * NU * PEAK / (CHANNEL_L * CHANNEL_L);
}

// Eq. 22 (signs as above), the series to 200 terms (the term's size falls as (2n+1)^-3).
static double analytic_u(double y, double t)
{
	const double f = body_force(), l = CHANNEL_L;
	double u = f / (2.0 * NU) * y * (l - y);
	for (int n = 0; n < 200; ++n) {
		const double k = 2.0 * n + 1.0;
		u -= 4.0 * f * l * l / (NU * M_PI * M_PI * M_PI * k * k * k) * sin(k * M_PI * y / l) *
		     exp(-k * k * M_PI * M_PI * NU * t / (l * l));
	}
	return u;
}

// The mean u_x and y of each layer's particles, y from the lower wall at `floor`.
static void profile(const hsph_world *w, int layers, double dx, double floor_y, double *u, double *y)
{
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	double *count = calloc((size_t)layers, sizeof *count);
	for (int b = 0; b < layers; ++b)
		u[b] = y[b] = 0.0;
	for (size_t i = 0; i < v.count; ++i) {
		int b = (int)floor((v.y[i] - floor_y) / dx);
		b = b < 0 ? 0 : b >= layers ? layers - 1 : b;
		u[b] += v.vx[i];
		y[b] += v.y[i] - floor_y;
		count[b] += 1.0;
	}
	for (int b = 0; b < layers; ++b)
		if (count[b] > 0.0) {
			u[b] /= count[b];
			y[b] /= count[b];
		}
	free(count);
}

// Slabs of this many spacings: the wall of the fluid is their inner face, and the box's own walls lie
// beyond the fluid's reach behind them.
#define SLAB_LAYERS 3

// The rigid slab [y0, y1] across the whole periodic x and z (cells of one spacing).
static hsph_result add_slab(hsph_world *w, const hsph_world_def *def, int along, int across, double y0, double y1,
                            const char *name)
{
	hsph_box_mesh_params bp;
	memset(&bp, 0, sizeof bp);
	bp.max[0] = def->domain_max[0];
	bp.max[2] = def->domain_max[2];
	bp.min[1] = (float)y0;
	bp.max[1] = (float)y1;
	bp.cells[0] = (uint32_t)along;
	bp.cells[1] = SLAB_LAYERS;
	bp.cells[2] = (uint32_t)across;
	hsph_mesh_data md;
	memset(&md, 0, sizeof md);
	char error[256];
	hsph_result r = hsph_mesh_generate_box(&bp, &md, error, sizeof error);
	if (r != HSPH_OK)
		return r;
	hsph_mesh_def mdef = hsph_validation_mesh_def(&md, name);
	mdef.rigid = 1;
	r = hsph_world_add_mesh(w, &mdef, NULL);
	hsph_mesh_data_free(&md);
	return r;
}

// The channel between the box's mirror walls (slabs = 0) or two rigid tissue slabs (slabs = 1).
static void channel(const hsph_validation_options *opts, int slabs, hsph_validation_result *out)
{
	// Layers across the channel: quick 16, full 32 (docs/validation.md).
	const int layers = opts->quick ? 16 : 32, along = 8, across = 6;
	const double dx = CHANNEL_L / layers, t_visc = CHANNEL_L * CHANNEL_L / NU;
	const double floor_y = slabs ? SLAB_LAYERS * dx : 0.0;
	const char *prefix = slabs ? "slabs: " : "";
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = (float)dx;
	def.rest_density = (float)RHO0;
	def.viscosity = (float)(NU * RHO0);
	def.stiffness = (float)(SOUND * SOUND);
	def.surface_tension = 0.0f; // no free surface
	def.gravity[0] = (float)body_force();
	def.gravity[1] = def.gravity[2] = 0.0f;
	def.solver = opts->solver;
	def.num_threads = opts->num_threads;
	def.periodic_axes = HSPH_PERIODIC_X | HSPH_PERIODIC_Z;
	// The step: at most STEP_OF_VISCOUS of the library's viscous limit 0.125 h^2 / nu (world.c). At the
	// limit itself a lattice at rest with this viscosity and sound speed, walls or none, is unstable
	// (measured: v_max 0.06 m/s after 0.01 s from rest, at 0.77 of it too; stable at 0.51).
	def.max_dt = (float)(STEP_OF_VISCOUS * 0.125 * (2.0 * dx) * (2.0 * dx) / NU);
	def.domain_max[0] = (float)(along * dx);
	def.domain_max[1] = (float)(CHANNEL_L + 2.0 * floor_y);
	def.domain_max[2] = (float)(across * dx);
	hsph_world *w = NULL;
	char error[512];
	hsph_result r = hsph_world_create(&def, &w, error, sizeof error);
	if (r != HSPH_OK) {
		hsph_validation_fail(out, r == HSPH_ERROR_UNSUPPORTED ? HSPH_VALIDATION_UNSUPPORTED : HSPH_VALIDATION_FAILED,
		                     "%s", error);
		return;
	}
	if (slabs && (r = add_slab(w, &def, along, across, 0.0, floor_y, "floor")) == HSPH_OK)
		r = add_slab(w, &def, along, across, floor_y + CHANNEL_L, 2.0 * floor_y + CHANNEL_L, "ceiling");
	hsph_block_def block;
	hsph_block_def_init(&block, sizeof block);
	memcpy(block.max, def.domain_max, sizeof block.max);
	block.min[1] = (float)floor_y;
	block.max[1] = (float)(floor_y + CHANNEL_L);
	if (r == HSPH_OK)
		r = hsph_world_add_block(w, &block, NULL);
	double *u = calloc((size_t)layers * TIMES, sizeof *u), *y = calloc((size_t)layers * TIMES, sizeof *y);
	for (int k = 0; k < TIMES && r == HSPH_OK; ++k) {
		const double target = time_fractions[k] * t_visc;
		while (r == HSPH_OK && hsph_world_time(w) < target) {
			r = hsph_world_step_toward(w, target);
			out->steps++;
		}
		if (r == HSPH_OK)
			profile(w, layers, dx, floor_y, u + (size_t)k * layers, y + (size_t)k * layers);
		if (opts->log)
			fprintf(opts->log, "poiseuille: %st = %.3g s, %ld steps\n", prefix, hsph_world_time(w), out->steps);
	}
	if (r != HSPH_OK) {
		hsph_validation_fail(out, r == HSPH_ERROR_UNSUPPORTED ? HSPH_VALIDATION_UNSUPPORTED : HSPH_VALIDATION_FAILED,
		                     "%s", hsph_world_last_error(w));
		hsph_world_destroy(w);
		free(u);
		free(y);
		return;
	}
	hsph_world_destroy(w);

	int missed = 0;
	for (int k = 0; k < TIMES; ++k) {
		const double t = time_fractions[k] * t_visc;
		int worst = 0;
		double worst_error = -1.0;
		for (int b = 0; b < layers; ++b) {
			double e = fabs(u[k * layers + b] - analytic_u(y[k * layers + b], t));
			if (e > worst_error)
				worst_error = e, worst = b;
		}
		char what[96];
		snprintf(what, sizeof what, "%su(y) worst layer, t = %s L^2/nu", prefix,
		         k == TIMES - 1 ? "1.0 (steady)" : k == 0 ? "0.1" : k == 1 ? "0.2" : "0.4");
		hsph_validation_row *row = hsph_validation_add_percent(out, what, 1e3 * u[k * layers + worst],
		                                                       1e3 * analytic_u(y[k * layers + worst], t), "mm/s",
		                                                       1e3 * PEAK, GOAL_PERCENT);
		missed |= row && !row->pass;
		// Documented misses (docs/validation.md, 1): dfsph from the transient's second half on, where
		// its layers break up, and between the tissue slabs every row (the wall's friction is first
		// order in dx). (The steady profile between the mirror walls, 2.4-2.8 % fast with the lattice's
		// viscosity correction alone, meets the goal with each particle's own moment, sph_density.c.)
		if ((opts->solver == HSPH_SOLVER_DFSPH && k >= 2) || slabs)
			hsph_validation_known_miss(row);
	}
	// The steady centre-line speed of the parabola a y (L - y) fitted by least squares to the layers.
	const double *us = u + (size_t)(TIMES - 1) * layers, *ys = y + (size_t)(TIMES - 1) * layers;
	double num = 0.0, den = 0.0;
	for (int b = 0; b < layers; ++b) {
		const double shape = ys[b] * (CHANNEL_L - ys[b]);
		num += us[b] * shape;
		den += shape * shape;
	}
	const double centre = num / den * CHANNEL_L * CHANNEL_L / 4.0;
	const double centre_exact = analytic_u(CHANNEL_L / 2.0, t_visc);
	char what[96];
	snprintf(what, sizeof what, "%ssteady centre-line speed (parabola fit)", prefix);
	hsph_validation_row *row = hsph_validation_add_percent(out, what, 1e3 * centre,
	                                                       1e3 * centre_exact, "mm/s", 1e3 * centre_exact, GOAL_PERCENT);
	missed |= row && !row->pass;
	if (opts->solver == HSPH_SOLVER_DFSPH || slabs)
		hsph_validation_known_miss(row);
	const size_t used = strlen(out->limited_by);
	if (missed && !slabs)
		snprintf(out->limited_by, sizeof out->limited_by, "%s",
		         opts->solver == HSPH_SOLVER_DFSPH ? "dfsph: its layers break up in the transient (docs/validation.md)"
		                                           : "not known (docs/validation.md)");
	else if (missed)
		snprintf(out->limited_by + used, sizeof out->limited_by - used,
		         "%sslabs: the tissue wall's friction (first order in dx)",
		         used ? "; " : "");

	char name[64];
	snprintf(name, sizeof name, "poiseuille%s_profile.csv", slabs ? "_slabs" : "");
	FILE *csv = hsph_validation_open_output(opts, name);
	if (csv) {
		fprintf(csv, "y_m");
		for (int k = 0; k < TIMES; ++k)
			fprintf(csv, ",u_t%.1f_m_s,u_analytic_t%.1f_m_s", time_fractions[k], time_fractions[k]);
		fprintf(csv, "\n");
		for (int b = 0; b < layers; ++b) {
			fprintf(csv, "%.9g", ys[b]);
			for (int k = 0; k < TIMES; ++k)
				fprintf(csv, ",%.9g,%.9g", u[k * layers + b], analytic_u(y[k * layers + b], time_fractions[k] * t_visc));
			fprintf(csv, "\n");
		}
		fclose(csv);
	}
	if (opts->out_dir) {
		// One picture per time: the layers' mean speed (points) and eq. 22 (line), in mm/s over y in mm.
		double *xs = malloc((size_t)layers * sizeof *xs), *ym = malloc((size_t)layers * sizeof *ym),
		       *ya = malloc((size_t)layers * sizeof *ya);
		for (int k = 0; k < TIMES; ++k) {
			for (int b = 0; b < layers; ++b) {
				xs[b] = 1e3 * y[k * layers + b];
				ym[b] = 1e3 * u[k * layers + b];
				ya[b] = 1e3 * analytic_u(y[k * layers + b], time_fractions[k] * t_visc);
			}
			const double *series[2] = { ym, ya };
			snprintf(name, sizeof name, "poiseuille%s_t%.1f.png", slabs ? "_slabs" : "", time_fractions[k]);
			hsph_validation_plot(opts, name, xs, series, 2, layers);
		}
		free(xs);
		free(ym);
		free(ya);
	}
	free(u);
	free(y);
}

static void run(const hsph_validation_options *opts, hsph_validation_result *out)
{
	channel(opts, 0, out);
	if (out->status == HSPH_VALIDATION_MEASURED)
		channel(opts, 1, out);
}

const hsph_validation_case hsph_validation_case_poiseuille = { "poiseuille",
	                                                             "plane Poiseuille flow from rest (Morris et al. 1997, eq. 22)",
	                                                             run };
