// The implicit Euler system of a mesh (Mueller et al. 2002):
// (M + dt C + dt^2 K') v+ = M v + dt (f_el(x) + f_ext), C = alpha M + beta K',
// assembled as a block-sparse matrix and solved by conjugate gradients with the fixed nodes' velocities
// prescribed, preconditioned by the warped Cholesky factor of the system at rest (fem_factor.c), or by
// block Jacobi where there is none.
//
// K' for each rotation mode:
// - ELEMENT: K' = sum_e R_e K_e R_e^T, the exact Jacobian of the corotated force at fixed rotations;
//   symmetric positive semi-definite, so the system matrix is SPD.
// - NONE: K' = K, constant.
// - VERTEX: the 2002 force f_i = -R_i sum_j K_ij (R_i^T x_j - x0_j) has the Jacobian R_i K_ij R_i^T,
//   which is not symmetric, and CG needs a symmetric matrix. The system uses R_i K_ij R_j^T instead
//   (= R K R^T with R = diag(R_i): a congruence of K, so SPD), which differs only by R_j vs R_i for
//   neighbouring nodes; the right-hand side keeps the exact 2002 force, so a converged state is the
//   2002 equilibrium, and only the implicit damping of the step is approximate.
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tissue/fem_mesh.h"
#include "base/alloc.h"
#include "tissue/fem_math.h"

static int compare_u64(const void *a, const void *b)
{
	uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
	return (x > y) - (x < y);
}

int hsph__fem_build_pattern(fem_mesh *m)
{
	fem_csr *K = &m->K;
	size_t pairs = 16 * (size_t)m->tet_count;
	uint64_t *key = hsph__mem_alloc(pairs * sizeof *key);
	K->row = hsph__mem_calloc((size_t)m->node_count + 1, sizeof *K->row);
	K->diag = hsph__mem_alloc((size_t)m->node_count * sizeof *K->diag);
	m->tet_slot = hsph__mem_alloc(pairs * sizeof *m->tet_slot);
	if (key == NULL || K->row == NULL || K->diag == NULL || m->tet_slot == NULL) {
		hsph__mem_free(key);
		return -1;
	}
	for (uint32_t t = 0; t < m->tet_count; ++t)
		for (int a = 0; a < 4; ++a)
			for (int b = 0; b < 4; ++b)
				key[16 * (size_t)t + 4 * a + b] =
				    (uint64_t)m->tets[4 * (size_t)t + a] << 32 | m->tets[4 * (size_t)t + b];
	qsort(key, pairs, sizeof *key, compare_u64);
	size_t nnz = 0;
	for (size_t k = 0; k < pairs; ++k)
		if (k == 0 || key[k] != key[k - 1])
			key[nnz++] = key[k];
	K->rows = m->node_count;
	K->nnz = (uint32_t)nnz; // <= 16 tets, and tets < 2^28 (fem.c)
	K->col = hsph__mem_alloc(nnz * sizeof *K->col);
	K->val = hsph__mem_calloc(9 * nnz, sizeof *K->val);
	if (K->col == NULL || K->val == NULL) {
		hsph__mem_free(key);
		return -1;
	}
	for (size_t k = 0; k < nnz; ++k) {
		uint32_t i = (uint32_t)(key[k] >> 32), j = (uint32_t)key[k];
		K->col[k] = j;
		K->row[i + 1]++;
		if (i == j)
			K->diag[i] = (uint32_t)k;
	}
	for (uint32_t i = 0; i < m->node_count; ++i)
		K->row[i + 1] += K->row[i];
	hsph__mem_free(key);
	for (uint32_t t = 0; t < m->tet_count; ++t)
		for (int a = 0; a < 4; ++a) {
			uint32_t i = m->tets[4 * (size_t)t + a];
			for (int b = 0; b < 4; ++b) {
				uint32_t j = m->tets[4 * (size_t)t + b], lo = K->row[i], hi = K->row[i + 1];
				while (lo < hi) { // binary search for column j in row i
					uint32_t mid = lo + (hi - lo) / 2;
					if (K->col[mid] < j)
						lo = mid + 1;
					else
						hi = mid;
				}
				m->tet_slot[16 * (size_t)t + 4 * a + b] = lo;
			}
		}
	return 0;
}

void hsph__fem_free_pattern(fem_mesh *m)
{
	hsph__mem_free(m->K.row);
	hsph__mem_free(m->K.col);
	hsph__mem_free(m->K.diag);
	hsph__mem_free(m->K.val);
	hsph__mem_free(m->tet_slot);
	memset(&m->K, 0, sizeof m->K);
	m->tet_slot = NULL;
}

static void add_block(double *dst, const double B[9], int transpose)
{
	if (!transpose) {
		for (int k = 0; k < 9; ++k)
			dst[k] += B[k];
	} else {
		for (int r = 0; r < 3; ++r)
			for (int c = 0; c < 3; ++c)
				dst[3 * r + c] += B[3 * c + r];
	}
}

void hsph__fem_assemble(fem_mesh *m, const double *rot, int rotation, double dt)
{
	fem_csr *K = &m->K;
	const fem_params *p = &m->params;
	const double ck = dt * p->beta + dt * dt, cm = 1.0 + dt * p->alpha;
	memset(K->val, 0, 9 * (size_t)K->nnz * sizeof K->val[0]);
	for (uint32_t t = 0; t < m->tet_count; ++t) {
		const double *g = m->grad + 12 * (size_t)t;
		const uint32_t *slot = m->tet_slot + 16 * (size_t)t;
		const double s = ck * m->vol0[t], sl = s * p->lambda, sm = s * p->mu;
		if (rotation != HSPH_FEM_ROTATION_VERTEX) {
			// R K_ab R^T = V [lambda r_a r_b^T + mu r_b r_a^T + mu (g_a . g_b) I], r = R g: the rotated
			// gradients make each block a few outer products.
			double r[12];
			if (rotation == HSPH_FEM_ROTATION_ELEMENT) {
				const double *R = rot + 9 * (size_t)t;
				for (int a = 0; a < 4; ++a)
					m3_apply(R, g + 3 * a, r + 3 * a);
			} else {
				memcpy(r, g, sizeof r);
			}
			for (int a = 0; a < 4; ++a)
				for (int b = a; b < 4; ++b) {
					const double *ra = r + 3 * a, *rb = r + 3 * b;
					double B[9], d = sm * v3_dot(g + 3 * a, g + 3 * b);
					for (int i = 0; i < 3; ++i)
						for (int j = 0; j < 3; ++j)
							B[3 * i + j] = sl * ra[i] * rb[j] + sm * rb[i] * ra[j];
					B[0] += d;
					B[4] += d;
					B[8] += d;
					add_block(K->val + 9 * (size_t)slot[4 * a + b], B, 0);
					if (a != b)
						add_block(K->val + 9 * (size_t)slot[4 * b + a], B, 1);
				}
		} else {
			const uint32_t *n = m->tets + 4 * (size_t)t;
			for (int a = 0; a < 4; ++a)
				for (int b = a; b < 4; ++b) {
					const double *ga = g + 3 * a, *gb = g + 3 * b;
					double Kab[9], T[9], B[9], d = sm * v3_dot(ga, gb);
					for (int i = 0; i < 3; ++i)
						for (int j = 0; j < 3; ++j)
							Kab[3 * i + j] = sl * ga[i] * gb[j] + sm * gb[i] * ga[j];
					Kab[0] += d;
					Kab[4] += d;
					Kab[8] += d;
					// R_a K_ab R_b^T; its transpose R_b K_ba R_a^T is block (b, a).
					m3_mul(rot + 9 * (size_t)n[a], Kab, T);
					m3_mul_nt(T, rot + 9 * (size_t)n[b], B);
					add_block(K->val + 9 * (size_t)slot[4 * a + b], B, 0);
					if (a != b)
						add_block(K->val + 9 * (size_t)slot[4 * b + a], B, 1);
				}
		}
	}
	for (uint32_t i = 0; i < m->node_count; ++i) {
		double *D = K->val + 9 * (size_t)K->diag[i];
		double q = cm * m->mass[i];
		D[0] += q;
		D[4] += q;
		D[8] += q;
	}
}

void hsph__fem_multiply(const fem_csr *K, const double *x, double *y)
{
	for (uint32_t i = 0; i < K->rows; ++i) {
		double s0 = 0.0, s1 = 0.0, s2 = 0.0;
		for (uint32_t k = K->row[i]; k < K->row[i + 1]; ++k) {
			const double *B = K->val + 9 * (size_t)k, *xj = x + 3 * (size_t)K->col[k];
			s0 += B[0] * xj[0] + B[1] * xj[1] + B[2] * xj[2];
			s1 += B[3] * xj[0] + B[4] * xj[1] + B[5] * xj[2];
			s2 += B[6] * xj[0] + B[7] * xj[1] + B[8] * xj[2];
		}
		y[3 * (size_t)i] = s0;
		y[3 * (size_t)i + 1] = s1;
		y[3 * (size_t)i + 2] = s2;
	}
}

static double dot(const double *a, const double *b, size_t n)
{
	double s = 0.0;
	for (size_t k = 0; k < n; ++k)
		s += a[k] * b[k];
	return s;
}

// The inverse of a symmetric 3 x 3 block (by cofactors), or zeros for a fixed node or a singular
// block (which then drops out of the preconditioner, as a zero diagonal would).
static void invert_block(const double *D, int fixed, double *inv)
{
	double c00 = D[4] * D[8] - D[5] * D[7], c01 = D[5] * D[6] - D[3] * D[8], c02 = D[3] * D[7] - D[4] * D[6];
	double det = D[0] * c00 + D[1] * c01 + D[2] * c02;
	if (fixed || !(det > 0.0) || !isfinite(det)) {
		for (int k = 0; k < 9; ++k)
			inv[k] = 0.0;
		return;
	}
	double s = 1.0 / det;
	inv[0] = c00 * s;
	inv[1] = (D[2] * D[7] - D[1] * D[8]) * s;
	inv[2] = (D[1] * D[5] - D[2] * D[4]) * s;
	inv[3] = c01 * s;
	inv[4] = (D[0] * D[8] - D[2] * D[6]) * s;
	inv[5] = (D[2] * D[3] - D[0] * D[5]) * s;
	inv[6] = c02 * s;
	inv[7] = (D[1] * D[6] - D[0] * D[7]) * s;
	inv[8] = (D[0] * D[4] - D[1] * D[3]) * s;
}

// z = P r, node by node.
static void apply_blocks(const double *pre, const double *r, double *z, size_t nodes)
{
	for (size_t i = 0; i < nodes; ++i) {
		const double *P = pre + 9 * i, *ri = r + 3 * i;
		double *zi = z + 3 * i;
		zi[0] = P[0] * ri[0] + P[1] * ri[1] + P[2] * ri[2];
		zi[1] = P[3] * ri[0] + P[4] * ri[1] + P[5] * ri[2];
		zi[2] = P[6] * ri[0] + P[7] * ri[1] + P[8] * ri[2];
	}
}

// z = P r for the preconditioner of the solve (fixed nodes: 0). The factor's rotations are computed at
// its first application, so that a solve that is done at its warm start skips them.
typedef struct precond {
	fem_mesh *m;
	const double *rot;
	int rotation, kind, rotated;
} precond;

static void precondition(precond *pc, const double *r, double *z)
{
	fem_mesh *m = pc->m;
	if (pc->kind == FEM_PRECOND_FACTORED) {
		if (!pc->rotated)
			hsph__fem_factor_rotations(m, pc->rot, pc->rotation);
		pc->rotated = 1;
		hsph__fem_factor_apply(m, pc->rotation, r, z);
	} else if (pc->kind == FEM_PRECOND_BLOCK_JACOBI) {
		apply_blocks(m->pre, r, z, m->node_count);
	} else {
		memcpy(z, r, 3 * (size_t)m->node_count * sizeof *z); // r is 0 on fixed nodes
	}
}

uint32_t hsph__fem_solve(fem_mesh *m, const double *rot, int rotation, double *v, double force_scale2,
                         double *residual)
{
	const fem_csr *K = &m->K;
	const size_t n = 3 * (size_t)m->node_count;
	double *b = m->rhs, *r = m->res, *p = m->dir, *q = m->aux, *z = m->zvec;
	const fem_params *par = &m->params;
	int moving_fixed = 0;
	precond pc = { m, rot, rotation, m->precond, 0 };
	if (pc.kind == FEM_PRECOND_FACTORED && m->factor.state != FEM_FACTOR_READY)
		pc.kind = FEM_PRECOND_BLOCK_JACOBI;
	// Block Jacobi: the inverse of each node's 3 x 3 diagonal block, 0 on fixed nodes (applying it also
	// removes them from the system). At a haptic step (1 ms) the stiffness damping dt beta K outweighs
	// the mass by far, and it left the CG of scenes/vessel_flow.ini at ~120 iterations per step, where
	// the warped factor takes a few.
	for (uint32_t i = 0; i < m->node_count; ++i) {
		if (pc.kind == FEM_PRECOND_BLOCK_JACOBI)
			invert_block(K->val + 9 * (size_t)K->diag[i], m->fixed[i], m->pre + 9 * (size_t)i);
		if (m->fixed[i] && (v[3 * (size_t)i] != 0.0 || v[3 * (size_t)i + 1] != 0.0 || v[3 * (size_t)i + 2] != 0.0))
			moving_fixed = 1;
	}
	// Scale of the reduced right-hand side b_f - K_fc v_c, which the tolerance is relative to.
	double ref2 = 0.0;
	if (moving_fixed) {
		for (size_t k = 0; k < n; ++k)
			z[k] = m->fixed[k / 3] ? v[k] : 0.0;
		hsph__fem_multiply(K, z, q);
		for (size_t k = 0; k < n; ++k)
			if (!m->fixed[k / 3])
				ref2 += (b[k] - q[k]) * (b[k] - q[k]);
	} else {
		for (size_t k = 0; k < n; ++k)
			if (!m->fixed[k / 3])
				ref2 += b[k] * b[k];
	}
	if (force_scale2 > ref2)
		ref2 = force_scale2;
	if (ref2 == 0.0) { // nothing moves the free nodes: v = 0 exactly
		for (size_t k = 0; k < n; ++k)
			if (!m->fixed[k / 3])
				v[k] = 0.0;
		*residual = 0.0;
		return 0;
	}
	const double tol2 = par->cg_tolerance * par->cg_tolerance * ref2;
	hsph__fem_multiply(K, v, q);
	for (size_t k = 0; k < n; ++k)
		r[k] = m->fixed[k / 3] ? 0.0 : b[k] - q[k];
	double rr = dot(r, r, n);
	uint32_t it = 0;
	if (rr > tol2) {
		precondition(&pc, r, z);
		for (size_t k = 0; k < n; ++k)
			p[k] = z[k];
		double rz = dot(r, z, n);
		while (it < par->cg_max_iterations) {
			++it;
			hsph__fem_multiply(K, p, q);
			for (size_t k = 0; k < n; ++k)
				if (m->fixed[k / 3])
					q[k] = 0.0;
			double pq = dot(p, q, n);
			if (!(pq > 0.0)) // breakdown (or NaN): keep what we have; the caller checks the result
				break;
			double alpha = rz / pq;
			for (size_t k = 0; k < n; ++k) {
				v[k] += alpha * p[k];
				r[k] -= alpha * q[k];
			}
			rr = dot(r, r, n);
			if (!(rr > tol2))
				break;
			precondition(&pc, r, z);
			double rz_new = dot(r, z, n), beta = rz_new / rz;
			rz = rz_new;
			for (size_t k = 0; k < n; ++k)
				p[k] = z[k] + beta * p[k];
		}
	}
	*residual = sqrt(rr / ref2);
	return it;
}
