"""examples/ray_batch.py: the batch function always, the Ray Data route when Ray is installed."""

import importlib.util
import shutil

import pytest

import prim
from conftest import ROOT, run_cli


def load_example():
    spec = importlib.util.spec_from_file_location("ray_batch", ROOT / "examples" / "ray_batch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def folder(corpus, tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    shutil.copy(corpus / "samples" / "chair.obj", meshes / "chair.obj")
    shutil.copy(corpus / "meshes" / "broken" / "obj_empty.obj", meshes / "empty.obj")
    return meshes


def check_rows(rows, tmp_path, out):
    by_name = {r["path"].rsplit("/", 1)[-1]: r for r in rows}
    assert set(by_name) == {"chair.obj", "empty.obj"}
    assert by_name["empty.obj"]["error"].startswith("FormatError")
    chair = by_name["chair.obj"]
    assert chair["error"] == "" and int(chair["primitives"]) == 6
    cli = tmp_path / "cli.prim"
    run_cli("import", tmp_path / "meshes" / "chair.obj", "-o", cli)
    assert (out / "chair.prim").read_bytes() == cli.read_bytes()
    assert len(prim.read(out / "chair.prim")) == 6


def test_convert_batch_without_ray(corpus, tmp_path):
    example = load_example()
    meshes = folder(corpus, tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    batch = {"path": [str(meshes / "chair.obj"), str(meshes / "empty.obj")]}
    result = example.convert_batch(batch, str(out))
    rows = [dict(zip(result, values)) for values in zip(*result.values())]
    check_rows(rows, tmp_path, out)


def test_ray_data_local_mode(corpus, tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (optional: pip install 'ray[data]')")
    pytest.importorskip("ray.data", reason="Ray Data is not installed (optional: pip install 'ray[data]')")
    example = load_example()
    meshes = folder(corpus, tmp_path)
    out = tmp_path / "out"
    rows = example.convert_folder(meshes, out, batch_size=1, local=True)
    check_rows(rows, tmp_path, out)
