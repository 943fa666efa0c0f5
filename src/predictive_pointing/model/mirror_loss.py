"""The residual ``d - G u`` as a differentiable causal convolution (torch), for control-aware training.

Every controller here is LTI downstream of the learned model: the mirror ``G`` itself (a
feedforward command ``u``), or the PID-mirror loop ``T = C G / (1 + C G)`` (a forecast used
as the PID reference). Either way the mirror position is a causal convolution of the
model's output with the discrete system's impulse response ``g``; it is computed here by
FFT in torch, so the loss ``mean (d - g * u)^2`` back-propagates into the model.

Truncation: ``g`` is cut after the last sample with ``|g[k]| >= tol * max|g|`` (``tol =
1e-6`` by default; 131 samples for the paper's mirror at Ts = 0.244 ms, 221 for its tuned
PID loop). The system must be stable.

Initial condition. :meth:`CausalResponse.valid` needs no assumption: it returns only the
outputs whose whole (truncated) history lies inside the input, which is how the trainer
uses it (every chunk carries ``T = len(g) - 1`` extra leading commands).
:meth:`CausalResponse.full` returns every output, either from rest (``u`` zero before its
first sample) or in steady state on ``u[0]`` (``u`` constant at ``u[0]`` forever before:
``y = dc u[0] + g * (u - u[0])`` from rest, the fluctuation about the first value), which
is what ``control.feedforward.mirror_filter`` (``lfilter`` with the steady ``zi``) computes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..errors import ConfigError
from .fir import fft_size

#: default truncation: drop the impulse response once it stays below this fraction of its peak
DEFAULT_TOL = 1e-6


@dataclass
class ImpulseResponse:
    """Truncated impulse response ``g (T+1,)`` of a stable discrete SISO system, and its exact DC gain."""

    g: np.ndarray
    dc: float
    tol: float

    @property
    def length(self) -> int:
        return int(self.g.shape[0])


def impulse_response(sys, tol: float = DEFAULT_TOL, max_len: int = 1 << 20) -> ImpulseResponse:
    """Impulse response of ``sys`` (a discrete ``control.TransferFunction``), truncated at ``tol`` of its peak."""
    from scipy.signal import lfilter

    from ..control.closed_loop import tf_coefficients

    if not 0 < tol < 1:
        raise ConfigError(f"control_learning.response_tol: expected in (0, 1), got {tol}")
    b, a = tf_coefficients(sys)
    poles = np.roots(a) if a.size > 1 else np.zeros(0)
    r = float(np.max(np.abs(poles))) if poles.size else 0.0
    if r >= 1.0:
        raise ConfigError(f"impulse_response: system is not stable (pole radius {r:.6f} >= 1)")
    # long enough that the slowest mode has decayed far below tol (plus the FIR part)
    n = a.size + b.size + (int(np.ceil(2 * np.log(tol) / np.log(r))) if r > 0 else 0) + 16
    n = min(n, max_len)
    imp = np.zeros(n)
    imp[0] = 1.0
    g = lfilter(b, a, imp)
    peak = float(np.max(np.abs(g)))
    if peak == 0.0:
        raise ConfigError("impulse_response: the system's impulse response is zero")
    last = int(np.nonzero(np.abs(g) >= tol * peak)[0][-1])
    dc = float(np.sum(b) / np.sum(a))
    return ImpulseResponse(g=g[: last + 1].copy(), dc=dc, tol=float(tol))


class CausalResponse:
    """One or several (``R``) truncated impulse responses, applied to torch series by FFT.

    ``responses``: an :class:`ImpulseResponse` or a list of them (e.g. drawn mirrors); they
    are zero-padded to the longest. Outputs have a leading ``R`` axis when a list was given.
    """

    def __init__(self, responses, dtype=torch.float32):
        self.stacked = isinstance(responses, (list, tuple))
        items = list(responses) if self.stacked else [responses]
        if not items:
            raise ConfigError("CausalResponse: no impulse response given")
        n = max(r.length for r in items)
        g = np.zeros((len(items), n))
        for i, r in enumerate(items):
            g[i, : r.length] = r.g
        self.g = torch.from_numpy(g).to(dtype)  # (R, T+1)
        self.dc = torch.tensor([r.dc for r in items], dtype=dtype)  # (R,)
        self.taps = n
        self._spectra: dict[int, torch.Tensor] = {}

    @property
    def history(self) -> int:
        """``T``: leading input samples :meth:`valid` consumes (outputs lost at the start)."""
        return self.taps - 1

    def to(self, dtype) -> "CausalResponse":
        self.g, self.dc, self._spectra = self.g.to(dtype), self.dc.to(dtype), {}
        return self

    def _spectrum(self, nfft: int, dtype) -> torch.Tensor:
        key = (nfft, dtype)
        if key not in self._spectra:
            self._spectra[key] = torch.fft.rfft(self.g.to(dtype), n=nfft)  # (R, F)
        return self._spectra[key]

    def _conv(self, u: torch.Tensor, nfft: int) -> torch.Tensor:
        gf = self._spectrum(nfft, u.dtype)  # (R, F)
        uf = torch.fft.rfft(u, n=nfft)  # (..., F)
        shape = (gf.shape[0],) + (1,) * (u.dim() - 1) + (gf.shape[-1],)
        y = torch.fft.irfft(gf.reshape(shape) * uf.unsqueeze(0), n=nfft)  # (R, ..., nfft)
        return y if self.stacked else y[0]

    def valid(self, u: torch.Tensor) -> torch.Tensor:
        """``y[t] = sum_i g[i] u[t + T - i]`` for ``t = 0 .. n-T-1``: outputs at samples ``T .. n-1`` of ``u (..., n)``."""
        n = u.shape[-1]
        if n <= self.history:
            raise ValueError(f"series of {n} samples is not longer than the response history {self.history}")
        # circular wrap-around only touches outputs t < T, which are dropped
        return self._conv(u, fft_size(n))[..., self.history : n]

    def full(self, u: torch.Tensor, initial: str = "steady") -> torch.Tensor:
        """Every output ``(..., n)``, from rest or in steady state on ``u[..., 0]`` (see the module docstring)."""
        n = u.shape[-1]
        nfft = fft_size(n + self.history)
        if initial == "rest":
            return self._conv(u, nfft)[..., :n]
        if initial != "steady":
            raise ValueError(f"initial: expected 'steady' or 'rest', got {initial!r}")
        u0 = u[..., :1]
        y = self._conv(u - u0, nfft)[..., :n]
        dc = self.dc.reshape((-1,) + (1,) * u.dim()) if self.stacked else self.dc[0]
        return y + dc * u0


def residual_power(target: torch.Tensor, u: torch.Tensor, response: CausalResponse, offset=None) -> torch.Tensor:
    """Mean of ``(target - g * u)^2`` over the valid outputs (and every response, every axis).

    ``u (C, W + T)`` are the commands for samples ``k0 - T .. k0 + W - 1``, ``target (C, W)``
    the signal at ``k0 .. k0 + W - 1``. ``offset (C,)`` (or ``(R, C)``) is added to the
    mirror output: in min-max scaled units a system with DC gain ``dc`` maps a scaled
    command to ``g * u + lo (dc - 1) / span`` (zero for the mirror and the PID loop,
    ``dc = 1``).
    """
    y = response.valid(u)  # ([R,] C, W)
    if offset is not None:
        y = y + offset[..., None]
    return torch.mean((target - y) ** 2)


def scaled_offset(response: CausalResponse, lo: np.ndarray, hi: np.ndarray) -> torch.Tensor:
    """``lo (dc - 1) / span`` per response and axis: the term a scaled command misses when ``dc != 1``."""
    lo = torch.as_tensor(np.asarray(lo, dtype=float), dtype=response.g.dtype)
    span = torch.as_tensor(np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float), dtype=response.g.dtype)
    off = (response.dc[:, None] - 1.0) * lo[None, :] / span[None, :]  # (R, C)
    return off if response.stacked else off[0]
