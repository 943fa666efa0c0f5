"""Profile one simulate job (CPU time, not wall: the machine may be shared).

    python docs/measurements/fast_workflow/profile_segment.py RESULTS_DIR SEGMENT [SEGMENT ...] > out.txt

RESULTS_DIR is a finished run's results/<name> (data/index.csv, models/, control/). The job
runs as the workflow's simulate rule runs it (forecast with every predictor, then every
controller) on the default config, writing into a scratch folder; prints the CPU seconds of
the imports and of the job, and the cProfile summary (cumulative CPU time, top 40).
"""

import cProfile
import io
import pstats
import sys
import tempfile
import time
from pathlib import Path

t0 = time.process_time()
from predictive_pointing.stages import simulate  # noqa: E402  (the CLI's import chain is lazy)
from predictive_pointing.config import load_config  # noqa: E402

res, segments = Path(sys.argv[1]), sys.argv[2:]
cfg = load_config()
prof = cProfile.Profile(time.process_time)
with tempfile.TemporaryDirectory() as tmp:
    t1 = time.process_time()
    prof.enable()
    simulate.main_batch(cfg, res / "data" / "index.csv", segments, res / "control", Path(tmp) / "simulate",
                        Path(tmp) / "forecasts", models_dir=res / "models", forecast=True, threads=1,
                        manifest=Path(tmp) / "m.json")
    prof.disable()
    t2 = time.process_time()
    sizes = {p.relative_to(tmp).as_posix(): p.stat().st_size for p in Path(tmp).rglob("*") if p.is_file()}
print(f"segments: {' '.join(segments)}")
print(f"CPU s: stage import {t1 - t0:.2f}, job {t2 - t1:.2f} ({(t2 - t1) / len(segments):.2f} per segment)")
print("files written (bytes):", ", ".join(f"{k} {v}" for k, v in sorted(sizes.items())))
out = io.StringIO()
pstats.Stats(prof, stream=out).sort_stats("cumulative").print_stats(40)
print(out.getvalue())
