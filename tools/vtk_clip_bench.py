#!/usr/bin/env python3
"""Time VTK clipping a tetrahedral mesh with one plane or sphere, to compare with resect.

resect's benchmark can run this in the same session so that the ratio of its own
partitioning time to VTK's comes from one measurement on one (possibly noisy)
machine.

Setup (once; the system Python or a venv both work, the project uses a venv):

    python3 -m venv .venv-peer
    .venv-peer/bin/pip install -r tools/requirements-peer.txt   # vtk, meshio, numpy

Use:

    .venv-peer/bin/python tools/vtk_clip_bench.py --mesh liver.msh \\
        --plane centre,1,0.31,0.17 [--reps 7] [--smp stdthread --threads 2]
    .venv-peer/bin/python tools/vtk_clip_bench.py --mesh liver.msh --sphere centre,30

A tool is ``--plane PX,PY,PZ,NX,NY,NZ`` (a point and a normal),
``--sphere CX,CY,CZ,R`` or ``--surface FILE`` (a triangle surface, clipped by its
signed distance, vtkImplicitPolyDataDistance); the three point coordinates may be replaced by the
single word ``centre`` for the centre of the mesh's bounding box.  The mesh is
any file meshio reads (.vtu, .vtk, .msh, ...); only its ``tetra`` cells are kept.

Sides follow resect: "inside" is where the implicit function is negative, that is
n·(x−p) < 0 (the side opposite the normal) for a plane and the enclosed ball for a
sphere.  Each clip filter runs with GenerateClippedOutput on, so one Update makes
both halves.

Measured (median wall clock over --reps runs after one untimed warm-up run; every
run builds a fresh filter so VTK's pipeline cannot skip work; only Update() is
timed):

* ``table_based``: vtkTableBasedClipDataSet with an implicit vtkPlane/vtkSphere;
* ``clip_dataset``: vtkClipDataSet, the same way.  When a filter's clipped output
  does not complement its output (the halves' volumes do not add up to the mesh's:
  vtkClipDataSet on tets in VTK 9.3.1 and 9.7.2 returns the output again on port 1),
  both halves are made by two clips (InsideOut on, then off), ``mode`` says
  ``two_passes``, ``median_ms`` is the sum, and ``one_pass_median_ms`` and ``note``
  record the broken one-pass run;
* ``surface_extract_ms``: vtkDataSetSurfaceFilter on both table-based halves,
  one after the other (vtkGeometryFilter is timed too, under ``surface_extract``).

For each clip the output cell counts and the volume of each half (vtkCellSizeFilter,
which handles tets, wedges, pyramids and other 3D cells) are reported; the mesh's
own tet volume (numpy) is reported too, as a check that the halves add up.

Output: a human-readable table on stderr and one JSON object on stdout; its
``tool.spec`` repeats the tool, with the centre resolved, in the form of resect's
``--op`` (``plane:PX,PY,PZ,NX,NY,NZ``, ``sphere:CX,CY,CZ,R``), so resect's
benchmark can cut the same mesh by exactly the same tool.
Exit codes: 0 ok, 2 mesh unreadable or without tets (or bad arguments), 3 Python
modules missing.
"""

import argparse
import json
import os
import statistics
import sys
import time

try:
    import numpy as np
    import meshio
    from vtkmodules.util import numpy_support  # the module vtk.util.numpy_support re-exports
    from vtkmodules.util.vtkConstants import VTK_ID_TYPE
    from vtkmodules.vtkCommonCore import vtkPoints, vtkSMPTools, vtkVersion
    from vtkmodules.vtkCommonDataModel import (
        VTK_TETRA,
        vtkCellArray,
        vtkPlane,
        vtkPolyData,
        vtkSphere,
        vtkUnstructuredGrid,
    )
    from vtkmodules import vtkCommonDataModel
    from vtkmodules.vtkFiltersCore import vtkImplicitPolyDataDistance
    from vtkmodules.vtkFiltersGeneral import vtkClipDataSet, vtkTableBasedClipDataSet
    from vtkmodules.vtkFiltersGeometry import vtkDataSetSurfaceFilter, vtkGeometryFilter
    from vtkmodules.vtkFiltersVerdict import vtkCellSizeFilter
except ImportError as e:  # one line, as promised in the docstring
    print(f"vtk_clip_bench: missing Python module ({e}); run: pip install vtk meshio numpy",
          file=sys.stderr)
    sys.exit(3)


def fail(msg, code=2):
    print(f"vtk_clip_bench: {msg}", file=sys.stderr)
    sys.exit(code)


def parse_tool(text, n_values, name):
    """Split 'a,b,c,...' into floats; a leading 'centre'/'center' stands for 3 values."""
    parts = [p.strip() for p in text.split(",")]
    centre = parts[0].lower() in ("centre", "center", "c")
    if centre:
        parts = parts[1:]
        want = n_values - 3
    else:
        want = n_values
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        fail(f"--{name}: not a list of numbers: {text!r}")
    if len(vals) != want:
        fail(f"--{name}: expected {n_values} numbers (or 'centre' and {n_values - 3}), got {text!r}")
    return centre, vals


def read_tets(path):
    """Points (float64, n×3) and tets (int64, m×4) of a mesh file."""
    if not os.path.isfile(path):
        fail(f"cannot read mesh {path}: no such file")
    try:
        m = meshio.read(path)
    except Exception as e:  # meshio raises many kinds
        fail(f"cannot read mesh {path}: {type(e).__name__}: {e}")
    blocks = [c.data for c in m.cells if c.type == "tetra"]
    if not blocks or sum(len(b) for b in blocks) == 0:
        kinds = sorted({c.type for c in m.cells}) or ["none"]
        fail(f"mesh {path} has no tetra cells (cell types: {', '.join(kinds)})")
    pts = np.ascontiguousarray(m.points[:, :3], dtype=np.float64)
    tets = np.ascontiguousarray(np.concatenate(blocks), dtype=np.int64)
    if tets.min() < 0 or tets.max() >= len(pts):
        fail(f"mesh {path}: tet vertex index out of range")
    return pts, tets


def tet_volumes(pts, tets):
    """Signed volumes (numpy), positive for a right-handed vertex order."""
    a, b, c, d = (pts[tets[:, i]] for i in range(4))
    return np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) / 6.0


def build_grid(pts, tets):
    """vtkUnstructuredGrid of tets, arrays built by numpy (no per-cell Python)."""
    points = vtkPoints()
    points.SetData(numpy_support.numpy_to_vtk(pts, deep=True))
    n = len(tets)
    id_type = numpy_support.get_numpy_array_type(VTK_ID_TYPE)
    offsets = np.arange(0, 4 * n + 1, 4, dtype=id_type)
    conn = tets.astype(id_type, copy=False).ravel()
    cells = vtkCellArray()
    cells.SetData(numpy_support.numpy_to_vtkIdTypeArray(offsets, deep=True),
                  numpy_support.numpy_to_vtkIdTypeArray(conn, deep=True))
    grid = vtkUnstructuredGrid()
    grid.SetPoints(points)
    grid.SetCells(VTK_TETRA, cells)
    return grid


def polydata(path):
    """A triangle surface file (any meshio reads: .obj, .ply, .stl, ...) as vtkPolyData."""
    m = meshio.read(path)
    tris = np.concatenate([c.data for c in m.cells if c.type == "triangle"])
    points = vtkPoints()
    points.SetData(numpy_support.numpy_to_vtk(np.asarray(m.points[:, :3], dtype=float), deep=True))
    offsets = np.arange(0, 3 * len(tris) + 1, 3, dtype=np.int64)
    cells = vtkCellArray()
    cells.SetData(numpy_support.numpy_to_vtkIdTypeArray(offsets, deep=True),
                  numpy_support.numpy_to_vtkIdTypeArray(tris.astype(np.int64).ravel(), deep=True))
    pd = vtkPolyData()
    pd.SetPoints(points)
    pd.SetPolys(cells)
    return pd


def implicit(tool):
    if tool["type"] == "plane":
        f = vtkPlane()
        f.SetOrigin(*tool["point"])
        f.SetNormal(*tool["normal"])
    elif tool["type"] == "surface":
        # Signed distance to the surface, negative inside (outward normals).
        f = vtkImplicitPolyDataDistance()
        f.SetInput(polydata(tool["path"]))
    else:
        f = vtkSphere()
        f.SetCenter(*tool["centre"])
        f.SetRadius(tool["radius"])
    return f


def run_clip(cls, grid, func, inside_out=True, both=True):
    """One clip; returns (ms, port 0, port 1 or None). InsideOut on: port 0 is f < 0."""
    flt = cls()
    flt.SetInputData(grid)
    flt.SetClipFunction(func)
    flt.SetValue(0.0)
    flt.SetInsideOut(inside_out)
    flt.SetGenerateClippedOutput(both)
    t = time.perf_counter()
    flt.Update()
    ms = (time.perf_counter() - t) * 1e3
    return ms, flt.GetOutput(0), (flt.GetOutput(1) if both else None)


def run_two_pass(cls, grid, func):
    """Both halves by two clips (InsideOut on, then off); returns (ms, inside, outside)."""
    ms_in, inside, _ = run_clip(cls, grid, func, True, False)
    ms_out, outside, _ = run_clip(cls, grid, func, False, False)
    return ms_in + ms_out, inside, outside


def volume(ds):
    """Sum of cell volumes of an unstructured grid (vtkCellSizeFilter)."""
    if ds.GetNumberOfCells() == 0:
        return 0.0
    f = vtkCellSizeFilter()
    f.SetInputData(ds)
    f.ComputeVertexCountOff()
    f.ComputeLengthOff()
    f.ComputeAreaOff()
    f.ComputeVolumeOn()
    f.Update()
    v = numpy_support.vtk_to_numpy(f.GetOutput().GetCellData().GetArray("Volume"))
    return float(np.sum(v))


def cell_types(ds):
    if ds.GetNumberOfCells() == 0:
        return {}
    try:  # VTK >= 9.6; GetCellTypesArray before (deprecated since)
        arr = ds.GetCellTypes()
    except TypeError:
        arr = ds.GetCellTypesArray()
    vals, counts = np.unique(numpy_support.vtk_to_numpy(arr), return_counts=True)
    namer = getattr(vtkCommonDataModel, "vtkCellTypeUtilities", vtkCommonDataModel.vtkCellTypes)
    return {namer.GetClassNameFromTypeId(int(v)).removeprefix("vtk"): int(c)
            for v, c in zip(vals, counts)}


def median(xs):
    return statistics.median(xs)


def halves_report(inside, outside):
    return {
        "inside_cells": int(inside.GetNumberOfCells()),
        "outside_cells": int(outside.GetNumberOfCells()),
        "inside_points": int(inside.GetNumberOfPoints()),
        "outside_points": int(outside.GetNumberOfPoints()),
        "inside_volume": volume(inside),
        "outside_volume": volume(outside),
        "inside_cell_types": cell_types(inside),
        "outside_cell_types": cell_types(outside),
    }


def complementary(rep, mesh_volume):
    """Do the two halves' volumes add up to the mesh's (to 1e-6)?"""
    total = rep["inside_volume"] + rep["outside_volume"]
    return abs(total - mesh_volume) <= 1e-6 * mesh_volume


def bench_clip(cls, grid, tool, reps, mesh_volume):
    """Median time for both halves: one pass with GenerateClippedOutput, or, when the
    filter's clipped output does not complement its output (seen with vtkClipDataSet
    on tets in VTK 9.3 and 9.7: port 1 repeats port 0), two passes."""
    func = implicit(tool)
    one_ms, inside, outside = run_clip(cls, grid, func)  # warm-up; its output is measured
    rep = {"filter": cls.__name__}
    rep.update(halves_report(inside, outside))
    if complementary(rep, mesh_volume):
        times = [run_clip(cls, grid, func)[0] for _ in range(reps)]
        rep["mode"] = "one_pass"
    else:
        broken = rep
        one_pass = [one_ms] + [run_clip(cls, grid, func)[0] for _ in range(reps - 1)]
        _, inside, outside = run_two_pass(cls, grid, func)
        rep = {"filter": cls.__name__, "mode": "two_passes"}
        rep.update(halves_report(inside, outside))
        times = [run_two_pass(cls, grid, func)[0] for _ in range(reps)]
        rep["one_pass_median_ms"] = median(one_pass)
        rep["note"] = ("GenerateClippedOutput gave a clipped output that does not complement "
                       f"the output ({broken['inside_cells']} and {broken['outside_cells']} "
                       "cells, volumes {:.9g} and {:.9g}); both halves were made by two clips, "
                       "InsideOut on and off, and median_ms is their sum".format(
                           broken["inside_volume"], broken["outside_volume"]))
        if not complementary(rep, mesh_volume):
            rep["note"] += "; the two-pass halves do not add up to the mesh volume either"
    rep["median_ms"] = median(times)
    rep["min_ms"] = min(times)
    rep["max_ms"] = max(times)
    return rep, (inside, outside)


def bench_surface(cls, halves, reps):
    def once():
        t = time.perf_counter()
        outs = []
        for h in halves:
            f = cls()
            f.SetInputData(h)
            f.Update()
            outs.append(f.GetOutput())
        return (time.perf_counter() - t) * 1e3, outs

    _, outs = once()
    times = [once()[0] for _ in range(reps)]
    return median(times), [int(o.GetNumberOfCells()) for o in outs]


def main():
    ap = argparse.ArgumentParser(
        description="Median timings of VTK clipping a tet mesh by a plane or sphere (JSON on stdout).")
    ap.add_argument("--mesh", required=True, help="mesh file meshio reads (.vtu, .vtk, .msh, ...)")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--plane", help="PX,PY,PZ,NX,NY,NZ (or centre,NX,NY,NZ)")
    g.add_argument("--sphere", help="CX,CY,CZ,R (or centre,R)")
    g.add_argument("--surface", help="a triangle surface file: clip by its signed distance "
                   "(vtkImplicitPolyDataDistance)")
    ap.add_argument("--reps", type=int, default=7, help="timed repetitions (median reported; default 7)")
    ap.add_argument("--smp", choices=["sequential", "stdthread"], default="stdthread",
                    help="vtkSMPTools backend (default stdthread; VTK's own default is sequential)")
    ap.add_argument("--threads", type=int, default=0,
                    help="SMP threads (default 0: VTK's choice, all cores)")
    args = ap.parse_args()
    if args.reps < 1:
        fail("--reps must be at least 1")

    vtkSMPTools.SetBackend("Sequential" if args.smp == "sequential" else "STDThread")
    if args.threads > 0:
        vtkSMPTools.Initialize(args.threads)

    t = time.perf_counter()
    pts, tets = read_tets(args.mesh)
    read_ms = (time.perf_counter() - t) * 1e3
    used = pts[np.unique(tets)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    bbox_centre = ((lo + hi) / 2).tolist()

    if args.plane is not None:
        at_centre, v = parse_tool(args.plane, 6, "plane")
        p = bbox_centre if at_centre else v[:3]
        nrm = np.array(v[-3:], dtype=float)
        if not np.linalg.norm(nrm) > 0:
            fail("--plane: the normal is zero")
        tool = {"type": "plane", "point": list(map(float, p)),
                "normal": (nrm / np.linalg.norm(nrm)).tolist()}
        tool["spec"] = "plane:" + ",".join(repr(x) for x in tool["point"] + nrm.tolist())
    elif args.surface is not None:
        tool = {"type": "surface", "path": args.surface, "spec": "surface:" + args.surface}
    else:
        at_centre, v = parse_tool(args.sphere, 4, "sphere")
        c = bbox_centre if at_centre else v[:3]
        if not v[-1] > 0:
            fail("--sphere: the radius must be positive")
        tool = {"type": "sphere", "centre": list(map(float, c)), "radius": float(v[-1])}
        tool["spec"] = "sphere:" + ",".join(repr(x) for x in tool["centre"] + [tool["radius"]])

    t = time.perf_counter()
    grid = build_grid(pts, tets)
    build_ms = (time.perf_counter() - t) * 1e3
    vol = tet_volumes(pts, tets)

    mesh_volume = float(np.abs(vol).sum())
    table, halves = bench_clip(vtkTableBasedClipDataSet, grid, tool, args.reps, mesh_volume)
    clip, _ = bench_clip(vtkClipDataSet, grid, tool, args.reps, mesh_volume)
    surf_ms, surf_faces = bench_surface(vtkDataSetSurfaceFilter, halves, args.reps)
    geom_ms, geom_faces = bench_surface(vtkGeometryFilter, halves, args.reps)

    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    result = {
        "tool": tool,
        "mesh": {
            "file": args.mesh,
            "cells": int(len(tets)),
            "points": int(len(pts)),
            "volume": mesh_volume,
            "negative_tets": int((vol < 0).sum()),
            "bbox_centre": bbox_centre,
            "read_ms": read_ms,
            "build_grid_ms": build_ms,
        },
        "vtk_version": vtkVersion.GetVTKVersion(),
        "smp": {"backend": vtkSMPTools.GetBackend(),
                "threads": int(vtkSMPTools.GetEstimatedNumberOfThreads())},
        "reps": args.reps,
        "load_average": load,
        "table_based": table,
        "clip_dataset": clip,
        "surface_extract_ms": surf_ms,
        "surface_extract": {
            "filter": "vtkDataSetSurfaceFilter",
            "input": "both table_based halves",
            "median_ms": surf_ms,
            "inside_faces": surf_faces[0],
            "outside_faces": surf_faces[1],
            "geometry_filter_median_ms": geom_ms,
            "geometry_filter_faces": geom_faces,
        },
    }

    err = sys.stderr
    if tool["type"] == "plane":
        desc = "plane p=({:.3f}, {:.3f}, {:.3f}) n=({:.4f}, {:.4f}, {:.4f})".format(
            *tool["point"], *tool["normal"])
    elif tool["type"] == "surface":
        desc = "surface " + tool["path"]
    else:
        desc = "sphere c=({:.3f}, {:.3f}, {:.3f}) r={:g}".format(*tool["centre"], tool["radius"])
    print(f"{args.mesh}: {len(tets)} tets, {len(pts)} points, volume {result['mesh']['volume']:.6g}",
          file=err)
    print(f"{desc}; VTK {result['vtk_version']}, SMP {result['smp']['backend']} x"
          f"{result['smp']['threads']}, {args.reps} reps, load {load}", file=err)
    print(f"{'filter':<26}{'median ms':>10}{'in cells':>10}{'out cells':>10}"
          f"{'in volume':>14}{'out volume':>14}{'sum/mesh-1':>12}", file=err)
    for r in (table, clip):
        s = (r["inside_volume"] + r["outside_volume"]) / result["mesh"]["volume"] - 1
        name = r["filter"] + (" (2 passes)" if r["mode"] == "two_passes" else "")
        print(f"{name:<26}{r['median_ms']:>10.1f}{r['inside_cells']:>10}"
              f"{r['outside_cells']:>10}{r['inside_volume']:>14.6g}{r['outside_volume']:>14.6g}"
              f"{s:>12.1e}", file=err)
        if "note" in r:
            print(f"  note: {r['note']}", file=err)
    print(f"{'vtkDataSetSurfaceFilter':<26}{surf_ms:>10.1f}  (both halves: {surf_faces[0]} + "
          f"{surf_faces[1]} faces)", file=err)
    print(f"{'vtkGeometryFilter':<26}{geom_ms:>10.1f}  (both halves)", file=err)

    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
