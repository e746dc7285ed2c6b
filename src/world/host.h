// Host hooks (include/hemosph/host.h): the per-world callbacks, acceleration field, attributes and
// queries. world.c calls the step hooks below at fixed points of a step; they call the rigid tools
// (boundary/tools.h).
#ifndef HSPH_HOST_H
#define HSPH_HOST_H

#include "base/hooks.h"
#include "hemosph/host.h"
#include "world/world.h"

// Step hooks, in the order a step calls them. Each returns HSPH_OK or an error recorded in the world.
hsph_result hsph__host_pre_step(hsph_world *w, double time, double dt);
// After the fluid forces and the coupling: the acceleration field, then the rigid tools; raises *a_max.
hsph_result hsph__host_forces(hsph_world *w, float *a_max);
// After the whole step (the world's time is the step's end): tool feedback, post-step callbacks.
hsph_result hsph__host_post_step(hsph_world *w, double time, double dt);

// Free the world's host state (hsph_world_destroy).
void hsph__host_destroy(hsph_world *w);

#endif
