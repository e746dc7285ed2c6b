#!/usr/bin/env python3
"""A parameter sweep in the way a batch study runs one: the dam break of scenes/dam_break.ini at several
viscosities, the surge front measured as the water runs along the floor, plotted to a PNG.

Notebook-style: the `# %%` markers are cells for Jupyter (jupytext) or an editor's cell mode; as a
script it runs top to bottom:

    python3 python/examples/viscosity_sweep.py                 # writes viscosity_sweep.png
    python3 python/examples/viscosity_sweep.py --viscosities 0.001 1 10 --time 0.2 --out sweep.png

The library: build/lib of this source tree, or $HEMOSPH_LIBRARY (python/README.md). NumPy is needed;
matplotlib only for the plot (without it the table is printed and the plot skipped).
"""

# %% Setup
import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir))   # python/, for a source tree without an install
import hemosph  # noqa: E402

ROOT = os.path.normpath(os.path.join(HERE, os.pardir, os.pardir))
parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--scene", default=os.path.join(ROOT, "scenes", "dam_break.ini"))
parser.add_argument("--viscosities", type=float, nargs="+", default=[0.001, 0.3, 1.0, 3.0, 10.0],
                    help="dynamic viscosities to run, Pa s (water is 0.001)")
parser.add_argument("--spacing", type=float, default=0.02,
                    help="lattice spacing, m (the scene's is 0.01: 8 times the particles, 16 times the time)")
parser.add_argument("--time", type=float, default=0.3, help="simulated time of each run, s")
parser.add_argument("--samples", type=int, default=30, help="front measurements per run")
parser.add_argument("--threads", type=int, default=0, help="threads per world (0: the library's default)")
parser.add_argument("--out", default="viscosity_sweep.png", help="the plot (PNG)")
# In a notebook the kernel's own arguments are in sys.argv: take the defaults there (edit them in this cell).
args = parser.parse_args([] if "ipykernel" in sys.modules else None)


# %% The measurement
def surge_front(world, spacing):
    """x of the leading edge of the surge (m): the farthest particle within two lattice spacings of
    the floor, where the front runs; splashes above it do not count."""
    p = world.particles()
    on_floor = p.positions[:, 1] < 2.0 * spacing
    return float(p.positions[on_floor, 0].max()) if on_floor.any() else float("nan")


def run(viscosity):
    """One dam break at `viscosity`: (sample times, front positions, step count, wall seconds)."""
    overrides = {"fluid.viscosity": viscosity, "fluid.spacing": args.spacing, "fluid.support": 2 * args.spacing}
    times = np.linspace(0.0, args.time, args.samples + 1)
    fronts = []
    start = time.perf_counter()
    with hemosph.World.from_scene(args.scene, overrides, num_threads=args.threads) as world:
        steps = 0
        for t in times:
            steps += len(world.run_until(t))   # the statistics of each step, as a NumPy array
            fronts.append(surge_front(world, args.spacing))
    return times, np.array(fronts), steps, time.perf_counter() - start


# %% The sweep
print(f"hemosph {hemosph.version()}: {os.path.relpath(args.scene)} at dx = {args.spacing} m to t = {args.time} s")
print(f"{'viscosity (Pa s)':>17} {'front (m)':>10} {'steps':>6} {'wall (s)':>9}")
results = {}
for mu in args.viscosities:
    try:
        results[mu] = run(mu)
    except hemosph.HemosphError as e:   # a run that blows up is reported, and the sweep goes on
        print(f"{mu:17.4g}   failed: {e}")
        continue
    times, fronts, steps, wall = results[mu]
    print(f"{mu:17.4g} {fronts[-1]:10.4f} {steps:6d} {wall:9.2f}")

# %% The plot
try:
    import matplotlib
    matplotlib.use("Agg")    # files only: no display needed
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib not found: no plot (apt-get install python3-matplotlib)")
    sys.exit(0)

fig, (ax_t, ax_mu) = plt.subplots(1, 2, figsize=(10, 4))
for mu, (times, fronts, _, _) in results.items():
    ax_t.plot(times, fronts, label=f"{mu:g} Pa s")
ax_t.set(xlabel="t (s)", ylabel="surge front x (m)", title="Dam break: front along the floor")
ax_t.legend(title="viscosity")
mus = sorted(results)
ax_mu.semilogx(mus, [results[mu][1][-1] for mu in mus], "o-")
ax_mu.set(xlabel="viscosity (Pa s)", ylabel=f"front at t = {args.time:g} s (m)", title="Front against viscosity")
for ax in (ax_t, ax_mu):
    ax.grid(True, alpha=0.3)
fig.tight_layout()
fig.savefig(args.out, dpi=100)
print(f"plot: {args.out}")
