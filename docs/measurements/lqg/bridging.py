"""lqg on invalid frames: holding the last valid frame (before) vs bridging with its Kalman filter (after).

nice -n 10 python docs/measurements/lqg/bridging.py > docs/measurements/lqg/bridging.txt

As docs/measurements/faults/run_study.py (the quick twin: results/quick, config/quick.yaml; the
band-limited variant: results/variant_bandlimited, config/variants/bandlimited.yaml; 2 test segments x
their first 3 s; the default detector and actuator limits), with the faults blackout 5 ms, blackout
30 ms, missing 20 % over 500 ms and stuck 20 ms (from 1 s) and the rest of the default set, and the controllers traditional PID,
Patch-MLP PID (patchmlp), lqg holding (lqg_hold: LQG(bridge=False), the behaviour before), lqg
bridging by the pure Kalman predict step (lqg_pure: LQG(level_ms=0, guard=False)) and lqg bridging as
shipped (lqg: the predict step plus the running mean of the recent innovations, 50 ms, and the guard that
holds a gap starting while the innovations' 10 ms mean square is above 9 x their 1 s one). RMS and P2V over the fault window, RMS over the 100 ms after, recovery time:
means over segments and axes; the windup check runs the traditional PID only and is left out.
"""
import copy
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from predictive_pointing.config import load_config
from predictive_pointing.control.faults import study_segment
from predictive_pointing.control.lqg import LQG
from predictive_pointing.control.registry import Artefacts, build_controllers, load_loop
from predictive_pointing.data.segments import read_index, read_segment
from predictive_pointing.realism import load_forecasters, select_segments

VARIANTS = {"quick": ("config/quick.yaml", "results/quick"),
            "bandlimited": ("config/variants/bandlimited.yaml", "results/variant_bandlimited")}
FAULTS = [{"kind": "blackout", "start_s": 1.0, "duration_ms": 5.0},
          {"kind": "blackout", "start_s": 1.0, "duration_ms": 30.0},
          {"kind": "missing", "start_s": 1.0, "duration_ms": 500.0, "rate": 0.2},
          {"kind": "stuck", "start_s": 1.0, "duration_ms": 20.0},
          # the rest of the default faults.inject set (the detector flags stale frames, outliers and a step's
          # first max_reject_ms: lqg bridges those too)
          {"kind": "missing", "start_s": 1.0, "duration_ms": 200.0, "rate": 0.2},
          {"kind": "stale", "start_s": 1.0, "duration_ms": 200.0, "rate": 0.2},
          {"kind": "outlier", "start_s": 1.0, "duration_ms": 0.0, "magnitude": 5.0},
          {"kind": "step", "start_s": 1.0, "duration_ms": 200.0, "magnitude": 0.5}]
cols = ["rms_fault", "p2v_fault", "rms_after", "recovery_ms", "max_abs_residual"]
pd.set_option("display.width", 250)
pd.set_option("display.max_columns", 40)
for variant in sys.argv[1:] or list(VARIANTS):
    config, res = VARIANTS[variant]
    res = Path(res)
    out = []
    for fault in FAULTS:
        cfg = load_config(config)
        cfg["faults"]["inject"] = [fault]
        ccfg = copy.deepcopy(cfg)
        ccfg["controllers"] = ["lqg"]  # beside the PIDs build_controllers always makes (one per forecaster)
        forecasters = load_forecasters(cfg, res / "models")
        warmup = max([f.warmup for f in forecasters.values()] + [0])
        idx = read_index(res / "data/index.csv")
        for r in select_segments(idx, 2):
            seg = read_segment(r["path"], r)
            n = int(round(3.0 / seg.ts))
            loop = load_loop(res / "control", seg.ts, cfg)
            art = Artefacts(control_dir=res / "control", models_dir=res / "models", forecasts=forecasters,
                            warmup=warmup, segment_id=seg.segment_id)
            ctrls = [c for c in build_controllers(ccfg, art, loop) if c.name in ("traditional", "patchmlp", "lqg")]
            assert len(ctrls) == 3, [c.name for c in build_controllers(ccfg, art, loop)]
            lqg = next(c for c in ctrls if c.name == "lqg")
            ctrls += [LQG(lqg.design, name="lqg_hold", bridge=False), LQG(lqg.design, name="lqg_pure", level_ms=0.0, guard=False)]
            rows = study_segment(seg.xy[:, :n], seg.ts, seg.segment_id, loop, ctrls, cfg,
                                 windup_controllers=[c for c in ctrls if c.name == "traditional"], p2v=np.ptp(seg.xy, axis=1))
            name = f"{fault['kind']} {fault['duration_ms']:g} ms"
            out += [{**row, "fault": name} for row in rows if row["fault"] != "windup"]
    t = pd.DataFrame(out)
    t = t[t["controller"].isin(["traditional", "patchmlp", "lqg_hold", "lqg_pure", "lqg"])]
    s = t.groupby(["fault", "controller"], sort=False)[cols].mean().round(3)
    print(f"== {variant} ({config}, {res}): means over {t['segment_id'].nunique()} segments x 2 axes")
    print(s.to_string())
    for f, g in s.groupby(level=0, sort=False):
        g = g.droplevel(0)
        print(f"  {f}: lqg bridging vs holding, RMS fault {g.loc['lqg', 'rms_fault'] / g.loc['lqg_hold', 'rms_fault'] - 1:+.1%}"
              f", after {g.loc['lqg', 'rms_after'] / g.loc['lqg_hold', 'rms_after'] - 1:+.1%}; vs the traditional PID "
              f"{g.loc['lqg', 'rms_fault'] / g.loc['traditional', 'rms_fault'] - 1:+.1%} / "
              f"{g.loc['lqg', 'rms_after'] / g.loc['traditional', 'rms_after'] - 1:+.1%}")
    print("all bounded:", bool(t["bounded"].all()), "; finite:", bool(np.isfinite(t[cols].to_numpy(float)).all()))
