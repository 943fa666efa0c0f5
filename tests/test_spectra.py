"""Spectra against known answers."""

import numpy as np
import pytest

from predictive_pointing import spectra
from predictive_pointing.metrics import rms

from schema_defaults import assert_signature_defaults  # noqa: E402 (tests/helpers)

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


def _colored(n, seed):
    """White noise + a random walk + a 31 Hz line: a variant, not the twin."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    return 0.5 * rng.normal(size=n) + 0.01 * np.cumsum(rng.normal(size=n)) + 0.3 * np.sin(2 * np.pi * 31.0 * t) + 7.0


def test_allan_deviation_matches_allantools():
    import allantools

    xy = np.vstack([_colored(50_000, 3), 2.0 * _colored(50_000, 4)])
    taus, adev = spectra.allan_deviation(xy, TS)
    for i in range(2):
        ref_taus, ref, _, _ = allantools.oadev(xy[i], rate=1.0 / TS, data_type="freq", taus=taus)
        np.testing.assert_allclose(ref_taus, taus)
        np.testing.assert_allclose(adev[i], ref, rtol=1e-9)


def test_allan_confidence_intervals_match_allantools():
    import allantools

    x = _colored(20_000, 5)
    res = spectra.allan_deviation_ci(x, TS, taus=np.array([1, 8, 64, 512, 4096]) * TS)
    assert res.adev.shape == res.lo.shape == res.hi.shape == res.edf.shape == (5,)
    assert np.all(res.lo < res.adev) and np.all(res.adev < res.hi)
    np.testing.assert_allclose(res.adev, spectra.allan_deviation(x, TS, taus=res.taus)[1])
    compared = 0
    for k, tau in enumerate(res.taus):
        m = int(round(tau / TS))
        if x.size // m < spectra.MIN_NOISE_ID_POINTS:
            continue  # allantools cannot identify the noise there
        alpha = allantools.autocorr_noise_id(x, m, data_type="freq", dmin=0, dmax=2)[0]
        if not -2 <= alpha <= 2:  # no power law (the 31 Hz line): the widest interval instead
            assert np.isnan(res.alpha[k])
            assert res.edf[k] == pytest.approx(min(allantools.edf_greenhall(a, 2, m, x.size + 1, True, False)
                                                   for a in (-2, -1, 0, 1)))
            continue
        assert res.alpha[k] == alpha
        lo, hi = allantools.confidence_interval_noiseID(x, res.adev[k], m, dev_type="oadev", data_type="freq")
        # allantools passes the frequency samples' count as Greenhall's N (phase points, one more)
        assert res.lo[k] == pytest.approx(lo, rel=1e-3) and res.hi[k] == pytest.approx(hi, rel=1e-3)
        compared += 1
    assert compared >= 2
    assert np.isnan(res.alpha[-1]) and res.edf[-1] <= res.edf[-2]  # 4 averages: widest interval
    # a wider confidence level gives a wider interval
    wide = spectra.allan_deviation_ci(x, TS, taus=res.taus, ci=0.95)
    assert np.all(wide.lo < res.lo) and np.all(wide.hi > res.hi)


def test_allan_confidence_interval_covers_the_truth_at_its_level():
    # white noise of std s: the true Allan deviation is s / sqrt(m); the 1-sigma interval
    # must contain it in about 68 % of realisations
    s, n, m = 2.0, 3000, 10
    hits, alphas = 0, set()
    rng = np.random.default_rng(6)
    trials = 300
    for _ in range(trials):
        res = spectra.allan_deviation_ci(rng.normal(0.0, s, size=n), TS, taus=np.array([m]) * TS)
        hits += bool(res.lo[0] <= s / np.sqrt(m) <= res.hi[0])
        alphas.add(float(res.alpha[0]))
    assert 0.60 <= hits / trials <= 0.76, hits / trials
    assert 0.0 in alphas  # white frequency noise identified as alpha = 0


def test_keyword_defaults_are_the_schemas():
    assert_signature_defaults(spectra.welch_psd, {"nperseg": "diagnostics.nperseg", "fmax": "diagnostics.fmax_hz"})
