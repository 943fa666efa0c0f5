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
