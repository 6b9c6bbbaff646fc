"""Shared fixtures: the repository, its corpus and the release `prim` binary."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CORPUS = ROOT / "corpus"


def prim_bin() -> pathlib.Path:
    """The CLI the bindings are compared with (`cargo build --release` builds it)."""
    path = pathlib.Path(os.environ.get("PRIM_BIN", ROOT / "target" / "release" / "prim"))
    # A missing binary is a failure, never a skip: the comparison is the point.
    assert path.is_file(), f"{path} is missing: run `cargo build --release` first"
    return path


def run_cli(*args, check=True):
    """Runs `prim ARGS...` and returns the completed process."""
    proc = subprocess.run([str(prim_bin()), *map(str, args)], capture_output=True, text=True)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def cli_json(*args):
    """Runs `prim ARGS... --json` and parses its stdout."""
    return json.loads(run_cli(*args, "--json").stdout)


@pytest.fixture(scope="session")
def corpus() -> pathlib.Path:
    assert (CORPUS / "meshes" / "MANIFEST.md").is_file(), f"the corpus is missing at {CORPUS}"
    return CORPUS
