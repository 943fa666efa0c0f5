"""Spectral views of a jitter series: Welch PSD, cumulative RMS, Allan deviation, FFT.

All take one series ``(n,)`` or both axes ``(2, n)`` (computed along the last axis) and
the sample period ``ts`` in seconds (taken from the data, never assumed).
"""

from __future__ import annotations

import numpy as np

from .errors import DataError


def _series(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim not in (1, 2) or x.shape[-1] < 2:
        raise DataError(f"expected a series of shape (n,) or (2, n) with n >= 2, got {x.shape}")
    return x


def welch_psd(x, ts: float, nperseg: int = 8192, fmax: float | None = 300.0):
    """One-sided Welch power spectral density in units²/Hz, up to ``fmax`` Hz.

    ``scipy.signal.welch`` with a Hann window, 50 % overlap, each segment's mean removed
    (``detrend="constant"``); ``nperseg`` is capped at the series length. ``fmax=None``
    keeps everything up to Nyquist. Returns ``(f, psd)``.
    """
    from scipy.signal import welch

    x = _series(x)
    n = min(int(nperseg), x.shape[-1])
    f, p = welch(x, fs=1.0 / ts, nperseg=n, detrend="constant", scaling="density", axis=-1)
    if fmax is not None:
        keep = f <= fmax
        f, p = f[keep], p[..., keep]
    return f, p


def cumulative_rms(f, psd):
    """RMS contributed by frequencies up to each ``f``: ``sqrt(cumulative ∫ psd df)``.

    Trapezoidal integration from the first frequency; with the full band (``fmax=None``)
    the last value is the series' RMS about its mean (Parseval). Returns ``(f, crms)``.
    """
    from scipy.integrate import cumulative_trapezoid

    f = np.asarray(f, dtype=np.float64)
    psd = np.asarray(psd, dtype=np.float64)
    return f, np.sqrt(cumulative_trapezoid(psd, f, axis=-1, initial=0.0))


def allan_deviation(x, ts: float, taus=None):
    """Overlapping Allan deviation of the position series, treated as "frequency" data.

    For averaging factor ``m`` (``tau = m ts``) with ``X = ts * cumsum(x)``:
    ``avar(tau) = sum_i (X[i+2m] - 2 X[i+m] + X[i])² / (2 tau² (N - 2m + 1))``, i.e. half
    the mean square difference of consecutive, overlapping ``tau``-averages of ``x``. For
    white noise of standard deviation ``s`` it equals ``s / sqrt(m)`` (slope -1/2).
    ``taus`` (seconds) default to about 40 log-spaced values from ``ts`` to a quarter of
    the record; each is rounded to a whole number of samples (duplicates dropped) and
    the returned ``taus`` are the ones used. Returns ``(taus, adev)``.
    """
    x = _series(x)
    n = x.shape[-1]
    m_max = (n - 1) // 2
    if taus is None:
        m = np.unique(np.round(np.logspace(0, np.log10(max(1.0, n / 4)), 40)).astype(np.int64))
    else:
        m = np.unique(np.round(np.asarray(taus, dtype=np.float64) / ts).astype(np.int64))
    m = m[(m >= 1) & (m <= m_max)]
    if m.size == 0:
        raise DataError(f"allan_deviation: no averaging time fits a series of {n} samples")
    phase = np.concatenate([np.zeros(x.shape[:-1] + (1,)), np.cumsum(x - x.mean(axis=-1, keepdims=True), axis=-1)],
                           axis=-1) * ts
    adev = np.empty(x.shape[:-1] + (m.size,))
    for k, mk in enumerate(m):
        d = phase[..., 2 * mk:] - 2.0 * phase[..., mk:-mk] + phase[..., : -2 * mk]
        adev[..., k] = np.sqrt(np.mean(d * d, axis=-1) / (2.0 * (mk * ts) ** 2))
    return m * ts, adev


def fft_amplitude(x, ts: float, fmax: float | None = None):
    """Single-sided FFT amplitude spectrum (the paper's FFT comparison of segments).

    Mean removed, rectangular window, scaled so that a sine of amplitude ``A`` on a bin
    reads ``A`` (``2 |X| / n``; the DC bin ``|X| / n``). Returns ``(f, amplitude)``.
    """
    x = _series(x)
    n = x.shape[-1]
    spec = np.abs(np.fft.rfft(x - x.mean(axis=-1, keepdims=True), axis=-1)) * (2.0 / n)
    spec[..., 0] /= 2.0
    if n % 2 == 0:
        spec[..., -1] /= 2.0
    f = np.fft.rfftfreq(n, d=ts)
    if fmax is not None:
        keep = f <= fmax
        f, spec = f[keep], spec[..., keep]
    return f, spec
