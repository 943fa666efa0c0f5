"""Tests of the data summary: known RMS/P2V, the CSV and the training PSD figure."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from predictive_pointing.data.segments import Segment, write_index, write_segment
from predictive_pointing.data.statistics import SUMMARY_COLUMNS, plot_training_psd, summarize, training_psd, write_summary
from predictive_pointing.data.synthetic import SyntheticParams, generate_all


def sine_segment() -> Segment:
    """x: 2 sin(2 pi 10 t) over 10 whole periods (samples hit the peaks); y: a ramp."""
    n, ts = 1000, 1e-3
    t = np.arange(n) * ts
    x = 5.0 + 2.0 * np.sin(2 * np.pi * 10.0 * t)
    y = np.linspace(-1.0, 3.0, n)
    return Segment("sine", np.vstack([x, y]), ts, "2024-06-12T08:00:00", role="train", units="um")


def test_summary_known_values():
    frame = summarize([sine_segment()])
    assert list(frame.columns) == SUMMARY_COLUMNS
    row = frame.iloc[0]
    n = 1000
    assert row["segment_id"] == "sine" and row["role"] == "train"
    assert row["n_samples"] == n and row["ts_s"] == pytest.approx(1e-3)
    assert row["duration_s"] == pytest.approx(1.0)
    assert row["rms_x"] == pytest.approx(2.0 / np.sqrt(2), rel=1e-9)
    assert row["p2v_x"] == pytest.approx(4.0, rel=1e-9)
    assert row["rms_y"] == pytest.approx(4.0 * np.sqrt((n + 1) / (12 * (n - 1))), rel=1e-9)
    assert row["p2v_y"] == pytest.approx(4.0)


def test_training_psd_peak_and_parseval():
    seg = sine_segment()
    f, p = training_psd(seg)
    assert f[np.argmax(p[0])] == pytest.approx(10.0, abs=1.0)
    # Welch integrates to the variance (within window leakage at DC)
    assert np.sum(p[0]) * (f[1] - f[0]) == pytest.approx(2.0, rel=0.1)


def test_plot_writes_png_and_pdf(tmp_path):
    paths = plot_training_psd(sine_segment(), tmp_path / "psd", synthetic=True)
    assert sorted(p.suffix for p in paths) == [".pdf", ".png"]
    assert all(p.is_file() and p.stat().st_size > 1000 for p in paths)


def test_write_summary_from_prepared_dataset(tmp_path):
    params = SyntheticParams(n_segments=3, duration_s=3.0, novel_line_segments=[2])
    segs = list(generate_all(params))
    data = tmp_path / "data"
    rows = [seg.index_row(write_segment(data, seg)) for seg in segs]
    index = write_index(data, rows)
    out = write_summary(index, data / "summary.csv", data / "summary_psd")
    assert [p.name for p in out] == ["summary.csv", "summary_psd.png", "summary_psd.pdf"]
    assert all(p.is_file() and p.stat().st_size > 0 for p in out)
    frame = pd.read_csv(data / "summary.csv")
    expected = summarize(segs)
    assert list(frame.columns) == SUMMARY_COLUMNS
    assert list(frame["segment_id"]) == ["seg000", "seg001", "seg002"]
    assert list(frame["role"]) == ["train", "test", "test"]
    np.testing.assert_allclose(frame[["rms_x", "rms_y", "p2v_x", "p2v_y"]], expected[["rms_x", "rms_y", "p2v_x", "p2v_y"]])
    assert not list(data.glob(".*"))  # no temporary files left behind
