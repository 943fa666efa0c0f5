import sys, numpy as np
from pathlib import Path
from predictive_pointing.data.segments import read_index, read_segment, train_segment
from predictive_pointing.control.registry import load_loop
r = Path(sys.argv[1]); v = int(sys.argv[2])
idx = read_index(r / "data/index.csv"); tr = train_segment(idx); loop = load_loop(r / "control", tr.ts)
for _, row in idx.iterrows():
    if row["role"] != "test": continue
    xy = read_segment(r / "data" / row["file"], row).xy
    pid = np.std((xy - loop.servo.simulate(loop.timing.delayed(xy))[0])[:, v:], axis=1)
    ref = loop.timing.delayed(xy); ref[:, 2004:] = xy[:, 2004:]
    orc = np.std((xy - loop.servo.simulate(ref)[0])[:, v:], axis=1)
    print(row["segment_id"], "oracle reduction x/y", np.round(100 * (pid - orc) / pid, 2))
