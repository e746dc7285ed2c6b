// Published copies of the particles (frames.h). C99 + POSIX threads.
#define _POSIX_C_SOURCE 200809L

#include "base/frames.h"

#include <pthread.h>
#include <string.h>

#include "base/alloc.h"

typedef struct frame_slot {
	size_t count, capacity;
	uint64_t step;
	double time;
	float *x, *y, *z, *vx, *vy, *vz;
	uint32_t *id;
	uint8_t *phase;
	int readers;            // under the lock
} frame_slot;

struct frame_set {
	pthread_mutex_t lock;   // guards `latest` and every slot's `readers`
	int latest;             // -1 until the first publication
	frame_slot slot[FRAME_SLOTS];
};

frame_set *hsph__frames_create(void)
{
	frame_set *f = hsph__mem_calloc(1, sizeof *f);
	if (f == NULL)
		return NULL;
	if (pthread_mutex_init(&f->lock, NULL) != 0) {
		hsph__mem_free(f);
		return NULL;
	}
	f->latest = -1;
	return f;
}

static void slot_free(frame_slot *s)
{
	void *arrays[] = { s->x, s->y, s->z, s->vx, s->vy, s->vz, s->id, s->phase };
	for (size_t k = 0; k < sizeof arrays / sizeof *arrays; ++k)
		hsph__mem_free(arrays[k]);
}

void hsph__frames_destroy(frame_set *f)
{
	if (f == NULL)
		return;
	for (int k = 0; k < FRAME_SLOTS; ++k)
		slot_free(&f->slot[k]);
	pthread_mutex_destroy(&f->lock);
	hsph__mem_free(f);
}

// Room for `count` particles in a slot nobody reads: -1 when out of memory (the slot keeps its old
// arrays, which are freed with it).
static int slot_reserve(frame_slot *s, size_t count)
{
	if (count <= s->capacity)
		return 0;
	size_t cap = hsph__grown_capacity(s->capacity, count, 1024, SIZE_MAX / sizeof(float));
	float **floats[] = { &s->x, &s->y, &s->z, &s->vx, &s->vy, &s->vz };
	for (size_t k = 0; k < sizeof floats / sizeof *floats; ++k) {
		float *p = hsph__mem_realloc(*floats[k], cap * sizeof(float));
		if (p == NULL)
			return -1;
		*floats[k] = p;
	}
	uint32_t *id = hsph__mem_realloc(s->id, cap * sizeof *id);
	if (id == NULL)
		return -1;
	s->id = id;
	uint8_t *phase = hsph__mem_realloc(s->phase, cap);
	if (phase == NULL)
		return -1;
	s->phase = phase;
	s->capacity = cap;
	return 0;
}

int hsph__frames_publish(frame_set *f, const frame_data *src)
{
	pthread_mutex_lock(&f->lock);
	int target = -1;
	for (int k = 0; k < FRAME_SLOTS && target < 0; ++k)
		if (k != f->latest && f->slot[k].readers == 0)
			target = k;
	pthread_mutex_unlock(&f->lock);
	if (target < 0)
		return 1;
	// Not the latest and held by nobody, so no reader can take it until it is published below; only
	// this (the stepping) thread writes slots.
	frame_slot *s = &f->slot[target];
	if (slot_reserve(s, src->count) != 0)
		return -1;
	s->count = src->count;
	s->step = src->step;
	s->time = src->time;
	if (src->count > 0) {
		size_t n = src->count * sizeof(float);
		memcpy(s->x, src->x, n);
		memcpy(s->y, src->y, n);
		memcpy(s->z, src->z, n);
		memcpy(s->vx, src->vx, n);
		memcpy(s->vy, src->vy, n);
		memcpy(s->vz, src->vz, n);
		memcpy(s->id, src->id, src->count * sizeof *s->id);
		memcpy(s->phase, src->phase, src->count);
	}
	pthread_mutex_lock(&f->lock);
	f->latest = target;
	pthread_mutex_unlock(&f->lock);
	return 0;
}

int hsph__frames_acquire(frame_set *f, frame_data *out)
{
	pthread_mutex_lock(&f->lock);
	int k = f->latest;
	if (k >= 0)
		f->slot[k].readers++;
	pthread_mutex_unlock(&f->lock);
	if (k < 0)
		return -1;
	// Held: the stepping thread writes it no more until it is released.
	const frame_slot *s = &f->slot[k];
	out->count = s->count;
	out->step = s->step;
	out->time = s->time;
	out->x = s->x, out->y = s->y, out->z = s->z;
	out->vx = s->vx, out->vy = s->vy, out->vz = s->vz;
	out->id = s->id;
	out->phase = s->phase;
	return k;
}

int hsph__frames_release(frame_set *f, int slot)
{
	if (slot < 0 || slot >= FRAME_SLOTS)
		return -1;
	pthread_mutex_lock(&f->lock);
	int held = f->slot[slot].readers > 0;
	if (held)
		f->slot[slot].readers--;
	pthread_mutex_unlock(&f->lock);
	return held ? 0 : -1;
}
