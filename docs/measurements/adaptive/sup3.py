import sys, numpy as np
from predictive_pointing.data import synthetic as syn
from predictive_pointing.control import fit_feedforward, mirror_tf, TimingModel, PIDGains
from predictive_pointing.control.controllers import Loop, TraditionalPID, Feedforward
from predictive_pointing.control.adaptive import AdaptSettings, AdaptiveFeedforward
from predictive_pointing.control.supervisor import Supervisor
def rms(r): return np.sqrt(np.mean((r - r.mean(axis=1, keepdims=True))**2, axis=1))
for seed, f in [(11, 400.0), (7, 175.0)]:
    p = syn.SyntheticParams(seed=seed, n_segments=6, novel_line_hz=f, novel_line_onset_s=20.0, novel_line_segments=[3, 4])
    ts = p.ts_s; timing = TimingModel(ts); G = mirror_tf(200.0, 0.35, ts)
    loop = Loop(ts=ts, timing=timing, mirror=G, gains=PIDGains(0.5511674657364433, 0.23526773782446928, 0.00024441310181795144))
    fir = fit_feedforward(syn.generate_segment(p, 0).xy, G, 4, taps=64)
    ad = AdaptiveFeedforward(fir, AdaptSettings(True, 'block', 1000.0, 256, 1.0, 4096.0, 0.0), True)
    for number in (1, 3):
        xy = syn.generate_segment(p, number).xy
        done = {'traditional': TraditionalPID().run(xy, loop, {}), 'feedforward_adaptive': ad.run(xy, loop, {})}
        ra = done['feedforward_adaptive'].residual(xy)
        for hold in [0, 250, 1000]:
            res = Supervisor('feedforward_adaptive', 50, 1.2, 100, 10, hold).run(xy, loop, done)
            r = res.residual(xy)
            print(seed, f, number, f'h{hold}: seg/adaptive {np.round(rms(r[:, 4000:]) / rms(ra[:, 4000:]), 4)} switches {len(res.events)}', flush=True)
