"""Simulate segments of results/synthetic with the source tree on PYTHONPATH and write every simulate output
(npz arrays + metric rows) to OUT/<id>.npz/.csv: run once per tree, then compare with sim_diff.py.
From the repository root: PYTHONPATH=<tree>/src python docs/measurements/adaptive/sim_compare.py OUT seg001 seg027 ..."""
import sys
from pathlib import Path

from predictive_pointing.config import load_config
from predictive_pointing.data.segments import read_index
from predictive_pointing.stages.simulate import simulate_one

res = Path("results/synthetic")
cfg = load_config("config/config.yaml")
idx = read_index(res / "data/index.csv")
out = Path(sys.argv[1])
for s in sys.argv[2:]:
    simulate_one(cfg, idx, res / "data/index.csv", res / "forecasts" / f"{s}.npz", res / "control", s, out / f"{s}.npz",
                 res / "models")
    print(s, flush=True)
