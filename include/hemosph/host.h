/// @file host.h
/// @brief Hooks for host simulators: step callbacks, an external acceleration field, per-particle
/// attributes and viscosities, host-owned tissue surfaces, rigid tools with force feedback, queries,
/// and process-wide allocator/log/misuse hooks. docs/embedding.md describes the threading rules.
///
/// Callbacks run on the thread that called hsph_world_step() (or advance/step_toward), never on a
/// worker thread; during an asynchronous step (hsph_world_step_begin()) on the world's driver thread. Inside a callback the world may be read and the calls marked "callback-safe" may be
/// made; stepping, destroying the world or adding/removing particles from a callback is refused with
/// HSPH_ERROR_STATE and reported to the misuse handler.
#ifndef HEMOSPH_HOST_H
#define HEMOSPH_HOST_H

#include "base.h"
#include "mesh.h"
#include "types.h"

HSPH_C_BEGIN

// ---------------------------------------------------------------------------------------------------
/// @defgroup hooks Process-wide hooks
/// Set them before the first world is created (they are not synchronised with running worlds).
/// @{

/// Allocation hooks: all three or none (NULL restores malloc/realloc/free). `user` is passed back.
typedef struct hsph_allocator {
	void *(*alloc)(size_t size, void *user);
	void *(*realloc)(void *ptr, size_t size, void *user);
	void (*free)(void *ptr, void *user);
	void *user;
} hsph_allocator;
HSPH_API hsph_result hsph_set_allocator(const hsph_allocator *allocator);

typedef enum hsph_log_level {
	HSPH_LOG_DEBUG = 0,
	HSPH_LOG_INFO = 1,
	HSPH_LOG_WARNING = 2,
	HSPH_LOG_ERROR = 3
} hsph_log_level;
/// Log sink: every error a world records (hsph_world_last_error) is also logged at HSPH_LOG_ERROR.
/// NULL (default) logs nothing. May be called from the thread of any API call.
typedef void hsph_log_fn(hsph_log_level level, const char *message, void *user);
HSPH_API void hsph_set_log(hsph_log_fn *log, hsph_log_level min_level, void *user);

/// Misuse handler: called with a message when the API is misused (NULL or destroyed handle, a call
/// not allowed during a step or a callback, an uninitialised definition struct). The call still
/// returns its error code; the handler may log, break into a debugger or abort — the library never does.
typedef void hsph_misuse_fn(const char *function, const char *message, void *user);
HSPH_API void hsph_set_misuse_handler(hsph_misuse_fn *handler, void *user);
/// @}

// ---------------------------------------------------------------------------------------------------
/// @defgroup tasks Host task system (instead of the world's own threads), as in Box2D v3
/// @{

/// Run task(begin, end, worker, task_context) for the ranges of [0, count) that the host chooses
/// (each item exactly once; `min_range` items at least per range), possibly on other threads, and
/// return a handle for finish (may be NULL when the host ran everything before returning).
typedef void hsph_task_fn(size_t begin, size_t end, int worker, void *task_context);
typedef void *hsph_enqueue_fn(hsph_task_fn *task, size_t count, size_t min_range, void *task_context, void *user);
/// Wait until the work of an enqueue has finished.
typedef void hsph_finish_fn(void *handle, void *user);

/// Use the host's task system for the world's parallel loops (NULL enqueue: back to the world's own threads).
/// `workers` is how many workers the host runs tasks on (for chunking; results do not depend on it).
HSPH_API hsph_result hsph_world_set_task_system(hsph_world *world, hsph_enqueue_fn *enqueue, hsph_finish_fn *finish,
                                                int workers, void *user);
/// @}

// ---------------------------------------------------------------------------------------------------
/// @defgroup callbacks Step callbacks and the external acceleration field
/// @{

typedef enum hsph_step_phase {
	HSPH_STEP_PRE = 0,        ///< before anything of the step (the world is at `time`)
	HSPH_STEP_POST = 1        ///< after the whole step (the world is at `time + dt`)
} hsph_step_phase;

/// time: the start of the step; dt: the step (0 in a pre-step callback of an adaptive step, whose
/// length is not chosen yet).
typedef void hsph_step_fn(hsph_world *world, hsph_step_phase phase, double time, double dt, void *user);
/// Add a step callback; callbacks run in the order they were added. @param out_handle for removal (may be NULL).
HSPH_API hsph_result hsph_world_add_step_callback(hsph_world *world, hsph_step_phase phase, hsph_step_fn *fn,
                                                  void *user, uint32_t *out_handle);
HSPH_API hsph_result hsph_world_remove_step_callback(hsph_world *world, uint32_t handle);

/// External accelerations (m/s^2) the host adds to every fluid particle each step, after the fluid's
/// own forces: struct-of-arrays positions and velocities in, accelerations to ADD to in ax, ay, az.
/// Called once per step with all particles, on the stepping thread.
typedef struct hsph_field_batch {
	size_t count;
	const float *x, *y, *z;
	const float *vx, *vy, *vz;
	const uint32_t *id;
	float *ax, *ay, *az;
	double time;
} hsph_field_batch;
typedef void hsph_field_fn(const hsph_field_batch *batch, void *user);
HSPH_API hsph_result hsph_world_set_acceleration_field(hsph_world *world, hsph_field_fn *fn, void *user);
/// @}

// ---------------------------------------------------------------------------------------------------
/// @defgroup attributes Per-particle attributes (plugins: age, temperature, ...)
/// @{

/// Add a float attribute carried with every particle (sorted and compacted with it); new particles
/// get `initial`. Names are unique; at most 16 attributes. Not callback-safe.
HSPH_API hsph_result hsph_world_add_attribute(hsph_world *world, const char *name, float initial, uint32_t *out_index);
/// Find an attribute by name (HSPH_ERROR_NOT_FOUND if absent). Callback-safe.
HSPH_API hsph_result hsph_world_find_attribute(const hsph_world *world, const char *name, uint32_t *out_index);
/// The values of an attribute, in the order of the particle view, writable until the next step.
/// Callback-safe.
HSPH_API hsph_result hsph_world_attribute_values(hsph_world *world, uint32_t index, float **values, size_t *count);
/// Per-particle dynamic viscosity (Pa s), writable until the next step (e.g. blood that clots).
/// Callback-safe. Writing a value other than the phase's makes the force pass use the pair mean.
HSPH_API hsph_result hsph_world_viscosity_values(hsph_world *world, float **values, size_t *count);
/// @}

// ---------------------------------------------------------------------------------------------------
/// @defgroup tools Rigid tools with force feedback
/// @{

typedef enum hsph_tool_shape {
	HSPH_TOOL_SPHERE = 0,     ///< radius
	HSPH_TOOL_CAPSULE = 1,    ///< radius, half_length along the tool's local x axis
	HSPH_TOOL_BOX = 2         ///< half_extents in the tool's local axes
} hsph_tool_shape;

/// A rigid tool acts on the fluid as the fluid it displaces: it counts in the density of the particles
/// within h of its surface and pushes them with the mirrored pressure (the coupling's wall model,
/// docs/coupling.md, integrated over the tool's volume); closer than dx/2 a penalty keeps them out.
/// A tool held still in fluid at rest feels the buoyancy (tests/test_host.c: -10 % for a 3 mm sphere
/// at dx = 1 mm, 3.6 % rms fluctuation). With `friction` > 0 the tool's wall also takes part in the
/// fluid's viscosity (no slip at 1), moving with the velocity hsph_tool_set_pose() gives it, so a
/// moving tool feels the viscous drag (docs/validation.md, section 7: a sphere dragged through a
/// viscous pool); with the default 0 it is free-slip, pressure and contact only.
/// Initialise with hsph_tool_def_init(&def, sizeof def).
typedef struct hsph_tool_def {
	uint32_t struct_size;
	uint32_t internal_cookie;
	int32_t shape;            ///< hsph_tool_shape
	float radius;             ///< m (sphere, capsule)
	float half_length;        ///< m (capsule)
	float half_extents[3];    ///< m (box)
	float position[3];        ///< m
	float orientation[4];     ///< unit quaternion (x, y, z, w); default identity
	float stiffness;          ///< penalty acceleration scale, in units of k / h; default 1
	float friction;           ///< wall viscosity, as a multiple of the fluid's (as hsph_coupling_def's); 1: no slip; default 0 (free slip)
} hsph_tool_def;

/// Force and torque (about the tool's position) that the fluid exerted on a tool in the last step.
typedef struct hsph_tool_feedback {
	double force[3];          ///< N
	double torque[3];         ///< N m
	double time;              ///< s, the end of the step it belongs to
	uint64_t step;            ///< the world's step count when it was published
} hsph_tool_feedback;

HSPH_API void hsph_tool_def_init(hsph_tool_def *def, size_t struct_size);
HSPH_API hsph_result hsph_world_add_tool(hsph_world *world, const hsph_tool_def *def, hsph_tool_id *out_tool);
/// Set the pose and velocity the tool has during the next step. Callback-safe.
HSPH_API hsph_result hsph_tool_set_pose(hsph_world *world, hsph_tool_id tool, const float position[3],
                                        const float orientation[4], const float velocity[3],
                                        const float angular_velocity[3]);
/// The latest feedback of a tool. Safe to call from any thread at any time, also while the world
/// steps on another thread: it never blocks and never sees a half-written value (sequence lock).
HSPH_API hsph_result hsph_tool_get_feedback(const hsph_world *world, hsph_tool_id tool, hsph_tool_feedback *feedback,
                                            size_t feedback_size);
/// @}

// ---------------------------------------------------------------------------------------------------
/// @defgroup host_tissue Host-owned tissue surfaces
/// @{

/// A triangle surface owned by the host (its own FEM or PBD): the library couples it to the fluid with
/// the same pseudo-particles and forces as its own meshes (docs/coupling.md) and returns the force on
/// each vertex. `positions` are the rest (initial) positions, copied.
HSPH_API hsph_result hsph_world_add_host_surface(hsph_world *world, size_t vertex_count, const float *positions,
                                                 size_t triangle_count, const uint32_t *triangles,
                                                 hsph_host_surface_id *out_surface);
/// New vertex positions (and velocities, may be NULL = at rest) for the next step. Callback-safe.
HSPH_API hsph_result hsph_host_surface_update(hsph_world *world, hsph_host_surface_id surface, const float *positions,
                                              const float *velocities);
/// The coupling force (N, 3 per vertex) the fluid exerted on each vertex in the last step.
HSPH_API hsph_result hsph_host_surface_forces(const hsph_world *world, hsph_host_surface_id surface,
                                              const float **forces, size_t *vertex_count);
/// @}

// ---------------------------------------------------------------------------------------------------
/// @defgroup queries Queries
/// @{

/// Ids of the particles inside the axis-aligned box [min, max]; writes at most `capacity` ids and
/// returns the total in *out_count. Callback-safe.
HSPH_API hsph_result hsph_world_query_box(const hsph_world *world, const float min[3], const float max[3],
                                          uint32_t *ids, size_t capacity, size_t *out_count);

typedef struct hsph_phase_summary {
	size_t particles;
	double volume;            ///< m^3 (rest volume: particles x lattice volume)
	double mass;              ///< kg
	double mean_position[3];  ///< m
} hsph_phase_summary;
/// Fluid volume and mean position of one phase. Callback-safe.
HSPH_API hsph_result hsph_world_phase_summary(const hsph_world *world, uint32_t phase, hsph_phase_summary *summary,
                                              size_t summary_size);

/// Wetted area (m^2) of a mesh: the area of its boundary triangles with a fluid particle within `reach`
/// (0: half the support h) of the triangle's centroid or corners. Callback-safe.
HSPH_API hsph_result hsph_mesh_wetted_area(const hsph_world *world, hsph_mesh_id mesh, float reach,
                                           double *out_area, double *out_total_area);
/// @}

HSPH_C_END

#endif
