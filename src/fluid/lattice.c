// Sums over the perfect cubic lattice the fluid starts on (lattice.h): the particle mass that makes it
// rest at rho0, the surface-tension band of a flat face, the neighbour count. Derived settings of the
// world (world.c) and the memory estimate of the hub (hub.c) read them.
#include <math.h>

#include "hemosph/types.h"
#include "fluid/lattice.h"

float hsph__lattice_mass(const kernel_coeffs *k, int density_kernel, float dx, float rho0)
{
	int reach = (int)ceilf(k->h / dx);
	double sum = 0.0;
	for (int i = -reach; i <= reach; ++i)
		for (int j = -reach; j <= reach; ++j)
			for (int l = -reach; l <= reach; ++l) {
				float r = dx * sqrtf((float)(i * i + j * j + l * l));
				sum += density_kernel_w(k, density_kernel == HSPH_DENSITY_POLY6, r);
			}
	return (float)(rho0 / sum);
}

float hsph__surface_band_integral(const kernel_coeffs *k, float dx, float volume, float threshold)
{
	// A flat face of the lattice, normal +y: particle layer 0 at the face, layer l at depth l dx. The
	// colour-field gradient of layer l sums poly6 gradients over the sites at or below the face; the
	// band integral is the sum over the layers the surface force acts on (|n| above the threshold),
	// each a slab of thickness dx.
	int reach = (int)ceilf(k->h / dx);
	double integral = 0.0;
	for (int layer = 0; layer <= reach; ++layer) {
		double ny = 0.0;
		for (int i = -reach; i <= reach; ++i)
			for (int b = 0; b <= layer + reach; ++b)
				for (int c = -reach; c <= reach; ++c) {
					float d[3] = { -dx * (float)i, dx * (float)(b - layer), -dx * (float)c };
					float r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
					ny += (double)volume * poly6_grad_scale(k, r2) * d[1];
				}
		if (fabs(ny) > threshold)
			integral += fabs(ny) * dx;
	}
	return (float)integral;
}

float hsph__lattice_viscosity_scale(const kernel_coeffs *k, float dx, float volume)
{
	int reach = (int)ceilf(k->h / dx);
	double moment = 0.0; // sum_j V x_j^2 lap W(r_j), 1/m^2 * m^2: dimensionless; 2 in the continuum
	for (int i = -reach; i <= reach; ++i)
		for (int j = -reach; j <= reach; ++j)
			for (int l = -reach; l <= reach; ++l) {
				double x = dx * (double)i, r = dx * sqrt((double)(i * i + j * j + l * l));
				if (r < k->h)
					moment += (double)volume * x * x * (double)k->visc_lap * ((double)k->h - r);
			}
	return moment > 0.0 ? (float)(2.0 / moment) : 1.0f;
}

float hsph__lattice_viscosity_trace(const kernel_coeffs *k, float dx, float volume)
{
	int reach = (int)ceilf(k->h / dx);
	double trace = 0.0; // sum_j V r_j^2 lap W(r_j): the three axes' moments of the scale above together
	for (int i = -reach; i <= reach; ++i)
		for (int j = -reach; j <= reach; ++j)
			for (int l = -reach; l <= reach; ++l) {
				double r = dx * sqrt((double)(i * i + j * j + l * l));
				if (r < k->h)
					trace += (double)volume * r * r * (double)k->visc_lap * ((double)k->h - r);
			}
	return (float)trace;
}

int hsph__lattice_neighbours(float h, float dx)
{
	int reach = (int)ceilf(h / dx), count = 0;
	double q2 = ((double)h / dx) * ((double)h / dx);
	for (int i = -reach; i <= reach; ++i)
		for (int j = -reach; j <= reach; ++j)
			for (int l = -reach; l <= reach; ++l) {
				int n2 = i * i + j * j + l * l;
				if (n2 > 0 && n2 < q2)
					++count;
			}
	return count;
}
