#define _POSIX_C_SOURCE 200809L // mkdtemp

#include "fuzz_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "hemosph/hemosph.h"
#include "hemosph/host.h"

// Each block carries its size in front, so that realloc and free can keep the live total.
// (C99 has no max_align_t: the union holds the types malloc must align for.)
typedef union block_header {
	size_t size;
	long double ld;
	long long ll;
	void *p;
} block_header;

static size_t live_bytes;
static unsigned long allocations;
static unsigned long fail_at;
static int fail_armed;
static int injection_pass;

// 1 when this allocation is the one to fail.
static int injected_failure(void)
{
	unsigned long k = allocations++;
	if (fail_armed && k == fail_at) {
		fail_armed = 0;
		return 1;
	}
	return 0;
}

void fuzz_count_allocations(void)
{
	allocations = 0;
	fail_armed = injection_pass = 0;
}

unsigned long fuzz_allocations(void)
{
	return allocations;
}

void fuzz_fail_allocation(unsigned long k)
{
	allocations = 0;
	fail_at = k;
	fail_armed = injection_pass = 1;
}

void fuzz_no_failures(void)
{
	fail_armed = injection_pass = 0;
}

int fuzz_run(const uint8_t *data, size_t size, int (*one_pass)(const uint8_t *data, size_t size))
{
	fuzz_init();
	fuzz_count_allocations();
	one_pass(data, size);
	unsigned long n = fuzz_allocations();
	if (n > 0) {
		fuzz_fail_allocation(fuzz_hash(data, size) % n);
		one_pass(data, size);
		fuzz_no_failures();
	}
	return 0;
}

int fuzz_injecting(void)
{
	return injection_pass;
}

unsigned long fuzz_hash(const uint8_t *data, size_t size)
{
	uint32_t h = 2166136261u; // FNV-1a
	for (size_t i = 0; i < size; ++i)
		h = (h ^ data[i]) * 16777619u;
	return h;
}

static void *capped_alloc(size_t size, void *user)
{
	(void)user;
	if (injected_failure())
		return NULL;
	if (size > FUZZ_MAX_ALLOCATION || live_bytes + size > FUZZ_MAX_LIVE)
		return NULL;
	block_header *h = malloc(sizeof *h + size);
	if (h == NULL)
		return NULL;
	h->size = size;
	live_bytes += size;
	return h + 1;
}

static void capped_free(void *ptr, void *user)
{
	(void)user;
	if (ptr == NULL)
		return;
	block_header *h = (block_header *)ptr - 1;
	live_bytes -= h->size;
	free(h);
}

static void *capped_realloc(void *ptr, size_t size, void *user)
{
	if (ptr == NULL)
		return capped_alloc(size, user);
	if (injected_failure())
		return NULL;
	block_header *h = (block_header *)ptr - 1;
	size_t old = h->size;
	if (size > FUZZ_MAX_ALLOCATION || live_bytes - old + size > FUZZ_MAX_LIVE)
		return NULL;
	block_header *g = realloc(h, sizeof *g + size);
	if (g == NULL)
		return NULL;
	g->size = size;
	live_bytes = live_bytes - old + size;
	return g + 1;
}

static void on_misuse(const char *function, const char *message, void *user)
{
	(void)user;
	fuzz_fail(function, message);
}

void fuzz_init(void)
{
	static int done;
	if (done)
		return;
	done = 1;
	hsph_allocator a = { capped_alloc, capped_realloc, capped_free, NULL };
	if (hsph_set_allocator(&a) != HSPH_OK)
		fuzz_fail("hsph_set_allocator", "refused the capped allocator");
	hsph_set_misuse_handler(on_misuse, NULL);
}

static char scratch[256];

static void remove_scratch(void)
{
	if (scratch[0] == '\0')
		return;
	static const char *const names[] = { "mesh.node", "mesh.ele", "dump.vtk", "round.vtk", "m.node", "m.ele" };
	char path[512];
	for (size_t i = 0; i < sizeof names / sizeof names[0]; ++i) {
		snprintf(path, sizeof path, "%s/%s", scratch, names[i]);
		remove(path);
	}
	rmdir(scratch);
}

const char *fuzz_path(const char *name, char *path, size_t path_size)
{
	if (scratch[0] == '\0') {
		const char *tmp = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : getenv("TMPDIR");
		snprintf(scratch, sizeof scratch, "%s/hsph-fuzz-XXXXXX", tmp && *tmp ? tmp : "/tmp");
		if (mkdtemp(scratch) == NULL) {
			scratch[0] = '\0';
			fuzz_fail("mkdtemp", "cannot make a scratch directory");
		}
		atexit(remove_scratch);
	}
	snprintf(path, path_size, "%s/%s", scratch, name);
	return path;
}

void fuzz_write_file(const char *path, const void *data, size_t size)
{
	FILE *f = fopen(path, "wb");
	if (f == NULL || (size > 0 && fwrite(data, 1, size, f) != size) || fclose(f) != 0)
		fuzz_fail("cannot write", path);
}

void fuzz_fail(const char *what, const char *detail)
{
	fprintf(stderr, "fuzz harness: %s: %s\n", what, detail ? detail : "");
	abort();
}

void fuzz_expect_message(const char *error, const char *prefix, const char *call)
{
	if (error[0] == '\0')
		fuzz_fail(call, "failed without a message");
	if (prefix && strncmp(error, prefix, strlen(prefix)) != 0)
		fuzz_fail(call, error);
}

void fuzz_debug(const char *what, const char *detail)
{
	static int on = -1;
	if (on < 0)
		on = getenv("FUZZ_DEBUG") != NULL;
	if (on)
		fprintf(stderr, "fuzz: %s: %s\n", what, detail);
}

void fuzz_expect_position(const char *error, const char *prefix, unsigned long long max, const char *call)
{
	size_t n = strlen(prefix);
	if (strncmp(error, prefix, n) != 0)
		return;
	const char *s = error + n;
	while (*s == ' ')
		++s;
	if (strncmp(s, "byte ", 5) == 0)
		s += 5;
	if (*s < '0' || *s > '9')
		return;
	char *end;
	unsigned long long v = strtoull(s, &end, 10);
	if (*end == ':' && v > max)
		fuzz_fail(call, error);
}

unsigned long long fuzz_line_count(const uint8_t *data, size_t size)
{
	unsigned long long lines = 1;
	for (size_t i = 0; i < size; ++i)
		lines += data[i] == '\n';
	return lines;
}
