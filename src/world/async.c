// The asynchronous step (include/hemosph/hemosph.h, "Asynchronous steps"): hsph_world_step_begin and
// hsph_world_advance_begin hand hsph_world_step / hsph_world_advance to the world's driver thread
// (base/driver.h) and return; hsph_world_step_end waits for it. The published frames
// (hsph_world_acquire_frame, base/frames.h) let other threads read the last completed state meanwhile.
//
// The step is the synchronous one, called on another thread: the same code in the same order, so the
// result is bitwise the same. What keeps the host's threads off the world meanwhile is the guard
// (hub.c: hsph__world_check): while async.active is set every public call on any thread but the
// driver's is refused, except those named there and the ones of this file, which check the handle
// only. The frames are published by the stepping thread (the host in begin, the driver after each
// step: world.c) and held by readers under the frames' own lock.
#include <string.h>

#include "base/driver.h"
#include "base/frames.h"
#include "base/hooks.h"
#include "world/world.h"

// The job of the driver thread: the synchronous call, whose guard lets the driver through.
static void run_step(void *context)
{
	hsph_world *w = context;
	async_state *a = &w->async;
	a->result = a->advance ? hsph_world_advance(w, a->arg, a->max_steps, NULL) : hsph_world_step(w, a->arg);
}

// The driver (made on first use, again in a child after fork) and the frames, then the start state
// as the latest frame, then the job handed over. The arguments were checked.
static hsph_result begin(hsph_world *w, const char *function)
{
	async_state *a = &w->async;
	if (a->driver != NULL && !hsph__driver_is_ours(a->driver)) {
		hsph__driver_destroy(a->driver); // the parent's thread: only freed
		a->driver = NULL;
	}
	if (a->driver == NULL && (a->driver = hsph__driver_create()) == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "%s: cannot start the world's driver thread", function);
	if (a->frames == NULL) {
		frame_set *frames = hsph__frames_create();
		if (frames == NULL)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "%s: out of memory for the frames", function);
		// Atomic: a reader thread may already be polling hsph_world_acquire_frame.
		__atomic_store_n(&a->frames, frames, __ATOMIC_RELEASE);
		a->published = 0;
	}
	hsph__world_publish_frame(w); // the state the step starts from, unless it is the latest already
	// Atomic: a thread that saw the last step active may still be recording its refusal.
	__atomic_store_n(&a->refused, NULL, __ATOMIC_RELAXED);
	a->result = HSPH_OK;
	__atomic_store_n(&a->active, 1, __ATOMIC_RELEASE);
	hsph__driver_start(a->driver, run_step, w);
	return HSPH_OK;
}

hsph_result hsph_world_step_begin(hsph_world *w, double dt)
{
	GUARD_MUTABLE(w);
	if (!(dt >= 0.0 && dt <= 1.0))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: dt = %g s is outside [0, 1] (0 = adaptive)",
		                       __func__, dt);
	w->async.advance = 0;
	w->async.arg = dt;
	w->async.max_steps = 0;
	return begin(w, __func__);
}

hsph_result hsph_world_advance_begin(hsph_world *w, double duration, uint32_t max_steps)
{
	GUARD_MUTABLE(w);
	if (!(duration >= 0.0 && duration < 1e9))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "%s: duration = %g s is not a finite non-negative time", __func__, duration);
	w->async.advance = 1;
	w->async.arg = duration;
	w->async.max_steps = max_steps;
	return begin(w, __func__);
}

hsph_result hsph_world_step_end(hsph_world *w)
{
	if (!hsph__world_usable(w, __func__))
		return HSPH_ERROR_INVALID_ARGUMENT;
	async_state *a = &w->async;
	if (!__atomic_load_n(&a->active, __ATOMIC_ACQUIRE)) {
		// No asynchronous step: the world is the caller's, last_error may be written. (From a callback
		// of a synchronous step too: nothing to wait for.)
		hsph__misuse(__func__, "no asynchronous step to end (hsph_world_step_begin was not called)");
		return hsph__world_fail(w, HSPH_ERROR_STATE, "%s: no asynchronous step to end (call hsph_world_step_begin first)",
		                       __func__);
	}
	if (hsph__driver_is_current(a->driver)) {
		// A callback of the step: it would wait for itself. This is the step's thread, so last_error is its own.
		hsph__misuse(__func__, "not allowed inside a step callback (the step would wait for itself)");
		return hsph__world_fail(w, HSPH_ERROR_STATE, "%s is not allowed during a step or a callback", __func__);
	}
	hsph__driver_wait(a->driver);
	__atomic_store_n(&a->active, 0, __ATOMIC_RELEASE);
	hsph_result r = a->result;
	const char *refused = __atomic_exchange_n(&a->refused, NULL, __ATOMIC_RELAXED);
	if (r == HSPH_OK && refused != NULL)
		hsph__world_fail(w, HSPH_ERROR_STATE, "%s is not allowed during an asynchronous step (it was refused)", refused);
	return r;
}

hsph_result hsph_world_acquire_frame(const hsph_world *w, hsph_particle_frame *frame, size_t frame_size)
{
	// The handle only: any thread, any time (never last_error, which the step may be writing).
	if (!hsph__world_usable(w, __func__))
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (frame == NULL || frame_size < sizeof *frame) {
		hsph__misuse(__func__, "frame is NULL or frame_size is below sizeof(hsph_particle_frame)");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(frame, 0, sizeof *frame);
	// Made by the first begin (released there; NULL before), freed only by destroy.
	frame_set *frames = __atomic_load_n(&w->async.frames, __ATOMIC_ACQUIRE);
	frame_data d;
	int slot = frames != NULL ? hsph__frames_acquire(frames, &d) : -1;
	if (slot < 0)
		return HSPH_ERROR_NOT_FOUND;
	frame->count = d.count;
	frame->step = d.step;
	frame->time = d.time;
	frame->x = d.x, frame->y = d.y, frame->z = d.z;
	frame->vx = d.vx, frame->vy = d.vy, frame->vz = d.vz;
	frame->id = d.id;
	frame->phase = d.phase;
	frame->internal_slot = (uint32_t)slot;
	frame->internal_held = 1;
	return HSPH_OK;
}

hsph_result hsph_world_release_frame(const hsph_world *w, hsph_particle_frame *frame)
{
	if (!hsph__world_usable(w, __func__))
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (frame == NULL) {
		hsph__misuse(__func__, "frame is NULL");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	if (!frame->internal_held)
		return HSPH_OK; // zeroed: never acquired, or released already
	frame_set *frames = __atomic_load_n(&w->async.frames, __ATOMIC_ACQUIRE);
	if (frames == NULL || hsph__frames_release(frames, (int)frame->internal_slot) != 0) {
		hsph__misuse(__func__, "the frame was not acquired from this world (or was released already)");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	memset(frame, 0, sizeof *frame);
	return HSPH_OK;
}
