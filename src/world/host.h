// Host hooks (include/hemosph/host.h): process-wide log and misuse hooks, the per-world callbacks,
// attributes, rigid tools and queries. world.c calls the step hooks below at fixed points of a step.
#ifndef HSPH_HOST_H
#define HSPH_HOST_H

#include "hemosph/host.h"
#include "world/world.h"

// Log a message at `level` through the host's sink (no-op without one).
void hsph__host_log(hsph_log_level level, const char *message);
// Report API misuse to the host's handler (no-op without one).
void hsph__host_misuse(const char *function, const char *message);

// Step hooks, in the order a step calls them. Each returns HSPH_OK or an error recorded in the world.
hsph_result hsph__host_pre_step(hsph_world *w, double time, double dt);
// After the fluid forces and the coupling: the acceleration field and the rigid tools; raises *a_max.
hsph_result hsph__host_forces(hsph_world *w, float *a_max);
// The rigid tools' share of the fluid's number density (ps->wall_delta), after the coupling's and
// before the density pass.
hsph_result hsph__host_prepare_density(hsph_world *w);
// After the whole step (the world's time is the step's end): tool feedback, post-step callbacks.
hsph_result hsph__host_post_step(hsph_world *w, double time, double dt);

// Free the world's host state (hsph_world_destroy).
void hsph__host_destroy(hsph_world *w);

#endif
