"""Saturation feedback of the adaptive controllers (actuator.saturation_feedback), measured.

1. The simulate path with the default actuator (stroke 100, slew 1000/ms, 16-bit DAC, centred
   on the mean) on one default twin minute (results/synthetic seg001, 60 s): every controller's
   residual RMS after valid_from (x / y) with the actuator off, on with feedback, on without.
2. The windup scenario on its first 8 s: stroke 1.5 x the minute's P2V, a 2 x P2V step over
   [3.0, 3.2) s: the adaptive controllers' RMS over the step, 0-0.1 s, 0.1-1 s and 1 s-end after it.

Run from the repository root: OPENBLAS_NUM_THREADS=1 python docs/measurements/faults/saturation_feedback.py
(writes saturation_feedback.txt beside it; ~1 min on one core). CPU times: process time, one thread.
"""
import dataclasses
import time
from pathlib import Path

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.control.actuator import Actuator
from predictive_pointing.control.controllers import simulate_controllers
from predictive_pointing.control.downstream import configure_loop
from predictive_pointing.control.registry import Artefacts, build_controllers, load_loop, read_pid_info
from predictive_pointing.data.segments import read_index, read_segment
from predictive_pointing.simulation import read_forecasts

R = Path("results/synthetic")
SEG = "seg001"
OUT = Path(__file__).with_suffix(".txt")
lines = []


def say(s=""):
    print(s)
    lines.append(s)


idx = read_index(R / "data" / "index.csv")
row = idx[idx.segment_id == SEG].iloc[0]
seg = read_segment(R / "data" / "segments" / f"{SEG}.npz", row)
fc, warm = read_forecasts(R / "forecasts" / f"{SEG}.npz", seg.xy.shape[1])
art = Artefacts(control_dir=R / "control", models_dir=R / "models", forecasts=fc, warmup=warm, segment_id=SEG)
info = read_pid_info(R / "control" / "pid.json")


def sim(cfg, xy):
    loop = configure_loop(load_loop(R / "control", seg.ts, cfg), cfg, info, SEG, xy.shape[1])
    a = dataclasses.replace(art, forecasts={k: f[:, : xy.shape[1]] for k, f in art.forecasts.items()})
    t0 = time.process_time()
    out = simulate_controllers(xy, loop, build_controllers(cfg, a, loop))
    return out, time.process_time() - t0


say(f"1. {R}/{SEG}, 60 s, default actuator limits: residual RMS after valid_from, x / y")
runs = {}
for label, act in (("off", {"enabled": False}), ("on, feedback", {"enabled": True}),
                   ("on, no feedback", {"enabled": True, "saturation_feedback": False})):
    runs[label], cpu = sim(load_config({"actuator": act}), seg.xy)
    say(f"   {label}: {cpu:.1f} s CPU")
vf = runs["off"].valid_from
say(f"   {'controller':22s}" + "".join(f"{k:>22s}" for k in runs) + "   saturated share (feedback on)")
for c in runs["off"].results:
    cells = []
    for k, s in runs.items():
        r = s.results[c].residual(seg.xy)[:, vf:]
        cells.append(f"{r.std(axis=1)[0]:9.4f} / {r.std(axis=1)[1]:.4f}")
    sat = runs["on, feedback"].results[c].extra.get("saturated")
    say(f"   {c:22s}" + "".join(f"{x:>22s}" for x in cells) + f"   {np.mean(sat):.4f}")

say()
n = int(8.0 / seg.ts)
xy = seg.xy[:, :n]
p2v = np.ptp(seg.xy, axis=1)
a, b = int(3.0 / seg.ts), int(3.2 / seg.ts)
truth = xy.copy()
truth[:, a:b] += 2 * p2v[:, None]
stroke = 1.5 * float(np.max(p2v))
say(f"2. windup scenario, first 8 s: stroke {stroke:.2f} (1.5 x P2V), step 2 x P2V over [3.0, 3.2) s; RMS x / y")
w1, w2 = int(0.1 / seg.ts), int(1.0 / seg.ts)
spans = {"step": slice(a, b), "0-0.1 s after": slice(b, b + w1), "0.1-1 s": slice(b + w1, b + w2), "1 s-end": slice(b + w2, n)}
say(f"   {'controller':22s} {'run':22s}" + "".join(f"{k:>18s}" for k in spans))
for label, sig, act in (("no step, ideal", xy, None),
                        ("no step, stroke, feedb.", xy, {"enabled": True, "stroke": stroke}),
                        ("no step, stroke, no fb.", xy, {"enabled": True, "stroke": stroke, "saturation_feedback": False}),
                        ("step, ideal mirror", truth, None),
                        ("step, stroke, feedback", truth, {"enabled": True, "stroke": stroke}),
                        ("step, stroke, no feedb.", truth, {"enabled": True, "stroke": stroke, "saturation_feedback": False})):
    cfg = load_config({"actuator": act or {"enabled": False}, "controllers": ["feedforward_adaptive", "linear_adaptive"]})
    s, _ = sim(cfg, sig)
    for c in ("feedforward_adaptive", "linear_adaptive"):
        r = s.results[c].residual(sig)
        say(f"   {c:22s} {label:22s}" + "".join(f"{r[:, sl].std(axis=1)[0]:8.3f} /{r[:, sl].std(axis=1)[1]:6.3f}"
                                                for sl in spans.values()))
OUT.write_text("\n".join(lines) + "\n")
