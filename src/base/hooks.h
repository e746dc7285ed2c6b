// The process-wide log and misuse hooks (hooks.c), set by the host with hsph_set_log and
// hsph_set_misuse_handler. Process-wide, not per world: a call that has no live world (a NULL
// handle) must still be able to report.
#ifndef HSPH_HOOKS_H
#define HSPH_HOOKS_H

#include "hemosph/host.h"

// Log a message at `level` through the host's sink (no-op without one, or below its level).
void hsph__log(hsph_log_level level, const char *message);
// Report API misuse by `function` to the host's handler, and log it at HSPH_LOG_ERROR.
void hsph__misuse(const char *function, const char *message);

#endif
