import numpy as np
from predictive_pointing.data import synthetic as syn
from predictive_pointing.control import fit_feedforward, mirror_tf, TimingModel, PIDGains
from predictive_pointing.control.controllers import Loop
from predictive_pointing.control.adaptive import AdaptSettings, AdaptiveFeedforward
p = syn.SyntheticParams(seed=7, n_segments=6, novel_line_hz=175.0, novel_line_onset_s=20.0, novel_line_segments=[3, 4])
ts = p.ts_s; G = mirror_tf(200.0, 0.35, ts)
loop = Loop(ts=ts, timing=TimingModel(ts), mirror=G, gains=PIDGains(0.551, 0.235, 2.44e-4))
fir = fit_feedforward(syn.generate_segment(p, 0).xy, G, 4, taps=64)
xy = syn.generate_segment(p, 3).xy
S = lambda mode: AdaptSettings(True, mode, 1000.0, 256, 1.0, 4096.0, 0.0)
ub = AdaptiveFeedforward(fir, S('block'), True).run(xy, loop, {}).command
ur = AdaptiveFeedforward(fir, S('rls'), True).run(xy, loop, {}).command
first = 4 + 64; starts = first + 256 * np.arange(1, 900) - 1 + 4
starts = starts[starts < xy.shape[1]]
d = np.abs(ub[:, starts] - ur[:, starts]) / np.std(ub, axis=1, keepdims=True)
for t in (1, 10, 100, 300, 600, 900):
    i = min(t, len(starts)) - 1
    print(f"boundary {i+1} (t={starts[i]*ts:.1f} s): |u_block - u_rls| / std(u) = {d[:, i]}")
