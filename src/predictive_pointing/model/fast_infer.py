"""Fast exact batch inference: the FIR front end of every window at once by FFT overlap-save.

The Patch-MLP has no non-linearity between its patch embedding and its first hidden
layer, so the first pre-activation of the window starting at ``j`` is

    h1[:, j] = sum_c sum_n A[:, c, n] * series[c, j + n] + b        (A: H1 x C x N)

(:func:`fir.effective_filters`). For all windows of a series that is a cross-correlation
of the series with a bank of ``H1`` two-channel FIR filters: computed here block by
block by FFT overlap-save (``nfft`` points, ``nfft - N + 1`` windows per block), then
bias, ReLU and the remaining layers ``model.mlp[2:]`` on the ``(block, H1)`` activations.

Cost per window: about ``H1 (5 log2 nfft + 8) nfft / (nfft - N + 1)`` flops for the
front end instead of the ``2 M d (2P + H1)`` of the plain path (some 150x fewer for the
paper's model), and memory stays bounded by one block: for ``nfft = 16384`` and the
paper's sizes about 70 MB of filter spectra and ~100 MB of temporaries, whatever the
series length.

The result means exactly what :func:`infer.predict_windows_plain` returns (column ``j``
is the output for the window ``scaled[:, j:j+N]``) and equals it within float32 rounding.

Dead units are not computed (:func:`live_units`): a hidden unit whose weights into every live
unit of the next layer (or the output) are exactly zero adds exactly zero to the output, for
finite activations. The least-squares warm start (``model.init: linear`` with ``epochs: 0``,
the default) keeps 4 of 512 first-layer and 4 of 128 second-layer units (the ``+-f`` carriers
of :func:`patch_mlp.init_linear_forecast`), which makes the forecast of a minute 30-37x cheaper
with the same numbers to the bit: each live unit's sum is two exact ``+-1`` products and zeros,
and each filter's FFT is its own row (``tests/model/test_fast_infer.py``). A trained model
has no exact zeros to drop and runs as before.
"""

from __future__ import annotations

import numpy as np
import torch

from . import fir
from .patch_mlp import PatchMLP

#: default FFT size: 16384 points -> 14385 windows per block for N = 2000
DEFAULT_NFFT = 16384


def block_nfft(n_taps: int, block: int | None = None, max_length: int | None = None) -> int:
    """FFT size of a :class:`FastBatchPredictor`: ``block`` windows per block, else
    :data:`DEFAULT_NFFT` (or the smallest fast size that holds a series of ``max_length``)."""
    if block is not None:
        if int(block) < 1:
            raise ValueError(f"block must be >= 1, got {block}")
        return int(fir.fft_size(int(block) + n_taps - 1))
    nfft = max(DEFAULT_NFFT, fir.fft_size(n_taps))
    if max_length is not None and max_length < nfft:
        nfft = fir.fft_size(max(int(max_length), n_taps))
    return int(nfft)


class FastBatchPredictor:
    """Precomputed filter spectra of one model for repeated :meth:`__call__` on series.

    ``block`` is the number of windows per FFT block (``nfft = fft_size(block + N - 1)``);
    by default ``nfft = 16384`` (or the smallest fast size that holds a shorter series).
    The model must not change after construction (the filters are a snapshot).
    """

    #: filters per group in the frequency-domain product (a group's spectra: ~2 MB)
    ROWS = 32

    def __init__(self, model: PatchMLP, block: int | None = None, max_length: int | None = None):
        cfg = model.cfg
        self.model = model
        self.n_taps = cfg.window
        self.channels = cfg.channels
        param = next(model.parameters())
        self.device = param.device
        self.dtype = param.dtype
        self.nfft = block_nfft(self.n_taps, block, max_length)
        self.block = self.nfft - self.n_taps + 1  # windows per FFT block
        with torch.no_grad():
            a, b = fir.effective_filters(model)  # (H1, C, N), (H1,)
            live = live_units(model)
            self.units = live[0]  # the first layer's units computed (all but the dead ones)
            # (C, H1', F): per channel, each live filter's conjugated spectrum contiguous
            self.a_conj_f = fir.filters_rfft(a.detach()[live[0]], self.nfft).transpose(0, 1).contiguous()
            self.bias = b.detach()[live[0]].clone()  # (H1',)
            self.tail = live_tail(model, live)  # layers after the first Linear + ReLU, live units only

    def __call__(self, scaled: np.ndarray) -> np.ndarray:
        """Model output for every full window of ``scaled (C, n)`` -> ``(C, n - N + 1)``."""
        scaled = np.asarray(scaled)
        if scaled.ndim != 2 or scaled.shape[0] != self.channels:
            raise ValueError(f"expected a ({self.channels}, n) series, got shape {scaled.shape}")
        np_dtype = torch.empty((), dtype=self.dtype).numpy().dtype
        n = scaled.shape[1]
        n_win = n - self.n_taps + 1
        if n_win <= 0:
            return np.zeros((self.channels, 0), dtype=np_dtype)
        series = torch.from_numpy(np.ascontiguousarray(scaled, dtype=np_dtype)).to(self.device)
        out = np.empty((self.channels, n_win), dtype=np_dtype)
        model = self.model
        was_training = model.training
        model.eval()
        try:
            with torch.no_grad():
                for j0 in range(0, n_win, self.block):
                    j1 = min(j0 + self.block, n_win)
                    piece = series[:, j0 : j1 + self.n_taps - 1]  # (C, j1 - j0 + N - 1) <= nfft
                    h = self._front_end(piece)  # (H1, j1 - j0)
                    h = torch.relu_(h.add_(self.bias[:, None])).T  # (W, H1)
                    out[:, j0:j1] = self.tail(h).T.cpu().numpy()
        finally:
            model.train(was_training)
        return out

    def _front_end(self, piece: torch.Tensor) -> torch.Tensor:
        """Pre-activations (without bias) of every full window of ``piece (C, L)``, L <= nfft."""
        length = piece.shape[-1]
        n_out = length - self.n_taps + 1
        s_f = torch.fft.rfft(piece, n=self.nfft)  # (C, F)
        h1 = self.a_conj_f.shape[1]
        h = torch.empty((h1, n_out), dtype=piece.dtype, device=piece.device)
        # filters in groups of ROWS: product and inverse FFT of one group stay in cache;
        # the channel sum as broadcast products is cheaper than a batched einsum
        for g0 in range(0, h1, self.ROWS):
            g1 = min(g0 + self.ROWS, h1)
            prod = self.a_conj_f[0, g0:g1] * s_f[0]
            for c in range(1, self.channels):
                prod.addcmul_(self.a_conj_f[c, g0:g1], s_f[c])
            h[g0:g1] = torch.fft.irfft(prod, n=self.nfft)[:, :n_out]
        return h


def live_units(model: PatchMLP) -> list[torch.Tensor]:
    """Per hidden layer of ``model.mlp`` (its Linear layers but the last), the units that reach the output.

    Backwards from the output (every output is live): a unit is live if its weight into some
    live unit of the next layer is not exactly zero. At least one unit stays per layer (a layer
    with none would leave nothing to compute; the one kept adds exactly zero). Where ``model.mlp``
    holds anything but Linear and ReLU layers (a layer that mixes units), every unit is live.
    Returns index tensors, the first layer's first.
    """
    linears = [layer for layer in model.mlp if isinstance(layer, torch.nn.Linear)]
    if any(not isinstance(layer, (torch.nn.Linear, torch.nn.ReLU)) for layer in model.mlp):
        return [torch.arange(layer.out_features) for layer in linears[:-1]]
    live = [torch.arange(linears[-1].out_features)]
    for layer in linears[:0:-1]:  # last to second: their inputs are the hidden units
        w = layer.weight.detach()[live[0]]  # (live outputs, inputs)
        units = torch.nonzero((w != 0).any(dim=0)).flatten()
        live.insert(0, units if units.numel() else torch.zeros(1, dtype=torch.long))
    return live[:-1]


def live_tail(model: PatchMLP, live: list[torch.Tensor]) -> torch.nn.Sequential:
    """``model.mlp[2:]`` restricted to the live units (:func:`live_units`): new layers holding the
    model's weights of those units, its own layers where every unit is live (nothing to leave out).

    The new Linear layers are made without initialisation (``skip_init``: torch's random generator
    is not advanced) and their own ReLU modules, so the model is left as it was."""
    tail = list(model.mlp[2:])
    linears = [layer for layer in model.mlp if isinstance(layer, torch.nn.Linear)]
    if all(len(units) == layer.out_features for units, layer in zip(live, linears)):
        return torch.nn.Sequential(*tail)
    layers, k, rows = [], 0, live[1:] + [None]
    cols = live[0]
    with torch.no_grad():
        for layer in tail:
            if isinstance(layer, torch.nn.Linear):
                keep = rows[k] if rows[k] is not None else torch.arange(layer.out_features)
                small = torch.nn.utils.skip_init(torch.nn.Linear, len(cols), len(keep), bias=layer.bias is not None,
                                                 dtype=layer.weight.dtype, device=layer.weight.device)
                small.weight.copy_(layer.weight.detach()[keep][:, cols])
                if layer.bias is not None:
                    small.bias.copy_(layer.bias.detach()[keep])
                small.requires_grad_(False)
                layers.append(small)
                cols, k = keep, k + 1
            else:  # ReLU (live_units prunes nothing otherwise)
                layers.append(torch.nn.ReLU())
    return torch.nn.Sequential(*layers)


def predict_windows_fast(model: PatchMLP, scaled: np.ndarray, block: int | None = None) -> np.ndarray:
    """Model output for every full window of ``scaled (C, n)``, by FFT overlap-save.

    Same meaning as :func:`predict_windows_plain`: returns ``(C, n - N + 1)`` where column
    ``j`` is the output for ``scaled[:, j:j+N]`` (the scaled forecast of sample
    ``j + N - 1 + horizon``); empty ``(C, 0)`` when ``n < N``. ``block`` = windows per
    FFT block (default: ``nfft = 16384``).
    """
    scaled = np.asarray(scaled)
    n = scaled.shape[-1] if scaled.ndim == 2 else None
    return FastBatchPredictor(model, block=block, max_length=n)(scaled)
