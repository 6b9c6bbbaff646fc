#!/usr/bin/env python3
"""Independent cross-check of `prim eval` (docs/design.md §7 conventions).

Recomputes CD-L1, CD-L2, F1@tau, NC (absolute and signed) and volumetric IoU for
mesh pairs with other people's code, and compares them with the JSON that
`prim eval --json CANDIDATE REFERENCE` prints:

- reading: trimesh (`force='mesh', process=False`: scene transforms applied, no merging)
- frame: the reference's bounding box (of the vertices its faces use) centred, longest edge 1
- surface samples: `trimesh.sample.sample_surface` (area-weighted), face normals of the
  sampled faces; 100,000 per side by default
- nearest neighbours: `scipy.spatial.cKDTree`
- occupancy: libigl's generalized winding number, inside when |w| >= 0.5, on uniform
  points in [-0.55, 0.55]^3 of the frame

Both sides are Monte Carlo estimates with different random streams, so they agree up
to sampling error. A figure agrees when |rust - python| <= 3 % of |python|, or, for
shares in [0, 1] (precision, recall, F1, NC, IoU), when they differ by at most 0.005
(3 % of a share near 0 is below the sampling error).

Usage:
  crosscheck_metrics.py --prim target/release/prim --corpus DIR --workdir DIR
        (the standard pairs: corpus references against candidates derived from them
        by a small scale, shift or rotation, written to --workdir, plus one pair of
        two unrelated corpus meshes)
  crosscheck_metrics.py --prim target/release/prim --pair CAND REF [--pair CAND REF ...]
  crosscheck_metrics.py --report report.json --pair CAND REF   (compare a saved report)
  crosscheck_metrics.py --self-test                             (analytic checks of this script)
Exit status: 0 all figures agree, 1 a figure disagrees, 2 an error.
"""

import argparse
import json
import math
import subprocess
import sys

import numpy as np

REL_TOL = 0.03
SHARE_ABS_TOL = 0.005
TAUS = (0.01, 0.02, 0.05)


def load_mesh(path):
    """(V float64 (n, 3), F int64 (m, 3)) of a mesh file, scene flattened."""
    import trimesh

    mesh = trimesh.load(path, force="mesh", process=False, skip_materials=True)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def frame_of(V, F):
    """(centre, scale): frame = (model - centre) * scale."""
    used = V[F.reshape(-1)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    return 0.5 * (lo + hi), 1.0 / float((hi - lo).max())


def sample(V, F, n, seed):
    """n area-weighted surface samples and their unit face normals (model units)."""
    import trimesh

    mesh = trimesh.Trimesh(vertices=V, faces=F, process=False)
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(points), np.asarray(mesh.face_normals)[faces]


def surface_metrics(P, NP, Q, NQ, taus=TAUS):
    """Chamfer, F1 and NC between candidate samples P and reference samples Q (frame units)."""
    from scipy.spatial import cKDTree

    d_pq, i_pq = cKDTree(Q).query(P, workers=-1)
    d_qp, i_qp = cKDTree(P).query(Q, workers=-1)
    cos_pq = np.einsum("ij,ij->i", NP, NQ[i_pq])
    cos_qp = np.einsum("ij,ij->i", NQ, NP[i_qp])
    out = {
        "cd_l1": 0.5 * (d_pq.mean() + d_qp.mean()),
        "cd_l2": 0.5 * ((d_pq**2).mean() + (d_qp**2).mean()),
        "normal_consistency": 0.5 * (np.abs(cos_pq).mean() + np.abs(cos_qp).mean()),
        "normal_consistency_signed": 0.5 * (cos_pq.mean() + cos_qp.mean()),
    }
    out["cd_l2_x1e3"] = out["cd_l2"] * 1e3
    for tau in taus:
        p = float((d_pq < tau).mean())
        r = float((d_qp < tau).mean())
        out[f"precision@{tau}"] = p
        out[f"recall@{tau}"] = r
        out[f"f1@{tau}"] = 2 * p * r / (p + r) if p + r > 0 else 0.0
    return out


def winding_inside(V, F, X):
    """|generalized winding number| >= 0.5 at each row of X (libigl)."""
    import igl

    return np.abs(igl.winding_number(V, F, np.ascontiguousarray(X, dtype=np.float64))) >= 0.5


def evaluate(cand, ref, points=100_000, iou_points=100_000, seed=12345, inside=winding_inside):
    """All figures for meshes cand = (V, F), ref = (V, F)."""
    centre, scale = frame_of(*ref)
    P, NP = sample(*cand, points, seed)
    Q, NQ = sample(*ref, points, seed + 1)
    out = surface_metrics((P - centre) * scale, NP, (Q - centre) * scale, NQ)
    X = np.random.default_rng(seed + 2).uniform(-0.55, 0.55, size=(iou_points, 3))
    Xm = X / scale + centre
    a, b = inside(*cand, Xm), inside(*ref, Xm)
    union = int((a | b).sum())
    out["iou"] = float((a & b).sum()) / union if union else None
    return out


def flatten_report(report):
    """The figures of a `prim eval --json` report, named as in `evaluate`."""
    out = {k: report[k] for k in ("cd_l1", "cd_l2", "cd_l2_x1e3", "normal_consistency", "normal_consistency_signed", "iou")}
    for s in report["f1"]:
        out[f"precision@{s['tau']}"] = s["precision"]
        out[f"recall@{s['tau']}"] = s["recall"]
        out[f"f1@{s['tau']}"] = s["f1"]
    return out


def is_share(name):
    return name.split("@")[0] in ("precision", "recall", "f1", "normal_consistency", "normal_consistency_signed", "iou")


def compare(rust, python, label):
    """Prints one line per figure; returns the number of disagreements."""
    bad = 0
    for name, py in python.items():
        rs = rust.get(name)
        if py is None or rs is None:
            ok = py is None and rs is None
            line = f"  {name:28} rust {rs!s:>12} python {py!s:>12}"
        else:
            diff = abs(rs - py)
            ok = diff <= REL_TOL * abs(py) or (is_share(name) and diff <= SHARE_ABS_TOL)
            rel = diff / abs(py) if py else float("inf") if diff else 0.0
            line = f"  {name:28} rust {rs:12.6g} python {py:12.6g}  rel {rel:7.2%}"
        print(("ok  " if ok else "BAD ") + line)
        bad += 0 if ok else 1
    print(f"{label}: {'agree' if bad == 0 else f'{bad} figure(s) disagree'}")
    return bad


def transformed(src, dst, scale=1.0, shift=(0.0, 0.0, 0.0), angle_deg=0.0, axis=1):
    """Writes src moved about its bounding-box centre: scaled, rotated about `axis`, shifted
    by `shift` times its longest edge. The format follows dst's extension (trimesh export)."""
    import trimesh

    V, F = load_mesh(src)
    used = V[F.reshape(-1)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    c, edge = 0.5 * (lo + hi), float((hi - lo).max())
    a = math.radians(angle_deg)
    i, j = [k for k in range(3) if k != axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = math.cos(a), -math.sin(a), math.sin(a), math.cos(a)
    W = (V - c) @ R.T * scale + c + np.asarray(shift) * edge
    trimesh.Trimesh(vertices=W, faces=F, process=False).export(dst)
    return dst


def corpus_pairs(corpus, workdir):
    """The standard cross-check pairs: one per reader (OBJ, STL, GLB) with a derived,
    overlapping candidate, and one pair of unrelated shapes (the far-apart regime)."""
    import os

    os.makedirs(workdir, exist_ok=True)
    teapot = os.path.join(corpus, "obj/teapot.obj")
    csg = os.path.join(corpus, "stl/openscad_CSG_ascii.stl")
    duck = os.path.join(corpus, "glb/Duck.glb")
    return [
        # Open, self-intersecting mesh (|w| reaches 1.78): the winding-number inside test.
        (transformed(teapot, os.path.join(workdir, "teapot_scaled.obj"), scale=1.03, shift=(0.01, 0.0, 0.0)), teapot),
        (transformed(csg, os.path.join(workdir, "csg_shifted.obj"), shift=(0.015, -0.01, 0.02)), csg),
        (transformed(duck, os.path.join(workdir, "duck_rotated.stl"), angle_deg=6.0, axis=1), duck),
        (os.path.join(corpus, "obj/torus.obj"), os.path.join(corpus, "obj/wingnut.obj")),
    ]


def run_prim(prim, cand, ref, points, iou_points):
    cmd = [prim, "eval", "--json", "--points", str(points), "--iou-points", str(iou_points), cand, ref]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)} failed ({res.returncode}): {res.stderr.strip()}")
    return json.loads(res.stdout)


def uv_sphere(r, nu=128, nv=64):
    """A closed, outward UV sphere of radius r about the origin."""
    V = [[0.0, 0.0, -r]]
    for j in range(1, nv):
        th = -math.pi / 2 + math.pi * j / nv
        for i in range(nu):
            ph = 2 * math.pi * i / nu
            V.append([r * math.cos(th) * math.cos(ph), r * math.cos(th) * math.sin(ph), r * math.sin(th)])
    V.append([0.0, 0.0, r])
    top = len(V) - 1

    def ring(j, i):
        return 1 + (j - 1) * nu + i % nu

    F = []
    for i in range(nu):
        F.append([0, ring(1, i + 1), ring(1, i)])
        F.append([top, ring(nv - 1, i), ring(nv - 1, i + 1)])
    for j in range(1, nv - 1):
        for i in range(nu):
            a, b, c, d = ring(j, i), ring(j, i + 1), ring(j + 1, i), ring(j + 1, i + 1)
            F += [[a, b, d], [a, d, c]]
    return np.array(V, dtype=np.float64), np.array(F, dtype=np.int64)


def self_test():
    """Closed forms: concentric spheres (CD-L1 = gap, IoU = (r/R)^3) and a shape against itself."""
    outer, inner = uv_sphere(1.0), uv_sphere(0.9)
    m = evaluate(inner, outer, points=50_000, iou_points=50_000)
    checks = [
        ("CD-L1 of spheres 0.9 vs 1 = 0.05", m["cd_l1"], 0.05, 0.02),
        ("IoU of spheres = 0.729", m["iou"], 0.729, 0.02),
        ("NC of spheres = 1", m["normal_consistency"], 1.0, 0.01),
    ]
    same = evaluate(outer, outer, points=50_000, iou_points=20_000)
    checks.append(("IoU of a shape with itself = 1", same["iou"], 1.0, 1e-12))
    # Two independent samplings of density lambda = N / A: mean NN distance 1 / (2 sqrt(lambda)).
    floor = 0.5 / math.sqrt(50_000 / math.pi)
    checks.append(("CD-L1 of a sphere with itself = sampling floor", same["cd_l1"], floor, 0.05))
    bad = 0
    for label, got, want, tol in checks:
        ok = abs(got - want) <= tol * abs(want)
        bad += 0 if ok else 1
        print(f"{'ok ' if ok else 'BAD'} {label}: got {got:.6g}, want {want:.6g} (tol {tol:.0%})")
    return bad


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--prim", help="the prim binary to cross-check")
    ap.add_argument("--report", help="a saved `prim eval --json` report to compare (one --pair)")
    ap.add_argument("--pair", nargs=2, action="append", metavar=("CANDIDATE", "REFERENCE"), default=[])
    ap.add_argument("--corpus", help="add the standard pairs from this corpus folder (needs --workdir)")
    ap.add_argument("--workdir", help="where the derived candidates of --corpus are written")
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--iou-points", type=int, default=100_000)
    ap.add_argument("--self-test", action="store_true")
    args = ap.parse_args()
    if args.self_test:
        return 1 if self_test() else 0
    if args.corpus:
        if not (args.workdir and args.prim):
            ap.error("--corpus needs --workdir and --prim")
        args.pair += corpus_pairs(args.corpus, args.workdir)
    if not args.pair or bool(args.prim) == bool(args.report) or (args.report and len(args.pair) != 1):
        ap.error("give --prim with --corpus or one or more --pair, or --report with exactly one --pair")
    bad = 0
    for cand, ref in args.pair:
        if args.report:
            with open(args.report) as f:
                report = json.load(f)
            points = report["conventions"]["surface_points"]
            iou_points = report["samples"]["iou_points"]
        else:
            points, iou_points = args.points, args.iou_points
            report = run_prim(args.prim, cand, ref, points, iou_points)
        python = evaluate(load_mesh(cand), load_mesh(ref), points, iou_points)
        bad += compare(flatten_report(report), python, f"{cand} vs {ref}")
    return 1 if bad else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (OSError, RuntimeError, ValueError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
