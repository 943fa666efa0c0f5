"""Issue 9 measurements on twin variants (60 s segments). Usage: python final.py VARIANT"""
import sys, time, json, numpy as np
from predictive_pointing.data import synthetic as syn
from predictive_pointing.control import fit_feedforward, mirror_tf, tune_pid, TimingModel
from predictive_pointing.control.controllers import Loop, TraditionalPID, Feedforward, PredictivePID
from predictive_pointing.control.adaptive import (AdaptSettings, AdaptiveFeedforward, AdaptiveLinearForecaster,
                                                  AdaptiveLinearPID, recovery_time_ms)
from predictive_pointing.control.supervisor import Supervisor
from predictive_pointing.forecast.linear import LinearForecaster

VARIANTS = {
    "v1_175hz_onset20": dict(seed=7, novel_line_hz=175.0, novel_line_onset_s=20.0),
    "v2_400hz_onset20": dict(seed=11, novel_line_hz=400.0, novel_line_onset_s=20.0),
    "v3_modes0.8_px_offset_120hz": dict(seed=21, novel_line_hz=120.0, mode_scale=0.8, scale=25.0, offset=(300.0, -120.0)),
    "default_twin_67.7hz": dict(seed=4034, novel_line_hz=67.7),
}
name = sys.argv[1]
kw = VARIANTS[name]
segs = [1, 2, 3, 4] if name != "default_twin_67.7hz" else [1, 2, 27, 28]
p = syn.SyntheticParams() if name.startswith('default') else syn.SyntheticParams(n_segments=30, novel_line_segments=segs[2:], **kw)
ts = p.ts_s
train = syn.generate_segment(p, 0).xy
timing = TimingModel(ts); G = mirror_tf(200.0, 0.35, ts)
t0 = time.time()
pr = tune_pid(train, ts, G, timing, valid_from=2000)
loop = Loop(ts=ts, timing=timing, mirror=G, gains=pr.gains)
fir = fit_feedforward(train, G, timing.latency_samples, taps=64, ridge=1e-6)
lin = LinearForecaster(5).fit(train, ts)
print(name, 'gains', pr.gains, 'linear order', lin.order, 'setup', round(time.time() - t0, 1), 's', flush=True)
S = lambda mode='block', B=256: AdaptSettings(True, mode, 1000.0, B, 1.0, 4096.0, 0.0)
warm = 2004
ctrls = [TraditionalPID(), Feedforward(fir), AdaptiveFeedforward(fir, S(), True),
         PredictivePID('linear', lin, warmup=warm),
         AdaptiveLinearPID(AdaptiveLinearForecaster(lin, S(), 32, ts, 'residual'), warmup=warm),
         Supervisor('feedforward_adaptive', 50.0, 1.2, 100.0, 10.0, 0.0),
         Supervisor('feedforward', 50.0, 1.2, 100.0, 10.0, 0.0, name='supervised_static')]
extra_rls = AdaptiveFeedforward(fir, S('rls'), True, name='feedforward_adaptive_rls')
V = 4000
def rms(r):
    return np.sqrt(np.mean((r - r.mean(axis=1, keepdims=True))**2, axis=1))
rows = []
for number in segs:
    seg = syn.generate_segment(p, number)
    xy = seg.xy
    onset = int(round(p.novel_line_onset_s / ts)) if (p.novel_line_onset_s is not None and number in segs[2:]) else None
    done, cpu = {}, {}
    cl = ctrls + ([extra_rls] if number in segs[2:] and name.startswith('v') else [])
    for c in cl:
        c0 = time.process_time()
        done[c.name] = c.run(xy, loop, done)
        cpu[c.name] = time.process_time() - c0
    raw = rms(xy[:, V:])
    rp = done['traditional'].residual(xy)
    for cname, res in done.items():
        r = res.residual(xy)
        row = dict(variant=name, segment=number, line=number in segs[2:], controller=cname,
                   gain_x=float(rms(r[:, V:])[0] / raw[0]), gain_y=float(rms(r[:, V:])[1] / raw[1]), cpu_s=round(cpu[cname], 3))
        if onset is not None:
            rec = recovery_time_ms(r, rp, onset, ts, 50.0, 1000.0)
            aft = slice(onset + int(1.0 / ts), None)
            row.update(recovery_ms=rec, after_gain_x=float(rms(r[:, aft])[0] / rms(xy[:, aft])[0]),
                       after_gain_y=float(rms(r[:, aft])[1] / rms(xy[:, aft])[1]))
        if res.events is not None:
            row['switches'] = len(res.events)
            row['active_mean'] = float(res.extra['active'][:, V:].mean())
        rows.append(row)
        print(json.dumps(row), flush=True)
import pandas as pd
pd.DataFrame(rows).to_csv(f'/tmp/adapt_exp/final_{name}.csv', index=False)
