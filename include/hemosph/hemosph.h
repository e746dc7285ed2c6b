/// @file hemosph.h
/// @brief The hemosph C API: create a world, fill it with fluid, step it, read the particles.
///
/// A minimal host:
/// @code
/// hsph_world_def def;
/// hsph_world_def_init(&def, sizeof def);
/// def.spacing = 0.01f;
/// hsph_world *world = NULL;
/// if (hsph_world_create(&def, &world) != HSPH_OK) { ... }
/// hsph_block_def block;
/// hsph_block_def_init(&block, sizeof block);
/// ... set block.min, block.max ...
/// hsph_world_add_block(world, &block, NULL);
/// while (running) {
///     hsph_world_advance(world, 1.0 / 60.0, 10000, NULL);   // one 60 Hz frame of sub-steps
///     hsph_particle_view view;
///     hsph_world_get_particles(world, &view, sizeof view);
///     ... draw view.x[i], view.y[i], view.z[i] ...
/// }
/// hsph_world_destroy(world);
/// @endcode
///
/// Threading: a world is not thread-safe; make all calls on one world from one thread at a time.
/// Different worlds are independent. Each world runs its parallel loops on a pool of its own threads
/// (num_threads - 1 besides the caller, started by its first parallel step, joined by destroy), or on
/// the host's task system; it never touches process-wide OpenMP state. The exceptions, callable from
/// any thread: hsph_tool_get_feedback() (host.h) and the published frames (hsph_world_acquire_frame()).
/// An asynchronous step (hsph_world_step_begin()) runs on one more thread of the world's own, beside
/// the host's frame; until hsph_world_step_end() only those exceptions may be called on the world.
#ifndef HEMOSPH_HEMOSPH_H
#define HEMOSPH_HEMOSPH_H

#include "base.h"
#include "types.h"

HSPH_C_BEGIN

/// @defgroup defs Definitions and parameters
/// @{

/// Fill `def` with the defaults (blood at trainer scale; see docs/scene-format.md for each value).
/// @param struct_size sizeof(hsph_world_def) as the caller compiled it.
HSPH_API void hsph_world_def_init(hsph_world_def *def, size_t struct_size);

/// Fill `def` with the defaults: an empty box at the origin, at rest.
HSPH_API void hsph_block_def_init(hsph_block_def *def, size_t struct_size);

/// Defaults of a phase definition (saline).
HSPH_API void hsph_phase_def_init(hsph_phase_def *def, size_t struct_size);

/// Defaults of the renderer settings (see hsph_render_settings in types.h).
HSPH_API void hsph_render_settings_init(hsph_render_settings *settings, size_t struct_size);

/// Name, unit and accepted range of a tunable (the ranges hsph_world_create(), hsph_world_add_mesh()
/// and the other functions taking a definition enforce, and the scene parser too).
HSPH_API hsph_result hsph_param_get_info(hsph_param param, hsph_param_info *info);

/// Which bounds of the tunable's range are open: HSPH_PARAM_MIN_OPEN | HSPH_PARAM_MAX_OPEN bits, 0 for
/// the closed range [min, max]. HSPH_ERROR_INVALID_ARGUMENT for an unknown param or a NULL out_flags.
HSPH_API hsph_result hsph_param_get_flags(hsph_param param, uint32_t *out_flags);

/// @}

/// @defgroup world World life cycle
/// @{

/// Create a world from `def` (copied). On failure `*out_world` is NULL and, where `error` is not
/// NULL, a message naming the offending field and value is written there (at most `error_size`
/// bytes, always terminated).
HSPH_API hsph_result hsph_world_create(const hsph_world_def *def, hsph_world **out_world,
                                       char *error, size_t error_size);

/// Destroy a world and everything it owns. NULL is a no-op.
HSPH_API void hsph_world_destroy(hsph_world *world);

/// Detail of the last error on this world (file, line, particle, value...), or "" if none.
/// The string is owned by the world and valid until the next call on it.
HSPH_API const char *hsph_world_last_error(const hsph_world *world);

/// Set the thread count of later steps (0 = the default: OMP_NUM_THREADS or the cores). The world's own
/// threads (docs/embedding.md) start with its first parallel step; no process-wide state is touched.
/// Results are bitwise identical for any thread count.
HSPH_API hsph_result hsph_world_set_num_threads(hsph_world *world, int num_threads);

/// Move the walls of the closed box domain. Particles left outside are pushed back in at the next step.
HSPH_API hsph_result hsph_world_set_domain(hsph_world *world, const float min[3], const float max[3]);

/// @}

/// @defgroup particles Particles
/// @{

/// Add a liquid phase (before or after particles exist). The particle mass of the phase is its rest
/// density times the lattice volume of the world's fluid, so a lattice of it rests at its own density.
/// @param out_phase the phase index to put in block and emitter definitions (may be NULL).
HSPH_API hsph_result hsph_world_add_phase(hsph_world *world, const hsph_phase_def *def, uint32_t *out_phase);

/// Fill a box with fluid on a cubic lattice of the world's spacing.
/// @param out_added number of particles added (may be NULL).
HSPH_API hsph_result hsph_world_add_block(hsph_world *world, const hsph_block_def *def, size_t *out_added);

/// Add `count` particles. `positions` and `velocities` are interleaved xyz arrays of 3 * count floats
/// (m and m/s); `velocities` may be NULL (at rest). Their ids are written to `out_ids` if not NULL.
HSPH_API hsph_result hsph_world_add_particles(hsph_world *world, size_t count, const float *positions,
                                              const float *velocities, uint32_t *out_ids);

/// Remove the particles with the given ids. Fails with HSPH_ERROR_NOT_FOUND, removing nothing, if
/// any id is not present.
HSPH_API hsph_result hsph_world_remove_particles(hsph_world *world, size_t count, const uint32_t *ids);

/// Read-only view of the particle arrays. See hsph_particle_view for how long it stays valid.
/// @param view_size sizeof(hsph_particle_view) as the caller compiled it.
HSPH_API hsph_result hsph_world_get_particles(const hsph_world *world, hsph_particle_view *view,
                                              size_t view_size);

/// Wrap `count` points (interleaved xyz, m) into [domain_min, domain_max) along the world's periodic
/// axes (hsph_world_def.periodic_axes), by the rule the step applies at each neighbour-list build;
/// the other coordinates are left as they are, bit for bit. Between builds a particle of the view may
/// lie up to 0.1 support beyond a periodic face: a host that draws or writes positions wraps them
/// with this (the VTK dumps do). Non-finite coordinates are left alone.
HSPH_API hsph_result hsph_world_wrap_points(const hsph_world *world, float *xyz, size_t count);

/// @}

/// @defgroup stepping Time stepping
/// @{

/// Pass as `dt` to hsph_world_step() to let the world choose the step (CFL, force and viscous limits).
#define HSPH_DT_AUTO 0.0

/// Advance the world by one step of `dt` seconds (or an adaptive step for HSPH_DT_AUTO).
/// On HSPH_ERROR_UNSTABLE from the fluid the particles are left as they were before the step (an
/// unstable mesh step comes after the fluid's: the fluid has moved, the mesh has not), and
/// hsph_world_last_error() and hsph_world_get_failure() name the particle or element and the quantity
/// that went wrong. With hsph_world_def.on_instability = HSPH_INSTABILITY_RECOVER the step instead
/// removes or clamps what blew up and goes on (docs/robustness.md).
HSPH_API hsph_result hsph_world_step(hsph_world *world, double dt);

/// Take one adaptive step toward the simulated time `end_time` (s): never past it, and landing exactly
/// on it at the end (the last two steps share what is left rather than leave a sliver). Does nothing
/// and returns HSPH_OK when the world is already at or past `end_time`. A host that wants to see
/// every step of a frame calls this until hsph_world_time() reaches the frame's end.
HSPH_API hsph_result hsph_world_step_toward(hsph_world *world, double end_time);

/// Advance the world by `duration` seconds in adaptive sub-steps, the last one shortened to end
/// exactly on the target. Stops with HSPH_ERROR_LIMIT after `max_steps` steps.
/// @param out_steps steps taken (may be NULL).
HSPH_API hsph_result hsph_world_advance(hsph_world *world, double duration, uint32_t max_steps,
                                        uint32_t *out_steps);

/// Simulated time in seconds.
HSPH_API double hsph_world_time(const hsph_world *world);

/// Statistics of the last step (zeros before the first).
/// @param stats_size sizeof(hsph_step_stats) as the caller compiled it.
HSPH_API hsph_result hsph_world_get_step_stats(const hsph_world *world, hsph_step_stats *stats,
                                               size_t stats_size);

/// Derived quantities: particle mass, sound speed, step limits.
HSPH_API hsph_result hsph_world_get_info(const hsph_world *world, hsph_world_info *info, size_t info_size);

/// The last blow-up of the world (what, where, when), stopped or recovered; result HSPH_OK when there
/// was none. @param info_size sizeof(hsph_failure_info) as the caller compiled it.
HSPH_API hsph_result hsph_world_get_failure(const hsph_world *world, hsph_failure_info *info, size_t info_size);

/// @}

/// @defgroup async Asynchronous steps: a step that runs beside the host's frame
/// A step handed to the library's own thread: hsph_world_step_begin() (or _advance_begin()) returns at
/// once, the step runs on the world's driver thread (started by the first asynchronous step, joined
/// by hsph_world_destroy(); its parallel loops run on the world's pool or the host's task system as
/// usual, so with num_threads = 1 it is one thread besides the host's), and hsph_world_step_end()
/// waits for it and returns what hsph_world_step() (or _advance()) would have. The result is bitwise
/// that of the synchronous call. docs/embedding.md, "The asynchronous step", has the rules in full:
///
/// - Between begin and end only hsph_world_step_end(), hsph_world_acquire_frame(),
///   hsph_world_release_frame() and hsph_tool_get_feedback() may be called on the world, from any
///   thread. Every other call (getters and the live hsph_world_get_particles() view included: the
///   step is changing what they read) is refused: the misuse handler hears of it, the call returns
///   HSPH_ERROR_STATE (or its "no world" value: 0, NULL id, the text "...asynchronous step"), and,
///   since hsph_world_last_error() is itself refused, the refusal is recorded there when the step
///   ends (unless the step failed: then its own error is there).
/// - Tool poses, host-surface positions, rates and the like for the step are set before begin, or
///   from a pre-step callback: step callbacks, the acceleration field and plugins run on the driver
///   thread during an asynchronous step, and may make the callback-safe calls there as in a
///   synchronous step. A host with a haptics thread queues the device's pose and applies it in a
///   pre-step callback (tools/examples/trainer_host.c).
/// - The host task system (host.h), the allocator, log and misuse hooks are called from the driver
///   thread during an asynchronous step: they must be thread-safe against the host's own threads.
/// - hsph_world_destroy() during an asynchronous step is misuse: it is reported, then it waits for
///   the step to end (its result is lost) and destroys the world. From a callback of the step it is
///   refused, as during any step.
/// @{

/// Start one step of `dt` seconds (HSPH_DT_AUTO: adaptive), as hsph_world_step() would take it, on the
/// world's driver thread, and return at once. Before it returns, the state the step starts from is
/// published as the latest frame (hsph_world_acquire_frame()). HSPH_ERROR_INVALID_ARGUMENT for a `dt`
/// hsph_world_step() refuses (nothing is started); HSPH_ERROR_STATE, as misuse, during another
/// asynchronous step (begin twice), during a step or from a step callback; HSPH_ERROR_OUT_OF_MEMORY
/// when the thread or the frames cannot be made (nothing is started).
HSPH_API hsph_result hsph_world_step_begin(hsph_world *world, double dt);

/// Start hsph_world_advance(world, duration, max_steps, NULL) on the driver thread (a frame of
/// adaptive sub-steps), and return at once; each sub-step publishes its end state as the latest frame.
/// The steps it took: hsph_world_get_info().steps after hsph_world_step_end(). Errors as
/// hsph_world_step_begin(), and HSPH_ERROR_INVALID_ARGUMENT for a `duration` hsph_world_advance() refuses.
HSPH_API hsph_result hsph_world_advance_begin(hsph_world *world, double duration, uint32_t max_steps);

/// Wait for the asynchronous step and return its result: exactly what hsph_world_step() (or
/// hsph_world_advance()) would have returned, with hsph_world_last_error() and hsph_world_get_failure()
/// set as they would have set them. After it the world takes every call again. Without an
/// asynchronous step, or from a callback of the step itself (which would wait for itself), it is
/// misuse: HSPH_ERROR_STATE.
HSPH_API hsph_result hsph_world_step_end(hsph_world *world);

/// Hold the latest published frame: a copy of positions, velocities, ids and phases of the particles
/// at the end of the last completed step (or the start of the asynchronous step under way), never
/// half-written. Any thread, at any time, also during an asynchronous step; it never waits for the
/// step, and the step never waits for it. Frames exist from the first hsph_world_step_begin() /
/// _advance_begin() on; from then every step (synchronous ones too) publishes its end state, and each
/// asynchronous step publishes its start state if that is not the latest already.
/// HSPH_ERROR_NOT_FOUND (no misuse) before the first frame; HSPH_ERROR_INVALID_ARGUMENT for a NULL
/// `frame` or a `frame_size` below sizeof(hsph_particle_frame) of this header.
/// @warning Release every frame you acquire, and do not hold more than one per thread: the world
/// keeps three copies (the latest, one a reader may still hold, one to write), and while readers hold
/// both older ones a step publishes nothing (the latest frame then lags: look at frame->step). Join the
/// reading threads before hsph_world_destroy().
HSPH_API hsph_result hsph_world_acquire_frame(const hsph_world *world, hsph_particle_frame *frame, size_t frame_size);

/// Give back a frame taken by hsph_world_acquire_frame(); its arrays must not be read after this. The
/// frame is zeroed. A zeroed frame (never acquired, or already released) is a no-op. Any thread.
HSPH_API hsph_result hsph_world_release_frame(const hsph_world *world, hsph_particle_frame *frame);

/// @}

HSPH_C_END

#endif
