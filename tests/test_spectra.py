"""Spectra against known answers."""

import numpy as np
import pytest

from predictive_pointing import spectra
from predictive_pointing.metrics import rms

TS = 0.244e-3


def test_welch_finds_a_sine_and_respects_fmax():
    rng = np.random.default_rng(0)
    t = np.arange(100_000) * TS
    x = np.sin(2 * np.pi * 42.0 * t) + 0.1 * rng.normal(size=t.size)
    f, p = spectra.welch_psd(x, TS, nperseg=8192, fmax=300.0)
    assert f[-1] <= 300.0
    assert f[np.argmax(p)] == pytest.approx(42.0, abs=f[1] - f[0])
    # both axes at once
    f2, p2 = spectra.welch_psd(np.vstack([x, 2 * x]), TS, nperseg=8192, fmax=300.0)
    assert p2.shape == (2, f2.size)
    np.testing.assert_allclose(p2[1], 4 * p2[0])


def test_cumulative_rms_ends_at_the_rms():
    rng = np.random.default_rng(1)
    t = np.arange(200_000) * TS
    x = 5.0 + 2.0 * np.sin(2 * np.pi * 30.0 * t) + rng.normal(size=t.size)  # offset is not jitter
    f, p = spectra.welch_psd(x, TS, nperseg=4096, fmax=None)
    f, c = spectra.cumulative_rms(f, p)
    assert np.all(np.diff(c) >= 0)
    assert c[0] == 0.0
    assert c[-1] == pytest.approx(rms(x), rel=0.02)


def test_allan_deviation_of_white_noise():
    rng = np.random.default_rng(2)
    s = 3.0
    x = rng.normal(0.0, s, size=200_000)
    taus, adev = spectra.allan_deviation(x, TS, taus=np.array([1, 4, 16, 64, 256]) * TS)
    m = taus / TS
    np.testing.assert_allclose(m, [1, 4, 16, 64, 256])
    np.testing.assert_allclose(adev, s / np.sqrt(m), rtol=0.05)
    slope = np.polyfit(np.log(taus), np.log(adev), 1)[0]
    assert slope == pytest.approx(-0.5, abs=0.03)
    # default taus: increasing, at most half the record, both axes
    taus, adev2 = spectra.allan_deviation(np.vstack([x, x]), TS)
    assert np.all(np.diff(taus) > 0) and taus[-1] <= x.size * TS / 2
    assert adev2.shape == (2, taus.size)


def test_fft_amplitude_reads_the_sine_amplitude():
    n = 40_000
    t = np.arange(n) * TS
    f0 = 100 / (n * TS)  # on a bin
    x = 0.7 * np.sin(2 * np.pi * f0 * t) + 3.0
    f, a = spectra.fft_amplitude(x, TS)
    k = np.argmax(a)
    assert f[k] == pytest.approx(f0)
    assert a[k] == pytest.approx(0.7, rel=1e-6)
    assert a[0] == pytest.approx(0.0, abs=1e-9)
