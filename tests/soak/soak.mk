# Long-run, memory and thread checks (issue 9); included by the top Makefile. tests/soak/README.md
# says what each target checks and with which tolerances.
#
#   make soak [SOAK_STEPS=100000] [SOAK_CSV=path.csv] [SOAK_THREADS=n]
#                                                       long run of scenes/vessel_flow.ini: heap, RSS,
#                                                       bookkeeping, particle count, finite state
#   make valgrind                                       memcheck on short runs of the CLI and the soak host
#   make check-tsan                                     ThreadSanitizer: host task system + feedback reader,
#                                                       and the trainer example (check-tsan-trainer)
#   make check-tsan-trainer                             ThreadSanitizer: tools/examples/trainer_host.c, the
#                                                       asynchronous step with render and haptics threads
#   make check-determinism                              bitwise equality across 1..4 OpenMP threads
#
# Everything is built under $(BUILD)/soak and $(BUILD)/tsan.

.PHONY: soak valgrind check-tsan check-tsan-trainer check-determinism

SOAK_STEPS ?= 100000
SOAK_CSV ?=
SOAK_THREADS ?=
SOAK_DIR := $(BUILD)/soak
SOAK_BIN := $(SOAK_DIR)/soak
DETERMINISM_BIN := $(SOAK_DIR)/determinism

# OMP_WAIT_POLICY=passive: these runs check memory and results, not speed. With as many threads as
# cores libgomp spins in its barriers, and on a shared machine (CI runners, the 2-core development
# box) a spinning thread whose partner lost its core makes a 2-thread run 5-10 times slower than a
# 1-thread one (measured: 300 steps, 13.8 s against 1.8 s passive). It does not change any result.
SOAK_OMP_ENV ?= OMP_WAIT_POLICY=passive

# Hosts: public headers only, linked against the static library as a host would.
$(SOAK_DIR)/%: tests/soak/%.c $(LIB_A) | deps
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -Iinclude -o $@ $< $(LIB_A) $(LDLIBS_LIB) $(LDFLAGS)

soak: $(SOAK_BIN)
	$(SOAK_OMP_ENV) $(SOAK_BIN) --steps $(SOAK_STEPS) $(if $(SOAK_CSV),--csv $(SOAK_CSV)) $(if $(SOAK_THREADS),--threads $(SOAK_THREADS))

# ---- valgrind memcheck ----
# OMP_NUM_THREADS=1: with one thread libgomp starts no pool, so there are no thread stacks for memcheck
# to call "possibly lost" (they are not errors here anyway: only definite and indirect leaks count) and
# the run is not slowed further by valgrind's serialisation of threads. tests/soak/valgrind.supp holds
# the suppressions (none is expected; see the file).
VALGRIND ?= valgrind
VALGRIND_FLAGS = --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite,indirect \
    --show-leak-kinds=definite,indirect --track-origins=yes --suppressions=tests/soak/valgrind.supp --quiet
VALGRIND_STEPS ?= 200

valgrind: $(CLI) $(SOAK_BIN)
	@mkdir -p $(SOAK_DIR)/valgrind
	OMP_NUM_THREADS=1 $(VALGRIND) $(VALGRIND_FLAGS) $(CLI) run scenes/vessel_flow.ini --steps 60 --quiet \
	    --out $(SOAK_DIR)/valgrind --stats $(SOAK_DIR)/valgrind/stats.csv --dump-every 30
	OMP_NUM_THREADS=1 $(VALGRIND) $(VALGRIND_FLAGS) $(SOAK_BIN) --steps $(VALGRIND_STEPS) --every 20
	@echo "valgrind: clean"

# ---- ThreadSanitizer ----
# The library is compiled again without -fopenmp (libgomp is not built with TSan, so its
# synchronisation is invisible to it and every parallel region would look like a race); src/base/parallel.c
# then runs the loops through the host task system or on the library's own pthread pool
# (src/base/pool.c, the default build's path, which TSan does see), and the test runs both. -O1: TSan's reports keep usable stacks.
# -Wno-tsan: GCC warns that TSan does not model the standalone fences of the feedback sequence lock
# (src/host.c); every word of it is an atomic load or store, so TSan still sees no plain race there,
# but it cannot check the lock's ordering (tests/soak/README.md).
TSAN_DIR := $(BUILD)/tsan
TSAN_CFLAGS = $(WARN) -Wno-tsan -O1 -g -fno-omit-frame-pointer -fno-math-errno -fsanitize=thread -pthread -MMD -MP $(CFLAGS)
TSAN_LIB_OBJ := $(LIB_SRC:src/%.c=$(TSAN_DIR)/obj/%.o)
TSAN_LIB_A := $(TSAN_DIR)/libhemosph_tsan.a
TSAN_BIN := $(TSAN_DIR)/tsan_host_tasks

$(TSAN_DIR)/obj/%.o: src/%.c | deps
	@mkdir -p $(dir $@)
	$(CC) $(TSAN_CFLAGS) -Iinclude -Isrc -c $< -o $@

$(TSAN_LIB_A): $(TSAN_LIB_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@
	ar rcs $@ $^

$(TSAN_BIN): tests/tsan/tsan_host_tasks.c $(TSAN_LIB_A)
	@mkdir -p $(dir $@)
	$(CC) $(TSAN_CFLAGS) -pthread -Iinclude -o $@ $< $(TSAN_LIB_A) \
	    $(shell pkg-config --libs $(PKGS) 2>/dev/null || echo -linih) -lm -ldl -fsanitize=thread $(LDFLAGS)

# First a negative control (`tsan_host_tasks race`: a deliberate race between two ranges of one job),
# which must be reported, so that a TSan build that sees nothing cannot pass; then the real run.
TSAN_STEPS ?= 40
check-tsan: $(TSAN_BIN)
	@if TSAN_OPTIONS=halt_on_error=1 $(TSAN_BIN) race > $(TSAN_DIR)/race_control.log 2>&1 || \
	    ! grep -q "ThreadSanitizer: data race" $(TSAN_DIR)/race_control.log; then \
	    echo "check-tsan: the deliberate race was not reported ($(TSAN_DIR)/race_control.log): TSan is not working"; \
	    exit 1; fi
	@echo "check-tsan: the deliberate race of the control was reported, as it must be"
	TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 $(TSAN_OPTIONS)" $(TSAN_BIN) $(TSAN_STEPS)
	$(MAKE) --no-print-directory check-tsan-trainer

# The trainer example (tools/examples/trainer_host.c) against the same TSan library: the asynchronous
# step on the world's driver thread and its pool (2 threads), a render thread holding the published
# frames and a haptics thread reading the feedback and queueing poses that a pre-step callback takes.
# Unpaced (TSan runs it well below real time anyway). `make check-sanitize` runs it too.
TSAN_TRAINER := $(TSAN_DIR)/trainer_host
TSAN_TRAINER_FRAMES ?= 4
$(TSAN_TRAINER): tools/examples/trainer_host.c $(TSAN_LIB_A)
	@mkdir -p $(dir $@)
	$(CC) $(TSAN_CFLAGS) -pthread -Iinclude -o $@ $< $(TSAN_LIB_A) \
	    $(shell pkg-config --libs $(PKGS) 2>/dev/null || echo -linih) -lm -ldl -fsanitize=thread $(LDFLAGS)

check-tsan-trainer: $(TSAN_TRAINER)
	TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 $(TSAN_OPTIONS)" $(TSAN_TRAINER) $(TSAN_TRAINER_FRAMES) --fast 2 \
	    > $(TSAN_DIR)/trainer_host.out && tail -n 2 $(TSAN_DIR)/trainer_host.out

# ---- determinism across OpenMP thread counts ----
DETERMINISM_STEPS ?= 300
check-determinism: $(DETERMINISM_BIN)
	$(SOAK_OMP_ENV) $(DETERMINISM_BIN) --steps $(DETERMINISM_STEPS)

-include $(TSAN_LIB_OBJ:.o=.d) $(SOAK_DIR)/soak.d $(SOAK_DIR)/determinism.d $(TSAN_DIR)/tsan_host_tasks.d $(TSAN_DIR)/trainer_host.d
