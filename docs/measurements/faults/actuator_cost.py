"""CPU seconds per simulated minute of each default controller, actuator off and on (default limits).

Usage (repository root, one thread): OPENBLAS_NUM_THREADS=1 python docs/measurements/faults/actuator_cost.py seg001 60 [JSON overrides]
actuator_cost.txt: "before" ran this script on the tree before the actuator was wired into the simulate path
(git archive 5ac5d43, PYTHONPATH to its src; the actuator set on the loop by hand), "after" on 5ac5d43 with this
work's control/*.py as of 2f6ae89, with and without {"actuator": {"saturation_feedback": false}}. Each controller is
timed once per process: the first PID includes loading the compiled servo loop.
"""
import sys, time, json, dataclasses
import numpy as np
from pathlib import Path
from predictive_pointing.config import load_config
from predictive_pointing.data.segments import read_segment, read_index
from predictive_pointing.simulation import read_forecasts
from predictive_pointing.control.controllers import simulate_controllers
from predictive_pointing.control.downstream import configure_loop
from predictive_pointing.control.registry import Artefacts, build_controllers, load_loop, read_pid_info
from predictive_pointing.control.actuator import Actuator

import os; R = Path(os.environ.get("RES", "results/synthetic"))
seg_id, dur = sys.argv[1], float(sys.argv[2])
over = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
cfg = load_config(os.environ["CFG"]) if "CFG" in os.environ else load_config()
for k, v in over.items():
    cfg[k].update(v)
idx = read_index(R / "data" / "index.csv"); row = idx[idx.segment_id == seg_id].iloc[0]
seg = read_segment(R / "data" / "segments" / f"{seg_id}.npz", row)
fc, warm = read_forecasts(R / "forecasts" / f"{seg_id}.npz", seg.xy.shape[1])
n = int(dur / seg.ts)
xy = seg.xy[:, :n]; fc = {k: v[:, :n] for k, v in fc.items()}
for on in (False, True):
    c2 = dict(cfg); c2["actuator"] = {**cfg["actuator"], "enabled": on}
    loop = load_loop(R / "control", seg.ts, c2)
    loop = configure_loop(loop, c2, read_pid_info(R / "control" / "pid.json"), seg_id, n)
    if on and loop.actuator is None:  # before the wiring
        loop = dataclasses.replace(loop, actuator=Actuator.from_config(c2))
    art = Artefacts(control_dir=R / "control", models_dir=R / "models", forecasts=fc, warmup=warm, segment_id=seg_id)
    ctrls = build_controllers(c2, art, loop)
    times = {}
    for c in ctrls:
        orig = c.run
        def timed(*a, _o=orig, _n=c.name, **k):
            t0 = time.process_time(); r = _o(*a, **k); times[_n] = times.get(_n, 0) + time.process_time() - t0; return r
        c.run = timed
    t0 = time.process_time()
    sim = simulate_controllers(xy, loop, ctrls)
    tot = time.process_time() - t0
    per_min = 60.0 / dur
    print(f"actuator {'on ' if on else 'off'}: total {tot * per_min:.1f} s CPU per simulated minute")
    for k, v in times.items():
        sat = sim.results[k].extra.get("saturated")
        print(f"   {k:22s} {v * per_min:8.2f} s/min" + ("" if sat is None else f"  sat frac {np.mean(sat):.4f}"))
