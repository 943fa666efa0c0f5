"""Simulation of one segment from files: forecasts, arrays, events and metric rows."""

import numpy as np
import pandas as pd
import pytest

from predictive_pointing.control.controllers import Result, SegmentSimulation
from predictive_pointing.errors import DataError
from predictive_pointing.simulation import hours_between, read_forecasts, segment_arrays, segment_events


def test_read_forecasts_orders_and_checks(tmp_path):
    f = np.ones((2, 20), np.float32)
    np.savez(tmp_path / "f.npz", zeta=f, oracle=f, persistence=f, warmup=np.int64(3), ts=np.float64(1.0))
    out, warmup = read_forecasts(tmp_path / "f.npz", 20)
    assert list(out) == ["persistence", "oracle", "zeta"] and warmup == 3
    bad = f.copy()
    bad[0, 5] = np.nan
    np.savez(tmp_path / "g.npz", linear=bad, warmup=np.int64(3))
    with pytest.raises(DataError, match="non-finite"):
        read_forecasts(tmp_path / "g.npz", 20)
    with pytest.raises(DataError, match="shape"):
        read_forecasts(tmp_path / "f.npz", 21)


def test_arrays_and_events_of_a_segment():
    xy = np.arange(8.0).reshape(2, 4)
    ev = pd.DataFrame({"sample": [2], "time_s": [0.5], "event": ["switch"], "to": ["traditional"]})
    sim = SegmentSimulation(results={
        "traditional": Result(command=xy, mirror=xy - 1.0),
        "sup": Result(command=xy, mirror=xy, events=ev, extra={"active": np.array([[0, 1, 1, 0.5], [1, 1, 0, 0]])}),
    }, valid_from=1, settle=1)
    arrays = segment_arrays(xy, sim, 0.25)
    np.testing.assert_array_equal(arrays["residual_traditional"], np.ones((2, 4), np.float32))
    np.testing.assert_array_equal(arrays["extra_sup_active"], [[0, 1, 1, 0.5], [1, 1, 0, 0]])
    assert list(arrays["controllers"]) == ["traditional", "sup"] and int(arrays["valid_from"]) == 1
    table = segment_events(sim, "s7")
    assert table.to_dict("records") == [{"segment_id": "s7", "controller": "sup", "sample": 2, "time_s": 0.5,
                                         "event": "switch", "to": "traditional"}]
    empty = segment_events(SegmentSimulation(results={"traditional": sim.results["traditional"]}, valid_from=1,
                                             settle=1), "s7")
    assert empty.empty and list(empty.columns)[:2] == ["segment_id", "controller"]


def test_hours_between():
    assert hours_between("2024-01-01T12:30:00", "2024-01-01T10:00:00") == pytest.approx(2.5)
    assert np.isnan(hours_between("not a time", "2024-01-01T10:00:00"))
