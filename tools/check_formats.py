#!/usr/bin/env python3
"""Cross-tool check of resect's mesh files against Gmsh, meshio and VTK.

    tools/check_formats.py RESECT_BINARY MESH.msh WORK_DIR

1. resect partitions MESH with two planes and writes a report (the reference).
2. Every format resect writes (.vtu ASCII/base64/zlib, .vtk ASCII/binary, .msh 4.1
   ASCII/binary and 2.2, Medit .mesh, TetGen .node/.ele) is read by each peer that
   reads it (meshio all of them; VTK the .vtu and .vtk; Gmsh the .msh): the tets,
   materials and codes must equal the reference cell for cell (as sets where a peer
   regroups elements), and each region's volume, recomputed here with numpy, must
   match the report to 1e-9.
3. The peers write the files users bring (meshio zlib/LZMA .vtu, mixed cells;
   VTK appended raw/base64, LZ4, inline zlib, legacy binary with field data; Gmsh
   2.2 and 4.1 resaves, ASCII and binary): `resect mesh info --json` of each must
   list the report's regions (code string, tets) and volumes.
4. The vessel centerlines beside MESH (vessels/*_centerline.vtp), and each written
   again by VTK (appended raw and ASCII, with a radius array): `resect mesh info
   --json` must give VTK's point, line and segment counts, its bounds exactly, the
   polylines' total length to 1e-9 and the radius range.

Prints one line per file and "check_formats: N files agree"; exits 1 at the first
disagreement, naming the file, the peer and what differs.
"""
import glob
import json
import os
import re
import subprocess
import sys

import gmsh
import meshio
import numpy as np
import vtk
from vtk.util.numpy_support import vtk_to_numpy

OPS = ["plane:58,11,0,1,0,0", "plane:58,11,0,0.6,0.8,0"]


def fail(what):
    print(f"check_formats: FAILED: {what}", file=sys.stderr)
    sys.exit(1)


def run(resect, *args):
    r = subprocess.run([resect, *args], capture_output=True, text=True)
    if r.returncode != 0:
        fail(f"resect {' '.join(args)}: {r.stderr.strip()}")
    return r.stdout


def code_value(bits):
    """The report's string: character k is the side of operation k."""
    return sum(1 << k for k, ch in enumerate(bits) if ch == "1")


def parse_group(name):
    """material=<id> code=<bits> as resect names Gmsh groups and Medit references."""
    mat = re.search(r"material=(\d+)", name)
    code = re.search(r"code=([01]+)", name)
    return int(mat.group(1)), code_value(code.group(1))


def volumes(points, tets):
    p = points[tets]
    return np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0])) / 6.0


class Cells:
    """Points, tets, material and code per tet, as one peer read them."""

    def __init__(self, points, tets, material, code):
        self.points = np.asarray(points, dtype=float)
        self.tets = np.asarray(tets, dtype=np.int64)
        self.material = np.asarray(material, dtype=np.int64).ravel()
        self.code = np.asarray(code, dtype=np.int64).ravel()

    def rows(self):
        """Cells as sorted (x of each corner, material, code) rows: independent of
        the point and cell numbering a peer chose."""
        corners = self.points[self.tets].reshape(len(self.tets), 12)
        key = np.column_stack([corners, self.material, self.code])
        return key[np.lexsort(key.T[::-1])]


def from_meshio(path):
    m = meshio.read(path)
    tet_blocks = [i for i, c in enumerate(m.cells) if c.type == "tetra"]
    tets = np.concatenate([m.cells[i].data for i in tet_blocks])
    data = {k: np.concatenate([v[i] for i in tet_blocks]).ravel() for k, v in m.cell_data.items()}
    if "code" in data:
        return Cells(m.points, tets, data["material"], data["code"])
    if "gmsh:physical" in data:
        names = {int(tag): name for name, (tag, dim) in m.field_data.items() if dim == 3}
        groups = np.array([parse_group(names[int(t)]) for t in data["gmsh:physical"]])
        return Cells(m.points, tets, groups[:, 0], groups[:, 1])
    if "medit:ref" in data:
        groups = medit_groups(path)
        pairs = np.array([groups[int(r)] for r in data["medit:ref"]])
        return Cells(m.points, tets, pairs[:, 0], pairs[:, 1])
    if "tetgen:ref" in data:
        return Cells(m.points, tets, data["tetgen:ref"], data["tetgen:ref2"])
    fail(f"{path}: meshio found none of code, gmsh:physical, medit:ref, tetgen:ref")


def medit_groups(path):
    groups = {}
    with open(path) as f:
        for line in f:
            if line.startswith("# resect-group "):
                ref, name = line[len("# resect-group "):].split(" ", 1)
                groups[int(ref)] = parse_group(name)
    return groups


def from_vtk(path):
    if path.endswith(".vtu"):
        r = vtk.vtkXMLUnstructuredGridReader()
    else:
        r = vtk.vtkUnstructuredGridReader()
        r.ReadAllScalarsOn()
    r.SetFileName(path)
    r.Update()
    g = r.GetOutput()
    conn = vtk_to_numpy(g.GetCells().GetConnectivityArray()).reshape(-1, 4)
    types = vtk_to_numpy(g.GetCellTypes())
    if not (types == 10).all():
        fail(f"{path}: VTK reads cell types {sorted(set(types))}, expected tetrahedra only")
    cd = g.GetCellData()
    return Cells(vtk_to_numpy(g.GetPoints().GetData()), conn,
                 vtk_to_numpy(cd.GetArray("material")), vtk_to_numpy(cd.GetArray("code")))


def from_gmsh(path):
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.open(path)
    tags, coords, _ = gmsh.model.mesh.getNodes()
    index = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(len(tags))
    points = coords.reshape(-1, 3)
    tets, mats, codes = [], [], []
    for dim, tag in gmsh.model.getPhysicalGroups(3):
        mat, code = parse_group(gmsh.model.getPhysicalName(dim, tag))
        for e in gmsh.model.getEntitiesForPhysicalGroup(dim, tag):
            _, _, nodes = gmsh.model.mesh.getElements(dim, e)
            t = index[np.concatenate(nodes).astype(np.int64)].reshape(-1, 4)
            tets.append(t)
            mats += [mat] * len(t)
            codes += [code] * len(t)
    gmsh.finalize()
    return Cells(points, np.concatenate(tets), mats, codes)


def compare(ref, cells, report, what):
    if len(cells.tets) != len(ref.tets):
        fail(f"{what}: {len(cells.tets)} tets, expected {len(ref.tets)}")
    a, b = ref.rows(), cells.rows()
    # Coordinates: ASCII writers print 11 (VTK) to 17 significant digits.
    if not np.allclose(a[:, :12], b[:, :12], rtol=0, atol=1e-9 * np.abs(ref.points).max()):
        fail(f"{what}: tet corners differ from the reference")
    if not (a[:, 12:] == b[:, 12:]).all():
        fail(f"{what}: materials or codes differ from the reference")
    vol = volumes(cells.points, cells.tets)
    for r in report["regions"]:
        c = code_value(r["code"])
        got = vol[cells.code == c].sum()
        if abs(got - r["volume"]) > 1e-9 * abs(r["volume"]):
            fail(f"{what}: region {r['code']} volume {got}, the report says {r['volume']}")


def check_resect_reads(resect, path, report, what, with_codes=True):
    info = json.loads(run(resect, "mesh", "info", "--json", path))
    want = sorted((r["code"], r["tets"], r["volume"]) for r in report["regions"])
    if not with_codes:
        total = sum(v for _, _, v in want)
        if abs(info["volume"] - total) > 1e-9 * total or info["tets"] != sum(t for _, t, _ in want):
            fail(f"{what}: resect reads {info['tets']} tets, volume {info['volume']}")
        return
    got = sorted((r["code"], r["tets"], r["volume"]) for r in info.get("regions", []))
    if [(c, t) for c, t, _ in got] != [(c, t) for c, t, _ in want]:
        fail(f"{what}: resect reads regions {got}, the report has {want}")
    for (c, _, v), (_, _, w) in zip(got, want):
        if abs(v - w) > 1e-9 * abs(w):
            fail(f"{what}: region {c} volume {v}, the report says {w}")


def peers_write(work, ref_vtu, ref_msh):
    """Files the peers write from resect's reference; (name, carries codes)."""
    p = lambda name: os.path.join(work, name)
    out = []
    m = meshio.read(ref_vtu)
    for comp in ("zlib", "lzma"):
        meshio.write(p(f"meshio_{comp}.vtu"), m, compression=comp)
        out.append((f"meshio_{comp}.vtu", True))
    meshio.write(p("meshio_binary.vtk"), m)
    out.append(("meshio_binary.vtk", True))
    # Mixed cells: the boundary triangles first, with their own cell data.
    tets = m.cells[0].data
    faces = np.sort(np.concatenate([tets[:, [1, 2, 3]], tets[:, [0, 2, 3]], tets[:, [0, 1, 3]], tets[:, [0, 1, 2]]]), axis=1)
    uniq, counts = np.unique(faces, axis=0, return_counts=True)
    tri = uniq[counts == 1]
    zeros = np.zeros(len(tri), dtype=np.int64)
    mixed = meshio.Mesh(m.points, [("triangle", tri), ("tetra", tets)],
                        cell_data={k: [zeros, v[0].ravel()] for k, v in m.cell_data.items()})
    meshio.write(p("meshio_mixed.vtu"), mixed)
    out.append(("meshio_mixed.vtu", True))
    r = vtk.vtkXMLUnstructuredGridReader()
    r.SetFileName(ref_vtu)
    r.Update()
    grid = r.GetOutput()
    for name, appended, encode, comp in [
        ("vtk_appended_raw.vtu", True, False, None),
        ("vtk_appended_base64_lzma.vtu", True, True, "lzma"),
        ("vtk_appended_lz4.vtu", True, False, "lz4"),
        ("vtk_inline_zlib.vtu", False, True, "zlib"),
    ]:
        w = vtk.vtkXMLUnstructuredGridWriter()
        w.SetFileName(p(name))
        w.SetInputData(grid)
        (w.SetDataModeToAppended if appended else w.SetDataModeToBinary)()
        w.SetEncodeAppendedData(int(encode))
        {None: w.SetCompressorTypeToNone, "zlib": w.SetCompressorTypeToZLib,
         "lz4": w.SetCompressorTypeToLZ4, "lzma": w.SetCompressorTypeToLZMA}[comp]()
        w.Write()
        out.append((name, True))
    g = vtk.vtkUnstructuredGrid()
    g.DeepCopy(grid)
    note = vtk.vtkStringArray()
    note.SetName("note")
    note.InsertNextValue("written by VTK")
    g.GetFieldData().AddArray(note)
    w = vtk.vtkUnstructuredGridWriter()
    w.SetFileName(p("vtk_field_binary.vtk"))
    w.SetInputData(g)
    w.SetFileTypeToBinary()
    w.Write()
    out.append(("vtk_field_binary.vtk", True))
    for name, version, binary in [("gmsh_22.msh", 2.2, 0), ("gmsh_22_binary.msh", 2.2, 1),
                                  ("gmsh_41.msh", 4.1, 0), ("gmsh_41_binary.msh", 4.1, 1)]:
        gmsh.initialize()
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(ref_msh)
        gmsh.option.setNumber("Mesh.MshFileVersion", version)
        gmsh.option.setNumber("Mesh.Binary", binary)
        gmsh.write(p(name))
        gmsh.finalize()
        out.append((name, True))
    return out


def check_centerlines(resect, folder, work):
    """Every centerline in `folder` (the liver's .vtp files), and the same lines
    written again by VTK appended raw and ASCII with a radius array, as VTK reads
    them and as `resect mesh info --json` does: counts, bounds, total length."""
    files = sorted(glob.glob(os.path.join(folder, "*_centerline.vtp")))
    if not files:
        fail(f"no *_centerline.vtp in {folder}")
    n = 0
    for path in files:
        r = vtk.vtkXMLPolyDataReader()
        r.SetFileName(path)
        r.Update()
        poly = r.GetOutput()
        # A radius array, then VTK writes the file again two other ways.
        pts = vtk_to_numpy(poly.GetPoints().GetData()).astype(np.float64)
        radius = vtk.vtkDoubleArray()
        radius.SetName("Radius")
        for i in range(len(pts)):
            radius.InsertNextValue(1.0 + (i % 7) * 0.25)
        poly.GetPointData().AddArray(radius)
        stem = os.path.splitext(os.path.basename(path))[0]
        variants = [(path, False)]
        for mode in ("appended", "ascii"):
            out = os.path.join(work, f"{stem}_{mode}.vtp")
            w = vtk.vtkXMLPolyDataWriter()
            w.SetFileName(out)
            w.SetInputData(poly)
            {"appended": w.SetDataModeToAppended, "ascii": w.SetDataModeToAscii}[mode]()
            w.SetEncodeAppendedData(0)
            if w.Write() != 1:
                fail(f"VTK could not write {out}")
            variants.append((out, True))
        conn = vtk_to_numpy(poly.GetLines().GetConnectivityArray())
        offs = vtk_to_numpy(poly.GetLines().GetOffsetsArray())
        segments = sum(int(offs[k + 1] - offs[k]) - 1 for k in range(len(offs) - 1))
        length = 0.0
        for k in range(len(offs) - 1):
            ids = conn[offs[k]:offs[k + 1]]
            length += float(np.linalg.norm(np.diff(pts[ids], axis=0), axis=1).sum())
        for f, with_radius in variants:
            info = json.loads(run(resect, "mesh", "info", f, "--json"))
            what = f"resect reading {os.path.basename(f)}"
            want = (poly.GetNumberOfPoints(), poly.GetNumberOfLines(), segments)
            got = (info["points"], info["lines"], info["segments"])
            if got != want:
                fail(f"{what}: points, lines, segments {got}, VTK {want}")
            if info["bounds"]["min"] != pts.min(0).tolist() or info["bounds"]["max"] != pts.max(0).tolist():
                fail(f"{what}: bounds {info['bounds']}, VTK {pts.min(0)} {pts.max(0)}")
            if abs(info["length"] - length) > 1e-9 * length:
                fail(f"{what}: length {info['length']}, VTK's points give {length}")
            if with_radius != (info["radius"] is not None):
                fail(f"{what}: radius {info['radius']}")
            if with_radius and (info["radius"]["min"], info["radius"]["max"]) != (1.0, 2.5):
                fail(f"{what}: radius range {info['radius']}")
            n += 1
    print(f"  resect read {n} centerlines (the liver's and VTK's rewrites): VTK's counts, bounds and lengths")
    return n


def main():
    resect, mesh, work = sys.argv[1:4]
    os.makedirs(work, exist_ok=True)
    p = lambda name: os.path.join(work, name)
    ops = sum((["--op", o] for o in OPS), [])
    run(resect, "partition", mesh, *ops, "--out", p("ref.vtu"), "--report", p("report.json"))
    report = json.load(open(p("report.json")))
    ref = from_vtk(p("ref.vtu"))
    n = 0
    # resect writes, the peers read.
    written = [("r.vtu", []), ("r_b64.vtu", ["--binary"]), ("r_zlib.vtu", ["--compress"]),
               ("r.vtk", []), ("r_bin.vtk", ["--binary"]), ("r.msh", []),
               ("r_bin.msh", ["--binary"]), ("r22.msh", ["--msh22"]), ("r.mesh", []), ("r.node", [])]
    for name, flags in written:
        run(resect, "mesh", "convert", p("ref.vtu"), p(name), *flags)
        readers = [("meshio", from_meshio)]
        if name.endswith((".vtu", ".vtk")):
            readers.append(("VTK", from_vtk))
        if name.endswith(".msh"):
            readers.append(("Gmsh", from_gmsh))
        for peer, read in readers:
            compare(ref, read(p(name)), report, f"{name} read by {peer}")
        print(f"  resect wrote {name}: {', '.join(r for r, _ in readers)} read the same cells, codes, materials, volumes")
        n += 1
    # The peers write, resect reads.
    for name, codes in peers_write(work, p("ref.vtu"), p("r.msh")):
        check_resect_reads(resect, p(name), report, f"resect reading {name}", codes)
        print(f"  resect read {name}: the report's regions and volumes")
        n += 1
    # Vessel centerlines: the liver sample's, beside the mesh.
    n += check_centerlines(resect, os.path.join(os.path.dirname(mesh), "vessels"), work)
    print(f"check_formats: {n} files agree")


if __name__ == "__main__":
    main()
