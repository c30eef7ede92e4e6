#!/usr/bin/env bash
# Are the figures of every job unchanged by a refactoring? Runs the same four accuracy benchmarks
# with the code of an older commit and with the working tree, on the same data, and prints every
# figure that differs (timings, paths and load averages excepted).
#
#   benchmarks/before_after.sh COMMIT [WORK_DIR] [AFTER_COMMIT]
#
# AFTER_COMMIT (default: the working tree) is the other side. WORK_DIR (default: ./runs/before-after) keeps the data it simulates (verify HELDOUT_A, grasp
# UNSEEN9_U; see benchmarks/RESULTS.md) and the JSON of each side. About 15 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
before=${1:?usage: benchmarks/before_after.sh COMMIT [WORK_DIR] [AFTER_COMMIT]}
work=$(realpath -m "${2:-runs/before-after}")
after=${3:-}
mkdir -p "$work"
py="$PWD/.venv/bin/python"  # not realpath: that resolves the venv link to the bare interpreter
tree="$work/tree-$before"
[ -d "$tree" ] || git worktree add -q --detach "$tree" "$before"
here="$PWD"
if [ -n "$after" ]; then
    here="$work/tree-$after"
    [ -d "$here" ] || git worktree add -q --detach "$here" "$after"
fi
export OMP_NUM_THREADS=1
gk() { PYTHONPATH="$tree/src" "$py" -m graspkit.cli.main "$@"; }  # data made by the older code: the same bytes for both
[ -d "$work/HELDOUT_A" ] || gk --seed 7 verify simulate --sequences 120 --first-index 5000 --out "$work/HELDOUT_A"
[ -d "$work/UNSEEN9_U" ] || gk --seed 9 grasp simulate --scenes 400 --no-dressing --out "$work/UNSEEN9_U"
for side in before after; do
    if [ "$side" = before ]; then src="$tree/src"; bench="$tree/benchmarks"; else src="$here/src"; bench="$here/benchmarks"; fi
    models="$src/graspkit/models"
    export PYTHONPATH="$src"
    "$py" "$bench/verify_accuracy.py" --data "$work/HELDOUT_A" --model "$models/verify-default" > "$work/verify_$side.json"
    "$py" "$bench/material_accuracy.py" --n 1000 --seed 424242 > "$work/material_$side.json"
    "$py" "$bench/grasp_hold.py" --data "$work/UNSEEN9_U" --model "default=$models/grasp-default" --json > "$work/grasp_$side.json"
    "$py" "$bench/points_accuracy.py" --model "$models/points-conveyor" --seen 300 --unseen 50 --json > "$work/points_$side.json"
done
"$py" - "$work" <<'PY'
import json, sys
work = sys.argv[1]
import re
SKIP_KEYS = {"model", "data", "path", "load_average"}        # where and when it ran, not what it measured

def timing(part):
    return part == "ms" or part.startswith("ms_") or part.endswith("_ms") or any(
        s in part for s in ("seconds", "time", "fps"))

def skipped(key):
    parts = [p for p in re.split(r"[.\[\]]", key) if p and not p.isdigit()]
    return bool(set(parts) & SKIP_KEYS) or any(timing(p) for p in parts)

def flat(d, p=""):
    if isinstance(d, dict):
        return {k2: v2 for k, v in d.items() for k2, v2 in flat(v, f"{p}.{k}" if p else k).items()}
    if isinstance(d, list):
        return {k2: v2 for i, v in enumerate(d) for k2, v2 in flat(v, f"{p}[{i}]").items()}
    return {p: d}

worst = 0.0
for job in ("verify", "material", "grasp", "points"):
    a, b = (flat(json.load(open(f"{work}/{job}_{s}.json"))) for s in ("before", "after"))
    keys = [k for k in sorted(set(a) | set(b)) if not skipped(k)]
    diff = {k: (a.get(k), b.get(k)) for k in keys if a.get(k) != b.get(k)}
    for k, (x, y) in diff.items():
        if isinstance(x, float) and isinstance(y, float):
            worst = max(worst, abs(x - y))
    print(f"{job}: {len(keys)} figures compared, {len(diff)} differ" + "".join(f"\n  {k}: {x} -> {y}" for k, (x, y) in diff.items()))
print(f"largest numeric difference: {worst:.3g}")
PY
