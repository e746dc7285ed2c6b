// The warped preconditioner of the mesh's conjugate gradients (fem_solver.c): a complete Cholesky
// factor L L^T of the system matrix at rest, A0 = M (1 + dt alpha) + (dt beta + dt^2) K, over the free
// nodes, applied with the rotations of the step (Courtecuisse, Allard, Duriez, Cotin 2010,
// "Preconditioner-based contact response and application to cataract surgery", section 3):
//
//   P = R A0^-1 R^T,  R = diag(R_i), one rotation per node.
//
// The warped system matrix is R_i K_ij R_j^T block by block in vertex mode, so there P = A^-1 exactly
// and CG stops after one iteration; in element mode (A = sum_e R_e K_e R_e^T) R_i is the mean of the
// rotations of the node's elements, and P A differs from I only by the spread of the rotations around
// a node. Any orthogonal R keeps P symmetric positive definite, so CG's answer is the one it reaches
// with any other preconditioner, within the same tolerance; only the iteration count changes.
//
// The factor is computed once and reused until it no longer fits the system: the set of fixed nodes
// or the material changes, or dt moves by more than FACTOR_DT_DRIFT (a world with an adaptive step
// gives its meshes a slightly different dt at every mesh step). Storage is a profile (envelope) of
// the rows in reverse Cuthill-McKee order of the nodes (George & Liu 1981, ch. 4): on a tube or a beam
// that keeps the fill to a band a cross-section wide, the rows are dense runs that the solves stream
// through, and the code is short. A mesh whose profile would be much larger than its matrix (a thick
// 3D block of thousands of nodes) keeps the block-Jacobi preconditioner instead: there a fill-reducing
// sparse factor (nested dissection) would be the next step.
#include <math.h>
#include <string.h>

#include "tissue/fem_mesh.h"
#include "base/alloc.h"
#include "tissue/fem_math.h"

// A factor made for dt0 preconditions the matrix of dt within eigenvalues between 1 and about
// dt / dt0 (the damping term dt beta K dominates at a haptic step), so CG still gains over a digit
// per iteration at 10 %; refactoring at every few-percent change of an adaptive step would cost a
// factorization per mesh step.
#define FACTOR_DT_DRIFT 0.1
// The profile may hold this many times the scalar entries of the lower half of A (a tube: about 1.5).
// Beyond it, the two triangular solves of an iteration would cost more than the dozen matrix products
// the factor saves, and the factorization grows as the square of the profile's width.
#define FACTOR_MAX_FILL 16.0

void hsph__fem_factor_free(fem_factor *f)
{
	void *arrays[] = { f->order, f->pos, f->first, f->start, f->val, f->inv_diag, f->work, f->node_rot,
	                   f->fixed };
	for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; ++i)
		hsph__mem_free(arrays[i]);
	memset(f, 0, sizeof *f);
}

int hsph__fem_factor_due(const fem_mesh *m, double dt)
{
	const fem_factor *f = &m->factor;
	const fem_params *p = &m->params;
	if (f->state == FEM_FACTOR_NONE || f->fixed == NULL) // never made, or its arrays out of memory
		return 1;
	if (f->lambda != p->lambda || f->mu != p->mu || f->alpha != p->alpha || f->beta != p->beta ||
	    f->density != p->density || memcmp(f->fixed, m->fixed, m->node_count) != 0)
		return 1;
	// A factor given up (too large, not positive definite) is not retried at every step of a drifting dt.
	return f->state == FEM_FACTOR_READY && fabs(dt - f->dt) > FACTOR_DT_DRIFT * f->dt;
}

// Reverse Cuthill-McKee order of the free nodes (the graph of K's pattern) into f->order, and each
// free node's place in it into f->pos (UINT32_MAX for fixed nodes). Each connected part starts from a
// pseudo-peripheral node (George & Liu 1979); neighbours are taken by increasing degree, ties by
// index, so the order is a function of the mesh and the fixed set only. `queue` holds nodes.
static uint32_t rcm_order(const fem_mesh *m, fem_factor *f, uint32_t *degree, uint32_t *level)
{
	const fem_csr *K = &m->K;
	const uint32_t n = m->node_count;
	uint32_t *queue = f->order;
	for (uint32_t i = 0; i < n; ++i) {
		degree[i] = 0;
		if (m->fixed[i])
			continue;
		for (uint32_t k = K->row[i]; k < K->row[i + 1]; ++k)
			degree[i] += K->col[k] != i && !m->fixed[K->col[k]];
	}
	for (uint32_t i = 0; i < n; ++i)
		f->pos[i] = UINT32_MAX;
	uint32_t placed = 0;
	for (;;) {
		// The unplaced free node of least degree starts the next part.
		uint32_t start = UINT32_MAX;
		for (uint32_t i = 0; i < n; ++i)
			if (!m->fixed[i] && f->pos[i] == UINT32_MAX && (start == UINT32_MAX || degree[i] < degree[start]))
				start = i;
		if (start == UINT32_MAX)
			break;
		// Pseudo-peripheral node: from the last level of a breadth-first search, the node of least degree,
		// while that lengthens the search. level[] marks the search's nodes with its depth + 1.
		uint32_t depth = 0;
		for (int round = 0; round < 8; ++round) {
			uint32_t head = placed, tail = placed, last = 0;
			queue[tail++] = start;
			level[start] = 1;
			while (head < tail) {
				uint32_t i = queue[head++];
				last = level[i];
				for (uint32_t k = K->row[i]; k < K->row[i + 1]; ++k) {
					uint32_t j = K->col[k];
					if (!m->fixed[j] && level[j] == 0) {
						level[j] = level[i] + 1;
						queue[tail++] = j;
					}
				}
			}
			uint32_t next = start;
			for (uint32_t q = placed; q < tail; ++q) {
				uint32_t i = queue[q];
				if (level[i] == last && (next == start || degree[i] < degree[next]))
					next = i;
				level[i] = 0;
			}
			if (round > 0 && last <= depth)
				break;
			depth = last;
			start = next;
		}
		// Cuthill-McKee from start: each node's unplaced neighbours by increasing degree (insertion sort
		// of the few just appended).
		uint32_t head = placed, tail = placed;
		queue[tail++] = start;
		f->pos[start] = 0; // placed; the final positions are set below
		while (head < tail) {
			uint32_t i = queue[head++], first_new = tail;
			for (uint32_t k = K->row[i]; k < K->row[i + 1]; ++k) {
				uint32_t j = K->col[k];
				if (m->fixed[j] || f->pos[j] != UINT32_MAX)
					continue;
				f->pos[j] = 0;
				uint32_t q = tail++;
				while (q > first_new && (degree[queue[q - 1]] > degree[j] ||
				                         (degree[queue[q - 1]] == degree[j] && queue[q - 1] > j))) {
					queue[q] = queue[q - 1];
					--q;
				}
				queue[q] = j;
			}
		}
		placed = tail;
	}
	for (uint32_t a = 0, b = placed; a + 1 < b; ++a, --b) { // reverse
		uint32_t t = queue[a];
		queue[a] = queue[b - 1];
		queue[b - 1] = t;
	}
	for (uint32_t q = 0; q < placed; ++q)
		f->pos[queue[q]] = q;
	return placed;
}

// Give the factor up: the solve keeps block Jacobi until the system changes.
static int give_up(fem_factor *f, int state)
{
	hsph__mem_free(f->val);
	f->val = NULL;
	f->state = state;
	return state == FEM_FACTOR_NO_MEMORY ? -1 : 0;
}

int hsph__fem_factor(fem_mesh *m, double dt)
{
	fem_factor *f = &m->factor;
	const fem_csr *K = &m->K;
	const fem_params *p = &m->params;
	const uint32_t nodes = m->node_count;
	f->dt = dt;
	f->lambda = p->lambda;
	f->mu = p->mu;
	f->alpha = p->alpha;
	f->beta = p->beta;
	f->density = p->density;
	if (f->order == NULL) { // the per-node arrays, once per mesh
		f->order = hsph__mem_alloc((size_t)nodes * sizeof *f->order);
		f->pos = hsph__mem_alloc((size_t)nodes * sizeof *f->pos);
		f->first = hsph__mem_alloc(3 * (size_t)nodes * sizeof *f->first);
		f->start = hsph__mem_alloc((3 * (size_t)nodes + 1) * sizeof *f->start);
		f->inv_diag = hsph__mem_alloc(3 * (size_t)nodes * sizeof *f->inv_diag);
		f->work = hsph__mem_alloc(3 * (size_t)nodes * sizeof *f->work);
		f->node_rot = hsph__mem_alloc(9 * (size_t)nodes * sizeof *f->node_rot);
		f->fixed = hsph__mem_alloc(nodes);
		if (!f->order || !f->pos || !f->first || !f->start || !f->inv_diag || !f->work || !f->node_rot ||
		    !f->fixed) {
			hsph__fem_factor_free(f);
			f->state = FEM_FACTOR_NO_MEMORY;
			return -1;
		}
	}
	memcpy(f->fixed, m->fixed, nodes);
	// rcm_order's scratch: the degrees in first (3 per node, not filled yet) and the search levels.
	uint32_t *level = hsph__mem_calloc(nodes ? nodes : 1, sizeof *level);
	if (level == NULL)
		return give_up(f, FEM_FACTOR_NO_MEMORY);
	const uint32_t free_nodes = rcm_order(m, f, f->first, level);
	hsph__mem_free(level);
	const size_t n = 3 * (size_t)free_nodes;
	f->n = (uint32_t)n;
	// The profile: row 3q + c (node order[q], component c) starts at the first column of its node's
	// earliest neighbour in the order.
	size_t total = 0, lower = 0;
	for (uint32_t q = 0; q < free_nodes; ++q) {
		uint32_t i = f->order[q], lo = q;
		for (uint32_t k = K->row[i]; k < K->row[i + 1]; ++k) {
			uint32_t pj = f->pos[K->col[k]];
			if (pj != UINT32_MAX && pj < lo)
				lo = pj;
			lower += pj != UINT32_MAX && pj < q;
		}
		for (uint32_t c = 0; c < 3; ++c) {
			size_t r = 3 * (size_t)q + c;
			f->first[r] = 3 * lo;
			f->start[r] = total;
			total += r - 3 * (size_t)lo + 1;
		}
	}
	f->start[n] = total;
	hsph__mem_free(f->val);
	f->val = NULL;
	if ((double)total > FACTOR_MAX_FILL * (9.0 * (double)lower + 6.0 * (double)free_nodes))
		return give_up(f, FEM_FACTOR_TOO_LARGE);
	f->val = hsph__mem_calloc(total ? total : 1, sizeof *f->val);
	if (f->val == NULL)
		return give_up(f, FEM_FACTOR_NO_MEMORY);
	// Scatter the lower half of A (rows of the order) into the profile.
	for (uint32_t q = 0; q < free_nodes; ++q) {
		uint32_t i = f->order[q];
		for (uint32_t k = K->row[i]; k < K->row[i + 1]; ++k) {
			uint32_t pj = f->pos[K->col[k]];
			if (pj == UINT32_MAX || pj > q)
				continue;
			const double *B = K->val + 9 * (size_t)k;
			for (uint32_t r = 0; r < 3; ++r) {
				size_t row = 3 * (size_t)q + r;
				double *L = f->val + f->start[row]; // column first[row] onwards
				for (uint32_t c = 0; c < 3; ++c)
					if (3 * (size_t)pj + c <= row)
						L[3 * (size_t)pj + c - f->first[row]] = B[3 * r + c];
			}
		}
	}
	// Row-by-row Cholesky within the profile: L_ij = (A_ij - sum_k L_ik L_jk) / L_jj over the columns k
	// both rows hold, then L_ii = sqrt(A_ii - sum_k L_ik^2). Fill stays inside the profile.
	// Rows are indexed from their first column: Li[k - fi] is L_ik.
	for (size_t i = 0; i < n; ++i) {
		double *Li = f->val + f->start[i];
		const size_t fi = f->first[i];
		for (size_t j = fi; j < i; ++j) {
			const double *Lj = f->val + f->start[j];
			const size_t fj = f->first[j];
			double s = Li[j - fi];
			for (size_t k = fi > fj ? fi : fj; k < j; ++k)
				s -= Li[k - fi] * Lj[k - fj];
			Li[j - fi] = s * f->inv_diag[j];
		}
		double d = Li[i - fi];
		for (size_t k = fi; k < i; ++k)
			d -= Li[k - fi] * Li[k - fi];
		if (!(d > 0.0) || !isfinite(d)) // cannot happen for an SPD matrix; a degenerate mesh keeps Jacobi
			return give_up(f, FEM_FACTOR_NOT_DEFINITE);
		Li[i - fi] = sqrt(d);
		f->inv_diag[i] = 1.0 / Li[i - fi];
	}
	f->state = FEM_FACTOR_READY;
	f->count++;
	return 0;
}

// The rotation of each node that warps the factor (f->node_rot) for the rotations of the step.
// Vertex mode: the nodes' own. Element mode: the volume-weighted mean of the node's element rotations,
// made orthonormal by Gram-Schmidt on its columns (the mean of nearby rotations is a rotation to second
// order in their spread, so this is as good as its polar factor here, and cheaper).
void hsph__fem_factor_rotations(fem_mesh *m, const double *rot, int rotation)
{
	fem_factor *f = &m->factor;
	double *Rn = f->node_rot;
	if (rotation == HSPH_FEM_ROTATION_VERTEX) {
		memcpy(Rn, rot, 9 * (size_t)m->node_count * sizeof *Rn);
		return;
	}
	if (rotation != HSPH_FEM_ROTATION_ELEMENT)
		return; // none: not used
	memset(Rn, 0, 9 * (size_t)m->node_count * sizeof *Rn);
	for (uint32_t t = 0; t < m->tet_count; ++t) {
		const double *R = rot + 9 * (size_t)t, w = m->vol0[t];
		for (int a = 0; a < 4; ++a) {
			double *S = Rn + 9 * (size_t)m->tets[4 * (size_t)t + a];
			for (int k = 0; k < 9; ++k)
				S[k] += w * R[k];
		}
	}
	for (uint32_t i = 0; i < m->node_count; ++i) {
		double *S = Rn + 9 * (size_t)i; // row-major: column c is S[c], S[3 + c], S[6 + c]
		double c0[3] = { S[0], S[3], S[6] }, c1[3] = { S[1], S[4], S[7] }, c2[3];
		double n0 = sqrt(v3_dot(c0, c0));
		if (!(n0 > 0.0)) { // a node of no element
			m3_identity(S);
			continue;
		}
		for (int r = 0; r < 3; ++r)
			c0[r] /= n0;
		double d = v3_dot(c0, c1);
		for (int r = 0; r < 3; ++r)
			c1[r] -= d * c0[r];
		double n1 = sqrt(v3_dot(c1, c1));
		if (!(n1 > 0.0)) {
			m3_identity(S);
			continue;
		}
		for (int r = 0; r < 3; ++r)
			c1[r] /= n1;
		v3_cross(c0, c1, c2);
		for (int r = 0; r < 3; ++r) {
			S[3 * r] = c0[r];
			S[3 * r + 1] = c1[r];
			S[3 * r + 2] = c2[r];
		}
	}
}

void hsph__fem_factor_apply(const fem_mesh *m, int rotation, const double *r, double *z)
{
	const fem_factor *f = &m->factor;
	const uint32_t free_nodes = f->n / 3;
	const int warp = rotation != HSPH_FEM_ROTATION_NONE;
	double *y = f->work;
	// y = R^T r in the factor's order.
	for (uint32_t q = 0; q < free_nodes; ++q) {
		uint32_t i = f->order[q];
		const double *ri = r + 3 * (size_t)i;
		if (warp)
			m3_apply_t(f->node_rot + 9 * (size_t)i, ri, y + 3 * (size_t)q);
		else
			memcpy(y + 3 * (size_t)q, ri, 3 * sizeof *y);
	}
	// L y' = y: each row a dot product over its run (four sums, so that it vectorises and keeps a
	// fixed order of additions).
	const size_t n = f->n;
	for (size_t i = 0; i < n; ++i) {
		const double *Li = f->val + f->start[i], *yi = y + f->first[i]; // both from column first[i]
		const size_t len = i - f->first[i];
		size_t k = 0;
		double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
		for (; k + 4 <= len; k += 4) {
			s0 += Li[k] * yi[k];
			s1 += Li[k + 1] * yi[k + 1];
			s2 += Li[k + 2] * yi[k + 2];
			s3 += Li[k + 3] * yi[k + 3];
		}
		for (; k < len; ++k)
			s0 += Li[k] * yi[k];
		y[i] = (y[i] - ((s0 + s1) + (s2 + s3))) * f->inv_diag[i];
	}
	// L^T y'' = y': by columns of L^T, that is rows of L, from the last.
	for (size_t i = n; i-- > 0;) {
		const double *Li = f->val + f->start[i];
		double *yk = y + f->first[i];
		const size_t len = i - f->first[i];
		const double yi = y[i] * f->inv_diag[i];
		y[i] = yi;
		for (size_t k = 0; k < len; ++k)
			yk[k] -= Li[k] * yi;
	}
	// z = R y'' back on the nodes; fixed nodes take no correction.
	for (uint32_t i = 0; i < m->node_count; ++i) {
		uint32_t q = f->pos[i];
		double *zi = z + 3 * (size_t)i;
		if (q == UINT32_MAX)
			zi[0] = zi[1] = zi[2] = 0.0;
		else if (warp)
			m3_apply(f->node_rot + 9 * (size_t)i, y + 3 * (size_t)q, zi);
		else
			memcpy(zi, y + 3 * (size_t)q, 3 * sizeof *zi);
	}
}
