// Smoothing kernels of Müller, Schirm & Teschner (eqs. 13-16), with h the radius of support.
// Everything here is static inline: the kernels sit in the innermost loops.
#ifndef HSPH_KERNELS_H
#define HSPH_KERNELS_H

#include <math.h>

#include "base/simd.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

// Normalisation constants depend only on h; computed once per world so the hot loops multiply.
typedef struct kernel_coeffs {
	float h;          // support radius, m
	float h2;         // h^2
	float poly6;      // 315 / (64 pi h^9)                 eq. 13
	float poly6_grad; // -945 / (32 pi h^9)                gradient of eq. 13 (times the vector r)
	float spiky;      // 15 / (pi h^6)                     eq. 14
	float spiky_grad; // -45 / (pi h^6)                    dW/dr of eq. 14
	float visc;       // 15 / (2 pi h^3)                   eq. 15
	float visc_lap;   // 45 / (pi h^6)                     eq. 16
} kernel_coeffs;

static inline kernel_coeffs kernel_coeffs_make(double h)
{
	kernel_coeffs k;
	double h3 = h * h * h, h6 = h3 * h3, h9 = h6 * h3;
	k.h = (float)h;
	k.h2 = (float)(h * h);
	k.poly6 = (float)(315.0 / (64.0 * M_PI * h9));
	k.poly6_grad = (float)(-945.0 / (32.0 * M_PI * h9));
	k.spiky = (float)(15.0 / (M_PI * h6));
	k.spiky_grad = (float)(-45.0 / (M_PI * h6));
	k.visc = (float)(15.0 / (2.0 * M_PI * h3));
	k.visc_lap = (float)(45.0 / (M_PI * h6));
	return k;
}

// Poly6 (eq. 13) from the squared distance: no square root needed.
static inline float poly6_w(const kernel_coeffs *k, float r2)
{
	float d = k->h2 - r2;
	return d > 0.0f ? k->poly6 * d * d * d : 0.0f;
}

// Gradient of poly6 is this scalar times the vector r_i - r_j.
static inline float poly6_grad_scale(const kernel_coeffs *k, float r2)
{
	float d = k->h2 - r2;
	return d > 0.0f ? k->poly6_grad * d * d : 0.0f;
}

// Laplacian of poly6: -945 / (32 pi h^9) (h^2 - r^2) (3 h^2 - 7 r^2).
static inline float poly6_lap(const kernel_coeffs *k, float r2)
{
	float d = k->h2 - r2;
	return d > 0.0f ? k->poly6_grad * d * (3.0f * k->h2 - 7.0f * r2) : 0.0f;
}

// Spiky (eq. 14).
static inline float spiky_w(const kernel_coeffs *k, float r)
{
	float d = k->h - r;
	return d > 0.0f ? k->spiky * d * d * d : 0.0f;
}

// dW/dr of spiky: -45 / (pi h^6) (h - r)^2, non-zero at r = 0 (the repulsion the paper wants).
static inline float spiky_dwdr(const kernel_coeffs *k, float r)
{
	float d = k->h - r;
	return d > 0.0f ? k->spiky_grad * d * d : 0.0f;
}

// Viscosity kernel (eq. 15); only its Laplacian is used in the force, the value is for the tests.
static inline float visc_w(const kernel_coeffs *k, float r)
{
	if (r <= 0.0f || r >= k->h)
		return 0.0f;
	float q = r / k->h;
	return k->visc * (-0.5f * q * q * q + q * q + 0.5f / q - 1.0f);
}

// The kernel of the density sum (eq. 2): spiky by default, poly6 in paper mode (hsph_density_kernel).
static inline float density_kernel_w(const kernel_coeffs *k, int poly6, float r)
{
	return poly6 ? poly6_w(k, r * r) : spiky_w(k, r);
}

// density_kernel_w of four pairs (simd.h) at squared distances r2 and distances r = sqrt(r2); 0
// beyond h, and for a NaN distance.
static inline f4 density_kernel_w4(const kernel_coeffs *k, int poly6, f4 r2, f4 r)
{
	const f4 zero = f4_zero();
	f4 base = poly6 ? f4_max(f4_sub(f4_set1(k->h2), r2), zero) : f4_max(f4_sub(f4_set1(k->h), r), zero);
	f4 w = f4_mul(f4_set1(poly6 ? k->poly6 : k->spiky), base);
	return f4_mul(f4_mul(w, base), base);
}

// Laplacian of the viscosity kernel (eq. 16): positive everywhere inside the support.
static inline float visc_lap(const kernel_coeffs *k, float r)
{
	float d = k->h - r;
	return d > 0.0f ? k->visc_lap * d : 0.0f;
}

#endif
