// The one PNG writer of the tools (png_write.h), on libpng.
#define _POSIX_C_SOURCE 200809L

#include "png_write.h"

#include <errno.h>
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

// libpng reports errors by longjmp; everything the jump could skip over lives in this struct, whose
// address is taken before setjmp, so that nothing the cleanup reads is an indeterminate local.
typedef struct png_job {
	FILE *file;
	png_structp png;
	png_infop info;
} png_job;

static int write_rows(png_job *job, const uint8_t *rgb, int width, int height)
{
	job->png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
	if (job->png == NULL)
		return -1;
	job->info = png_create_info_struct(job->png);
	if (job->info == NULL)
		return -1;
	if (setjmp(png_jmpbuf(job->png)))
		return -1;
	png_init_io(job->png, job->file);
	png_set_IHDR(job->png, job->info, (png_uint_32)width, (png_uint_32)height, 8, PNG_COLOR_TYPE_RGB,
	             PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
	png_write_info(job->png, job->info);
	for (int y = 0; y < height; ++y)
		png_write_row(job->png, (png_const_bytep)(rgb + 3 * (size_t)y * (size_t)width));
	png_write_end(job->png, NULL);
	return 0;
}

int hsph_png_write(const char *path, const uint8_t *rgb, int width, int height, char *error, size_t error_size)
{
	if (error != NULL && error_size > 0)
		error[0] = '\0';
	if (path == NULL || rgb == NULL || width <= 0 || height <= 0) {
		if (error != NULL && error_size > 0)
			snprintf(error, error_size, "%s: no picture to write (%d x %d pixels)", path ? path : "(null)", width,
			         height);
		return -1;
	}
	size_t n = strlen(path);
	char *tmp = malloc(n + 5);
	if (tmp == NULL) {
		if (error != NULL && error_size > 0)
			snprintf(error, error_size, "%s: out of memory", path);
		return -1;
	}
	memcpy(tmp, path, n);
	memcpy(tmp + n, ".tmp", 5);
	png_job job = { NULL, NULL, NULL };
	job.file = fopen(tmp, "wb");
	int open_errno = errno;
	int ok = job.file != NULL && write_rows(&job, rgb, width, height) == 0;
	if (job.png != NULL)
		png_destroy_write_struct(&job.png, job.info ? &job.info : NULL);
	if (job.file != NULL)
		ok = fclose(job.file) == 0 && ok;
	ok = ok && rename(tmp, path) == 0;
	if (!ok) {
		remove(tmp);
		if (error != NULL && error_size > 0)
			snprintf(error, error_size, "%s: cannot write the PNG%s%s", path, job.file == NULL ? ": " : "",
			         job.file == NULL ? strerror(open_errno) : "");
	}
	free(tmp);
	return ok ? 0 : -1;
}
