// Sums over the perfect cubic lattice the fluid starts on: pure functions of the kernel and the
// spacing, read by the world's derived settings and the hub's memory estimate (lattice.c).
#ifndef HSPH_LATTICE_H
#define HSPH_LATTICE_H

#include "fluid/kernels.h"

// Mass that makes a perfect cubic lattice of spacing dx sum to exactly rho0 with the density kernel.
float hsph__lattice_mass(const kernel_coeffs *k, int density_kernel, float dx, float rho0);
// Integral of the colour-field gradient magnitude across a flat face of the lattice, over the particle
// layers above the surface threshold (sph_tension.h).
float hsph__surface_band_integral(const kernel_coeffs *k, float dx, float volume, float threshold);
// Number of lattice neighbours within h, self excluded.
int hsph__lattice_neighbours(float h, float dx);

#endif
