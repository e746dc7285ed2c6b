#define _POSIX_C_SOURCE 200809L

#include "io/io_file.h"

#include <errno.h>
#include <string.h>
#include <fcntl.h>
#include <unistd.h>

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
