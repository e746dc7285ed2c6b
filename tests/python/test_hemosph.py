"""Tests of the Python package python/hemosph (unittest; run by tests/python/run.sh from `make check`).

Environment (the wrapper sets it; without it the source tree's own build is used):
HEMOSPH_LIBRARY the libhemosph.so.1 to test, HSPH_CLI the `hemosph` binary of the same build.
"""

import ctypes
import csv
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, os.pardir))
sys.path.insert(0, os.path.join(ROOT, "python"))

import numpy as np  # noqa: E402

import hemosph  # noqa: E402
from hemosph import _abi  # noqa: E402

SCENES = os.path.join(ROOT, "scenes")
DAM = os.path.join(SCENES, "dam_break.ini")
CLI = os.environ.get("HSPH_CLI", os.path.join(ROOT, "build", "bin", "hemosph"))


def small_dam(**extra):
    # The dam break at a coarser lattice: 2000 particles, fast enough for many worlds per test.
    overrides = {"fluid.spacing": 0.02, "fluid.support": 0.04}
    overrides.update(extra)
    return hemosph.World.from_scene(DAM, overrides)


class Layout(unittest.TestCase):
    """Every mirror matches the ABI baseline field for field: the C compiler's offsets and sizes."""

    def test_mirrors_match_the_abi_baseline(self):
        fields, sizes = {}, {}
        with open(os.path.join(ROOT, "tests", "abi", "layout.txt")) as f:
            for line in f:
                w = line.split()
                if w[0] == "field":
                    struct, name = w[1].split(".", 1)
                    fields.setdefault(struct, {})[name] = (int(w[2]), int(w[3]))
                elif w[0] == "size":
                    sizes[w[1]] = (int(w[2]), len(w) > 3 and w[3] == "grow")
        for cname, mirror in _abi.MIRRORS.items():
            with self.subTest(struct=cname):
                self.assertIn(cname, sizes)
                size, grows = sizes[cname]
                ours = {name: (getattr(mirror, name).offset, getattr(mirror, name).size)
                        for name, _ in mirror._fields_}
                # The mirror is a prefix of the C struct (a struct that may grow), or all of it.
                expected = {n: v for n, v in fields[cname].items() if v[0] < ctypes.sizeof(mirror)}
                self.assertEqual(ours, expected)
                if grows:
                    self.assertLessEqual(ctypes.sizeof(mirror), size)
                else:
                    self.assertEqual(ctypes.sizeof(mirror), size)

    def test_history_dtype_is_the_struct(self):
        self.assertEqual(hemosph.STEP_STATS_DTYPE.itemsize, ctypes.sizeof(_abi.StepStats))
        self.assertEqual(hemosph.STEP_STATS_DTYPE.fields["e_kin"][1], _abi.StepStats.e_kin.offset)


class Library(unittest.TestCase):
    def run_python(self, code, **env):
        e = dict(os.environ, **env)
        return subprocess.run([sys.executable, "-B", "-c", f"import sys; sys.path.insert(0, {ROOT!r} + '/python')\n"
                               + code], env=e, capture_output=True, text=True, timeout=60)

    def test_version(self):
        self.assertEqual(hemosph.version().split(".")[0], str(_abi.VERSION_MAJOR))

    def test_missing_library_is_refused_by_name(self):
        r = self.run_python("import hemosph\ntry:\n    hemosph.load_library('/nonexistent/libhemosph.so.1')\n"
                            "except hemosph.LibraryError as e:\n    print('refused:', e)\n")
        self.assertIn("refused: cannot load libhemosph; tried /nonexistent/libhemosph.so.1", r.stdout, r.stderr)

    def test_other_major_is_refused(self):
        cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("cc")
        if cc is None:
            self.skipTest("no C compiler to build a stand-in library")
        with tempfile.TemporaryDirectory() as tmp:
            src = os.path.join(tmp, "fake.c")
            with open(src, "w") as f:
                f.write('int hsph_version_number(void) { return 20300; }\n'
                        'const char *hsph_version_string(void) { return "2.3.0"; }\n')
            lib = os.path.join(tmp, "libhemosph.so.2")
            subprocess.run([cc, "-shared", "-fPIC", "-o", lib, src], check=True)
            r = self.run_python("import hemosph\ntry:\n    hemosph.World.from_scene('x.ini')\n"
                                "except hemosph.LibraryError as e:\n    print('refused:', e)\n", HEMOSPH_LIBRARY=lib)
        self.assertIn(f"refused: {lib} is hemosph 2.3.0 (20300); this package mirrors the ABI of 1.x", r.stdout,
                      r.stderr)


class SameAsTheCli(unittest.TestCase):
    """The library is deterministic: the package's steps are bitwise those of `hemosph run`."""

    STEPS = 20

    def test_dam_break_statistics_bitwise(self):
        if not os.access(CLI, os.X_OK):
            self.skipTest(f"no CLI at {CLI}")
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "stats.csv")
            subprocess.run([CLI, "run", DAM, "--steps", str(self.STEPS), "--stats", path, "--quiet"], check=True,
                           timeout=120)
            with open(path, newline="") as f:
                rows = list(csv.DictReader(f))
        self.assertEqual(len(rows), self.STEPS)
        with hemosph.World.from_scene(DAM) as world:
            ours = [world.step() for _ in range(self.STEPS)]
            final = world.particles()
            info = world.info()
        compared = set()
        for theirs, mine in zip(rows, ours):
            for name, text in theirs.items():
                if name.endswith("_ms") or name not in mine:
                    continue   # wall-clock timings differ run to run
                ctype = dict(_abi.StepStats._fields_)[name]
                # %.9g and %.17g read back to the same float32 / float64 bits (src/io/io_csv.c).
                if ctype is ctypes.c_float:
                    value = float(np.float32(text))
                elif ctype is ctypes.c_double:
                    value = float(text)
                else:
                    value = int(text)
                self.assertEqual(mine[name], value, f"step {mine['step']}: {name}")
                compared.add(name)
        self.assertTrue({"time", "dt", "particles", "rho_mean", "v_max", "e_kin", "e_pot"} <= compared, compared)
        self.assertEqual(len(final), 16000)
        self.assertEqual(info["steps"], self.STEPS)


class Stepping(unittest.TestCase):
    def test_particles_are_copies(self):
        with small_dam() as world:
            world.step()
            before = world.particles()
            kept = before.positions.copy()
            world.step()
            after = world.particles()
            np.testing.assert_array_equal(before.positions, kept)
            self.assertFalse(np.array_equal(before.positions, after.positions))
            self.assertTrue(before.positions.flags.owndata or before.positions.base is not None)

    def test_particles_agree_with_the_statistics(self):
        with small_dam() as world:
            stats = world.step()
            p = world.particles(sort_by_id=True)
            info = world.info()
            n = stats["particles"]
            self.assertEqual(len(p), n)
            self.assertEqual(p.positions.shape, (n, 3))
            self.assertEqual(p.velocities.dtype, np.float32)
            np.testing.assert_array_equal(p.id, np.arange(n, dtype=np.uint32))
            self.assertTrue(np.all(p.phase == 0))
            # The largest speed of the copy is the world's v_max at the end of the step, which the next
            # step reports as its start state.
            v_max = np.sqrt((p.velocities.astype(np.float64) ** 2).sum(1)).max()
            self.assertAlmostEqual(world.step()["v_max"], v_max, delta=1e-6)   # m/s
            self.assertAlmostEqual(stats["mass"], n * info["particle_mass"], delta=1e-6 * stats["mass"])  # kg
            lo, hi = np.array(info["domain_min"]), np.array(info["domain_max"])
            self.assertTrue(np.all(p.positions >= lo) and np.all(p.positions <= hi))

    def test_run_until_lands_on_the_end(self):
        with small_dam() as world:
            history = world.run_until(0.02)
            self.assertEqual(world.time, 0.02)
            self.assertEqual(len(history), world.info()["steps"])
            np.testing.assert_array_equal(history["step"], np.arange(len(history)))
            self.assertEqual(history["time"][-1] + history["dt"][-1], 0.02)
            self.assertTrue(np.all(np.diff(history["time"]) > 0))

    def test_run_until_callback_stops(self):
        with small_dam() as world:
            history = world.run_until(1.0, callback=lambda w, st: st["step"] == 4)
            self.assertEqual(len(history), 5)

    def test_advance_and_fixed_step(self):
        with small_dam() as world:
            steps = world.advance(0.005)
            self.assertGreater(steps, 0)
            self.assertAlmostEqual(world.time, 0.005, delta=1e-12)
            st = world.step(1e-4)
            self.assertEqual(st["dt"], 1e-4)
            self.assertEqual(_abi.DT_LIMITS[st["dt_limit"]], "fixed")

    def test_worlds_in_threads_step_as_alone(self):
        # ctypes lets go of the GIL during a call: worlds in threads of their own step side by side,
        # bitwise as they do one after the other (and with any thread count of their own).
        import threading

        def run(viscosity, threads, out):
            with small_dam(**{"fluid.viscosity": viscosity}) as world:
                world.set_num_threads(threads)
                out.append(world.run_until(0.01)["e_kin"])

        alone = []
        for mu in (0.001, 0.5):
            run(mu, 1, alone)
        together = [[], []]
        workers = [threading.Thread(target=run, args=(mu, 2, out)) for mu, out in zip((0.001, 0.5), together)]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        for a, (b,) in zip(alone, together):
            np.testing.assert_array_equal(a, b)
        self.assertFalse(np.array_equal(alone[0], alone[1]))

    def test_one_world_in_two_threads_is_serialised(self):
        import threading
        with small_dam() as world:
            workers = [threading.Thread(target=lambda: [world.step() for _ in range(10)]) for _ in range(2)]
            for w in workers:
                w.start()
            for w in workers:
                w.join()
            self.assertEqual(world.info()["steps"], 20)

    def test_volume_stats(self):
        with small_dam() as world:
            world.step()
            v = world.volume_stats()
            self.assertEqual(v["present_particles"], world.info()["particles"])
            self.assertEqual(v["initial_particles"], v["present_particles"])


class Tools(unittest.TestCase):
    def test_tool_in_the_water_feels_a_force(self):
        with small_dam() as world:
            # Smaller than the lattice spacing (0.02 m), so that it does not start on top of particles.
            tool = world.add_tool("sphere", position=(0.1, 0.2, 0.1), radius=0.015)
            for _ in range(5):
                world.step()
            fb = tool.feedback()
            self.assertEqual(fb["step"], world.info()["steps"])
            self.assertEqual(fb["time"], world.time)
            self.assertEqual(fb["force"].shape, (3,))
            self.assertTrue(np.all(np.isfinite(fb["force"])) and np.linalg.norm(fb["force"]) > 0)
            tool.set_pose((0.12, 0.1, 0.1), velocity=(0.4, 0, 0))
            world.step()
            self.assertEqual(tool.feedback()["step"], world.info()["steps"])

    def test_tool_outside_the_fluid_feels_nothing(self):
        with small_dam() as world:
            tool = world.add_tool("box", position=(0.8, 0.8, 0.1), half_extents=(0.05, 0.05, 0.05))
            world.step()
            np.testing.assert_array_equal(tool.feedback()["force"], np.zeros(3))

    def test_bad_tool_raises_the_library_message(self):
        with small_dam() as world:
            with self.assertRaises(hemosph.HemosphError) as e:
                world.add_tool("sphere", position=(0.1, 0.1, 0.1), radius=-1.0)
            self.assertEqual(e.exception.result_name, "HSPH_ERROR_INVALID_ARGUMENT")
            self.assertIn("radius", e.exception.message)

    def test_suction_of_a_scene(self):
        with hemosph.World.from_scene(os.path.join(SCENES, "suction.ini")) as world:
            tools = world.suction_tools()
            self.assertEqual(len(tools), 1)
            world.step()
            st = tools[0].stats()
            self.assertEqual(st["position"].shape, (3,))


class Scenes(unittest.TestCase):
    def test_scene_properties(self):
        with hemosph.Scene.load(DAM) as scene:
            self.assertEqual(scene.block_count, 1)
            self.assertEqual(scene.mesh_count, 0)
            self.assertEqual(scene.run_settings, {"end_time": 1.0, "dt": 0.0})
            self.assertEqual(scene.world_def["rest_density"], 1000.0)

    def test_override_reaches_the_definition(self):
        with hemosph.Scene.load(DAM, {"fluid.viscosity": 0.25, "simulation.solver": "dfsph",
                                      "domain.max": (1, 0.8, 0.2)}) as scene:
            d = scene.world_def
            self.assertEqual(d["viscosity"], 0.25)
            self.assertEqual(d["solver"], 1)
            self.assertEqual(d["domain_max"][1], float(np.float32(0.8)))
            with scene.create_world() as world:
                self.assertEqual(_abi.SOLVERS[world.info()["solver"]], "dfsph")

    def test_with_value_keeps_line_numbers(self):
        text = "[simulation]\nend_time = 1\n\n[fluid]\nviscosity = 0.001 ; Pa s\n; note\n[domain]\nmax = 1 1 1\n"
        # An existing key is replaced on its own line.
        self.assertEqual(hemosph.with_value(text, "fluid", "viscosity", 0.5).split("\n")[4], "viscosity = 0.5")
        # A new key takes the section's first blank or comment line.
        out = hemosph.with_value(text, "fluid", "stiffness", 200).split("\n")
        self.assertEqual(out[5], "stiffness = 200")
        self.assertEqual(len(out), len(text.split("\n")))
        # Else right after the header; a missing section is appended.
        self.assertEqual(hemosph.with_value(text, "domain", "min", [0, 0, 0]).split("\n")[7], "min = 0 0 0")
        self.assertTrue(hemosph.with_value(text, "block water", "max", (1, 2, 3)).endswith(
            "[block water]\nmax = 1 2 3\n"))
        self.assertEqual(hemosph.with_value(text, "fluid", "clamp_negative_pressure", False).split("\n")[5],
                         "clamp_negative_pressure = false")
        with self.assertRaises(ValueError):
            hemosph.with_value(text, "fluid", "viscosity", "1 ; 2")


class Errors(unittest.TestCase):
    def test_missing_scene_names_the_file(self):
        for overrides in (None, {"fluid.viscosity": 1.0}):
            with self.assertRaises(hemosph.HemosphError) as e:
                hemosph.World.from_scene("/nonexistent/scene.ini", overrides)
            self.assertEqual(e.exception.result_name, "HSPH_ERROR_IO")
            self.assertIn("/nonexistent/scene.ini", str(e.exception))

    def test_malformed_scene_names_file_and_line(self):
        with self.assertRaises(hemosph.HemosphError) as e:
            hemosph.Scene.parse("[simulation]\nend_time = 1\n[fluid]\nstiffness = soft\n", "bad.ini")
        self.assertEqual(e.exception.result_name, "HSPH_ERROR_PARSE")
        self.assertIn("bad.ini:4:", e.exception.message)
        self.assertIn("stiffness", e.exception.message)

    def test_bad_override_names_the_file_and_its_line(self):
        # dam_break.ini has viscosity on line 12: the edited text keeps the file's line numbers.
        with self.assertRaises(hemosph.HemosphError) as e:
            hemosph.Scene.load(DAM, {"fluid.viscosity": -1.0})
        self.assertEqual(e.exception.result_name, "HSPH_ERROR_INVALID_ARGUMENT")
        self.assertIn(f"{DAM}:12: [fluid] viscosity = -1.0", e.exception.message)

    def test_unknown_key_is_refused(self):
        with self.assertRaises(hemosph.HemosphError) as e:
            hemosph.Scene.load(DAM, {"fluid.viscousness": 1.0})
        self.assertIn("viscousness", e.exception.message)

    def test_world_errors_carry_the_last_error(self):
        with small_dam() as world:
            with self.assertRaises(hemosph.HemosphError) as e:
                world.step(-1.0)
            self.assertEqual(e.exception.function, "hsph_world_step")
            self.assertEqual(e.exception.message, world.last_error)
            self.assertIn("dt", e.exception.message)

    def test_closed_world_raises(self):
        world = small_dam()
        world.close()
        world.close()   # a no-op
        self.assertTrue(world.closed)
        with self.assertRaises(hemosph.HemosphError) as e:
            world.step()
        self.assertEqual(e.exception.result_name, "HSPH_ERROR_STATE")
        with self.assertRaises(hemosph.HemosphError):
            world.particles()

    def test_unstable_world_raises_and_reports_the_failure(self):
        # A fixed step 100 times the sound-speed limit: the fluid blows up on the first steps.
        with small_dam() as world:
            with self.assertRaises(hemosph.HemosphError) as e:
                for _ in range(50):
                    world.step(0.05)
            self.assertEqual(e.exception.result_name, "HSPH_ERROR_UNSTABLE")
            failure = world.failure()
            self.assertIsNotNone(failure)
            self.assertEqual(failure["result"], 5)


class Example(unittest.TestCase):
    def test_viscosity_sweep_runs(self):
        # A short version of python/examples/viscosity_sweep.py, so the example does not rot.
        script = os.path.join(ROOT, "python", "examples", "viscosity_sweep.py")
        with tempfile.TemporaryDirectory() as tmp:
            png = os.path.join(tmp, "sweep.png")
            r = subprocess.run([sys.executable, "-B", script, "--viscosities", "0.001", "5", "--time", "0.04",
                                "--samples", "2", "--out", png], capture_output=True, text=True, timeout=120)
            self.assertEqual(r.returncode, 0, r.stderr)
            lines = r.stdout.splitlines()
            self.assertEqual(len([ln for ln in lines if ln.split()[:1] in (["0.001"], ["5"])]), 2, r.stdout)
            try:
                import matplotlib  # noqa: F401
            except ImportError:
                self.assertIn("matplotlib not found: no plot", r.stdout)
            else:
                with open(png, "rb") as f:
                    self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")


if __name__ == "__main__":
    unittest.main(verbosity=1)
