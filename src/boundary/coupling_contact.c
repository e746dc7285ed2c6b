// Fluid–tissue coupling: the contact constraint of the dfsph solver (hsph__coupling_contact).
//
// Why: the pressure solve pushes only where the fluid is compressed (kappa >= 0, dfsph.c), and a
// fluid particle next to a single layer of pseudo-particles is often below the rest density (the
// half of its support beyond the wall is filled only by the layer's share). Measured on
// scenes/vessel_flow.ini with the repulsion off and nothing else: the initial block spreading
// toward the wall at ~0.15 m/s met no pressure, and 2 677 of 4 444 particles had crossed the wall
// after 0.1 s. The weakly compressible solver's wall, the Lennard-Jones repulsion, sets a force
// limit on the step (k = c^2: 0.09 ms there) that dfsph is meant to be free of.
//
// What: a velocity constraint before the drift, the boundary's counterpart of the box walls' clamp.
// Each fluid particle with boundary pairs takes the nearest pseudo-particle b of its pairs that it is
// in front of (else the nearest) and the plane through it with its normal n, out of the tissue (its
// triangle's; on an edge the mean of the two triangles', on a corner the node's: coupling_sampling.c).
// With s0 = (x_i - x_b) . n now and the relative normal speed u = (v*_i - v_b) . n of the step to
// come, the particle would end at s0 + dt u; where that is closer to the plane than
// g = min(s0, r0) (r0 = dx / 2, the contact distance, where the repulsion began), the normal velocity
// is raised so that it ends at g exactly: no particle crosses the plane, none is pushed away from it,
// and one already behind it is stopped there, not pushed out. A host's surface has no known inside
// (it may be open): there each particle's own side is its front.
//
// The impulse m_i dv is a force m_i dv / dt on the fluid through pair (i, b), added to the pressure
// forces of the pairs (w->boundary.force): hsph__coupling_pressure_reaction applies it equal and
// opposite to the wall, so momentum is kept to round-off. Each particle reads only its own pairs:
// the same for any thread count.
#include "boundary/coupling_internal.h"

#include <math.h>
#include <stdint.h>

#define CONTACT_PATCH 2.0f

typedef struct contact_context {
	hsph_world *w;
	const coupling_state *c;
	float dt;
} contact_context;

static void contact_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	contact_context *cc = context;
	hsph_world *w = cc->w;
	const coupling_state *c = cc->c;
	particle_store *ps = &w->particles;
	boundary_view *bv = &w->boundary;
	const float dt = cc->dt, r0 = c->r0;
	for (size_t i = begin; i < end; ++i) {
		if (i % PARALLEL_BLOCK == 0)
			w->blocks[i / PARALLEL_BLOCK].surface_contacts = 0; // (chunks are whole blocks)
		const uint32_t e0 = bv->first[i], e1 = bv->first[i + 1];
		const float xi[3] = { ps->x[i], ps->y[i], ps->z[i] };
		// The nearest sample whose plane the particle is in front of, else the nearest of all: at a
		// corner (vessel_flow's inlet, where the tube's end face meets its inner surface) the end
		// face's sample may be the nearer, with the particle behind its plane, and taken alone it let
		// particles slip out between the tube and the domain wall (22 of 23 leaks in 0.1 s).
		uint32_t nearest = UINT32_MAX, front = UINT32_MAX;
		float best = INFINITY, best_front = INFINITY;
		for (uint32_t e = e0; e < e1; ++e) {
			const uint32_t b = bv->point[e];
			const float *pb = bv->pos + 4 * (size_t)b, *nb = c->normal + 3 * (size_t)b;
			const float d[3] = { xi[0] - pb[0], xi[1] - pb[1], xi[2] - pb[2] };
			const float d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
			if (nb[0] == 0.0f && nb[1] == 0.0f && nb[2] == 0.0f)
				continue; // a degenerate patch
			if (d2 < best) {
				best = d2;
				nearest = e;
			}
			const int two_sided = c->refs[c->mesh[b]].cfg->two_sided;
			if (d2 < best_front && (two_sided || d[0] * nb[0] + d[1] * nb[1] + d[2] * nb[2] >= 0.0f)) {
				best_front = d2;
				front = e;
			}
		}
		if (front != UINT32_MAX) {
			nearest = front;
			best = best_front;
		}
		if (nearest == UINT32_MAX)
			continue;
		const uint32_t b = bv->point[nearest];
		const float *pb = bv->pos + 4 * (size_t)b, *vb = bv->vel + 4 * (size_t)b;
		float n[3] = { c->normal[3 * (size_t)b], c->normal[3 * (size_t)b + 1], c->normal[3 * (size_t)b + 2] };
		float s0 = (xi[0] - pb[0]) * n[0] + (xi[1] - pb[1]) * n[1] + (xi[2] - pb[2]) * n[2];
		if (s0 < 0.0f && c->refs[c->mesh[b]].cfg->two_sided) { // a host surface: the particle's side
			n[0] = -n[0], n[1] = -n[1], n[2] = -n[2];
			s0 = -s0;
		}
		// Only over the sample's own patch of the surface (within CONTACT_PATCH pseudo spacings of it
		// along the surface): beside a wound's edge the plane of the last sample must not close the
		// wound.
		const float patch = CONTACT_PATCH * c->refs[c->mesh[b]].cfg->def.pseudo_spacing * w->sph.dx;
		if (best - s0 * s0 > patch * patch)
			continue;
		const float u = (ps->vx[i] - vb[0]) * n[0] + (ps->vy[i] - vb[1]) * n[1] + (ps->vz[i] - vb[2]) * n[2];
		// Where it should end: no closer than r0, or than it is now. One already inside the tissue is
		// stopped there, not pushed out: pushed back to the surface within one step (a speed of
		// |s0| / dt), a particle past the inlet ring of vessel_flow blew up at 8 m/s.
		const float goal = s0 < r0 ? s0 : r0;
		const float end_distance = s0 + dt * u;
		if (!(end_distance < goal))
			continue;
		const float dv = (goal - end_distance) / dt; // > 0, out of the tissue along n
		ps->vx[i] += dv * n[0];
		ps->vy[i] += dv * n[1];
		ps->vz[i] += dv * n[2];
		const float f = w->sph.phase_mass[ps->phase[i]] * dv / dt;
		float *fe = bv->force + 3 * (size_t)nearest;
		fe[0] += f * n[0];
		fe[1] += f * n[1];
		fe[2] += f * n[2];
		w->blocks[i / PARALLEL_BLOCK].surface_contacts++;
	}
}

uint32_t hsph__coupling_contact(hsph_world *w, double dt)
{
	coupling_state *c = w->coupling;
	if (c == NULL || !w->boundary.valid || w->boundary.pairs == 0 || c->normal == NULL)
		return 0;
	contact_context cc = { w, c, (float)dt };
	hsph__parallel_for(&w->exec, w->particles.count, contact_range, &cc);
	uint32_t contacts = 0;
	for (size_t k = 0; k * PARALLEL_BLOCK < w->particles.count; ++k)
		contacts += w->blocks[k].surface_contacts;
	return contacts;
}
