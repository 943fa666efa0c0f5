"""Per-sample compute of the streaming Patch-MLP and the background tasks behind it.

python docs/measurements/streaming_schedule/prof.py STEPS RATE_MARGIN  (paper-size model, random weights, one thread)
"""
import time, numpy as np, torch, sys, collections
sys.path.insert(0, "src")  # run from the repository root
from predictive_pointing.model.patch_mlp import PatchMLP, PatchMLPConfig, MinMaxScaler
from predictive_pointing.model import streaming as S
torch.manual_seed(0); torch.set_num_threads(1); S.limit_blas_threads(1)
cfg = PatchMLPConfig()
m = PatchMLP(cfg).eval()
steps = int(sys.argv[1]) if len(sys.argv) > 1 else 30000
n = 1999 + steps
rng = np.random.default_rng(3); xy = np.cumsum(rng.normal(size=(2, n)), axis=1) * 0.01
sc = MinMaxScaler.fit(xy)
sp = S.StreamingPredictor(m, sc, rate_margin=float(sys.argv[2]) if len(sys.argv) > 2 else 1.5)
for lv in sp.levels: print("level", lv.lo, lv.hi, "bs", lv.bs, "fft", lv.use_fft, "tasks", lv.n_tasks, "nfft", getattr(lv, "nfft", None), "slots", lv.slots)
orig = sp._task
cur = []
tt = collections.defaultdict(list)
def task(job):
    t0 = time.perf_counter(); d = job.done; orig(job); dt = time.perf_counter() - t0
    cur.append((job.level.lo, d)); tt[(job.level.lo, d == 0)].append(dt)
sp._task = task
sp.reset()
lat = np.empty(n); comp = np.empty(n); ntask = np.empty(n, int)
clock = time.perf_counter
xs, ys = xy[0].tolist(), xy[1].tolist()
for k in range(n):
    cur.clear()
    t0 = clock(); sp.push(xs[k], ys[k]); t1 = clock(); sp.background(); t2 = clock()
    lat[k] = t1 - t0; comp[k] = t2 - t0; ntask[k] = len(cur)
c = comp[1999:] * 1e3; l = lat[1999:] * 1e3; nt = ntask[1999:]
print("compute p50 %.4f p99 %.4f p99.9 %.4f max %.3f mean %.4f" % (*np.percentile(c, [50, 99, 99.9]), c.max(), c.mean()))
print("latency p50 %.4f p99 %.4f p99.9 %.4f max %.3f" % (*np.percentile(l, [50, 99, 99.9]), l.max()))
print("frac compute > 0.244:", (c > 0.244).mean())
for key in sorted(tt): a = np.array(tt[key]) * 1e3; print("task lo=%d first=%s n=%d mean %.4f p99 %.4f" % (key[0], key[1], len(a), a.mean(), np.percentile(a, 99)))
print("tasks/sample hist", np.bincount(nt))
for q in range(0, 8): 
    sel = nt == q
    if sel.any(): print(q, "tasks: compute mean %.4f p99 %.4f" % (c[sel].mean(), np.percentile(c[sel], 99)))
