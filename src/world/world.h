// The world: private definition shared by the simulation modules, and the hub (hub.c) that every
// layer below the step driver may call: error recording, the guards of the public entry points,
// memory accounting, particle reserve and append, mesh failure records. The step driver (world.c),
// the recovery, the host callbacks and the plugins are above those layers and declare their own.
#ifndef HSPH_WORLD_H
#define HSPH_WORLD_H

#include <stdarg.h>

#include "hemosph/hemosph.h"
#include "fluid/grid.h"
#include <math.h>

#include "fluid/kernels.h"
#include "fluid/lattice.h"
#include "base/parallel.h"
#include "fluid/particles.h"
#include "fluid/walls.h"
#include "world/params.h" // HSPH_DEF_COOKIE, for GUARD_DEF

#define WORLD_MAGIC 0x48535048u      // "HSPH": a live world
#define WORLD_DEAD_MAGIC 0x44454144u // "DEAD": written by destroy, catches use after destroy
#define WORLD_ERROR_SIZE 512

// Constants derived once from the definition; everything the hot loops read.
typedef struct sph_settings {
	kernel_coeffs kern;
	float h, h2;            // support radius, m
	float dx;               // lattice spacing, m
	float mass;             // particle mass of phase 0, kg (calibrated, see hsph__lattice_mass)
	float volume;           // mass / rho0: the lattice volume of a particle of any phase, m^3
	float rho0;             // phase 0, kg/m^3
	float stiffness;        // k, m^2/s^2 (all phases)
	float viscosity;        // mu of phase 0, Pa s
	// Phases (hsph_world_add_phase); index 0 is the world's fluid. All share the lattice volume, so
	// a phase's mass is rho0 * volume and a lattice of it rests at its own density.
	uint32_t phase_count;
	float phase_rho0[HSPH_MAX_PHASES];
	float phase_mass[HSPH_MAX_PHASES];
	float phase_inv_mass[HSPH_MAX_PHASES];
	float phase_mu[HSPH_MAX_PHASES];
	int uniform_viscosity;  // every particle has mu = viscosity: the force pass skips the per-pair mean
	float sound_speed;      // sqrt(k), m/s
	float gravity[3];       // m/s^2
	// Gravity in the potential energy (hsph_step_stats.e_pot): 0 along periodic axes, where a
	// height has no meaning (the fluid falls through the seam and comes back).
	float energy_gravity[3];
	float w_self;           // density kernel at r = 0
	int density_kernel;     // hsph_density_kernel
	int pressure_form;      // hsph_pressure_form
	int gradient_correction;
	// mu V_i V_j lap W's coefficient of the force pass and the coupling (eq. 10 with eq. 16's
	// 45 / (pi h^6)), times the lattice's viscosity scale when viscosity_correction is on (lattice.h).
	float visc_lap;
	// The per-particle form of that correction (sph_density.c), on with viscosity_correction: each
	// particle's factor follows the trace of its own neighbourhood's second moment, which the lattice
	// scale fixes only for a lattice at rest. visc_trace_lattice: that trace on the resting lattice,
	// V0 sum_j r_j^2 lap W(r_j) (dimensionless; 6 in the continuum, 6 / the lattice scale here).
	int visc_local;
	float visc_trace_lattice;
	int clamp_negative_pressure;
	float surface_tension;  // sigma, N/m (0: no tension pass)
	int tension_model;      // hsph_surface_tension_model
	float tension_threshold; // |grad c| of a surface particle, 1/m
	float tension_band;     // integral of |grad c| across a flat lattice face (sph_tension.h)
	// The force pass's pressure terms: 1 with wcsph, 0 with dfsph, whose solves (dfsph.c) give the
	// pressure and whose force pass gives only the other forces (walls' images included).
	float force_pressure;
	wall_box walls;
} sph_settings;

// Neighbour lists of one chunk of particles (neighbours.c), read by the density and force passes.
typedef struct neighbour_buffer {
	uint32_t *data;         // neighbour indices (images tagged, walls.h)
	size_t size;
	size_t capacity;
	int failed;             // an allocation failed during the build
	size_t grow_most;       // entries: this build's buffer doubles no further (its share of the room
	                        // max_memory_mib leaves the lists; SIZE_MAX without a limit)
	// The near lists of the chunk's particles, written by the density pass and read by the force
	// pass and the curvature (neighbours.h): per particle, particle after particle, its count of
	// fluid entries within h, its count of images within h, then those entries in list order.
	uint32_t *near;
	size_t near_capacity;
	// The build updates size per particle: without the padding two chunks' buffers shared a cache
	// line, and a 100k build on 2 threads took 20.9 ms against 25.4 ms on one (parallel.h).
	char pad[PARALLEL_CACHE_LINE];
} neighbour_buffer;

// The boundary samples of a step as the dfsph solve sees them (docs/physics.md, "DFSPH and its
// boundaries"): the tissue's and the host surfaces' pseudo-particles within h (1 + skin) of each
// fluid particle, written by the coupling's prepare (boundary/coupling_search.c) after the lists and
// read by the pressure solves (fluid/dfsph.c), which write back the pressure force of each pair for
// the coupling's reaction on the nodes. A pseudo-particle b enters as an Akinci et al. (2012)
// boundary particle of mass Psi_b = m_i share_b (share_b: the fluid particles it stands for in the
// density, the same number that fills wall_delta). Valid for the step when `valid` is set.
typedef struct boundary_view {
	int valid;
	size_t pairs;
	uint32_t *first;        // count + 1 per fluid particle: its pairs [first[i], first[i + 1])
	uint32_t *point;        // per pair: the pseudo-particle
	const float *pos;       // 4 per pseudo-particle: x y z (m) and share_b
	const float *vel;       // 4 per pseudo-particle: vx vy vz (m/s) and 0
	float *force;           // 3 per pair: the solves' pressure force on the fluid particle, N (dfsph.c)
	size_t first_capacity, pair_capacity;
} boundary_view;

// The dfsph solves' kernel gradients, computed once per step with alpha (dfsph.c) and read by every
// sweep. Per particle i, from first[i], three runs of entries: `fluid[i]` fluid neighbours within h,
// then `images[i]` wall images within h, then `boundary[i]` of its boundary pairs (boundary_view, in
// its order). Each entry has the neighbour (a particle, an image's particle with its reflected axes in
// the high bits as in the lists, or a pseudo-particle) and m_j grad W_ij (Psi_b grad W_ib), kg/m^4, in
// gx, gy, gz. The fluid and boundary runs are padded to a multiple of SIMD_LANES with entries of zero
// gradient (the particle itself, or the run's first pseudo-particle), so the sweeps read them four at
// a time without masks; `hydro` per entry: for an image, g . (x_image - x_j), the hydrostatic part of
// its kappa in the warm start (m^2/s^2), else 0.
typedef struct dfsph_cache {
	uint32_t *first, *fluid, *images, *boundary; // per particle
	uint32_t *entry;        // per entry
	float *gx, *gy, *gz, *hydro;
	size_t particle_capacity, entry_capacity;
} dfsph_cache;

// Per-chunk results of the force pass (reduced in chunk order).
typedef struct chunk_result {
	float a_max2;           // largest |a|^2
	float v_max2;           // largest |v_n|^2 (the leap-frog velocity at this time)
	float nu_max;           // largest mu_i / rho0_i, m^2/s (with per-particle viscosities only)
	size_t bad_index;       // first particle that blew up, or SIZE_MAX
	int bad_reason;         // why (sph_forces.c)
	char pad[PARALLEL_CACHE_LINE];
} chunk_result;

// Per-block sums of the integrator, combined in block order (deterministic for any thread count).
typedef struct block_stats {
	double e_kin, e_pot, e_int, rho_sum, mass; // integrator: J, J, J, kg/m^3, kg
	double moment_sum;      // density pass: sum of tr(A) over interior particles
	uint32_t moment_count;
	float visc_scale_max;   // density pass: largest particle_store.visc_scale
	float rho_min, rho_max, v_max2;
	uint32_t wall_clamps;
	uint32_t surface_contacts; // dfsph: particles the contact constraint stopped (coupling_contact.c)
	double solve_error_sum;   // dfsph: the block's sum of the running solve's errors (dfsph.c, residual_range)
	float solve_error_max;    // and their largest
	uint64_t neighbours;    // density pass: fluid neighbours within h
	float displacement2;    // integrator: largest squared displacement since the list build
	double tension_force[3]; // force pass: net surface-tension force, N
	double tension_measure; // force pass: sum V |n| of the surface particles, m^2
	uint32_t tension_walls; // force pass: axes whose walls surface particles touch
} block_stats;

// Particles of one phase that entered and left the world (hsph_world_get_volume_stats, sources.c).
// Every path that adds or removes particles counts here, so that the counts always add up.
typedef struct phase_ledger {
	uint64_t initial;      // hsph_world_add_block, hsph_world_add_particles
	uint64_t emitted;      // emitters (sources.c)
	uint64_t outlet;       // removed by outlets (sources.c)
	uint64_t suction;      // removed by suction tools (sources.c)
	uint64_t host_removed; // hsph_world_remove_particles
	uint64_t unstable;     // removed as blown up by the recovery (recovery.c)
} phase_ledger;

struct fem_mesh; // fem.h
struct step_driver; // base/driver.h
struct frame_set;   // base/frames.h

// The asynchronous step (world/async.c: hsph_world_step_begin .. _step_end) and the published frames
// (hsph_world_acquire_frame). `active` is read by the guards on any thread (atomically); the rest is
// written by the thread that begins and ends the step, and by the driver thread in between.
typedef struct async_state {
	int active;                    // atomic: between begin and end
	int advance;                   // the step is hsph_world_advance(duration = arg, max_steps)
	double arg;                    // dt, or the duration
	uint32_t max_steps;
	hsph_result result;            // written by the driver, read after the wait
	const char *refused;           // atomic: __func__ of the last call refused during the step
	struct step_driver *driver;    // the library's thread that runs it; NULL until the first
	struct frame_set *frames;      // atomic: NULL until the first asynchronous step (readers poll it)
	int published;                 // a frame of (step, count, next_id) below is the latest
	uint64_t published_step;
	size_t published_count;
	uint32_t published_next_id;
} async_state;

struct hsph_world {
	uint32_t magic;
	hsph_world_def def;
	sph_settings sph;
	int workers;
	parallel_exec exec;            // who runs the parallel loops (parallel.h); exec.workers == workers

	particle_store particles;
	cell_grid grid;

	neighbour_buffer *nbr_buffers; // one per chunk
	int nbr_buffer_count;
	int nbr_chunks;                // chunks of the last list build (every pass must match)
	int lists_valid;               // 0 after adding/removing particles or a failed build
	int lists_inside_walls;        // the build found every particle in the walls' box (neighbours.c)
	int near_lists;                // the density pass writes near lists (the large skin, neighbours.h)
	int near_valid;                // it has written them for the force pass to come
	float max_displacement;        // m; largest particle displacement since the last build
	float skin;                    // of the lists, a fraction of h (neighbours.h)
	uint64_t build_step;           // step_count at the last build
	uint64_t list_builds;          // how many times the lists were rebuilt
	uint64_t list_compactions;     // how many removals the lists were kept through (neighbours.c)
	uint32_t *kept_before;         // scratch of hsph__neighbours_compact: kept particles below an old index
	size_t kept_before_capacity;
	chunk_result *chunk_results;
	block_stats *blocks;
	size_t block_capacity;

	struct host_state *host;       // callbacks, field, attributes' names (host.c); NULL until used
	struct tool_set *tools;        // rigid tools (boundary/tools.c); NULL when none
	struct plugin_set *plugins;    // loaded plugins (plugin.c); NULL when none
	int in_callback;               // a step callback is running (host.c)
	struct source_set *sources;    // emitters, outlets, suction tools (sources.c); NULL when none
	phase_ledger ledger[HSPH_MAX_PHASES]; // per-phase particle counts in and out
	struct coupling_state *coupling; // pseudo-particles of the meshes (coupling.c); NULL when no mesh couples
	boundary_view boundary;        // dfsph: the boundary pairs of the step (above)
	dfsph_cache dfsph;             // dfsph: the solves' gradients of the step (above)
	struct fem_mesh **meshes;      // tissue meshes (fem.c), stepped after the fluid
	uint32_t mesh_count;
	size_t mesh_capacity;
	uint32_t world_generation;     // in every object id this world hands out (id.h; set by hsph_world_create)

	uint32_t next_id;
	uint64_t step_count;
	double time;
	double dt_prev;                // the previous step, for the leap-frog half kick
	int coupling_density;          // the density pass adds ps->wall_delta (coupling.c)
	float gradient_scale;          // alpha of the gradient correction, 1 when off (sph_density.c)
	float visc_scale_max;          // largest particle_store.visc_scale of the last density pass, 1/m^6
	float nu_max;                  // m^2/s: the largest mu_i / rho0_i of the last force pass, with
	                               // per-particle viscosities (phases, plugins, the host); 0 otherwise
	float tension_correction[3];   // N/m^2: sph_tension.h, applied by the integrator
	hsph_step_stats stats;
	int in_step;
	double step_started_ms;        // hsph__clock_ms() at the start of the running step (the step budget)

	async_state async;             // the asynchronous step and the frames (above)

	char last_error[WORLD_ERROR_SIZE];
	hsph_failure_info failure;     // the last blow-up (recovery.c); result HSPH_OK when none
	uint64_t recovered_particles;  // removed by the recovery since creation
};

// Particles whose Shepard sum V0 sum_j W_ij (1 inside the fluid, the wall's share included) is at
// least this count as interior: for the gradient correction (sph_density.c; near a free surface the
// moment misses half the neighbourhood) and for the colour field next to tissue (sph_forces.c).
#define INTERIOR_SHEPARD 0.95f

// Blow-up criteria of the force pass (sph_forces.c), checked every step and reported with the
// particle's id; the recovery (recovery.c) applies the same ones to every particle.
#define BLOW_UP_MACH 1.0f // weakly compressible SPH is only valid well below the sound speed
#define BLOW_UP_DENSITY 3.0f
enum { BLOW_UP_NONFINITE = 1, BLOW_UP_DENSITY_HIGH = 2, BLOW_UP_SPEED = 3 };

// The squared speed limit (m^2/s^2): BLOW_UP_MACH times the corrected sound speed sqrt(alpha k).
static inline float blow_up_speed_limit2(const hsph_world *w)
{
	return BLOW_UP_MACH * BLOW_UP_MACH * w->gradient_scale * w->sph.stiffness;
}

// Which criterion a particle with |a|^2 = a2, density rho (rest density rho0) and |v|^2 = v2 fails,
// 0 when none: the one test of the force pass and of the recovery.
static inline int blow_up_reason(float a2, float rho, float rho0, float v2, float speed_limit2)
{
	return !isfinite(a2) || !isfinite(rho) || !isfinite(v2) ? BLOW_UP_NONFINITE
	       : rho > BLOW_UP_DENSITY * rho0                    ? BLOW_UP_DENSITY_HIGH
	       : v2 > speed_limit2                               ? BLOW_UP_SPEED
	                                                         : 0;
}

// The leap-frog velocity v_n of particle i at the start of the step (integrator.c), from its
// acceleration a_n: a fresh particle's is its given velocity.
static inline void leapfrog_velocity_now(const particle_store *ps, size_t i, float half_prev, float v[3])
{
	if (ps->flags[i] & PARTICLE_FRESH) {
		v[0] = ps->vx[i];
		v[1] = ps->vy[i];
		v[2] = ps->vz[i];
	} else {
		v[0] = ps->vhx[i] + half_prev * ps->ax[i];
		v[1] = ps->vhy[i] + half_prev * ps->ay[i];
		v[2] = ps->vhz[i] + half_prev * ps->az[i];
	}
}

// ---------------------------------------------------------------------------------------------------
// The hub (hub.c)

// Record a message for hsph_world_last_error() and return `result`.
hsph_result hsph__world_fail(hsph_world *w, hsph_result result, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

// Object ids (include/hemosph/id.h), the one rule for every kind (meshes, tools, emitters, outlets,
// suction tools, host surfaces, plugins): an id (index, generation) names the object in slot
// index - 1 of the `count` objects of its kind when index is 1..count and generation is this world's
// (w->world_generation, set once by hsph_world_create). hsph__world_id_slot returns that slot, or -1
// for a zeroed id, an index past the count, or an id of another world; it records nothing (for the
// const getters, which may run on any thread). hsph__world_find_id does the same and, for -1,
// records HSPH_ERROR_NOT_FOUND with "WHO: KIND id (INDEX, GENERATION) is not a KIND of this world".
long hsph__world_id_slot(const hsph_world *w, uint32_t index, uint32_t generation, uint32_t count);
long hsph__world_find_id(hsph_world *w, uint32_t index, uint32_t generation, uint32_t count, const char *who,
                         const char *kind);
// The same for a typed id of any kind, and the id of slot `slot` as a value of type `type`.
#define WORLD_ID_SLOT(w, id, count) hsph__world_id_slot((w), (id).index, (id).generation, (count))
#define WORLD_FIND_ID(w, id, count, who, kind) \
	hsph__world_find_id((w), (id).index, (id).generation, (count), (who), (kind))
#define WORLD_ID(type, w, slot) ((type){ (uint32_t)(slot) + 1u, (w)->world_generation })
// The id of slot `slot` when it is below `count`, else a zeroed id (hsph_world_mesh_at and the like).
#define WORLD_ID_AT(type, w, slot, count) ((slot) < (count) ? WORLD_ID(type, w, slot) : ((type){ 0, 0 }))

// A definition that is NULL or never went through its _init function (no cookie): API misuse, so the
// host's misuse handler hears of it, and an HSPH_ERROR_INVALID_ARGUMENT naming the function to call.
hsph_result hsph__world_def_misuse(hsph_world *w, const char *function, const char *what, const char *init);

// 1 when w is a live world; else `function` is reported to the misuse handler and 0 returned.
int hsph__world_usable(const hsph_world *w, const char *function);
// The check of GUARD_WORLD: HSPH_OK for a live world; HSPH_ERROR_INVALID_ARGUMENT, reported, for a NULL
// or destroyed one; HSPH_ERROR_STATE, reported, during an asynchronous step, on any thread but the
// step's own (its callbacks), for every function but those the step allows (hub.c). That refusal is
// not recorded in last_error, which the step may be writing: async.c records it when the step ends.
hsph_result hsph__world_check(const hsph_world *w, const char *function);
// A call of `function` refused because a step is running (`callbacks`: or a step callback): reported
// to the misuse handler, recorded, HSPH_ERROR_STATE.
hsph_result hsph__world_refuse_busy(hsph_world *w, const char *function, int callbacks);

// The guards of the public entry points (include/hemosph/host.h: misuse), one set for all of them,
// at the top of the function in this order. Every function that takes a world starts with one:
// GUARD_WORLD   a NULL or destroyed handle: misuse, HSPH_ERROR_INVALID_ARGUMENT (nothing recorded:
//               there is no world). Read-only getters take a const world and use only this one.
// GUARD_WORLD_OR(w, value)  the same for a function that returns `value` instead of a result.
// GUARD_MUTABLE  GUARD_WORLD, then a call that changes the world's structure (add, remove, step,
//               settings, callbacks, plugins) refused during a step and inside a step callback:
//               misuse, HSPH_ERROR_STATE recorded in last_error.
// GUARD_OUTSIDE_STEP  GUARD_WORLD, then refused only during a step (the step's passes, e.g. from the
//               acceleration field): the "callback-safe" calls of host.h and the per-step inputs
//               (poses, node targets, rates) a step callback is there to set.
// GUARD_DEF     a definition that is NULL, lacks the cookie of its _init function or is shorter
//               than `min_size` bytes (DEF_VALID): misuse, HSPH_ERROR_INVALID_ARGUMENT naming `init`.
// GUARD_WORLD also refuses, on other threads, every call during an asynchronous step but the few the
// step allows (hsph__world_check): HSPH_ERROR_STATE, or `value` with GUARD_WORLD_OR.
#define GUARD_WORLD_OR(w, value)                                                                      \
	do {                                                                                              \
		if (hsph__world_check((w), __func__) != HSPH_OK)                                              \
			return (value);                                                                           \
	} while (0)
#define GUARD_WORLD(w)                                                                                \
	do {                                                                                              \
		hsph_result guard_result_ = hsph__world_check((w), __func__);                                 \
		if (guard_result_ != HSPH_OK)                                                                 \
			return guard_result_;                                                                     \
	} while (0)
#define GUARD_MUTABLE(w)                                                                              \
	do {                                                                                              \
		GUARD_WORLD(w);                                                                               \
		if ((w)->in_step || (w)->in_callback)                                                         \
			return hsph__world_refuse_busy((w), __func__, 1);                                         \
	} while (0)
#define GUARD_OUTSIDE_STEP(w)                                                                         \
	do {                                                                                              \
		GUARD_WORLD(w);                                                                               \
		if ((w)->in_step)                                                                             \
			return hsph__world_refuse_busy((w), __func__, 0);                                         \
	} while (0)
// Every public def starts with struct_size and internal_cookie (types.h).
#define DEF_VALID(def, min_size)                                                                      \
	((def) != NULL && (def)->internal_cookie == HSPH_DEF_COOKIE && (def)->struct_size >= (min_size))
#define GUARD_DEF(w, def, min_size, what, init)                                                       \
	do {                                                                                              \
		if (!DEF_VALID((def), (min_size)))                                                            \
			return hsph__world_def_misuse((w), __func__, (what), (init));                             \
	} while (0)
// An allocation failed in `function`: recorded, HSPH_ERROR_OUT_OF_MEMORY.
#define WORLD_OUT_OF_MEMORY(w) hsph__world_fail((w), HSPH_ERROR_OUT_OF_MEMORY, "%s: out of memory", __func__)

// Bytes of what grows with the fluid (particle arrays, neighbour lists, grid): what max_memory_mib
// limits and hsph_world_info.memory_bytes reports.
uint64_t hsph__world_memory_bytes(const hsph_world *w);
// Bytes the neighbour and near lists hold (their buffers' capacities).
uint64_t hsph__world_list_bytes(const hsph_world *w);
// Bytes max_memory_mib leaves the neighbour and near lists beside the rest of what it counts;
// UINT64_MAX without a limit.
uint64_t hsph__world_list_room(const hsph_world *w);
// HSPH_OK with wcsph; with dfsph, HSPH_ERROR_UNSUPPORTED recorded with a message that `func` cannot
// add `what` yet: the solver's boundary handling has only the box walls (docs/physics.md).
hsph_result hsph__world_refuse_dfsph(hsph_world *w, const char *func, const char *what);

// The asynchronous step's share of the hub (hub.c), for the step driver (world.c) and async.c.
// Publish the particles as the latest frame (base/frames.h) when frames exist and the latest is not
// this state already (the same step count, particle count and next id: between steps only adding and
// removing change the particles). Called by the stepping thread; a failed or skipped publication
// leaves the latest frame as it was.
void hsph__world_publish_frame(hsph_world *w);
// hsph_world_destroy during an asynchronous step: 1 when the world may be destroyed now (there was no
// asynchronous step, or it has been waited for after reporting the misuse), 0 when destroy is called
// from the step's own thread (a callback) and must refuse (reported here).
int hsph__world_async_settle(hsph_world *w);
// Stop the driver thread and free the frames (hsph_world_destroy; nobody may hold a frame).
void hsph__world_async_free(hsph_world *w);

// Room for `extra` more particles (honours max_particles; an error recorded with hsph__world_fail).
hsph_result hsph__world_reserve_particles(hsph_world *w, size_t extra);
// Append one particle of `phase` at rest density, marked fresh (its velocity is v_n), with the next id;
// room must have been reserved. Invalidates the neighbour lists. Counts in no ledger (the caller does).
void hsph__world_append_particle(hsph_world *w, float x, float y, float z, float vx, float vy, float vz,
                                uint32_t phase);

// A failure record with nothing in it (no particle, mesh, element or node).
void hsph__failure_reset(hsph_failure_info *f);
// A mesh failure (fem.c): what, which element or node, where; for hsph_world_get_failure.
void hsph__failure_record_mesh(hsph_world *w, hsph_result result, int kind, int mesh_index, uint32_t element,
                              uint32_t node, const double position[3], double value, uint32_t count, int recovered);

// The passes of one step, in order (sph_density.c, sph_forces.c, integrator.c).
// Each returns HSPH_OK or an error recorded with hsph__world_fail.
hsph_result hsph__density_pass(hsph_world *w);
// The density pass also writes the packed copies of x y z V and vx vy vz pV^2 that the force pass
// reads (particle_store.pos_vol, vel_pterm); whoever changes those fields in between (a test) packs
// them again with this.
void hsph__density_pack(hsph_world *w);
hsph_result hsph__force_pass(hsph_world *w, float *a_max, float *v_max);
void hsph__integrate_pass(hsph_world *w, double dt);
// dfsph's symplectic Euler (integrator.c): the statistics at t_n and v += dt a; then x += dt v, the
// clamps and the combined statistics.
void hsph__integrate_kick(hsph_world *w, double dt);
void hsph__integrate_drift(hsph_world *w, double dt);

#endif
