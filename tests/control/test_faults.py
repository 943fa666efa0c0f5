"""Sensor faults: the injection of each kind, the causal detector and the held input."""

import numpy as np
import pytest

from predictive_pointing.config import schema_default
from predictive_pointing.control import faults as F
from predictive_pointing.errors import ConfigError

from schema_defaults import assert_schema_defaults  # noqa: E402 (tests/helpers)

TS = 0.244e-3


def wave(n=8000, seed=0, noise=0.01):
    t = np.arange(n) * TS
    rng = np.random.default_rng(seed)
    return np.vstack([3 + np.sin(2 * np.pi * 23 * t), -1 + 0.5 * np.cos(2 * np.pi * 41 * t)]) + noise * rng.normal(size=(2, n))


def test_defaults_are_the_schemas():
    assert_schema_defaults(F.Detector, {k: f"faults.detector.{k}" for k in
                                        ("enabled", "stale", "outlier_sigma", "memory_ms", "max_reject_ms")})
    items = schema_default("faults.inject")
    # the default set has one of each camera kind (a readback dropout needs downstream sensing with a readback)
    assert sorted({d["kind"] for d in items}) == sorted(set(F.KINDS) - set(F.READBACK))
    from predictive_pointing.config import _schema

    enum = _schema()["properties"]["faults"]["properties"]["inject"]["items"]["properties"]["kind"]["enum"]
    assert sorted(enum) == sorted(F.KINDS)
    spec = F.FaultSpec("blackout", 1.0, 10.0)
    assert (spec.magnitude, spec.rate, spec.seed) == (1.0, 1.0, 0)
    assert [s.kind for s in F.specs_from_config({})] == [d["kind"] for d in items]


def test_bad_specs_name_the_key():
    with pytest.raises(ConfigError, match="faults.inject: kind 'dropout'"):
        F.FaultSpec("dropout", 1.0, 10.0)
    with pytest.raises(ConfigError, match="faults.inject: unknown key 'length'"):
        F.FaultSpec.from_dict({"kind": "step", "start_s": 0.1, "length": 3})
    with pytest.raises(ConfigError, match="after the segment's end"):
        F.inject(wave(100), [F.FaultSpec("step", 1.0, 1.0)], TS)


@pytest.mark.parametrize("kind", F.KINDS)
def test_each_kind_changes_what_it_should(kind):
    xy = wave()
    fr = F.inject(xy, [F.FaultSpec(kind, 0.5, 20.0, magnitude=2.0, rate=0.5 if kind in ("missing", "stale") else 1.0)], TS)
    _, a, b = fr.windows[0]
    assert (a, b) == (2049, 2049 + 82)
    outside = np.r_[0:a, b:xy.shape[1]]
    np.testing.assert_array_equal(fr.measured[:, outside], fr.truth[:, outside])
    assert fr.valid[:, outside].all()
    win = slice(a, b)
    if kind == "step":
        np.testing.assert_allclose(fr.truth[:, win] - xy[:, win], np.broadcast_to(2.0 * np.ptp(xy, axis=1)[:, None], (2, b - a)))
        np.testing.assert_array_equal(fr.measured, fr.truth)
    else:
        np.testing.assert_array_equal(fr.truth, xy)
    if kind in F.FLAGGED:
        assert np.array_equal(~fr.valid, np.isnan(fr.measured))
        assert (~fr.valid[:, win]).all() if kind == "blackout" else 0.3 < (~fr.valid[0, win]).mean() < 0.7
    else:
        assert fr.valid.all() and np.all(np.isfinite(fr.measured))
    if kind == "stuck":
        assert np.all(fr.measured[:, win] == xy[:, a - 1:a])
    if kind == "stale":
        rep = np.all(fr.measured[:, a:b] == fr.measured[:, a - 1:b - 1], axis=0)
        assert 0.3 < rep.mean() < 0.7
    if kind == "outlier":
        np.testing.assert_allclose(np.abs(fr.measured[:, win] - xy[:, win]), np.broadcast_to(2.0 * np.ptp(xy, axis=1)[:, None], (2, b - a)))


def test_the_same_seed_draws_the_same_frames():
    xy = wave()
    a = F.inject(xy, [F.FaultSpec("missing", 0.2, 50.0, rate=0.3, seed=4)], TS)
    b = F.inject(xy, [F.FaultSpec("missing", 0.2, 50.0, rate=0.3, seed=4)], TS)
    c = F.inject(xy, [F.FaultSpec("missing", 0.2, 50.0, rate=0.3, seed=5)], TS)
    assert np.array_equal(a.valid, b.valid) and not np.array_equal(a.valid, c.valid)


def test_detector_keeps_every_clean_frame():
    xy = wave(20000)
    assert F.detect(xy, np.ones(xy.shape, bool), TS).all()


@pytest.mark.parametrize("kind", ["stale", "stuck", "outlier"])
def test_detector_flags_what_the_camera_does_not(kind):
    xy = wave()
    spec = F.FaultSpec(kind, 0.5, 0.0 if kind == "outlier" else 20.0, magnitude=3.0, rate=0.5 if kind == "stale" else 1.0)
    fr = F.inject(xy, [spec], TS)
    ok = F.detect(fr.measured, fr.valid, TS)
    changed = np.any(fr.measured != xy, axis=0)
    assert np.array_equal(~ok[0], changed) and np.array_equal(ok[0], ok[1])
    assert changed.sum() >= 1


def test_detector_accepts_a_real_step_after_max_reject():
    xy = wave()
    fr = F.inject(xy, [F.FaultSpec("step", 0.5, 200.0, magnitude=0.5)], TS)
    ok = F.detect(fr.measured, fr.valid, TS)
    rejected = np.nonzero(~ok[0])[0]
    max_rej = int(round(schema_default("faults.detector.max_reject_ms") * 1e-3 / TS))
    _, a, b = fr.windows[0]
    assert set(rejected) <= set(range(a, a + max_rej)) | set(range(b, b + max_rej))
    assert ok[:, a + max_rej + 1:b].all()  # the new level is trusted


def test_detector_is_causal():
    xy = wave()
    fr = F.inject(xy, [F.FaultSpec("outlier", 0.3, 30.0, magnitude=1.0, rate=0.2)], TS)
    ok = F.detect(fr.measured, fr.valid, TS)
    later = fr.measured.copy()
    later[:, 3000:] += np.random.default_rng(1).normal(0, 5, size=later[:, 3000:].shape)
    ok2 = F.detect(later, fr.valid, TS)
    assert np.array_equal(ok[:, :3000], ok2[:, :3000])


def test_detector_off_trusts_every_finite_frame():
    fr = F.inject(wave(), [F.FaultSpec("stuck", 0.5, 20.0)], TS)
    assert F.detect(fr.measured, fr.valid, TS, F.Detector(enabled=False)).all()


def test_hold_last_valid_is_causal_and_starts_on_the_first_valid():
    x = np.array([[np.nan, 1.0, 2.0, np.nan, np.nan, 5.0], [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]])
    valid = np.isfinite(x)
    valid[1, 4] = False
    np.testing.assert_array_equal(F.hold_last_valid(x, valid), [[1, 1, 2, 2, 2, 5], [0, 1, 2, 3, 3, 5]])
    with pytest.raises(ConfigError, match="no valid frame"):
        F.hold_last_valid(x, np.zeros_like(valid))


def test_fault_rows_measure_every_controller_about_one_centre():
    """Two controllers whose residuals are the same over the fault's windows have the same RMS there,
    even where their fault-free means differ (the centre is the fault-free traditional PID's mean)."""
    from types import SimpleNamespace

    from predictive_pointing.control.controllers import Result

    n = 4000
    xy = wave(n)
    rng = np.random.default_rng(1)
    r_pid = 0.1 * rng.normal(size=(2, n)) + 0.01  # fault-free residuals: PID mean 0.01, the other 0.21
    r_other = r_pid.copy()
    r_other[:, :2000] += 0.4

    def res(r):
        return Result(command=np.zeros((2, n)), mirror=xy - r)

    clean = F._Clean(xy, {"traditional": res(r_pid), "other": res(r_other)}, 100)
    sim = SimpleNamespace(results={"traditional": res(r_pid), "other": res(r_pid)}, valid_from=100)  # same under the fault
    cfg = {"after_ms": 100.0, "recovery_window_ms": 10.0, "recovery_tol": 0.1}
    rows = F.fault_rows("s", "blackout", (2500, 2600), xy, sim, clean, np.ones((2, n), bool), None, TS, cfg, 1.0, 0.6, 24.0)
    by = {(r["controller"], r["axis"]): r for r in rows}
    for axis in "xy":
        for col in ("rms_fault", "rms_after", "p2v_fault", "p2v_after"):
            assert by[("other", axis)][col] == by[("traditional", axis)][col]
        mu = r_pid[0 if axis == "x" else 1, 100:].mean()
        want = np.sqrt(np.mean((r_pid[0 if axis == "x" else 1, 2500:2600] - mu) ** 2))
        assert by[("traditional", axis)]["rms_fault"] == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("kind", ["missing", "stale", "outlier", "blackout", "step", "stuck"])
def test_reading_map_of_the_beam_is_what_inject_delivers(kind):
    """Downstream the faults act on any reading through F.reading_map; on the beam itself it is inject's."""
    xy = wave()
    specs = [F.FaultSpec(kind, 1.0, 200.0 if kind in ("missing", "stale", "step") else 20.0, magnitude=3.0,
                              rate=0.3 if kind in ("missing", "stale") else 1.0),
             F.FaultSpec("stale", 1.5, 50.0, rate=0.5), F.FaultSpec("missing", 1.52, 20.0, rate=0.5)]
    fr = F.inject(xy, specs, TS)
    fm = F.reading_map(xy, specs, TS)
    np.testing.assert_array_equal(fm.apply(fr.truth), fr.measured)
    np.testing.assert_array_equal(fm.valid, fr.valid)
    assert fm.readback is None and np.all(fm.src <= np.arange(xy.shape[1]))
    np.testing.assert_array_equal(fm.apply(fr.truth[:, :5000]), fr.measured[:, :5000])  # a prefix: causal


def test_readback_dropout_is_a_kind_that_leaves_the_camera_alone():
    xy = wave()
    spec = F.FaultSpec.from_dict({"kind": "readback_dropout", "start_s": 1.0, "duration_ms": 30.0})
    fr = F.inject(xy, [spec], TS)
    np.testing.assert_array_equal(fr.measured, xy)
    assert fr.valid.all() and fr.windows == [("readback_dropout",) + spec.window(TS, xy.shape[1])]
    fm = F.reading_map(xy, [spec], TS)
    a, b = spec.window(TS, xy.shape[1])
    assert not fm.readback[a:b].any() and fm.readback[:a].all() and fm.readback[b:].all()
    np.testing.assert_array_equal(fm.apply(xy), xy)


def test_detector_checks_staleness_on_the_camera_frames():
    """Downstream the camera delivers the residual: a repeat there is stale even where d_hat moved."""
    xy = wave()
    frames = xy.copy()
    frames[:, 3001] = frames[:, 3000]
    valid = np.ones(xy.shape, bool)
    assert F.detect(xy, valid, TS).all()
    flags = F.detect(xy, valid, TS, frames=frames)
    assert not flags[:, 3001].any() and flags.sum() == flags.size - 2


@pytest.mark.parametrize("readback", [False, True])
def test_study_segment_runs_downstream(readback):
    """control.sensing: downstream: the study injects the faults on the sensor's reading inside the loop
    (run_faulted_sensed), with and without the readback: every row finite and bounded, the faults'
    frames distrusted, a readback dropout only with the readback, and anti-windup recovers faster."""
    from dataclasses import replace

    from predictive_pointing.config import load_config
    from predictive_pointing.control import PIDGains, TimingModel, mirror_tf
    from predictive_pointing.control.controllers import Loop, TraditionalPID

    xy = wave(12300, noise=0.05)
    G = mirror_tf(200.0, 0.35, TS)
    loop = Loop(TS, TimingModel(TS), mirror_tf(190.0, 0.35, TS), PIDGains(0.5, 0.23, 2.4e-4), mirror_model=G,
                sensing="downstream", residual_gains=PIDGains(0.15, 0.08, 1e-4), mirror_readback=readback)
    cfg = load_config({"faults": {"inject": [{"kind": "missing", "start_s": 1.0, "duration_ms": 100.0, "rate": 0.2},
                                             {"kind": "stuck", "start_s": 1.0, "duration_ms": 20.0},
                                             {"kind": "readback_dropout", "start_s": 1.0, "duration_ms": 30.0}]}})
    pid = TraditionalPID()
    rows = F.study_segment(xy, TS, "s", loop, [pid], cfg,
                           windup_controllers=[pid, TraditionalPID("traditional_no_antiwindup", anti_windup=False)])
    faults_seen = {r["fault"] for r in rows}
    assert faults_seen == ({"missing", "stuck", "windup"} | ({"readback_dropout"} if readback else set()))
    for r in rows:
        assert np.isfinite([r[k] for k in ("rms_fault", "rms_after", "peak_command", "max_abs_residual")]).all()
        assert r["bounded"], r
    assert all(r["invalid_frames"] > 0 for r in rows if r["fault"] in ("missing", "stuck"))
    w = {(r["controller"], r["axis"]): r["recovery_ms"] for r in rows if r["fault"] == "windup"}
    for axis in "xy":
        assert 2 * w[("traditional", axis)] <= w[("traditional_no_antiwindup", axis)]
