#!/usr/bin/env bash
# Time the default workflow from empty, as a new user would run it, and tabulate Snakemake's
# per-rule benchmarks.
#
#   docs/measurements/fast_workflow/time_workflow.sh DEST [extra snakemake arguments]
#
# DEST must not exist (or be empty): the repository's committed HEAD (or COMMIT=<rev>) is cloned there, then
# `snakemake --cores 2` runs under `/usr/bin/time -v` with the active Python environment
# (activate the venv first; `predictive-pointing` must be on PATH). Kept in DEST:
#   snakemake.log   the workflow's output
#   time.txt        /usr/bin/time -v (wall clock "Elapsed", CPU, max RSS)
#   rules.md        per-rule table from benchmarks/<name>/**.tsv: jobs, wall s (sum, max), CPU s
# Run it on a quiet machine (nothing else busy): wall times under load say little.
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)
dest=${1:?usage: $0 DEST [snakemake args]}
shift
if [ -e "$dest" ] && [ -n "$(ls -A "$dest")" ]; then
    echo "$dest is not empty: the timing is from empty" >&2
    exit 2
fi
git clone --quiet "$repo" "$dest"
cd "$dest"
[ -z "${COMMIT:-}" ] || git checkout --quiet "$COMMIT"
# the clone's own package, whatever the environment has installed (an editable install of the
# working tree would otherwise time the working tree, not the commit)
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}"
echo "commit $(git rev-parse --short HEAD), $(nproc) cores, $(date -u +%FT%TZ)" > time.txt
python -c "import torch, sys, predictive_pointing as p; print('python', sys.version.split()[0], 'torch', torch.__version__, 'package', p.__file__)" >> time.txt
/usr/bin/time -v -a -o time.txt snakemake --cores 2 "$@" > snakemake.log 2>&1 || {
    echo "snakemake failed: see $dest/snakemake.log" >&2
    exit 1
}
grep -E "Elapsed|User time|System time|Maximum resident" time.txt

python - <<'PY' > rules.md
import glob, os
import pandas as pd

rows = []
for path in glob.glob("benchmarks/**/*.tsv", recursive=True):
    parts = os.path.relpath(path, "benchmarks").split(os.sep)
    # benchmarks/<name>/<rule>.tsv or benchmarks/<name>/<rule>/<job>.tsv (simulate/batch_000.tsv, ...)
    rule = parts[1] if len(parts) > 2 else os.path.splitext(parts[1])[0]
    b = pd.read_csv(path, sep="\t")
    rows.append({"rule": rule, "s": float(b["s"].iloc[-1]), "cpu_s": float(b["cpu_time"].iloc[-1])})
t = pd.DataFrame(rows).groupby("rule").agg(jobs=("s", "size"), wall_s_sum=("s", "sum"), wall_s_max=("s", "max"),
                                          cpu_s_sum=("cpu_s", "sum"))
t = t.sort_values("wall_s_sum", ascending=False)
print("| rule | jobs | wall s (sum) | wall s (max job) | CPU s (sum) |")
print("|---|---:|---:|---:|---:|")
for rule, r in t.iterrows():
    print(f"| {rule} | {int(r.jobs)} | {r.wall_s_sum:.1f} | {r.wall_s_max:.1f} | {r.cpu_s_sum:.1f} |")
print(f"| all jobs | {t.jobs.sum()} | {t.wall_s_sum.sum():.1f} | | {t.cpu_s_sum.sum():.1f} |")
PY
cat rules.md
