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
// Each pseudo-particle b of a fluid particle's pairs defines a plane through it with its normal n,
// out of the tissue (its triangle's; on an edge the mean of the two triangles', on a corner the
// node's: coupling_sampling.c), over its patch (within CONTACT_PATCH pseudo spacings along the
// surface). With s0 = (x_i - x_b) . n >= 0 now and the relative normal speed u = (v*_i - v_b) . n of
// the step to come, the particle would end at s0 + dt u; where that is closer to the plane than
// min(s0, r0) (r0 = dx / 2, the contact distance, where the repulsion began), the normal velocity is
// raised so that it ends there exactly: no particle crosses a plane it is in front of, none is pushed
// away. Every such plane acts, in pair order, twice over (near an edge or a corner a particle has
// several). One behind every plane (already inside the tissue) is stopped by the plane it is least
// behind, not pushed out. A host's surface has no known inside (it may be open): there each
// particle's own side is its front.
//
// Measured on vessel_flow with dfsph (particles beyond the lumen, its largest inner-node radius):
// with the nearest plane alone, 108 sightings in 0.45 s, the first at 0.41 s at the inlet, where the
// tube's end face meets its inner surface and the domain wall; with every plane, none in 0.45 s.
//
// The impulse m_i dv is a force m_i dv / dt on the fluid through pair (i, b), added to the pressure
// forces of the pairs (w->boundary.force): hsph__coupling_pressure_reaction applies it equal and
// opposite to the wall, so momentum is kept to round-off. Each particle reads only its own pairs:
// the same for any thread count.
#include "boundary/coupling_internal.h"

#include <math.h>
#include <stdint.h>

#define CONTACT_PATCH 2.0f
#define CONTACT_PASSES 2

typedef struct contact_context {
	hsph_world *w;
	const coupling_state *c;
	float dt;
} contact_context;

// One plane's constraint on particle i through pair e (sample b, unit normal n, the particle at
// signed distance s0 in front of it): its normal velocity relative to the wall raised so that it
// ends the step no closer than min(s0, r0); the impulse goes to the pair. 1 if it acted.
static int constrain(hsph_world *w, boundary_view *bv, size_t i, uint32_t e, const float n[3], float s0, float r0, float dt)
{
	particle_store *ps = &w->particles;
	const float *vb = bv->vel + 4 * (size_t)bv->point[e];
	const float u = (ps->vx[i] - vb[0]) * n[0] + (ps->vy[i] - vb[1]) * n[1] + (ps->vz[i] - vb[2]) * n[2];
	const float goal = s0 < r0 ? s0 : r0;
	const float end_distance = s0 + dt * u;
	if (!(end_distance < goal))
		return 0;
	const float dv = (goal - end_distance) / dt; // > 0, out of the tissue along n
	ps->vx[i] += dv * n[0];
	ps->vy[i] += dv * n[1];
	ps->vz[i] += dv * n[2];
	const float f = w->sph.phase_mass[ps->phase[i]] * dv / dt;
	float *fe = bv->force + 3 * (size_t)e;
	fe[0] += f * n[0];
	fe[1] += f * n[1];
	fe[2] += f * n[2];
	return 1;
}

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
		// Every sample whose plane the particle is in front of, over its patch, constrains it, in
		// pair order, twice over (a particle near an edge or a corner has several planes, and one
		// taken alone let it slide along that plane behind its neighbour's: at vessel_flow's inlet,
		// where the tube's end face meets its inner surface, particles slipped out between the tube
		// and the domain wall). Where it is behind every plane, the one it is least behind stops it.
		int acted = 0, in_front = 0;
		uint32_t least = UINT32_MAX;
		float least_s = -INFINITY;
		for (int pass = 0; pass < CONTACT_PASSES; ++pass)
			for (uint32_t e = e0; e < e1; ++e) {
				const uint32_t b = bv->point[e];
				const float *pb = bv->pos + 4 * (size_t)b;
				float n[3] = { c->normal[3 * (size_t)b], c->normal[3 * (size_t)b + 1], c->normal[3 * (size_t)b + 2] };
				if (n[0] == 0.0f && n[1] == 0.0f && n[2] == 0.0f)
					continue; // a degenerate patch
				const float d[3] = { xi[0] - pb[0], xi[1] - pb[1], xi[2] - pb[2] };
				float s0 = d[0] * n[0] + d[1] * n[1] + d[2] * n[2];
				if (s0 < 0.0f && c->refs[c->mesh[b]].cfg->two_sided) { // a host surface: the particle's side
					n[0] = -n[0], n[1] = -n[1], n[2] = -n[2];
					s0 = -s0;
				}
				// Only over the sample's own patch of the surface (within CONTACT_PATCH pseudo spacings
				// of it along the surface): beside a wound's edge the plane of the last sample must not
				// close the wound.
				const float patch = CONTACT_PATCH * c->refs[c->mesh[b]].cfg->def.pseudo_spacing * w->sph.dx;
				if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - s0 * s0 > patch * patch)
					continue;
				if (s0 >= 0.0f) {
					in_front = 1;
					acted |= constrain(w, bv, i, e, n, s0, r0, dt);
				} else if (pass == 0 && s0 > least_s) {
					least_s = s0;
					least = e;
				}
			}
		// Behind every plane (already inside the tissue): stopped, not pushed out (pushed back to the
		// surface within one step, at |s0| / dt, a particle past the inlet ring blew up at 8 m/s).
		if (!in_front && least != UINT32_MAX) {
			const float *n = c->normal + 3 * (size_t)bv->point[least];
			acted |= constrain(w, bv, i, least, n, least_s, r0, dt);
		}
		w->blocks[i / PARALLEL_BLOCK].surface_contacts += (uint32_t)acted;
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
