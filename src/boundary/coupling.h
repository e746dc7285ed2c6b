// Fluid–tissue coupling (include/hemosph/coupling.h, docs/coupling.md): pseudo-particles on the
// boundary triangles of the meshes, found as neighbours of the fluid every step, with forces applied
// equal and opposite to the fluid particles and (through barycentric weights) to the mesh nodes.
//
// In a step (world.c): hsph__coupling_prepare after the neighbour lists (pseudo-particle positions,
// fluid–pseudo pairs, their share of the fluid density), the density pass adds that share
// (particle field wall_delta), hsph__coupling_forces after the force pass, then the FEM step consumes
// the node forces. Everything is computed per pair in a fixed order: deterministic for any thread
// count.
//
// The files, one job each: coupling.c (settings, wounds, the API of hemosph/coupling.h, the state's
// life cycle), coupling_sampling.c (the pseudo-particles on the surfaces: sampling, build, placement),
// coupling_search.c (the pair search with its own grid: hsph__coupling_prepare), coupling_forces.c
// (the pair forces and their reduction onto the nodes: hsph__coupling_forces), host_surfaces.c (the
// host-owned surfaces of hemosph/host.h). The state they share is in coupling_internal.h.
#ifndef HSPH_COUPLING_H
#define HSPH_COUPLING_H

#include "world/world.h"

// Build (when meshes or settings changed) and place the pseudo-particles, find the pairs and fill
// ps->wall_delta. Sets w->coupling_density when the density pass must add wall_delta.
hsph_result hsph__coupling_prepare(hsph_world *w);

// Forces of the pairs on the fluid (added to a) and on the meshes (added to their f_ext). Raises
// *a_max to the largest acceleration of a coupled particle (the adaptive step sees the wall).
hsph_result hsph__coupling_forces(hsph_world *w, float *a_max);

// dfsph, after the constant-density solve and before the drift: the contact constraint
// (coupling_contact.c) on the velocities v*, its impulses added to w->boundary.force. Returns how
// many particles it stopped.
uint32_t hsph__coupling_contact(hsph_world *w, double dt);

// dfsph, after the drift: the pressure forces of the solves on the fluid
// (w->boundary.force, fluid/dfsph.c) applied equal and opposite to the pseudo-particles and through
// them to the nodes, added to the step's coupling statistics.
hsph_result hsph__coupling_pressure_reaction(hsph_world *w);

void hsph__coupling_destroy(hsph_world *w);

#endif
