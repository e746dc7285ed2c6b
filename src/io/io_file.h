// Helpers shared by the file-format modules (io_vtk_*.c, io_series.c, io_ply.c, io_csv.c). Not used by the simulation modules.
#ifndef HSPH_IO_FILE_H
#define HSPH_IO_FILE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "hemosph/base.h"
#include "hemosph/io.h"
#include "base/message.h"

// Open a fresh temporary file beside `path` (same directory, so rename() stays atomic) and write its
// name into tmp. O_EXCL keeps two writers from sharing one; mode 0666 lets the umask decide, as
// fopen() would. NULL with *err = errno on failure.
FILE *hsph__io_open_temp(const char *path, char *tmp, size_t tmp_size, int *err);

// Close the temporary file and rename it to `path` (atomic replacement), or remove it when anything
// failed: write_error is the first errno of the writes (0: none). The message names both files.
hsph_result hsph__io_commit_temp(FILE *f, int write_error, const char *tmp, const char *path, char *error,
                                size_t error_size);

// The arrays a particle dump's file did not have, for both readers: zeros for velocity, density and
// pressure, and ids in file order (0..count-1). Returns -1 when out of memory (the dump keeps what it
// had, for hsph_particle_dump_free()).
int hsph__io_dump_complete(hsph_particle_dump *dump);

// Put the C decimal point back into a number printf formatted: printf follows LC_NUMERIC, and a host
// that set a locale with a decimal comma would otherwise get "0,25" in files whose formats (CSV, XML
// attributes, JSON) need "0.25". `num` is changed in place.
void hsph__io_c_decimal_point(char *num);

// A number as "%.17g" (reads back to the same double) with the C decimal point; `size` >= 32.
void hsph__io_format_double(char *buf, size_t size, double v);

// A value of `size` bytes (1, 2, 4 or 8) read as an unsigned integer `bits` in the file's byte order,
// as the double it stands for: an IEEE float (size 4 or 8), a two's-complement signed integer, or an
// unsigned one; sign-extended without implementation-defined casts. For both VTK readers.
double hsph__io_decode_value(uint64_t bits, unsigned size, int is_float, int is_signed);

// The writer of the binary VTK formats (legacy and XML): the file, the errno of its first failed
// write (0 while all is well: later writes do nothing, the commit reports it), and a buffer the format
// fills with values converted to its byte order before writing them in large pieces.
#define HSPH_IO_OUT_BUFFER 8192
typedef struct hsph__io_out {
	FILE *f;
	int err;
	char *tmp;                // the temporary file's name (hsph__io_out_open)
	unsigned char buf[HSPH_IO_OUT_BUFFER];
} hsph__io_out;
// A writer on a fresh temporary file beside `path` (hsph__io_open_temp); HSPH_OK with *out, else the
// message names the file.
hsph_result hsph__io_out_open(const char *path, hsph__io_out **out, char *error, size_t error_size);
// Renames the temporary file to `path`, or removes it when a write failed (hsph__io_commit_temp), and
// frees the writer.
hsph_result hsph__io_out_close(hsph__io_out *o, const char *path, char *error, size_t error_size);
void hsph__io_out_bytes(hsph__io_out *o, const void *data, size_t size);
void hsph__io_out_text(hsph__io_out *o, const char *fmt, ...) HSPH_PRINTF_LIKE(2, 3);

#endif
