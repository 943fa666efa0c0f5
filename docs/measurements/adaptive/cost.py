import numpy as np, time
from predictive_pointing.data import synthetic as syn
from predictive_pointing.control import fit_feedforward, mirror_tf, TimingModel, PIDGains
from predictive_pointing.control.controllers import Loop, TraditionalPID, Feedforward
from predictive_pointing.control.adaptive import AdaptSettings, AdaptiveFeedforward, AdaptiveLinearForecaster, AdaptiveLinearPID, cost_per_sample
from predictive_pointing.control.supervisor import Supervisor
from predictive_pointing.forecast.linear import LinearForecaster
p = syn.SyntheticParams(seed=7, n_segments=6, novel_line_hz=175.0, novel_line_onset_s=20.0, novel_line_segments=[3, 4])
ts = p.ts_s; G = mirror_tf(200.0, 0.35, ts)
loop = Loop(ts=ts, timing=TimingModel(ts), mirror=G, gains=PIDGains(0.551, 0.235, 2.44e-4))
train = syn.generate_segment(p, 0).xy
fir = fit_feedforward(train, G, 4, taps=64)
lin = LinearForecaster(5).fit(train, ts)
S = lambda mode: AdaptSettings(True, mode, 1000.0, 256, 1.0, 4096.0, 0.0)
xy = syn.generate_segment(p, 3).xy
AdaptiveFeedforward(fir, S('rls'), True).run(xy[:, :5000], loop, {})  # numba compile (cached) outside the timing
ctrls = [TraditionalPID(), Feedforward(fir), AdaptiveFeedforward(fir, S('block'), True),
         AdaptiveLinearPID(AdaptiveLinearForecaster(lin, S('block'), 32, ts, 'residual'), warmup=2004),
         Supervisor('feedforward_adaptive', 50.0, 1.2, 100.0, 10.0, 0.0),
         AdaptiveFeedforward(fir, S('rls'), True, name='feedforward_adaptive_rls')]
for order in (16, 64):
    ctrls.append(AdaptiveLinearPID(AdaptiveLinearForecaster(lin, S('block'), order, ts, 'residual'), warmup=2004, name=f'linear_adaptive_{order}'))
cost = cost_per_sample(xy, loop, ctrls, repeats=2)
print(f"n = {xy.shape[1]} samples, Ts = {ts*1e6:.0f} us")
for k, v in cost.items():
    print(f"{k:28s} {v*1e6:8.3f} us/sample (both axes)  {v*xy.shape[1]:.3f} s/segment  {v/ts*100:.3f} % of Ts")
# streaming view of the block schedule: one rank-1 Gram update and one refit solve (65 parameters)
from scipy.linalg.lapack import dpotrf, dpotrs
R = np.eye(65) * 100 + np.random.rand(65, 65); R = R @ R.T; phi = np.random.rand(65); r = np.random.rand(65, 1)
t0 = time.process_time()
for _ in range(20000): R += np.outer(phi, phi)
t1 = time.process_time()
for _ in range(2000): c, _ = dpotrf(R, lower=0, clean=0); x, _ = dpotrs(c, r, lower=0)
t2 = time.process_time()
print(f"streaming: rank-1 update {(t1-t0)/20000*1e6:.2f} us/sample/axis, refit solve {(t2-t1)/2000*1e6:.1f} us per block/axis")
