#!/usr/bin/env bash
# Rewrites corpus/valid/ and corpus/invalid/ from tools/corpus/gen.rs.
# Golden files promise to decode identically forever: review the diff
# (`git diff --stat corpus/`) before committing; a changed valid file is a
# format change and needs an entry in spec/CHANGES.md.
set -euo pipefail
cd "$(dirname "$0")/.."
rm -f corpus/valid/*.prim corpus/valid/*.prim.json corpus/invalid/*.prim corpus/invalid-json/*.prim.json
PRIM_REGEN_CORPUS=1 cargo test --release --test format_corpus
cargo test --release --test format_corpus
git status --short corpus/
