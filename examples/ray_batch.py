#!/usr/bin/env python3
"""Convert a folder of meshes to .prim files with Ray Data (`map_batches` over file paths).

    python examples/ray_batch.py MESH_DIR OUT_DIR [--resolution N] [--max-primitives K] [--local]

Each batch is a table of paths; every worker imports its meshes with `prim.import_file`
(which releases the GIL, so threads in one worker overlap too) and writes OUT_DIR/<name>.prim,
byte-identical to `prim import`. The result table says, per mesh, the output, the primitive
count and bytes, or the error with its position. On a cluster, start the script where
`ray.init()` reaches the cluster (RAY_ADDRESS) and put MESH_DIR / OUT_DIR on shared storage;
`--local` runs Ray in local mode on this machine.
"""

import argparse
import pathlib
import sys

import prim

MESH_SUFFIXES = {".obj", ".stl", ".gltf", ".glb"}


def convert_batch(batch, out_dir, options=None):
    """One Ray Data batch ({"path": [...]}) -> the same rows with the result of each import.

    `options` are `prim.import_file`'s keyword arguments (the `prim import` flags)."""
    rows = {"path": [], "output": [], "primitives": [], "bytes": [], "error": []}
    for path in batch["path"]:
        path = pathlib.Path(str(path))
        out = pathlib.Path(out_dir) / (path.stem + ".prim")
        rows["path"].append(str(path))
        try:
            model = prim.import_file(path, output=out, **(options or {}))
            rows["output"].append(str(out))
            rows["primitives"].append(len(model))
            rows["bytes"].append(out.stat().st_size)
            rows["error"].append("")
        except prim.PrimError as e:
            # One bad mesh must not stop the folder: report it with its position.
            rows["output"].append("")
            rows["primitives"].append(0)
            rows["bytes"].append(0)
            rows["error"].append(f"{type(e).__name__}: {e}")
    return rows


def convert_folder(mesh_dir, out_dir, options=None, batch_size=4, local=False):
    """Imports every mesh under mesh_dir into out_dir with Ray Data; returns the result rows."""
    import ray

    paths = sorted(str(p) for p in pathlib.Path(mesh_dir).rglob("*") if p.suffix.lower() in MESH_SUFFIXES)
    if not paths:
        raise SystemExit(f"no mesh (.obj, .stl, .gltf, .glb) under {mesh_dir}")
    pathlib.Path(out_dir).mkdir(parents=True, exist_ok=True)
    if not ray.is_initialized():
        ray.init(num_cpus=2 if local else None, include_dashboard=False, ignore_reinit_error=True)
    ds = ray.data.from_items([{"path": p} for p in paths])
    results = ds.map_batches(
        convert_batch,
        batch_size=batch_size,
        batch_format="numpy",
        fn_kwargs={"out_dir": str(out_dir), "options": options or {}},
    )
    return results.take_all()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mesh_dir")
    parser.add_argument("out_dir")
    parser.add_argument("--resolution", type=int, help="one grid size for every part (default: adaptive)")
    parser.add_argument("--max-primitives", type=int, help="keep at most K primitives per mesh")
    parser.add_argument("--batch-size", type=int, default=4)
    parser.add_argument("--local", action="store_true", help="run Ray locally on this machine")
    args = parser.parse_args(argv)
    options = {"resolution": args.resolution, "max_primitives": args.max_primitives}
    options = {k: v for k, v in options.items() if v is not None}
    rows = convert_folder(args.mesh_dir, args.out_dir, options, args.batch_size, args.local)
    failed = 0
    for row in rows:
        if row["error"]:
            failed += 1
            print(f"{row['path']}: {row['error']}", file=sys.stderr)
        else:
            print(f"{row['path']} -> {row['output']}: {row['primitives']} primitive(s), {row['bytes']} bytes")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
