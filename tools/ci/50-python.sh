#!/usr/bin/env bash
# The Python package (python/, workspace member prim-py): lint the member (root
# clippy skips it, it is not a default member), build and install it with
# `pip install ./python` (maturin from PyPI as the build backend) into a fresh
# venv under target/, and run its pytest suite, which compares every result with
# the release `prim` binary.
#
# Cost: `cargo test --release` has built the `prim` library in target/release
# with the same profile and features (prim-py depends on prim with its default
# features), so the package build compiles only pyo3, numpy and the cdylib.
# Measured in docs/bench-python.md.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$ROOT"
start=$SECONDS
step() { echo "50-python.sh: $1 at $((SECONDS - start)) s"; }
cargo clippy -p prim-py --all-targets -- -D warnings
step "clippy done"
PYVENV="$ROOT/target/py-venv"
rm -rf "$PYVENV"
python3 -m venv "$PYVENV"
pip=("$PYVENV/bin/pip" install --quiet --disable-pip-version-check)
"${pip[@]}" -r python/requirements-test.txt
step "test requirements installed"
# One target dir and the release profile for every build (maturin would use them
# anyway; saying so keeps an inherited CARGO_TARGET_DIR from splitting the cache).
CARGO_TARGET_DIR="$ROOT/target" "${pip[@]}" ./python
step "package built and installed"
PRIM_BIN="$(prim_bin)"
[ -x "$PRIM_BIN" ] || cargo build --release --bin prim
export PRIM_BIN
# -rs lists every skip with its reason (Ray is an optional extra).
"$PYVENV/bin/python" -m pytest -q -rs python/tests
step "tests done"
