// The polar decomposition F = R S of a 3x3 matrix (R a proper rotation), which the element's forces
// and strains (fem_element.c) and the rotations that warp the stiffness (fem_rotation.c) both take.
#include <float.h>
#include <math.h>
#include <string.h>

#include "tissue/fem_mesh.h"
#include "tissue/fem_math.h"

// Scaled Newton iteration for the orthogonal polar factor (Higham 1986, "Computing the polar
// decomposition with applications", with its Frobenius-norm scaling):
// X_{k+1} = (g X_k + X_k^-T / g) / 2, g = sqrt(|X^-1|_F / |X|_F). For det F > 0 every iterate has a
// positive determinant, so the limit is the proper rotation. The error squares each iteration once
// unscaled; a strain of 1 % needs three iterations. Returns 0 if it did not converge.
static int polar_newton(const double F[9], double det, double R[9])
{
	double X[9], C[9], Y[9];
	memcpy(X, F, sizeof X);
	int scale = 1;
	for (int it = 0; it < 32; ++it) {
		if (!(det > 0.0))
			return 0;
		m3_cofactor(X, C); // det(X) X^-T
		double g = 1.0;
		if (scale) {
			double n = m3_frobenius2(X), ni = m3_frobenius2(C) / (det * det);
			g = sqrt(sqrt(ni / n));
		}
		double a = 0.5 * g, b = 0.5 / (g * det), diff = 0.0;
		for (int k = 0; k < 9; ++k) {
			Y[k] = a * X[k] + b * C[k];
			diff += (Y[k] - X[k]) * (Y[k] - X[k]);
		}
		memcpy(X, Y, sizeof X);
		// Scaling speeds up the start; near convergence it only perturbs the quadratic phase.
		if (diff < 1e-4)
			scale = 0;
		// |X_{k+1} - X_k| estimates the error of X_k; the error of X_{k+1} is about its square / 2.
		if (diff < 1e-16) {
			memcpy(R, X, sizeof X);
			return 1;
		}
		det = m3_det(X);
	}
	return 0;
}

// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations (Numerical Recipes'
// `jacobi` scheme, written for 3x3): S = V diag(lam) V^T, lam descending, det V = +1.
static void symmetric_eigen(const double S_in[9], double V[9], double lam[3])
{
	double S[9];
	memcpy(S, S_in, sizeof S);
	m3_identity(V);
	static const int pairs[3][2] = { { 0, 1 }, { 0, 2 }, { 1, 2 } };
	for (int sweep = 0; sweep < 50; ++sweep) {
		double off = S[1] * S[1] + S[2] * S[2] + S[5] * S[5];
		double diag = S[0] * S[0] + S[4] * S[4] + S[8] * S[8];
		if (off <= 1e-32 * diag || off == 0.0)
			break;
		for (int k = 0; k < 3; ++k) {
			int p = pairs[k][0], q = pairs[k][1];
			double apq = S[3 * p + q];
			if (apq == 0.0)
				continue;
			double theta = (S[3 * q + q] - S[3 * p + p]) / (2.0 * apq);
			double t = fabs(theta) > 1e150 ? 0.5 / theta
			                               : (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
			double c = 1.0 / sqrt(t * t + 1.0), s = t * c;
			// S <- J^T S J, V <- V J with J = identity but J_pp = J_qq = c, J_pq = s, J_qp = -s.
			double J[9], T[9];
			m3_identity(J);
			J[3 * p + p] = c;
			J[3 * q + q] = c;
			J[3 * p + q] = s;
			J[3 * q + p] = -s;
			m3_mul_tn(J, S, T);
			m3_mul(T, J, S);
			S[3 * p + q] = S[3 * q + p] = 0.0;
			m3_mul(V, J, T);
			memcpy(V, T, sizeof T);
		}
	}
	lam[0] = S[0];
	lam[1] = S[4];
	lam[2] = S[8];
	// Sort descending, swapping columns of V (each swap flips det V; fixed below).
	for (int i = 0; i < 2; ++i)
		for (int j = i + 1; j < 3; ++j)
			if (lam[j] > lam[i]) {
				double t = lam[i];
				lam[i] = lam[j];
				lam[j] = t;
				for (int r = 0; r < 3; ++r) {
					t = V[3 * r + i];
					V[3 * r + i] = V[3 * r + j];
					V[3 * r + j] = t;
				}
			}
	if (m3_det(V) < 0.0)
		for (int r = 0; r < 3; ++r)
			V[3 * r + 2] = -V[3 * r + 2];
}

// Any unit vector orthogonal to the unit vector a.
static void any_orthogonal(const double a[3], double out[3])
{
	// Cross with the axis a is least aligned with.
	double e[3] = { 0.0, 0.0, 0.0 };
	int k = fabs(a[0]) <= fabs(a[1]) && fabs(a[0]) <= fabs(a[2]) ? 0 : fabs(a[1]) <= fabs(a[2]) ? 1 : 2;
	e[k] = 1.0;
	v3_cross(a, e, out);
	double n = sqrt(v3_dot(out, out));
	for (int i = 0; i < 3; ++i)
		out[i] /= n;
}

// The robust path: SVD F = U diag(s) V^T from the eigenvectors V of F^T F. U's first two columns
// are F v / |F v| (Gram-Schmidt for accuracy, any orthogonal vector where F has lost that rank),
// the third is u0 x u1, so det U = +1: for det F > 0 this is F's own third singular vector, for
// det F <= 0 it is the flipped one, and R = U V^T is the closest proper rotation in both cases.
static void polar_svd(const double F[9], double R[9])
{
	double S[9], V[9], lam[3];
	m3_mul_tn(F, F, S);
	symmetric_eigen(S, V, lam);
	double scale = lam[0] > 0.0 ? sqrt(lam[0]) : 0.0;
	if (!(scale > 0.0) || !isfinite(scale)) {
		m3_identity(R);
		return;
	}
	double v0[3] = { V[0], V[3], V[6] }, v1[3] = { V[1], V[4], V[7] };
	double u0[3], u1[3], u2[3];
	m3_apply(F, v0, u0);
	double n0 = sqrt(v3_dot(u0, u0));
	for (int i = 0; i < 3; ++i)
		u0[i] /= n0;
	m3_apply(F, v1, u1);
	double d = v3_dot(u0, u1);
	for (int i = 0; i < 3; ++i)
		u1[i] -= d * u0[i];
	double n1 = sqrt(v3_dot(u1, u1));
	if (n1 > 1e-12 * scale) {
		for (int i = 0; i < 3; ++i)
			u1[i] /= n1;
	} else {
		any_orthogonal(u0, u1);
	}
	v3_cross(u0, u1, u2);
	double U[9] = { u0[0], u1[0], u2[0], u0[1], u1[1], u2[1], u0[2], u1[2], u2[2] };
	m3_mul_nt(U, V, R);
}

double hsph__polar_rotation(const double F[9], double R[9])
{
	double det = m3_det(F);
	double n = sqrt(m3_frobenius2(F) / 3.0); // 1 for a rotation
	// Newton where F is well away from singular (a well-shaped element at any realistic strain);
	// the SVD path for flattened, degenerate and inverted F.
	if (det > 1e-8 * n * n * n && polar_newton(F, det, R))
		return det;
	polar_svd(F, R);
	return det;
}
