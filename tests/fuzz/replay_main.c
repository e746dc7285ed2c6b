// Replay driver for the fuzz harnesses without libFuzzer (make fuzz-replay, part of make check):
// calls LLVMFuzzerTestOneInput() once on every file named on the command line and on every file of
// every directory named there (not recursively), so the committed corpus and the crashers found so
// far run as regression tests with the normal (or the sanitizer) build. A crash or abort() of the
// harness fails the run and names the input (a sanitizer's report does not: FUZZ_REPLAY_VERBOSE=1
// prints each input before it runs).
#define _POSIX_C_SOURCE 200809L // opendir, stat, sigaction

#include <dirent.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fuzz_common.h"

static const char *current_input;

static void on_fatal_signal(int sig)
{
	static const char head[] = "replay: fatal signal on input ";
	ssize_t ignored = write(2, head, sizeof head - 1);
	if (current_input)
		ignored = write(2, current_input, strlen(current_input));
	ignored = write(2, "\n", 1);
	(void)ignored;
	signal(sig, SIG_DFL);
	raise(sig);
}

static int run_file(const char *path, int verbose)
{
	FILE *f = fopen(path, "rb");
	if (f == NULL) {
		fprintf(stderr, "replay: cannot open %s\n", path);
		return 1;
	}
	size_t cap = 4096, len = 0;
	unsigned char *buf = malloc(cap);
	for (;;) {
		if (buf == NULL) {
			fclose(f);
			fprintf(stderr, "replay: out of memory reading %s\n", path);
			return 1;
		}
		len += fread(buf + len, 1, cap - len, f);
		if (len < cap)
			break;
		unsigned char *b = realloc(buf, 2 * cap);
		if (b == NULL)
			free(buf);
		buf = b;
		cap *= 2;
	}
	int failed = ferror(f);
	fclose(f);
	if (failed) {
		free(buf);
		fprintf(stderr, "replay: cannot read %s\n", path);
		return 1;
	}
	if (verbose)
		fprintf(stderr, "replay: %s (%zu bytes)\n", path, len);
	// An exact-size copy, as libFuzzer passes it, so that ASan sees a read past the input.
	unsigned char *input = malloc(len ? len : 1);
	if (input == NULL) {
		free(buf);
		return 1;
	}
	memcpy(input, buf, len);
	free(buf);
	current_input = path;
	LLVMFuzzerTestOneInput(input, len);
	current_input = NULL;
	free(input);
	return 0;
}

static int compare(const void *a, const void *b)
{
	return strcmp(*(char *const *)a, *(char *const *)b);
}

// Every regular file of `dir`, in name order (so that runs are reproducible).
static int run_dir(const char *dir, int verbose, size_t *count)
{
	DIR *d = opendir(dir);
	if (d == NULL) {
		fprintf(stderr, "replay: cannot open directory %s\n", dir);
		return 1;
	}
	char **names = NULL;
	size_t n = 0, cap = 0;
	int errors = 0;
	for (struct dirent *e; (e = readdir(d)) != NULL;) {
		if (e->d_name[0] == '.')
			continue;
		if (n == cap) {
			cap = cap ? 2 * cap : 64;
			char **g = realloc(names, cap * sizeof *g);
			if (g == NULL) {
				errors = 1;
				break;
			}
			names = g;
		}
		size_t len = strlen(dir) + strlen(e->d_name) + 2;
		if ((names[n] = malloc(len)) == NULL) {
			errors = 1;
			break;
		}
		snprintf(names[n++], len, "%s/%s", dir, e->d_name);
	}
	closedir(d);
	if (n)
		qsort(names, n, sizeof *names, compare);
	for (size_t i = 0; i < n; ++i) {
		struct stat st;
		if (stat(names[i], &st) == 0 && S_ISREG(st.st_mode)) {
			errors += run_file(names[i], verbose);
			++*count;
		}
		free(names[i]);
	}
	free(names);
	return errors;
}

int main(int argc, char **argv)
{
	int verbose = getenv("FUZZ_REPLAY_VERBOSE") != NULL;
	// Only where nothing else handles them: a sanitizer installs its own SEGV handler first.
	static const int fatal[] = { SIGABRT, SIGSEGV, SIGBUS, SIGFPE, SIGILL };
	for (size_t i = 0; i < sizeof fatal / sizeof fatal[0]; ++i) {
		struct sigaction old;
		if (sigaction(fatal[i], NULL, &old) == 0 && old.sa_handler == SIG_DFL)
			signal(fatal[i], on_fatal_signal);
	}
	int errors = 0;
	size_t count = 0;
	for (int i = 1; i < argc; ++i) {
		struct stat st;
		if (stat(argv[i], &st) != 0) {
			fprintf(stderr, "replay: no such file or directory: %s\n", argv[i]);
			++errors;
		} else if (S_ISDIR(st.st_mode)) {
			errors += run_dir(argv[i], verbose, &count);
		} else {
			errors += run_file(argv[i], verbose);
			++count;
		}
	}
	printf("%s: %zu inputs replayed%s\n", argv[0], count, errors ? ", with errors" : "");
	return errors != 0;
}
