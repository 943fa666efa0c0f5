"""The supervisor's saturation policy (supervisor.saturation_ms within saturation_window_ms), measured.

1. results/synthetic seg001 (default twin) and seg027 (a 67.7 Hz line minute), 60 s, actuator on with its
   default limits: residual RMS after valid_from (x / y) and trips, for the PID, the adaptive
   feedforward alone and the supervisor with saturation_ms 0 (a trip on every saturated sample, the
   policy before) and several tolerances (saturation_window_ms at its default).
2. The windup scenario of the faults study (seg001, first 8 s, stroke 1.5 x P2V, a 2 x P2V step over
   [3.0, 3.2) s): RMS and P2V over the step and the 100 ms after, supervisor vs PID.
3. Actuator off: the supervisor's commands (float64) on seg001 and seg050 equal those of the code at
   git HEAD (or REV) bit for bit, and its residual equals the stored results/synthetic one (float32).

Run from the repository root: OPENBLAS_NUM_THREADS=1 python docs/measurements/supervisor/saturation_policy.py [REV]
(writes saturation_policy.txt beside it).
"""
import dataclasses
import subprocess
import sys
import types
from pathlib import Path

import numpy as np

from predictive_pointing.config import load_config, schema_default
from predictive_pointing.control.controllers import frames_seen, simulate_controllers
from predictive_pointing.control.downstream import configure_loop
from predictive_pointing.control.registry import Artefacts, build_controllers, load_loop, read_pid_info
from predictive_pointing.control.supervisor import Supervisor
from predictive_pointing.data.segments import read_index, read_segment
from predictive_pointing.simulation import read_forecasts

R = Path("results/synthetic")
OUT = Path(__file__).with_suffix(".txt")
REV = sys.argv[1] if len(sys.argv) > 1 else "HEAD"
lines = []
idx = read_index(R / "data" / "index.csv")
info = read_pid_info(R / "control" / "pid.json")
TOL = (0.0, 1.0, 2.0, 5.0, 10.0, 20.0)


def say(s=""):
    print(s, flush=True)
    lines.append(s)


def load(sid):
    row = idx[idx.segment_id == sid].iloc[0]
    seg = read_segment(R / "data" / "segments" / f"{sid}.npz", row)
    fc, warm = read_forecasts(R / "forecasts" / f"{sid}.npz", seg.xy.shape[1])
    return seg, Artefacts(control_dir=R / "control", models_dir=R / "models", forecasts=fc, warmup=warm, segment_id=sid)


def sim(seg, art, cfg, xy):
    loop = configure_loop(load_loop(R / "control", seg.ts, cfg), cfg, info, seg.segment_id if hasattr(seg, "segment_id")
                          else art.segment_id, xy.shape[1])
    a = dataclasses.replace(art, forecasts={k: f[:, : xy.shape[1]] for k, f in art.forecasts.items()})
    out = simulate_controllers(xy, loop, build_controllers(cfg, a, loop))
    seen, valid = frames_seen(xy, loop)  # the loop the supervisor saw there (controllers.run_faulted)
    act = loop.actuator
    if act is not None and act.centre is None:
        act = act.centred(seen)
    aware = dataclasses.replace(loop, measured=None, valid=valid, detector=None, actuator=act)
    again = sup_with(cfg).run(xy, aware, out.results)
    assert np.array_equal(again.command, out.results["supervised"].command), "the rerun is not the simulated one"
    return out, aware


def sup_with(cfg, **kw):
    s = dict(cfg["supervisor"])
    s.update(kw)
    return Supervisor(s["learned"], s["window_ms"], s["ratio"], s["dwell_ms"], s["blend_ms"], s["fallback_hold_ms"],
                      guard=s["guard"], guard_window_ms=s["guard_window_ms"], guard_hold_ms=s["guard_hold_ms"],
                      peaks=s["peaks"], saturation_ms=s["saturation_ms"], saturation_window_ms=s["saturation_window_ms"])


def rms(r):
    return r.std(axis=1)


def cell(v):
    return f"{v[0]:.3f} / {v[1]:.3f}"


CTRL = ["feedforward_adaptive", "supervised"]
say(f"defaults: saturation_ms {schema_default('supervisor.saturation_ms')}, "
    f"saturation_window_ms {schema_default('supervisor.saturation_window_ms')}")
say("1. actuator on, default limits; residual RMS after valid_from x / y; trips (both axes)")
for sid in ("seg001", "seg027"):
    seg, art = load(sid)
    cfg = load_config({"actuator": {"enabled": True}, "controllers": CTRL})
    out, loop = sim(seg, art, cfg, seg.xy)
    res, vf, xy = out.results, out.valid_from, seg.xy
    sat = res["feedforward_adaptive"].extra["saturated"]
    say(f"   {sid}: adaptive FF saturated {100 * sat.mean(axis=1)[0]:.2f} / {100 * sat.mean(axis=1)[1]:.2f} % of samples")
    say(f"     traditional           {cell(rms(res['traditional'].residual(xy)[:, vf:]))}")
    say(f"     feedforward_adaptive  {cell(rms(res['feedforward_adaptive'].residual(xy)[:, vf:]))}")
    say(f"     supervised (default)  {cell(rms(res['supervised'].residual(xy)[:, vf:]))}, "
        f"{int((res['supervised'].events['event'] == 'guard trip').sum())} trips")
    done = {k: res[k] for k in ("traditional", "feedforward_adaptive")}
    for tol in TOL:
        r = sup_with(cfg, saturation_ms=tol).run(xy, loop, done)
        ev = r.events
        say(f"     saturation_ms {tol:4.1f}    {cell(rms(r.residual(xy)[:, vf:]))}, "
            f"{int((ev['event'] == 'guard trip').sum())} trips, learned share {r.extra['active'][:, vf:].mean():.3f}")

say()
seg, art = load("seg001")
n = int(8.0 / seg.ts)
xy = seg.xy[:, :n]
p2v = np.ptp(seg.xy, axis=1)
a, b = int(3.0 / seg.ts), int(3.2 / seg.ts)
truth = xy.copy()
truth[:, a:b] += 2 * p2v[:, None]
stroke = 1.5 * float(np.max(p2v))
w1 = int(0.1 / seg.ts)
say(f"2. windup: stroke {stroke:.2f} (1.5 x P2V), step 2 x P2V over [3.0, 3.2) s; RMS and P2V x / y, "
    "supervised vs PID in % (<= 0: never worse)")
cfg = load_config({"actuator": {"enabled": True, "stroke": stroke}, "controllers": CTRL})
out, loop = sim(seg, art, cfg, truth)
res = out.results
done = {k: res[k] for k in ("traditional", "feedforward_adaptive")}
r_p, r_f = res["traditional"].residual(truth), res["feedforward_adaptive"].residual(truth)
for name, sl in (("step", slice(a, b)), ("100 ms after", slice(b, b + w1))):
    say(f"   {name}: PID RMS {cell(rms(r_p[:, sl]))} P2V {cell(np.ptp(r_p[:, sl], axis=1))}; "
        f"adaptive FF RMS {cell(rms(r_f[:, sl]))} P2V {cell(np.ptp(r_f[:, sl], axis=1))}")
for tol in TOL:
    rs = sup_with(cfg, saturation_ms=tol).run(truth, loop, done)
    r, act = rs.residual(truth), rs.extra["active"]
    say(f"   saturation_ms {tol:4.1f}: learned share before the step (0-3 s) {cell(act[:, :a].mean(axis=1))}, "
        f"during it {cell(act[:, a:b].mean(axis=1))}, trips {int((rs.events['event'] == 'guard trip').sum())}")
    parts = []
    for sl in (slice(a, b), slice(b, b + w1)):
        dr, dp = rms(r[:, sl]) / rms(r_p[:, sl]) - 1, np.ptp(r[:, sl], axis=1) / np.ptp(r_p[:, sl], axis=1) - 1
        parts.append(f"RMS {100 * dr[0]:+.4f} / {100 * dr[1]:+.4f} %, P2V {100 * dp[0]:+.4f} / {100 * dp[1]:+.4f} %")
    gap = float(np.abs(r - r_p)[:, a: b + w1].max())
    say(f"   saturation_ms {tol:4.1f}: step {parts[0]}; after {parts[1]}; max |r - r_PID| {gap:.1e}")

say()
say("2b. the same step with the default stroke (100) and the step 0.6 x stroke (past the stroke's half): the candidate "
    "has the mirror when it comes")
truth = xy.copy()
truth[:, a:b] += 0.6 * schema_default("actuator.stroke")
cfg = load_config({"actuator": {"enabled": True}, "controllers": CTRL})
out, loop = sim(seg, art, cfg, truth)
res = out.results
done = {k: res[k] for k in ("traditional", "feedforward_adaptive")}
r_p, r_f = res["traditional"].residual(truth), res["feedforward_adaptive"].residual(truth)
for name, sl in (("step", slice(a, b)), ("100 ms after", slice(b, b + w1))):
    say(f"   {name}: PID RMS {cell(rms(r_p[:, sl]))} P2V {cell(np.ptp(r_p[:, sl], axis=1))}; "
        f"adaptive FF RMS {cell(rms(r_f[:, sl]))} P2V {cell(np.ptp(r_f[:, sl], axis=1))}")
for tol in TOL:
    rs = sup_with(cfg, saturation_ms=tol).run(truth, loop, done)
    r, act = rs.residual(truth), rs.extra["active"]
    parts = []
    for sl in (slice(a, b), slice(b, b + w1)):
        dr, dp = rms(r[:, sl]) / rms(r_p[:, sl]) - 1, np.ptp(r[:, sl], axis=1) / np.ptp(r_p[:, sl], axis=1) - 1
        parts.append(f"RMS {100 * dr[0]:+.2f} / {100 * dr[1]:+.2f} %, P2V {100 * dp[0]:+.2f} / {100 * dp[1]:+.2f} %")
    ev = rs.events
    first = ev[(ev["event"] == "guard trip") & (ev["sample"] >= a)].groupby("axis")["sample"].min()
    say(f"   saturation_ms {tol:4.1f}: share at the step {cell(act[:, a])}, first trip after it "
        f"{', '.join(f'{ax} +{(int(k) - a) * seg.ts * 1e3:.1f} ms' for ax, k in first.items())}; "
        f"step {parts[0]}; after {parts[1]}")

say()
say(f"3. actuator off: supervised commands vs the code at {REV} (float64), residual vs results/synthetic (float32)")
src = subprocess.run(["git", "show", f"{REV}:src/predictive_pointing/control/supervisor.py"], capture_output=True,
                     text=True, check=True).stdout.replace("\n_register()\n", "\n")
old = types.ModuleType("predictive_pointing.control._supervisor_rev")
old.__package__ = "predictive_pointing.control"
exec(compile(src, "supervisor_rev.py", "exec"), old.__dict__)
for sid in ("seg001", "seg050"):
    seg, art = load(sid)
    cfg = load_config({"controllers": CTRL})
    out, loop = sim(seg, art, cfg, seg.xy)
    res = out.results
    done = {k: res[k] for k in ("traditional", "feedforward_adaptive")}
    s = cfg["supervisor"]
    prev = old.Supervisor(s["learned"], s["window_ms"], s["ratio"], s["dwell_ms"], s["blend_ms"], s["fallback_hold_ms"],
                          guard=s["guard"], guard_window_ms=s["guard_window_ms"], guard_hold_ms=s["guard_hold_ms"],
                          peaks=s["peaks"]).run(seg.xy, loop, done)
    stored = np.load(R / "simulate" / f"{sid}.npz")["residual_supervised"]
    say(f"   {sid}: commands equal {np.array_equal(prev.command, res['supervised'].command)}, residual equals stored "
        f"{np.array_equal(res['supervised'].residual(seg.xy).astype(np.float32), stored)}")
OUT.write_text("\n".join(lines) + "\n")
