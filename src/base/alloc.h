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
// Growable arrays: the one rule for how an array grows. Its capacity doubles, from `initial` or from
// what it was, until it holds `needed` elements, so that adding element by element costs amortised
// O(1); with a limit `most` (SIZE_MAX: none) it doubles no further than `most` while `needed` is within
// it (the neighbour lists near max_memory_mib). Never less than `needed` (where doubling would overflow,
// exactly `needed`); the caller checks that its arrays' bytes fit a size_t.
size_t hsph__grown_capacity(size_t capacity, size_t needed, size_t initial, size_t most);
// `items` (of *capacity elements of `size` bytes) grown by that rule to hold `needed` (at least 1): the array,
// moved or not, with *capacity updated; NULL when out of memory or too large (`items` and *capacity
// then unchanged, the array still valid). Several arrays that share one capacity take
// hsph__grown_capacity and grow each.
void *hsph__array_grow(void *items, size_t *capacity, size_t needed, size_t size, size_t initial);
// Several arrays sharing one capacity, grown by the same rule: arrays[k] of sizes[k] bytes per
// element, replaced by where it now is (the caller stores them back whatever the result). 1, or 0
// when out of memory (each array still valid, those already grown kept, *capacity unchanged: the
// next call grows the rest).
int hsph__arrays_grow(size_t *capacity, size_t needed, size_t initial, size_t count, void *arrays[],
                      const size_t sizes[]);

// Grow *data to hold at least `needed` entries (the capacity doubles from 1024): 1, or 0 when out of
// memory (*data and *capacity then unchanged).
int hsph__mem_reserve_u32(uint32_t **data, size_t *capacity, size_t needed);
// The same, doubling no further than `most` entries while `needed` is within it (the neighbour lists
// near max_memory_mib, neighbours.c); past it, doubling again, so that growing entry by entry stays
// linear.
int hsph__mem_reserve_u32_within(uint32_t **data, size_t *capacity, size_t needed, size_t most);

#endif
