#!/usr/bin/env python3
"""Checks of check_partition.py and vtk_clip_bench.py on a unit-cube tet grid, and that
check_partition.py rejects deliberately broken meshes.

Run with the peer venv (see vtk_clip_bench.py):

    python tools/test_peer_tools.py   (tools/test runs it in the venv of tools/deps.sh)

The vtk_clip_bench checks are skipped when vtk is not installed. The last line is
'N passed, N failed'; the exit code is 1 if any check failed.
"""

import json
import os
import subprocess
import sys
import tempfile

import meshio
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = {"passed": 0, "failed": 0, "skipped": 0}


def check(name, cond, detail=""):
    RESULTS["passed" if cond else "failed"] += 1
    print(f"{'ok  ' if cond else 'FAIL'} {name}{'' if cond else ': ' + str(detail)}")


def cube_grid(k):
    """[0,1]^3 as k^3 cubes, 6 positively oriented tets each (all share the main diagonal)."""
    g = np.linspace(0.0, 1.0, k + 1)
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)

    def vid(i, j, l):
        return (i * (k + 1) + j) * (k + 1) + l

    i, j, l = (a.ravel() for a in np.meshgrid(*(np.arange(k),) * 3, indexing="ij"))
    corner = [vid(i + (c >> 2 & 1), j + (c >> 1 & 1), l + (c & 1)) for c in range(8)]
    # Paths from corner 000 to 111 through the 6 permutations of axis steps.
    steps = [(4, 2, 1), (4, 1, 2), (2, 4, 1), (2, 1, 4), (1, 4, 2), (1, 2, 4)]
    tets = []
    for a, b, _ in steps:
        tets.append(np.stack([corner[0], corner[a], corner[a | b], corner[7]], axis=1))
    tets = np.concatenate(tets)
    p = pts[tets]
    vol = np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]))
    tets[vol < 0] = tets[vol < 0][:, [0, 2, 1, 3]]
    return pts, tets


def run(args):
    r = subprocess.run([sys.executable] + args, capture_output=True, text=True)
    return r.returncode, r.stdout, r.stderr


def test_check_partition(tmp):
    k = 8
    pts, tets = cube_grid(k)
    c = pts[tets].mean(axis=1)
    code = ((c[:, 0] < 0.5).astype(np.int64) | ((c[:, 1] < 0.25).astype(np.int64) << 1))
    material = np.where(c[:, 2] < 0.5, 1, 2).astype(np.int32)
    path = os.path.join(tmp, "part.vtu")
    meshio.write(path, meshio.Mesh(pts, [("tetra", tets)],
                                   cell_data={"code": [code], "material": [material]}))
    rc, out, err = run([os.path.join(HERE, "check_partition.py"), path])
    check("check_partition exits 0", rc == 0, err)
    if rc != 0:
        return
    r = json.loads(out)
    check("total tets", r["tets"] == len(tets), r["tets"])
    check("total volume 1", abs(r["volume"] - 1.0) < 1e-12, r["volume"])
    check("no negative tets", r["negative_tets"] == 0, r["negative_tets"])
    want = {0: 0.375, 1: 0.375, 2: 0.125, 3: 0.125}
    got = {e["code"]: e["volume"] for e in r["codes"]}
    check("per-code volumes", set(got) == set(want)
          and all(abs(got[c] - v) < 1e-12 for c, v in want.items()), got)
    check("per-code tets", sum(e["tets"] for e in r["codes"]) == len(tets)
          and all(e["tets"] == 6 * k**3 * want[e["code"]] for e in r["codes"]), r["codes"])
    check("code materials", all(abs(e["materials"]["1"]["volume"] - want[e["code"]] / 2) < 1e-12
                                for e in r["codes"]), r["codes"])
    ops = {o["op"]: o["inside_volume"] for o in r["operations"]}
    check("per-operation inside volume", abs(ops[0] - 0.5) < 1e-12 and abs(ops[1] - 0.25) < 1e-12, ops)

    bad = os.path.join(tmp, "nocode.vtu")
    meshio.write(bad, meshio.Mesh(pts, [("tetra", tets)]))
    rc, _, err = run([os.path.join(HERE, "check_partition.py"), bad])
    check("missing code array: exit 2 naming the file", rc == 2 and bad in err, (rc, err))
    rc, _, err = run([os.path.join(HERE, "check_partition.py"), os.path.join(tmp, "none.vtu")])
    check("missing file: exit 2", rc == 2 and "none.vtu" in err, (rc, err))


def conformity_of(tmp, name, pts, tets, extra=()):
    """check_partition's exit code and JSON on a mesh with every tet in region 0."""
    path = os.path.join(tmp, name)
    code = np.zeros(len(tets), dtype=np.int64)
    meshio.write(path, meshio.Mesh(pts, [("tetra", tets)], cell_data={"code": [code]}))
    rc, out, err = run([os.path.join(HERE, "check_partition.py"), path, *extra])
    return rc, (json.loads(out) if out else {"err": err})


def test_conformity(tmp):
    k = 4
    pts, tets = cube_grid(k)
    rc, r = conformity_of(tmp, "good.vtu", pts, tets, ["--volume", "1.0"])
    c = r.get("conformity", {})
    check("conforming cube: exit 0, ok", rc == 0 and r.get("ok") and c.get("ok"), r)
    check("conforming cube: boundary of 12 k^2 triangles, none open",
          c.get("boundary_faces") == 12 * k * k and c.get("open_boundary_edges") == 0, c)
    check("conforming cube: every interior triangle in two tets",
          c.get("interior_faces") == (4 * len(tets) - 12 * k * k) // 2, c)
    check("conservation holds", r.get("conservation", {}).get("ok") is True, r.get("conservation"))

    rc, r = conformity_of(tmp, "lost.vtu", pts, tets, ["--volume", "1.5"])
    check("volume not conserved: exit 1", rc == 1 and r["conservation"]["ok"] is False
          and r["conformity"]["ok"], r.get("conservation"))

    inverted = tets.copy()
    inverted[5] = inverted[5][[0, 2, 1, 3]]
    rc, r = conformity_of(tmp, "inverted.vtu", pts, inverted)
    c = r["conformity"]
    check("inverted tet: exit 1, one non-positive tet, its faces overlap their neighbours'",
          rc == 1 and not r["ok"] and c["nonpositive_tets"] == 1 and c["same_orientation_faces"] > 0, c)

    overlap = np.concatenate([tets, tets[:1]])
    rc, r = conformity_of(tmp, "overlap.vtu", pts, overlap)
    c = r["conformity"]
    check("a tet twice: exit 1, four triangles in three tets",
          rc == 1 and c["overfull_faces"] + c["same_orientation_faces"] >= 4 and c["overfull_faces"] >= 1, c)

    # A crack: one tet uses a copy of an interior vertex instead of the vertex.
    interior = next(v for v in np.unique(tets)
                    if np.all((pts[v] > 0) & (pts[v] < 1)))
    cracked_pts = np.concatenate([pts, pts[interior][None]])
    cracked = tets.copy()
    t = np.nonzero((tets == interior).any(axis=1))[0][0]
    cracked[t][cracked[t] == interior] = len(pts)
    rc, r = conformity_of(tmp, "cracked.vtu", cracked_pts, cracked)
    c = r["conformity"]
    check("a duplicate vertex: exit 1, counted",
          rc == 1 and c["duplicate_vertices"] == 1, c)

    # A T-junction: split one boundary cube's tets in two across a face's edge on one
    # side only; the neighbour keeps the unsplit triangle.
    tj_pts = np.concatenate([pts, [[0.5 / k, 0.0, 0.5 / k]]])
    m = len(pts)
    # The tet holding the boundary triangle of the y = 0 face that contains the edge
    # from (0,0,0) to (1/k,0,1/k): split it at the edge's midpoint.
    tj = None
    origin = int(np.nonzero(np.all(pts == 0, axis=1))[0][0])
    far = int(np.nonzero(np.all(np.isclose(pts, [1 / k, 0, 1 / k]), axis=1))[0][0])
    for i, tet in enumerate(tets):
        if origin in tet and far in tet:
            tj = i
            break
    a, b = origin, far
    tet = tets[tj]
    halves = [np.where(tet == b, m, tet), np.where(tet == a, m, tet)]
    split = np.concatenate([np.delete(tets, tj, axis=0), np.array(halves)])
    rc, r = conformity_of(tmp, "tjunction.vtu", tj_pts, split)
    c = r["conformity"]
    check("a T-junction (an edge split on one side only): exit 1, one hanging vertex",
          rc == 1 and c["hanging_vertices"] == 1 and c["nonpositive_tets"] == 0, c)


def test_vtk_clip_bench(tmp):
    try:
        import vtkmodules  # noqa: F401
    except ImportError:
        RESULTS["skipped"] += 1
        print("skip vtk_clip_bench (vtk not installed)")
        return
    pts, tets = cube_grid(6)
    path = os.path.join(tmp, "cube.vtu")
    meshio.write(path, meshio.Mesh(pts, [("tetra", tets)]))
    bench = os.path.join(HERE, "vtk_clip_bench.py")

    # Inside is the side opposite the normal: x < 0.3 (a plane between grid layers).
    rc, out, err = run([bench, "--mesh", path, "--plane", "0.3,0.5,0.5,2,0,0", "--reps", "2"])
    check("plane bench exits 0", rc == 0, err)
    if rc == 0:
        r = json.loads(out)
        check("mesh cells", r["mesh"]["cells"] == len(tets), r["mesh"])
        for key in ("table_based", "clip_dataset"):
            h = r[key]
            check(f"{key} plane inside volume 0.3",
                  abs(h["inside_volume"] - 0.3) < 1e-9 and abs(h["outside_volume"] - 0.7) < 1e-9,
                  (h["inside_volume"], h["outside_volume"]))
        check("surface timing present", r["surface_extract_ms"] > 0, r["surface_extract_ms"])
        check("stderr table", "vtkTableBasedClipDataSet" in err, err)

    rc, out, err = run([bench, "--mesh", path, "--sphere", "centre,0.3", "--reps", "2"])
    check("sphere bench exits 0", rc == 0, err)
    if rc == 0:
        r = json.loads(out)
        ball = 4 / 3 * np.pi * 0.3**3
        for key in ("table_based", "clip_dataset"):
            h = r[key]
            # VTK places each cut point by linear interpolation of f = |x-c|^2 - r^2
            # along the edge, so on this coarse grid (r = 1.8 cells) the inside is a
            # polyhedron well inside the ball (about 0.77 of it); the two halves must
            # still add up to the cube.
            check(f"{key} sphere inside near the ball",
                  0.7 * ball < h["inside_volume"] <= ball
                  and abs(h["inside_volume"] + h["outside_volume"] - 1) < 1e-9,
                  (h["inside_volume"], ball))

    rc, _, err = run([bench, "--mesh", os.path.join(tmp, "none.msh"), "--plane", "0,0,0,1,0,0"])
    check("missing mesh: exit 2 naming the file", rc == 2 and "none.msh" in err, (rc, err))
    tri = os.path.join(tmp, "tri.vtu")
    meshio.write(tri, meshio.Mesh(pts[:3], [("triangle", np.array([[0, 1, 2]]))]))
    rc, _, err = run([bench, "--mesh", tri, "--plane", "0,0,0,1,0,0"])
    check("no tets: exit 2 naming the file", rc == 2 and "tri.vtu" in err and "no tetra" in err,
          (rc, err))


def main():
    with tempfile.TemporaryDirectory() as tmp:
        test_check_partition(tmp)
        test_conformity(tmp)
        test_vtk_clip_bench(tmp)
    line = f"{RESULTS['passed']} passed, {RESULTS['failed']} failed"
    if RESULTS["skipped"]:
        line += f", {RESULTS['skipped']} skipped"
    print(line)
    return 1 if RESULTS["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
