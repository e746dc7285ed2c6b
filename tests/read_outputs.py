#!/usr/bin/env python3
"""Open the dumps of a `hemosph run` with a third-party reader and check them against the run.

    read_outputs.py DIR STATS.csv [--reader vtk|meshio|auto] [--end-particles N]
                    [--meshes NAME,NAME] [--no-particles] [--format vtp|vtu|vtk]

DIR holds the run's dumps and indexes (`--dump-every`), STATS.csv its `--stats` file. For every
series (particles, and each mesh NAME) the index (NAME.pvd, or NAME.vtk.series with --format vtk) must
list exactly the numbered files of that series in DIR, in step order, each with the simulated time
of its step as the statistics give it (row k's `time` for step k, the last row's `time + dt` for the
end), and every file must open with the reader and hold that time in `TimeValue` (TIME for legacy
files), the point count (the statistics' `particles` for particle files; --end-particles for the
end), and the arrays the format documents (docs/output-formats.md).

Readers: VTK's Python bindings (Debian python3-vtk9) read everything; meshio (python3-meshio) reads
.vtu files (the meshes, and the particles of --dump-format vtu) and legacy UNSTRUCTURED_GRID meshes
(without their TIME field), but has no reader for PolyData (.vtp or legacy), so with meshio alone
those particle files are checked through their index only, and this is said.
Exit status 0: all checks passed; 1: a check failed (each failure is printed); 77: no reader.
"""
import argparse
import csv
import json
import os
import re
import sys
import xml.etree.ElementTree as ET

PARTICLE_ARRAYS = {"velocity": 3, "density": 1, "pressure": 1, "id": 1, "phase": 1}
LEGACY_PARTICLE_ARRAYS = {"velocity": 3, "density": 1, "pressure": 1, "id": 1}
MESH_ARRAYS = {"displacement": 3, "velocity": 3, "fixed": 1}

failures = []


def fail(msg):
    failures.append(msg)
    print("FAIL: " + msg)


def load_reader(name):
    if name in ("vtk", "auto"):
        try:
            import vtk  # noqa: F401
            from vtk.util.numpy_support import vtk_to_numpy  # noqa: F401
            return "vtk"
        except ImportError:
            if name == "vtk":
                return None
    if name in ("meshio", "auto"):
        try:
            import meshio  # noqa: F401
            return "meshio"
        except ImportError:
            return None
    return None


def read_index(path, legacy):
    """[(time, file)] of a .pvd or .series index."""
    if legacy:
        with open(path) as f:
            doc = json.load(f)
        if doc.get("file-series-version") != "1.0":
            fail("%s: file-series-version is not 1.0" % path)
        return [(float(e["time"]), e["name"]) for e in doc["files"]]
    root = ET.parse(path).getroot()
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        fail("%s: not a VTK Collection" % path)
        return []
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def read_vtk(path):
    """(points, {array: components}, time, ids or None) through VTK."""
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy
    if path.endswith(".vtp"):
        r = vtk.vtkXMLPolyDataReader()
    elif path.endswith(".vtu"):
        r = vtk.vtkXMLUnstructuredGridReader()
    else:
        r = vtk.vtkDataSetReader()
        r.ReadAllScalarsOn()
        r.ReadAllVectorsOn()
    r.SetFileName(path)
    r.Update()
    if hasattr(r, "GetErrorCode") and r.GetErrorCode() != 0:
        fail("%s: VTK reports error code %d" % (path, r.GetErrorCode()))
    data = r.GetOutput()
    pd = data.GetPointData()
    arrays = {}
    for i in range(pd.GetNumberOfArrays()):
        a = pd.GetArray(i)
        arrays[a.GetName()] = a.GetNumberOfComponents()
        if a.GetNumberOfTuples() != data.GetNumberOfPoints():
            fail("%s: array %s has %d tuples for %d points" % (path, a.GetName(), a.GetNumberOfTuples(),
                                                              data.GetNumberOfPoints()))
    fd = data.GetFieldData()
    t = fd.GetArray("TimeValue") or fd.GetArray("TIME")
    time = t.GetValue(0) if t is not None else None
    ids = None
    if pd.GetArray("id") is not None:
        ids = [int(x) for x in vtk_to_numpy(pd.GetArray("id"))]
    cells = None
    if data.IsA("vtkPolyData"):
        cells = ("vertex", data.GetNumberOfVerts())
    elif data.GetNumberOfCells() > 0:
        kind = {1: "vertex", 10: "tetra"}.get(data.GetCellType(0), "other")
        cells = (kind, data.GetNumberOfCells())
    else:
        cells = ("none", 0)
    return data.GetNumberOfPoints(), arrays, time, ids, cells


def read_meshio(path):
    import meshio
    m = meshio.read(path)
    arrays = {}
    for name, a in m.point_data.items():
        arrays[name] = 1 if a.ndim == 1 else a.shape[1]
        if a.shape[0] != len(m.points):
            fail("%s: array %s has %d tuples for %d points" % (path, name, a.shape[0], len(m.points)))
    time = None
    for key in ("TimeValue", "TIME"):
        if key in m.field_data:
            time = float(m.field_data[key].flat[0])
    cells = (m.cells[0].type, len(m.cells[0].data)) if m.cells else ("none", 0)
    ids = [int(x) for x in m.point_data["id"]] if "id" in m.point_data else None
    return len(m.points), arrays, time, ids, cells


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("stats")
    ap.add_argument("--reader", default="auto", choices=["auto", "vtk", "meshio"])
    ap.add_argument("--end-particles", type=int)
    ap.add_argument("--meshes", default="")
    ap.add_argument("--no-particles", action="store_true")
    ap.add_argument("--format", default="vtp", choices=["vtp", "vtu", "vtk"])
    a = ap.parse_args()
    a.legacy = a.format == "vtk"

    reader = load_reader(a.reader)
    if reader is None:
        print("SKIP: no reader: install python3-vtk9 or python3-meshio (Debian)")
        return 77

    with open(a.stats) as f:
        rows = list(csv.DictReader(f))
    # The state at step k: row k's start time; the end of the run: the last row's time + dt.
    step_time = {int(r["step"]): float(r["time"]) for r in rows}
    step_particles = {int(r["step"]): int(r["particles"]) for r in rows}
    if rows:
        end = len(rows)
        step_time[end] = float(rows[-1]["time"]) + float(rows[-1]["dt"])
        step_particles.setdefault(end, a.end_particles if a.end_particles is not None else int(rows[-1]["particles"]))
    if a.end_particles is not None and rows:
        step_particles[len(rows)] = a.end_particles

    ext_p, ext_m = {"vtp": ("vtp", "vtu"), "vtu": ("vtu", "vtu"), "vtk": ("vtk", "vtk")}[a.format]
    index_ext = "vtk.series" if a.legacy else "pvd"
    series = []
    if not a.no_particles:
        series.append(("particles", ext_p, LEGACY_PARTICLE_ARRAYS if a.legacy else PARTICLE_ARRAYS, True))
    for name in filter(None, a.meshes.split(",")):
        series.append(("mesh_" + name, ext_m, MESH_ARRAYS, False))
    files = os.listdir(a.dir)
    if a.no_particles:
        stray = [f for f in files if f.startswith("particles")]
        if stray:
            fail("%s: a run without fluid wrote particle files: %s" % (a.dir, ", ".join(sorted(stray))))
        stray = [f for f in files if f.startswith("surface_")]
        if stray:
            fail("%s: a run without fluid wrote surface files: %s" % (a.dir, ", ".join(sorted(stray))))

    checked = 0
    for prefix, ext, want_arrays, is_particles in series:
        index = os.path.join(a.dir, prefix + "." + index_ext)
        if not os.path.exists(index):
            fail("%s: missing" % index)
            continue
        entries = read_index(index, a.legacy)
        pattern = re.compile(re.escape(prefix) + r"_(\d{6,})\." + ext + "$")
        on_disk = sorted((f for f in files if pattern.match(f)), key=lambda f: int(pattern.match(f).group(1)))
        listed = [f for _, f in entries]
        if listed != on_disk:
            fail("%s lists %s, the directory holds %s" % (index, listed, on_disk))
        if not entries:
            fail("%s: no entries" % index)
        times = [t for t, _ in entries]
        if any(b <= a_ for a_, b in zip(times, times[1:])):
            fail("%s: times do not increase: %s" % (index, times))
        for t, name in entries:
            path = os.path.join(a.dir, name)
            m = pattern.match(name)
            if not m or not os.path.exists(path):
                fail("%s: entry %s is not a file of the series" % (index, name))
                continue
            step = int(m.group(1))
            if step in step_time and t != step_time[step]:
                fail("%s: %s at t = %r s, the statistics have %r s for step %d" % (index, name, t, step_time[step],
                                                                                step))
            if is_particles and reader == "meshio" and ext != "vtu":
                continue  # meshio has no PolyData reader
            n, arrays, time, ids, cells = (read_vtk if reader == "vtk" else read_meshio)(path)
            checked += 1
            if time is None and reader == "meshio" and a.legacy:
                pass  # meshio's legacy reader drops FIELD data: the time is checked through the index
            elif time is None or time != t:
                fail("%s: TimeValue %r s, the index says %r s" % (path, time, t))
            for arr, comps in want_arrays.items():
                if arrays.get(arr) != comps:
                    fail("%s: array %s has %s components, %d expected (arrays: %s)" % (path, arr, arrays.get(arr),
                                                                                        comps, sorted(arrays)))
            if is_particles:
                if step in step_particles and n != step_particles[step]:
                    fail("%s: %d points, the run had %d particles at step %d" % (path, n, step_particles[step], step))
                if n > 0 and (cells[0] != "vertex" or cells[1] != n):
                    fail("%s: cells %s for %d points, one vertex each expected" % (path, cells, n))
                if ids is not None and len(set(ids)) != len(ids):
                    fail("%s: particle ids repeat" % path)
            elif cells[0] != "tetra" or cells[1] == 0:
                fail("%s: cells %s, tetrahedra expected" % (path, cells))
    if reader == "meshio" and not a.no_particles and a.format != "vtu":
        print("note: meshio has no PolyData reader; the particle files were checked through their index only")
    print("read_outputs: %s read %d files in %s; %d failures" % (reader, checked, a.dir, len(failures)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
