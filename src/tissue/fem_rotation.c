// Rotations that warp the linear stiffness, per element (corotational, from the polar decomposition of
// polar.c) and per vertex (Mueller, Dorsey, McMillan, Jagnow, Cutler 2002).
#include <float.h>
#include <math.h>
#include <string.h>

#include "tissue/fem_mesh.h"
#include "tissue/fem_math.h"

void hsph__fem_element_rotations(fem_mesh *m, const double *x, double *rot)
{
	for (uint32_t t = 0; t < m->tet_count; ++t) {
		double F[9];
		hsph__fem_deformation_gradient(m, x, t, F);
		hsph__polar_rotation(F, rot + 9 * (size_t)t);
	}
}

void hsph__fem_vertex_setup(fem_mesh *m)
{
	// S_i = sum_j w_ij d0 d0^T with w = 1 / |d0|^2: every edge counts alike whatever its length.
	const fem_csr *K = &m->K;
	for (uint32_t i = 0; i < m->node_count; ++i) {
		double S[9] = { 0 };
		const double *pi = m->x0 + 3 * (size_t)i;
		for (uint32_t k = K->row[i]; k < K->row[i + 1]; ++k) {
			uint32_t j = K->col[k];
			if (j == i)
				continue;
			const double *pj = m->x0 + 3 * (size_t)j;
			double d0[3] = { pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2] };
			double w = 1.0 / v3_dot(d0, d0);
			for (int r = 0; r < 3; ++r)
				for (int c = 0; c < 3; ++c)
					S[3 * r + c] += w * d0[r] * d0[c];
		}
		// A node of a non-degenerate tet has three edges spanning space, so S is invertible.
		if (m3_inverse(S, m->vertex_sinv + 9 * (size_t)i) == 0.0)
			m3_identity(m->vertex_sinv + 9 * (size_t)i);
	}
}

void hsph__fem_vertex_rotations(fem_mesh *m, const double *x, double *rot)
{
	// Mueller 2002 take the rotation of the deformation around a vertex from its edges. We use the
	// least-squares deformation gradient of the edges, F_i = (sum_j w d d0^T) S_i^-1, which is exact
	// for every affine deformation; the edge sum alone would tilt R_i under a pure stretch of an
	// anisotropic neighbourhood.
	const fem_csr *K = &m->K;
	for (uint32_t i = 0; i < m->node_count; ++i) {
		double A[9] = { 0 }, F[9];
		const double *pi = m->x0 + 3 * (size_t)i, *qi = x + 3 * (size_t)i;
		for (uint32_t k = K->row[i]; k < K->row[i + 1]; ++k) {
			uint32_t j = K->col[k];
			if (j == i)
				continue;
			const double *pj = m->x0 + 3 * (size_t)j, *qj = x + 3 * (size_t)j;
			double d0[3] = { pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2] };
			double d[3] = { qj[0] - qi[0], qj[1] - qi[1], qj[2] - qi[2] };
			double w = 1.0 / v3_dot(d0, d0);
			for (int r = 0; r < 3; ++r)
				for (int c = 0; c < 3; ++c)
					A[3 * r + c] += w * d[r] * d0[c];
		}
		m3_mul(A, m->vertex_sinv + 9 * (size_t)i, F);
		hsph__polar_rotation(F, rot + 9 * (size_t)i);
	}
}
