"""Profile one simulate job (CPU time, not wall: the machine may be shared).

    python docs/measurements/fast_workflow/profile_segment.py RESULTS_DIR SEGMENT [SEGMENT ...] > out.txt

RESULTS_DIR is a finished run's results/<name> (data/index.csv, models/, control/). The job
runs as the workflow's simulate rule runs it (forecast with every predictor, then every
controller) on the default config, writing into a scratch folder; prints the CPU seconds of
the imports and of the job, and the cProfile summary (top 40 by cumulative and by own CPU
time). The profiler inflates the imports (many small calls), so the job runs twice: first
unprofiled for its CPU seconds (imports included, as in a fresh process), then profiled.
"""

import cProfile
import io
import pstats
import sys
import tempfile
import time
from pathlib import Path

t0 = time.process_time()
try:  # as the CLI does for every stage (session 8 on)
    from predictive_pointing.allocator import keep_freed_memory

    keep_freed_memory()
except ImportError:
    pass
from predictive_pointing.stages import simulate  # noqa: E402  (the CLI's import chain is lazy)
from predictive_pointing.config import load_config  # noqa: E402

res, segments = Path(sys.argv[1]), sys.argv[2:]
cfg = load_config()
t_import = time.process_time() - t0
prof = cProfile.Profile(time.process_time)


def job(tmp):
    simulate.main_batch(cfg, res / "data" / "index.csv", segments, res / "control", Path(tmp) / "simulate",
                        Path(tmp) / "forecasts", models_dir=res / "models", forecast=True, threads=1,
                        manifest=Path(tmp) / "m.json")


with tempfile.TemporaryDirectory() as tmp:
    t1 = time.process_time()
    job(tmp)
    t_plain = time.process_time() - t1
    heavy = sorted(m for m in ("torch", "control", "matplotlib", "scipy.signal", "pandas", "numba", "rerun")
                   if m in sys.modules)
with tempfile.TemporaryDirectory() as tmp:
    t1 = time.process_time()
    prof.enable()
    job(tmp)
    prof.disable()
    t2 = time.process_time()
    sizes = {p.relative_to(tmp).as_posix(): p.stat().st_size for p in Path(tmp).rglob("*") if p.is_file()}
print(f"segments: {' '.join(segments)}")
print(f"CPU s, unprofiled: stage import {t_import:.2f}; first run (its imports included) {t_plain:.2f}")
print(f"CPU s, profiled second run (imports done): {t2 - t1:.2f} ({(t2 - t1) / len(segments):.2f} per segment)")
print("heavy modules loaded:", ", ".join(heavy))
print("files written (bytes):", ", ".join(f"{k} {v}" for k, v in sorted(sizes.items())))
out = io.StringIO()
pstats.Stats(prof, stream=out).sort_stats("cumulative").print_stats(40)
pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(40)
print(out.getvalue())
