#!/usr/bin/env bash
# The Python package (python/, workspace member prim-py): lint the member (root
# clippy skips it, it is not a default member), build and install it with pip
# (maturin from PyPI) into a venv under target/, and run its pytest suite, which
# compares every result with the release `prim` binary.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$ROOT"
cargo clippy -p prim-py --all-targets -- -D warnings
PYVENV="$ROOT/target/py-venv"
[ -x "$PYVENV/bin/python" ] || python3 -m venv "$PYVENV"
pip=("$PYVENV/bin/pip" install --quiet --disable-pip-version-check)
"${pip[@]}" -r python/requirements-test.txt
"${pip[@]}" --force-reinstall --no-deps ./python
PRIM_BIN="$(prim_bin)"
[ -x "$PRIM_BIN" ] || cargo build --release --bin prim
export PRIM_BIN
# -rs lists every skip with its reason (Ray is an optional extra).
"$PYVENV/bin/python" -m pytest -q -rs python/tests
