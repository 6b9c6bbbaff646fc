#!/usr/bin/env bash
# Cross-check `prim tsdf` against an independent NumPy implementation: exact
# point–triangle distances and the exact (O(n)) winding number at 1,500
# random voxels per mesh, on meshes loaded by trimesh, in the frame given by
# the GRID.json sidecar. Fails on any magnitude error above 1e-4 (normalized
# units; the grid is float32) or any sign disagreement where the exact winding
# number is clearly decided (|w − ½| > 0.1) and the surface is more than one
# voxel away.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
ensure_venv
PRIM="$(prim_bin)"
CORPUS="$ROOT/corpus/meshes"
[ -f "$CORPUS/MANIFEST.md" ] || { echo "error: the mesh corpus $CORPUS is missing" >&2; exit 1; }
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
status=0
for mesh in obj/spot.obj obj/cube_no_bottom.obj obj/kaykit_chair_A/chair_A.obj glb/Duck.glb \
            stl/openscad_CSG_ascii.stl gltf/polyhaven_painted_wooden_cabinet/painted_wooden_cabinet_1k.gltf; do
  "$PRIM" tsdf "$CORPUS/$mesh" -o "$WORK/g.npy" --resolution 40 >/dev/null 2>&1
  "$PY" - "$CORPUS/$mesh" "$WORK/g.npy" "$WORK/g.json" <<'PY' || status=1
import json, sys
import numpy as np, trimesh

path, npy, side = sys.argv[1:4]
grid = np.load(npy)
meta = json.load(open(side))
n, (lo, hi), h = meta["grid"]["n"], meta["grid"]["range"], meta["grid"]["spacing"]
trunc = meta["truncation"]
c, s = np.array(meta["normalization"]["centre"]), meta["normalization"]["scale"]
# Materials are irrelevant here; concatenating textured meshes would need Pillow,
# so each scene geometry (node transforms applied by dump) is taken as it is.
obj = trimesh.load(path, process=False, skip_materials=True)
geoms = obj.dump() if isinstance(obj, trimesh.Scene) else [obj]
tri = np.concatenate([np.asarray(g.vertices, dtype=np.float64)[np.asarray(g.faces)] for g in geoms])
tri = (tri - c) * s  # (t, 3, 3), normalized frame

def seg_dist2(p, a, b):
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
    d = p - (a + t[:, None] * ab)
    return np.einsum("ij,ij->i", d, d)

def dist(p):
    a, b, cc = tri[:, 0], tri[:, 1], tri[:, 2]
    nrm = np.cross(b - a, cc - a)
    nn = np.einsum("ij,ij->i", nrm, nrm)
    q = p[None, :] - a
    k = np.einsum("ij,ij->i", q, nrm) / np.where(nn > 0, nn, 1)
    proj = p[None, :] - k[:, None] * nrm
    def side_ok(u, v):
        return np.einsum("ij,ij->i", np.cross(v - u, proj - u), nrm) >= 0
    inside = (nn > 0) & side_ok(a, b) & side_ok(b, cc) & side_ok(cc, a)
    d2 = np.where(inside, k * k * nn, np.inf)
    P = np.broadcast_to(p, a.shape)
    d2 = np.minimum(d2, np.minimum(seg_dist2(P, a, b), np.minimum(seg_dist2(P, b, cc), seg_dist2(P, cc, a))))
    return np.sqrt(d2.min())

def winding(p):
    A, B, C = tri[:, 0] - p, tri[:, 1] - p, tri[:, 2] - p
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (A, B, C))
    num = np.einsum("ij,ij->i", A, np.cross(B, C))
    den = la * lb * lc + np.einsum("ij,ij->i", A, B) * lc + np.einsum("ij,ij->i", B, C) * la + np.einsum("ij,ij->i", C, A) * lb
    return np.sum(2 * np.arctan2(num, den)) / (4 * np.pi)

rng = np.random.default_rng(7)
idx = rng.integers(0, n, size=(1500, 3))
bad_mag = bad_sign = 0
worst = 0.0
for ix, iy, iz in idx:
    p = lo + h * np.array([ix, iy, iz], dtype=np.float64)
    v = float(grid[ix, iy, iz])
    d = dist(p)
    err = abs(abs(v) - min(d, trunc))
    worst = max(worst, err)
    bad_mag += err > 1e-4
    w = winding(p)
    if d > h and abs(w - 0.5) > 0.1 and (v < 0) != (w >= 0.5):
        bad_sign += 1
name = path.split("/corpus/")[-1]
print(f"{name}: worst |magnitude error| {worst:.2e}, {bad_mag} magnitude and {bad_sign} sign disagreements in 1500 voxels")
sys.exit(1 if bad_mag or bad_sign else 0)
PY
done
exit $status
