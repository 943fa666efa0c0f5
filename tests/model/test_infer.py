"""Plain batch path: equals per-window model calls, independent of the block size."""

import numpy as np
import torch

from predictive_pointing.model.infer import predict_windows_plain
from predictive_pointing.model.patch_mlp import PatchMLP, PatchMLPConfig

torch.set_num_threads(1)
TINY = dict(window=200, patch=20, d_model=16, hidden=(32, 16))


def test_equals_per_window_calls():
    torch.manual_seed(0)
    m = PatchMLP(PatchMLPConfig(**TINY)).eval()
    s = np.random.default_rng(0).random((2, 250)).astype(np.float32)
    got = predict_windows_plain(m, s, batch=7)
    assert got.shape == (2, 51)
    with torch.no_grad():
        for j in (0, 1, 25, 50):
            want = m(torch.from_numpy(s[None, :, j : j + 200])).numpy()[0]
            np.testing.assert_allclose(got[:, j], want, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(predict_windows_plain(m, s, batch=4096), got, rtol=1e-5, atol=1e-6)


def test_short_series_gives_empty():
    m = PatchMLP(PatchMLPConfig(**TINY))
    assert predict_windows_plain(m, np.zeros((2, 150), np.float32)).shape == (2, 0)
