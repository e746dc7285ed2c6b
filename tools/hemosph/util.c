// Helpers shared by the commands: messages, argument scanning, strict number parsing, mkdir -p.
#define _POSIX_C_SOURCE 200809L

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <time.h>

#include "cli.h"

void hsph_cli_error(const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	fputs("hemosph: ", stderr);
	vfprintf(stderr, fmt, ap);
	fputc('\n', stderr);
	va_end(ap);
}

int hsph_cli_next(hsph_cli_args *a, const char **name, const char **value, char *name_buf, size_t name_size)
{
	if (a->next >= a->argc)
		return 0;
	const char *arg = a->argv[a->next++];
	*name = NULL;
	*value = NULL;
	if (arg[0] == '-' && arg[1] != '\0') {
		const char *eq = strchr(arg, '=');
		size_t n = eq ? (size_t)(eq - arg) : strlen(arg);
		if (n >= name_size)
			n = name_size - 1;
		memcpy(name_buf, arg, n);
		name_buf[n] = '\0';
		*name = name_buf;
		*value = eq ? eq + 1 : NULL;
	} else {
		*value = arg;
	}
	return 1;
}

const char *hsph_cli_value(hsph_cli_args *a, const char *name, const char *inline_value)
{
	if (inline_value != NULL)
		return inline_value;
	if (a->next >= a->argc) {
		hsph_cli_error("%s: option %s needs a value", a->command, name);
		return NULL;
	}
	return a->argv[a->next++];
}

int hsph_cli_parse_u64(const char *text, const char *what, uint64_t min, uint64_t max, uint64_t *out)
{
	// strtoull would accept blanks, a sign (and wrap "-3" around) and trailing junk; refuse them.
	if (text == NULL || !isdigit((unsigned char)text[0])) {
		hsph_cli_error("%s: '%s' is not a non-negative integer", what, text ? text : "");
		return -1;
	}
	errno = 0;
	char *end;
	unsigned long long v = strtoull(text, &end, 10);
	if (*end != '\0') {
		hsph_cli_error("%s: '%s' is not a non-negative integer", what, text);
		return -1;
	}
	if (errno == ERANGE || v < min || v > max) {
		hsph_cli_error("%s: %s is outside [%llu, %llu]", what, text, (unsigned long long)min,
		               (unsigned long long)max);
		return -1;
	}
	*out = (uint64_t)v;
	return 0;
}

int hsph_cli_parse_double(const char *text, const char *what, double min, double max, double *out)
{
	if (text == NULL || text[0] == '\0' || isspace((unsigned char)text[0])) {
		hsph_cli_error("%s: '%s' is not a number", what, text ? text : "");
		return -1;
	}
	errno = 0;
	char *end;
	double v = strtod(text, &end);
	if (*end != '\0' || !isfinite(v)) {
		hsph_cli_error("%s: '%s' is not a finite number", what, text);
		return -1;
	}
	if (!(v >= min && v <= max)) {
		hsph_cli_error("%s: %s is outside [%g, %g]", what, text, min, max);
		return -1;
	}
	*out = v;
	return 0;
}

int hsph_cli_split_list(const char *text, const char *what, char **copy, char ***items, size_t *count)
{
	*items = NULL;
	*count = 0;
	size_t n = 1;
	for (const char *p = text; *p; ++p)
		n += *p == ',';
	*copy = malloc(strlen(text) + 1);
	char **v = malloc(n * sizeof *v);
	if (*copy == NULL || v == NULL) {
		free(*copy);
		free(v);
		*copy = NULL;
		hsph_cli_error("out of memory");
		return -1;
	}
	strcpy(*copy, text);
	char *item = *copy;
	for (size_t i = 0; i < n; ++i) {
		char *comma = strchr(item, ',');
		if (comma)
			*comma = '\0';
		v[i] = item;
		item = comma ? comma + 1 : item + strlen(item);
		if (what != NULL && v[i][0] == '\0') {
			hsph_cli_error("%s: empty item in '%s'", what, text);
			free(*copy);
			free(v);
			*copy = NULL;
			return -1;
		}
	}
	*items = v;
	*count = n;
	return 0;
}

int hsph_cli_parse_list(const char *text, const char *what, uint64_t min, uint64_t max, uint64_t **out,
                        size_t *count)
{
	*out = NULL;
	*count = 0;
	char *copy, **items;
	size_t n;
	// No check of empty items here: the number parser refuses them with its own message.
	if (hsph_cli_split_list(text, NULL, &copy, &items, &n) != 0)
		return -1;
	uint64_t *v = malloc(n * sizeof *v);
	int bad = v == NULL;
	if (bad)
		hsph_cli_error("out of memory");
	for (size_t i = 0; i < n && !bad; ++i)
		bad = hsph_cli_parse_u64(items[i], what, min, max, &v[i]) != 0;
	free(copy);
	free(items);
	if (bad) {
		free(v);
		return -1;
	}
	*out = v;
	*count = n;
	return 0;
}

int hsph_cli_mkdir_p(const char *path)
{
	size_t n = strlen(path);
	char *buf = malloc(n + 1);
	if (buf == NULL) {
		errno = ENOMEM;
		return -1;
	}
	memcpy(buf, path, n + 1);
	// Create each prefix that ends before a '/', then the whole path.
	for (size_t i = 1; i <= n; ++i) {
		if (buf[i] != '/' && buf[i] != '\0')
			continue;
		char saved = buf[i];
		buf[i] = '\0';
		if (mkdir(buf, 0777) != 0) {
			int e = errno;
			struct stat st;
			if (e != EEXIST || stat(buf, &st) != 0 || !S_ISDIR(st.st_mode)) {
				free(buf);
				errno = e == EEXIST ? ENOTDIR : e;
				return -1;
			}
		}
		buf[i] = saved;
	}
	free(buf);
	return 0;
}

double hsph_cli_now(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

double hsph_cli_thread_cpu_now(void)
{
	struct timespec ts;
	if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) != 0)
		return 0.0;
	return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

// Scene errors are bad input (exit 2); running out of memory is a runtime failure (exit 1).
static int exit_status_of(hsph_result r)
{
	return r == HSPH_ERROR_OUT_OF_MEMORY ? HSPH_EXIT_RUNTIME : HSPH_EXIT_USAGE;
}

int hsph_cli_load(const char *path, hsph_scene **out_scene, hsph_world **out_world)
{
	char error[1024] = "";
	*out_scene = NULL;
	*out_world = NULL;
	hsph_result r = hsph_scene_load(path, out_scene, error, sizeof error);
	if (r != HSPH_OK) {
		if (error[0])
			hsph_cli_error("%s", error);
		else
			hsph_cli_error("%s: %s", path, hsph_result_string(r));
		return exit_status_of(r);
	}
	error[0] = '\0';
	r = hsph_scene_create_world(*out_scene, out_world, error, sizeof error);
	if (r != HSPH_OK) {
		if (error[0])
			hsph_cli_error("%s", error);
		else
			hsph_cli_error("%s: %s", path, hsph_result_string(r));
		hsph_scene_destroy(*out_scene);
		*out_scene = NULL;
		return exit_status_of(r);
	}
	return HSPH_EXIT_OK;
}
