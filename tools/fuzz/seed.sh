#!/bin/sh
# Fills tools/fuzz/corpus/<target>/ with seed inputs for every fuzz target:
# the repository's corpora (corpus/valid, corpus/invalid, corpus/regression,
# corpus/meshes) plus a few files generated here (meshes exported by `prim`
# from corpus/valid, glTF files with their buffers embedded as data: URIs,
# since the fuzz targets read without a base directory, and the first lines of
# the large OBJ / ASCII STL files). Run from the repository root after
# `cargo build --release`; the seeds are not committed (.gitignore).
set -eu
root=$(pwd)
fuzz="$root/tools/fuzz/corpus"
prim="$root/target/release/prim"
[ -x "$prim" ] || { echo "seed.sh: build prim first (cargo build --release)" >&2; exit 2; }
for t in decode read_obj read_stl read_gltf read_glb; do mkdir -p "$fuzz/$t"; done
# small NAME DEST DIR...: copies the files called NAME under DIR... smaller than 64 KiB.
small() { name=$1; dest=$2; shift 2; find "$@" -type f -name "$name" -size -64k -exec cp {} "$dest/" \; ; }

# .prim decoder: every valid, invalid and regression file.
cp corpus/valid/*.prim corpus/valid/*.prim.json corpus/invalid/*.prim corpus/invalid-json/*.json \
   corpus/regression/*.prim "$fuzz/decode/"

# Meshes from the corpus, small ones whole, large text ones cut after 400 lines.
small '*.obj' "$fuzz/read_obj" corpus/meshes/obj corpus/meshes/broken
small '*.stl' "$fuzz/read_stl" corpus/meshes/stl corpus/meshes/broken
small '*.glb' "$fuzz/read_glb" corpus/meshes/glb corpus/meshes/broken corpus/regression
small '*.gltf' "$fuzz/read_gltf" corpus/meshes/broken corpus/regression
for f in corpus/meshes/obj/*.obj corpus/meshes/stl/*ascii*.stl; do
    head -n 400 "$f" > "$fuzz/read_$(echo "${f##*.}")/head-$(basename "$f")"
done

# glTF files of the corpus with their .bin buffers embedded (data: URIs).
for g in $(find corpus/meshes/gltf -name '*.gltf' -size -256k); do
    python3 - "$g" "$fuzz/read_gltf/embedded-$(basename "$g")" <<'EOF'
import base64, json, os, sys
src, dst = sys.argv[1], sys.argv[2]
doc = json.load(open(src))
total = 0
for b in doc.get("buffers", []):
    uri = b.get("uri", "")
    if uri and not uri.startswith("data:"):
        data = open(os.path.join(os.path.dirname(src), uri), "rb").read()
        total += len(data)
        b["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
doc.pop("images", None); doc.pop("textures", None); doc.pop("samplers", None)
for m in doc.get("materials", []):
    for k in list(m):
        if k.endswith("Texture"):
            del m[k]
    m.get("pbrMetallicRoughness", {}).pop("baseColorTexture", None)
    m.get("pbrMetallicRoughness", {}).pop("metallicRoughnessTexture", None)
if total <= 96 * 1024:
    json.dump(doc, open(dst, "w"))
EOF
done

# Meshes exported by prim itself from the valid .prim files (coarse, so small).
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for p in corpus/valid/all-types.prim corpus/valid/subtract-bowl.prim corpus/valid/two-primitives.prim; do
    n=$(basename "$p" .prim)
    "$prim" -q export "$p" -o "$fuzz/read_obj/gen-$n.obj" --segments 8
    "$prim" -q export "$p" -o "$fuzz/read_stl/gen-$n.stl" --segments 8
    "$prim" -q export "$p" -o "$fuzz/read_stl/gen-$n-ascii.stl" --segments 8 --ascii
    "$prim" -q export "$p" -o "$fuzz/read_glb/gen-$n.glb" --segments 8
    "$prim" -q export "$p" -o "$tmp/$n.gltf" --segments 8 --merge
    python3 - "$tmp/$n.gltf" "$fuzz/read_gltf/gen-$n.gltf" <<'EOF'
import base64, json, os, sys
src, dst = sys.argv[1], sys.argv[2]
doc = json.load(open(src))
for b in doc["buffers"]:
    data = open(os.path.join(os.path.dirname(src), b["uri"]), "rb").read()
    b["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
json.dump(doc, open(dst, "w"))
EOF
done
# Hand-written corner cases: polygons, negative indices, a node DAG.
printf 'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -3 -1\ng a\nl 1 2\n' \
    > "$fuzz/read_obj/gen-polygon.obj"
for t in decode read_obj read_stl read_gltf read_glb; do
    echo "$t: $(ls "$fuzz/$t" | wc -l) seeds, $(du -sk "$fuzz/$t" | cut -f1) KiB"
done
