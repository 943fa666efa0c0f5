#!/usr/bin/env bash
# CPU time of N segments as one batch (one process) vs one process per segment, as the
# simulate rule runs them (forecast with every predictor, every controller, default config).
#
#   docs/measurements/fast_workflow/batch_vs_single.sh RESULTS_DIR SEG [SEG ...] > out.txt
#
# RESULTS_DIR is a finished run's results/<name>. Writes into a scratch folder. CPU time
# (user + sys from /usr/bin/time) is what to compare on a shared machine; wall is printed too.
set -euo pipefail
res=${1:?usage: $0 RESULTS_DIR SEG [SEG ...]}
shift
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cfg=$(python -c "import json; from predictive_pointing.config import load_config; print(json.dumps(load_config()))")
run() {  # $1: label, rest: segment ids
    local label=$1
    shift
    /usr/bin/time -f "$label %U %S %e" -a -o "$tmp/times" predictive-pointing simulate --config "$cfg" \
        --index "$res/data/index.csv" --forecast --models-dir "$res/models" --control-dir "$res/control" \
        --threads 1 --sim-dir "$tmp/sim_$label" --forecasts-dir "$tmp/fc_$label" --segments "$@" \
        --manifest "$tmp/sim_$label/m_$1.json" > /dev/null 2>&1
}
for seg in "$@"; do run single "$seg"; done
run batch "$@"
echo "segments: $*"
awk '{cpu[$1] += $2 + $3; wall[$1] += $4; n[$1]++}
     END {for (k in cpu) printf "%s: %d process(es), CPU %.1f s (user+sys), wall %.1f s\n", k, n[k], cpu[k], wall[k];
          printf "batch / single CPU ratio: %.3f\n", cpu["batch"] / cpu["single"]}' "$tmp/times"
for seg in "$@"; do  # the two ways wrote the same files
    cmp -s "$tmp/sim_single/$seg.csv" "$tmp/sim_batch/$seg.csv" && echo "$seg: metric rows identical" \
        || echo "$seg: metric rows DIFFER"
done
