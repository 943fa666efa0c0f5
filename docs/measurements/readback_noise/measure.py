"""Readback noise and dropout in the realism grid, on results/quick (the quick twin: 3 test segments, first 5 s).

python docs/measurements/readback_noise/measure.py default   # the default realism grid: CPU time (old vs new code)
python docs/measurements/readback_noise/measure.py grid      # realism.readback [false, 0, 0.02, 0.1] x mirror 0/-10/+10
python docs/measurements/readback_noise/measure.py dropout   # a readback that drops out for 0.5 s of the 5 s
"""

import copy
import sys
import time
from pathlib import Path

import yaml

from predictive_pointing.config import load_config
from predictive_pointing.stages import realism

ROOT = Path(__file__).resolve().parents[3]
RES = ROOT / "results" / "quick"
OUT = Path(__file__).resolve().parent


def merged() -> dict:
    def merge(a, b):
        for k, v in b.items():
            a[k] = merge(a.get(k, {}), v) if isinstance(v, dict) and isinstance(a.get(k), dict) else v
        return a

    base = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    return merge(base, yaml.safe_load((ROOT / "config" / "quick.yaml").read_text()))


def run(name: str, cfg: dict) -> None:
    cfg = load_config(cfg)
    t0, c0 = time.perf_counter(), time.process_time()
    realism.main(cfg, RES / "data" / "index.csv", RES / "control", RES / "models", OUT / f"{name}.csv",
                 OUT / f"{name}.png")
    print(f"{name}: wall {time.perf_counter() - t0:.1f} s, CPU {time.process_time() - c0:.1f} s", flush=True)


if __name__ == "__main__":
    which = sys.argv[1]
    cfg = merged()
    if which == "default":
        run(f"default_{sys.argv[2] if len(sys.argv) > 2 else 'new'}", cfg)
    elif which == "grid":
        c = copy.deepcopy(cfg)
        c["realism"].update(readback=[False, 0.0, 0.02, 0.1], noise_levels=[0.0], controllers=["feedforward", "lqg"])
        run("grid", c)
    elif which == "dropout":
        c = copy.deepcopy(cfg)
        c["realism"].update(readback=[False, 0.0], noise_levels=[0.0], controllers=["feedforward", "lqg"])
        c["control"]["readback"].update(dropout_start_s=2.0, dropout_s=0.5)
        run("dropout", c)
