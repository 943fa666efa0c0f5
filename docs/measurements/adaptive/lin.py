import sys, time, numpy as np
sys.path.insert(0, '/tmp/adapt_exp')
from twin import *
from predictive_pointing.control.adaptive import AdaptSettings, AdaptiveLinearForecaster, AdaptiveLinearPID, recovery_time_ms
seed=int(sys.argv[1]); dur=float(sys.argv[2]); onset=float(sys.argv[3]); freqs=[float(f) for f in sys.argv[4].split(',')]
configs = eval(sys.argv[5])
ts, train, ordi, _ = variant(seed=seed, line_hz=40.0, duration_s=dur)
loop, fir, lin = setup(ts, train)
print('linear order', lin.order, flush=True)
V = 4000; k0 = int(round(onset/ts))
cases = [('ordinary', ordi)] + [(f'line{f:g}@{onset:g}s', variant(seed=seed, line_hz=f, duration_s=dur, onset_s=onset)[3]) for f in freqs]
for name, xy in cases:
    raw = rms(xy, V)
    rp = xy - TraditionalPID().run(xy, loop, {}).mirror
    rl = xy - PredictivePID('linear', lin, warmup=2004).run(xy, loop, {}).mirror
    print(name, 'PID', np.round(rms(rp,V)/raw,3), 'linear', np.round(rms(rl,V)/raw,3), flush=True)
    for cfg in configs:
        mode, mem, B, N0, anc, po, obj = cfg
        f = AdaptiveLinearForecaster(lin, AdaptSettings(True, mode, mem, B, 1.0, N0, anc), po, ts, obj)
        c = AdaptiveLinearPID(f, warmup=2004)
        t0=time.time(); res = c.run(xy, loop, {}); dt=time.time()-t0
        ra = xy - res.mirror
        extra = '' if name == 'ordinary' else f"rec {recovery_time_ms(ra, rp, k0, ts, 50.0, 1000.0):.0f} ms"
        print(f"  {cfg}: gain {np.round(rms(ra,V)/raw,4)} {dt:.2f}s {extra}", flush=True)
