#!/usr/bin/env python3
"""Plot the statistics of `hemosph run --stats FILE.csv` as one PNG: energies, density error,
particle count and time step against simulated time.

    python3 tools/plot_stats.py stats.csv [-o stats.png]

Needs matplotlib (Debian: apt-get install python3-matplotlib; or pip install matplotlib); it is
optional for the project, so `make check` runs this only where matplotlib is installed. Columns are
read by their header names (docs/output-formats.md, "Step statistics"), so files with more or fewer
columns than today's still plot as long as the ones used here are there.
"""
import argparse
import csv
import math
import os
import sys

# The columns each panel reads; a missing one is an error naming it.
TIME = "time"
ENERGIES = ("e_kin", "e_pot", "e_int")
DENSITY = ("rho_min", "rho_mean", "rho_max")
SOLVER_ERRORS = ("density_error_mean", "density_error_max")  # dfsph only: zero in wcsph runs
PARTICLES = "particles"
DT = "dt"


def read_columns(path):
    """The file's columns by header name, as lists of floats."""
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None:
                sys.exit("plot_stats: %s: empty file, no header" % path)
            columns = {name: [] for name in reader.fieldnames}
            for line, row in enumerate(reader, start=2):
                for name in reader.fieldnames:
                    try:
                        columns[name].append(float(row[name]))
                    except (TypeError, ValueError):
                        sys.exit("plot_stats: %s:%d: column %s: '%s' is not a number" % (path, line, name, row[name]))
    except OSError as e:
        sys.exit("plot_stats: %s: %s" % (path, e.strerror))
    needed = (TIME, DT, PARTICLES) + ENERGIES + DENSITY
    missing = [name for name in needed if name not in columns]
    if missing:
        sys.exit("plot_stats: %s: no column %s (is it a `hemosph run --stats` file?)" % (path, ", ".join(missing)))
    if not columns[TIME]:
        sys.exit("plot_stats: %s: no rows" % path)
    return columns


def main():
    parser = argparse.ArgumentParser(description="Plot a hemosph statistics CSV as a PNG (matplotlib).")
    parser.add_argument("csv", help="the file of hemosph run --stats")
    parser.add_argument("-o", "--output", help="the PNG (default: the CSV's name with .png)")
    args = parser.parse_args()
    out = args.output or os.path.splitext(args.csv)[0] + ".png"
    try:
        import matplotlib
        matplotlib.use("Agg")  # files only: no display on build machines
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("plot_stats: needs matplotlib (Debian: apt-get install python3-matplotlib; or pip install matplotlib)")

    c = read_columns(args.csv)
    t = c[TIME]
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(8, 10))

    ax = axes[0]
    for name in ENERGIES:
        ax.plot(t, c[name], label=name)
    ax.plot(t, [sum(v) for v in zip(*(c[name] for name in ENERGIES))], "k", label="e_tot")
    ax.set_ylabel("energy (J)")
    ax.legend(loc="best", fontsize="small")

    ax = axes[1]
    # The pressure solver's own error where a dfsph run reports one; else the spread of the density.
    solver = all(name in c for name in SOLVER_ERRORS) and any(v != 0.0 for v in c[SOLVER_ERRORS[1]])
    if solver:
        for name in SOLVER_ERRORS:
            ax.plot(t, [100.0 * v for v in c[name]], label=name)
        ax.set_ylabel("density error (%)")
    else:
        for name in DENSITY:
            ax.plot(t, c[name], label=name)
        ax.set_ylabel("density (kg/m³)")
    ax.legend(loc="best", fontsize="small")

    axes[2].plot(t, c[PARTICLES])
    axes[2].set_ylabel("particles")

    ax = axes[3]
    ax.plot(t, [v * 1e3 for v in c[DT]])
    ax.set_ylabel("dt (ms)")
    if min(c[DT]) > 0.0 and max(c[DT]) / min(c[DT]) > 100.0:
        ax.set_yscale("log")
    ax.set_xlabel("simulated time (s)")

    fig.suptitle(os.path.basename(args.csv))
    fig.tight_layout()
    try:
        fig.savefig(out, dpi=80)
    except OSError as e:
        sys.exit("plot_stats: %s: %s" % (out, e.strerror))
    print("plot_stats: %s" % out)


if __name__ == "__main__":
    main()
