"""Import hygiene of the simulate job: what it loads decides its start-up time.

Importing the stage (and the CLI) loads none of torch, python-control, matplotlib, rerun or
numba. A batch of the default config (every default predictor and controller, upstream
sensing) loads torch for the Patch-MLP forecast and nothing else heavy: the mirror, the PID
and the closed loop are coefficients (``control.closed_loop.DiscreteTF``, scipy's
``cont2discrete``), python-control and its matplotlib are for figures and margins. The LTI and
adaptive controllers from a persistence forecast load no heavy module at all. Checked in a
fresh interpreter (pytest has imported them).
"""

import json
import subprocess
import sys

import numpy as np
import pytest
from tiny_bundle import TS, signal

from predictive_pointing.config import load_config
from predictive_pointing.data.segments import Segment, write_index, write_segment
from predictive_pointing.stages import train, tune

HEAVY = ("torch", "control", "matplotlib", "rerun", "numba")

#: still loaded until two one-line changes outside control/{mirror,pid,closed_loop,registry}.py land:
#: ``controllers.Loop.servo`` builds its PID with ``pid_discrete`` (not ``pid_tf``) and
#: ``downstream.sensed_loop`` its mirrors with ``mirror_discrete`` (not ``mirror_tf``). Then set()
#: (the strict xfail below then fails until it is).
PENDING = set()
pending = pytest.mark.xfail(bool(PENDING), strict=True, reason=f"{sorted(PENDING)} loaded until PENDING's changes land")

PROBE = """
import json, sys
heavy = {heavy!r}
loaded = lambda: sorted(h for h in heavy if h in sys.modules)
from predictive_pointing import cli
from predictive_pointing.stages import simulate, forecast
from predictive_pointing import simulation
at_import = loaded()
cfg, root, out = json.loads(sys.argv[1]), sys.argv[2], sys.argv[3]
simulate.main_batch(cfg, root + "/data/index.csv", ["seg001"], root + "/control", out + "/simulate",
                    out + "/forecasts", models_dir=root + "/models", forecast=True, threads=1)
print(json.dumps({{"import": at_import, "run": loaded()}}))
"""

#: the default config on a tiny dataset: small Patch-MLP, short Welch segments for the LQG
CFG = {
    "model": {"window": 200, "patch": 20, "d_model": 16, "hidden": [32, 16], "horizon": 5, "epochs": 0,
              "batch_size": 64, "chunk": 256, "trainer": "fast", "device": "cpu", "threads": 1},
    "linear": {"orders": [4, 8], "ridge": 1e-6},
    "lqg": {"nperseg": 1024, "median_hz": 60.0},
}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """Tuned PID, linear and Patch-MLP models on a 0.7 s training and a 0.6 s test segment."""
    root = tmp_path_factory.mktemp("imports")
    cfg = load_config(CFG)
    rows = []
    for i, (n, role) in enumerate([(3000, "train"), (2500, "test")]):
        seg = Segment(f"seg{i:03d}", signal(n, i), TS, f"2024-01-01T00:0{i}:00", role=role, source="synthetic",
                      provenance="test", units="px")
        rows.append(seg.index_row(write_segment(root / "data", seg)))
    index = write_index(root / "data", rows)
    tune.main(cfg, index, root / "control")
    for model in ("linear", "patchmlp"):
        train.main(cfg, index, root / "models", model=model, threads=1, progress=False)
    return root


def _probe(root, cfg, name):
    out = root / name
    proc = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY), json.dumps(cfg), str(root), str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(out / "simulate" / "seg001.npz") as z:
        controllers = [str(c) for c in z["controllers"]]
    return json.loads(proc.stdout.strip().splitlines()[-1]), controllers


@pytest.fixture(scope="module")
def default_run(tiny):
    return _probe(tiny, CFG, "default")


#: they load ``forecast.linear``, which imports ``MinMaxScaler`` from ``model.patch_mlp`` (torch)
NEEDS_LINEAR = ("linear_adaptive",)


@pytest.fixture(scope="module")
def no_torch_run(tiny):
    controllers = [c for c in load_config(CFG)["controllers"] if c not in NEEDS_LINEAR]
    return _probe(tiny, {**CFG, "predictors": ["persistence"], "controllers": controllers}, "no_torch")


def test_importing_the_simulate_stage_loads_no_heavy_module(default_run):
    assert default_run[0]["import"] == []


def test_the_default_batch_ran_every_default_controller(default_run):
    cfg = load_config(CFG)
    assert default_run[1] == ["traditional", *cfg["predictors"], "oracle", *cfg["controllers"]]
    assert "patchmlp" in cfg["predictors"] and cfg["control"]["sensing"] == "upstream"


def test_default_batch_loads_nothing_heavy_but_torch_or_pending(default_run, no_torch_run):
    assert set(default_run[0]["run"]) - PENDING == {"torch"}  # the Patch-MLP forecast
    assert set(no_torch_run[0]["run"]) <= PENDING


@pending
def test_default_batch_loads_only_torch_for_the_patch_mlp(default_run, no_torch_run):
    assert default_run[0]["run"] == ["torch"]
    assert no_torch_run[0]["run"] == []
