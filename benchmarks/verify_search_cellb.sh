#!/usr/bin/env bash
# Issue 21, items 1 and 6: the Hyperband search of the paper's CNN space on a new cell's recordings,
# run as 2 worker processes on one PostgreSQL study (the storage workers on several machines share).
#
#   benchmarks/verify_search_cellb.sh DATA OUT [TRIALS_PER_WORKER] [STORAGE_URL]
#
# DATA: the cell's verify folder (e.g. /tmp/cellb/cell-b). The search sees only the 70 % training
# part of `split_by_sequence(groups, 0.3, seed 0)` (fit and validation sequences inside it), never
# the test part that benchmarks/verify_factors.py scores. Without STORAGE_URL a throwaway server is
# started (.ci/postgres.sh, Debian's postgresql) and removed afterwards; with it, the workers join
# that study, and more workers on other machines may join with the same URL and study name
# (docs/verify.md). Writes OUT/worker{1,2}.json (each worker's summary), OUT/trials.json (every
# trial: worker, state, epochs reached, validation loss and AUC, hyper-parameters) and
# OUT/best.json (the best member, for `verify train --hparams` or `verify_factors.py --hparams`).
# MAX_EPOCHS (9), WIDTH (80), HEIGHT (96), MAX_MACS (150,000,000 multiply-accumulates per pair, about
# 3 x verify-default: members above are pruned untrained, so the search fits a 2-core CPU) and
# STUDY (cellb-hyperband) may be set in the environment.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:?usage: $0 DATA OUT [TRIALS_PER_WORKER] [STORAGE_URL]}
OUT=${2:?usage: $0 DATA OUT [TRIALS_PER_WORKER] [STORAGE_URL]}
N=${3:-6}
URL=${4:-}
mkdir -p "$OUT"
if [ -z "$URL" ]; then
    PG_DB=verify_search source .ci/postgres.sh
    URL=$PG_URL
fi
STUDY=${STUDY:-cellb-hyperband}
start=$(date +%s)
for w in 1 2; do
    OMP_NUM_THREADS=1 .venv/bin/graspkit --quiet --seed 0 verify search "$DATA" --storage "$URL" \
        --study-name "$STUDY" --worker-id "$w" --n-trials "$N" --max-epochs "${MAX_EPOCHS:-9}" --max-macs "${MAX_MACS:-150000000}" --width "${WIDTH:-80}" --height "${HEIGHT:-96}" \
        --json > "$OUT/worker$w.json" 2> "$OUT/worker$w.err" &
done
wait
.venv/bin/python - "$URL" "$STUDY" "$OUT" "$(( $(date +%s) - start ))" <<'PY'
import json, sys
from pathlib import Path

import optuna

from graspkit.verify.search import hparams_from_params, open_storage, study_summary, write_best

url, name, out, seconds = sys.argv[1], sys.argv[2], Path(sys.argv[3]), int(sys.argv[4])
study = optuna.load_study(study_name=name, storage=open_storage(url))
rows = []
for t in study.get_trials(deepcopy=False):
    inter = t.intermediate_values
    rows.append({"number": t.number, "worker": t.user_attrs.get("worker"), "state": t.state.name.lower(),
                 "epochs": max(inter) if inter else 0, "val_loss": t.value, "val_auc": t.user_attrs.get("val_auc"),
                 "parameters": t.user_attrs.get("parameters"), "pruned_reason": t.user_attrs.get("pruned_reason"),
                 "hparams": hparams_from_params(t.params) if t.params else None})
summary = study_summary(study)
(out / "trials.json").write_text(json.dumps({"study": name, "seconds": seconds, "summary": summary, "trials": rows},
                                            indent=2) + "\n")
if summary.get("best"):
    write_best(out / "best.json", summary)
for r in rows:
    print(f"trial {r['number']:2d} worker {r['worker']}: {r['state']:8s} {r['epochs']} epochs  "
          f"val_loss {r['val_loss'] if r['val_loss'] is None else round(r['val_loss'], 4)}  "
          f"val_auc {r['val_auc'] if r['val_auc'] is None else round(r['val_auc'], 4)}  {r['hparams']}")
print("best:", summary.get("best"), f"({seconds} s)")
PY
