import sys, numpy as np
sys.path.insert(0, '/tmp/adapt_exp')
from twin import *
ts, train, ordi, _ = variant(seed=11, line_hz=40.0, duration_s=30)
timing = TimingModel(ts); G = mirror_tf(200.0, 0.35, ts)
loop = Loop(ts=ts, timing=timing, mirror=G, gains=PIDGains(0.5,0.236,2.45e-4))
for f in [175, 400]:
    xy = variant(seed=11, line_hz=f, duration_s=30, onset_s=10)[3]
    raw = rms(xy, 4000)
    for nm, c in [('pid', TraditionalPID()), ('oracle', PredictivePID('oracle', xy.copy(), warmup=0, horizon=5))]:
        print(f, nm, np.round(rms(xy - c.run(xy, loop, {}).mirror, 4000)/raw, 3))
