// Fluid–tissue coupling: the forces of a step (hsph__coupling_forces). The pair forces (repulsion
// and adhesion, mirrored pressure, friction), added to the fluid particle by particle, and their
// reaction summed per pseudo-particle and reduced onto the surfaces' nodes in a fixed order.
#include "boundary/coupling_internal.h"
#include "base/alloc.h"

#include <math.h>
#include <string.h>

#include "base/simd.h"

typedef struct force_context {
	hsph_world *w;
	coupling_state *c;
	size_t upper;         // first pair of the reaction's upper half (pair_split(c, 2, 1))
	int inline_reaction;  // fluid_force_range sums the reaction (one chunk per half at most)
} force_context;

// Where part k of `parts` of the merged pairs (in fluid order) begins: at the first particle's run
// that starts at or after k / parts of the pairs. The force pass splits its work there rather than
// by fluid particles: a chunk near a wall has far more pairs than one in the middle of the lumen,
// and the thread with fewer waited for the other (perf: 8 % of a 2-thread vessel_flow step). Each
// particle's pairs stay in one part, so its sums are the same however the pairs are split.
static size_t pair_split(const coupling_state *c, int parts, int k)
{
	size_t p = c->pair_count * (size_t)k / (size_t)parts;
	while (p > 0 && p < c->pair_count && c->pair_i[p] == c->pair_i[p - 1])
		++p;
	return p;
}

// Force of pseudo-particle b on fluid particle i (N):
//   repulsion/adhesion  m_i A D phi(r) / r n,  phi = (r0/r)^4 - (r0/r)^2  (Lennard-Jones-like, r < r0),
//                       times adhesion (r_a - r)/(r_a - r0) for r0 <= r < r_a (phi < 0 there: attraction),
//   mirrored pressure   -2 A p_i V_i^2 grad W_spiky(r)          (the pair force of eq. 8's symmetric form
//                                                                with p_b = p_i, V_b = V_i),
//   friction            f A mu_i V_i^2 (v_b - v_i) lap W_visc(r) (eq. 10 with the wall's velocity),
// with A the share of the pseudo-particle (fluid particles it stands for) and n = (x_i - x_b) / r.
//
// Four pairs at a time (simd.h): the fluid particles' factors in lanes (one particle broadcast, or
// four gathered), the pseudo-particles' from their packed records (rec_par holds A repulsion,
// adhesion, A friction and 2 A where the wall adds to the density, else 0); masks stand for the
// formula's branches. Every factor that belongs to one side only is multiplied out once, per fluid
// particle or per pseudo-particle at the build, and the constants are broadcast once per chunk.
typedef struct fluid_lanes {
	f4 x, y, z, vx, vy, vz;
	f4 lj;       // m_i k: with A repulsion, D m_i A (k the fluid's stiffness, m^2/s^2)
	f4 pressure; // p_i V_i^2
	f4 viscous;  // mu_i V_i^2
} fluid_lanes;

typedef struct pair_constants {
	f4 r0, r_adhesion, min_r, h, inv_adhesion_width, spiky_grad, visc_lap;
	f4 repulsion; // all bits where the repulsion acts (wcsph), none with dfsph
} pair_constants;

// The repulsion is the weakly compressible solver's wall: with its stiffness k it sets the force
// limit of the step. dfsph keeps the fluid out with its pressure solve and the contact constraint
// (coupling_contact.c), so there the pair forces are adhesion and friction only (its force pass has
// no pressure terms, sph_settings.force_pressure, and the wall none of that kind either).
static pair_constants pair_constants_of(const coupling_state *c, const sph_settings *s)
{
	const f4 zero = f4_zero();
	pair_constants k = { f4_set1(c->r0), f4_set1(c->r_adhesion), f4_set1(1e-3f * c->r0), f4_set1(s->kern.h),
		                 f4_set1(c->inv_adhesion_width), f4_set1(s->kern.spiky_grad), f4_set1(s->visc_lap),
		                 s->force_pressure > 0.0f ? f4_less(zero, f4_set1(1.0f)) : zero };
	return k;
}

// The fluid factors of particle i.
static void fluid_factors(const particle_store *ps, const sph_settings *s, size_t i, float out[3])
{
	const float vol = ps->vol[i];
	out[0] = s->phase_mass[ps->phase[i]] * s->stiffness;
	out[1] = ps->p[i] * vol * vol;
	out[2] = ps->mu[i] * vol * vol;
}

static inline void pair_forces4(const coupling_state *c, const pair_constants *k, const fluid_lanes *fl,
                                const uint32_t bj[SIMD_LANES], float fx[SIMD_LANES], float fy[SIMD_LANES],
                                float fz[SIMD_LANES])
{
	const f4 zero = f4_zero(), one = f4_set1(1.0f);
	f4 px, py, pz, vx, vy, vz, unused, lj_b, adhesion, friction, pressure_b;
	f4_gather4(c->rec_pos, bj, &px, &py, &pz, &unused);
	f4_gather4(c->rec_vel, bj, &vx, &vy, &vz, &unused);
	f4_gather4(c->rec_par, bj, &lj_b, &adhesion, &friction, &pressure_b);
	f4 dx = f4_sub(fl->x, px), dy = f4_sub(fl->y, py), dz = f4_sub(fl->z, pz);
	f4 r = f4_sqrt(f4_add(f4_add(f4_mul(dx, dx), f4_mul(dy, dy)), f4_mul(dz, dz)));
	// One division per pair: the five of the formulas as written were a third of the pair's cost.
	f4 inv_r = f4_div(one, f4_select(f4_less(k->min_r, r), r, k->min_r));
	// Lennard-Jones-like repulsion, times the adhesion factor beyond r0, within r_a.
	f4 q = f4_mul(k->r0, inv_r), q2 = f4_mul(q, q);
	f4 phi = f4_sub(f4_mul(q2, q2), q2);
	f4 phi_adhesion = f4_mul(f4_mul(phi, adhesion), f4_mul(f4_sub(k->r_adhesion, r), k->inv_adhesion_width));
	phi = f4_select(f4_less(r, k->r0), f4_and(phi, k->repulsion), phi_adhesion);
	f4 radial = f4_and(f4_mul(f4_mul(f4_mul(fl->lj, lj_b), phi), inv_r), f4_less(r, k->r_adhesion));
	// Mirrored pressure and friction (spiky dW/dr and the viscosity Laplacian, 0 beyond h).
	f4 d = f4_sub(k->h, r), inside = f4_less(zero, d);
	f4 dwdr = f4_and(f4_mul(f4_mul(k->spiky_grad, d), d), inside);
	radial = f4_sub(radial, f4_mul(f4_mul(pressure_b, fl->pressure), dwdr));
	f4 lap = f4_and(f4_mul(k->visc_lap, d), inside);
	f4 visc = f4_mul(f4_mul(friction, fl->viscous), lap);
	f4 along = f4_mul(radial, inv_r); // radial n = radial (x_i - x_b) / r
	f4_store(fx, f4_add(f4_mul(along, dx), f4_mul(visc, f4_sub(vx, fl->vx))));
	f4_store(fy, f4_add(f4_mul(along, dy), f4_mul(visc, f4_sub(vy, fl->vy))));
	f4_store(fz, f4_add(f4_mul(along, dz), f4_mul(visc, f4_sub(vz, fl->vz))));
}

// The fallback's pairs [begin, end) (in pseudo-particle order, any fluid particle in any lane): their
// forces into pair_force, scattered to the fluid afterwards.
static void force_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	force_context *fc = context;
	const coupling_state *c = fc->c;
	const particle_store *ps = &fc->w->particles;
	const sph_settings *s = &fc->w->sph;
	const pair_constants k = pair_constants_of(c, s);
	for (size_t g = begin; g < end; g += SIMD_LANES) {
		uint32_t bj[SIMD_LANES], ij[SIMD_LANES];
		float factor[3][SIMD_LANES];
		for (size_t l = 0; l < SIMD_LANES; ++l) {
			size_t p = g + l < end ? g + l : end - 1; // missing lanes repeat the last pair
			bj[l] = c->pair_b[p];
			ij[l] = c->pair_i[p];
			float f[3];
			fluid_factors(ps, s, ij[l], f);
			for (int a = 0; a < 3; ++a)
				factor[a][l] = f[a];
		}
		const fluid_lanes fl = { f4_gather(ps->x, ij),  f4_gather(ps->y, ij),  f4_gather(ps->z, ij),
			                     f4_gather(ps->vx, ij), f4_gather(ps->vy, ij), f4_gather(ps->vz, ij),
			                     f4_load(factor[0]),    f4_load(factor[1]),    f4_load(factor[2]) };
		float fx[SIMD_LANES], fy[SIMD_LANES], fz[SIMD_LANES];
		pair_forces4(c, &k, &fl, bj, fx, fy, fz);
		for (size_t l = 0; l < SIMD_LANES && g + l < end; ++l) {
			float *f = c->pair_force + 3 * (g + l);
			f[0] = fx[l];
			f[1] = fy[l];
			f[2] = fz[l];
		}
	}
}

// The pairs of fluid chunk `chunk` (pairs in fluid order, chunk_pairs[chunk] of them from its
// offset): each particle's pairs are consecutive, so the chunk adds f / m_i to its own particles in
// pair order (the sums of the serial scatter, bit for bit) and takes their largest acceleration once
// the last pair of each is in. On scenes/vessel_flow.ini a fluid particle has ~20 pairs: the serial
// scatter and the per-pair maximum were a tenth of the step.
static void fluid_force_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)begin;
	(void)end;
	force_context *fc = context;
	const hsph_world *w = fc->w;
	coupling_state *c = fc->c;
	particle_store *ps = (particle_store *)&w->particles;
	const sph_settings *s = &w->sph;
	pair_buffer *pb = &c->chunk_pairs[chunk];
	const pair_constants k = pair_constants_of(c, s);
	const size_t p0 = pb->force_begin, p1 = pb->force_end;
	float a2 = 0.0f;
	pb->bad_pair = SIZE_MAX;
	for (size_t run = p0; run < p1;) {
		const uint32_t i = c->pair_i[run];
		size_t stop = run + 1;
		while (stop < p1 && c->pair_i[stop] == i)
			++stop;
		float factor[3];
		fluid_factors(ps, s, i, factor);
		const fluid_lanes fl = { f4_set1(ps->x[i]),  f4_set1(ps->y[i]),  f4_set1(ps->z[i]),
			                     f4_set1(ps->vx[i]), f4_set1(ps->vy[i]), f4_set1(ps->vz[i]),
			                     f4_set1(factor[0]), f4_set1(factor[1]), f4_set1(factor[2]) };
		const float inv_m = s->phase_inv_mass[ps->phase[i]];
		double *restrict reaction = run < fc->upper ? c->force : c->force_upper;
		uint8_t *restrict touched = run < fc->upper ? c->touched : c->touched_upper;
		f4 sum_x = f4_zero(), sum_y = f4_zero(), sum_z = f4_zero();
		for (size_t g = run; g < stop; g += SIMD_LANES) {
			uint32_t bj[SIMD_LANES];
			const f4 exists = simd_entries(c->pair_b + run, (uint32_t)(g - run), (uint32_t)(stop - run), c->pair_b[stop - 1], bj);
			float fx[SIMD_LANES], fy[SIMD_LANES], fz[SIMD_LANES];
			pair_forces4(c, &k, &fl, bj, fx, fy, fz);
			const size_t lanes = stop - g < SIMD_LANES ? stop - g : SIMD_LANES;
			if (fc->inline_reaction) {
				for (size_t l = 0; l < lanes; ++l) {
					double *fb = reaction + 3 * (size_t)bj[l];
					fb[0] -= fx[l];
					fb[1] -= fy[l];
					fb[2] -= fz[l];
					touched[bj[l]] = 1;
				}
			} else {
				for (size_t l = 0; l < lanes; ++l) {
					float *f = c->pair_force + 3 * (g + l);
					f[0] = fx[l];
					f[1] = fy[l];
					f[2] = fz[l];
				}
			}
			// The particle's own sums in lanes (simd.h), as the fluid's force pass sums its list.
			sum_x = f4_add(sum_x, f4_and(f4_load(fx), exists));
			sum_y = f4_add(sum_y, f4_and(f4_load(fy), exists));
			sum_z = f4_add(sum_z, f4_and(f4_load(fz), exists));
		}
		ps->ax[i] += f4_sum(sum_x) * inv_m;
		ps->ay[i] += f4_sum(sum_y) * inv_m;
		ps->az[i] += f4_sum(sum_z) * inv_m;
		float a = ps->ax[i] * ps->ax[i] + ps->ay[i] * ps->ay[i] + ps->az[i] * ps->az[i];
		if (!isfinite(a) && pb->bad_pair == SIZE_MAX)
			pb->bad_pair = run;
		a2 = a > a2 ? a : a2;
		run = stop;
	}
	pb->a_max2 = a2;
}

// Where surface k's node sums start in a part (its nodes, 3 doubles each, after those of the
// surfaces before it; the totals of all surfaces follow the last one).
static size_t part_node_offset(const coupling_state *c, uint32_t k)
{
	size_t offset = 0;
	for (uint32_t q = 0; q < k; ++q)
		offset += 3 * (size_t)c->refs[q].node_count;
	return offset;
}

// Part `part` of the pseudo-particles (the halves [count part / 2, count (part + 1) / 2) of every
// surface's range, two whatever the thread count): each one's reaction (its two sums added, and
// both emptied) with the barycentric weights into the part's node sums, in pseudo-particle order.
static void node_part_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	coupling_state *c = context;
	double *restrict lower = c->force, *restrict upper = c->force_upper;
	uint8_t *restrict touched = c->touched, *restrict touched_upper = c->touched_upper;
	const uint32_t *restrict nodes = c->nodes;
	const float *restrict bary = c->bary;
	const size_t nodes_total = part_node_offset(c, c->ref_count);
	for (size_t part = begin / PARALLEL_BLOCK; part * PARALLEL_BLOCK < end; ++part) {
		double *restrict sums = c->part_sums + part * c->part_stride;
		size_t offset = 0;
		for (uint32_t k = 0; k < c->ref_count; ++k) {
			const mesh_coupling *mc = c->refs[k].cfg;
			double *restrict node_sums = sums + offset, *restrict total = sums + nodes_total + 3 * (size_t)k;
			offset += 3 * (size_t)c->refs[k].node_count;
			const size_t b0 = mc->first + (size_t)mc->count * part / 2, b1 = mc->first + (size_t)mc->count * (part + 1) / 2;
			for (size_t b = b0; b < b1; ++b) {
				// Most pseudo-particles (a vessel's outer wall) have no pair: their flags are read, not
				// their sums (reading the 48 bytes of every one had been a third of this loop's cost).
				if (!(touched[b] | touched_upper[b]))
					continue;
				touched[b] = touched_upper[b] = 0;
				double *lo = lower + 3 * b, *up = upper + 3 * b;
				const double f[3] = { lo[0] + up[0], lo[1] + up[1], lo[2] + up[2] };
				lo[0] = lo[1] = lo[2] = up[0] = up[1] = up[2] = 0.0;
				if (f[0] == 0.0 && f[1] == 0.0 && f[2] == 0.0)
					continue;
				for (int a = 0; a < 3; ++a)
					total[a] += f[a];
				for (int q = 0; q < 3; ++q) {
					double *nf = node_sums + 3 * (size_t)nodes[3 * b + (size_t)q];
					const double wq = bary[3 * b + (size_t)q];
					nf[0] += wq * f[0];
					nf[1] += wq * f[1];
					nf[2] += wq * f[2];
				}
			}
		}
	}
}

// The reaction on the nodes: the two parts in parallel (node_part_range), then, per surface, their
// sums added to its nodes' external forces and its statistics (the fluid force is the negative of
// the total), the parts emptied for the next step. On vessel_flow the serial loop this replaces had
// been ~5 % of a 2-thread step.
static hsph_result reaction_to_nodes(hsph_world *w, coupling_state *c)
{
	const size_t stride = part_node_offset(c, c->ref_count) + 3 * (size_t)c->ref_count;
	if (stride != c->part_stride || c->part_sums == NULL) {
		if (2 * stride > c->part_capacity) {
			double *grown = hsph__mem_realloc(c->part_sums, 2 * stride * sizeof *grown);
			if (grown == NULL)
				return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the coupling's reaction");
			c->part_sums = grown;
			c->part_capacity = 2 * stride;
		}
		c->part_stride = stride;
		memset(c->part_sums, 0, 2 * stride * sizeof *c->part_sums);
	}
	hsph__parallel_for(&w->exec, 2 * PARALLEL_BLOCK, node_part_range, c);
	double *first = c->part_sums, *second = c->part_sums + stride;
	const size_t nodes_total = part_node_offset(c, c->ref_count);
	size_t offset = 0;
	for (uint32_t k = 0; k < c->ref_count; ++k) {
		const surface_ref *m = &c->refs[k];
		double *restrict node_force = m->force;
		for (size_t q = 0; q < 3 * (size_t)m->node_count; ++q) {
			node_force[q] += first[offset + q] + second[offset + q];
			first[offset + q] = second[offset + q] = 0.0;
		}
		offset += 3 * (size_t)m->node_count;
		double *t0 = first + nodes_total + 3 * (size_t)k, *t1 = second + nodes_total + 3 * (size_t)k;
		for (int a = 0; a < 3; ++a) {
			const double total = t0[a] + t1[a];
			m->cfg->stats.force[a] += total; // (the step's pressure reaction of dfsph comes second)
			m->cfg->stats.fluid_force[a] -= total;
			t0[a] = t1[a] = 0.0;
		}
	}
	return HSPH_OK;
}

// The host surfaces' forces of the step as the host reads them (hsph_host_surface_forces).
static void hand_to_hosts(coupling_state *c)
{
	for (uint32_t k = 0; k < c->host_count; ++k) {
		host_surface *hs = &c->hosts[k];
		for (size_t q = 0; q < 3 * (size_t)hs->vertex_count; ++q)
			hs->force_out[q] = (float)hs->force[q];
	}
}

hsph_result hsph__coupling_forces(hsph_world *w, float *a_max)
{
	coupling_state *c = w->coupling;
	if (c == NULL || c->ref_count == 0)
		return HSPH_OK;
	for (uint32_t k = 0; k < c->ref_count; ++k) {
		mesh_coupling *mc = c->refs[k].cfg;
		memset(&mc->stats, 0, sizeof mc->stats);
		mc->stats.pseudo_particles = mc->count;
		for (uint32_t b = mc->first; b < mc->first + mc->count; ++b)
			mc->stats.active += c->active[b];
	}
	particle_store *ps = &w->particles;
	if (!c->reaction_clean && c->count > 0) {
		memset(c->force, 0, 3 * c->count * sizeof *c->force);
		memset(c->force_upper, 0, 3 * c->count * sizeof *c->force_upper);
		memset(c->touched, 0, c->count);
		memset(c->touched_upper, 0, c->count);
	}
	c->reaction_clean = 0; // until the sums have been taken out again below
	// Pairs in fluid order (the usual case) are computed and added to the fluid per part of the pairs
	// (pair_split); the fallback's pairs (in pseudo-particle order) are computed in parallel and
	// scattered here.
	const int by_fluid = c->use_cells && hsph__parallel_chunk_count(ps->count, w->workers) == c->chunks;
	force_context fc = { w, c, pair_split(c, 2, 1), by_fluid && c->chunks <= 2 };
	float a2 = *a_max * *a_max;
	size_t bad = SIZE_MAX;
	if (by_fluid) {
		for (int k = 0; k < c->chunks; ++k) {
			c->chunk_pairs[k].force_begin = pair_split(c, c->chunks, k);
			c->chunk_pairs[k].force_end = pair_split(c, c->chunks, k + 1);
		}
		hsph__parallel_for(&w->exec, ps->count, fluid_force_range, &fc);
		for (int k = 0; k < c->chunks && bad == SIZE_MAX; ++k) {
			bad = c->chunk_pairs[k].bad_pair;
			a2 = c->chunk_pairs[k].a_max2 > a2 ? c->chunk_pairs[k].a_max2 : a2;
		}
	} else {
		hsph__parallel_for(&w->exec, c->pair_count, force_range, &fc);
		for (size_t p = 0; p < c->pair_count; ++p) {
			uint32_t i = c->pair_i[p];
			const float *f = c->pair_force + 3 * p;
			float inv_m = w->sph.phase_inv_mass[ps->phase[i]];
			ps->ax[i] += f[0] * inv_m;
			ps->ay[i] += f[1] * inv_m;
			ps->az[i] += f[2] * inv_m;
		}
		for (size_t p = 0; p < c->pair_count && bad == SIZE_MAX; ++p) {
			uint32_t i = c->pair_i[p];
			float q = ps->ax[i] * ps->ax[i] + ps->ay[i] * ps->ay[i] + ps->az[i] * ps->az[i];
			if (!isfinite(q))
				bad = p;
			a2 = q > a2 ? q : a2;
		}
	}
	if (bad != SIZE_MAX) {
		uint32_t i = c->pair_i[bad];
		return hsph__world_fail(w, HSPH_ERROR_UNSTABLE,
		                       "simulation blew up at t = %.6g s: particle id %u has a non-finite acceleration "
		                       "from the wall of mesh %s (position %g %g %g m)",
		                       w->time, ps->id[i], c->refs[c->mesh[c->pair_b[bad]]].name, ps->x[i], ps->y[i], ps->z[i]);
	}
	*a_max = sqrtf(a2);
	// The reaction on the pseudo-particles, -f, summed in pair order within each half of the fluid
	// (deterministic), here unless fluid_force_range has done it: more than two chunks, or the
	// fallback's pairs (all into the lower half's sums: its pair order is the same for any chunking).
	const uint32_t *restrict pair_b = c->pair_b;
	if (!fc.inline_reaction) {
		const float *restrict pair_force = c->pair_force;
		for (size_t p = 0; p < c->pair_count; ++p) {
			const int upper = by_fluid && p >= fc.upper;
			double *fb = (upper ? c->force_upper : c->force) + 3 * (size_t)pair_b[p];
			const float *f = pair_force + 3 * p;
			fb[0] -= f[0];
			fb[1] -= f[1];
			fb[2] -= f[2];
			(upper ? c->touched_upper : c->touched)[pair_b[p]] = 1;
		}
	}
	if (c->ref_count == 1) {
		c->refs[0].cfg->stats.pairs = (uint32_t)c->pair_count;
	} else {
		for (size_t p = 0; p < c->pair_count; ++p)
			c->refs[c->mesh[pair_b[p]]].cfg->stats.pairs++;
	}
	hsph_result r = reaction_to_nodes(w, c);
	if (r != HSPH_OK)
		return r;
	c->reaction_clean = 1;
	hand_to_hosts(c);
	return HSPH_OK;
}

hsph_result hsph__coupling_pressure_reaction(hsph_world *w)
{
	coupling_state *c = w->coupling;
	const boundary_view *bv = &w->boundary;
	if (c == NULL || c->ref_count == 0 || !bv->valid || bv->pairs == 0)
		return HSPH_OK;
	// Into the lower half's sums in the view's order (fluid order: the same for any thread count);
	// they are clean since hsph__coupling_forces took its own out.
	c->reaction_clean = 0;
	for (size_t e = 0; e < bv->pairs; ++e) {
		const uint32_t b = bv->point[e];
		double *fb = c->force + 3 * (size_t)b;
		const float *f = bv->force + 3 * e;
		fb[0] -= f[0];
		fb[1] -= f[1];
		fb[2] -= f[2];
		c->touched[b] = 1;
	}
	hsph_result r = reaction_to_nodes(w, c);
	if (r != HSPH_OK)
		return r;
	c->reaction_clean = 1;
	hand_to_hosts(c);
	return HSPH_OK;
}
