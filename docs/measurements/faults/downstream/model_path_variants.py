"""Which half of the model-path rule (adaptive.learnable) stops the runaway: not learning, or the static output too.

    nice -n 10 python docs/measurements/faults/downstream/model_path_variants.py learn_only bl   # refits only
    nice -n 10 python docs/measurements/faults/downstream/model_path_variants.py full bl         # the rule as shipped
    (q instead of bl: the quick twin) -> model_path_variants.txt

Downstream, the readback on, the true mirror 5 % slower, one 30 ms readback dropout at 1 s of the
first test segment's first 3 s; the PIDs, the static and the adaptive feedforward. ``learn_only``
monkeypatches ``adaptive.held_windows`` to read ``loop.valid`` alone (the correction stays on where
its window reads model-path frames; the refits still leave them out).
"""
import sys
import tempfile
import numpy as np, pandas as pd
from pathlib import Path
from predictive_pointing.config import load_config
from predictive_pointing.stages.faults import main
from predictive_pointing.control import adaptive as A
mode = sys.argv[1]; bl = sys.argv[2] == "bl"
if mode == "learn_only":  # the correction stays on where its window reads model-path frames; only the refits skip them
    orig = A.held_windows
    def hw(loop, shape, lag, taps, valid=None):
        if valid is None:
            v = getattr(loop, "valid", None)
            if v is None or np.all(v):
                return None
            valid = np.asarray(v, bool)
        return orig(loop, shape, lag, taps, valid=valid)
    A.held_windows = hw
cfg = load_config("config/variants/bandlimited.yaml" if bl else "config/quick.yaml")
cfg["control"]["sensing"] = "downstream"; cfg["control"]["mirror_error"]["f_pct"] = -5.0
cfg["control"]["mirror_readback"] = True
cfg["faults"]["segments"] = 1; cfg["faults"]["duration_s"] = 3.0
cfg["faults"]["controllers"] = ["feedforward", "feedforward_adaptive"]
cfg["faults"]["inject"] = [{"kind": "readback_dropout", "start_s": 1.0, "duration_ms": 30.0}]
r = "results/variant_bandlimited" if bl else "results/quick"
out = Path(tempfile.mkdtemp())  # the table is printed below
paths = main(cfg, f"{r}/data/index.csv", f"{r}/control", f"{r}/models", out / "faults.csv", out / "faults.png", out / "s.csv")
t = pd.read_csv(out / "faults.csv")
print(mode, sys.argv[2]); print(t[t.fault == "readback_dropout"][["controller", "axis", "rms_fault", "rms_after", "peak_command", "recovery_ms"]].round(3).to_string())
