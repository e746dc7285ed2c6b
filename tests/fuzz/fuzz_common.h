// Shared by the fuzz harnesses (tests/fuzz/README.md): a capped allocator, a scratch directory and
// the checks every harness makes. Built into each harness, with libFuzzer (make fuzz) or with the
// replay driver (make fuzz-replay).
#ifndef HSPH_FUZZ_COMMON_H
#define HSPH_FUZZ_COMMON_H

#include <stddef.h>
#include <stdint.h>

// The libFuzzer entry every harness defines.
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

// The host's memory budget, enforced through hsph_set_allocator(): one allocation above
// FUZZ_MAX_ALLOCATION or a live total above FUZZ_MAX_LIVE fails, and the library must then return
// HSPH_ERROR_OUT_OF_MEMORY with a message. A host with a fixed arena sees the same; it also keeps a
// scene that asks for a huge grid or mesh from taking the fuzzer's memory (libFuzzer's
// -rss_limit_mb / -malloc_limit_mb would report that as a crash of the harness, not of the library).
#define FUZZ_MAX_ALLOCATION ((size_t)64 << 20)
#define FUZZ_MAX_LIVE ((size_t)384 << 20)

// Allocation failure injection: each harness runs its input once, counting the library's
// allocations, then once more with the allocation number fuzz_hash(input) % count made to fail.
// Every failure must be reported (a message, no output), and nothing may leak or crash.
void fuzz_count_allocations(void);            // reset the count, no failure
unsigned long fuzz_allocations(void);         // allocations since the reset
void fuzz_fail_allocation(unsigned long k);   // allocation k (0-based) after this call fails, once
void fuzz_no_failures(void);
int fuzz_injecting(void);                     // 1 in the pass with an injected failure
unsigned long fuzz_hash(const uint8_t *data, size_t size);
// The body of every LLVMFuzzerTestOneInput: fuzz_init(), `one_pass` on the input counting allocations,
// then once more with one of them failing.
int fuzz_run(const uint8_t *data, size_t size, int (*one_pass)(const uint8_t *data, size_t size));

// Installs the capped allocator and a misuse handler that aborts (a harness never misuses the API:
// a call to it is a bug). Idempotent.
void fuzz_init(void);

// A private directory (under /dev/shm when it exists, else $TMPDIR or /tmp), made once per process
// and removed at exit; `name` is joined to it in `path`.
const char *fuzz_path(const char *name, char *path, size_t path_size);

// Write `size` bytes to `path` (replacing it); aborts if that fails (the harness is broken).
void fuzz_write_file(const char *path, const void *data, size_t size);

// Abort with a message: a failed expectation of the harness, reported by libFuzzer as a crash.
void fuzz_fail(const char *what, const char *detail);

// Each failed call must leave a message that starts with `prefix` (the file name), else fuzz_fail().
void fuzz_expect_message(const char *error, const char *prefix, const char *call);

// If the message goes on after `prefix` with a number (`LINE:` or `byte N:`), it must be at most
// `max` (the input's line count or size): a message must point into the input.
void fuzz_expect_position(const char *error, const char *prefix, unsigned long long max, const char *call);

// Lines of a text as a reader numbers them: one more than its '\n's (an empty text has line 1).
unsigned long long fuzz_line_count(const uint8_t *data, size_t size);

// With FUZZ_DEBUG set in the environment, print `what: detail` (to see what the seeds reach).
void fuzz_debug(const char *what, const char *detail);

#endif
