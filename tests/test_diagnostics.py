"""Failure diagnostics against hand-made tables and synthetic spectra."""

import numpy as np
import pandas as pd
import pytest

from predictive_pointing import diagnostics
from predictive_pointing.data.segments import Segment, read_index, write_index, write_segment
from predictive_pointing.errors import DataError
from predictive_pointing.metrics import metric_rows

from schema_defaults import assert_signature_defaults  # noqa: E402 (tests/helpers)

TS = 0.244e-3
N = 60_000


def _noise(seed, n=N, shared_hz=20.0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    return rng.normal(size=n) + 0.5 * np.sin(2 * np.pi * shared_hz * t + seed)


def _line(f0=67.7, a=0.3, n=N):
    return a * np.sin(2 * np.pi * f0 * np.arange(n) * TS)


def test_novel_peaks_finds_the_new_line_only():
    train = _noise(0)
    test = _noise(1) + _line()
    peaks = diagnostics.novel_peaks(test, train, TS, nperseg=8192, fmax=300.0)
    assert len(peaks) == 1
    f, ex = peaks[0]
    assert f == pytest.approx(67.7, abs=0.3)
    assert ex >= 10.0
    # noise only (with the shared 20 Hz line): nothing novel
    assert diagnostics.novel_peaks(_noise(2), train, TS, nperseg=8192, fmax=300.0) == []
    # the line is above fmax: not seen
    assert diagnostics.novel_peaks(test, train, TS, nperseg=8192, fmax=60.0) == []


def test_novel_peaks_unites_axes_and_sorts_by_excess():
    train = np.vstack([_noise(0), _noise(10)])
    test = np.vstack([_noise(1) + _line(67.7, 0.3), _noise(11) + _line(67.7, 0.1) + _line(150.0, 1.0)])
    peaks = diagnostics.novel_peaks(test, train, TS, nperseg=8192, fmax=300.0)
    freqs = [p[0] for p in peaks]
    assert len(peaks) == 2  # 67.7 Hz from both axes merged into one
    assert freqs[0] == pytest.approx(150.0, abs=0.3)  # the stronger excess first
    assert freqs[1] == pytest.approx(67.7, abs=0.3)
    assert peaks[0][1] > peaks[1][1]


def _seg_rows(sid, hours, g_trad, g_mlp):
    """Two-axis rows of one segment with given gains (same for every metric)."""
    rows = []
    for c, g in (("traditional", g_trad), ("patchmlp", g_mlp)):
        for axis, v in zip("xy", g):
            rows.append({"segment_id": sid, "start_time": "", "hours": hours, "controller": c, "axis": axis,
                         "g_rms": v, "g_p2v": v, "g_fwhm": v})
    return rows


def test_degraded_flags_rules():
    rows = _seg_rows("a", 0.0, (0.5, 0.5), (0.4, 0.4))  # better on both
    rows += _seg_rows("b", 1.0, (0.5, 0.5), (0.6, 0.4))  # worse on x only
    df = pd.DataFrame(rows)
    # c: worse in RMS only on y, better elsewhere
    c = pd.DataFrame(_seg_rows("c", 2.0, (0.5, 0.5), (0.4, 0.4)))
    c.loc[(c["controller"] == "patchmlp") & (c["axis"] == "y"), "g_rms"] = 0.9
    flags = diagnostics.degraded_flags(pd.concat([df, c])).set_index("segment_id")
    assert list(flags.index) == ["a", "b", "c"]
    assert not flags.loc["a", "degraded"]
    assert flags.loc["b", "degraded"] and flags.loc["b", "degraded_x"] and not flags.loc["b", "degraded_y"]
    assert flags.loc["c", "degraded_rms"] and flags.loc["c", "degraded_rms_y"]
    assert not flags.loc["c", "degraded_p2v"] and not flags.loc["c", "degraded"]
    with pytest.raises(DataError):
        diagnostics.degraded_flags(df, predictor="linear")


def _tiny_dataset(tmp_path, n_test=3, line_in=(1,)):
    segs = [Segment("train", np.vstack([_noise(0), _noise(100)]), TS, "2024-01-01T00:00:00", role="train",
                    source="synthetic")]
    for i in range(n_test):
        xy = np.vstack([_noise(i + 1), _noise(i + 101)])
        truth = float("nan")
        if i in line_in:
            xy[0] += _line()
            truth = 67.7
        segs.append(Segment(f"t{i}", xy, TS, f"2024-01-01T0{i + 1}:00:00", role="test", source="synthetic",
                            novel_line_hz=truth))
    rows = [s.index_row(write_segment(tmp_path, s)) for s in segs]
    write_index(tmp_path, rows)
    return read_index(tmp_path / "index.csv"), segs


def test_failures_table_and_line_association(tmp_path):
    index_df, segs = _tiny_dataset(tmp_path)
    rows = []
    for i, s in enumerate(segs[1:]):
        raw = s.xy
        mlp = 0.6 * raw if i == 1 else 0.3 * raw  # segment t1 (with the line) fails
        rows += metric_rows(s.segment_id, s.start_time, float(i), raw,
                            {"traditional": 0.5 * raw, "patchmlp": mlp}, valid_from=0, fwhm_bins=100)
    seg_df = pd.DataFrame(rows)
    fail = diagnostics.failures_table(index_df, seg_df, {"nperseg": 8192, "fmax_hz": 300.0, "excess_db": 10.0, "prominence_db": 6.0}, "patchmlp")
    assert list(fail.columns) == diagnostics.FAILURE_COLUMNS + ["novel_line_hz_truth"]
    assert list(fail["segment_id"]) == ["t0", "t1", "t2"]
    assert list(fail["degraded"]) == [False, True, False]
    assert fail.loc[1, "novel_peaks_hz"] != ""
    assert float(fail.loc[1, "novel_peaks_hz"].split(";")[0]) == pytest.approx(67.7, abs=0.3)
    assert fail.loc[0, "novel_peaks_hz"] == "" and fail.loc[2, "novel_excess_db"] == ""
    assert fail.loc[1, "novel_line_hz_truth"] == pytest.approx(67.7)
    assert np.isnan(fail.loc[0, "novel_line_hz_truth"])
    assert list(fail["hours"]) == [0.0, 1.0, 2.0]

    assoc = diagnostics.line_association(fail, 67.7, 1.0)
    assert assoc["n_degraded"] == 1 and assoc["n_degraded_with_line"] == 1
    assert assoc["n_good"] == 2 and assoc["n_good_with_line"] == 0
    assert assoc["n_truth"] == 1 and assoc["n_truth_detected"] == 1 and assoc["n_truth_degraded"] == 1
    # read back from csv ("" becomes NaN): still parsed
    fail.to_csv(tmp_path / "f.csv", index=False)
    again = diagnostics.line_association(pd.read_csv(tmp_path / "f.csv"), 67.7, 1.0)
    assert again == assoc


def test_synthetic_twin_line_found_exactly_where_the_index_says():
    """Ground truth: the 67.7 Hz line is found in every flagged segment and in no other."""
    from predictive_pointing.data.synthetic import SyntheticParams, generate_segment

    params = SyntheticParams(n_segments=12, duration_s=8.0, novel_line_segments=[3, 7, 8])
    train = generate_segment(params, 0)
    for number in range(1, params.n_segments):
        seg = generate_segment(params, number)
        found = []
        for axis in range(2):
            found += [f for f, _ in diagnostics.novel_peaks(seg.xy[axis], train.xy[axis], seg.ts, nperseg=4096)]
        has_line = any(abs(f - 67.7) < 1.0 for f in found)
        assert has_line == (number in params.novel_line_segments), (number, found)
        assert has_line == np.isfinite(seg.novel_line_hz)
        assert all(abs(f - 67.7) < 1.0 for f in found), (number, found)  # no other novel peak


def test_keyword_defaults_are_the_schemas():
    keys = {k: f"diagnostics.{k}" for k in ("nperseg", "excess_db", "prominence_db")}
    assert_signature_defaults(diagnostics.novel_peaks, {**keys, "fmax": "diagnostics.fmax_hz"},
                              not_config={"merge_bins", "train_ts"})
    assert_signature_defaults(diagnostics.degraded_flags, {"predictor": "metrics.paper_controller"},
                              not_config={"baseline"})
