"""Fast batch inference (FFT overlap-save) equals the model applied to every window."""

import numpy as np
import pytest
import torch

from predictive_pointing.model import PatchMLP
from predictive_pointing.model.fast_infer import FastBatchPredictor, predict_windows_fast

torch.set_num_threads(1)

SMALL = dict(window=40, patch=8, d_model=12, hidden=(24, 10), horizon=3)


def direct(model, scaled):
    """Reference: model(x) on every unfolded window (float64 copy of the model)."""
    m64 = PatchMLP(model.cfg).double()
    m64.load_state_dict({k: v.double() for k, v in model.state_dict().items()})
    x = torch.from_numpy(np.asarray(scaled, dtype=np.float64)).unfold(1, model.cfg.window, 1).permute(1, 0, 2)
    with torch.no_grad():
        return m64(x).T.numpy()


def series(n, seed=0):
    rng = np.random.default_rng(seed)
    s = np.cumsum(rng.standard_normal((2, n)), axis=1)
    s = (s - s.min(axis=1, keepdims=True)) / np.ptp(s, axis=1, keepdims=True)
    return s.astype(np.float32)


def close(a, b):
    scale = max(1.0, float(np.abs(b).max()))
    np.testing.assert_allclose(a, b, rtol=0, atol=2e-5 * scale)


@pytest.mark.parametrize("n, block", [(40, None), (41, 7), (300, None), (301, 16), (517, 100), (1000, 1)])
def test_small_model_equals_direct(n, block):
    torch.manual_seed(1)
    model = PatchMLP(**SMALL)
    s = series(n)
    out = predict_windows_fast(model, s, block=block)
    assert out.shape == (2, n - SMALL["window"] + 1)
    assert out.dtype == np.float32
    close(out, direct(model, s))


def test_series_shorter_than_window_is_empty():
    model = PatchMLP(**SMALL)
    assert predict_windows_fast(model, series(39)).shape == (2, 0)


def test_paper_model_equals_direct_and_plain():
    torch.manual_seed(0)
    model = PatchMLP()  # 2000 taps, 512 filters
    s = series(2600, seed=3)
    ref = direct(model, s)
    close(predict_windows_fast(model, s), ref)  # one block (short series)
    close(predict_windows_fast(model, s, block=150), ref)  # 601 windows = 4 blocks + a partial one
    try:
        from predictive_pointing.model.infer import predict_windows_plain
    except ImportError:  # pragma: no cover - plain path written by another developer
        return
    close(predict_windows_fast(model, s, block=256), predict_windows_plain(model, s))


def test_predictor_reusable_and_leaves_model_mode():
    torch.manual_seed(2)
    model = PatchMLP(**SMALL)
    model.train()
    fp = FastBatchPredictor(model, block=50)
    a, b = series(200, 1), series(333, 2)
    close(fp(a), direct(model, a))
    close(fp(b), direct(model, b))
    assert model.training
    with pytest.raises(ValueError):
        fp(np.zeros((3, 100), np.float32))
