// Linear tetrahedra (constant strain): rest shape, deformation gradients, warped elastic forces,
// plasticity and energy.
//
// The stiffness of tet e is K_e = V B^T D B (12 x 12). For an isotropic material its 3x3 block of
// nodes a, b is K_ab = V [lambda g_a g_b^T + mu g_b g_a^T + mu (g_a . g_b) I], g_a the gradient of
// shape function a at rest (B holds exactly these gradients). So the precomputed stiffness of an
// element is its four gradients and its volume (13 numbers instead of 78), and
// sum_b K_ab u_b = V sigma(eps) g_a with eps = sym(sum_b u_b g_b^T): the force of the warped model,
// f_a = -R sum_b K_ab (R^T x_b - x0_b), is -V R sigma(sym(R^T F) - I) g_a, because
// sum_b x_b g_b^T = F and sum_b x0_b g_b^T = I. Forces are computed in that form (no 12 x 12
// product); the system matrix is assembled from the blocks (fem_solver.c).
#include <math.h>
#include <string.h>

#include "tissue/fem_mesh.h"
#include "tissue/fem_math.h"

void hsph__fem_rest_shape(fem_mesh *m)
{
	m->rest_volume = 0.0;
	for (uint32_t t = 0; t < m->tet_count; ++t) {
		const uint32_t *n = m->tets + 4 * (size_t)t;
		const double *p0 = m->x0 + 3 * (size_t)n[0];
		double Dm[9], Di[9] = { 0 };
		for (int c = 0; c < 3; ++c) {
			const double *pc = m->x0 + 3 * (size_t)n[c + 1];
			for (int r = 0; r < 3; ++r)
				Dm[3 * r + c] = pc[r] - p0[r];
		}
		// add_mesh refuses degenerate tets, so det > 0 here; Di stays 0 (no forces) if it ever were not.
		double det = m3_inverse(Dm, Di);
		// N_a(x) = e_a^T Dm^-1 (x - x0) for a = 1..3, so grad N_a is row a - 1 of Dm^-1.
		double *g = m->grad + 12 * (size_t)t;
		for (int k = 0; k < 3; ++k) {
			g[3 + k] = Di[k];
			g[6 + k] = Di[3 + k];
			g[9 + k] = Di[6 + k];
			g[k] = -(Di[k] + Di[3 + k] + Di[6 + k]);
		}
		m->vol0[t] = det / 6.0;
		m->rest_volume += m->vol0[t];
	}
}

void hsph__fem_derive_params(fem_mesh *m)
{
	fem_params *p = &m->params;
	p->lambda = p->young * p->poisson / ((1.0 + p->poisson) * (1.0 - 2.0 * p->poisson));
	p->mu = p->young / (2.0 * (1.0 + p->poisson));
	memset(m->mass, 0, m->node_count * sizeof m->mass[0]);
	for (uint32_t t = 0; t < m->tet_count; ++t) {
		double q = 0.25 * p->density * m->vol0[t];
		for (int a = 0; a < 4; ++a)
			m->mass[m->tets[4 * (size_t)t + a]] += q;
	}
	m->total_mass = p->density * m->rest_volume;
}

void hsph__fem_deformation_gradient(const fem_mesh *m, const double *x, uint32_t t, double F[9])
{
	const uint32_t *n = m->tets + 4 * (size_t)t;
	const double *g = m->grad + 12 * (size_t)t;
	const double *q0 = x + 3 * (size_t)n[0];
	// F = sum_{a=1..3} (x_a - x_0) g_a^T (sum_a g_a = 0): differences keep the rounding of large
	// coordinates out of F.
	memset(F, 0, 9 * sizeof F[0]);
	for (int a = 1; a < 4; ++a) {
		const double *qa = x + 3 * (size_t)n[a];
		double d[3] = { qa[0] - q0[0], qa[1] - q0[1], qa[2] - q0[2] };
		for (int r = 0; r < 3; ++r)
			for (int c = 0; c < 3; ++c)
				F[3 * r + c] += d[r] * g[3 * a + c];
	}
}

double hsph__fem_tet_volume(const fem_mesh *m, const double *x, uint32_t t)
{
	const uint32_t *n = m->tets + 4 * (size_t)t;
	const double *p0 = x + 3 * (size_t)n[0], *p1 = x + 3 * (size_t)n[1];
	const double *p2 = x + 3 * (size_t)n[2], *p3 = x + 3 * (size_t)n[3];
	double a[3] = { p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2] };
	double b[3] = { p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2] };
	double c[3] = { p3[0] - p0[0], p3[1] - p0[1], p3[2] - p0[2] };
	double bc[3];
	v3_cross(b, c, bc);
	return v3_dot(a, bc) / 6.0;
}

// Small strain sym(R^T F) - I - eps_pl as a symmetric 3x3 matrix.
static void strain(const double RtF[9], const double *eps_pl, double E[9])
{
	for (int r = 0; r < 3; ++r)
		for (int c = 0; c < 3; ++c)
			E[3 * r + c] = 0.5 * (RtF[3 * r + c] + RtF[3 * c + r]) - (r == c ? 1.0 : 0.0);
	if (eps_pl) {
		E[0] -= eps_pl[0];
		E[4] -= eps_pl[1];
		E[8] -= eps_pl[2];
		E[1] -= eps_pl[3];
		E[3] -= eps_pl[3];
		E[5] -= eps_pl[4];
		E[7] -= eps_pl[4];
		E[2] -= eps_pl[5];
		E[6] -= eps_pl[5];
	}
}

// Cauchy stress of linear isotropic elasticity, sigma = lambda tr(eps) I + 2 mu eps.
static void stress(const fem_params *p, const double E[9], double S[9])
{
	double tr = p->lambda * (E[0] + E[4] + E[8]);
	for (int k = 0; k < 9; ++k)
		S[k] = 2.0 * p->mu * E[k];
	S[0] += tr;
	S[4] += tr;
	S[8] += tr;
}

static const double identity3[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };

void hsph__fem_elastic_forces(const fem_mesh *m, const double *x, const double *rot, int rotation,
                             const double *eps_pl, double *f)
{
	memset(f, 0, 3 * (size_t)m->node_count * sizeof f[0]);
	for (uint32_t t = 0; t < m->tet_count; ++t) {
		const uint32_t *n = m->tets + 4 * (size_t)t;
		const double *g = m->grad + 12 * (size_t)t;
		const double *ep = eps_pl ? eps_pl + 6 * (size_t)t : NULL;
		double V = m->vol0[t], F[9], RtF[9], E[9], S[9], s[3], r[3];
		hsph__fem_deformation_gradient(m, x, t, F);
		if (rotation == HSPH_FEM_ROTATION_VERTEX) {
			// f_a = -R_a sum_b K_ab (R_a^T x_b - x0_b): every node sees the element through its own rotation.
			for (int a = 0; a < 4; ++a) {
				const double *R = rot + 9 * (size_t)n[a];
				m3_mul_tn(R, F, RtF);
				strain(RtF, ep, E);
				stress(&m->params, E, S);
				m3_apply(S, g + 3 * a, s);
				m3_apply(R, s, r);
				double *fa = f + 3 * (size_t)n[a];
				fa[0] -= V * r[0];
				fa[1] -= V * r[1];
				fa[2] -= V * r[2];
			}
			continue;
		}
		const double *R = rotation == HSPH_FEM_ROTATION_ELEMENT ? rot + 9 * (size_t)t : identity3;
		m3_mul_tn(R, F, RtF);
		strain(RtF, ep, E);
		stress(&m->params, E, S);
		// R sigma, once for the four nodes.
		double RS[9];
		m3_mul(R, S, RS);
		for (int a = 0; a < 4; ++a) {
			m3_apply(RS, g + 3 * a, r);
			double *fa = f + 3 * (size_t)n[a];
			fa[0] -= V * r[0];
			fa[1] -= V * r[1];
			fa[2] -= V * r[2];
		}
	}
}

// Frobenius norm of a symmetric strain stored as xx yy zz xy yz zx.
static double strain_norm(const double e[6])
{
	return sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + 2.0 * (e[3] * e[3] + e[4] * e[4] + e[5] * e[5]));
}

void hsph__fem_update_plasticity(const fem_mesh *m, const double *x, const double *rot, int rotation, double dt,
                                const double *eps_old, double *eps_new)
{
	const fem_params *p = &m->params;
	// Mueller & Gross 2004: the elastic strain above the yield flows into the plastic strain at the
	// creep rate (at most all of it in one step), and the plastic strain is capped at plastic_max.
	double rate = dt * (p->plastic_creep < 1.0 / dt ? p->plastic_creep : 1.0 / dt);
	for (uint32_t t = 0; t < m->tet_count; ++t) {
		double F[9], R[9], RtF[9], E[9];
		const double *old = eps_old + 6 * (size_t)t;
		double *e = eps_new + 6 * (size_t)t;
		hsph__fem_deformation_gradient(m, x, t, F);
		if (rotation == HSPH_FEM_ROTATION_ELEMENT && rot)
			memcpy(R, rot + 9 * (size_t)t, sizeof R);
		else if (rotation == HSPH_FEM_ROTATION_NONE)
			m3_identity(R);
		else
			hsph__polar_rotation(F, R); // the element's own rotation, whatever rotates the forces
		m3_mul_tn(R, F, RtF);
		strain(RtF, old, E);
		double el[6] = { E[0], E[4], E[8], E[1], E[5], E[2] };
		memcpy(e, old, 6 * sizeof e[0]);
		if (strain_norm(el) > p->plastic_yield)
			for (int k = 0; k < 6; ++k)
				e[k] += rate * el[k];
		double n = strain_norm(e);
		if (n > p->plastic_max) {
			double s = p->plastic_max / n;
			for (int k = 0; k < 6; ++k)
				e[k] *= s;
		}
	}
}

double hsph__fem_elastic_energy(const fem_mesh *m, const double *x, const double *rot, int rotation)
{
	double sum = 0.0;
	for (uint32_t t = 0; t < m->tet_count; ++t) {
		double F[9], R[9], RtF[9], E[9], S[9];
		hsph__fem_deformation_gradient(m, x, t, F);
		if (rotation == HSPH_FEM_ROTATION_NONE)
			m3_identity(R);
		else if (rot)
			memcpy(R, rot + 9 * (size_t)t, sizeof R);
		else
			hsph__polar_rotation(F, R);
		m3_mul_tn(R, F, RtF);
		strain(RtF, m->eps_pl + 6 * (size_t)t, E);
		stress(&m->params, E, S);
		double w = 0.0;
		for (int k = 0; k < 9; ++k)
			w += E[k] * S[k];
		sum += 0.5 * m->vol0[t] * w;
	}
	return sum;
}
