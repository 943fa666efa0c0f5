import json

import numpy as np
import pytest

from predictive_pointing.io import atomic_path, write_json, write_npz


def test_atomic_path_moves_on_success(tmp_path):
    target = tmp_path / "sub" / "out.txt"
    with atomic_path(target) as tmp:
        tmp.write_text("done")
        assert not target.exists()
    assert target.read_text() == "done"
    assert list(target.parent.iterdir()) == [target]


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert list(tmp_path.iterdir()) == [target]


def test_write_json_and_npz_round_trip(tmp_path):
    write_json(tmp_path / "a.json", {"x": np.float64(1.5), "v": np.arange(3)})
    assert json.loads((tmp_path / "a.json").read_text()) == {"x": 1.5, "v": [0, 1, 2]}
    write_npz(tmp_path / "b.npz", a=np.arange(4.0))
    with np.load(tmp_path / "b.npz") as z:
        np.testing.assert_array_equal(z["a"], np.arange(4.0))


def test_atomic_files_get_umask_permissions(tmp_path):
    import os
    import stat

    from predictive_pointing.io import _UMASK

    write_json(tmp_path / "p.json", {})
    assert stat.S_IMODE(os.stat(tmp_path / "p.json").st_mode) == 0o666 & ~_UMASK
