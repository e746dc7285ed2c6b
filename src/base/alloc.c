// The allocator hooks (host.h: hsph_set_allocator): recorded here; every allocation of the library
// goes through hsph__mem_* (alloc.h).
#include "base/alloc.h"

#include <stdlib.h>
#include <string.h>

#include "base/hooks.h"
#include "hemosph/host.h"

static hsph_allocator allocator;

hsph_result hsph_set_allocator(const hsph_allocator *a)
{
	if (a == NULL) {
		memset(&allocator, 0, sizeof allocator);
		return HSPH_OK;
	}
	if (a->alloc == NULL || a->realloc == NULL || a->free == NULL) {
		hsph__misuse(__func__, "alloc, realloc and free must all be set (or pass NULL)");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	allocator = *a;
	return HSPH_OK;
}

void *hsph__mem_alloc(size_t size)
{
	if (size == 0)
		size = 1; // one answer for every allocator: a unique pointer
	return allocator.alloc ? allocator.alloc(size, allocator.user) : malloc(size);
}

void *hsph__mem_calloc(size_t count, size_t size)
{
	if (size != 0 && count > SIZE_MAX / size)
		return NULL;
	size_t bytes = count * size;
	void *p = hsph__mem_alloc(bytes);
	if (p != NULL)
		memset(p, 0, bytes ? bytes : 1);
	return p;
}

void *hsph__mem_realloc(void *ptr, size_t size)
{
	if (size == 0)
		size = 1;
	return allocator.realloc ? allocator.realloc(ptr, size, allocator.user) : realloc(ptr, size);
}

int hsph__mem_reserve_u32(uint32_t **data, size_t *capacity, size_t needed)
{
	return hsph__mem_reserve_u32_within(data, capacity, needed, SIZE_MAX);
}

int hsph__mem_reserve_u32_within(uint32_t **data, size_t *capacity, size_t needed, size_t most)
{
	if (needed <= *capacity)
		return 1;
	size_t cap = hsph__grown_capacity(*capacity, needed, 1024, most);
	uint32_t *grown = cap <= SIZE_MAX / sizeof *grown ? hsph__mem_realloc(*data, cap * sizeof *grown) : NULL;
	if (grown == NULL)
		return 0;
	*data = grown;
	*capacity = cap;
	return 1;
}

size_t hsph__grown_capacity(size_t capacity, size_t needed, size_t initial, size_t most)
{
	size_t cap = capacity ? capacity : initial;
	while (cap < needed)
		cap = cap > SIZE_MAX / 2 ? needed : 2 * cap;
	if (cap > most && needed <= most)
		cap = most;
	return cap;
}

void *hsph__array_grow(void *items, size_t *capacity, size_t needed, size_t size, size_t initial)
{
	if (needed <= *capacity)
		return items;
	size_t cap = hsph__grown_capacity(*capacity, needed, initial, SIZE_MAX);
	void *grown = cap <= SIZE_MAX / size ? hsph__mem_realloc(items, cap * size) : NULL;
	if (grown == NULL)
		return NULL;
	*capacity = cap;
	return grown;
}

int hsph__arrays_grow(size_t *capacity, size_t needed, size_t initial, size_t count, void *arrays[],
                      const size_t sizes[])
{
	if (needed <= *capacity)
		return 1;
	const size_t cap = hsph__grown_capacity(*capacity, needed, initial, SIZE_MAX);
	int ok = 1;
	for (size_t k = 0; k < count; ++k) {
		void *grown = cap <= SIZE_MAX / sizes[k] ? hsph__mem_realloc(arrays[k], cap * sizes[k]) : NULL;
		if (grown != NULL)
			arrays[k] = grown;
		ok &= grown != NULL;
	}
	if (ok)
		*capacity = cap;
	return ok;
}

void hsph__mem_free(void *ptr)
{
	if (ptr == NULL)
		return;
	if (allocator.free)
		allocator.free(ptr, allocator.user);
	else
		free(ptr);
}
