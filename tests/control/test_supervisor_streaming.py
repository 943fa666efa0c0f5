"""The per-sample supervisor equals the whole-segment one: powers, peaks, switches, guard trips, crossfades,
the transfer after a trip, invalid frames and saturated candidates."""

import numpy as np
import pytest

from predictive_pointing.config import schema_default
from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf
from predictive_pointing.control.adaptive import AdaptSettings, AdaptiveFeedforward, sliding_rms
from predictive_pointing.control.controllers import Loop, TraditionalPID
from predictive_pointing.control.supervisor import Supervisor, sliding_p2v
from predictive_pointing.control.supervisor_streaming import StreamingSupervisor, _MaxMin, _Window
import signal_classes as sc

TS = 0.244e-3


@pytest.fixture(scope="module")
def loop():
    return Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.23, 2.4e-4))


def test_running_window_statistics_are_the_batch_ones():
    r = np.random.default_rng(0).normal(size=700) + 5.0
    w = _Window(50)
    np.testing.assert_array_equal([w.push(v) for v in r], sliding_rms(r, 50))
    m = _MaxMin(50)
    hl = np.array([m.push(v) for v in r])
    np.testing.assert_array_equal(hl[:, 0] - hl[:, 1], sliding_p2v(r, 50))


@pytest.fixture(scope="module")
def transient(loop):
    c = sc.make("transient", duration_s=2.0)
    fir = fit_feedforward(c.train, loop.mirror_model, loop.timing.latency_samples, taps=32)
    keys = ["enabled", "mode", "memory_ms", "block", "blend", "prior_samples", "anchor", "max_condition", "holdout",
            "trust", "crossfade"]
    s = AdaptSettings.from_config({k: schema_default(f"adaptive.feedforward.{k}") for k in keys})
    done = {"traditional": TraditionalPID().run(c.test, loop, {}),
            "feedforward_adaptive": AdaptiveFeedforward(fir, s, True).run(c.test, loop, {})}
    return c.test, done


@pytest.mark.parametrize("guard, peaks, hold", [(3.0, True, 0.0), (np.inf, False, 50.0), (10.0, True, 0.0)])
def test_equals_the_batch_supervisor(loop, transient, guard, peaks, hold):
    xy, done = transient
    sup = Supervisor("feedforward_adaptive", 50.0, 1.2, 100.0, 10.0, hold, guard=guard, peaks=peaks)
    res = sup.run(xy, loop, done)
    st = StreamingSupervisor.from_supervisor(sup, loop)
    up, ul = done["traditional"].command, done["feedforward_adaptive"].command
    got = np.stack([st.step(xy[:, k], up[:, k], ul[:, k]) for k in range(xy.shape[1])], axis=1)
    np.testing.assert_array_equal(got, res.command)  # the same arithmetic in the same order
    key = lambda e: (e[1], e[0])  # noqa: E731 - the batch lists events axis by axis
    want = sorted(zip(res.events["sample"], res.events["axis"], res.events["event"], res.events["to"]), key=key)
    have = sorted(((e["sample"], e["axis"], e["event"], e["to"]) for e in st.events), key=key)
    assert have == want
    assert any(e[3] == "feedforward_adaptive" for e in want)  # it did switch to the learned one
    if guard == 3.0:
        assert any(e[2] == "guard trip" for e in want)  # and the burst tripped the guard


def _stream(sup, loop, frames, up, ul, valid=None, sat_p=None, sat_l=None):
    st = StreamingSupervisor.from_supervisor(sup, loop)
    out = [st.step(frames[:, k], up[:, k], ul[:, k], True if valid is None else valid[:, k],
                   None if sat_p is None else sat_p[:, k], None if sat_l is None else sat_l[:, k])
           for k in range(frames.shape[1])]
    return np.stack(out, axis=1), st


def _same_events(res, st):
    key = lambda e: (e[1], e[0])  # noqa: E731
    want = sorted(zip(res.events["sample"], res.events["axis"], res.events["event"], res.events["to"]), key=key)
    have = sorted(((e["sample"], e["axis"], e["event"], e["to"]) for e in st.events), key=key)
    assert have == want
    return want


@pytest.mark.parametrize("fault_hold_ms", [None, 0.0, 30.0])
def test_invalid_frames_as_the_faulted_simulation(loop, transient, fault_hold_ms):
    """Frames flagged invalid (and NaN frames) are held and trip the guard, as simulate_controllers with
    loop.valid does it: the same commands, bit for bit, and the same events; with fault_hold_ms the
    learned candidate returns between the faults (the wait after an invalid frame alone)."""
    from dataclasses import replace

    from predictive_pointing.control.controllers import simulate_controllers
    from predictive_pointing.control.faults import inject

    xy, _ = transient
    fr = inject(xy, [{"kind": "blackout", "start_s": 0.6, "duration_ms": 20.0},
                     {"kind": "missing", "start_s": 1.2, "duration_ms": 300.0, "rate": 0.1, "seed": 3}], TS)
    measured = fr.measured.copy()
    measured[:, 900] = np.nan  # a NaN frame the camera did not flag
    valid = fr.valid.copy()
    valid[:, 1500] = False  # a flagged frame that still has a value
    sup = Supervisor("feedforward_adaptive", 50.0, 1.2, 100.0, 10.0, 0.0, guard=10.0, guard_hold_ms=100.0,
                     fault_hold_ms=fault_hold_ms)
    c = sc.make("transient", duration_s=2.0)
    fir = fit_feedforward(c.train, loop.mirror_model, loop.timing.latency_samples, taps=32)
    keys = ["enabled", "mode", "memory_ms", "block", "blend", "prior_samples", "anchor", "max_condition", "holdout",
            "trust", "crossfade"]
    s = AdaptSettings.from_config({k: schema_default(f"adaptive.feedforward.{k}") for k in keys})
    sim = simulate_controllers(fr.truth, replace(loop, measured=measured, valid=valid),
                               [TraditionalPID(), AdaptiveFeedforward(fir, s, True), sup]).results
    res = sim["supervised"]
    got, st = _stream(sup, loop, measured, sim["traditional"].command, sim["feedforward_adaptive"].command, valid)
    np.testing.assert_array_equal(got, res.command)
    want = _same_events(res, st)
    assert sum(e[2] == "guard trip" for e in want) >= 2  # the faults tripped it
    end = int(round(0.62 / TS)) + sup.decision_lag(loop) - 1  # the blackout's last frame is known then
    back = min(e[0] for e in want if e[2] == "switch" and e[3] == "feedforward_adaptive" and e[0] > end)
    wait = st.trip_wait if fault_hold_ms is None else st.fault_wait
    assert back - 1 >= end - 1 + wait  # decided no earlier than the wait after the last invalid frame is known
    assert back < 1.2 / TS  # and back between the blackout and the drops


@pytest.mark.parametrize("saturation_ms, trips", [(0.0, [(5000, "x"), (6500, "x"), (7800, "x")]),
                                                   (5.0, [(7820, "x")])])
def test_saturation_trips_as_the_batch(loop, transient, saturation_ms, trips):
    """The learned candidate's saturated samples (where the PID's are not) trip both forms alike: every one
    with saturation_ms 0; with 5 ms (20 samples) of 50 ms only the 21st of a persistent episode, not the
    brief touches (3 samples, 1 sample)."""
    from predictive_pointing.control.controllers import Result

    xy, done = transient
    sat_l = np.zeros(xy.shape, bool)
    sat_l[:, 5000:5003], sat_l[0, 6500], sat_l[0, 7800:7860] = True, True, True
    sat_p = np.zeros(xy.shape, bool)
    sat_p[1, 5000:5003] = True
    cands = {"traditional": Result(done["traditional"].command, done["traditional"].mirror,
                                   extra={"saturated": sat_p.astype(float)}),
             "feedforward_adaptive": Result(done["feedforward_adaptive"].command, done["feedforward_adaptive"].mirror,
                                            extra={"saturated": sat_l.astype(float)})}
    sup = Supervisor("feedforward_adaptive", 50.0, 1.2, 100.0, 10.0, 0.0, guard=np.inf, guard_hold_ms=50.0,
                     saturation_ms=saturation_ms, saturation_window_ms=50.0)
    res = sup.run(xy, loop, cands)
    got, st = _stream(sup, loop, xy, cands["traditional"].command, cands["feedforward_adaptive"].command,
                      sat_p=sat_p, sat_l=sat_l)
    np.testing.assert_array_equal(got, res.command)
    want = _same_events(res, st)
    assert sorted(e[:2] for e in want if e[2] == "guard trip") == trips  # y: the PID saturated too


def test_saturation_defaults_are_the_schema_ones(loop):
    """Built without saturation arguments (as a bundle's runtime builds it), the tolerance is the configured one."""
    sup = Supervisor("feedforward_adaptive", 50.0, 1.2, 100.0, 10.0, 0.0)
    st = StreamingSupervisor.from_supervisor(sup, loop)
    bare = StreamingSupervisor("feedforward_adaptive", st.window, st.dwell, st.blend, st.hold, st.guard_hold, st.ratio,
                               st.peaks, st.guard, st.guard_w, st.lag, st.guard_lag, *st.mirror, TS)
    assert (bare.sat_allowed, bare.sat_window) == (st.sat_allowed, st.sat_window) == sup.saturation_samples(loop)
    assert bare.fault_hold == st.fault_hold == sup.fault_hold_samples(loop)
    assert bare.fault_wait == st.fault_wait
    assert st.sat_allowed == round(schema_default("supervisor.saturation_ms") / (TS * 1e3))


def test_harmful_saturation_as_the_batch(loop, transient):
    """Both candidates saturated from 7000 (no persistence trip), the learned command stuck far off: the energy
    comparison trips both forms on the same sample, with the same commands bit for bit."""
    from predictive_pointing.control.controllers import Result
    from predictive_pointing.control.feedforward import mirror_filter

    xy, done = transient
    ul = done["feedforward_adaptive"].command.copy()
    ul[:, 7000:] = -3.0 * np.abs(xy).max()
    sat = np.zeros(xy.shape, bool)
    sat[:, 7000:] = True
    cands = {"traditional": Result(done["traditional"].command, done["traditional"].mirror,
                                   extra={"saturated": sat.astype(float)}),
             "feedforward_adaptive": Result(ul, mirror_filter(ul, loop.mirror), extra={"saturated": sat.astype(float)})}
    sup = Supervisor("feedforward_adaptive", 50.0, 1.2, 100.0, 10.0, 0.0, guard=np.inf, peaks=False)
    res = sup.run(xy, loop, cands)
    got, st = _stream(sup, loop, xy, cands["traditional"].command, ul, sat_p=sat, sat_l=sat)
    np.testing.assert_array_equal(got, res.command)
    want = _same_events(res, st)
    trips = [e for e in want if e[2] == "guard trip" and e[0] >= 7000]
    assert trips and all(e[0] < 7020 for e in trips)


# ---- the mirror's limits after the blend (Supervisor.run with loop.actuator) ----------------------------------
def test_the_actuated_transfer_is_the_batch_transfer():
    """The blend through the actuator and the transfer at each trip, one sample at a time (ActuatedTransfer), equal
    Actuator.apply of the whole blend followed by supervisor.transfer, bit for bit, with trips close enough that
    their corrections and clipped continuations overlap (a later trip's continuation ends on an earlier one's
    commands): the stroke, a 12-bit DAC and slew limits from none to one that clips most corrections."""
    from predictive_pointing.control.actuator import Actuator
    from predictive_pointing.control.adaptive_streaming import df2t_filter
    from predictive_pointing.control.closed_loop import tf_coefficients
    from predictive_pointing.control.supervisor import transfer
    from predictive_pointing.control.supervisor_streaming import ActuatedTransfer

    rng = np.random.default_rng(5)
    n, k = 2000, np.arange(2000)
    most = 0
    for trial, (slew, bits) in enumerate([(None, 0), (1.0, 12), (3.0, 0), (10.0, 12), (None, 12), (1.0, 0)]):
        act = Actuator(stroke=2.0, slew_per_ms=slew, dac_bits=bits).centred(np.full((2, 1), 0.1 * trial))
        lp = Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.23, 2.4e-4),
                  actuator=act)
        u_p = np.cumsum(rng.normal(0, 0.015, (2, n)), axis=1)
        u_l = np.where(np.sin(2 * np.pi * rng.uniform(50, 400) * k * TS) > 0, 1.3, -1.3) + rng.normal(0, 0.2, (2, n))
        a = (rng.uniform(size=(2, n)) > 0.3).astype(float)
        blended = (1 - a) * u_p + a * u_l
        trip_at = [sorted(set(rng.integers(5, n, 6).tolist()
                              + [int(x) + d for x in rng.integers(5, n - 200, 2) for d in (0, 1, 3, 7, 40)]))
                   for _ in range(2)]
        v0, s0 = act.apply(blended, TS)
        want, want_sat = transfer(v0, u_p, blended, trip_at, lp, s0)
        _, am = tf_coefficients(lp.mirror_model)
        wb, wa, _ = df2t_filter(np.r_[1.0, np.zeros(am.size - 1)], am)
        got, sat = np.empty((2, n)), np.empty((2, n), bool)
        for r in range(2):
            lo, hi = act.axis(r).bounds(1)
            t = ActuatedTransfer(lo[0], hi[0], act.quantum, act.slew_per_sample(TS), wb, wa, am.size - 1)
            trips = set(trip_at[r])
            for j in range(n):
                if j in trips:
                    t.trip(j)
                got[r, j], sat[r, j] = t.step(j, float(blended[r, j]), float(u_p[r, j]))
                most = max(most, len(t.layers))
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(sat, want_sat)
        assert np.count_nonzero(want != v0) > len(trip_at[0]) + len(trip_at[1])  # the transfers changed the commands
    assert most >= 3  # transfers of several trips at once


@pytest.fixture(scope="module")
def windup(loop):
    """The windup scenario of docs/faults.md on the transient class: a stroke of 1.5 x the segment's P2V, a step of
    2 x P2V held 200 ms (from 1 s); the adaptive feedforward as the learned candidate."""
    c = sc.make("transient", duration_s=2.0)
    fir = fit_feedforward(c.train, loop.mirror_model, loop.timing.latency_samples, taps=32)
    keys = ["enabled", "mode", "memory_ms", "block", "blend", "prior_samples", "anchor", "max_condition", "holdout",
            "trust", "crossfade"]
    s = AdaptSettings.from_config({k: schema_default(f"adaptive.feedforward.{k}") for k in keys})
    xy = c.test.copy()
    p2v = np.ptp(c.test, axis=1)
    k0, hold = int(round(1.0 / TS)), int(round(0.2 / TS))
    xy[:, k0:k0 + hold] += 2.0 * p2v[:, None]
    return xy, float(1.5 * p2v.max()), c.test, fir, s


@pytest.mark.parametrize("faults", [False, True])
@pytest.mark.parametrize("limits", [{"slew_per_ms": None, "dac_bits": 0}, {"slew_per_ms": 20.0, "dac_bits": 12}])
def test_actuated_supervisor_as_the_batch(loop, windup, limits, faults):
    """With loop.actuator (the windup scenario; the stroke, or the stroke with a slew limit and a 12-bit DAC), with and
    without invalid frames: the per-sample supervisor's commands, saturated flags and events equal the batch's
    (simulate_controllers), bit for bit; saturation trips by both rules (persistent saturation where the PID's
    is not, and harmful saturation where the PID's is too), transfers whose corrections the actuator clipped and
    that went on past the mirror's order."""
    from dataclasses import replace

    from predictive_pointing.control.actuator import Actuator
    from predictive_pointing.control.adaptive import target_lag
    from predictive_pointing.control.controllers import simulate_controllers
    from predictive_pointing.control.faults import inject
    from predictive_pointing.control.feedforward import mirror_filter

    xy, stroke, clean, fir, s = windup
    act = Actuator(stroke=stroke, **limits).centred(clean)  # a fixed centre (the bench's manifest one)
    lp, frames, valid = replace(loop, actuator=act), xy, None
    if faults:
        fr = inject(xy, [{"kind": "blackout", "start_s": 0.6, "duration_ms": 20.0},
                         {"kind": "missing", "start_s": 1.5, "duration_ms": 200.0, "rate": 0.1, "seed": 3}], TS)
        frames, valid = fr.measured.copy(), fr.valid.copy()
        frames[:, 900] = np.nan  # a NaN frame the camera did not flag
        lp = replace(lp, measured=frames, valid=valid)
    sup = Supervisor("feedforward_adaptive", 50.0, 1.2, 100.0, 10.0, 0.0, guard=10.0, guard_hold_ms=100.0)
    sim = simulate_controllers(xy, lp, [TraditionalPID(), AdaptiveFeedforward(fir, s, True), sup]).results
    res, pid, ff = sim["supervised"], sim["traditional"], sim["feedforward_adaptive"]
    sat_p, sat_l = pid.extra["saturated"] > 0, ff.extra["saturated"] > 0
    st = StreamingSupervisor.from_supervisor(sup, lp)
    got, sat = [], []
    for k in range(xy.shape[1]):
        got.append(st.step(frames[:, k], pid.command[:, k], ff.command[:, k], True if valid is None else valid[:, k],
                           sat_p[:, k], sat_l[:, k]))
        sat.append(st.sat)
    got, sat = np.array(got).T, np.array(sat).T
    np.testing.assert_array_equal(got, res.command)
    np.testing.assert_array_equal(sat, res.extra["saturated"] > 0)
    want = _same_events(res, st)
    # what tripped: the saturation rules (both), and the transfers through the limits
    r_p = xy - mirror_filter(pid.command, lp.mirror_model)  # (the held frames where invalid: see below)
    if faults:
        from predictive_pointing.control.controllers import frames_seen

        seen, _ = frames_seen(xy, lp)
        r_p = seen - mirror_filter(pid.command, lp.mirror_model)
        r_l = seen - mirror_filter(ff.command, lp.mirror_model)
    else:
        r_l = xy - mirror_filter(ff.command, lp.mirror_model)
    harm = sup.harm(r_p, r_l, sup.saturation_samples(lp)[1], target_lag(lp))
    a = res.extra["active"]
    v0, _ = act.apply((1 - a) * pid.command + a * ff.command, TS)
    trips = [(k, "xy".index(ax)) for k, ax, kind, _ in want if kind == "guard trip"]
    assert any(sat_l[r, k] and not sat_p[r, k] and not harm[r, k] for k, r in trips)  # persistent saturation
    assert any(sat_l[r, k] and sat_p[r, k] and harm[r, k] for k, r in trips)  # harmful saturation (the PID's too)
    assert any(res.extra["saturated"][r, k] > 0 for k, r in trips)  # the actuator clipped a transfer's correction
    order = st.order
    assert any(np.any(res.command[r, k + order:k + 40] != v0[r, k + order:k + 40]) for k, r in trips)  # and it went on
