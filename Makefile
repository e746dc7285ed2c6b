# hemosph — top-level build. Everything goes to build/ (build/sanitize/ for the sanitizer build).
#
#   make               libraries (build/lib) and the CLI (build/bin/hemosph)
#   make check         the Check test suite and the CLI end-to-end tests
#   make check-sanitize  the same under AddressSanitizer + UBSan, and the trainer example under TSan
#   make demo          the built-in dam break into build/demo/
#   make bench         the timing harness
#   make fuzz          libFuzzer harnesses of the parsers (clang); make soak, make valgrind (long runs)
#   make install PREFIX=/usr/local   (and LIBDIR, PLUGINDIR...: below); make uninstall with the same
#   make deps          install the Debian packages the build needs (as root) or print the command

# Where `make install` puts things (README, "Installing"). LIBDIR for Debian multiarch:
# make install PREFIX=/usr LIBDIR=/usr/lib/x86_64-linux-gnu. PLUGINDIR is compiled into the library
# (scenes search it for plugins, docs/embedding.md): changing it rebuilds the scene loader.
PREFIX     ?= /usr/local
BINDIR     ?= $(PREFIX)/bin
LIBDIR     ?= $(PREFIX)/lib
INCLUDEDIR ?= $(PREFIX)/include
PLUGINDIR  ?= $(LIBDIR)/hemosph/plugins
PKGCONFIGDIR ?= $(LIBDIR)/pkgconfig
CMAKEDIR   ?= $(LIBDIR)/cmake/hemosph
DATADIR    ?= $(PREFIX)/share/hemosph
BUILD   ?= build
# The library's, the CLI's and the renderer's objects. The staged install of `make check-install`
# builds in a folder of its own but takes them from the main build (OBJ), all but the scene loader's.
OBJ     ?= $(BUILD)/obj
CC      ?= cc
OPT     ?= -O3
SONAME_MAJOR := 1
VERSION := 1.0.0

PKGS      := inih
TEST_PKGS := check
# libpng: the PNG writer of the validation plots (README, "Dependencies").
PNG_PKG   := libpng
PNG_CFLAGS = $(shell pkg-config --cflags $(PNG_PKG) 2>/dev/null)
PNG_LIBS   = $(shell pkg-config --libs $(PNG_PKG) 2>/dev/null || echo -lpng)

# Optional: the renderer (libhemosph_render, `hemosph render`, snapshots) is built when OSMesa is
# found. tools/deps.sh installs it when run as root, else prints the command; without it everything
# else still builds and the CLI says how to get rendering. config.mk records what was found; make
# re-reads it once it has been (re)made.
# `make` alone builds everything (the config.mk rule below must not become the default goal).
.DEFAULT_GOAL := all

-include $(BUILD)/config.mk
$(BUILD)/config.mk: tools/deps.sh $(wildcard /usr/include/GL/osmesa.h)
	@mkdir -p $(dir $@)
	@sh tools/deps.sh optional osmesa
	@if pkg-config --exists osmesa 2>/dev/null; then echo "HAVE_OSMESA := 1"; else echo "HAVE_OSMESA :="; fi > $@

WARN    := -std=c99 -Wall -Wextra -pedantic -Wshadow -Wstrict-prototypes -Wmissing-prototypes
# -fno-math-errno lets sqrtf be one instruction; the library never reads errno after maths.
# PARALLEL: who runs the library's parallel loops when the host has no task system. pool (default): the
# world's own POSIX threads (src/base/pool.h); openmp: OpenMP threads, as before the pool
# (docs/performance.md, "Threads that share the cores"). -fopenmp stays in both: the default thread
# count is OpenMP's (OMP_NUM_THREADS or the cores).
PARALLEL ?= pool
PARALLEL_FLAGS_pool :=
PARALLEL_FLAGS_openmp := -DHSPH_PARALLEL_OPENMP
CFLAGS_ALL = $(WARN) $(OPT) -g -fno-math-errno -fopenmp -pthread $(PARALLEL_FLAGS_$(PARALLEL)) -fPIC -fvisibility=hidden -MMD -MP $(CFLAGS_EXTRA) $(CFLAGS)
# -ldl: the plugin loader (dlopen); part of libc since glibc 2.34, where -ldl is an empty stub.
LDLIBS_LIB = $(shell pkg-config --libs $(PKGS) 2>/dev/null || echo -linih) -lm -ldl -fopenmp -pthread

# The library's layers, one folder each (docs/architecture.md); src/render/ is the renderer's own library.
LAYERS    := base fluid tissue boundary sources world io
LIB_SRC   := $(foreach l,$(LAYERS),$(wildcard src/$(l)/*.c))
CLI_SRC   := $(wildcard tools/hemosph/*.c)
# The validation cases (tools/validate/): public headers only, linked into the CLI (`hemosph validate`)
# and the test runner (the Check suite `validation`); libpng writes their plots.
VALIDATE_SRC := $(wildcard tools/validate/*.c)
EXAMPLE_SRC := $(wildcard tools/examples/*.c)
EXAMPLE_CXX_SRC := $(wildcard tools/examples/*.cpp)
PLUGIN_SRC := $(wildcard plugins/*.c)
TEST_PLUGIN_SRC := $(wildcard tests/plugins/*.c)
TEST_SRC  := $(wildcard tests/*.c)
RENDER_SRC := $(wildcard src/render/*.c)
RENDER_TEST_SRC := $(wildcard tests/render/*.c)

# The one object that depends on the install's paths (PLUGINDIR is compiled in) is always this build's.
PATHS_OBJ := $(BUILD)/obj/src/io/scene_plugin.o
LIB_OBJ   := $(filter-out $(OBJ)/src/io/scene_plugin.o,$(LIB_SRC:%.c=$(OBJ)/%.o)) $(PATHS_OBJ)
CLI_OBJ   := $(CLI_SRC:%.c=$(OBJ)/%.o)
VALIDATE_OBJ := $(VALIDATE_SRC:%.c=$(OBJ)/%.o)
EXAMPLES  := $(EXAMPLE_SRC:tools/examples/%.c=$(BUILD)/bin/%) $(EXAMPLE_CXX_SRC:tools/examples/%.cpp=$(BUILD)/bin/%)
PLUGINS   := $(PLUGIN_SRC:plugins/%.c=$(BUILD)/plugins/%.so)
TEST_PLUGINS := $(TEST_PLUGIN_SRC:tests/plugins/%.c=$(BUILD)/test-plugins/%.so)
TEST_OBJ  := $(TEST_SRC:%.c=$(BUILD)/obj/%.o)
RENDER_OBJ := $(RENDER_SRC:%.c=$(OBJ)/%.o)
RENDER_TEST_OBJ := $(RENDER_TEST_SRC:%.c=$(BUILD)/obj/%.o)

LIB_A   := $(BUILD)/lib/libhemosph.a
LIB_SO  := $(BUILD)/lib/libhemosph.so.$(VERSION)
CLI     := $(BUILD)/bin/hemosph
TESTS   := $(BUILD)/bin/check_hemosph

RENDER_A  := $(BUILD)/lib/libhemosph_render.a
RENDER_SO := $(BUILD)/lib/libhemosph_render.so.$(VERSION)
RENDER_TESTS := $(BUILD)/bin/check_render
RENDER_LIBS = $(shell pkg-config --libs osmesa 2>/dev/null || echo -lOSMesa)
ifeq ($(HAVE_OSMESA),1)
RENDER_TARGETS := $(RENDER_A) $(RENDER_SO)
CLI_RENDER := $(RENDER_A)
$(CLI_OBJ): CFLAGS_EXTRA += -DHSPH_HAVE_RENDER
else
RENDER_TARGETS :=
CLI_RENDER :=
endif

.PHONY: all check check-sanitize check-layers check-install demo bench install uninstall deps deps-test clean \
	abi-check abi-baseline

all: $(LIB_A) $(LIB_SO) $(RENDER_TARGETS) $(CLI) $(EXAMPLES) $(PLUGINS)

# Order-only: the dependency check runs first, even under -j, and never forces a rebuild.
$(LIB_OBJ) $(CLI_OBJ) $(VALIDATE_OBJ) $(RENDER_OBJ): | deps
$(TEST_OBJ) $(RENDER_TEST_OBJ): | deps-test

deps:
	@sh tools/deps.sh build $(PKGS) $(PNG_PKG)

deps-test:
	@sh tools/deps.sh test $(PKGS) $(TEST_PKGS)

# The folders of src/ that each layer's files may include, by the arrows of docs/architecture.md. A file
# is compiled with include/ and only these on its include path ($(BUILD)/layers/NAME holds a link to each),
# so an include against the arrows does not compile; tools/check_layers.sh checks the rest (which header
# of world/ a lower layer may include, and which layer's functions each object calls).
INCLUDES_base        := base
INCLUDES_fluid       := base fluid world
INCLUDES_tissue      := base tissue
INCLUDES_tissue_door := base fluid tissue world
INCLUDES_boundary    := base fluid tissue boundary world
INCLUDES_sources     := base fluid sources world
INCLUDES_world       := base fluid tissue boundary sources world
INCLUDES_io          := base io
INCLUDES_render      := render
LAYER_SETS := $(LAYERS) tissue_door render
# src/tissue/fem.c is the one file of the tissue that sees the world (its door).
layer_of = $(if $(filter src/tissue/fem.c,$(1)),tissue_door,$(word 2,$(subst /, ,$(1))))
LAYER_STAMP := $(BUILD)/layers/.made
$(LAYER_STAMP): Makefile
	@rm -rf $(BUILD)/layers
	@$(foreach s,$(LAYER_SETS),mkdir -p $(BUILD)/layers/$(s) && \
	    $(foreach d,$(INCLUDES_$(s)),ln -s $(abspath src/$(d)) $(BUILD)/layers/$(s)/$(d) &&) true;)
	@touch $@

$(OBJ)/src/%.o: src/%.c | $(LAYER_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -Iinclude -I$(BUILD)/layers/$(call layer_of,$<) -c $< -o $@

# The scene loader, with the plugin directory compiled in. $(PATHS_STAMP) holds the PLUGINDIR of the last
# build and changes only when it does, so `make install PREFIX=/usr` after `make` rebuilds this object.
PATHS_STAMP := $(BUILD)/plugindir
ifeq ($(filter clean uninstall,$(MAKECMDGOALS)),)
$(shell mkdir -p $(BUILD) && { [ "$$(cat $(PATHS_STAMP) 2>/dev/null)" = '$(PLUGINDIR)' ] || \
    printf '%s\n' '$(PLUGINDIR)' > $(PATHS_STAMP); })
endif
$(PATHS_OBJ): src/io/scene_plugin.c $(PATHS_STAMP) | $(LAYER_STAMP) deps
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -DHSPH_PLUGINDIR='"$(PLUGINDIR)"' -Iinclude -I$(BUILD)/layers/io -c $< -o $@

# The CLI uses only the public headers.
$(OBJ)/tools/%.o: tools/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -Iinclude -c $< -o $@
$(VALIDATE_OBJ): CFLAGS_EXTRA += $(PNG_CFLAGS)

# Tests may include private headers (they mirror src/).
$(BUILD)/obj/tests/%.o: tests/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -Iinclude -Isrc $(shell pkg-config --cflags $(TEST_PKGS) 2>/dev/null) -c $< -o $@

$(LIB_A): $(LIB_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@
	ar rcs $@ $^

$(LIB_SO): $(LIB_OBJ)
	@mkdir -p $(dir $@)
	$(CC) -shared -Wl,-soname,libhemosph.so.$(SONAME_MAJOR) -Wl,--no-undefined -o $@ $^ $(LDLIBS_LIB) $(LDFLAGS)
	ln -sf libhemosph.so.$(VERSION) $(BUILD)/lib/libhemosph.so.$(SONAME_MAJOR)
	ln -sf libhemosph.so.$(SONAME_MAJOR) $(BUILD)/lib/libhemosph.so

$(CLI): $(CLI_OBJ) $(VALIDATE_OBJ) $(LIB_A) $(CLI_RENDER)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -o $@ $(CLI_OBJ) $(VALIDATE_OBJ) $(CLI_RENDER) $(LIB_A) $(LDLIBS_LIB) $(PNG_LIBS) \
	    $(if $(CLI_RENDER),$(RENDER_LIBS)) $(LDFLAGS)

# The renderer is a host of the core: public headers only, its own library.
$(RENDER_A): $(RENDER_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@
	ar rcs $@ $^

$(RENDER_SO): $(RENDER_OBJ) $(LIB_SO)
	@mkdir -p $(dir $@)
	$(CC) -shared -Wl,-soname,libhemosph_render.so.$(SONAME_MAJOR) -Wl,--no-undefined -o $@ $(RENDER_OBJ) \
	    -L$(BUILD)/lib -lhemosph $(RENDER_LIBS) -lm $(LDFLAGS)
	ln -sf libhemosph_render.so.$(VERSION) $(BUILD)/lib/libhemosph_render.so.$(SONAME_MAJOR)
	ln -sf libhemosph_render.so.$(SONAME_MAJOR) $(BUILD)/lib/libhemosph_render.so

$(RENDER_TESTS): $(RENDER_TEST_OBJ) $(RENDER_A) $(LIB_A)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -o $@ $(RENDER_TEST_OBJ) $(RENDER_A) $(LIB_A) $(LDLIBS_LIB) $(RENDER_LIBS) \
	    $(shell pkg-config --libs $(TEST_PKGS) 2>/dev/null || echo -lcheck -lsubunit -lrt -lpthread -lm) $(LDFLAGS)

# Examples are hosts: public headers only, linked against the shared library as a host would.
$(BUILD)/bin/%: tools/examples/%.c $(LIB_SO) | deps
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -pthread -Iinclude -o $@ $< -L$(BUILD)/lib -lhemosph -Wl,-rpath,$(abspath $(BUILD)/lib) \
	    -lm $(LDFLAGS)

# The C++ host: the headers must compile as C++11 and the library link from C++.
CXX ?= c++
$(BUILD)/bin/%: tools/examples/%.cpp $(LIB_SO) | deps
	@mkdir -p $(dir $@)
	$(CXX) -std=c++11 -Wall -Wextra $(OPT) -g -pthread $(CXXFLAGS) -Iinclude -o $@ $< -L$(BUILD)/lib -lhemosph \
	    -Wl,-rpath,$(abspath $(BUILD)/lib) $(LDFLAGS)

# Plugins see only include/ and never link the library (everything reaches them through the table
# of hemosph/plugin.h): --no-undefined proves it at link time.
PLUGIN_CFLAGS = $(WARN) $(OPT) -g -fPIC -fvisibility=hidden $(CFLAGS)
$(BUILD)/plugins/%.so: plugins/%.c include/hemosph/*.h
	@mkdir -p $(dir $@)
	$(CC) $(PLUGIN_CFLAGS) -Iinclude -shared -Wl,--no-undefined -o $@ $< -lm $(LDFLAGS)

# Broken plugins for the loader's error paths (tests/test_plugin.c).
$(BUILD)/test-plugins/%.so: tests/plugins/%.c include/hemosph/*.h
	@mkdir -p $(dir $@)
	$(CC) $(PLUGIN_CFLAGS) -Iinclude -shared -Wl,--no-undefined -o $@ $< -lm $(LDFLAGS)

# ABI check (tests/abi/README.md): exported symbols and the layout of the public structs against the
# committed baseline; only additions pass. `make abi-baseline` records the current ABI as the new one.
ABI_LAYOUT := $(BUILD)/bin/abi_layout
ABI_OLD_HOST := $(BUILD)/bin/abi_old_host
$(ABI_LAYOUT): tests/abi/abi_layout.c include/hemosph/*.h
	@mkdir -p $(dir $@)
	$(CC) $(WARN) -O0 -g -Iinclude -o $@ $< $(LDFLAGS)
$(ABI_OLD_HOST): tests/abi/old_host.c $(LIB_SO)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -Iinclude -o $@ $< -L$(BUILD)/lib -lhemosph -Wl,-rpath,$(abspath $(BUILD)/lib) $(LDFLAGS)

# The layers' arrows, from the objects' symbols (tools/check_layers.sh, docs/architecture.md).
check-layers: $(LIB_OBJ) $(RENDER_OBJ)
	@sh tools/check_layers.sh $(BUILD) $(LIB_OBJ) $(RENDER_OBJ)

abi-check: $(LIB_SO) $(ABI_LAYOUT) $(ABI_OLD_HOST)
	sh tests/abi/check_abi.sh check $(BUILD)/lib/libhemosph.so $(ABI_LAYOUT) tests/abi
	$(ABI_OLD_HOST)

abi-baseline: $(LIB_SO) $(ABI_LAYOUT)
	sh tests/abi/check_abi.sh baseline $(BUILD)/lib/libhemosph.so $(ABI_LAYOUT) tests/abi

$(TESTS): $(TEST_OBJ) $(VALIDATE_OBJ) $(LIB_A)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -o $@ $(TEST_OBJ) $(VALIDATE_OBJ) $(LIB_A) $(LDLIBS_LIB) $(PNG_LIBS) \
	    $(shell pkg-config --libs $(TEST_PKGS) 2>/dev/null || echo -lcheck -lsubunit -lrt -lpthread -lm) $(LDFLAGS)

# The trainer examples run 24 frames (0.4 s), 12 in the sanitizer build (several times slower).
EXAMPLE_FRAMES = $(if $(filter 1,$(HSPH_SHORT_TESTS)),12)
check: all $(TESTS) $(TEST_PLUGINS) $(if $(HAVE_OSMESA),$(RENDER_TESTS))
	HSPH_SHORT_TESTS=$(HSPH_SHORT_TESTS) HSPH_CLI=$(abspath $(CLI)) HSPH_SCENES=$(abspath scenes) \
	    HSPH_PLUGINS=$(abspath $(BUILD)/plugins) HSPH_TEST_PLUGINS=$(abspath $(BUILD)/test-plugins) $(TESTS)
ifeq ($(HAVE_OSMESA),1)
	LSAN_OPTIONS=suppressions=$(abspath tests/render/lsan.supp) HSPH_SCENES=$(abspath scenes) $(RENDER_TESTS)
else
	@echo "check: OSMesa not found, the render tests were skipped (apt-get install libosmesa6-dev)"
endif
	LSAN_OPTIONS=suppressions=$(abspath tests/render/lsan.supp) sh tests/cli_test.sh $(abspath $(CLI)) $(BUILD)/cli-test
	$(BUILD)/bin/minimal_host > $(BUILD)/minimal_host.out && tail -n 1 $(BUILD)/minimal_host.out
	$(BUILD)/bin/trainer_host $(EXAMPLE_FRAMES) > $(BUILD)/trainer_host.out && tail -n 2 $(BUILD)/trainer_host.out
	$(BUILD)/bin/trainer_host_cpp $(EXAMPLE_FRAMES) > $(BUILD)/trainer_host_cpp.out && tail -n 2 $(BUILD)/trainer_host_cpp.out
	$(MAKE) --no-print-directory check-install
	$(MAKE) --no-print-directory abi-check
	$(MAKE) --no-print-directory check-layers
	$(MAKE) --no-print-directory fuzz-replay
	$(MAKE) --no-print-directory check-determinism $(if $(filter 1,$(HSPH_SHORT_TESTS)),DETERMINISM_STEPS=60)
ifneq ($(HSPH_SHORT_TESTS),1)
	$(MAKE) --no-print-directory check-tsan
endif

check-sanitize: deps-test
	$(MAKE) BUILD=build/sanitize OPT="-O1 -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined" \
	    LDFLAGS="-fsanitize=address,undefined" HSPH_SHORT_TESTS=1 check
	$(MAKE) --no-print-directory check-tsan-trainer

demo: all
	@mkdir -p $(BUILD)/demo
	$(CLI) run scenes/dam_break.ini --out $(BUILD)/demo --stats $(BUILD)/demo/stats.csv --dump-every 100 \
	    $(if $(HAVE_OSMESA),--snapshot-every 100)
	@echo "demo: stats in $(BUILD)/demo/stats.csv, particle dumps$(if $(HAVE_OSMESA), and pictures (frame_*.ppm)) in $(BUILD)/demo/"

bench: all
	$(CLI) bench

# `make install` (README, "Installing"): headers, libraries, the CLI, the plugins in PLUGINDIR, the
# pkg-config and CMake package files, and the scenes and docs in DATADIR. The installed scenes name
# their plugins by name (`path = ../build/plugins/NAME.so` becomes `path = NAME`), found on the plugin
# search path: PLUGINDIR (docs/embedding.md, "Where scenes find plugins"). `make uninstall` with the
# same PREFIX (LIBDIR, ...) removes exactly these files, and the folders of hemosph's own once empty.
PC_PATH = $(patsubst $(PREFIX)/%,$${prefix}/%,$(1))
SIZEOF_VOID_P = $(shell echo __SIZEOF_POINTER__ | $(CC) -E -P - 2>/dev/null | tail -n 1)
SUBST = sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@VERSION@|$(VERSION)|g' -e 's|@SONAME_MAJOR@|$(SONAME_MAJOR)|g' \
    -e 's|@VERSION_MAJOR@|$(firstword $(subst ., ,$(VERSION)))|g' -e 's|@SIZEOF_VOID_P@|$(SIZEOF_VOID_P)|g' \
    -e 's|@PC_LIBDIR@|$(call PC_PATH,$(LIBDIR))|g' -e 's|@PC_INCLUDEDIR@|$(call PC_PATH,$(INCLUDEDIR))|g' \
    -e 's|@PC_PLUGINDIR@|$(call PC_PATH,$(PLUGINDIR))|g' -e 's|@PC_DATADIR@|$(call PC_PATH,$(DATADIR))|g' \
    -e 's|@LIBDIR@|$(LIBDIR)|g' -e 's|@INCLUDEDIR@|$(INCLUDEDIR)|g' -e 's|@PLUGINDIR@|$(PLUGINDIR)|g' \
    -e 's|@DATADIR@|$(DATADIR)|g'
INSTALL_HEADERS := $(notdir $(wildcard include/hemosph/*.h))
INSTALL_SCENES  := $(notdir $(wildcard scenes/*.ini))
INSTALL_DOCS    := $(patsubst docs/%,%,$(wildcard docs/*.md docs/images/* docs/data/*))
INSTALL_LIBS    := libhemosph.a libhemosph.so.$(VERSION) libhemosph.so.$(SONAME_MAJOR) libhemosph.so
INSTALL_RENDER_LIBS := libhemosph_render.a libhemosph_render.so.$(VERSION) libhemosph_render.so.$(SONAME_MAJOR) \
    libhemosph_render.so
D := $(DESTDIR)
install: $(LIB_A) $(LIB_SO) $(RENDER_TARGETS) $(CLI) $(PLUGINS)
	install -d $(D)$(BINDIR) $(D)$(INCLUDEDIR)/hemosph $(D)$(LIBDIR) $(D)$(PLUGINDIR) $(D)$(PKGCONFIGDIR) \
	    $(D)$(CMAKEDIR) $(D)$(DATADIR)/scenes $(D)$(DATADIR)/docs/images $(D)$(DATADIR)/docs/data
	install -m 644 include/hemosph/*.h $(D)$(INCLUDEDIR)/hemosph/
	install -m 644 $(LIB_A) $(D)$(LIBDIR)/
	install -m 755 $(LIB_SO) $(D)$(LIBDIR)/
	ln -sf libhemosph.so.$(VERSION) $(D)$(LIBDIR)/libhemosph.so.$(SONAME_MAJOR)
	ln -sf libhemosph.so.$(SONAME_MAJOR) $(D)$(LIBDIR)/libhemosph.so
	install -m 755 $(CLI) $(D)$(BINDIR)/
	install -m 755 $(PLUGINS) $(D)$(PLUGINDIR)/
	$(SUBST) tools/hemosph.pc.in > $(D)$(PKGCONFIGDIR)/hemosph.pc
	$(SUBST) tools/cmake/hemosphConfig.cmake.in > $(D)$(CMAKEDIR)/hemosphConfig.cmake
	$(SUBST) tools/cmake/hemosphConfigVersion.cmake.in > $(D)$(CMAKEDIR)/hemosphConfigVersion.cmake
	for f in $(INSTALL_SCENES); do \
	    sed -e 's|^path = \.\./build/plugins/\([A-Za-z0-9_-]*\)\.so|path = \1|' scenes/$$f > $(D)$(DATADIR)/scenes/$$f \
	    || exit 1; done
	for f in $(INSTALL_DOCS); do install -m 644 docs/$$f $(D)$(DATADIR)/docs/$$f || exit 1; done
	install -m 644 README.md $(D)$(DATADIR)/
ifeq ($(HAVE_OSMESA),1)
	install -m 644 $(RENDER_A) $(D)$(LIBDIR)/
	install -m 755 $(RENDER_SO) $(D)$(LIBDIR)/
	ln -sf libhemosph_render.so.$(VERSION) $(D)$(LIBDIR)/libhemosph_render.so.$(SONAME_MAJOR)
	ln -sf libhemosph_render.so.$(SONAME_MAJOR) $(D)$(LIBDIR)/libhemosph_render.so
	$(SUBST) tools/hemosph-render.pc.in > $(D)$(PKGCONFIGDIR)/hemosph-render.pc
endif

uninstall:
	rm -f $(D)$(BINDIR)/hemosph $(INSTALL_HEADERS:%=$(D)$(INCLUDEDIR)/hemosph/%) \
	    $(INSTALL_LIBS:%=$(D)$(LIBDIR)/%) $(INSTALL_RENDER_LIBS:%=$(D)$(LIBDIR)/%) \
	    $(PLUGIN_SRC:plugins/%.c=$(D)$(PLUGINDIR)/%.so) $(D)$(PKGCONFIGDIR)/hemosph.pc \
	    $(D)$(PKGCONFIGDIR)/hemosph-render.pc $(D)$(CMAKEDIR)/hemosphConfig.cmake \
	    $(D)$(CMAKEDIR)/hemosphConfigVersion.cmake $(INSTALL_SCENES:%=$(D)$(DATADIR)/scenes/%) \
	    $(INSTALL_DOCS:%=$(D)$(DATADIR)/docs/%) $(D)$(DATADIR)/README.md
	for d in $(D)$(INCLUDEDIR)/hemosph $(D)$(PLUGINDIR) $(D)$(LIBDIR)/hemosph $(D)$(CMAKEDIR) \
	    $(D)$(DATADIR)/scenes $(D)$(DATADIR)/docs/images $(D)$(DATADIR)/docs/data $(D)$(DATADIR)/docs \
	    $(D)$(DATADIR); do [ ! -d $$d ] || rmdir $$d 2>/dev/null || true; done

# The install as a host sees it (tests/install_test.sh): a staged install into a prefix of its own,
# built with that prefix's PLUGINDIR (from the main build's objects, all but the scene loader), then
# the installed CLI on an installed scene from another folder, a pkg-config host, the CMake consumer
# (tests/cmake_consumer/; skipped without cmake), and uninstall.
INSTALL_TEST := $(abspath $(BUILD))/install-test
INSTALL_TEST_VARS = BUILD=$(INSTALL_TEST)/build OBJ=$(abspath $(OBJ)) DESTDIR= PREFIX=$(INSTALL_TEST)/prefix \
    BINDIR=$(INSTALL_TEST)/prefix/bin LIBDIR=$(INSTALL_TEST)/prefix/lib INCLUDEDIR=$(INSTALL_TEST)/prefix/include \
    PLUGINDIR=$(INSTALL_TEST)/prefix/lib/hemosph/plugins PKGCONFIGDIR=$(INSTALL_TEST)/prefix/lib/pkgconfig \
    CMAKEDIR=$(INSTALL_TEST)/prefix/lib/cmake/hemosph DATADIR=$(INSTALL_TEST)/prefix/share/hemosph
check-install: all
	@sh tools/deps.sh optional cmake
	@rm -rf $(INSTALL_TEST) && mkdir -p $(INSTALL_TEST)
	@sh tests/install_test.sh prepare $(INSTALL_TEST)/prefix $(INSTALL_TEST)/work
	@$(MAKE) --no-print-directory $(INSTALL_TEST_VARS) install > $(INSTALL_TEST)/install.log 2>&1 || \
	    { cat $(INSTALL_TEST)/install.log; exit 1; }
	CC="$(CC)" CXX="$(CXX)" CFLAGS="$(OPT)" LDFLAGS="$(LDFLAGS)" HAVE_OSMESA=$(HAVE_OSMESA) \
	    LSAN_OPTIONS=suppressions=$(abspath tests/render/lsan.supp) \
	    sh tests/install_test.sh installed $(INSTALL_TEST)/prefix $(INSTALL_TEST)/work
	@$(MAKE) --no-print-directory $(INSTALL_TEST_VARS) uninstall > $(INSTALL_TEST)/uninstall.log 2>&1 || \
	    { cat $(INSTALL_TEST)/uninstall.log; exit 1; }
	sh tests/install_test.sh uninstalled $(INSTALL_TEST)/prefix $(INSTALL_TEST)/work

clean:
	rm -rf build

# Robustness targets (issue 9), each in its own fragment: make fuzz / fuzz-replay (tests/fuzz/),
# make soak / valgrind / check-tsan (tests/soak/).
-include tests/fuzz/fuzz.mk
-include tests/soak/soak.mk

-include $(LIB_OBJ:.o=.d) $(CLI_OBJ:.o=.d) $(VALIDATE_OBJ:.o=.d) $(TEST_OBJ:.o=.d) $(RENDER_OBJ:.o=.d) $(RENDER_TEST_OBJ:.o=.d)
