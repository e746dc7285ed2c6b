// The coupling's state (coupling_internal.h): made on first use and grown with the world's meshes,
// each new surface with the default settings; and which pseudo-particles a surface's wounds switch
// off. The lowest file of the coupling: the sampling, the pair search, the host surfaces and the API
// call it, and it calls none of them.
#include <string.h>

#include "base/alloc.h"
#include "boundary/coupling_internal.h"

coupling_state *hsph__coupling_state(hsph_world *w)
{
	if (w->coupling == NULL) {
		coupling_state *c = hsph__mem_calloc(1, sizeof *c);
		if (c == NULL)
			return NULL;
		c->dirty = 1;
		c->r0 = 0.5f * w->sph.dx;
		c->r_adhesion = w->sph.dx;
		c->inv_adhesion_width = 1.0f / (c->r_adhesion - c->r0);
		w->coupling = c;
	}
	coupling_state *c = w->coupling;
	if (c->mesh_count < w->mesh_count) {
		mesh_coupling *m = hsph__array_grow(c->meshes, &c->mesh_capacity, w->mesh_count, sizeof *m, 4);
		if (m == NULL)
			return NULL;
		c->meshes = m;
		for (uint32_t k = c->mesh_count; k < w->mesh_count; ++k) {
			memset(&c->meshes[k], 0, sizeof c->meshes[k]);
			hsph_coupling_def_init(&c->meshes[k].def, sizeof c->meshes[k].def);
		}
		c->mesh_count = w->mesh_count;
		c->dirty = 1;
	}
	return c;
}

static int in_wound(const mesh_coupling *mc, const double p[3])
{
	for (size_t k = 0; k < mc->wound_count; ++k) {
		const float *box = mc->wounds + 6 * k;
		if (p[0] >= box[0] && p[0] <= box[3] && p[1] >= box[1] && p[1] <= box[4] && p[2] >= box[2] && p[2] <= box[5])
			return 1;
	}
	return 0;
}

// `active` of the pseudo-particles of surface k from their rest positions (through the weights they
// move with) and the surface's wounds; c->refs must be current (hsph__coupling_collect_surfaces).
void hsph__coupling_apply_wounds(coupling_state *c, uint32_t k)
{
	const mesh_coupling *mc = c->refs[k].cfg;
	const double *x0 = c->refs[k].x0;
	for (uint32_t b = mc->first; b < mc->first + mc->count; ++b) {
		double rest[3] = { 0.0, 0.0, 0.0 };
		for (int n = 0; n < 3; ++n) {
			const double *p = x0 + 3 * (size_t)c->nodes[3 * (size_t)b + (size_t)n];
			for (int a = 0; a < 3; ++a)
				rest[a] += (double)c->bary[3 * (size_t)b + (size_t)n] * p[a];
		}
		c->active[b] = (uint8_t)(mc->def.enabled && !in_wound(mc, rest));
	}
	c->placed = 0;      // the coarse cells hold the active ones only
	c->cache_valid = 0; // and the cached pairs may reach switched-off ones
}
