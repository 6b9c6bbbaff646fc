#!/usr/bin/env bash
# `prim eval` against an independent Python implementation (trimesh sampling, SciPy
# cKDTree, libigl winding number) on corpus pairs: every figure within 3 %
# (shares in [0, 1] within 0.005). See tools/crosscheck_metrics.py.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

CORPUS="${PRIM_CORPUS:-$ROOT/corpus/meshes}"
[ -f "$CORPUS/MANIFEST.md" ] || { echo "error: the mesh corpus $CORPUS is missing" >&2; exit 1; }
PRIM="$(prim_bin)"
[ -x "$PRIM" ] || { echo "40-metrics-crosscheck: $PRIM missing (run cargo test --release first)"; exit 2; }

ensure_venv
# The Python side against closed forms first, so a disagreement below is Rust's to explain.
"$PY" "$ROOT/tools/crosscheck_metrics.py" --self-test
# Three corpus references (OBJ teapot, STL CSG, GLB duck) against candidates derived
# from them (scaled, shifted, rotated; written as OBJ and STL), and torus vs wingnut.
WORK="$ROOT/target/ci-metrics-crosscheck"
rm -rf "$WORK"
"$PY" "$ROOT/tools/crosscheck_metrics.py" --prim "$PRIM" --corpus "$CORPUS" --workdir "$WORK"
