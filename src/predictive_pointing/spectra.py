"""Spectral views of a jitter series: Welch PSD, cumulative RMS, Allan deviation, FFT.

All take one series ``(n,)`` or both axes ``(2, n)`` (computed along the last axis) and
the sample period ``ts`` in seconds (taken from the data, never assumed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import schema_default
from .errors import DataError


def _series(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim not in (1, 2) or x.shape[-1] < 2:
        raise DataError(f"expected a series of shape (n,) or (2, n) with n >= 2, got {x.shape}")
    return x


def welch_psd(x, ts: float, nperseg: int = schema_default("diagnostics.nperseg"),
              fmax: float | None = schema_default("diagnostics.fmax_hz")):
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
    the returned ``taus`` are the ones used. Returns ``(taus, adev)``; with confidence
    intervals: :func:`allan_deviation_ci`. Checked against ``allantools.oadev``
    (``data_type="freq"``) in the tests.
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


#: the 1-sigma confidence level (68.27 %), allantools' and Stable32's default
ONE_SIGMA = 0.6826894921370859
#: fewest ``tau``-averages for which the noise type is identified (allantools needs 30)
MIN_NOISE_ID_POINTS = 30


@dataclass(frozen=True)
class AllanDeviation:
    """Overlapping Allan deviation with its confidence interval (see :func:`allan_deviation_ci`).

    ``taus`` (m,) in seconds; ``adev``, ``lo``, ``hi``, ``edf`` and ``alpha`` have the
    input's leading shape plus (m,): ``lo <= adev <= hi`` is the ``ci`` confidence interval,
    ``edf`` the equivalent degrees of freedom behind it, ``alpha`` the power-law noise
    exponent used (``S_y(f) ~ f**alpha``; NaN where it could not be identified, too few
    averages or no power law, and the widest interval over alpha = -2..2 was taken). For a figure's error bars:
    ``yerr = [adev - lo, hi - adev]``.
    """

    taus: np.ndarray
    adev: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    edf: np.ndarray
    alpha: np.ndarray
    ci: float


def allan_deviation_ci(x, ts: float, taus=None, ci: float = ONE_SIGMA) -> AllanDeviation:
    """:func:`allan_deviation` with confidence intervals, as allantools / Stable32 make them.

    Per ``tau``: the noise type by lag-1 autocorrelation of the ``tau``-averages
    (``allantools.autocorr_noise_id``, Riley & Greenhall 2004), Greenhall's equivalent
    degrees of freedom of the overlapping estimator (``allantools.edf_greenhall``) and the
    chi-squared interval (``allantools.confidence_interval``, NIST SP 1065 eq. 45). Where
    fewer than :data:`MIN_NOISE_ID_POINTS` averages fit, or the identification gives no
    power law (alpha outside -2..2, as a strong line at that tau does), the smallest EDF
    over alpha = -2..2 is used (the widest interval). The intervals assume power-law
    noise; near a resonance of the beamline they are a guide.
    """
    import allantools

    x = _series(x)
    taus_used, adev = allan_deviation(x, ts, taus)
    rows = x.reshape(-1, x.shape[-1])
    flat = adev.reshape(rows.shape[0], -1)
    n = x.shape[-1]
    lo, hi, edf, alpha = (np.empty_like(flat) for _ in range(4))
    for r, row in enumerate(rows):
        for k, tau in enumerate(taus_used):
            m = int(round(tau / ts))
            a = np.nan
            if n // m >= MIN_NOISE_ID_POINTS:
                a = int(allantools.autocorr_noise_id(row, m, data_type="freq", dmin=0, dmax=2)[0])
                a = a if -2 <= a <= 2 else np.nan  # not power-law noise (a line): no type to assume
            edfs = [_edf(allantools, al, m, n + 1) for al in ((a,) if np.isfinite(a) else (-2, -1, 0, 1, 2))]
            edfs = [v for v in edfs if v is not None]
            if not edfs:  # pragma: no cover - every alpha has a case for m >= 1
                raise DataError(f"allan_deviation_ci: no equivalent degrees of freedom for tau = {tau:g} s")
            e = min(edfs)
            lo[r, k], hi[r, k] = allantools.confidence_interval(flat[r, k], e, ci)
            edf[r, k], alpha[r, k] = e, a
    shape = adev.shape
    return AllanDeviation(taus=taus_used, adev=adev, lo=lo.reshape(shape), hi=hi.reshape(shape),
                          edf=edf.reshape(shape), alpha=alpha.reshape(shape), ci=float(ci))


def _edf(allantools, alpha: int, m: int, n_phase: int) -> float | None:
    """Greenhall's EDF of the overlapping ADEV; ``None`` where allantools has no formula
    (white PM with fewer than three averages)."""
    try:
        return float(allantools.edf_greenhall(alpha=alpha, d=2, m=m, N=n_phase, overlapping=True, modified=False))
    except NotImplementedError:
        return None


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
