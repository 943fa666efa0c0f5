"""What a simulate batch costs before its first minute, and what a minute costs (CPU seconds).

    python docs/measurements/fast_workflow/batch_cost.py RESULTS_DIR > batch_cost.txt

RESULTS_DIR is a finished default run (results/synthetic). Runs the simulate stage's batch
(forecast + every default controller, as the workflow's rule does, one BLAS / torch thread as
Snakemake sets for a 1-thread job) in fresh processes on 1 and on 5 minutes, 2 repeats each,
and fits CPU = fixed + minutes x per_minute. Prints which heavy modules a batch loaded.
"""

import json
import os
import subprocess
import sys

JOB = r"""
import json, sys, time, tempfile
from pathlib import Path
t0 = time.process_time()
try:  # as the CLI does for every stage (session 8 on; absent before)
    from predictive_pointing.allocator import keep_freed_memory
    keep_freed_memory()
except ImportError:
    pass
from predictive_pointing.stages import simulate
from predictive_pointing.config import load_config
res, segs = Path(sys.argv[1]), sys.argv[2:]
cfg = load_config()
with tempfile.TemporaryDirectory() as tmp:
    simulate.main_batch(cfg, res / "data" / "index.csv", segs, res / "control", Path(tmp) / "simulate",
                        Path(tmp) / "forecasts", models_dir=res / "models", forecast=True, threads=1,
                        manifest=Path(tmp) / "m.json")
heavy = sorted(m for m in ("torch", "control", "matplotlib", "scipy.signal", "pandas", "numba", "rerun") if m in sys.modules)
print(json.dumps({"cpu": time.process_time() - t0, "heavy": heavy}))
"""


def run(res, segs):
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", JOB, res, *segs], env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    res = sys.argv[1]
    one, five = ["seg001"], [f"seg{i:03d}" for i in range(1, 6)]
    a = min(run(res, one)["cpu"] for _ in range(2))
    r5 = [run(res, five) for _ in range(2)]
    b = min(r["cpu"] for r in r5)
    per = (b - a) / 4
    fixed = a - per
    print(f"CPU s of a batch: 1 minute {a:.2f}, 5 minutes {b:.2f} (best of 2 each)")
    print(f"-> fixed {fixed:.2f} s a process (Python, imports, models, first-use costs), {per:.2f} s a minute")
    print(f"heavy modules loaded by a batch: {', '.join(r5[0]['heavy'])}")
    for spj in (14, 28, 56):
        jobs = -(-111 // spj)
        print(f"segments_per_job {spj}: {jobs} jobs, CPU {jobs * fixed + 111 * per:.0f} s for 111 minutes")


if __name__ == "__main__":
    main()
