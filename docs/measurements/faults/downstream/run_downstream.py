"""The faults study with downstream sensing on the quick twin (results/quick), with and without the readback.

    nice -n 10 python docs/measurements/faults/downstream/run_downstream.py readback   # control.mirror_readback: true
    nice -n 10 python docs/measurements/faults/downstream/run_downstream.py model      # d_hat = y + G_model v
    nice -n 10 python docs/measurements/faults/downstream/run_downstream.py upstream   # the same set upstream
    nice -n 10 python docs/measurements/faults/downstream/run_downstream.py readback -5   # the true mirror 5 % slower
    nice -n 10 python docs/measurements/faults/downstream/run_downstream.py model -5 100 nostall  # than the
        # model (control.relaxation.max_iter 100; nostall: downstream_faults.FAULTED_STALL_RUNS = 0, no stall check:
        # the supervisor's loop through d_hat contracts too slowly for it at this mirror error)
    ... model -5 100 nosup   # without the supervisor (before the time-marching fallback its loop did not converge)
    ... model -5 30 bl       # bl: the band-limited variant (config/variants/bandlimited.yaml,
        # results/variant_bandlimited) -> bl_<mode>_f-5/
    ... model -5 30 bl ffonly  # only the static feedforward beside the PIDs -> bl_model_f-5_ffonly/

control.sensing: downstream; 1 test segment x its first 3 s; a few fault kinds (dropped frames, an
outlier, a 30 ms blackout, a beam step, a stuck sensor; with the readback also a 30 ms
readback_dropout), the windup rows (stroke 1.5 x P2V, a 2 x P2V step held 200 ms, with and without
anti-windup); faults.controllers: feedforward, feedforward_adaptive, supervised beside the PIDs the
study always runs. Writes <mode>/faults.csv, faults_summary.csv, faults.png here; prints the summary
and the checks (finite, bounded, supervisor vs the PID on the measured residual, windup recovery).
"""
import logging
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from predictive_pointing.config import load_config
from predictive_pointing.stages.faults import main

mode = sys.argv[1] if len(sys.argv) > 1 else "readback"
f_pct = float(sys.argv[2]) if len(sys.argv) > 2 else 0.0
bl = "bl" in sys.argv[4:]
logging.basicConfig(level=logging.INFO)
out = Path(__file__).parent / (("bl_" if bl else "") + (mode if not f_pct else f"{mode}_f{f_pct:+g}"))
out.mkdir(exist_ok=True)
cfg = load_config("config/variants/bandlimited.yaml" if bl else "config/quick.yaml")
cfg["control"]["sensing"] = "upstream" if mode == "upstream" else "downstream"
cfg["control"]["mirror_error"]["f_pct"] = f_pct
if len(sys.argv) > 3:
    cfg["control"]["relaxation"]["max_iter"] = int(sys.argv[3])
if "nostall" in sys.argv[4:]:
    from predictive_pointing.control import downstream_faults

    downstream_faults.FAULTED_STALL_RUNS = 0
cfg["control"]["mirror_readback"] = mode == "readback"
cfg["faults"]["segments"] = 1
cfg["faults"]["duration_s"] = 3.0
cfg["faults"]["controllers"] = ["feedforward", "feedforward_adaptive", "supervised"]
if "nosup" in sys.argv[4:]:
    cfg["faults"]["controllers"] = ["feedforward", "feedforward_adaptive"]
if "ffonly" in sys.argv[4:]:  # the static feedforward beside the PIDs (no adaptive controller, no supervisor)
    cfg["faults"]["controllers"] = ["feedforward"]
    out = out.with_name(out.name + "_ffonly")
    out.mkdir(exist_ok=True)
inject = [{"kind": "missing", "start_s": 1.0, "duration_ms": 200.0, "rate": 0.2},
          {"kind": "outlier", "start_s": 1.0, "duration_ms": 0.0, "magnitude": 5.0},
          {"kind": "blackout", "start_s": 1.0, "duration_ms": 30.0},
          {"kind": "step", "start_s": 1.0, "duration_ms": 200.0, "magnitude": 0.5},
          {"kind": "stuck", "start_s": 1.0, "duration_ms": 20.0}]
if mode == "readback":
    inject.append({"kind": "readback_dropout", "start_s": 1.0, "duration_ms": 30.0})
cfg["faults"]["inject"] = inject
t0 = time.process_time()
r = "results/variant_bandlimited" if bl else "results/quick"
paths = main(cfg, f"{r}/data/index.csv", f"{r}/control", f"{r}/models", out / "faults.csv", out / "faults.png",
             out / "faults_summary.csv")
print(f"{mode}, mirror error f_pct {f_pct:g}: {time.process_time() - t0:.0f} s CPU")
pd.set_option("display.width", 250)
pd.set_option("display.max_columns", 30)
pd.set_option("display.max_rows", 200)
t = pd.read_csv(paths["table"] if "table" in paths else out / "faults.csv")
print(pd.read_csv(paths["summary"]).round(3).to_string())
num = t.select_dtypes("number")
print("all finite:", bool(np.isfinite(num.to_numpy()).all()), " all bounded:", bool(t["bounded"].all()),
      " max |r| / bound:", round(float((t["max_abs_residual"] / t["bound"]).max()), 3))
key = ["segment_id", "fault", "axis"]
if "supervised" not in set(t.controller):
    sys.exit(0)
p = t[t.controller == "traditional"].set_index(key)
s = t[t.controller == "supervised"].set_index(key)
for col in ("rms_fault", "rms_after", "p2v_fault", "p2v_after"):
    rel = (s[col] / p[col] - 1) * 100
    print(f"supervised vs traditional {col}: max {rel.max():+.3f} %, median {rel.median():+.3f} %")
w = t[t.fault == "windup"].set_index(["controller", "axis"])["recovery_ms"]
print("windup recovery ms: anti-windup", w["traditional"].to_dict(), "without", w["traditional_no_antiwindup"].to_dict())
