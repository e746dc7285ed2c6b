// Rigid tools (tools.c): the state is the world's w->tools; the step's host hooks (world/host.c)
// call these at fixed points of a step.
#ifndef HSPH_TOOLS_H
#define HSPH_TOOLS_H

#include "hemosph/host.h"
#include "world/world.h"

// The tools' share of the fluid's number density (ps->wall_delta), after the coupling's and before
// the density pass.
hsph_result hsph__tools_prepare_density(hsph_world *w);
// The forces between the tools and the fluid (after the acceleration field); raises *a_max.
hsph_result hsph__tools_forces(hsph_world *w, float *a_max);
// Publish each tool's force and torque of the step that ended at `time` (hsph_tool_get_feedback).
void hsph__tools_publish(hsph_world *w, double time, uint64_t step);
// Free the world's tools (hsph_world_destroy).
void hsph__tools_destroy(hsph_world *w);

#endif
