"""The supervised bundle's per-sample compute in one process (docs/measurements/bench/inprocess.py, quick test
minute, first SAMPLES) with the per-sample supervisor of today's tree ('new') or of git revision REV ('old').

    OPENBLAS_NUM_THREADS=1 python docs/measurements/supervisor/inprocess_rev.py old|new [REV] [SAMPLES]

Needs results/quick/export_bench (docs/measurements/bench/measure.py). Everything else (PID, adaptive
feedforward) is the working tree's.
"""
import subprocess
import sys
import types
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import predictive_pointing.control.supervisor_streaming as ss  # noqa: E402

which = sys.argv[1]
rev = sys.argv[2] if len(sys.argv) > 2 else "992b1d6~1"
samples = sys.argv[3] if len(sys.argv) > 3 else "60000"
if which == "old":
    src = subprocess.run(["git", "show", f"{rev}:src/predictive_pointing/control/supervisor_streaming.py"],
                         capture_output=True, text=True, check=True).stdout
    mod = types.ModuleType("predictive_pointing.control._supervisor_streaming_rev")
    mod.__package__ = "predictive_pointing.control"
    exec(compile(src, "supervisor_streaming_rev.py", "exec"), mod.__dict__)
    ss.StreamingSupervisor = mod.StreamingSupervisor  # deploy/runtime.py imports it at construction
import inprocess  # noqa: E402

print(which if which == "new" else f"old ({rev})", flush=True)
inprocess.main([samples, "supervised"])
