"""LQG control with identified vibration modes (the adaptive-optics answer), static and re-identified.

Per axis, on the training minute only (:func:`identify_axis`):

* **Lines.** Welch spectrum (``lqg.nperseg``); the background under the lines is its running
  median over ``lqg.median_hz``. A *line* is a local maximum of ``10 log10(P / background)``
  with a prominence of at least ``lqg.peak_db`` dB (``scipy.signal.find_peaks``); the
  strongest ``lqg.max_modes`` by line power are kept (the count criterion: every peak that
  clears the threshold, capped). Frequency: parabolic interpolation of ``log P`` at the peak;
  damping ``zeta = (df_half - B_w) / (2 f)`` from the half-power width of the excess
  ``P - background`` less the Hann window's 3 dB width ``B_w = 1.44 fs / nperseg`` (floored at
  ``B_w / 4``); power: the excess integrated over the peak. Each line is a noise-driven
  resonant AR(2) mode with poles ``exp(-zeta w Ts +- i w Ts sqrt(1 - zeta^2))``, driven so that
  its variance is the line's power.
* **Background.** An AR(``lqg.background_order``) of the smooth background spectrum (its
  autocovariance is the spectrum's inverse FFT; Levinson on that *model* spectrum).

**Model** (:func:`axis_state_space`): modes + background + the latency as a shift register of
``L = timing.latency_samples`` past values (the controller sees ``z[k] = d[k - L]``, the
fractional latency rounded up as for every learned controller) + the mirror model (ZOH, as
:func:`~predictive_pointing.control.mirror.mirror_tf`) in one discrete state space.
**Gains:** the Kalman filter gain and the LQR gain from the two discrete algebraic Riccati
equations (``scipy.linalg.solve_discrete_are``; a test checks python-control's ``dlqe`` /
``dlqr`` against them), with the cost ``(d - m)^2 + rho u^2`` (``rho = lqg.control_weight``):
the minimum-variance command, which makes the mirror's position when it acts the best
prediction of the disturbance, through the mirror's dynamics. ``lqg.measurement_noise``
(x the axis variance) regularises the filter.

The steady-state LQG is LTI: :class:`LQGDesign` turns it into one transfer function from
``z = d[k - L]`` to ``u[k]`` per axis, applied with ``scipy.signal.sosfilt`` (second-order
sections; numerically safe for lightly damped poles) from the steady state on ``d[0]``, so a
segment costs a few ms. :meth:`LQGDesign.streaming` is the same controller as a per-sample
state-space update (the streaming cost, tested equal to the filter). The offset is handled as
the feedforward handles it: the controller acts on ``z - mean(train)`` and adds the mean.

**With an actuator** (``loop.actuator``, docs/faults.md "Saturation and the model-based
controllers"): the controller's mirror-model state is driven by what the actuator let through
(the stroke and the DAC), not by the command it computed (:func:`actuated`: the exact LTI
command wherever no limit acted since that state last agreed with it, a compiled per-sample
loop inside); the slew limit is not fed back (measured: it drives the LQR's mirror inversion
into a full-slew limit cycle), so a slew-limited command is clipped afterwards as before. With
``actuator.saturation_feedback: false`` every limit clips afterwards (the behaviour before).

**Invalid frames** (``loop.valid``, docs/faults.md): the Kalman filter skips its measurement update
and predicts (the modes ring on as the model says). In the simulation the invalid measurement is
replaced by the filter's predicted one, ``C x[k|k-1]``, plus the running mean of its recent
innovations (``LEVEL_MEMORY_MS``: the level a stationary model lacks, after a step); a gap that
starts while the innovations are far above their usual level (``GUARD_*``: the onset of a
disturbance the model lacks) is held instead. The same LTI filter runs on that sequence
(:func:`bridged_measurement`, a compiled per-sample state-space loop for the prediction; tested
against a per-sample Kalman filter and LQR). Up to the first
invalid frame, and wherever every frame is valid, the command is the ``sosfilt`` path's to the bit;
the actuator path (:func:`actuated`) takes the bridged command as it takes the LTI one (the
disturbance estimate does not depend on the commands). ``lqg_adaptive`` bridges with every design
it runs and does not learn from invalid frames (identification on segments of valid frames only,
vetting on the valid held-out frames, no line check over a second that holds one).

The refit policy is the one of :mod:`~predictive_pointing.control.safe_refit` (hold out the newest
targets, validate before acting, crossfade), applied in command space: its ``validate`` and
trust region work on the Gram matrices of a linear-in-parameters model, which an LQG is not.

``lqg_adaptive`` (:class:`AdaptiveLQG`) re-identifies on the trailing ``lqg.adaptive.window_s``
of the data it has seen, every ``lqg.adaptive.period_s`` and when a line appears (checked
every ``lqg.adaptive.check_s`` on the newest second) that the model lacks; each candidate
is vetted on the newest ``lqg.adaptive.holdout_s`` (not used to identify it) against the
model in use and only switched in when it leaves a smaller residual there; the switch
crossfades the two commands over ``lqg.adaptive.crossfade_ms`` (bumpless: the new filter has
run on the whole past, so its state is warm).
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass

import numpy as np

from ..config import schema_default
from ..errors import ConfigError
from .controllers import Controller, Loop, Result

log = logging.getLogger(__name__)

#: the Hann window's 3 dB bandwidth in bins (Welch's default window)
HANN_3DB_BINS = 1.44
#: lines are looked for between this many bins above DC and 0.98 x Nyquist
MIN_LINE_BINS = 3
#: the background model's spectrum is floored at this fraction of its peak (60 dB): a band-limited,
#: noise-free background otherwise gives an AR with ~1e-10 innovation and an ill-posed Kalman DARE
BG_FLOOR = 1e-6
#: an ill-conditioned Kalman DARE is retried this many times, each with 10x the measurement noise
DARE_RETRIES = 2
#: invalid frames: memory of the innovations' running mean added to the bridged measurement (the level a
#: stationary model lacks: after a step the forecast would revert to the training mean; measured, bridging.txt)
LEVEL_MEMORY_MS = 50.0
#: invalid frames: a gap is held, not bridged, where the innovations' mean square over the last GUARD_SHORT_MS
#: before it exceeds GUARD_RATIO x their mean square over GUARD_LONG_MS (the data are not what the model says:
#: an unmodelled burst; measured, bridging_classes.txt). Both running means bias-corrected from the first frame
GUARD_SHORT_MS = 10.0
GUARD_LONG_MS = 1000.0
GUARD_RATIO = 9.0
#: lqg_adaptive: a line the model lacks triggers a refit when it holds this fraction of the newest variance
NEW_LINE_POWER = 0.05


# ---- identification -------------------------------------------------------------------
@dataclass
class Mode:
    """One resonant AR(2) line: frequency (Hz), damping ratio, variance."""

    f_hz: float
    zeta: float
    power: float

    def ar(self, ts: float) -> tuple[float, float]:
        """``(a1, a2)`` of ``x[k] = a1 x[k-1] + a2 x[k-2] + w[k]``."""
        w = 2.0 * np.pi * self.f_hz
        z = min(self.zeta, 0.99)
        r = np.exp(-z * w * ts)
        th = w * ts * np.sqrt(1.0 - z * z)
        return 2.0 * r * np.cos(th), -r * r

    def drive(self, ts: float) -> float:
        """Variance of ``w`` that gives the mode the variance :attr:`power`."""
        a1, a2 = self.ar(ts)
        gain = (1.0 - a2) / ((1.0 + a2) * ((1.0 - a2) ** 2 - a1 * a1))  # var(x) / var(w) of an AR(2)
        return float(self.power / gain)


@dataclass
class AxisModel:
    """The identified disturbance of one axis: lines, AR background, mean."""

    modes: list
    bg_ar: np.ndarray  # background b[k] = sum_i bg_ar[i] b[k-1-i] + e[k]
    bg_var: float  # var(e)
    mean: float
    variance: float  # of the training signal (scales the measurement noise)


def _welch(x: np.ndarray, ts: float, nperseg: int, valid: np.ndarray | None = None):
    """Welch's spectrum of ``x``; with ``valid``, of the segments that hold valid frames only (each
    maximal valid run's Welch, weighted by its segment count: the mean over exactly those segments)."""
    from scipy.signal import welch

    nper = int(min(nperseg, x.size))
    if valid is None or bool(np.all(valid)):
        return welch(x, fs=1.0 / ts, nperseg=nper, detrend="constant")
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(valid, dtype=np.int8), [0]])))
    total, count, f = None, 0, None
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a < nper:
            continue
        f, p = welch(x[a:b], fs=1.0 / ts, nperseg=nper, detrend="constant")
        m = (b - a - nper) // (nper - nper // 2) + 1
        total = m * p if total is None else total + m * p
        count += m
    if total is None:
        raise ConfigError(f"lqg: no run of {nper} valid frames to identify on (invalid frames are left out)")
    return f, total / count


def background_spectrum(p: np.ndarray, df: float, median_hz: float) -> np.ndarray:
    """The smooth background under the lines: running median of ``p`` over ``median_hz``."""
    from scipy.ndimage import median_filter

    width = max(3, int(round(median_hz / df)) | 1)
    return np.maximum(median_filter(p, size=width, mode="nearest"), np.finfo(float).tiny)


def find_lines(f: np.ndarray, p: np.ndarray, bg: np.ndarray, nperseg: int, peak_db: float, max_modes: int) -> list:
    """Lines of the spectrum ``p`` above ``bg`` (see the module docstring), strongest first."""
    from scipy.signal import find_peaks

    df = float(f[1] - f[0])
    excess_db = 10.0 * np.log10(np.maximum(p, np.finfo(float).tiny) / bg)
    peaks, _ = find_peaks(excess_db, prominence=float(peak_db))
    peaks = peaks[(peaks >= MIN_LINE_BINS) & (peaks < 0.98 * (f.size - 1))]
    excess = np.maximum(p - bg, 0.0)
    bw = HANN_3DB_BINS * df  # df = fs / nperseg
    out = []
    for i in peaks:
        half = 0.5 * excess[i]
        lo = i
        while lo > 0 and excess[lo - 1] > half:
            lo -= 1
        hi = i
        while hi < f.size - 1 and excess[hi + 1] > half:
            hi += 1
        # interpolated half-power crossings
        fl = f[lo] - df * (excess[lo] - half) / max(excess[lo] - excess[lo - 1], 1e-300) if lo > 0 else f[lo]
        fh = f[hi] + df * (excess[hi] - half) / max(excess[hi] - excess[hi + 1], 1e-300) if hi < f.size - 1 else f[hi]
        width = max(fh - fl - bw, bw / 4.0)
        if 0 < i < f.size - 1:  # parabolic interpolation of log p
            y0, y1, y2 = np.log(p[i - 1 : i + 2])
            den = y0 - 2 * y1 + y2
            off = 0.5 * (y0 - y2) / den if den < 0 else 0.0
        else:
            off = 0.0
        f0 = float(f[i] + np.clip(off, -0.5, 0.5) * df)
        span = int(np.ceil(3 * (fh - fl) / df)) + 1
        power = float(np.sum(excess[max(i - span, 0) : i + span + 1]) * df)
        out.append(Mode(f_hz=f0, zeta=float(width / (2.0 * f0)), power=power))
    out.sort(key=lambda m: -m.power)
    return out[: int(max_modes)]


def _ar_of_spectrum(p_bg: np.ndarray, fs: float, order: int) -> tuple[np.ndarray, float]:
    """AR(``order``) whose spectrum fits the one-sided density ``p_bg`` (Levinson on its autocovariance)."""
    from scipy.linalg import solve_toeplitz

    nfft = 2 * (p_bg.size - 1)
    s = p_bg / 2.0
    s[0], s[-1] = p_bg[0], p_bg[-1]
    acov = np.fft.irfft(s, nfft) * fs  # df * nfft = fs
    if order < 1:
        return np.zeros(0), float(acov[0])
    a = solve_toeplitz(acov[:order], acov[1 : order + 1])
    var = float(acov[0] - a @ acov[1 : order + 1])
    return np.asarray(a, float), max(var, 1e-12 * float(acov[0]))


def identify_axis(
    x: np.ndarray,
    ts: float,
    max_modes: int = schema_default("lqg.max_modes"),
    peak_db: float = schema_default("lqg.peak_db"),
    nperseg: int = schema_default("lqg.nperseg"),
    median_hz: float = schema_default("lqg.median_hz"),
    background_order: int = schema_default("lqg.background_order"),
    valid: np.ndarray | None = None,
) -> AxisModel:
    """Lines and AR background of one axis' signal ``x`` (see the module docstring); ``valid``: the frames
    to learn from (the spectrum from segments of valid frames only, the mean and variance of those)."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 64:
        raise ConfigError(f"lqg: identification needs a 1-D signal of >= 64 samples, got shape {x.shape}")
    if valid is not None:
        valid = np.asarray(valid, dtype=bool)
        if valid.shape != x.shape:
            raise ConfigError(f"lqg: valid flags of shape {valid.shape} for a signal of {x.shape}")
    use = x if valid is None else x[valid]
    if not np.all(np.isfinite(use)):
        raise ConfigError("lqg: the identification signal has NaN / inf")
    f, p = _welch(x, ts, nperseg, valid)
    nper = int(min(nperseg, x.size))
    bg = background_spectrum(p, float(f[1] - f[0]), median_hz)
    modes = find_lines(f, p, bg, nper, peak_db, max_modes)
    a, var = _ar_of_spectrum(np.maximum(bg, BG_FLOOR * float(bg.max())), 1.0 / ts, int(background_order))
    return AxisModel(modes=modes, bg_ar=a, bg_var=var, mean=float(use.mean()), variance=float(use.var()) or 1.0)


# ---- model and gains ---------------------------------------------------------------------
@dataclass
class StateSpace:
    """Disturbance + latency + mirror of one axis (``x' = A x + B u + Gw w``)."""

    A: np.ndarray
    B: np.ndarray
    Gw: np.ndarray
    Qw: np.ndarray  # covariance of w
    C_meas: np.ndarray  # z = d[k - L] = C_meas x + v
    R_meas: float
    H: np.ndarray  # residual d[k] - m[k] = H x
    n_dist: int  # leading states that are the disturbance (with the shift register)


def _mirror_ss(mirror) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from scipy.signal import tf2ss

    from .closed_loop import tf_coefficients

    b, a = tf_coefficients(mirror)
    n = max(b.size, a.size)
    b = np.concatenate([b, np.zeros(n - b.size)])
    a = np.concatenate([a, np.zeros(n - a.size)])
    # powers of z^-1 with equal lengths are the same polynomials in z; drop the leading zero of a
    # strictly proper numerator (tf2ss would warn about it)
    return tf2ss(np.trim_zeros(b, "f") if np.any(b) else np.zeros(1), a)


def axis_state_space(model: AxisModel, ts: float, L: int, mirror, measurement_noise: float) -> StateSpace:
    """The LQG design model of one axis (see the module docstring)."""
    blocks, drives, outs = [], [], []
    for mode in model.modes:
        a1, a2 = mode.ar(ts)
        blocks.append(np.array([[a1, a2], [1.0, 0.0]]))
        drives.append(mode.drive(ts))
        outs.append(np.array([1.0, 0.0]))
    q = model.bg_ar.size
    if q:
        comp = np.zeros((q, q))
        comp[0] = model.bg_ar
        comp[1:, :-1] = np.eye(q - 1)
        blocks.append(comp)
        outs.append(np.eye(q)[0])
    else:  # white background: one state that is the noise itself
        blocks.append(np.zeros((1, 1)))
        outs.append(np.ones(1))
    drives.append(model.bg_var)
    nd0 = sum(b.shape[0] for b in blocks)
    from scipy.linalg import block_diag

    A0 = block_diag(*blocks)
    C0 = np.concatenate(outs)
    Gw0 = np.zeros((nd0, len(drives)))
    pos = 0
    for j, b in enumerate(blocks):
        Gw0[pos, j] = 1.0
        pos += b.shape[0]
    L = int(L)
    nd = nd0 + L
    Ad = np.zeros((nd, nd))
    Ad[:nd0, :nd0] = A0
    if L:
        Ad[nd0, :nd0] = C0  # s1[k+1] = d[k]
        for j in range(1, L):
            Ad[nd0 + j, nd0 + j - 1] = 1.0
        C_meas_d = np.zeros(nd)
        C_meas_d[nd - 1] = 1.0
    else:
        C_meas_d = np.concatenate([C0, np.zeros(0)])
    C_now = np.concatenate([C0, np.zeros(L)])
    Gwd = np.vstack([Gw0, np.zeros((L, Gw0.shape[1]))])
    Am, Bm, Cm, Dm = _mirror_ss(mirror)
    if np.any(np.abs(Dm) > 0):
        raise ConfigError("lqg: the mirror model must be strictly proper (ZOH)")
    nm = Am.shape[0]
    A = np.zeros((nd + nm, nd + nm))
    A[:nd, :nd] = Ad
    A[nd:, nd:] = Am
    B = np.vstack([np.zeros((nd, 1)), Bm.reshape(nm, 1)])
    Gw = np.vstack([Gwd, np.zeros((nm, Gwd.shape[1]))])
    H = np.concatenate([C_now, -Cm.reshape(-1)])
    return StateSpace(A=A, B=B, Gw=Gw, Qw=np.diag(drives), C_meas=C_meas_d, R_meas=float(measurement_noise) * model.variance,
                      H=H, n_dist=nd)


def kalman_gain(ss: StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """``(M, P)``: filter gain ``x[k|k] = x[k|k-1] + M (z - C x[k|k-1])`` and the prior covariance (DARE)."""
    from scipy.linalg import solve_discrete_are

    nd = ss.n_dist
    A, C = ss.A[:nd, :nd], ss.C_meas.reshape(1, nd)
    Q = ss.Gw[:nd] @ ss.Qw @ ss.Gw[:nd].T
    scale = ss.R_meas  # solved in units of R (the gain is scale free; the solver is not)
    P = solve_discrete_are(A.T, C.T, Q / scale, np.array([[1.0]])) * scale
    M = P @ C.T / (C @ P @ C.T + ss.R_meas)
    return M.reshape(-1), P


def lqr_gain(ss: StateSpace, control_weight: float) -> tuple[np.ndarray, np.ndarray]:
    """``(K, X)``: ``u = -K x`` minimising ``sum (H x)^2 + rho u^2`` (DARE of the whole state)."""
    from scipy.linalg import solve_discrete_are

    Q = np.outer(ss.H, ss.H)
    R = np.array([[float(control_weight)]])
    X = solve_discrete_are(ss.A, ss.B, Q, R)
    K = np.linalg.solve(R + ss.B.T @ X @ ss.B, ss.B.T @ X @ ss.A)
    return K.reshape(-1), X


def lqr_gain_split(ss: StateSpace, control_weight: float) -> np.ndarray:
    """The same ``K`` as :func:`lqr_gain`, from the mirror's own DARE and one Stein equation.

    The disturbance is uncontrollable, so the Riccati solution splits: ``X22`` solves the
    mirror's DARE (cost ``(C_m x_m)^2 + rho u^2``), ``X21 = A_cl^T X21 A_d - C_m^T C_d`` with
    ``A_cl = A_m - B_m K_m``. Well-conditioned where the full DARE of lightly damped,
    nearly singular disturbance models is not (band-limited signals).
    """
    from scipy.linalg import solve_discrete_are

    nd = ss.n_dist
    Ad, Am = ss.A[:nd, :nd], ss.A[nd:, nd:]
    Bm = ss.B[nd:]
    Cd, Cm = ss.H[:nd], -ss.H[nd:]
    R = np.array([[float(control_weight)]])
    X22 = solve_discrete_are(Am, Bm, np.outer(Cm, Cm), R)
    S = R + Bm.T @ X22 @ Bm
    Km = np.linalg.solve(S, Bm.T @ X22 @ Am)
    Acl = Am - Bm @ Km
    nm = Am.shape[0]
    # vec(Acl^T X21 Ad) = (Ad^T kron Acl^T) vec(X21) (column-major vec)
    Q21 = -np.outer(Cm, Cd)
    lhs = np.eye(nm * nd) - np.kron(Ad.T, Acl.T)
    X21 = np.linalg.solve(lhs, Q21.reshape(-1, order="F")).reshape((nm, nd), order="F")
    Kd = np.linalg.solve(S, Bm.T @ X21 @ Ad)
    return np.concatenate([Kd.reshape(-1), Km.reshape(-1)])


def controller_matrices(ss: StateSpace, M: np.ndarray, K: np.ndarray):
    """``(Ac, Bc, Cc, Dc)`` of the controller from ``z`` to ``u`` (state: prior estimate, mirror model)."""
    nd = ss.n_dist
    A, B = ss.A, ss.B.reshape(-1)
    C = ss.C_meas
    Ad = A[:nd, :nd]
    Am, Bm = A[nd:, nd:], B[nd:]
    Kd, Km = K[:nd], K[nd:]
    IMC = np.eye(nd) - np.outer(M, C)
    nm = Am.shape[0]
    Ac = np.zeros((nd + nm, nd + nm))
    Ac[:nd, :nd] = Ad @ IMC
    Ac[nd:, :nd] = -np.outer(Bm, Kd @ IMC)
    Ac[nd:, nd:] = Am - np.outer(Bm, Km)
    Bc = np.concatenate([Ad @ M, -Bm * (Kd @ M)])
    Cc = np.concatenate([-(Kd @ IMC), -Km])
    Dc = float(-(Kd @ M))
    return Ac, Bc, Cc, Dc


@dataclass
class AxisLQG:
    """One axis' steady-state LQG: the model, the gains, the controller as SOS and as state space."""

    model: AxisModel
    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: float
    sos: np.ndarray
    max_pole_radius: float
    mirror_B: np.ndarray | None = None  # input vector of the mirror model's states (the last ones of Ac)
    meas: np.ndarray | None = None  # the predicted measurement C x[k|k-1] as a row over the controller's state

    @property
    def mirror_loop(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Km, Acl, Bm)``: the LQR gain on the mirror model's state, its closed loop ``Am - Bm Km`` and
        ``Bm``. They depend on the mirror model and ``lqg.control_weight`` only (:func:`lqr_gain_split`),
        not on the disturbance model: every design of one loop shares them."""
        if self.mirror_B is None:
            raise ValueError("AxisLQG: made without the mirror model's input vector (use design_axis)")
        nm = int(self.mirror_B.size)
        return -self.Cc[-nm:].copy(), self.Ac[-nm:, -nm:].copy(), np.asarray(self.mirror_B, float).reshape(-1)


def _to_sos(Ac, Bc, Cc, Dc) -> np.ndarray:
    """Second-order sections of ``Cc (zI - Ac)^-1 Bc + Dc``: poles by ``eig``, zeros by the Rosenbrock
    pencil (not through polynomial coefficients, which lose the lightly damped poles), gain
    matched to the state-space frequency response at a frequency away from every pole and zero."""
    from scipy.linalg import eig
    from scipy.signal import zpk2sos

    n = Ac.shape[0]
    p = np.linalg.eigvals(Ac)
    pencil_a = np.block([[Ac, Bc.reshape(n, 1)], [Cc.reshape(1, n), np.array([[Dc]])]])
    pencil_b = np.zeros((n + 1, n + 1))
    pencil_b[:n, :n] = np.eye(n)
    z = eig(pencil_a, pencil_b, right=False)
    z = z[np.isfinite(z) & (np.abs(z) < 1e8)]
    best, k = -1.0, 0.0
    for w in (0.37, 1.13, 2.05, 2.9):  # rad / sample
        e = np.exp(1j * w)
        h_ss = Cc @ np.linalg.solve(e * np.eye(n) - Ac, Bc) + Dc
        h_zp = np.prod(e - z) / np.prod(e - p) if z.size or p.size else 1.0
        if abs(h_zp) > best:
            best, k = abs(h_zp), float(np.real(h_ss / h_zp))
    return zpk2sos(z, p, k)


def design_axis(model: AxisModel, ts: float, L: int, mirror,
                measurement_noise: float = schema_default("lqg.measurement_noise"),
                control_weight: float = schema_default("lqg.control_weight")) -> AxisLQG:
    """Kalman + LQR gains of one axis and the resulting controller (raises if it is not stable)."""
    from scipy.linalg import LinAlgError

    noise = float(measurement_noise)
    for attempt in range(DARE_RETRIES + 1):  # an ill-conditioned filter DARE: retry with 10x the noise
        ss = axis_state_space(model, ts, L, mirror, noise)
        try:
            M, _ = kalman_gain(ss)
            K = lqr_gain_split(ss, control_weight)
            break
        except (LinAlgError, ValueError) as exc:
            if attempt == DARE_RETRIES:
                raise ConfigError(f"lqg: the Riccati equations have no usable solution (lqg.control_weight="
                                  f"{control_weight:g}, lqg.measurement_noise={measurement_noise:g} to {noise:g}): "
                                  f"{exc}") from None
            log.warning("lqg: Riccati equation ill-conditioned with measurement noise %g; retrying with %g",
                        noise, 10 * noise)
            noise *= 10.0
    Ac, Bc, Cc, Dc = controller_matrices(ss, M, K)
    r = float(np.max(np.abs(np.linalg.eigvals(Ac))))
    if not (np.isfinite(r) and r < 1.0):
        raise ConfigError(f"lqg: the designed controller is not stable (pole radius {r})")
    return AxisLQG(model=model, Ac=Ac, Bc=Bc, Cc=Cc, Dc=Dc, sos=_to_sos(Ac, Bc, Cc, Dc), max_pole_radius=r,
                   mirror_B=ss.B[ss.n_dist:].reshape(-1).copy(),
                   meas=np.concatenate([ss.C_meas, np.zeros(Ac.shape[0] - ss.n_dist)]))


def _sos_steady(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    from scipy.signal import sosfilt, sosfilt_zi

    return sosfilt(sos, x, zi=sosfilt_zi(sos) * x[0])[0]


# ---- invalid frames: the Kalman filter predicts without the measurement update -----------------------
def _bridge_steps(e, ok, x, ac, bc, meas, out, a, bs, bl, ratio):
    """The per-sample loop of :func:`bridged_measurement`, in place on ``out`` (and ``x``, the state).

    ``out[k] = e[k]`` where ``ok[k]`` (and, of the innovation ``i = e[k] - meas @ x``: ``lam <- (1 - a)
    lam + a i``, its running mean; ``ss``, ``sl``: running means of ``i^2`` with gains ``bs``, ``bl``),
    else ``meas @ x + lam`` (the filter's predicted measurement and the level) or, where at the
    gap's first frame ``ss > ratio sl`` (bias-corrected), the last valid ``e`` (held); then
    ``x <- ac x + bc out[k]``. Plain Python; :func:`_bridge_kernel` compiles this same function.
    """
    n = e.shape[0]
    ns = x.shape[0]
    t = np.zeros(ns)
    lam = 0.0
    ss = 0.0
    sl = 0.0
    cs = 1.0  # (1 - bs)^m, (1 - bl)^m after m valid frames: the bias corrections
    cl = 1.0
    last = e[0]
    hold = False
    gap = False
    for k in range(n):
        pred = 0.0
        for i in range(ns):
            pred += meas[i] * x[i]
        if ok[k]:
            ek = e[k]
            inn = ek - pred
            lam = (1.0 - a) * lam + a * inn
            ss = (1.0 - bs) * ss + bs * inn * inn
            sl = (1.0 - bl) * sl + bl * inn * inn
            cs *= 1.0 - bs
            cl *= 1.0 - bl
            last = ek
            gap = False
        else:
            if not gap:  # the gap's first frame decides: bridge, or hold where the model is not fitting
                hold = ss * (1.0 - cl) > ratio * sl * (1.0 - cs)
                gap = True
            ek = last if hold else pred + lam
        out[k] = ek
        for i in range(ns):
            acc = bc[i] * ek
            for j in range(ns):
                acc += ac[i, j] * x[j]
            t[i] = acc
        for i in range(ns):
            x[i] = t[i]


@functools.lru_cache(maxsize=None)
def _compiled(fn):
    """``fn`` compiled with numba once (cached on disk; ``fn`` itself where numba is missing)."""
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency
        return fn
    return numba.njit(cache=True, fastmath=False)(fn)


def _bridge_kernel():
    """:func:`_bridge_steps`, compiled."""
    return _compiled(_bridge_steps)


def level_gain(ts: float, memory_ms: float = LEVEL_MEMORY_MS) -> float:
    """The running mean's gain per sample, ``1 - exp(-Ts / memory)`` (0: no level, the pure predict step)."""
    return 0.0 if memory_ms is None or memory_ms <= 0 else float(-np.expm1(-float(ts) / (float(memory_ms) * 1e-3)))


def bridged_measurement(ax: AxisLQG, e: np.ndarray, ok: np.ndarray, ts: float,
                        memory_ms: float = LEVEL_MEMORY_MS, guard: bool = True) -> np.ndarray:
    """``e`` (the measurement less the mean) with every frame where ``ok`` is False replaced by the Kalman
    filter's prediction of it, ``C x[k|k-1]``, plus ``lam``, the running mean of its innovations over
    the valid frames (memory ``memory_ms``).

    Feeding the predicted measurement makes the innovation 0, so the filter's update leaves the
    prior as it is: the LTI controller driven by this sequence *is* the LQG that skips the
    measurement update on an invalid frame (predict only: the modes ring on as the model says,
    the background decays), and its mirror-model states and command follow. ``lam`` is the level
    the stationary model lacks: after a step the innovations keep a mean, and the pure prediction
    would decay to the training mean within a blackout (measured: worse than holding after a
    step); with it the filter is updated by the innovation it has been seeing (stationary data:
    ``lam`` ~ 0). ``memory_ms`` 0: the pure predict step. A gap that begins while the model is
    not fitting the data (the innovations' mean square over ``GUARD_SHORT_MS`` above ``GUARD_RATIO``
    x that over ``GUARD_LONG_MS``: a disturbance the model lacks, a burst) is held instead
    (``guard=False``: never). ``ok[0]`` is taken as True (the steady start on ``e[0]``, as the LTI
    filter's); frames up to the first invalid one are returned unchanged, so the command there is
    the fast path's to the bit.
    """
    e = np.ascontiguousarray(np.asarray(e, dtype=float))
    ok = np.ascontiguousarray(np.asarray(ok, dtype=np.bool_)).copy()
    if ok.shape != e.shape:
        raise ValueError(f"lqg: valid flags of shape {ok.shape} for a signal of {e.shape}")
    if ax.meas is None:
        raise ValueError("AxisLQG: made without the measurement row (use design_axis)")
    ok[0] = True
    out = e.copy()
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return out
    x = np.linalg.solve(np.eye(ax.Ac.shape[0]) - ax.Ac, ax.Bc * e[0])
    _bridge_kernel()(e, ok, x, np.ascontiguousarray(ax.Ac), np.ascontiguousarray(ax.Bc),
                     np.ascontiguousarray(ax.meas, dtype=float), out, level_gain(ts, memory_ms),
                     level_gain(ts, GUARD_SHORT_MS), level_gain(ts, GUARD_LONG_MS), float(GUARD_RATIO) if guard else np.inf)
    out[: bad[0]] = e[: bad[0]]  # the same values (the loop copies them): exact by construction
    return out


def measured_valid(valid, L: int, n: int) -> np.ndarray | None:
    """``ok[i, k]``: whether the controller's measurement ``z[k] = d[k - L]`` is a trusted frame (``valid``
    shifted by ``L`` as ``z`` is; before the start, the first frame's flag), or None where every frame is."""
    if valid is None:
        return None
    valid = np.atleast_2d(np.asarray(valid, dtype=bool))
    if valid.shape[-1] != n:
        raise ValueError(f"lqg: valid flags of length {valid.shape[-1]} for a signal of {n} samples")
    if bool(np.all(valid)):
        return None
    from .feedforward import _shift_hold

    return _shift_hold(valid, int(L))


# ---- the actuator: the controller's mirror state follows what the mirror was driven with ----------
def _sat_steps(u0, k0, vprev, has_prev, km, acl, bm, lo, hi, q, s, slew_fb, u, v, sat):
    """The per-sample loop of :func:`actuated` on one axis, from sample ``k0``, in place on ``u, v, sat``.

    ``e`` is the controller's mirror state less the one of the LTI command ``u0`` (0 at ``k0``):
    ``u[k] = u0[k] - km e``, ``v[k]`` = the actuator's output for ``u[k]`` (stroke, DAC, slew; as
    ``Actuator.apply``, in that order), ``e <- acl e + bm (v[k] - u[k])`` with ``v[k]`` before the slew
    limit unless ``slew_fb``. Returns the first sample
    where ``e`` is exactly 0 again and the previous command passed unchanged (from there ``u = u0``
    to the bit), or ``n``. Plain Python; :func:`_kernel` compiles this same function.
    """
    n = u0.shape[0]
    nm = km.shape[0]
    e = np.zeros(nm)
    t = np.zeros(nm)
    for k in range(k0, n):
        if k > k0 and v[k - 1] == u0[k - 1]:
            zero = True
            for i in range(nm):
                if e[i] != 0.0:
                    zero = False
            if zero:
                return k
        c = 0.0
        for i in range(nm):
            c += km[i] * e[i]
        uk = u0[k] - c
        w = lo if uk < lo else (hi if uk > hi else uk)
        limited = w != uk
        if q != 0.0:
            w = lo + np.rint((w - lo) / q) * q
            w = lo if w < lo else (hi if w > hi else w)
        told = w  # what the mirror state is told: the stroke and the DAC (the slew limit: see actuated)
        if has_prev:
            if w > vprev + s:
                w = vprev + s
                limited = True
            elif w < vprev - s:
                w = vprev - s
                limited = True
        has_prev = True
        dv = (w if slew_fb else told) - uk
        for i in range(nm):
            acc = bm[i] * dv
            for j in range(nm):
                acc += acl[i, j] * e[j]
            t[i] = acc
        for i in range(nm):
            e[i] = t[i]
        u[k] = uk
        v[k] = w
        sat[k] = limited
        vprev = w
    return n


def _kernel():
    """:func:`_sat_steps`, compiled."""
    return _compiled(_sat_steps)


def actuated(u0: np.ndarray, axes, actuator, ts: float,
             slew_feedback: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The LQG's commands with the actuator in its loop: ``(u, v, saturated)`` for the LTI commands ``u0 (rows, n)``.

    The controller's state holds a model of the mirror, driven by its command (the LQR acts on
    it: ``u = -Kd x_d - Km x_m``). Clipping the command afterwards leaves that state at a mirror
    position that never happened; here it is driven by ``v``, what the actuator let through (the
    LQG analogue of anti-windup): the stroke and the DAC; the slew limit only with
    ``slew_feedback`` (off: told of it, the LQR's mirror inversion runs into a full-slew limit
    cycle, docs/faults.md; a slew-limited command is clipped afterwards). The disturbance estimate does not depend on the commands
    (upstream sensing: it sees ``d[k - L]``), so only the mirror part differs from the LTI
    controller, by ``e = x_m - x_m(LTI)``: ``u = u0 - Km e``, ``e <- (Am - Bm Km) e + Bm (v - u)``.
    ``u0`` (the exact ``sosfilt`` path) is kept wherever no limit acted since ``e`` was last 0;
    from the first sample where a limit acts (every sample with a DAC) the compiled per-sample
    loop (:func:`_sat_steps`) runs until ``e`` is exactly 0 again, then ``u0`` holds to the bit
    up to the next limit. ``axes[r].mirror_loop`` gives ``Km, Am - Bm Km, Bm`` per row.
    """
    kernel = _kernel()
    u0 = np.ascontiguousarray(np.atleast_2d(np.asarray(u0, dtype=float)))
    rows, n = u0.shape
    u, v = u0.copy(), u0.copy()
    sat = np.zeros(u0.shape, dtype=np.bool_)
    lo, hi = actuator.bounds(rows)
    q, s = float(actuator.quantum), float(actuator.slew_per_sample(ts))
    for r in range(rows):
        km, acl, bm = axes[r].mirror_loop
        act = actuator.axis(r)
        k0 = int(act.violated(u0[r:r + 1], ts)[0])
        while k0 < n:
            vprev = float(v[r, k0 - 1]) if k0 else 0.0
            k1 = int(kernel(u0[r], k0, vprev, k0 > 0, km, acl, bm, float(lo[r]), float(hi[r]), q, s,
                            bool(slew_feedback), u[r], v[r], sat[r]))
            if k1 >= n:
                break
            # from k1 - 1 so that the slew check sees the step into k1 (k1 - 1 passed unchanged)
            k0 = max(k1, k1 - 1 + int(act.violated(u0[r:r + 1, k1 - 1:], ts)[0]))
    return u, v, sat


def _through_actuator(u: np.ndarray, axes, loop, events=None) -> Result:
    """The result of the LQG's commands ``u`` on ``loop``: with ``loop.actuator``, what the mirror was driven
    with (the mirror state told of it where ``actuator.saturation_feedback``, else clipped afterwards as
    every open-loop command) and where a limit acted (``extra['saturated']``)."""
    from .feedforward import mirror_filter

    act = getattr(loop, "actuator", None)
    if act is None:
        return Result(command=u, mirror=mirror_filter(u, loop.mirror), events=events)
    if act.saturation_feedback:
        _, v, sat = actuated(u, axes, act, loop.ts)
    else:
        v, sat = act.apply(u, loop.ts)
    return Result(command=v, mirror=mirror_filter(v, loop.mirror), events=events, extra={"saturated": sat.astype(float)})


@dataclass
class LQGDesign:
    """Both axes' LQG with dead time ``L`` at ``ts``: :meth:`command` is ``u (2, n)`` for ``xy (2, n)``."""

    axes: list
    L: int
    ts: float

    def command(self, xy: np.ndarray, valid: np.ndarray | None = None, level_ms: float = LEVEL_MEMORY_MS,
                guard: bool = True) -> np.ndarray:
        """``u (2, n)``; ``valid (2, n)``: the frames to trust, the others bridged by the Kalman
        filter's prediction (:func:`bridged_measurement`, its level's memory ``level_ms``; None or all
        True: the LTI filter alone)."""
        from .feedforward import _shift_hold

        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        z = _shift_hold(xy, self.L)
        ok = measured_valid(valid, self.L, z.shape[-1])
        out = np.empty_like(z)
        for i, ax in enumerate(self.axes):
            out[i] = _axis_command(ax, z[i], None if ok is None else ok[i], self.ts, level_ms, guard)
        return out

    def streaming(self, axis: int = 0):
        """A per-sample update ``step(z, applied=None) -> u`` of one axis (the real-time form, same numbers
        as :meth:`command`).

        ``applied``: what the actuator let through of the previous command (its stroke and DAC,
        not its slew limit: :func:`actuated`); the mirror-model states are corrected by it before
        this sample's command, so the stream is :func:`actuated`'s loop. None: the mirror took the
        previous command as it was. ``valid=False``: ``z`` is not to be trusted; the filter predicts
        without the measurement update (its predicted measurement and the innovations' level
        replace ``z``: :func:`bridged_measurement`, as :meth:`command` with ``valid``). The first
        sample is the steady start on ``z`` whatever its flag (the batch form's too).
        """
        ax = self.axes[axis]
        Ac, Bc, Cc, Dc, mu = ax.Ac, ax.Bc, ax.Cc, ax.Dc, ax.model.mean
        bv = np.zeros(Ac.shape[0])
        if ax.mirror_B is not None:
            bv[-ax.mirror_B.size:] = ax.mirror_B
        state = {"x": None, "u": None}

        meas, a = ax.meas, level_gain(self.ts)
        bs, bl = level_gain(self.ts, GUARD_SHORT_MS), level_gain(self.ts, GUARD_LONG_MS)
        state.update(lam=0.0, ss=0.0, sl=0.0, cs=1.0, cl=1.0, last=0.0, hold=False, gap=False)

        def step(z: float, applied: float | None = None, valid: bool = True) -> float:
            e = z - mu
            if state["x"] is None:  # steady start on the first sample
                state["x"] = np.linalg.solve(np.eye(Ac.shape[0]) - Ac, Bc * e)
            elif applied is not None and applied != state["u"]:
                state["x"] = state["x"] + bv * (float(applied) - state["u"])
            x = state["x"]
            pred = float(meas @ x)  # the predicted measurement (meas is 0 on the mirror states)
            if valid or state["u"] is None:  # (the steady start takes its frame whatever the flag)
                inn = e - pred
                state["lam"] = (1.0 - a) * state["lam"] + a * inn
                state["ss"] = (1.0 - bs) * state["ss"] + bs * inn * inn
                state["sl"] = (1.0 - bl) * state["sl"] + bl * inn * inn
                state["cs"] *= 1.0 - bs
                state["cl"] *= 1.0 - bl
                state["last"], state["gap"] = e, False
            else:
                if not state["gap"]:  # the gap's first frame: bridge, or hold where the model is not fitting
                    state["hold"] = state["ss"] * (1.0 - state["cl"]) > GUARD_RATIO * state["sl"] * (1.0 - state["cs"])
                    state["gap"] = True
                e = state["last"] if state["hold"] else pred + state["lam"]
            u = float(Cc @ x + Dc * e) + mu
            state["x"] = Ac @ x + Bc * e
            state["u"] = u
            return u

        return step

    def table(self) -> list[dict]:
        """The identified lines per axis (for logs and the docs)."""
        rows = []
        for i, ax in enumerate(self.axes):
            for m in ax.model.modes:
                rows.append({"axis": "xy"[i], "f_hz": m.f_hz, "zeta": m.zeta, "rms": float(np.sqrt(m.power))})
        return rows


@dataclass
class LQGSettings:
    """The identification and design keys of ``lqg`` (defaults: the schema's)."""

    max_modes: int = schema_default("lqg.max_modes")
    peak_db: float = schema_default("lqg.peak_db")
    nperseg: int = schema_default("lqg.nperseg")
    median_hz: float = schema_default("lqg.median_hz")
    background_order: int = schema_default("lqg.background_order")
    measurement_noise: float = schema_default("lqg.measurement_noise")
    control_weight: float = schema_default("lqg.control_weight")

    @classmethod
    def from_config(cls, cfg: dict) -> "LQGSettings":
        try:
            sec = cfg["lqg"]
        except KeyError:
            raise ConfigError("lqg: section missing (load the config through config.load_config)") from None
        return cls(**{k: sec[k] for k in cls.__dataclass_fields__})


def design(xy: np.ndarray, ts: float, L: int, mirror, settings: LQGSettings | None = None) -> LQGDesign:
    """Identify both axes of ``xy (2, n)`` and design their LQG."""
    s = settings or LQGSettings()
    xy = np.atleast_2d(np.asarray(xy, dtype=float))
    axes = []
    for row in xy:
        model = identify_axis(row, ts, s.max_modes, s.peak_db, s.nperseg, s.median_hz, s.background_order)
        axes.append(design_axis(model, ts, L, mirror, s.measurement_noise, s.control_weight))
    return LQGDesign(axes=axes, L=int(L), ts=float(ts))


class LQG(Controller):
    """``lqg``: the steady-state LQG of the training minute, an LTI command straight to the mirror."""

    name = "lqg"
    #: runs ``loop.actuator`` itself (:func:`actuated`); an invalid frame (``loop.valid``) is bridged: the Kalman
    #: filter predicts without the measurement update (:func:`bridged_measurement`)
    fault_aware = True

    def __init__(self, design_: LQGDesign, name: str = "lqg", bridge: bool = True, level_ms: float = LEVEL_MEMORY_MS,
                 guard: bool = True):
        self.design = design_
        self.name = name
        self.bridge = bool(bridge)  # False: an invalid frame is the held one (the behaviour before; measurements)
        self.level_ms = float(level_ms)  # the bridge's level memory (0: the pure predict step; measurements)
        self.guard = bool(guard)  # False: never hold a gap (measurements)

    def lag(self, loop):
        return int(self.design.L)

    def run(self, xy, loop, done=None) -> Result:
        valid = getattr(loop, "valid", None) if self.bridge else None
        return _through_actuator(self.design.command(xy, valid, self.level_ms, self.guard), self.design.axes, loop)

    def lti_rows(self) -> list:
        """Per axis ``(b, a)`` in powers of ``z^-1`` from ``d_hat`` to ``u`` (dead time included, offset aside),
        the form :func:`~predictive_pointing.control.downstream.simulate_lti_rows` closes the downstream loop with."""
        from scipy.signal import sos2tf

        out = []
        for ax in self.design.axes:
            b, a = sos2tf(ax.sos)
            out.append((np.concatenate([np.zeros(self.design.L), b]), a))
        return out


# ---- lqg_adaptive ---------------------------------------------------------------------------
@dataclass
class AdaptSettings:
    """``lqg.adaptive`` (defaults: the schema's)."""

    period_s: float = schema_default("lqg.adaptive.period_s")
    window_s: float = schema_default("lqg.adaptive.window_s")
    check_s: float = schema_default("lqg.adaptive.check_s")
    holdout_s: float = schema_default("lqg.adaptive.holdout_s")
    crossfade_ms: float = schema_default("lqg.adaptive.crossfade_ms")
    line_tol_hz: float = schema_default("lqg.adaptive.line_tol_hz")

    @classmethod
    def from_config(cls, cfg: dict) -> "AdaptSettings":
        try:
            sec = cfg["lqg"]["adaptive"]
        except KeyError:
            raise ConfigError("lqg.adaptive: section missing (load the config through config.load_config)") from None
        return cls(**{k: sec[k] for k in cls.__dataclass_fields__})


def _axis_command(ax: AxisLQG, z: np.ndarray, ok: np.ndarray | None = None, ts: float | None = None,
                  level_ms: float = LEVEL_MEMORY_MS, guard: bool = True) -> np.ndarray:
    """One axis' command for ``z = d[k - L]``; ``ok``: which ``z`` to trust (the rest bridged), None: all."""
    e = z - ax.model.mean
    if ok is not None and not bool(np.all(ok)):
        e = bridged_measurement(ax, e, ok, ts, level_ms, guard)
    return _sos_steady(ax.sos, e) + ax.model.mean


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean((x - x.mean()) ** 2)))


class AdaptiveLQG(Controller):
    """``lqg_adaptive``: the LQG re-identified causally on the data it has seen (module docstring).

    Decision times ``t`` (samples) every ``check_s``: the data known then is ``xy[:, :t - L + 1]``.
    At a periodic time, or when the newest ``check_s`` shows a line farther than ``line_tol_hz``
    from every modelled one, a candidate is identified on the window ``[t - L + 1 - window - holdout,
    t - L + 1 - holdout)`` and vetted on the held-out newest ``holdout`` samples; accepted, its
    command takes over from ``t`` with a linear crossfade.
    """

    lti = False
    #: runs ``loop.actuator`` itself (:func:`actuated`, also in the vetting); invalid frames (``loop.valid``):
    #: every design's command bridges them as ``lqg``'s; the line check skips a second that holds one, the
    #: identification leaves them out (:func:`_welch`), the vetting scores the valid held-out frames only
    fault_aware = True

    def __init__(self, base: LQGDesign, mirror, settings: AdaptSettings | None = None,
                 lqg_settings: LQGSettings | None = None, name: str = "lqg_adaptive", bridge: bool = True):
        self.base = base
        self.mirror_model = mirror
        self.settings = settings or AdaptSettings()
        self.lqg_settings = lqg_settings or LQGSettings()
        self.name = name
        self.bridge = bool(bridge)  # False: invalid frames held and learned from (the behaviour before)
        self.last_events: list = []

    def lag(self, loop):
        return int(self.base.L)

    def _lines_missing(self, ax: AxisLQG, recent: np.ndarray, ts: float) -> bool:
        s = self.lqg_settings
        nper = int(min(s.nperseg, max(64, recent.size // 2)))
        f, p = _welch(recent, ts, nper)
        bg = background_spectrum(p, float(f[1] - f[0]), s.median_hz)
        lines = find_lines(f, p, bg, nper, s.peak_db, s.max_modes)
        known = np.array([m.f_hz for m in ax.model.modes])
        tol = max(self.settings.line_tol_hz, 2.0 * float(f[1] - f[0]))
        floor = NEW_LINE_POWER * float(np.var(recent))
        return any(m.power >= floor and (known.size == 0 or np.min(np.abs(known - m.f_hz)) > tol) for m in lines)

    def run(self, xy, loop, done=None) -> Result:
        import pandas as pd

        from .feedforward import _shift_hold, mirror_filter

        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        n = xy.shape[1]
        L, ts, st, s = int(self.base.L), float(loop.ts), self.settings, self.lqg_settings
        z = _shift_hold(xy, L)
        check = max(int(round(st.check_s / ts)), 1)
        period = max(int(round(st.period_s / ts)), check)
        window = max(int(round(st.window_s / ts)), 256)
        hold = max(int(round(st.holdout_s / ts)), 64)
        fade = max(int(round(st.crossfade_ms * 1e-3 / ts)), 1)
        u = np.empty_like(xy)
        events = []
        valid = getattr(loop, "valid", None) if self.bridge else None
        ok = measured_valid(valid, L, n)  # which z to trust (None: all)
        good = None if ok is None else np.atleast_2d(np.asarray(valid, dtype=bool))  # which frames of xy
        act = getattr(loop, "actuator", None)
        feedback = act is not None and act.saturation_feedback
        for i in range(xy.shape[0]):
            cur = self.base.axes[i]
            if feedback:  # vet on what the mirror was (would have been) driven with: the actuator in the loop
                act_i, loop_i = act.axis(i), [self.base.axes[i]]  # Km, Am - Bm Km: the same for every design

                def driven(c, act_i=act_i, loop_i=loop_i):
                    return actuated(c[None, :], loop_i, act_i, ts)[1][0]
            else:
                def driven(c):
                    return c
            ok_i = None if ok is None else ok[i]
            good_i = None if good is None else good[i]
            cmd = _axis_command(cur, z[i], ok_i, ts)
            last_fit = 0
            for t in range(check, n, check):
                known = t - L + 1  # xy[:, :known] is available at t
                periodic = t - last_fit >= period
                if known < hold + 256:
                    continue
                recent = xy[i, max(known - check, 0):known]
                clean = good_i is None or bool(np.all(good_i[max(known - check, 0):known]))
                trigger = (not periodic) and clean and recent.size >= 128 and self._lines_missing(cur, recent, ts)
                if not (periodic or trigger):
                    continue
                last_fit = t
                lo = max(known - hold - window, 0)
                fit = xy[i, lo:known - hold]
                if fit.size < 256:
                    continue
                seg = slice(known - hold, known)
                held_ok = np.ones(hold, dtype=bool) if good_i is None else good_i[seg]
                if held_ok.sum() < 64:
                    events.append({"axis": "xy"[i], "sample": t, "event": "refit_failed"})
                    continue
                try:
                    model = identify_axis(fit, ts, s.max_modes, s.peak_db, min(s.nperseg, fit.size // 2),
                                          s.median_hz, s.background_order,
                                          None if good_i is None else good_i[lo:known - hold])
                    cand = design_axis(model, ts, L, self.mirror_model, s.measurement_noise, s.control_weight)
                except (ConfigError, ValueError, np.linalg.LinAlgError):
                    events.append({"axis": "xy"[i], "sample": t, "event": "refit_failed"})
                    continue
                # vet on the held-out newest samples: residual d - G u of both, the same past
                cand_cmd = _axis_command(cand, z[i], ok_i, ts)
                m_cur = mirror_filter(driven(cmd[:known])[None, :], self.mirror_model)[0, seg]
                m_new = mirror_filter(driven(cand_cmd[:known])[None, :], self.mirror_model)[0, seg]
                r_cur, r_new = _rms((xy[i, seg] - m_cur)[held_ok]), _rms((xy[i, seg] - m_new)[held_ok])
                if not (np.isfinite(r_new) and r_new < r_cur):
                    events.append({"axis": "xy"[i], "sample": t, "event": "refit_rejected",
                                   "reason": "periodic" if periodic else "new_line", "rms_old": r_cur, "rms_new": r_new})
                    continue
                w = np.clip((np.arange(n) - t + 1) / fade, 0.0, 1.0)
                cmd = (1.0 - w) * cmd + w * cand_cmd
                cur = cand
                events.append({"axis": "xy"[i], "sample": t, "event": "refit",
                               "reason": "periodic" if periodic else "new_line", "rms_old": r_cur, "rms_new": r_new,
                               "n_modes": len(model.modes)})
            u[i] = cmd
        self.last_events = events
        for e in events:
            e["time_s"] = e["sample"] * ts
        ev = pd.DataFrame(events, columns=["sample", "time_s", "event", "axis", "reason", "rms_old", "rms_new", "n_modes"])
        return _through_actuator(u, self.base.axes, loop, events=ev)


# ---- factories -----------------------------------------------------------------------------
def training_signal(art) -> tuple[np.ndarray, float]:
    """The training minute ``(xy, ts)``: the index beside the control folder (``<results>/data/index.csv``)."""
    from pathlib import Path

    from ..data.segments import read_index, train_segment
    from ..errors import DataError

    index = Path(art.control_dir).parent / "data" / "index.csv"
    if not index.is_file():
        raise DataError(f"{index}: lqg identifies on the training segment of this index, not found")
    seg = train_segment(read_index(index))
    return seg.xy, float(seg.ts)


#: designs made in this process, by what they are made from (:func:`design_from_config`)
_DESIGNS: dict = {}


def _design_key(index, loop: Loop, settings: LQGSettings) -> tuple:
    """What a design depends on: the training data (the index and its train file, by path and
    modification time), the loop's ts, latency and mirror model, and the settings."""
    import os
    from dataclasses import astuple

    from .feedforward import tf_coefficients

    b, a = tf_coefficients(loop.mirror_model)
    stat = os.stat(index)
    return (str(os.path.abspath(index)), stat.st_mtime_ns, stat.st_size, float(loop.ts),
            int(loop.timing.latency_samples), np.asarray(b, float).tobytes(), np.asarray(a, float).tobytes(),
            astuple(settings))


def design_from_config(cfg: dict, art, loop: Loop) -> LQGDesign:
    """The design on the training minute, made once per process for the same inputs: a batch of
    segments shares it (identification and Riccati solutions cost ~0.3 s CPU; the design does not
    depend on the test segment)."""
    from pathlib import Path

    settings = LQGSettings.from_config(cfg)
    index = Path(art.control_dir).parent / "data" / "index.csv"
    key = _design_key(index, loop, settings) if index.is_file() else None
    if key is not None and key in _DESIGNS:
        return _DESIGNS[key]
    xy, ts = training_signal(art)
    if not np.isclose(ts, loop.ts, rtol=1e-6):
        raise ConfigError(f"lqg: training segment at ts={ts}, the loop at {loop.ts}")
    made = design(xy, loop.ts, loop.timing.latency_samples, loop.mirror_model, settings)
    if key is not None:
        _DESIGNS.clear()  # one design per process is what a batch needs
        _DESIGNS[key] = made
    return made


def _register():
    from .registry import register

    @register("lqg")
    def _lqg(cfg, art, loop):
        return LQG(design_from_config(cfg, art, loop))

    @register("lqg_adaptive")
    def _lqg_adaptive(cfg, art, loop):
        return AdaptiveLQG(design_from_config(cfg, art, loop), loop.mirror_model, AdaptSettings.from_config(cfg),
                           LQGSettings.from_config(cfg))


_register()
