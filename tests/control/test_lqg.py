"""LQG with identified vibration modes: identification, Riccati cross-check, causality, both sensings."""

import numpy as np
import pytest
from scipy.signal import lfilter

from predictive_pointing.control import lqg
from predictive_pointing.control.controllers import Loop, TraditionalPID, causality_violation, simulate_controllers
from predictive_pointing.control.feedforward import _shift_hold, fit_feedforward, mirror_filter
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.pid import PIDGains
from predictive_pointing.control.timing import TimingModel
from predictive_pointing.errors import ConfigError

from damped_modes import TS, modes  # noqa: E402 (tests/helpers)
from schema_defaults import assert_schema_defaults, assert_signature_defaults  # noqa: E402

G = mirror_tf(200.0, 0.35, TS)
L = TimingModel(TS).latency_samples  # 4


def rms(r):
    return np.sqrt(np.mean((r - r.mean(axis=-1, keepdims=True)) ** 2, axis=-1))


def loop(**kw):
    kw.setdefault("mirror", G)
    if kw.get("sensing") == "downstream":  # the PID on the residual has the delay inside its loop
        kw.setdefault("residual_gains", PIDGains(0.15, 0.08, 1e-4))
    return Loop(ts=TS, timing=TimingModel(TS), gains=PIDGains(0.5, 0.23, 2.4e-4), **kw)


@pytest.fixture(scope="module")
def train():
    return modes(60000, 0)


@pytest.fixture(scope="module")
def design(train):
    return lqg.design(train, TS, L, G, lqg.LQGSettings(nperseg=8192))


def lines(n, freqs, amps, seed=0, noise=0.05):
    """Pure sinusoidal lines (random phases) on white noise: ``(n,)``."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    x = sum(a * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi)) for f, a in zip(freqs, amps))
    return x + noise * rng.normal(size=n)


def test_defaults_come_from_the_schema():
    assert_schema_defaults(lqg.LQGSettings, {k: f"lqg.{k}" for k in lqg.LQGSettings.__dataclass_fields__})
    assert_schema_defaults(lqg.AdaptSettings, {k: f"lqg.adaptive.{k}" for k in lqg.AdaptSettings.__dataclass_fields__})
    assert_signature_defaults(lqg.identify_axis, {k: f"lqg.{k}" for k in
                                                  ("max_modes", "peak_db", "nperseg", "median_hz", "background_order")},
                              not_config=("valid",))
    assert_signature_defaults(lqg.design_axis, {"measurement_noise": "lqg.measurement_noise",
                                                "control_weight": "lqg.control_weight"})


def test_identified_lines_match_the_known_ones():
    freqs = (17.3, 52.0, 131.7)
    x = lines(120000, freqs, (1.0, 0.6, 0.3)) + lfilter([1.0], [1.0, -0.99], np.random.default_rng(3).normal(size=120000)) * 0.05
    model = lqg.identify_axis(x, TS, nperseg=16384)
    found = sorted(m.f_hz for m in model.modes)
    assert len(found) == 3, found
    np.testing.assert_allclose(found, freqs, rtol=5e-3)
    by_f = {round(m.f_hz): m for m in model.modes}
    # line power ~ a^2 / 2 (within the window's leakage)
    np.testing.assert_allclose([by_f[17].power, by_f[52].power, by_f[132].power], [0.5, 0.18, 0.045], rtol=0.2)


def test_identified_damped_modes_and_the_cap(train):
    model = lqg.identify_axis(train[0], TS, nperseg=8192)
    # noise-driven 2 %-damped modes: the peak of a 14 s Welch estimate wanders by ~1 % of f
    np.testing.assert_allclose(sorted(m.f_hz for m in model.modes)[:3], (23.0, 41.0, 88.0), rtol=0.025)
    damped = [m for m in model.modes if m.f_hz < 100]
    assert all(0.005 < m.zeta < 0.06 for m in damped)  # truth: 0.02
    assert len(lqg.identify_axis(train[0], TS, max_modes=2, nperseg=8192).modes) == 2
    assert lqg.identify_axis(train[0], TS, max_modes=0, nperseg=8192).modes == []


def test_riccati_solutions_agree_with_python_control(design):
    ct = pytest.importorskip("control")
    ss = lqg.axis_state_space(design.axes[0].model, TS, L, G, 1e-6)
    M, P = lqg.kalman_gain(ss)
    nd = ss.n_dist
    _, P_ct, _ = ct.dlqe(ss.A[:nd, :nd], ss.Gw[:nd], ss.C_meas.reshape(1, nd), ss.Qw, np.array([[ss.R_meas]]))
    assert np.max(np.abs(P - P_ct)) <= 1e-9 * np.max(np.abs(P))
    K, X = lqg.lqr_gain(ss, 1e-6)
    K_ct, X_ct, _ = ct.dlqr(ss.A, ss.B, np.outer(ss.H, ss.H), np.array([[1e-6]]))
    assert np.max(np.abs(X - X_ct)) <= 1e-9 * np.max(np.abs(X))
    np.testing.assert_allclose(K, np.asarray(K_ct).reshape(-1), rtol=1e-7, atol=1e-9 * np.max(np.abs(K)))
    # the split form the design uses (mirror DARE + Stein equation) is the same gain
    np.testing.assert_allclose(lqg.lqr_gain_split(ss, 1e-6), K, rtol=1e-7, atol=1e-9 * np.max(np.abs(K)))


def test_filter_equals_the_streaming_state_space(design):
    xy = modes(3000, 7)
    u = design.command(xy)
    z = _shift_hold(xy, L)
    for axis in (0, 1):
        step = design.streaming(axis)
        us = np.array([step(v) for v in z[axis]])
        np.testing.assert_allclose(us, u[axis], rtol=0, atol=1e-9 * np.std(u[axis]))


def test_controller_is_stable_and_beats_the_pid(design):
    assert all(ax.max_pole_radius < 1 for ax in design.axes)
    test = modes(30000, 1)
    lp = loop()
    sim = simulate_controllers(test, lp, [TraditionalPID(), lqg.LQG(design)])
    g = {c: rms(r[:, sim.valid_from:]) / rms(test[:, sim.valid_from:]) for c, r in sim.residuals(test).items()}
    assert np.all(np.isfinite(g["lqg"]))
    assert np.all(g["lqg"] < 0.5 * g["traditional"])


def test_lqg_is_about_the_feedforward_on_stationary_modes(train, design):
    """Both are the H2-optimal linear command; the LQG's model is parametric, the FIR's is fitted directly."""
    test = modes(30000, 1)
    ff = fit_feedforward(train, G, L, taps=64, ridge=1e-6)
    r_ff = rms(ff.residual(test, G)[:, 2000:])
    r_lqg = rms((test - mirror_filter(design.command(test), G))[:, 2000:])
    assert np.all(r_lqg < 1.3 * r_ff) and np.all(r_ff < 1.3 * r_lqg)


def test_lqg_is_causal(design):
    xy = modes(4000, 2)
    c = lqg.LQG(design)
    assert c.lag(loop()) == L
    for k in (L, 100, 2500):
        assert causality_violation(c, xy, loop(), k) == 0.0


def test_downstream_is_stable_and_close_to_upstream(design):
    from predictive_pointing.control.downstream import sensor_noise

    test = modes(20000, 4)
    up = simulate_controllers(test, loop(), [lqg.LQG(design)])
    ru = rms(up.residuals(test)["lqg"][:, up.valid_from:])
    noise = sensor_noise(test.shape, [0.02, 0.02], 0, "s")
    for f_true in (200.0, 205.0):  # exact model; true mirror 2.5 % off (the relaxation converges)
        down = simulate_controllers(test, loop(mirror=mirror_tf(f_true, 0.35, TS), mirror_model=G, sensing="downstream",
                                               noise=noise), [lqg.LQG(design)])
        rd = rms(down.residuals(test)["lqg"][:, down.valid_from:])
        assert np.all(np.isfinite(rd)) and np.all(rd < 1.5 * ru)


def test_downstream_loop_with_a_10pct_mirror_error_is_stable():
    """The relaxation contracts too slowly here (loop gain near 1 at the lines); the LTI closed loop is stable."""
    from predictive_pointing.control.downstream import _max_radius, lti_closed_loop, simulate_lti_rows

    d = lqg.design(modes(60000, 0), TS, L, G, lqg.LQGSettings(nperseg=8192))
    c = lqg.LQG(d)
    test = modes(20000, 4)
    for f_true in (180.0, 220.0):
        lp = loop(mirror=mirror_tf(f_true, 0.35, TS), mirror_model=G, sensing="downstream")
        for b, a in c.lti_rows():
            assert _max_radius(lti_closed_loop(b, a, lp)[1]) < 1.0
        # (offset aside: the rows act on d_hat - mean, so compare the fluctuations)
        res = simulate_lti_rows(c, c.lti_rows(), test - test.mean(axis=1, keepdims=True), None, lp)
        assert np.all(np.isfinite(res.command))
        assert np.all(rms((test - test.mean(axis=1, keepdims=True) - res.mirror)[:, 2000:]) < 0.5 * rms(test[:, 2000:]))


def test_lqg_adaptive_is_causal_and_picks_up_a_new_line(train, design):
    n = 60000
    base = modes(n, 5)
    t = np.arange(n) * TS
    onset = n // 3
    line = np.where(np.arange(n) >= onset, 2.0 * np.sin(2 * np.pi * 97.0 * t), 0.0)
    test = base + np.vstack([line, 0.7 * line])
    st = lqg.AdaptSettings(period_s=3.0, window_s=3.0, check_s=0.5, holdout_s=0.5)
    ad = lqg.AdaptiveLQG(design, G, st, lqg.LQGSettings(nperseg=4096))
    lp = loop()
    res = ad.run(test, lp, {})
    assert np.all(np.isfinite(res.command))
    ev = res.events
    new = ev[(ev["event"] == "refit") & (ev["reason"] == "new_line") & (ev["sample"] > onset)]
    assert set(new["axis"]) == {"x", "y"} and new["sample"].min() < onset + int(2.0 / TS)
    after = slice(onset + int(6.0 / TS), n)
    r_ad = rms((test - res.mirror)[:, after])
    r_static = rms((test - mirror_filter(design.command(test), G))[:, after])
    r_before = rms((test - res.mirror)[:, 2000:onset])
    assert np.all(r_ad < 0.8 * r_static) and np.all(r_ad < 1.1 * r_before)  # back to the level before the line
    for k in (onset + int(2.0 / TS), n - 10):
        assert causality_violation(ad, test, lp, k) == 0.0


def test_signal_classes_stable_upstream_and_downstream():
    sc = pytest.importorskip("signal_classes")
    for name in ("bandlimited", "transient", "line_onset", "units"):
        s = sc.make(name, duration_s=4.0)
        d = lqg.design(s.train, s.ts, L, G, lqg.LQGSettings(nperseg=4096))
        ad = lqg.AdaptiveLQG(d, G, lqg.AdaptSettings(period_s=1.0, window_s=1.0, check_s=0.5, holdout_s=0.25),
                             lqg.LQGSettings(nperseg=2048))
        for sensing in ("upstream", "downstream"):
            sim = simulate_controllers(s.test, loop(sensing=sensing), [lqg.LQG(d), ad])
            for c, r in sim.residuals(s.test).items():
                g = rms(r[:, sim.valid_from:]) / rms(s.test[:, sim.valid_from:])
                assert np.all(np.isfinite(g)) and np.all(g < 1.5), (name, sensing, c, g)


def test_bad_input_names_the_key():
    with pytest.raises(ConfigError, match="lqg"):
        lqg.identify_axis(np.full(100, np.nan), TS)
    with pytest.raises(ConfigError, match="lqg"):
        lqg.LQGSettings.from_config({})


def test_design_from_config_is_made_once_per_process_for_the_same_inputs(tmp_path):
    import copy
    import os
    from types import SimpleNamespace

    from predictive_pointing.config import load_config
    from tiny_dataset import TS as TINY_TS, make_dataset

    index = make_dataset(tmp_path / "data")
    cfg = copy.deepcopy(load_config())
    cfg["lqg"]["nperseg"] = 512
    art = SimpleNamespace(control_dir=tmp_path / "control")
    lp = Loop(ts=TINY_TS, timing=TimingModel(TINY_TS), gains=PIDGains(0.5, 0.23, 2.4e-4),
              mirror=mirror_tf(200.0, 0.35, TINY_TS))
    first = lqg.design_from_config(cfg, art, lp)
    assert lqg.design_from_config(cfg, art, lp) is first  # the next segment of a batch
    xy = np.vstack([np.sin(np.arange(700) * 0.3), np.cos(np.arange(700) * 0.2)])
    np.testing.assert_array_equal(first.command(xy), lqg.design(
        lqg.training_signal(art)[0], TINY_TS, lp.timing.latency_samples, lp.mirror_model,
        lqg.LQGSettings.from_config(cfg)).command(xy))
    cfg["lqg"]["control_weight"] *= 10  # other settings: designed again
    assert lqg.design_from_config(cfg, art, lp) is not first
    cfg["lqg"]["control_weight"] /= 10
    again = lqg.design_from_config(cfg, art, lp)
    os.utime(index, ns=(os.stat(index).st_atime_ns, os.stat(index).st_mtime_ns + 10**9))  # new data
    assert lqg.design_from_config(cfg, art, lp) is not again


# ---- the actuator: the LQG's mirror state is told what the mirror was driven with (docs/faults.md) ----
def _naive_actuated(design, xy, act, slew_feedback=False):
    """Reference: the LQG as its full state-space controller, per sample, with the actuator in the loop; the
    mirror-model states are driven by what the actuator let through (stroke, DAC; the slew too if asked)."""
    z = _shift_hold(np.asarray(xy, float), design.L)
    u, v = np.empty_like(z), np.empty_like(z)
    sat = np.zeros(z.shape, bool)
    lo, hi = act.bounds(z.shape[0])
    q, s = act.quantum, act.slew_per_sample(TS)
    for r, ax in enumerate(design.axes):
        mu, nm = ax.model.mean, ax.mirror_B.size
        bv = np.zeros(ax.Ac.shape[0])
        bv[-nm:] = ax.mirror_B
        x = np.linalg.solve(np.eye(ax.Ac.shape[0]) - ax.Ac, ax.Bc * (z[r, 0] - mu))
        for k in range(z.shape[1]):
            e = z[r, k] - mu
            uk = float(ax.Cc @ x + ax.Dc * e) + mu
            w = min(max(uk, lo[r]), hi[r])
            lim = w != uk
            if q:
                w = min(max(lo[r] + np.rint((w - lo[r]) / q) * q, lo[r]), hi[r])
            told = w
            if k and abs(w - v[r, k - 1]) > s:
                w, lim = v[r, k - 1] + np.sign(w - v[r, k - 1]) * s, True
            x = ax.Ac @ x + ax.Bc * e + bv * ((w if slew_feedback else told) - uk)
            u[r, k], v[r, k], sat[r, k] = uk, w, lim
    return u, v, sat


def _stroke_act(xy, frac, **kw):
    from predictive_pointing.control.actuator import Actuator

    kw.setdefault("slew_per_ms", None)
    kw.setdefault("dac_bits", 0)
    c = xy.mean(axis=1)
    return Actuator(stroke=float(frac), **kw).centred(xy), c


@pytest.mark.parametrize("limits", [dict(), dict(dac_bits=8), dict(slew_per_ms=20.0), dict(slew_per_ms=20.0, dac_bits=8)])
@pytest.mark.parametrize("slew_feedback", [False, True])
def test_actuated_lqg_matches_the_per_sample_state_space_loop(design, limits, slew_feedback):
    xy = modes(6000, 9)
    u0 = design.command(xy)
    act, _ = _stroke_act(xy, 0.6 * float(np.ptp(u0, axis=1).min()), **limits)
    u, v, sat = lqg.actuated(u0, design.axes, act, TS, slew_feedback=slew_feedback)
    u_ref, v_ref, sat_ref = _naive_actuated(design, xy, act, slew_feedback)
    assert sat.mean() > 0.01  # (with the slew fed back it sits in its limit cycle: the parity holds there too)
    tol = 1e-8 * float(np.ptp(u0))
    np.testing.assert_allclose(u, u_ref, rtol=0, atol=tol)
    np.testing.assert_allclose(v, v_ref, rtol=0, atol=tol)
    assert np.mean(sat != sat_ref) < 1e-3  # a borderline sample may flip on sosfilt's rounding


def test_compiled_kernel_is_the_python_loop(design):
    xy = modes(4000, 10)
    u0 = design.command(xy)
    act, _ = _stroke_act(xy, 0.5 * float(np.ptp(u0, axis=1).min()), slew_per_ms=30.0, dac_bits=10)
    km, acl, bm = design.axes[0].mirror_loop
    lo, hi = act.bounds(2)
    outs = []
    for fn in (lqg._kernel(), lqg._sat_steps):
        u, v, sat = u0[0].copy(), u0[0].copy(), np.zeros(u0.shape[1], bool)
        k1 = fn(u0[0], 0, 0.0, False, km, acl, bm, float(lo[0]), float(hi[0]), act.quantum, act.slew_per_sample(TS),
                False, u, v, sat)
        outs.append((k1, u, v, sat))
    assert outs[0][0] == outs[1][0]
    for a, b in zip(outs[0][1:], outs[1][1:]):
        np.testing.assert_array_equal(a, b)


def test_no_limit_acting_is_the_lti_command_bit_for_bit(design):
    """Nothing saturates: the LTI (sosfilt) command itself; after an episode, bit for bit again once the
    mirror-state difference has decayed to 0."""
    xy = modes(30000, 11)
    u0 = design.command(xy)
    wide, _ = _stroke_act(xy, 10 * float(np.ptp(u0)))
    u, v, sat = lqg.actuated(u0, design.axes, wide, TS)
    np.testing.assert_array_equal(v, u0)
    assert not sat.any()
    bumped = xy.copy()
    bumped[:, 2000:2100] += 5 * np.ptp(xy, axis=1, keepdims=True)
    u0 = design.command(bumped)
    act, _ = _stroke_act(xy, 1.2 * float(np.ptp(design.command(xy))))
    u, v, sat = lqg.actuated(u0, design.axes, act, TS)
    last = int(np.nonzero(sat.any(axis=0))[0][-1])
    assert 2000 <= last < 20000
    assert np.abs(u[:, last + 1:] - u0[:, last + 1:]).max() > 0  # told of the episode: the command differs after it
    np.testing.assert_array_equal(u[:, -5000:], u0[:, -5000:])  # ... and is the LTI one again once that decayed


def test_lqg_results_carry_the_applied_command_and_the_saturation(design):
    from dataclasses import replace

    from predictive_pointing.control.controllers import run_faulted

    xy = modes(6000, 12)
    u0 = design.command(xy)
    act, _ = _stroke_act(xy, 0.6 * float(np.ptp(u0, axis=1).min()))
    lp = replace(loop(), actuator=act)
    res = run_faulted(xy, lp, [lqg.LQG(design)])["lqg"]
    _, v, sat = lqg.actuated(u0, design.axes, act, TS)
    np.testing.assert_array_equal(res.command, v)
    np.testing.assert_array_equal(res.extra["saturated"], sat.astype(float))
    np.testing.assert_array_equal(res.mirror, mirror_filter(v, G))
    off = run_faulted(xy, replace(lp, actuator=replace(act, saturation_feedback=False)), [lqg.LQG(design)])["lqg"]
    np.testing.assert_array_equal(off.command, act.apply(u0, TS)[0])  # feedback off: clipped afterwards, as before
    plain = run_faulted(xy, replace(loop(), actuator=None), [lqg.LQG(design)])["lqg"]
    np.testing.assert_array_equal(plain.command, u0)


@pytest.mark.parametrize("name", ["twin", "bandlimited", "transient", "line_onset", "units"])
def test_windup_scenario_recovers_no_worse_and_never_runs_away(name):
    """Stroke 1.5 x the minute's P2V, a 2 x P2V step held 200 ms then removed (docs/faults.md): told of the
    stroke, the LQG leaves no larger a residual over 0.1-1 s after the removal (measured: 3.6-4.4 x smaller
    on the twin) and stays bounded; its fault-free residual under that stroke is the ideal mirror's within 5 %."""
    sc = pytest.importorskip("signal_classes")
    s = sc.make(name, duration_s=4.0)
    d = lqg.design(s.train, s.ts, L, G, lqg.LQGSettings(nperseg=4096))
    xy = s.test
    p2v = np.ptp(xy, axis=1)
    a, b = int(1.0 / TS), int(1.2 / TS)
    stepped = xy.copy()
    stepped[:, a:b] += 2 * p2v[:, None]
    act, _ = _stroke_act(xy, 1.5 * float(p2v.min()))
    u_st, u_cl = d.command(stepped), d.command(xy)
    told = {k: lqg.actuated(u, d.axes, act, TS)[1] for k, u in (("step", u_st), ("clean", u_cl))}
    clipped = {k: act.apply(u, TS)[0] for k, u in (("step", u_st), ("clean", u_cl))}
    ideal = rms((xy - mirror_filter(u_cl, G))[:, 400:])
    assert np.all(rms((xy - mirror_filter(told["clean"], G))[:, 400:]) <= 1.05 * ideal)
    win = slice(b + int(0.1 / TS), b + int(1.0 / TS))  # (later, the transient class's own held step: up to +9 %)
    r_told = rms((stepped - mirror_filter(told["step"], G))[:, win])
    r_clip = rms((stepped - mirror_filter(clipped["step"], G))[:, win])
    assert np.all(r_told <= 1.001 * r_clip), (name, r_told, r_clip)
    r = stepped - mirror_filter(told["step"], G)
    assert np.all(np.isfinite(r)) and np.max(np.abs(r[:, b + 400:])) < 2 * np.max(np.abs(xy - xy.mean(axis=1, keepdims=True)))


def test_lqg_adaptive_told_of_the_stroke(design):
    """lqg_adaptive: the same actuator path (also in its vetting); feedback off is clip-afterwards as before."""
    from dataclasses import replace

    xy = modes(20000, 13)
    st = lqg.AdaptSettings(period_s=1.0, window_s=1.0, check_s=0.5, holdout_s=0.25)
    ad = lqg.AdaptiveLQG(design, G, st, lqg.LQGSettings(nperseg=2048))
    ideal = ad.run(xy, loop(), {})
    act, _ = _stroke_act(xy, 0.6 * float(np.ptp(ideal.command, axis=1).min()))
    res = ad.run(xy, replace(loop(), actuator=act), {})
    assert res.extra["saturated"].mean() > 0.01 and np.all(np.isfinite(res.command))
    lo, hi = act.bounds(2)
    assert np.all(res.command >= lo[:, None]) and np.all(res.command <= hi[:, None])
    off = ad.run(xy, replace(loop(), actuator=replace(act, saturation_feedback=False)), {})
    np.testing.assert_array_equal(off.command, act.apply(ideal.command, TS)[0])
    assert rms((xy - res.mirror)[:, 2000:]).max() <= rms((xy - off.mirror)[:, 2000:]).max()


def test_streaming_told_of_the_actuator_is_actuated(design):
    """The real-time form: ``step(z, applied)`` with what the actuator let through of the previous command
    (stroke, DAC; not the slew limit) gives :func:`lqg.actuated`'s commands."""
    xy = modes(5000, 14)
    u0 = design.command(xy)
    act, _ = _stroke_act(xy, 0.6 * float(np.ptp(u0, axis=1).min()), slew_per_ms=30.0, dac_bits=10)
    u_ref, v_ref, _ = lqg.actuated(u0, design.axes, act, TS)
    z = _shift_hold(xy, L)
    lo, hi = act.bounds(2)
    q, s = act.quantum, act.slew_per_sample(TS)
    for r in (0, 1):
        step = design.streaming(r)
        told, v_prev, us, vs = None, None, [], []
        for zk in z[r]:
            uk = step(zk, told)
            w = min(max(lo[r] + np.rint((min(max(uk, lo[r]), hi[r]) - lo[r]) / q) * q, lo[r]), hi[r])
            told = w
            if v_prev is not None:
                w = min(max(w, v_prev - s), v_prev + s)
            us.append(uk)
            vs.append(w)
            v_prev = w
        np.testing.assert_allclose(us, u_ref[r], rtol=0, atol=1e-8 * float(np.ptp(u0)))
        np.testing.assert_allclose(vs, v_ref[r], rtol=0, atol=1e-8 * float(np.ptp(u0)))


# ---- invalid frames: predict without the measurement update ----------------------------------------
def _naive_kalman(design, xy, valid, memory_ms=lqg.LEVEL_MEMORY_MS, guard=True):
    """Reference: the LQG written out as its Kalman filter and LQR per sample, skipping the measurement
    update where ``z = d[k - L]`` is an invalid frame (the first sample: the steady start, as the filter's):
    the update by the running mean of the valid frames' innovations (memory_ms 0: none, the pure predict);
    a gap that starts while the innovations' recent mean square is above GUARD_RATIO x their long one
    takes the last valid frame as its measurement (guard False: never)."""
    z = _shift_hold(np.asarray(xy, float), design.L)
    ok = _shift_hold(np.asarray(valid, bool), design.L)
    u = np.empty_like(z)
    for r, ax in enumerate(design.axes):
        ss = lqg.axis_state_space(ax.model, TS, design.L, G, lqg.LQGSettings().measurement_noise)
        M, _ = lqg.kalman_gain(ss)
        K = lqg.lqr_gain_split(ss, lqg.LQGSettings().control_weight)
        nd = ss.n_dist
        Ad, C, Am, Bm = ss.A[:nd, :nd], ss.C_meas, ss.A[nd:, nd:], ss.B[nd:].reshape(-1)
        Kd, Km = K[:nd], K[nd:]
        mu = ax.model.mean
        x0 = np.linalg.solve(np.eye(ax.Ac.shape[0]) - ax.Ac, ax.Bc * (z[r, 0] - mu))
        xd, xm = x0[:nd], x0[nd:]  # prior estimate, mirror model
        a, lam = lqg.level_gain(TS, memory_ms), 0.0
        bs, bl = lqg.level_gain(TS, lqg.GUARD_SHORT_MS), lqg.level_gain(TS, lqg.GUARD_LONG_MS)
        sq, m, last, hold = [], 0, None, False
        for k in range(z.shape[1]):
            if k == 0 or ok[r, k]:
                innov = (z[r, k] - mu) - C @ xd
                lam = (1 - a) * lam + a * innov
                sq.append(innov ** 2)
                last = z[r, k] - mu
            else:
                if ok[r, k - 1] or k == 1:  # the gap's first frame: the bias-corrected running mean squares
                    q = np.array(sq[::-1])
                    ws, wl = bs * (1 - bs) ** np.arange(q.size), bl * (1 - bl) ** np.arange(q.size)
                    hold = guard and (ws @ q) / ws.sum() > lqg.GUARD_RATIO * (wl @ q) / wl.sum()
                innov = (last - C @ xd) if hold else lam  # held; or the prediction plus the recent level
            post = xd + M * innov
            uk = -(Kd @ post) - Km @ xm
            u[r, k] = uk + mu
            xd, xm = Ad @ post, Am @ xm + Bm * uk
    return u


def _gaps(n):
    valid = np.ones((2, n), bool)
    valid[:, 0] = False  # the first frame: the steady start takes it anyway
    valid[0, 700:730] = False  # a 7 ms blackout on x only
    valid[:, 1500:1503] = False
    valid[:, 2400:2400 + int(0.03 / TS)] = False  # 30 ms, both axes
    rng = np.random.default_rng(5)
    valid[:, 3000:3500] &= rng.random((2, 500)) > 0.2  # 20 % scattered
    return valid


def test_invalid_frames_skip_the_measurement_update(design):
    xy = modes(4500, 21)
    valid = _gaps(xy.shape[1])
    got = design.command(xy, valid)
    ref = _naive_kalman(design, xy, valid)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8 * float(np.ptp(ref)))
    pure = _naive_kalman(design, xy, valid, memory_ms=0.0, guard=False)  # the textbook predict step alone
    z, ok = _shift_hold(xy, L), _shift_hold(valid, L)
    for r, ax in enumerate(design.axes):
        e = lqg.bridged_measurement(ax, z[r] - ax.model.mean, ok[r], TS, memory_ms=0.0, guard=False)
        np.testing.assert_allclose(lqg._sos_steady(ax.sos, e) + ax.model.mean, pure[r], rtol=0,
                                   atol=1e-8 * float(np.ptp(pure)))
    assert np.max(np.abs(pure - ref)) > 0  # the level acts
    clean = design.command(xy)
    np.testing.assert_array_equal(design.command(xy, np.ones_like(valid)), clean)  # all valid: the fast path
    later = valid.copy()
    later[:, 0] = True
    some = design.command(xy, later)
    first = 700 + L  # x's first untrusted z
    np.testing.assert_array_equal(some[0, :first], clean[0, :first])  # bit for bit up to the first invalid frame
    np.testing.assert_array_equal(some[1, :1500 + L], clean[1, :1500 + L])
    assert some[0, first] != clean[0, first]
    assert np.max(np.abs(got - clean)) > 1e-3 * float(np.ptp(clean))  # the bridge acted
    # the values in invalid frames never reach the command
    bad = xy.copy()
    bad[~valid] = 1e6
    bad[:, 0] = xy[:, 0]  # (the steady start's frame, taken whatever its flag)
    np.testing.assert_array_equal(design.command(bad, valid), got)


def test_compiled_bridge_is_the_python_loop(design):
    xy = modes(4500, 22)
    ax = design.axes[0]
    e = xy[0] - ax.model.mean
    ok = _gaps(4500)[0]
    ok[0] = True
    outs = []
    for fn in (lqg._bridge_kernel(), lqg._bridge_steps):
        x = np.linalg.solve(np.eye(ax.Ac.shape[0]) - ax.Ac, ax.Bc * e[0])
        out = e.copy()
        fn(e, ok, x, ax.Ac, ax.Bc, ax.meas, out, lqg.level_gain(TS), lqg.level_gain(TS, 10.0),
           lqg.level_gain(TS, 1000.0), 9.0)
        outs.append(out)
    np.testing.assert_allclose(outs[0], outs[1], rtol=0, atol=1e-12 * float(np.ptp(e)))


def test_bridging_composes_with_the_actuator(design):
    """Invalid frames and a stroke together: the per-sample reference with both, in simulate_controllers."""
    from dataclasses import replace

    xy = modes(4500, 23)
    valid = _gaps(xy.shape[1])
    u0 = design.command(xy, valid)
    act, _ = _stroke_act(xy, 0.6 * float(np.ptp(design.command(xy), axis=1).min()), dac_bits=10)
    u_ref, v_ref, _ = lqg.actuated(u0, design.axes, act, TS)
    res = lqg.LQG(design).run(xy, replace(loop(), valid=valid, actuator=act), {})
    np.testing.assert_array_equal(res.command, v_ref)
    assert res.extra["saturated"].mean() > 0.01
    # the streaming form with both: step(z, applied, valid)
    z, ok = _shift_hold(xy, L), _shift_hold(valid, L)
    lo, hi = act.bounds(2)
    for r in (0, 1):
        step, told, us = design.streaming(r), None, []
        for zk, vk in zip(z[r], ok[r]):
            uk = step(zk, told, bool(vk))
            told = min(max(lo[r] + np.rint((min(max(uk, lo[r]), hi[r]) - lo[r]) / act.quantum) * act.quantum, lo[r]), hi[r])
            us.append(uk)
        np.testing.assert_allclose(us, u_ref[r], rtol=0, atol=1e-8 * float(np.ptp(u0)))


def test_streaming_bridges_as_the_batch(design):
    xy = modes(4500, 24)
    valid = _gaps(xy.shape[1])
    u = design.command(xy, valid)
    z, ok = _shift_hold(xy, L), _shift_hold(valid, L)
    for r in (0, 1):
        step = design.streaming(r)
        us = np.array([step(zk, None, bool(vk)) for zk, vk in zip(z[r], ok[r])])
        np.testing.assert_allclose(us, u[r], rtol=0, atol=1e-9 * float(np.ptp(u[r])))


def test_lqg_adaptive_does_not_learn_from_invalid_frames(design):
    """Garbage in invalid frames (the refit window, the held-out second, the line check) changes nothing;
    the same garbage in trusted frames changes the refits."""
    from dataclasses import replace

    n = 24000
    xy = modes(n, 25)
    valid = np.ones((2, n), bool)
    valid[:, 5000:5400] = False  # inside the later fit windows
    valid[:, 7900:8100] = False  # inside a held-out second and a line check
    st = lqg.AdaptSettings(period_s=1.0, window_s=1.5, check_s=0.5, holdout_s=0.25)
    ad = lqg.AdaptiveLQG(design, G, st, lqg.LQGSettings(nperseg=2048))
    lp = replace(loop(), valid=valid)
    a = ad.run(xy, lp, {})
    assert (a.events["event"] == "refit").sum() >= 2
    t = np.arange(n) * TS
    bad = xy + np.where(valid, 0.0, 5.0 * np.sin(2 * np.pi * 97.0 * t))
    b = ad.run(bad, lp, {})
    np.testing.assert_array_equal(a.command, b.command)
    c = ad.run(bad, loop(), {})  # the same garbage trusted
    assert np.max(np.abs(c.command - a.command)) > 1e-3 * float(np.ptp(a.command))
    # all valid: the path before, bit for bit
    np.testing.assert_array_equal(ad.run(xy, replace(loop(), valid=np.ones((2, n), bool)), {}).command,
                                  ad.run(xy, loop(), {}).command)


def test_bridging_on_the_signal_classes_is_finite_bounded_and_no_worse_than_holding():
    """Blackouts of 5 and 30 ms and 20 % dropped frames over 500 ms, at 8 places in every signal class's
    test minute: finite, bounded, and over the fault and the 100 ms after (mean square over the places
    and both axes) not worse than holding by more than 5 %; also where a place holds the transient
    class's 150 Hz burst, which the model does not have (the guard holds those gaps: without it
    up to 1.28 x holding there on x, docs/measurements/lqg/bridging_classes.txt)."""
    sc = pytest.importorskip("signal_classes")
    from dataclasses import replace

    for name in sc.CLASSES:
        s = sc.make(name, duration_s=4.0)
        d = lqg.design(s.train, s.ts, L, G, lqg.LQGSettings(nperseg=4096))
        n = s.test.shape[1]
        after = int(0.1 / s.ts)
        bound = 10.0 * np.ptp(s.test, axis=1).max()
        for kind, ms in (("blackout", 5), ("blackout", 30), ("missing", 500)):
            w = int(ms * 1e-3 / s.ts)
            e_b = e_h = 0.0
            for j, k0 in enumerate(np.linspace(2000, n - w - after - 1, 8).astype(int)):
                valid = np.ones((2, n), bool)
                valid[:, k0:k0 + w] = False if kind == "blackout" else np.random.default_rng(j).random((2, w)) > 0.2
                held = np.vstack([s.test[i][np.maximum.accumulate(np.where(valid[i], np.arange(n), 0))] for i in (0, 1)])
                lp = replace(loop(), valid=valid)
                win = slice(k0, k0 + w + after)
                r_b = (s.test - lqg.LQG(d).run(held, lp, {}).mirror)[:, win]
                r_h = (s.test - lqg.LQG(d, bridge=False).run(held, lp, {}).mirror)[:, win]
                assert np.all(np.isfinite(r_b)) and np.max(np.abs(r_b)) <= bound, (name, kind, ms, k0)
                e_b, e_h = e_b + np.mean(r_b ** 2), e_h + np.mean(r_h ** 2)
            assert np.sqrt(e_b) <= 1.05 * np.sqrt(e_h), (name, kind, ms, np.sqrt(e_b / e_h))


def test_a_gap_inside_an_unmodelled_burst_is_held(design):
    """The guard: a gap that starts while the innovations are far above their usual level (50 ms into a
    150 Hz burst the model lacks: their 10 ms mean square ~15 x the 1 s one) takes the held frame, to the
    bit the holding command up to the gap's end; the same gap in quiet data is bridged; the per-sample
    reference agrees with both."""
    n = 12000
    xy = modes(n, 26)
    t = np.arange(n) * TS
    burst = np.where((t > 1.5) & (t < 1.8), 4.0 * np.std(xy) * np.sin(2 * np.pi * 150.0 * t), 0.0)
    xy = xy + burst
    valid = np.ones((2, n), bool)
    k_burst, k_quiet, w = int(1.55 / TS), int(2.5 / TS), int(0.01 / TS)
    valid[:, k_burst:k_burst + w] = False
    valid[:, k_quiet:k_quiet + w] = False
    held = np.vstack([xy[i][np.maximum.accumulate(np.where(valid[i], np.arange(n), 0))] for i in (0, 1)])
    got = design.command(held, valid)
    holding = design.command(held)
    end = k_burst + w + L
    np.testing.assert_array_equal(got[:, :end], holding[:, :end])  # held through the burst's gap
    assert np.min(np.max(np.abs(got - holding)[:, k_quiet + L:k_quiet + w + L], axis=1)) > 0  # bridged in quiet data
    ref = _naive_kalman(design, held, valid)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8 * float(np.ptp(ref)))
