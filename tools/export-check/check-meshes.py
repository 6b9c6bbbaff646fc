#!/usr/bin/env python3
"""Cross-check exported meshes with trimesh, an independent reader.

Usage: check-meshes.py MESH SUMMARY.json [MESH SUMMARY.json ...]

SUMMARY.json is what `prim export --json` printed for MESH. Each file is
loaded with `trimesh.load(path, force='mesh', process=False)`; its triangle
count must equal ours. Then, per primitive (by node / object name when the
file keeps them, else by slicing the triangles in write order), the triangles
are welded by position (`merge_vertices`), and the piece must be watertight,
consistently wound, have our triangle count, our signed volume (to 1e-6
relative) and the closed-form volume (to 1 %). Exit 1 on any disagreement.
"""

import json
import sys

import numpy as np
import trimesh


def pieces(path, summary, mesh):
    """(name, Trimesh) per primitive, in summary order."""
    per = summary["per_primitive"]
    names = [p["name"] for p in per]
    try:
        scene = trimesh.load(path, force="scene", process=False)
        geoms = scene.geometry
    except Exception:  # noqa: BLE001 - a format without scenes falls back to slicing
        geoms = {}
    if names and all(n in geoms for n in names):
        for n in names:
            yield n, geoms[n]
        return
    start = 0
    for p in per:
        end = start + p["triangles"]
        yield p["name"], trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces[start:end], process=False)
        start = end


def check(path, summary_path):
    with open(summary_path) as f:
        summary = json.load(f)
    problems = []
    mesh = trimesh.load(path, force="mesh", process=False)
    if len(mesh.faces) != summary["triangles"]:
        problems.append(f"{len(mesh.faces)} triangles, prim wrote {summary['triangles']}")
    for (name, piece), ours in zip(pieces(path, summary, mesh), summary["per_primitive"]):
        piece = piece.copy()
        piece.merge_vertices()
        piece.remove_unreferenced_vertices()
        where = f"{name}"
        if len(piece.faces) != ours["triangles"]:
            problems.append(f"{where}: {len(piece.faces)} triangles, prim wrote {ours['triangles']}")
        if not piece.is_watertight:
            problems.append(f"{where}: not watertight after merging vertices")
        if not piece.is_winding_consistent:
            problems.append(f"{where}: inconsistent winding")
        vol = float(piece.volume)
        if abs(vol - ours["mesh_volume"]) > 1e-6 * abs(ours["mesh_volume"]) + 1e-12:
            problems.append(f"{where}: volume {vol!r}, prim's mesh volume {ours['mesh_volume']!r}")
        if abs(vol - ours["volume"]) > 0.01 * ours["volume"]:
            problems.append(f"{where}: volume {vol!r}, closed form {ours['volume']!r} (more than 1 % off)")
        if vol <= 0:
            problems.append(f"{where}: non-positive volume {vol!r} (inward orientation)")
    status = "ok" if not problems else "FAIL"
    print(f"{status} {path}: {len(summary['per_primitive'])} primitives, {len(mesh.faces)} triangles")
    for p in problems[:20]:
        print(f"    {p}")
    return not problems


def main(argv):
    if len(argv) < 2 or len(argv) % 2:
        print(__doc__, file=sys.stderr)
        return 2
    ok = True
    for i in range(0, len(argv), 2):
        ok &= check(argv[i], argv[i + 1])
    n = len(argv) // 2
    print(f"check-meshes: {n} files, {'all ok' if ok else 'FAILURES'}")
    return 0 if ok else 1


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main(sys.argv[1:]))
