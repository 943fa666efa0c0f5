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
