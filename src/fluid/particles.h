// Struct-of-arrays particle storage. The arrays are permuted into cell order every step (grid.c),
// so a particle is followed by its `id`, never by its index.
#ifndef HSPH_PARTICLES_H
#define HSPH_PARTICLES_H

#include <stddef.h>
#include <stdint.h>

enum particle_flag {
	// Added (or given a velocity) since the last step: its velocity is v_n itself, not a half step.
	PARTICLE_FRESH = 1u << 0
};

#define PARTICLE_MAX_ATTRIBUTES 16

typedef struct particle_store {
	size_t count;
	size_t capacity;

	// State carried from step to step: permuted with the sort.
	float *x, *y, *z;       // position at the current time, m
	float *vx, *vy, *vz;    // velocity at the current time (predicted at the end of a step), m/s
	float *vhx, *vhy, *vhz; // leap-frog half-step velocity v_{n-1/2}, m/s
	uint32_t *id;
	uint8_t *flags;
	uint8_t *phase;         // liquid (sph_settings.phase_*), 0 = the world's fluid
	float *mu;              // dynamic viscosity, Pa s: the phase's, unless a plugin changes it
	uint32_t *origin;       // index at the coupling's last pair search (coupling.c), carried through
	                        // every permutation since; UINT32_MAX for a particle added since
	float *kappa;           // dfsph: the constant-density solve's kappa = p / rho, m^2/s^2 (warm start)
	float *kappa_v;         // dfsph: the divergence-free solve's kappa^v times its dt, m^2/s (warm start)

	// Recomputed every step after the sort: not permuted.
	float *ax, *ay, *az;    // acceleration, m/s^2
	float *rho;             // density, kg/m^3
	float *p;               // pressure, Pa
	float *inv_rho;         // 1 / rho, so the force pass divides nowhere
	float *vol;             // V = m / rho = 1 / sum_j W_ij, m^3 (number-density form, sph_density.c)
	float *wall_delta;      // tissue pseudo-particles' share of sum_j W_ij (coupling.c), 1/m^3
	float *p_term;          // p V^2 = p m^2 / rho^2, the symmetric pressure term of the force
	float *visc_scale;      // lap W_visc's coefficient for the particle (eq. 16's 45 / (pi h^6) times
	                        // its viscosity correction, sph_density.c), 1/m^6; pairs take the mean
	float *normal_x, *normal_y, *normal_z; // unit colour-field gradient, into the fluid (sph_tension.c)
	float *normal_len;      // |grad c|, 1/m
	float *color_lap;       // laplacian of the colour field, 1/m^2 (paper model of eq. 12)
	float *curvature;       // kappa of surface particles, 0 elsewhere, 1/m
	float *dfsph_alpha;     // dfsph: the factor alpha_i of the solves (dfsph.c), m^5/kg
	float *dfsph_rho_adv;   // dfsph: the residual of the running solve (dfsph.c)
	// Written by the density pass for the force pass's neighbour loop (simd.h): a neighbour's fields
	// in two 16-byte records instead of eight arrays.
	float *pos_vol;         // x y z V, 4 floats per particle
	float *vel_pterm;       // vx vy vz p V^2, 4 floats per particle
	uint32_t *nbr_offset;   // start of the particle's neighbour list in its chunk's buffer
	uint32_t *nbr_count;    // fluid neighbours in that list
	uint32_t *nbr_images;   // wall images following them (walls.h)
	uint32_t *cell;         // cell index of the particle (grid.c)
	float *x_ref, *y_ref, *z_ref; // position at the last list build (neighbours.c)
	uint8_t *wall_sides;    // faces within reach at the last build (walls.h)
	uint32_t *order;        // sort permutation: new index -> old index

	void *scratch;          // capacity * 4 bytes, for permuting one array at a time

	// Attributes added by the host or plugins (host.h): carried like the state.
	uint32_t attribute_count;
	float *attribute[PARTICLE_MAX_ATTRIBUTES];
	float attribute_initial[PARTICLE_MAX_ATTRIBUTES];
} particle_store;

void hsph__particles_free(particle_store *ps);

// Make room for `capacity` particles. Returns 0 on success, -1 if an allocation failed (the store
// is unchanged and still valid).
int hsph__particles_reserve(particle_store *ps, size_t capacity);
// Bytes one particle takes in the store (every array, attributes included).
size_t hsph__particles_bytes_per_particle(const particle_store *ps);

// Add a carried float attribute (allocated to the capacity, new slots `initial`). 0, or -1 when full or
// out of memory.
int hsph__particles_add_attribute(particle_store *ps, float initial);

// Apply ps->order (new index -> old index) to every array of the particles' state (the grid sort:
// the neighbour lists' fields are rebuilt after it).
void hsph__particles_permute(particle_store *ps);

// Remove the particles whose `remove[i]` is nonzero, keeping the order of the others; ps->order is
// left holding the old index of each new one. keep_lists: carry the neighbour lists' per-particle
// fields too (hsph__neighbours_compact).
size_t hsph__particles_compact(particle_store *ps, const uint8_t *remove, int keep_lists);

#endif
