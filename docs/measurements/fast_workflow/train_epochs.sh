#!/usr/bin/env bash
# CPU time and validation MSE of the Patch-MLP training with model.epochs 0 (the LS warm start as it is)
# and with EPOCHS fine-tuning epochs, on a finished run's training minute, one after the other.
#   docs/measurements/fast_workflow/train_epochs.sh RESULTS_DIR [EPOCHS] > out.txt
set -euo pipefail
res=${1:?usage: $0 RESULTS_DIR [EPOCHS]}
epochs=${2:-1}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for e in 0 "$epochs"; do
    /usr/bin/time -f "epochs $e: CPU %U s user + %S s sys, wall %e s" -a -o "$tmp/times" \
        predictive-pointing train --config "{\"model\": {\"epochs\": $e}}" --index "$res/data/index.csv" \
        --models-dir "$tmp/e$e" --model patchmlp --threads 2 > "$tmp/log$e" 2>&1
    python -c "import json,sys; h=json.load(open('$tmp/e$e/patchmlp_history.json')); print('epochs $e: init (LS warm start) val MSE %.4e, best %.4e at epoch %d, val per epoch %s' % (h['init_val_loss'], h['best_val_loss'], h['best_epoch'], ['%.4e' % v for v in h['val_loss']]))"
done
cat "$tmp/times"
