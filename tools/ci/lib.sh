# Shared helpers for tools/ci/*.sh (sourced, not run).
# The Python venv and the npm tools live under target/ so a clean checkout builds them afresh.
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
VENV="$ROOT/target/ci-venv"
NODE_DIR="$ROOT/target/ci-node"

# ensure_venv: a Python virtual environment with tools/requirements.txt installed; sets PY.
ensure_venv() {
  if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
  fi
  if [ ! -f "$VENV/.installed" ] || ! cmp -s "$ROOT/tools/requirements.txt" "$VENV/.installed"; then
    "$VENV/bin/pip" install --quiet --disable-pip-version-check -r "$ROOT/tools/requirements.txt"
    cp "$ROOT/tools/requirements.txt" "$VENV/.installed"
  fi
  PY="$VENV/bin/python"
}

# ensure_validator: the Khronos glTF validator from npm; sets GLTF_VALIDATOR_DIR.
ensure_validator() {
  mkdir -p "$NODE_DIR"
  if [ ! -d "$NODE_DIR/node_modules/gltf-validator" ]; then
    (cd "$NODE_DIR" && npm install --silent --no-audit --no-fund gltf-validator@2.0.0-dev.3.10 >/dev/null)
  fi
  GLTF_VALIDATOR_DIR="$NODE_DIR/node_modules/gltf-validator"
}

# prim_bin: path of the release `prim` binary (built by `cargo test --release`).
prim_bin() {
  echo "$ROOT/target/release/prim"
}
