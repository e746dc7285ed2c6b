// Blow-ups: what failed (hsph_world_get_failure) and, with HSPH_INSTABILITY_RECOVER, the repair that
// lets the step go on. The force pass (sph_forces.c) stops at the first particle that fails its
// checks; this file applies the same checks (world.h: BLOW_UP_*) to every particle, which costs one
// sweep and runs only after a failure.
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "base/alloc.h"
#include "base/hooks.h"
#include "world/recovery.h"
#include "world/world.h"

// Speed a clamped particle keeps: half the sound speed, fast enough to splash, slow enough that the
// next steps' density errors stay small (PHYSICS.md: c ~ 10 v_max keeps them near 1 %).
#define CLAMP_MACH 0.5f

// The force pass's test (world.h: blow_up_reason), plus a non-finite position.
static int classify(const hsph_world *w, size_t i, float limit2, float *value)
{
	const particle_store *ps = &w->particles;
	float v[3];
	leapfrog_velocity_now(ps, i, 0.5f * (float)w->dt_prev, v);
	float a2 = ps->ax[i] * ps->ax[i] + ps->ay[i] * ps->ay[i] + ps->az[i] * ps->az[i];
	float v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
	float rho = ps->rho[i];
	int reason = blow_up_reason(a2, rho, w->sph.phase_rho0[ps->phase[i]], v2, limit2);
	if (reason == 0 && !isfinite(ps->x[i] + ps->y[i] + ps->z[i]))
		reason = BLOW_UP_NONFINITE;
	*value = reason == BLOW_UP_DENSITY_HIGH ? rho
	         : reason == BLOW_UP_SPEED      ? sqrtf(v2)
	         : !isfinite(rho)               ? rho
	         : !isfinite(v2)                ? v2
	                                        : a2;
	return reason;
}

static int failure_kind(int reason)
{
	return reason == BLOW_UP_DENSITY_HIGH ? HSPH_FAILURE_DENSITY
	       : reason == BLOW_UP_SPEED      ? HSPH_FAILURE_SPEED
	                                      : HSPH_FAILURE_NONFINITE;
}

// Clamp the particle's velocity at this time to CLAMP_MACH sound speeds; a fresh particle's v_n is its
// velocity, a carried one's is v_{n-1/2} + dt_{n-1}/2 a_n, so there the half-step velocity is scaled.
static void clamp_speed(hsph_world *w, size_t i)
{
	particle_store *ps = &w->particles;
	float v[3];
	leapfrog_velocity_now(ps, i, 0.5f * (float)w->dt_prev, v);
	float speed = sqrtf(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
	float keep = CLAMP_MACH * sqrtf(w->gradient_scale * w->sph.stiffness);
	float scale = speed > keep ? keep / speed : 1.0f;
	ps->vx[i] *= scale;
	ps->vy[i] *= scale;
	ps->vz[i] *= scale;
	ps->vhx[i] *= scale;
	ps->vhy[i] *= scale;
	ps->vhz[i] *= scale;
	// A carried particle's acceleration may alone exceed the limit over half a step: start it afresh
	// from the clamped velocity (the leap-frog treats a fresh particle's velocity as v_n).
	ps->flags[i] |= PARTICLE_FRESH;
}

hsph_result hsph__recover_particles(hsph_world *w, hsph_result result, int attempt, int source)
{
	particle_store *ps = &w->particles;
	const float limit2 = blow_up_speed_limit2(w);
	const int recover = w->def.on_instability == HSPH_INSTABILITY_RECOVER;
	hsph_failure_info *f = &w->failure;
	hsph__failure_reset(f);
	f->result = result;
	f->step = w->step_count;
	f->time = w->time;
	f->kind = source == RECOVERY_SOURCE_FLUID ? HSPH_FAILURE_NONFINITE : HSPH_FAILURE_COUPLING;

	uint8_t *remove = NULL;
	if (recover && ps->count > 0) {
		remove = hsph__mem_calloc(ps->count, 1);
		if (remove == NULL) {
			char cause[WORLD_ERROR_SIZE];
			memcpy(cause, w->last_error, sizeof cause);
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory recovering from: %s", cause);
		}
	}
	uint32_t removed = 0, clamped = 0;
	for (size_t i = 0; i < ps->count; ++i) {
		float value = 0.0f;
		int reason = classify(w, i, limit2, &value);
		if (!reason)
			continue;
		if (f->count++ == 0) {
			f->kind = failure_kind(reason);
			f->particle_id = ps->id[i];
			f->position[0] = ps->x[i];
			f->position[1] = ps->y[i];
			f->position[2] = ps->z[i];
			f->value = value;
		}
		if (!recover)
			continue;
		// First try: a particle that only went too fast keeps going, slower; the rest, and anything that
		// still fails on a later try of the same step, is removed.
		if (reason == BLOW_UP_SPEED && attempt == 0) {
			clamp_speed(w, i);
			clamped++;
		} else {
			remove[i] = 1;
			w->ledger[ps->phase[i]].unstable++;
			removed++;
		}
	}
	if (!recover || f->count == 0 || attempt >= RECOVERY_MAX_ATTEMPTS) {
		hsph__mem_free(remove);
		if (f->count == 0 || !recover)
			return result; // nothing on the particles to repair (a mesh or tool force), or stop
		f->recovered = 0;
		char cause[WORLD_ERROR_SIZE]; // last_error is rewritten below: not a source of its own format
		memcpy(cause, w->last_error, sizeof cause);
		return hsph__world_fail(w, result, "recovery gave up after %d tries in the step at t = %.6g s: %s", attempt,
		                       w->time, cause);
	}
	if (removed > 0) {
		hsph__particles_compact(ps, remove, 0);
		w->lists_valid = 0;
	}
	hsph__mem_free(remove);
	w->recovered_particles += removed;
	w->stats.recovered_removed += removed;
	w->stats.recovered_clamped += clamped;
	f->recovered = 1;
	char msg[WORLD_ERROR_SIZE + 128];
	snprintf(msg, sizeof msg, "recovered at t = %.6g s: removed %u and slowed %u particles after: %s", w->time,
	         removed, clamped, w->last_error);
	hsph__log(HSPH_LOG_WARNING, msg);
	return HSPH_OK;
}

hsph_result hsph_world_get_failure(const hsph_world *w, hsph_failure_info *info, size_t info_size)
{
	GUARD_WORLD(w);
	if (info == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	memcpy(info, &w->failure, info_size < sizeof w->failure ? info_size : sizeof w->failure);
	return HSPH_OK;
}
