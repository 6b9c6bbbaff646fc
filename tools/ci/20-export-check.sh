#!/usr/bin/env bash
# Export check: every .prim in corpus/valid/ plus generated fixtures (several posed primitives
# of every type, written by `tests/export.rs::export_check_fixtures`) is exported with
# `prim export` to GLB, glTF (+.bin), merged GLB, OBJ, binary and ASCII STL, and with `--solid`
# (one boundary mesh of the solid, spec §7.5) to GLB; files with negative primitives
# (corpus/valid/subtract-*.prim and `tests/subtract.rs::subtract_export_fixtures`, 30 primitives
# of which 10 negative) are exported as solids by default. Then
#  - the Khronos glTF validator (npm gltf-validator) must report 0 errors and 0 warnings on
#    every .glb / .gltf (tools/export-check/validate-gltf.js);
#  - trimesh must load every OBJ, STL and GLB and find each primitive watertight after
#    merging vertices, with our triangle count, our volume and the closed-form volume
#    (tools/export-check/check-meshes.py).
set -euo pipefail
source "$(dirname "$0")/lib.sh"
PRIM="$(prim_bin)"
[ -x "$PRIM" ] || { echo "missing $PRIM (run cargo build --release)"; exit 1; }
OUT="$ROOT/target/export-check"
rm -rf "$OUT"
mkdir -p "$OUT/fixtures" "$OUT/out"

(cd "$ROOT" && PRIM_EXPORT_CHECK_DIR="$OUT/fixtures" cargo test --release --quiet --test export \
  -- --ignored --exact export_check_fixtures >/dev/null)
(cd "$ROOT" && PRIM_EXPORT_CHECK_DIR="$OUT/fixtures" cargo test --release --quiet --test subtract \
  -- --ignored --exact subtract_export_fixtures >/dev/null)

inputs=("$OUT"/fixtures/*.prim "$ROOT"/corpus/valid/*.prim)
[ "${#inputs[@]}" -ge 15 ] || { echo "too few inputs: ${#inputs[@]}"; exit 1; }

gltf_files=()
mesh_pairs=()
for in in "${inputs[@]}"; do
  base="$OUT/out/$(basename "$in" .prim)"
  export_one() { # OUT_FILE [options...]
    local out="$1"; shift
    "$PRIM" export "$in" -o "$out" --json "$@" >"$out.json"
  }
  export_one "$base.glb"
  export_one "$base.gltf"
  export_one "$base-merged.glb" --merge
  export_one "$base.obj"
  export_one "$base.stl"
  export_one "$base-ascii.stl" --ascii
  export_one "$base-solid.glb" --solid
  gltf_files+=("$base.glb" "$base.gltf" "$base-merged.glb" "$base-solid.glb")
  # trimesh cannot load a file without triangles: check only non-empty models.
  if ! grep -q '"triangles": 0,' "$base.glb.json"; then
    for f in "$base.glb" "$base-merged.glb" "$base.obj" "$base.stl" "$base-ascii.stl" "$base-solid.glb"; do
      mesh_pairs+=("$f" "$f.json")
    done
  fi
done

echo "-- Khronos glTF validator: ${#gltf_files[@]} files"
ensure_validator
if ! node "$ROOT/tools/export-check/validate-gltf.js" "$GLTF_VALIDATOR_DIR" "${gltf_files[@]}" >"$OUT/validator.log" 2>&1; then
  grep -v '^ok ' "$OUT/validator.log"
  exit 1
fi
tail -n 1 "$OUT/validator.log"

echo "-- trimesh: $(( ${#mesh_pairs[@]} / 2 )) files"
ensure_venv
if ! "$PY" "$ROOT/tools/export-check/check-meshes.py" "${mesh_pairs[@]}" >"$OUT/trimesh.log" 2>&1; then
  grep -v '^ok ' "$OUT/trimesh.log"
  exit 1
fi
tail -n 1 "$OUT/trimesh.log"
