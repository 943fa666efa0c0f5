"""Per-sample controllers from a bundle reproduce the whole-segment simulation (lfilter, interp, FIR)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import lfilter, lfilter_zi

from predictive_pointing.control.timing import TimingModel
from predictive_pointing.deploy import runtime
from predictive_pointing.deploy.replay import simulate_signal
from tiny_bundle import TS, build, recorded_xy


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    return build(tmp_path_factory.getbasetemp() / "deploy")


def test_lfilter_per_sample_is_scipy():
    rng = np.random.default_rng(1)
    b, a = np.array([0.2, -0.1, 0.05, 0.01]), np.array([1.0, -1.2, 0.5, -0.1])
    x = 100 + rng.normal(size=2000)
    ref = lfilter(b, a, x, zi=lfilter_zi(b, a) * x[0])[0]
    f = runtime.LFilter(b, a)
    f.start(x[0])
    got = np.array([f.step(v) for v in x])
    np.testing.assert_array_equal(got, ref)  # same operations in the same order
    f.start(0.0, "rest")
    np.testing.assert_array_equal([f.step(v) for v in x], lfilter(b, a, x))


def test_delayed_reference_is_interp():
    rng = np.random.default_rng(2)
    xy = rng.normal(size=(2, 300))
    for delay_ms in (0.6, 0.488, 0.0):
        tm = TimingModel(ts=TS, delay_ms=delay_ms)
        d = runtime.DelayedReference(tm.delay_samples)
        got = np.array([d.push(x, y) for x, y in xy.T]).T
        np.testing.assert_array_equal(got, tm.delayed(xy))


@pytest.mark.parametrize("name", ["traditional", "persistence", "linear", "feedforward", "lqg"])
def test_float64_paths_equal_simulation(tiny, name):
    cfg, res = tiny
    xy = recorded_xy(res)
    want = simulate_signal(cfg, res, xy, TS, name)
    got = runtime.load_controller(res / "export" / name).run(xy)
    assert np.max(np.abs(got - want)) <= 1e-9


@pytest.mark.parametrize("engine", ["streaming", "onnx"])
@pytest.mark.parametrize("name", ["patchmlp", "feedforward_neural", "patchmlp_control"])
def test_networks_equal_simulation(tiny, name, engine):
    cfg, res = tiny
    xy = recorded_xy(res)
    want = simulate_signal(cfg, res, xy, TS, name)
    got = runtime.load_controller(res / "export" / name, engine=engine).run(xy)
    assert np.max(np.abs(got - want) / np.abs(want).max(axis=1, keepdims=True)) <= 1e-5


@pytest.mark.parametrize("kind", ["transient", "line_onset", "units", "quantized"])
def test_other_signal_classes(tiny, kind):
    """A step and burst, a line switched on mid-series, other units: still the simulation's commands."""
    import signal_classes

    cfg, res = tiny
    sc = signal_classes.make(kind, duration_s=0.6)
    assert sc.ts == pytest.approx(TS, rel=1e-9)
    xy = sc.test
    for name in ("traditional", "linear", "feedforward", "lqg"):
        want = simulate_signal(cfg, res, xy, TS, name)
        got = runtime.load_controller(res / "export" / name).run(xy)
        assert np.max(np.abs(got - want)) <= 1e-9 * max(1.0, np.abs(want).max()), name


def test_sos_per_sample_is_sosfilt():
    from scipy.signal import butter, sosfilt, sosfilt_zi

    sos = butter(4, 0.1, output="sos")
    x = 3 + np.random.default_rng(3).normal(size=1000)
    f = runtime.SOSFilter(sos)
    f.start(x[0])
    np.testing.assert_array_equal([f.step(v) for v in x], sosfilt(sos, x, zi=sosfilt_zi(sos) * x[0])[0])


def test_bundle_loads_without_training_or_control_code(tiny):
    _, res = tiny
    code = ("import sys; from predictive_pointing.deploy.runtime import load_controller; "
            f"c = load_controller({str(res / 'export' / 'patchmlp')!r}); c.step(1.0, 2.0); "
            "bad = [m for m in sys.modules if m.startswith(('predictive_pointing.model.train', "
            "'predictive_pointing.control', 'predictive_pointing.forecast', 'control'))]; print(bad); "
            "sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.fixture(scope="session")
def adaptive(tiny, tmp_path_factory):
    """Bundles of the time-varying default controllers from the tiny run (a guard tight enough to trip)."""
    from predictive_pointing.config import load_config
    from predictive_pointing.deploy.export import export_bundles
    from tiny_bundle import CFG

    _, res = tiny
    cfg = load_config({**CFG, "controllers": ["feedforward", "feedforward_adaptive", "linear_adaptive", "supervised"],
                       "adaptive": {"feedforward": {"block": 128}, "linear": {"block": 128}},
                       "supervisor": {"guard": 1.0}})
    out = tmp_path_factory.mktemp("adaptive_export")
    export_bundles(cfg, res, out, controllers=["feedforward_adaptive", "linear_adaptive", "supervised"])
    return cfg, res, out


@pytest.mark.parametrize("signal", ["recorded", "transient"])
@pytest.mark.parametrize("name", ["feedforward_adaptive", "linear_adaptive", "supervised"])
def test_time_varying_bundles_equal_simulation(adaptive, name, signal):
    import signal_classes as sc

    cfg, res, out = adaptive
    xy = recorded_xy(res) if signal == "recorded" else sc.make("transient", duration_s=1.5).test
    want = simulate_signal(cfg, res, xy, TS, name)
    ctl = runtime.load_controller(out / name)
    got = ctl.run(xy)
    assert np.max(np.abs(got - want)) <= 1e-9
    refits = ctl.log if name == "linear_adaptive" else ctl.ff.log
    units = 1 if name == "linear_adaptive" else 2  # the linear predictor: one regressor shared by both axes
    assert len(refits) >= units * (xy.shape[1] // 128 - 2)  # across refits
    if signal == "transient":
        assert not all(e["accepted"] for e in refits)  # a rejected refit too
    if name == "supervised" and signal == "transient":
        kinds = {e["event"] for e in ctl.sup.events}
        assert kinds == {"switch", "guard trip"}  # switches and a guard trip, reproduced


def invalid_mask(n: int) -> np.ndarray:
    """Invalid frames: one early (before any forecast), a short gap on x only, one on both axes shorter and one
    longer than the bridges (horizon, L + 1), and an isolated frame just after a gap."""
    valid = np.ones((2, n), dtype=bool)
    valid[:, 4] = False
    valid[0, 900:910] = False
    valid[:, 1500:1503] = False
    valid[:, 1506] = False
    valid[:, 2000:2040] = False
    return valid


def garbage(xy: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """What the camera may send in a frame it flags invalid: NaN and absurd numbers."""
    out = xy.copy()
    bad = np.argwhere(~valid)
    out[bad[:, 0], bad[:, 1]] = np.where(bad[:, 1] % 2 == 0, np.nan, 1e6)
    return out


@pytest.mark.parametrize("name,tol", [("traditional", 1e-9), ("persistence", 1e-9), ("linear", 1e-9),
                                      ("feedforward", 1e-9), ("lqg", 1e-9), ("patchmlp", 1e-5),
                                      ("feedforward_neural", 1e-5), ("patchmlp_control", 1e-5)])
def test_invalid_frames_equal_the_faulted_simulation(tiny, name, tol):
    """valid = 0 or NaN: the held frame, the bridges of the predictive PIDs and the feedforward, as
    simulate_controllers with loop.valid (controllers.run_faulted); the garbage never reaches a command."""
    cfg, res = tiny
    xy = recorded_xy(res)
    valid = invalid_mask(xy.shape[1])
    bad = garbage(xy, valid)
    want = simulate_signal(cfg, res, bad, TS, name, valid=valid)
    ctl = runtime.load_controller(res / "export" / name)
    got = ctl.run(bad, valid)
    scale = np.abs(want).max(axis=1, keepdims=True)
    assert np.max(np.abs(got - want) / (scale if tol > 1e-9 else 1.0)) <= tol
    clean = simulate_signal(cfg, res, xy, TS, name)
    assert np.max(np.abs(want - clean)) > 1e-6  # the invalid frames changed the commands (a real test)


@pytest.mark.parametrize("name", ["feedforward_adaptive", "linear_adaptive", "supervised"])
def test_time_varying_bundles_on_invalid_frames(adaptive, name):
    """The adaptive controllers do not learn from targets that saw an invalid frame, as the simulation."""
    cfg, res, out = adaptive
    xy = recorded_xy(res)
    valid = invalid_mask(xy.shape[1])
    bad = garbage(xy, valid)
    ctl = runtime.load_controller(out / name)
    if name == "supervised" and not ctl.sup_valid:
        pytest.skip("the per-sample supervisor takes no valid flag yet (control/supervisor_streaming.py)")
    want = simulate_signal(cfg, res, bad, TS, name, valid=valid)
    got = ctl.run(bad, valid)
    assert np.max(np.abs(got - want)) <= 1e-9


def test_lqg_bridge_pieces_are_the_simulations():
    """The bench's LQG bridge: the measurement row found from the state space is the design's, its level
    memory is the simulation's; a bundle without the row (dead time 0) refuses an invalid frame by name."""
    import damped_modes

    from predictive_pointing.control import lqg
    from predictive_pointing.control.mirror import mirror_tf

    ts = damped_modes.TS
    d = lqg.design(damped_modes.modes(20000, 0), ts, 4, mirror_tf(200.0, 0.35, ts), lqg.LQGSettings(nperseg=4096))
    for ax in d.axes:
        np.testing.assert_array_equal(runtime.lqg_measurement_row(ax.Ac, ax.Bc, 4), ax.meas)
        np.testing.assert_array_equal(runtime.lqg_measurement_row(ax.Ac, ax.Bc, 0, given=ax.meas), ax.meas)
        assert runtime.lqg_measurement_row(ax.Ac, ax.Bc, 0) is None
    for k in ("LEVEL_MEMORY_MS", "GUARD_SHORT_MS", "GUARD_LONG_MS", "GUARD_RATIO"):
        assert getattr(runtime.LQGController, k) == getattr(lqg, k), k


def test_lqg_invalid_frames_bridge_not_hold(tiny):
    """The bundle's lqg bridges a blackout as the simulation does, and that is not the held frame's command."""
    cfg, res = tiny
    xy = recorded_xy(res)
    valid = np.ones(xy.shape, bool)
    valid[:, 1000:1000 + int(0.03 / TS)] = False
    want = simulate_signal(cfg, res, xy, TS, "lqg", valid=valid)
    ctl = runtime.load_controller(res / "export" / "lqg")
    got = ctl.run(garbage(xy, valid), valid)
    assert np.max(np.abs(got - want)) <= 1e-9
    held, _ = runtime.held_frames(xy, valid)
    holding = simulate_signal(cfg, res, held, TS, "lqg")  # the LTI filter on the held frames: the old behaviour
    assert np.max(np.abs(got - holding)) > 1e-3 * float(np.ptp(holding))


def test_lqg_guard_holds_a_gap_inside_a_burst_as_the_simulation(tiny):
    """A gap 12 ms into a 150 Hz burst the model lacks: held (the guard) by the bundle as by the simulation."""
    cfg, res = tiny
    xy = recorded_xy(res).copy()
    n = xy.shape[1]
    t = np.arange(n) * TS
    k_b = n // 2
    xy[:, k_b:] += 4.0 * xy.std(axis=1, keepdims=True) * np.sin(2 * np.pi * 150.0 * t[k_b:])
    valid = np.ones(xy.shape, bool)
    g0 = k_b + int(0.012 / TS)
    valid[:, g0:g0 + 20] = False
    want = simulate_signal(cfg, res, xy, TS, "lqg", valid=valid)
    got = runtime.load_controller(res / "export" / "lqg").run(garbage(xy, valid), valid)
    assert np.max(np.abs(got - want)) <= 1e-9
    held, _ = runtime.held_frames(xy, valid)
    holding = simulate_signal(cfg, res, held, TS, "lqg")
    L = int(runtime.load_controller(res / "export" / "lqg").L)
    assert np.max(np.abs(want - holding)[:, :g0 + 20 + L]) <= 1e-9  # the gap was held


# ---------------------------------------------------------------- the mirror's limits (manifest "actuator")
#: a stroke that clips the tiny signal (x: ~2.6 P2V, y: ~3.2 with its drift), a slew limit, a 12-bit DAC
ACT = {"enabled": True, "stroke": 2.0, "slew_per_ms": 2.0, "dac_bits": 12, "centre": "start"}
ACTUATED = ["traditional", "persistence", "linear", "patchmlp", "patchmlp_control", "feedforward", "feedforward_neural",
            "lqg", "feedforward_adaptive", "linear_adaptive", "supervised"]
FLOAT32 = {"patchmlp", "patchmlp_control", "feedforward_neural"}  # the Patch-MLPs: 1e-5 of the command


def _actuated_cfg(**act):
    from predictive_pointing.config import load_config
    from tiny_bundle import CFG

    return load_config({**CFG, "controllers": CFG["controllers"] + ["feedforward_adaptive", "linear_adaptive",
                                                                     "supervised"],
                        "adaptive": {"feedforward": {"block": 128}, "linear": {"block": 128}},
                        "actuator": {**ACT, **act}})


@pytest.fixture(scope="session")
def actuated(tiny, tmp_path_factory):
    """Bundles of every supported kind with the actuator (centre: start), and of lqg / feedforward_adaptive without
    the saturation feedback, and of the traditional PID and the feedforward with centre: mean (a fixed centre)."""
    from predictive_pointing.deploy.export import export_bundles

    _, res = tiny
    out = {}
    for key, act, names in [("start", {}, ACTUATED),
                            ("no_feedback", {"saturation_feedback": False}, ["lqg", "feedforward_adaptive",
                                                                             "supervised"]),
                            ("mean", {"centre": "mean"}, ["traditional", "feedforward", "supervised"]),
                            # no DAC, no slew: the batch's exact lfilter stretches between saturations (re-entry)
                            ("stroke_only", {"dac_bits": 0, "slew_per_ms": None},
                             ["traditional", "linear", "lqg", "feedforward_adaptive", "linear_adaptive",
                              "supervised"])]:
        cfg = _actuated_cfg(**act)
        folder = tmp_path_factory.mktemp(f"actuated_{key}")
        export_bundles(cfg, res, folder, controllers=names, check_windows=50)
        out[key] = (cfg, folder)
    return res, out


def _check_actuated(res, cfg, folder, name, xy, valid=None):
    """The bundle's commands: within the stroke, saturated where the batch's are, equal to the batch's."""
    from predictive_pointing.deploy.replay import bundle_centre

    ctl = runtime.load_controller(folder / name)
    centre = bundle_centre(folder / name)
    want = simulate_signal(cfg, res, garbage(xy, valid) if valid is not None else xy, TS, name, valid=valid,
                           actuator_centre=centre, result=True)
    got = ctl.run(garbage(xy, valid) if valid is not None else xy, valid)
    c = np.asarray(centre if centre is not None else runtime.held_frames(xy, valid)[0][:, 0])
    lo, hi = c - ACT["stroke"] / 2, c + ACT["stroke"] / 2
    assert np.all((got >= lo[:, None]) & (got <= hi[:, None]))  # what the mirror is driven with: inside the stroke
    sat = want.extra["saturated"] > 0
    # the stroke clips (a real test); the supervisor hands a saturating candidate over (_same_supervision)
    assert sat.mean() > 0.01 or name == "supervised"
    a = cfg["actuator"]
    if a["dac_bits"]:
        steps = (got - lo[:, None]) / (a["stroke"] / 2 ** a["dac_bits"])
        s = np.inf if a["slew_per_ms"] is None else a["slew_per_ms"] * 1e3 * TS
        free = np.abs(np.diff(got, axis=1, prepend=got[:, :1])) < s * (1 - 1e-9)  # not slew-limited: on the DAC grid
        assert np.max(np.abs(steps - np.round(steps))[free]) < 1e-6
    scale = np.abs(want.command).max(axis=1, keepdims=True)
    tol = 1e-5 if name in FLOAT32 else 1e-9
    assert np.max(np.abs(got - want.command) / scale) <= tol, name
    if name not in FLOAT32:
        np.testing.assert_array_equal(ctl.saturated, sat)  # the saturated samples, as the batch's
    return ctl, got, want


@pytest.mark.parametrize("name", ACTUATED)
def test_actuated_bundles_equal_the_simulation(actuated, name):
    """Every supported kind with the actuator in the bundle: the commands and saturated samples of
    simulate_controllers with loop.actuator (the PIDs' clamping anti-windup, the adaptive fits' saturation feedback,
    lqg's mirror state told of the stroke and DAC); the limits changed the commands."""
    res, out = actuated
    cfg, folder = out["start"]
    xy = recorded_xy(res)
    ctl, got, want = _check_actuated(res, cfg, folder, name, xy)
    ideal = simulate_signal({**cfg, "actuator": {**cfg["actuator"], "enabled": False}}, res, xy, TS, name)
    assert np.max(np.abs(got - ideal)) > 1e-3  # the limits acted
    m = json.loads((folder / name / "manifest.json").read_text())
    assert m["actuator"]["stroke"] == ACT["stroke"] and m["actuator"]["centre"]["mode"] == "start"
    assert m["simulation"]["actuator"]["enabled"] is True
    if name == "supervised":
        _same_supervision(ctl, want, cfg, res, xy)


def _same_supervision(ctl, want, cfg, res, xy, valid=None, centre=None, tripped=True):
    """The actuated supervisor bundle switched and tripped where the batch did; ``tripped``: and a trip came where the
    learned candidate's command saturated (a saturation trip: the candidates saturate, the supervisor hands over)."""
    key = lambda e: (e[1], e[0])  # noqa: E731 - the batch lists events axis by axis
    batch = sorted(zip(want.events["sample"], want.events["axis"], want.events["event"], want.events["to"]), key=key)
    have = sorted(((e["sample"], e["axis"], e["event"], e["to"]) for e in ctl.sup.events), key=key)
    assert have == batch
    sat_l = simulate_signal(cfg, res, garbage(xy, valid) if valid is not None else xy, TS, "feedforward_adaptive",
                            valid=valid, actuator_centre=centre, result=True).extra["saturated"] > 0
    assert sat_l.mean() > 0.1  # the learned candidate saturates often (a real test)
    if not tripped:
        return
    assert any(sat_l["xy".index(ax), k] for k, ax, kind, _ in batch if kind == "guard trip")


@pytest.mark.parametrize("name", ["traditional", "linear", "feedforward", "lqg", "feedforward_adaptive",
                                  "linear_adaptive", "supervised"])
def test_actuated_bundles_on_invalid_frames(actuated, name):
    """Invalid frames (held, bridged) and the actuator together: still the faulted simulation's commands."""
    res, out = actuated
    cfg, folder = out["start"]
    xy = recorded_xy(res)
    valid = invalid_mask(xy.shape[1])
    ctl, _, want = _check_actuated(res, cfg, folder, name, xy, valid)
    if name == "supervised":
        _same_supervision(ctl, want, cfg, res, xy, valid)


@pytest.mark.parametrize("key,name", [("no_feedback", "lqg"), ("no_feedback", "feedforward_adaptive"),
                                      ("no_feedback", "supervised"),
                                      ("mean", "traditional"), ("mean", "feedforward"), ("mean", "supervised"),
                                      ("stroke_only", "traditional"), ("stroke_only", "linear"), ("stroke_only", "lqg"),
                                      ("stroke_only", "feedforward_adaptive"), ("stroke_only", "linear_adaptive"),
                                      ("stroke_only", "supervised")])
def test_actuated_bundle_variants(actuated, key, name):
    """saturation_feedback false (the command clipped afterwards, as the batch); centre: mean -> the manifest's fixed
    centre (the training segment's mean), equal to the batch given that centre; the stroke alone (the batch's exact
    lfilter between saturations, its re-entry; the bundle runs the per-sample loop throughout: equal to rounding)."""
    res, out = actuated
    cfg, folder = out[key]
    xy = recorded_xy(res)
    ctl, _, want = _check_actuated(res, cfg, folder, name, xy)
    if name == "supervised":
        from predictive_pointing.deploy.replay import bundle_centre

        _same_supervision(ctl, want, cfg, res, xy, centre=bundle_centre(folder / name), tripped=key == "mean")
    m = json.loads((folder / name / "manifest.json").read_text())
    if key == "mean":
        from predictive_pointing.data.segments import read_index, read_segment

        idx = read_index(res / "data" / "index.csv")
        row = idx[idx["role"] == "train"].iloc[0]
        assert m["actuator"]["centre"]["mode"] == "fixed"
        np.testing.assert_allclose(m["actuator"]["centre"]["value"], read_segment(row["path"], row).xy.mean(axis=1))


def test_actuated_reply_flags_saturation(actuated):
    """The per-sample step reports the saturated flag in its status (frame.SATURATED), where a limit acted."""
    from predictive_pointing.deploy import frame

    res, out = actuated
    _, folder = out["start"]
    xy = recorded_xy(res)
    ctl = runtime.load_controller(folder / "traditional")
    ctl.reset()
    flags = np.array([ctl.step(x, y)[2] & frame.SATURATED for x, y in xy.T]) > 0
    ctl.run(xy)
    np.testing.assert_array_equal(flags, ctl.saturated.any(axis=0))
    assert flags.any() and not flags.all()


def test_supervisor_with_an_actuator_is_exported_and_a_refused_kind_is_refused(tiny, tmp_path, monkeypatch):
    """The supervisor with the actuator is exported (its per-sample form has the saturation trips, the blend through
    the actuator and the clipped transfer: the parity tests above) and loads; a kind listed in NOT_ACTUATED is
    refused by export by name (and listed as skipped from a whole-config export), and a manifest that carries an
    actuator anyway is refused at load."""
    from predictive_pointing.config import load_config
    from predictive_pointing.deploy import export
    from predictive_pointing.errors import ConfigError
    from tiny_bundle import CFG

    _, res = tiny
    assert "supervised" not in runtime.NOT_ACTUATED and export.NOT_ACTUATED is runtime.NOT_ACTUATED
    cfg = load_config({**CFG, "controllers": ["feedforward_adaptive", "supervised"], "actuator": ACT})
    out = export.export_bundles(cfg, res, tmp_path / "all", check_windows=10)
    assert "supervised" in out["bundles"] and "supervised" not in out["skipped"]
    ctl = runtime.load_controller(tmp_path / "all" / "supervised")
    assert ctl.ff_limits is not None and ctl.sup.actuator is not None
    why = "no per-sample form of its limits (a test)"
    monkeypatch.setitem(runtime.NOT_ACTUATED, "supervised", why)
    with pytest.raises(ConfigError, match="supervised.*a test"):
        export.export_bundles(cfg, res, tmp_path / "e", controllers=["supervised"], check_windows=10)
    out = export.export_bundles(cfg, res, tmp_path / "skip", check_windows=10)
    assert why in out["skipped"]["supervised"] and "feedforward_adaptive" in out["bundles"]
    with pytest.raises(ConfigError, match="kind 'supervised' with an actuator"):
        runtime.load_controller(tmp_path / "all" / "supervised")
