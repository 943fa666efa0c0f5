"""Checkpoints reload to an identical model; bad files raise CheckpointError naming the file."""

import pickle

import numpy as np
import pytest
import torch

from predictive_pointing.errors import CheckpointError
from predictive_pointing.model.checkpoint import load_checkpoint, save_checkpoint
from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig

torch.set_num_threads(1)
TINY = dict(window=200, patch=20, d_model=16, hidden=(32, 16))


def _saved(tmp_path):
    torch.manual_seed(0)
    m = PatchMLP(PatchMLPConfig(**TINY))
    s = MinMaxScaler([0.0, -1.0], [2.0, 3.0])
    path = tmp_path / "m.pt"
    save_checkpoint(path, m, s, 2.44e-4, extra={"best_epoch": 3})
    return m, s, path


def test_reload_identical(tmp_path):
    m, s, path = _saved(tmp_path)
    m2, s2, meta = load_checkpoint(path)
    x = torch.rand(5, 2, 200)
    with torch.no_grad():
        assert torch.equal(m.eval()(x), m2(x))
    assert m2.cfg == m.cfg
    np.testing.assert_array_equal(s2.hi, s.hi)
    assert meta["ts"] == 2.44e-4 and meta["best_epoch"] == 3 and meta["version"] == 1


def test_extra_cannot_override_core(tmp_path):
    m, s, _ = _saved(tmp_path)
    with pytest.raises(ValueError):
        save_checkpoint(tmp_path / "x.pt", m, s, 1.0, extra={"config": {}})


def test_corrupted(tmp_path):
    _, _, path = _saved(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="m.pt"):
        load_checkpoint(path)
    path.write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="corrupted"):
        load_checkpoint(path)


def test_missing(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "none.pt")


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_foreign(tmp_path):
    p = tmp_path / "f.pt"
    torch.save({"weights": torch.zeros(3)}, p)
    with pytest.raises(CheckpointError, match="not a predictive-pointing"):
        load_checkpoint(p)
    torch.save([1, 2, 3], p)
    with pytest.raises(CheckpointError, match="f.pt"):
        load_checkpoint(p)
    # a pickle with arbitrary objects is refused by weights_only loading
    p.write_bytes(pickle.dumps({"format": object()}))
    with pytest.raises(CheckpointError):
        load_checkpoint(p)


def test_unknown_version(tmp_path):
    _, _, path = _saved(tmp_path)
    obj = torch.load(path, weights_only=True)
    obj["version"] = 99
    torch.save(obj, path)
    with pytest.raises(CheckpointError, match="version 99"):
        load_checkpoint(path)


def test_state_dict_mismatch(tmp_path):
    _, _, path = _saved(tmp_path)
    obj = torch.load(path, weights_only=True)
    obj["config"]["d_model"] = 8
    torch.save(obj, path)
    with pytest.raises(CheckpointError, match="does not match"):
        load_checkpoint(path)
