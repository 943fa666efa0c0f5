"""lqg told what the mirror was driven with (issue 20 item 1): the windup scenario and the default limits.

python docs/measurements/lqg/saturation.py > docs/measurements/lqg/saturation.txt

Default twin (results/synthetic): the LQG designed on the training minute (the config's lqg settings),
test minute seg001. Windup scenario (docs/faults.md): stroke 1.5 x the minute's P2V (first 8 s), a 2 x P2V
step from 3 s held 200 ms then removed; no slew limit and no DAC, then with the default slew and DAC too.
Compared: told (actuator.saturation_feedback: true, lqg.actuated), clipped afterwards (false: the behaviour
before), and the slew fed back as well (lqg.actuated(slew_feedback=True), not used: the limit cycle).
Then the whole minute with the default limits (stroke 100, slew 1000 um/ms, 16-bit DAC).
"""

import time
from dataclasses import replace

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.control import lqg
from predictive_pointing.control.actuator import Actuator
from predictive_pointing.control.faults import recovery_samples
from predictive_pointing.control.feedforward import mirror_filter
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.timing import TimingModel
from predictive_pointing.data.segments import read_index, read_segment, train_segment

ROOT = "results/synthetic/data"
cfg = load_config()
index = read_index(f"{ROOT}/index.csv")
train = train_segment(index)
test = read_segment(f"{ROOT}/segments/seg001.npz", index[index.segment_id == "seg001"].iloc[0])
ts = float(train.ts)
ctl = cfg["control"]
G = mirror_tf(ctl["mirror"]["f_hz"], ctl["mirror"]["zeta"], ts)
L = TimingModel(ts=ts, delay_ms=ctl["delay_ms"], model_latency_ms=ctl["model_latency_ms"]).latency_samples
t0 = time.process_time()
design = lqg.design(train.xy, ts, L, G, lqg.LQGSettings.from_config(cfg))
print(f"design: {time.process_time() - t0:.2f} s CPU; L = {L}")
km, acl, bm = design.axes[0].mirror_loop
Am = acl + np.outer(bm, km)
# u = u0 + C (v - u), C = -Km (zI - Acl)^-1 Bm: the command's excess over what the mirror got, u - v = (u0 - v) / (1 + C)
c1 = float(-km @ np.linalg.solve(np.eye(2) - acl, bm))
cm1 = float(-km @ np.linalg.solve(-np.eye(2) - acl, bm))
print(f"mirror-state loop: poles of Am - Bm Km {np.round(np.linalg.eigvals(acl), 4)}; deficit -> correction "
      f"C = -Km (zI - Am + Bm Km)^-1 Bm: {c1:.3f} at DC, {cm1:.1f} at Nyquist (u - v = (u0 - v) / (1 + C))")


def rms(r):
    return np.sqrt(np.mean((r - r.mean(axis=-1, keepdims=True)) ** 2, axis=-1))


def fmt(a):
    return " / ".join(f"{x:.3f}" for x in np.atleast_1d(a))


n8 = int(8.0 / ts)
xy = test.xy[:, :n8]
p2v = np.ptp(xy, axis=1)
a, b = int(3.0 / ts), int(3.2 / ts)
stepped = xy.copy()
stepped[:, a:b] += 2 * p2v[:, None]
u_st, u_cl = design.command(stepped), design.command(xy)
ideal = rms((xy - mirror_filter(u_cl, G))[:, 500:])
print(f"\nwindup scenario, seg001 first 8 s: P2V {fmt(p2v)}, stroke {1.5 * p2v.min():.2f}; ideal-mirror residual {fmt(ideal)}")
wins = {"0-100 ms after": slice(b, b + int(0.1 / ts)), "0.1-1 s after": slice(b + int(0.1 / ts), b + int(1.0 / ts)),
        "1 s after - end": slice(b + int(1.0 / ts), None)}
for label, kw in (("stroke only", dict(slew_per_ms=None, dac_bits=0)),
                  ("stroke + default slew and DAC", dict(slew_per_ms=1000.0, dac_bits=16)),
                  ("stroke + slew 50 um/ms", dict(slew_per_ms=50.0, dac_bits=0)),
                  ("slew 20 um/ms, no stroke", dict(stroke=None, slew_per_ms=20.0, dac_bits=0))):
    act = Actuator(**{"stroke": float(1.5 * p2v.min()), **kw}).centred(xy)
    print(f"-- {label}")
    runs = {"told": lambda u: lqg.actuated(u, design.axes, act, ts)[1:],
            "clipped": lambda u: act.apply(u, ts),
            "told + slew": lambda u: lqg.actuated(u, design.axes, act, ts, slew_feedback=True)[1:]}
    for name, f in runs.items():
        (v, sat), (v0, sat0) = f(u_st), f(u_cl)
        r, r0 = stepped - mirror_filter(v, G), xy - mirror_filter(v0, G)
        rec = [recovery_samples(r[i], r0[i], b, 0.1, int(round(0.01 / ts)))[0] * ts * 1e3 for i in range(2)]
        parts = ", ".join(f"{k} {fmt(rms(r[:, w]))}" for k, w in wins.items())
        print(f"  {name:12s} fault-free {fmt(rms(r0[:, 500:]))} (on a limit {sat0.mean():.3f}); {parts}; "
              f"max|r| after {np.abs(r[:, b + 400:]).max():.2f}; recovery (faults.recovery_samples, 10 ms, 10 %) "
              f"{fmt(rec)} ms")

print("\nthe correction with a gentler gain (model-recovery anti-windup: the mirror DARE with weight rho instead of the"
      " LQR's Km), stroke 1.5 x P2V only:")
from scipy.linalg import solve_discrete_are  # noqa: E402

Am_, Bm_, Cm_, _ = lqg._mirror_ss(G)
act = Actuator(stroke=float(1.5 * p2v.min()), slew_per_ms=None, dac_bits=0).centred(xy)


class _Gain:  # an axis whose mirror-state correction uses another gain
    def __init__(self, k):
        bm = Bm_.reshape(-1)
        self.mirror_loop = (k, Am_ - np.outer(bm, k), bm)


for rho in (None, 1e-4, 1e-3, 1e-2, 1e-1, 1.0):
    if rho is None:
        axes, label = design.axes, "Km (the LQR's)"
    else:
        X = solve_discrete_are(Am_, Bm_, np.outer(Cm_, Cm_), np.array([[rho]]))
        axes, label = [_Gain(np.linalg.solve(rho + Bm_.T @ X @ Bm_, Bm_.T @ X @ Am_).reshape(-1))] * 2, f"rho {rho:g}"
    v, v0 = lqg.actuated(u_st, axes, act, ts)[1], lqg.actuated(u_cl, axes, act, ts)[1]
    r, r0 = stepped - mirror_filter(v, G), xy - mirror_filter(v0, G)
    print(f"  {label:15s} fault-free {fmt(rms(r0[:, 500:]))}; " + ", ".join(f"{k} {fmt(rms(r[:, w]))}" for k, w in wins.items()))

print("\nwhole minute seg001 (60 s), default limits (stroke 100, slew 1000 um/ms, 16-bit DAC), clean:")
xy = test.xy
act = Actuator().centred(xy)
u0 = design.command(xy)
lqg.actuated(u0[:, :1000], design.axes, act, ts)  # compile / load the cached kernel once
t0 = time.process_time()
u, v, sat = lqg.actuated(u0, design.axes, act, ts)
dt = time.process_time() - t0
vc, satc = act.apply(u0, ts)
print(f"  on a limit: {sat.mean():.2e}; residual told {fmt(rms((xy - mirror_filter(v, G))[:, 500:]))}, clipped "
      f"{fmt(rms((xy - mirror_filter(vc, G))[:, 500:]))}, ideal {fmt(rms((xy - mirror_filter(u0, G))[:, 500:]))}; "
      f"max |v_told - v_clipped| {np.abs(v - vc).max():.2e}; actuated: {dt:.3f} s CPU")

print("\ndownstream (control.sensing: downstream; the default config has no sensor noise and an exact mirror model, so"
      " d_hat = y + G_model v = d: the same numbers through the sensed loop), seg001 first 8 s,"
      " stroke 1.5 x P2V and the default DAC:")
import copy  # noqa: E402

from predictive_pointing.control.downstream import configure_loop  # noqa: E402
from predictive_pointing.control.downstream_faults import simulate_faulted_sensed  # noqa: E402
from predictive_pointing.control.registry import load_loop, read_pid_info  # noqa: E402

dcfg = copy.deepcopy(cfg)
dcfg["control"]["sensing"] = "downstream"
xy = test.xy[:, :n8]
base = load_loop("results/synthetic/control", ts, dcfg)
lp = configure_loop(base, dcfg, read_pid_info("results/synthetic/control/pid.json"), "seg001", xy.shape[1])
for told in (True, False):
    act = Actuator(stroke=float(1.5 * np.ptp(xy, axis=1).min()), slew_per_ms=None, dac_bits=16,
                   saturation_feedback=told)
    res = simulate_faulted_sensed(xy, replace(lp, actuator=act), [lqg.LQG(design)]).results["lqg"]
    print(f"  {'told' if told else 'clipped':8s} relaxation runs {res.iterations}, on a limit "
          f"{res.extra['saturated'].mean():.3f}, residual {fmt(rms((xy - res.mirror)[:, 500:]))}")
