/// @file types.h
/// @brief Definition structs, read-only views and statistics of the hemosph C API.
///
/// ABI rules for every struct that carries a `struct_size` field: the host sets it (through the
/// matching `*_def_init(&def, sizeof def)` call, or by passing `sizeof view` to a getter), the library
/// reads or writes only that many bytes and fills newer fields with defaults. Fields are only ever
/// appended, so a host compiled against an older header keeps working with a newer library.
#ifndef HEMOSPH_TYPES_H
#define HEMOSPH_TYPES_H

#include "base.h"
#include "id.h"

HSPH_C_BEGIN

/// Opaque handle to a simulation world (particles, domain, parameters). Create with
/// hsph_world_create(), destroy with hsph_world_destroy().
typedef struct hsph_world hsph_world;

/// Kernel used for the density sum (eq. 2). The pressure gradient always uses the spiky gradient (eq. 14).
typedef enum hsph_density_kernel {
	/// Spiky (eq. 14) for density as well: the pressure force is then the gradient of the density
	/// estimate, which conserves energy. Default.
	HSPH_DENSITY_SPIKY = 0,
	/// Poly6 (eq. 13), the paper's choice. With the spiky pressure gradient this mix is not
	/// variationally consistent: a closed dam break gains tens of percent of its potential energy.
	HSPH_DENSITY_POLY6 = 1
} hsph_density_kernel;

/// Symmetrisation of the pressure force.
typedef enum hsph_pressure_form {
	/// f_i = -rho_i sum_j m_j (p_i / rho_i^2 + p_j / rho_j^2) grad W_ij: momentum-conserving and
	/// consistent. Default.
	HSPH_PRESSURE_SYMMETRIC = 0,
	/// Eq. 8 as printed, f_i = -sum_j m_j (p_i + p_j) / (2 rho_j) grad W_ij. Recovers only half of the
	/// pressure gradient on an even particle set, so a resting column carries twice the hydrostatic
	/// pressure.
	HSPH_PRESSURE_PAPER = 1
} hsph_pressure_form;

/// Curvature of the surface-tension force (paper section 3.4).
typedef enum hsph_surface_tension_model {
	/// kappa = -div(n / |n|) (Morris 2000), the divergence of the unit normal over neighbours with a
	/// reliable normal, normalised by their Shepard sum; the force is calibrated for the free
	/// surface and its net residual removed (docs/physics.md). Default: a relaxing drop settles.
	HSPH_TENSION_MORRIS = 0,
	/// Eq. 12 as printed: kappa = -lap(c) / |n| from the poly6 Laplacian of the colour field. At
	/// h = 2 dx the Laplacian on a flat face is many times the true curvature term and a relaxing drop
	/// keeps swinging.
	HSPH_TENSION_PAPER = 1
} hsph_surface_tension_model;

/// What a step does when it finds a particle or element that has blown up (docs/robustness.md).
typedef enum hsph_instability_policy {
	/// Return HSPH_ERROR_UNSTABLE with a message and hsph_world_get_failure() naming the particle or
	/// element and the quantity; the particles keep the state of the start of the step.
	HSPH_INSTABILITY_STOP = 0,
	/// Remove the offending particles (non-finite, or denser than 3 rho0), clamp the speed of the ones
	/// that only went too fast, keep an inverted or runaway mesh at its previous pose at rest, and go
	/// on; the step reports what it did (hsph_step_stats.recovered_*, a warning to the log sink).
	HSPH_INSTABILITY_RECOVER = 1
} hsph_instability_policy;

/// Pressure solver of the fluid (docs/physics.md).
typedef enum hsph_solver {
	/// Weakly compressible SPH: p = k (rho - rho0), explicit; the step follows the sound speed. Default.
	HSPH_SOLVER_WCSPH = 0,
	/// Divergence-free SPH (Bender & Koschier 2015/2017): implicit incompressibility, the step follows
	/// the flow speed. Box walls, tissue meshes and host surfaces take part in its pressure solves
	/// (Akinci boundary particles, docs/physics.md); rigid tools are refused in this version.
	HSPH_SOLVER_DFSPH = 1
} hsph_solver;

/// Parameters of a world. Initialise with hsph_world_def_init(&def, sizeof def), then change fields.
/// Every value is copied by hsph_world_create(); the struct may be discarded afterwards.
typedef struct hsph_world_def {
	uint32_t struct_size;     ///< sizeof(hsph_world_def) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_world_def_init(); catches a def that was never initialised

	float gravity[3];         ///< m/s^2; default (0, -9.81, 0)
	float domain_min[3];      ///< m; lower corner of the closed box the fluid lives in; default 0 0 0
	float domain_max[3];      ///< m; upper corner; default 0.1 0.1 0.1

	float rest_density;       ///< rho0, kg/m^3; default 1060 (blood)
	float stiffness;          ///< k in p = k (rho - rho0), m^2/s^2; sound speed c = sqrt(k); default 100 (c = 10 m/s)
	float viscosity;          ///< dynamic viscosity mu, Pa s; default 3.5e-3 (blood)
	float spacing;            ///< initial lattice spacing dx, m; sets the particle mass; default 0.001
	float support;            ///< kernel support radius h, m; 0 means 2 x spacing (default)

	float cfl;                ///< lambda of the adaptive step: wcsph dt <= lambda h / (c + v_max), dfsph dt <= lambda dx / v*_max; default 0.4
	float max_dt;             ///< s; upper bound on an adaptive step; default 1e-3

	int32_t clamp_negative_pressure; ///< nonzero: p = max(0, k (rho - rho0)), no tension at free surfaces; default 1
	int32_t density_kernel;   ///< hsph_density_kernel; default HSPH_DENSITY_SPIKY
	int32_t pressure_form;    ///< hsph_pressure_form; default HSPH_PRESSURE_SYMMETRIC
	int32_t gradient_correction; ///< nonzero: scale the pressure gradient by 3 / mean tr(A) of the particle set (default 1)

	int32_t num_threads;      ///< worker threads for the step; 0 = the default (OMP_NUM_THREADS or the cores)
	uint32_t max_particles;   ///< refuse to hold more particles than this; 0 = limited by memory only

	float surface_tension;    ///< sigma, N/m; 0 turns the pass off (no cost); default 0.055 (blood)
	int32_t surface_tension_model; ///< hsph_surface_tension_model; default HSPH_TENSION_MORRIS
	float surface_threshold;  ///< |grad c| above which a particle is at the surface, in units of 1/h; default 0.3

	int32_t on_instability;   ///< hsph_instability_policy: stop (default) or recover when a step blows up
	uint32_t max_memory_mib;  ///< refuse growth that would take the world's arrays (particles, neighbour lists, grid) above this many MiB: adding particles, or a step whose lists would not fit, fails with HSPH_ERROR_LIMIT; 0 = no limit
	int32_t solver;           ///< hsph_solver; default HSPH_SOLVER_WCSPH
	float density_tolerance;  ///< dfsph: average |rho - rho0| / rho0 the constant-density solve stops at; default 5e-4
	float divergence_tolerance; ///< dfsph: average |D rho / Dt| dt / rho0 the divergence-free solve stops at; default 1e-3
	uint32_t max_solver_iterations; ///< dfsph: iteration cap of each solve (at least 2 are always done); default 100
	float step_budget_ms;     ///< wall-clock ms a step may take before dfsph stops its solves early (after their 2 sweeps), flagged in hsph_step_stats.solver_capped; 0 (default) = none. With a budget the iteration counts depend on the machine's speed, so results are no longer reproducible run to run (docs/embedding.md)
	int32_t viscosity_correction; ///< nonzero (default): scale eq. 10's viscous sum so that it gives the Laplacian exactly on the lattice with the calibrated particle volumes (without it the fluid acts as 0.80 mu at h = 2 dx with the spiky density kernel; docs/physics.md); 0: eq. 10 as printed
	/// Periodic axes: a mask of HSPH_PERIODIC_X | _Y | _Z; default 0 (walls on every face). A periodic
	/// axis has no walls at domain_min / domain_max: the fluid leaving at one face comes back at the
	/// other, and particles see their neighbours across the seam (docs/physics.md, "Periodic axes").
	/// Positions are wrapped into [domain_min, domain_max) at each neighbour-list build, so between
	/// builds a particle may lie up to 0.1 support beyond a periodic face (the dumps wrap).
	/// @note The extent along a periodic axis should be a whole number of spacings, or the lattice has
	/// a gap or an overlap at the seam. Meshes and host surfaces are coupled across the seam; a tissue
	/// mesh reaching a periodic face is refused (HSPH_ERROR_UNSUPPORTED: the FEM does not join across
	/// it), a rigid one (hsph_mesh_def.rigid) may span it. Rigid tools do not see across the seam.
	uint32_t periodic_axes;
} hsph_world_def;

/// Bits of hsph_world_def.periodic_axes.
#define HSPH_PERIODIC_X 1u
#define HSPH_PERIODIC_Y 2u
#define HSPH_PERIODIC_Z 4u

/// A box of fluid filled on a cubic lattice with the world's spacing. Initialise with
/// hsph_block_def_init(&def, sizeof def).
typedef struct hsph_block_def {
	uint32_t struct_size;     ///< sizeof(hsph_block_def) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_block_def_init()
	float min[3];             ///< m; lower corner; particles sit at min + (n + 1/2) spacing
	float max[3];             ///< m; upper corner; whole lattice cells that fit are filled
	float velocity[3];        ///< m/s; initial velocity of every particle of the block
	uint32_t phase;           ///< liquid of the block: 0 = the world's fluid, else from hsph_world_add_phase()
} hsph_block_def;

/// Most liquids (phases) a world can hold, the world's own fluid (phase 0) included.
#define HSPH_MAX_PHASES 8

/// A second liquid in the same world, e.g. saline for irrigation. All phases share the world's
/// spacing, support and stiffness (one sound speed); each has its own rest density and viscosity.
/// Initialise with hsph_phase_def_init(&def, sizeof def).
typedef struct hsph_phase_def {
	uint32_t struct_size;     ///< sizeof(hsph_phase_def) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_phase_def_init()
	const char *name;         ///< for messages; not copied, may be NULL
	float rest_density;       ///< kg/m^3; default 1005 (saline)
	float viscosity;          ///< Pa s; default 1e-3 (saline)
} hsph_phase_def;

/// Read-only view of the particle arrays (struct of arrays, all of length `count`). The arrays are
/// re-sorted every step for memory locality: follow a particle by its `id`. Valid until the next call
/// that changes the world (step, add, remove, destroy).
/// @note density and pressure are those evaluated at the start of the last step (the state the
/// forces were computed from); positions and velocities are at the end of it.
typedef struct hsph_particle_view {
	size_t count;             ///< number of fluid particles
	const float *x, *y, *z;   ///< m
	const float *vx, *vy, *vz;///< m/s
	const float *density;     ///< kg/m^3
	const float *pressure;    ///< Pa
	const uint32_t *id;       ///< stable identity: assigned once when the particle is added, never reused
	const uint8_t *phase;     ///< liquid of each particle: 0 = the world's fluid, else hsph_world_add_phase()
} hsph_particle_view;

/// Which condition chose the last time step.
typedef enum hsph_dt_limit {
	HSPH_DT_LIMIT_FIXED = 0,   ///< the caller gave the step
	HSPH_DT_LIMIT_CFL = 1,     ///< lambda h / (c + v_max)
	HSPH_DT_LIMIT_FORCE = 2,   ///< 0.25 sqrt(h / a_max)
	HSPH_DT_LIMIT_VISCOUS = 3, ///< 0.125 h^2 rho0 / mu of the most viscous particle
	HSPH_DT_LIMIT_MAX = 4,     ///< the world's max_dt
	HSPH_DT_LIMIT_TARGET = 5,  ///< shortened so that hsph_world_advance() ends exactly on its target
	HSPH_DT_LIMIT_CAPILLARY = 6 ///< sqrt(rho0 h^3 / (2 pi sigma)): surface tension waves
} hsph_dt_limit;

/// Statistics of the last step. The state quantities describe the world at `time`, the start of the
/// step (the state its forces were computed from); `dt` is the step then taken.
typedef struct hsph_step_stats {
	uint64_t step;            ///< index of the step, 0 for the first
	double time;              ///< s; simulated time at the start of the step
	double dt;                ///< s; the step taken
	int32_t dt_limit;         ///< hsph_dt_limit that chose dt
	uint32_t particles;       ///< fluid particles
	float rho_mean;           ///< kg/m^3
	float rho_min;            ///< kg/m^3
	float rho_max;            ///< kg/m^3
	float v_max;              ///< m/s; largest particle speed
	float neighbours_mean;    ///< mean number of fluid neighbours within h (self excluded)
	uint32_t wall_clamps;     ///< particles that had to be pushed back inside the domain (should stay 0)
	double mass;              ///< kg; total fluid mass
	double e_kin;             ///< J; sum m v^2 / 2
	double e_pot;             ///< J; sum -m g . (x - domain_min)
	double e_int;             ///< J; internal energy of compression of the equation of state
	double wall_ms;           ///< ms of wall-clock time for the whole step
	double grid_ms;           ///< ms; cell sort and neighbour lists (when rebuilt), coupling pair search, tools' density share
	double density_ms;        ///< ms; density pass (density, pressure, gradient correction)
	double forces_ms;         ///< ms; pressure, viscosity, gravity, surface tension; coupling, host-field and tool forces
	double integrate_ms;      ///< ms; leap-frog and statistics
	float gradient_scale;     ///< alpha of the gradient correction this step (1 when off)
	double fem_ms;            ///< ms; all tissue meshes (mesh.h)
	double coupling_ms;       ///< ms; fluid-tissue coupling (pseudo-particles, pairs, forces on both sides); part of grid_ms and forces_ms
	double sources_ms;        ///< ms; emitters, outlets, wounds and suction tools (sources.h)
	uint32_t recovered_removed; ///< particles this step removed as blown up (HSPH_INSTABILITY_RECOVER)
	uint32_t recovered_clamped; ///< particles whose speed this step clamped (HSPH_INSTABILITY_RECOVER)
	uint32_t recovered_meshes;  ///< meshes this step kept at their previous pose (HSPH_INSTABILITY_RECOVER)
	uint32_t density_iterations;    ///< dfsph: iterations of the constant-density solve (0 with wcsph)
	float density_error_mean;       ///< dfsph: its final average |rho* - rho0| / rho0 (compression only)
	float density_error_max;        ///< dfsph: its final largest (rho* - rho0) / rho0
	uint32_t divergence_iterations; ///< dfsph: iterations of the divergence-free solve
	float divergence_error_mean;    ///< dfsph: its final average |D rho / Dt| dt / rho0
	float divergence_error_max;     ///< dfsph: its final largest |D rho / Dt| dt / rho0
	uint32_t solver_capped;         ///< dfsph: bit 0 the density solve, bit 1 the divergence solve stopped at max_solver_iterations; bits 2 and 3 the same solves stopped by step_budget_ms (their errors above are what was left)
	uint32_t surface_contacts;      ///< dfsph: fluid particles the contact constraint stopped at a tissue or host surface (docs/physics.md)
} hsph_step_stats;

/// Derived quantities of a world, for reports such as `hemosph info`.
typedef struct hsph_world_info {
	uint32_t particles;       ///< fluid particles now
	float particle_mass;      ///< kg; calibrated so a resting lattice has exactly rest_density
	float spacing;            ///< m
	float support;            ///< h, m
	float sound_speed;        ///< c = sqrt(k), m/s
	float expected_neighbours;///< lattice neighbours within h, self excluded (26 at h = 2 dx)
	double dt_cfl_at_rest;    ///< s; cfl h / c (wcsph; dfsph's CFL limit is cfl dx / v_max, none at rest)
	double dt_viscous;        ///< s; 0.125 h^2 rho0 / mu of the most viscous phase or particle
	double max_dt;            ///< s
	double time;              ///< s; simulated time
	uint64_t steps;           ///< steps taken
	float domain_min[3];      ///< m; the walls of the domain
	float domain_max[3];      ///< m
	uint64_t memory_bytes;    ///< bytes of what grows with the fluid: particle arrays, neighbour lists, grid, block sums (not meshes, coupling)
	uint64_t recovered_particles; ///< particles removed as blown up since the world was created
	int32_t solver;           ///< hsph_solver of the world
} hsph_world_info;

/// What blew up, for the last HSPH_ERROR_UNSTABLE (or a recovery) of a world: hsph_world_get_failure().
typedef enum hsph_failure_kind {
	HSPH_FAILURE_NONE = 0,
	HSPH_FAILURE_NONFINITE = 1,     ///< NaN or Inf in a particle's density, velocity or acceleration
	HSPH_FAILURE_DENSITY = 2,       ///< density above 3 rest densities (particles on top of each other)
	HSPH_FAILURE_SPEED = 3,         ///< speed above the sound speed (weakly compressible SPH has diverged)
	HSPH_FAILURE_INVERTED_ELEMENT = 4, ///< a tetrahedron of a mesh turned inside out during the step
	HSPH_FAILURE_MESH_NODE = 5,     ///< a mesh node got a non-finite or runaway position or velocity
	HSPH_FAILURE_COUPLING = 6       ///< a non-finite fluid-tissue or tool force
} hsph_failure_kind;

/// Where and what: `particle_id` for the particle kinds, `mesh_index`/`element`/`node` for the mesh kinds.
typedef struct hsph_failure_info {
	int32_t result;           ///< HSPH_OK when nothing has failed yet
	int32_t kind;             ///< hsph_failure_kind
	uint64_t step;            ///< step index
	double time;              ///< s; start of the step
	uint32_t particle_id;     ///< UINT32_MAX when no particle is involved
	int32_t mesh_index;       ///< -1 when no mesh is involved; else the index of hsph_world_mesh_at()
	uint32_t element;         ///< tetrahedron (HSPH_FAILURE_INVERTED_ELEMENT), else UINT32_MAX
	uint32_t node;            ///< node (HSPH_FAILURE_MESH_NODE), else UINT32_MAX
	float position[3];        ///< m; the particle's or node's position, or the element's centroid
	float value;              ///< the offending value in SI units: density, speed, signed volume (m^3)
	uint32_t count;           ///< how many particles or elements failed the same step
	int32_t recovered;        ///< nonzero: HSPH_INSTABILITY_RECOVER dealt with it and the step went on
} hsph_failure_info;

/// Tunables with documented ranges; hsph_param_get_info() gives the range the library enforces, and
/// hsph_param_get_flags() which of its bounds are open. The scene keys of docs/scene-format.md take
/// their ranges from here. Append-only: new tunables get the next values, HSPH_PARAM_COUNT grows.
typedef enum hsph_param {
	// hsph_world_def (hsph_world_create())
	HSPH_PARAM_REST_DENSITY = 0,
	HSPH_PARAM_STIFFNESS = 1,
	HSPH_PARAM_VISCOSITY = 2,
	HSPH_PARAM_SPACING = 3,
	HSPH_PARAM_SUPPORT_RATIO = 4, ///< h / spacing
	HSPH_PARAM_CFL = 5,
	HSPH_PARAM_MAX_DT = 6,
	HSPH_PARAM_GRAVITY = 7,       ///< each component
	HSPH_PARAM_DOMAIN = 8,        ///< each coordinate of domain_min / domain_max
	HSPH_PARAM_NUM_THREADS = 9,
	HSPH_PARAM_SURFACE_TENSION = 10,
	HSPH_PARAM_SURFACE_THRESHOLD = 11, ///< in units of 1/h
	// hsph_mesh_def (hsph_world_add_mesh(), hsph_mesh_set_parameters())
	HSPH_PARAM_MESH_YOUNG = 12,
	HSPH_PARAM_MESH_POISSON = 13,
	HSPH_PARAM_MESH_DENSITY = 14,
	HSPH_PARAM_MESH_DAMPING_MASS = 15,
	HSPH_PARAM_MESH_DAMPING_STIFFNESS = 16,
	HSPH_PARAM_MESH_CG_TOLERANCE = 17,
	HSPH_PARAM_MESH_CG_MAX_ITERATIONS = 18,
	HSPH_PARAM_MESH_PLASTIC_YIELD = 19,
	HSPH_PARAM_MESH_PLASTIC_CREEP = 20,
	HSPH_PARAM_MESH_PLASTIC_MAX = 21,
	HSPH_PARAM_MESH_STEP_INTERVAL = 22,
	// hsph_coupling_def (hsph_mesh_set_coupling())
	HSPH_PARAM_COUPLING_PSEUDO_SPACING = 23, ///< in fluid spacings
	HSPH_PARAM_COUPLING_REPULSION = 24,      ///< in units of the fluid's stiffness k
	HSPH_PARAM_COUPLING_ADHESION = 25,       ///< fraction of the repulsion
	HSPH_PARAM_COUPLING_FRICTION = 26,       ///< multiple of the fluid's viscosity
	// hsph_emitter_def (hsph_world_add_emitter(); the rate also hsph_emitter_set_rate())
	HSPH_PARAM_EMITTER_RADIUS = 27,
	HSPH_PARAM_EMITTER_RATE = 28,
	HSPH_PARAM_EMITTER_HEART_RATE = 29,
	HSPH_PARAM_EMITTER_SYSTOLIC_RATIO = 30,
	HSPH_PARAM_EMITTER_SYSTOLIC_FRACTION = 31,
	HSPH_PARAM_EMITTER_SPEED = 32,
	// hsph_outlet_def (hsph_world_add_outlet())
	HSPH_PARAM_OUTLET_RADIUS = 33,
	// hsph_suction_def (hsph_world_add_suction())
	HSPH_PARAM_SUCTION_RADIUS = 34,
	HSPH_PARAM_SUCTION_INFLUENCE_RADIUS = 35, ///< 0: 2 x radius; else also above radius
	HSPH_PARAM_SUCTION_MAX_RATE = 36,
	HSPH_PARAM_SUCTION_DRAW_SPEED = 37,
	HSPH_PARAM_SUCTION_RELAXATION_TIME = 38,
	HSPH_PARAM_SUCTION_MOTION_FREQUENCY = 39,
	// hsph_surface_def (hsph_world_extract_surface())
	HSPH_PARAM_SURFACE_CELL_FRACTION = 40,   ///< in units of h
	HSPH_PARAM_SURFACE_ISO = 41,             ///< 0: calibrated per world
	// hsph_tool_def (hsph_world_add_tool())
	HSPH_PARAM_TOOL_RADIUS = 42,
	HSPH_PARAM_TOOL_HALF_LENGTH = 43,
	HSPH_PARAM_TOOL_HALF_EXTENTS = 44,       ///< each component
	HSPH_PARAM_TOOL_STIFFNESS = 45,
	// hsph_render_settings (hsph_renderer_create(), libhemosph_render)
	HSPH_PARAM_RENDER_WIDTH = 46,            ///< pixels
	HSPH_PARAM_RENDER_HEIGHT = 47,           ///< pixels
	HSPH_PARAM_RENDER_FOV = 48,              ///< vertical field of view, degrees
	HSPH_PARAM_RENDER_AMBIENT = 49,
	HSPH_PARAM_RENDER_MESH_OPACITY = 50,
	HSPH_PARAM_RENDER_SPEED_MAX = 51,        ///< 0: from each frame
	HSPH_PARAM_RENDER_PARTICLE_RADIUS = 52,  ///< 0: from the spacing
	// hsph_world_def, dfsph (appended)
	HSPH_PARAM_DENSITY_TOLERANCE = 53,
	HSPH_PARAM_DIVERGENCE_TOLERANCE = 54,
	HSPH_PARAM_MAX_SOLVER_ITERATIONS = 55,
	HSPH_PARAM_STEP_BUDGET = 56,             ///< ms, 0: none
	HSPH_PARAM_COUNT = 57
} hsph_param;

/// Name, unit and accepted range of a tunable; the bounds are included unless hsph_param_get_flags()
/// says they are open.
typedef struct hsph_param_info {
	const char *name;         ///< field name in its definition struct, also its scene key (static string)
	const char *unit;         ///< SI unit, "1" for dimensionless (static string)
	double min;               ///< smallest accepted value (or, with HSPH_PARAM_MIN_OPEN, the bound above it)
	double max;               ///< largest accepted value (or, with HSPH_PARAM_MAX_OPEN, the bound below it)
} hsph_param_info;

/// Bits of hsph_param_get_flags(). hsph_param_info is a fixed struct (no struct_size), so what it
/// cannot hold comes through that function.
#define HSPH_PARAM_MIN_OPEN 1u ///< min itself is not accepted: the range is (min, ...
#define HSPH_PARAM_MAX_OPEN 2u ///< max itself is not accepted: the range is ..., max)

/// What particles are coloured by in a rendered frame.
typedef enum hsph_render_color {
	HSPH_RENDER_COLOR_SPEED = 0, ///< red (slow) to yellow (fast), as in the paper's fig. 1
	HSPH_RENDER_COLOR_PHASE = 1  ///< one colour per phase (blood red, saline blue)
} hsph_render_color;

/// Settings of the off-screen renderer (libhemosph_render, hemosph/render.h), also read from a scene's
/// `[render]` section (hsph_scene_get_render_settings()). Plain data: the core library parses and
/// stores it without depending on OpenGL. Initialise with hsph_render_settings_init(&s, sizeof s).
typedef struct hsph_render_settings {
	uint32_t struct_size;     ///< sizeof(hsph_render_settings) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_render_settings_init()
	int32_t width, height;    ///< pixels; default 640 x 480
	int32_t camera_auto;      ///< nonzero (default): eye and target frame the domain; 0: use eye, target
	float eye[3];             ///< m; camera position
	float target[3];          ///< m; point looked at
	float up[3];              ///< up direction; default +y
	float fov;                ///< degrees, vertical field of view; default 40
	float background[3];      ///< RGB in [0, 1]
	float light_direction[3]; ///< towards the light, in camera space (x right, y up, z towards the viewer)
	float ambient;            ///< ambient light in [0, 1]; default 0.3
	int32_t color_by;         ///< hsph_render_color; default speed
	float speed_max;          ///< m/s at the yellow end of the ramp; 0 (default) = the fastest particle
	float particle_radius;    ///< m; 0 (default) = half the particle spacing
	float mesh_opacity;       ///< tissue meshes, in [0, 1]; default 0.45 so the flow inside shows
	int32_t draw_particles;   ///< default 1
	int32_t draw_surface;     ///< default 1 (when a surface is given)
	int32_t draw_meshes;      ///< default 1
	int32_t draw_box;         ///< the domain outline; default 1
	int32_t draw_text;        ///< simulated time and colour bar; default 1
} hsph_render_settings;

/// A copy of the particles as a step left them, published by the world for other threads to read
/// while it steps (hsph_world_acquire_frame(): the rules are there). Pass sizeof(hsph_particle_frame)
/// as `frame_size`. The arrays are the library's, read-only, and stay as they are until the frame is
/// released with hsph_world_release_frame(); they are in the order of the particle view at that
/// state (not sorted by id).
typedef struct hsph_particle_frame {
	size_t count;             ///< fluid particles in the copy
	uint64_t step;            ///< the world's step count at that state (hsph_world_get_info().steps)
	double time;              ///< s; the simulated time at that state
	const float *x, *y, *z;   ///< m
	const float *vx, *vy, *vz;///< m/s
	const uint32_t *id;       ///< as in hsph_particle_view
	const uint8_t *phase;     ///< as in hsph_particle_view
	uint32_t internal_slot;   ///< the library's: which copy is held
	uint32_t internal_held;   ///< the library's: nonzero from acquire to release
} hsph_particle_frame;

HSPH_C_END

#endif
