// Density pass: density (eq. 2), pressure (equation of state) and the gradient correction, over the
// neighbour lists of neighbours.c (the force pass reads the same lists).
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "base/alloc.h"
#include "fluid/neighbours.h"
#include "base/parallel.h"
#include "base/simd.h"
#include "world/world.h"

// The gradient correction needs this many interior particles, and stays within these bounds.
#define GRADIENT_MIN_INTERIOR 64
#define GRADIENT_SCALE_MIN 0.8
#define GRADIENT_SCALE_MAX 1.6
// The per-particle viscosity correction (viscous_scale below): a particle's second moment relative
// to the resting lattice's is bounded above by VISC_MOMENT_MAX; from VISC_MOMENT_MIN down to
// VISC_MOMENT_OFF its factor returns to the lattice's.
#define VISC_MOMENT_MIN 0.8f
#define VISC_MOMENT_MAX 1.25f
#define VISC_MOMENT_OFF 0.7f

static float equation_of_state(const sph_settings *s, float rho, float rho0)
{
	float p = s->stiffness * (rho - rho0);
	return (s->clamp_negative_pressure && p < 0.0f) ? 0.0f : p;
}

// Density kernel term and gradient-moment term of one pair at squared distance r2. Entries of the
// list beyond h (the skin, neighbours.h) give exactly zero.
static inline void pair_terms(const kernel_coeffs *k, int poly6, float r2, float *sum_w, float *moment,
                              float *visc_moment)
{
	float r = sqrtf(r2);
	float hr = k->h - r > 0.0f ? k->h - r : 0.0f;
	float dq = k->h2 - r2 > 0.0f ? k->h2 - r2 : 0.0f;
	*sum_w += poly6 ? k->poly6 * dq * dq * dq : k->spiky * hr * hr * hr;
	*moment -= k->spiky_grad * hr * hr * r; // |dW/dr| r, times V_j later
	*visc_moment += r2 * hr;                // r^2 lap W_visc / (45 / (pi h^6)), times V later
}

// The fluid entries of particle i's list: the same terms as pair_terms, summed in lanes (simd.h).
// `within` counts the entries inside h. With `write_near` (a constant where it is inlined) the
// entries that give the force pass and the curvature a term (r < h or r^2 < h^2: the kernels' own
// tests) are appended to `near` in list order, branch-free (simd_append_kept, which may write up to
// four slots past the count); returns how many.
static inline uint32_t fluid_terms(const particle_store *ps, const kernel_coeffs *k, int poly6, size_t i,
                                   const uint32_t *list, uint32_t count, float *sum_w, float *moment,
                                   float *visc_moment, float *within, int write_near, uint32_t *near)
{
	const f4 xi = f4_set1(ps->x[i]), yi = f4_set1(ps->y[i]), zi = f4_set1(ps->z[i]);
	const f4 h = f4_set1(k->h), h2 = f4_set1(k->h2), zero = f4_zero(), one = f4_set1(1.0f);
	const f4 grad = f4_set1(k->spiky_grad);
	f4 acc_w = zero, acc_moment = zero, acc_visc = zero, acc_within = zero;
	size_t kept = 0;
	for (uint32_t e = 0; e < count; e += SIMD_LANES) {
		uint32_t j[SIMD_LANES];
		const f4 mask = simd_entries(list, e, count, (uint32_t)i, j);
		f4 dx = f4_sub(xi, f4_gather(ps->x, j)), dy = f4_sub(yi, f4_gather(ps->y, j));
		f4 dz = f4_sub(zi, f4_gather(ps->z, j));
		f4 r2 = f4_add(f4_add(f4_mul(dx, dx), f4_mul(dy, dy)), f4_mul(dz, dz));
		f4 r = f4_sqrt(r2);
		f4 hr = f4_max(f4_sub(h, r), zero);
		f4 w = density_kernel_w4(k, poly6, r2, r);
		f4 m = f4_mul(f4_mul(f4_mul(grad, hr), hr), r);
		f4 inside = f4_less(r2, h2);
		acc_w = f4_add(acc_w, f4_and(w, mask));
		acc_moment = f4_add(acc_moment, f4_and(m, mask));
		acc_visc = f4_add(acc_visc, f4_and(f4_mul(r2, hr), mask));
		acc_within = f4_add(acc_within, f4_and(f4_and(inside, one), mask));
		if (write_near) {
			unsigned term = (unsigned)(f4_movemask(inside) | f4_movemask(f4_less(r, h)));
			kept = simd_append_kept(near, kept, j, term & (unsigned)f4_movemask(mask));
		}
	}
	*sum_w += f4_sum(acc_w);
	*moment -= f4_sum(acc_moment);
	*visc_moment += f4_sum(acc_visc);
	*within = f4_sum(acc_within);
	return (uint32_t)kept;
}

// The force pass's packed copy of particle i (particle_store.pos_vol, vel_pterm).
static inline void pack_particle(particle_store *ps, size_t i)
{
	float *pv = ps->pos_vol + 4 * i, *vp = ps->vel_pterm + 4 * i;
	pv[0] = ps->x[i];
	pv[1] = ps->y[i];
	pv[2] = ps->z[i];
	pv[3] = ps->vol[i];
	vp[0] = ps->vx[i];
	vp[1] = ps->vy[i];
	vp[2] = ps->vz[i];
	vp[3] = ps->p_term[i];
}

void hsph__density_pack(hsph_world *w)
{
	particle_store *ps = &w->particles;
	for (size_t i = 0; i < ps->count; ++i)
		pack_particle(ps, i);
}

// The coefficient of lap W_visc (eq. 16) in particle i's viscous pairs (sph_forces.c: each pair takes
// the mean of its two particles', so the pair force stays antisymmetric and momentum is conserved).
// Eq. 10's sum gives nu lap v only where sum_j V_j x_j^2 lap W_ij = 2 along every axis; the lattice
// scale (lattice.h) makes that hold on the resting lattice, but a flow rearranges the neighbourhood:
// in the plane Poiseuille case of docs/validation.md the layers slide past each other, and by
// t = L^2 / nu the moment had fallen to 0.95-0.999 of the lattice's layer by layer (so the channel
// acted as a less viscous fluid and ran 2.4-2.8 % fast), and it keeps drifting as they slide on. So
// the particle's own moment, in its isotropic part (a scalar factor cannot follow each axis): the
// trace V_i sum_j r_ij^2 lap W_ij (V_j taken as V_i, so it is known in this pass) against the
// resting lattice's, the ratio bounded above by VISC_MOMENT_MAX (a dense cluster must not lower the
// viscosity without limit). Only where fluid and mirror images fill the
// neighbourhood: at a free surface, or within reach of tissue or a tool, the sum misses a part that
// the renormalisation would stand in for by inflating the rest (and tissue and tools add their own
// viscous term, coupling_forces.c), so the lattice scale is kept there, as before. Filled: the
// Shepard sum of fluid and images at least INTERIOR_SHEPARD, no share of tissue or tools
// (`wall_share`, ps->wall_delta), and the ratio not far below 1: on scenes/haemorrhage.ini every jet
// particle that passed the Shepard test had a ratio below 0.8 (a thin stream), so below VISC_MOMENT_MIN the factor returns to the lattice's,
// continuously, by VISC_MOMENT_OFF. `fluid_sum_w`: that Shepard sum, 1/m^3.
static float viscous_scale(const sph_settings *s, float fluid_sum_w, float wall_share, float vol, float visc_moment)
{
	if (!s->visc_local || s->volume * fluid_sum_w < INTERIOR_SHEPARD || wall_share > 0.0f)
		return s->visc_lap;
	const float q = vol * s->kern.visc_lap * visc_moment / s->visc_trace_lattice;
	if (q >= VISC_MOMENT_MIN)
		return s->visc_lap / (q < VISC_MOMENT_MAX ? q : VISC_MOMENT_MAX);
	if (q <= VISC_MOMENT_OFF)
		return s->visc_lap;
	const float t = (q - VISC_MOMENT_OFF) / (VISC_MOMENT_MIN - VISC_MOMENT_OFF);
	return s->visc_lap * (1.0f + t * (1.0f / VISC_MOMENT_MIN - 1.0f));
}

static void density_range(void *context, size_t begin, size_t end, int chunk)
{
	hsph_world *w = context;
	particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	const kernel_coeffs *k = &s->kern;
	const neighbour_buffer *nb = &w->nbr_buffers[chunk];
	const int poly6 = s->density_kernel == HSPH_DENSITY_POLY6;

	for (size_t b = begin / PARALLEL_BLOCK; b * PARALLEL_BLOCK < end; ++b) {
		w->blocks[b].moment_sum = 0.0;
		w->blocks[b].moment_count = 0;
		w->blocks[b].neighbours = 0;
		w->blocks[b].visc_scale_max = 0.0f;
	}
	// With the large skin, this chunk's near lists, particle after particle (neighbours.h).
	uint32_t *near = w->near_lists ? nb->near : NULL;
	for (size_t i = begin; i < end; ++i) {
		const float xi = ps->x[i], yi = ps->y[i], zi = ps->z[i];
		const uint32_t *list = nb->data + ps->nbr_offset[i];
		const uint32_t fluid = ps->nbr_count[i], images = ps->nbr_images[i];
		float sum_w = s->w_self, moment = 0.0f, visc_moment = 0.0f, within = 0.0f;
		const uint32_t near_fluid =
		    near != NULL ? fluid_terms(ps, k, poly6, i, list, fluid, &sum_w, &moment, &visc_moment, &within, 1, near + 2)
		                 : fluid_terms(ps, k, poly6, i, list, fluid, &sum_w, &moment, &visc_moment, &within, 0, NULL);
		uint32_t near_count = near_fluid;
		if (images) {
			const wall_frame frame = wall_frame_of(&s->walls, ps->wall_sides[i]);
			for (uint32_t e = fluid; e < fluid + images; ++e) {
				const uint32_t j = list[e] & WALL_INDEX_MASK;
				const unsigned code = list[e] >> WALL_IMAGE_SHIFT;
				const float pj[3] = { ps->x[j], ps->y[j], ps->z[j] };
				float g[3];
				wall_image(&frame, code, pj, g);
				float dx = xi - g[0], dy = yi - g[1], dz = zi - g[2];
				float r2 = dx * dx + dy * dy + dz * dz;
				pair_terms(k, poly6, r2, &sum_w, &moment, &visc_moment);
				if (near != NULL) {
					near[2 + near_count] = list[e];
					near_count += (uint32_t)(r2 < k->h2 || sqrtf(r2) < k->h);
				}
			}
		}
		if (near != NULL) {
			near[0] = near_fluid;
			near[1] = near_count - near_fluid;
			near += 2 + near_count;
		}
		// Number-density form (Solenthaler & Pajarola 2008): rho_i = m_i sum_j W_ij, so that phases
		// of different rest density side by side each rest at their own density (with one mass,
		// sum_j m_j W_ij, the lighter phase would read too heavy at the interface). With one phase
		// it is eq. 2 exactly.
		const float fluid_sum_w = sum_w;
		if (w->coupling_density)
			sum_w += ps->wall_delta[i];
		const unsigned phase = ps->phase[i];
		float rho = s->phase_mass[phase] * sum_w;
		float pressure = equation_of_state(s, rho, s->phase_rho0[phase]);
		float vol = 1.0f / sum_w;
		ps->rho[i] = rho;
		ps->p[i] = pressure;
		ps->inv_rho[i] = 1.0f / rho;
		ps->vol[i] = vol;
		ps->p_term[i] = pressure * vol * vol;
		const float visc_scale =
		    viscous_scale(s, fluid_sum_w, w->coupling_density ? ps->wall_delta[i] : 0.0f, vol, visc_moment);
		ps->visc_scale[i] = visc_scale;
		pack_particle(ps, i);
		block_stats *bs = &w->blocks[i / PARALLEL_BLOCK];
		bs->visc_scale_max = visc_scale > bs->visc_scale_max ? visc_scale : bs->visc_scale_max;
		bs->neighbours += (uint32_t)within;
		if (s->volume * sum_w >= INTERIOR_SHEPARD) {
			bs->moment_sum += s->volume * moment;
			bs->moment_count++;
		}
	}
}

// Room for the near lists of every chunk: no more entries than its lists, two counts per particle,
// and the four slots simd_append_kept may write past the last one. Under max_memory_mib each doubles
// only within its share of what the lists leave (the list build checked that the near lists fit).
static int reserve_near(hsph_world *w)
{
	const size_t n = w->particles.count, most = hsph__neighbours_share(w, w->nbr_chunks, 1);
	for (int c = 0; c < w->nbr_chunks; ++c) {
		neighbour_buffer *nb = &w->nbr_buffers[c];
		size_t begin, end;
		hsph__parallel_chunk_bounds(n, w->nbr_chunks, c, &begin, &end);
		if (!hsph__mem_reserve_u32_within(&nb->near, &nb->near_capacity, nb->size + 2 * (end - begin) + SIMD_LANES, most))
			return -1;
	}
	return 0;
}

hsph_result hsph__density_pass(hsph_world *w)
{
	size_t n = w->particles.count;
	w->near_valid = 0;
	if (n > 0 && hsph__parallel_chunk_count(n, w->workers) != w->nbr_chunks)
		return hsph__world_fail(w, HSPH_ERROR_STATE, "internal: density pass chunking differs from the list build");
	if (w->near_lists && reserve_near(w) != 0)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the near lists");
	hsph__parallel_for(&w->exec, n, density_range, w);
	w->near_valid = 1;
	float visc_max = 0.0f; // for the viscous step limit (world.c)
	for (size_t b = 0; b * PARALLEL_BLOCK < n; ++b)
		visc_max = w->blocks[b].visc_scale_max > visc_max ? w->blocks[b].visc_scale_max : visc_max;
	w->visc_scale_max = visc_max;

	// Gradient correction: on the particle set as it is, the spiky gradient of a linear field comes
	// out as tr(A) / 3 of the truth (0.956 on the initial lattice, ~0.76 once a column has settled),
	// so a resting column would carry that much too much pressure. One scale for the whole fluid,
	// 3 / mean tr(A) over interior particles, fixes the bias while keeping the pressure force
	// (alpha times) the gradient of the internal energy: KE + PE + alpha E_int is conserved, unlike a
	// per-particle renormalisation (measured in docs/physics.md). Sums in block order: deterministic.
	if (w->sph.gradient_correction) {
		double sum = 0.0;
		uint64_t count = 0;
		size_t nblocks = (n + PARALLEL_BLOCK - 1) / PARALLEL_BLOCK;
		for (size_t b = 0; b < nblocks; ++b) {
			sum += w->blocks[b].moment_sum;
			count += w->blocks[b].moment_count;
		}
		// A handful of interior particles (a few drops on a floor) gives no estimate: keep the last
		// one. The bounds hold every measured case (0.956 -> 1.05 on the lattice, ~0.76 -> 1.3 in a
		// settled column) and keep a degenerate moment (measured: 84 particles on a floor gave 1e13,
		// collapsing the time step) from reaching the forces.
		if (count >= GRADIENT_MIN_INTERIOR && sum > 0.0) {
			double scale = 3.0 * (double)count / sum;
			scale = scale < GRADIENT_SCALE_MIN ? GRADIENT_SCALE_MIN : scale > GRADIENT_SCALE_MAX ? GRADIENT_SCALE_MAX : scale;
			w->gradient_scale = (float)scale;
		}
	}
	return HSPH_OK;
}
