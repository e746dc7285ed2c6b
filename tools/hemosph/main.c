// hemosph: command line front end of the library (run a scene, describe it, time the solver).
#define _POSIX_C_SOURCE 200809L

#include <stdio.h>
#include <string.h>

#include "cli.h"

static const char usage_run[] =
    "  hemosph run SCENE [--time T | --steps N] [--threads N] [--out DIR] [--stats FILE.csv]\n"
    "                    [--dump-every K | --dump-dt S] [--dump-format vtp|vtu|vtk]\n"
    "                    [--snapshot-every K | --snapshot-dt S] [--surface-every K | --surface-dt S]\n"
    "                    [--snapshot-format png|ppm] [--fps N] [--movie FILE.mp4] [--overwrite] [--quiet]\n"
    "      Simulate a scene file. Steps have the scene's fixed dt, or are adaptive (dt = auto); a run\n"
    "      to an end time lands exactly on it.\n"
    "      --time T        simulated seconds to run to (default: the scene's end_time)\n"
    "      --steps N       take exactly N steps instead (not with --time)\n"
    "      --threads N     worker threads (0 = OpenMP's default)\n"
    "      --out DIR       directory of the dumps and pictures, created if needed (default: out); one\n"
    "                      holding an earlier run's numbered files or indexes is refused\n"
    "      --overwrite     remove exactly those files of an earlier run from DIR first\n"
    "      --stats FILE    one CSV row of statistics per step\n"
    "      --dump-every K  write DIR/particles_NNNNNN.vtp (NNNNNN = step) and DIR/mesh_NAME_NNNNNN.vtu\n"
    "                      for each tissue mesh at step 0, every K steps and at the end, each series\n"
    "                      listed with its simulated times in DIR/particles.pvd, DIR/mesh_NAME.pvd\n"
    "                      (a scene with no block, emitter or plugin writes no particle files)\n"
    "      --dump-format F vtp (default): XML VTK as above; vtu: the same, with the particles as\n"
    "                      particles_NNNNNN.vtu (vertex cells, which meshio reads); vtk: legacy VTK\n"
    "                      .vtk files, indexed by DIR/particles.vtk.series, DIR/mesh_NAME.vtk.series\n"
    "      --snapshot-every K  render DIR/frame_NNNNNN.png (OSMesa or EGL; the scene's [render] section) at\n"
    "                      step 0, every K steps and at the end\n"
    "      --surface-every K  write the free surface as DIR/surface_NNNNNN.ply (binary PLY) at\n"
    "                      step 0, every K steps and at the end\n"
    "      --dump-dt S, --snapshot-dt S, --surface-dt S  the same every S seconds of simulated time\n"
    "                      instead: the run lands a step on each t = k S (adaptive steps exactly,\n"
    "                      fixed ones up to rounding), so the outputs are evenly spaced in time\n"
    "      --snapshot-format png|ppm  the pictures' format (default png)\n"
    "      --fps N         the movie's frame rate (default 25); without --snapshot-every or\n"
    "                      --snapshot-dt it also means --snapshot-dt 1/N: a movie in real time\n"
    "      --movie FILE    after the run, ffmpeg (when on PATH) makes FILE from DIR/frame_*; without\n"
    "                      ffmpeg the run prints the command that does it. Implies pictures as --fps\n"
    "      --quiet         no progress and no summary\n"
    "      The pictures of a run share one speed colour scale: [render] speed_max, else the speed of\n"
    "      a free fall across the domain, sqrt(2 |g| L) (the summary says which).\n"
    "      Progress goes to stderr: on a terminal a bar with the time left (ETA); otherwise one line\n"
    "      every 5 s of wall time, 't = X s of Y s, N steps, S steps/s, ETA Z s' (the interval is\n"
    "      $HEMOSPH_PROGRESS_INTERVAL seconds when set; 0: after every step).\n";

static const char usage_info[] =
    "  hemosph info SCENE [--estimate [--threads N] [--trial-steps K]]\n"
    "      Check a scene file and print the particle count and the derived quantities, then its\n"
    "      blocks, meshes, emitters, outlets, suction tools and plugins (what the library can\n"
    "      report of each: blocks' boxes, emitters' layers, suction tools' positions, plugins'\n"
    "      versions; names and rates given in the scene for sources and sinks are not shown).\n"
    "      --estimate: take K trial steps (default 20, at most 5 s of wall time) on N threads (default\n"
    "      OpenMP's) and print dt, ms per step, the real-time factor, and the steps and wall time of a\n"
    "      run to end_time at that rate.\n";

static const char usage_validate[] =
    "  hemosph validate [--quick] [--case NAME] [--solver wcsph|dfsph] [--threads N] [--out DIR]\n"
    "                   [--list] [--quiet]\n"
    "      Run the flows and solids with exact answers (docs/validation.md) and print a table: case,\n"
    "      quantity, measured, analytic, error, goal, result. --quick: the coarser, shorter set that\n"
    "      make check runs. --case: one case (--list names them). --solver: the fluid cases' pressure\n"
    "      solver (default wcsph). --out DIR: validation.csv (every row), and per case its profiles\n"
    "      as CSV and a PNG plot. Exit status 0 when every goal is met, 3 when a goal is missed,\n"
    "      1 when a case could not run.\n";

static const char usage_render[] =
    "  hemosph render [PARTICLES.vtp] [MESH.vtk ...] [SURFACE.ply] -o OUT.png [--scene SCENE]\n"
    "                 [--width W] [--height H] [--radius R] [--speed-max V]\n"
    "      Render dumps of a run (OSMesa or EGL) to a PNG, or a binary PPM when OUT ends in .ppm: a\n"
    "      particle dump (particles_*.vtp, a .vtu of vertices, or legacy .vtk), tissue meshes\n"
    "      (mesh_*.vtu, or legacy mesh_*.vtk: UNSTRUCTURED_GRID of tetrahedra) and a free surface (surface_*.ply), in any combination. --scene takes the\n"
    "      camera, colours and domain from a scene's [render] and [domain], and the speed colour\n"
    "      scale a run of it gives its pictures; without mesh files it draws the scene's meshes as\n"
    "      the scene builds them, and without any file its particles too. --speed-max V sets the\n"
    "      scale (m/s; default without a scene: the dump's fastest particle); --radius sets the\n"
    "      particle radius in m (default: half the scene's spacing, or a guess from the particle\n"
    "      density).\n";

static const char usage_bench[] =
    "  hemosph bench [--section LIST] [--sizes 3000,30000,100000,300000,1000000] [--threads 1,2]\n"
    "                [--tension on|off|both] [--steps N] [--warmup N] [--repeats N] [--csv FILE]\n"
    "                [--surface-sizes 3000,30000|none] [--no-scene] [--host-load]\n"
    "                [--scenes LIST] [--solver wcsph|dfsph|both] [--sim-time S] [--sim-warmup S]\n"
    "                [--realtime-csv FILE]\n"
    "      Time the library. The sections, in the order they run (--section LIST picks some, comma-\n"
    "      separated; default all):\n"
    "      dam       dam breaks of about --sizes particles (spacing 0.01 m) for each thread count, with\n"
    "                surface tension on and off (--tension; default both). Each measurement runs\n"
    "                --warmup steps (default 20), then --steps steps (default: about 2 s worth, at least\n"
    "                30, with the first thread count, the same count for the others); --repeats N keeps\n"
    "                the median of N runs. Prints ns per particle-step (total step time / particle-\n"
    "                steps, and the median step), steps/s, the ms per step of each phase and bytes per\n"
    "                particle (through the allocator hook), then a scaling table per tension setting\n"
    "                (ns per particle-step per thread count, speed-up, cost relative to 30k, MiB).\n"
    "                --csv writes one row per run: size, thread count, tension (on or off), its\n"
    "                columns.\n"
    "      surface   the free-surface extraction (cells of 0.5 h and 0.25 h) on the dam breaks of\n"
    "                --surface-sizes (default: the --sizes up to 30000; 'none' skips it)\n"
    "      fem       the tissue FEM on the 576-tetrahedron vessel of scenes/vessel.ini (element and\n"
    "                vertex rotations, and none): --steps (default 500) after --warmup (50)\n"
    "      scene     scenes/vessel_flow.ini (coupling) with its phases (--no-scene skips it too):\n"
    "                --steps (default 1000) after --warmup (200)\n"
    "      render    the renderer (builds with OSMesa or EGL): ms per 640 x 480 frame of the dam break\n"
    "      realtime  the real-time table of issues 19 and 20: for each of --scenes (default\n"
    "                vessel_flow,injured_vessel,suction,haemorrhage,dam:100000: NAME is\n"
    "                scenes/NAME.ini, a path ending in .ini or holding a '/' is that file, dam:N the\n"
    "                dam break of about N particles), each --solver (default both) and each thread\n"
    "                count: --sim-warmup S untimed (default 0.005 s of simulated time), then\n"
    "                --sim-time S (default 0.05) in 60 Hz frames of simulated time. Prints the\n"
    "                real-time factor (simulated s / wall s), mean dt, dfsph's iterations per step,\n"
    "                ms per step and per phase; then p50/p99/max ms per step and per frame and the\n"
    "                frames over 16.7 ms. A solver the library refuses for a scene is a row\n"
    "                'unsupported: MESSAGE'. --realtime-csv writes its rows as CSV.\n"
    "      --threads applies to every section but fem and render (one thread). --host-load runs a busy\n"
    "      thread (pinned to the last core where the system allows) during all the timings: the\n"
    "      library's threads then share a core with the host's.\n";

void hsph_cli_usage(const char *command, void *out)
{
	FILE *f = out;
	if (command == NULL) {
		fputs("usage:\n", f);
		fputs(usage_run, f);
		fputs(usage_info, f);
		fputs(usage_render, f);
		fputs(usage_bench, f);
		fputs(usage_validate, f);
		fputs("  hemosph --help | --version\n"
		      "\n"
		      "Options take their value as the next argument or after '=' (--steps=100).\n"
		      "Exit status: 0 success, 1 runtime failure (unstable simulation, output not written),\n"
		      "2 bad usage or bad input (unknown option, invalid number, scene errors),\n"
		      "3 (validate) a goal was missed.\n",
		      f);
		return;
	}
	fputs("usage:\n", f);
	if (strcmp(command, "run") == 0)
		fputs(usage_run, f);
	else if (strcmp(command, "info") == 0)
		fputs(usage_info, f);
	else if (strcmp(command, "render") == 0)
		fputs(usage_render, f);
	else if (strcmp(command, "validate") == 0)
		fputs(usage_validate, f);
	else
		fputs(usage_bench, f);
}

int main(int argc, char **argv)
{
	if (argc < 2) {
		hsph_cli_error("missing command");
		hsph_cli_usage(NULL, stderr);
		return HSPH_EXIT_USAGE;
	}
	const char *cmd = argv[1];
	if (strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0 || strcmp(cmd, "help") == 0) {
		hsph_cli_usage(NULL, stdout);
		return HSPH_EXIT_OK;
	}
	if (strcmp(cmd, "--version") == 0) {
		printf("hemosph %s\n", hsph_version_string());
		return HSPH_EXIT_OK;
	}
	if (strcmp(cmd, "run") == 0)
		return hsph_cli_run(argc - 1, argv + 1);
	if (strcmp(cmd, "info") == 0)
		return hsph_cli_info(argc - 1, argv + 1);
	if (strcmp(cmd, "bench") == 0)
		return hsph_cli_bench(argc - 1, argv + 1);
	if (strcmp(cmd, "render") == 0)
		return hsph_cli_render(argc - 1, argv + 1);
	if (strcmp(cmd, "validate") == 0)
		return hsph_cli_validate(argc - 1, argv + 1);
	if (cmd[0] == '-')
		hsph_cli_error("unknown option '%s' (try 'hemosph --help')", cmd);
	else
		hsph_cli_error("unknown command '%s' (try 'hemosph --help')", cmd);
	return HSPH_EXIT_USAGE;
}
