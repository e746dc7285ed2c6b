#!/bin/sh
# The layer check (docs/architecture.md), run by `make check-layers` and `make check` on the built objects.
#
#   sh tools/check_layers.sh BUILD OBJECT...   (the library's and the renderer's objects, as make lists them)
#
# The build already compiles every file of src/ with only the folders its layer may include on the
# include path (BUILD/layers/NAME, made by the Makefile from its INCLUDES_* lists: the one place the
# arrows are written). This script checks what a compiler cannot see, from the objects' symbol tables:
#   1. every call from one layer's object into another's follows the same arrows; a lower layer may
#      call into world/ only the hub (world/hub.o: errors, guards, memory, particle append; and
#      world/params.o: defaults and ranges), and io/ and render/ call other layers only through the
#      public API (hsph_*, never hsph__*);
#   2. a lower layer includes of world/ only the hub's headers (world/world.h, world/params.h);
#   3. no circle of files calls each other, except through the hub and the plugin table
#      (world/plugin.o hands plugins public functions);
#   4. every folder of src/ says what it owns (its README.md).
# It prints each violation and exits 1 if there is any.
set -u
BUILD=${1:-build}
shift
OBJ=$BUILD/obj/src
# The objects relative to $OBJ (layer/file.o); stale objects of files that no longer exist are not read.
objects=$(for o in "$@"; do echo "${o#"$OBJ"/}"; done)
LAYERS_DIR=$BUILD/layers
HUB="world/hub.o world/params.o"
PLUGIN_TABLE="world/plugin.o"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0

[ -d "$OBJ" ] && [ -d "$LAYERS_DIR" ] && [ -n "$objects" ] || {
	echo "check_layers: build first, and name the objects (make check-layers does both)"
	exit 1
}

# The include set of an object's layer (src/tissue/fem.c is the tissue's door: tissue_door).
layer_set() {
	case $1 in
	tissue/fem.o) echo tissue_door ;;
	*) echo "${1%%/*}" ;;
	esac
}
allowed() { [ -e "$LAYERS_DIR/$(layer_set "$1")/$2" ]; }
in_list() { case " $2 " in *" $1 "*) return 0 ;; esac; return 1; }

(cd "$OBJ" && for o in $objects; do nm --defined-only "$o" | awk -v f="$o" '$2 ~ /^[TDRB]$/ {print $3, f}'; done) |
	sort > "$tmp/defs"
(cd "$OBJ" && for o in $objects; do nm -u "$o" | awk -v f="$o" '{print $NF, f}'; done) | sort > "$tmp/uses"
# symbol, user object, defining object
join "$tmp/uses" "$tmp/defs" | awk '$2 != $3' > "$tmp/calls"

# 1. Calls across layers.
while read -r sym from to; do
	lf=${from%%/*} lt=${to%%/*}
	[ "$lf" = "$lt" ] && continue
	case $lf in
	io | render)
		case $sym in
		hsph__*) ;;
		hsph_*) continue ;; # the public API
		esac
		allowed "$from" "$lt" && continue
		;;
	*)
		if [ "$lt" = world ]; then
			in_list "$to" "$HUB" && continue
		elif allowed "$from" "$lt"; then
			continue
		fi
		;;
	esac
	echo "check_layers: src/${from%.o}.c calls $sym of src/${to%.o}.c: against the arrows ($lf -> $lt)"
	fail=1
done < "$tmp/calls"

# 2. Headers of world/ below the world.
for f in src/*/*.c src/*/*.h; do
	layer=$(echo "$f" | cut -d/ -f2)
	[ "$layer" = world ] && continue
	grep -nE '^[[:space:]]*#[[:space:]]*include[[:space:]]+"world/' "$f" |
		grep -vE '"world/(world|params)\.h"' |
		while IFS= read -r line; do
			echo "check_layers: $f:${line%%:*} includes ${line#*include} (below the world only world/world.h and world/params.h)"
		done
done > "$tmp/includes"
if [ -s "$tmp/includes" ]; then
	cat "$tmp/includes"
	fail=1
fi

# 3. Circles of files: the transitive closure of the file graph, without the calls into the hub and
# from the plugin table.
while read -r sym from to; do
	in_list "$to" "$HUB" && continue
	in_list "$from" "$PLUGIN_TABLE" && continue
	echo "$from $to"
done < "$tmp/calls" | sort -u > "$tmp/edges"
awk '
	{ n[$1] = 1; n[$2] = 1; r[$1, $2] = 1 }
	END {
		for (k in n) for (i in n) if ((i, k) in r) for (j in n) if ((k, j) in r) r[i, j] = 1
		for (i in n) for (j in n) if (i < j && (i, j) in r && (j, i) in r)
			printf "check_layers: src/%s.c and src/%s.c call each other (directly or through others)\n", \
			    substr(i, 1, length(i) - 2), substr(j, 1, length(j) - 2)
	}' "$tmp/edges" | sort > "$tmp/circles"
if [ -s "$tmp/circles" ]; then
	cat "$tmp/circles"
	fail=1
fi

# 4. Every folder says what it owns.
for d in src/*/; do
	[ -s "$d/README.md" ] || { echo "check_layers: ${d%/} has no README.md saying what it owns"; fail=1; }
done

if [ $fail = 0 ]; then
	echo "check_layers: $(wc -l < "$tmp/calls") calls between $(echo "$objects" | wc -l) objects follow the arrows; no circles; every folder says what it owns"
fi
exit $fail
