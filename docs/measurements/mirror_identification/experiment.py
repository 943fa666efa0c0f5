"""Mirror error: fixed, range-trained and identified feedforwards on twin test minutes.

python docs/measurements/mirror_identification/experiment.py [seed [mode_scale line_hz onset_s]] > result.txt

(with a line: a disturbance line training lacked at line_hz from onset_s in every test minute)

The linear FF (and the robust one, fitted on mirrors drawn from +-10 %) is fitted on twin
segment 0 with the configured mirror model; every controller runs on segments 1-3 with a
true mirror whose natural frequency is off by -10 / -5 / 0 / +5 / +10 %. Also: the linear FF
*designed* with a mirror skewed by -5 % (a fixed design that halves the loss on one side).
RMS of the residual from 2 s on (both axes), loss vs each controller's own matched row.
"""
import sys
import time

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.control.adaptive import AdaptiveFeedforward
from predictive_pointing.control.controllers import Feedforward, Loop
from predictive_pointing.control.feedforward import fit_feedforward
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.mirror_id import IdentifiedFeedforward, readback_loop
from predictive_pointing.control.pid import PIDGains
from predictive_pointing.control.robust_feedforward import draw_mirrors, fit_robust_feedforward
from predictive_pointing.control.timing import TimingModel
from predictive_pointing.data.synthetic import SyntheticParams, generate_segment

#: readback noise, x the raw RMS per axis (control.readback.noise; the files here were made with the
#: earlier identification.readback_noise: 1 % of the command's std, about the same scale)
READBACK_NOISE = 0.01
seed = int(sys.argv[1]) if len(sys.argv) > 1 else 4034
variant = {}
if len(sys.argv) > 4:
    variant = dict(mode_scale=float(sys.argv[2]), novel_line_hz=float(sys.argv[3]), novel_line_onset_s=float(sys.argv[4]),
                   novel_line_segments=[1, 2, 3])
cfg = load_config({"control": {"readback": {"noise": READBACK_NOISE}}})
ctl = cfg["control"]
f0, z0 = ctl["mirror"]["f_hz"], ctl["mirror"]["zeta"]
params = SyntheticParams(**{"seed": seed, "n_segments": 4, "duration_s": 30.0, "novel_line_segments": [], **variant})
train = generate_segment(params, 0)
ts = train.ts
timing = TimingModel(ts=ts, delay_ms=ctl["delay_ms"], model_latency_ms=ctl["model_latency_ms"],
                     horizon=cfg["model"]["horizon"], lead=ctl["lead"]).check()
L, taps, ridge = timing.latency_samples, ctl["feedforward"]["taps"], ctl["feedforward"]["ridge"]
model = mirror_tf(f0, z0, ts)
fir = fit_feedforward(train.xy, model, L, taps, ridge)
skewed = fit_feedforward(train.xy, mirror_tf(0.95 * f0, z0, ts), L, taps, ridge)
rob = cfg["control_learning"]["robust"]
drawn = [mirror_tf(f, z, ts) for f, z in draw_mirrors(f0, z0, rob["spread_pct"], rob["n_draws"], rob["seed"])]
robust = fit_robust_feedforward(train.xy, drawn, L, taps, ridge)
adaptive = AdaptiveFeedforward.from_config(fir, cfg)
ident = cfg["identification"]
identified = IdentifiedFeedforward(adaptive, f0, z0, ident["identify_s"])
controllers = {"feedforward": Feedforward(fir), "feedforward_robust": Feedforward(robust, name="feedforward_robust"),
               "feedforward_skewed_-5%": Feedforward(skewed, name="skewed"),
               "feedforward_adaptive": adaptive, "feedforward_identified": identified}
skip = int(round(2.0 / ts))
errors = [-10.0, -5.0, 0.0, 5.0, 10.0]
rms = {}
t_start = time.process_time()
for seg_i in (1, 2, 3):
    xy = generate_segment(params, seg_i).xy
    for fe in errors:
        loop = Loop(ts=ts, timing=timing, mirror=mirror_tf(f0 * (1 + fe / 100), z0, ts), mirror_model=model,
                    gains=PIDGains(ctl["pid"]["kp"], ctl["pid"]["ki"], ctl["pid"]["kd"]))
        loop = readback_loop(loop, cfg, xy, f"seg{seg_i:03d}")  # the position readback of control.readback
        for name, c in controllers.items():
            res = c.run(xy, loop, {})
            r = (xy - res.mirror)[:, skip:]
            rms.setdefault((name, fe), []).append(np.sqrt(np.mean((r - r.mean(axis=1, keepdims=True)) ** 2)))
            if name == "feedforward_identified" and seg_i == 1:
                print(f"# seg {seg_i} true f error {fe:+.0f} %: {res.events.iloc[0]['to']}")
print(f"# seed {seed} {variant}; segments 1-3 of 30 s; identify_s {ident['identify_s']}, readback noise {READBACK_NOISE} x raw RMS; "
      f"process CPU {time.process_time() - t_start:.1f} s")
print(f"{'controller':26s} " + " ".join(f"{'f' + format(e, '+.0f') + '%':>16s}" for e in errors))
for name in controllers:
    base = np.mean(rms[(name, 0.0)])
    cells = []
    for fe in errors:
        v = np.mean(rms[(name, fe)])
        cells.append(f"{v:.4f} ({100 * (v / base - 1):+5.1f}%)")
    print(f"{name:26s} " + " ".join(f"{c:>16s}" for c in cells))
