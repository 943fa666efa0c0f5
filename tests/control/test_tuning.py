"""PID tuning: stable, robust loop that beats a naive gain; fixed gains; JSON round trip."""

import json

import numpy as np
import pytest
from scipy.signal import lfilter

from predictive_pointing.control.closed_loop import servo_loop
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.pid import PIDGains
from predictive_pointing.control.timing import TimingModel
from predictive_pointing.control.tuning import PIDResult, evaluate_pid, residual_rms, tune_pid
from predictive_pointing.errors import ConfigError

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
