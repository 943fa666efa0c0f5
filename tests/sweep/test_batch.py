"""One sweep point in one job: the same rows as the per-segment simulate stage, then evaluate's tables."""

import json

import pandas as pd
import pytest
import torch

from tiny_dataset import CFG

from predictive_pointing.config import load_config
from predictive_pointing.stages import forecast, simulate, tune
from predictive_pointing.sweep import points
from predictive_pointing.sweep.batch import simulate_point

torch.set_num_threads(1)


def _segments(tmp_path, n_test=2):
    """A train segment and ``n_test`` test segments; a second test minute carries a 60 Hz line."""
    import numpy as np

    from predictive_pointing.data.segments import Segment, write_index, write_segment

    rng = np.random.default_rng(3)
    rows = []
    ts = 2.44e-4
    for i in range(1 + n_test):
        n = 3000
        t = np.arange(n) * ts
        xy = np.vstack([np.sin(2 * np.pi * 23 * t) + 0.05 * rng.standard_normal(n),
                        2 + np.cos(2 * np.pi * 41 * t) + 0.05 * rng.standard_normal(n)])
        if i == 2:
            xy[0] += 0.3 * np.sin(2 * np.pi * 60 * t)
        seg = Segment(f"seg{i:03d}", xy, ts, f"2024-01-01T00:{i:02d}:00", role="train" if i == 0 else "test",
                      source="synthetic", provenance="test", units="px")
        rows.append(seg.index_row(write_segment(tmp_path / "data", seg)))
    return write_index(tmp_path / "data", rows)


@pytest.fixture(scope="module")
def point_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("point")
    index = _segments(root)
    base = load_config({**CFG, "predictors": ["persistence"], "controllers": ["feedforward"],
                        "diagnostics": {"nperseg": 256}})
    params = {"control.delay_ms": 0.4, "control.mirror.f_hz": 300.0}
    cfg = points.apply(base, params)
    control = root / "point" / "control"
    tune.main(cfg, index, control)
    idx = pd.read_csv(index, dtype={"segment_id": str})
    for sid in idx["segment_id"]:
        forecast.main(cfg, index, root / "models", segment=sid, out=root / "forecasts" / f"{sid}.npz")
    paths = simulate_point(cfg, index, root / "forecasts", control, root / "models", root / "point", "p~1", params)
    return root, index, cfg, paths


def test_rows_equal_the_simulate_stage(point_run):
    root, index, cfg, _ = point_run
    for sid in ("seg001", "seg002"):
        out = simulate.main(cfg, index, root / "forecasts" / f"{sid}.npz", root / "point" / "control", sid,
                            root / "stage" / f"{sid}.npz")
        expected = pd.read_csv(out["csv"], dtype={"segment_id": str})
        got = pd.read_csv(root / "point" / "simulate" / f"{sid}.csv", dtype={"segment_id": str})
        pd.testing.assert_frame_equal(got, expected)


def test_tables_and_point_file(point_run):
    root, _, cfg, paths = point_run
    red = pd.read_csv(paths["reductions"])
    assert set(red["predictor"]) == {"persistence", "oracle", "feedforward"}
    assert (red["n_segments"] == 2).all()
    # the oracle's reference is the true future: it beats the delayed PID on these smooth sines
    oracle_rms = red[(red["predictor"] == "oracle") & (red["metric"] == "rms")]["reduction_pct"]
    assert (oracle_rms > 0).all()
    info = json.loads(paths["point"].read_text())
    assert info == {"point": "p~1", "params": {"control.delay_ms": 0.4, "control.mirror.f_hz": 300.0}}
    pid = json.loads((root / "point" / "control" / "pid.json").read_text())
    assert pid["mirror"]["f_hz"] == 300.0 and pid["timing"]["delay_ms"] == 0.4
    assert not list((root / "point" / "simulate").glob("*.npz"))  # metric rows only, no residual arrays
