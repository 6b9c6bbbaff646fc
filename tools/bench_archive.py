"""The body of tools/bench-archive: rate–distortion of .prim against Draco and meshoptimizer.

Run it through tools/bench-archive, which sets up the virtual environment and the
PRIM, PRIM_CORPUS and BENCH_OUT variables.
"""

import csv
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import time

import DracoPy
import meshoptimizer
import numpy as np
import trimesh

PRIM = os.environ["PRIM"]
CORPUS = os.environ["PRIM_CORPUS"]
OUT = os.environ["BENCH_OUT"]
MESH_EXT = (".obj", ".stl", ".gltf", ".glb")


def run(args, **kw):
    return subprocess.run(args, check=True, capture_output=True, text=True, **kw)


def cpu_run(args):
    """Runs a command and returns (stdout, user+sys CPU seconds of the child)."""
    before = os.times()
    out = run(args).stdout
    after = os.times()
    return out, (after.children_user - before.children_user) + (after.children_system - before.children_system)


def corpus_meshes():
    found = []
    for d, dirs, files in os.walk(CORPUS):
        dirs.sort()
        if os.path.relpath(d, CORPUS).split(os.sep)[0] == "broken":
            continue
        for f in sorted(files):
            if f.lower().endswith(MESH_EXT):
                found.append(os.path.join(d, f))
    return found


def load_mesh(path):
    """Vertices and triangles of a mesh file, every node's geometry in world coordinates.

    The peers encode this; every candidate is measured against the file itself as `prim eval`
    reads it, so the full-resolution peers' CD-L2 (at the metric's sampling floor) shows that
    the two readers agree.
    """
    m = trimesh.load(path, force="mesh", process=False)
    return np.asarray(m.vertices, dtype=np.float32).reshape(-1, 3), np.asarray(m.faces, dtype=np.uint32).reshape(-1, 3)


def write_obj(path, v, f):
    with open(path, "w") as fh:
        for p in v:
            fh.write(f"v {p[0]:.9g} {p[1]:.9g} {p[2]:.9g}\n")
        for t in f:
            fh.write(f"f {t[0] + 1} {t[1] + 1} {t[2] + 1}\n")


def evaluate(candidate, reference):
    out = run([PRIM, "eval", candidate, reference, "--json"]).stdout
    r = json.loads(out)
    f1 = next((s["f1"] for s in r["f1"] if abs(s["tau"] - 0.01) < 1e-12), None)
    return r["cd_l2_x1e3"], f1, r.get("iou")


def draco(v, f, **opts):
    data = DracoPy.encode(v, f, **opts)
    m = DracoPy.decode(data)
    return len(data), np.asarray(m.points, dtype=np.float32).reshape(-1, 3), np.asarray(m.faces).reshape(-1, 3)


def meshopt(v, f):
    """16-bit positions over the bounding box, then meshoptimizer's vertex and index codecs.

    Bytes: the two encoded buffers plus 24 bytes for the box (min and extent as f32 × 3)
    and 8 for the two counts, what a container would need to decode them.
    """
    lo = v.min(axis=0)
    ext = np.maximum(v.max(axis=0) - lo, 1e-30)
    q = np.zeros((len(v), 4), dtype=np.uint16)
    q[:, :3] = np.round((v - lo) / ext * 65535).astype(np.uint16)
    idx = f.astype(np.uint32).reshape(-1)
    vb = meshoptimizer.encode_vertex_buffer(q, len(q), 8)
    ib = meshoptimizer.encode_index_buffer(idx, len(idx), len(q))
    # The wrapper allocates vertex_count elements of `dtype`: one u64 per 8-byte vertex.
    qd = np.asarray(meshoptimizer.decode_vertex_buffer(len(q), 8, vb, dtype=np.uint64)).view(np.uint16).reshape(-1, 4)
    fd = np.asarray(meshoptimizer.decode_index_buffer(len(idx), 4, ib))
    fd = (fd.view(np.uint32) if fd.dtype == np.uint8 else fd).astype(np.uint32).reshape(-1, 3)
    vd = lo + qd[:, :3].astype(np.float32) / 65535 * ext
    return len(vb) + len(ib) + 32, vd.astype(np.float32), fd


def simplify(v, f, target_triangles):
    idx = f.astype(np.uint32).reshape(-1)
    dest = np.zeros_like(idx)
    n = meshoptimizer.simplify(dest, idx, v, target_index_count=max(3, 3 * target_triangles), target_error=1.0)
    out = dest[:n].reshape(-1, 3)
    # Compact: drop unused vertices.
    used = np.unique(out)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return v[used], remap[out].astype(np.uint32)


def at_budget(v, f, budget, codec):
    """The largest simplification (binary search on the triangle count) whose encoded bytes fit."""
    lo, hi, best = 1, len(f), None
    for _ in range(14):
        if lo > hi:
            break
        mid = (lo + hi) // 2
        sv, sf = simplify(v, f, mid)
        if len(sf) == 0:
            lo = mid + 1
            continue
        n, dv, df = codec(sv, sf)
        if n <= budget:
            best = (n, dv, df, len(sf))
            lo = mid + 1
        else:
            hi = mid - 1
    return best


def bench_mesh(mesh):
    """Every candidate of one mesh: (rows, import CPU seconds, bytes in, compact bytes), or None."""
    try:
        return bench_one(mesh)
    except Exception as e:  # one mesh that fails (a reader, a codec) never ends the run
        print(f"{mesh}: skipped ({type(e).__name__}: {e})", file=sys.stderr, flush=True)
        return None


def bench_one(mesh):
    name = os.path.relpath(mesh, CORPUS) if mesh.startswith(CORPUS) else os.path.basename(mesh)
    stem = name.replace(os.sep, "_").rsplit(".", 1)[0]
    work = os.path.join(OUT, stem)
    os.makedirs(work, exist_ok=True)
    plain = os.path.join(work, "plain.prim")
    try:
        _, cpu = cpu_run([PRIM, "import", mesh, "-o", plain, "--eval"])
    except subprocess.CalledProcessError as e:
        print(f"{name}: skipped ({e.stderr.strip().splitlines()[-1] if e.stderr else e})", file=sys.stderr)
        return None
    v, f = load_mesh(mesh)
    rows = []
    compact_dir = os.path.join(work, "compact")
    # The compact profile through the batch (archive metadata, RECQ records).
    run([PRIM, "import", mesh, "-o", compact_dir + "/", "--eval", "--metadata", "archive", "--records", "quantized",
         "--jobs", "1", "--force"])
    compact = os.path.join(compact_dir, os.path.basename(mesh).rsplit(".", 1)[0] + ".prim")
    budget = os.path.getsize(compact)
    cands = [("prim plain", plain)]
    for records in ("deflate", "f16"):
        p = os.path.join(work, f"{records}.prim")
        run([PRIM, "convert", plain, p, "--records", records])
        cands.append((f"prim {records}", p))
    cands.append(("prim compact", compact))
    measured = {}
    for label, path in cands:
        if label == "prim deflate":
            # RECZ stores the plain records losslessly (spec §7.1): the same figures.
            cd, f1, iou = measured["prim plain"]
        else:
            cd, f1, iou = evaluate(path, mesh)
        measured[label] = (cd, f1, iou)
        rows.append(dict(mesh=name, method=label, bytes=os.path.getsize(path), triangles="", cd_l2=cd, f1=f1, iou=iou))
    peers = {
        "draco default": lambda v, f: draco(v, f),
        "draco q11 l7": lambda v, f: draco(v, f, quantization_bits=11, compression_level=7),
        "meshopt": meshopt,
    }
    for label, codec in peers.items():
        n, dv, df = codec(v, f)
        path = os.path.join(work, label.replace(" ", "_") + ".obj")
        write_obj(path, dv, df)
        cd, f1, iou = evaluate(path, mesh)
        rows.append(dict(mesh=name, method=label, bytes=n, triangles=len(df), cd_l2=cd, f1=f1, iou=iou))
        if label == "draco default":
            continue  # the budgeted Draco runs at q11 / l7, its smallest setting here
        best = at_budget(v, f, budget, codec)
        label_b = label + " @budget"
        if best is None:
            rows.append(dict(mesh=name, method=label_b, bytes="", triangles=0, cd_l2="", f1="", iou=""))
            continue
        n, dv, df, _ = best
        path = os.path.join(work, label_b.replace(" ", "_").replace("@", "") + ".obj")
        write_obj(path, dv, df)
        cd, f1, iou = evaluate(path, mesh)
        rows.append(dict(mesh=name, method=label_b, bytes=n, triangles=len(df), cd_l2=cd, f1=f1, iou=iou))
    print(f"{name}: done", file=sys.stderr, flush=True)
    return rows, cpu, os.path.getsize(mesh), budget


def main(argv):
    if argv == ["--summarize"]:
        # Only the table, the tally and the plot again, from the last run's results.csv.
        with open(os.path.join(OUT, "results.csv"), newline="") as fh:
            rows = list(csv.DictReader(fh))
        summarize(rows, 0.0, 0, 0, 0)
        plot(rows)
        return
    jobs = 1
    if argv[:1] == ["--jobs"] and len(argv) > 1:
        jobs, argv = int(argv[1]), argv[2:]
    resume = argv[:1] == ["--resume"]
    argv = argv[1:] if resume else argv
    meshes = [m if os.path.exists(m) else os.path.join(CORPUS, m) for m in argv] or corpus_meshes()
    rows = []
    if resume and os.path.exists(os.path.join(OUT, "results.csv")):
        # Keep the meshes the last run finished; run the others.
        with open(os.path.join(OUT, "results.csv"), newline="") as fh:
            rows = list(csv.DictReader(fh))
        done = {r["mesh"] for r in rows}
        meshes = [m for m in meshes if (os.path.relpath(m, CORPUS) if m.startswith(CORPUS) else os.path.basename(m)) not in done]
    cpu_import, bytes_in, bytes_out, ran = 0.0, 0, 0, 0
    # Meshes in parallel (each `prim` process single-threaded per mesh is the batch's default too);
    # results in corpus order whatever the order they finish in.
    with multiprocessing.Pool(jobs) as pool:
        for result in pool.imap(bench_mesh, meshes):
            if result is None:
                continue
            r, cpu, n_in, n_out = result
            ran += 1
            rows.extend(r)
            cpu_import += cpu
            bytes_in += n_in
            bytes_out += n_out
            write_rows(rows)  # after every mesh, so a long run can be read while it goes

    write_rows(rows)
    # The throughput line covers the meshes this invocation imported (a resumed run's only).
    summarize(rows, cpu_import, bytes_in, bytes_out, ran)
    plot(rows)


# CD-L2 ×10³ above which full-resolution Draco shows the two readers disagree (the metric's
# sampling floor is 0.005–0.02 on the corpus).
READERS_AGREE = 0.1


def write_rows(rows):
    with open(os.path.join(OUT, "results.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["mesh", "method", "bytes", "triangles", "cd_l2", "f1", "iou"])
        w.writeheader()
        w.writerows(rows)


def summarize(rows, cpu_import, bytes_in, bytes_out, n_meshes):
    by = {}
    for r in rows:
        by.setdefault(r["mesh"], {})[r["method"]] = r
    methods = ["prim plain", "prim deflate", "prim f16", "prim compact", "draco default", "draco q11 l7",
               "meshopt", "draco q11 l7 @budget", "meshopt @budget"]
    lines = ["| mesh | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
    ratios, losses, wins, ties, apart, alone = [], [], 0, [], [], []
    for mesh, m in by.items():
        cells = []
        for k in methods:
            r = m.get(k)
            cells.append("—" if not r or r["bytes"] == "" else f"{r['bytes']} B / {float(r['cd_l2']):.3f}")
        lines.append(f"| {mesh} | " + " | ".join(cells) + " |")
        p = m.get("prim compact")
        full = m.get("draco default")
        if full and full["cd_l2"] != "" and float(full["cd_l2"]) > READERS_AGREE:
            # Draco at full resolution is far from the mesh: trimesh read other geometry than
            # `prim` does (a glTF feature one of them lacks), so the peers do not encode this mesh.
            apart.append((mesh, float(full["cd_l2"])))
            continue
        peers = [m.get("draco q11 l7 @budget"), m.get("meshopt @budget")]
        peer_cd = [float(x["cd_l2"]) for x in peers if x and x["cd_l2"] != ""]
        if p and peer_cd:
            best = min(peer_cd)
            ratios.append(float(p["cd_l2"]) / best if best > 0 else float("inf"))
            # Equal as printed (3 decimals) is a tie: both at the metric's sampling floor.
            if round(float(p["cd_l2"]), 3) == round(best, 3):
                ties.append(mesh)
            elif float(p["cd_l2"]) < best:
                wins += 1
            else:
                losses.append((mesh, float(p["cd_l2"]), best))
        elif p:
            alone.append(mesh)  # no simplified peer fits the budget at all
    text = ["Cells: bytes / CD-L2 ×10³ (prim eval, 100k samples a side).", ""] + lines + [""]
    if ratios:
        text.append(f"Compact .prim against the better simplified peer at its byte budget, on the {len(ratios)} "
                    f"meshes where a peer fits the budget: lower CD-L2 on {wins}, equal (both at the metric's "
                    f"floor) on {len(ties)}, higher on {len(losses)}; median CD-L2 ratio (.prim / peer) "
                    f"{statistics.median(ratios):.2f}.")
    for mesh in alone:
        text.append(f"- no peer fits the budget: {mesh} (meshoptimizer's simplifier keeps borders and seams and "
                    f"stops above it)")
    for mesh, cd in apart:
        text.append(f"- not compared: {mesh} (Draco at full resolution {cd:.3f}: the peers' reader, trimesh, "
                    f"reads other geometry than prim)")
    for mesh in ties:
        text.append(f"- equal on {mesh}")
    for mesh, p, b in losses:
        text.append(f"- loses on {mesh}: {p:.3f} against {b:.3f}")
    if n_meshes:
        hours = cpu_import / 3600
        text.append("")
        text.append(f"Throughput (import with --eval, CPU time): {n_meshes} meshes in {cpu_import:.1f} CPU s, "
                    f"{n_meshes / hours:.0f} meshes per hour per core; bytes in {bytes_in} -> compact .prim "
                    f"{bytes_out} (ratio {bytes_in / max(bytes_out, 1):.0f}).")
    with open(os.path.join(OUT, "summary.md"), "w") as fh:
        fh.write("\n".join(text) + "\n")
    print("\n".join(text))


def plot(rows):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 6))
    styles = {"prim compact": ("o", "C0"), "prim plain": ("o", "C9"), "draco q11 l7 @budget": ("s", "C1"),
              "meshopt @budget": ("^", "C2"), "draco q11 l7": ("s", "C3"), "meshopt": ("^", "C4")}
    for method, (marker, color) in styles.items():
        pts = [(float(r["bytes"]), float(r["cd_l2"])) for r in rows
               if r["method"] == method and r["bytes"] != "" and r["cd_l2"] not in ("", None) and float(r["cd_l2"]) > 0]
        if pts:
            ax.scatter(*zip(*pts), marker=marker, color=color, label=method, alpha=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("bytes")
    ax.set_ylabel("CD-L2 ×10³ (lower is better)")
    ax.set_title("prim vs Draco / meshoptimizer on the corpus")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(OUT, "rd.png"), dpi=110)


if __name__ == "__main__":
    t0 = time.time()
    main(sys.argv[1:])
    print(f"wall {time.time() - t0:.0f} s", file=sys.stderr)
