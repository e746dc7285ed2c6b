#!/bin/sh
# The install as a host sees it (make check-install, part of make check): run on a staged install
# into a prefix of its own, built with that prefix's plugin directory compiled in.
#
#   sh tests/install_test.sh prepare PREFIX WORK       before make install: files of "other packages"
#   sh tests/install_test.sh installed PREFIX WORK     after make install PREFIX=PREFIX
#   sh tests/install_test.sh uninstalled PREFIX WORK   after make uninstall PREFIX=PREFIX
#
# installed: the files are there; the installed CLI runs the installed haemorrhage.ini from another
# folder with no way to the build tree's plugins (the scene names them, the search finds them in the
# install's plugin directory); without that directory the error names the scene's line and every
# place searched, and HEMOSPH_PLUGIN_PATH then finds them; pkg-config on the installed hemosph.pc
# (and a host built with it); the CMake package (find_package, version rules, the consumer of
# tests/cmake_consumer/ built and run), or a line saying it was skipped when cmake is missing.
# uninstalled: only the other packages' files are left, and none of hemosph's folders.
# Environment: CC, CXX, CFLAGS, LDFLAGS (the build's, so a sanitizer build links its hosts alike),
# HAVE_RENDER (1 when the renderer was installed).
set -u

if [ $# -ne 3 ]; then
	echo "usage: sh tests/install_test.sh prepare|installed|uninstalled PREFIX WORK" >&2
	exit 2
fi
mode=$1
p=$2
work=$3
src=$(cd "$(dirname "$0")/.." && pwd)
CC=${CC:-cc}
CXX=${CXX:-c++}
CFLAGS=${CFLAGS:--O2}
LDFLAGS=${LDFLAGS:-}
plugindir=$p/lib/hemosph/plugins
scene=$p/share/hemosph/scenes/haemorrhage.ini
foreign="$p/bin/other-tool $p/lib/pkgconfig/other.pc $p/share/other/README"

passed=0
failed=0
pass() { passed=$((passed + 1)); }
fail() {
	echo "install_test: FAILED: $1" >&2
	failed=$((failed + 1))
}
check() {
	name=$1
	shift
	if "$@"; then pass; else fail "$name"; fi
}
contains() { case $1 in *"$2"*) return 0 ;; *) return 1 ;; esac; }
finish() {
	echo "install_test ($mode): $passed passed, $failed failed"
	[ "$failed" -eq 0 ]
	exit $?
}

case $mode in
prepare)
	rm -rf "$p" "$work" && mkdir -p "$p/bin" "$p/lib/pkgconfig" "$p/share/other" "$work" || exit 1
	for f in $foreign; do echo "not hemosph's" > "$f" || exit 1; done
	exit 0
	;;
uninstalled)
	left=$(cd "$p" && find . \( -type f -o -type l \) | sort | tr '\n' ' ')
	want=$(for f in $foreign; do echo ".${f#"$p"}"; done | sort | tr '\n' ' ')
	check "uninstall left exactly the other packages' files (left: $left; want: $want)" [ "$left" = "$want" ]
	for d in include/hemosph lib/hemosph lib/cmake/hemosph share/hemosph; do
		check "uninstall removed $d" [ ! -e "$p/$d" ]
	done
	finish
	;;
installed) ;;
*)
	echo "install_test: unknown mode $mode" >&2
	exit 2
	;;
esac

# The files of the install.
for f in bin/hemosph include/hemosph/hemosph.h include/hemosph/plugin.h lib/libhemosph.a lib/libhemosph.so.1 \
	lib/libhemosph.so lib/hemosph/plugins/windkessel.so lib/hemosph/plugins/clotting.so lib/pkgconfig/hemosph.pc \
	lib/cmake/hemosph/hemosphConfig.cmake lib/cmake/hemosph/hemosphConfigVersion.cmake \
	share/hemosph/scenes/dam_break.ini share/hemosph/scenes/haemorrhage.ini share/hemosph/docs/embedding.md \
	share/hemosph/docs/images/haemorrhage.png share/hemosph/README.md; do
	check "installed $f" [ -e "$p/$f" ]
done
if [ "${HAVE_RENDER:-}" = 1 ]; then
	for f in lib/libhemosph_render.so.1 lib/pkgconfig/hemosph-render.pc; do
		check "installed $f" [ -e "$p/$f" ]
	done
fi
check "the installed scene names its plugins, not the build tree" \
	sh -c "grep -q '^path = windkessel\$' '$scene' && ! grep -q 'build/' '$scene'"

# The installed CLI on the installed scene, from a folder that is neither the source nor the build
# tree: the scene's bare names can only be found in the install's plugin directory.
away=$work/elsewhere
mkdir -p "$away"
run() {
	(cd "$away" && env -u HEMOSPH_PLUGIN_PATH "$@") >"$work/stdout" 2>"$work/stderr" </dev/null
	status=$?
}
run "$p/bin/hemosph" run "$scene" --steps 5 --quiet --out "$work/out"
check "installed hemosph runs the installed haemorrhage.ini (status $status: $(cat "$work/stderr"))" [ "$status" -eq 0 ]

# Without the install's plugin directory: an error naming the file, the line, every place searched.
mv "$plugindir" "$plugindir.away"
run "$p/bin/hemosph" run "$scene" --steps 5 --quiet --out "$work/out"
err=$(cat "$work/stderr")
check "no plugin directory: exit status 2 (got $status)" [ "$status" -eq 2 ]
line=$(grep -n '^path = windkessel$' "$scene" | cut -d: -f1)
check "no plugin directory: the message names the scene and the line ($err)" \
	contains "$err" "$scene:$line: [plugin heart] path = windkessel.so: not on the plugin search path"
check "no plugin directory: the message names each place searched ($err)" \
	contains "$err" "looked for $p/share/hemosph/scenes/windkessel.so, $plugindir/windkessel.so (the scene's directory"
check "no plugin directory: the message says HEMOSPH_PLUGIN_PATH is not set ($err)" \
	contains "$err" "HEMOSPH_PLUGIN_PATH, which is not set"
# HEMOSPH_PLUGIN_PATH, after the install's directory: empty entries skipped, the first that has it wins.
(cd "$away" && HEMOSPH_PLUGIN_PATH="$work/empty::$plugindir.away" "$p/bin/hemosph" run "$scene" --steps 5 --quiet \
	--out "$work/out") >"$work/stdout" 2>"$work/stderr" </dev/null
status=$?
check "HEMOSPH_PLUGIN_PATH finds the plugins (status $status: $(cat "$work/stderr"))" [ "$status" -eq 0 ]
(cd "$away" && HEMOSPH_PLUGIN_PATH="$work/empty" "$p/bin/hemosph" run "$scene" --steps 5 --quiet \
	--out "$work/out") >"$work/stdout" 2>"$work/stderr" </dev/null
err=$(cat "$work/stderr")
check "the message lists the HEMOSPH_PLUGIN_PATH entries ($err)" \
	contains "$err" "$plugindir/windkessel.so, $work/empty/windkessel.so (the scene's directory"
mv "$plugindir.away" "$plugindir"

# pkg-config on the installed hemosph.pc, and a host built with it.
export PKG_CONFIG_PATH="$p/lib/pkgconfig"
pc() { pkg-config "$@" | sed 's/ *$//'; } # pkg-config ends its output with a space
check "pkg-config --cflags hemosph" [ "$(pc --cflags hemosph)" = "-I$p/include" ]
check "pkg-config --libs hemosph" [ "$(pc --libs hemosph)" = "-L$p/lib -lhemosph" ]
check "pkg-config --static --libs hemosph has inih (Requires.private)" contains "$(pc --static --libs hemosph)" "-linih"
check "pkg-config --variable=plugindir hemosph" [ "$(pc --variable=plugindir hemosph)" = "$plugindir" ]
check "pkg-config --variable=pkgdatadir hemosph" [ "$(pc --variable=pkgdatadir hemosph)" = "$p/share/hemosph" ]
if [ "${HAVE_RENDER:-}" = 1 ]; then
	check "pkg-config --libs hemosph-render" contains "$(pc --libs hemosph-render)" "-L$p/lib -lhemosph_render"
fi
# The host: the CMake consumer's program, built here with pkg-config's flags and variables instead.
render_pc= render_def=
if [ "${HAVE_RENDER:-}" = 1 ]; then render_pc=hemosph-render render_def=-DHAVE_HEMOSPH_RENDER; fi
# shellcheck disable=SC2046,SC2086 # the flags are words
if $CXX $CFLAGS $render_def -DHEMOSPH_PLUGINDIR="\"$(pc --variable=plugindir hemosph)\"" \
	-DHEMOSPH_DATADIR="\"$(pc --variable=pkgdatadir hemosph)\"" -o "$work/pc_host" \
	"$src/tests/cmake_consumer/consumer.cpp" $(pkg-config --cflags --libs hemosph $render_pc) $LDFLAGS 2>"$work/stderr"; then
	pass
	run env LD_LIBRARY_PATH="$p/lib" "$work/pc_host"
	check "the pkg-config host runs (status $status: $(cat "$work/stderr"))" [ "$status" -eq 0 ]
else
	fail "c++ \$(pkg-config --cflags --libs hemosph) builds a host: $(cat "$work/stderr")"
fi

# The CMake package.
if ! command -v cmake >/dev/null 2>&1; then
	echo "install_test: cmake not found: the CMake package was not checked (apt-get install cmake)"
	finish
fi
cfgdir=$p/lib/cmake/hemosph
# The version file's rule (SameMajorVersion), as find_package() applies it: VERSION -> compatible, exact.
version_of() {
	cmake -DV="$1" -DF="$cfgdir/hemosphConfigVersion.cmake" -P "$src/tests/cmake_consumer/version_check.cmake" 2>&1
}
for want in "1:compatible" "1.0:compatible" "1.0.0:compatible exact" "0.9:unsuitable" "1.1:unsuitable" \
	"2:unsuitable" "2.0:unsuitable" "1.0...<2:compatible" "1.0...2.0:unsuitable" "0.1...<2:unsuitable"; do
	v=${want%%:*}
	got=$(version_of "$v")
	check "find_package(hemosph $v) is ${want#*:} (got $got)" [ "$got" = "${want#*:}" ]
done
build=$work/cmake
if cmake -S "$src/tests/cmake_consumer" -B "$build" -DCMAKE_PREFIX_PATH="$p" -DCMAKE_CXX_COMPILER="$CXX" \
	-DCMAKE_CXX_FLAGS="$CFLAGS" -DCMAKE_EXE_LINKER_FLAGS="$LDFLAGS" >"$work/cmake.log" 2>&1 &&
	cmake --build "$build" >>"$work/cmake.log" 2>&1; then
	pass
	check "find_package(hemosph) found the staged install ($(grep 'hemosph 1' "$work/cmake.log"))" \
		grep -q "plugins in $plugindir, scenes in $p/share/hemosph/scenes" "$work/cmake.log"
	for exe in consumer consumer_static; do
		run "$build/$exe"
		check "the CMake consumer $exe runs (status $status: $(cat "$work/stderr"))" [ "$status" -eq 0 ]
		cat "$work/stdout"
	done
else
	fail "the CMake consumer configures and builds: $(tail -n 30 "$work/cmake.log")"
fi
finish
