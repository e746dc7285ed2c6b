// Divergence-free SPH (Bender & Koschier, SCA 2015; TVCG 2017): the pressure of the dfsph solver.
//
// The step (world.c drives it, docs/physics.md explains it), from x_n, v_n:
//   lists -> density rho_n (sph_density.c) -> hsph__dfsph_prepare: the factor alpha_i (eq. 8 of the
//   TVCG paper), p = 0 for the force pass, and the divergence-free solve on v_n -> the force pass
//   without pressure (non-pressure accelerations a_np) -> dt -> hsph__dfsph_advance: v* = v + dt a_np
//   (integrator.c), the constant-density solve on v*, x_{n+1} = x_n + dt v*, v_{n+1} = v*.
//
// Both solves are Jacobi-like sweeps over the same neighbour lists, each particle gathering from its
// own list in a fixed order (and the sums of the errors taken in particle order), so the result does
// not depend on the thread count. With kappa_i = p_i / rho_i (m^2/s^2), the pressure acceleration is
//   a_i = -sum_j m_j (kappa_i / rho_i + kappa_j / rho_j) grad W_ij,
// the symmetric pressure force of WCSPH (sph_forces.c) with p = kappa rho. One sweep sets
//   kappa_i += (rho*_i - rho0) alpha_i / dt^2,   alpha_i = rho_i / (|sum_j m_j grad W_ij|^2 + sum_j |m_j grad W_ij|^2)
// (kappa^v_i += (D rho_i / Dt) alpha_i / dt for the divergence), which cancels the particle's own
// error if its neighbours did not move. A correction may lower kappa, never below 0: no tension at a
// free surface (where rho* < rho0 the error counts as 0), and an over-pressure left by the warm start
// can relax.
//
// The gradients m_j grad W_ij of the step's neighbours within h are computed once, with alpha, into
// w->dfsph (world.h) and every sweep reads them. Tissue and host surfaces enter through the boundary
// pairs of the coupling (w->boundary) as Akinci boundary particles (docs/physics.md, "DFSPH and its
// boundaries"); the pressure force of each pair goes back to the coupling for the wall.
//
// Box walls (walls.h): an image carries its particle's mass, density, kappa and mirrored velocity
// (the reflected axes' components flipped: the walls are impermeable; their no-slip part is the
// viscosity's), and enters alpha and every sum like a fluid neighbour; the density pass already
// counts images in rho. Under gravity the image's kappa of the constant-density solve continues the
// hydrostatic field, kappa_g = kappa_j + g . (x_g - x_j), as the WCSPH images' pressure does; this
// part depends on positions only and is applied once per step, with the warm start.
#include <math.h>
#include <stdint.h>

#include "fluid/dfsph.h"
#include "fluid/neighbours.h"
#include "base/alloc.h"
#include "base/clock.h"
#include "base/parallel.h"
#include "base/simd.h"
#include "world/world.h"


// The average error alone let a dam break's front reach a wall at 15 % local compression (2
// iterations, the mean within 5e-4) and push particles through it: the largest error must also be
// within this many tolerances (5 % at the default), which only such impacts reach.
#ifndef DFSPH_MAX_ERROR_FACTOR
#define DFSPH_MAX_ERROR_FACTOR 100.0f
#endif

// Relaxed Jacobi, as IISPH (Ihmsen et al. 2014): alpha_i cancels particle i's own error, but the
// images (whose velocity is their particle's, mirrored) and the wide stencil make the sweep
// overshoot: at 1 the first step of a resting column diverged, measured stable up to ~0.6.
#define DFSPH_RELAXATION 0.5f

// Shares of the last step's kappa the warm starts apply (SPlisHSPlasH takes 0.5 of both). With all of
// it, a resting column (scenes/hydrostatic.ini at dt = 4.9 ms) kept bouncing at v_max ~0.07 m/s
// (the two solves trade the load between them); 0.9 and 0.5: at rest within 0.01 m/s in ~28 + 2
// sweeps per step (0.5 and 0.5: 99 sweeps, 0.8 and 0.8: 51).
#define DFSPH_WARM_DENSITY 0.9f
#define DFSPH_WARM_DIVERGENCE 0.5f

enum { SWEEP_WARM_DENSITY, SWEEP_WARM_DIVERGENCE, SWEEP_CORRECTION };

typedef struct dfsph_context {
	hsph_world *w;
	float dt;
	int sweep;     // for velocity sweeps: which kappa (enum above)
	int density;   // residual: 1 the predicted density, 0 the divergence
	float denom_floor; // alpha_range: the denominator of alpha inside a full lattice, m^-1 kg^2 / m^6
	float inv_dt2;     // update_range: 1 / (dt^2 gradient_scale)
} dfsph_context;

// The pair (i, j or j's image at xj with velocity vj): grad W_ij = g (x_i - x_j) with the spiky
// gradient (eq. 14), as in the force pass; 0 beyond h (the lists' skin).
static inline float grad_factor(const kernel_coeffs *k, float r2)
{
	float r = sqrtf(r2);
	float hr = k->h - r > 0.0f ? k->h - r : 0.0f;
	return r > 1e-6f * k->h ? k->spiky_grad * hr * hr / r : 0.0f;
}

// Entry e of a list with `fluid` fluid entries then images (walls.h): the neighbour j and where it
// is, x_j or its image across the faces of the frame; returns the image code (0 for a fluid entry).
static inline unsigned entry_at(const particle_store *ps, const wall_frame *frame, const uint32_t *list, uint32_t e,
                                uint32_t fluid, float xj[3], uint32_t *j)
{
	*j = list[e] & WALL_INDEX_MASK;
	const float pj[3] = { ps->x[*j], ps->y[*j], ps->z[*j] };
	if (e < fluid) {
		xj[0] = pj[0], xj[1] = pj[1], xj[2] = pj[2];
		return 0;
	}
	const unsigned code = list[e] >> WALL_IMAGE_SHIFT;
	wall_image(frame, code, pj, xj);
	return code;
}

// The cache's room (world.h, dfsph_cache): particle i's entries from first[i], at most its whole
// list (fluid entries and images) and its boundary pairs, each padded run up to SIMD_LANES - 1 more,
// so every particle writes its own part and the layout does not depend on the chunks.
static hsph_result reserve_cache(hsph_world *w)
{
	particle_store *ps = &w->particles;
	dfsph_cache *dc = &w->dfsph;
	const boundary_view *bv = &w->boundary;
	const size_t n = ps->count;
	void *per_particle[] = { dc->first, dc->fluid, dc->images, dc->boundary };
	const size_t particle_sizes[] = { sizeof *dc->first, sizeof *dc->fluid, sizeof *dc->images, sizeof *dc->boundary };
	const int particles_ok = hsph__arrays_grow(&dc->particle_capacity, n, 1024, 4, per_particle, particle_sizes);
	dc->first = per_particle[0], dc->fluid = per_particle[1], dc->images = per_particle[2], dc->boundary = per_particle[3];
	if (!particles_ok)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the dfsph gradients of %zu particles", n);
	size_t total = 0;
	for (size_t i = 0; i < n; ++i) {
		dc->first[i] = (uint32_t)total;
		total += (size_t)ps->nbr_count[i] + ps->nbr_images[i] + 2 * (SIMD_LANES - 1);
		total += bv->valid ? (size_t)(bv->first[i + 1] - bv->first[i]) : 0;
	}
	if (total >= UINT32_MAX)
		return hsph__world_fail(w, HSPH_ERROR_LIMIT, "the dfsph gradients would hold %zu entries, more than %u", total,
		                       UINT32_MAX - 1u);
	void *per_entry[] = { dc->entry, dc->gx, dc->gy, dc->gz, dc->hydro };
	const size_t entry_sizes[] = { sizeof *dc->entry, sizeof *dc->gx, sizeof *dc->gy, sizeof *dc->gz, sizeof *dc->hydro };
	const int entries_ok = hsph__arrays_grow(&dc->entry_capacity, total, 4096, 5, per_entry, entry_sizes);
	dc->entry = per_entry[0], dc->gx = per_entry[1], dc->gy = per_entry[2], dc->gz = per_entry[3], dc->hydro = per_entry[4];
	if (!entries_ok)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for %zu dfsph gradients", total);
	return HSPH_OK;
}

// Entries [from, to) of the cache padded up to a multiple of SIMD_LANES after `from` with zero
// gradients on `neighbour`; returns the padded end.
static uint32_t pad_run(dfsph_cache *dc, uint32_t from, uint32_t to, uint32_t neighbour)
{
	while ((to - from) % SIMD_LANES != 0) {
		dc->entry[to] = neighbour;
		dc->gx[to] = dc->gy[to] = dc->gz[to] = dc->hydro[to] = 0.0f;
		++to;
	}
	return to;
}

// alpha_i, and the gradients of every sweep to come into the cache: the neighbours within h from the
// lists (fluid, then images), then the boundary pairs (Akinci et al. 2012: Psi_b grad W_ib enters
// the sum of the first term of alpha's denominator, not the second, as a boundary has no factor of
// its own).
static void alpha_range(void *context, size_t begin, size_t end, int chunk)
{
	const dfsph_context *c = context;
	hsph_world *w = c->w;
	particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	dfsph_cache *dc = &w->dfsph;
	const boundary_view *bv = &w->boundary;
	neighbour_walk walk = neighbour_walk_of(w, chunk);
	for (size_t i = begin; i < end; ++i) {
		uint32_t fluid, images;
		const uint32_t *list = neighbour_walk_next(&walk, ps, i, &fluid, &images);
		const float xi[3] = { ps->x[i], ps->y[i], ps->z[i] };
		float sum[3] = { 0.0f, 0.0f, 0.0f }, sum2 = 0.0f;
		const wall_frame frame = wall_frame_of(&s->walls, ps->wall_sides[i]);
		const uint32_t start = dc->first[i];
		uint32_t at = start, image_start = start;
		for (uint32_t e = 0; e < fluid + images; ++e) {
			if (e == fluid) { // the fluid run ends: padded
				at = pad_run(dc, start, at, (uint32_t)i);
				dc->fluid[i] = at - start;
				image_start = at;
			}
			uint32_t j;
			float xj[3];
			const unsigned code = entry_at(ps, &frame, list, e, fluid, xj, &j);
			const float d[3] = { xi[0] - xj[0], xi[1] - xj[1], xi[2] - xj[2] };
			const float r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
			const float mg = s->phase_mass[ps->phase[j]] * grad_factor(&s->kern, r2);
			if (mg == 0.0f)
				continue;
			// The cache keeps the reflected axes only: those whose velocity component the image flips
			// (residual_range); a seam's image moves with its particle (walls.h).
			dc->entry[at] = j | (uint32_t)wall_mirrored(&frame, code) << WALL_IMAGE_SHIFT;
			const float pj[3] = { ps->x[j], ps->y[j], ps->z[j] };
			dc->hydro[at] = code ? wall_hydrostatic(&frame, s->gravity, xj, pj) : 0.0f;
			dc->gx[at] = mg * d[0];
			dc->gy[at] = mg * d[1];
			dc->gz[at] = mg * d[2];
			for (int a = 0; a < 3; ++a)
				sum[a] += mg * d[a];
			sum2 += mg * mg * r2;
			++at;
		}
		if (images == 0) {
			at = pad_run(dc, start, at, (uint32_t)i);
			dc->fluid[i] = at - start;
			image_start = at;
		}
		dc->images[i] = at - image_start;
		const uint32_t boundary_start = at;
		if (bv->valid && bv->first[i + 1] > bv->first[i]) {
			const float m_i = s->phase_mass[ps->phase[i]];
			const uint32_t *point = bv->point + bv->first[i], pairs = bv->first[i + 1] - bv->first[i];
			for (uint32_t e = 0; e < pairs; ++e) {
				const float *pb = bv->pos + 4 * (size_t)point[e];
				const float d[3] = { xi[0] - pb[0], xi[1] - pb[1], xi[2] - pb[2] };
				const float r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
				const float psi_g = m_i * pb[3] * grad_factor(&s->kern, r2);
				dc->entry[at] = point[e];
				dc->hydro[at] = 0.0f;
				dc->gx[at] = psi_g * d[0];
				dc->gy[at] = psi_g * d[1];
				dc->gz[at] = psi_g * d[2];
				for (int a = 0; a < 3; ++a)
					sum[a] += psi_g * d[a];
				++at;
			}
			at = pad_run(dc, boundary_start, at, point[0]);
		}
		dc->boundary[i] = at - boundary_start;
		const float denom = sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2] + sum2;
		// A particle alone (no neighbour within h) has no factor. A splash of a few particles has a
		// small denominator and a huge factor, which gave a dam break's spray 10 x the sound speed
		// after one collision: no particle gets a larger factor than one inside the full lattice.
		ps->dfsph_alpha[i] = denom > 0.0f ? ps->rho[i] / (denom > c->denom_floor ? denom : c->denom_floor) : 0.0f;
		// The force pass gets no pressure (sph_settings.force_pressure); the views get kappa rho later.
		ps->p[i] = 0.0f;
		ps->p_term[i] = 0.0f;
	}
}

// Residual of particle i: the relative density change over the step, dt sum_j m_j (v_i - v_j) . grad W_ij / rho0
// (the divergence solve) or (rho_i + dt sum ... - rho0) / rho0 (the constant-density solve); the
// boundary pairs with their pseudo-particles' velocities (the wall moves with the tissue). The fluid
// and boundary runs four entries at a time (simd.h: lanes added as (l0 + l1) + (l2 + l3)).
static void residual_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	const dfsph_context *c = context;
	hsph_world *w = c->w;
	particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	const dfsph_cache *dc = &w->dfsph;
	const boundary_view *bv = &w->boundary;
	const float *restrict vx = ps->vx, *restrict vy = ps->vy, *restrict vz = ps->vz;
	const float *restrict gx = dc->gx, *restrict gy = dc->gy, *restrict gz = dc->gz;
	const float *restrict kappa = c->density ? ps->kappa : ps->kappa_v;
	for (size_t i = begin; i < end; ++i) {
		uint32_t e = dc->first[i];
		const uint32_t fluid_end = e + dc->fluid[i], image_end = fluid_end + dc->images[i],
		               boundary_end = image_end + dc->boundary[i];
		const f4 vix = f4_set1(vx[i]), viy = f4_set1(vy[i]), viz = f4_set1(vz[i]);
		f4 rate4 = f4_zero(); // D rho / Dt, kg/m^3/s
		for (; e < fluid_end; e += SIMD_LANES) {
			const uint32_t *j = dc->entry + e;
			const f4 dvx = f4_sub(vix, f4_gather(vx, j)), dvy = f4_sub(viy, f4_gather(vy, j)), dvz = f4_sub(viz, f4_gather(vz, j));
			rate4 = f4_add(rate4, f4_add(f4_add(f4_mul(dvx, f4_load(gx + e)), f4_mul(dvy, f4_load(gy + e))),
			                             f4_mul(dvz, f4_load(gz + e))));
		}
		float rate = 0.0f;
		for (; e < image_end; ++e) {
			const uint32_t j = dc->entry[e] & WALL_INDEX_MASK, code = dc->entry[e] >> WALL_IMAGE_SHIFT;
			const float vj[3] = { code & 1u ? -vx[j] : vx[j], code & 2u ? -vy[j] : vy[j], code & 4u ? -vz[j] : vz[j] };
			rate += (vx[i] - vj[0]) * gx[e] + (vy[i] - vj[1]) * gy[e] + (vz[i] - vj[2]) * gz[e];
		}
		for (; e < boundary_end; e += SIMD_LANES) {
			f4 bx, by, bz, unused;
			f4_gather4(bv->vel, dc->entry + e, &bx, &by, &bz, &unused);
			rate4 = f4_add(rate4, f4_add(f4_add(f4_mul(f4_sub(vix, bx), f4_load(gx + e)), f4_mul(f4_sub(viy, by), f4_load(gy + e))),
			                             f4_mul(f4_sub(viz, bz), f4_load(gz + e))));
		}
		rate += f4_sum(rate4);
		const float rho0 = s->phase_rho0[ps->phase[i]];
		const float error = c->density ? (ps->rho[i] + c->dt * rate - rho0) / rho0 : c->dt * rate / rho0;
		ps->dfsph_rho_adv[i] = error;
		// The residual of the complementarity kappa >= 0, rho* <= rho0, kappa (rho* - rho0) = 0: an
		// expansion counts where the particle still has pressure to release. Counting only
		// compression, a warm-started over-pressure stopped after 2 sweeps with the interior
		// expanding, and a resting column bounced at 0.1 m/s. Summed per block in particle order
		// (the chunks are whole blocks): the same sums for any thread count.
		const float compression = error > 0.0f || kappa[i] > 0.0f ? fabsf(error) : 0.0f;
		block_stats *bs = &w->blocks[i / PARALLEL_BLOCK];
		if (i % PARALLEL_BLOCK == 0 || i == begin) {
			bs->solve_error_sum = 0.0;
			bs->solve_error_max = 0.0f;
		}
		bs->solve_error_sum += compression;
		bs->solve_error_max = compression > bs->solve_error_max ? compression : bs->solve_error_max;
	}
}

// This sweep's correction of kappa, kappa_i += relaxation (rho*_i - rho0) alpha_i / (dt^2 gs), never
// below 0, stored as k_i = delta kappa_i / rho_i for velocity_range.
static void update_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	const dfsph_context *c = context;
	particle_store *ps = &c->w->particles;
	const sph_settings *s = &c->w->sph;
	float *restrict kappa = c->density ? ps->kappa : ps->kappa_v;
	for (size_t i = begin; i < end; ++i) {
		const float rho0 = s->phase_rho0[ps->phase[i]];
		float dk = DFSPH_RELAXATION * ps->dfsph_rho_adv[i] * rho0 * ps->dfsph_alpha[i] * c->inv_dt2;
		dk = dk < -kappa[i] ? -kappa[i] : dk;
		kappa[i] += dk;
		ps->dfsph_rho_adv[i] = dk * ps->inv_rho[i];
	}
}

// The warm start: the share of the last step's kappa it applies (DFSPH_WARM_*), and k_i = kappa_i /
// rho_i into dfsph_rho_adv, where velocity_range reads every sweep's k. kappa^v is stored times its
// step's dt (dfsph.h): here it becomes kappa^v itself for the solve (times dt again at its end).
static void warm_k_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	const dfsph_context *c = context;
	particle_store *ps = &c->w->particles;
	const int density = c->sweep == SWEEP_WARM_DENSITY;
	float *restrict kappa = density ? ps->kappa : ps->kappa_v;
	const float warm = density ? DFSPH_WARM_DENSITY : DFSPH_WARM_DIVERGENCE / c->dt;
	for (size_t i = begin; i < end; ++i) {
		kappa[i] *= warm;
		ps->dfsph_rho_adv[i] = kappa[i] * ps->inv_rho[i];
	}
}

// v_i -= dt (sum_j (k_i + k_j) m_j grad W_ij + sum_b k_i Psi_b grad W_ib) with k = kappa / rho of the
// sweep in dfsph_rho_adv: the warm start's (warm_k_range; for the density, an image's kappa also
// carries the hydrostatic part), or this iteration's correction. A boundary pair pushes with the
// particle's own k: the pressure mirrored onto the wall (Akinci et al. 2012), once, as alpha's
// denominator assumes.
static void velocity_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	const dfsph_context *c = context;
	hsph_world *w = c->w;
	particle_store *ps = &w->particles;
	const dfsph_cache *dc = &w->dfsph;
	const float *restrict k = ps->dfsph_rho_adv;
	const int hydrostatic = c->sweep == SWEEP_WARM_DENSITY;
	const float *restrict gx = dc->gx, *restrict gy = dc->gy, *restrict gz = dc->gz;
	// The gradient correction of the density pass (sph_density.c, 1 when off), as in the WCSPH force:
	// the spiky gradient of a linear field is tr(A) / 3 of the truth (~0.76 in a settled column), so
	// uncorrected the solve finds a kappa that much too large (+31 % at the floor of a 20 cm column).
	const float dt_scaled = c->dt * w->gradient_scale;
	for (size_t i = begin; i < end; ++i) {
		uint32_t e = dc->first[i];
		const uint32_t fluid_end = e + dc->fluid[i], image_end = fluid_end + dc->images[i],
		               boundary_end = image_end + dc->boundary[i];
		const float ki = k[i];
		const f4 ki4 = f4_set1(ki);
		f4 ax = f4_zero(), ay = f4_zero(), az = f4_zero();
		for (; e < fluid_end; e += SIMD_LANES) {
			const f4 sum_k = f4_add(ki4, f4_gather(k, dc->entry + e));
			ax = f4_add(ax, f4_mul(sum_k, f4_load(gx + e)));
			ay = f4_add(ay, f4_mul(sum_k, f4_load(gy + e)));
			az = f4_add(az, f4_mul(sum_k, f4_load(gz + e)));
		}
		float acc[3] = { 0.0f, 0.0f, 0.0f };
		for (; e < image_end; ++e) {
			const uint32_t j = dc->entry[e] & WALL_INDEX_MASK;
			float kj = k[j];
			if (hydrostatic) {
				const float kg = ps->kappa[j] + dc->hydro[e];
				kj = (kg > 0.0f ? kg : 0.0f) * ps->inv_rho[j];
			}
			const float sum_k = ki + kj;
			acc[0] += sum_k * gx[e];
			acc[1] += sum_k * gy[e];
			acc[2] += sum_k * gz[e];
		}
		for (; e < boundary_end; e += SIMD_LANES) {
			ax = f4_add(ax, f4_mul(ki4, f4_load(gx + e)));
			ay = f4_add(ay, f4_mul(ki4, f4_load(gy + e)));
			az = f4_add(az, f4_mul(ki4, f4_load(gz + e)));
		}
		ps->vx[i] -= dt_scaled * (acc[0] + f4_sum(ax));
		ps->vy[i] -= dt_scaled * (acc[1] + f4_sum(ay));
		ps->vz[i] -= dt_scaled * (acc[2] + f4_sum(az));
	}
}

// The pressure force of both solves on each boundary pair (world.h, boundary_view.force): the
// velocity change they made through the pair, m_i dt gs (kappa_i / rho_i) Psi_b grad W_ib for the
// density and its divergence counterpart, over dt; with p_i = (kappa_i + kappa^v_i / dt) rho_i,
// -gs m_i p_i / rho_i^2 Psi_b grad W_ib. The coupling applies it equal and opposite to the wall.
static void boundary_force_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	const dfsph_context *c = context;
	hsph_world *w = c->w;
	particle_store *ps = &w->particles;
	const dfsph_cache *dc = &w->dfsph;
	const boundary_view *bv = &w->boundary;
	for (size_t i = begin; i < end; ++i) {
		const uint32_t pairs = bv->first[i + 1] - bv->first[i];
		const uint32_t b0 = dc->first[i] + dc->fluid[i] + dc->images[i];
		float *restrict f = bv->force + 3 * (size_t)bv->first[i];
		const float scale = -w->gradient_scale * w->sph.phase_mass[ps->phase[i]] * ps->p[i] * ps->inv_rho[i] * ps->inv_rho[i];
		for (uint32_t e = 0; e < pairs; ++e) {
			f[3 * e] = scale * dc->gx[b0 + e];
			f[3 * e + 1] = scale * dc->gy[b0 + e];
			f[3 * e + 2] = scale * dc->gz[b0 + e];
		}
	}
}

// One solve: the warm start, then sweeps until the average error (compression only) is within `tol`,
// at least 2 and at most the cap. kappa (the density) or kappa^v (the divergence) accumulate the
// corrections.
static void solve(hsph_world *w, float dt, int density, float tol, dfsph_solve_result *out)
{
	particle_store *ps = &w->particles;
	const size_t n = ps->count;
	const uint32_t cap = w->def.max_solver_iterations;
	float *kappa = density ? ps->kappa : ps->kappa_v;
	// alpha_i's prediction with the corrected gradient (velocity_range): gradient_scale times the effect.
	dfsph_context c = { w, dt, density ? SWEEP_WARM_DENSITY : SWEEP_WARM_DIVERGENCE, density, 0.0f,
		                1.0f / (dt * dt * w->gradient_scale) };
	hsph__parallel_for(&w->exec, n, warm_k_range, &c);
	hsph__parallel_for(&w->exec, n, velocity_range, &c);
	uint32_t iterations = 0;
	const double budget = w->def.step_budget_ms;
	int over_budget = 0;
	double mean = 0.0;
	float worst = 0.0f;
	for (;;) {
		c.sweep = SWEEP_CORRECTION;
		hsph__parallel_for(&w->exec, n, residual_range, &c);
		// The errors' sums of the blocks in block order (residual_range).
		double sum = 0.0;
		worst = 0.0f;
		for (size_t b = 0; b * PARALLEL_BLOCK < n; ++b) {
			sum += w->blocks[b].solve_error_sum;
			worst = w->blocks[b].solve_error_max > worst ? w->blocks[b].solve_error_max : worst;
		}
		mean = n > 0 ? sum / (double)n : 0.0;
		if ((iterations >= 2 && mean <= tol && worst <= DFSPH_MAX_ERROR_FACTOR * tol) || iterations >= cap)
			break;
		// The host's step budget (hsph_world_def.step_budget_ms): past it, the errors left are reported.
		if (iterations >= 2 && budget > 0.0 && hsph__clock_ms() - w->step_started_ms > budget) {
			over_budget = 1;
			break;
		}
		hsph__parallel_for(&w->exec, n, update_range, &c);
		hsph__parallel_for(&w->exec, n, velocity_range, &c);
		++iterations;
	}
	if (!density)
		for (size_t i = 0; i < n; ++i)
			kappa[i] *= dt;
	out->iterations = iterations;
	out->error_mean = (float)mean;
	out->error_max = worst;
	out->capped = (mean > tol || worst > DFSPH_MAX_ERROR_FACTOR * tol) && iterations >= cap;
	out->over_budget = over_budget;
}

// The denominator of alpha inside the starting lattice of phase 0: there sum_j m grad W_ij = 0, so it is
// sum_j |m grad W_ij|^2 over the lattice sites within h.
static float lattice_denominator(const sph_settings *s)
{
	const int reach = (int)ceilf(s->h / s->dx);
	double sum = 0.0;
	for (int a = -reach; a <= reach; ++a)
		for (int b = -reach; b <= reach; ++b)
			for (int k = -reach; k <= reach; ++k) {
				const float r2 = s->dx * s->dx * (float)(a * a + b * b + k * k);
				if (r2 == 0.0f || r2 >= s->h2)
					continue;
				const double mg = (double)s->mass * grad_factor(&s->kern, r2);
				sum += mg * mg * r2;
			}
	return (float)sum;
}

hsph_result hsph__dfsph_prepare(hsph_world *w, dfsph_solve_result *divergence)
{
	particle_store *ps = &w->particles;
	dfsph_context c = { w, (float)w->dt_prev, 0, 0, lattice_denominator(&w->sph), 0.0f };
	hsph_result r = reserve_cache(w);
	if (r != HSPH_OK)
		return r;
	hsph__parallel_for(&w->exec, ps->count, alpha_range, &c);
	divergence->iterations = 0;
	divergence->error_mean = divergence->error_max = 0.0f;
	divergence->capped = divergence->over_budget = 0;
	// The divergence of v_n, which the last step (of dt_prev) left: none to remove before the first.
	if (w->dt_prev > 0.0)
		solve(w, (float)w->dt_prev, 0, w->def.divergence_tolerance, divergence);
	hsph__density_pack(w); // the corrected velocities and p = 0 for the force pass's packed records
	return HSPH_OK;
}

void hsph__dfsph_advance(hsph_world *w, double dt, const dfsph_solve_result *divergence)
{
	particle_store *ps = &w->particles;
	hsph_step_stats *st = &w->stats;
	dfsph_solve_result density;
	hsph__integrate_kick(w, dt); // the statistics at t_n, then v* = v_n + dt a_np
	solve(w, (float)dt, 1, w->def.density_tolerance, &density);
	// The pressure over the step: both solves' impulses, dt kappa and dt_prev kappa^v (stored times
	// dt_prev), over dt. A resting column carries its weight with both (the divergence solve removes
	// the compression the last step's correction left): kappa alone read ~35 % low mid-column.
	const float inv_dt = (float)(1.0 / dt);
	for (size_t i = 0; i < ps->count; ++i)
		ps->p[i] = (ps->kappa[i] + ps->kappa_v[i] * inv_dt) * ps->rho[i];
	if (w->boundary.valid) {
		dfsph_context c = { w, (float)dt, 0, 0, 0.0f, 0.0f };
		hsph__parallel_for(&w->exec, ps->count, boundary_force_range, &c);
	}
	st->density_iterations = density.iterations;
	st->density_error_mean = density.error_mean;
	st->density_error_max = density.error_max;
	st->divergence_iterations = divergence->iterations;
	st->divergence_error_mean = divergence->error_mean;
	st->divergence_error_max = divergence->error_max;
	st->solver_capped = (uint32_t)density.capped | (uint32_t)divergence->capped << 1 | (uint32_t)density.over_budget << 2 |
	                    (uint32_t)divergence->over_budget << 3;
}
