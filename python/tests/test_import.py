"""Import, TSDF and evaluation: the same results as the CLI's."""

import json
import threading
import time

import numpy as np
import pytest

import prim
from conftest import cli_json, run_cli

KETCHUP = ("meshes", "obj", "kaykit_ketchup", "ketchup.obj")


def read_obj(path):
    """Vertices and triangles of a plain triangulated OBJ (v / f lines only)."""
    v, f = [], []
    for line in path.read_text().splitlines():
        parts = line.split()
        if parts and parts[0] == "v":
            v.append([float(x) for x in parts[1:4]])
        elif parts and parts[0] == "f":
            idx = [int(p.split("/")[0]) - 1 for p in parts[1:]]
            f.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    return np.array(v, dtype=np.float32), np.array(f, dtype=np.int64)


def test_import_file_bytes_equal_prim_import(corpus, tmp_path):
    mesh = corpus.joinpath(*KETCHUP)
    out = tmp_path / "cli.prim"
    run_cli("import", mesh, "-o", out)
    model = prim.import_file(mesh, output=tmp_path / "py.prim")
    assert model.to_bytes() == out.read_bytes()
    assert (tmp_path / "py.prim").read_bytes() == out.read_bytes()
    assert model.metadata["source.file"] == "ketchup.obj"


def test_import_file_options_match_the_cli_flags(corpus, tmp_path):
    mesh = corpus / "samples" / "chair.obj"
    out = tmp_path / "cli.prim"
    run_cli("import", mesh, "-o", out, "--resolution", "48", "--mode", "mp", "--fit-set", "lm_iterations=3",
            "--no-evidence-prune", "--max-primitives", "4", "--compress", "--eval")
    model = prim.import_file(mesh, resolution=48, mode="mp", fit_set={"lm_iterations": 3}, evidence_prune=False,
                             max_primitives=4, compress=True, eval=True)
    assert model.to_bytes() == out.read_bytes()
    assert model.records == "deflate" and "fidelity.iou" in model.metadata


def test_import_file_part_and_merge_options_match_the_cli_flags(corpus, tmp_path):
    mesh = corpus / "samples" / "chair.obj"
    # Three groups of flags (an import each way per group keeps the suite short),
    # the last two on one 40³ grid per part.
    groups = [
        (["--max-resolution", "64", "--merge-tolerance", "0.05", "--no-strays", "--prune-after-match", "0.05",
          "--evidence-tolerance", "0.01", "--no-hints"],
         dict(max_resolution=64, merge_tolerance=0.05, strays=False, prune_after_match=0.05, evidence_tolerance=0.01,
              hints=False)),
        (["--resolution", "40", "--no-parts", "--no-union-refit", "--prune-in-fit", "--no-copies"],
         dict(resolution=40, parts=False, union_refit=False, prune_in_fit=True, copies=False)),
        (["--resolution", "40", "--raw"], dict(resolution=40, raw=True)),
    ]
    for flags, kwargs in groups:
        out = tmp_path / "cli.prim"
        run_cli("import", mesh, "-o", out, *flags)
        assert prim.import_file(mesh, **kwargs).to_bytes() == out.read_bytes(), flags
    # Any storage the writer offers: the CLI's import, then its convert.
    out, quantized = tmp_path / "cli.prim", tmp_path / "q.prim"
    run_cli("import", mesh, "-o", out)
    run_cli("convert", out, quantized, "--records", "quantized")
    model = prim.import_file(mesh, records="quantized")
    assert model.records == "quantized" and model.to_bytes() == quantized.read_bytes()
    with pytest.raises(prim.ParameterError) as info:
        prim.import_file(mesh, records="quantized", compress=True)
    assert info.value.name == "records"
    with pytest.raises(prim.ParameterError) as info:
        prim.import_file(mesh, resolution=48, max_resolution=64)
    assert info.value.name == "max_resolution"


def test_import_mesh_arrays_equal_the_file_import(corpus):
    mesh = corpus / "samples" / "chair.obj"
    vertices, faces = read_obj(mesh)
    calls = []
    model = prim.import_mesh(vertices, faces, progress=lambda stage, done, total: calls.append((stage, done, total)))
    from_file = prim.import_file(mesh)
    assert np.array_equal(model.primitives, from_file.primitives)
    meta = {k: v for k, v in from_file.metadata.items() if not k.startswith("source.")}
    assert model.metadata == meta
    assert len(model) == 6
    stages = [c[0] for c in calls]
    assert stages[0] == "tsdf" and "fit" in stages and stages[-1] == "match"
    assert calls[-1][1] == calls[-1][2]


def test_progress_errors_and_bad_input_raise(corpus):
    vertices, faces = read_obj(corpus / "samples" / "chair.obj")

    def boom(stage, done, total):
        raise KeyError("stop")

    with pytest.raises(KeyError):
        prim.import_mesh(vertices, faces, progress=boom)
    with pytest.raises(prim.ParameterError) as info:
        prim.import_mesh(vertices, faces, prune_after_match=1.5)
    assert info.value.name == "prune_after_match"
    with pytest.raises(prim.ParameterError):
        prim.import_mesh(vertices, faces, mode="fast")
    with pytest.raises(prim.ParameterError):
        prim.import_mesh(vertices, faces, fit_set={"no_such_setting": 1})
    with pytest.raises(prim.ParameterError):
        prim.import_mesh(vertices, faces, max_primitives=0)
    for key, value in [("merge_tolerance", -1.0), ("evidence_tolerance", float("nan")), ("resolution", "big")]:
        with pytest.raises(prim.ParameterError) as info:
            prim.import_mesh(vertices, faces, **{key: value})
        assert info.value.name == key
    with pytest.raises(TypeError) as info:
        prim.import_mesh(vertices, faces, no_such_option=1)
    assert "no_such_option" in str(info.value)
    with pytest.raises(prim.FormatError) as info:
        prim.import_mesh(vertices, faces + len(vertices))
    assert info.value.position["record"] == 0
    with pytest.raises(prim.FormatError):
        bad = vertices.copy()
        bad[3, 1] = np.nan
        prim.import_mesh(bad, faces)
    with pytest.raises(prim.ParameterError):
        prim.import_mesh(vertices, faces.astype(np.float64))
    with pytest.raises(prim.FormatError):
        prim.import_file(corpus / "meshes" / "broken" / "glb_bad_magic.glb")
    with pytest.raises(prim.IoError):
        prim.import_file(corpus / "no-such-mesh.obj")


def test_the_gil_is_released_during_an_import(corpus):
    vertices, faces = read_obj(corpus.joinpath(*KETCHUP))
    done = threading.Event()
    ticks = 0

    def work():
        prim.import_mesh(vertices, faces)
        done.set()

    thread = threading.Thread(target=work)
    start = time.perf_counter()
    thread.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    thread.join()
    elapsed = time.perf_counter() - start
    # With the GIL held for the whole import this loop could not run at all.
    assert elapsed > 0.05 and ticks >= 10, (elapsed, ticks)


def test_tsdf_equals_prim_tsdf(corpus, tmp_path):
    mesh = corpus / "samples" / "chair.obj"
    vertices, faces = read_obj(mesh)
    grid, norm = prim.tsdf(vertices, faces, resolution=40)
    report = cli_json("tsdf", mesh, "-o", tmp_path / "grid.npy", "--resolution", "40")
    assert grid.shape == (40, 40, 40) and grid.dtype == np.float32
    assert np.array_equal(grid, np.load(tmp_path / "grid.npy"))
    assert norm["centre"] == report["normalization"]["centre"]
    assert norm["scale"] == report["normalization"]["scale"]
    assert norm["spacing"] == report["grid"]["spacing"]
    assert norm["truncation"] == report["truncation"]
    with pytest.raises(prim.ParameterError):
        prim.tsdf(vertices, faces, resolution=1)


def test_eval_equals_prim_eval_json(corpus, tmp_path):
    mesh = corpus / "samples" / "chair.obj"
    model = prim.import_file(mesh)
    cand = tmp_path / "chair.prim"
    model.write(cand)
    args = dict(points=3000, iou_points=3000, seed=7, tau=(0.01, 0.05))
    ours = prim.eval(cand, mesh, **args)
    cli = cli_json("eval", cand, mesh, "--points", "3000", "--iou-points", "3000", "--seed", "7", "--tau", "0.01,0.05")
    cli.pop("checks")
    assert json.dumps(ours, sort_keys=True) == json.dumps(cli, sort_keys=True)
    in_memory = prim.eval(model, mesh, **args)
    assert in_memory["cd_l2_x1e3"] == ours["cd_l2_x1e3"] and in_memory["candidate"] is None
    with pytest.raises(prim.ParameterError):
        prim.eval(cand, mesh, points=0)
    with pytest.raises(TypeError):
        prim.eval(3, mesh)
