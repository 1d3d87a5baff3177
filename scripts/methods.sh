#!/usr/bin/env bash
# Every method on every shared model, from one command (`make methods`): each model is rendered
# to a 16-bit depth image, then made into a relief by the paper's method (on the rendered
# normals), direct, weyrich2007 and sun2009, all at the same size (100 mm wide, 5 mm high), and
# drawn side by side, one row per model, in that column order.
#   scripts/methods.sh [OUT_DIR] [SIZE]      (default methods/ and 512 px)
# Writes OUT_DIR/MODEL-METHOD.stl, OUT_DIR/MODEL.png (one row) and OUT_DIR/all.png (every row).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-methods}
size=${2:-512}
build=${BUILD:-build}
data=${BASRELIEF_DATA_DIR:-../shared/data}/models
basrelief="$build/basrelief"
mkdir -p "$out"
rows=()
for model in "$data"/*.obj "$data"/*.off "$data"/*.glb; do
  [[ -e "$model" ]] || continue
  name=$(basename "${model%.*}")
  "$basrelief" render "$model" -o "$out/$name-normals.png" --size "$size" \
    --depth "$out/$name-depth.png" -q
  common=(--width-mm 100 --height 5 -q)
  "$basrelief" relief "$out/$name-normals.png" -o "$out/$name-paper.stl" "${common[@]}"
  for method in direct weyrich2007 sun2009; do
    "$basrelief" relief "$out/$name-depth.png" --method "$method" --mesh error --max-error 0.2% \
      -o "$out/$name-$method.stl" "${common[@]}"
  done
  row=("$out/$name-paper.stl" "$out/$name-direct.stl" "$out/$name-weyrich2007.stl"
       "$out/$name-sun2009.stl")
  "$build/side_by_side" "$out/$name.png" 4 1600 "${row[@]}"
  rows+=("${row[@]}")
  echo "methods: $name" >&2
done
"$build/side_by_side" "$out/all.png" 4 2400 "${rows[@]}"
echo "methods: wrote $out/*.png (columns: paper, direct, weyrich2007, sun2009)" >&2
