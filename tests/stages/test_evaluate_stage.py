"""The evaluate stage end to end on a tiny dataset built in tmp."""

import argparse

import numpy as np
import pandas as pd
import pytest

from predictive_pointing.data.segments import Segment, write_index, write_segment
from predictive_pointing.errors import DataError
from predictive_pointing.io import write_csv
from predictive_pointing.metrics import REDUCTION_COLUMNS, SEGMENT_COLUMNS, metric_rows
from predictive_pointing.stages import evaluate

TS = 0.244e-3
N = 40_000
CFG = {"diagnostics": {"nperseg": 4096, "fmax_hz": 300.0, "excess_db": 10.0, "prominence_db": 6.0},
       "metrics": {"fwhm_bins": 100}}


def _xy(seed, line=False):
    rng = np.random.default_rng(seed)
    xy = rng.normal(size=(2, N))
    if line:
        xy[0] += 0.3 * np.sin(2 * np.pi * 67.7 * np.arange(N) * TS)
    return xy


def _build(tmp_path, n_test=4, skip_csv=None):
    data = tmp_path / "data"
    sim = tmp_path / "simulate"
    segs = [Segment("train", _xy(0), TS, "2024-01-01T00:00:00", role="train", source="synthetic")]
    for i in range(n_test):
        line = i == 2
        segs.append(Segment(f"seg{i:03d}", _xy(i + 1, line), TS, f"2024-01-01T0{i + 1}:00:00", role="test",
                            source="synthetic", novel_line_hz=67.7 if line else float("nan")))
    write_index(data, [s.index_row(write_segment(data, s)) for s in segs])
    for i, s in enumerate(segs[1:]):
        raw = s.xy
        res = {
            "traditional": 0.5 * raw,
            "persistence": 0.55 * raw,
            "patchmlp": (0.6 if i == 2 else 0.4) * raw,  # fails where the line is
            "oracle": 0.1 * raw,
            "feedforward": 0.3 * raw,
        }
        if s.segment_id != skip_csv:
            write_csv(sim / f"{s.segment_id}.csv",
                      pd.DataFrame(metric_rows(s.segment_id, s.start_time, float(i), raw, res, 100, 100)))
    return data / "index.csv", sim


def test_evaluate_end_to_end(tmp_path):
    index, sim = _build(tmp_path)
    out = tmp_path / "results"
    paths = evaluate.main(CFG, index, sim, out)
    for p in paths.values():
        assert p.is_file()

    seg = pd.read_csv(out / "tables" / "segments.csv", dtype={"segment_id": str})
    assert list(seg.columns) == SEGMENT_COLUMNS
    assert len(seg) == 4 * 5 * 2
    assert list(pd.unique(seg["segment_id"])) == ["seg000", "seg001", "seg002", "seg003"]

    red = pd.read_csv(out / "tables" / "reductions.csv")
    assert list(red.columns) == REDUCTION_COLUMNS
    assert set(red["predictor"]) == {"persistence", "patchmlp", "oracle", "feedforward"}
    r = red.set_index(["predictor", "axis", "metric"])
    # patchmlp: 20 % on three segments, -20 % on one -> mean 10 %
    assert r.loc[("patchmlp", "x", "rms"), "reduction_pct"] == pytest.approx(10.0)
    assert r.loc[("oracle", "y", "p2v"), "reduction_pct"] == pytest.approx(80.0)
    assert r.loc[("patchmlp", "x", "rms"), "n_segments"] == 4

    cap = pd.read_csv(out / "tables" / "capture.csv").set_index(["predictor", "axis"])
    assert cap.loc[("feedforward", "x"), "capture_mean"] == pytest.approx(0.5)
    drift = pd.read_csv(out / "tables" / "drift.csv")
    assert set(drift["metric"]) == {"rms", "p2v", "fwhm"}

    fail = pd.read_csv(out / "diagnostics" / "failures.csv", dtype={"segment_id": str}, keep_default_na=False)
    assert list(fail["degraded"].astype(str)) == ["False", "False", "True", "False"]
    assert fail.loc[2, "novel_peaks_hz"] != "" and float(fail.loc[2, "novel_peaks_hz"].split(";")[0]) == pytest.approx(67.7, abs=0.3)
    assert (fail.loc[[0, 1, 3], "novel_peaks_hz"] == "").all()

    md = (out / "tables" / "reductions.md").read_text()
    assert "SYNTHETIC twin, not PHELIX data" in md
    assert "17.2" in md and "21.4" in md and "10.0 ± " in md
    assert "4 test segments" in md and "feedforward" in md
    assoc = pd.read_csv(out / "diagnostics" / "line_association.csv")
    assert int(assoc.loc[0, "n_degraded_with_line"]) == 1


def test_missing_simulation_is_named(tmp_path):
    index, sim = _build(tmp_path, n_test=2, skip_csv="seg001")
    with pytest.raises(DataError, match="seg001"):
        evaluate.main(CFG, index, sim, tmp_path / "results")
    assert not (tmp_path / "results" / "tables" / "segments.csv").exists()


def test_parser_registers_the_subcommand():
    parser = argparse.ArgumentParser()
    evaluate.add_parser(parser.add_subparsers(dest="stage"))
    args = parser.parse_args(["evaluate", "--config", "{}", "--index", "i.csv", "--sim-dir", "s", "--out-dir", "o"])
    assert args.func is evaluate.run and args.sim_dir == "s" and args.out_dir == "o"
