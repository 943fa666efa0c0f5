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
