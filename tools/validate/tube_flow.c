// The periodic rigid tube of cases 2 and 3 (tube_flow.h).
#define _XOPEN_SOURCE 700
#define _POSIX_C_SOURCE 200809L

#include "tube_flow.h"

#include "hemosph/host.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

// A blow-up of the flow (HSPH_ERROR_UNSTABLE) is a result, not a failure to run the case: the case
// reports it as a missed row (tube_flow_blew_up) with the library's message as what limits it.
static int fail_step(hsph_validation_result *out, hsph_result r, const char *what, const char *message)
{
	if (r != HSPH_ERROR_UNSTABLE) {
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "tube: %s: %s", what, message);
		return -1;
	}
	snprintf(out->limited_by, sizeof out->limited_by, "%s: %s", what, message);
	return 1;
}

void tube_flow_blew_up(hsph_validation_result *out, double reached, double planned)
{
	hsph_validation_row *row =
	    hsph_validation_add_percent(out, "flow time run before the blow-up", 1e3 * reached, 1e3 * planned, "ms", 1e3 * planned, 0.0);
	hsph_validation_known_miss(row);
}

static int fail_world(hsph_validation_result *out, hsph_result r, const char *what, const char *message)
{
	hsph_validation_fail(out, r == HSPH_ERROR_UNSUPPORTED ? HSPH_VALIDATION_UNSUPPORTED : HSPH_VALIDATION_FAILED,
	                     "tube: %s: %s", what, message);
	return -1;
}

// The lumen: rings of particles one spacing apart about the axis, the outermost dx/2 inside the
// no-slip radius, each with round(2 pi r / dx) particles, so that each stands for dx^2 of the
// cross-section and the first layer sits at the coupling's r0 from the wall (as case 6 fills its tube,
// case_moens_korteweg.c: a cubic lattice cut by the circle fills it unevenly). The innermost ring
// (radius below 1.5 dx) stands for the whole disc within dx/2 beyond it: round(pi (r + dx/2)^2 / dx^2)
// particles, one of them at the centre if that is all (a centre particle inside a ring of radius
// dx/2 stood 0.49 dx from its neighbours, and dfsph's first solve flung them apart faster than sound).
// Slices dx apart along the axis, successive slices and rings turned by half a place so that no two
// line up axially.
static long ring_count(double rr, double dx)
{
	const long n = rr < 1.5 * dx ? lround(M_PI * (rr + 0.5 * dx) * (rr + 0.5 * dx) / (dx * dx)) : lround(2.0 * M_PI * rr / dx);
	return n > 0 ? n : 1;
}

static int fill(tube_flow *tf)
{
	const double dx = tf->dx;
	size_t per_slice = 0;
	for (double rr = tf->radius - 0.5 * dx; rr > 0.25 * dx; rr -= dx)
		per_slice += (size_t)ring_count(rr, dx);
	const size_t n = per_slice * TUBE_SLICES;
	float *pos = malloc(3 * n * sizeof *pos);
	if (pos == NULL)
		return -1;
	size_t k = 0;
	for (int i = 0; i < TUBE_SLICES; ++i) {
		const double x = (i + 0.5) * dx;
		int ring = 0;
		for (double rr = tf->radius - 0.5 * dx; rr > 0.25 * dx; rr -= dx, ++ring) {
			const long m = ring_count(rr, dx);
			const double phase = 0.5 * ((i + ring) % 2), at = m > 1 ? rr : 0.0;
			for (long q = 0; q < m; ++q, ++k) {
				const double th = 2.0 * M_PI * (q + phase) / (double)m;
				pos[3 * k] = (float)x;
				pos[3 * k + 1] = (float)(tf->centre + at * cos(th));
				pos[3 * k + 2] = (float)(tf->centre + at * sin(th));
			}
		}
	}
	hsph_result r = hsph_world_add_particles(tf->w, k, pos, NULL, NULL);
	free(pos);
	tf->particles = k;
	return r == HSPH_OK ? 0 : -1;
}

double tube_flow_radius(void)
{
	return sqrt(0.5 * TUBE_AROUND * sin(2.0 * M_PI / TUBE_AROUND) / M_PI) * TUBE_R;
}

// The world's acceleration field: the case's drive, from the end of settling.
static void field(const hsph_field_batch *batch, void *user)
{
	const tube_flow *tf = user;
	if (batch->time < tf->start || tf->drive == NULL)
		return;
	const float a = (float)tf->drive(batch->time - tf->start, tf->drive_user);
	for (size_t i = 0; i < batch->count; ++i)
		batch->ax[i] += a;
}

static void set_viscosity(tube_flow *tf, double mu)
{
	float *values = NULL;
	size_t count = 0;
	if (hsph_world_viscosity_values(tf->w, &values, &count) == HSPH_OK)
		for (size_t i = 0; i < count; ++i)
			values[i] = (float)mu;
}

int tube_flow_create(const hsph_validation_options *opts, double dx, double (*drive)(double t, void *user),
                     void *drive_user, tube_flow *tf, hsph_validation_result *out)
{
	memset(tf, 0, sizeof *tf);
	tf->dx = dx;
	tf->drive = drive;
	tf->drive_user = drive_user;
	tf->start = TUBE_SETTLE;
	tf->radius = tube_flow_radius();
	tf->length = TUBE_SLICES * dx;
	const double outer = TUBE_R + TUBE_WALL;
	tf->centre = outer + 2.0 * dx; // room for the outer surface's pseudo-particles inside the box walls
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = (float)dx;
	def.rest_density = (float)TUBE_RHO;
	def.viscosity = (float)(TUBE_NU * TUBE_RHO);
	def.stiffness = (float)(TUBE_SOUND * TUBE_SOUND);
	def.surface_tension = 0.0f; // no free surface
	def.gravity[0] = def.gravity[1] = def.gravity[2] = 0.0f;
	def.solver = opts->solver;
	def.num_threads = opts->num_threads;
	def.periodic_axes = HSPH_PERIODIC_X;
	// 0.4 of the viscous limit 0.125 h^2 / nu, as case 1 (case_poiseuille.c), and at most 50 us: a
	// Womersley period is 35 ms, and the velocity the view gives is half a step from the step's end
	// (leap-frog), a phase of omega dt / 2 = 0.25 deg at 50 us.
	const double viscous = 0.4 * 0.125 * (2.0 * dx) * (2.0 * dx) / TUBE_NU;
	const double max_dt = viscous < 5e-5 ? viscous : 5e-5;
	def.max_dt = (float)max_dt;
	def.domain_max[0] = (float)tf->length;
	def.domain_max[1] = def.domain_max[2] = (float)(2.0 * tf->centre);
	char error[512];
	hsph_result r = hsph_world_create(&def, &tf->w, error, sizeof error);
	if (r != HSPH_OK)
		return fail_world(out, r, "world", error);

	hsph_tube_mesh_params tp;
	memset(&tp, 0, sizeof tp);
	tp.origin[1] = tp.origin[2] = (float)tf->centre;
	tp.inner_radius = (float)TUBE_R;
	tp.wall_thickness = (float)TUBE_WALL;
	tp.length = (float)tf->length;
	tp.segments_around = TUBE_AROUND;
	tp.segments_along = TUBE_SLICES;
	tp.layers = 1;
	hsph_mesh_data md;
	memset(&md, 0, sizeof md);
	if ((r = hsph_mesh_generate_tube(&tp, &md, error, sizeof error)) != HSPH_OK) {
		tube_flow_destroy(tf);
		return fail_world(out, r, "mesh", error);
	}
	hsph_mesh_def mdef = hsph_validation_mesh_def(&md, "vessel");
	mdef.rigid = 1;
	r = hsph_world_add_mesh(tf->w, &mdef, &tf->mesh);
	hsph_mesh_data_free(&md);
	if (r != HSPH_OK) {
		fail_world(out, r, "mesh", hsph_world_last_error(tf->w));
		tube_flow_destroy(tf);
		return -1;
	}
	if (fill(tf) != 0) {
		fail_world(out, HSPH_ERROR_OUT_OF_MEMORY, "particles", hsph_world_last_error(tf->w));
		tube_flow_destroy(tf);
		return -1;
	}
	if ((r = hsph_world_set_acceleration_field(tf->w, field, tf)) != HSPH_OK) {
		fail_world(out, r, "field", hsph_world_last_error(tf->w));
		tube_flow_destroy(tf);
		return -1;
	}
	// Settling (tube_flow.h): the viscosity values are the particles' own until the next step.
	// At a fixed step of 0.4 of its viscous limit (case_poiseuille.c: the limit itself is unstable).
	const double settle_dt = fmin(0.4 * 0.125 * (2.0 * dx) * (2.0 * dx) * TUBE_RHO / TUBE_MU_SETTLE, max_dt);
	while (r == HSPH_OK && hsph_world_time(tf->w) < tf->start) {
		set_viscosity(tf, TUBE_MU_SETTLE);
		r = hsph_world_step(tf->w, fmin(settle_dt, tf->start - hsph_world_time(tf->w)));
		out->steps++;
	}
	set_viscosity(tf, TUBE_NU * TUBE_RHO);
	if (r != HSPH_OK) {
		const int blew_up = fail_step(out, r, "settling", hsph_world_last_error(tf->w));
		tube_flow_destroy(tf);
		return blew_up;
	}
	if (opts->log) {
		hsph_particle_view v;
		hsph_world_get_particles(tf->w, &v, sizeof v);
		double speed = 0.0;
		for (size_t i = 0; i < v.count; ++i)
			speed = fmax(speed, sqrt((double)v.vx[i] * v.vx[i] + (double)v.vy[i] * v.vy[i] + (double)v.vz[i] * v.vz[i]));
		fprintf(opts->log,
		        "tube: R = %.2f mm (48-gon of %.1f mm), L = %.1f mm periodic, dx = %.2f mm, %zu particles; settled "
		        "%.0f ms, fastest particle then %.3g mm/s\n",
		        1e3 * tf->radius, 1e3 * TUBE_R, 1e3 * tf->length, 1e3 * dx, tf->particles, 1e3 * tf->start, 1e3 * speed);
	}
	return 0;
}

double tube_flow_time(const tube_flow *tf)
{
	return hsph_world_time(tf->w) - tf->start;
}

void tube_flow_destroy(tube_flow *tf)
{
	hsph_world_destroy(tf->w);
	tf->w = NULL;
}

int tube_flow_advance(tube_flow *tf, double t, hsph_validation_result *out)
{
	hsph_result r = HSPH_OK;
	while (r == HSPH_OK && hsph_world_time(tf->w) < tf->start + t) {
		r = hsph_world_step_toward(tf->w, tf->start + t);
		out->steps++;
	}
	if (r != HSPH_OK)
		return fail_step(out, r, "flow", hsph_world_last_error(tf->w));
	return 0;
}

int tube_flow_rings(const tube_flow *tf)
{
	return (int)ceil(tf->radius / tf->dx) + 1;
}

void tube_flow_profile(const tube_flow *tf, tube_flow_analytic_fn *analytic, void *user, double *u, double *ua,
                       double *r, double whole[2])
{
	const int rings = tube_flow_rings(tf);
	hsph_particle_view v;
	hsph_world_get_particles(tf->w, &v, sizeof v);
	for (int b = 0; b < rings; ++b)
		u[b] = ua[b] = r[b] = 0.0;
	double *count = calloc((size_t)rings, sizeof *count);
	whole[0] = whole[1] = 0.0;
	for (size_t i = 0; i < v.count && count; ++i) {
		const double dy = v.y[i] - tf->centre, dz = v.z[i] - tf->centre, rr = sqrt(dy * dy + dz * dz);
		int b = (int)floor(rr / tf->dx);
		b = b >= rings ? rings - 1 : b;
		const double a = analytic ? analytic(rr, user) : 0.0;
		u[b] += v.vx[i];
		ua[b] += a;
		r[b] += rr;
		count[b] += 1.0;
		whole[0] += v.vx[i];
		whole[1] += a;
	}
	for (int b = 0; b < rings && count; ++b)
		if (count[b] > 0.0)
			u[b] /= count[b], ua[b] /= count[b], r[b] /= count[b];
	free(count);
	if (v.count)
		whole[0] /= (double)v.count, whole[1] /= (double)v.count;
}
