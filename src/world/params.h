// Validation of definitions against the ranges of params.c.
#ifndef HSPH_PARAMS_H
#define HSPH_PARAMS_H

#include "hemosph/hemosph.h"

#define HSPH_DEF_COOKIE 0x68737068u // "hsph"

// Copy a host's definition (of its own struct_size) into a full one and check every value.
// On failure writes a message naming the field, the value and the range.
hsph_result hsph__world_def_copy(const hsph_world_def *in, hsph_world_def *out, char *error, size_t size);

// 0 if the box is finite and at least 2 reach wide on every axis (walls.h: reach = h (1 + skin)),
// else -1 with a message.
int hsph__check_domain(const float min[3], const float max[3], float reach, char *error, size_t size);

#endif
