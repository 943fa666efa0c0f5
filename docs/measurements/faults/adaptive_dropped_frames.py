"""The adaptive controllers under dropped frames on the band-limited twin (seg007, first 3 s, 20 % of 200 ms missing at 1 s),
with the default actuator and with an ideal mirror; residual std over the fault window and the 100 ms after, peak
|command - centre|. From the repository root: python docs/measurements/faults/adaptive_dropped_frames.py;
PYTHONPATH=<a git archive of another commit>/src python ... runs that commit (65197ac: see adaptive_dropped_frames.txt)."""
import copy, sys
from dataclasses import replace
from pathlib import Path
import numpy as np
import predictive_pointing
from predictive_pointing.config import load_config
from predictive_pointing.control import faults as F
from predictive_pointing.control.actuator import Actuator
from predictive_pointing.control.controllers import simulate_controllers
from predictive_pointing.control.registry import Artefacts, build_controllers, load_loop
from predictive_pointing.data.segments import read_index, read_segment
res = "results/variant_bandlimited"
cfg = load_config("config/variants/bandlimited.yaml")
cfg["controllers"] = ["feedforward_adaptive", "linear_adaptive"]
idx = read_index(res + "/data/index.csv")
r = idx[idx.segment_id == "seg007"].iloc[0]
seg = read_segment(r["path"], r)
xy = seg.xy[:, :int(round(3.0 / seg.ts))]
loop = load_loop(res + "/control", seg.ts, cfg)
from predictive_pointing.realism import load_forecasters
fc = load_forecasters(cfg, res + "/models")
art = Artefacts(control_dir=Path(res, "control"), models_dir=Path(res, "models"), forecasts=fc, warmup=0, segment_id="seg007")
ctrls = build_controllers(cfg, art, loop)
act = Actuator().centred(xy)
for act_on in (True, False):
    fr = F.inject(xy, [F.FaultSpec("missing", 1.0, 200.0, rate=0.2)], seg.ts)
    lp = replace(loop, measured=fr.measured, valid=fr.valid, detector=F.Detector(), actuator=act if act_on else None)
    sim = simulate_controllers(fr.truth, lp, ctrls).results
    a, b = fr.windows[0][1:]
    for c in ("traditional", "feedforward_adaptive", "linear_adaptive"):
        rr = sim[c].residual(fr.truth)
        print("actuator" if act_on else "ideal   ", c, "rms fault", np.round(rr[:, a:b].std(axis=1), 3), "after", np.round(rr[:, b:b + 410].std(axis=1), 3),
              "peak |u|", np.round(np.abs(sim[c].command[:, a:b + 410] - act.centre[:, None]).max(axis=1), 1))
