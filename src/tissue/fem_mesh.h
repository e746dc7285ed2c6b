// A tissue mesh and the FEM that moves it: warped-stiffness FEM with implicit Euler (docs/fem.md).
// Nothing here sees the world: fem.h is the tissue's one door to it (the world's meshes, their step).
//
// Files: fem.c (mesh life cycle, the public functions of mesh.h, the step driver; fem.h), fem_element.c
// (rest shape, element stiffness, strains and forces), polar.c (the polar decomposition), fem_rotation.c
// (per-element and per-vertex rotations), fem_solver.c (sparsity pattern, assembly, conjugate gradients),
// fem_factor.c (the warped Cholesky preconditioner of the conjugate gradients), mesh.c
// (generators, boundary triangles), io/mesh_tetgen.c (the TetGen reader).
//
// The state is double precision: a cantilever's tip deflection is ~1e-3 of its length and the
// stiffness matrix of soft tissue at dt = 10 ms spans ~5 decades, both too close to float's 6e-8
// for a relative CG tolerance of 1e-6 or below. The view hands out float copies (mesh.h).
#ifndef HSPH_FEM_MESH_H
#define HSPH_FEM_MESH_H

#include <stdint.h>

#include "hemosph/mesh.h"

// Sparse symmetric matrix of 3x3 blocks in CSR form; the pattern is built once per mesh, the values
// are refilled every step.
typedef struct fem_csr {
	uint32_t rows;        // block rows = nodes
	uint32_t nnz;         // blocks
	uint32_t *row;        // rows + 1 offsets into col
	uint32_t *col;        // block column of each block, ascending within a row
	uint32_t *diag;       // rows: index of the diagonal block
	double *val;          // 9 * nnz, each block row-major
} fem_csr;

// The warped preconditioner (fem_factor.c): a Cholesky factor of the system at rest over the free
// nodes, in a profile (envelope) of rows in reverse Cuthill-McKee order.
enum fem_factor_state {
	FEM_FACTOR_NONE = 0,         // not computed yet
	FEM_FACTOR_READY = 1,
	FEM_FACTOR_TOO_LARGE = 2,    // the profile would be too large: block Jacobi
	FEM_FACTOR_NOT_DEFINITE = 3, // a non-positive pivot (a degenerate mesh): block Jacobi
	FEM_FACTOR_NO_MEMORY = 4     // block Jacobi
};

// Which preconditioner the CG uses. FACTORED falls back to block Jacobi while the factor is not READY;
// the other two are for tests and comparisons.
enum fem_precond {
	FEM_PRECOND_FACTORED = 0,
	FEM_PRECOND_BLOCK_JACOBI = 1,
	FEM_PRECOND_NONE = 2
};

typedef struct fem_factor {
	int state;            // fem_factor_state
	uint32_t n;           // rows: 3 per free node
	uint32_t *order;      // free nodes in factor order (n / 3)
	uint32_t *pos;        // per node: its place in order, UINT32_MAX for a fixed node
	uint32_t *first;      // per row: first column of the profile
	size_t *start;        // n + 1: offset in val of each row (column first[row] onwards, to the diagonal)
	double *val;          // L, row by row
	double *inv_diag;     // per row: 1 / L_ii
	double *work;         // n: the permuted vector of an application
	double *node_rot;     // 9 per node: the rotations that warp the factor this step
	uint64_t count;       // factorizations so far (tests)
	// What the factor was made for: a change of any refactors it (hsph__fem_factor_due).
	double dt, lambda, mu, alpha, beta, density;
	uint8_t *fixed;       // per node: the fixed flags
} fem_factor;

// Material and solver settings of one mesh, copied and checked from an hsph_mesh_def.
typedef struct fem_params {
	double young;         // E, Pa
	double poisson;       // nu
	double density;       // kg/m^3
	double alpha;         // Rayleigh mass damping, 1/s
	double beta;          // Rayleigh stiffness damping, s
	int rotation;         // hsph_fem_rotation
	double cg_tolerance;  // relative residual
	uint32_t cg_max_iterations;
	double plastic_yield; // strain norm, 1; 0 = elastic
	double plastic_creep; // 1/s
	double plastic_max;   // strain norm, 1
	double step_interval; // s; 0: step with every world step (hsph_mesh_def.step_interval)
	double lambda, mu;    // Lame constants, Pa (derived)
} fem_params;

typedef struct fem_mesh {
	char *name;
	uint32_t node_count;
	uint32_t tet_count;
	uint32_t *tets;       // 4 per tet, positively oriented (det[x1-x0, x2-x0, x3-x0] > 0)
	fem_params params;

	// Rest shape (fem_element.c)
	double *x0;           // 3 per node, m
	double *grad;         // 12 per tet: gradients of the 4 linear shape functions at rest, 1/m (B of K = V B^T D B)
	double *vol0;         // per tet, m^3
	double *mass;         // per node, kg (lumped: a quarter of each adjacent tet's mass)
	double rest_volume;   // m^3
	double total_mass;    // kg
	double *vertex_sinv;  // 9 per node: (sum_j w d0 d0^T)^-1 over the node's edges (vertex rotations)

	// State
	double *x, *v;        // 3 per node, m and m/s
	double *f_ext;        // 3 per node, N: forces added by the host or other modules for the next step
	double *impulse;      // 3 per node, N s: f_ext times dt summed over the world steps since the last
	                      // mesh step (step_interval > 0 only)
	double pending_dt;    // s: world time since the last mesh step that impulse covers
	uint64_t step_count;  // mesh steps taken (the coupling re-places its pseudo-particles after each)
	int step_due;         // hsph__fem_step: this world step ends with a step of the mesh
	double *target;       // 3 per node, m: where each fixed node is to be at the end of the next step
	uint8_t *fixed;       // per node
	double *eps_pl;       // 6 per tet (xx yy zz xy yz zx): plastic strain, 1
	double *eps_new;      // 6 per tet: the plastic strain of the step under way
	double *rot;          // 9 per tet (element mode) or per node (vertex mode): rotations of the last step
	int rot_current;      // element mode: rot holds the rotations at x (computed after the last step)
	int rigid;            // hsph_mesh_def.rigid: every node fixed, no FEM step (fem.c, rigid_commit)
	int rigid_moving;     // rigid: its last step moved it (v is not all zero)

	// Work arrays of a step (fem_solver.c)
	fem_csr K;            // the system matrix M + dt C + dt^2 K'
	uint32_t *tet_slot;   // 16 per tet: index in K of block (a, b), a, b = 0..3
	double *rhs, *res, *dir, *aux, *zvec; // 3 per node: right-hand side and CG vectors
	double *pre;            // 9 per node: inverse of the node's 3 x 3 diagonal block (0 on fixed nodes)
	int precond;          // fem_precond; FACTORED unless a test sets another
	fem_factor factor;
	double *x_new, *v_new;
	double *force;        // 3 per node, N: elastic forces at the start of the step

	// View (float copies, updated after every step)
	float *xf, *vf, *x0f;
	uint32_t triangle_count;
	uint32_t *triangles;  // 3 per boundary triangle, counter-clockwise seen from outside

	hsph_mesh_stats stats;
} fem_mesh;

// The rotations of the mesh's mode at positions x into m->rot (nothing for NONE).
void hsph__fem_rotations(fem_mesh *m, const double *x);

// --- polar.c ---------------------------------------------------------------------------------

// The rotation R of the polar decomposition F = R S (S symmetric), always a proper rotation
// (det R = +1): for det F <= 0 it is the rotation of the SVD with the smallest singular direction
// flipped (Irving, Teran, Fedkiw 2004), so that R^T F is still symmetric. Returns det F.
double hsph__polar_rotation(const double F[9], double R[9]);

// --- fem_rotation.c ---------------------------------------------------------------------------

// Per-element rotations from each element's deformation gradient (rot: 9 per tet).
void hsph__fem_element_rotations(fem_mesh *m, const double *x, double *rot);
// Weights of the per-vertex rotations (vertex_sinv), from the rest shape and the pattern of K.
void hsph__fem_vertex_setup(fem_mesh *m);
// Per-vertex rotations (Mueller et al. 2002) from the least-squares deformation gradient of each
// node's edges (rot: 9 per node).
void hsph__fem_vertex_rotations(fem_mesh *m, const double *x, double *rot);

// --- fem_element.c ----------------------------------------------------------------------------

// Shape-function gradients and volumes of the rest shape (x0, tets; checked by the caller).
void hsph__fem_rest_shape(fem_mesh *m);
// Lame constants from E and nu; lumped masses from the density.
void hsph__fem_derive_params(fem_mesh *m);
// Deformation gradient F = sum_a x_a g_a^T of tet t at positions x.
void hsph__fem_deformation_gradient(const fem_mesh *m, const double *x, uint32_t t, double F[9]);
// Signed volume of tet t at positions x, m^3.
double hsph__fem_tet_volume(const fem_mesh *m, const double *x, uint32_t t);
// Elastic forces (N, 3 per node, overwritten) of the warped model at positions x with the rotations
// in rot (9 per tet for ELEMENT, 9 per node for VERTEX, unused for NONE): f = -(K' x + f0') of
// Mueller 2002, with the plastic strains eps_pl (6 per tet, or NULL) subtracted.
void hsph__fem_elastic_forces(const fem_mesh *m, const double *x, const double *rot, int rotation,
                             const double *eps_pl, double *f);
// Plastic strains after a step of dt (Mueller & Gross 2004): eps_new from eps_old and
// the strains at positions x with the element rotations rot (ELEMENT; NULL: computed here).
void hsph__fem_update_plasticity(const fem_mesh *m, const double *x, const double *rot, int rotation, double dt,
                                const double *eps_old, double *eps_new);
// Elastic energy of the corotated model at positions x (element polar rotations: rot, 9 per tet, or
// computed here when rot is NULL; none for NONE), J.
double hsph__fem_elastic_energy(const fem_mesh *m, const double *x, const double *rot, int rotation);

// --- fem_solver.c -----------------------------------------------------------------------------

// Sparsity pattern of the mesh (node pairs sharing a tet) and the tet -> block map. 0 or -1 (memory).
int hsph__fem_build_pattern(fem_mesh *m);
void hsph__fem_free_pattern(fem_mesh *m);
// Fill K with M (1 + dt alpha) + (dt beta + dt^2) K' for the rotations rot.
void hsph__fem_assemble(fem_mesh *m, const double *rot, int rotation, double dt);
// y = K x over all nodes.
void hsph__fem_multiply(const fem_csr *K, const double *x, double *y);
// Solve K v = rhs for the free nodes by preconditioned CG (m->precond: the warped factor, falling back to
// block Jacobi while it is not ready), v holding the start (warm) on free nodes and the prescribed
// values on fixed nodes; rot and rotation are those K was assembled with (they warp the factor). The tolerance is relative to the larger of
// the reduced right-hand side and sqrt(force_scale2) (|dt f| of the forces acting, so that a mesh
// at rest under balanced loads does not chase round-off). Returns the iterations; *residual is the
// relative residual reached.
uint32_t hsph__fem_solve(fem_mesh *m, const double *rot, int rotation, double *v, double force_scale2,
                         double *residual);

// --- fem_factor.c -----------------------------------------------------------------------------

// Whether the factor must be (re)computed for a step of dt: never computed, the fixed set or the
// material changed, or dt moved by more than 10 % from the factor's.
int hsph__fem_factor_due(const fem_mesh *m, double dt);
// Factor the rest system that K holds now (assembled with rotation NONE for dt) over the free nodes.
// 0, also when the factor is given up (too large, not definite: m->factor.state says); -1 when out of
// memory (block Jacobi then too).
int hsph__fem_factor(fem_mesh *m, double dt);
void hsph__fem_factor_free(fem_factor *f);
// The per-node rotations of the step that warp the factor, from the rotations K was assembled with.
void hsph__fem_factor_rotations(fem_mesh *m, const double *rot, int rotation);
// z = R (L L^T)^-1 R^T r on the free nodes, 0 on fixed nodes (state READY only).
void hsph__fem_factor_apply(const fem_mesh *m, int rotation, const double *r, double *z);

// --- mesh.c -----------------------------------------------------------------------------------

// Boundary faces (faces of exactly one tet), outward-oriented for positively oriented tets, in a
// fixed order. *out is malloc'ed (3 per triangle). 0; -1 when out of memory; -2 when the tets do not
// form a solid (a face shared by three tets, or two tets on the same side of a face: overlapping or
// duplicated), *bad_tet naming one of them.
int hsph__mesh_boundary(const uint32_t *tets, size_t tet_count, uint32_t **out, size_t *out_count, size_t *bad_tet);

#endif
