"""Supervisor: bumpless switching, hysteresis with one candidate always better, causality,
and falling back to the PID when the learned controller fails on a line training lacked."""

import numpy as np
import pytest

from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf
from predictive_pointing.control.controllers import (
    Controller,
    Feedforward,
    Loop,
    PredictivePID,
    Result,
    TraditionalPID,
    causality_violation,
    simulate_controllers,
)
from predictive_pointing.control.feedforward import mirror_filter
from predictive_pointing.control.supervisor import Supervisor
from late_line import rms, twin_with_late_line
from predictive_pointing.errors import ConfigError
from damped_modes import modes  # noqa: E402 (tests/helpers)

TS = 0.244e-3


@pytest.fixture(scope="module")
def loop():
    return Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.23, 2.4e-4))


class Zero(Controller):
    """Leaves the mirror alone: always worse than the PID."""

    name = "zero"

    def lag(self, loop):
        return 10

    def run(self, xy, loop, done):
        u = np.zeros_like(xy)
        return Result(command=u, mirror=u)


def supervisor(learned, **kw):
    args = dict(window_ms=50.0, ratio=1.2, dwell_ms=100.0, blend_ms=10.0, fallback_hold_ms=0.0)
    args.update(kw)
    return Supervisor(learned, **args)


def run(loop, xy, learned_ctrl, sup):
    return simulate_controllers(xy, loop, [TraditionalPID(), learned_ctrl, sup]).results


def test_never_switches_to_a_worse_candidate(loop):
    xy = modes(8000, 7)
    res = run(loop, xy, Zero(), supervisor("zero"))
    assert len(res["supervised"].events) == 0
    np.testing.assert_array_equal(res["supervised"].command, res["traditional"].command)
    assert np.all(res["supervised"].extra["active"] == 0.0)


def test_with_the_better_candidate_it_switches_once_and_never_back(loop):
    xy = modes(12000, 8)
    oracle = PredictivePID("oracle", xy.copy(), warmup=0, horizon=5)  # the true future: always better
    res = run(loop, xy, oracle, supervisor("oracle"))
    ev = res["supervised"].events
    assert sorted(ev["axis"]) == ["x", "y"] and set(ev["to"]) == {"oracle"}
    window, _, blend = supervisor("oracle").samples(loop)
    lag = supervisor("oracle").decision_lag(loop)
    assert np.all(ev["sample"] == window - 1 + lag)  # the first share that can see a full, measured window
    a = res["supervised"].extra["active"]
    assert np.all(a[:, ev["sample"].max() + blend :] == 1.0)


@pytest.mark.parametrize("blend_ms", [0.0, 2.0, 10.0])
def test_transfer_is_bumpless(loop, blend_ms):
    """No one-sample change of u larger than the candidates' own plus |u_l - u_p| / blend."""
    train, xy, k0 = twin_with_late_line(300.0, 4.0, duration_s=8.0, seed=9)
    fir = fit_feedforward(train, loop.mirror_model, loop.timing.latency_samples, taps=32)
    sup = supervisor("feedforward", blend_ms=blend_ms, dwell_ms=20.0, window_ms=20.0, guard=np.inf)  # windowed switches
    res = run(loop, xy, Feedforward(fir), sup)
    assert len(res["supervised"].events) >= 2  # it does switch here
    u, up, ul = res["supervised"].command, res["traditional"].command, res["feedforward"].command
    _, _, blend = sup.samples(loop)
    step = 1.0 if blend == 0 else 1.0 / blend
    du = np.abs(np.diff(u, axis=1))
    bound = np.maximum(np.abs(np.diff(up, axis=1)), np.abs(np.diff(ul, axis=1))) + step * np.abs(ul - up)[:, :-1]
    assert np.all(du <= bound + 1e-12)
    a = res["supervised"].extra["active"]
    assert np.all(np.abs(np.diff(a, axis=1)) <= step + 1e-15) and a.min() >= 0 and a.max() <= 1


def test_falls_back_to_the_pid_when_the_static_filter_fails(loop):
    train, xy, k0 = twin_with_late_line(300.0, 4.0, duration_s=12.0, seed=5)
    fir = fit_feedforward(train, loop.mirror_model, loop.timing.latency_samples, taps=64)
    res = run(loop, xy, Feedforward(fir), supervisor("feedforward"))
    r = {c: res[c].residual(xy)[:, 2000:] for c in res}
    assert np.all(rms(r["feedforward"]) > rms(r["traditional"]))  # the learned one fails on this minute
    ev = res["supervised"].events
    assert set(ev[ev["sample"] > k0]["to"]) >= {"traditional"}  # hands the mirror back after the onset
    assert np.all(rms(r["supervised"]) <= rms(r["traditional"]) * 1.02)


def test_fallback_hold_keeps_the_pid_after_a_fallback(loop):
    train, xy, k0 = twin_with_late_line(300.0, 4.0, duration_s=12.0, seed=5)
    fir = fit_feedforward(train, loop.mirror_model, loop.timing.latency_samples, taps=64)
    sup = supervisor("feedforward", fallback_hold_ms=500.0, dwell_ms=20.0)
    ev = run(loop, xy, Feedforward(fir), sup)["supervised"].events
    hold, dwell = sup.hold_samples(loop), sup.samples(loop)[1]
    assert hold == round(500.0 / (TS * 1e3)) and len(ev) >= 3
    for _, axis in ev.groupby("axis"):
        s, to = axis["sample"].to_numpy(), axis["to"].to_numpy()
        gaps = np.diff(s)
        assert np.all(gaps[to[:-1] == "traditional"] >= hold)  # back to the learned one only after the hold
        assert np.all(gaps >= dwell)


@pytest.mark.parametrize("k", [300, 1700, 3333])
def test_supervisor_is_causal(loop, k):
    xy = modes(4000, 10)
    fir = fit_feedforward(modes(8000, 11), loop.mirror_model, loop.timing.latency_samples, taps=16)
    sup = supervisor("feedforward", window_ms=10.0, dwell_ms=5.0, blend_ms=1.0)
    assert sup.lag(loop) == TraditionalPID().lag(loop)
    done = {"traditional": TraditionalPID(), "feedforward": Feedforward(fir)}
    assert causality_violation(sup, xy, loop, k, done=done) == 0.0


def test_decisions_use_only_measured_residuals(loop):
    """Changing the signal after k - ceil(delay/Ts) leaves the learned share up to k unchanged."""
    xy = modes(6000, 12)
    fir = fit_feedforward(modes(8000, 11), loop.mirror_model, loop.timing.latency_samples, taps=16)
    sup = supervisor("feedforward", window_ms=10.0, dwell_ms=5.0, blend_ms=1.0, ratio=1.0, guard=np.inf)
    cands = [TraditionalPID(), Feedforward(fir)]
    base = simulate_controllers(xy, loop, cands + [sup]).results["supervised"].extra["active"]
    for k in (800, 2500, 5000):
        changed = xy.copy()
        changed[:, k - sup.decision_lag(loop) + 1 :] *= -5.0
        a = simulate_controllers(changed, loop, cands + [sup]).results["supervised"].extra["active"]
        np.testing.assert_array_equal(a[:, : k + 1], base[:, : k + 1])


def test_config_errors(loop):
    with pytest.raises(ConfigError, match="ratio"):
        supervisor("feedforward", ratio=0.5)
    with pytest.raises(ConfigError, match="learned"):
        supervisor("traditional")
    with pytest.raises(ConfigError, match="requires"):
        supervisor("feedforward").run(modes(1000, 1), loop, {})


def test_residual_estimate_uses_the_mirror_model(loop):
    """With the true mirror as model, the supervisor's residual is the candidates' own."""
    xy = modes(3000, 13)
    u = TraditionalPID().run(xy, loop, {}).command
    np.testing.assert_allclose(mirror_filter(u, loop.mirror_model), TraditionalPID().run(xy, loop, {}).mirror,
                               atol=1e-9)


class Burst(Controller):
    """The oracle predictive PID's command (always better than the PID) plus, from ``at`` on, a
    few samples of a huge kick (a bad refit)."""

    name = "burst"

    def __init__(self, at, size=1000.0, length=6):
        self.at, self.size, self.length = at, size, length

    def lag(self, loop):
        return TraditionalPID().lag(loop)

    def run(self, xy, loop, done):
        u = PredictivePID("oracle", xy.copy(), warmup=0, horizon=5).run(xy, loop, {}).command
        u[:, self.at : self.at + self.length] += self.size * xy.std(axis=1, keepdims=True)
        return Result(command=u, mirror=mirror_filter(u, loop.mirror))


def test_guard_hands_the_mirror_to_the_pid_on_the_burst_sample(loop):
    """A learned command that kicks by 1000 std (about 40 std of beam motion a sample later) for 6 samples never reaches the mirror: the guard
    switches on that very sample (the windows alone let the whole burst through)."""
    xy = modes(12000, 21)
    at = 9000
    for guard, expect_kick in ((np.inf, True), (4.0, False)):
        sup = supervisor("burst", guard=guard, ratio=1.0, dwell_ms=5.0, window_ms=20.0)
        res = run(loop, xy, Burst(at), sup)
        assert res["supervised"].extra["active"][:, at - 1].min() > 0.99  # on the learned one before
        u, up = res["supervised"].command, res["traditional"].command
        kick = np.abs(u - up)[:, at : at + 6].max() / xy.std()
        assert (kick > 100) == expect_kick
    ev = res["supervised"].events
    trips = ev[ev["event"] == "guard trip"]
    assert sorted(trips["axis"]) == ["x", "y"] and np.all(trips["sample"] == at) and np.all(trips["departure"] > 4.0)
    a = res["supervised"].extra["active"]
    assert np.all(a[:, at : at + sup.samples(loop)[1]] == 0.0)  # and stays on the PID


def test_guarded_supervisor_is_causal(loop):
    xy = modes(6000, 22)
    fir = fit_feedforward(modes(8000, 11), loop.mirror_model, loop.timing.latency_samples, taps=16)
    sup = supervisor("feedforward", guard=0.3, guard_hold_ms=5.0, ratio=1.0, dwell_ms=5.0, window_ms=10.0)
    done = {"traditional": TraditionalPID(), "feedforward": Feedforward(fir)}
    res = simulate_controllers(xy, loop, list(done.values()) + [sup]).results["supervised"]
    assert (res.events["event"] == "guard trip").sum() > 2  # the guard acts here
    for k in (3000, 4502, 5000):
        assert causality_violation(sup, xy, loop, k, done=done) == 0.0


def test_peaks_keep_a_bursting_candidate_off_the_mirror(loop):
    """One kick per 100 ms window on an otherwise perfect command: lower window power than the
    PID's residual, higher window peaks; with peaks on (and no guard) the supervisor keeps the PID."""
    xy = modes(16000, 23)

    class Bursty(Burst):
        name = "bursty"

        def run(self, xy, loop, done):
            u = PredictivePID("oracle", xy.copy(), warmup=0, horizon=5).run(xy, loop, {}).command
            u[:, ::400] += 5.0 * xy.std()
            return Result(command=u, mirror=mirror_filter(u, loop.mirror))

    active = {}
    for peaks in (False, True):
        res = run(loop, xy, Bursty(0), supervisor("bursty", guard=np.inf, peaks=peaks, window_ms=100.0))
        active[peaks] = res["supervised"].extra["active"].mean()
    assert active[False] > 0.9 and active[True] < 0.5 * active[False]  # power alone prefers the bursting one


# ---- sensor faults and a saturating mirror (docs/faults.md) --------------------------------------
from dataclasses import replace  # noqa: E402

from predictive_pointing.config import load_config, schema_default  # noqa: E402
from predictive_pointing.control import faults as F  # noqa: E402
from predictive_pointing.control.actuator import Actuator  # noqa: E402
from predictive_pointing.control.adaptive import AdaptiveFeedforward, target_lag  # noqa: E402
from predictive_pointing.control.controllers import frames_seen  # noqa: E402
import signal_classes as sc  # noqa: E402


def test_a_trip_hands_the_mirror_state_to_the_pid():
    """After a guard trip the supervisor's mirror is where the PID's is from the second sample on
    (deadbeat transfer of the model mirror's state; exact model): only the sample after the trip differs."""
    loop = Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.23, 2.4e-4))
    xy = modes(12000, 21)
    at = 9000
    res = run(loop, xy, Burst(at), supervisor("burst", guard=4.0, ratio=1.0, dwell_ms=5.0, window_ms=20.0))
    m_s, m_p = res["supervised"].mirror, res["traditional"].mirror
    trip = int(res["supervised"].events.query("event == 'guard trip'")["sample"].min())
    assert trip == at
    scale = xy.std()
    assert np.abs(m_s - m_p)[:, trip + 1].max() > 1e-3 * scale  # the state it had: the free mirror would ring on
    np.testing.assert_allclose(m_s[:, trip + 2: trip + 1000], m_p[:, trip + 2: trip + 1000], atol=1e-9 * scale)  # the hold


def test_a_clipped_transfer_still_hands_over_the_state():
    """A bang-bang learned command at the mirror's resonance, then a trip: the deadbeat correction needs more
    than the stroke, so the actuator clips it; the transfer goes on until two corrected commands in a row are
    within the limits, after which the mirror is exactly the PID's (it used to stop after two samples and
    leave the rest of the state ringing for ~20 ms)."""
    from predictive_pointing.control.actuator import Actuator as Act
    from predictive_pointing.control.supervisor import transfer

    lp = Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.23, 2.4e-4),
              actuator=Act(stroke=2.0, slew_per_ms=None, dac_bits=0))
    n, kt = 600, 300
    k = np.arange(n)
    u_p = np.full((2, n), 0.1)
    u_l = np.where(np.sin(2 * np.pi * 200.0 * k * TS) > 0, 0.99, -0.99)[None].repeat(2, axis=0)
    blended = np.where((k >= 20) & (k < kt), u_l, u_p)
    u, sat = transfer(blended.copy(), u_p, blended, [[kt], [kt]], lp, np.zeros((2, n), bool))
    assert sat[:, kt].all() and np.abs(u).max() <= 1.0  # the stroke clipped the first correction
    m_s, m_p = mirror_filter(u, lp.mirror), mirror_filter(u_p, lp.mirror)
    done = kt + int(np.flatnonzero(~sat[0, kt:])[:2].max()) + 2  # two corrected commands within the limits
    assert done < kt + 20
    np.testing.assert_allclose(m_s[:, done:], m_p[:, done:], atol=1e-9)
    np.testing.assert_array_equal(u[:, done:], u_p[:, done:])


@pytest.mark.parametrize("fault_hold_ms", [None, 0.0, 80.0])
def test_invalid_frames_keep_the_pid_until_the_hold_after_the_last_one(loop, fault_hold_ms):
    """Frames dropped over 600 ms (longer than guard_hold_ms): the learned candidate does not take the mirror
    back between them, and not before the wait after the last one is known: trip_wait with fault_hold_ms
    None, else fault_wait (fault_hold_ms, and a comparison window that starts after the last invalid frame)."""
    xy = modes(16000, 24)
    fir = fit_feedforward(modes(8000, 11), loop.mirror_model, loop.timing.latency_samples, taps=16)
    valid = np.ones(xy.shape, bool)
    bad = np.arange(6000, 6000 + int(0.6 / TS), 200)
    valid[:, bad] = False
    faulty = replace(loop, valid=valid)
    sup = supervisor("feedforward", guard_hold_ms=100.0, dwell_ms=5.0, fault_hold_ms=fault_hold_ms)
    res = simulate_controllers(xy, faulty, [TraditionalPID(), Feedforward(fir), sup]).results["supervised"]
    a = res.extra["active"]
    assert a[:, 5990].min() == 1.0  # on the learned one before
    window, dwell, _ = sup.samples(loop)
    wait = sup.trip_wait(dwell, sup.hold_samples(loop), int(round(100.0 / (TS * 1e3))), window, sup.decision_lag(loop))
    if fault_hold_ms is not None:
        wait = sup.fault_wait(sup.fault_hold_samples(loop), window)
        assert wait == max(window, int(round(fault_hold_ms / (TS * 1e3)))) < int(round(100.0 / (TS * 1e3)))
    last_known = int(bad[-1]) + target_lag(loop)
    assert np.all(a[:, bad[0] + target_lag(loop): last_known + wait + 1] == 0.0)
    assert a[:, last_known + wait + 1:].max() > 0.0  # and back afterwards


class Saturating(Controller):
    """The oracle's command, reported saturated (by an actuator) where ``sat`` says."""

    name = "saturating"

    def __init__(self, sat):
        self.sat = sat

    def lag(self, loop):
        return TraditionalPID().lag(loop)

    def run(self, xy, loop, done):
        u = PredictivePID("oracle", xy.copy(), warmup=0, horizon=5).run(xy, loop, {}).command
        return Result(command=u, mirror=mirror_filter(u, loop.mirror), extra={"saturated": self.sat.astype(float)})


def test_a_saturating_candidate_trips_where_the_pid_does_not(loop):
    xy = modes(12000, 25)
    sat = np.zeros(xy.shape, bool)
    sat[0, 7000], sat[:, 9000] = True, True
    sup = supervisor("saturating", ratio=1.0, dwell_ms=5.0, window_ms=20.0, guard=np.inf, guard_hold_ms=50.0,
                     saturation_ms=0.0)  # every saturated sample trips
    done = simulate_controllers(xy, loop, [TraditionalPID(), Saturating(sat)]).results
    pid_sat = np.zeros(xy.shape, float)
    pid_sat[1, 9000] = 1.0  # the PID saturates there too on y: no reason to trip y
    done = {"traditional": Result(done["traditional"].command, done["traditional"].mirror, extra={"saturated": pid_sat}),
            "saturating": done["saturating"]}
    ev = sup.run(xy, loop, done).events
    trips = ev[ev["event"] == "guard trip"]
    assert sorted(zip(trips["sample"], trips["axis"])) == [(7000, "x"), (9000, "x")]


def test_brief_saturation_is_tolerated_persistent_saturation_trips(loop):
    """saturation_ms 5 of 50 ms (20 of 205 samples at Ts 0.244 ms): a 3-sample touch does not trip; a 60-sample
    episode trips at its 21st sample; one-sample touches every 5th sample trip at the 21st within the window."""
    xy = modes(12000, 25)
    sat = np.zeros(xy.shape, bool)
    sat[0, 7000:7003] = True
    sat[0, 9000:9060] = True
    sat[1, 7000:7200:5] = True
    sup = supervisor("saturating", ratio=1.0, dwell_ms=5.0, window_ms=20.0, guard=np.inf, guard_hold_ms=50.0,
                     saturation_ms=5.0, saturation_window_ms=50.0)
    assert sup.saturation_samples(loop) == (20, 205)
    done = simulate_controllers(xy, loop, [TraditionalPID(), Saturating(sat)]).results
    res = sup.run(xy, loop, done)
    trips = res.events[res.events["event"] == "guard trip"]
    assert sorted(zip(trips["sample"], trips["axis"])) == [(7100, "y"), (9020, "x")]
    assert res.extra["active"][0, 7000:7010].min() == 1.0  # the touch left the learned candidate the mirror


class SaturatingThenStuck(Saturating):
    """The oracle's command until ``at``, then stuck at a far limit, reported saturated from ``at``."""

    name = "saturating"

    def __init__(self, sat, at):
        super().__init__(sat)
        self.at = at

    def run(self, xy, loop, done):
        u = PredictivePID("oracle", xy.copy(), warmup=0, horizon=5).run(xy, loop, {}).command
        u[:, self.at:] = -3.0 * np.abs(xy).max()
        return Result(command=u, mirror=mirror_filter(u, loop.mirror), extra={"saturated": self.sat.astype(float)})


def test_harmful_saturation_trips_when_its_energy_exceeds_the_pids(loop):
    """Both candidates saturated from 9000 (the PID too, so no persistence trip), the learned one doing worse:
    the trip comes at the first saturated sample whose measured 50 ms residual energy (up to k - lag) is above
    ratio x the PID's (a direct sum here); a better candidate, saturated alike, keeps the mirror."""
    xy = modes(12000, 25)
    at = 9000
    sat = np.zeros(xy.shape, bool)
    sat[:, at:] = True
    sup = supervisor("saturating", ratio=1.2, dwell_ms=5.0, window_ms=50.0, guard=np.inf, guard_hold_ms=50.0,
                     saturation_ms=5.0, saturation_window_ms=50.0, peaks=False)  # no peak fallback before the trip
    pid = simulate_controllers(xy, loop, [TraditionalPID()]).results["traditional"]
    pid = Result(pid.command, pid.mirror, extra={"saturated": sat.astype(float)})
    lag, (_, w) = target_lag(loop), sup.saturation_samples(loop)
    for cand, trips in ((Saturating(sat), False), (SaturatingThenStuck(sat, at), True)):
        done = {"traditional": pid, "saturating": cand.run(xy, loop, {})}
        res = sup.run(xy, loop, done)
        ev = res.events[(res.events["event"] == "guard trip") & (res.events["sample"] >= at)]
        assert res.extra["active"][:, at - 1].min() == 1.0  # the learned candidate had the mirror
        if not trips:
            assert len(ev) == 0
            continue
        r_p = xy - mirror_filter(done["traditional"].command, loop.mirror_model)
        r_l = xy - mirror_filter(done["saturating"].command, loop.mirror_model)
        for i, axis in enumerate("xy"):
            k = at
            while not sum(r_l[i, j] ** 2 for j in range(k - lag - w + 1, k - lag + 1)) > sum(
                    r_p[i, j] ** 2 for j in range(k - lag - w + 1, k - lag + 1)):
                k += 1
            assert int(ev[ev["axis"] == axis]["sample"].min()) == k
            assert k - at < 20  # within a few ms of the fault


def test_saturation_settings_are_checked():
    with pytest.raises(ConfigError, match="saturation_ms"):
        supervisor("feedforward", saturation_ms=-1.0)
    with pytest.raises(ConfigError, match="saturation_window_ms"):
        supervisor("feedforward", saturation_window_ms=0.0)
    with pytest.raises(ConfigError, match="fault_hold_ms"):
        supervisor("feedforward", fault_hold_ms=-1.0)
    with pytest.raises(ConfigError, match="fault_hold_ms"):
        supervisor("feedforward", fault_hold_ms=float("nan"))
    assert supervisor("feedforward", fault_hold_ms=None).fault_hold_samples(None) is None


@pytest.mark.parametrize("name", ["twin", "bandlimited", "transient"])
def test_the_pid_from_a_known_fault_to_the_evidenced_return(name):
    """Every fault kind of the default faults.inject, the default actuator and detector. The supervisor
    knows of a fault from its trip (an invalid frame ``ceil(delay / Ts)`` after it arrived); the mirror
    at the next sample still carries the learned commands' state. From the second sample after the
    trip until the learned candidate takes the mirror back, its residual is the PID's (to the DAC's
    rounding of the transfer's commands); that return comes no earlier than ``fault_wait`` after the
    last invalid frame is known (a comparison window of valid frames only), and over the 200 ms step
    (valid frames after the detector accepts the new level) it comes inside the fault window, which
    the supervisor then wins back from the PID (docs/faults.md, Measured)."""
    c = sc.make(name, duration_s=2.5)
    lp = Loop(ts=c.ts, timing=TimingModel(c.ts), mirror=mirror_tf(200.0, 0.35, c.ts), gains=PIDGains(0.5, 0.23, 2.4e-4))
    fir = fit_feedforward(c.train, lp.mirror_model, lp.timing.latency_samples, taps=32)
    sup = supervisor("feedforward_adaptive", guard=schema_default("supervisor.guard"))
    ctrls = [TraditionalPID(), AdaptiveFeedforward.from_config(fir, load_config()), sup]
    xy = c.test
    act = Actuator().centred(xy)
    after = int(round(0.1 / c.ts))
    wait = sup.fault_wait(sup.fault_hold_samples(lp), sup.samples(lp)[0])
    tripped = returned = 0
    for spec in F.specs_from_config({}):
        fr = F.inject(xy, [spec], c.ts)
        faulty = replace(lp, measured=fr.measured, valid=fr.valid, detector=F.Detector(), actuator=act)
        res = simulate_controllers(fr.truth, faulty, ctrls).results
        _, a, b = fr.windows[0]
        r_s, r_p = res["supervised"].residual(fr.truth), res["traditional"].residual(fr.truth)
        share = res["supervised"].extra["active"]
        ev = res["supervised"].events
        trips = ev[(ev["event"] == "guard trip") & (ev["sample"] >= a)].groupby("axis")["sample"].min()
        _, valid = frames_seen(fr.truth, faulty)  # the frames the supervisor was told it may trust
        for i, axis in enumerate("xy"):
            if axis not in trips or share[i, a - 1] == 0.0:
                continue  # the PID had the mirror already
            tripped += 1
            kt = int(trips[axis])
            assert kt <= b + 8, spec.kind  # known within delay + a few frames of the first invalid one
            back = np.flatnonzero(share[i, kt:] > 0.0)
            k1 = kt + int(back[0]) if back.size else xy.shape[1]
            np.testing.assert_allclose(r_s[i, kt + 2 : k1], r_p[i, kt + 2 : k1], atol=1e-3 * xy[i].std())
            if back.size:
                known = np.flatnonzero(~valid.all(axis=0)) + target_lag(lp)  # when each invalid frame is known
                assert k1 > int(known[known < k1].max()) + wait, spec.kind  # the last one before the return
            if spec.kind == "step" and k1 < b:
                returned += 1
                rs, rp = r_s[i, a:b], r_p[i, a:b]
                assert np.sqrt(np.mean(rs**2)) < np.sqrt(np.mean(rp**2)), (name, axis)
    assert tripped >= 4  # the learned candidate had the mirror when faults came
    assert returned >= 1  # and took it back inside the step's window


@pytest.mark.parametrize("n", [1, 2, 3, 5, 40])
def test_a_prefix_shorter_than_the_lags_runs_and_is_the_whole_series_prefix(loop, n):
    """On a series shorter than its lags (a per-sample loop's first steps) the supervisor runs and commands
    what it commands on those samples of the whole series (causal), invalid frames included."""
    xy = modes(600, 3)
    fir = fit_feedforward(modes(8000, 11), loop.mirror_model, loop.timing.latency_samples, taps=16)
    valid = np.ones(xy.shape, bool)
    valid[:, [0, 1, 30]] = False
    sup = supervisor("feedforward", fault_hold_ms=0.0)
    cands = [TraditionalPID(), Feedforward(fir)]

    def command(k):
        lp = replace(loop, valid=valid[:, :k])
        done = {c.name: c.run(xy[:, :k], lp, {}) for c in cands}
        return sup.run(xy[:, :k], lp, done).command

    whole = command(xy.shape[1])
    np.testing.assert_array_equal(command(n), whole[:, :n])
