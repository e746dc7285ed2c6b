// 3x3 matrices (row-major, double) and 3-vectors for the FEM. Small enough to inline everywhere.
#ifndef HSPH_FEM_MATH_H
#define HSPH_FEM_MATH_H

#include <math.h>
#include <string.h>

static inline void m3_identity(double A[9])
{
	memset(A, 0, 9 * sizeof A[0]);
	A[0] = A[4] = A[8] = 1.0;
}

// C = A B (C may not alias A or B)
static inline void m3_mul(const double A[9], const double B[9], double C[9])
{
	for (int r = 0; r < 3; ++r)
		for (int c = 0; c < 3; ++c)
			C[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
}

// C = A^T B
static inline void m3_mul_tn(const double A[9], const double B[9], double C[9])
{
	for (int r = 0; r < 3; ++r)
		for (int c = 0; c < 3; ++c)
			C[3 * r + c] = A[r] * B[c] + A[3 + r] * B[3 + c] + A[6 + r] * B[6 + c];
}

// C = A B^T
static inline void m3_mul_nt(const double A[9], const double B[9], double C[9])
{
	for (int r = 0; r < 3; ++r)
		for (int c = 0; c < 3; ++c)
			C[3 * r + c] = A[3 * r] * B[3 * c] + A[3 * r + 1] * B[3 * c + 1] + A[3 * r + 2] * B[3 * c + 2];
}

// y = A x
static inline void m3_apply(const double A[9], const double x[3], double y[3])
{
	y[0] = A[0] * x[0] + A[1] * x[1] + A[2] * x[2];
	y[1] = A[3] * x[0] + A[4] * x[1] + A[5] * x[2];
	y[2] = A[6] * x[0] + A[7] * x[1] + A[8] * x[2];
}

// y = A^T x
static inline void m3_apply_t(const double A[9], const double x[3], double y[3])
{
	y[0] = A[0] * x[0] + A[3] * x[1] + A[6] * x[2];
	y[1] = A[1] * x[0] + A[4] * x[1] + A[7] * x[2];
	y[2] = A[2] * x[0] + A[5] * x[1] + A[8] * x[2];
}

static inline double m3_det(const double A[9])
{
	return A[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (A[3] * A[8] - A[5] * A[6]) +
	       A[2] * (A[3] * A[7] - A[4] * A[6]);
}

// Cofactor matrix: cof(A) = det(A) A^-T.
static inline void m3_cofactor(const double A[9], double C[9])
{
	C[0] = A[4] * A[8] - A[5] * A[7];
	C[1] = A[5] * A[6] - A[3] * A[8];
	C[2] = A[3] * A[7] - A[4] * A[6];
	C[3] = A[2] * A[7] - A[1] * A[8];
	C[4] = A[0] * A[8] - A[2] * A[6];
	C[5] = A[1] * A[6] - A[0] * A[7];
	C[6] = A[1] * A[5] - A[2] * A[4];
	C[7] = A[2] * A[3] - A[0] * A[5];
	C[8] = A[0] * A[4] - A[1] * A[3];
}

// Inverse; returns the determinant (A^-1 is not written when it is 0).
static inline double m3_inverse(const double A[9], double Ai[9])
{
	double C[9];
	m3_cofactor(A, C);
	double det = A[0] * C[0] + A[1] * C[1] + A[2] * C[2];
	if (det == 0.0)
		return 0.0;
	double s = 1.0 / det;
	for (int r = 0; r < 3; ++r)
		for (int c = 0; c < 3; ++c)
			Ai[3 * r + c] = C[3 * c + r] * s;
	return det;
}

static inline double m3_frobenius2(const double A[9])
{
	double s = 0.0;
	for (int k = 0; k < 9; ++k)
		s += A[k] * A[k];
	return s;
}

static inline double v3_dot(const double a[3], const double b[3])
{
	return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static inline void v3_cross(const double a[3], const double b[3], double c[3])
{
	c[0] = a[1] * b[2] - a[2] * b[1];
	c[1] = a[2] * b[0] - a[0] * b[2];
	c[2] = a[0] * b[1] - a[1] * b[0];
}

#endif
