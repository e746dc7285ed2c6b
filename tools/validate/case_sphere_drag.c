// Case 7 of issue 22 (docs/validation.md, section 7): a sphere tool dragged slowly through a viscous
// pool. The host moves a rigid sphere tool (include/hemosph/host.h) at a constant speed U along the
// axis of a long closed square duct filled with a very viscous liquid (Re = U R / nu = 0.05), and
// reads the force on the tool's haptic feedback. Stokes (1851): F = 6 pi mu R U in an unbounded
// fluid; the duct's walls raise it by the method-of-reflections factor of Faxen, as tabulated by
// Happel & Brenner (1965, ch. 7, wall effects): for a sphere on the axis of a square duct of half-width l, K = 1 / (1 - 1.903 R/l), the O((R/l)^3) term left out (for the
// circular tube it is +2.09 (R/l)^3, Haberman & Sayre 1958: 1.3 % of K at R/l = 1/6).
//
// No gravity: the drag is then the whole force, with no buoyancy to subtract and no hydrostatic
// column (which would need c >= 10 sqrt(g H) and four times as many steps). The tool's wall pushes
// with the mirrored pressure only where that pressure is positive (boundary/tools.c), and the
// Stokes pressure 3/2 mu U R cos(theta) / r^2 is negative behind the sphere: the pool is therefore
// filled at 2 % above its rest density along the duct, a uniform background pressure of about
// k 0.02 rho0 = 20 Pa, three times the Stokes pressure at the sphere's surface, as Morris, Fox and
// Zhu (1997) do for their low-Reynolds flows. A uniform pressure exerts no net force on a closed
// body.
//
// The tool's surface is the sphere of radius R: it fills in the density as the fluid it displaces
// (a volume integral over the sphere, not boundary particles), calibrated so that the first fluid
// layer sits dx/2 from the surface as at a box face, whose wall is that face. So the radius the
// fluid sees is R, and the analytic drag takes R, not R + dx/2 (which would be 17-25 % larger).
// The tool is no-slip (friction = 1, host.h): free-slip, it felt 0.30 of the analytic drag.
//
// Settling: the drag rises to its plateau over about 2.5 l^2/nu (measured at R = 2 dx, every
// 0.45 l^2/nu from 0.45 to 4.05: 0.87, 0.92, 0.94, 0.95, 1.01, 1.03, 1.05, 1.06, 1.03 x 6 pi mu R U),
// slower than the duct's slowest viscous mode (0.2 l^2/nu) predicts; the mean is taken over
// [3, 3.5] l^2/nu.
#define _POSIX_C_SOURCE 200809L

#include "cases.h"

#include "hemosph/host.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

// Faxen's first-order coefficient for a sphere on the axis of a square duct (Happel & Brenner).
#define SQUARE_DUCT_K1 1.903

typedef struct drag_setup {
	float dx;                  // m
	int radius_cells;          // R / dx
	int half_width_cells;      // l / dx (the duct's half-width)
	double settle_visc;        // settling time in units of l^2 / nu
	double average_visc;       // averaging window in units of l^2 / nu
} drag_setup;

enum { SERIES_MAX = 4096 };

static void sphere_drag_run(const hsph_validation_options *opts, hsph_validation_result *out)
{
	// Quick: R = 2 dx in a duct 24 dx wide (R/l = 1/6); full: R = 3 dx, 36 dx wide (same R/l).
	const drag_setup s = opts->quick ? (drag_setup){ 0.001f, 2, 12, 3.0, 0.5 }
	                                 : (drag_setup){ 0.001f, 3, 18, 3.0, 0.5 };
	const double rho0 = 1000.0, mu = 1.0, nu = mu / rho0; // 1000 x water's viscosity: Re < 0.1 at 1 cm/s
	const double U = 0.01;                                // m/s
	const double c = 1.0;                                 // sound speed, m/s: Mach 0.01
	const double R = s.radius_cells * (double)s.dx, l = s.half_width_cells * (double)s.dx;
	const double t_visc = l * l / nu;
	const double settle = s.settle_visc * t_visc, t_end = settle + s.average_visc * t_visc;
	const double travel = U * t_end;
	// The sphere's centre stays at least 1.5 l from the end walls: a disturbance in a duct decays
	// exponentially along it over about l.
	const int nx = (int)ceil((3.0 * l + travel) / s.dx);
	const int ny = 2 * s.half_width_cells;
	const double Lx = nx * (double)s.dx, Ly = ny * (double)s.dx;

	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.gravity[0] = def.gravity[1] = def.gravity[2] = 0.0f;
	def.domain_min[0] = def.domain_min[1] = def.domain_min[2] = 0.0f;
	def.domain_max[0] = (float)Lx;
	def.domain_max[1] = def.domain_max[2] = (float)Ly;
	def.rest_density = (float)rho0;
	def.viscosity = (float)mu;
	def.stiffness = (float)(c * c);
	def.spacing = s.dx;
	def.surface_tension = 0.0f;
	def.solver = opts->solver;
	def.num_threads = opts->num_threads;
	hsph_world *w = NULL;
	char error[256];
	if (hsph_world_create(&def, &w, error, sizeof error) != HSPH_OK) {
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "sphere_drag: world: %s", error);
		return;
	}

	const float start[3] = { (float)(1.5 * l), (float)l, (float)l };
	hsph_tool_def tool_def;
	hsph_tool_def_init(&tool_def, sizeof tool_def);
	tool_def.shape = HSPH_TOOL_SPHERE;
	tool_def.radius = (float)R;
	tool_def.friction = 1.0f; // no slip: the viscous drag (host.h)
	memcpy(tool_def.position, start, sizeof start);
	hsph_tool_id tool;
	hsph_result r = hsph_world_add_tool(w, &tool_def, &tool);
	if (r != HSPH_OK) {
		hsph_validation_fail(out, r == HSPH_ERROR_UNSUPPORTED ? HSPH_VALIDATION_UNSUPPORTED : HSPH_VALIDATION_FAILED,
		                     "%s", hsph_world_last_error(w));
		hsph_world_destroy(w);
		return;
	}

	// The pool: a lattice of the world's spacing across the duct and 2 % more sites along it (the
	// background pressure, above), without the sites within R + dx/2 of the sphere's centre.
	const int px = (int)ceil(1.02 * nx);
	const double sx = Lx / px;
	float *pos = malloc(3 * sizeof *pos * (size_t)px * (size_t)ny * (size_t)ny);
	if (pos == NULL) {
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "sphere_drag: out of memory");
		hsph_world_destroy(w);
		return;
	}
	size_t n = 0;
	const double hole = R + 0.5 * s.dx;
	for (int i = 0; i < px; ++i)
		for (int j = 0; j < ny; ++j)
			for (int k = 0; k < ny; ++k) {
				double p[3] = { (i + 0.5) * sx, (j + 0.5) * s.dx, (k + 0.5) * s.dx };
				double d2 = 0.0;
				for (int a = 0; a < 3; ++a)
					d2 += (p[a] - start[a]) * (p[a] - start[a]);
				if (d2 < hole * hole)
					continue;
				for (int a = 0; a < 3; ++a)
					pos[3 * n + a] = (float)p[a];
				++n;
			}
	r = hsph_world_add_particles(w, n, pos, NULL, NULL);
	free(pos);
	if (r != HSPH_OK) {
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "sphere_drag: particles: %s", hsph_world_last_error(w));
		hsph_world_destroy(w);
		return;
	}

	const double lambda = R / l;
	const double stokes = 6.0 * M_PI * mu * R * U;
	const double wall = 1.0 / (1.0 - SQUARE_DUCT_K1 * lambda);
	const double analytic = stokes * wall;
	if (opts->log)
		fprintf(opts->log,
		        "sphere_drag: %zu particles, R = %.0f mm = %d dx, duct %.0f x %.0f x %.0f mm, R/l = %.3f, "
		        "Re = %.3f, 6 pi mu R U = %.4e N, wall factor %.3f, t_visc = l^2/nu = %.3f s, %.3f s in all\n",
		        n, R * 1e3, s.radius_cells, Lx * 1e3, Ly * 1e3, Ly * 1e3, lambda, U * R / nu, stokes, wall,
		        t_visc, t_end);

	FILE *csv = hsph_validation_open_output(opts, "sphere_drag_force.csv");
	if (csv)
		fprintf(csv, "time_s,x_m,drag_N,lateral_N,analytic_N\n");
	// The plot's series: the drag averaged over windows of 0.02 t_visc.
	static double ts[SERIES_MAX], drags[SERIES_MAX], lines[SERIES_MAX];
	int bins = 0;
	double bin_sum = 0.0, bin_time = 0.0, bin_start = 0.0;
	const double bin_width = 0.02 * t_visc;

	double sum = 0.0, sum_first = 0.0, time = 0.0, time_first = 0.0, lateral_sum = 0.0;
	const float velocity[3] = { (float)U, 0.0f, 0.0f };
	double next_log = 0.1 * t_end;
	while (hsph_world_time(w) < t_end) {
		// Kinematic: the pose at the start of the step, which the step's forces see.
		double t = hsph_world_time(w);
		float position[3] = { (float)(start[0] + U * t), start[1], start[2] };
		hsph_tool_set_pose(w, tool, position, NULL, velocity, NULL);
		r = hsph_world_step(w, HSPH_DT_AUTO);
		if (r != HSPH_OK) {
			hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "sphere_drag: step at t = %.4f s: %s", t,
			                     hsph_world_last_error(w));
			if (csv)
				fclose(csv);
			hsph_world_destroy(w);
			return;
		}
		out->steps++;
		hsph_tool_feedback f;
		hsph_step_stats st;
		hsph_tool_get_feedback(w, tool, &f, sizeof f);
		hsph_world_get_step_stats(w, &st, sizeof st);
		double drag = -f.force[0], lateral = hypot(f.force[1], f.force[2]);
		if (csv)
			fprintf(csv, "%.6f,%.6f,%.6e,%.6e,%.6e\n", st.time, position[0], drag, lateral, analytic);
		bin_sum += drag * st.dt;
		bin_time += st.dt;
		if (st.time + st.dt - bin_start >= bin_width && bins < SERIES_MAX) {
			ts[bins] = (bin_start + 0.5 * bin_time) / t_visc;
			drags[bins] = bin_sum / bin_time / stokes;
			lines[bins] = wall;
			++bins;
			bin_start = st.time + st.dt;
			bin_sum = bin_time = 0.0;
		}
		if (st.time >= settle) {
			sum += drag * st.dt;
			lateral_sum += lateral * st.dt;
			time += st.dt;
			if (st.time < settle + 0.5 * s.average_visc * t_visc) {
				sum_first += drag * st.dt;
				time_first += st.dt;
			}
		}
		if (opts->log && st.time >= next_log) {
			fprintf(opts->log, "sphere_drag: t = %.3f s (%ld steps, dt %.2e s, limit %d), drag %.4e N = %.3f x 6 pi mu R U\n",
			        st.time, out->steps, st.dt, (int)st.dt_limit, drag, drag / stokes);
			next_log += 0.1 * t_end;
		}
	}
	if (csv)
		fclose(csv);
	hsph_world_destroy(w);

	double mean = time > 0.0 ? sum / time : NAN;
	double first = time_first > 0.0 ? sum_first / time_first : NAN;
	double second = time - time_first > 0.0 ? (sum - sum_first) / (time - time_first) : NAN;
	if (opts->log)
		fprintf(opts->log,
		        "sphere_drag: mean drag over %.3f s %.4e N (first half %.4e, second %.4e), lateral %.2e N; "
		        "%.3f x 6 pi mu R U, analytic %.3f\n",
		        time, mean, first, second, lateral_sum / time, mean / stokes, wall);
	const double *series[2] = { drags, lines };
	hsph_validation_plot(opts, "sphere_drag_force.png", ts, series, 2, bins);

	char quantity[96];
	snprintf(quantity, sizeof quantity, "mean drag, R = %d dx, R/l = %.3f", s.radius_cells, lambda);
	hsph_validation_row *row = hsph_validation_add_percent(out, quantity, mean * 1e3, analytic * 1e3, "mN",
	                                                       analytic * 1e3, 10.0);
	if (row && !row->pass)
		snprintf(out->limited_by, sizeof out->limited_by,
		         "resolution, R/dx = %d: with the viscosity correction -19.2 %% at 2 dx (quick), -2.8 %% at 3 dx "
		         "(full); docs/validation.md, section 7", s.radius_cells);
	// The quick variant's sphere of 2 spacings is a documented miss (resolution); the full one's of 3
	// meets the goal.
	if (s.radius_cells < 3)
		hsph_validation_known_miss(row);
}

const hsph_validation_case hsph_validation_case_sphere_drag = {
	"sphere_drag", "7. A moving instrument: Stokes drag on a sphere tool", sphere_drag_run
};
