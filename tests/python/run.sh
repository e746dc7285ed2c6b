#!/bin/sh
# The Python package's tests (tests/python/test_hemosph.py), from `make check`:
#   sh tests/python/run.sh LIBRARY CLI
# LIBRARY is the libhemosph.so.1 to test, CLI the `hemosph` of the same build. Skips, with a message and
# exit status 0, where the package cannot run: no Python 3, no NumPy, or a sanitizer build (an
# ASan/TSan library cannot be loaded into an uninstrumented python3).
#
# PYTHON picks the interpreter; without it, python3 on PATH, else /usr/bin/python3, where Debian's
# python3-numpy is installed (a python3 of pyenv or a virtual environment earlier on PATH may not have
# NumPy).
set -u
lib=$1
cli=$2
skip() {
	echo "check: $1, the Python tests were skipped (apt-get install python3 python3-numpy)"
	exit 0
}
if [ -n "${PYTHON:-}" ]; then
	candidates=$PYTHON
else
	candidates="python3 /usr/bin/python3"
fi
py=
for c in $candidates; do
	command -v "$c" >/dev/null 2>&1 || continue
	if "$c" -c 'import numpy' >/dev/null 2>&1; then
		py=$c
		break
	fi
	[ -n "${found:-}" ] || found=$c
done
if [ -z "$py" ]; then
	[ -n "${found:-}" ] || skip "Python 3 not found"
	skip "NumPy not found for ${found}"
fi
case $(ldd "$lib" 2>/dev/null) in
*libasan* | *libtsan* | *libubsan*) skip "$lib is a sanitizer build" ;;
esac
HEMOSPH_LIBRARY=$lib HSPH_CLI=$cli exec "$py" -B "$(dirname "$0")/test_hemosph.py"
