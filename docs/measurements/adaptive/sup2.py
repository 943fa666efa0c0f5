import sys, numpy as np
from predictive_pointing.data import synthetic as syn
from predictive_pointing.control import fit_feedforward, mirror_tf, TimingModel, PIDGains
from predictive_pointing.control.controllers import Loop, TraditionalPID, Feedforward
from predictive_pointing.control.supervisor import Supervisor
def rms(r): return np.sqrt(np.mean((r - r.mean(axis=1, keepdims=True))**2, axis=1))
for seed, f in [(11, 400.0), (7, 175.0)]:
    p = syn.SyntheticParams(seed=seed, n_segments=6, novel_line_hz=f, novel_line_onset_s=20.0, novel_line_segments=[3, 4])
    ts = p.ts_s; timing = TimingModel(ts); G = mirror_tf(200.0, 0.35, ts)
    loop = Loop(ts=ts, timing=timing, mirror=G, gains=PIDGains(0.5511674657364433, 0.23526773782446928, 0.00024441310181795144))
    fir = fit_feedforward(syn.generate_segment(p, 0).xy, G, 4, taps=64)
    for number in (3, 4):
        xy = syn.generate_segment(p, number).xy
        k0 = int(20.0 / ts) + int(1.0 / ts)
        done = {'traditional': TraditionalPID().run(xy, loop, {}), 'feedforward': Feedforward(fir).run(xy, loop, {})}
        rp = done['traditional'].residual(xy)
        print(seed, f, number, 'PID after', np.round(rms(rp[:, k0:]), 4), 'seg', np.round(rms(rp[:, 4000:]), 4))
        for w, ratio, dwell, blend, hold in [(50,1.2,100,10,0),(50,1.2,100,10,1000),(50,1.2,100,10,3000),(50,1.5,100,10,0),(25,1.2,100,10,1000),(50,1.2,100,10,10000)]:
            res = Supervisor('feedforward', w, ratio, dwell, blend, hold).run(xy, loop, done)
            r = res.residual(xy)
            print(f'   w{w} r{ratio} d{dwell} b{blend} h{hold}: after/PID {np.round(rms(r[:, k0:]) / rms(rp[:, k0:]), 4)} seg/PID {np.round(rms(r[:, 4000:]) / rms(rp[:, 4000:]), 4)} switches {len(res.events)}', flush=True)
