"""PatchMLP: paper parameter count, shapes, patch layout, scaler round trip."""

import numpy as np
import pytest
import torch

from predictive_pointing.errors import ConfigError
from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig, init_linear_forecast

from schema_defaults import assert_schema_defaults  # noqa: E402 (tests/helpers)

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


def _random_taps(cfg, n_taps, seed=0):
    rng = np.random.default_rng(seed)
    taps = np.zeros((cfg.channels, cfg.channels, cfg.window))
    taps[:, :, cfg.window - n_taps:] = 0.1 * rng.standard_normal((cfg.channels, cfg.channels, n_taps))
    return taps


@pytest.mark.parametrize("kw, n_taps", [(TINY, 8), (TINY, 30), ({}, 256)])
def test_init_linear_forecast_computes_the_linear_forecast(kw, n_taps):
    """Known answer: after the init the model IS the given FIR forecast, for any input."""
    torch.manual_seed(0)
    m = PatchMLP(PatchMLPConfig(**kw))
    n_params = m.n_parameters()
    taps, bias = _random_taps(m.cfg, n_taps), np.array([0.3, -0.2])
    init_linear_forecast(m, taps, bias)
    x = torch.rand(16, 2, m.cfg.window, generator=torch.Generator().manual_seed(1)) * 0.5 + 0.25
    want = np.einsum("ocn,bcn->bo", taps, x.double().numpy()) + bias
    with torch.no_grad():
        got = m(x).double().numpy()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)
    assert m.n_parameters() == n_params  # architecture unchanged
    # negative forecasts pass too (ReLU(f) - ReLU(-f) = f)
    with torch.no_grad():
        np.testing.assert_allclose(m(-x).double().numpy(), np.einsum("ocn,bcn->bo", taps, -x.double().numpy()) + bias,
                                   rtol=0, atol=1e-5)


def test_init_linear_forecast_keeps_other_units_random_but_silent():
    torch.manual_seed(0)
    m = PatchMLP(PatchMLPConfig(**TINY))
    w2_before = m.mlp[2].weight.detach().clone()
    init_linear_forecast(m, _random_taps(m.cfg, 8), np.zeros(2))
    out = m.mlp[-1].weight
    assert torch.count_nonzero(out) == 4 and torch.all(out[:, 4:] == 0)  # only the carriers reach the output
    assert torch.equal(m.mlp[2].weight[4:], w2_before[4:])  # other units keep their init
    assert torch.all(m.mlp[2].weight[:4, 4:] == 0)


def test_init_linear_forecast_errors():
    m = PatchMLP(PatchMLPConfig(**{**TINY, "hidden": (32, 3)}))
    with pytest.raises(ConfigError, match="hidden width"):
        init_linear_forecast(m, _random_taps(m.cfg, 8), np.zeros(2))
    m = PatchMLP(PatchMLPConfig(**TINY))  # d_model 16 < the 20 patch directions of a full-window filter
    with pytest.raises(ConfigError, match="d_model"):
        init_linear_forecast(m, _random_taps(m.cfg, 200), np.zeros(2))
    with pytest.raises(ValueError):
        init_linear_forecast(m, np.zeros((2, 2, 10)), np.zeros(2))
    with pytest.raises(ConfigError, match="model.init"):
        PatchMLPConfig(**TINY, init="zeros")


def test_config_defaults_are_the_schemas():
    """Every field but channels is model.<field> and defaults to the schema's default."""
    keys = {f: f"model.{f}" for f in PatchMLPConfig.__dataclass_fields__ if f != "channels"}
    assert_schema_defaults(PatchMLPConfig, keys, not_config={"channels"})
    assert PatchMLPConfig().channels == 2
