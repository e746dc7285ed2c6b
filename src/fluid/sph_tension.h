// Surface tension from the colour field (paper section 3.4, eqs. 11-12; Morris 2000).
//
// Computed only when surface_tension > 0, in two steps of the force pass (sph_forces.c):
// - normals: n_i = sum_j m_j / rho_j grad W_poly6 (eq. 11 differentiated, eq. 3) and the colour
//   Laplacian, which need this step's densities (so not the density pass) and read the same
//   neighbour data as the pressure and viscosity sums: they are summed in the force pass's own
//   neighbour loop (each entry loaded once; see docs/performance.md);
// - curvature: kappa_i of the particles at the surface (|n_i| above the threshold), from the
//   divergence of the unit normal (Morris, default; it needs every neighbour's normal, so it runs
//   after the force loop) or from the Laplacian of the colour field (eq. 12 as printed, the paper
//   model). The force f = sigma kappa n is added to those particles' accelerations there.
// A closed surface has no net tension force, but the discrete one does: noise in kappa, and the
// threshold, break the exact cancellation (a resting drop drifted ~1.7 mm/s). In the default model
// the net force of a step (less its wall-normal parts, which walls legitimately hold) is removed by a
// uniform traction over the surface measure sum V |n|, applied by the integrator. With several
// separate bodies of fluid the total momentum is still exact, but the bodies may exchange the small
// residual.
#ifndef HSPH_SPH_TENSION_H
#define HSPH_SPH_TENSION_H

#include "world/world.h"

// Curvature kappa of a surface particle i (normal_len[i] above tension_threshold) from the normals and
// colour Laplacians of this step, over i's entries as neighbour_walk_next gives them (its near list
// or its whole list, neighbours.h: `fluid` entries, then `images` wall images). Reads the neighbours' x y z V from the density pass's packed records
// (particle_store.pos_vol).
float hsph__tension_curvature(const hsph_world *w, const uint32_t *list, uint32_t fluid, uint32_t images, size_t i);

// Surface-tension acceleration f / rho of particle i from its normal and curvature (force pass).
void hsph__tension_acceleration(const hsph_world *w, size_t i, float accel[3]);

// After the force pass: the traction per unit surface measure that cancels the net tension force,
// from the per-block sums the force pass left (w->tension_correction; acceleration of particle i
// gets tension_correction * V_i |n_i| / m).
void hsph__tension_momentum_correction(hsph_world *w);

#endif
