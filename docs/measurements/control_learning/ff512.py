import sys, numpy as np
from pathlib import Path
from predictive_pointing.data.segments import read_index, read_segment, train_segment
from predictive_pointing.control.feedforward import fit_feedforward, mirror_filter
from predictive_pointing.control.registry import load_loop
from predictive_pointing.control.neural_feedforward import NeuralFeedforwardModel
r = Path(sys.argv[1]); v = int(sys.argv[2])
idx = read_index(r / "data/index.csv"); tr = train_segment(idx)
loop = load_loop(r / "control", tr.ts)
n = tr.xy.shape[1]; split = int(round(n * 0.8))
ffs = {t: fit_feedforward(tr.xy, loop.mirror, loop.timing.latency_samples, t, 1e-6) for t in (64, 512)}
warm = NeuralFeedforwardModel.load(r / "models/feedforward_neural.pt")  # its linear warm start (fit on 80 %)
for _, row in idx.iterrows():
    if row["role"] != "test": continue
    seg = read_segment(r / "data" / row["file"], row); xy = seg.xy
    pid = np.std((xy - loop.servo.simulate(loop.timing.delayed(xy))[0])[:, v:], axis=1)
    out = []
    for name, u in [(f"linear{t}", ff.command(xy)) for t, ff in ffs.items()] + [("warm512_80pct", warm.linear_command(xy))]:
        rms = np.std((xy - mirror_filter(u, loop.mirror))[:, v:], axis=1)
        out.append(f"{name} {rms[0]:.4f}/{rms[1]:.4f} ({100*(pid[0]-rms[0])/pid[0]:.2f}/{100*(pid[1]-rms[1])/pid[1]:.2f} %)")
    print(seg.segment_id, "PID", np.round(pid, 4), " | ".join(out), flush=True)
