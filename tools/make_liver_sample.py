#!/usr/bin/env python3
"""Builds the compact real-liver sample in assets/liver-spl/ from the SPL liver data set.

Usage: make_liver_sample.py SOURCE_DIR [OUT_DIR]

SOURCE_DIR is the team's converted SPL Liver Atlas folder (the one holding
liver_surface.stl, segments/, vessels/ and tet/liver_spl_50k.msh); OUT_DIR
defaults to assets/liver-spl beside this script's repository. Needs numpy and
meshio (tools/deps.sh's venv). The output is byte-for-byte reproducible.

What changes, and why it stays faithful:
- the 50k-tet Gmsh 4.1 ASCII mesh becomes Gmsh 2.2 binary (32-bit tags, the
  same f64 coordinates, tets and boundary triangles in the same order);
- binary STL surfaces become binary PLY with shared float32 vertices (STL holds
  float32 already, so no coordinate changes; vertices are welded by exact bit
  pattern, as resect's STL reader does);
- the centerline .vtp files are copied unchanged;
- sample.json states the figures the repository's test checks: counts and
  volumes computed here with numpy, and the upstream validation figures.
"""

import hashlib
import json
import shutil
import struct
import sys
from pathlib import Path

import meshio
import numpy as np

SEGMENTS = ["I", "II", "III", "IVa", "IVb", "V", "VI", "VII", "VIII"]
MESH_NAME = "liver_50k.msh"


def read_stl(path):
    """Triangles of a binary STL as (n, 3, 3) float32."""
    data = path.read_bytes()
    (n,) = struct.unpack_from("<I", data, 80)
    if len(data) != 84 + 50 * n:
        sys.exit(f"{path}: expected a binary STL of {n} triangles ({84 + 50 * n} bytes), found {len(data)} bytes")
    rec = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    return np.frombuffer(data, dtype=rec, count=n, offset=84)["v"].copy()


def weld(tris):
    """Shared vertices (first-appearance order) and triangle indices."""
    flat = tris.reshape(-1, 3)
    keys = np.ascontiguousarray(flat).view(np.uint32).reshape(-1, 3)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    positions = flat[first[order]]
    return positions, rank[inverse.reshape(-1)].reshape(-1, 3).astype("<i4")


def signed_volume(positions, faces):
    p = positions.astype(np.float64)[faces]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def write_ply(path, positions, faces):
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        "comment SPL Liver Atlas (modified version; see README.md)\n"
        f"element vertex {len(positions)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rec = np.zeros(len(faces), dtype=np.dtype([("n", "u1"), ("i", "<i4", 3)]))
    rec["n"] = 3
    rec["i"] = faces
    path.write_bytes(header.encode() + positions.astype("<f4").tobytes() + rec.tobytes())


def surface(src, dst):
    """Converts one STL to PLY; returns its stated figures."""
    positions, faces = weld(read_stl(src))
    write_ply(dst, positions, faces)
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    return {
        "vertices": len(positions),
        "triangles": len(faces),
        "volume_mm3": signed_volume(positions, faces),
        "bounds": [float(x) for x in np.concatenate([lo, hi])],
    }


def write_msh22_binary(path, points, tets, tris):
    """Gmsh 2.2 binary: physical 1 "liver" for tets, 2 "boundary" for triangles."""
    out = bytearray(b"$MeshFormat\n2.2 1 8\n")
    out += struct.pack("<i", 1) + b"\n$EndMeshFormat\n"
    out += b'$PhysicalNames\n2\n2 2 "boundary"\n3 1 "liver"\n$EndPhysicalNames\n'
    out += f"$Nodes\n{len(points)}\n".encode()
    node = np.zeros(len(points), dtype=np.dtype([("tag", "<i4"), ("x", "<f8", 3)]))
    node["tag"] = np.arange(1, len(points) + 1)
    node["x"] = points
    out += node.tobytes() + b"\n$EndNodes\n"
    out += f"$Elements\n{len(tris) + len(tets)}\n".encode()
    tag = 1
    for etype, phys, cells in [(2, 2, tris), (4, 1, tets)]:
        n = cells.shape[1]
        out += struct.pack("<iii", etype, len(cells), 2)
        rec = np.zeros((len(cells), 3 + n), dtype="<i4")
        rec[:, 0] = np.arange(tag, tag + len(cells))
        rec[:, 1] = phys
        rec[:, 2] = phys
        rec[:, 3:] = cells + 1
        out += rec.tobytes()
        tag += len(cells)
    out += b"\n$EndElements\n"
    path.write_bytes(bytes(out))


def tet_mesh(src, dst):
    m = meshio.read(src)
    cells = {c.type: c.data for c in m.cells}
    points = m.points.astype(np.float64)
    tets, tris = cells["tetra"].astype(np.int64), cells["triangle"].astype(np.int64)
    write_msh22_binary(dst, points, tets, tris)
    p = points[tets]
    vols = np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0])) / 6.0
    return {
        "vertices": len(points),
        "tets": len(tets),
        "boundary_triangles": len(tris),
        "volume_mm3": float(vols.sum()),
        "min_tet_volume_mm3": float(vols.min()),
        "max_tet_volume_mm3": float(vols.max()),
    }


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    src = Path(sys.argv[1])
    out = Path(sys.argv[2]) if len(sys.argv) == 3 else Path(__file__).resolve().parent.parent / "assets/liver-spl"
    for need in ["liver_surface.stl", "tet/liver_spl_50k.msh", "tet/liver_spl_50k_validation.json"]:
        if not (src / need).is_file():
            sys.exit(f"{src / need}: missing; expected the SPL liver data folder as the first argument")
    for sub in ["segments", "vessels"]:
        (out / sub).mkdir(parents=True, exist_ok=True)
    stated = {"mesh": {"file": MESH_NAME, **tet_mesh(src / "tet/liver_spl_50k.msh", out / MESH_NAME)}}
    upstream = json.loads((src / "tet/liver_spl_50k_validation.json").read_text())
    stated["mesh"]["upstream_validation"] = {
        k: upstream[k]
        for k in ["n_nodes", "n_tets", "faces_shared_by_2", "faces_boundary_1", "total_volume_mm3",
                  "min_tet_volume_mm3", "max_tet_volume_mm3", "dihedral_min_deg"]
    }
    stated["liver_surface"] = {"file": "liver_surface.ply", **surface(src / "liver_surface.stl", out / "liver_surface.ply")}
    stated["segments"] = {}
    for s in SEGMENTS:
        f = f"segments/segment_{s}.ply"
        stated["segments"][s] = {"file": f, **surface(src / f"segments/segment_{s}.stl", out / f)}
    stated["vessels"] = {}
    for stl in sorted((src / "vessels").glob("*.stl")):
        f = f"vessels/{stl.stem}.ply"
        entry = {"file": f, **surface(stl, out / f)}
        line = stl.with_name(f"{stl.stem}_centerline.vtp")
        if line.is_file():
            shutil.copyfile(line, out / f"vessels/{line.name}")
            entry["centerline"] = f"vessels/{line.name}"
        stated["vessels"][stl.stem] = entry
    (out / "sample.json").write_text(json.dumps(stated, indent=1) + "\n")
    files = sorted(p for p in out.rglob("*") if p.is_file() and p.name not in ("SHA256SUMS", "README.md"))
    sums = "".join(f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {p.relative_to(out)}\n" for p in files)
    (out / "SHA256SUMS").write_text(sums)
    total = sum(p.stat().st_size for p in files)
    print(f"wrote {len(files)} files, {total / 1e6:.2f} MB, to {out}")


if __name__ == "__main__":
    main()
