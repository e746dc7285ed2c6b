# Fuzzing the parsers (issue 9; tests/fuzz/README.md). Included by the top-level Makefile.
#
#   make fuzz              build the libFuzzer harnesses with clang and run each for FUZZ_SECONDS
#   make fuzz-scene        one of them (also fuzz-tetgen, fuzz-vtk, fuzz-plugin)
#   make fuzz-build        only build them
#   make fuzz-seeds        rewrite the generated seeds (dumps and a box mesh) in tests/fuzz/corpus/
#   make fuzz-coverage     line coverage of the parsers by the committed and the working corpus
#                          (clang source-based coverage, llvm-cov report)
#   make fuzz-replay       replay tests/fuzz/corpus/* and tests/fuzz/crashers/* with $(CC) against
#                          $(LIB_A), no libFuzzer needed (part of make check, and of check-sanitize)
#
# The fuzz build is its own copy of the library in $(BUILD)/fuzz/, compiled with clang,
# -fsanitize=fuzzer-no-link,address,undefined and without OpenMP (Debian's clang has no libomp;
# the parsers run on the calling thread, and src/parallel.c builds without _OPENMP). New inputs go
# to $(BUILD)/fuzz/corpus-work/NAME, crashes to $(BUILD)/fuzz/artifacts/NAME/; the committed corpus
# is only read. A crasher worth keeping is copied to tests/fuzz/crashers/NAME/ by hand, once fixed.

FUZZ_HARNESSES := scene tetgen vtk plugin
FUZZ_SECONDS ?= 120
FUZZ_CC ?= clang
FUZZ_JOBS_FLAGS ?=
FUZZ_DIR := $(BUILD)/fuzz
FUZZ_SAN := -fsanitize=address,undefined -fno-sanitize-recover=undefined
# The library without -fopenmp: its `#pragma omp` lines are then ignored, which is what we want.
FUZZ_CFLAGS = $(WARN) -O1 -g -fno-omit-frame-pointer -fno-math-errno -Wno-unknown-pragmas -Wno-source-uses-openmp \
    $(FUZZ_SAN) -MMD -MP
FUZZ_LDLIBS = $(shell pkg-config --libs $(PKGS) 2>/dev/null || echo -linih) -lm -ldl
# Longest input each harness is given (bytes): a few times the largest seed.
FUZZ_MAX_LEN_scene := 8192
FUZZ_MAX_LEN_tetgen := 8192
FUZZ_MAX_LEN_vtk := 16384
FUZZ_MAX_LEN_plugin := 2048
FUZZ_RUN_FLAGS = -timeout=10 -rss_limit_mb=2048 -print_final_stats=1

FUZZ_LIB_OBJ := $(LIB_SRC:src/%.c=$(FUZZ_DIR)/obj/src/%.o)
FUZZ_LIB_A := $(FUZZ_DIR)/libhemosph_fuzz.a
FUZZ_COMMON_OBJ := $(FUZZ_DIR)/obj/tests/fuzz/fuzz_common.o
FUZZ_PLUGIN_OBJ := $(FUZZ_DIR)/obj/plugins/windkessel.o $(FUZZ_DIR)/obj/plugins/clotting.o
FUZZ_BINS := $(FUZZ_HARNESSES:%=$(FUZZ_DIR)/fuzz_%)

REPLAY_DIR := $(BUILD)/fuzz-replay
REPLAY_COMMON_OBJ := $(REPLAY_DIR)/obj/replay_main.o $(REPLAY_DIR)/obj/fuzz_common.o
REPLAY_PLUGIN_OBJ := $(REPLAY_DIR)/obj/plugins/windkessel.o $(REPLAY_DIR)/obj/plugins/clotting.o
REPLAY_BINS := $(FUZZ_HARNESSES:%=$(REPLAY_DIR)/replay_%)

.PHONY: fuzz fuzz-build fuzz-replay fuzz-seeds fuzz-coverage $(FUZZ_HARNESSES:%=fuzz-%)

# --- libFuzzer build (clang) ------------------------------------------------------------------------

$(FUZZ_DIR)/obj/src/%.o: src/%.c | deps
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link -Iinclude -Isrc -c $< -o $@

$(FUZZ_DIR)/obj/tests/fuzz/%.o: tests/fuzz/%.c | deps
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link -Iinclude -Isrc -c $< -o $@

# The real plugins, compiled in with their entry renamed (fuzz_plugin.c calls both).
$(FUZZ_DIR)/obj/plugins/%.o: plugins/%.c | deps
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link -Dhsph_plugin_entry=hsph_fuzz_$*_entry -Iinclude -c $< -o $@

$(FUZZ_LIB_A): $(FUZZ_LIB_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@
	ar rcs $@ $^

$(FUZZ_DIR)/fuzz_%: $(FUZZ_DIR)/obj/tests/fuzz/fuzz_%.o $(FUZZ_COMMON_OBJ) $(FUZZ_LIB_A)
	$(FUZZ_CC) $(FUZZ_SAN) -fsanitize=fuzzer -g -o $@ $^ $(FUZZ_LDLIBS)
$(FUZZ_DIR)/fuzz_plugin: $(FUZZ_PLUGIN_OBJ)

# Pattern-made objects are intermediate to make: keep them, so a second run links nothing anew.
.SECONDARY: $(FUZZ_LIB_OBJ) $(FUZZ_COMMON_OBJ) $(FUZZ_PLUGIN_OBJ) $(FUZZ_HARNESSES:%=$(FUZZ_DIR)/obj/tests/fuzz/fuzz_%.o) \
    $(REPLAY_COMMON_OBJ) $(REPLAY_PLUGIN_OBJ) $(FUZZ_HARNESSES:%=$(REPLAY_DIR)/obj/fuzz_%.o) $(REPLAY_DIR)/obj/gen_seeds.o

fuzz-build: $(FUZZ_BINS)

# One harness at a time: each gets the machine's cores to itself (add FUZZ_JOBS_FLAGS="-jobs=N -workers=N"
# to run several processes of one harness).
fuzz: $(FUZZ_BINS)
	@for h in $(FUZZ_HARNESSES); do $(MAKE) --no-print-directory fuzz-$$h || exit 1; done

$(FUZZ_HARNESSES:%=fuzz-%): fuzz-%: $(FUZZ_DIR)/fuzz_%
	@mkdir -p $(FUZZ_DIR)/corpus-work/$* $(FUZZ_DIR)/artifacts/$*
	$(FUZZ_DIR)/fuzz_$* -max_total_time=$(FUZZ_SECONDS) -max_len=$(FUZZ_MAX_LEN_$*) $(FUZZ_RUN_FLAGS) \
	    $(if $(wildcard tests/fuzz/$*.dict),-dict=tests/fuzz/$*.dict) \
	    -artifact_prefix=$(FUZZ_DIR)/artifacts/$*/ $(FUZZ_JOBS_FLAGS) $(FUZZ_DIR)/corpus-work/$* \
	    tests/fuzz/corpus/$* $(wildcard tests/fuzz/crashers/$*)

# --- Replay (the normal compiler and library) ---------------------------------------------------------

$(REPLAY_DIR)/obj/%.o: tests/fuzz/%.c | deps
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -Iinclude -Isrc -c $< -o $@

$(REPLAY_DIR)/obj/plugins/%.o: plugins/%.c | deps
	@mkdir -p $(dir $@)
	$(CC) $(PLUGIN_CFLAGS) -MMD -MP -Dhsph_plugin_entry=hsph_fuzz_$*_entry -Iinclude -c $< -o $@

$(REPLAY_DIR)/replay_%: $(REPLAY_DIR)/obj/fuzz_%.o $(REPLAY_COMMON_OBJ) $(LIB_A)
	$(CC) $(CFLAGS_ALL) -o $@ $^ $(LDLIBS_LIB) $(LDFLAGS)
$(REPLAY_DIR)/replay_plugin: $(REPLAY_PLUGIN_OBJ)

# The generated seeds (tests/fuzz/gen_seeds.c); rerun after a change of the dump format, then commit.
$(REPLAY_DIR)/gen_seeds: $(REPLAY_DIR)/obj/gen_seeds.o $(LIB_A)
	$(CC) $(CFLAGS_ALL) -o $@ $^ $(LDLIBS_LIB) $(LDFLAGS)
fuzz-seeds: $(REPLAY_DIR)/gen_seeds
	$(REPLAY_DIR)/gen_seeds tests/fuzz/corpus

fuzz-replay: $(REPLAY_BINS)
	@for h in $(FUZZ_HARNESSES); do \
	    dirs=; for d in tests/fuzz/corpus/$$h tests/fuzz/crashers/$$h; do if [ -d $$d ]; then dirs="$$dirs $$d"; fi; done; \
	    $(REPLAY_DIR)/replay_$$h $$dirs || { echo "fuzz-replay: $$h failed (FUZZ_REPLAY_VERBOSE=1 names each input)"; exit 1; }; \
	done

# --- Coverage of the corpus (clang source-based coverage, no sanitizers) --------------------------------

FUZZ_COV_DIR := $(BUILD)/fuzz-cov
FUZZ_COV_CFLAGS = $(WARN) -O1 -g -fno-math-errno -Wno-unknown-pragmas -Wno-source-uses-openmp \
    -fprofile-instr-generate -fcoverage-mapping -MMD -MP
FUZZ_COV_LIB_OBJ := $(LIB_SRC:src/%.c=$(FUZZ_COV_DIR)/obj/src/%.o)
FUZZ_COV_SUPPORT := $(FUZZ_COV_DIR)/obj/tests/fuzz/replay_main.o $(FUZZ_COV_DIR)/obj/tests/fuzz/fuzz_common.o
FUZZ_COV_PLUGIN_OBJ := $(FUZZ_COV_DIR)/obj/plugins/windkessel.o $(FUZZ_COV_DIR)/obj/plugins/clotting.o
FUZZ_COV_BINS := $(FUZZ_HARNESSES:%=$(FUZZ_COV_DIR)/cov_%)
FUZZ_COV_FILES := $(wildcard src/io/scene_*.c) src/io/mesh_tetgen.c $(wildcard src/io/io_vtk*.c) src/world/plugin.c

$(FUZZ_COV_DIR)/obj/src/%.o: src/%.c | deps
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_COV_CFLAGS) -Iinclude -Isrc -c $< -o $@
$(FUZZ_COV_DIR)/obj/tests/fuzz/%.o: tests/fuzz/%.c | deps
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_COV_CFLAGS) -Iinclude -Isrc -c $< -o $@
$(FUZZ_COV_DIR)/obj/plugins/%.o: plugins/%.c | deps
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_COV_CFLAGS) -Dhsph_plugin_entry=hsph_fuzz_$*_entry -Iinclude -c $< -o $@
$(FUZZ_COV_DIR)/cov_%: $(FUZZ_COV_DIR)/obj/tests/fuzz/fuzz_%.o $(FUZZ_COV_SUPPORT) $(FUZZ_COV_LIB_OBJ)
	$(FUZZ_CC) -fprofile-instr-generate -o $@ $^ $(FUZZ_LDLIBS)
$(FUZZ_COV_DIR)/cov_plugin: $(FUZZ_COV_PLUGIN_OBJ)

fuzz-coverage: $(FUZZ_COV_BINS)
	@rm -f $(FUZZ_COV_DIR)/*.profraw
	@for h in $(FUZZ_HARNESSES); do \
	    dirs=; for d in tests/fuzz/corpus/$$h tests/fuzz/crashers/$$h $(FUZZ_DIR)/corpus-work/$$h; do \
	        if [ -d $$d ]; then dirs="$$dirs $$d"; fi; done; \
	    LLVM_PROFILE_FILE=$(FUZZ_COV_DIR)/$$h.profraw $(FUZZ_COV_DIR)/cov_$$h $$dirs || exit 1; \
	done
	llvm-profdata merge -sparse $(FUZZ_COV_DIR)/*.profraw -o $(FUZZ_COV_DIR)/all.profdata
	llvm-cov report $(firstword $(FUZZ_COV_BINS)) $(addprefix -object ,$(wordlist 2,9,$(FUZZ_COV_BINS))) -instr-profile=$(FUZZ_COV_DIR)/all.profdata $(FUZZ_COV_FILES)

.SECONDARY: $(FUZZ_COV_LIB_OBJ) $(FUZZ_COV_SUPPORT) $(FUZZ_COV_PLUGIN_OBJ) \
    $(FUZZ_HARNESSES:%=$(FUZZ_COV_DIR)/obj/tests/fuzz/fuzz_%.o)

-include $(FUZZ_LIB_OBJ:.o=.d) $(FUZZ_COMMON_OBJ:.o=.d) $(FUZZ_PLUGIN_OBJ:.o=.d) $(FUZZ_BINS:$(FUZZ_DIR)/fuzz_%=$(FUZZ_DIR)/obj/tests/fuzz/fuzz_%.d)
-include $(FUZZ_COV_LIB_OBJ:.o=.d) $(FUZZ_COV_SUPPORT:.o=.d) $(FUZZ_COV_PLUGIN_OBJ:.o=.d)
-include $(REPLAY_COMMON_OBJ:.o=.d) $(REPLAY_PLUGIN_OBJ:.o=.d) $(REPLAY_BINS:$(REPLAY_DIR)/replay_%=$(REPLAY_DIR)/obj/fuzz_%.d)
