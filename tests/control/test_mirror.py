"""Mirror model: DC gain, resonance, exact ZOH step response and its overshoot."""

import control as ct
import numpy as np
import pytest

from predictive_pointing.control.mirror import mirror_tf, step_response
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


@pytest.mark.parametrize("args", [(0.0, 0.35, TS), (200.0, -0.1, TS), (200.0, 0.35, 0.0), (np.nan, 0.35, TS)])
def test_bad_parameters(args):
    with pytest.raises(ConfigError):
        mirror_tf(*args)
