"""What every default controller must meet on every signal class (issue 18), not only on the twin.

Classes: tests/helpers/signal_classes.py (twin, band-limited noise-free, transient, line
starting mid-minute, other units, a coarse camera's quantized minutes). Controllers as the default config builds them (the schema's
adaptive.* and supervisor.* defaults): traditional, linear, feedforward, feedforward_adaptive,
linear_adaptive, supervised, feedforward_identified, lqg and lqg_adaptive. Per class, minute and axis:

* no residual sample further from the residual's median than the raw signal's peak-to-valley;
* ``supervised`` never worse than the traditional PID on RMS or P2V;
* no adaptive controller's P2V gain above the PID's (lqg_adaptive included);
* and the safe refits keep every adaptive controller causal.
"""

import dataclasses

import numpy as np
import pytest
import torch

from predictive_pointing.config import load_config
from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf
from predictive_pointing.control.adaptive import (
    AdaptiveFeedforward,
    AdaptiveLinearForecaster,
    AdaptiveLinearPID,
    settings_from_config,
)
from predictive_pointing.control.controllers import (
    Feedforward,
    Loop,
    PredictivePID,
    TraditionalPID,
    causality_violation,
)
from predictive_pointing.control.lqg import LQG, AdaptiveLQG, AdaptSettings, LQGSettings, design
from predictive_pointing.control.mirror_id import IdentifiedFeedforward
from predictive_pointing.control.supervisor import Supervisor
from predictive_pointing.forecast.linear import LinearForecaster
from signal_classes import CLASSES, make, p2v, rms  # noqa: E402 (tests/helpers)

torch.set_num_threads(1)
DURATION_S = 6.0
VALID = 2500  # samples counted from (the linear predictor's warm-up and the loops' settling)
ADAPTIVE = ("feedforward_adaptive", "linear_adaptive", "feedforward_identified", "lqg_adaptive")


@pytest.fixture(scope="module")
def cfg():
    c = load_config(None)
    c["control"]["mirror_readback"] = True
    return c


def robust_forecaster(f, cfg):
    """The forecaster with the registry's robust-stability setting (control.mirror, control_learning.robust)."""
    m = cfg["control"]["mirror"]
    f.robust = (float(m["f_hz"]), float(m["zeta"]), float(cfg["control_learning"]["robust"]["spread_pct"]))
    return f


def build(cfg, s):
    ts = s.ts
    G = mirror_tf(200.0, 0.35, ts)
    loop = Loop(ts=ts, timing=TimingModel(ts), mirror=G, gains=PIDGains(0.5, 0.23, 2.4e-4), mirror_readback=True)
    fir = fit_feedforward(s.train, G, loop.timing.latency_samples, taps=64, ridge=1e-6)
    lin = LinearForecaster(5, orders=(32, 64)).fit(s.train, ts)
    warm = lin.warmup
    la = cfg["adaptive"]["linear"]
    sv = cfg["supervisor"]
    lqg_design = design(s.train, ts, loop.timing.latency_samples, G, LQGSettings.from_config(cfg))
    # lqg_adaptive re-identifies over the (short) test signal: periods scaled to its 6 s
    lqg_adapt = dataclasses.replace(AdaptSettings.from_config(cfg), period_s=2.0, window_s=2.0)
    ctrls = [
        TraditionalPID(),
        PredictivePID("linear", lin, warmup=warm),
        Feedforward(fir),
        AdaptiveFeedforward.from_config(fir, cfg),
        AdaptiveLinearPID(robust_forecaster(AdaptiveLinearForecaster(lin, settings_from_config(cfg, "linear"),
                                                                     la["max_order"], ts, la["objective"]), cfg),
                          warmup=warm),
        IdentifiedFeedforward.from_config(AdaptiveFeedforward.from_config(fir, cfg), cfg, 200.0, 0.35),
        Supervisor(sv["learned"], sv["window_ms"], sv["ratio"], sv["dwell_ms"], sv["blend_ms"], sv["fallback_hold_ms"]),
        LQG(lqg_design),
        AdaptiveLQG(lqg_design, G, lqg_adapt, LQGSettings.from_config(cfg)),
    ]
    return loop, ctrls


@pytest.fixture(scope="module", params=CLASSES)
def results(request, cfg):
    s = make(request.param, duration_s=DURATION_S)
    loop, ctrls = build(cfg, s)
    done = {}
    for c in ctrls:
        done[c.name] = c.run(s.test, loop, done)
    return s, done


def _metrics(s, res):
    r = res.residual(s.test)[:, VALID:]
    return r, rms(r), p2v(r)


def test_no_residual_sample_beyond_the_raw_peak_to_valley(results):
    s, done = results
    raw = p2v(s.test[:, VALID:])
    for name, res in done.items():
        r, _, _ = _metrics(s, res)
        far = np.abs(r - np.median(r, axis=1, keepdims=True)).max(axis=1)
        assert np.all(far <= raw), (s.name, name, far / raw)


def test_supervised_never_worse_than_the_pid(results):
    s, done = results
    _, rms_p, p2v_p = _metrics(s, done["traditional"])
    _, rms_s, p2v_s = _metrics(s, done["supervised"])
    assert np.all(rms_s <= rms_p), (s.name, rms_s / rms_p)
    assert np.all(p2v_s <= p2v_p), (s.name, p2v_s / p2v_p)


def test_no_adaptive_p2v_gain_above_the_pids(results):
    s, done = results
    _, _, p2v_p = _metrics(s, done["traditional"])
    for name in ADAPTIVE:
        _, _, p2v_a = _metrics(s, done[name])
        assert np.all(p2v_a <= p2v_p), (s.name, name, p2v_a / p2v_p)


@pytest.mark.parametrize("name", ["feedforward_adaptive", "linear_adaptive", "feedforward_identified", "supervised"])
def test_safe_refits_keep_the_contract(cfg, name):
    """causality_violation on the band-limited class (where the safety steps act), with the defaults."""
    s = make("bandlimited", duration_s=3.0)
    loop, ctrls = build(cfg, s)
    by = {c.name: c for c in ctrls}
    c = by[name]
    done = {r: by[r] for r in c.requires} or None
    xy = s.test[:, :6000]
    for k in (3000, 5200):
        assert causality_violation(c, xy, loop, k, done=done) == 0.0


@pytest.mark.parametrize("name", CLASSES)
def test_a_readback_dropout_at_a_mirror_error_keeps_the_invariants(cfg, name):
    """Downstream, the readback on, the true mirror 5 % slower, a 30 ms readback dropout (the model path,
    whose -(G - G_model) u the adapted filter would read: a runaway on the band-limited class before
    adaptive.learnable): no residual sample beyond the raw peak-to-valley, finite commands."""
    from predictive_pointing.control import downstream as ds

    s = make(name, duration_s=3.0)
    loop, ctrls = build(cfg, s)
    n = s.test.shape[1]
    lp = dataclasses.replace(loop, sensing="downstream", mirror=mirror_tf(190.0, 0.35, s.ts), mirror_model=loop.mirror,
                             readback_valid=ds.readback_valid(n, s.ts, 1.0, 0.03),
                             residual_gains=PIDGains(0.15, 0.08, 1e-4))  # (the upstream gains are unstable with the delay inside)
    pick = [c for c in ctrls if c.name in ("traditional", "feedforward", "feedforward_adaptive", "supervised")]
    done = ds.run_sensed(s.test, lp, pick)
    raw = p2v(s.test[:, VALID:])
    for c, res in done.items():
        assert np.all(np.isfinite(res.command)), (name, c)
        r = res.residual(s.test)[:, VALID:]
        far = np.abs(r - np.median(r, axis=1, keepdims=True)).max(axis=1)
        assert np.all(far <= raw), (name, c, far / raw)


@pytest.mark.parametrize("which", ["feedforward_adaptive", "linear_adaptive"])
@pytest.mark.parametrize("name", CLASSES)
def test_downstream_without_a_readback_at_a_mirror_error_keeps_the_adaptive_controllers_stable(cfg, name, which):
    """Downstream, no readback (d_hat on the model path everywhere), the true mirror 5 % slower: the adaptive
    controllers' refits are vetted for the stability of the loop through d_hat (adaptive.robust_stability_vet,
    adaptive.predictor_loop_vet; before, on the band-limited class both loops diverged): the loop converges,
    no residual sample beyond the raw peak-to-valley; refits are vetoed on the band-limited class and none on
    the twin (and its other-units copy)."""
    from predictive_pointing.control import downstream as ds

    s = make(name, duration_s=3.0)
    loop, ctrls = build(cfg, s)
    lp = dataclasses.replace(loop, sensing="downstream", mirror_readback=False, mirror=mirror_tf(190.0, 0.35, s.ts),
                             mirror_model=loop.mirror, residual_gains=PIDGains(0.15, 0.08, 1e-4))
    c = ds.as_sensed(next(c for c in ctrls if c.name == which), lp)
    res = ds.relax(c, s.test, None, lp, max_iter=100)
    r = res.residual(s.test)[:, VALID:]
    far = np.abs(r - np.median(r, axis=1, keepdims=True)).max(axis=1)
    assert np.all(far <= p2v(s.test[:, VALID:])), (name, far)
    vetoed = res.events["vetoed"].dropna().sum()
    if name == "bandlimited":
        assert vetoed > 0
    if name in ("twin", "units"):
        assert vetoed == 0, (name, vetoed)
