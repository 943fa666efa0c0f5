"""Stage faults on a tiny dataset: the table's rows and columns, finite numbers, bounded residuals, the figure."""

import numpy as np
import pandas as pd
import pytest

from predictive_pointing.control.faults import COLUMNS, KINDS, READBACK
from predictive_pointing.stages import faults, tune
from tiny_dataset import make_dataset


def config():
    return {"model": {"horizon": 5}, "predictors": ["persistence"], "controllers": ["feedforward"],
            "control": {"pid": {"starts": 2, "maxiter": 60}, "feedforward": {"taps": 8, "ridge": 1e-4}},
            "faults": {"segments": 1, "duration_s": None,
                       "inject": [{"kind": k, "start_s": 0.06, "duration_ms": 0.0 if k == "outlier" else 10.0,
                                   "rate": 0.3 if k in ("missing", "stale") else 1.0} for k in KINDS],
                       "windup": {"start_s": 0.06, "hold_ms": 30.0}}}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")
    index = make_dataset(root / "data")
    tune.main(config(), index, root / "control")
    out = faults.main(config(), index, root / "control", root / "models", root / "tables" / "faults.csv",
                      root / "figures" / "faults.png")
    return out, pd.read_csv(out["table"]), pd.read_csv(out["summary"])


def test_table_summary_and_figure(built):
    out, t, s = built
    assert list(t.columns) == COLUMNS
    ctrls = ["traditional", "persistence", "oracle", "feedforward"]
    camera = [k for k in KINDS if k not in READBACK]  # upstream: no readback, its dropout is skipped (warned)
    assert set(t["fault"]) == set(camera) | {"windup"}
    assert len(t) == (len(camera) * len(ctrls) + len(ctrls) + 1) * 2  # faults x controllers, windup (+ no anti-windup), axes
    assert set(t[t["fault"] == "windup"]["controller"]) == set(ctrls) | {"traditional_no_antiwindup"}
    num = t.select_dtypes("number")
    assert np.all(np.isfinite(num.to_numpy()))
    assert t["bounded"].all() and (t["bound"] > 0).all()
    assert out["png"].stat().st_size > 0 and out["pdf"].stat().st_size > 0
    assert len(s) == len(t) // 2 and s["all_bounded"].all()


def test_flagged_faults_count_their_frames(built):
    _, t, _ = built
    assert (t[t["fault"] == "blackout"]["invalid_frames"] >= 40).all()  # 10 ms at 0.244 ms
    assert (t[t["fault"] == "outlier"]["invalid_frames"] >= 1).all()  # detected, not flagged
    assert (t[t["fault"] == "windup"]["saturated_fraction"] > 0.2).all()  # the fault window and the 100 ms after
