#!/usr/bin/env python3
"""An independent second opinion on a partitioned tet mesh: conformity and region volumes.

resect writes a partitioned mesh with two cell arrays: ``code`` (Int64, bit k set
when the tet is inside operation k) and ``material``.  This script reads such a
file (any format meshio reads) and recomputes everything from the points and the
tets alone, with numpy and no code shared with resect.  It prints one JSON object:

* ``conformity``: the mesh is a conforming complex of positive tets —
  ``nonpositive_tets`` (signed volume <= 0), ``duplicate_vertices`` (points with
  identical coordinates), ``overfull_faces`` (triangles in more than two tets),
  ``same_orientation_faces`` (interior triangles whose two tets do not see them
  with opposite orientation, i.e. overlapping tets), ``boundary_faces`` and
  ``open_boundary_edges`` (directed edges of the outward boundary without their
  reverse), ``hanging_vertices`` (boundary vertices lying on a boundary triangle
  they are not a corner of: T-junctions), and ``ok``;
* ``codes``: for each code present, its tet count and volume (and, when the file
  has ``material``, the same split by material);
* ``operations``: for each bit k up to the highest set, the tets and volume inside
  and outside operation k, to compare with resect's per-operation figures;
* totals; with ``--volume V``, ``conservation``: the regions' volumes add up to V
  (the mesh before partitioning) within a relative 1e-9;
* ``ok``: every check above holds.

Volumes are in the mesh's units cubed (mm³ for the liver meshes; mL = mm³ / 1000).

Use (numpy and meshio only; tools/deps.sh's ``resect_peer_venv`` makes a venv):

    python tools/check_partition.py partition.vtu [--volume V] [--code-array code]
        [--material-array material]

Exit codes: 0 ok, 1 a check failed (the JSON says which), 2 file unreadable /
without tets / without the code array, 3 Python modules missing.
"""

import argparse
import json
import os
import sys

try:
    import numpy as np
    import meshio
except ImportError as e:
    print(f"check_partition: missing Python module ({e}); run: pip install meshio numpy",
          file=sys.stderr)
    sys.exit(3)


def fail(msg, code=2):
    print(f"check_partition: {msg}", file=sys.stderr)
    sys.exit(code)


def tet_volumes(pts, tets):
    a, b, c, d = (pts[tets[:, i]] for i in range(4))
    return np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) / 6.0


def tet_cells(m, name, required):
    """Concatenate a cell array over the tetra blocks of a meshio mesh."""
    blocks = m.cell_data.get(name)
    if blocks is None:
        if required:
            have = ", ".join(sorted(m.cell_data)) or "none"
            raise ValueError(f"no {name!r} cell array (cell arrays: {have})")
        return None
    parts = [np.asarray(blocks[i]).reshape(len(c.data), -1)[:, 0]
             for i, c in enumerate(m.cells) if c.type == "tetra"]
    return np.concatenate(parts)


# Outward faces of a positive tet (a, b, c, d): the face opposite each vertex,
# ordered so that its right-hand normal points away from that vertex.
OUTWARD_FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])


def rows_as_keys(a):
    """One hashable-by-numpy void value per row of an int64 array."""
    a = np.ascontiguousarray(a, dtype=np.int64)
    return a.view(np.dtype((np.void, a.dtype.itemsize * a.shape[1]))).ravel()


def face_checks(tets):
    """Counts of triangles in more than two tets, interior triangles seen with the same
    orientation from both sides, boundary triangles and boundary directed edges
    without their reverse."""
    faces = tets[:, OUTWARD_FACES].reshape(-1, 3)
    ordered = np.sort(faces, axis=1)
    # Orientation of each face relative to its sorted vertex order: the parity of
    # the permutation (number of inversions) says whether sorting flipped it.
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    flipped = ((a > b).astype(int) + (a > c) + (b > c)) % 2
    sign = 1 - 2 * flipped
    _, inv, count = np.unique(rows_as_keys(ordered), return_inverse=True, return_counts=True)
    inv = inv.ravel()
    sign_sum = np.bincount(inv, weights=sign, minlength=len(count))
    boundary = faces[count[inv] == 1]
    edges = boundary[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    n = int(tets.max()) + 1 if len(tets) else 1
    # A closed, consistently oriented boundary uses each directed edge as often as
    # its reverse.
    keys, fwd_n = np.unique(edges[:, 0] * n + edges[:, 1], return_counts=True)
    rkeys, rev_n = np.unique(edges[:, 1] * n + edges[:, 0], return_counts=True)
    partner = np.zeros(len(keys), dtype=np.int64)
    if len(rkeys):
        pos = np.minimum(np.searchsorted(rkeys, keys), len(rkeys) - 1)
        hit = rkeys[pos] == keys
        partner[hit] = rev_n[pos[hit]]
    return {
        "overfull_faces": int((count > 2).sum()),
        "same_orientation_faces": int(((count == 2) & (sign_sum != 0)).sum()),
        "interior_faces": int((count == 2).sum()),
        "boundary_faces": int(len(boundary)),
        "boundary": boundary,
        "open_boundary_edges": int(np.abs(fwd_n - partner).sum()),
    }


def hanging_vertices(pts, faces, rel=1e-9):
    """Boundary vertices lying on a boundary triangle that does not have them as a
    corner (T-junctions: a split edge or face on one side only leaves both sides'
    triangles unmatched, so the hanging vertex and the unsplit triangle are both on
    the boundary). Within rel x the bounding-box diagonal."""
    if not len(faces):
        return 0
    tri = pts[faces]
    diag = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))) or 1.0
    h = max(float(np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2).max()), diag * 1e-6)
    lo = pts.min(axis=0)
    verts = np.unique(faces)
    vc = np.floor((pts[verts] - lo) / h).astype(np.int64)
    dims = vc.max(axis=0) + 3

    def key(c):
        return (c[:, 0] * dims[1] + c[:, 1]) * dims[2] + c[:, 2]

    vkey = key(vc)
    order = np.argsort(vkey, kind="stable")
    vkey, verts = vkey[order], verts[order]
    # Every triangle is at most h wide, so its bounding box touches at most two cells
    # per axis.
    fmin = np.floor((tri.min(axis=1) - lo) / h).astype(np.int64)
    fmax = np.floor((tri.max(axis=1) - lo) / h).astype(np.int64)
    found = set()
    for off in np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)]):
        cell = fmin + off
        sel = np.nonzero(np.all(cell <= fmax, axis=1))[0]
        k = key(cell[sel])
        start, end = np.searchsorted(vkey, k, "left"), np.searchsorted(vkey, k, "right")
        for chunk in np.array_split(np.arange(len(sel)), max(1, int((end - start).sum()) // 2_000_000 + 1)):
            n = end[chunk] - start[chunk]
            f = np.repeat(sel[chunk], n)
            first = np.repeat(start[chunk] - np.concatenate([[0], np.cumsum(n)[:-1]]), n)
            v = verts[first + np.arange(int(n.sum()))]
            keep = np.all(faces[f] != v[:, None], axis=1)
            f, v = f[keep], v[keep]
            a, b, c = tri[f, 0], tri[f, 1], tri[f, 2]
            p = pts[v]
            nrm = np.cross(b - a, c - a)
            nn = np.einsum("ij,ij->i", nrm, nrm)
            ok = nn > 0
            near = np.abs(np.einsum("ij,ij->i", nrm, p - a)) <= rel * diag * np.sqrt(nn)
            u = np.einsum("ij,ij->i", nrm, np.cross(c - b, p - b))
            w = np.einsum("ij,ij->i", nrm, np.cross(a - c, p - c))
            eps = -rel * nn
            inside = ok & near & (u >= eps) & (w >= eps) & (nn - u - w >= eps)
            found.update(v[inside].tolist())
    return len(found)


def conformity(pts, tets, signed):
    """Positive tets, no duplicate vertices, a conforming face structure and a closed
    boundary, counted from the points and tets alone."""
    used = np.unique(tets)
    # Adding 0.0 turns -0.0 into 0.0, so equal coordinates have equal bits.
    same = rows_as_keys((pts[used] + 0.0).view(np.int64))
    dup = len(used) - len(np.unique(same)) if len(used) else 0
    out = {
        "nonpositive_tets": int((signed <= 0).sum()),
        "duplicate_vertices": int(dup),
        **face_checks(tets),
    }
    out["hanging_vertices"] = hanging_vertices(pts, out.pop("boundary"))
    out["ok"] = (out["nonpositive_tets"] == 0 and out["duplicate_vertices"] == 0
                 and out["overfull_faces"] == 0 and out["same_orientation_faces"] == 0
                 and out["open_boundary_edges"] == 0 and out["hanging_vertices"] == 0)
    return out


def group(keys, vol):
    """Per distinct key: (key, count, volume), keys sorted."""
    uniq, inv = np.unique(keys, return_inverse=True)
    counts = np.bincount(inv, minlength=len(uniq))
    sums = np.bincount(inv, weights=vol, minlength=len(uniq))
    return uniq, counts, sums


def analyse(m, code_name="code", material_name="material"):
    tets = [c.data for c in m.cells if c.type == "tetra"]
    if not tets or sum(len(t) for t in tets) == 0:
        kinds = sorted({c.type for c in m.cells}) or ["none"]
        raise ValueError(f"no tetra cells (cell types: {', '.join(kinds)})")
    tets = np.concatenate(tets).astype(np.int64)
    pts = np.asarray(m.points, dtype=np.float64)[:, :3]
    signed = tet_volumes(pts, tets)
    vol = np.abs(signed)
    code = tet_cells(m, code_name, True).astype(np.int64)
    if code.min() < 0:
        raise ValueError(f"negative {code_name!r} values (min {code.min()})")
    mat = tet_cells(m, material_name, False)

    width = max(1, int(code.max()).bit_length())
    out_codes = []
    uniq, counts, sums = group(code, vol)
    for c, n, v in zip(uniq.tolist(), counts.tolist(), sums.tolist()):
        entry = {"code": c, "bits": format(c, f"0{width}b"), "tets": n, "volume": v}
        if mat is not None:
            sel = code == c
            mu, mn, mv = group(mat[sel], vol[sel])
            entry["materials"] = {str(k): {"tets": int(a), "volume": float(b)}
                                  for k, a, b in zip(mu.tolist(), mn, mv)}
        out_codes.append(entry)

    ops = []
    for k in range(width if code.max() > 0 else 0):
        inside = (code >> k) & 1 == 1
        ops.append({"op": k, "inside_tets": int(inside.sum()),
                    "inside_volume": float(vol[inside].sum()),
                    "outside_tets": int((~inside).sum()),
                    "outside_volume": float(vol[~inside].sum())})

    result = {
        "tets": int(len(tets)),
        "points": int(len(pts)),
        "volume": float(vol.sum()),
        "negative_tets": int((signed < 0).sum()),
        "zero_volume_tets": int((signed == 0).sum()),
        "conformity": conformity(pts, tets, signed),
        "codes": out_codes,
        "operations": ops,
    }
    if mat is not None:
        mu, mn, mv = group(mat, vol)
        result["materials"] = {str(k): {"tets": int(a), "volume": float(b)}
                               for k, a, b in zip(mu.tolist(), mn, mv)}
    return result


def main():
    ap = argparse.ArgumentParser(description="Per-code tet count and volume of a partitioned mesh (JSON).")
    ap.add_argument("mesh", help="mesh file with a per-tet code array (.vtu written by resect)")
    ap.add_argument("--volume", type=float,
                    help="volume of the mesh before partitioning: the regions must add up to it")
    ap.add_argument("--code-array", default="code")
    ap.add_argument("--material-array", default="material")
    args = ap.parse_args()
    if not os.path.isfile(args.mesh):
        fail(f"cannot read {args.mesh}: no such file")
    try:
        m = meshio.read(args.mesh)
    except Exception as e:
        fail(f"cannot read {args.mesh}: {type(e).__name__}: {e}")
    try:
        result = analyse(m, args.code_array, args.material_array)
    except ValueError as e:
        fail(f"{args.mesh}: {e}")
    result = {"file": args.mesh, **result}
    ok = result["conformity"]["ok"]
    if args.volume is not None:
        total = sum(e["volume"] for e in result["codes"])
        rel = abs(total - args.volume) / abs(args.volume) if args.volume else abs(total)
        result["conservation"] = {"expected": args.volume, "regions": total,
                                  "relative_error": rel, "ok": rel <= 1e-9}
        ok = ok and result["conservation"]["ok"]
    result["ok"] = bool(ok)
    json.dump(result, sys.stdout, indent=1)
    sys.stdout.write("\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
