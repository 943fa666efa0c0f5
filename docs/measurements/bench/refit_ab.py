"""A/B of the per-sample adaptive forms in one process, interleaved sample by sample (the same load for both).

    OPENBLAS_NUM_THREADS=1 python docs/measurements/bench/refit_ab.py CONTROLLER SAMPLES [REV]

CONTROLLER: feedforward_adaptive or linear_adaptive (the bundle in results/quick/export_bench, after
measure.py); REV: the git revision whose control/adaptive_streaming.py is "old" (default 7e9efb4, before
the refit-step changes), the checkout's is "new". Times each ``step`` (refit steps included), reports
p50 / p99 / p99.9 over all samples, over the samples that did refit work and over the others, and the
largest difference of the two forms' outputs (0: bit-identical).
"""
import importlib.util, json, subprocess, sys, tempfile, time, dataclasses
import numpy as np
from pathlib import Path
from predictive_pointing.config import load_config
from predictive_pointing.data import synthetic as syn
from predictive_pointing.deploy import runtime
rev = sys.argv[3] if len(sys.argv) > 3 else "7e9efb4"
src = subprocess.run(["git", "show", f"{rev}:src/predictive_pointing/control/adaptive_streaming.py"],
                     capture_output=True, text=True, check=True).stdout
tmp = tempfile.NamedTemporaryFile("w", suffix=".py", delete=False)
tmp.write(src)
tmp.close()
spec = importlib.util.spec_from_file_location("predictive_pointing.control._ab_old", tmp.name)
old = importlib.util.module_from_spec(spec); spec.loader.exec_module(old)
import predictive_pointing.control.adaptive_streaming as new
name = sys.argv[1]; n = int(sys.argv[2])
print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), f"old = {rev}", flush=True)
cfg = load_config("config/quick.yaml")
params = dataclasses.replace(syn.SyntheticParams.from_config(cfg["data"]["synthetic"]), duration_s=60.0)
xy = syn.generate_segment(params, 2).xy[:, :n]
man = json.loads((Path("results/quick/export_bench") / name / "manifest.json").read_text())
build = runtime.adaptive_feedforward if name == "feedforward_adaptive" else runtime.adaptive_linear
objs = {}
for tag, mod in (("old", old), ("new", new)):
    saved = (new.StreamingAdaptiveFeedforward, new.StreamingAdaptiveLinearForecaster)
    new.StreamingAdaptiveFeedforward, new.StreamingAdaptiveLinearForecaster = mod.StreamingAdaptiveFeedforward, mod.StreamingAdaptiveLinearForecaster
    objs[tag] = build(man)
    new.StreamingAdaptiveFeedforward, new.StreamingAdaptiveLinearForecaster = saved
    objs[tag].reset()
assert type(objs["old"]).__module__ != type(objs["new"]).__module__
T = {t: np.empty(n) for t in objs}; W = {t: np.zeros(n, bool) for t in objs}; out = {t: np.empty((2, n)) for t in objs}
pc = time.perf_counter
for k in range(n):
    d = xy[:, k]
    for tag in (("old", "new") if k % 2 else ("new", "old")):
        o = objs[tag]; s0 = o.engine.steps
        t0 = pc(); out[tag][:, k] = o.step(d); T[tag][k] = pc() - t0
        W[tag][k] = o.engine.steps > s0
q = lambda a, p: 1e3 * np.percentile(a, p)
for tag in objs:
    t, w = T[tag], W[tag]
    print(f"{name} {tag}: all p50/p99/p99.9 {q(t,50):.3f} / {q(t,99):.3f} / {q(t,99.9):.3f} ms; refit-step samples {w.sum()} p50 {q(t[w],50):.3f} p99 {q(t[w],99):.3f}; others p99 {q(t[~w],99):.3f}")
ok = np.isfinite(out["old"])
print("max |new - old|", np.nanmax(np.abs(out["new"][ok] - out["old"][ok])), "max", np.nanmax(np.abs(out["old"][ok])))
print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
