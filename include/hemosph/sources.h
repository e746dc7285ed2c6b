/// @file sources.h
/// @brief Sources and sinks of fluid: emitters (bleeding, an inflow, irrigation), outlets, suction tools,
/// and the per-phase volume bookkeeping of a world.
///
/// A standalone header (include it beside hemosph.h). Everything here acts at the end of each world
/// step, after the fluid and the tissue meshes, in a fixed order: outlets remove, then suction tools
/// remove and draw, then emitters emit. It runs serially, so the particles stay bitwise identical for
/// any thread count. docs/sources.md gives the models and what the tests measured.
///
/// Objects are identified by a typed id per kind (hsph_emitter_id, hsph_outlet_id, hsph_suction_id of
/// id.h: index 1, 2, 3, ... in the order they were added to the world, and the world's generation);
/// they live as long as the world. Every function returns HSPH_ERROR_INVALID_ARGUMENT
/// for a NULL or destroyed world, an uninitialised definition or a bad value (the message of
/// hsph_world_last_error() names the object and the value), HSPH_ERROR_NOT_FOUND for a zeroed id, one
/// past the count or one of another world,
/// and HSPH_ERROR_STATE when called from inside a step.
///
/// A particle's volume is the lattice volume V0 of the world (hsph_world_info.particle_mass /
/// rest_density, the same for every phase), so every volume reported here is a particle count times V0.
#ifndef HEMOSPH_SOURCES_H
#define HEMOSPH_SOURCES_H

#include "base.h"
#include "types.h"

HSPH_C_BEGIN

/// Pass as `phase` to the stats getters to sum over every phase.
#define HSPH_ALL_PHASES UINT32_MAX

/// A stop time that is never reached (the default of hsph_emitter_def.stop_time), s.
#define HSPH_NEVER 1e30

/// Time course of an emitter's volume rate.
typedef enum hsph_emitter_waveform {
	/// The rate is constant between start_time and stop_time. Default.
	HSPH_WAVEFORM_FIXED = 0,
	/// A heart beat: a diastolic base rate Q_d, plus a half sine during the systolic part of each
	/// cycle that peaks at systolic_ratio x Q_d; Q_d is chosen so that the cycle MEAN is `rate`:
	/// Q_d = rate / (1 + (systolic_ratio - 1) 2 systolic_fraction / pi). Cycles start at start_time.
	HSPH_WAVEFORM_PULSATILE = 1
} hsph_emitter_waveform;

/// A disc that emits fluid. Initialise with hsph_emitter_def_init(&def, sizeof def).
///
/// The emitter keeps a square lattice of the world's spacing dx over the disc (the sites within
/// `radius` of the centre, centre included) and emits one whole layer at a time, once the volume it
/// owes reaches half a layer (sites x V0 / 2); what is left over (or emitted ahead) is carried to the
/// next layer, so the emitted volume stays within half a layer of the integral of the rate. A site closer than 0.55 dx to an existing particle is skipped, and its
/// volume stays owed. Particles leave with `speed` along `direction`.
typedef struct hsph_emitter_def {
	uint32_t struct_size;     ///< sizeof(hsph_emitter_def) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_emitter_def_init()
	const char *name;         ///< for messages; copied (up to 63 bytes); may be NULL
	float center[3];          ///< m; centre of the disc, inside the domain
	float direction[3];       ///< normal of the disc, the direction of the outflow (normalised); default +y
	float radius;             ///< m; radius of the disc, > 0 (no default)
	float rate;               ///< m^3/s; volume rate, the mean over a cycle when pulsatile; >= 0; default 0
	int32_t waveform;         ///< hsph_emitter_waveform; default HSPH_WAVEFORM_FIXED
	float heart_rate;         ///< beats per minute, (0, 1000]; default 72
	float systolic_ratio;     ///< peak systolic rate / diastolic rate, [1, 1000]; default 3
	float systolic_fraction;  ///< fraction of a cycle in systole, (0, 1]; default 1/3
	float speed;              ///< m/s; exit speed; 0 (default): rate(t) dx / (sites V0), which
	                          ///< spaces the layers exactly dx apart (so the jet leaves at rest density)
	double start_time;        ///< s; emission starts; default 0
	double stop_time;         ///< s; emission stops, > start_time; default HSPH_NEVER
	uint32_t phase;           ///< liquid emitted: 0 = the world's fluid, else from hsph_world_add_phase()
} hsph_emitter_def;

/// Shape of an outlet.
typedef enum hsph_outlet_shape {
	HSPH_OUTLET_BOX = 0,      ///< axis-aligned box [min, max] (default)
	HSPH_OUTLET_SPHERE = 1    ///< sphere of `radius` around `center`
} hsph_outlet_shape;

/// A region that removes every particle inside it at the end of each step (boundary included).
/// Initialise with hsph_outlet_def_init(&def, sizeof def).
typedef struct hsph_outlet_def {
	uint32_t struct_size;     ///< sizeof(hsph_outlet_def) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_outlet_def_init()
	const char *name;         ///< for messages; copied (up to 63 bytes); may be NULL
	int32_t shape;            ///< hsph_outlet_shape; default HSPH_OUTLET_BOX
	float min[3];             ///< m; box: lower corner
	float max[3];             ///< m; box: upper corner, >= min on every axis
	float center[3];          ///< m; sphere: centre
	float radius;             ///< m; sphere: radius, > 0
} hsph_outlet_def;

/// A suction tool: a sphere of radius R that draws fluid toward its centre within influence_radius
/// and removes the particles inside R, at most max_rate of volume per second.
///
/// Drawing: for a particle at distance r from the centre, with inward unit vector n and velocity v
/// relative to the tool, the inward speed v.n is raised toward the target
/// u(r) = draw_speed (R / max(r, R))^2 taper(r), taper = 1 inside R and (Ri - r) / (Ri - R) out to Ri
/// (a point sink's inflow, faded to zero at the influence radius), by the fraction
/// min(1, dt / relaxation_time) per step; a particle already moving inward faster is left alone.
/// The force of the fluid on the tool is minus the momentum this imposes per unit time.
///
/// Removal: the particles inside R go nearest first (ties by id) while the budget lasts:
/// budget = max_rate dt + what the previous steps left unused, the carry-over capped at one particle
/// volume V0. So no step removes more than max_rate dt + V0, and the total never exceeds max_rate
/// times the time the tool has been active.
///
/// Pose: `position` and `velocity` at the end of each step, set by the host with hsph_suction_set_pose()
/// before the step. Until the host sets a pose, a tool with motion_frequency > 0 follows the built-in
/// motion position(t) = position + motion_amplitude sin(2 pi motion_frequency t), velocity its derivative.
/// Initialise with hsph_suction_def_init(&def, sizeof def).
typedef struct hsph_suction_def {
	uint32_t struct_size;     ///< sizeof(hsph_suction_def) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_suction_def_init()
	const char *name;         ///< for messages; copied (up to 63 bytes); may be NULL
	float position[3];        ///< m; centre of the tip (and of the built-in motion)
	float velocity[3];        ///< m/s; velocity of the tip (without built-in motion)
	float radius;             ///< R, m; > 0 (no default)
	float influence_radius;   ///< Ri, m; > R; 0 (default) = 2 R
	float max_rate;           ///< m^3/s; most volume removed per second, >= 0; default 5e-6 (5 ml/s)
	float draw_speed;         ///< m/s; inward speed drawn at r = R, >= 0 (0: no drawing); default 0.1
	float relaxation_time;    ///< s; time over which the inward speed reaches its target, > 0; default 0.005
	float motion_amplitude[3];///< m; built-in back-and-forth motion; default 0
	float motion_frequency;   ///< Hz; 0 (default): no built-in motion
	int32_t active;           ///< nonzero (default 1): the tool draws and removes
} hsph_suction_def;

/// Counters of one emitter since it was added.
typedef struct hsph_emitter_stats {
	uint64_t emitted_particles; ///< particles emitted
	double emitted_volume;      ///< m^3; emitted_particles x V0
	double target_volume;       ///< m^3; integral of the configured rate over the time elapsed
	double owed_volume;         ///< m^3; carried to the next layer (target - emitted - dropped); negative
	                            ///< when a layer went ahead of the rate, by at most half a layer
	double dropped_volume;      ///< m^3; owed volume given up while the disc stayed blocked (owed is
	                            ///< capped at two layers, so a blocked emitter does not burst when freed)
	uint64_t blocked_sites;     ///< lattice sites skipped because a particle was within 0.55 dx
	uint64_t last_step_particles; ///< emitted in the last step
	double rate;                ///< m^3/s; volume rate at the end of the last step
	double speed;               ///< m/s; exit speed at the end of the last step
	uint32_t layer_sites;       ///< lattice sites of one layer
	double layer_volume;        ///< m^3; layer_sites x V0
} hsph_emitter_stats;

/// Counters of one outlet or suction tool. The removal fields count the phase asked for (or all
/// phases for HSPH_ALL_PHASES); the tool fields do not depend on it.
typedef struct hsph_sink_stats {
	uint64_t removed_particles;   ///< since the sink was added
	double removed_volume;        ///< m^3; removed_particles x V0
	uint64_t last_step_particles; ///< removed in the last step
	double last_step_volume;      ///< m^3
	// Suction tools only (zero for outlets):
	double force[3];              ///< N; force of the fluid on the tool in the last step
	uint32_t drawn_particles;     ///< particles within the influence radius in the last step
	double carry_volume;          ///< m^3; unused budget carried to the next step (<= V0)
	float position[3];            ///< m; pose of the tool at the end of the last step
	float velocity[3];            ///< m/s
} hsph_sink_stats;

/// Where the fluid of one phase (or all) came from and went. Volumes are counts x V0, and the counts
/// always add up exactly: present = initial + emitted - outlet - suction - host_removed - unstable.
typedef struct hsph_volume_stats {
	uint64_t initial_particles;      ///< added by hsph_world_add_block() and hsph_world_add_particles()
	uint64_t emitted_particles;      ///< added by emitters
	uint64_t outlet_particles;       ///< removed by outlets
	uint64_t suction_particles;      ///< removed by suction tools
	uint64_t host_removed_particles; ///< removed by hsph_world_remove_particles()
	uint64_t present_particles;      ///< in the world now (counted)
	double particle_volume;          ///< V0, m^3
	double initial_volume;           ///< m^3
	double emitted_volume;           ///< m^3
	double outlet_volume;            ///< m^3
	double suction_volume;           ///< m^3
	double host_removed_volume;      ///< m^3
	double present_volume;           ///< m^3
	uint64_t unstable_particles;     ///< removed as blown up (HSPH_INSTABILITY_RECOVER)
	double unstable_volume;          ///< m^3
} hsph_volume_stats;

/// Defaults of the definitions (see the field comments).
HSPH_API void hsph_emitter_def_init(hsph_emitter_def *def, size_t struct_size);
HSPH_API void hsph_outlet_def_init(hsph_outlet_def *def, size_t struct_size);
HSPH_API void hsph_suction_def_init(hsph_suction_def *def, size_t struct_size);

/// Add an emitter (copied). @param out_id its id (may be NULL).
HSPH_API hsph_result hsph_world_add_emitter(hsph_world *world, const hsph_emitter_def *def, hsph_emitter_id *out_id);
/// Add an outlet (copied). @param out_id its id (may be NULL).
HSPH_API hsph_result hsph_world_add_outlet(hsph_world *world, const hsph_outlet_def *def, hsph_outlet_id *out_id);
/// Add a suction tool (copied). @param out_id its id (may be NULL).
HSPH_API hsph_result hsph_world_add_suction(hsph_world *world, const hsph_suction_def *def, hsph_suction_id *out_id);

/// The id of the emitter, outlet or suction tool at position `index` (0-based, in the order they were
/// added: a scene's in file order), or a zeroed id when `index` is past the last one or the world is
/// NULL: how a host finds the objects of a world it did not build itself (hsph_scene_create_world()),
/// as hsph_world_mesh_at() does for meshes. Callback-safe.
HSPH_API hsph_emitter_id hsph_world_emitter_at(const hsph_world *world, size_t index);
HSPH_API hsph_outlet_id hsph_world_outlet_at(const hsph_world *world, size_t index);
HSPH_API hsph_suction_id hsph_world_suction_at(const hsph_world *world, size_t index);

/// Pose of a suction tool at the end of the next step (m, m/s); turns its built-in motion off.
/// Callback-safe.
HSPH_API hsph_result hsph_suction_set_pose(hsph_world *world, hsph_suction_id id, const float position[3],
                                           const float velocity[3]);
/// Switch a suction tool on (nonzero) or off; an inactive tool neither draws nor removes nor earns budget.
/// Callback-safe.
HSPH_API hsph_result hsph_suction_set_active(hsph_world *world, hsph_suction_id id, int active);

/// Change an emitter's volume rate (m^3/s; the cycle mean for a pulsatile one) from the next step on.
/// Callback-safe (a plugin's Windkessel model drives a wound's bleeding rate with it).
HSPH_API hsph_result hsph_emitter_set_rate(hsph_world *world, hsph_emitter_id id, double rate);

/// Counters of an emitter. @param stats_size sizeof(hsph_emitter_stats) as the caller compiled it.
HSPH_API hsph_result hsph_emitter_get_stats(const hsph_world *world, hsph_emitter_id id, hsph_emitter_stats *stats,
                                            size_t stats_size);
/// Counters of an outlet, for one phase or HSPH_ALL_PHASES.
HSPH_API hsph_result hsph_outlet_get_stats(const hsph_world *world, hsph_outlet_id id, uint32_t phase,
                                           hsph_sink_stats *stats, size_t stats_size);
/// Counters of a suction tool, for one phase or HSPH_ALL_PHASES.
HSPH_API hsph_result hsph_suction_get_stats(const hsph_world *world, hsph_suction_id id, uint32_t phase,
                                            hsph_sink_stats *stats, size_t stats_size);

/// Volume bookkeeping of one phase, or of all of them (HSPH_ALL_PHASES).
/// @param stats_size sizeof(hsph_volume_stats) as the caller compiled it.
HSPH_API hsph_result hsph_world_get_volume_stats(const hsph_world *world, uint32_t phase,
                                                 hsph_volume_stats *stats, size_t stats_size);

HSPH_C_END

#endif
