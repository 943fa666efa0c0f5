"""The sensed loop with faults and the actuator (control/downstream_faults.py): the relaxation against the
per-sample loop, time-marching, the readback's dropouts, anti-windup downstream, the signal classes."""

import numpy as np
import pytest

from predictive_pointing.control import downstream as ds
from predictive_pointing.control import downstream_faults as dsf
from predictive_pointing.control.controllers import Controller, Feedforward, Loop, Result, TraditionalPID
from predictive_pointing.control.feedforward import fit_feedforward, mirror_filter
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.pid import PIDGains
from predictive_pointing.control.timing import TimingModel

from sensed_loops import (  # noqa: E402 (tests/helpers)
    MODEL,
    OFF,
    TS,
    candidates,
    loop,
    make_fir,
    signal,
)


@pytest.fixture(scope="module")
def fir():
    return make_fir()


# ---- faults and the actuator in the sensed loop ----------------------------------------------
def _faulted(lp, readback, dropout=None):
    from dataclasses import replace

    from predictive_pointing.control.actuator import Actuator
    from predictive_pointing.control.faults import Detector

    act = Actuator(stroke=1.6, slew_per_ms=3.0, dac_bits=10)  # clips the PIDs' and the feedforward's commands
    rb_noise = 0.02 * ds.readback_noise((2, 240), [1.0, 1.0], 0, "s") if readback else None
    return replace(lp, actuator=act, detector=Detector(), mirror_readback=readback, readback_noise=rb_noise,
                   readback_valid=dropout)


@pytest.mark.parametrize("readback", [False, True])
@pytest.mark.parametrize("which", ["traditional", "feedforward", "saturating", "shadowing"])
def test_faulted_relaxation_equals_per_sample_loop(fir, which, readback):
    """Stroke, slew and DAC in the loop, a mirror error, sensor noise, camera faults on the reading y
    (stale, dropped, an outlier) and a readback dropout: the relaxation's fixed point is the explicit
    per-sample loop's answer, frame flags included; the stroke clips."""
    from predictive_pointing.control import faults as F

    d = signal(240, seed=1)
    noise = 0.03 * np.random.default_rng(9).standard_normal(d.shape)
    lp = _faulted(loop(true=OFF, noise=noise), readback)
    specs = [F.FaultSpec("stale", 0.012, 10.0, rate=0.5), F.FaultSpec("missing", 0.03, 4.0),
             F.FaultSpec("outlier", 0.045, 0.0, magnitude=4.0), F.FaultSpec("readback_dropout", 0.02, 8.0)]
    fmap = F.reading_map(d, specs, TS)
    by = {c.name: ds.as_sensed(c, lp) for c in candidates(fir)}
    reqs = [by["traditional"]] if which == "shadowing" else []
    res = dsf.relax_faulted(by[which], d, lp, reqs, fmap, tol=1e-13, max_iter=300, stall_runs=0)
    m, v, valid = dsf.simulate_per_sample_faulted(by[which], d, lp, reqs, fmap)
    if not readback:  # the model path carries the mirror error: the relaxation did work
        assert res.iterations > 2
    np.testing.assert_array_equal(res.extra["valid"] > 0, valid)
    assert (~valid).sum() > 20  # dropped, stale and the outlier are distrusted
    assert np.max(np.abs(res.command - v)) <= 1e-9 * np.max(np.abs(v))
    assert np.max(np.abs(res.mirror - m)) <= 1e-9 * np.max(np.abs(m))
    if which != "saturating":  # (its tanh keeps it inside)
        assert res.extra["saturated"].any()


def test_the_controllers_know_every_readback_dropout():
    """The view a controller runs on carries the readback's validity with the readback_dropout faults in it
    (the mirror identification and the adaptive fits leave those frames out, adaptive.learnable); without
    a readback there is none to know of."""
    from predictive_pointing.control import faults as F

    seen = []

    class Probe(Controller):
        name, lti = "probe", False

        def lag(self, loop):
            return 1

        def run(self, xy, loop, done=None):
            seen.append(None if loop.readback_valid is None else np.asarray(loop.readback_valid, bool).copy())
            z = np.zeros_like(xy)
            return Result(command=z, mirror=z)

    d = signal(240, seed=2)
    window = np.ones(240, bool)
    window[10:20] = False  # control.readback's dropout window
    fmap = F.reading_map(d, [F.FaultSpec("readback_dropout", 0.03, 6.0)], TS)
    want = window & fmap.readback
    assert (~fmap.readback).sum() > 0 and want.sum() < window.sum()
    dsf.relax_faulted(Probe(), d, _faulted(loop(true=OFF), True, window), fmap=fmap)
    assert seen and all(np.array_equal(s, want) for s in seen)
    seen.clear()
    dsf.simulate_per_sample_faulted(Probe(), d[:, :40], _faulted(loop(true=OFF), True, window[:40]),
                                   fmap=F.reading_map(d[:, :40], [F.FaultSpec("readback_dropout", 0.003, 2.0)], TS))
    assert seen and not seen[-1].all()
    seen.clear()
    dsf.relax_faulted(Probe(), d, _faulted(loop(true=OFF), False), fmap=fmap)
    assert seen and all(s is None for s in seen)


def test_a_switching_supervisor_gets_its_causal_loop_by_time_marching():
    """The supervisor without the readback, the true mirror 10 % slower than the model, an outlier: its
    loop through d_hat does not contract over the whole series (LoopDivergence with march=False; the
    quick twin's supervisor at 5 % did the same); the time-marching fallback reaches the causal answer,
    the explicit per-sample loop's to 1e-9, frame flags included."""
    from dataclasses import replace

    from signal_classes import make

    from predictive_pointing.config import load_config
    from predictive_pointing.control import faults as F
    from predictive_pointing.control.actuator import Actuator
    from predictive_pointing.control.supervisor import Supervisor

    sc = make("twin", duration_s=2.0)
    ts, d = sc.ts, sc.test[:, :800]
    G = mirror_tf(200.0, 0.35, ts)
    lp = Loop(ts, TimingModel(ts), mirror_tf(180.0, 0.35, ts), PIDGains(0.5, 0.23, 2.4e-4), mirror_model=G,
              sensing="downstream", residual_gains=PIDGains(0.15, 0.08, 1e-4))
    cfg = load_config(None)
    lp = replace(lp, actuator=Actuator(stroke=float(1.5 * np.ptp(d)), slew_per_ms=None, dac_bits=0).centred(d),
                 detector=F.Detector.from_config(cfg))
    fmap = F.reading_map(d, [F.FaultSpec("outlier", 400 * ts, 0.0, magnitude=5.0)], ts)
    ff = Feedforward(fit_feedforward(sc.train[:, :8000], G, lp.timing.latency_samples, taps=32, ridge=1e-6))
    sv = cfg["supervisor"]
    sup = Supervisor("feedforward", sv["window_ms"], sv["ratio"], sv["dwell_ms"], sv["blend_ms"], sv["fallback_hold_ms"])
    by = {c.name: ds.as_sensed(c, lp) for c in (TraditionalPID(), ff, sup)}
    reqs = [by["traditional"], by["feedforward"]]
    with pytest.raises(ds.LoopDivergence, match="does not contract"):
        dsf.relax_faulted(by["supervised"], d, lp, reqs, fmap, tol=1e-12, max_iter=60, march=False)
    res = dsf.relax_faulted(by["supervised"], d, lp, reqs, fmap, tol=1e-12, max_iter=60)
    m, v, valid = dsf.simulate_per_sample_faulted(by["supervised"], d, lp, reqs, fmap, min_len=8)
    assert res.windows > 1 and len(res.events) > 2  # it marched, and it switches
    np.testing.assert_array_equal(res.extra["valid"] > 0, valid)
    assert not valid.all()  # the outlier is distrusted
    assert np.max(np.abs(res.command - v)) <= 1e-9 * np.max(np.abs(v))
    assert np.max(np.abs(res.mirror - m)) <= 1e-9 * np.max(np.abs(m))


@pytest.mark.parametrize("window", [1, 37])
def test_time_marching_from_the_start_is_the_per_sample_loop(fir, window):
    """The march as the method (``window``: the first window's width, 1: plain runs on growing
    prefixes): the same causal answer as the per-sample loop, with the actuator, a DAC and faults."""
    from predictive_pointing.control import faults as F

    d = signal(160, seed=2)
    lp = _faulted(loop(true=OFF), readback=False)
    fmap = F.reading_map(d, [F.FaultSpec("stale", 0.012, 6.0, rate=0.5), F.FaultSpec("outlier", 0.03, 0.0, magnitude=4.0)],
                         TS)
    by = {c.name: ds.as_sensed(c, lp) for c in candidates(fir)}
    res = dsf.relax_faulted(by["shadowing"], d, lp, [by["traditional"]], fmap, tol=1e-13, window=window)
    m, v, valid = dsf.simulate_per_sample_faulted(by["shadowing"], d, lp, [by["traditional"]], fmap)
    assert res.windows > 1 and res.work < res.iterations
    np.testing.assert_array_equal(res.extra["valid"] > 0, valid)
    assert np.max(np.abs(res.command - v)) <= 1e-9 * np.max(np.abs(v))


def test_d_hat_is_exact_with_the_applied_command_when_the_mirror_saturates(fir):
    """No readback, a perfect model: the controllers know v = sat(u), so d_hat = y + G_model v = d + n
    exactly whatever the stroke does, and the loop closes in one run; with G_model u instead it would not."""
    d = signal(1200, seed=4)
    lp = _faulted(loop(true=MODEL), readback=False)
    for c in (ds.ResidualPID(), Feedforward(fir)):
        res = dsf.relax_faulted(c, d, lp)
        assert res.iterations == 1 and res.extra["saturated"].mean() > 0.05, c.name
        y = d - res.mirror
        np.testing.assert_allclose(y + mirror_filter(res.command, MODEL), d, rtol=0, atol=1e-12)


def test_residual_pid_through_a_wide_actuator_is_its_lti_loop():
    from dataclasses import replace

    from predictive_pointing.control.actuator import Actuator

    d = signal(2000, seed=5)
    lp = loop(true=MODEL)
    lti = ds.ResidualPID().run(d, lp)
    wide = ds.ResidualPID().run(d, replace(lp, actuator=Actuator(stroke=1e3, slew_per_ms=None, dac_bits=0).centred(d)))
    assert not wide.extra["saturated"].any()
    np.testing.assert_allclose(wide.command, lti.command, rtol=0, atol=1e-9 * np.max(np.abs(lti.command)))


def test_downstream_anti_windup_recovers_faster():
    """The PID on the measured residual, a step of 2 x P2V held past a 1.5 x P2V stroke, then removed:
    with clamping it is back near its step-free residual at least twice as fast as without."""
    from dataclasses import replace

    from predictive_pointing.control.actuator import Actuator

    d = signal(6000, seed=6)
    p2v = np.ptp(d, axis=1)
    act = Actuator(stroke=float(1.5 * p2v.max()), slew_per_ms=None, dac_bits=0).centred(d)
    stepped = d.copy()
    stepped[:, 1000:1800] += 2 * p2v[:, None]
    lp = replace(loop(true=OFF), actuator=act)
    times = {}
    for aw in (True, False):
        c = ds.ResidualPID(anti_windup=aw)
        r0 = d - dsf.relax_faulted(c, d, lp).mirror
        r = stepped - dsf.relax_faulted(c, stepped, lp).mirror
        dev = np.abs(r - r0)[:, 1800:]
        tol = 0.1 * np.std(r0[:, 1800:], axis=1, keepdims=True)
        times[aw] = max(int(np.nonzero(dev[i] > tol[i])[0][-1]) for i in range(2))
    assert times[True] * 2 <= times[False], times


@pytest.mark.parametrize("name", ["twin", "bandlimited", "transient", "line_onset", "units", "quantized"])
def test_faulted_downstream_loop_on_the_signal_classes(name):
    """Every signal class, downstream with a 5 % mirror error, a stroke of 0.8 x the test minute's P2V
    (it clips), dropped frames, a stuck sensor and a beam step: no NaN, commands inside the stroke,
    residuals within the stroke's bound; with a stroke that never binds the PID on the residual is
    its LTI loop."""
    from dataclasses import replace

    from signal_classes import make

    from predictive_pointing.control import faults as F
    from predictive_pointing.control.actuator import Actuator

    sc = make(name, duration_s=2.0)
    d = sc.test[:, :4000]
    ts = sc.ts
    G = mirror_tf(200.0, 0.35, ts)
    lp = Loop(ts, TimingModel(ts), mirror_tf(190.0, 0.35, ts), PIDGains(0.5, 0.23, 2.4e-4), mirror_model=G,
              sensing="downstream", residual_gains=PIDGains(0.15, 0.08, 1e-4))
    wide = replace(lp, actuator=Actuator(stroke=1e3 * float(np.ptp(d)), slew_per_ms=None, dac_bits=0))
    np.testing.assert_allclose(ds.relax(ds.ResidualPID(), d, None, wide).command, ds.relax(ds.ResidualPID(), d, None, lp).command,
                               rtol=0, atol=1e-8 * np.max(np.abs(d)))
    p2v = np.ptp(d, axis=1)
    act = Actuator(stroke=float(0.8 * p2v.max()), slew_per_ms=None, dac_bits=16).centred(d)
    lp = replace(lp, actuator=act, detector=F.Detector())
    specs = [F.FaultSpec("missing", 0.3, 100.0, rate=0.2), F.FaultSpec("stuck", 0.5, 20.0), F.FaultSpec("step", 0.7, 100.0, magnitude=0.5)]
    truth = F.inject(d, specs, ts).truth
    ff = Feedforward(fit_feedforward(sc.train[:, :8000], G, TimingModel(ts).latency_samples, taps=8, ridge=1e-4))
    res = dsf.run_faulted_sensed(truth, lp, [TraditionalPID(), ff], F.reading_map(d, specs, ts))
    lo, hi = act.bounds(2)
    l1 = F.mirror_l1(lp.mirror)
    for c, r in res.items():
        assert np.all(np.isfinite(r.command)) and np.all((r.command >= lo[:, None]) & (r.command <= hi[:, None])), c
        bound = np.max(np.abs(truth - act.centre[:, None]), axis=1) + l1 * act.stroke / 2
        assert np.all(np.max(np.abs(r.residual(truth)), axis=1) <= bound), c
        assert (r.extra["valid"] == 0).sum() > 0 and r.extra["saturated"].any(), c


def test_the_pid_on_the_residual_never_uses_the_readback():
    """With the actuator and camera faults, readback noise and a readback dropout change nothing for the
    PID on the measured residual (its e = D y), while they do change a controller of d_hat."""
    from dataclasses import replace

    from predictive_pointing.control import faults as F

    d = signal(1200, seed=7)
    specs = [F.FaultSpec("stale", 0.05, 20.0, rate=0.5), F.FaultSpec("readback_dropout", 0.1, 40.0)]
    fmap = F.reading_map(d, specs, TS)
    plain = _faulted(loop(true=OFF), readback=False)
    plain = replace(plain, actuator=replace(plain.actuator, dac_bits=0))  # (a DAC turns rounding into steps)
    rb = replace(plain, mirror_readback=True, readback_noise=0.05 * ds.readback_noise(d.shape, [1.0, 1.0], 0, "s"))
    a = dsf.relax_faulted(ds.ResidualPID(), d, plain, fmap=fmap, tol=1e-12, stall_runs=0, max_iter=100)
    b = dsf.relax_faulted(ds.ResidualPID(), d, rb, fmap=fmap, tol=1e-12, stall_runs=0, max_iter=100)
    assert a.extra["saturated"].any()
    np.testing.assert_allclose(b.command, a.command, rtol=0, atol=1e-9 * np.max(np.abs(a.command)))
