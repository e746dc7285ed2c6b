#include "fluid/sph_tension.h"

#include <math.h>

#include "base/parallel.h"
#include "base/simd.h"
#include "fluid/walls.h"

// One neighbour of a particle as the curvature sum sees it: the pair vector x_i - x_j (to the
// image of j where the entry is an image), (h^2 - r^2) clamped at the support, and which axes the
// image reflects (not those it translates across a seam, walls.h).
typedef struct pair {
	uint32_t j;
	unsigned code;
	float dx, dy, dz, r2, dq;
} pair;

static void pair_at(const particle_store *ps, const wall_frame *frame, float xi, float yi, float zi, float h2,
                    uint32_t entry, pair *out)
{
	out->j = entry & WALL_INDEX_MASK;
	const unsigned code = entry >> WALL_IMAGE_SHIFT;
	out->code = wall_mirrored(frame, code);
	const float pj[3] = { ps->x[out->j], ps->y[out->j], ps->z[out->j] };
	float g[3];
	wall_image(frame, code, pj, g);
	out->dx = xi - g[0];
	out->dy = yi - g[1];
	out->dz = zi - g[2];
	out->r2 = out->dx * out->dx + out->dy * out->dy + out->dz * out->dz;
	out->dq = h2 - out->r2 > 0.0f ? h2 - out->r2 : 0.0f; // list entries in the skin give zero
}

float hsph__tension_curvature(const hsph_world *w, const uint32_t *list, uint32_t fluid, uint32_t images, size_t i)
{
	const particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	const kernel_coeffs *k = &s->kern;
	const float h2 = s->h2, threshold = s->tension_threshold;
	const float len_i = ps->normal_len[i];
	if (s->tension_model == HSPH_TENSION_PAPER)
		return -ps->color_lap[i] / len_i; // eq. 12 as printed
	// Morris 2000: kappa = -div(n / |n|) = -sum_j V_j (nhat_j - nhat_i) . grad W_ij over the
	// neighbours whose normal is reliable too, divided by their Shepard sum (below 1 at the
	// surface, where half the neighbourhood is missing).
	const uint32_t entries = fluid + images;
	const float ni[3] = { ps->normal_x[i], ps->normal_y[i], ps->normal_z[i] };
	const wall_frame frame = wall_frame_of(&s->walls, ps->wall_sides[i]);
	float divergence = 0.0f, shepard = ps->vol[i] * k->poly6 * h2 * h2 * h2;
	// The fluid entries in lanes (simd.h), reading x y z V from the density pass's packed records;
	// then the images in list order.
	{
		const f4 xi = f4_set1(ps->x[i]), yi = f4_set1(ps->y[i]), zi = f4_set1(ps->z[i]);
		const f4 nix = f4_set1(ni[0]), niy = f4_set1(ni[1]), niz = f4_set1(ni[2]);
		const f4 h2_4 = f4_set1(h2), grad_c = f4_set1(k->poly6_grad), poly6 = f4_set1(k->poly6);
		const f4 reliable = f4_set1(threshold), zero = f4_zero();
		f4 div4 = zero, shepard4 = zero;
		for (uint32_t e = 0; e < fluid; e += SIMD_LANES) {
			uint32_t j[SIMD_LANES];
			f4 mask = simd_entries(list, e, fluid, (uint32_t)i, j);
			f4 xj, yj, zj, vol_j;
			f4_gather4(ps->pos_vol, j, &xj, &yj, &zj, &vol_j);
			f4 len_j = f4_gather(ps->normal_len, j);
			mask = f4_and(mask, f4_less(reliable, len_j)); // only neighbours with a reliable normal
			f4 dx = f4_sub(xi, xj), dy = f4_sub(yi, yj), dz = f4_sub(zi, zj);
			f4 r2 = f4_add(f4_add(f4_mul(dx, dx), f4_mul(dy, dy)), f4_mul(dz, dz));
			f4 dq = f4_max(f4_sub(h2_4, r2), zero); // list entries in the skin give zero
			f4 grad = f4_mul(f4_mul(f4_mul(vol_j, grad_c), dq), dq);
			f4 dot = f4_add(f4_add(f4_mul(f4_sub(f4_gather(ps->normal_x, j), nix), dx),
			                       f4_mul(f4_sub(f4_gather(ps->normal_y, j), niy), dy)),
			                f4_mul(f4_sub(f4_gather(ps->normal_z, j), niz), dz));
			div4 = f4_add(div4, f4_and(f4_mul(grad, dot), mask));
			f4 kernel = f4_mul(f4_mul(f4_mul(f4_mul(vol_j, poly6), dq), dq), dq);
			shepard4 = f4_add(shepard4, f4_and(kernel, mask));
		}
		divergence += f4_sum(div4);
		shepard += f4_sum(shepard4);
	}
	for (uint32_t e = fluid; e < entries; ++e) {
		pair q;
		pair_at(ps, &frame, ps->x[i], ps->y[i], ps->z[i], h2, list[e], &q);
		if (!(ps->normal_len[q.j] > threshold))
			continue;
		// An image's normal is the mirror image of j's: reflected components change sign.
		float nj[3] = { ps->normal_x[q.j], ps->normal_y[q.j], ps->normal_z[q.j] };
		for (int a = 0; a < 3; ++a)
			nj[a] = (q.code >> a & 1u) ? -nj[a] : nj[a];
		float volume = ps->vol[q.j];
		float grad = volume * k->poly6_grad * q.dq * q.dq;
		divergence += grad * ((nj[0] - ni[0]) * q.dx + (nj[1] - ni[1]) * q.dy + (nj[2] - ni[2]) * q.dz);
		shepard += volume * k->poly6 * q.dq * q.dq * q.dq;
	}
	return -divergence / shepard;
}

void hsph__tension_acceleration(const hsph_world *w, size_t i, float accel[3])
{
	const particle_store *ps = &w->particles;
	const sph_settings *s = &w->sph;
	// f = sigma kappa n (eq. 12) with n = |n| nhat, divided by rho_i (eq. 7). The colour field of a
	// free surface only falls to ~0.5 at the last particle layer, so |n| integrates to tension_band
	// (0.43 at h = 2 dx) across the surface instead of 1: the default divides by it so the traction
	// is sigma kappa; the paper model keeps eq. 12 as printed.
	float band = s->tension_model == HSPH_TENSION_PAPER ? 1.0f : s->tension_band;
	float scale = s->surface_tension / band * ps->curvature[i] * ps->normal_len[i] * ps->inv_rho[i];
	accel[0] = scale * ps->normal_x[i];
	accel[1] = scale * ps->normal_y[i];
	accel[2] = scale * ps->normal_z[i];
}

void hsph__tension_momentum_correction(hsph_world *w)
{
	size_t nblocks = (w->particles.count + PARALLEL_BLOCK - 1) / PARALLEL_BLOCK;
	double force[3] = { 0, 0, 0 }, measure = 0.0;
	unsigned walls = 0;
	for (size_t b = 0; b < nblocks; ++b) { // block order: deterministic
		const block_stats *bs = &w->blocks[b];
		for (int a = 0; a < 3; ++a)
			force[a] += bs->tension_force[a];
		measure += bs->tension_measure;
		walls |= bs->tension_walls;
	}
	for (int a = 0; a < 3; ++a) {
		// The wall-normal part of the net force is real: a drop pulled against a wall by its own
		// tension is held by the wall's (image) pressure.
		if (walls >> a & 1u)
			force[a] = 0.0;
		w->tension_correction[a] = measure > 0.0 ? (float)(-force[a] / measure) : 0.0f;
	}
}
