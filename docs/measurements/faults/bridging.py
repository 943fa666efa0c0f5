"""Feedforward bridging of invalid frames on the quick twin (results/quick, segment 3, first 12000 samples):
hold vs one-shot (the package's: the first L + 1 frames of a gap forecast from before it) vs sequential
(each bridged frame fed back into later forecasts). Residual RMS over the fault window + 100 ms, the error of
the frames put in, and the holding traditional PID. Run from the repository root:
python docs/measurements/faults/bridging.py > docs/measurements/faults/bridging.txt"""
import numpy as np
from dataclasses import replace
from predictive_pointing.control.registry import load_loop
from predictive_pointing.control.feedforward import FeedforwardFIR, mirror_filter
from predictive_pointing.control.controllers import Feedforward, frames_seen, bridge_gaps, simulate_controllers, TraditionalPID
from predictive_pointing.control import faults as F
from predictive_pointing.data.segments import read_index, read_segment
idx=read_index('results/quick/data/index.csv'); r=idx.iloc[2]; seg=read_segment(r['path'],r)
xy=seg.xy[:, :12000]; ts=seg.ts
loop=load_loop('results/quick/control', ts)
ff=Feedforward(FeedforwardFIR.load('results/quick/control/feedforward.npz'))
def sequential(ff, xy, valid, mirror_model):
    """Bridging with every bridged frame fed back (per sample), depth L + 1 per gap then hold."""
    from predictive_pointing.control.closed_loop import tf_coefficients
    xy = np.array(xy, dtype=float)
    u = ff.fir.command(xy); m = mirror_filter(u, mirror_model)
    bg, ag = tf_coefficients(mirror_model)
    L, taps, depth = int(ff.fir.L), ff.fir.taps, int(ff.fir.L) + 1
    for r in range(xy.shape[0]):
        bad = np.nonzero(~valid[r])[0]
        if bad.size == 0:
            continue
        h = ff.fir.h[r]; x, ur, mr = xy[r], u[r], m[r]; run = 0
        for k in range(int(bad[0]), int(bad[-1]) + 1):
            mk = sum(bg[i] * ur[max(k - i, 0)] for i in range(1, bg.size)) - sum(ag[i] * mr[max(k - i, 0)] for i in range(1, ag.size))
            mr[k] = mk
            if valid[r, k]:
                run = 0
            else:
                x[k] = mk if run < depth else x[k - 1]; run += 1
            lo = k - L - taps + 1
            win = x[lo:k - L + 1][::-1] if lo >= 0 else x[np.maximum(np.arange(k - L, lo - 1, -1), 0)]
            ur[k] = float(np.dot(h, win))
    return xy


for spec in [dict(kind='missing',start_s=1.0,duration_ms=200.0,rate=0.2), dict(kind='missing',start_s=1.0,duration_ms=200.0,rate=0.05), dict(kind='blackout',start_s=1.0,duration_ms=30.0), dict(kind='blackout',start_s=1.0,duration_ms=1.0)]:
    fr=F.inject(xy,[spec],ts); lp=replace(loop, measured=fr.measured, valid=fr.valid)
    seen,valid=frames_seen(fr.truth, lp)
    _,a,b=fr.windows[0]; w=slice(a,b+410)
    u=ff.fir.command(seen); m=mirror_filter(u, loop.mirror_model)
    out={}
    out['hold']=seen
    out['oneshot']=bridge_gaps(seen,~valid,m,ff.fir.L+1)
    out['seq']=sequential(ff,seen,valid,loop.mirror_model)
    res={k: np.sqrt(np.mean((xy-mirror_filter(ff.fir.command(v),loop.mirror))[:,w]**2)) for k,v in out.items()}
    err={k: np.sqrt(np.mean((v-xy)[~valid]**2)) for k,v in out.items()}
    pid=simulate_controllers(fr.truth, lp, [TraditionalPID()]).results['traditional'].residual(xy)
    print(spec['kind'], spec.get('rate'), spec['duration_ms'], {k: round(float(v),3) for k,v in res.items()}, 'frame err', {k: round(float(v),3) for k,v in err.items()}, 'pid', round(float(np.sqrt(np.mean(pid[:,w]**2))),3))
