#!/bin/sh
# End-to-end tests of the hemosph command line tool: exit statuses, messages, dumps and statistics.
# usage: sh tests/cli_test.sh /abs/path/to/hemosph OUTDIR     (make check runs it)
set -u

if [ $# -ne 2 ]; then
	echo "usage: sh tests/cli_test.sh /abs/path/to/hemosph OUTDIR" >&2
	exit 2
fi
cli=$1
out=$2
scenes=${HSPH_SCENES:-$(cd "$(dirname "$0")/.." && pwd)/scenes}
if [ ! -x "$cli" ]; then
	echo "cli_test: FAILED: $cli is not an executable" >&2
	exit 1
fi

rm -rf "$out"
mkdir -p "$out" || exit 1

passed=0
failed=0
pass() { passed=$((passed + 1)); }
fail() {
	echo "cli_test: FAILED: $1" >&2
	failed=$((failed + 1))
}
# check NAME COMMAND...: COMMAND must succeed.
check() {
	name=$1
	shift
	if "$@"; then pass; else fail "$name"; fi
}

# run ARGS...: run the tool, keeping its stdout, stderr and exit status.
run() {
	"$cli" "$@" >"$out/stdout" 2>"$out/stderr" </dev/null
	status=$?
}

# expect NAME STATUS ARGS...: the tool must exit with STATUS; a failure exit must have said why.
expect() {
	name=$1
	want=$2
	shift 2
	run "$@"
	if [ "$status" -ne "$want" ]; then
		fail "$name: exit status $status, expected $want; stderr: $(head -c 300 "$out/stderr")"
	elif [ "$want" -ne 0 ] && ! grep -q '^hemosph: ' "$out/stderr"; then
		fail "$name: no 'hemosph: ' message on stderr"
	else
		pass
	fi
}

stderr_has() { grep -q -- "$1" "$out/stderr"; }
stdout_has() { grep -q -- "$1" "$out/stdout"; }
stdout_empty() { [ ! -s "$out/stdout" ]; }
lines() { wc -l <"$1" | tr -d ' '; }

# A small dam break: 8 x 8 x 8 = 512 particles.
small=$out/small.ini
cat >"$small" <<'EOF'
[simulation]
end_time = 0.01
dt = auto

[fluid]
rest_density = 1000
stiffness = 1000
viscosity = 0.001
spacing = 0.01
support = 0.02

[domain]
min = 0 0 0
max = 0.2 0.12 0.08

[block water]
min = 0 0 0
max = 0.08 0.08 0.08
EOF
# The same with fixed steps; the end time is not a multiple of dt.
fixed=$out/fixed.ini
sed -e 's/^dt = auto/dt = 0.0002/' -e 's/^end_time = 0.01/end_time = 0.0021/' "$small" >"$fixed"

header='step,time,dt,particles,rho_mean,rho_min,rho_max,v_max,e_kin,wall_ms,e_pot,e_int,mass,dt_limit,neighbours_mean,gradient_scale,wall_clamps,grid_ms,density_ms,forces_ms,integrate_ms,recovered_removed,recovered_clamped,recovered_meshes,density_iterations,density_error_mean,density_error_max,divergence_iterations,divergence_error_mean,divergence_error_max,solver_capped,surface_contacts'

# --- version, help ---------------------------------------------------------------------------
expect "--version" 0 --version
check "--version prints the version" stdout_has '^hemosph [0-9][0-9]*\.[0-9][0-9]*\.[0-9]'
expect "--help" 0 --help
check "--help prints the usage on stdout" stdout_has 'hemosph run SCENE'
check "--help lists bench" stdout_has 'hemosph bench'
expect "run --help" 0 run --help
check "run --help prints run's usage" stdout_has '--dump-every'

# --- info ------------------------------------------------------------------------------------
expect "info hydrostatic" 0 info "$scenes/hydrostatic.ini"
check "info prints 'particles: 720'" grep -qx 'particles: 720' "$out/stdout"
check "info prints dt: auto" grep -qx 'dt: auto' "$out/stdout"
check "info prints end_time" grep -qx 'end_time: 3.5 s' "$out/stdout"
for key in solver particle_mass support_h spacing sound_speed expected_neighbours dt_cfl dt_viscous max_dt; do
	check "info prints $key" grep -q "^$key: " "$out/stdout"
done
expect "info fixed dt" 0 info "$fixed"
check "info prints a fixed dt" grep -qx 'dt: 0.0002 s' "$out/stdout"
# --estimate: 5 trial steps of the fixed dt; the real-time factor is dt / ms per step, and the run's
# steps are end_time / dt rounded up (2.1 ms / 0.2 ms: 11, the last one shortened).
expect "info --estimate" 0 info "$fixed" --estimate --threads 1 --trial-steps 5
check "info --estimate: the trial" grep -Eq '^estimate: 5 trial steps on 1 thread: dt 0.0002 s, ' "$out/stdout"
estimate_consistent() {
	awk '/^estimate: 5 trial/ { ms = $11; rtf = $17; if (!(ms > 0) || rtf * ms * 1e-3 / 0.0002 < 0.999 || rtf * ms * 1e-3 / 0.0002 > 1.001) exit 1; n++ }
		/^estimate: to end_time/ { if ($4 != 0.0021 || $7 != 11) exit 1; n++ } END { if (n != 2) exit 1 }' "$out/stdout"
}
check "info --estimate: rtf = dt / step, steps = end_time / dt" estimate_consistent
expect "info --trial-steps 0" 2 info "$fixed" --estimate --trial-steps 0
check "info --trial-steps 0 names the range" stderr_has "trial-steps: 0 is outside"

# --- run: dumps and statistics ---------------------------------------------------------------
expect "run 30 steps" 0 run "$small" --steps 30 --dump-every 10 --out "$out/d30" --stats "$out/s30.csv"
check "run prints a summary" stdout_has '30 steps'
check "run: stats has header + 30 rows" [ "$(lines "$out/s30.csv")" = 31 ]
check "run: stats header" [ "$(head -n 1 "$out/s30.csv")" = "$header" ]
check "run: rows have 32 columns" awk -F, 'NF != 32 { exit 1 }' "$out/s30.csv"
check "run: rows are steps 0..29" awk -F, 'NR > 1 && $1 != NR - 2 { exit 1 }' "$out/s30.csv"
check "run: 512 particles" awk -F, 'NR > 1 && $4 != 512 { exit 1 }' "$out/s30.csv"
for s in 000000 000010 000020 000030; do
	check "run: dump of step $s" [ -s "$out/d30/particles_$s.vtp" ]
	check "run: the index lists step $s" grep -q "file=\"particles_$s.vtp\"/>" "$out/d30/particles.pvd"
done
check "run: exactly 4 dumps and the index" [ "$(ls "$out/d30" | wc -l | tr -d ' ')" = 5 ]
check "run: dump is XML VTK PolyData" grep -aq '^<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">$' "$out/d30/particles_000030.vtp"
check "run: dump has the time" grep -aq 'Name="TimeValue"' "$out/d30/particles_000030.vtp"
check "run: the index is a VTK collection" grep -q '^<VTKFile type="Collection"' "$out/d30/particles.pvd"
check "run: the index starts at t = 0" grep -q '<DataSet timestep="0" part="0" file="particles_000000.vtp"/>' "$out/d30/particles.pvd"

# --out holding an earlier run: refused, or exactly its files removed with --overwrite.
: >"$out/d30/notes.txt"
cp "$out/s30.csv" "$out/d30/stats.csv"
expect "run: --out with an earlier run's files" 2 run "$small" --steps 5 --dump-every 5 --out "$out/d30" --stats "$out/d30/stats.csv"
check "run: a refused run leaves the statistics alone" cmp -s "$out/s30.csv" "$out/d30/stats.csv"
check "run: the refusal names the directory and --overwrite" stderr_has "d30 holds 5 files of an earlier run (.*--overwrite"
check "run: a refused run leaves the files" [ -s "$out/d30/particles_000030.vtp" ]
expect "run: --surface-every into it is refused too" 2 run "$small" --steps 1 --surface-every 1 --out "$out/d30"
expect "run --overwrite" 0 run "$small" --steps 5 --dump-every 5 --out "$out/d30" --overwrite --quiet
check "run --overwrite: only the new run's files, others kept" [ "$(ls "$out/d30" | tr '\n' ' ')" = 'notes.txt particles.pvd particles_000000.vtp particles_000005.vtp stats.csv ' ]
check "run --overwrite: the index lists the new run only" [ "$(grep -c '<DataSet ' "$out/d30/particles.pvd")" = 2 ]
expect "run: --overwrite takes no value" 2 run "$small" --steps 1 --overwrite=yes
expect "run: --dump-format bad" 2 run "$small" --steps 1 --dump-every 1 --dump-format vtkx --out "$out/dfbad"
check "run: --dump-format bad names the choices" stderr_has "'vtkx': vtp .*vtu .* or vtk"

# --dump-format vtk: the legacy files, indexed by ParaView's .series JSON.
expect "run --dump-format vtk" 0 run "$small" --steps 10 --dump-every 10 --dump-format vtk --out "$out/legacy" --stats "$out/legacy.csv" --quiet
check "run: legacy dump is legacy VTK" [ "$(head -n 1 "$out/legacy/particles_000010.vtk")" = '# vtk DataFile Version 3.0' ]
check "run: legacy dump is binary POLYDATA" [ "$(sed -n '3,4p' "$out/legacy/particles_000010.vtk" | tr '\n' ' ')" = 'BINARY DATASET POLYDATA ' ]
check "run: legacy files and their index" [ "$(ls "$out/legacy" | tr '\n' ' ')" = 'particles.vtk.series particles_000000.vtk particles_000010.vtk ' ]
check "run: the .series index" grep -q '^    { "name" : "particles_000010.vtk", "time" : [0-9]' "$out/legacy/particles.vtk.series"

expect "run 25 steps, dump every 10" 0 run "$small" --steps=25 --dump-every=10 --out "$out/d25" --quiet
check "run --quiet prints nothing" stdout_empty
check "run: final dump at step 25" [ -s "$out/d25/particles_000025.vtp" ]
check "run: 4 dumps (0, 10, 20, 25) and the index" [ "$(ls "$out/d25" | wc -l | tr -d ' ')" = 5 ]

expect "run --steps 0" 0 run "$small" --steps 0 --dump-every 5 --out "$out/d0" --quiet
check "run --steps 0 dumps step 0 once" [ "$(ls "$out/d0" | tr '\n' ' ')" = 'particles.pvd particles_000000.vtp ' ]

# Sources, sinks and plugins: what the public API can read of them (their names and the numbers the
# scene gives are not readable yet, so the lines go by number).
expect "info suction" 0 info "$scenes/suction.ini"
check "info suction: one emitter (the irrigation)" grep -qx 'emitters: 1' "$out/stdout"
check "info suction: the irrigation's layer" grep -q '^emitter 1: [1-9][0-9]* lattice sites per layer, ' "$out/stdout"
check "info suction: one suction tool (the tip)" grep -qx 'suction_tools: 1' "$out/stdout"
check "info suction: the tip's position" grep -qx 'suction 1: at 0.034 0.01 0.02 m, moving at 0 0 0 m/s' "$out/stdout"
check "info suction: the pool block" grep -qx 'block pool: 0 0 0 to 0.06 0.01 0.04 m, phase 0' "$out/stdout"
check "info suction: no outlets, plugins" grep -qx 'outlets: 0' "$out/stdout"
check "info suction: says what it cannot show" grep -q '^note: the names, positions, rates' "$out/stdout"
expect "info vessel_flow" 0 info "$scenes/vessel_flow.ini"
check "info vessel_flow: the emitter heart" grep -q '^emitter 1: [1-9][0-9]* lattice sites per layer' "$out/stdout"
check "info vessel_flow: the outlet end" grep -qx 'outlet 1' "$out/stdout"
check "info vessel_flow: no suction tools" grep -qx 'suction_tools: 0' "$out/stdout"
check "info vessel_flow: no plugins" grep -qx 'plugins: 0' "$out/stdout"
# haemorrhage.ini's plugins are found only where they were built or installed beside the scenes.
run info "$scenes/haemorrhage.ini"
if [ "$status" -eq 0 ]; then
	check "info haemorrhage: two plugins" grep -qx 'plugins: 2' "$out/stdout"
	check "info haemorrhage: the plugin heart" grep -q '^plugin heart: version [0-9]' "$out/stdout"
fi

# Tissue meshes without fluid: info lists them, --dump-every writes one VTK file per mesh.
expect "info vessel" 0 info "$scenes/vessel.ini"
check "info lists the vessel mesh" grep -q '^mesh vessel: 216 nodes (48 fixed), 576 tetrahedra' "$out/stdout"
expect "run vessel (meshes only)" 0 run "$scenes/vessel.ini" --steps 20 --dump-every 10 --out "$out/vessel" --quiet
check "run vessel dumps the mesh at step 20" [ -s "$out/vessel/mesh_vessel_000020.vtu" ]
check "run vessel mesh dump is an unstructured grid" grep -aq '^<VTKFile type="UnstructuredGrid" ' "$out/vessel/mesh_vessel_000010.vtu"
check "run vessel: no particle files, a mesh index" [ "$(ls "$out/vessel" | tr '\n' ' ')" = 'mesh_vessel.pvd mesh_vessel_000000.vtu mesh_vessel_000010.vtu mesh_vessel_000020.vtu ' ]
expect "run vessel --dump-format vtk --surface-every" 0 run "$scenes/vessel.ini" --steps 10 --dump-every 10 --surface-every 5 --dump-format vtk --out "$out/vessel-vtk"
check "run vessel: legacy mesh dump" grep -aq '^DATASET UNSTRUCTURED_GRID' "$out/vessel-vtk/mesh_vessel_000010.vtk"
check "run vessel: the summary counts each kind of file" stdout_has '2 dumps in .*: 0 particle files (.vtk), 2 mesh files (.vtk), 1 .vtk.series index'
check "run vessel: no surface files without fluid, and it says so" stderr_has 'has no fluid .*writes no surface files'
check "run vessel: only the mesh files" [ "$(ls "$out/vessel-vtk" | tr '\n' ' ')" = 'mesh_vessel.vtk.series mesh_vessel_000000.vtk mesh_vessel_000010.vtk ' ]

# An adaptive run to an end time lands exactly on it: the last row's time + dt is the end.
expect "run --time (adaptive)" 0 run "$small" --time 0.004 --stats "$out/time.csv" --threads 2 --quiet
check "run --time lands on the end time" awk -F, 'END { d = $2 + $3 - 0.004; if (d < -1e-15 || d > 1e-15) exit 1 }' "$out/time.csv"
check "run --time takes more than one step" [ "$(lines "$out/time.csv")" -gt 3 ]

# A fixed-dt run: 10 steps of 0.0002 s and one of 0.0001 s to reach 0.0021 s.
expect "run fixed dt" 0 run "$fixed" --stats "$out/fixed.csv" --quiet
check "run fixed dt: 11 steps" [ "$(lines "$out/fixed.csv")" = 12 ]
check "run fixed dt: ends on end_time" awk -F, 'END { d = $2 + $3 - 0.0021; if (d < -1e-12 || d > 1e-12) exit 1 }' "$out/fixed.csv"

# Outputs by simulated time: the run lands a step on each k * DT, whatever the adaptive step is.
# A dump after step N is at the time of the statistics row N + 1 (rows give the time a step starts).
dump_times() { # DIR CSV: the simulated time of each dump in DIR, from its step number and the CSV
	for f in "$1"/particles_*.vtk; do
		n=$(basename "$f" .vtk | sed 's/^particles_0*//')
		awk -F, -v n="${n:-0}" 'NR > 1 && $1 == n { print $2; found = 1 } END { if (!found) print "end" }' "$2"
	done
}
expect "run --dump-dt (adaptive)" 0 run "$small" --dump-dt 0.002 --out "$out/ddt" --stats "$out/ddt.csv" --quiet
check "run --dump-dt: 6 dumps for 0.01 s" [ "$(ls "$out/ddt" | grep -c '^particles_')" = 6 ]
on_grid() { awk -v dt="$2" '$1 != "end" { k = $1 / dt; d = k - int(k + 0.5); if (d < -1e-9 || d > 1e-9) bad = 1 } END { exit bad }' "$1"; }
dump_times "$out/ddt" "$out/ddt.csv" >"$out/ddt.times"
check "run --dump-dt: each dump at k * 0.002 s" on_grid "$out/ddt.times" 0.002
check "run --dump-dt: the steps are adaptive, not one per dump" [ "$(lines "$out/ddt.csv")" -gt 7 ]
# Fixed dt 0.0002 s and dumps every 0.0005 s: the step that would pass each dump time is shortened
# (two steps and a half per dump), 12 steps to 0.002 s and one of 0.0001 s to the end at 0.0021 s.
expect "run --dump-dt (fixed dt)" 0 run "$fixed" --dump-dt 0.0005 --out "$out/fdt" --stats "$out/fdt.csv" --quiet
check "run --dump-dt fixed: 13 steps" [ "$(lines "$out/fdt.csv")" = 14 ]
check "run --dump-dt fixed: 6 dumps (0 to 2 ms and the end)" [ "$(ls "$out/fdt" | grep -c '^particles_')" = 6 ]
dump_times "$out/fdt" "$out/fdt.csv" >"$out/fdt.times"
check "run --dump-dt fixed: each dump at k * 0.0005 s" on_grid "$out/fdt.times" 0.0005
expect "run --surface-dt" 0 run "$small" --time 0.004 --surface-dt 0.002 --out "$out/sdt" --quiet
check "run --surface-dt: 3 meshes" [ "$(ls "$out/sdt" | grep -c '^surface_.*\.ply$')" = 3 ]
expect "run: --dump-every with --dump-dt" 2 run "$small" --dump-every 2 --dump-dt 0.001
check "run: --dump-every with --dump-dt is explained" stderr_has 'cannot be used together'
expect "run: --snapshot-every with --snapshot-dt" 2 run "$small" --snapshot-every 2 --snapshot-dt 0.001
expect "run: --dump-dt 0" 2 run "$small" --dump-dt 0
expect "run: --surface-dt abc" 2 run "$small" --surface-dt abc
expect "run: --fps 0" 2 run "$small" --fps 0
expect "run: --movie with an empty path" 2 run "$small" --movie ''

# tools/plot_stats.py (matplotlib, optional): only where it is installed; PYTHON picks the interpreter.
py=${PYTHON:-python3}
plot_stats=$(cd "$(dirname "$0")/.." && pwd)/tools/plot_stats.py
if "$py" -c 'import matplotlib' >/dev/null 2>&1; then
	"$py" "$plot_stats" "$out/ddt.csv" -o "$out/ddt.png" >"$out/stdout" 2>"$out/stderr"
	check "plot_stats: exit status 0" [ $? = 0 ]
	check "plot_stats: a PNG" [ "$(od -An -tx1 -N8 "$out/ddt.png" | tr -d ' ')" = 89504e470d0a1a0a ]
	printf 'step,time\n0,0\n' >"$out/short.csv"
	"$py" "$plot_stats" "$out/short.csv" -o "$out/short.png" >"$out/stdout" 2>"$out/stderr"
	check "plot_stats: a CSV without the columns fails" [ $? = 1 ]
	check "plot_stats: the missing columns are named" stderr_has 'no column dt, particles, e_kin'
else
	echo "cli_test: matplotlib not found by $py, tools/plot_stats.py was not run"
fi

# Progress when stderr is not a terminal: a plain line every HEMOSPH_PROGRESS_INTERVAL seconds of
# wall time (0: after every step), none with --quiet.
line_re='^hemosph: t = [0-9.e+-]* s of 0.0021 s, [0-9]* steps, [0-9.]* steps/s, ETA [0-9.?]* s$'
HEMOSPH_PROGRESS_INTERVAL=0 expect "run: progress lines" 0 run "$fixed"
check "run: one progress line per step (interval 0)" [ "$(grep -c '^hemosph: t = ' "$out/stderr")" = 11 ]
check "run: progress line format" grep -q "$line_re" "$out/stderr"
check "run: only progress lines and no bar on stderr" [ "$(grep -vc "$line_re" "$out/stderr")" = 0 ]
check "run: last progress line at the end time" grep -q '^hemosph: t = 0.0021 s of 0.0021 s, 11 steps, .*, ETA 0.0 s$' "$out/stderr"
HEMOSPH_PROGRESS_INTERVAL=0 expect "run --steps: progress lines" 0 run "$small" --steps 3
check "run --steps: progress line counts steps" grep -q '^hemosph: t = [0-9.e+-]* s, 3 of 3 steps, [0-9.]* steps/s, ETA [0-9.?]* s$' "$out/stderr"
HEMOSPH_PROGRESS_INTERVAL=0 expect "run --quiet: no progress" 0 run "$fixed" --quiet
check "run --quiet: nothing on stderr" [ ! -s "$out/stderr" ]
HEMOSPH_PROGRESS_INTERVAL=1000 expect "run: long interval" 0 run "$fixed"
check "run: no progress line before the interval" [ ! -s "$out/stderr" ]
HEMOSPH_PROGRESS_INTERVAL=soon expect "run: bad HEMOSPH_PROGRESS_INTERVAL" 2 run "$fixed"
check "run: bad HEMOSPH_PROGRESS_INTERVAL is named" stderr_has 'HEMOSPH_PROGRESS_INTERVAL'
unset HEMOSPH_PROGRESS_INTERVAL # an assignment before a shell function may outlive the call

# --- bad usage and bad input: exit 2 ---------------------------------------------------------
expect "no arguments" 2
expect "unknown command" 2 frobnicate
expect "unknown top-level option" 2 --frobnicate
expect "run: unknown option" 2 run "$small" --bogus
check "run: unknown option is named" stderr_has "--bogus"
expect "run: missing scene" 2 run --steps 3
expect "run: --steps abc" 2 run "$small" --steps abc
check "run: --steps abc is explained" stderr_has "--steps"
expect "run: --steps 1.5" 2 run "$small" --steps 1.5
expect "run: --steps -3" 2 run "$small" --steps -3
expect "run: --steps without value" 2 run "$small" --steps
expect "run: --time and --steps" 2 run "$small" --time 1 --steps 3
expect "run: --time abc" 2 run "$small" --time abc
expect "run: --time 0" 2 run "$small" --time 0
expect "run: --time nan" 2 run "$small" --time nan
expect "run: --dump-every 0" 2 run "$small" --steps 1 --dump-every 0
expect "run: --dump-every -3" 2 run "$small" --steps 1 --dump-every -3
expect "run: --dump-every abc" 2 run "$small" --steps 1 --dump-every abc
expect "run: --threads -1" 2 run "$small" --steps 1 --threads -1
expect "run: --threads 5000" 2 run "$small" --steps 1 --threads 5000
expect "run: two scenes" 2 run "$small" "$small"
expect "run: missing scene file" 2 run "$out/no-such-scene.ini" --steps 1
check "run: missing scene file is named" stderr_has "no-such-scene.ini"
expect "info: missing scene file" 2 info "$out/no-such-scene.ini"
expect "info: no scene" 2 info
expect "bench: bad size" 2 bench --sizes 100,abc
expect "bench: zero threads" 2 bench --threads 0

# A malformed scene: the message names the file and the line.
bad=$out/bad.ini
printf '[simulation]\nend_time = 1\n[fluid]\nstiffness = abc\n' >"$bad"
expect "run: malformed scene" 2 run "$bad" --steps 1
check "malformed scene: file and line named" stderr_has "bad.ini:4"
expect "info: malformed scene" 2 info "$bad"
check "info malformed scene: file and line named" stderr_has "bad.ini:4"

# A scene that creates nothing (no block, mesh, emitter or plugin) is refused like a bad scene.
empty=$out/empty.ini
printf '[simulation]\nend_time = 0.1\n[fluid]\nspacing = 0.01\n' >"$empty"
expect "run: a scene that creates nothing" 2 run "$empty" --steps 1
check "run: the empty scene is named and explained" stderr_has "^hemosph: $empty: the scene creates nothing: "
expect "info: a scene that creates nothing" 2 info "$empty"
check "info: the empty scene is named and explained" stderr_has "empty.ini: the scene creates nothing"

# --- runtime failures: exit 1 ----------------------------------------------------------------
: >"$out/plain-file"
expect "run: output directory cannot be made" 1 run "$small" --steps 1 --dump-every 1 --out "$out/plain-file/sub"
check "run: output directory failure names it" stderr_has "plain-file/sub"
expect "run: statistics cannot be written" 1 run "$small" --steps 1 --stats "$out"
# A fixed step far too long for a stiff fluid blows up: HSPH_ERROR_UNSTABLE is a runtime failure.
boom=$out/boom.ini
sed -e 's/^dt = auto/dt = 0.01/' -e 's/^stiffness = 1000$/stiffness = 1000000/' "$small" >"$boom"
expect "run: unstable simulation" 1 run "$boom" --steps 20 --quiet
check "run: unstable simulation is explained" stderr_has "unstable"
if [ -w /dev/full ]; then
	expect "run: statistics on a full disk" 1 run "$small" --steps 200 --stats /dev/full --quiet
fi

# --- bench -----------------------------------------------------------------------------------
# Every section but realtime (its own tests are below; at its defaults it takes minutes).
expect "bench small" 0 bench --section dam,surface,fem,scene,render --sizes 250 --threads 1,2 --steps 3 --warmup 2 \
	--csv "$out/bench.csv"
check "bench: csv has header + 4 rows (2 thread counts x tension on, off)" [ "$(lines "$out/bench.csv")" = 5 ]
check "bench: csv rows say their tension" [ "$(tail -n +2 "$out/bench.csv" | cut -d, -f2,3 | tr '\n' ' ')" = "1,on 1,off 2,on 2,off " ]
# --steps and --warmup reach the fem and scene sections too (3 steps after 2: the headers say so).
check "bench: the FEM section takes --steps" stdout_has 'One core, 3 steps after'
check "bench: the scene section takes --steps" stdout_has ': 3 steps after 2 warm-up steps'
check "bench: table has the columns" stdout_has 'ns/p-step'
# The FEM section times the three rotation modes (it was tests/test_fem.c's rotation_modes case).
check "bench: FEM table has the none mode" grep -Eq '^ *576 +none ' "$out/stdout"
expect "bench --tension off" 0 bench --section dam --sizes 250 --threads 1 --steps 3 --warmup 2 --tension off \
	--csv "$out/bench-off.csv"
check "bench --tension off: its row fills the columns" awk -F, 'NR == 2 { if ($3 != "off" || $4 != 3 || !($5 > 0) || NF != 15) exit 1 } END { if (NR != 2) exit 1 }' "$out/bench-off.csv"

# --- bench: the real-time table (issues 19 and 20) -------------------------------------------
expect "bench --help" 0 bench --help
for section in dam surface fem scene render realtime; do
	check "bench --help lists the $section section" grep -Eq "^ +$section  " "$out/stdout"
done
for option in --section --solver --sim-time --sim-warmup --scenes --realtime-csv; do
	check "bench --help lists $option" stdout_has "$option"
done
expect "bench: --solver bogus" 2 bench --solver bogus
expect "bench: --section bogus" 2 bench --section dam,bogus
check "bench: the unknown section is named" stderr_has "bogus"
expect "bench: --sim-time 0" 2 bench --section realtime --sim-time 0
expect "bench: --realtime-csv without its section" 2 bench --section dam --realtime-csv "$out/rt-no.csv"
expect "bench: --csv without the dam section" 2 bench --section realtime --csv "$out/dam-no.csv"
expect "bench realtime: malformed scene" 2 bench --section realtime --scenes "$bad" --threads 1
check "bench realtime: the malformed scene's own line is named" stderr_has "bad.ini:4"

# The 512-particle dam break of $small, both solvers, 1 and 2 threads: 0.02 s timed after 0.002 s,
# one whole 60 Hz frame and a part of one.
expect "bench realtime" 0 bench --section realtime --scenes "$small" --solver both --threads 1,2 --sim-time 0.02 \
	--sim-warmup 0.002 --realtime-csv "$out/rt.csv"
check "bench realtime: no other section ran" sh -c "! grep -q 'ns/p-step' '$out/stdout'"
check "bench realtime: the header names the CPU" grep -Eq '^real time \(issues 19 and 20\) on .+ \(' "$out/stdout"
# Table 1 rows have 19 fields, table 2 rows 16.
rt1() { awk '$1 == "small" && NF == 19' "$out/stdout"; }
rt2() { awk '$1 == "small" && NF == 16' "$out/stdout"; }
check "bench realtime: 4 rows in the real-time table" [ "$(rt1 | wc -l | tr -d ' ')" = 4 ]
check "bench realtime: 4 rows in the step and frame table" [ "$(rt2 | wc -l | tr -d ' ')" = 4 ]
check "bench realtime: wcsph and dfsph on 1 and 2 threads" [ "$(rt1 | awk '{ printf "%s%s ", $2, $3 }')" = "wcsph1 wcsph2 dfsph1 dfsph2 " ]
# rtf = simulated / wall (0.02 s), = mean dt / ms per step, and steps x step_ms = wall_s, to the
# printed digits; the phases of hsph_step_stats add up to the library's step, within the bench's.
rt_consistent() {
	rt1 | awk '{ steps = $5; wall = $6; rtf = $7; dt = $8 * 1e-6; ms = $12
		phases = $13 + $14 + $15 + $16 + $17 + $18
		if (steps < 1 || wall <= 0 || rtf <= 0 || ms <= 0) exit 1
		if (rtf * wall / 0.02 < 0.999 || rtf * wall / 0.02 > 1.001) exit 1
		if (rtf * ms * 1e-3 / dt < 0.995 || rtf * ms * 1e-3 / dt > 1.005) exit 1
		if (steps * ms * 1e-3 / wall < 0.995 || steps * ms * 1e-3 / wall > 1.005) exit 1
		if (phases > ms * 1.001 + 0.0005 || phases < 0.3 * ms) exit 1 }'
}
check "bench realtime: rtf = sim / wall = dt / step_ms" rt_consistent
check "bench realtime: 512 particles in every row" sh -c "[ \"\$(awk '\$1 == \"small\" && NF == 19 && \$4 != 512' '$out/stdout')\" = '' ]"
rt_iterations() {
	rt1 | awk '$2 == "wcsph" && ($9 != 0 || $10 != 0 || $11 != 0) { exit 1 }
		$2 == "dfsph" && ($9 <= 0 || $10 <= 0) { exit 1 }'
}
check "bench realtime: iterations only with dfsph" rt_iterations
# The results are bitwise the same on any thread count: the same steps on 1 and 2 threads.
check "bench realtime: same steps on 1 and 2 threads" sh -c "[ \"\$(awk '\$1 == \"small\" && NF == 19 { print \$2, \$5 }' '$out/stdout' | sort -u | wc -l)\" = 2 ]"
rt_spread() {
	rt2 | awk '{ p50 = $5; p99 = $6; mx = $7; ratio = $8
		if (!(p50 > 0 && p50 <= p99 && p99 <= mx)) exit 1
		if (ratio < p99 / p50 * 0.999 - 0.006 || ratio > p99 / p50 * 1.001 + 0.006) exit 1
		if ((ratio <= 2.0) != ($9 == "yes")) exit 1
		if ($10 != 1 || $11 != $12 || $12 != $13 || $13 != $14) exit 1
		if ($15 != ($14 > 1000 / 60)) exit 1
		if (!($16 == "yes" || $16 == "slow")) exit 1
		if (($16 == "slow") != ($11 > 1000 / 60)) exit 1 }'
}
check "bench realtime: percentiles, one whole frame, frames over budget" rt_spread
# The whole frame is part of the timed steps (5/6 of the 0.02 s).
rt_frame_in_wall() {
	awk '$1 == "small" && NF == 19 { wall[$2 $3] = $6 }
		$1 == "small" && NF == 16 { if (!($11 > 0 && $11 < wall[$2 $3] * 1000)) exit 1 }' "$out/stdout"
}
check "bench realtime: the frame is part of the wall time" rt_frame_in_wall
# The CPU-time table (9 fields): ordered percentiles, the ratio's verdict, and on 1 thread the CPU
# time of a step no more than its wall time (the median of each; 5 % and 20 us for the clocks' reads).
rt3() { awk '$1 == "small" && NF == 9' "$out/stdout"; }
rt_cpu() {
	[ "$(rt3 | wc -l | tr -d ' ')" = 4 ] || return 1
	awk '$1 == "small" && NF == 16 && $3 == 1 { wall[$2] = $5 }
		$1 == "small" && NF == 9 { p50 = $5; p99 = $6; mx = $7
			if (!(p50 > 0 && p50 <= p99 && p99 <= mx)) exit 1
			if (($8 <= 2.0) != ($9 == "yes")) exit 1
			if ($3 == 1 && p50 > wall[$2] * 1.05 + 0.02) exit 1 }' "$out/stdout"
}
check "bench realtime: CPU time per step, 4 rows, no more than the wall time on 1 thread" rt_cpu
check "bench realtime: csv has header + 4 rows" [ "$(lines "$out/rt.csv")" = 5 ]
check "bench realtime: csv header" [ "$(head -n 1 "$out/rt.csv" | cut -d, -f1-9)" = "scene,solver,threads,status,particles,steps,sim_s,wall_s,rtf" ]
check "bench realtime: csv rows are ok with 34 fields" awk -F, 'NR > 1 && ($4 != "ok" || NF != 34) { exit 1 }' "$out/rt.csv"
check "bench realtime: csv sim_s is the --sim-time" awk -F, 'NR > 1 && ($7 < 0.0199999 || $7 > 0.0200001) { exit 1 }' "$out/rt.csv"

# dfsph on vessel_flow's tissue mesh (refused until the ninth session; now measured): a row in each of
# the three tables. (A refused solver is a row that says so: the plugin-ABI case below.)
expect "bench realtime: vessel_flow with dfsph" 0 bench --section realtime --scenes "$scenes/vessel_flow.ini" \
	--solver dfsph --threads 1 --sim-time 0.001 --sim-warmup 0
rt_dfsph_row() {
	awk '$1 == "vessel_flow" && $2 == "dfsph" && $3 == 1 {
		if (NF != 19 && NF != 16 && NF != 9) exit 1
		n++ } END { if (n != 3) exit 1 }' "$out/stdout"
}
check "bench realtime: the dfsph rows of vessel_flow are measured" rt_dfsph_row
# A world the scene cannot build is a failed row: the table goes on, the exit status says so.
printf '[simulation]\nend_time = 1\n\n[domain]\nmax = 0.1 0.1 0.1\n\n[block b]\nmin = 0.2 0 0\nmax = 0.3 0.05 0.05\n' >"$out/outside.ini"
expect "bench realtime: a scene that cannot be built" 1 bench --section realtime --scenes "$out/outside.ini,$small" \
	--solver wcsph --threads 1 --sim-time 0.002 --sim-warmup 0
check "bench realtime: the failed row names the file and line" grep -Eq '^outside +wcsph +1 failed: .*outside.ini:7:' "$out/stdout"
check "bench realtime: the row after the failed one is measured" [ "$(rt1 | wc -l | tr -d ' ')" = 1 ]
# Always refused: a plugin built for another plugin ABI (tests/plugins/wrong_abi.c, built by make check).
wrong_abi=$(dirname "$cli")/../test-plugins/wrong_abi.so
if [ -f "$wrong_abi" ]; then
	sed -n '/^\[render\]/q;p' "$small" >"$out/refused.ini"
	printf '[plugin old]\npath = %s\n' "$wrong_abi" >>"$out/refused.ini"
	expect "bench realtime: a refused scene" 0 bench --section realtime --scenes "$out/refused.ini,$small" \
		--solver wcsph --threads 1 --sim-time 0.002 --sim-warmup 0 --realtime-csv "$out/rt-refused.csv"
	check "bench realtime: the refused row has the library's message" grep -Eq '^refused +wcsph +1 unsupported: .*plugin ABI' "$out/stdout"
	check "bench realtime: the rows after it are measured" [ "$(rt1 | wc -l | tr -d ' ')" = 1 ]
	check "bench realtime: the refused row in the csv" grep -q '^refused,wcsph,1,unsupported,.*plugin ABI' "$out/rt-refused.csv"
fi

# --- render (only when the tool was built with OSMesa) --------------------------------------
run render "$out/none.vtk" -o "$out/x.ppm"
if stderr_has "not available"; then
	expect "render: unavailable is explained" 1 render "$out/none.vtk" -o "$out/x.ppm"
	check "render: says how to install OSMesa" stderr_has "libosmesa6-dev"
else
	printf '[render]\nwidth = 64\nheight = 48\n' >>"$small"
	# The width and height of a PNG: bytes 16 to 23 (IHDR), big-endian.
	png_size() { od -An -tu1 -j16 -N8 "$1" | awk '{ print $1 * 16777216 + $2 * 65536 + $3 * 256 + $4, $5 * 16777216 + $6 * 65536 + $7 * 256 + $8 }'; }
	is_png() { [ "$(od -An -tx1 -N8 "$1" | tr -d ' ')" = 89504e470d0a1a0a ]; }
	expect "run --snapshot-every" 0 run "$small" --steps 4 --snapshot-every 2 --dump-every 4 --out "$out/pics" --quiet
	check "run: snapshots at steps 0, 2, 4" [ -f "$out/pics/frame_000000.png" ] && [ -f "$out/pics/frame_000002.png" ] && [ -f "$out/pics/frame_000004.png" ]
	check "run: snapshots are PNG by default" is_png "$out/pics/frame_000004.png"
	check "run: snapshot is 64 x 48" [ "$(png_size "$out/pics/frame_000004.png")" = "64 48" ]
	expect "render a dump as PNG" 0 render "$out/pics/particles_000004.vtp" -o "$out/pics/again.png" --scene "$small"
	check "render: same PNG as the run's snapshot (same fixed colour scale)" cmp -s "$out/pics/again.png" "$out/pics/frame_000004.png"
	expect "run --snapshot-format ppm" 0 run "$small" --steps 4 --snapshot-every 2 --dump-every 4 --snapshot-format ppm --out "$out/ppm"
	check "run: the summary states the fixed colour scale" stdout_has 'speed colours 0 to [0-9.]* m/s in every one: free fall across the domain'
	check "run: PPM snapshots on request" [ -f "$out/ppm/frame_000002.ppm" ] && [ ! -f "$out/ppm/frame_000002.png" ]
	check "run: snapshot is a 64x48 P6" [ "$(head -c 13 "$out/ppm/frame_000004.ppm" | tr '\n' ' ')" = "P6 64 48 255 " ]
	check "run: snapshot size" [ "$(wc -c <"$out/ppm/frame_000004.ppm" | tr -d ' ')" = $((13 + 3 * 64 * 48)) ]
	expect "render a dump as PPM" 0 render "$out/ppm/particles_000004.vtp" -o "$out/ppm/again.ppm" --scene "$small"
	check "render: same PPM as the run's snapshot" cmp -s "$out/ppm/again.ppm" "$out/ppm/frame_000004.ppm"
	expect "render: a picture neither .png nor .ppm" 2 render "$out/pics/particles_000004.vtp" -o "$out/pics/x.jpg"
	check "render: the bad name is explained" stderr_has 'must end in .png or .ppm'
	expect "render --speed-max" 0 render "$out/pics/particles_000004.vtp" -o "$out/pics/fast.png" --scene "$small" --speed-max 50
	differs() { ! cmp -s "$1" "$2"; }
	check "render: another scale, another picture" differs "$out/pics/fast.png" "$out/pics/frame_000004.png"
	expect "render: bad --speed-max" 2 render "$out/pics/particles_000004.vtp" -o "$out/pics/x.png" --speed-max 0
	expect "run: bad --snapshot-format" 2 run "$small" --snapshot-format gif
	# --fps alone: a picture every 1/fps s of simulated time (0.01 s at 500 fps: 6 pictures).
	expect "run --fps" 0 run "$small" --fps 500 --out "$out/fps" --quiet
	check "run --fps 500: pictures at t = 0, 2, 4, 6, 8, 10 ms" [ "$(ls "$out/fps" | grep -c '^frame_.*\.png$')" = 6 ]
	# --movie: ffmpeg when it is on PATH, else the command that makes the movie.
	env PATH=/nonexistent "$cli" run "$small" --fps 500 --movie "$out/movie/m.mp4" --out "$out/nompeg" --quiet \
		>"$out/stdout" 2>"$out/stderr" </dev/null
	check "run --movie without ffmpeg: exit status 0" [ $? = 0 ]
	check "run --movie without ffmpeg: says the command" stderr_has "ffmpeg -framerate 500 -pattern_type glob -i '$out/nompeg/frame_\*.png'"
	check "run --movie without ffmpeg: no movie" [ ! -e "$out/movie/m.mp4" ]
	if command -v ffmpeg >/dev/null 2>&1; then
		expect "run --movie with ffmpeg" 0 run "$small" --fps 500 --movie "$out/movie/m.mp4" --out "$out/mpeg" --quiet
		check "run --movie: the movie is there" [ -s "$out/movie/m.mp4" ]
	else
		echo "cli_test: ffmpeg not on PATH, the --movie run with ffmpeg was skipped"
	fi
	# Tissue meshes and free surfaces from files: the picture has the tissue's pink (mesh) or blood
	# red (surface) pixels. Counted in a 64 x 48 PPM (13 header bytes).
	count_px() { # FILE pink|red
		tail -c $((3 * 64 * 48)) "$1" | od -An -v -tu1 | tr -s ' ' '\n' | grep -v '^$' | awk -v want="$2" '
			{ v[n % 3] = $1; n++; if (n % 3 == 0) { r = v[0]; g = v[1]; b = v[2]; d = g - b; if (d < 0) d = -d
				if (want == "pink" && r > 90 && g > 50 && r > g + 15 && d < 25) c++
				if (want == "red" && r > 60 && g < 25 && b < 25) c++ } }
			END { print c + 0 }'
	}
	expect "run vessel: mesh dumps (legacy, which render reads)" 0 run "$scenes/vessel.ini" --steps 2 --dump-every 2 --dump-format vtk --out "$out/rmesh" --quiet
	expect "run: a surface to draw" 0 run "$small" --steps 2 --surface-every 2 --out "$out/rsurf" --quiet
	expect "render a tissue mesh" 0 render "$out/rmesh/mesh_vessel_000002.vtk" -o "$out/rmesh/m.ppm" --width 64 --height 48
	check "render: the mesh is drawn (pink pixels)" [ "$(count_px "$out/rmesh/m.ppm" pink)" -gt 20 ]
	expect "render a free surface" 0 render "$out/rsurf/surface_000002.ply" -o "$out/rsurf/s.ppm" --width 64 --height 48
	check "render: the surface is drawn (red pixels)" [ "$(count_px "$out/rsurf/s.ppm" red)" -gt 20 ]
	check "render: no tissue without a mesh" [ "$(count_px "$out/rsurf/s.ppm" pink)" = 0 ]
	expect "render --scene alone: the scene's meshes" 0 render --scene "$scenes/vessel_flow.ini" -o "$out/rmesh/scene.ppm" --width 64 --height 48
	check "render --scene: the scene's mesh is drawn" [ "$(count_px "$out/rmesh/scene.ppm" pink)" -gt 20 ]
	expect "render: particles, surface and mesh together" 0 render "$out/pics/particles_000004.vtp" \
		"$out/rsurf/surface_000002.ply" "$out/rmesh/mesh_vessel_000002.vtk" -o "$out/rmesh/all.png"
	expect "render: two particle dumps" 2 render "$out/pics/particles_000004.vtp" "$out/pics/particles_000000.vtp" -o "$out/x.png"
	check "render: two particle dumps is explained" stderr_has 'more than one particle dump'
	expect "render: a file it does not draw" 2 render "$out/rmesh/m.ppm" -o "$out/x.png"
	check "render: the kinds it draws are named" stderr_has 'free surfaces: .ply'
	expect "render: a missing surface file" 2 render "$out/pics/particles_000004.vtp" "$out/pics/particles_000004.vtk.ply" -o "$out/x.png"
	expect "render: missing dump" 2 render "$out/pics/nothing.vtk" -o "$out/pics/n.ppm"
	check "render: missing dump is named" stderr_has "nothing.vtk"
	expect "render: no output" 2 render "$out/pics/particles_000004.vtp"
	expect "render: bad width" 2 render "$out/pics/particles_000004.vtp" -o "$out/n.ppm" --width 3
	expect "run --snapshot-every, legacy dumps" 0 run "$small" --steps 4 --snapshot-every 4 --dump-every 4 --dump-format vtk --out "$out/pics-vtk" --quiet
	expect "render a legacy dump" 0 render "$out/pics-vtk/particles_000004.vtk" -o "$out/pics-vtk/again.png" --scene "$small"
	check "render: a legacy dump gives the same picture" cmp -s "$out/pics-vtk/again.png" "$out/pics/frame_000004.png"
	expect "render an XML mesh dump" 0 render "$out/vessel/mesh_vessel_000010.vtu" -o "$out/pics/m.ppm" --width 64 --height 48
	check "render: the XML mesh is drawn (pink pixels)" [ "$(count_px "$out/pics/m.ppm" pink)" -gt 20 ]
fi

# --- run: free surface -----------------------------------------------------------------------
expect "run --surface-every" 0 run "$small" --steps 10 --surface-every 5 --out "$out/surf"
check "run: summary counts the meshes" stdout_has '3 surface meshes (.ply)'
check "run: surface meshes at steps 0, 5, 10" [ "$(ls "$out/surf" | tr '\n' ' ')" = 'surface_000000.ply surface_000005.ply surface_000010.ply ' ]
ply=$out/surf/surface_000010.ply
check "surface: PLY magic and format" [ "$(head -n 2 "$ply" | tr '\n' ' ')" = 'ply format binary_little_endian 1.0 ' ]
ply_header() { LC_ALL=C awk '{ print } /^end_header$/ { exit }' "$ply"; }
check "surface: vertex properties" [ "$(ply_header | grep '^property float' | tr '\n' ' ')" = 'property float x property float y property float z property float nx property float ny property float nz ' ]
ply_has_faces() { ply_header | grep -qx 'property list uchar uint vertex_indices'; }
check "surface: face list" ply_has_faces
vertices=$(ply_header | sed -n 's/^element vertex \([0-9][0-9]*\)$/\1/p')
faces=$(ply_header | sed -n 's/^element face \([0-9][0-9]*\)$/\1/p')
check "surface: a mesh of some hundred triangles" [ "${faces:-0}" -gt 100 ]
# 24 bytes per vertex (6 floats), 13 per triangle (a count byte, 3 uint indices).
check "surface: file size matches the header" [ "$(wc -c <"$ply" | tr -d ' ')" = $(($(ply_header | wc -c) + 24 * ${vertices:-0} + 13 * ${faces:-0})) ]
expect "run: --surface-every 0" 2 run "$small" --steps 1 --surface-every 0
expect "bench: surface extraction" 0 bench --section dam,surface,fem,scene,render --sizes 250 --threads 1 --steps 2 \
	--warmup 1
check "bench: surface table" stdout_has 'vertices'

# --- dumps read by a third-party reader (VTK's or meshio's Python bindings) ---------------------
# tests/read_outputs.py checks the indexes, point counts, arrays and times against the statistics.
# Debian's python3 has the packages; a python3 first on PATH (pyenv, a venv) may not.
read_outputs=$(cd "$(dirname "$0")" && pwd)/read_outputs.py
readers=""
for py in /usr/bin/python3 python3; do
	command -v "$py" >/dev/null 2>&1 || continue
	for r in vtk meshio; do
		case " $readers " in *" $r "*) continue ;; esac
		if "$py" -c "import $r" >/dev/null 2>&1; then
			readers="$readers $r"
			eval "py_$r=\$py"
		fi
	done
done
if [ -z "$readers" ]; then
	echo "cli_test: skipped the third-party reader checks: install python3-vtk9 or python3-meshio (Debian)"
else
	expect "run for the readers" 0 run "$small" --steps 30 --dump-every 7 --out "$out/readers" --stats "$out/readers.csv"
	end_particles=$(sed -n 's/.*; \([0-9][0-9]*\) particles at the end.*/\1/p' "$out/stdout")
	expect "run --dump-format vtu for the readers" 0 run "$small" --steps 12 --dump-every 6 --dump-format vtu --out "$out/readers-vtu" --stats "$out/readers-vtu.csv" --quiet
	check "run --dump-format vtu: particle .vtu files" [ "$(ls "$out/readers-vtu" | tr '\n' ' ')" = 'particles.pvd particles_000000.vtu particles_000006.vtu particles_000012.vtu ' ]
	run render "$out/readers-vtu/particles_000012.vtu" -o "$out/readers-vtu.ppm" --width 32 --height 24
	if ! stderr_has "not available"; then
		expect "render reads a .vtu particle file" 0 render "$out/readers-vtu/particles_000012.vtu" -o "$out/readers-vtu.ppm" --width 32 --height 24
	fi
	expect "run vessel for the readers" 0 run "$scenes/vessel.ini" --steps 20 --dump-every 10 --out "$out/readers-mesh" --stats "$out/readers-mesh.csv" --quiet
	expect "run vessel, legacy, for the readers" 0 run "$scenes/vessel.ini" --steps 10 --dump-every 5 --dump-format vtk --out "$out/readers-mesh-vtk" --stats "$out/readers-mesh-vtk.csv" --quiet
	for r in $readers; do
		eval "py=\$py_$r"
		check "$r reads the particle dumps" "$py" "$read_outputs" "$out/readers" "$out/readers.csv" --reader "$r" --end-particles "${end_particles:-0}"
		check "$r reads the mesh dumps" "$py" "$read_outputs" "$out/readers-mesh" "$out/readers-mesh.csv" --reader "$r" --meshes vessel --no-particles
		check "$r reads the particle dumps as .vtu" "$py" "$read_outputs" "$out/readers-vtu" "$out/readers-vtu.csv" --reader "$r" --format vtu --end-particles 512
		check "$r reads the legacy mesh dumps" "$py" "$read_outputs" "$out/readers-mesh-vtk" "$out/readers-mesh-vtk.csv" --reader "$r" --meshes vessel --no-particles --format vtk
	done
	case " $readers " in
	*" vtk "*) check "vtk reads the legacy particle dumps" "$py_vtk" "$read_outputs" "$out/legacy" "$out/legacy.csv" --reader vtk --format vtk --end-particles 512 ;;
	esac
	case " $readers " in *" vtk "*) ;; *) echo "cli_test: the .vtp particle files were checked by index only: meshio has no PolyData reader (python3-vtk9 reads them; meshio read the .vtu ones)" ;; esac
fi

echo "cli_test: $passed checks passed"
if [ "$failed" -ne 0 ]; then
	echo "cli_test: $failed checks FAILED" >&2
	exit 1
fi
exit 0
