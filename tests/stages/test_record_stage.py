"""The record stage: selection of segments and a run on a tiny results folder."""

import json

import pytest

from predictive_pointing import cli
from predictive_pointing.errors import ConfigError

import tiny_results as _tiny


def test_help(capsys):
    try:
        cli.main(["record", "--help"])
    except SystemExit as exc:
        assert exc.code == 0
    assert "--out-dir" in capsys.readouterr().out


def test_record_run(tmp_path):
    from predictive_pointing.stages import record

    results, index = _tiny.build_tiny_results(tmp_path / "res", n=1200)
    out = tmp_path / "res" / "recordings"
    cfg = json.loads(json.dumps(_tiny.CFG))
    cfg["record"]["segments"] = ["train", "showcase", "degraded", "s3"]
    paths = record.main(cfg, results, index, out)
    names = sorted(p.name for p in paths)
    # s2 is both the showcase and the degraded segment: recorded once
    assert names == ["manifest.json", "overview.rrd", "s0.rrd", "s2.rrd", "s3.rrd"]
    man = json.loads((out / "manifest.json").read_text())
    assert [s["reason"] for s in man["segments"]] == ["train", "showcase", "selected"]
    assert man["synthetic"] is True
    for p in paths:
        assert p.stat().st_size > 0


def test_unknown_selection(tmp_path):
    from predictive_pointing.stages import record

    results, index = _tiny.build_tiny_results(tmp_path / "res", n=1200)
    cfg = json.loads(json.dumps(_tiny.CFG))
    cfg["record"]["segments"] = ["nope"]
    with pytest.raises(ConfigError):
        record.main(cfg, results, index, tmp_path / "rec")


def test_recording_ids_name_dataset_and_run(tmp_path):
    from rerun.chunk import RrdReader

    from predictive_pointing.stages import record

    def ids(path):
        return [e.recording_id for e in RrdReader(str(path)).recordings()]

    cfg = json.loads(json.dumps(_tiny.CFG))
    cfg["record"]["segments"] = ["train"]
    seen = []
    for name in ("quick", "synthetic", "quick"):
        results, index = _tiny.build_tiny_results(tmp_path / f"run{len(seen)}" / name, n=1200)
        out = results / "recordings"
        record.main(cfg, results, index, out)
        man = json.loads((out / "manifest.json").read_text())
        assert man["dataset"] == name
        assert ids(out / "overview.rrd") == [man["overview_recording_id"]]
        assert man["overview_recording_id"] == f"{name}/{man['run_id']}/overview"
        assert ids(out / "s0.rrd") == [man["segments"][0]["recording_id"]] == [f"{name}/{man['run_id']}/segment-s0"]
        seen.append(man["overview_recording_id"])
    assert len(set(seen)) == 3  # two datasets, and two runs of the same one
