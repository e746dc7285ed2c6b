#!/bin/sh
# Install the Debian packages the build needs, or print the command that would.
# usage: deps.sh build|test|optional NAME...   (pkg-config names, or cmake: the command)
# `optional` packages (OSMesa for rendering, CMake for the check of the installed CMake package) are
# installed as root like the others; without root the build goes on without them and this prints how
# to add them.
# Called by `make` so that `make demo` and `make check` work on a fresh Debian machine.
set -u
mode=$1; shift
missing=""
what=""
need() { missing="$missing $1"; }

command -v pkg-config >/dev/null 2>&1 || need pkg-config
command -v cc >/dev/null 2>&1 || need gcc
command -v make >/dev/null 2>&1 || need make
without=""
for pc in "$@"; do
	case $pc in
	inih)   deb=libinih-dev ;;
	libpng) deb=libpng-dev ;;
	check)  deb="check libsubunit-dev" ;;
	osmesa) deb=libosmesa6-dev what=rendering ;;
	egl)    deb=libegl-dev what=rendering ;;
	gl)     deb=libgl-dev what=rendering ;;
	cmake)  command -v cmake >/dev/null 2>&1 || { need cmake; without="$without, the CMake package check"; }
	        continue ;;
	*)      deb=$pc ;;
	esac
	pkg-config --exists "$pc" 2>/dev/null || { need "$deb"; without="$without, ${what:-$pc}"; }
	what=""
done
[ -z "$missing" ] && exit 0

cmd="apt-get install -y$missing"
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
	echo "deps: installing$missing" >&2
	DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null 2>&1 || true
	DEBIAN_FRONTEND=noninteractive $cmd -qq >/dev/null || { echo "deps: '$cmd' failed" >&2; [ "$mode" = optional ] && exit 0; exit 1; }
	exit 0
fi
if [ "$mode" = optional ]; then
	echo "deps: optional packages missing ($missing ); going on without ${without#, }. For it: sudo $cmd" >&2
	exit 0
fi
echo "deps: missing packages for the $mode. Install them with:" >&2
echo "    sudo $cmd" >&2
exit 1
