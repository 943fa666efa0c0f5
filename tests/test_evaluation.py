"""Evaluation tables: failures per controller, the paper's comparison, lines found in degraded minutes."""

import pandas as pd
import pytest

from predictive_pointing import diagnostics
from predictive_pointing.errors import DataError
from predictive_pointing.evaluation import failures_by_controller, paper_controller


def _rows(gains):
    """Segments table from {(segment, controller): (g_x, g_y)} with the same gain for every metric."""
    rows = []
    for (sid, c), gs in gains.items():
        for axis, g in zip("xy", gs):
            rows.append(dict(segment_id=sid, controller=c, axis=axis, g_rms=g, g_p2v=g, g_fwhm=g))
    return pd.DataFrame(rows)


def test_failures_by_controller_counts_either_axis():
    seg = _rows({
        ("a", "traditional"): (0.5, 0.5), ("a", "ff"): (0.2, 0.6), ("a", "sup"): (0.4, 0.5),
        ("b", "traditional"): (0.5, 0.5), ("b", "ff"): (0.9, 0.9), ("b", "sup"): (0.5, 0.49),
        ("c", "traditional"): (0.5, 0.5), ("c", "ff"): (0.1, 0.1), ("c", "sup"): (0.1, 0.1),
    })
    seg.loc[(seg.controller == "ff") & (seg.segment_id == "c") & (seg.axis == "x"), "g_p2v"] = 0.7
    t = failures_by_controller(seg).set_index("controller")
    assert list(t.index) == ["ff", "sup"]
    assert t.loc["ff"].to_dict() == {"n_segments": 3, "n_degraded_rms": 2, "n_degraded_p2v": 3,
                                     "n_degraded_fwhm": 2, "n_failures": 2}
    assert t.loc["sup", ["n_degraded_rms", "n_failures"]].tolist() == [0, 0]  # equal is not worse


def test_paper_controller_falls_back_to_a_predictive_pid():
    assert paper_controller(["traditional", "linear", "patchmlp"], "patchmlp", ["linear", "patchmlp"]) == "patchmlp"
    assert paper_controller(["traditional", "oracle", "persistence", "linear"], "patchmlp",
                            ["persistence", "linear"]) == "persistence"
    assert paper_controller(["traditional", "oracle", "feedforward"], "patchmlp", []) == "feedforward"
    with pytest.raises(DataError, match="no controller"):
        paper_controller(["traditional", "oracle"], "patchmlp", [])


def test_line_association_asks_about_the_lines_actually_found():
    fail = pd.DataFrame({
        "segment_id": list("abcde"),
        "degraded": [True, True, False, True, False],
        "novel_peaks_hz": ["41.9;120.0", "42.1", "", "42.0", "120.2"],
    })
    lines = diagnostics.candidate_lines(fail, 1.0, configured=67.7)
    assert lines == pytest.approx([42.0, 67.7, 120.0])
    t = diagnostics.line_association_table(fail, 1.0, configured=67.7).set_index("freq_hz")
    assert t.loc[42.0, "n_degraded_with_line"] == 3 and t.loc[42.0, "n_good_with_line"] == 0
    assert t.loc[67.7, "n_degraded_with_line"] == 0
    assert t.loc[120.0, "n_degraded_with_line"] == 1 and t.loc[120.0, "n_good_with_line"] == 1
    empty = diagnostics.line_association_table(fail.assign(degraded=False), 1.0)
    assert empty.empty and "n_degraded_with_line" in empty.columns


def test_a_line_that_costs_rms_without_a_failure_is_asked_about():
    fail = pd.DataFrame({"segment_id": list("abc"), "degraded": [False, False, False],
                         "degraded_rms": [True, True, False], "novel_peaks_hz": ["97.1", "96.9", ""]})
    t = diagnostics.line_association_table(fail, 1.0).set_index("freq_hz")
    assert list(t.index) == [pytest.approx(97.0)]
    assert t.iloc[0]["n_worse_rms_with_line"] == 2 and t.iloc[0]["n_degraded"] == 0
