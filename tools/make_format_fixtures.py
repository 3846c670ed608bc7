#!/usr/bin/env python3
"""Regenerates tests/fixtures/io/peers/: small files written by Gmsh, meshio and VTK.

Gmsh meshes two unit boxes side by side (two materials, with their boundary
triangles); resect partitions the tets with two planes and writes ref.vtu (the
reference the Rust tests compare with); then each peer writes the variants users
meet: compressed (zlib, LZ4, LZMA), appended (raw, base64), binary, legacy .vtk
with field data, mixed cells, Gmsh 2.2 and 4.1; and VTK writes centerlines (.vtp).

    tools/make_format_fixtures.py RESECT_BINARY [OUT_DIR]

Needs gmsh, meshio and vtk (tools/requirements-peer.txt).
"""
import os
import subprocess
import sys

import gmsh
import meshio
import numpy as np
import vtk

OPS = ["plane:0.9,0.5,0.5,1,0,0", "plane:1,0.5,0.5,0,1,0.3"]


def gmsh_boxes(path_msh):
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("boxes")
    a = gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
    b = gmsh.model.occ.addBox(1, 0, 0, 1, 1, 1)
    gmsh.model.occ.fragment([(3, a)], [(3, b)])
    gmsh.model.occ.synchronize()
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.6)
    gmsh.option.setNumber("Mesh.MeshSizeMax", 0.6)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    vols = [t for _, t in gmsh.model.getEntities(3)]
    for v in vols:
        gmsh.model.addPhysicalGroup(3, [v], v)
    surfs = [t for _, t in gmsh.model.getEntities(2)]
    gmsh.model.addPhysicalGroup(2, surfs, 100)
    gmsh.model.mesh.generate(3)
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.write(path_msh)
    gmsh.finalize()


def gmsh_resave(src, dst, version, binary):
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.open(src)
    gmsh.option.setNumber("Mesh.MshFileVersion", version)
    gmsh.option.setNumber("Mesh.Binary", 1 if binary else 0)
    gmsh.write(dst)
    gmsh.finalize()


def vtk_xml(grid, path, mode, encode, compressor):
    w = vtk.vtkXMLUnstructuredGridWriter()
    w.SetFileName(path)
    w.SetInputData(grid)
    {"appended": w.SetDataModeToAppended, "binary": w.SetDataModeToBinary}[mode]()
    w.SetEncodeAppendedData(1 if encode else 0)
    {
        None: w.SetCompressorTypeToNone,
        "zlib": w.SetCompressorTypeToZLib,
        "lz4": w.SetCompressorTypeToLZ4,
        "lzma": w.SetCompressorTypeToLZMA,
    }[compressor]()
    assert w.Write() == 1, path


def vtk_legacy_with_field_data(grid, path, binary):
    g = vtk.vtkUnstructuredGrid()
    g.DeepCopy(grid)
    t = vtk.vtkDoubleArray()
    t.SetName("TimeValue")
    t.InsertNextValue(0.5)
    g.GetFieldData().AddArray(t)
    s = vtk.vtkStringArray()
    s.SetName("note")
    s.InsertNextValue("written by VTK")
    g.GetFieldData().AddArray(s)
    w = vtk.vtkUnstructuredGridWriter()
    w.SetFileName(path)
    w.SetInputData(g)
    if binary:
        w.SetFileTypeToBinary()
    assert w.Write() == 1, path


def helix_centerline(radius_name, real_type):
    """Two polylines (points 0-7 and 6-11, sharing 6 and 7) along the helix
    p_i = (10 cos 0.3i, 10 sin 0.3i, 2i) with radius 1 + 0.1i: tests/io_formats.rs
    computes the same numbers."""
    pts = vtk.vtkPoints()
    pts.SetDataType(real_type)
    radius = vtk.vtkFloatArray() if real_type == vtk.VTK_FLOAT else vtk.vtkDoubleArray()
    radius.SetName(radius_name)
    for i in range(12):
        pts.InsertNextPoint(10 * np.cos(0.3 * i), 10 * np.sin(0.3 * i), 2.0 * i)
        radius.InsertNextValue(1 + 0.1 * i)
    lines = vtk.vtkCellArray()
    for ids in (range(0, 8), range(6, 12)):
        line = vtk.vtkPolyLine()
        line.GetPointIds().SetNumberOfIds(len(ids))
        for k, i in enumerate(ids):
            line.GetPointIds().SetId(k, i)
        lines.InsertNextCell(line)
    poly = vtk.vtkPolyData()
    poly.SetPoints(pts)
    poly.SetLines(lines)
    poly.GetPointData().AddArray(radius)
    return poly


def vtk_centerline(poly, path, mode, encode, compressor, header64):
    w = vtk.vtkXMLPolyDataWriter()
    w.SetFileName(path)
    w.SetInputData(poly)
    {"appended": w.SetDataModeToAppended, "binary": w.SetDataModeToBinary,
     "ascii": w.SetDataModeToAscii}[mode]()
    w.SetEncodeAppendedData(1 if encode else 0)
    (w.SetHeaderTypeToUInt64 if header64 else w.SetHeaderTypeToUInt32)()
    {None: w.SetCompressorTypeToNone, "lz4": w.SetCompressorTypeToLZ4,
     "zlib": w.SetCompressorTypeToZLib}[compressor]()
    assert w.Write() == 1, path


def centerlines(p):
    """VTK's centerline files: appended raw Float32 with VMTK's radius name and
    UInt64 headers, inline LZ4 Float64 with `Radius`, and ASCII."""
    vmtk = helix_centerline("MaximumInscribedSphereRadius", vtk.VTK_FLOAT)
    vtk_centerline(vmtk, p("vtk_centerline_appended_raw.vtp"), "appended", False, None, True)
    plain = helix_centerline("Radius", vtk.VTK_DOUBLE)
    vtk_centerline(plain, p("vtk_centerline_inline_lz4.vtp"), "binary", True, "lz4", False)
    vtk_centerline(plain, p("vtk_centerline_ascii.vtp"), "ascii", False, None, False)


def main():
    resect = sys.argv[1]
    out = sys.argv[2] if len(sys.argv) > 2 else "tests/fixtures/io/peers"
    os.makedirs(out, exist_ok=True)
    p = lambda name: os.path.join(out, name)
    gmsh_boxes(p("boxes.msh"))
    ops = sum((["--op", o] for o in OPS), [])
    subprocess.run([resect, "partition", p("boxes.msh"), *ops, "--out", p("ref.vtu")],
                   check=True, capture_output=True)
    subprocess.run([resect, "partition", p("boxes.msh"), *ops, "--out", p("ref.msh")],
                   check=True, capture_output=True)
    # VTK: appended raw / base64, compressed with each codec, inline zlib, legacy.
    r = vtk.vtkXMLUnstructuredGridReader()
    r.SetFileName(p("ref.vtu"))
    r.Update()
    grid = r.GetOutput()
    vtk_xml(grid, p("vtk_appended_raw.vtu"), "appended", False, None)
    vtk_xml(grid, p("vtk_appended_base64.vtu"), "appended", True, None)
    vtk_xml(grid, p("vtk_appended_zlib.vtu"), "appended", False, "zlib")
    vtk_xml(grid, p("vtk_appended_lz4.vtu"), "appended", False, "lz4")
    vtk_xml(grid, p("vtk_appended_base64_lzma.vtu"), "appended", True, "lzma")
    vtk_xml(grid, p("vtk_inline_zlib.vtu"), "binary", True, "zlib")
    vtk_legacy_with_field_data(grid, p("vtk_field_ascii.vtk"), False)
    vtk_legacy_with_field_data(grid, p("vtk_field_binary.vtk"), True)
    # meshio: inline base64 compressed with zlib and LZMA (meshio 5.3 has no LZ4), and uncompressed.
    m = meshio.read(p("ref.vtu"))
    meshio.write(p("meshio_zlib.vtu"), m)
    meshio.write(p("meshio_lzma.vtu"), m, compression="lzma")
    meshio.write(p("meshio_none.vtu"), m, compression=None)
    meshio.write(p("meshio_binary.vtk"), m)
    # Mixed cells: the boxes' boundary triangles before the tets, materials named
    # as meshio names Gmsh's physical tags.
    b = meshio.read(p("boxes.msh"))
    mixed = meshio.Mesh(b.points, b.cells, cell_data={"gmsh:physical": b.cell_data["gmsh:physical"]})
    meshio.write(p("meshio_mixed_gmsh_physical.vtu"), mixed)
    # Gmsh: resaves of resect's partitioned .msh, and its own .vtk (CellEntityIds).
    gmsh_resave(p("ref.msh"), p("gmsh_22.msh"), 2.2, False)
    gmsh_resave(p("ref.msh"), p("gmsh_22_binary.msh"), 2.2, True)
    gmsh_resave(p("ref.msh"), p("gmsh_41_binary.msh"), 4.1, True)
    gmsh_resave(p("boxes.msh"), p("gmsh_boxes.vtk"), 4.1, False)
    centerlines(p)
    for f in ("ref.msh",):
        os.remove(p(f))
    print("wrote", sorted(os.listdir(out)))


if __name__ == "__main__":
    main()
