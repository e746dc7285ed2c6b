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

#include "base/parallel.h"
#include "base/simd.h"
#include "world/world.h"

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

// Whether one of the four particles from i on is fresh (its v_n is its given velocity, not the kick
// from v_{n-1/2}): such a group is taken one particle at a time.
static inline int group_has_fresh(const particle_store *ps, size_t i)
{
	const uint8_t *flags = ps->flags + i;
	return ((flags[0] | flags[1] | flags[2] | flags[3]) & PARTICLE_FRESH) != 0;
}

// Partial sums of the statistics, one per lane (particle b0 + j of a block in lane j % 4).
typedef struct stat_lanes {
	double e_kin[SIMD_LANES], e_pot[SIMD_LANES], e_int[SIMD_LANES], rho_sum[SIMD_LANES], mass[SIMD_LANES];
	float rho_min, rho_max, v_max2;
} stat_lanes;

static void add_to_lane(stat_lanes *acc, int l, double mass, double kin, double pot, double eint, float rho, float v2)
{
	acc->mass[l] += mass;
	acc->e_kin[l] += kin;
	acc->e_pot[l] -= pot;
	acc->e_int[l] += eint;
	acc->rho_sum[l] += rho;
	acc->rho_min = rho < acc->rho_min ? rho : acc->rho_min;
	acc->rho_max = rho > acc->rho_max ? rho : acc->rho_max;
	acc->v_max2 = v2 > acc->v_max2 ? v2 : acc->v_max2;
}

// The terms of particle i in double, into lane l: fresh particles, mixed phases, the block's tail.
static void particle_statistics(const hsph_world *w, size_t i, float half_prev, stat_lanes *acc, int l)
{
	const particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	const float *lo = s->walls.min;
	float v[3];
	leapfrog_velocity_now(ps, i, half_prev, v);
	const float v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
	const unsigned phase = ps->phase[i];
	const double m = s->phase_mass[phase];
	const float *g = s->energy_gravity;
	const double height = (double)g[0] * (ps->x[i] - lo[0]) + (double)g[1] * (ps->y[i] - lo[1]) +
	                      (double)g[2] * (ps->z[i] - lo[2]);
	add_to_lane(acc, l, m, 0.5 * m * v2, m * height, m * internal_energy(s, ps->rho[i], s->phase_rho0[phase]),
	            ps->rho[i], v2);
}

// The internal energy per unit mass of four particles of one phase in single precision: the series
// of internal_energy where |u| < 0.03 (0 where u <= 0 with the pressure clamped), internal_energy in
// double on the lanes beyond. Horner's scheme to u^6 (the next term is below 1e-10 of the sum): the
// powers of Estrin's scheme (u^8) are subnormal floats for |u| < 1e-5, which the FPU takes slowly
// (16 % of the pass's samples fell on one multiply; Horner's form: 0.22 -> 0.16 ms, 16k particles).
static f4 internal_energy4(const sph_settings *s, f4 rho, float rho0, float inv_rho0)
{
	const f4 u = f4_mul(f4_sub(rho, f4_set1(rho0)), f4_set1(inv_rho0));
	f4 sum = f4_set1(7.0f / 8.0f);
	sum = f4_add(f4_set1(-6.0f / 7.0f), f4_mul(u, sum));
	sum = f4_add(f4_set1(5.0f / 6.0f), f4_mul(u, sum));
	sum = f4_add(f4_set1(-4.0f / 5.0f), f4_mul(u, sum));
	sum = f4_add(f4_set1(3.0f / 4.0f), f4_mul(u, sum));
	sum = f4_add(f4_set1(-2.0f / 3.0f), f4_mul(u, sum));
	sum = f4_add(f4_set1(1.0f / 2.0f), f4_mul(u, sum));
	const f4 u2 = f4_mul(u, u);
	f4 e = f4_mul(f4_set1(s->stiffness), f4_mul(u2, sum));
	if (s->clamp_negative_pressure)
		e = f4_and(e, f4_less(f4_zero(), u));
	const unsigned beyond = (unsigned)f4_movemask(f4_less(f4_set1(0.03f * 0.03f), u2));
	if (beyond == 0)
		return e;
	float out[SIMD_LANES], r[SIMD_LANES];
	f4_store(out, e);
	f4_store(r, rho);
	for (int l = 0; l < SIMD_LANES; ++l)
		if (beyond & (1u << l))
			out[l] = (float)internal_energy(s, r[l], rho0);
	return f4_load(out);
}

// The statistics of the block [b0, b1) at t_n: exact leap-frog velocity, positions, densities. Four
// particles at a time in single precision, read straight from the arrays, where none is fresh and
// all are of one phase, summed in four float lanes (64 terms each at most: ~1e-6 of the block's
// sum); the others one by one in double, in four double lanes. Both are added in a fixed order at
// the end: the same bits for any thread count. One particle at a time in double, the statistics
// took 60 % of the integration pass (16k particles in cache, one thread: 0.20 ms with them, 0.08
// without). The mass is summed in double from the phases' masses, so its sum is exact in any
// particle order (a test checks it is constant).
static void block_statistics(const hsph_world *w, size_t b0, size_t b1, float half_prev, block_stats *st)
{
	const particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	const float *lo = s->walls.min;
	const float *g = s->energy_gravity;
	const f4 g0 = f4_set1(g[0]), g1 = f4_set1(g[1]), g2 = f4_set1(g[2]);
	const f4 lo0 = f4_set1(lo[0]), lo1 = f4_set1(lo[1]), lo2 = f4_set1(lo[2]), half_prev4 = f4_set1(half_prev);
	stat_lanes acc; // the particles taken one by one
	memset(&acc, 0, sizeof acc);
	acc.rho_min = INFINITY;
	f4 kin = f4_zero(), pot = f4_zero(), eint = f4_zero(), rho_sum = f4_zero();
	f4 rho_min = f4_set1(INFINITY), rho_max = f4_zero(), v_max2 = f4_zero();
	double mass = 0.0;
	size_t i = b0;
	for (; i + SIMD_LANES <= b1; i += SIMD_LANES) {
		const uint8_t *phase = ps->phase + i;
		if (group_has_fresh(ps, i) || phase[1] != phase[0] || phase[2] != phase[0] || phase[3] != phase[0]) {
			for (int l = 0; l < SIMD_LANES; ++l)
				particle_statistics(w, i + (size_t)l, half_prev, &acc, l);
			continue;
		}
		const float m = s->phase_mass[phase[0]], rho0 = s->phase_rho0[phase[0]];
		const f4 vx = f4_add(f4_load(ps->vhx + i), f4_mul(half_prev4, f4_load(ps->ax + i)));
		const f4 vy = f4_add(f4_load(ps->vhy + i), f4_mul(half_prev4, f4_load(ps->ay + i)));
		const f4 vz = f4_add(f4_load(ps->vhz + i), f4_mul(half_prev4, f4_load(ps->az + i)));
		const f4 v2 = f4_add(f4_add(f4_mul(vx, vx), f4_mul(vy, vy)), f4_mul(vz, vz));
		const f4 height = f4_add(f4_add(f4_mul(g0, f4_sub(f4_load(ps->x + i), lo0)), f4_mul(g1, f4_sub(f4_load(ps->y + i), lo1))),
		                         f4_mul(g2, f4_sub(f4_load(ps->z + i), lo2)));
		const f4 rho = f4_load(ps->rho + i), m4 = f4_set1(m);
		kin = f4_add(kin, f4_mul(f4_mul(f4_set1(0.5f), m4), v2));
		pot = f4_sub(pot, f4_mul(m4, height));
		eint = f4_add(eint, f4_mul(m4, internal_energy4(s, rho, rho0, 1.0f / rho0)));
		rho_sum = f4_add(rho_sum, rho);
		rho_min = f4_select(f4_less(rho, rho_min), rho, rho_min);
		rho_max = f4_max(rho, rho_max);
		v_max2 = f4_max(v2, v_max2);
		mass += 4.0 * (double)m;
	}
	for (int l = 0; i < b1; ++i, ++l)
		particle_statistics(w, i, half_prev, &acc, l);
	float k4[SIMD_LANES], p4[SIMD_LANES], e4[SIMD_LANES], r4[SIMD_LANES], lo4[SIMD_LANES], hi4[SIMD_LANES], v4[SIMD_LANES];
	f4_store(k4, kin);
	f4_store(p4, pot);
	f4_store(e4, eint);
	f4_store(r4, rho_sum);
	f4_store(lo4, rho_min);
	f4_store(hi4, rho_max);
	f4_store(v4, v_max2);
	st->e_kin = ((acc.e_kin[0] + acc.e_kin[1]) + (acc.e_kin[2] + acc.e_kin[3])) + (((double)k4[0] + k4[1]) + ((double)k4[2] + k4[3]));
	st->e_pot = ((acc.e_pot[0] + acc.e_pot[1]) + (acc.e_pot[2] + acc.e_pot[3])) + (((double)p4[0] + p4[1]) + ((double)p4[2] + p4[3]));
	st->e_int = ((acc.e_int[0] + acc.e_int[1]) + (acc.e_int[2] + acc.e_int[3])) + (((double)e4[0] + e4[1]) + ((double)e4[2] + e4[3]));
	st->rho_sum = ((acc.rho_sum[0] + acc.rho_sum[1]) + (acc.rho_sum[2] + acc.rho_sum[3])) + (((double)r4[0] + r4[1]) + ((double)r4[2] + r4[3]));
	st->mass = ((acc.mass[0] + acc.mass[1]) + (acc.mass[2] + acc.mass[3])) + mass;
	float rmin = acc.rho_min, rmax = acc.rho_max, vmax = acc.v_max2;
	for (int l = 0; l < SIMD_LANES; ++l) {
		rmin = lo4[l] < rmin ? lo4[l] : rmin;
		rmax = hi4[l] > rmax ? hi4[l] : rmax;
		vmax = v4[l] > vmax ? v4[l] : vmax;
	}
	st->rho_min = rmin;
	st->rho_max = rmax;
	st->v_max2 = vmax;
}

// One leap-frog step of particle i (the kick to v_{n+1/2}, the drift, the predicted v_{n+1}), kept
// inside the box; its displacement since the list build into *disp2, a clamp into *clamps.
static inline void step_particle(particle_store *ps, size_t i, float dt, float half_dt, float half_prev,
                                 const float lo[3], const float hi[3], float *disp2, uint32_t *clamps)
{
	float v[3];
	leapfrog_velocity_now(ps, i, half_prev, v);
	float vhx = v[0] + half_dt * ps->ax[i];
	float vhy = v[1] + half_dt * ps->ay[i];
	float vhz = v[2] + half_dt * ps->az[i];
	float x = ps->x[i] + dt * vhx, y = ps->y[i] + dt * vhy, z = ps->z[i] + dt * vhz;
	float vx = vhx + half_dt * ps->ax[i];
	float vy = vhy + half_dt * ps->ay[i];
	float vz = vhz + half_dt * ps->az[i];
	int clamped = clamp_axis(&x, &vhx, &vx, lo[0], hi[0]);
	clamped |= clamp_axis(&y, &vhy, &vy, lo[1], hi[1]);
	clamped |= clamp_axis(&z, &vhz, &vz, lo[2], hi[2]);
	*clamps += (uint32_t)clamped;
	float ex = x - ps->x_ref[i], ey = y - ps->y_ref[i], ez = z - ps->z_ref[i];
	float d2 = ex * ex + ey * ey + ez * ez;
	*disp2 = d2 > *disp2 ? d2 : *disp2;
	ps->x[i] = x;
	ps->y[i] = y;
	ps->z[i] = z;
	ps->vhx[i] = vhx;
	ps->vhy[i] = vhy;
	ps->vhz[i] = vhz;
	ps->vx[i] = vx;
	ps->vy[i] = vy;
	ps->vz[i] = vz;
	ps->flags[i] &= (uint8_t)~PARTICLE_FRESH;
}

// clamp_axis on four lanes, branch-free (the same comparisons, so the same bits); the lanes that
// were clamped as a mask.
static inline f4 clamp_axis4(f4 *x, f4 *vh, f4 *v, f4 lo, f4 hi)
{
	const f4 zero = f4_zero();
	const f4 below = f4_less(*x, lo), above = f4_less(hi, *x);
	*x = f4_select(below, lo, f4_select(above, hi, *x));
	const f4 stop_vh = f4_or(f4_and(below, f4_less(*vh, zero)), f4_and(above, f4_less(zero, *vh)));
	const f4 stop_v = f4_or(f4_and(below, f4_less(*v, zero)), f4_and(above, f4_less(zero, *v)));
	*vh = f4_select(stop_vh, zero, *vh);
	*v = f4_select(stop_v, zero, *v);
	return f4_or(below, above);
}

static inline void step_axis4(float *restrict pos, float *restrict vel_half, float *restrict vel,
                              const float *restrict acc, const float *restrict ref, size_t i, f4 dt, f4 half_dt,
                              f4 half_prev, f4 lo, f4 hi, f4 *clamped, f4 *disp2)
{
	const f4 a = f4_load(acc + i);
	f4 vh = f4_add(f4_add(f4_load(vel_half + i), f4_mul(half_prev, a)), f4_mul(half_dt, a));
	f4 x = f4_add(f4_load(pos + i), f4_mul(dt, vh));
	f4 v = f4_add(vh, f4_mul(half_dt, a));
	*clamped = f4_or(*clamped, clamp_axis4(&x, &vh, &v, lo, hi));
	const f4 e = f4_sub(x, f4_load(ref + i));
	*disp2 = f4_add(*disp2, f4_mul(e, e));
	f4_store(pos + i, x);
	f4_store(vel_half + i, vh);
	f4_store(vel + i, v);
}

// Net surface-tension residual, removed as a uniform traction (sph_tension.h): V_i |n_i| / m =
// |n_i| / rho_i, added to the accelerations of the block [b0, b1) before they are used.
static void tension_traction(hsph_world *w, size_t b0, size_t b1)
{
	particle_store *ps = &w->particles;
	const float *corr = w->tension_correction;
	if (!(corr[0] != 0.0f || corr[1] != 0.0f || corr[2] != 0.0f))
		return;
	for (size_t i = b0; i < b1; ++i)
		if (ps->curvature[i] != 0.0f) {
			float share = ps->normal_len[i] * ps->inv_rho[i];
			ps->ax[i] += share * corr[0];
			ps->ay[i] += share * corr[1];
			ps->az[i] += share * corr[2];
		}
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
	// The box, open on periodic axes (walls.h: the list build wraps those instead).
	const float *lo = s->walls.clamp_min, *hi = s->walls.clamp_max;
	const f4 dt4 = f4_set1(dt), half_dt4 = f4_set1(half_dt), half_prev4 = f4_set1(half_prev);
	const f4 lo0 = f4_set1(lo[0]), lo1 = f4_set1(lo[1]), lo2 = f4_set1(lo[2]);
	const f4 hi0 = f4_set1(hi[0]), hi1 = f4_set1(hi[1]), hi2 = f4_set1(hi[2]);

	for (size_t b0 = begin; b0 < end; b0 += PARALLEL_BLOCK) {
		size_t b1 = b0 + PARALLEL_BLOCK < end ? b0 + PARALLEL_BLOCK : end;
		block_stats st = w->blocks[b0 / PARALLEL_BLOCK]; // keeps the density pass's fields
		st.wall_clamps = 0;
		tension_traction(w, b0, b1);
		block_statistics(w, b0, b1, half_prev, &st);
		// Four particles at a time where none is fresh (the kick from v_{n-1/2}, the same operations
		// in the same order as step_particle: the same bits); the others, and the block's tail, one
		// by one.
		float disp2 = 0.0f;
		f4 disp2_4 = f4_zero();
		size_t i = b0;
		for (; i + SIMD_LANES <= b1; i += SIMD_LANES) {
			if (group_has_fresh(ps, i)) {
				for (size_t k = i; k < i + SIMD_LANES; ++k)
					step_particle(ps, k, dt, half_dt, half_prev, lo, hi, &disp2, &st.wall_clamps);
				continue;
			}
			f4 clamped = f4_zero(), d2 = f4_zero();
			step_axis4(ps->x, ps->vhx, ps->vx, ps->ax, ps->x_ref, i, dt4, half_dt4, half_prev4, lo0, hi0, &clamped, &d2);
			step_axis4(ps->y, ps->vhy, ps->vy, ps->ay, ps->y_ref, i, dt4, half_dt4, half_prev4, lo1, hi1, &clamped, &d2);
			step_axis4(ps->z, ps->vhz, ps->vz, ps->az, ps->z_ref, i, dt4, half_dt4, half_prev4, lo2, hi2, &clamped, &d2);
			disp2_4 = f4_max(d2, disp2_4);
			const unsigned mask = (unsigned)f4_movemask(clamped);
			st.wall_clamps += (mask & 1u) + (mask >> 1 & 1u) + (mask >> 2 & 1u) + (mask >> 3 & 1u);
		}
		for (; i < b1; ++i)
			step_particle(ps, i, dt, half_dt, half_prev, lo, hi, &disp2, &st.wall_clamps);
		float d4[SIMD_LANES];
		f4_store(d4, disp2_4);
		for (int l = 0; l < SIMD_LANES; ++l)
			disp2 = d4[l] > disp2 ? d4[l] : disp2;
		st.displacement2 = disp2;
		w->blocks[b0 / PARALLEL_BLOCK] = st;
	}
}

// Combine the blocks in order into the step statistics: the same sums whatever the thread count.
static void combine_blocks(hsph_world *w)
{
	particle_store *ps = &w->particles;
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

void hsph__integrate_pass(hsph_world *w, double dt)
{
	integrate_context ic = { w, dt };
	hsph__parallel_for(&w->exec, w->particles.count, integrate_range, &ic);
	combine_blocks(w);
}

// The symplectic Euler step of dfsph (fluid/dfsph.c) in two halves around its density solve. A
// dfsph particle is always fresh: its velocity is v_n itself (no half step), which the force pass
// and the statistics read (leapfrog_velocity_now).
static void kick_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	const integrate_context *ic = context;
	hsph_world *w = ic->w;
	particle_store *ps = &w->particles;
	const float dt = (float)ic->dt;
	for (size_t b0 = begin; b0 < end; b0 += PARALLEL_BLOCK) {
		size_t b1 = b0 + PARALLEL_BLOCK < end ? b0 + PARALLEL_BLOCK : end;
		block_stats *st = &w->blocks[b0 / PARALLEL_BLOCK]; // keeps the density pass's fields
		tension_traction(w, b0, b1);
		block_statistics(w, b0, b1, 0.0f, st);
		for (size_t i = b0; i < b1; ++i) {
			ps->vx[i] += dt * ps->ax[i];
			ps->vy[i] += dt * ps->ay[i];
			ps->vz[i] += dt * ps->az[i];
		}
	}
}

static void drift_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	const integrate_context *ic = context;
	hsph_world *w = ic->w;
	particle_store *ps = &w->particles;
	const float dt = (float)ic->dt;
	const float *lo = w->sph.walls.clamp_min, *hi = w->sph.walls.clamp_max; // (integrate_range)
	for (size_t b0 = begin; b0 < end; b0 += PARALLEL_BLOCK) {
		size_t b1 = b0 + PARALLEL_BLOCK < end ? b0 + PARALLEL_BLOCK : end;
		block_stats *st = &w->blocks[b0 / PARALLEL_BLOCK];
		float disp2 = 0.0f;
		st->wall_clamps = 0;
		for (size_t i = b0; i < b1; ++i) {
			float x = ps->x[i] + dt * ps->vx[i], y = ps->y[i] + dt * ps->vy[i], z = ps->z[i] + dt * ps->vz[i];
			int clamped = clamp_axis(&x, &ps->vhx[i], &ps->vx[i], lo[0], hi[0]);
			clamped |= clamp_axis(&y, &ps->vhy[i], &ps->vy[i], lo[1], hi[1]);
			clamped |= clamp_axis(&z, &ps->vhz[i], &ps->vz[i], lo[2], hi[2]);
			st->wall_clamps += (uint32_t)clamped;
			float ex = x - ps->x_ref[i], ey = y - ps->y_ref[i], ez = z - ps->z_ref[i];
			float d2 = ex * ex + ey * ey + ez * ez;
			disp2 = d2 > disp2 ? d2 : disp2;
			ps->x[i] = x;
			ps->y[i] = y;
			ps->z[i] = z;
			ps->vhx[i] = ps->vx[i];
			ps->vhy[i] = ps->vy[i];
			ps->vhz[i] = ps->vz[i];
			ps->flags[i] |= PARTICLE_FRESH;
		}
		st->displacement2 = disp2;
	}
}

void hsph__integrate_kick(hsph_world *w, double dt)
{
	integrate_context ic = { w, dt };
	hsph__parallel_for(&w->exec, w->particles.count, kick_range, &ic);
}

void hsph__integrate_drift(hsph_world *w, double dt)
{
	integrate_context ic = { w, dt };
	hsph__parallel_for(&w->exec, w->particles.count, drift_range, &ic);
	combine_blocks(w);
}
