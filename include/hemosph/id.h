/// @file id.h
/// @brief Typed ids of the objects a world holds: meshes, rigid tools, emitters, outlets, suction
/// tools, host-owned surfaces and plugins (after Box2D's b2BodyId and b2ShapeId).
///
/// Every kind has its own struct of the same layout, so that passing the id of one kind where another
/// is expected does not compile (a tool's id to hsph_emitter_set_rate(), say), which bare integers
/// allowed. Ids are small values: copy them, compare them field by field, keep them as long as the
/// world lives.
///
/// - `index` is 1-based: a zeroed id (`{0, 0}`, e.g. from `= {0}` or memset) is "none" and is never a
///   valid object. Objects of each kind are numbered 1, 2, 3, ... in the order they were added.
/// - `generation` is a value of the world that handed the id out: an id of another world is refused.
///
/// Every function that takes an id returns HSPH_ERROR_NOT_FOUND for a zeroed id, an index past the
/// objects of its kind, or an id of another world; one that takes a non-const world records
/// "FUNCTION: KIND id (INDEX, GENERATION) is not a KIND of this world" in hsph_world_last_error().
/// Included by types.h, so every hemosph header provides these types.
#ifndef HEMOSPH_ID_H
#define HEMOSPH_ID_H

#include "base.h"

HSPH_C_BEGIN

/// Identity of a tissue mesh (hsph_world_add_mesh(), mesh.h).
typedef struct hsph_mesh_id {
	uint32_t index;           ///< 1-based; 0 = none
	uint32_t generation;      ///< detects an id that belongs to another world
} hsph_mesh_id;

/// Identity of a rigid tool (hsph_world_add_tool(), host.h).
typedef struct hsph_tool_id {
	uint32_t index;           ///< 1-based; 0 = none
	uint32_t generation;      ///< detects an id that belongs to another world
} hsph_tool_id;

/// Identity of an emitter (hsph_world_add_emitter(), sources.h).
typedef struct hsph_emitter_id {
	uint32_t index;           ///< 1-based; 0 = none
	uint32_t generation;      ///< detects an id that belongs to another world
} hsph_emitter_id;

/// Identity of an outlet (hsph_world_add_outlet(), sources.h).
typedef struct hsph_outlet_id {
	uint32_t index;           ///< 1-based; 0 = none
	uint32_t generation;      ///< detects an id that belongs to another world
} hsph_outlet_id;

/// Identity of a suction tool (hsph_world_add_suction(), sources.h).
typedef struct hsph_suction_id {
	uint32_t index;           ///< 1-based; 0 = none
	uint32_t generation;      ///< detects an id that belongs to another world
} hsph_suction_id;

/// Identity of a host-owned triangle surface (hsph_world_add_host_surface(), host.h). Named after its
/// functions (hsph_host_surface_*): `hsph_surface` is the free-surface extraction of surface.h, an
/// unrelated object.
typedef struct hsph_host_surface_id {
	uint32_t index;           ///< 1-based; 0 = none
	uint32_t generation;      ///< detects an id that belongs to another world
} hsph_host_surface_id;

/// Identity of a plugin set up on a world (hsph_world_load_plugin(), hsph_world_add_plugin(),
/// plugin.h). Its index minus one is the plugin's position in the list hsph_world_plugin_info() reads.
typedef struct hsph_plugin_id {
	uint32_t index;           ///< 1-based; 0 = none
	uint32_t generation;      ///< detects an id that belongs to another world
} hsph_plugin_id;

HSPH_C_END

#endif
