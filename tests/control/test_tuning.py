"""PID tuning: stable, robust loop that beats a naive gain; fixed gains; JSON round trip."""

import json

import numpy as np
import pytest
from scipy.signal import lfilter

from predictive_pointing.config import schema_default
from predictive_pointing.control.closed_loop import servo_loop
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.pid import PIDGains
from predictive_pointing.control.timing import TimingModel
from predictive_pointing.control.tuning import (
    KDN_FROM_ZERO, PIDResult, evaluate_pid, residual_rms, schema_gains, tune_pid,
)
from predictive_pointing.errors import ConfigError

from schema_defaults import assert_signature_defaults  # noqa: E402 (tests/helpers)

TS = 0.244e-3
G = mirror_tf(200.0, 0.35, TS)
TM = TimingModel(TS)
NAIVE = PIDGains(0.5, 0.05, 0.0)


@pytest.fixture(scope="module")
def signal():
    rng = np.random.default_rng(4)
    n = 12000
    t = np.arange(n) * TS
    xy = np.full((2, n), 250.0)
    for f, a in [(8, 3.0), (17, 2.0), (33, 1.5), (52, 1.0), (120, 0.3)]:
        xy += a * np.sin(2 * np.pi * f * t + rng.uniform(0, 6, (2, 1)))
    xy += 0.01 * lfilter([1], [1, -0.999], rng.normal(size=(2, n)), axis=-1) + 0.05 * rng.normal(size=(2, n))
    return xy


@pytest.fixture(scope="module")
def tuned(signal):
    return tune_pid(signal, TS, G, TM, x0=NAIVE, valid_from=200, starts=2, maxiter=150)


def test_tuned_loop_is_stable_robust_and_beats_naive(tuned, signal):
    assert tuned.tuned
    loop = servo_loop(G, tuned.gains)
    assert loop.is_stable()
    assert tuned.margins["stable"]
    assert tuned.margins["stability_margin"] >= 0.5 - 5e-3  # Ms <= 2
    assert tuned.margins["gain_margin"] >= 2.0 - 1e-2 and tuned.margins["phase_margin_deg"] >= 29.0
    naive = residual_rms(signal, TS, G, TM, NAIVE, 200)
    assert np.all(np.asarray(tuned.train_rms) < 0.5 * naive)
    np.testing.assert_allclose(tuned.train_rms, residual_rms(signal, TS, G, TM, tuned.gains, 200))
    assert tuned.optimiser["n_evaluations"] > 100


def test_stability_only_is_more_aggressive(signal, tuned):
    loose = tune_pid(signal, TS, G, TM, x0=NAIVE, valid_from=200, starts=2, maxiter=150, min_stability_margin=0.0)
    assert servo_loop(G, loose.gains).is_stable()
    assert np.mean(loose.train_rms) <= np.mean(tuned.train_rms) * 1.02


def test_fixed_gains(signal):
    res = evaluate_pid(signal, TS, G, TM, NAIVE, valid_from=200)
    assert res.gains == NAIVE and not res.tuned
    assert len(res.train_rms) == 2 and res.margins["gain_margin"] > 1
    with pytest.raises(ConfigError, match="unstable"):
        evaluate_pid(signal, TS, G, TM, PIDGains(5.0, 0.5, 0.0))


def test_json_round_trip(tuned):
    d = tuned.to_dict()
    text = json.dumps(d, allow_nan=False)
    back = PIDResult.from_dict(json.loads(text))
    assert back.gains == tuned.gains and back.tuned and back.train_rms == tuned.train_rms
    assert {"kp", "ki", "kd", "margins", "train_rms", "tuned"} <= set(d)


# ---- downstream: the delay inside the loop ---------------------------------------------------
def test_downstream_tuning_keeps_the_delay_inside_the_loop(signal, tuned):
    from predictive_pointing.control.downstream import ResidualLoop, delay_fir
    from predictive_pointing.control.tuning import _stability_margin_grid, tune_pid

    down = tune_pid(signal, TS, G, TM, x0=NAIVE, valid_from=200, starts=2, maxiter=150, sensing="downstream")
    assert down.sensing == "downstream" and down.stable
    loop = ResidualLoop(G, down.gains, TS, TM.delay_samples)
    assert loop.is_stable()
    bg, ag = _coeffs(G)
    assert _stability_margin_grid(down.gains, TS, bg, ag, delay_fir(TM.delay_samples)) >= 0.5 - 5e-3
    assert down.margins["loop"].startswith("C D G")
    assert down.margins["gain_margin"] >= 2.0 - 1e-2 and down.margins["phase_margin_deg"] >= 29.0
    assert 0 < down.margins["delay_margin_s"] < np.inf
    # the train RMS it reports is the residual of the loop with the delay inside
    m, _ = loop.simulate(signal)
    rms = np.std((signal - m)[:, 200:], axis=1)
    np.testing.assert_allclose(down.train_rms, rms, rtol=1e-9)
    # the upstream optimum has a delay margin below the delay: unstable once the delay is inside its loop
    up = tuned.margins
    if up["delay_margin_samples"] < TM.delay_samples:
        assert not ResidualLoop(G, tuned.gains, TS, TM.delay_samples).is_stable()


def _coeffs(sys):
    from predictive_pointing.control.closed_loop import tf_coefficients

    return tf_coefficients(sys)


def test_fixed_gains_unstable_downstream_are_reported_or_refused(signal):
    from predictive_pointing.control.tuning import pid_by_sensing

    hot = PIDGains(0.5, 0.2, 0.0)  # stable upstream, too fast for 2.46 samples inside the loop
    both = pid_by_sensing(signal, TS, G, TM, hot, 200, tune=False, sensing="upstream")
    assert both["upstream"].stable and not both["downstream"].stable
    d = both["downstream"].to_dict()
    assert d["stable"] is False and d["train_rms"] == [None, None]
    json.dumps(d, allow_nan=False)
    with pytest.raises(ConfigError, match="unstable closed loop with the 2.459-sample delay inside the loop"):
        pid_by_sensing(signal, TS, G, TM, hot, 200, tune=False, sensing="downstream")


def test_keyword_defaults_are_the_schemas():
    pid = {k: f"control.pid.{k}" for k in ("starts", "maxiter", "max_pole_radius", "min_stability_margin")}
    assert_signature_defaults(tune_pid, {**pid, "sensing": "control.sensing"}, not_config={"x0", "valid_from"})
    assert_signature_defaults(evaluate_pid, {"sensing": "control.sensing"},
                              not_config={"valid_from", "tuned", "optimiser", "check"})
    assert_signature_defaults(residual_rms, {"sensing": "control.sensing"}, not_config={"valid_from"})
    assert PIDResult.__dataclass_fields__["sensing"].default == schema_default("control.sensing")


def test_tuner_starts_from_the_schema_gains_without_x0(signal):
    """x0=None: the first Nelder-Mead run starts at control.pid.kp/ki (kd = 0: KDN_FROM_ZERO)."""
    assert schema_gains() == PIDGains(*(schema_default(f"control.pid.{k}") for k in ("kp", "ki", "kd")))
    res = tune_pid(signal[:, :3000], TS, G, TM, valid_from=200, starts=1, maxiter=5)
    kp, ki, kd = (schema_default(f"control.pid.{k}") for k in ("kp", "ki", "kd"))
    assert kd == 0.0 and res.optimiser["runs"][0]["start"] == pytest.approx([kp, ki, KDN_FROM_ZERO])
