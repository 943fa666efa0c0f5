"""Mirror identification from the readback: known mirrors recovered, and the identified
feedforward keeps its performance when the configured mirror model is off."""

import numpy as np
import pytest

from predictive_pointing.config import load_config
from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf
from predictive_pointing.control.adaptive import AdaptiveFeedforward, AdaptSettings
from predictive_pointing.control.controllers import Loop, causality_violation
from predictive_pointing.control.feedforward import mirror_filter
from predictive_pointing.control.mirror_id import IdentifiedFeedforward, identify_mirror
from predictive_pointing.errors import ConfigError
from damped_modes import modes  # noqa: E402 (tests/helpers)

TS = 0.244e-3


def settings():
    return AdaptSettings(enabled=True, mode="block", memory_ms=500.0, block=128, blend=1.0, prior_samples=512.0,
                         anchor=0.0)


@pytest.mark.parametrize("f, zeta, gain", [(200.0, 0.35, 1.0), (183.0, 0.31, 0.97), (231.0, 0.42, 1.04)])
def test_known_mirror_recovered_without_noise(f, zeta, gain):
    u = modes(4096, 1)
    m = gain * mirror_filter(u, mirror_tf(f, zeta, TS))
    fit = identify_mirror(u, m, TS, 200.0, 0.35)
    assert fit.f_hz == pytest.approx(f, rel=1e-5)
    assert fit.zeta == pytest.approx(zeta, rel=1e-4)
    assert fit.gain == pytest.approx(gain, rel=1e-5)
    assert fit.rel_rms_error < 1e-5


def test_readback_noise_costs_little():
    u = modes(4096, 2)
    m = mirror_filter(u, mirror_tf(180.0, 0.35, TS))
    m += 0.01 * u.std(axis=1, keepdims=True) * np.random.default_rng(0).standard_normal(m.shape)
    fit = identify_mirror(u, m, TS, 200.0, 0.35)
    assert fit.f_hz == pytest.approx(180.0, rel=0.01)
    assert fit.zeta == pytest.approx(0.35, rel=0.03)


def test_too_short_or_still_readback_refused():
    u = modes(100, 3)
    with pytest.raises(ConfigError, match="identify_s"):
        identify_mirror(u, u, TS, 200.0, 0.35)
    still = np.ones((2, 1000))
    with pytest.raises(ConfigError, match="does not move"):
        identify_mirror(still, still, TS, 200.0, 0.35)


def _loop(f_true, readback=True):
    return Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(f_true, 0.35, TS), mirror_model=mirror_tf(200.0, 0.35, TS),
                gains=PIDGains(0.5, 0.23, 2.4e-4), mirror_readback=readback)


def _noisy(loop, xy, level, valid=None):
    """``loop`` with a readback whose white noise is ``level`` x the RMS of ``xy`` (control.readback's scale)."""
    from dataclasses import replace

    from predictive_pointing.control.downstream import readback_noise

    noise = readback_noise(xy.shape, level * xy.std(axis=1), 0, "s")
    return replace(loop, readback_noise=noise, readback_valid=valid)


@pytest.fixture(scope="module")
def adaptive():
    model = mirror_tf(200.0, 0.35, TS)
    fir = fit_feedforward(modes(12000, 4), model, TimingModel(TS).latency_samples, taps=16)
    return AdaptiveFeedforward(fir, settings(), True)


def _rms(xy, res, skip):
    r = (xy - res.mirror)[:, skip:]
    return float(np.sqrt(np.mean((r - r.mean(axis=1, keepdims=True)) ** 2)))


def test_exact_model_changes_nothing_but_the_noise(adaptive):
    """With the model right and a clean readback, the identified FF is the adaptive FF."""
    xy, loop = modes(12000, 5), _loop(200.0)
    ident = IdentifiedFeedforward(adaptive, 200.0, 0.35, identify_s=0.5)
    a, b = adaptive.run(xy, loop, {}), ident.run(xy, loop, {})
    n_id = int(round(0.5 / TS))
    np.testing.assert_array_equal(b.command[:, :n_id], a.command[:, :n_id])
    assert np.max(np.abs(b.command - a.command)) < 1e-6 * np.abs(a.command).max()
    ident_row = b.events[b.events["event"] == "mirror identified"].iloc[0]
    assert ident_row["sample"] == n_id and "f 200.00 Hz" in ident_row["to"]
    # extras are per axis, like every controller's (the recordings plot them per axis)
    assert {k: v.shape for k, v in b.extra.items()} == {"filter_change": xy.shape, "identified_f_hz": xy.shape}
    np.testing.assert_allclose(b.extra["identified_f_hz"], 200.0, rtol=1e-6)


def test_mirror_off_by_ten_percent_loses_less_than_half(adaptive):
    """True mirror 10 % slower than the model: the adaptive FF loses RMS, the identified one
    loses at most half of that (measured on a 60 s twin: -1.0 % vs +4.9 %)."""
    xy = modes(20000, 6)
    skip = int(round(1.0 / TS))
    nominal = _rms(xy, adaptive.run(xy, _loop(200.0), {}), skip)
    off = _noisy(_loop(180.0), xy, 0.01)
    lost_adaptive = _rms(xy, adaptive.run(xy, off, {}), skip) / nominal - 1
    ident = IdentifiedFeedforward(adaptive, 200.0, 0.35, identify_s=0.5)
    lost_identified = _rms(xy, ident.run(xy, off, {}), skip) / nominal - 1
    assert lost_adaptive > 0.01
    assert lost_identified <= 0.5 * lost_adaptive


def test_causal_contract(adaptive):
    xy = modes(6000, 7)
    loop = _noisy(_loop(185.0), xy, 0.01)
    ident = IdentifiedFeedforward(adaptive, 200.0, 0.35, identify_s=0.3)
    for k in (500, int(round(0.3 / TS)) + 40, 5000):  # before, just after and long after the fit
        assert causality_violation(ident, xy, loop, k) == 0.0


def test_registry_builds_it_from_the_config(adaptive, tmp_path):
    from predictive_pointing.control.registry import FACTORIES, Artefacts, _load_plugins

    _load_plugins()
    adaptive.fir.save(tmp_path / "feedforward.npz")
    cfg = load_config({"controllers": ["feedforward_identified"], "identification": {"identify_s": 0.25},
                       "control": {"mirror_readback": True}})
    c = FACTORIES["feedforward_identified"](cfg, Artefacts(control_dir=tmp_path), _loop(200.0))
    assert isinstance(c, IdentifiedFeedforward) and c.identify_s == 0.25
    assert c.f0_hz == 200.0 and c.zeta0 == 0.35


def test_refused_without_a_position_readback(adaptive, tmp_path):
    """No readback, nothing to fit: a clear error naming the key, from the config and from the loop."""
    from predictive_pointing.control.registry import FACTORIES, Artefacts, _load_plugins

    _load_plugins()
    adaptive.fir.save(tmp_path / "feedforward.npz")
    cfg = load_config({"controllers": ["feedforward_identified"]})
    with pytest.raises(ConfigError, match="control.mirror_readback"):
        FACTORIES["feedforward_identified"](cfg, Artefacts(control_dir=tmp_path), _loop(200.0))
    ident = IdentifiedFeedforward(adaptive, 200.0, 0.35, identify_s=0.3)
    with pytest.raises(ConfigError, match="control.mirror_readback"):
        ident.run(modes(3000, 8), _loop(200.0, readback=False), {})


def test_bad_settings_refused(adaptive):
    with pytest.raises(ConfigError, match="identify_s"):
        IdentifiedFeedforward(adaptive, 200.0, 0.35, identify_s=0.0)
    with pytest.raises(ConfigError, match="identification"):  # the readback's own noise has its home in control.readback
        load_config({"identification": {"readback_noise": 0.01}})


def test_refit_events_are_those_of_the_run_in_force(adaptive):
    """The safe refits' events (control/safe_refit.py): one summary per axis (the second run's),
    rejections before the identification from the first run, after it from the second."""
    xy, loop = modes(12000, 6), _loop(190.0)
    ident = IdentifiedFeedforward(adaptive, 200.0, 0.35, identify_s=0.5)
    ev = ident.run(xy, loop, {}).events
    n_id = int(round(0.5 / TS))
    assert sorted(ev[ev["event"] == "refits"]["axis"]) == ["x", "y"]
    assert (ev["event"] == "mirror identified").sum() == 1
    first = adaptive.run(xy, loop, {}).events
    rej = ev[ev["event"] == "rejected refit"]
    early = first[(first["event"] == "rejected refit") & (first["sample"] < n_id)]
    np.testing.assert_array_equal(rej[rej["sample"] < n_id]["sample"].to_numpy(), early["sample"].to_numpy())


def test_identified_from_what_the_mirror_was_driven_with(adaptive):
    """With an actuator that clips the commands, the mirror is identified from the clipped command
    and its readback (exact without readback noise); from the commands computed it is biased."""
    from dataclasses import replace

    from predictive_pointing.control.actuator import Actuator

    xy, loop = modes(12000, 5), _loop(180.0)
    ideal = adaptive.run(xy, loop, {}).command
    n_id = int(round(0.5 / TS))
    c = xy.mean(axis=1, keepdims=True)
    stroke = 2 * float(np.quantile(np.abs(ideal[:, :n_id] - c), 0.9))  # the limit acts on ~10 % of the samples
    act = Actuator(stroke=stroke, slew_per_ms=None, dac_bits=0).centred(xy)
    ident = IdentifiedFeedforward(adaptive, 200.0, 0.35, identify_s=0.5)
    res = ident.run(xy, replace(loop, actuator=act), {})
    assert res.extra["saturated"][:, :n_id].mean() > 0.02
    np.testing.assert_allclose(res.extra["identified_f_hz"], 180.0, rtol=1e-4)
    first = adaptive.run(xy, replace(loop, actuator=act), {}).command[:, :n_id]
    np.testing.assert_array_equal(res.command[:, :n_id], first)
    computed = adaptive.run(xy, replace(loop, actuator=replace(act, saturation_feedback=False)), {})
    u = ideal[:, :n_id]  # what feedback-off computed before the actuator
    biased = identify_mirror(u, mirror_filter(computed.command[:, :n_id], loop.mirror), TS, 200.0, 0.35)
    assert abs(biased.f_hz / 180.0 - 1) > 1e-2 or abs(biased.gain - 1) > 1e-2
    lo, hi = act.bounds(2)
    assert np.all(res.command >= lo[:, None] - 1e-12) and np.all(res.command <= hi[:, None] + 1e-12)


def test_readback_is_control_readback_the_same_draw_as_d_hat(adaptive):
    """The position sensor is one sensor: its noise is the loop's (control.readback.noise, the draw d_hat reads),
    its dropout leaves those samples out of the fit; without either the readback is exact."""
    xy = modes(8000, 14)
    loop = _noisy(_loop(190.0), xy, 0.01)
    ident = IdentifiedFeedforward(adaptive, 200.0, 0.35, identify_s=0.5)
    u = adaptive.run(xy, loop, {}).command[:, :2000]
    np.testing.assert_allclose(ident.readback(u, loop) - mirror_filter(u, loop.mirror), loop.readback_noise[:, :2000], rtol=0, atol=1e-12)
    clean = _loop(190.0)
    np.testing.assert_array_equal(ident.readback(u, clean), mirror_filter(u, clean.mirror))
    valid = np.ones(xy.shape[1], bool)
    valid[300:900] = False  # a dropout inside the fit window
    gone = _noisy(_loop(190.0), xy, 0.0, valid=valid)
    m = ident.readback(u, gone)
    assert np.isnan(m[:, 300:900]).all() and np.isfinite(m[:, :300]).all()
    m[:, 300:900] = 1e3  # garbage where the readback did not report: left out of the cost
    fit = identify_mirror(u, m, TS, 200.0, 0.35, valid=valid[:2000])
    assert fit.f_hz == pytest.approx(190.0, rel=1e-5) and fit.gain == pytest.approx(1.0, rel=1e-5)
    res = ident.run(xy, gone, {})
    np.testing.assert_allclose(res.extra["identified_f_hz"], 190.0, rtol=1e-5)


def test_sensitivity_loop_takes_control_readback():
    from predictive_pointing.control.mirror_id import readback_loop

    xy = modes(4000, 15)
    cfg = load_config({"control": {"mirror_readback": True, "readback": {"noise": 0.02, "seed": 3}}})
    rb = readback_loop(_loop(200.0, readback=False), cfg, xy, "seg")
    assert rb.mirror_readback and rb.readback_valid is None
    np.testing.assert_allclose(rb.readback_noise.std(axis=1), 0.02 * xy.std(axis=1), rtol=0.1)
    off = readback_loop(_loop(200.0, readback=False), load_config({"control": {"mirror_readback": True}}), xy, "seg")
    assert off.readback_noise is None  # control.readback.noise: 0, the default: an exact readback
