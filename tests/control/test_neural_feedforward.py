"""Neural feedforward and control-learning controllers: warm start == linear FF, causality, registry factories."""

from pathlib import Path

import numpy as np
import pytest
import torch

from predictive_pointing.control import PIDGains, TimingModel, mirror_tf
from predictive_pointing.control.controllers import Loop, causality_violation, simulate_controllers
from predictive_pointing.control.feedforward import FeedforwardFIR, mirror_filter
from predictive_pointing.control.neural_feedforward import NeuralFeedforward, NeuralFeedforwardModel
from predictive_pointing.control.registry import Artefacts, build_controllers
from predictive_pointing.errors import CheckpointError, ConfigError
from predictive_pointing.model.checkpoint import save_checkpoint
from predictive_pointing.model.control_train import warm_start_feedforward
from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig

torch.set_num_threads(1)
TS = 0.244e-3
L = TimingModel(TS).latency_samples
TINY = dict(window=200, patch=20, d_model=16, hidden=(32, 16))


def signal(seed=0, n=1500):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    return np.vstack([250 + 3 * np.sin(2 * np.pi * 27 * t), -7 + np.cos(2 * np.pi * 44 * t)]) + 0.1 * rng.normal(size=(2, n))


@pytest.fixture(scope="module")
def loop():
    return Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.2, 2e-4))


def _net(h, xy, trained=False, method="fast"):
    torch.manual_seed(0)
    model = PatchMLP(PatchMLPConfig(**TINY, horizon=L))
    scaler = MinMaxScaler.fit(xy)
    warm_start_feedforward(model, h, scaler)
    if trained:  # move every weight a little: the command is no longer the linear one
        with torch.no_grad():
            for p in model.parameters():
                p.add_(0.01 * torch.randn_like(p))
    return NeuralFeedforwardModel(model, scaler, L, h, TS, method=method)


H = np.array([[1.5, -0.6, 0.1], [1.2, -0.3, 0.1]])


def test_untrained_command_is_the_linear_feedforward(loop):
    xy = signal()
    net = _net(H, xy)
    u = net.command(xy)
    lin = FeedforwardFIR(h=H, L=L, ts=TS).command(xy)
    span = (net.scaler.hi - net.scaler.lo)[:, None]
    assert np.max(np.abs(u - lin) / span) < 2e-6
    np.testing.assert_array_equal(u[:, : net.warmup], lin[:, : net.warmup])  # before the first window: linear
    res = NeuralFeedforward(net).run(xy, loop, {})
    np.testing.assert_allclose(res.mirror, mirror_filter(res.command, loop.mirror), atol=1e-12)


def test_streaming_path_gives_the_same_commands():
    """Sample by sample (real time), push(x[k]) is the command u[k + L] of the batch path."""
    xy = signal(seed=3, n=600)
    net = _net(H, xy, trained=True)
    u = net.command(xy)
    streamed = net.streaming(direct_taps=2, fft_from=4, rows=3).predict_series(xy)
    first = TINY["window"] - 1
    span = (net.scaler.hi - net.scaler.lo)[:, None]
    assert np.max(np.abs(streamed[:, first : -L] - u[:, first + L :]) / span) < 5e-5


def test_causal_contract(loop):
    xy = signal(1)
    plain = NeuralFeedforward(_net(H, xy, trained=True, method="plain"))
    fast = NeuralFeedforward(_net(H, xy, trained=True, method="fast"))
    assert plain.lag(loop) == L >= loop.timing.latency_samples
    for k in (plain.net.warmup + 10, 900, 1400):
        assert causality_violation(plain, xy, loop, k) == 0.0
        # the FFT path mixes a block's windows at float rounding only (the change is 3 std of the signal)
        assert causality_violation(fast, xy, loop, k) < 1e-5 * np.ptp(xy)
    fast.net.model.double()  # rounding, not look-ahead: in float64 it shrinks by ~1e8
    assert causality_violation(fast, xy, loop, 900) < 1e-12 * np.ptp(xy)
    fast.net.model.float()
    # both paths compute the same command
    np.testing.assert_allclose(fast.net.command(xy), plain.net.command(xy), atol=1e-5 * np.ptp(xy))


def test_checkpoint_round_trip_and_foreign_file(tmp_path):
    xy = signal(2)
    net = _net(H, xy, trained=True)
    net.save(tmp_path / "ff.pt")
    back = NeuralFeedforwardModel.load(tmp_path / "ff.pt")
    assert back.L == L and back.ts == TS
    np.testing.assert_array_equal(back.warm_h, H)
    np.testing.assert_allclose(back.command(xy), net.command(xy), rtol=0, atol=0)
    save_checkpoint(tmp_path / "forecaster.pt", net.model, net.scaler, TS)  # a forecaster, no kind
    with pytest.raises(CheckpointError):
        NeuralFeedforwardModel.load(tmp_path / "forecaster.pt")


def test_registry_builds_every_control_learning_controller(tmp_path, loop):
    xy = signal(3)
    models = tmp_path / "models"
    _net(H, xy, trained=True).save(models / "feedforward_neural.pt")
    _net(H * 0.9, xy, trained=True).save(models / "feedforward_neural_robust.pt")
    FeedforwardFIR(h=H, L=L, ts=TS).save(models / "feedforward_robust.npz")
    torch.manual_seed(1)
    fc = PatchMLP(PatchMLPConfig(**TINY, horizon=5))
    save_checkpoint(models / "patchmlp_control.pt", fc, MinMaxScaler.fit(xy), TS)
    names = ["feedforward_neural", "feedforward_neural_robust", "feedforward_robust", "patchmlp_control"]
    cfg = {"controllers": names, "control_learning": {"inference": "plain"}, "model": {"horizon": 5}}
    ctrls = build_controllers(cfg, Artefacts(control_dir=tmp_path, models_dir=models), loop)
    assert [c.name for c in ctrls] == ["traditional"] + names
    sim = simulate_controllers(xy, loop, ctrls)
    assert sim.valid_from >= 200 - 1 + 5
    for c in ctrls[1:]:
        assert causality_violation(c, xy, loop, 1000) == 0.0, c.name
        assert np.all(np.isfinite(sim.results[c.name].mirror))
    # a checkpoint trained for another dead time is refused
    other = Loop(ts=TS, timing=TimingModel(TS, model_latency_ms=0.6), mirror=loop.mirror, gains=loop.gains)
    with pytest.raises(ConfigError):
        build_controllers({**cfg, "controllers": ["feedforward_neural"]}, Artefacts(control_dir=tmp_path, models_dir=models), other)


def test_keyword_defaults_are_the_schemas():
    from schema_defaults import assert_signature_defaults  # tests/helpers

    method = {"method": "control_learning.inference"}
    assert_signature_defaults(NeuralFeedforwardModel, method)
    assert_signature_defaults(NeuralFeedforwardModel.load, method)
    assert_signature_defaults(NeuralFeedforward, {}, not_config={"name"})


def test_clipping_afterwards_is_the_per_sample_actuator_loop(loop):
    """The neural feedforward has no mirror state: its command at k is a function of the signal up to k - L
    only (the Patch-MLP window, or the linear warm start before it). So the per-sample loop with the actuator
    in it, where the controller is handed everything it could use at k, gives the same commands as computing
    them all first and clipping afterwards (what run_faulted does): docs/faults.md, "Saturation and the
    model-based controllers"."""
    from dataclasses import replace

    from scipy.signal import lfilter, lfilter_zi

    from predictive_pointing.control.actuator import Actuator
    from predictive_pointing.control.closed_loop import tf_coefficients
    from predictive_pointing.control.controllers import run_faulted

    xy = signal(3, n=700)
    net = _net(H, xy, trained=True, method="plain")
    u_all = net.command(xy)
    act = Actuator(stroke=0.8 * float(np.ptp(u_all, axis=1).min()), slew_per_ms=4.0, dac_bits=10).centred(xy)
    res = run_faulted(xy, replace(loop, actuator=act), [NeuralFeedforward(net)])["feedforward_neural"]
    lo, hi = act.bounds(2)
    q, s = act.quantum, act.slew_per_sample(TS)
    b, a = tf_coefficients(loop.mirror)
    v = np.empty_like(xy)
    for k in range(xy.shape[1]):  # the loop as it runs: at k the signal up to k is all there is
        uk = net.command(xy[:, : k + 1])[:, k]
        w = np.clip(uk, lo, hi)
        w = np.clip(lo + np.rint((w - lo) / q) * q, lo, hi)
        if k:
            w = np.clip(w, v[:, k - 1] - s, v[:, k - 1] + s)
        v[:, k] = w
    assert res.extra["saturated"].mean() > 0.05  # the limits act
    np.testing.assert_allclose(res.command, v, rtol=0, atol=1e-9 * float(np.ptp(u_all)))
    # the mirror driven with what the actuator let through, at rest on the first command (as every simulation)
    m = np.vstack([lfilter(b, a, row, zi=lfilter_zi(b, a) * row[0])[0] for row in v])
    np.testing.assert_allclose(res.mirror, m, rtol=0, atol=1e-9 * float(np.ptp(u_all)))
