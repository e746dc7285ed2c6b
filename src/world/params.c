// Defaults and accepted ranges of every tunable, in one place (Box2D keeps its defaults in types.c):
// every *_def_init of the library with a why-comment beside each default, and the one range table
// (hsph_param) that the validators, the scene parser (src/io/scene_keys.c) and the renderer read.
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hemosph/coupling.h"
#include "hemosph/host.h"
#include "hemosph/mesh.h"
#include "hemosph/sources.h"
#include "hemosph/surface.h"
#include "fluid/neighbours.h"
#include "world/params.h"
#include "base/hooks.h"
#include "world/world.h" // DEF_VALID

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
	d.viscosity_correction = 1;
	d.num_threads = 0;
	d.max_particles = 0;
	d.surface_tension = 0.055f; // blood-air, 0.052-0.058 N/m
	d.surface_tension_model = HSPH_TENSION_MORRIS;
	// |grad c| h on the initial lattice is 1.06-1.56 on the outer layer, 0.25-0.49 on the second and
	// 0 inside (PHYSICS.md): 0.3 takes in the surface and most of the layer below it.
	d.surface_threshold = 0.3f;
	// WCSPH stays the default until DFSPH passes all of issue 19's validation (meshes, tools, hosts).
	d.solver = HSPH_SOLVER_WCSPH;
	// 0.05 % average compression: SPlisHSPlasH's default (0.01-0.1 % is typical, PHYSICS.md); a
	// column of 2 cm then sags by ~10 um, far below what a trainer shows, in 2-4 iterations.
	d.density_tolerance = 5e-4f;
	// 0.1 % per step of |D rho / Dt| dt / rho0 (Bender & Koschier 2017 use 0.1 %): the divergence
	// solve only keeps the velocity field near divergence-free, the density solve does the rest.
	d.divergence_tolerance = 1e-3f;
	// Typical solves take 2-10 iterations; 100 is far beyond a healthy step and still bounded
	// (hitting it is reported in the step statistics and by the CLI).
	d.max_solver_iterations = 100;
	d.periodic_axes = 0; // a closed box: walls on every face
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

void hsph_mesh_def_init(hsph_mesh_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_mesh_def, name))
		return;
	hsph_mesh_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	// Soft tissue spans ~1 kPa (brain, fat) to ~1 MPa (tendon); vessel walls and liver in small strain
	// are 1e4-1e5 Pa. Nearly incompressible, like all water-rich tissue, but below 0.5 where linear
	// tetrahedra lock.
	d.young = 1e5f;
	d.poisson = 0.45f;
	d.density = 1060.0f; // soft tissue, about that of blood
	// alpha = 0.5 1/s damps the slow swinging of a whole organ within a few seconds; beta = 0.01 s
	// damps modes above ~100 Hz within a few steps (a mode of frequency w loses beta w^2 / 2 per
	// second), which a trainer's 10 ms step cannot resolve anyway.
	d.damping_mass = 0.5f;
	d.damping_stiffness = 0.01f;
	// Per element: conserves momentum exactly and its system matrix is the exact Jacobian; it costs
	// less than per vertex (docs/fem.md, "Element or vertex rotations", gives the measurements).
	d.rotation = HSPH_FEM_ROTATION_ELEMENT;
	// 1e-4 of the right-hand side: the velocity error is 1e-4 of what the forces do in a step, far
	// below what a trainer shows; the tests use tighter values.
	d.cg_tolerance = 1e-4f;
	d.cg_max_iterations = 200;
	d.plastic_yield = 0.0f;
	d.plastic_creep = 0.0f;
	d.plastic_max = 0.0f;
	d.step_interval = 0.0f;
	memcpy(def, &d, d.struct_size);
}

void hsph_emitter_def_init(hsph_emitter_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_emitter_def, center))
		return;
	hsph_emitter_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	d.direction[1] = 1.0f;
	d.waveform = HSPH_WAVEFORM_FIXED;
	d.heart_rate = 72.0f;        // a resting adult
	d.systolic_ratio = 3.0f;     // arterial flow: systolic peak a few times the diastolic flow
	d.systolic_fraction = 1.0f / 3.0f; // systole is about a third of a beat at rest
	d.stop_time = HSPH_NEVER;
	memcpy(def, &d, d.struct_size);
}

void hsph_outlet_def_init(hsph_outlet_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_outlet_def, shape))
		return;
	hsph_outlet_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	d.shape = HSPH_OUTLET_BOX;
	memcpy(def, &d, d.struct_size);
}

void hsph_suction_def_init(hsph_suction_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_suction_def, position))
		return;
	hsph_suction_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	d.max_rate = 5e-6f;          // 5 ml/s: a surgical suction tip in liquid
	d.draw_speed = 0.1f;         // liquid drawn into a tip at about 10 cm/s
	d.relaxation_time = 0.005f;  // a few steps of a trainer frame: drawing sets in without a jolt
	d.active = 1;
	memcpy(def, &d, d.struct_size);
}

void hsph_surface_def_init(hsph_surface_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_surface_def, cell_fraction))
		return;
	hsph_surface_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	// Cells of h / 2 (one lattice spacing at h = 2 dx): the mesh resolves what the particles
	// resolve, a resting ball is within a few per cent of its volume, and a 30k-particle frame
	// costs a few milliseconds (docs/surface.md); 0.25 is smoother, with 4 times the triangles at
	// ~3 times the cost.
	d.cell_fraction = 0.5f;
	// 0: calibrated from the kernel per world (calibrated_iso), not one number for all kernels.
	d.iso = 0.0f;
	memcpy(def, &d, d.struct_size);
}

void hsph_coupling_def_init(hsph_coupling_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_coupling_def, enabled))
		return;
	hsph_coupling_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	d.enabled = 1;
	// 0.7 fluid spacings: a fluid particle in the middle of four pseudo-particles on a flat wall is
	// 0.49 spacings from each, inside the repulsion range r0 = 0.5 spacings.
	d.pseudo_spacing = 0.7f;
	d.repulsion = 0.5f;
	d.adhesion = 0.05f;
	d.friction = 1.0f;
	d.wall_density = 1;
	memcpy(def, &d, d.struct_size);
}

void hsph_tool_def_init(hsph_tool_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_tool_def, shape))
		return;
	hsph_tool_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	d.shape = HSPH_TOOL_SPHERE;
	d.radius = 0.002f;
	d.half_length = 0.005f;
	d.half_extents[0] = d.half_extents[1] = d.half_extents[2] = 0.002f;
	d.orientation[3] = 1.0f;
	d.stiffness = 1.0f;
	// Free slip, as before the field existed: hosts and tests tuned on pressure-only tools keep their
	// feedback (at 1 the buoyancy test read -14.7 % instead of -9.7 %, docs/coupling.md).
	d.friction = 0.0f;
	memcpy(def, &d, d.struct_size);
}

// The range of each tunable. `note` is added to the API's message (the scene's names its own key and
// line instead).
typedef struct param_entry {
	hsph_param_info info;
	uint32_t flags;   // HSPH_PARAM_MIN_OPEN | HSPH_PARAM_MAX_OPEN
	const char *note; // NULL, or what a special value means
} param_entry;

#define CLOSED(name, unit, lo, hi) { { name, unit, lo, hi }, 0u, NULL }
#define OPEN_MIN(name, unit, lo, hi) { { name, unit, lo, hi }, HSPH_PARAM_MIN_OPEN, NULL }
#define OPEN_MAX(name, unit, lo, hi) { { name, unit, lo, hi }, HSPH_PARAM_MAX_OPEN, NULL }
#define OPEN(name, unit, lo, hi) { { name, unit, lo, hi }, HSPH_PARAM_MIN_OPEN | HSPH_PARAM_MAX_OPEN, NULL }

static const param_entry param_table[HSPH_PARAM_COUNT] = {
	[HSPH_PARAM_REST_DENSITY] = CLOSED("rest_density", "kg/m^3", 1.0, 1e5),
	[HSPH_PARAM_STIFFNESS] = CLOSED("stiffness", "m^2/s^2", 1e-3, 1e9),
	[HSPH_PARAM_VISCOSITY] = CLOSED("viscosity", "Pa s", 0.0, 1e4),
	[HSPH_PARAM_SPACING] = CLOSED("spacing", "m", 1e-6, 10.0),
	[HSPH_PARAM_SUPPORT_RATIO] = CLOSED("support / spacing", "1", 1.5, 4.0),
	[HSPH_PARAM_CFL] = CLOSED("cfl", "1", 0.01, 1.0),
	[HSPH_PARAM_MAX_DT] = CLOSED("max_dt", "s", 1e-9, 1.0),
	[HSPH_PARAM_GRAVITY] = CLOSED("gravity", "m/s^2", -1e4, 1e4),
	[HSPH_PARAM_DOMAIN] = CLOSED("domain", "m", -1e6, 1e6),
	[HSPH_PARAM_NUM_THREADS] = CLOSED("num_threads", "1", 0.0, 1024.0),
	[HSPH_PARAM_SURFACE_TENSION] = CLOSED("surface_tension", "N/m", 0.0, 10.0),
	[HSPH_PARAM_SURFACE_THRESHOLD] = CLOSED("surface_threshold", "1/h", 0.01, 10.0),
	[HSPH_PARAM_MESH_YOUNG] = CLOSED("young", "Pa", 1.0, 1e12),
	// Below 0.5, where linear tetrahedra lock.
	[HSPH_PARAM_MESH_POISSON] = CLOSED("poisson", "1", 0.0, 0.49),
	[HSPH_PARAM_MESH_DENSITY] = CLOSED("density", "kg/m^3", 1.0, 1e5),
	[HSPH_PARAM_MESH_DAMPING_MASS] = CLOSED("damping_mass", "1/s", 0.0, 1e3),
	[HSPH_PARAM_MESH_DAMPING_STIFFNESS] = CLOSED("damping_stiffness", "s", 0.0, 1.0),
	[HSPH_PARAM_MESH_CG_TOLERANCE] = CLOSED("cg_tolerance", "1", 1e-14, 0.1),
	[HSPH_PARAM_MESH_CG_MAX_ITERATIONS] = CLOSED("cg_max_iterations", "1", 1.0, 100000.0),
	[HSPH_PARAM_MESH_PLASTIC_YIELD] = CLOSED("plastic_yield", "1", 0.0, 10.0),
	[HSPH_PARAM_MESH_PLASTIC_CREEP] = CLOSED("plastic_creep", "1/s", 0.0, 1e3),
	[HSPH_PARAM_MESH_PLASTIC_MAX] = CLOSED("plastic_max", "1", 0.0, 10.0),
	[HSPH_PARAM_MESH_STEP_INTERVAL] = CLOSED("step_interval", "s", 0.0, 1.0),
	[HSPH_PARAM_COUPLING_PSEUDO_SPACING] = CLOSED("pseudo_spacing", "1", 0.1, 2.0),
	[HSPH_PARAM_COUPLING_REPULSION] = CLOSED("repulsion", "1", 0.0, 100.0),
	[HSPH_PARAM_COUPLING_ADHESION] = CLOSED("adhesion", "1", 0.0, 1.0),
	[HSPH_PARAM_COUPLING_FRICTION] = CLOSED("friction", "1", 0.0, 100.0),
	[HSPH_PARAM_EMITTER_RADIUS] = OPEN("radius", "m", 0.0, 1e6),
	[HSPH_PARAM_EMITTER_RATE] = CLOSED("rate", "m^3/s", 0.0, 1e6),
	[HSPH_PARAM_EMITTER_HEART_RATE] = OPEN_MIN("heart_rate", "beats/min", 0.0, 1000.0),
	[HSPH_PARAM_EMITTER_SYSTOLIC_RATIO] = CLOSED("systolic_ratio", "1", 1.0, 1000.0),
	[HSPH_PARAM_EMITTER_SYSTOLIC_FRACTION] = OPEN_MIN("systolic_fraction", "1", 0.0, 1.0),
	[HSPH_PARAM_EMITTER_SPEED] = { { "speed", "m/s", 0.0, 1e4 }, 0u, "0: from the rate" },
	[HSPH_PARAM_OUTLET_RADIUS] = OPEN("radius", "m", 0.0, 1e6),
	[HSPH_PARAM_SUCTION_RADIUS] = OPEN("radius", "m", 0.0, 1e6),
	[HSPH_PARAM_SUCTION_INFLUENCE_RADIUS] = { { "influence_radius", "m", 0.0, 1e6 }, HSPH_PARAM_MAX_OPEN,
	                                          "0: 2 x radius" },
	[HSPH_PARAM_SUCTION_MAX_RATE] = CLOSED("max_rate", "m^3/s", 0.0, 1e6),
	[HSPH_PARAM_SUCTION_DRAW_SPEED] = CLOSED("draw_speed", "m/s", 0.0, 1e4),
	[HSPH_PARAM_SUCTION_RELAXATION_TIME] = OPEN_MIN("relaxation_time", "s", 0.0, 1e6),
	[HSPH_PARAM_SUCTION_MOTION_FREQUENCY] = CLOSED("motion_frequency", "Hz", 0.0, 1e4),
	// At cell_fraction >= 0.1 a particle spans at most 4 bricks per axis (fluid/surface_bricks.c, MAX_PARTICLE_BRICKS).
	[HSPH_PARAM_SURFACE_CELL_FRACTION] = CLOSED("cell_fraction", "h", 0.1, 1.0),
	[HSPH_PARAM_SURFACE_ISO] = { { "iso", "1", 0.0, 1.0 }, HSPH_PARAM_MAX_OPEN,
	                             "0: calibrated; the colour field is at most about 1 inside the fluid" },
	// Any finite size (FLT_MAX: the largest float).
	[HSPH_PARAM_TOOL_RADIUS] = OPEN_MIN("radius", "m", 0.0, FLT_MAX),
	[HSPH_PARAM_TOOL_HALF_LENGTH] = CLOSED("half_length", "m", 0.0, FLT_MAX),
	[HSPH_PARAM_TOOL_HALF_EXTENTS] = OPEN_MIN("half_extents", "m", 0.0, FLT_MAX),
	[HSPH_PARAM_TOOL_STIFFNESS] = OPEN_MIN("stiffness", "1", 0.0, 1000.0),
	// The renderer's (src/render/render.c, its own library, reads them through hsph_param_get_info):
	// 8192 pixels a side is 256 MiB of RGBA for OSMesa, the most a software renderer should be asked for.
	[HSPH_PARAM_RENDER_WIDTH] = CLOSED("width", "pixels", 16.0, 8192.0),
	[HSPH_PARAM_RENDER_HEIGHT] = CLOSED("height", "pixels", 16.0, 8192.0),
	[HSPH_PARAM_RENDER_FOV] = OPEN("fov", "degrees", 1.0, 170.0),
	[HSPH_PARAM_RENDER_AMBIENT] = CLOSED("ambient", "1", 0.0, 1.0),
	[HSPH_PARAM_RENDER_MESH_OPACITY] = CLOSED("mesh_opacity", "1", 0.0, 1.0),
	[HSPH_PARAM_RENDER_SPEED_MAX] = CLOSED("speed_max", "m/s", 0.0, 1e6),
	[HSPH_PARAM_RENDER_PARTICLE_RADIUS] = CLOSED("particle_radius", "m", 0.0, 1e3),
	// Below 1e-6 a float density (24 bits) cannot resolve the error; above 10 % it is not incompressible.
	[HSPH_PARAM_DENSITY_TOLERANCE] = CLOSED("density_tolerance", "1", 1e-6, 0.1),
	[HSPH_PARAM_DIVERGENCE_TOLERANCE] = CLOSED("divergence_tolerance", "1", 1e-6, 0.1),
	// At least the 2 iterations always done.
	[HSPH_PARAM_MAX_SOLVER_ITERATIONS] = CLOSED("max_solver_iterations", "1", 2.0, 100000.0),
	// 0: none; up to a minute (a step that may take longer needs no budget).
	[HSPH_PARAM_STEP_BUDGET] = CLOSED("step_budget_ms", "ms", 0.0, 60000.0),
};

hsph_result hsph_param_get_info(hsph_param param, hsph_param_info *info)
{
	if (info == NULL || (int)param < 0 || param >= HSPH_PARAM_COUNT)
		return HSPH_ERROR_INVALID_ARGUMENT;
	*info = param_table[param].info;
	return HSPH_OK;
}

hsph_result hsph_param_get_flags(hsph_param param, uint32_t *out_flags)
{
	if (out_flags == NULL || (int)param < 0 || param >= HSPH_PARAM_COUNT)
		return HSPH_ERROR_INVALID_ARGUMENT;
	*out_flags = param_table[param].flags;
	return HSPH_OK;
}

int hsph__param_check(hsph_param param, double value, char *error, size_t size)
{
	const param_entry *pe = &param_table[param];
	const hsph_param_info *pi = &pe->info;
	// Values arrive as floats: a bound such as 1e-9 has no exact float, and 0.0015f / 0.001f is not
	// exactly 1.5, so allow a closed bound a relative float rounding of slack. An open bound is itself
	// refused, so it needs none.
	double slack = 4.0 * 1.1920929e-7;
	int above = pe->flags & HSPH_PARAM_MIN_OPEN ? value > pi->min : value >= pi->min - fabs(pi->min) * slack;
	int below = pe->flags & HSPH_PARAM_MAX_OPEN ? value < pi->max : value <= pi->max + fabs(pi->max) * slack;
	if (above && below) // false for NaN
		return 0;
	if (error && size) {
		int unit = strcmp(pi->unit, "1") != 0;
		snprintf(error, size, "%s = %g%s%s is outside the accepted range %c%g, %g%c%s%s%s", pi->name, value,
		         unit ? " " : "", unit ? pi->unit : "", pe->flags & HSPH_PARAM_MIN_OPEN ? '(' : '[', pi->min, pi->max,
		         pe->flags & HSPH_PARAM_MAX_OPEN ? ')' : ']', pe->note ? " (" : "", pe->note ? pe->note : "",
		         pe->note ? ")" : "");
	}
	return -1;
}

hsph_result hsph__param_check_world(hsph_world *w, const char *who, hsph_param param, double value)
{
	char msg[256];
	if (hsph__param_check(param, value, msg, sizeof msg) == 0)
		return HSPH_OK;
	if (who == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s", msg);
	return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: %s", who, msg);
}

hsph_result hsph__world_def_copy(const hsph_world_def *in, hsph_world_def *out, char *error, size_t size)
{
	if (!DEF_VALID(in, offsetof(hsph_world_def, gravity))) {
		hsph__misuse("hsph_world_create", "world definition is NULL or was not initialised with hsph_world_def_init()");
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

	int bad = hsph__param_check(HSPH_PARAM_REST_DENSITY, out->rest_density, error, size) ||
	          hsph__param_check(HSPH_PARAM_STIFFNESS, out->stiffness, error, size) ||
	          hsph__param_check(HSPH_PARAM_VISCOSITY, out->viscosity, error, size) ||
	          hsph__param_check(HSPH_PARAM_SPACING, out->spacing, error, size) ||
	          hsph__param_check(HSPH_PARAM_SUPPORT_RATIO, (double)out->support / out->spacing, error, size) ||
	          hsph__param_check(HSPH_PARAM_CFL, out->cfl, error, size) ||
	          hsph__param_check(HSPH_PARAM_MAX_DT, out->max_dt, error, size) ||
	          hsph__param_check(HSPH_PARAM_NUM_THREADS, out->num_threads, error, size) ||
	          hsph__param_check(HSPH_PARAM_SURFACE_TENSION, out->surface_tension, error, size) ||
	          hsph__param_check(HSPH_PARAM_SURFACE_THRESHOLD, out->surface_threshold, error, size) ||
	          hsph__param_check(HSPH_PARAM_DENSITY_TOLERANCE, out->density_tolerance, error, size) ||
	          hsph__param_check(HSPH_PARAM_DIVERGENCE_TOLERANCE, out->divergence_tolerance, error, size) ||
	          hsph__param_check(HSPH_PARAM_MAX_SOLVER_ITERATIONS, out->max_solver_iterations, error, size) ||
	          hsph__param_check(HSPH_PARAM_STEP_BUDGET, out->step_budget_ms, error, size);
	for (int a = 0; a < 3 && !bad; ++a)
		bad = hsph__param_check(HSPH_PARAM_GRAVITY, out->gravity[a], error, size) ||
		      hsph__param_check(HSPH_PARAM_DOMAIN, out->domain_min[a], error, size) ||
		      hsph__param_check(HSPH_PARAM_DOMAIN, out->domain_max[a], error, size);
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
	if (out->solver != HSPH_SOLVER_WCSPH && out->solver != HSPH_SOLVER_DFSPH) {
		if (error && size)
			snprintf(error, size, "solver = %d is not a hsph_solver (0 wcsph, 1 dfsph)", (int)out->solver);
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	if (out->periodic_axes & ~(HSPH_PERIODIC_X | HSPH_PERIODIC_Y | HSPH_PERIODIC_Z)) {
		if (error && size)
			snprintf(error, size,
			         "periodic_axes = 0x%x has bits other than HSPH_PERIODIC_X (1), HSPH_PERIODIC_Y (2) and "
			         "HSPH_PERIODIC_Z (4)",
			         (unsigned)out->periodic_axes);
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
