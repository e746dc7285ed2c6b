/// @file mesh.h
/// @brief Deformable tissue: tetrahedral meshes simulated with warped-stiffness linear FEM
/// (Müller, Dorsey, McMillan, Jagnow, Cutler, "Stable real-time deformations", SCA 2002) and
/// implicit Euler, stepped inside hsph_world_step() after the fluid.
///
/// Units are SI. Node arrays are interleaved xyz. A mesh is identified by a hsph_mesh_id, which stays
/// valid until the world is destroyed.
#ifndef HEMOSPH_MESH_H
#define HEMOSPH_MESH_H

#include "base.h"
#include "id.h"
#include "types.h"

HSPH_C_BEGIN

/// How element rotations are removed from the linear stiffness.
typedef enum hsph_fem_rotation {
	/// Per element: R_e from the polar decomposition of the element's deformation gradient
	/// (corotational); conserves linear and angular momentum exactly.
	HSPH_FEM_ROTATION_ELEMENT = 0,
	/// Per vertex, as in Müller et al. 2002: f_i = sum_j R_i K_ij (R_i^T x_j - x0_j) with R_i from
	/// the deformation around vertex i.
	HSPH_FEM_ROTATION_VERTEX = 1,
	/// None: plain linear FEM (large rotations produce ghost forces); for comparison and tests.
	HSPH_FEM_ROTATION_NONE = 2
} hsph_fem_rotation;

/// Nodes and tetrahedra, owned by the struct (from a generator or the TetGen reader); free with
/// hsph_mesh_data_free().
typedef struct hsph_mesh_data {
	size_t node_count;
	float *nodes;             ///< 3 * node_count, m
	size_t tet_count;
	uint32_t *tets;           ///< 4 * tet_count node indices (0-based), positively oriented
} hsph_mesh_data;

/// Parameters of a tissue mesh. Initialise with hsph_mesh_def_init(&def, sizeof def). The node and
/// tet arrays are copied by hsph_world_add_mesh().
typedef struct hsph_mesh_def {
	uint32_t struct_size;     ///< sizeof(hsph_mesh_def) as the host compiled it (set by init)
	uint32_t internal_cookie; ///< set by hsph_mesh_def_init()
	const char *name;         ///< copied; used in messages and output file names ("mesh" if NULL): 1 to 64
	                          ///< ASCII letters, digits, '_' or '-', distinct within the world
	size_t node_count;
	const float *nodes;       ///< 3 * node_count rest positions, m
	size_t tet_count;
	const uint32_t *tets;     ///< 4 * tet_count node indices (0-based)
	float young;              ///< Young's modulus E, Pa; default 1e5 (soft tissue)
	float poisson;            ///< Poisson ratio nu, in [0, 0.49]; default 0.45
	float density;            ///< kg/m^3; default 1060
	float damping_mass;       ///< Rayleigh alpha, 1/s: C = alpha M + beta K; default 0.5
	float damping_stiffness;  ///< Rayleigh beta, s; default 0.01
	int32_t rotation;         ///< hsph_fem_rotation; default HSPH_FEM_ROTATION_ELEMENT, chosen from
	                          ///< measurements (cheaper, momentum-exact; see docs/fem.md)
	float cg_tolerance;       ///< relative residual of the conjugate gradients; default 1e-4
	uint32_t cg_max_iterations; ///< default 200
	float plastic_yield;      ///< strain norm above which the element flows plastically; 0 = elastic (default)
	float plastic_creep;      ///< 1/s; rate at which elastic strain above the yield becomes plastic
	float plastic_max;        ///< largest plastic strain norm (plasticity is on when all three are > 0)
	/// Ignored. It fills what was the struct's tail padding (96 bytes up to version 0.1), so that the
	/// fields after it lie beyond an older host's struct_size and take their defaults for that host,
	/// whatever its padding bytes held.
	uint32_t reserved_padding;
	/// s; 0 (default): the mesh takes a step with every world step. > 0: it steps once this much
	/// time has passed since its last step (at the first world step that reaches it), under the
	/// forces of the world steps in between averaged by their durations (the coupling's impulses
	/// on it are kept exactly); the fluid sees the mesh of its last step until then. A tissue step
	/// of ~0.5-1 ms (a haptic rate) instead of the fluid's ~50 us saves most of the FEM's time in
	/// a coupled scene (docs/fem.md, "Tissue steps longer than the fluid's").
	float step_interval;
	/// Ignored. It fills the struct's tail padding of version 1.0 (104 bytes, up to step_interval), for
	/// the same reason as reserved_padding: `rigid` lies beyond an older host's struct_size.
	uint32_t reserved_padding_2;
	/// 0 (default): deformable tissue. 1: a rigid mesh. Every node is held where it is (the
	/// `fixed` flags of hsph_mesh_get_view() are all set and hsph_mesh_fix_nodes_in_box() cannot
	/// free them) and the FEM is not run for it (its hsph_mesh_stats report 0 iterations and 0 ms);
	/// the material, damping, solver and step_interval fields are checked but unused. It still
	/// couples with the fluid like tissue: its pseudo-particles are a no-slip wall for either
	/// solver, and the fluid's force on it is summed in hsph_mesh_get_coupling_stats(). A host may
	/// still move it with hsph_mesh_move_fixed_nodes() (a kinematic body: the nodes reach their
	/// targets at the end of the next step). In a world with periodic axes only a rigid mesh may
	/// reach or span a periodic face (docs/coupling.md, "Periodic axes"). Set at
	/// hsph_world_add_mesh() only; hsph_mesh_set_parameters() ignores it.
	int32_t rigid;
} hsph_mesh_def;

/// Read-only view of a mesh, valid until the next call that changes the world.
typedef struct hsph_mesh_view {
	size_t node_count;
	const float *positions;   ///< 3 * node_count, m
	const float *velocities;  ///< 3 * node_count, m/s
	const float *rest_positions; ///< 3 * node_count, m
	const uint8_t *fixed;     ///< node_count flags: nonzero = constrained node
	size_t tet_count;
	const uint32_t *tets;     ///< 4 * tet_count
	size_t triangle_count;    ///< boundary triangles
	const uint32_t *triangles;///< 3 * triangle_count node indices, counter-clockwise seen from outside
	const char *name;
} hsph_mesh_view;

/// Statistics of the last step of one mesh.
typedef struct hsph_mesh_stats {
	uint32_t cg_iterations;   ///< conjugate-gradient iterations of the last solve
	float cg_residual;        ///< relative residual reached
	uint32_t inverted_tets;   ///< elements with negative volume after the step
	double volume;            ///< m^3, current total volume
	double rest_volume;       ///< m^3
	double kinetic_energy;    ///< J
	double elastic_energy;    ///< J, of the linear (corotated) model
	double rotation_ms;       ///< ms; rotation extraction
	double assembly_ms;       ///< ms; stiffness assembly and right-hand side
	double solve_ms;          ///< ms; conjugate gradients
} hsph_mesh_stats;

/// Parameters of the built-in box (beam) generator.
typedef struct hsph_box_mesh_params {
	float min[3], max[3];     ///< m
	uint32_t cells[3];        ///< hexahedral cells per axis, each split into 6 (or 5) tetrahedra
} hsph_box_mesh_params;

/// Parameters of the built-in tube (vessel) generator; the axis runs along +x from `origin`.
typedef struct hsph_tube_mesh_params {
	float origin[3];          ///< m; centre of the first end
	float inner_radius;       ///< m
	float wall_thickness;     ///< m
	float length;             ///< m
	uint32_t segments_around; ///< cells around the circumference
	uint32_t segments_along;  ///< cells along the axis
	uint32_t layers;          ///< cells across the wall
} hsph_tube_mesh_params;

HSPH_API void hsph_mesh_def_init(hsph_mesh_def *def, size_t struct_size);

/// Generate a box of tetrahedra.
HSPH_API hsph_result hsph_mesh_generate_box(const hsph_box_mesh_params *params, hsph_mesh_data *out,
                                            char *error, size_t error_size);
/// Generate a tube (vessel wall) of tetrahedra.
HSPH_API hsph_result hsph_mesh_generate_tube(const hsph_tube_mesh_params *params, hsph_mesh_data *out,
                                             char *error, size_t error_size);
/// The boundary of a mesh of tetrahedra: the faces that belong to one tetrahedron only, outward
/// (counter-clockwise seen from outside) for positively oriented tetrahedra, in a fixed order; the
/// same triangles hsph_mesh_get_view() gives for a mesh added from these tetrahedra. `triangles`
/// must have room for 4 * tet_count triangles (12 * tet_count indices); *triangle_count gets how
/// many there are. HSPH_ERROR_INVALID_ARGUMENT when the tetrahedra do not form a solid (a face of
/// three, or two overlapping) or name a node past node_count; the message names the tetrahedron.
HSPH_API hsph_result hsph_mesh_boundary(const hsph_mesh_data *data, uint32_t *triangles, size_t *triangle_count,
                                        char *error, size_t error_size);
/// Read TetGen `BASE.node` and `BASE.ele` (docs/fem.md lists the supported subset). Errors name the
/// file, the line and the element or node.
HSPH_API hsph_result hsph_mesh_read_tetgen(const char *base_path, hsph_mesh_data *out, char *error,
                                           size_t error_size);
/// Free the arrays of mesh data and zero it. NULL is a no-op.
HSPH_API void hsph_mesh_data_free(hsph_mesh_data *data);

/// Add a mesh to the world. Degenerate or inverted tetrahedra, out-of-range or repeated indices and
/// overlapping tetrahedra are refused (HSPH_ERROR_INVALID_ARGUMENT) with a message naming the
/// element (hsph_world_last_error()). The mesh is stepped by every hsph_world_step() after the fluid,
/// with the world's gravity; a step that inverts an element or produces a non-finite value returns
/// HSPH_ERROR_UNSTABLE naming the mesh and the element or node, and leaves every mesh as it was.
HSPH_API hsph_result hsph_world_add_mesh(hsph_world *world, const hsph_mesh_def *def, hsph_mesh_id *out_id);

/// Number of meshes, and the id of mesh `index` (0-based, in the order they were added).
HSPH_API size_t hsph_world_mesh_count(const hsph_world *world);
HSPH_API hsph_mesh_id hsph_world_mesh_at(const hsph_world *world, size_t index);

/// Constrain (fixed = 1) or free (fixed = 0) every node whose current position is inside the
/// axis-aligned box [min, max] (bounds included). A node that becomes fixed stays where it is until
/// moved with hsph_mesh_move_fixed_nodes().
/// @param out_count nodes whose flag changed (may be NULL). Callback-safe.
HSPH_API hsph_result hsph_mesh_fix_nodes_in_box(hsph_world *world, hsph_mesh_id mesh, const float min[3],
                                                const float max[3], int fixed, size_t *out_count);

/// Move fixed nodes (a host dragging tissue with a tool): positions (3 per node) of `count` nodes.
/// The nodes must be fixed; their velocity becomes (new - old) / dt of the next step. Callback-safe.
HSPH_API hsph_result hsph_mesh_move_fixed_nodes(hsph_world *world, hsph_mesh_id mesh, size_t count,
                                                const uint32_t *nodes, const float *positions);

/// Add external forces (N, 3 per node) to `count` nodes for the next step only. Callback-safe.
HSPH_API hsph_result hsph_mesh_add_node_forces(hsph_world *world, hsph_mesh_id mesh, size_t count,
                                               const uint32_t *nodes, const float *forces);

/// Change parameters of an existing mesh (young, poisson, density, damping, rotation, cg, plasticity;
/// the geometry fields of `def` are ignored). Callback-safe.
HSPH_API hsph_result hsph_mesh_set_parameters(hsph_world *world, hsph_mesh_id mesh, const hsph_mesh_def *def);

/// Read-only view of a mesh. @param view_size sizeof(hsph_mesh_view) as the caller compiled it.
HSPH_API hsph_result hsph_mesh_get_view(const hsph_world *world, hsph_mesh_id mesh, hsph_mesh_view *view,
                                        size_t view_size);

/// Statistics of the mesh's last step. @param stats_size sizeof(hsph_mesh_stats) as compiled.
HSPH_API hsph_result hsph_mesh_get_stats(const hsph_world *world, hsph_mesh_id mesh, hsph_mesh_stats *stats,
                                         size_t stats_size);

HSPH_C_END

#endif
