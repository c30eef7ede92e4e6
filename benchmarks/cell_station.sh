#!/usr/bin/env bash
# The bin cell with a material model fine-tuned on its own station's pictures (docs/cell.md,
# "The material model and the station's own pictures"): record the classification station on
# training seeds, fine-tune material-default on those pictures with the documented --init recipe
# (docs/material.md, "Adapting to your camera"), then run the bin benchmark's seeds with both models.
#
#   bash benchmarks/cell_station.sh WORK [TRAIN_SEEDS] [EVAL_SEEDS]
#
# WORK gets st_<seed>/ (the recording runs), STATION/ (their pictures, one folder per material),
# M_station/ (the fine-tuned bundle), and default_s<seed>.json / station_s<seed>.json (the figures of
# benchmarks/cell_bench.py --scenario bin). Two jobs run side by side. The shipped
# src/graspkit/models/material-station is WORK/M_station of this script's default training seeds
# (with model.onnx added by `graspkit material export`); the cell sorts with it unless --model says
# otherwise, so both arms here name their model.
set -euo pipefail
work=${1:?usage: cell_station.sh WORK [TRAIN_SEEDS] [EVAL_SEEDS]}
train=${2:-"100 101 102 103 104 105 106 107"}
eval_seeds=${3:-"3 4 5 6"}
here=$(cd "$(dirname "$0")/.." && pwd)
py="$here/.venv/bin/python"
gk="$here/.venv/bin/graspkit"
mkdir -p "$work"
export MUJOCO_GL=${MUJOCO_GL:-egl}

run2() {  # run the commands on stdin two at a time
  xargs -P 2 -I{} bash -c '{}'
}

for s in $train; do
  echo "$gk cell run --scenario bin --trials 5 --pile 8 --seed $s --model material-default --station --out $work/st_$s --json > $work/st_$s.json"
done | run2
rm -rf "$work/STATION" && mkdir -p "$work/STATION"
for s in $train; do cp -r "$work/st_$s/station/." "$work/STATION/"; done
OMP_NUM_THREADS=1 "$gk" --seed 0 material train "$work/STATION" --init material-default --epochs 10 --lr 0.003 \
  --threads 1 --out "$work/M_station" --json > "$work/M_station.json"
for s in $eval_seeds; do
  echo "PYTHONPATH=$here/src $py $here/benchmarks/cell_bench.py --scenario bin --trials 5 --pile 6 --seed $s --model material-default --out $work/default_s$s > $work/default_s$s.json"
  echo "PYTHONPATH=$here/src $py $here/benchmarks/cell_bench.py --scenario bin --trials 5 --pile 6 --seed $s --model $work/M_station --out $work/station_s$s > $work/station_s$s.json"
done | run2
"$py" - "$work" $eval_seeds <<'PY'
import json, sys
from pathlib import Path
work, seeds = Path(sys.argv[1]), sys.argv[2:]
for kind in ("default", "station"):
    n = right = objects = in_right = 0
    for s in seeds:
        for line in (work / f"{kind}_s{s}" / "picks.jsonl").read_text().splitlines():
            p = json.loads(line)
            if p["predicted"] is not None:
                n, right = n + 1, right + (p["predicted"] == p["material"])
        b = json.loads((work / f"{kind}_s{s}.json").read_text())["bin"]
        objects += b["objects"]
        in_right += round(b["sorted_right_rate"] * b["objects"])
    print(json.dumps({"model": kind, "seeds": seeds, "pictures": n, "material_right": right,
                      "objects": objects, "in_their_right_bin": in_right}))
PY
