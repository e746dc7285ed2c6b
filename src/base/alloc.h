// Every allocation of the library goes through these (host.h: hsph_set_allocator), so that a host can
// account for the library's memory, put it in its own arena, or make allocations fail on purpose.
#ifndef HSPH_ALLOC_H
#define HSPH_ALLOC_H

#include <stddef.h>
#include <stdint.h>

void *hsph__mem_alloc(size_t size);
void *hsph__mem_calloc(size_t count, size_t size); // zeroed; NULL when count * size overflows
void *hsph__mem_realloc(void *ptr, size_t size);
void hsph__mem_free(void *ptr);
// Grow *data to hold at least `needed` entries (the capacity doubles from 1024): 1, or 0 when out of
// memory (*data and *capacity then unchanged).
int hsph__mem_reserve_u32(uint32_t **data, size_t *capacity, size_t needed);
// The same, doubling no further than `most` entries while `needed` is within it (the neighbour lists
// near max_memory_mib, neighbours.c); past it, doubling again, so that growing entry by entry stays
// linear.
int hsph__mem_reserve_u32_within(uint32_t **data, size_t *capacity, size_t needed, size_t most);

#endif
