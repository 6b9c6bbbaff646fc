#!/usr/bin/env bash
# The Python package (python/, workspace member prim-py): lint the member (root
# clippy skips it, it is not a default member), build and install it with
# `pip install ./python` (maturin from PyPI as the build backend) into the
# cross-checks' venv under target/, and run its pytest suite, which compares every result with
# the release `prim` binary.
#
# Cost (docs/bench-python.md): `cargo test --release` has built the `prim`
# library in target/release with the same profile, features and dependency
# features (prim-py depends on prim with its default features; the once_cell and
# getrandom lines in the two Cargo.toml files align the rest), so the package
# build compiles only pyo3, numpy and the extension. The lint (dev profile, where
# the root clippy left prim) runs beside the venv set-up and the package build.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$ROOT"
start=$SECONDS
step() { echo "50-python.sh: $1 at $((SECONDS - start)) s"; }
# One target dir for every build (maturin uses the workspace's anyway; exporting
# it keeps the lint, the package build and an inherited CARGO_TARGET_DIR on one cache).
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
lint_log="$(mktemp)"
trap 'rm -f "$lint_log"' EXIT
cargo clippy -p prim-py --all-targets -- -D warnings >"$lint_log" 2>&1 &
lint=$!
# The cross-checks' venv (tools/requirements.txt: numpy and trimesh already), so
# CI downloads them once; the package and pytest go on top.
ensure_venv
PYVENV="$VENV"
pip=("$PYVENV/bin/pip" install --quiet --disable-pip-version-check)
"${pip[@]}" -r python/requirements-test.txt
step "test requirements installed"
"${pip[@]}" ./python
step "package built and installed"
if ! wait "$lint"; then
  cat "$lint_log"
  echo "50-python.sh: cargo clippy -p prim-py failed" >&2
  exit 1
fi
step "clippy -p prim-py clean"
PRIM_BIN="$(prim_bin)"
[ -x "$PRIM_BIN" ] || cargo build --release --bin prim
export PRIM_BIN
# -rs lists every skip with its reason (Ray is an optional extra).
"$PYVENV/bin/python" -m pytest -q -rs python/tests
step "tests done"
