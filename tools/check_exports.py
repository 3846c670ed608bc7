#!/usr/bin/env python3
"""Reads what `resect export` wrote with the tools its users have.

    tools/check_exports.py EXPORT_DIR

EXPORT_DIR holds an export of every format (`resect export PLAN --to EXPORT_DIR`).
The glTF's region nodes (their code strings and volumes in `extras`) are the
reference:

1. meshio reads partition.msh and partition.vtu: every region's volume, recomputed
   here with numpy from the tets whose code matches the region's code string
   (`x`: either side), matches its node's volume to 1e-9; the report's tumour
   materials are there; and both files hold the same cells, materials and codes.
2. pynrrd reads each VIEW.seg.nrrd: RAS space, one segment per region of the view
   with its label value, and each label's voxel count times the voxel volume
   within 1 % of the region's volume (voxel centres on a grid; the error is a
   boundary layer, ~0.7 % at most at 1 mm on the phantom's 30 mL and larger regions).

Prints one line per file and "check_exports: N files agree"; exits 1 at the first
disagreement, naming the file and what differs.
"""
import json
import os
import sys

import nrrd
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from check_formats import fail, from_meshio, volumes  # noqa: E402

LABEL_TOLERANCE = 0.01


def regions(out):
    doc = json.load(open(os.path.join(out, "plan.gltf")))
    views = [n for n in doc["nodes"] if n.get("extras", {}).get("kind") == "strategy"]
    by_view = []
    for v in views:
        nodes = [doc["nodes"][c]["extras"] for c in v["children"]]
        by_view.append((v["extras"]["strategy"], [e for e in nodes if e["kind"] == "region"]))
    return by_view


def matches(codes, pattern):
    ok = np.ones(len(codes), dtype=bool)
    for k, ch in enumerate(pattern):
        if ch in "01":
            ok &= ((codes >> k) & 1) == int(ch)
    return ok


def check_mesh(path, by_view, tumours):
    cells = from_meshio(path)
    vol = volumes(cells.points, cells.tets)
    missing = tumours - set(cells.material.tolist())
    if missing:
        fail(f"{path}: the report's tumour materials {sorted(missing)} are not in the file")
    n = 0
    for view, rs in by_view:
        for r in rs:
            got = vol[matches(cells.code, r["code"])].sum() / 1000.0
            if abs(got - r["volume_ml"]) > 1e-9 * r["volume_ml"]:
                fail(f"{path}: {view} region {r['code']}: {got} mL, the glTF says {r['volume_ml']}")
            n += 1
    print(f"  meshio read {os.path.basename(path)}: codes and materials of {n} regions, volumes to 1e-9")


def slug(name):
    s = "".join(c.lower() if c.isascii() and c.isalnum() else "-" for c in name)
    while "--" in s:
        s = s.replace("--", "-")
    return s.strip("-") or "view"


def unique_slugs(names):
    """The views' file-name parts, as resect export makes them unique: a slug an
    earlier view has gets the view's place in the list."""
    seen, out = set(), []
    for k, name in enumerate(names):
        s = slug(name)
        if s in seen:
            base, n = f"{s}-{k}", 2
            s = base
            while s in seen:
                s, n = f"{base}-{n}", n + 1
        seen.add(s)
        out.append(s)
    return out


def check_nrrd(path, view, rs):
    data, h = nrrd.read(path)
    if h.get("space") != "right-anterior-superior":
        fail(f"{path}: space {h.get('space')!r}, expected right-anterior-superior")
    d = np.asarray(h["space directions"], dtype=float)
    voxel = abs(np.linalg.det(d))
    for i, r in enumerate(rs):
        if int(h[f"Segment{i}_LabelValue"]) != i + 1:
            fail(f"{path}: Segment{i}_LabelValue is {h[f'Segment{i}_LabelValue']}, expected {i + 1}")
        got = (data == i + 1).sum() * voxel / 1000.0
        if abs(got - r["volume_ml"]) > LABEL_TOLERANCE * r["volume_ml"]:
            fail(f"{path}: label {i + 1} ({view} {r['code']}): {got} mL, the region has {r['volume_ml']}")
    print(f"  pynrrd read {os.path.basename(path)}: {data.shape} voxels of {voxel:g} mm³, {len(rs)} labels within 1 %")


def main():
    out = sys.argv[1]
    by_view = regions(out)
    report = json.load(open(os.path.join(out, "report.json")))
    # Tumours given as surface files have no material to look for.
    tumours = {t["material"] for v in report for t in v["tumours"] if t["material"] is not None}
    n = 0
    for name in ["partition.msh", "partition.vtu"]:
        check_mesh(os.path.join(out, name), by_view, tumours)
        n += 1
    a, b = (from_meshio(os.path.join(out, f)).rows() for f in ["partition.msh", "partition.vtu"])
    if a.shape != b.shape or not (a == b).all():
        fail("partition.msh and partition.vtu differ in their cells, materials or codes")
    slugs = unique_slugs([view for view, _ in by_view])
    for (view, rs), s in zip(by_view, slugs):
        check_nrrd(os.path.join(out, f"{s}.seg.nrrd"), view, rs)
        n += 1
    print(f"check_exports: {n} files agree")


if __name__ == "__main__":
    main()
