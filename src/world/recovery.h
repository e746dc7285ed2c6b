// Blow-up reports and the recovery of HSPH_INSTABILITY_RECOVER (recovery.c, docs/robustness.md).
#ifndef HSPH_RECOVERY_H
#define HSPH_RECOVERY_H

#include "world/world.h"

// Tries per step: the first clamps the particles that only went too fast and removes the rest, the
// later ones remove whatever still fails; after that the step fails after all.
#define RECOVERY_MAX_ATTEMPTS 3

// Which pass reported the blow-up: the fluid's force pass, or a coupling / tool / host force.
enum { RECOVERY_SOURCE_FLUID = 0, RECOVERY_SOURCE_COUPLING = 1 };

// After `result` (HSPH_ERROR_UNSTABLE) from a force pass: record the first failing particle (and how
// many failed) in w->failure; with HSPH_INSTABILITY_RECOVER remove or clamp them and return HSPH_OK so
// the caller recomputes the forces. Returns `result` when there is nothing to repair on the particles
// or the policy is to stop; an error after RECOVERY_MAX_ATTEMPTS.
hsph_result hsph__recover_particles(hsph_world *w, hsph_result result, int attempt, int source);

#endif
