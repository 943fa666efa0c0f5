"""Downstream sensing: a beam sensor after the mirror, pseudo-open-loop reconstruction, sensor noise.

The paper's simulation is *upstream*: every controller is handed the disturbance ``d``
itself (seen ``delay`` late). A facility's sensor sits after the mirror and measures the
residual, so ``control.sensing: downstream`` simulates

    y[j] = r[j] + n[j] = d[j] - (G u)[j] + n[j]      (sensor reading of sample j)

where ``G`` is the *true* mirror, ``n`` white sensor noise (:func:`sensor_noise`), and
reading ``j`` reaches the controller ``delay`` later, exactly as ``d[j]`` does upstream.

* **Traditional PID** (:class:`ResidualPID`, :class:`ResidualLoop`): acts on the measured
  residual, ``e[k] = y(k Ts - delay) - setpoint``, ``u = PID(e)``, so the (fractional,
  linearly interpolated) delay ``D(z) = (1 - f) z^-n0 + f z^-(n0+1)`` is inside its loop:
  ``u = C D / (1 + C D G) (d + n)``, one ``lfilter``, tested against an explicit per-sample
  loop. Setpoint 0: in steady state the integrator drives the residual's mean to 0, as
  the upstream loop does (``T(1) = 1``); the segment's mean would need the future. The
  sign makes the loop negative feedback: a beam above the setpoint moves the mirror up.
* **Every other controller** needs ``d`` and gets the pseudo-open-loop estimate
  ``d_hat = y + G_model u = d + n - (G - G_model) u`` (the commands are known). It runs,
  unchanged, on ``d_hat`` with the *controllers' view* of the loop (:func:`view_loop`: the
  mirror it knows is the model; a predictive PID's inner loop tracks ``G_model u``, the only
  mirror position a loop without a position sensor has). ``d_hat[j]`` is indexed in signal
  time and becomes available with reading ``j``; the sensor delay is therefore the input lag
  every controller already applies (its causal contract), not an extra shift.
* **The loop through ``d_hat``** is closed by waveform relaxation (:func:`relax`), which
  works for ANY causal controller of the interface (LTI, time-varying, nonlinear):
  ``d_hat^(0) = d + n``, ``u^(i) = controller.run(d_hat^(i)).command``,
  ``d_hat^(i+1) = d + n - (G - G_model) u^(i)``. ``G - G_model`` is strictly proper, so
  iteration ``i`` is exact on the first ``i`` samples at least; it converges geometrically
  when the loop gain ``|(G - G_model) K| < 1``. Anderson acceleration (mixing the last
  :data:`ANDERSON_DEPTH` runs) reaches the same fixed point in fewer controller runs. With a perfect model ``d_hat = d + n``
  after one run, and with no noise the downstream result *is* the upstream one
  (the known-answer test). Where the whole series does not converge (an adaptive controller's
  refit decisions can flip between runs) the relaxation falls back to time-marching (windows over
  growing prefixes, the reproduced prefix frozen: :mod:`.downstream_faults`' ``relax_faulted``, which
  also closes the loop with the actuator or faults). A loop that diverges raises
  :class:`LoopDivergence` (never NaNs).
  :func:`simulate_per_sample` is the slow explicit loop the relaxation is tested against;
  :func:`lti_closed_loop` the transfer-function form for LTI controllers.

Upstream with noise: the controllers see ``d + n`` (a noisy sensor before the mirror); the
residual is still ``d - G u``.

**The position readback is a sensor too** (``control.mirror_readback`` with ``control.readback``):
``d_hat = y + m_measured = d + n + n_r`` where the readback works (white noise ``n_r``,
:func:`readback_noise`), and ``d_hat = y + G_model u`` (the model path) in a dropout window
(:func:`readback_valid`): ``d_hat = d + n + v n_r - (1 - v) (G - G_model) u`` with ``v`` the
readback's validity. The PID on the residual never uses the readback.
"""

from __future__ import annotations

import logging
import math
import zlib
from dataclasses import dataclass, replace
from typing import Mapping, Sequence

import numpy as np

from ..config import schema_default
from ..errors import ConfigError, DataError
from .closed_loop import _filter, as_transfer_function, tf_coefficients
from .controllers import Controller, Feedforward, PredictivePID, Result, TraditionalPID, run_order
from .pid import PIDGains, pid_coefficients

_log = logging.getLogger(__name__)

#: the sensing modes of ``control.sensing``
SENSING = ("upstream", "downstream")
#: which gains the reference-following PID servos get downstream (``control.servo_gains``)
SERVO_GAINS = ("sensing", "upstream")
#: a residual larger than this multiple of the signal's peak fluctuation counts as a diverging loop
MAX_GROWTH = 1e3
#: runs mixed by the Anderson-accelerated relaxation (0: plain waveform relaxation)
ANDERSON_DEPTH = 3
#: a relaxation whose fixed-point residual has not fallen below STALL_RATIO x its first value after
#: STALL_RUNS runs is reported as not contracting (a loop gain near or above 1), not run to max_iter. 16, not 8:
#: a 30 ms readback dropout at a 5 % mirror error on the band-limited class contracts by ~0.7 a run (the static
#: and the adaptive feedforward converged in 18-21 runs; after 8 the adaptive one was at 0.0515 of its first
#: residual: reported as stalled at 8). The check only stops the whole-series runs (relax then marches, or raises with march=False): no converged loop changes.
STALL_RUNS, STALL_RATIO = 16, 0.05
#: tolerance when splitting a delay in samples into integer and fractional parts
_EPS = 1e-9


class LoopDivergence(ConfigError):
    """A closed loop that is unstable, or a downstream relaxation that does not converge."""


# ---- polynomials in z^-1 ------------------------------------------------------------
def _pad(*polys):
    n = max(p.size for p in polys)
    return [np.concatenate([p, np.zeros(n - p.size)]) for p in polys]


def _add(a, b):
    a, b = _pad(np.asarray(a, float), np.asarray(b, float))
    return a + b


def delay_fir(delay_samples: float) -> np.ndarray:
    """``D(z)`` in powers of ``z^-1``: ``y(k - D) = (1 - f) y[k - n0] + f y[k - n0 - 1]``, ``D = n0 + f``.

    The same linear interpolation as :meth:`TimingModel.delayed`; an integer delay is one tap.
    """
    D = float(delay_samples)
    if not (np.isfinite(D) and D >= 0):
        raise ConfigError(f"control.delay_ms: expected a non-negative delay, got {D} samples")
    n0 = int(math.floor(D + _EPS))
    f = D - n0
    if abs(f) < _EPS:
        b = np.zeros(n0 + 1)
        b[n0] = 1.0
        return b
    b = np.zeros(n0 + 2)
    b[n0], b[n0 + 1] = 1.0 - f, f
    return b


def _max_radius(a) -> float:
    a = np.trim_zeros(np.asarray(a, float), "b")
    return float(np.max(np.abs(np.roots(a)))) if a.size > 1 else 0.0


#: frequency grid of the margins (rad / sample), log-spaced up to Nyquist; crossings interpolated linearly
_MARGIN_GRID = np.pi * np.logspace(-6, 0, 40001)


def _crossings(y: np.ndarray) -> np.ndarray:
    """Fractional grid positions where ``y`` changes sign (linear interpolation)."""
    i = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    return i + y[i] / (y[i] - y[i + 1])


def _at(x: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return np.interp(pos, np.arange(x.size), x)


def loop_margins(b_open, a_open, a_closed, ts: float) -> dict:
    """Gain, phase and delay margins of an open loop ``L = b_open / a_open`` (powers of ``z^-1``).

    Evaluated on a dense grid up to Nyquist (:data:`_MARGIN_GRID`, crossings interpolated):
    ``gain_margin`` = ``1 / |L|`` at the phase crossover nearest -1 (inf if none),
    ``phase_margin_deg`` = the smallest ``180 + arg L`` at a gain crossover ``|L| = 1``,
    ``delay_margin_s`` = ``min_i PM_i / w_i`` over the gain crossovers (the extra pure delay
    that destabilises the loop; 0 where it is already unstable), also in samples,
    ``stability_margin`` = ``min |1 + L|``. Stability is decided by the closed-loop poles
    (roots of ``a_closed``).
    """
    w = _MARGIN_GRID
    zinv = np.exp(-1j * w)
    L = np.polyval(np.asarray(b_open, float)[::-1], zinv) / np.polyval(np.asarray(a_open, float)[::-1], zinv)
    radius = _max_radius(a_closed)
    mag = np.abs(L)
    # phase crossovers: Im L = 0 with Re L < 0
    pc = _crossings(L.imag)
    pc = pc[_at(L.real, pc) < 0]
    gains_at = np.abs(_at(L.real, pc))
    upper = gains_at < 1.0
    if upper.any():
        j = int(np.argmax(np.where(upper, gains_at, -np.inf)))
        gm, wpc = 1.0 / gains_at[j], float(_at(w, pc[j : j + 1])[0])
    else:
        gm, wpc = float("inf"), float("nan")
    # gain crossovers: |L| = 1
    gc = _crossings(mag - 1.0)
    if gc.size:
        wg = _at(w, gc)
        ph = np.angle(_at(L.real, gc) + 1j * _at(L.imag, gc))  # (-pi, pi]
        pms = np.mod(ph + np.pi, 2 * np.pi)  # 180 deg + arg L, in [0, 2 pi)
        pms = np.where(pms > np.pi, pms - 2 * np.pi, pms)
        k = int(np.argmin(pms))
        pm, wgc = float(np.degrees(pms[k])), float(wg[k])
        dm = 0.0 if radius >= 1.0 else float(np.min(np.maximum(pms, 0.0) / wg)) * ts
    else:
        pm, wgc = float("inf"), float("nan")
        dm = 0.0 if radius >= 1.0 else float("inf")  # |L| never crosses 1: no delay destabilises it
    return {
        "gain_margin": float(gm),
        "gain_margin_db": float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf"),
        "phase_margin_deg": pm,
        "delay_margin_s": dm,
        "delay_margin_samples": dm / ts if np.isfinite(dm) else float("inf"),
        "stability_margin": float(np.min(np.abs(1.0 + L))),
        "crossover_hz": wgc / (2 * np.pi * ts),
        "phase_crossover_hz": wpc / (2 * np.pi * ts),
        "max_pole_radius": radius,
        "stable": bool(radius < 1.0),
    }


# ---- the traditional PID on the measured residual ---------------------------------------
class ResidualLoop:
    """The downstream traditional PID: ``e = D y``, ``u = C e``, ``y = d - G u + n`` (true ``G``).

    ``s = d + n -> u``: ``C D / (1 + C D G)``; the residual is ``d - G u``.
    """

    def __init__(self, mirror, gains: PIDGains, ts: float, delay_samples: float):
        if not np.isclose(float(mirror.dt), ts, rtol=1e-9):
            raise ConfigError(f"ResidualLoop: mirror is discrete at dt={mirror.dt}, the data at ts={ts}")
        self.mirror, self.gains, self.ts = mirror, gains, float(ts)
        self.delay_samples = float(delay_samples)
        self.bg, self.ag = tf_coefficients(mirror)
        self.bc, self.ac = pid_coefficients(gains, ts)
        self.bd = delay_fir(delay_samples)
        self.b_open = np.convolve(np.convolve(self.bc, self.bd), self.bg)  # C D G
        self.a_open = np.convolve(self.ac, self.ag)
        self.a_cl = _add(self.a_open, self.b_open)  # 1 + C D G
        self.b_u = np.convolve(np.convolve(self.bc, self.bd), self.ag)  # s -> u

    def max_pole_radius(self) -> float:
        return _max_radius(self.a_cl)

    def is_stable(self) -> bool:
        return self.max_pole_radius() < 1.0

    def check_stable(self, what: str = "the traditional PID") -> None:
        r = self.max_pole_radius()
        if not r < 1.0:
            g = self.gains
            raise LoopDivergence(
                f"control.sensing=downstream: {what} (kp={g.kp:g}, ki={g.ki:g}, kd={g.kd:g}) is unstable with the "
                f"{self.delay_samples:.3f}-sample delay inside its loop (largest pole radius {r:.4f}); "
                f"tune with control.sensing: downstream or lower the gains"
            )

    def settling_samples(self, tol: float = 1e-3, cap: int | None = None) -> int:
        """Samples for the slowest closed-loop mode to decay to ``tol``."""
        self.check_stable()
        r = self.max_pole_radius()
        k = 1 if r <= 0.0 else max(int(np.ceil(np.log(tol) / np.log(r))), 1)
        return min(k, int(cap)) if cap is not None else k

    def margins(self) -> dict:
        """Margins of ``C D G`` (the delay inside the loop), see :func:`loop_margins`."""
        return loop_margins(self.b_open, self.a_open, self.a_cl, self.ts)

    def command(self, s: np.ndarray) -> np.ndarray:
        """``u`` for ``s = d + n (rows, n)``, started in the steady state of ``s[:, 0]`` held forever."""
        self.check_stable()
        s2 = np.atleast_2d(np.asarray(s, dtype=float))
        return _filter(self.b_u, self.a_cl, s2, "steady")

    def simulate(self, d: np.ndarray, noise: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(m, u)`` of the loop for ``d (rows, n)`` and sensor noise (``None``: none)."""
        from .feedforward import mirror_filter

        d = np.atleast_2d(np.asarray(d, dtype=float))
        s = d if noise is None else d + noise
        u = self.command(s)
        return mirror_filter(u, self.mirror), u

    def simulate_loop(self, d: np.ndarray, noise: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Reference implementation: the explicit per-sample loop (sensor, delay, PID, mirror).

        Slow (pure Python), for tests on short series. Starts in the steady state of
        ``s[:, 0] = d[:, 0] + n[:, 0]`` held forever, like :meth:`simulate`.
        """
        d = np.atleast_2d(np.asarray(d, dtype=float))
        s = d if noise is None else d + np.atleast_2d(noise)
        n0 = int(math.floor(self.delay_samples + _EPS))
        f = self.delay_samples - n0
        bg, ag, bc, ac = self.bg, self.ag, self.bc, self.ac
        if bg[0] != 0.0:
            raise ValueError("simulate_loop: mirror has direct feed-through (algebraic loop)")
        h_u = float(np.sum(self.b_u) / np.sum(self.a_cl))  # DC gain s -> u
        m_out, u_out = np.empty_like(d), np.empty_like(d)
        for row in range(d.shape[0]):
            s0 = s[row, 0]
            u0 = h_u * s0
            m0 = float(np.sum(bg) / np.sum(ag)) * u0
            y0 = s0 - m0  # reading: d + n - m
            e0 = y0  # delay of a constant
            hist = {"m": [m0] * ag.size, "ug": [u0] * bg.size, "e": [e0] * bc.size, "uc": [u0] * ac.size}
            y = np.full(d.shape[1] + n0 + 2, y0)  # readings, offset by n0 + 2 (history before 0)
            for k in range(d.shape[1]):
                mk = sum(bg[i] * hist["ug"][i - 1] for i in range(1, bg.size)) - sum(
                    ag[i] * hist["m"][i - 1] for i in range(1, ag.size))
                y[k + n0 + 2] = s[row, k] - mk
                ek = (1.0 - f) * y[k + 2] + f * y[k + 1]  # y(k - n0 - f)
                uk = bc[0] * ek + sum(bc[i] * hist["e"][i - 1] for i in range(1, bc.size)) - sum(
                    ac[i] * hist["uc"][i - 1] for i in range(1, ac.size))
                m_out[row, k], u_out[row, k] = mk, uk
                hist = {"m": [mk] + hist["m"][:-1], "ug": [uk] + hist["ug"][:-1],
                        "e": [ek] + hist["e"][:-1], "uc": [uk] + hist["uc"][:-1]}
        return m_out, u_out


def _delay(loop) -> float:
    return loop.timing.delay_samples


def _residual_gains(loop) -> PIDGains:
    """Gains of the PID on the measured residual: tuned for ``C D G`` (``Loop.residual_gains``), else ``Loop.gains``."""
    return loop.gains if loop.residual_gains is None else loop.residual_gains


class ResidualPID(Controller):
    """The traditional PID downstream: acts on the measured residual, the delay inside its loop.

    As a controller of ``d_hat`` (what :func:`relax` and a supervisor's shadow give it):
    the reading is ``y = d_hat - G_model u``, so ``u = C D / (1 + C D G_model) d_hat`` with
    ``G_model = loop.mirror`` of the view; with the true mirror in the loop this is exactly
    ``C D / (1 + C D G) (d + n)`` (:meth:`direct`, one ``lfilter``).

    With ``loop.actuator`` (the faulted path, :func:`run_faulted_sensed`) it is the PID servo
    of :func:`~predictive_pointing.control.actuator.simulate_servo` with the actuator inside and
    its anti-windup (``anti_windup``: None keeps the actuator's), on the loop mirror ``D G_model``
    (the delay inside) following ``D d_hat``: ``e = D d_hat - D G_model v = D y``. The same
    per-sample loop as the upstream PIDs (one compiled kernel, any mirror order), exact
    ``lfilter`` wherever nothing saturates. It is fault-aware: an invalid frame reaches it held
    (the last valid ``d_hat``), so it holds.
    """

    lti = True
    fault_aware = True

    def __init__(self, name: str = "traditional", anti_windup: bool | None = None):
        self.name = name
        self.anti_windup = anti_windup

    def lag(self, loop):
        return int(np.floor(_delay(loop) + _EPS))

    def loop_of(self, loop) -> ResidualLoop:
        return ResidualLoop(loop.mirror, _residual_gains(loop), loop.ts, _delay(loop))

    def servo_of(self, loop):
        """The loop ``simulate_servo`` runs: PID ``C`` on the mirror ``D G`` (``G = loop.mirror``, the view's)."""
        import control as ct
        from types import SimpleNamespace

        from .closed_loop import ServoLoop
        from .pid import pid_tf

        gains = _residual_gains(loop)
        bd = delay_fir(_delay(loop))
        dz = ct.tf(bd, np.r_[1.0, np.zeros(bd.size - 1)], loop.ts)  # powers of z^-1 -> of z
        dg = loop.mirror * dz
        return SimpleNamespace(ts=loop.ts, gains=gains, mirror=dg, servo=ServoLoop(dg, pid_tf(gains, loop.ts)))

    def run(self, xy, loop, done=None) -> Result:
        from .feedforward import mirror_filter

        if getattr(loop, "actuator", None) is None:
            u = self.loop_of(loop).command(xy)
            return Result(command=u, mirror=mirror_filter(u, loop.mirror))
        from .actuator import simulate_servo

        self.loop_of(loop).check_stable()
        x = np.atleast_2d(np.asarray(xy, dtype=float))
        ref = _filter(delay_fir(_delay(loop)), np.ones(1), x, "steady")  # D d_hat, the steady start of d_hat[0]
        _, _, v, sat = simulate_servo(ref, self.servo_of(loop), loop.actuator, anti_windup=self.anti_windup)
        return Result(command=v, mirror=mirror_filter(v, loop.mirror), extra={"saturated": sat.astype(float)})

    def direct(self, xy, noise, loop) -> Result:
        """Transfer-function simulation with the true mirror ``loop.mirror`` and sensor ``noise``."""
        m, u = self.loop_of(loop).simulate(xy, noise)
        return Result(command=u, mirror=m)


@dataclass
class SensedResult(Result):
    """A :class:`Result` of the downstream loop, with how the relaxation went."""

    iterations: int = 1  # controller runs
    converged: bool = True
    change: float = 0.0  # last max |u_i - u_{i-1}| / std(d + n)
    work: float = 1.0  # controller work in runs of the whole series (a run on the first k samples counts k / n)
    windows: int = 1  # relaxation windows (1: the whole series at once; more: the time-marching fallback)


# ---- sensor noise ---------------------------------------------------------------------
def noise_floor_std(xy: np.ndarray, ts: float, band: float = schema_default("control.noise.floor_band")) -> np.ndarray:
    """White-noise std per axis from the flat top of the spectrum: median Welch PSD above ``band`` x Nyquist.

    One-sided density ``P = 2 sigma^2 / fs`` for white noise, so ``sigma = sqrt(P fs / 2)``.
    An upper bound where the signal itself still has power there.
    """
    from scipy.signal import welch

    xy = np.atleast_2d(np.asarray(xy, dtype=float))
    if not 0.0 < band < 1.0:
        raise ConfigError(f"control.noise.floor_band: expected a fraction of Nyquist in (0, 1), got {band}")
    fs = 1.0 / ts
    f, p = welch(xy, fs=fs, nperseg=min(4096, xy.shape[1]), detrend="constant", axis=-1)
    sel = f >= band * fs / 2
    if sel.sum() < 3:
        raise DataError(f"noise floor: only {int(sel.sum())} frequency bins above {band} x Nyquist")
    return np.sqrt(np.median(p[:, sel], axis=1) * fs / 2.0)


def noise_std(level: float, raw_rms, floor=None) -> np.ndarray:
    """Per-axis noise std: ``level`` x the training raw RMS, with an optional floor std added in quadrature."""
    raw = np.asarray(raw_rms, dtype=float)
    if not (np.isfinite(level) and level >= 0):
        raise ConfigError(f"control.noise.level: expected a non-negative fraction, got {level}")
    std = (float(level) * raw) ** 2
    if floor is not None:
        std = std + np.asarray(floor, dtype=float) ** 2
    return np.sqrt(std)


def sensor_noise(shape, std, seed: int, segment_id: str) -> np.ndarray:
    """White Gaussian noise ``(rows, n)`` with per-row ``std``, a pure function of ``(seed, segment_id)``.

    The same realisation (scaled) for every controller and noise level of a segment.
    """
    ss = np.random.SeedSequence([int(seed), zlib.crc32(str(segment_id).encode())])
    z = np.random.default_rng(ss).standard_normal(tuple(shape))
    return z * np.asarray(std, dtype=float).reshape(-1, 1)


def readback_noise(shape, std, seed: int, segment_id: str) -> np.ndarray:
    """The readback's white noise: :func:`sensor_noise` of ``(seed, "<segment_id>:readback")``, so it is
    independent of the beam sensor's noise even with the same seed."""
    return sensor_noise(shape, std, seed, f"{segment_id}:readback")


def readback_valid(n: int, ts: float, start_s: float, duration_s: float) -> np.ndarray | None:
    """``(n,)`` bool, False in ``[start_s, start_s + duration_s)`` (clipped to the segment); ``None`` if no dropout."""
    if not (np.isfinite(start_s) and start_s >= 0 and np.isfinite(duration_s) and duration_s >= 0):
        raise ConfigError(f"control.readback.dropout_start_s / dropout_s: expected non-negative seconds, "
                          f"got {start_s} / {duration_s}")
    if duration_s <= 0:
        return None
    v = np.ones(int(n), bool)
    v[int(round(start_s / ts)) : int(round((start_s + duration_s) / ts))] = False
    return v


# ---- the loop through d_hat ---------------------------------------------------------------
def mirrors_equal(a, b) -> bool:
    """True when two discrete mirrors have the same ``(b, a)`` coefficients."""
    if a is b:
        return True
    ba, aa = tf_coefficients(a)
    bb, ab = tf_coefficients(b)
    return ba.shape == bb.shape and aa.shape == ab.shape and np.array_equal(ba, bb) and np.array_equal(aa, ab)


def view_loop(loop):
    """The controllers' view of a downstream loop: the mirror they know is the model, no noise.

    With a position readback (``loop.mirror_readback``) they also see what the true mirror
    does with their commands, so the view keeps the true mirror (``feedforward_identified``
    fits it from that readback).
    """
    if loop.mirror_readback:
        return replace(loop, noise=None)
    return replace(loop, mirror=loop.mirror_model, mirror_model=loop.mirror_model, noise=None)


def reconstruction_exact(loop) -> bool:
    """``d_hat`` does not depend on the commands: the model is the true mirror, or the mirror's position
    is read back without a dropout (``d_hat = y + m_measured = d + n + n_r``)."""
    if loop.mirror_readback and (loop.readback_valid is None or bool(np.all(loop.readback_valid))):
        return True
    return mirrors_equal(loop.mirror, loop.mirror_model)


def _readback_terms(loop, s: np.ndarray) -> tuple[np.ndarray, object]:
    """``(s + v n_r, w)``: the command-free part of ``d_hat`` and the weight of ``(G - G_model) u`` in it.

    ``w`` is 1 (no readback: the model path everywhere), 0 (a readback that works throughout) or
    ``(1, n)`` with 1 in a dropout window.
    """
    if not loop.mirror_readback:
        return s, 1.0
    v = np.ones(s.shape[1], bool) if loop.readback_valid is None else np.asarray(loop.readback_valid, bool)
    if v.shape != (s.shape[1],):
        raise DataError(f"readback validity has shape {v.shape}, expected ({s.shape[1]},)")
    if loop.readback_noise is not None:
        if np.shape(loop.readback_noise) != s.shape:
            raise DataError(f"readback noise has shape {np.shape(loop.readback_noise)}, the signal {s.shape}")
        s = s + np.where(v[None, :], loop.readback_noise, 0.0)
    return s, (0.0 if v.all() else (~v).astype(float)[None, :])


def _model_error(u: np.ndarray, loop) -> np.ndarray:
    """``(G - G_model) u``, both filters started in the steady state of ``u[:, 0]``."""
    from .feedforward import mirror_filter

    return mirror_filter(u, loop.mirror) - mirror_filter(u, loop.mirror_model)


def _scale(s: np.ndarray) -> float:
    sd = float(np.max(np.std(s, axis=-1)))
    return sd if sd > 0 else 1.0


def _run_with(controller, requirements, signal, view):
    done: dict = {}
    for req in requirements:
        done[req.name] = req.run(signal, view, done)
    return controller.run(signal, view, done)


def _check_growth(name: str, d: np.ndarray, m: np.ndarray) -> None:
    r = d - m
    peak = float(np.max(np.abs(d - d.mean(axis=-1, keepdims=True)))) or 1.0
    if not np.all(np.isfinite(r)) or float(np.max(np.abs(r - r.mean(axis=-1, keepdims=True)))) > MAX_GROWTH * peak:
        raise LoopDivergence(f"controller {name!r}: the downstream loop diverges (residual grows beyond "
                             f"{MAX_GROWTH:g} x the signal's peak fluctuation)")


def relax(controller, xy: np.ndarray, noise: np.ndarray | None, loop, requirements: Sequence = (),
          tol: float | None = None, max_iter: int | None = None, depth: int = ANDERSON_DEPTH,
          stall_runs: int | None = None, fmap=None, march: bool = True):
    """The downstream loop of ANY causal controller by waveform relaxation on the whole series.

    ``xy`` is ``d (2, n)``, ``noise`` the sensor noise (or ``None``), ``loop`` the true loop
    (``mirror`` true, ``mirror_model`` what the controller knows); ``requirements`` are run
    on the same ``d_hat`` first (a supervisor's shadow candidates). The fixed point is
    ``d_hat = F(d_hat) = d + n - (G - G_model) K(d_hat)``; each run evaluates ``F`` once.
    ``depth = 0`` is the plain iteration ``d_hat <- F(d_hat)`` (exact on the first ``i`` samples
    after ``i`` runs); ``depth > 0`` mixes the last ``depth`` runs (Anderson acceleration, the
    nonlinear GMRES-like variant: fewer runs of expensive controllers, the same fixed point).
    Stops when ``max |F(d_hat) - d_hat| <= tol x std(d + n)`` (then ``u = K(d_hat)`` is the
    loop's command to that accuracy). Raises :class:`LoopDivergence` if the fixed-point residual keeps
    growing, if a command is not finite, or if the loop's residual on the beam grows; with
    ``march=False`` also if the whole series has not converged in ``max_iter`` runs or its residual
    has not fallen below :data:`STALL_RATIO` x its first value after ``stall_runs`` runs (None:
    :data:`STALL_RUNS`; 0: no such check).

    ``march`` (default): there (an adaptive controller whose refit decisions flip between runs: the
    default twin's ``feedforward_adaptive`` at a 5 % mirror error without the readback stalled on one
    minute and needed 38 runs on another) the relaxation marches on from the prefix the last run
    reproduced (:func:`.downstream_faults.relax_faulted`'s time-marching, its ``start``, which checks
    that prefix again on its first run): the same causal answer, tested against the per-sample loop;
    it raises only where the march exceeds its cap.

    With the actuator, a detector or camera faults (``fmap``) it is :func:`.downstream_faults.relax_faulted`.
    """
    from .feedforward import mirror_filter

    if loop.actuator is not None or loop.detector is not None or fmap is not None:
        return relax_faulted(controller, xy, replace(loop, noise=noise), requirements, fmap, tol, max_iter, depth,
                             stall_runs, march=march)
    if isinstance(controller, ResidualPID) and loop.mirror_readback:
        # here its d_hat reads the readback; the march's (relax_faulted's) never does, as the physical PID on the
        # residual (ResidualPID.direct, what sense_one runs): two loops, so no hand-over between them
        march = False
    stall_runs = STALL_RUNS if stall_runs is None else int(stall_runs)
    tol = loop.relax_tol if tol is None else float(tol)
    max_iter = loop.relax_max_iter if max_iter is None else int(max_iter)
    d = np.atleast_2d(np.asarray(xy, dtype=float))
    s = d if noise is None else d + noise
    view = view_loop(loop)
    exact = reconstruction_exact(loop)
    scale = _scale(s)
    s, w = _readback_terms(loop, s)
    x = s
    change, res, converged, it, history = float("inf"), None, False, 0, []
    fs, gs = [], []  # Anderson histories of F(x) - x and F(x)
    stalled = False
    for it in range(1, max(int(max_iter), 1) + 1):
        x_run = x  # the iterate this run evaluates F at (the march's start if it does not converge)
        res = _run_with(controller, requirements, x, view)
        u = np.asarray(res.command, dtype=float)
        if not np.all(np.isfinite(u)):
            raise LoopDivergence(f"controller {controller.name!r}: non-finite command in downstream iteration {it}")
        if exact:  # d_hat = d + n exactly, whatever u is
            converged, change = True, 0.0
            break
        g = s - w * _model_error(u, loop)
        f = g - x
        change = float(np.max(np.abs(f))) / scale
        if change <= tol:
            converged = True
            break
        history.append(change)
        if len(history) > 4 and change > 1.0 and history[-1] > history[-2] > history[-3] > history[-4]:
            raise LoopDivergence(  # before the stall check: a growing residual raises, marching or not
                f"controller {controller.name!r}: the downstream loop through d_hat diverges (fixed-point residual "
                f"grows to {change:.2e} x std(signal) by run {it}: |(G - G_model) K| > 1 at some frequency)"
            )
        if 0 < stall_runs <= len(history) and change > STALL_RATIO * history[0]:
            if march:
                stalled = True
                break
            raise LoopDivergence(
                f"controller {controller.name!r}: the downstream loop through d_hat does not contract (fixed-point "
                f"residual {history[0]:.2e} -> {change:.2e} x std(signal) in {it} runs: |(G - G_model) K| near or "
                f"above 1, or the loop is unstable)"
            )
        x = g
        if depth > 0:
            fs.append(f.ravel())
            gs.append(g.ravel())
            if len(fs) > depth + 1:
                fs.pop(0)
                gs.pop(0)
            if len(fs) > 1:
                dF = np.diff(np.array(fs), axis=0).T  # (2n, m)
                dG = np.diff(np.array(gs), axis=0).T
                gamma = np.linalg.lstsq(dF, fs[-1], rcond=None)[0]
                x = (gs[-1] - dG @ gamma).reshape(s.shape)
    if not converged and march:
        bad = ~(np.abs(f) / scale <= tol).all(axis=0)  # the samples the last run did not reproduce (NaN: not)
        q = int(np.argmax(bad)) if bad.any() else d.shape[1]
        _log.info("relax %s: the whole series %s after %d runs (residual %.2e, reproduced up to sample %d of %d): "
                  "time-marching", controller.name, "stalled" if stalled else "did not converge", it, change, q, d.shape[1])
        marched = relax_faulted(controller, xy, replace(loop, noise=noise), requirements, None, tol, max_iter, depth,
                                stall_runs, start=(x_run, q, it))
        marched.extra.pop("valid", None)  # no faults: every frame trusted (the per-minute arrays keep one shape)
        return marched
    if not converged:
        raise LoopDivergence(
            f"controller {controller.name!r}: the downstream loop did not converge in control.relaxation.max_iter="
            f"{max_iter} runs (last residual {change:.2e} > tol {tol:g}): the loop gain |(G - G_model) K| is not "
            f"below 1 or the loop is unstable"
        )
    m = mirror_filter(u, loop.mirror)
    _check_growth(controller.name, d, m)
    return SensedResult(command=u, mirror=m, reference=res.reference, events=res.events, extra=res.extra,
                        iterations=it, converged=True, change=change)


def simulate_per_sample(controller, xy: np.ndarray, noise: np.ndarray | None, loop, requirements: Sequence = (),
                        fmap=None):
    """Reference implementation of the downstream loop: one controller run per sample (O(n^2); tests only).

    At each ``k``: ``d_hat[k] = d[k] + n[k] - ((G - G_model) u)[k]`` from ``u[:k]`` (strictly
    proper), then ``u[k]`` = the controller's command at ``k`` on ``d_hat[:k+1]``.
    Returns ``(m, u)``. With the actuator, a detector or camera faults (``fmap``):
    :func:`.downstream_faults.simulate_per_sample_faulted` (``u`` is then what the mirror was driven with).
    """
    from .feedforward import mirror_filter

    if loop.actuator is not None or loop.detector is not None or fmap is not None:
        m, v, _ = simulate_per_sample_faulted(controller, xy, replace(loop, noise=noise), requirements, fmap)
        return m, v

    d = np.atleast_2d(np.asarray(xy, dtype=float))
    s = d if noise is None else d + noise
    s, w = _readback_terms(loop, s)
    w = np.broadcast_to(np.asarray(w, float).reshape(1, -1), (1, d.shape[1]))
    view = view_loop(loop)
    n = d.shape[1]
    u = np.zeros_like(d)
    d_hat = np.zeros_like(d)
    for k in range(n):
        trial = u.copy()
        trial[:, k:] = u[:, [k - 1]] if k else 0.0
        if k == 0 or w[0, k] == 0.0:
            d_hat[:, k] = s[:, k]  # readback: y + m measured; k = 0: steady start, (G - G_model) u0 = 0 (DC gain 1)
        else:
            d_hat[:, k] = s[:, k] - _model_error(trial[:, : k + 1], loop)[:, k]
        u[:, k] = np.asarray(_run_with(controller, requirements, d_hat[:, : k + 1], view).command)[:, k]
    return mirror_filter(u, loop.mirror), u


def model_error_polynomials(mirror, mirror_model) -> tuple[np.ndarray, np.ndarray]:
    """``(b, a)``: ``G - G_model`` over the common denominator ``a_G a_model`` (powers of ``z^-1``)."""
    bg, ag = tf_coefficients(mirror)
    bm, am = tf_coefficients(mirror_model)
    return _add(np.convolve(bg, am), -np.convolve(bm, ag)), np.convolve(ag, am)


def lti_closed_loop(b_k, a_k, loop) -> tuple[np.ndarray, np.ndarray]:
    """``s = d + n -> u`` of an LTI controller ``K = b_k / a_k`` (on ``d_hat``, powers of ``z^-1``).

    ``u = K (s - (G - G_model) u)`` gives ``u = K / (1 + K (G - G_model)) s``; with a
    position readback ``d_hat = s`` and ``u = K s``.
    """
    if loop.mirror_readback:
        return np.asarray(b_k, float), np.asarray(a_k, float)
    b_k, a_k = np.asarray(b_k, float), np.asarray(a_k, float)
    b_dg, a_dg = model_error_polynomials(loop.mirror, loop.mirror_model)
    b = np.convolve(b_k, a_dg)
    a = _add(np.convolve(a_k, a_dg), np.convolve(b_k, b_dg))
    return b, a


def simulate_lti(b_k, a_k, xy: np.ndarray, noise: np.ndarray | None, loop) -> tuple[np.ndarray, np.ndarray]:
    """``(m, u)`` of :func:`lti_closed_loop` by one ``lfilter`` (steady start); raises if unstable."""
    from .feedforward import mirror_filter

    d = np.atleast_2d(np.asarray(xy, dtype=float))
    s = d if noise is None else d + noise
    b, a = lti_closed_loop(b_k, a_k, loop)
    r = _max_radius(a)
    if not r < 1.0:
        raise LoopDivergence(f"downstream LTI loop is unstable (largest pole radius {r:.4f})")
    u = _filter(b / a[0], a / a[0], s, "steady")
    return mirror_filter(u, loop.mirror), u


def lti_rows(controller) -> list | None:
    """Per-row ``(b, a)`` (powers of ``z^-1``) of an LTI controller on ``d_hat`` where known, else ``None``.

    The control-aware feedforward: ``u_i = z^-L h_i(z) d_hat_i``; a controller with its own
    ``lti_rows()`` method (``lqg``) gives its rows (an affine one, ``u = K d_hat + u0``: its
    offset is added by :func:`simulate_lti_rows`). (Predictive PIDs switch reference at their
    warm-up, so they are not LTI over a segment.)
    """
    own = getattr(controller, "lti_rows", None)
    if callable(own):
        return own()
    if type(controller) is Feedforward:
        fir = controller.fir
        return [(np.concatenate([np.zeros(int(fir.L)), np.asarray(h, float)]), np.ones(1)) for h in fir.h]
    return None


def simulate_lti_rows(controller, rows, xy, noise, loop) -> SensedResult:
    """The downstream loop of an LTI controller by one ``lfilter`` per row (unstable: :class:`LoopDivergence`).

    A controller with its own ``lti_rows()`` may be affine (``lqg`` acts on ``d_hat`` minus its
    model's mean) and high-order with poles near ``z = 1``, where the steady start of a
    transfer function in powers of ``z^-1`` is ill-conditioned. So the loop is taken about
    the first sample ``s0``: ``u0`` = the controller's own command on ``s0`` held (its steady
    state), ``u = u0 + CL (s - s0 - (G - G_model) u0)`` from rest, ``CL = K / (1 + K (G - G_model))``
    (exact for an affine ``K``; the mirrors' DC gains are equal, so ``(G - G_model) u0 = 0``).
    Such rows are closed in state space (:func:`_closed_loop_ss`), from the controller's own
    state space where known (:func:`lti_state_space`): multiplying out the polynomials of a
    20th-order LQG loses about 1 % of the command near its lines, a 30th-order one its stability.
    """
    from .feedforward import mirror_filter

    d = np.atleast_2d(np.asarray(xy, dtype=float))
    s = d if noise is None else d + noise
    u0, spaces = None, lti_state_space(controller)
    if callable(getattr(controller, "lti_rows", None)):
        s0 = np.repeat(s[:, :1], s.shape[1], axis=1)
        u0 = np.asarray(controller.run(s0, view_loop(loop)).command, dtype=float)
        s = s - s0 - (0.0 if reconstruction_exact(loop) else _model_error(u0, loop))
    u = np.empty_like(d)
    for i, (b_k, a_k) in enumerate(rows):
        if u0 is not None:
            r, u[i] = _closed_loop_ss(b_k, a_k, loop, s[i], None if spaces is None else spaces[i])
        else:
            b, a = lti_closed_loop(b_k, a_k, loop)
            r = _max_radius(a)
        if not r < 1.0:
            raise LoopDivergence(
                f"controller {controller.name!r}: the downstream loop through d_hat is unstable (axis {i}: largest "
                f"closed-loop pole radius {r:.4f}; the mirror model is too far off for this controller)"
            )
        if u0 is None:
            u[i] = _filter(b / a[0], a / a[0], s[i : i + 1], "steady")[0]
    if u0 is not None:
        u = u + u0
    m = mirror_filter(u, loop.mirror)
    _check_growth(controller.name, d, m)
    return SensedResult(command=u, mirror=m, iterations=0)


def lti_state_space(controller) -> list | None:
    """Per row ``(A, B, C, D, L)`` of an LTI controller on ``d_hat`` in state space (``L``: samples of dead
    time before it), where known: the controller's own ``lti_state_space()``, or ``lqg``'s design.

    A 30th-order LQG's transfer function in powers of ``z^-1`` (its ``lti_rows``) does not
    carry its poles: closing the loop from it gave a pole radius of 1.31 where its own state
    space gives 0.999 (quick twin, 10 % mirror error).
    """
    own = getattr(controller, "lti_state_space", None)
    if callable(own):
        return own()
    from .lqg import LQG

    if isinstance(controller, LQG):
        return [(ax.Ac, ax.Bc, ax.Cc, ax.Dc, int(controller.design.L)) for ax in controller.design.axes]
    return None


def _controller_ss(b_k, a_k, ts: float, ss=None):
    """``K`` as a python-control state space: from ``ss = (A, B, C, D, L)`` where given, else from ``b_k / a_k``."""
    import control as ct

    if ss is not None:
        A, B, C, D, L = ss
        k = ct.ss(A, np.reshape(B, (-1, 1)), np.reshape(C, (1, -1)), np.reshape(D, (1, 1)), ts)
        if L:
            k = k * ct.ss(ct.tf([1.0], [1.0] + [0.0] * int(L), ts))
        return k
    n = max(len(b_k), len(a_k))
    b = np.concatenate([np.asarray(b_k, float), np.zeros(n - len(b_k))])  # powers of z^-1 -> of z
    a = np.concatenate([np.asarray(a_k, float), np.zeros(n - len(a_k))])
    return ct.ss(ct.tf(b, a, ts))


def _closed_loop_ss(b_k, a_k, loop, x: np.ndarray, ss=None) -> tuple[float, np.ndarray]:
    """``(largest pole radius, u)`` of ``u = K (x - (G - G_model) u)`` from rest, in state space:
    ``K`` from ``ss = (A, B, C, D, L)`` where given, else from ``b_k / a_k``."""
    import control as ct

    k = _controller_ss(b_k, a_k, loop.ts, ss)
    dg = ct.ss(as_transfer_function(loop.mirror)) - ct.ss(as_transfer_function(loop.mirror_model)) if not reconstruction_exact(loop) else None
    cl = k if dg is None else ct.feedback(k, dg)
    r = float(np.max(np.abs(np.linalg.eigvals(cl.A)))) if cl.nstates else 0.0
    if not r < 1.0:
        return r, np.zeros_like(x)
    return r, np.asarray(ct.forced_response(cl, U=x).outputs, dtype=float).reshape(-1)


def simulate_dropout(controller, rows, xy, noise, loop) -> SensedResult:
    """An LTI controller's downstream loop with a readback that drops out, exactly, sample by sample.

    ``d_hat = s_r - w (G - G_model) u`` with ``w`` = 1 in the dropout window (the model path) and
    0 where the readback works: a switched linear loop, so one state-space recursion per axis
    (the controller's own state space where known, :func:`lti_state_space`), about the first
    sample like :func:`simulate_lti_rows`. The waveform relaxation reaches the same fixed point
    only where it contracts (it did not for ``lqg`` at -10 % through a 0.5 s window).
    """
    import control as ct

    from .feedforward import mirror_filter

    d = np.atleast_2d(np.asarray(xy, dtype=float))
    s = d if noise is None else d + noise
    s_r, w = _readback_terms(loop, s)
    w = np.broadcast_to(np.asarray(w, float).reshape(1, -1), (1, d.shape[1]))[0]
    s0 = np.repeat(s_r[:, :1], s.shape[1], axis=1)
    u0 = np.asarray(controller.run(s0, view_loop(loop)).command, dtype=float)
    x = s_r - s0
    spaces = lti_state_space(controller)
    dg = ct.ss(as_transfer_function(loop.mirror)) - ct.ss(as_transfer_function(loop.mirror_model))
    Ad, Bd, Cd = np.asarray(dg.A), np.asarray(dg.B)[:, 0], np.asarray(dg.C)[0]
    u = np.empty_like(d)
    for i, (b_k, a_k) in enumerate(rows):
        k = _controller_ss(b_k, a_k, loop.ts, None if spaces is None else spaces[i])
        Ak, Bk, Ck, Dk = np.asarray(k.A), np.asarray(k.B)[:, 0], np.asarray(k.C)[0], float(np.asarray(k.D)[0, 0])
        xk, xd = np.zeros(Ak.shape[0]), np.zeros(Ad.shape[0])
        v = np.empty(d.shape[1])
        for j in range(d.shape[1]):
            xin = x[i, j] - w[j] * (Cd @ xd)
            v[j] = Ck @ xk + Dk * xin
            xk = Ak @ xk + Bk * xin
            xd = Ad @ xd + Bd * v[j]
            if not np.isfinite(v[j]) or abs(v[j]) > 1e12:
                raise LoopDivergence(f"controller {controller.name!r}: the downstream loop diverges in the readback's "
                                     f"dropout (sample {j})")
        u[i] = u0[i] + v
    m = mirror_filter(u, loop.mirror)
    _check_growth(controller.name, d, m)
    return SensedResult(command=u, mirror=m, iterations=0)


# ---- the simulation branch -------------------------------------------------------------
def as_sensed(controller, loop):
    """The controller that runs in ``loop.sensing``: downstream, the traditional PID acts on the residual."""
    if loop.sensing == "downstream" and type(controller) is TraditionalPID:
        return ResidualPID(controller.name, anti_windup=controller.anti_windup)
    return controller


def _transitive(c, by_name) -> list:
    order, seen = [], set()

    def visit(x):
        for req in x.requires:
            if req not in seen:
                seen.add(req)
                visit(by_name[req])
                order.append(by_name[req])

    visit(c)
    return order


def settle_samples(loop, tol: float, cap: int) -> int:
    """Settling of the downstream traditional PID loop (raises :class:`LoopDivergence` if unstable)."""
    return ResidualLoop(loop.mirror, _residual_gains(loop), loop.ts, _delay(loop)).settling_samples(tol, cap)


def run_sensed(xy: np.ndarray, loop, controllers: Sequence) -> dict:
    """Every controller's result with the loop's sensing and noise (name -> Result, in run order)."""
    if loop.sensing not in SENSING:
        raise ConfigError(f"control.sensing: expected one of {', '.join(SENSING)}, got {loop.sensing!r}")
    d = np.atleast_2d(np.asarray(xy, dtype=float))
    noise = loop.noise
    if noise is not None and np.shape(noise) != d.shape:
        raise DataError(f"sensor noise has shape {np.shape(noise)}, the signal {d.shape}")
    order = run_order([as_sensed(c, loop) for c in controllers])
    results: dict = {}
    if loop.sensing == "upstream":
        s = d if noise is None else d + noise
        for c in order:
            results[c.name] = c.run(s, loop, results)
        return results
    by_name = {c.name: c for c in order}
    for c in order:
        results[c.name] = sense_one(c, d, loop, by_name)
    return results


def sense_one(c, xy: np.ndarray, loop, by_name: Mapping) -> Result:
    """One controller in the downstream loop it drives alone (its requirements run in its shadow).

    ``by_name``: every controller by name, already mapped by :func:`as_sensed`. The PID on the
    residual and known LTI controllers take their transfer-function path, the others :func:`relax`.
    """
    d = np.atleast_2d(np.asarray(xy, dtype=float))
    noise = loop.noise
    exact = reconstruction_exact(loop)
    if isinstance(c, PredictivePID) and isinstance(getattr(c, "_forecast", None), np.ndarray) and (
            noise is not None or not exact):
        raise ConfigError(f"controller {c.name!r}: a precomputed forecast cannot follow the sensor's d_hat "
                          f"(noise or a mirror error); build it from its Forecaster")
    rows = lti_rows(c)
    if isinstance(c, ResidualPID):
        return c.direct(d, noise, loop)
    if rows is not None and not exact and not loop.mirror_readback:  # exact: relax() needs one run, same numbers
        return simulate_lti_rows(c, rows, d, noise, loop)
    if rows is not None and not exact:  # a readback that drops out: a switched linear loop
        return simulate_dropout(c, rows, d, noise, loop)
    return relax(c, d, noise, loop, _transitive(c, by_name))


def configure_loop(loop, cfg: dict, info: Mapping, segment_id: str, n: int):
    """``loop`` (as :func:`registry.load_loop` builds it) with the config's sensing, noise and mirror error.

    ``cfg['control']`` keys ``sensing``, ``noise`` (``level``, ``floor``, ``seed``),
    ``mirror_error`` (``f_pct``, ``zeta_pct``: the true mirror vs ``control.mirror``, the
    model every controller was designed with) and ``relaxation``. ``info`` is ``pid.json``
    (training raw RMS and measured noise floor). Gains (``pid.json`` ``by_sensing``): the
    traditional PID gets the gains tuned for its loop (``C G`` upstream, ``C D G``
    downstream); the PID servos of the controllers that follow a reference (predictive PIDs)
    get, with ``control.servo_gains: sensing``, the same gains (one set per sensing, the
    DESIGN rule), or with ``upstream`` the upstream ones (their loop ``C G_model`` has no
    delay inside; faster, but ``|(G - G_model) K|`` is larger: with a 10 % mirror error the
    loop through ``d_hat`` can become unstable, or too close for the relaxation).

    ``cfg['actuator']`` (``enabled: true``): the loop carries the
    :class:`~predictive_pointing.control.actuator.Actuator`, so every controller runs through
    it (upstream and noise-free: :func:`~predictive_pointing.control.controllers.run_faulted`;
    downstream or with sensor noise: :func:`run_faulted_sensed`; the stroke is centred per
    ``actuator.centre`` there).
    """
    from .actuator import Actuator

    out = _configured(loop, cfg, info, segment_id, n)
    act = Actuator.from_config(cfg)
    return out if act is None else replace(out, actuator=act)


def _configured(loop, cfg: dict, info: Mapping, segment_id: str, n: int):
    """:func:`configure_loop` without the actuator."""
    ctl = cfg["control"]
    return sensed_loop(loop, info, segment_id, n, sensing=ctl["sensing"], level=ctl["noise"]["level"],
                       floor=ctl["noise"]["floor"], seed=ctl["noise"]["seed"],
                       f_pct=ctl["mirror_error"]["f_pct"], zeta_pct=ctl["mirror_error"]["zeta_pct"],
                       tol=ctl["relaxation"]["tol"], max_iter=ctl["relaxation"]["max_iter"],
                       servo_gains=ctl["servo_gains"], readback=ctl["mirror_readback"],
                       readback_level=ctl["readback"]["noise"], readback_seed=ctl["readback"]["seed"],
                       dropout_start_s=ctl["readback"]["dropout_start_s"], dropout_s=ctl["readback"]["dropout_s"])


def sensed_loop(loop, info: Mapping, segment_id: str, n: int, sensing: str,
                level: float = schema_default("control.noise.level"),
                floor: bool = schema_default("control.noise.floor"),
                seed: int = schema_default("control.noise.seed"),
                f_pct: float = schema_default("control.mirror_error.f_pct"),
                zeta_pct: float = schema_default("control.mirror_error.zeta_pct"),
                tol: float = schema_default("control.relaxation.tol"),
                max_iter: int = schema_default("control.relaxation.max_iter"),
                servo_gains: str = schema_default("control.servo_gains"),
                readback: bool = schema_default("control.mirror_readback"),
                readback_level: float = schema_default("control.readback.noise"),
                readback_seed: int = schema_default("control.readback.seed"),
                dropout_start_s: float = schema_default("control.readback.dropout_start_s"),
                dropout_s: float = schema_default("control.readback.dropout_s")):
    """A copy of ``loop`` for one realism condition (see :func:`configure_loop`).

    With ``readback``: its noise has std ``readback_level`` x the training raw RMS (per axis:
    the mirror follows the disturbance, so that is its position's scale), and it drops out
    over ``[dropout_start_s, dropout_start_s + dropout_s)``.
    """
    from .mirror import mirror_discrete
    from .pid import PIDGains

    if sensing not in SENSING:
        raise ConfigError(f"control.sensing: expected one of {', '.join(SENSING)}, got {sensing!r}")
    mirror = info["mirror"]
    model = mirror_discrete(mirror["f_hz"], mirror["zeta"], loop.ts)
    if f_pct or zeta_pct:
        true = mirror_discrete(mirror["f_hz"] * (1 + f_pct / 100.0), mirror["zeta"] * (1 + zeta_pct / 100.0), loop.ts)
    else:
        true = model
    if servo_gains not in SERVO_GAINS:
        raise ConfigError(f"control.servo_gains: expected one of {', '.join(SERVO_GAINS)}, got {servo_gains!r}")
    gains, residual = loop.gains, loop.residual_gains
    by = info.get("by_sensing", {})
    servo = sensing if servo_gains == "sensing" else "upstream"
    if servo in by:  # the PID servos of the controllers that follow a reference
        gains = PIDGains.from_dict(by[servo])
    if sensing == "downstream" and "downstream" in by:  # the PID on the measured residual: C D G
        residual = PIDGains.from_dict(by["downstream"])
    noise = None
    if level > 0 or floor:
        fl = info["noise_floor"] if floor else None
        std = noise_std(level, info["raw_rms"], fl)
        noise = sensor_noise((len(info["raw_rms"]), n), std, seed, segment_id)
    if not (np.isfinite(readback_level) and readback_level >= 0):
        raise ConfigError(f"control.readback.noise: expected a non-negative fraction, got {readback_level}")
    rb_noise = rb_valid = None
    if readback:
        if readback_level > 0:
            rb_noise = readback_noise((len(info["raw_rms"]), n), float(readback_level) * np.asarray(info["raw_rms"], float),
                                      readback_seed, segment_id)
        rb_valid = readback_valid(n, loop.ts, float(dropout_start_s), float(dropout_s))
    return replace(loop, mirror=true, mirror_model=model, gains=gains, residual_gains=residual, sensing=sensing,
                   noise=noise, relax_tol=float(tol), relax_max_iter=int(max_iter), mirror_readback=bool(readback),
                   readback_noise=rb_noise, readback_valid=rb_valid)


# the faulted sensed loop lives in its own module; its entry points are re-exported here, where the
# sensed loop's callers look for them
from .downstream_faults import (  # noqa: E402,F401  (it imports this module's names)
    relax_faulted,
    run_faulted_sensed,
    simulate_faulted_sensed,
    simulate_per_sample_faulted,
)
