import numpy as np
from predictive_pointing.data.segments import read_index, train_segment
from predictive_pointing.control.feedforward import fit_feedforward
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.robust_feedforward import fit_robust_feedforward, draw_mirrors
seg = train_segment(read_index("/tmp/cl/r_default/data/index.csv")); xy = seg.xy; ts = seg.ts
n = xy.shape[1]; split = int(round(n*0.8)); v = split + 2000 + 4 + 130
draws = draw_mirrors(200, 0.35, 10, 8, 0)
Gs = [mirror_tf(f, z, ts) for f, z in draws]
nom = fit_feedforward(xy[:, :split], mirror_tf(200, .35, ts), 4, 64, 1e-6)
rob = fit_robust_feedforward(xy[:, :split], Gs, 4, 64, 1e-6)
def P(ff, G, a, b): r = ff.residual(xy, G)[:, a:b]; return np.mean(r**2)
for nm, ff in (("nominal", nom), ("robust", rob)):
    print(nm, "train mean over draws", np.mean([P(ff, G, 68, split) for G in Gs]), "val mean over draws", np.mean([P(ff, G, v, n) for G in Gs]),
          "val nominal", P(ff, mirror_tf(200, .35, ts), v, n), "sum h", ff.h.sum(1))
grid = [mirror_tf(f, .35, ts) for f in (180, 190, 200, 210, 220)]
for nm, ff in (("nominal", nom), ("robust", rob)):
    print(nm, [round(P(ff, G, v, n), 5) for G in grid])
print("--- corners / edges")
def rms(ff, G): r = ff.residual(xy, G)[:, v:n]; return np.std(r, axis=1)
grid = {f: mirror_tf(f, .35, ts) for f in (180, 190, 200, 210, 220)}
sets = {"nominal": [mirror_tf(200, .35, ts)], "uniform8": Gs,
        "corners": [mirror_tf(f, z, ts) for f in (180, 220) for z in (.315, .385)],
        "edges_f": [mirror_tf(f, .35, ts) for f in (180, 220)],
        "wide_edges": [mirror_tf(f, .35, ts) for f in (170, 230)]}
for nm, ms in sets.items():
    ff = fit_robust_feedforward(xy[:, :split], ms, 4, 64, 1e-6)
    r = {f: rms(ff, G) for f, G in grid.items()}
    loss = {f: np.round(100 * (r[f] / r[200] - 1), 2) for f in (180, 220)}
    print(nm, "matched", np.round(r[200], 4), "loss@180", loss[180], "loss@220", loss[220])
