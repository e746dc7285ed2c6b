#define _POSIX_C_SOURCE 200809L

#include "io/io_file.h"

#include <errno.h>
#include <stdarg.h>
#include <string.h>
#include <fcntl.h>
#include <locale.h>
#include <unistd.h>

#include "base/alloc.h"
#include "base/message.h"

FILE *hsph__io_open_temp(const char *path, char *tmp, size_t tmp_size, int *err)
{
	for (unsigned attempt = 0; attempt < 100; ++attempt) {
		snprintf(tmp, tmp_size, "%s.tmp%ld.%u", path, (long)getpid(), attempt);
		int fd = open(tmp, O_WRONLY | O_CREAT | O_EXCL, 0666);
		if (fd < 0) {
			if (errno == EEXIST)
				continue;
			*err = errno;
			return NULL;
		}
		FILE *f = fdopen(fd, "wb");
		if (f == NULL) {
			*err = errno;
			close(fd);
			remove(tmp);
		}
		return f;
	}
	*err = EEXIST;
	return NULL;
}

hsph_result hsph__io_commit_temp(FILE *f, int write_error, const char *tmp, const char *path, char *error,
                                size_t error_size)
{
	int err = write_error;
	errno = 0;
	if (fclose(f) != 0 && err == 0)
		err = errno ? errno : EIO;
	if (err) {
		hsph__message(error, error_size, "%s: writing %s failed: %s", path, tmp, strerror(err));
		remove(tmp);
		return HSPH_ERROR_IO;
	}
	if (rename(tmp, path) != 0) {
		err = errno;
		hsph__message(error, error_size, "%s: cannot rename %s to it: %s", path, tmp, strerror(err));
		remove(tmp);
		return HSPH_ERROR_IO;
	}
	return HSPH_OK;
}

void hsph__io_c_decimal_point(char *num)
{
	const char *dp = localeconv()->decimal_point;
	if (dp == NULL || dp[0] == '\0' || strcmp(dp, ".") == 0)
		return;
	size_t dl = strlen(dp);
	char *p = strstr(num, dp);
	if (p != NULL) {
		*p = '.';
		memmove(p + 1, p + dl, strlen(p + dl) + 1);
	}
}

void hsph__io_format_double(char *buf, size_t size, double v)
{
	snprintf(buf, size, "%.17g", v);
	hsph__io_c_decimal_point(buf);
}

int hsph__io_dump_complete(hsph_particle_dump *d)
{
	// One element even for an empty dump, so that every pointer of a successful read is valid.
	size_t n = d->count ? d->count : 1;
	float **opt[5] = { &d->vx, &d->vy, &d->vz, &d->density, &d->pressure };
	for (int k = 0; k < 5; ++k)
		if (*opt[k] == NULL && (*opt[k] = hsph__mem_calloc(n, sizeof(float))) == NULL)
			return -1;
	if (d->id == NULL) {
		if ((d->id = hsph__mem_calloc(n, sizeof *d->id)) == NULL)
			return -1;
		for (size_t i = 0; i < d->count; ++i)
			d->id[i] = (uint32_t)i;
	}
	return 0;
}

void hsph__io_out_bytes(hsph__io_out *o, const void *data, size_t size)
{
	if (o->err || size == 0)
		return;
	errno = 0;
	if (fwrite(data, 1, size, o->f) != size)
		o->err = errno ? errno : EIO;
}

void hsph__io_out_text(hsph__io_out *o, const char *fmt, ...)
{
	if (o->err)
		return;
	va_list ap;
	va_start(ap, fmt);
	errno = 0;
	int n = vfprintf(o->f, fmt, ap);
	va_end(ap);
	if (n < 0)
		o->err = errno ? errno : EIO;
}

hsph_result hsph__io_out_open(const char *path, hsph__io_out **out, char *error, size_t error_size)
{
	*out = NULL;
	size_t tmp_size = strlen(path) + 48;
	hsph__io_out *o = hsph__mem_alloc(sizeof *o);
	char *tmp = hsph__mem_alloc(tmp_size);
	if (tmp == NULL || o == NULL) {
		hsph__mem_free(tmp);
		hsph__mem_free(o);
		hsph__message(error, error_size, "%s: out of memory", path);
		return HSPH_ERROR_OUT_OF_MEMORY;
	}
	o->err = 0;
	o->tmp = tmp;
	o->f = hsph__io_open_temp(path, tmp, tmp_size, &o->err);
	if (o->f == NULL) {
		hsph__message(error, error_size, "%s: cannot create temporary file %s: %s", path, tmp, strerror(o->err));
		hsph__mem_free(tmp);
		hsph__mem_free(o);
		return HSPH_ERROR_IO;
	}
	*out = o;
	return HSPH_OK;
}

hsph_result hsph__io_out_close(hsph__io_out *o, const char *path, char *error, size_t error_size)
{
	hsph_result r = hsph__io_commit_temp(o->f, o->err, o->tmp, path, error, error_size);
	hsph__mem_free(o->tmp);
	hsph__mem_free(o);
	return r;
}

double hsph__io_decode_value(uint64_t u, unsigned size, int is_float, int is_signed)
{
	if (is_float) {
		if (size == 4) {
			uint32_t w = (uint32_t)u;
			float f;
			memcpy(&f, &w, 4);
			return f;
		}
		double d;
		memcpy(&d, &u, 8);
		return d;
	}
	if (is_signed && size < 8 && (u >> (8 * size - 1)) != 0)
		return (double)u - (double)(UINT64_C(1) << (8 * size));
	if (is_signed && size == 8 && (u >> 63) != 0)
		return -(double)(~u) - 1.0;
	return (double)u;
}
