// Force pass: pressure (eq. 8 or the symmetric form), viscosity (eq. 10) and gravity (eq. 9), as
// accelerations a_i = f_i / rho_i (eq. 7). Each particle gathers over its own neighbour list in a
// fixed order: no writes to other particles, so the result is the same for any thread count.
//
// Written with the particle volumes V = m / rho of the density pass (number-density form, which
// several phases of different mass need): the pair force of the symmetric pressure is
// -(p_i V_i^2 + p_j V_j^2) grad W and that of the viscosity mu_ij V_i V_j (v_j - v_i) lap W, both
// antisymmetric, divided by m_i. With one phase this is exactly eq. 10 and the usual symmetric form
// -m sum (p_i / rho_i^2 + p_j / rho_j^2) grad W. Between phases mu_ij = (mu_i + mu_j) / 2, and lap W's
// coefficient is always the pair's mean of the two particles' (the viscosity correction,
// sph_density.c), which keeps the pair term antisymmetric.
//
// With surface tension the same neighbour loop also sums the colour-field normals (eq. 11), and a
// second loop over the surface particles adds the curvature and tension force (sph_tension.h).
#include <math.h>
#include <stdint.h>

#include "fluid/neighbours.h"
#include "base/parallel.h"
#include "base/simd.h"
#include "fluid/sph_tension.h"
#include "world/world.h"

// What finish_particle needs besides the particle: the half step of the leap-frog velocity and the
// blow-up speed.
typedef struct step_limits {
	float half_prev;
	float speed_limit2;
} step_limits;

static step_limits limits_of(const hsph_world *w)
{
	step_limits l;
	l.half_prev = 0.5f * (float)w->dt_prev;
	// Weakly compressible SPH needs flow speeds well below the sound speed; a particle faster than
	// BLOW_UP_MACH times it (with the corrected sound speed sqrt(alpha k)) means the step diverged.
	l.speed_limit2 = blow_up_speed_limit2(w);
	return l;
}

// Gravity (eq. 9 divided by rho_i), the stored acceleration, and the largest acceleration and speed
// (CFL limit) or the blow-up check of particle i. Gravity is added last, after the tension force of
// a surface particle, so the sums are those of the unfused passes bit for bit.
static void finish_particle(hsph_world *w, size_t i, float ax, float ay, float az, step_limits l,
                            chunk_result *res)
{
	particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	const float half_prev = l.half_prev, speed_limit2 = l.speed_limit2;
	const float rho_i = ps->rho[i];
	const unsigned phase_i = ps->phase[i];
	ax += s->gravity[0];
	ay += s->gravity[1];
	az += s->gravity[2];
	ps->ax[i] = ax;
	ps->ay[i] = ay;
	ps->az[i] = az;
	// The leap-frog velocity at this time, for the CFL limit and the blow-up check.
	float v[3];
	leapfrog_velocity_now(ps, i, half_prev, v);
	float a2 = ax * ax + ay * ay + az * az;
	float v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
	int bad = blow_up_reason(a2, rho_i, s->phase_rho0[phase_i], v2, speed_limit2);
	if (bad) {
		// The first of the chunk in particle order, also when the surface particles are finished
		// after the others (tension_range).
		if (i < res->bad_index) {
			res->bad_index = i;
			res->bad_reason = bad;
		}
		return;
	}
	res->a_max2 = a2 > res->a_max2 ? a2 : res->a_max2;
	res->v_max2 = v2 > res->v_max2 ? v2 : res->v_max2;
}

// What the lane loop of one particle needs.
typedef struct pair_constants {
	float xi, yi, zi, vxi, vyi, vzi;
	float h, min_r, visc_i, visc_scale_i, neg_pressure_i, p_term_i, spiky_grad;
	float h2, grad_c, h2_3;
} pair_constants;

// Viscosity and symmetric pressure of the fluid entries of one list (one viscosity), and with
// `colour` the colour-field gradient, with `laplacian` its Laplacian (the paper model of eq. 12):
// sums[0..2] the acceleration, [3..5] n, [6] the Laplacian. Entry k goes into lane k % 4 (simd.h);
// the neighbour's x y z V and vx vy vz pV^2 come from the density pass's packed records. Entries in
// the skin beyond h get hr = 0 and h^2 - r^2 clamped to 0, which zeroes every term.
static inline void fluid_pair_sums(const particle_store *ps, const pair_constants *c, uint32_t self,
                                   const uint32_t *list, uint32_t count, int colour, int laplacian, float sums[7])
{
	const f4 xi = f4_set1(c->xi), yi = f4_set1(c->yi), zi = f4_set1(c->zi);
	const f4 vxi = f4_set1(c->vxi), vyi = f4_set1(c->vyi), vzi = f4_set1(c->vzi);
	const f4 h = f4_set1(c->h), min_r = f4_set1(c->min_r), visc_i = f4_set1(c->visc_i);
	const f4 visc_scale_i = f4_set1(c->visc_scale_i);
	const f4 neg_pressure_i = f4_set1(c->neg_pressure_i), p_term_i = f4_set1(c->p_term_i);
	const f4 spiky_grad = f4_set1(c->spiky_grad), h2 = f4_set1(c->h2), grad_c = f4_set1(c->grad_c);
	const f4 h2_3 = f4_set1(c->h2_3), seven = f4_set1(7.0f), zero = f4_zero();
	f4 ax = zero, ay = zero, az = zero, nx = zero, ny = zero, nz = zero, lap = zero;
	for (uint32_t k = 0; k < count; k += SIMD_LANES) {
		uint32_t j[SIMD_LANES];
		const f4 mask = simd_entries(list, k, count, self, j);
		f4 xj, yj, zj, vol_j, vxj, vyj, vzj, p_term_j;
		f4_gather4(ps->pos_vol, j, &xj, &yj, &zj, &vol_j);
		f4_gather4(ps->vel_pterm, j, &vxj, &vyj, &vzj, &p_term_j);
		const f4 visc_scale_j = f4_gather(ps->visc_scale, j);
		f4 dx = f4_sub(xi, xj), dy = f4_sub(yi, yj), dz = f4_sub(zi, zj);
		f4 r2 = f4_add(f4_add(f4_mul(dx, dx), f4_mul(dy, dy)), f4_mul(dz, dz));
		f4 r = f4_sqrt(r2);
		f4 hr = f4_max(f4_sub(h, r), zero);
		// Viscosity, eq. 10 divided by rho_i: mu V_i V_j (v_j - v_i) lap W_visc / m_i (eq. 16), lap W's
		// coefficient the pair's mean (visc_i holds the 1/2; sph_density.c: viscous_scale).
		f4 visc = f4_mul(f4_mul(f4_mul(visc_i, f4_add(visc_scale_i, visc_scale_j)), vol_j), hr);
		// grad W_ij = g (x_i - x_j) with the spiky dW/dr (eq. 14); for coincident particles the
		// direction is undefined and |x_i - x_j| < min_r keeps the term harmless.
		f4 g = f4_div(f4_mul(f4_mul(spiky_grad, hr), hr), f4_max(r, min_r));
		f4 coef = f4_mul(f4_mul(neg_pressure_i, f4_add(p_term_i, p_term_j)), g);
		ax = f4_add(ax, f4_and(f4_add(f4_mul(visc, f4_sub(vxj, vxi)), f4_mul(coef, dx)), mask));
		ay = f4_add(ay, f4_and(f4_add(f4_mul(visc, f4_sub(vyj, vyi)), f4_mul(coef, dy)), mask));
		az = f4_add(az, f4_and(f4_add(f4_mul(visc, f4_sub(vzj, vzi)), f4_mul(coef, dz)), mask));
		if (colour) {
			f4 dq = f4_max(f4_sub(h2, r2), zero);
			f4 grad = f4_and(f4_mul(f4_mul(f4_mul(vol_j, grad_c), dq), dq), mask); // times x_i - x_j
			nx = f4_add(nx, f4_mul(grad, dx));
			ny = f4_add(ny, f4_mul(grad, dy));
			nz = f4_add(nz, f4_mul(grad, dz));
			if (laplacian) {
				f4 term = f4_mul(f4_mul(f4_mul(vol_j, grad_c), dq), f4_sub(h2_3, f4_mul(seven, r2)));
				lap = f4_add(lap, f4_and(term, mask));
			}
		}
	}
	sums[0] = f4_sum(ax);
	sums[1] = f4_sum(ay);
	sums[2] = f4_sum(az);
	sums[3] = f4_sum(nx);
	sums[4] = f4_sum(ny);
	sums[5] = f4_sum(nz);
	sums[6] = f4_sum(lap);
}

static void forces_range(void *context, size_t begin, size_t end, int chunk)
{
	hsph_world *w = context;
	particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	// The chunk's maxima are kept here and stored once at the end. Stored per particle into
	// w->chunk_results, whose entries then shared a cache line, they made each of 2 threads ~1.5x
	// slower per particle (the entries are padded now, parallel.h, but a local also stays in registers).
	chunk_result local, *res = &local;
	const float mu = s->viscosity;
	const int mixed_viscosity = !s->uniform_viscosity;
	const int symmetric = s->pressure_form == HSPH_PRESSURE_SYMMETRIC;
	// Gradient correction (sph_density.c), 1 when off; times 0 with dfsph (no pressure here).
	const float alpha = w->gradient_scale * s->force_pressure;
	const float min_r = 1e-6f * s->h;
	// Surface tension: the colour-field gradient n (eq. 11 differentiated: sum_j V_j grad W_poly6,
	// V_j = m_j / rho_j) over the same list entries, and its Laplacian where the paper model of
	// eq. 12 needs it.
	const int colour = s->surface_tension > 0.0f;
	const int laplacian = colour && s->tension_model == HSPH_TENSION_PAPER;
	const float h2 = s->h2, grad_c = s->kern.poly6_grad, h2_3 = 3.0f * h2;
	// Laplacian of poly6 at r = 0: the particle's own term (its gradient term is zero).
	const float lap_self = s->kern.poly6_grad * h2 * 3.0f * h2;
	const float threshold = s->tension_threshold;
	// Next to tissue or a tool whose pseudo-particles fill in the density (wall_delta), the colour
	// field still sees no fluid beyond the wall, and |n| there is as large as at a free surface: on
	// scenes/vessel_flow.ini half the particles were taken for surface particles, nine in ten of
	// them only for the vessel wall. A particle whose neighbourhood the wall fills (its Shepard sum
	// with the wall's share is that of the interior) is not at a free surface: its normal is
	// dropped, so it gets no curvature and no tension force and does not count as a reliable normal
	// in its neighbours' curvature (docs/physics.md). The box walls' images fill the colour field
	// itself and need no such rule.
	const int wall_fills = colour && w->coupling_density;
	const float filled_vol = s->volume / INTERIOR_SHEPARD; // V0 sum_w >= INTERIOR_SHEPARD <=> vol <= this
	const step_limits limits = limits_of(w);

	res->a_max2 = 0.0f;
	res->v_max2 = 0.0f;
	res->nu_max = 0.0f;
	res->bad_index = SIZE_MAX;
	for (size_t b = begin / PARALLEL_BLOCK; b * PARALLEL_BLOCK < end; ++b) {
		block_stats *bs = &w->blocks[b];
		bs->tension_force[0] = bs->tension_force[1] = bs->tension_force[2] = 0.0;
		bs->tension_measure = 0.0;
		bs->tension_walls = 0;
	}
	neighbour_walk walk = neighbour_walk_of(w, chunk);
	for (size_t i = begin; i < end; ++i) {
		const float xi = ps->x[i], yi = ps->y[i], zi = ps->z[i];
		const float vxi = ps->vx[i], vyi = ps->vy[i], vzi = ps->vz[i];
		const float p_i = ps->p[i];
		const float inv_rho_i = ps->inv_rho[i], vol_i = ps->vol[i];
		const float p_term_i = ps->p_term[i];
		const unsigned phase_i = ps->phase[i];
		const float inv_m_i = s->phase_inv_mass[phase_i];
		const float mu_i = ps->mu[i];
		if (mixed_viscosity) {
			// The viscous limit of the step is the most viscous particle's (world.c, viscous_dt).
			float nu_i = mu_i / s->phase_rho0[phase_i];
			res->nu_max = nu_i > res->nu_max ? nu_i : res->nu_max;
		}
		uint32_t count, images;
		const uint32_t *list = neighbour_walk_next(&walk, ps, i, &count, &images);
		// mu V_i / m_i (eq. 10 / rho_i: V_i / m_i = 1 / rho_i), halved for the pair's mean of the two
		// particles' lap W coefficients (sph_density.c: viscous_scale) and with several viscosities
		// for that of mu too; times the sum of the coefficients, V_j and (v_j - v_i) per pair. With
		// every coefficient s->visc_lap the products are those of mu V_i / m_i s->visc_lap exactly.
		const float visc_i = (mixed_viscosity ? 0.25f : 0.5f * mu) * vol_i * inv_m_i;
		const float visc_scale_i = ps->visc_scale[i];
		// Symmetric pressure: -(alpha / m_i) (p_i V_i^2 + p_j V_j^2) grad W.
		const float pressure_i = alpha * inv_m_i;
		const float h = s->kern.h;
		float ax = 0.0f, ay = 0.0f, az = 0.0f;
		float nx = 0.0f, ny = 0.0f, nz = 0.0f, lap = vol_i * lap_self;

		// List entries in the skin beyond h (neighbours.h) get hr = 0 (and h^2 - r^2 clamped to 0),
		// which zeroes every term; a near list has none of them.
		if (!mixed_viscosity && symmetric) {
			// The usual case (one viscosity, symmetric pressure): the pair terms in lanes (simd.h),
			// specialised for the three surface-tension settings.
			const pair_constants pc = { xi, yi, zi, vxi, vyi, vzi, h, min_r, visc_i, visc_scale_i, -pressure_i, p_term_i,
			                            s->kern.spiky_grad, h2, grad_c, h2_3 };
			float sums[7];
			if (!colour)
				fluid_pair_sums(ps, &pc, (uint32_t)i, list, count, 0, 0, sums);
			else if (!laplacian)
				fluid_pair_sums(ps, &pc, (uint32_t)i, list, count, 1, 0, sums);
			else
				fluid_pair_sums(ps, &pc, (uint32_t)i, list, count, 1, 1, sums);
			ax = sums[0];
			ay = sums[1];
			az = sums[2];
			nx = sums[3];
			ny = sums[4];
			nz = sums[5];
			lap += sums[6];
		} else
		for (uint32_t k = 0; k < count; ++k) {
			const uint32_t j = list[k];
			float dx = xi - ps->x[j], dy = yi - ps->y[j], dz = zi - ps->z[j];
			float r2 = dx * dx + dy * dy + dz * dz;
			float r = sqrtf(r2);
			float hr = h - r > 0.0f ? h - r : 0.0f;
			// Viscosity, eq. 10 divided by rho_i: mu m (v_j - v_i) / (rho_i rho_j) lap W_visc (eq. 16)
			// with one phase; the pair term is antisymmetric, so momentum is conserved.
			float visc = visc_i * (visc_scale_i + ps->visc_scale[j]) * (mixed_viscosity ? mu_i + ps->mu[j] : 1.0f) *
			             ps->vol[j] * hr;
			ax += visc * (ps->vx[j] - vxi);
			ay += visc * (ps->vy[j] - vyi);
			az += visc * (ps->vz[j] - vzi);
			// grad W_ij = g (x_i - x_j) with the spiky dW/dr (eq. 14); for coincident particles the
			// direction is undefined and |x_i - x_j| < min_r keeps the term harmless.
			float g = s->kern.spiky_grad * hr * hr / (r > min_r ? r : min_r);
			// eq. 8 as an acceleration: -(1 / rho_i) sum_j m_j (p_i + p_j) / (2 rho_j) grad W.
			float pressure = symmetric ? pressure_i * (p_term_i + ps->p_term[j])
			                           : alpha * 0.5f * (p_i + ps->p[j]) * inv_rho_i * ps->vol[j];
			float coef = -pressure * g;
			ax += coef * dx;
			ay += coef * dy;
			az += coef * dz;
			if (colour) {
				float dq = h2 - r2 > 0.0f ? h2 - r2 : 0.0f;
				float grad = ps->vol[j] * grad_c * dq * dq;
				nx += grad * dx;
				ny += grad * dy;
				nz += grad * dz;
				if (laplacian)
					lap += ps->vol[j] * grad_c * dq * (h2_3 - 7.0f * r2);
			}
		}

		if (images) {
			// Wall images (walls.h): j reflected across the faces near i, with j's density, the
			// hydrostatic continuation of j's pressure and velocity -v_j (no-slip). The colour field
			// counts them too, so a wall is not a surface.
			// Across a seam (walls.h) the image is j itself, moved: j's velocity, no continuation.
			const wall_frame frame = wall_frame_of(&s->walls, ps->wall_sides[i]);
			for (uint32_t k = count; k < count + images; ++k) {
				const uint32_t entry = list[k];
				const uint32_t j = entry & WALL_INDEX_MASK;
				const unsigned code = entry >> WALL_IMAGE_SHIFT;
				const float pj[3] = { ps->x[j], ps->y[j], ps->z[j] };
				float xg[3];
				wall_image(&frame, code, pj, xg);
				float dx = xi - xg[0], dy = yi - xg[1], dz = zi - xg[2];
				float r2 = dx * dx + dy * dy + dz * dz;
				float r = sqrtf(r2);
				float hr = h - r > 0.0f ? h - r : 0.0f;
				float vol_j = ps->vol[j];
				float visc = visc_i * (visc_scale_i + ps->visc_scale[j]) * (mixed_viscosity ? mu_i + ps->mu[j] : 1.0f) *
				             vol_j * hr;
				if (wall_mirrored(&frame, code)) {
					ax -= visc * (ps->vx[j] + vxi);
					ay -= visc * (ps->vy[j] + vyi);
					az -= visc * (ps->vz[j] + vzi);
				} else {
					ax += visc * (ps->vx[j] - vxi);
					ay += visc * (ps->vy[j] - vyi);
					az += visc * (ps->vz[j] - vzi);
				}
				float p_g = ps->p[j] + ps->rho[j] * wall_hydrostatic(&frame, s->gravity, xg, pj);
				if (p_g < 0.0f && s->clamp_negative_pressure)
					p_g = 0.0f;
				float g = s->kern.spiky_grad * hr * hr / (r > min_r ? r : min_r);
				float pressure = symmetric ? pressure_i * (p_term_i + p_g * vol_j * vol_j)
				                           : alpha * 0.5f * (p_i + p_g) * inv_rho_i * vol_j;
				float coef = -pressure * g;
				ax += coef * dx;
				ay += coef * dy;
				az += coef * dz;
				if (colour) {
					float dq = h2 - r2 > 0.0f ? h2 - r2 : 0.0f;
					float grad = vol_j * grad_c * dq * dq;
					nx += grad * dx;
					ny += grad * dy;
					nz += grad * dz;
					if (laplacian)
						lap += vol_j * grad_c * dq * (h2_3 - 7.0f * r2);
				}
			}
		}

		if (colour) {
			float len = sqrtf(nx * nx + ny * ny + nz * nz);
			if (wall_fills && ps->wall_delta[i] > 0.0f && vol_i <= filled_vol)
				len = 0.0f; // the wall's side, not a free surface (above)
			float inv = len > 0.0f ? 1.0f / len : 0.0f;
			ps->normal_x[i] = nx * inv;
			ps->normal_y[i] = ny * inv;
			ps->normal_z[i] = nz * inv;
			ps->normal_len[i] = len;
			if (laplacian)
				ps->color_lap[i] = lap; // read by the paper model's curvature only
			if (len > threshold) {
				// At the surface: its curvature needs the normals of all its neighbours, so
				// tension_range adds the tension force and gravity and checks it after this pass.
				ps->ax[i] = ax;
				ps->ay[i] = ay;
				ps->az[i] = az;
				continue;
			}
			ps->curvature[i] = 0.0f; // not at the surface: eq. 12 acts only where |n| is large
		}
		finish_particle(w, i, ax, ay, az, limits, res);
	}
	w->chunk_results[chunk] = local;
}

// After forces_range, with every normal of the step known: the curvature and tension force of the
// surface particles, which forces_range left without gravity and unchecked.
static void tension_range(void *context, size_t begin, size_t end, int chunk)
{
	hsph_world *w = context;
	particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	chunk_result local = w->chunk_results[chunk], *res = &local; // see forces_range
	const float threshold = s->tension_threshold;
	const step_limits limits = limits_of(w);

	neighbour_walk walk = neighbour_walk_of(w, chunk);
	for (size_t i = begin; i < end; ++i) {
		uint32_t fluid, images;
		const uint32_t *list = neighbour_walk_next(&walk, ps, i, &fluid, &images);
		if (!(ps->normal_len[i] > threshold))
			continue; // finished by forces_range
		float kappa = hsph__tension_curvature(w, list, fluid, images, i);
		ps->curvature[i] = kappa;
		float ax = ps->ax[i], ay = ps->ay[i], az = ps->az[i];
		if (kappa != 0.0f) {
			float tension[3];
			hsph__tension_acceleration(w, i, tension);
			ax += tension[0];
			ay += tension[1];
			az += tension[2];
			const float m_i = s->phase_mass[ps->phase[i]];
			block_stats *bs = &w->blocks[i / PARALLEL_BLOCK];
			bs->tension_force[0] += (double)m_i * tension[0];
			bs->tension_force[1] += (double)m_i * tension[1];
			bs->tension_force[2] += (double)m_i * tension[2];
			bs->tension_measure += (double)ps->vol[i] * ps->normal_len[i];
			bs->tension_walls |= ps->wall_sides[i] & 7u & ~s->walls.periodic; // (a seam holds nothing)
		}
		finish_particle(w, i, ax, ay, az, limits, res);
	}
	w->chunk_results[chunk] = local;
}

hsph_result hsph__force_pass(hsph_world *w, float *a_max, float *v_max)
{
	particle_store *ps = &w->particles;
	if (hsph__parallel_chunk_count(ps->count, w->workers) != w->nbr_chunks)
		return hsph__world_fail(w, HSPH_ERROR_STATE, "internal: force pass chunking differs from the list build");
	if (ps->count > 0 && w->near_lists && !w->near_valid)
		return hsph__world_fail(w, HSPH_ERROR_STATE, "internal: force pass without a density pass on these lists");
	hsph__parallel_for(&w->exec, ps->count, forces_range, w);
	if (w->sph.surface_tension > 0.0f)
		hsph__parallel_for(&w->exec, ps->count, tension_range, w);
	w->near_valid = 0; // the step (or the recovery) moves the particles next
	float a2 = 0.0f, v2 = 0.0f, nu = 0.0f;
	for (int c = 0; c < w->nbr_chunks; ++c) {
		const chunk_result *r = &w->chunk_results[c];
		if (r->bad_index != SIZE_MAX) {
			size_t i = r->bad_index;
			const char *what = r->bad_reason == BLOW_UP_DENSITY_HIGH ? "density far above rest (more than 3 rho0)"
			                   : r->bad_reason == BLOW_UP_SPEED      ? "speed above the sound speed"
			                   : !isfinite(ps->rho[i])               ? "non-finite density"
			                   : !isfinite(ps->ax[i] + ps->ay[i] + ps->az[i]) ? "non-finite acceleration"
			                                                                  : "non-finite velocity";
			return hsph__world_fail(w, HSPH_ERROR_UNSTABLE,
			                       "simulation blew up at t = %.6g s: particle id %u has a %s (position %g %g %g m, "
			                       "density %g kg/m^3); reduce the time step or raise the stiffness",
			                       w->time, ps->id[i], what, ps->x[i], ps->y[i], ps->z[i], ps->rho[i]);
		}
		a2 = r->a_max2 > a2 ? r->a_max2 : a2;
		v2 = r->v_max2 > v2 ? r->v_max2 : v2;
		nu = r->nu_max > nu ? r->nu_max : nu;
	}
	w->nu_max = nu;
	*a_max = sqrtf(a2);
	*v_max = sqrtf(v2);
	if (w->sph.surface_tension > 0.0f && w->sph.tension_model == HSPH_TENSION_MORRIS)
		hsph__tension_momentum_correction(w);
	else
		w->tension_correction[0] = w->tension_correction[1] = w->tension_correction[2] = 0.0f;
	return HSPH_OK;
}
