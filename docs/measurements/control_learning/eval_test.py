"""Simulate every control-learning controller on test segments; RMS reduction vs the traditional PID."""
import sys, json, time
from pathlib import Path
import numpy as np, torch
torch.set_num_threads(2)
from predictive_pointing.config import load_config
from predictive_pointing.control.registry import Artefacts, build_controllers, load_loop
from predictive_pointing.control.controllers import simulate_controllers
from predictive_pointing.data.segments import read_index, read_segment
from predictive_pointing.forecast.patchmlp_forecaster import PatchMLPForecaster

r = Path(sys.argv[1]); names = sys.argv[2].split(",")
cfg = load_config(sys.argv[3])
cfg["controllers"] = ["feedforward"] + names
idx = read_index(r / "data/index.csv")
rows = []
for _, row in idx.iterrows():
    if row["role"] != "test":
        continue
    seg = read_segment(r / "data" / row["file"], row)
    loop = load_loop(r / "control", seg.ts, cfg)
    f = PatchMLPForecaster.from_checkpoint(r / "models/patchmlp.pt", method="fast")
    t0 = time.time()
    fc = {"patchmlp": f.predict(seg.xy), "oracle": seg.xy.copy()}
    art = Artefacts(control_dir=r / "control", models_dir=r / "models", forecasts=fc, warmup=f.warmup)
    sim = simulate_controllers(seg.xy, loop, build_controllers(cfg, art, loop))
    v = sim.valid_from
    res = sim.residuals(seg.xy)
    rms = {c: np.std(x[:, v:], axis=1) for c, x in res.items()}
    raw = np.std(seg.xy[:, v:], axis=1)
    for c, val in rms.items():
        red = 100 * (rms["traditional"] - val) / rms["traditional"]
        rows.append((seg.segment_id, c, *val, *red))
        print(f"{seg.segment_id} {c:28s} rms x/y {val[0]:.4f}/{val[1]:.4f}  reduction vs PID x/y {red[0]:6.2f}/{red[1]:6.2f} %", flush=True)
    print("  raw", raw, "sim s", round(time.time() - t0, 1), flush=True)
