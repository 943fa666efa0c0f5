"""Import hygiene of the per-segment simulate job: what it loads decides its start-up time.

Importing the stage (and the CLI) loads none of torch, python-control, matplotlib or rerun;
simulating the LTI controllers from forecasts that need no model (persistence, oracle) loads
neither torch nor rerun nor numba (python-control, and the matplotlib it imports, are still
loaded: PENDING_LTI). Checked in a fresh interpreter, since pytest itself
has imported them already.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from predictive_pointing.data.segments import Segment, write_index, write_segment
from predictive_pointing.stages import forecast, tune

HEAVY = ("torch", "control", "matplotlib", "rerun", "numba")
TS = 0.244e-3

PROBE = """
import json, sys
heavy = {heavy!r}
loaded = lambda: sorted(h for h in heavy if h in sys.modules)
from predictive_pointing import cli
from predictive_pointing.stages import simulate, forecast
from predictive_pointing import simulation
at_import = loaded()
cfg, index, root = json.loads(sys.argv[1]), sys.argv[2], sys.argv[3]
simulate.main_batch(cfg, index, ["s001"], root + "/control", root + "/simulate", root + "/forecasts",
                    models_dir=root, forecast=True)
print(json.dumps({{"import": at_import, "run": loaded()}}))
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("imports")
    rng = np.random.default_rng(0)
    rows = []
    for i in range(2):
        xy = np.cumsum(rng.normal(size=(2, 4000)), axis=1) * 0.01 + 5.0
        seg = Segment(f"s{i:03d}", xy, TS, f"2024-01-01T10:0{i}:00", role="train" if i == 0 else "test",
                      source="synthetic", units="px")
        rows.append(seg.index_row(write_segment(root / "data", seg)))
    index = write_index(root / "data", rows)
    cfg = {"model": {"horizon": 5}, "predictors": ["persistence"], "controllers": ["feedforward"],
           "control": {"pid": {"tune": False, "kp": 0.3, "ki": 0.5, "kd": 5e-4}, "feedforward": {"taps": 16}}}
    tune.main(cfg, index, root / "control")
    return root, index, cfg


def _probe(tiny):
    root, index, cfg = tiny
    proc = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY), json.dumps(cfg), str(index), str(root)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_importing_the_simulate_stage_loads_no_heavy_module(tiny):
    assert _probe(tiny)["import"] == []


#: still loaded on the LTI path: python-control builds the mirror and PID transfer functions
#: (control/mirror.py, pid.py, closed_loop.py, controllers.Loop) and imports matplotlib itself.
#: scipy.signal.cont2discrete and the stored PID coefficients would do; remove them here then.
PENDING_LTI = {"control", "matplotlib"}


def test_lti_path_loads_no_torch_rerun_or_numba(tiny):
    loaded = set(_probe(tiny)["run"])
    assert not loaded & {"torch", "rerun", "numba"}, loaded
    assert loaded <= PENDING_LTI, loaded
    assert (tiny[0] / "simulate" / "s001.npz").is_file()
