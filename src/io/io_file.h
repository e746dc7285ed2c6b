// Helpers shared by the file-format modules (io_vtk_write.c, io_vtk_read.c, io_ply.c). Not used by the simulation modules.
#ifndef HSPH_IO_FILE_H
#define HSPH_IO_FILE_H

#include <stddef.h>
#include <stdio.h>

#include "hemosph/base.h"

// Open a fresh temporary file beside `path` (same directory, so rename() stays atomic) and write its
// name into tmp. O_EXCL keeps two writers from sharing one; mode 0666 lets the umask decide, as
// fopen() would. NULL with *err = errno on failure.
FILE *hsph__io_open_temp(const char *path, char *tmp, size_t tmp_size, int *err);

// Close the temporary file and rename it to `path` (atomic replacement), or remove it when anything
// failed: write_error is the first errno of the writes (0: none). The message names both files.
hsph_result hsph__io_commit_temp(FILE *f, int write_error, const char *tmp, const char *path, char *error,
                                size_t error_size);

#endif
