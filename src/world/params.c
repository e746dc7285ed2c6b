// Defaults and accepted ranges of every tunable, in one place (Box2D keeps its defaults in types.c).
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fluid/neighbours.h"
#include "world/params.h"
#include "world/host.h"

void hsph_world_def_init(hsph_world_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_world_def, gravity))
		return;
	hsph_world_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	d.gravity[1] = -9.81f;
	// A 10 cm cube: the scale of a surgical field.
	for (int a = 0; a < 3; ++a)
		d.domain_max[a] = 0.1f;
	d.rest_density = 1060.0f; // whole blood
	// c = sqrt(k) = 10 m/s: ten times the speed of an arterial bleed (~1 m/s), which keeps density
	// errors near 1 % (PHYSICS.md: c ~ 10 v_max) without shrinking the step further.
	d.stiffness = 100.0f;
	d.viscosity = 3.5e-3f;    // blood, Newtonian above ~100 1/s
	d.spacing = 1e-3f;        // 1 mm: a few thousand particles fill a vessel segment of a few cm
	d.support = 0.0f;         // 2 x spacing: ~26 lattice neighbours
	d.cfl = 0.4f;
	d.max_dt = 1e-3f;
	d.clamp_negative_pressure = 1; // no tensile clumping at free surfaces
	d.density_kernel = HSPH_DENSITY_SPIKY;
	d.pressure_form = HSPH_PRESSURE_SYMMETRIC;
	d.gradient_correction = 1;
	d.num_threads = 0;
	d.max_particles = 0;
	d.surface_tension = 0.055f; // blood-air, 0.052-0.058 N/m
	d.surface_tension_model = HSPH_TENSION_MORRIS;
	// |grad c| h on the initial lattice is 1.06-1.56 on the outer layer, 0.25-0.49 on the second and
	// 0 inside (PHYSICS.md): 0.3 takes in the surface and most of the layer below it.
	d.surface_threshold = 0.3f;
	memcpy(def, &d, d.struct_size);
}

void hsph_block_def_init(hsph_block_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_block_def, min))
		return;
	hsph_block_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	memcpy(def, &d, d.struct_size);
}

void hsph_phase_def_init(hsph_phase_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_phase_def, name))
		return;
	hsph_phase_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	d.rest_density = 1005.0f; // physiological saline, 0.9 % NaCl
	d.viscosity = 1.0e-3f;
	memcpy(def, &d, d.struct_size);
}

void hsph_render_settings_init(hsph_render_settings *settings, size_t struct_size)
{
	if (settings == NULL || struct_size < offsetof(hsph_render_settings, eye))
		return;
	hsph_render_settings d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	d.width = 640;
	d.height = 480;
	d.camera_auto = 1;
	d.up[1] = 1.0f;
	d.fov = 40.0f;
	d.background[0] = 0.11f; // a dark blue-grey: blood red and tissue pink both stand out on it
	d.background[1] = 0.12f;
	d.background[2] = 0.15f;
	d.light_direction[0] = 0.35f; // from the upper left, in front: the usual studio key light
	d.light_direction[1] = 0.6f;
	d.light_direction[2] = 0.72f;
	d.ambient = 0.3f;
	d.color_by = HSPH_RENDER_COLOR_SPEED;
	d.mesh_opacity = 0.45f;
	d.draw_particles = d.draw_surface = d.draw_meshes = d.draw_box = d.draw_text = 1;
	memcpy(settings, &d, d.struct_size);
}

static const hsph_param_info param_table[HSPH_PARAM_COUNT] = {
	[HSPH_PARAM_REST_DENSITY] = { "rest_density", "kg/m^3", 1.0, 1e5 },
	[HSPH_PARAM_STIFFNESS] = { "stiffness", "m^2/s^2", 1e-3, 1e9 },
	[HSPH_PARAM_VISCOSITY] = { "viscosity", "Pa s", 0.0, 1e4 },
	[HSPH_PARAM_SPACING] = { "spacing", "m", 1e-6, 10.0 },
	[HSPH_PARAM_SUPPORT_RATIO] = { "support / spacing", "1", 1.5, 4.0 },
	[HSPH_PARAM_CFL] = { "cfl", "1", 0.01, 1.0 },
	[HSPH_PARAM_MAX_DT] = { "max_dt", "s", 1e-9, 1.0 },
	[HSPH_PARAM_GRAVITY] = { "gravity", "m/s^2", -1e4, 1e4 },
	[HSPH_PARAM_DOMAIN] = { "domain", "m", -1e6, 1e6 },
	[HSPH_PARAM_NUM_THREADS] = { "num_threads", "1", 0.0, 1024.0 },
	[HSPH_PARAM_SURFACE_TENSION] = { "surface_tension", "N/m", 0.0, 10.0 },
	[HSPH_PARAM_SURFACE_THRESHOLD] = { "surface_threshold", "1/h", 0.01, 10.0 },
};

hsph_result hsph_param_get_info(hsph_param param, hsph_param_info *info)
{
	if (info == NULL || (int)param < 0 || param >= HSPH_PARAM_COUNT)
		return HSPH_ERROR_INVALID_ARGUMENT;
	*info = param_table[param];
	return HSPH_OK;
}

static int check_range(hsph_param p, double value, char *error, size_t size)
{
	const hsph_param_info *pi = &param_table[p];
	// Values arrive as floats: a bound such as 1e-9 has no exact float, and 0.0015f / 0.001f is not
	// exactly 1.5, so allow the bounds a relative float rounding of slack.
	double slack = 4.0 * 1.1920929e-7;
	double lo = pi->min - fabs(pi->min) * slack, hi = pi->max + fabs(pi->max) * slack;
	if (value >= lo && value <= hi) // false for NaN
		return 0;
	if (error && size)
		snprintf(error, size, "%s = %g %s is outside the accepted range [%g, %g]", pi->name, value, pi->unit,
		         pi->min, pi->max);
	return -1;
}

hsph_result hsph__world_def_copy(const hsph_world_def *in, hsph_world_def *out, char *error, size_t size)
{
	if (in == NULL || in->internal_cookie != HSPH_DEF_COOKIE || in->struct_size < offsetof(hsph_world_def, gravity)) {
		hsph__host_misuse("hsph_world_create", "world definition is NULL or was not initialised with hsph_world_def_init()");
		if (error && size)
			snprintf(error, size, "world definition is NULL or was not initialised with hsph_world_def_init()");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	// Read only what the caller's (possibly older) struct holds; newer fields keep their defaults.
	hsph_world_def_init(out, sizeof *out);
	memcpy(out, in, in->struct_size < sizeof *out ? in->struct_size : sizeof *out);
	out->struct_size = sizeof *out;
	if (out->support == 0.0f)
		out->support = 2.0f * out->spacing;

	int bad = check_range(HSPH_PARAM_REST_DENSITY, out->rest_density, error, size) ||
	          check_range(HSPH_PARAM_STIFFNESS, out->stiffness, error, size) ||
	          check_range(HSPH_PARAM_VISCOSITY, out->viscosity, error, size) ||
	          check_range(HSPH_PARAM_SPACING, out->spacing, error, size) ||
	          check_range(HSPH_PARAM_SUPPORT_RATIO, (double)out->support / out->spacing, error, size) ||
	          check_range(HSPH_PARAM_CFL, out->cfl, error, size) ||
	          check_range(HSPH_PARAM_MAX_DT, out->max_dt, error, size) ||
	          check_range(HSPH_PARAM_NUM_THREADS, out->num_threads, error, size) ||
	          check_range(HSPH_PARAM_SURFACE_TENSION, out->surface_tension, error, size) ||
	          check_range(HSPH_PARAM_SURFACE_THRESHOLD, out->surface_threshold, error, size);
	for (int a = 0; a < 3 && !bad; ++a)
		bad = check_range(HSPH_PARAM_GRAVITY, out->gravity[a], error, size) ||
		      check_range(HSPH_PARAM_DOMAIN, out->domain_min[a], error, size) ||
		      check_range(HSPH_PARAM_DOMAIN, out->domain_max[a], error, size);
	if (bad)
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (hsph__check_domain(out->domain_min, out->domain_max, out->support * (1.0f + NEIGHBOUR_SKIN_MAX), error, size) != 0)
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (out->density_kernel != HSPH_DENSITY_SPIKY && out->density_kernel != HSPH_DENSITY_POLY6) {
		if (error && size)
			snprintf(error, size, "density_kernel = %d is not a hsph_density_kernel", (int)out->density_kernel);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	if (out->surface_tension_model != HSPH_TENSION_MORRIS && out->surface_tension_model != HSPH_TENSION_PAPER) {
		if (error && size)
			snprintf(error, size, "surface_tension_model = %d is not a hsph_surface_tension_model",
			         (int)out->surface_tension_model);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	if (out->on_instability != HSPH_INSTABILITY_STOP && out->on_instability != HSPH_INSTABILITY_RECOVER) {
		if (error && size)
			snprintf(error, size, "on_instability = %d is not a hsph_instability_policy (0 stop, 1 recover)",
			         (int)out->on_instability);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	if (out->pressure_form != HSPH_PRESSURE_SYMMETRIC && out->pressure_form != HSPH_PRESSURE_PAPER) {
		if (error && size)
			snprintf(error, size, "pressure_form = %d is not a hsph_pressure_form", (int)out->pressure_form);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	return HSPH_OK;
}

int hsph__check_domain(const float min[3], const float max[3], float reach, char *error, size_t size)
{
	static const char axis[3] = { 'x', 'y', 'z' };
	for (int a = 0; a < 3; ++a) {
		if (!(isfinite(min[a]) && isfinite(max[a]) && max[a] - min[a] >= 2.0f * reach)) {
			if (error && size)
				snprintf(error, size, "domain %c extent [%g, %g] m must be finite and at least 2.4 h = %g m wide",
				         axis[a], min[a], max[a], 2.0f * reach);
			return -1;
		}
	}
	return 0;
}
