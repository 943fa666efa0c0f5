"""tables/adaptation_events.csv: counts per segment, controller and axis from known event tables."""

import numpy as np
import pandas as pd
import pytest

from predictive_pointing.adaptation_events import COLUMNS, adaptation_table, summarise
from predictive_pointing.errors import DataError


def _events():
    return pd.DataFrame([
        {"controller": "feedforward_adaptive", "axis": "x", "event": "rejected refit", "sample": 600},
        {"controller": "feedforward_adaptive", "axis": "x", "event": "refits", "accepted": 10, "rejected": 1,
         "bounded": 2, "condition": 1e9},
        {"controller": "feedforward_adaptive", "axis": "y", "event": "refits", "accepted": 11, "rejected": 0,
         "bounded": 0, "condition": np.inf},
        {"controller": "supervised", "axis": "x", "event": "switch"},
        {"controller": "supervised", "axis": "x", "event": "guard trip"},
        {"controller": "supervised", "axis": "x", "event": "switch"},
    ])


def test_counts_per_segment_controller_and_axis():
    table = summarise(_events().assign(segment_id="seg001"))
    assert list(table.columns) == COLUMNS
    t = table.set_index(["controller", "axis"])
    x = t.loc[("feedforward_adaptive", "x")]
    assert (x.accepted_refits, x.rejected_refits, x.bounded_refits, x.max_condition) == (10, 1, 2, 1e9)
    assert np.isinf(t.loc[("feedforward_adaptive", "y")].max_condition)
    s = t.loc[("supervised", "x")]
    assert (s.guard_trips, s.switches, s.accepted_refits) == (1, 2, 0) and np.isnan(s.max_condition)


def test_reads_the_test_segments_events(tmp_path):
    (tmp_path / "events").mkdir()
    _events().assign(segment_id="seg001").to_csv(tmp_path / "events" / "seg001.csv", index=False)
    pd.DataFrame(columns=["segment_id", "controller", "sample", "time_s", "event"]).to_csv(
        tmp_path / "events" / "seg002.csv", index=False)  # a segment without events
    _events().to_csv(tmp_path / "events" / "seg000.csv", index=False)  # the training one: not counted
    index = pd.DataFrame({"segment_id": ["seg000", "seg001", "seg002", "seg003"],
                          "role": ["train", "test", "test", "test"]})  # seg003: no file (old results)
    t = adaptation_table(index, tmp_path)
    assert set(t["segment_id"]) == {"seg001"} and len(t) == 3
    (tmp_path / "events" / "seg002.csv").write_text("a,b\n1,2\n")
    with pytest.raises(DataError, match="seg002.csv"):
        adaptation_table(index, tmp_path)
