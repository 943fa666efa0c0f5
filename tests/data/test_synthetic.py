"""Tests of the synthetic PHELIX twin: known spectral content, determinism, timing, errors."""

from __future__ import annotations

import math
from datetime import datetime

import numpy as np
import pytest
import yaml
from scipy import signal

from predictive_pointing.config import DEFAULT_CONFIG
from predictive_pointing.data import synthetic as syn
from predictive_pointing.data.synthetic import (
    MODES,
    SyntheticParams,
    generate_all,
    generate_segment,
    start_times,
)
from predictive_pointing.errors import ConfigError

from schema_defaults import assert_schema_defaults  # noqa: E402 (tests/helpers)

FLAGGED = [2, 5]


@pytest.fixture(scope="module")
def small() -> SyntheticParams:
    """8 segments of 10 s: fast, and long enough for a Welch PSD with nperseg 8192."""
    return SyntheticParams(n_segments=8, duration_s=10.0, novel_line_segments=list(FLAGGED))


@pytest.fixture(scope="module")
def segments(small):
    return list(generate_all(small))


def welch(seg):
    return signal.welch(seg.xy, fs=1.0 / seg.ts, nperseg=8192, axis=-1)


def line_contrast_db(seg, f0=67.7):
    """Power of the bin nearest ``f0`` over the median of 55-80 Hz (x axis), dB."""
    f, p = welch(seg)
    i = int(np.argmin(abs(f - f0)))
    band = (f > 58) & (f < 80)
    return 10 * np.log10(p[0, i] / np.median(p[0, band]))


def test_mode_frequencies_are_psd_peaks(segments):
    seg = segments[1]
    f, p = welch(seg)
    df = f[1] - f[0]
    for mode in MODES:
        axis = 0 if abs(mode.amp_x) >= abs(mode.amp_y) else 1
        db = 10 * np.log10(p[axis])
        peaks, _ = signal.find_peaks(db, prominence=6.0)
        nearest = np.min(abs(f[peaks] - mode.f_hz))
        assert nearest <= 2 * df, f"no peak near the {mode.f_hz} Hz mode on axis {axis}"


def test_most_power_between_5_and_60_hz(segments):
    f, p = welch(segments[1])
    band = (f >= 5) & (f <= 60)
    assert np.all(p[:, band].sum(axis=1) / p[:, f > 0].sum(axis=1) > 0.8)


def test_total_rms_is_a_few_micrometres(segments):
    rms = np.array([s.xy.std(axis=1) for s in segments])
    assert np.all((rms > 1.0) & (rms < 6.0))


def test_novel_line_only_in_flagged_segments(segments):
    for number, seg in enumerate(segments):
        contrast = line_contrast_db(seg)
        if number in FLAGGED:
            assert seg.novel_line_hz == pytest.approx(67.7)
            assert contrast > 15.0, f"{seg.segment_id}: line only {contrast:.1f} dB"
        else:
            assert math.isnan(seg.novel_line_hz)
            assert contrast < 6.0, f"{seg.segment_id}: unexpected 67.7 Hz peak {contrast:.1f} dB"


def test_novel_line_is_additive_with_documented_rms_ratio(small, segments):
    plain = SyntheticParams(n_segments=8, duration_s=10.0, novel_line_segments=[])
    for number in FLAGGED:
        other = generate_segment(plain, number).xy
        line = segments[number].xy - other
        ratio = line.std(axis=1) / other.std(axis=1)
        assert syn.NOVEL_LINE.ratio_x[0] - 1e-9 <= ratio[0] <= syn.NOVEL_LINE.ratio_x[1] + 1e-9
        assert syn.NOVEL_LINE.ratio_y[0] - 1e-9 <= ratio[1] <= syn.NOVEL_LINE.ratio_y[1] + 1e-9
        # narrow band (Lorentzian, half width zeta*f = 0.14 Hz): ~97 % of the power within 3 Hz
        f, p = signal.welch(line, fs=1.0 / small.ts_s, nperseg=8192, axis=-1)
        near = abs(f - 67.7) <= 3.0
        assert p[0, near].sum() / p[0].sum() > 0.9


def test_deterministic_and_seed_dependent(small, segments):
    again = generate_segment(small, 3)
    np.testing.assert_array_equal(again.xy, segments[3].xy)
    other_seed = SyntheticParams(seed=small.seed + 1, n_segments=8, duration_s=10.0, novel_line_segments=FLAGGED)
    assert not np.allclose(generate_segment(other_seed, 3).xy, segments[3].xy)
    assert not np.allclose(segments[3].xy, segments[4].xy)


def test_segment_alone_equals_generate_all(small, segments):
    assert [s.segment_id for s in segments] == [f"seg{i:03d}" for i in range(8)]
    for number in (0, 5, 7):
        alone = generate_segment(small, number)
        np.testing.assert_array_equal(alone.xy, segments[number].xy)
        for name in ("segment_id", "ts", "start_time", "role", "source", "provenance", "units"):
            assert getattr(alone, name) == getattr(segments[number], name)


def test_shape_sampling_and_metadata(small, segments):
    seg = segments[0]
    assert seg.xy.shape == (2, round(10.0 / 0.244e-3)) and seg.xy.dtype == np.float64
    assert seg.ts == pytest.approx(0.244e-3)
    assert SyntheticParams().n_samples == 245902
    assert seg.role == "train" and all(s.role == "test" for s in segments[1:])
    assert seg.source == "synthetic" and seg.units == "um"
    assert "seed=4034" in segments[5].provenance and "segment=5" in segments[5].provenance
    assert syn.GENERATOR in seg.provenance
    assert [s.start_time for s in segments] == start_times(small)


def test_train_segment_choice_sets_role():
    p = SyntheticParams(n_segments=4, duration_s=1.0, novel_line_segments=[1])
    seg = generate_segment(p, 2, train_segment=2)
    assert seg.role == "train"
    assert generate_segment(p, 0, train_segment=2).role == "test"


def test_start_times_spacing_and_span():
    times = [datetime.fromisoformat(t) for t in start_times(SyntheticParams())]
    assert len(times) == 111
    assert times[0] == datetime.fromisoformat(syn.START)
    gaps = {(b - a).total_seconds() / 60 for a, b in zip(times, times[1:])}
    assert gaps == {5.0, 10.0}
    span_h = (times[-1] - times[0]).total_seconds() / 3600
    assert 9.5 <= span_h <= 10.5
    assert start_times(SyntheticParams()) == start_times(SyntheticParams())


def test_stationary_start_has_unit_variance():
    rng = np.random.default_rng(1)
    a = syn.resonator(8.1, 0.03, 0.244e-3)  # decay time ~0.65 s >> 20 samples
    y = syn.ar2_stationary(a, rng.standard_normal((4000, 20)), rng)
    assert y[:, 0].var() == pytest.approx(1.0, rel=0.1)
    assert y[:, -1].var() == pytest.approx(1.0, rel=0.1)


def test_outliers_never_in_training_segment(monkeypatch):
    monkeypatch.setattr(syn, "OUTLIERS", syn.Outliers(probability=1.0))
    p = SyntheticParams(n_segments=3, duration_s=2.0, novel_line_segments=[])
    as_train = generate_segment(p, 0, train_segment=0)
    as_test = generate_segment(p, 0, train_segment=1)
    assert as_test.extra["outliers"] and not as_train.extra["outliers"]
    bump = as_test.xy - as_train.xy
    assert np.count_nonzero(np.any(bump != 0, axis=0)) < 2 * 0.040 / p.ts_s + 2
    assert np.ptp(as_test.xy, axis=1).max() > np.ptp(as_train.xy, axis=1).max()


def test_from_config_matches_config_yaml():
    cfg = yaml.safe_load(DEFAULT_CONFIG.read_text())
    params = SyntheticParams.from_config(cfg["data"]["synthetic"])
    assert params == SyntheticParams()
    assert SyntheticParams.from_config({}) == SyntheticParams()


@pytest.mark.parametrize(
    ("section", "train", "key"),
    [
        ({"novel_line_segments": [0, 27]}, 0, "novel_line_segments"),
        ({"novel_line_segments": [5]}, 5, "novel_line_segments"),
        ({"n_segments": 10, "novel_line_segments": [10]}, 0, "novel_line_segments"),
        ({"novel_line_segments": [-1]}, 0, "novel_line_segments"),
        ({"n_segments": 2.5}, 0, "n_segments"),
        ({"ts_ms": 0}, 0, "ts_ms"),
        ({"seed": "abc"}, 0, "seed"),
        ({"duration_s": "long"}, 0, "duration_s"),
        ({"colour": "red"}, 0, "colour"),
    ],
)
def test_config_errors_name_the_key(section, train, key):
    with pytest.raises(ConfigError, match=key) as info:
        SyntheticParams.from_config(section, train_segment=train)
    assert "\n" not in str(info.value)


def test_generate_refuses_line_on_training_segment():
    p = SyntheticParams(n_segments=4, duration_s=1.0, novel_line_segments=[2])
    with pytest.raises(ConfigError, match="training segment"):
        generate_segment(p, 1, train_segment=2)
    with pytest.raises(ConfigError, match="out of range"):
        generate_segment(p, 4)


def test_variants_line_onset_modes_and_units():
    """Twin variants: a line that starts mid-minute, shifted modes, other units and an offset."""
    base = dict(seed=7, n_segments=3, duration_s=2.0, novel_line_hz=41.0, novel_line_segments=[2])
    p0 = SyntheticParams.from_config(base)
    late = SyntheticParams.from_config({**base, "novel_line_onset_s": 1.0})
    a, b = generate_segment(p0, 2), generate_segment(late, 2)
    n1 = int(1.0 / p0.ts_s)
    none = generate_segment(SyntheticParams.from_config({**base, "novel_line_segments": []}), 2)
    np.testing.assert_allclose(b.xy[:, :n1], none.xy[:, :n1], atol=1e-12)  # no line before the onset
    np.testing.assert_allclose(b.xy[:, n1 + 500:], a.xy[:, n1 + 500:], atol=1e-12)  # the full line after the rise
    assert np.std(a.xy[:, :n1] - none.xy[:, :n1]) > 0.1 * np.std(none.xy[:, :n1])
    px = SyntheticParams.from_config({**base, "scale": 0.5, "offset": [320.0, 240.0], "units": "px"})
    c = generate_segment(px, 1)
    np.testing.assert_allclose(c.xy, 0.5 * generate_segment(p0, 1).xy + np.array([[320.0], [240.0]]))
    assert c.units == "px"
    shifted = SyntheticParams.from_config({**base, "duration_s": 20.0, "mode_scale": 1.3})
    from scipy.signal import welch

    f, p = welch(generate_segment(shifted, 0).xy[0], fs=1 / shifted.ts_s, nperseg=8192)
    band = (f > 12) & (f < 20)  # 12.9 Hz x 1.3 = 16.8 Hz, the strongest x mode
    assert abs(f[band][np.argmax(p[band])] - 12.9 * 1.3) < 0.5
    with pytest.raises(ConfigError, match="novel_line_onset_s"):
        SyntheticParams.from_config({**base, "novel_line_onset_s": 5.0})
    with pytest.raises(ConfigError, match="mode_scale"):
        SyntheticParams.from_config({**base, "mode_scale": 10.0})


def test_bandlimited_noise_free_variant():
    """data.synthetic.bandlimit / sensor_noise (issue 18): no power above the cut-off, no noise floor."""
    from scipy.signal import welch

    base = dict(seed=7, n_segments=3, duration_s=4.0, novel_line_segments=[])
    p0 = SyntheticParams.from_config(base)
    quiet = SyntheticParams.from_config({**base, "sensor_noise": 0.0})
    bl = SyntheticParams.from_config({**base, "sensor_noise": 0.0, "bandlimit": 0.25})
    a, q, b = (generate_segment(p, 1).xy for p in (p0, quiet, bl))
    nyq = 0.5 / p0.ts_s
    f, pa = welch(a, fs=2 * nyq, nperseg=4096)
    _, pb = welch(b, fs=2 * nyq, nperseg=4096)
    hi = f > 0.4 * nyq
    assert np.all(pb[:, hi].sum(axis=1) < 1e-6 * pa[:, hi].sum(axis=1))  # above the cut-off: nothing left
    lo = f < 0.2 * nyq
    np.testing.assert_allclose(pb[:, lo].sum(axis=1), pa[:, lo].sum(axis=1), rtol=0.02)  # the pass band kept
    assert 0.05 < np.std(a - q) < 0.07  # sensor noise is the only difference: the twin's 0.06 um
    with pytest.raises(ConfigError, match="bandlimit"):
        SyntheticParams.from_config({**base, "bandlimit": 1.5})
    with pytest.raises(ConfigError, match="sensor_noise"):
        SyntheticParams.from_config({**base, "sensor_noise": -1})


def test_params_defaults_are_the_schemas():
    keys = {f: f"data.synthetic.{f}" for f in SyntheticParams.__dataclass_fields__}
    assert_schema_defaults(SyntheticParams, keys)
    assert isinstance(SyntheticParams().offset, tuple)
    a, b = SyntheticParams(), SyntheticParams()
    a.novel_line_segments.append(3)
    assert b.novel_line_segments == [27, 28, 29, 64, 65, 93]  # each instance its own list
