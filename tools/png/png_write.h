// hsph_png_write(): the one PNG writer of the project's tools (tools/png/README.md says why here).
// Public headers only; linked into the CLI (snapshots, `hemosph render -o x.png`) and, through
// tools/validate/, into the CLI and the test runner (the validation plots).
#ifndef HSPH_PNG_WRITE_H
#define HSPH_PNG_WRITE_H

#include <stddef.h>
#include <stdint.h>

// Write `rgb` (width * height * 3 bytes, rows top to bottom) as an 8-bit RGB PNG. The file is
// written beside `path` under a temporary name and renamed into place, so a reader watching the
// folder never sees half a picture. Returns 0, or -1 with a message naming the path in `error`.
int hsph_png_write(const char *path, const uint8_t *rgb, int width, int height, char *error, size_t error_size);

#endif
