import sys, time, numpy as np
sys.path.insert(0, '/tmp/adapt_exp')
from twin import *
from predictive_pointing.control.adaptive import AdaptSettings, AdaptiveFeedforward, recovery_time_ms
seed=int(sys.argv[1]); dur=float(sys.argv[2]); onset=float(sys.argv[3]); freqs=[float(f) for f in sys.argv[4].split(',')]
configs = eval(sys.argv[5])
ts, train, ordi, _ = variant(seed=seed, line_hz=40.0, duration_s=dur)
loop, fir, lin = setup(ts, train)
V = 4000; k0 = int(round(onset/ts))
cases = [('ordinary', ordi)] + [(f'line{f:g}@{onset:g}s', variant(seed=seed, line_hz=f, duration_s=dur, onset_s=onset)[3]) for f in freqs]
for name, xy in cases:
    raw = rms(xy, V)
    rp = xy - TraditionalPID().run(xy, loop, {}).mirror
    rf = xy - Feedforward(fir).run(xy, loop, {}).mirror
    print(name, 'PID', np.round(rms(rp,V)/raw,3), 'FF', np.round(rms(rf,V)/raw,3), 'FF after onset', np.round(rms(rf[:,k0:],0)/rms(xy[:,k0:],0),3), 'PID after', np.round(rms(rp[:,k0:],0)/rms(xy[:,k0:],0),3), flush=True)
    for cfg in configs:
        mode, mem, B, g, N0, anc, icpt = cfg
        s = AdaptSettings(True, mode, mem, B, g, N0, anc)
        c = AdaptiveFeedforward(fir, s, icpt)
        t0=time.time(); res = c.run(xy, loop, {}); dt=time.time()-t0
        ra = xy - res.mirror
        extra = ''
        if name != 'ordinary':
            extra = f"rec {recovery_time_ms(ra, rp, k0, ts, 50.0, 1000.0):.0f} ms after {np.round(rms(ra[:, k0:],0)/rms(xy[:,k0:],0),3)}"
        print(f"  {cfg}: gain {np.round(rms(ra,V)/raw,4)} {dt:.2f}s {extra}", flush=True)
