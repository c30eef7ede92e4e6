#!/usr/bin/env bash
# Join simulated material data sets into one folder for `graspkit material train` (issue 20):
# benchmarks/material_mix.sh SRC1 SRC2 [...] OUT. Each picture is hard-linked (copied where links
# fail) as OUT/<class>/<src name>_<file>, so the sets keep apart and nothing is drawn again.
set -euo pipefail
if [ "$#" -lt 3 ]; then echo "usage: $0 SRC1 SRC2 [...] OUT" >&2; exit 2; fi
out="${@: -1}"
if [ -e "$out" ]; then echo "$out: exists; choose a new folder" >&2; exit 2; fi
tmp="$out.partial.$$"
mkdir -p "$tmp"
for src in "${@:1:$#-1}"; do
  [ -d "$src" ] || { echo "$src: not a folder" >&2; rm -rf "$tmp"; exit 2; }
  name=$(basename "$src")
  for dir in "$src"/*/; do
    cls=$(basename "$dir")
    mkdir -p "$tmp/$cls"
    for f in "$dir"*.png; do
      [ -e "$f" ] || continue
      ln "$f" "$tmp/$cls/${name}_$(basename "$f")" 2>/dev/null || cp "$f" "$tmp/$cls/${name}_$(basename "$f")"
    done
  done
done
# what the joined set is made of, for the model card: each part's own dataset.json
"$(dirname "$0")/../.venv/bin/python" - "$tmp" "${@:1:$#-1}" <<'PY'
import json, sys
from pathlib import Path
out, srcs = Path(sys.argv[1]), sys.argv[2:]
parts = []
for s in srcs:
    f = Path(s) / "dataset.json"
    parts.append({"name": Path(s).name, **(json.loads(f.read_text()) if f.is_file() else {})})
(out / "dataset.json").write_text(json.dumps({"simulator": "graspkit.sim.material_images", "parts": parts}, indent=1) + "\n")
PY
mv "$tmp" "$out"
echo "$out: $(find "$out" -name '*.png' | wc -l) pictures"
