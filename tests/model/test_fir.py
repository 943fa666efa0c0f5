"""The FIR-bank form of the front end is exact; FFT correlation equals direct sliding windows."""

import numpy as np
import torch

from predictive_pointing.model import fir
from predictive_pointing.model.patch_mlp import PatchMLP, PatchMLPConfig
from predictive_pointing.model.train import correlate_valid as train_correlate

torch.set_num_threads(1)
TINY = dict(window=200, patch=20, d_model=16, hidden=(32, 16))


def _model():
    torch.manual_seed(1)
    return PatchMLP(PatchMLPConfig(**TINY)).double()


def test_effective_filters_reproduce_first_preactivation():
    m = _model()
    x = torch.rand(4, 2, 200, dtype=torch.float64)
    direct = m.mlp[0](m.embed(m.patches(x)).flatten(1))  # (4, H1)
    a, b = fir.effective_filters(m)
    assert a.shape == (32, 2, 200)
    via_fir = torch.einsum("ocn,bcn->bo", a, x) + b
    torch.testing.assert_close(via_fir, direct, rtol=1e-12, atol=1e-12)


def test_correlate_valid_equals_sliding_windows():
    m = _model()
    a, _ = fir.effective_filters(m)
    series = torch.rand(2, 260, dtype=torch.float64)
    nfft = fir.fft_size(260)
    assert nfft >= 260
    got = fir.correlate_valid(series, fir.filters_rfft(a, nfft), 200, nfft)  # (32, 61)
    windows = series.unfold(1, 200, 1)  # (2, 61, 200)
    want = torch.einsum("ocn,ctn->ot", a, windows)
    assert got.shape == (32, 61)
    torch.testing.assert_close(got, want, rtol=1e-10, atol=1e-10)
    # the trainer's faster channel sum gives the same numbers
    torch.testing.assert_close(train_correlate(series, fir.filters_rfft(a, nfft), 200, nfft), want, rtol=1e-10, atol=1e-10)


def test_fft_size_is_smooth_and_large_enough():
    for n in (1, 7, 97, 2000, 4047):
        s = fir.fft_size(n)
        assert s >= n
        k = s
        for p in (2, 3, 5):
            while k % p == 0:
                k //= p
        assert k == 1
