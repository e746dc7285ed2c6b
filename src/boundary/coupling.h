// Fluid–tissue coupling (include/hemosph/coupling.h, docs/coupling.md): pseudo-particles on the
// boundary triangles of the meshes, found as neighbours of the fluid every step, with forces applied
// equal and opposite to the fluid particles and (through barycentric weights) to the mesh nodes.
//
// In a step (world.c): hsph__coupling_prepare after the neighbour lists (pseudo-particle positions,
// fluid–pseudo pairs, their share of the fluid density), the density pass adds that share
// (particle field wall_delta), hsph__coupling_forces after the force pass, then the FEM step consumes
// the node forces. Everything is computed per pair in a fixed order: deterministic for any thread
// count.
#ifndef HSPH_COUPLING_H
#define HSPH_COUPLING_H

#include "world/world.h"

// Build (when meshes or settings changed) and place the pseudo-particles, find the pairs and fill
// ps->wall_delta. Sets w->coupling_density when the density pass must add wall_delta.
hsph_result hsph__coupling_prepare(hsph_world *w);

// Forces of the pairs on the fluid (added to a) and on the meshes (added to their f_ext). Raises
// *a_max to the largest acceleration of a coupled particle (the adaptive step sees the wall).
hsph_result hsph__coupling_forces(hsph_world *w, float *a_max);

void hsph__coupling_destroy(hsph_world *w);

// For the tests of the pair cache: the fluid-pseudo pairs within h, counted by brute force over every
// active pseudo-particle and fluid particle at their current positions; *listed gets the pairs of the
// last hsph__coupling_prepare() and *searched how many fluid particles it searched again (the others
// kept their skin lists).
size_t hsph__coupling_count_pairs_brute(const hsph_world *w, size_t *listed, size_t *searched);

// For the tests of the fallback: with `on`, the pairs are found from each pseudo-particle through the
// fluid's grid, as when the domain is too large for the coupling's cell table.
void hsph__coupling_force_fallback(hsph_world *w, int on);

// Wall density per unit pseudo-particle area, 1/m^2: a pseudo-particle of area A stands for A g fluid
// particles. Calibrated so that the first layer of a lattice half a spacing from a flat wall of
// pseudo-particles at spacing `pseudo_spacing` has exactly the rest density.
double hsph__coupling_wall_density_per_area(const sph_settings *s, float pseudo_spacing);

#endif
