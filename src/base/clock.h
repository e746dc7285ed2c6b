// The monotonic clock of the step timings (hsph_step_stats), the step budget and the pool's spins.
#ifndef HSPH_CLOCK_H
#define HSPH_CLOCK_H

#include <stdint.h>

// Milliseconds of CLOCK_MONOTONIC (an arbitrary origin): differences are wall time.
double hsph__clock_ms(void);
// The same in nanoseconds.
uint64_t hsph__clock_ns(void);

#endif
