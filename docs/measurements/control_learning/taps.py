import sys, json, numpy as np, time
from predictive_pointing.data.segments import read_index, train_segment
from predictive_pointing.control.feedforward import fit_feedforward
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.registry import read_pid_info
r = sys.argv[1]
seg = train_segment(read_index(r + "/data/index.csv")); xy = seg.xy
info = read_pid_info(r + "/control/pid.json"); L = info["timing"]["latency_samples"]
G = mirror_tf(info["mirror"]["f_hz"], info["mirror"]["zeta"], seg.ts)
n = xy.shape[1]; split = int(round(n * 0.8))
span = xy.max(1) - xy.min(1)
T = int(sys.argv[2]) if len(sys.argv) > 2 else 131
first = split + 2000 - 1 + L + T   # the neural trainer's first validation residual sample
for taps in (64, 128, 256, 512):
    t0 = time.process_time()
    ff = fit_feedforward(xy[:, :split], G, L, taps, 1e-6)
    r_ = ff.residual(xy, G)[:, first:]
    p = np.mean(r_**2, axis=1)
    print(f"taps {taps}: val residual power x/y {p[0]:.5g}/{p[1]:.5g}  scaled mean {np.mean(p/span**2):.5g}  cpu {time.process_time()-t0:.1f}s", flush=True)
