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


# ---- the minimum-variance bound ------------------------------------------------------------
def _bound_case():
    """Two segments, the PID at RMS 1.0, the bound at 0.2: a controller at 0.6 captures half."""
    rows = []
    for sid in ("a", "b"):
        for c, r in (("traditional", 1.0), ("lqg", 0.6), ("oracle", 0.1), ("feedforward_adaptive", 0.19)):
            for axis in "xy":
                rows.append(dict(segment_id=sid, controller=c, axis=axis, rms=r, rms_raw=2.0, g_rms=r / 2,
                                 g_p2v=r / 2, g_fwhm=r / 2))
    seg = pd.DataFrame(rows)
    bound = pd.DataFrame([dict(segment_id=sid, axis=axis, h=5, order=128, n_samples=1000, rms_raw=2.0,
                               bound_rms=0.2, bound_gain=0.1, optimism=0.129) for sid in ("a", "b") for axis in "xy"])
    return seg, bound


def test_attainable_fraction_is_pid_to_bound():
    from predictive_pointing.evaluation import attainable_fraction

    seg, bound = _bound_case()
    t = attainable_fraction(seg, bound).set_index(["predictor", "axis"])
    assert t.loc[("lqg", "x"), "attainable_fraction"] == pytest.approx(0.5)
    assert t.loc[("lqg", "y"), "attainable_of_means"] == pytest.approx(0.5)
    assert t.loc[("lqg", "x"), "attainable_pct"] == pytest.approx(80.0)
    assert t.loc[("oracle", "x"), "attainable_fraction"] == pytest.approx(0.9 / 0.8)


def test_a_controller_under_the_bound_is_flagged():
    from predictive_pointing.evaluation import under_bound

    seg, bound = _bound_case()
    seg.loc[(seg.controller == "lqg") & (seg.segment_id == "b") & (seg.axis == "y"), "rms"] = 0.15  # planted
    t = under_bound(seg, bound, 0.01)
    notes = {(r.controller, r.segment_id, r.axis): r.note for r in t.itertuples()}
    assert notes[("lqg", "b", "y")].startswith("SUSPECT")
    assert ("lqg", "a", "y") not in notes
    assert notes[("oracle", "a", "x")].startswith("oracle")
    assert notes[("feedforward_adaptive", "a", "x")].startswith("adaptive")
    assert t.loc[t.controller == "lqg", "ratio"].iloc[0] == pytest.approx(0.75)
    assert under_bound(seg, bound, 0.6).empty  # within a generous estimation error: nothing flagged


def test_bound_on_other_samples_than_the_segments_table_is_refused():
    from predictive_pointing.evaluation import attainable_fraction

    seg, bound = _bound_case()
    bound.loc[0, "rms_raw"] = 2.1
    with pytest.raises(DataError, match="same samples"):
        attainable_fraction(seg, bound)


def test_evaluate_tables_gain_the_bound_columns_and_markdown(monkeypatch):
    import predictive_pointing.diagnostics as dg
    from predictive_pointing.evaluation import evaluate_tables

    seg, bound = _bound_case()
    for m in ("p2v", "fwhm"):
        seg[m] = seg["rms"]
    seg["hours"] = seg["segment_id"].map({"a": 1.0, "b": 2.0})
    index = pd.DataFrame({"segment_id": ["t", "a", "b"], "role": ["train", "test", "test"],
                          "source": ["synthetic"] * 3})
    cfg = {"metrics": {"paper_controller": "lqg"}, "predictors": [], "bound": {"tolerance": 0.01},
           "diagnostics": {"line_tol_hz": 1.0, "line_hz": None}}
    # the spectra of the raw segments are not what this test is about
    monkeypatch.setattr(dg, "failures_table", lambda *a, **k: pd.DataFrame(
        {"segment_id": ["a", "b"], "degraded": [False, False], "degraded_rms": [False, False],
         "degraded_p2v": [False, False], "degraded_fwhm": [False, False], "novel_peaks_hz": ["", ""]}))
    out = evaluate_tables(cfg, index, seg, bound=bound)
    red = out["reductions"].set_index(["predictor", "axis", "metric"])
    assert red.loc[("lqg", "x", "rms"), "attainable_fraction"] == pytest.approx(0.5)
    assert pd.isna(red.loc[("lqg", "x", "p2v"), "attainable_fraction"])
    assert "attainable RMS reduction" in out["markdown"] and "| lqg | x | 0.500 |" in out["markdown"]
    assert "adaptive: may beat" in out["markdown"]


def test_bound_table_reads_valid_from_of_each_segment(tmp_path):
    import numpy as np

    from predictive_pointing.bound import h_step_rms
    from predictive_pointing.data.segments import read_index, read_segment
    from predictive_pointing.evaluation import bound_table
    from tiny_dataset import make_dataset

    index = read_index(make_dataset(tmp_path / "data"))
    sim = tmp_path / "simulate"
    sim.mkdir()
    np.savez(sim / "seg001.npz", valid_from=np.int64(123))
    t = bound_table(index, sim, latency_samples=4, order=8)
    assert list(t["segment_id"]) == ["seg001", "seg001"] and list(t["h"]) == [5, 5]
    row = index[index["segment_id"] == "seg001"].iloc[0]
    x = read_segment(row["path"], row).xy[1]
    assert t.iloc[1]["bound_rms"] == pytest.approx(h_step_rms(x, 5, 8, 123), rel=1e-12)
    assert t.iloc[1]["n_samples"] == x.size - 123
    (sim / "seg001.npz").unlink()
    with pytest.raises(DataError, match="valid_from"):
        bound_table(index, sim, 4, 8)


def test_bound_table_reads_the_rows_the_simulate_stage_wrote_exactly(tmp_path):
    import numpy as np

    from predictive_pointing.data.segments import read_index
    from predictive_pointing.evaluation import bound_table
    from predictive_pointing.io import write_csv
    from tiny_dataset import make_dataset

    index = read_index(make_dataset(tmp_path / "data"))
    sim = tmp_path / "simulate"
    sim.mkdir()
    np.savez(sim / "seg001.npz", valid_from=np.int64(123))
    computed = bound_table(index, sim, latency_samples=4, order=8)
    (sim / "bound").mkdir()
    write_csv(sim / "bound" / "seg001.csv", computed)
    (sim / "seg001.npz").unlink()  # read from the file: the npz is not needed
    pd.testing.assert_frame_equal(bound_table(index, sim, 4, 8), computed, check_exact=True)
    with pytest.raises(DataError, match="valid_from"):  # another order: not the file's, computed again
        bound_table(index, sim, 4, 16)
