/// @file coupling.h
/// @brief Fluid–tissue coupling (paper section 3.6): pseudo-particles on the boundary triangles of
/// every tissue mesh interact with the fluid through a Lennard-Jones-like force (no penetration plus
/// adhesion), a mirrored-pressure force and wall friction; every force on a fluid particle is returned,
/// equal and opposite, to the mesh nodes. docs/coupling.md gives the force laws.
///
/// Every mesh of a world couples with the default settings unless hsph_mesh_set_coupling() turns it
/// off or changes them.
#ifndef HEMOSPH_COUPLING_H
#define HEMOSPH_COUPLING_H

#include "base.h"
#include "mesh.h"
#include "types.h"

HSPH_C_BEGIN

/// Coupling settings of one mesh. Initialise with hsph_coupling_def_init(&def, sizeof def).
typedef struct hsph_coupling_def {
	uint32_t struct_size;     ///< sizeof(hsph_coupling_def) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_coupling_def_init()
	int32_t enabled;          ///< 1 (default): the mesh interacts with the fluid
	float pseudo_spacing;     ///< pseudo-particle spacing on the triangles, in fluid spacings; default 0.7
	float repulsion;          ///< strength D of the short-range repulsion, in units of k = c^2; default 0.5
	float adhesion;           ///< strength of the attraction beyond r0, as a fraction of D; default 0.05 (0: none)
	float friction;           ///< wall viscosity, as a multiple of the fluid's; default 1 (0: free slip)
	int32_t wall_density;     ///< 1 (default): pseudo-particles count in the fluid density and push with
	                          ///< the mirrored pressure, so pressure does not drop at the wall
} hsph_coupling_def;

/// What the coupling of one mesh did in the last step.
typedef struct hsph_coupling_stats {
	uint32_t pseudo_particles;   ///< on the mesh's boundary triangles
	uint32_t active;             ///< of those, not switched off by a wound
	uint32_t pairs;              ///< fluid–pseudo pairs within reach
	double force[3];             ///< N; total force of the fluid on the mesh
	double fluid_force[3];       ///< N; total force of the mesh on the fluid (= -force)
} hsph_coupling_stats;

HSPH_API void hsph_coupling_def_init(hsph_coupling_def *def, size_t struct_size);

/// Change the coupling of a mesh (takes effect at the next step).
HSPH_API hsph_result hsph_mesh_set_coupling(hsph_world *world, hsph_mesh_id mesh, const hsph_coupling_def *def);

/// Open a wound: switch the coupling off for the pseudo-particles whose rest position lies in the box
/// [min, max], so that fluid passes through the wall there. @param out_count pseudo-particles switched off.
HSPH_API hsph_result hsph_mesh_open_wound(hsph_world *world, hsph_mesh_id mesh, const float min[3],
                                          const float max[3], size_t *out_count);

/// Statistics of the mesh's coupling in the last step. @param stats_size sizeof(hsph_coupling_stats).
HSPH_API hsph_result hsph_mesh_get_coupling_stats(const hsph_world *world, hsph_mesh_id mesh,
                                                  hsph_coupling_stats *stats, size_t stats_size);

HSPH_C_END

#endif
