#!/usr/bin/env bash
# Independent check of the .prim spec: tools/read_prim.py (stdlib Python, written from
# spec/prim-format.md alone) must agree with `prim info --json` on every corpus/valid/*.prim
# file, and with `prim validate --json` (same § and byte offset) on every corpus/invalid/ file.
set -euo pipefail
source "$(dirname "$0")/lib.sh"
PRIM="$(prim_bin)"
[ -x "$PRIM" ] || { echo "missing $PRIM (run cargo build --release)"; exit 1; }
python3 - "$PRIM" "$ROOT" <<'PY'
import glob, json, math, os, subprocess, sys
prim, root = sys.argv[1], sys.argv[2]
sys.path.insert(0, os.path.join(root, "tools"))
import read_prim

def close(a, b, path):
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(close(a[k], b[k], f"{path}.{k}") for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(close(x, y, path) for x, y in zip(a, b))
    return a == b

failures = 0
valid = sorted(glob.glob(os.path.join(root, "corpus/valid/*.prim")))
assert len(valid) >= 7, "too few golden files"
for f in valid:
    ours = json.loads(subprocess.run([prim, "info", "--json", f], check=True, capture_output=True).stdout)
    ours.pop("path")
    with open(f, "rb") as fh:
        theirs = read_prim.read(fh.read())
    if not close(ours, theirs, ""):
        failures += 1
        print(f"MISMATCH {f}\n  prim:      {json.dumps(ours, sort_keys=True)}\n  read_prim: {json.dumps(theirs, sort_keys=True)}")
invalid = sorted(glob.glob(os.path.join(root, "corpus/invalid/*.prim")))
for f in invalid:
    out = subprocess.run([prim, "validate", "--json", f], capture_output=True)
    assert out.returncode == 1, f"{f}: prim validate exit {out.returncode}"
    first = json.loads(out.stdout)["files"][0]["findings"][0]
    with open(f, "rb") as fh:
        data = fh.read()
    try:
        read_prim.read(data)
        failures += 1
        print(f"ACCEPTED by read_prim.py: {f}")
        continue
    except read_prim.Invalid as e:
        got = (e.section, e.byte)
    want = (first["section"], first["position"].get("byte"))
    if got != want:
        failures += 1
        print(f"DISAGREE {f}: prim {want}, read_prim.py {got}")
print(f"read_prim.py: {len(valid)} valid and {len(invalid)} invalid files checked, {failures} disagreement(s)")
sys.exit(1 if failures else 0)
PY
