// Sources and sinks of fluid (include/hemosph/sources.h): emitters, outlets, wounds, suction tools,
// and the per-phase volume bookkeeping. Stepped by the world after the fluid and the meshes.
#ifndef HSPH_SOURCES_H
#define HSPH_SOURCES_H

#include "world/world.h"

// Emit and remove particles for the step of length dt that just ended (the world's time is still
// the start of that step). HSPH_OK or an error recorded with hsph__world_fail.
hsph_result hsph__sources_step(hsph_world *w, double dt);

// Free the world's sources (called by hsph_world_destroy).
void hsph__sources_destroy(hsph_world *w);

#endif
