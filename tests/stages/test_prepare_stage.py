import numpy as np
import pytest

from predictive_pointing.config import load_config
from predictive_pointing.data.segments import read_index, read_segment
from predictive_pointing.errors import ConfigError, DataError
from predictive_pointing.stages import prepare


def _cfg(**data):
    return load_config({"data": data})


def test_synthetic_source_writes_index_and_segments(tmp_path):
    cfg = _cfg(synthetic={"n_segments": 4, "duration_s": 1.0, "novel_line_segments": [2]})
    index = read_index(prepare.main(cfg, tmp_path, jobs=2))
    assert list(index["role"]) == ["train", "test", "test", "test"]
    assert index["novel_line_hz"].notna().tolist() == [False, False, True, False]
    seg = read_segment(index.iloc[2]["path"], index.iloc[2])
    assert seg.n_samples == round(1.0 / 0.244e-3) and seg.source == "synthetic"
    # one process or two: the same data
    other = read_index(prepare.main(cfg, tmp_path / "serial", jobs=1))
    a = read_segment(other.iloc[2]["path"], other.iloc[2])
    np.testing.assert_array_equal(a.xy, seg.xy)


def test_train_segment_out_of_range(tmp_path):
    with pytest.raises(ConfigError, match="data.train_segment"):
        prepare.main(_cfg(train_segment=9, synthetic={"n_segments": 3, "duration_s": 1.0, "novel_line_segments": []}), tmp_path)


def test_local_source_needs_a_path(tmp_path):
    with pytest.raises(ConfigError, match="data.path"):
        prepare.main(_cfg(source="local"), tmp_path)


def test_local_source_reads_folder_and_refuses_short_files(tmp_path):
    rec = tmp_path / "rec"
    rec.mkdir()
    t = np.arange(3000) * 0.25e-3
    for i in range(3):
        np.savetxt(rec / f"minute{i}.csv", np.c_[t + 60 * i, np.sin(t * 50 + i), np.cos(t * 30)],
                   delimiter=",", header="time,x,y", comments="")
    out = tmp_path / "out"
    index = read_index(prepare.main(_cfg(source="local", path=str(rec)), out, min_samples=2005))
    assert len(index) == 3 and (index["role"] == "train").sum() == 1
    assert index["ts_s"].iloc[0] == pytest.approx(0.25e-3)
    with pytest.raises((DataError, ConfigError)):
        prepare.main(_cfg(source="local", path=str(rec)), tmp_path / "out2", min_samples=5000)
    assert not (tmp_path / "out2" / "index.csv").exists()


def test_local_source_reads_lab_files_with_the_configured_columns(tmp_path):
    # German headers the detector does not know, decimal commas, date-time stamps: data.columns names them
    from datetime import datetime, timedelta

    rec = tmp_path / "rec"
    rec.mkdir()
    n, ts = 2100, 1 / 4096
    for i, minutes in enumerate((10, 0)):  # file order and time order differ
        start = datetime(2024, 5, 13, 10, 15) + timedelta(minutes=minutes)
        lines = ["Datum Uhrzeit;Strahl horizontal [px];Strahl vertikal [px]"]
        for k in range(n):
            stamp = (start + timedelta(microseconds=round(k * ts * 1e6))).strftime("%d.%m.%Y %H:%M:%S,%f")
            lines.append(f"{stamp};" + f"{100 + np.sin(k / 7 + i):.4f};{-3 + np.cos(k / 5):.4f}".replace(".", ","))
        (rec / f"minute{i}.csv").write_text("\n".join(lines) + "\n")
    data = dict(source="local", path=str(rec))
    with pytest.raises(DataError, match="data.columns"):
        prepare.main(_cfg(**data), tmp_path / "out0", min_samples=2005)
    assert not (tmp_path / "out0" / "index.csv").exists() and not (tmp_path / "out0" / "segments").exists()
    data["columns"] = {"time": "Datum Uhrzeit", "x": "Strahl horizontal [px]", "y": "Strahl vertikal [px]"}
    index = read_index(prepare.main(_cfg(**data), tmp_path / "out", min_samples=2005))
    assert list(index["segment_id"]) == ["minute1", "minute0"]
    assert list(index["start_time"]) == ["2024-05-13T10:15:00.000+00:00", "2024-05-13T10:25:00.000+00:00"]
    assert index["ts_s"].iloc[0] == pytest.approx(ts, rel=1e-5)
    seg = read_segment(index.iloc[1]["path"], index.iloc[1])
    assert seg.xy[0, 0] == pytest.approx(100 + np.sin(0 / 7 + 0), abs=1e-4)
