"""The Patch-MLP's front end as an exact bank of FIR filters, and FFT convolution with it.

There is no non-linearity between the patch embedding and the first hidden layer, so the
first pre-activation is one linear map of the window:

    h1[o] = sum_c sum_n A[o, c, n] * window[c, n] + b[o]

with ``A`` of shape ``(H1, C, N)`` (512 x 2 x 2000 for the paper). For every window of a
series at once this is a cross-correlation, computed here by FFT. Both functions are
differentiable torch code, used for fast training, fast batch inference and streaming.
"""

from __future__ import annotations

import torch

from .patch_mlp import PatchMLP


def effective_filters(model: PatchMLP) -> tuple[torch.Tensor, torch.Tensor]:
    """Collapse embedding + first Linear into ``A (H1, C, N)`` and ``b (H1,)`` (differentiable)."""
    cfg = model.cfg
    first = model.mlp[0]
    h1 = first.out_features
    m, d, c, p = cfg.n_patches, cfg.d_model, cfg.channels, cfg.patch
    w1 = first.weight.reshape(h1, m, d)  # (H1, M, d): block i multiplies patch i's embedding
    a = torch.einsum("omd,dq->omq", w1, model.embed.weight)  # (H1, M, C*P)
    a = a.reshape(h1, m, c, p).permute(0, 2, 1, 3).reshape(h1, c, m * p)  # (H1, C, N)
    b = first.bias + w1.sum(dim=1) @ model.embed.bias  # (H1,)
    return a, b


def fft_size(n: int) -> int:
    """Smallest 2^a 3^b 5^c >= n (fast sizes for pocketfft)."""
    best = 1 << (n - 1).bit_length()
    f5 = 1
    while f5 < best:
        f3 = f5
        while f3 < best:
            f2 = f3
            while f2 < n:
                f2 *= 2
            best = min(best, f2)
            f3 *= 3
        f5 *= 5
    return best


def filters_rfft(a: torch.Tensor, nfft: int) -> torch.Tensor:
    """Conjugated spectra of the filters, ``(H1, C, nfft//2+1)``, ready for :func:`correlate_valid`."""
    return torch.fft.rfft(a, n=nfft).conj()


def correlate_valid(series: torch.Tensor, a_conj_f: torch.Tensor, n_taps: int, nfft: int) -> torch.Tensor:
    """Pre-activations of every full window of ``series``.

    Parameters
    ----------
    series : tensor (C, L) or (B, C, L), with L <= nfft
    a_conj_f : tensor (H1, C, F) from :func:`filters_rfft` with the same ``nfft``
    n_taps : int, the window length N

    Returns
    -------
    tensor (H1, L - N + 1) or (B, H1, L - N + 1): column t is sum_c sum_n A[:, c, n] series[c, t + n].
    """
    length = series.shape[-1]
    if length > nfft:
        raise ValueError(f"series length {length} exceeds nfft {nfft}")
    s_f = torch.fft.rfft(series, n=nfft)  # (..., C, F)
    prod = torch.einsum("...cf,ocf->...of", s_f, a_conj_f)
    out = torch.fft.irfft(prod, n=nfft)
    return out[..., : length - n_taps + 1]
