import sys, time, numpy as np
sys.path.insert(0, '/tmp/adapt_exp')
from twin import *
from predictive_pointing.control.adaptive import AdaptSettings, AdaptiveFeedforward, recovery_time_ms
from predictive_pointing.control.supervisor import Supervisor
seed=int(sys.argv[1]); dur=float(sys.argv[2]); onset=float(sys.argv[3]); freqs=[float(f) for f in sys.argv[4].split(',')]
sups = eval(sys.argv[5])
ts, train, ordi, _ = variant(seed=seed, line_hz=40.0, duration_s=dur)
loop, fir, lin = setup(ts, train)
V = 4000; k0 = int(round(onset/ts))
cases = [('ordinary', ordi)] + [(f'line{f:g}@{onset:g}s', variant(seed=seed, line_hz=f, duration_s=dur, onset_s=onset)[3]) for f in freqs]
ad = AdaptiveFeedforward(fir, AdaptSettings(True,'block',1000,256,1.0,4096,0.0), True)
st = Feedforward(fir)
for name, xy in cases:
    raw = rms(xy, V)
    done = {'traditional': TraditionalPID().run(xy, loop, {}), 'feedforward': st.run(xy, loop, {}), 'feedforward_adaptive': ad.run(xy, loop, {})}
    rp = xy - done['traditional'].mirror
    print(name, {k: np.round(rms(xy - r.mirror, V)/raw, 3) for k, r in done.items()}, flush=True)
    for learned, w, ratio, dwell, blend in sups:
        s = Supervisor(learned, w, ratio, dwell, blend)
        t0=time.time(); res = s.run(xy, loop, done); dt = time.time()-t0
        rs = xy - res.mirror
        ev = res.events
        print(f"  sup({learned},{w},{ratio},{dwell},{blend}): gain {np.round(rms(rs,V)/raw,4)} {dt:.3f}s switches {len(ev)} active {np.round(res.extra['active'][:, V:].mean(1),3)} first {ev[['sample','axis','to']].head(4).values.tolist()}", flush=True)
