// Published copies of the particles (frames.c): what the host reads while the step runs beside it
// (include/hemosph/hemosph.h: hsph_world_acquire_frame). FRAME_SLOTS copies; the stepping thread
// writes one that nobody holds and is not the latest, then makes it the latest; any thread may hold
// the latest while it reads it. A mutex guards only which copy is the latest and who holds what
// (a few instructions), never a copy's contents: the step never waits for a reader, and a reader
// waits at most for another thread's acquire or release.
#ifndef HSPH_FRAMES_H
#define HSPH_FRAMES_H

#include <stddef.h>
#include <stdint.h>

// Three copies: the latest, one a slow reader may still hold, and one to write. With more readers
// holding older copies at once, a publication may find no free copy and is skipped (the latest stays
// the one before): hsph__frames_publish says so.
#define FRAME_SLOTS 3

typedef struct frame_set frame_set;

// A state: what the stepping thread publishes (the particle store's arrays) and what a reader holds
// (a copy's arrays).
typedef struct frame_data {
	size_t count;
	uint64_t step;
	double time;
	const float *x, *y, *z, *vx, *vy, *vz;
	const uint32_t *id;
	const uint8_t *phase;
} frame_data;

// NULL when out of memory.
frame_set *hsph__frames_create(void);
// Nobody may hold a copy any more. NULL is a no-op.
void hsph__frames_destroy(frame_set *frames);

// Copy `src` and make it the latest. One thread at a time (the stepping thread). 0: published;
// 1: skipped, every other copy is held; -1: out of memory (the latest stays the one before).
int hsph__frames_publish(frame_set *frames, const frame_data *src);

// Hold the latest copy: its slot (0 .. FRAME_SLOTS - 1) and *out, or -1 when none was published yet.
// Any thread. The copy stays as it is until the slot is released.
int hsph__frames_acquire(frame_set *frames, frame_data *out);
// Give back a slot taken by hsph__frames_acquire: 0, or -1 when the slot is not held.
int hsph__frames_release(frame_set *frames, int slot);

#endif
