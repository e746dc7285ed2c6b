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
// The factor that makes eq. 10's viscous sum, nu sum_j V_j (v_j - v_i) lap W_visc (eq. 16) with the
// calibrated volume V of every particle, give the Laplacian of a smooth field exactly on the lattice:
// 2 / sum_j V x_j^2 lap W(r_j) (for v = x^2, lap v = 2). 1.25 at h = 2 dx with the spiky density
// kernel's calibrated mass (V = dx^3 / 1.236, and the sum with dx^3 would be 0.988 of the continuum's).
float hsph__lattice_viscosity_scale(const kernel_coeffs *k, float dx, float volume);
// The trace of the same second moment, sum_j V r_j^2 lap W(r_j) (6 in the continuum; 3 times the
// moment above on the cubic lattice): what the per-particle correction (sph_density.c) compares each
// particle's own neighbourhood with.
float hsph__lattice_viscosity_trace(const kernel_coeffs *k, float dx, float volume);
// Number of lattice neighbours within h, self excluded.
int hsph__lattice_neighbours(float h, float dx);

#endif
