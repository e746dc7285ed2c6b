// Error messages into caller buffers, shared by the modules that report through a char buffer
// (scene files, file formats). No simulation state here: the format modules stay public-API only.
#ifndef HSPH_MESSAGE_H
#define HSPH_MESSAGE_H

#include <stddef.h>

#if defined(__GNUC__)
#define HSPH_PRINTF_LIKE(f, a) __attribute__((format(printf, f, a)))
#else
#define HSPH_PRINTF_LIKE(f, a)
#endif

// printf into buf (at most size bytes, always terminated); a NULL buf or size 0 is a no-op.
void hsph__message(char *buf, size_t size, const char *fmt, ...) HSPH_PRINTF_LIKE(3, 4);

#endif
