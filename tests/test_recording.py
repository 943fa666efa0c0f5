"""Rerun recordings: written from tiny arrays, then read back with the SDK and verified by the CLI."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from predictive_pointing import recording


def _rows(path):
    from rerun.chunk import RrdReader

    got = {}
    for ch in RrdReader(str(path)).stream():
        if not ch.is_static:
            got[ch.entity_path] = got.get(ch.entity_path, 0) + ch.num_rows
    return got


def _verify(path):
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(exe).exists():
        pytest.skip("rerun CLI not found")
    out = subprocess.run([exe, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_record_segment_entities_rows_and_nan(tmp_path):
    n, ts = 1000, 0.000244
    raw = np.vstack([np.sin(np.arange(n) / 10), np.cos(np.arange(n) / 10)])
    res = {"traditional": raw * 0.5, "patchmlp": raw * 0.3}
    fc = {"patchmlp": raw.copy()}
    fc["patchmlp"][:, :100] = np.nan
    path = tmp_path / "seg.rrd"
    rows = recording.record_segment(path, "s1", ts, raw, res, {c: raw - r for c, r in res.items()}, fc, decimate=4)
    got = _rows(path)
    assert got == {k: v for k, v in rows.items() if v}
    assert got["/x/raw"] == 250 and got["/y/residual/traditional"] == 250
    assert got["/x/forecast/patchmlp"] == 225  # warm-up NaNs left out
    assert {"/x/truth", "/y/mirror/patchmlp"} <= set(got)
    assert not list(tmp_path.glob(".seg.rrd*"))  # no temporary left behind
    _verify(path)


def test_decimation_keeps_files_small():
    assert recording.effective_decimation(245_000, 40, 4) == 4
    assert recording.effective_decimation(245_000, 40, 1) >= 2
    assert recording.effective_decimation(10**8, 40, 4) * 80e6 >= 10**8 * 40 * 12


def test_record_overview(tmp_path):
    seg = pd.DataFrame([dict(segment_id=f"s{i}", hours=i / 12, controller=c, axis=a, g_rms=0.5, g_p2v=0.6, g_fwhm=0.4)
                        for i in range(5) for c in ("traditional", "patchmlp") for a in "xy"])
    fails = pd.DataFrame(dict(segment_id=["s2", "s3"], degraded=[True, False]))
    path = tmp_path / "overview.rrd"
    recording.record_overview(path, seg, fails)
    got = _rows(path)
    assert got["/gains/rms/x/patchmlp"] == 5 and got["/gains/fwhm/y/traditional"] == 5
    assert got["/degraded/p2v/x"] == 1
    _verify(path)


def _recording_ids(path):
    from rerun.chunk import RrdReader

    return [e.recording_id for e in RrdReader(str(path)).recordings()]


def test_recording_ids_differ_between_datasets_and_runs(tmp_path):
    # the viewer merges files with the same recording id: quick's and the full run's overviews must not
    seg = pd.DataFrame([dict(segment_id="s1", hours=0.5, controller=c, axis=a, g_rms=0.5, g_p2v=0.6, g_fwhm=0.4)
                        for c in ("traditional", "patchmlp") for a in "xy"])
    raw = np.vstack([np.sin(np.arange(200) / 10), np.cos(np.arange(200) / 10)])
    ids = {}
    for dataset, run in (("quick", "r1"), ("synthetic", "r1"), ("quick", "r2")):
        recording.record_overview(tmp_path / f"{dataset}-{run}-ov.rrd", seg, dataset=dataset, run_id=run)
        recording.record_segment(tmp_path / f"{dataset}-{run}-s1.rrd", "s1", 1e-3, raw, {}, {}, {},
                                 dataset=dataset, run_id=run)
        ids[dataset, run] = (_recording_ids(tmp_path / f"{dataset}-{run}-ov.rrd"),
                             _recording_ids(tmp_path / f"{dataset}-{run}-s1.rrd"))
    assert ids["quick", "r1"] == (["quick/r1/overview"], ["quick/r1/segment-s1"])
    flat = [i for pair in ids.values() for ids_ in pair for i in ids_]
    assert len(flat) == len(set(flat)) == 6
    # no run id given: each call draws a fresh one
    recording.record_overview(tmp_path / "a.rrd", seg, dataset="quick")
    recording.record_overview(tmp_path / "b.rrd", seg, dataset="quick")
    assert _recording_ids(tmp_path / "a.rrd") != _recording_ids(tmp_path / "b.rrd")
    assert recording.recording_id("my data", "r 1", "segment-x") == "my_data/r_1/segment-x"


def test_record_segment_logs_controller_state_and_switches(tmp_path):
    n, ts = 800, 0.000244
    raw = np.vstack([np.sin(np.arange(n) / 10), np.cos(np.arange(n) / 10)])
    res = {"traditional": raw * 0.5, "supervised": raw * 0.3}
    active = np.vstack([np.r_[np.zeros(400), np.ones(400)], np.ones(n)])
    events = pd.DataFrame({"segment_id": ["s1", "s1"], "controller": ["supervised"] * 2, "sample": [400, 600],
                           "time_s": [400 * ts, 600 * ts], "event": ["switch", "switch"], "axis": ["x", "x"]})
    path = tmp_path / "seg.rrd"
    rows = recording.record_segment(path, "s1", ts, raw, res, {c: raw - r for c, r in res.items()}, {},
                                    decimate=4, extras={"supervised_active": active}, events=events)
    got = _rows(path)
    assert got["/x/extra/supervised_active"] == 200 and got["/events"] == 2 == rows["/events"]
    _verify(path)


def test_record_segment_shows_rejected_refits_and_guard_trips(tmp_path):
    """The adaptation's events (issue 18): text logs and cumulative counts per controller and kind."""
    n, ts = 800, 0.000244
    raw = np.vstack([np.sin(np.arange(n) / 10), np.cos(np.arange(n) / 10)])
    res = {"traditional": raw * 0.5, "supervised": raw * 0.3}
    events = pd.DataFrame({"controller": ["feedforward_adaptive"] * 3 + ["supervised"],
                           "sample": [100, 300, 500, 510], "time_s": np.array([100, 300, 500, 510]) * ts,
                           "event": ["rejected refit", "rejected refit", "refits", "guard trip"],
                           "axis": ["x", "x", "x", "y"], "condition": [1e12, np.inf, 1e12, np.nan]})
    path = tmp_path / "seg.rrd"
    rows = recording.record_segment(path, "s1", ts, raw, res, {c: raw - r for c, r in res.items()}, {},
                                    decimate=4, events=events)
    assert rows["/events"] == 4
    assert rows["/adaptation/feedforward_adaptive/rejected_refit"] == 2
    assert rows["/adaptation/supervised/guard_trip"] == 1
    got = _rows(path)
    assert got["/adaptation/feedforward_adaptive/rejected_refit"] == 2
    _verify(path)


def test_keyword_defaults_are_the_schemas():
    from schema_defaults import assert_signature_defaults  # tests/helpers

    assert_signature_defaults(recording.record_segment, {"decimate": "record.decimate"},
                              not_config={"synthetic", "truth", "role", "title", "dataset", "run_id", "extras",
                                          "events"})
