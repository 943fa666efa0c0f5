"""Reading a results folder: simulations, tables, the showcase and degraded segments."""

import numpy as np
import pandas as pd
import pytest
from tiny_results import build_tiny_results

from predictive_pointing.data.segments import read_index
from predictive_pointing.errors import DataError
from predictive_pointing.results import degraded_ids, load_simulation, novel_peaks, read_table, showcase_id


def test_load_simulation_derives_the_mirror(tmp_path):
    results, index = build_tiny_results(tmp_path, n=500)
    sim = load_simulation(results / "simulate" / "s1.npz")
    assert sim["controllers"][0] == "traditional" and sim["valid_from"] == 100
    np.testing.assert_allclose(sim["mirror"]["traditional"], sim["raw"] - sim["residual"]["traditional"])
    with pytest.raises(DataError, match="simulate stage"):
        load_simulation(results / "simulate" / "nope.npz")
    assert showcase_id(read_index(index), 135) == "s2"  # 2 h 15 min after the 10:00 training minute
    with pytest.raises(DataError, match="evaluate stage"):
        read_table(results / "tables" / "missing.csv", "tables/missing.csv")


def test_degraded_ids_and_peaks():
    fails = pd.DataFrame({"segment_id": ["a", "b", "c"], "degraded": ["True", "false", "1"],
                          "novel_peaks_hz": ["67.71;120.0", "", "67.69"]})
    assert degraded_ids(fails) == ["a", "c"]
    assert novel_peaks(fails, ["a", "c"]) == [67.7, 120.0]
    assert degraded_ids(None) == [] and novel_peaks(None, ["a"]) == []
