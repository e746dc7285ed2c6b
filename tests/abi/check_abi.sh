#!/bin/sh
# ABI check of libhemosph.so against the committed baseline in this directory (README.md here).
#   check_abi.sh check|baseline LIBRARY.so ABI_LAYOUT_PROGRAM DIR
# symbols.txt: every exported (dynamic, defined) symbol with its nm type, from `nm -D --defined-only`.
# layout.txt:  what ABI_LAYOUT_PROGRAM prints: struct sizes, field offsets and sizes, pinned values.
# `check` fails when a baseline symbol is missing or changed type, when a baseline layout line changed,
# or when a struct not marked `grow` changed size or a `grow` struct shrank. Additions pass.
# libhemosph.abi: the library's ABI as `abidw` (Debian abigail-tools) writes it from the debug info:
# every function's parameter and return types, every type they reach. Where abidiff is installed,
# `check` also runs it against this baseline, which sees what the two files above cannot (a changed
# parameter or return type); fields appended at the end of a struct are suppressed (abidiff.supp), as
# the layout check allows them. Without abigail-tools it says so and checks the rest.
# `baseline` rewrites the files from the library and headers as they are now (after a deliberate,
# additive change; a breaking one also needs a new SONAME major and plugin ABI major).
set -eu
mode=$1 lib=$2 layout=$3 dir=$4
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# Only hsph_ symbols are API; anything else exported would be a leak of the version script/visibility.
nm -D --defined-only "$lib" | awk 'NF == 3 { print $3, $2 }' | LC_ALL=C sort > "$tmp/symbols.txt"
"$layout" | LC_ALL=C sort > "$tmp/layout.txt"

headers=$(dirname "$0")/../../include/hemosph
have_abigail() { command -v abidw >/dev/null 2>&1 && command -v abidiff >/dev/null 2>&1; }

if [ "$mode" = baseline ]; then
	cp "$tmp/symbols.txt" "$dir/symbols.txt"
	cp "$tmp/layout.txt" "$dir/layout.txt"
	echo "abi: baseline written: $(wc -l < "$dir/symbols.txt") symbols, $(wc -l < "$dir/layout.txt") layout lines in $dir"
	if have_abigail; then
		abidw --headers-dir "$headers" --no-corpus-path --no-show-locs --out-file "$dir/libhemosph.abi" "$lib"
		echo "abi: abidw baseline written: $dir/libhemosph.abi"
	else
		echo "abi: abigail-tools not installed: $dir/libhemosph.abi not rewritten (apt-get install abigail-tools)"
	fi
	exit 0
fi

status=0
leaked=$(awk '$1 !~ /^hsph_/' "$tmp/symbols.txt")
if [ -n "$leaked" ]; then
	echo "abi: exported symbols without the hsph_ prefix:"; echo "$leaked" | sed 's/^/    /'
	status=1
fi
missing=$(LC_ALL=C comm -23 "$dir/symbols.txt" "$tmp/symbols.txt")
if [ -n "$missing" ]; then
	echo "abi: symbols of the baseline that $lib no longer exports (name and nm type):"
	echo "$missing" | sed 's/^/    /'
	status=1
fi
# Layout: baseline lines must be there unchanged, except the size of a growing struct, which may rise.
changed=$(awk '
	NR == FNR { now[$1 " " $2] = $0; nowsize[$2] = $3; next }
	$1 == "size" && $4 == "grow" { if (!($2 in nowsize) || nowsize[$2] + 0 < $3 + 0) print "    " $0 "  ->  " (($1 " " $2) in now ? now[$1 " " $2] : "(gone)"); next }
	{ key = $1 " " $2; if (now[key] != $0) print "    " $0 "  ->  " (key in now ? now[key] : "(gone)") }
' "$tmp/layout.txt" "$dir/layout.txt")
if [ -n "$changed" ]; then
	echo "abi: public layout differs from the baseline (baseline -> now):"
	echo "$changed"
	status=1
fi
# abidiff's exit status is a bit field: 1 its own error, 2 usage, 4 an ABI change, 8 an incompatible one.
abidiff_note="abidiff: not installed (apt-get install abigail-tools), parameter and return types not checked"
if have_abigail && [ -f "$dir/libhemosph.abi" ]; then
	if abidiff --headers-dir2 "$headers" --no-added-syms --suppressions "$dir/abidiff.supp" \
		"$dir/libhemosph.abi" "$lib" > "$tmp/abidiff.txt" 2>&1; then
		abidiff_note="abidiff: no change against libhemosph.abi"
	else
		echo "abi: abidiff reports a change of the ABI against $dir/libhemosph.abi:"
		sed 's/^/    /' "$tmp/abidiff.txt"
		status=1
	fi
fi
added_symbols=$(LC_ALL=C comm -13 "$dir/symbols.txt" "$tmp/symbols.txt" | wc -l)
added_layout=$(LC_ALL=C comm -13 "$dir/layout.txt" "$tmp/layout.txt" | wc -l)
if [ $status -ne 0 ]; then
	echo "abi: FAILED. An intended, additive change: make abi-baseline. A breaking one also needs a new major version."
	exit 1
fi
echo "abi: ok: $(wc -l < "$dir/symbols.txt") baseline symbols and $(wc -l < "$dir/layout.txt") layout lines unchanged ($added_symbols symbols and $added_layout layout lines added since); $abidiff_note"
