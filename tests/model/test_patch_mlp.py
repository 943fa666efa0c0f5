"""PatchMLP: paper parameter count, shapes, patch layout, scaler round trip."""

import numpy as np
import pytest
import torch

from predictive_pointing.errors import ConfigError
from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig

torch.set_num_threads(1)
TINY = dict(window=200, patch=20, d_model=16, hidden=(32, 16))


def test_paper_parameter_count():
    assert PatchMLP(PatchMLPConfig()).n_parameters() == 2_739_330


def test_forward_shape():
    torch.manual_seed(0)
    m = PatchMLP(PatchMLPConfig(**TINY))
    assert m(torch.rand(3, 2, 200)).shape == (3, 2)
    with pytest.raises(ValueError):
        m(torch.rand(3, 2, 199))


def test_patch_layout_x_then_y():
    m = PatchMLP(PatchMLPConfig(**TINY))
    x = torch.arange(400.0).reshape(1, 2, 200)
    p = m.patches(x)  # (1, 10, 40)
    assert p.shape == (1, 10, 40)
    assert torch.equal(p[0, 1, :20], x[0, 0, 20:40]) and torch.equal(p[0, 1, 20:], x[0, 1, 20:40])


def test_config_roundtrip_and_errors():
    cfg = PatchMLPConfig(**TINY)
    assert PatchMLPConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError):
        PatchMLPConfig(window=210, patch=20)
    with pytest.raises(ConfigError):
        PatchMLPConfig.from_dict({"nope": 1})


def test_scaler_round_trip():
    rng = np.random.default_rng(0)
    xy = rng.normal(5.0, 3.0, (2, 500))
    s = MinMaxScaler.fit(xy)
    z = s.transform(xy)
    assert np.allclose(z.min(axis=1), 0) and np.allclose(z.max(axis=1), 1)
    np.testing.assert_allclose(s.inverse(z), xy, rtol=0, atol=1e-12)
    s2 = MinMaxScaler.from_dict(s.to_dict())
    np.testing.assert_array_equal(s2.lo, s.lo)
