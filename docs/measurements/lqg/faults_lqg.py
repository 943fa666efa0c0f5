"""The faults study's lqg rows with its mirror state told of the stroke and DAC vs clipped afterwards.

nice -n 10 python docs/measurements/lqg/faults_lqg.py > docs/measurements/lqg/faults_lqg.txt

As docs/measurements/faults/run_study.py quick (results/quick, config/quick.yaml, 2 test segments x
their first 3 s, the default faults.inject set and actuator limits, the windup check at 1.5 x the raw
minute's P2V), but only the traditional PID and lqg, with actuator.saturation_feedback true / false.
Means over segments and axes.
"""
import copy
from pathlib import Path

import numpy as np
import pandas as pd

from predictive_pointing.config import load_config
from predictive_pointing.control.controllers import TraditionalPID
from predictive_pointing.control.faults import study_segment
from predictive_pointing.control.lqg import LQG, design_from_config
from predictive_pointing.control.registry import Artefacts, load_loop
from predictive_pointing.data.segments import read_index, read_segment
from predictive_pointing.realism import select_segments

RES = Path("results/quick")
base = load_config("config/quick.yaml")
idx = read_index(RES / "data/index.csv")
out = []
for feedback in (True, False):
    cfg = copy.deepcopy(base)
    cfg["actuator"] = {**cfg["actuator"], "enabled": True, "saturation_feedback": feedback}
    for r in select_segments(idx, 2):
        seg = read_segment(r["path"], r)
        n = int(round(3.0 / seg.ts))
        loop = load_loop(RES / "control", seg.ts, cfg)
        lqg = LQG(design_from_config(cfg, Artefacts(control_dir=RES / "control"), loop))
        rows = study_segment(seg.xy[:, :n], seg.ts, seg.segment_id, loop, [TraditionalPID(), lqg], cfg,
                             p2v=np.ptp(seg.xy, axis=1))
        out += [{**row, "told": feedback} for row in rows if row["controller"] == "lqg"]
t = pd.DataFrame(out)
cols = ["rms_fault", "p2v_fault", "rms_after", "recovery_ms", "saturated_fraction", "max_abs_residual"]
s = t.groupby(["fault", "told"])[cols].mean().round(3).unstack("told")
pd.set_option("display.width", 250)
pd.set_option("display.max_columns", 40)
print(s.to_string())
print("all bounded:", bool(t["bounded"].all()), "; finite:", bool(np.isfinite(t[cols].to_numpy(float)).all()))
