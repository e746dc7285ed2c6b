// Validation of definitions against the range table of params.c (hsph_param, hemosph/types.h): every
// layer's validator checks a tunable through these two, so that each range is written once.
#ifndef HSPH_PARAMS_H
#define HSPH_PARAMS_H

#include "hemosph/hemosph.h"

#define HSPH_DEF_COOKIE 0x68737068u // "hsph"

// Copy a host's definition (of its own struct_size) into a full one and check every value.
// On failure writes a message naming the field, the value and the range.
hsph_result hsph__world_def_copy(const hsph_world_def *in, hsph_world_def *out, char *error, size_t size);

// 0 if `value` lies in the range of `param` (a closed bound with a float's rounding of slack), else -1
// with "NAME = VALUE UNIT is outside the accepted range [MIN, MAX]" (brackets as the bounds are open or
// closed, and the table's note on a special value) in error.
int hsph__param_check(hsph_param param, double value, char *error, size_t size);

// The same check; outside the range it fails the world (HSPH_ERROR_INVALID_ARGUMENT) with "WHO: " and
// the message (no prefix when who is NULL).
hsph_result hsph__param_check_world(hsph_world *w, const char *who, hsph_param param, double value);

// 0 if the box is finite and at least 2 reach wide on every axis (walls.h: reach = h (1 + skin)),
// else -1 with a message.
int hsph__check_domain(const float min[3], const float max[3], float reach, char *error, size_t size);

#endif
