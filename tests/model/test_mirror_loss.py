"""Mirror convolution: equals scipy's lfilter (steady and rest), gradient by finite differences, offsets."""

import numpy as np
import pytest
import torch
from scipy.signal import lfilter

from predictive_pointing.control.closed_loop import servo_loop, tf_coefficients
from predictive_pointing.control.feedforward import mirror_filter
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.pid import PIDGains
from predictive_pointing.errors import ConfigError
from predictive_pointing.model.mirror_loss import (
    CausalResponse, impulse_response, residual_power, scaled_offset,
)

torch.set_num_threads(1)
TS = 0.244e-3
G = mirror_tf(200.0, 0.35, TS)


def test_truncation_point_and_dc_gain():
    ir = impulse_response(G)
    peak = np.abs(ir.g).max()
    assert abs(ir.g[-1]) >= 1e-6 * peak
    b, a = tf_coefficients(G)
    longer = lfilter(b, a, np.r_[1.0, np.zeros(3 * ir.length)])
    assert np.all(np.abs(longer[ir.length :]) < 1e-6 * peak)  # nothing above tol after the cut
    np.testing.assert_allclose(longer[: ir.length], ir.g, rtol=0, atol=1e-15)
    assert ir.dc == pytest.approx(1.0, abs=1e-12)  # ZOH mirror: unit DC gain
    assert ir.g[0] == 0.0  # strictly proper: no feed-through
    assert 60 < ir.length < 400


def test_full_steady_equals_mirror_filter_on_random_command():
    rng = np.random.default_rng(0)
    u = 50.0 + np.cumsum(rng.standard_normal((2, 3000)), axis=1)  # large offset, random walk
    want = mirror_filter(u, G)  # lfilter, steady state on u[:, 0]
    got = CausalResponse(impulse_response(G), dtype=torch.float64).full(torch.from_numpy(u), "steady").numpy()
    scale = np.abs(u - u[:, :1]).max()
    assert np.abs(got - want).max() <= 1e-6 * scale
    # and the truncation really matters at that level: without it the error is ~0
    got_tight = CausalResponse(impulse_response(G, tol=1e-12), dtype=torch.float64).full(torch.from_numpy(u)).numpy()
    assert np.abs(got_tight - want).max() <= 1e-10 * scale


def test_valid_and_rest_equal_lfilter_from_rest():
    rng = np.random.default_rng(1)
    u = rng.standard_normal((2, 1000))
    b, a = tf_coefficients(G)
    want = lfilter(b, a, u, axis=-1)
    resp = CausalResponse(impulse_response(G, tol=1e-12), dtype=torch.float64)
    rest = resp.full(torch.from_numpy(u), "rest").numpy()
    np.testing.assert_allclose(rest, want, atol=1e-10)
    valid = resp.valid(torch.from_numpy(u)).numpy()
    assert valid.shape == (2, 1000 - resp.history)
    np.testing.assert_allclose(valid, want[:, resp.history :], atol=1e-10)


def test_stacked_responses_and_closed_loop():
    """Several systems at once (drawn mirrors); the PID loop T equals ServoLoop.simulate_mirror."""
    loop = servo_loop(G, PIDGains(0.55, 0.23, 2.4e-4))
    T = loop.closed_loop()[0]
    G2 = mirror_tf(180.0, 0.3, TS)
    resp = CausalResponse([impulse_response(T, 1e-12), impulse_response(G2, 1e-12)], dtype=torch.float64)
    rng = np.random.default_rng(2)
    ref = 3.0 + rng.standard_normal((2, 1500))
    out = resp.full(torch.from_numpy(ref), "steady").numpy()
    assert out.shape == (2, 2, 1500)
    np.testing.assert_allclose(out[0], loop.simulate_mirror(ref), atol=1e-9)
    np.testing.assert_allclose(out[1], mirror_filter(ref, G2), atol=1e-9)


def test_gradient_matches_finite_differences():
    resp = CausalResponse(impulse_response(G, tol=1e-4), dtype=torch.float64)
    rng = np.random.default_rng(3)
    n = resp.history + 40
    u = torch.from_numpy(rng.standard_normal((2, n))).requires_grad_(True)
    target = torch.from_numpy(rng.standard_normal((2, 40)))
    assert torch.autograd.gradcheck(lambda x: residual_power(target, x, resp), (u,), eps=1e-6, atol=1e-7)
    # explicit finite difference at one command sample, and the analytic gradient
    loss = residual_power(target, u, resp)
    (grad,) = torch.autograd.grad(loss, u)
    i, k, h = 1, resp.history + 3, 1e-6
    up, um = u.detach().clone(), u.detach().clone()
    up[i, k] += h
    um[i, k] -= h
    fd = (residual_power(target, up, resp) - residual_power(target, um, resp)) / (2 * h)
    assert float(grad[i, k]) == pytest.approx(float(fd), rel=1e-6, abs=1e-10)
    # d loss / d u[k] = -2/(C W) sum_t r[t] g[t + T - k]  (by hand)
    g = resp.g[0].numpy()
    r = (target - resp.valid(u)).detach().numpy()
    by_hand = -2.0 / r.size * sum(r[i, t] * g[t + resp.history - k] for t in range(40) if 0 <= t + resp.history - k < g.size)
    assert float(grad[i, k]) == pytest.approx(by_hand, rel=1e-9)


def test_scaled_residual_is_physical_residual_over_span():
    """With min-max scaled command and signal the residual is the physical one / span (offset term for dc != 1)."""
    rng = np.random.default_rng(4)
    lo, hi = np.array([100.0, -20.0]), np.array([110.0, -5.0])
    d = lo[:, None] + (hi - lo)[:, None] * rng.random((2, 900))
    u = lo[:, None] + (hi - lo)[:, None] * rng.random((2, 900))
    half = mirror_tf(200.0, 0.35, TS) * 0.5  # dc = 0.5
    for sys in (G, half):
        b, a = tf_coefficients(sys)
        resp = CausalResponse(impulse_response(sys, 1e-12), dtype=torch.float64)
        phys = d - mirror_filter(u, sys)  # steady start: identical to the exact history after T samples
        span = (hi - lo)[:, None]
        s = torch.from_numpy((d - lo[:, None]) / span)
        us = torch.from_numpy((u - lo[:, None]) / span)
        off = scaled_offset(resp, lo, hi)
        got = residual_power(s[:, resp.history :], us, resp, off)
        want = np.mean(((phys / span) ** 2)[:, resp.history :])
        # the steady start and the valid history differ only in samples before the series: compare with rest
        phys_rest = d - (lfilter(b, a, u - lo[:, None], axis=-1) + lo[:, None] * resp.dc[0].item())
        want_rest = np.mean(((phys_rest / span) ** 2)[:, resp.history :])
        assert float(got) == pytest.approx(want_rest, rel=1e-9)
        assert want == pytest.approx(want_rest, rel=1e-5)


def test_unstable_system_is_refused():
    import control as ct

    with pytest.raises(ConfigError):
        impulse_response(ct.tf([1.0], [1.0, -1.01], TS))
    with pytest.raises(ConfigError):
        impulse_response(G, tol=0.0)
