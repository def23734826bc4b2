#!/usr/bin/env bash
# One validation run of a candidate recipe: train on validation tasks, then measure the saved model again under the
# altered and truncated conditions; the JSONs land in OUT, the model is deleted. Resumable: a finished job is skipped.
#   run_job.sh OUT ENV SEED [name=value ...]
set -euo pipefail
out=$1 env=$2 seed=$3
shift 3
work="$out/work_${env}_s${seed}"
done_mark="$out/.done_${env}_s${seed}"
[ -e "$done_mark" ] && exit 0
mkdir -p "$work"
python benchmarks/bench_learning.py --split validation --env "$env" --variant peril --budget cpu --seed "$seed" \
    --threads 1 --curve-trials 3 --set "$@" --out-dir "$work" > "$work/train.log" 2>&1
for condition in altered truncated; do
    python benchmarks/bench_learning.py --split validation --reevaluate --condition "$condition" --env "$env" \
        --threads 1 --out-dir "$work" > "$work/$condition.log" 2>&1
done
mv "$work"/*_s"${seed}"_cpu*.json "$out/"
rm -rf "$work"
touch "$done_mark"
