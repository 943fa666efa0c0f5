import numpy as np
import pandas as pd
import pytest

from predictive_pointing.data.segments import (
    INDEX_COLUMNS,
    Segment,
    read_index,
    read_segment,
    train_segment,
    write_index,
    write_segment,
)
from predictive_pointing.errors import DataError


def _seg(i, role="test"):
    xy = np.vstack([np.arange(10.0) + i, -np.arange(10.0)])
    return Segment(f"seg{i}", xy, 0.001, f"2024-01-01T00:0{i}:00", role=role, source="synthetic", units="um")


def test_round_trip(tmp_path):
    segs = [_seg(0, "train"), _seg(1), _seg(2)]
    rows = [s.index_row(write_segment(tmp_path, s)) for s in segs]
    write_index(tmp_path, rows)
    index = read_index(tmp_path / "index.csv")
    assert list(index.columns[: len(INDEX_COLUMNS)]) == INDEX_COLUMNS
    back = read_segment(index.iloc[1]["path"], index.iloc[1])
    np.testing.assert_array_equal(back.xy, segs[1].xy)
    assert back.ts == 0.001 and back.role == "test" and np.isnan(back.novel_line_hz)
    assert train_segment(index).segment_id == "seg0"
    np.testing.assert_allclose(back.t, np.arange(10) * 0.001)


def test_index_needs_exactly_one_training_segment(tmp_path):
    rows = [_seg(1).index_row("segments/seg1.npz"), _seg(2).index_row("segments/seg2.npz")]
    with pytest.raises(DataError, match="exactly one segment with role 'train'"):
        write_index(tmp_path, rows)
    assert not (tmp_path / "index.csv").exists()


def test_bad_index_and_segment_files(tmp_path):
    pd.DataFrame({"segment_id": ["a"]}).to_csv(tmp_path / "index.csv", index=False)
    with pytest.raises(DataError, match="index.csv: index lacks column"):
        read_index(tmp_path / "index.csv")
    with pytest.raises(DataError, match="not found"):
        read_index(tmp_path / "missing.csv")
    (tmp_path / "x.npz").write_bytes(b"garbage")
    with pytest.raises(DataError, match="x.npz: not a segment file"):
        read_segment(tmp_path / "x.npz")
