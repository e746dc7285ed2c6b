// Leap-frog integration (paper section 3.7) in kick-drift form, with per-block statistics.
//
// State between steps: x_n, the half-step velocity v_{n-1/2} and the previous step dt_{n-1}.
// Given a_n (from x_n and the predicted velocity):
//   v_n       = v_{n-1/2} + dt_{n-1} / 2 a_n   (exactly the given velocity for a fresh particle)
//   v_{n+1/2} = v_n + dt_n / 2 a_n
//   x_{n+1}   = x_n + dt_n v_{n+1/2}
//   v_{n+1}  ~= v_{n+1/2} + dt_n / 2 a_n       (prediction used by the next viscosity evaluation)
// which is the classic v_{n+1/2} = v_{n-1/2} + (dt_{n-1} + dt_n) / 2 a_n for variable steps.
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "parallel.h"
#include "world.h"

typedef struct integrate_context {
	hsph_world *w;
	double dt;
} integrate_context;

// Internal energy per unit mass of p = k (rho - rho0): e = integral of p / rho^2 d rho
// = k (ln(rho / rho0) + rho0 / rho - 1), written with log1p so it does not cancel near rho0.
static double internal_energy(const sph_settings *s, float rho, float rho0)
{
	double u = ((double)rho - rho0) / rho0;
	if (u <= 0.0 && s->clamp_negative_pressure)
		return 0.0;
	if (fabs(u) < 0.03) {
		// The series of ln(1 + u) - u / (1 + u) = sum_{n >= 2} (-1)^n (n - 1) / n u^n to u^12 (the
		// next term is below 1e-16 of the sum): the usual density errors of weakly compressible SPH
		// are a few per cent, and log1p per particle and step was ~2 % of a 100k dam break's profile
		// (docs/performance.md: no change in the pass's time could be told apart from the noise).
		// Estrin's scheme: a chain of ~6 dependent operations instead of Horner's 20.
		double u2 = u * u, u4 = u2 * u2, u8 = u4 * u4;
		double p01 = 1.0 / 2.0 - 2.0 / 3.0 * u, p23 = 3.0 / 4.0 - 4.0 / 5.0 * u;
		double p45 = 5.0 / 6.0 - 6.0 / 7.0 * u, p67 = 7.0 / 8.0 - 8.0 / 9.0 * u;
		double p89 = 9.0 / 10.0 - 10.0 / 11.0 * u;
		double sum = (p01 + p23 * u2) + (p45 + p67 * u2) * u4 + (p89 + 11.0 / 12.0 * u2) * u8;
		return s->stiffness * (u2 * sum);
	}
	return s->stiffness * (log1p(u) - u / (1.0 + u));
}

// Keep the particle inside the box: a last resort behind the wall particles, counted in the stats.
static int clamp_axis(float *x, float *vh, float *v, float lo, float hi)
{
	if (*x < lo) {
		*x = lo;
		if (*vh < 0.0f)
			*vh = 0.0f;
		if (*v < 0.0f)
			*v = 0.0f;
		return 1;
	}
	if (*x > hi) {
		*x = hi;
		if (*vh > 0.0f)
			*vh = 0.0f;
		if (*v > 0.0f)
			*v = 0.0f;
		return 1;
	}
	return 0;
}

static void integrate_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	const integrate_context *ic = context;
	hsph_world *w = ic->w;
	particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	const float dt = (float)ic->dt, half_dt = 0.5f * (float)ic->dt;
	const float half_prev = 0.5f * (float)w->dt_prev;
	const float *lo = s->walls.min, *hi = s->walls.max;

	const float *corr = w->tension_correction;
	const int tension_fix = corr[0] != 0.0f || corr[1] != 0.0f || corr[2] != 0.0f;
	// The arrays in locals: the store to flags (a char type may alias anything) otherwise makes the
	// compiler reload every pointer of the store for each particle.
	float *restrict px = ps->x, *restrict py = ps->y, *restrict pz = ps->z;
	float *restrict pvx = ps->vx, *restrict pvy = ps->vy, *restrict pvz = ps->vz;
	float *restrict pvhx = ps->vhx, *restrict pvhy = ps->vhy, *restrict pvhz = ps->vhz;
	float *restrict pax = ps->ax, *restrict pay = ps->ay, *restrict paz = ps->az;
	const float *restrict prho = ps->rho, *restrict pinv_rho = ps->inv_rho;
	const float *restrict pcurvature = ps->curvature, *restrict pnormal_len = ps->normal_len;
	const float *restrict px_ref = ps->x_ref, *restrict py_ref = ps->y_ref, *restrict pz_ref = ps->z_ref;
	uint8_t *restrict pflags = ps->flags;
	const uint8_t *restrict pphase = ps->phase;
	for (size_t b0 = begin; b0 < end; b0 += PARALLEL_BLOCK) {
		size_t b1 = b0 + PARALLEL_BLOCK < end ? b0 + PARALLEL_BLOCK : end;
		block_stats st = w->blocks[b0 / PARALLEL_BLOCK]; // keeps the density pass's fields
		st.e_kin = st.e_pot = st.e_int = st.rho_sum = st.mass = 0.0;
		st.rho_min = INFINITY;
		st.rho_max = st.v_max2 = 0.0f;
		st.wall_clamps = 0;
		st.displacement2 = 0.0f;
		for (size_t i = b0; i < b1; ++i) {
			if (tension_fix && pcurvature[i] != 0.0f) {
				// Net surface-tension residual, removed as a uniform traction (sph_tension.h):
				// V_i |n_i| / m = |n_i| / rho_i.
				float share = pnormal_len[i] * pinv_rho[i];
				pax[i] += share * corr[0];
				pay[i] += share * corr[1];
				paz[i] += share * corr[2];
			}
			float vx, vy, vz;
			if (pflags[i] & PARTICLE_FRESH) {
				vx = pvx[i];
				vy = pvy[i];
				vz = pvz[i];
			} else {
				vx = pvhx[i] + half_prev * pax[i];
				vy = pvhy[i] + half_prev * pay[i];
				vz = pvhz[i] + half_prev * paz[i];
			}
			// Statistics of the state at t_n: exact leap-frog velocity, positions, densities.
			float v2 = vx * vx + vy * vy + vz * vz;
			float rho = prho[i];
			const unsigned phase = pphase[i];
			const double m = s->phase_mass[phase];
			st.mass += m;
			st.e_kin += 0.5 * m * v2;
			st.e_pot -= m * ((double)s->gravity[0] * (px[i] - lo[0]) + (double)s->gravity[1] * (py[i] - lo[1]) +
			                 (double)s->gravity[2] * (pz[i] - lo[2]));
			st.e_int += m * internal_energy(s, rho, s->phase_rho0[phase]);
			st.rho_sum += rho;
			st.rho_min = rho < st.rho_min ? rho : st.rho_min;
			st.rho_max = rho > st.rho_max ? rho : st.rho_max;
			st.v_max2 = v2 > st.v_max2 ? v2 : st.v_max2;

			float vhx = vx + half_dt * pax[i];
			float vhy = vy + half_dt * pay[i];
			float vhz = vz + half_dt * paz[i];
			float x = px[i] + dt * vhx, y = py[i] + dt * vhy, z = pz[i] + dt * vhz;
			vx = vhx + half_dt * pax[i];
			vy = vhy + half_dt * pay[i];
			vz = vhz + half_dt * paz[i];
			int clamped = clamp_axis(&x, &vhx, &vx, lo[0], hi[0]);
			clamped |= clamp_axis(&y, &vhy, &vy, lo[1], hi[1]);
			clamped |= clamp_axis(&z, &vhz, &vz, lo[2], hi[2]);
			st.wall_clamps += (uint32_t)clamped;
			float ex = x - px_ref[i], ey = y - py_ref[i], ez = z - pz_ref[i];
			float d2 = ex * ex + ey * ey + ez * ez;
			st.displacement2 = d2 > st.displacement2 ? d2 : st.displacement2;
			px[i] = x;
			py[i] = y;
			pz[i] = z;
			pvhx[i] = vhx;
			pvhy[i] = vhy;
			pvhz[i] = vhz;
			pvx[i] = vx;
			pvy[i] = vy;
			pvz[i] = vz;
			pflags[i] &= (uint8_t)~PARTICLE_FRESH;
		}
		w->blocks[b0 / PARALLEL_BLOCK] = st;
	}
}

void hsph_integrate_pass(hsph_world *w, double dt)
{
	particle_store *ps = &w->particles;
	integrate_context ic = { w, dt };
	hsph_parallel_for(&w->exec, ps->count, integrate_range, &ic);

	// Combine the blocks in order: the same sums whatever the thread count.
	size_t nblocks = (ps->count + PARALLEL_BLOCK - 1) / PARALLEL_BLOCK;
	hsph_step_stats *st = &w->stats;
	double e_kin = 0.0, e_pot = 0.0, e_int = 0.0, rho_sum = 0.0, mass = 0.0;
	float rho_min = INFINITY, rho_max = 0.0f, v2 = 0.0f, disp2 = 0.0f;
	uint32_t clamps = 0;
	uint64_t neighbours = 0;
	for (size_t b = 0; b < nblocks; ++b) {
		const block_stats *bs = &w->blocks[b];
		e_kin += bs->e_kin;
		e_pot += bs->e_pot;
		e_int += bs->e_int;
		mass += bs->mass;
		rho_sum += bs->rho_sum;
		rho_min = bs->rho_min < rho_min ? bs->rho_min : rho_min;
		rho_max = bs->rho_max > rho_max ? bs->rho_max : rho_max;
		v2 = bs->v_max2 > v2 ? bs->v_max2 : v2;
		clamps += bs->wall_clamps;
		neighbours += bs->neighbours;
		disp2 = bs->displacement2 > disp2 ? bs->displacement2 : disp2;
	}
	w->max_displacement = sqrtf(disp2);
	double n = (double)ps->count;
	st->particles = (uint32_t)ps->count;
	st->mass = mass;
	st->e_kin = e_kin;
	st->e_pot = e_pot;
	st->e_int = e_int;
	st->rho_mean = n > 0 ? (float)(rho_sum / n) : 0.0f;
	st->rho_min = n > 0 ? rho_min : 0.0f;
	st->rho_max = rho_max;
	st->v_max = sqrtf(v2);
	st->wall_clamps = clamps;
	st->neighbours_mean = n > 0 ? (float)((double)neighbours / n) : 0.0f;
	st->gradient_scale = w->gradient_scale;
}
