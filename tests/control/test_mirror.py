"""Mirror model: DC gain, resonance, exact ZOH step response and its overshoot; the coefficients
from scipy's cont2discrete are python-control's c2d to the bit."""

import control as ct
import numpy as np
import pytest

from predictive_pointing.control.closed_loop import DiscreteTF
from predictive_pointing.control.mirror import mirror_discrete, mirror_tf, mirror_tf_continuous, step_response
from predictive_pointing.errors import ConfigError

TS = 0.244e-3


def test_dc_gain_one_and_sample_time_from_argument():
    G = mirror_tf(200.0, 0.35, TS)
    assert float(ct.dcgain(G)) == pytest.approx(1.0, abs=1e-12)
    assert G.dt == TS
    assert mirror_tf(200.0, 0.35, 0.5e-3).dt == 0.5e-3


def test_poles_map_to_200_hz_and_zeta():
    # ZOH maps s-poles exactly: z = exp(s Ts)
    s = np.log(ct.poles(mirror_tf(200.0, 0.35, TS)).astype(complex)) / TS
    assert np.abs(s) == pytest.approx([2 * np.pi * 200.0] * 2, rel=1e-9)
    assert -s.real / np.abs(s) == pytest.approx([0.35, 0.35], rel=1e-9)


def test_resonance_peak_near_continuous_value():
    ts = 1e-5  # fine sampling: close to the continuous-time response
    G = mirror_tf(200.0, 0.35, ts)
    f = np.linspace(50, 400, 3501)
    mag = np.abs(G(np.exp(1j * 2 * np.pi * f * ts)))
    f_peak = 200.0 * np.sqrt(1 - 2 * 0.35**2)  # 173.8 Hz
    assert f[np.argmax(mag)] == pytest.approx(f_peak, rel=0.01)
    assert mag.max() == pytest.approx(1 / (2 * 0.35 * np.sqrt(1 - 0.35**2)), rel=0.01)


def test_step_response_exact_and_overshoot():
    zeta, wn = 0.35, 2 * np.pi * 200.0
    t, m = step_response(200.0, zeta, TS, duration_s=0.02)
    wd, phi = wn * np.sqrt(1 - zeta**2), np.arccos(zeta)
    exact = 1 - np.exp(-zeta * wn * t) / np.sqrt(1 - zeta**2) * np.sin(wd * t + phi)
    np.testing.assert_allclose(m, exact, atol=1e-9)  # ZOH is exact for a step
    assert m[0] == 0.0
    _, fine = step_response(200.0, zeta, 1e-6, duration_s=0.01)
    assert fine.max() - 1 == pytest.approx(np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), abs=1e-4)  # 30.5 %
    assert m[-1] == pytest.approx(1.0, abs=1e-3)


def _same(x, y):
    x, y = np.asarray(x), np.asarray(y)
    return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()


@pytest.mark.parametrize("f_hz, zeta, ts", [(200.0, 0.35, TS), (200.0, 0.35, 0.000244), (180.0, 0.315, TS),
                                            (220.0, 0.385, 0.5e-3), (1500.0, 0.05, 1e-4), (50.0, 1.5, 1e-3)])
def test_discrete_coefficients_are_python_controls_c2d_to_the_bit(f_hz, zeta, ts):
    G = mirror_discrete(f_hz, zeta, ts)
    assert isinstance(G, DiscreteTF) and G.dt == ts
    ref = ct.c2d(mirror_tf_continuous(f_hz, zeta), ts, method="zoh")
    assert _same(G.num[0][0], ref.num[0][0]) and _same(G.den[0][0], ref.den[0][0])
    H = mirror_tf(f_hz, zeta, ts)  # the python-control object built from them
    assert isinstance(H, ct.TransferFunction) and H.dt == ts
    assert _same(H.num[0][0], ref.num[0][0]) and _same(H.den[0][0], ref.den[0][0])
    assert G.tf is G.tf  # built once


def test_discrete_mirror_strictly_proper_with_dc_gain_one():
    b, a = mirror_discrete(200.0, 0.35, TS).num[0][0], mirror_discrete(200.0, 0.35, TS).den[0][0]
    assert b.size == 2 and a.size == 3 and a[0] == 1.0  # (b1 z + b2) / (z^2 + a1 z + a2)
    assert b.sum() / a.sum() == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("args", [(0.0, 0.35, TS), (200.0, -0.1, TS), (200.0, 0.35, 0.0), (np.nan, 0.35, TS)])
@pytest.mark.parametrize("fn", [mirror_tf, mirror_discrete])
def test_bad_parameters(fn, args):
    with pytest.raises(ConfigError):
        fn(*args)
