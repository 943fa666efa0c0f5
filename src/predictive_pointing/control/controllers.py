"""One interface for every controller, and the simulation of a set of them on one segment.

A controller is a named object that turns a recorded signal ``xy (2, n)`` into a mirror
command ``u (2, n)`` and the mirror position ``m = G u`` it leaves (residual ``d - m``).
All share a :class:`Loop`: the sample period, the timing model, the true mirror, the
mirror model the controllers assume, and the PID gains tuned once on the training segment.

Causal contract (DESIGN section 5): the command at ``k`` may depend on ``xy[:, :k - lag + 1]``
only, with ``lag = Controller.lag(loop)``. A learned controller needs
``lag >= timing.latency_samples`` (``ceil((delay + model_latency) / Ts)``); the traditional
PID follows the exactly interpolated ``d(k Ts - delay)``, which reaches ``d[k - floor(delay/Ts)]``.
:func:`causality_violation` checks the contract the same way for every controller:
change the signal after ``k - lag`` and measure how much the command up to ``k`` moved.

LTI controllers (``lti = True``) are simulated over the whole segment as transfer
functions (``scipy.signal.lfilter``); time-varying ones (adaptive, supervised) bring
their own per-sample simulation and are checked against the LTI path where both apply.

Faults and the actuator (:mod:`~predictive_pointing.control.faults`,
:mod:`~predictive_pointing.control.actuator`, docs/faults.md): a :class:`Loop` may carry what
the sensor delivered (``measured``, NaN where no frame came), the camera's ``valid`` flag, a
``detector`` of the faults it does not flag and an ``actuator``. :func:`simulate_controllers`
then hands every controller the sanitised signal (each invalid frame replaced by the last valid
one, causal) and, in its loop, ``valid`` = the frames it may trust. Controllers with
``fault_aware = True`` handle the rest themselves: the PIDs hold (they follow the held frame)
and run the actuator inside their loop with anti-windup; the predictive PIDs and the
feedforward bridge the first frames of a gap with their own forecast (made from the frames
before it; the rest of a longer gap holds, :func:`bridge_gaps`). Every other controller sees
``valid`` too (the adaptive feedforward leaves targets that saw an invalid frame out of its
refits) but no actuator: its command passes through it afterwards (exact for open-loop commands).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from functools import cached_property
from typing import Mapping, Sequence

import numpy as np

from ..config import schema_default
from ..errors import ConfigError, DataError
from .closed_loop import ServoLoop
from .pid import PIDGains, pid_discrete
from .timing import TimingModel

#: tolerance of the closed loop's settling after a controller's warm-up switch
SETTLE_TOL = 1e-3


@dataclass
class Loop:
    """What every controller on a segment shares (plant, model of it, timing, gains).

    ``sensing``, ``relax_tol`` and ``relax_max_iter`` default to the schema's ``control.sensing``,
    ``control.relaxation.tol`` and ``control.relaxation.max_iter``.
    """

    ts: float
    timing: TimingModel
    mirror: object  # DiscreteTF (closed_loop) or python-control TF, discrete at ts: the true mirror
    gains: PIDGains
    mirror_model: object | None = None  # what the controllers assume; None -> the true mirror
    sensing: str = schema_default("control.sensing")  # "upstream" (paper: controllers see d) | "downstream" (sensor after the mirror)
    noise: np.ndarray | None = None  # (2, n) sensor noise of this segment, or None (see control.downstream)
    relax_tol: float = schema_default("control.relaxation.tol")  # downstream relaxation: stop at max |F(d_hat) - d_hat| <= tol x std(d + n)
    relax_max_iter: int = schema_default("control.relaxation.max_iter")  # downstream relaxation: controller runs before LoopDivergence
    residual_gains: PIDGains | None = None  # downstream traditional PID (delay inside its loop); None -> gains
    mirror_readback: bool = schema_default("control.mirror_readback")  # the mirror reports its position m = G u
    readback_noise: np.ndarray | None = None  # (2, n) noise of that readback (control.readback.noise), or None
    readback_valid: np.ndarray | None = None  # (n,) bool: False where the readback drops out (d_hat = y + G_model u)
    measured: np.ndarray | None = None  # (2, n) what the sensor delivered (NaN: no frame); None: the signal itself
    valid: np.ndarray | None = None  # (2, n) bool: the camera's flag (simulate_controllers: the frames to trust)
    detector: object | None = None  # faults.Detector of the faults the camera does not flag, or None
    actuator: object | None = None  # actuator.Actuator (stroke, slew, DAC) or None: an ideal mirror

    def __post_init__(self):
        if self.mirror_model is None:
            self.mirror_model = self.mirror
        if self.sensing not in ("upstream", "downstream"):
            raise ConfigError(f"control.sensing: expected upstream or downstream, got {self.sensing!r}")
        for name, sys in (("mirror", self.mirror), ("mirror_model", self.mirror_model)):
            if not np.isclose(float(sys.dt), self.ts, rtol=1e-9):
                raise ConfigError(f"Loop: {name} is discrete at dt={sys.dt}, the data at ts={self.ts}")

    @property
    def faulted(self) -> bool:
        """True where sensor faults or an actuator make the loop more than the ideal one."""
        return self.measured is not None or self.valid is not None or self.actuator is not None

    @property
    def invalid_frames(self) -> bool:
        return self.valid is not None and not bool(np.all(self.valid))

    @cached_property
    def servo(self) -> ServoLoop:
        """The PID-mirror loop (true mirror) that every PID-based controller uses."""
        return ServoLoop(self.mirror, pid_discrete(self.gains, self.ts))


@dataclass
class Result:
    """One controller on one segment: command, mirror position and what else it reports."""

    command: np.ndarray  # (2, n) mirror command u
    mirror: np.ndarray  # (2, n) mirror position m = G u
    reference: np.ndarray | None = None  # PID reference where there is one
    events: object | None = None  # pandas.DataFrame of switches / updates, or None
    extra: dict = field(default_factory=dict)  # named (2, n) arrays worth saving or plotting, per axis

    def __post_init__(self):
        shape = np.shape(self.command)
        for key, arr in self.extra.items():
            if np.shape(arr) != shape:
                raise ValueError(f"Result.extra[{key!r}]: expected one row per axis, shape {shape}, got {np.shape(arr)}")

    def residual(self, xy: np.ndarray) -> np.ndarray:
        """Residual on the beam, ``d - m``."""
        return np.asarray(xy, dtype=float) - self.mirror


class Controller(abc.ABC):
    """A named controller with a causal contract (see the module docstring)."""

    #: table and file key, e.g. "traditional", "linear", "feedforward_adaptive"
    name: str = "controller"
    #: True: linear time-invariant, simulated exactly as a transfer function
    lti: bool = True
    #: names of the controllers whose results :meth:`run` needs (run first)
    requires: tuple[str, ...] = ()
    #: True: :meth:`run` handles ``loop.valid`` and ``loop.actuator`` itself (module docstring)
    fault_aware: bool = False

    @property
    def warmup(self) -> int:
        """Leading samples before which the controller is not yet valid."""
        return 0

    @abc.abstractmethod
    def lag(self, loop: Loop) -> int:
        """The command at ``k`` depends on ``xy[:, :k - lag + 1]`` only."""

    @abc.abstractmethod
    def run(self, xy: np.ndarray, loop: Loop, done: Mapping[str, Result]) -> Result:
        """Simulate the whole segment ``xy (2, n)``; ``done`` holds the results it requires."""

    def check_lag(self, loop: Loop) -> None:
        """Refuse a learned controller that would see data not yet measured and processed."""
        need = loop.timing.latency_samples
        if self.lag(loop) < need:
            raise ConfigError(
                f"controller {self.name!r}: its command at k uses samples up to k - {self.lag(loop)}, but "
                f"(control.delay_ms + control.model_latency_ms) / ts allows only k - {need}"
            )


class PIDController(Controller):
    """A controller that is the shared PID-mirror loop following some reference.

    With ``loop.actuator`` the loop runs with the actuator inside it and the PID's anti-windup
    (:func:`~predictive_pointing.control.actuator.simulate_servo`: exact ``lfilter`` wherever
    nothing saturates); ``anti_windup`` overrides the actuator's setting (None: keep it).
    """

    fault_aware = True
    anti_windup: bool | None = None

    def reference(self, xy: np.ndarray, loop: Loop) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def run(self, xy, loop, done=None) -> Result:
        ref = self.reference(xy, loop)
        if loop.actuator is None:
            m, u = loop.servo.simulate(ref)
            return Result(command=u, mirror=m, reference=ref)
        from .actuator import simulate_servo

        m, u, v, sat = simulate_servo(ref, loop, loop.actuator, anti_windup=self.anti_windup)
        return Result(command=v, mirror=m, reference=ref, extra={"saturated": sat.astype(float)})


class TraditionalPID(PIDController):
    """The traditional PID: follows the signal seen ``delay`` late, ``d(k Ts - delay)``."""

    name = "traditional"

    def __init__(self, name: str | None = None, anti_windup: bool | None = None):
        if name is not None:  # else the class's name (a subclass keeps its own)
            self.name = str(name)
        self.anti_windup = anti_windup

    def lag(self, loop):
        return int(np.floor(loop.timing.delay_samples + 1e-9))

    def reference(self, xy, loop):
        return loop.timing.delayed(xy)


class PredictivePID(PIDController):
    """The predictive PID: follows a forecaster's ``d[k + lead]`` (the paper's controller).

    ``forecast`` is either a :class:`~predictive_pointing.forecast.base.Forecaster` (run on
    the segment) or a precomputed ``(2, n)`` array (the workflow's ``forecasts/<id>.npz``)
    with its ``warmup``. Before the forecast exists it follows the traditional reference, so
    every loop starts the same way.
    """

    def __init__(self, name: str, forecast, warmup: int | None = None, horizon: int | None = None):
        self.name = str(name)
        self._forecast = forecast
        if isinstance(forecast, np.ndarray):
            if warmup is None:
                raise ConfigError(f"controller {name!r}: a precomputed forecast needs its warmup")
            self._warmup = int(warmup)
            self._horizon = horizon
        else:
            self._warmup = int(forecast.warmup) if warmup is None else int(warmup)
            self._horizon = int(forecast.horizon)

    @property
    def warmup(self) -> int:
        return self._warmup

    def lag(self, loop):
        horizon = loop.timing.horizon if self._horizon is None else self._horizon
        return int(horizon) - loop.timing.lead

    def forecast(self, xy: np.ndarray) -> np.ndarray:
        if isinstance(self._forecast, np.ndarray):
            f = np.asarray(self._forecast, dtype=float)
            if f.shape != np.shape(xy):
                raise DataError(f"controller {self.name!r}: forecast has shape {f.shape}, signal {np.shape(xy)}")
            return f
        return np.asarray(self._forecast.predict(xy), dtype=float)

    def bridged(self, xy: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """``xy`` with the first ``horizon`` frames of each gap replaced by this forecaster's forecast of them.

        The forecast of ``d[j]`` is made from data up to ``j - horizon``, i.e. from before the gap
        (where earlier frames were invalid, from their held values): causal, and never a forecast
        of a forecast. Later frames of a longer gap hold the last bridged value: iterating the
        forecast over a 30 ms blackout ran away on the twin (docs/faults.md). Frames before the
        forecaster has a full window keep the held value.
        """
        xy = np.array(xy, dtype=float)
        bad = ~np.asarray(valid, dtype=bool)
        if not bad.any():
            return xy
        if isinstance(self._forecast, np.ndarray):
            raise ConfigError(f"controller {self.name!r}: a precomputed forecast cannot bridge invalid frames "
                              "(load the forecaster; the faults stage does)")
        cols = np.nonzero(bad.any(axis=0))[0]
        s0, s1 = max(0, int(cols[0]) - int(self._forecast.warmup)), min(xy.shape[1], int(cols[-1]) + 1)
        f = np.full(xy.shape, np.nan)
        self._span = (s0, s1)  # a stateful forecaster aligns its per-frame data (validity) with the span
        try:
            f[:, s0:s1] = self.forecast(xy[:, s0:s1])  # causal: the span is enough
        finally:
            self._span = None
        return bridge_gaps(xy, bad, f, int(self._forecast.horizon))

    def reference(self, xy, loop):
        timing = loop.timing
        traditional = timing.delayed(xy)
        seen = self.bridged(xy, loop.valid) if loop.invalid_frames else xy
        r = timing.predictive_reference(self.forecast(seen))
        switch = self.warmup + max(0, -timing.lead)
        r[:, :switch] = traditional[:, :switch]
        bad = ~np.isfinite(r)
        r[bad] = traditional[bad]
        return r


class Feedforward(Controller):
    """The control-aware linear feedforward: an FIR command straight to the mirror, no PID.

    An invalid frame ``d[j]`` is bridged with the feedforward's own forecast of it, the mirror
    position it commanded for ``j``, ``(G_model u)[j]`` (made from data up to ``j - L - 1``):
    the FIR predicts and inverts the mirror, so ``G_model u`` is its prediction of ``d``.
    """

    fault_aware = True

    def __init__(self, fir, name: str = "feedforward"):
        self.fir = fir
        self.name = name

    def lag(self, loop):
        return int(self.fir.L)

    def bridged(self, xy: np.ndarray, valid: np.ndarray, mirror_model) -> np.ndarray:
        """``xy`` with the first ``L + 1`` frames of each gap replaced by ``(G_model u)[j]``, the mirror
        position the FIR commanded for them from the frames before the gap (held where those were
        invalid); the rest of a longer gap holds the last bridged frame. Feeding bridged frames
        back (sequentially) was measured worse on the twin: the FIR, an inverse of the mirror with
        large taps, amplifies each bridged frame's error (docs/faults.md)."""
        from .feedforward import mirror_filter

        xy = np.array(xy, dtype=float)
        bad = ~np.asarray(valid, dtype=bool)
        if not bad.any():
            return xy
        m = mirror_filter(self.fir.command(xy), mirror_model)
        return bridge_gaps(xy, bad, m, int(self.fir.L) + 1)

    def run(self, xy, loop, done=None) -> Result:
        from .feedforward import mirror_filter

        seen = self.bridged(xy, loop.valid, loop.mirror_model) if loop.invalid_frames else xy
        u = self.fir.command(seen)
        if loop.actuator is None:
            return Result(command=u, mirror=mirror_filter(u, loop.mirror))
        v, sat = loop.actuator.apply(u, loop.ts)
        return Result(command=v, mirror=mirror_filter(v, loop.mirror), extra={"saturated": sat.astype(float)})


def bridge_gaps(held: np.ndarray, bad: np.ndarray, forecast: np.ndarray, depth: int) -> np.ndarray:
    """``held (rows, n)`` with the first ``depth`` invalid samples of each gap set to ``forecast``
    (where finite) and the rest of the gap holding the last of them."""
    out = held.copy()
    n = held.shape[1]
    for r in range(held.shape[0]):
        idx = np.nonzero(bad[r])[0]
        if idx.size == 0:
            continue
        starts = idx[np.r_[True, np.diff(idx) > 1]]
        stops = idx[np.r_[np.diff(idx) > 1, True]] + 1
        for a, b in zip(starts.tolist(), stops.tolist()):
            c = min(b, a + depth, n)
            seg = forecast[r, a:c]
            ok = np.isfinite(seg)
            out[r, a:c] = np.where(ok, seg, held[r, a:c])
            out[r, c:b] = out[r, c - 1]
    return out


@dataclass
class SegmentSimulation:
    """Every controller's result on one segment and the samples the metrics count."""

    results: dict  # name -> Result, in run order
    valid_from: int
    settle: int

    @property
    def controllers(self) -> list[str]:
        return list(self.results)

    def residuals(self, xy: np.ndarray) -> dict:
        return {c: r.residual(xy) for c, r in self.results.items()}


def run_order(controllers: Sequence[Controller]) -> list[Controller]:
    """Controllers sorted so that each runs after the ones it requires (stable otherwise)."""
    by_name = {}
    for c in controllers:
        if c.name in by_name:
            raise ConfigError(f"controllers: {c.name!r} is listed twice")
        by_name[c.name] = c
    order, state = [], {}

    def visit(c, path):
        if state.get(c.name) == "done":
            return
        if state.get(c.name) == "busy":
            raise ConfigError(f"controllers: circular requirement {' -> '.join(path + [c.name])}")
        state[c.name] = "busy"
        for req in c.requires:
            if req not in by_name:
                raise ConfigError(f"controller {c.name!r} requires {req!r}, which is not configured")
            visit(by_name[req], path + [c.name])
        state[c.name] = "done"
        order.append(c)

    for c in controllers:
        visit(c, [])
    return order


def simulate_controllers(xy: np.ndarray, loop: Loop, controllers: Sequence[Controller]) -> SegmentSimulation:
    """Run every controller on ``xy (2, n)``; metrics count from the same ``valid_from`` for all.

    ``valid_from = max warm-up + max(0, -lead) + settle``, where ``settle`` is the number of
    samples for the slowest closed-loop mode to decay to :data:`SETTLE_TOL` after a
    controller's warm-up switch. With ``loop.sensing == "downstream"`` or sensor noise the
    loop is closed as :mod:`~predictive_pointing.control.downstream` describes.
    """
    xy = np.asarray(xy, dtype=float)
    n = xy.shape[1]
    settle = loop.servo.settling_samples(SETTLE_TOL, cap=max(n // 10, 1))
    sensed = loop.sensing != "upstream" or loop.noise is not None
    if loop.sensing == "downstream":  # the traditional PID's loop has the delay inside (may be unstable)
        from .downstream import settle_samples

        settle = max(settle, settle_samples(loop, SETTLE_TOL, cap=max(n // 10, 1)))
    warmup = max([c.warmup for c in controllers] + [0])
    valid_from = int(warmup) + max(0, -loop.timing.lead) + settle
    if valid_from >= n - 1:
        raise DataError(f"segment of {n} samples: valid_from={valid_from} (warmup {warmup} + settle {settle}) leaves none")
    results: dict = {}
    if loop.faulted:  # sensor faults and / or the actuator (module docstring)
        if sensed:  # the faults and the actuator inside the sensed loop (control.downstream)
            from .downstream_faults import run_faulted_sensed

            results = run_faulted_sensed(xy, loop, controllers)
        else:
            results = run_faulted(xy, loop, controllers)
    elif sensed:  # downstream sensor and / or sensor noise: control.downstream
        from .downstream import run_sensed

        results = run_sensed(xy, loop, controllers)
    else:
        for c in run_order(controllers):
            results[c.name] = c.run(xy, loop, results)
    return SegmentSimulation(results=results, valid_from=valid_from, settle=settle)


def frames_seen(xy: np.ndarray, loop: Loop) -> tuple[np.ndarray, np.ndarray]:
    """``(seen, valid)``: the sanitised signal the controllers get and the frames they may trust.

    ``valid`` is the camera's flag and the loop's detector (faults.detect); ``seen`` holds the
    last valid frame over every invalid one (faults.hold_last_valid).
    """
    from .faults import hold_last_valid

    measured = np.asarray(xy if loop.measured is None else loop.measured, dtype=float)
    if measured.shape != np.shape(xy):
        raise DataError(f"Loop.measured: shape {measured.shape}, the signal {np.shape(xy)}")
    valid = np.ones(measured.shape, dtype=bool) if loop.valid is None else np.asarray(loop.valid, dtype=bool)
    if valid.shape != measured.shape:
        raise DataError(f"Loop.valid: shape {valid.shape}, the signal {measured.shape}")
    valid = valid & np.isfinite(measured)
    if loop.detector is not None:
        valid = loop.detector(measured, valid, loop.ts)
    return hold_last_valid(measured, valid), valid


def run_faulted(xy: np.ndarray, loop: Loop, controllers: Sequence[Controller]) -> dict:
    """Every controller on the frames the sensor delivered, through the actuator (module docstring)."""
    from dataclasses import replace

    from .feedforward import mirror_filter

    seen, valid = frames_seen(xy, loop)
    act = loop.actuator
    if act is not None and act.centre is None:
        act = act.centred(seen)
    aware = replace(loop, measured=None, valid=valid, detector=None, actuator=act)
    plain = replace(loop, measured=None, valid=valid, detector=None, actuator=None)  # may read valid (adaptive refits)
    results: dict = {}
    for c in run_order(controllers):
        if c.fault_aware:
            res = c.run(seen, aware, results)
        else:
            res = c.run(seen, plain, results)
            if act is not None:
                v, sat = act.apply(res.command, loop.ts)
                res = Result(command=v, mirror=mirror_filter(v, loop.mirror), reference=res.reference,
                             events=res.events, extra={**res.extra, "saturated": sat.astype(float)})
        results[c.name] = res
    return results


def causality_violation(controller: Controller, xy: np.ndarray, loop: Loop, k: int, done=None,
                        seed: int = 0) -> float:
    """Largest change of the command at samples ``<= k`` when ``xy`` changes after ``k - lag``.

    The causal contract holds iff this is 0. Requirements (``controller.requires``) are
    rerun on the changed signal too, from ``done``'s controllers if given (a mapping
    name -> Controller), so a supervisor is checked with its candidates.
    """
    xy = np.asarray(xy, dtype=float)
    first = int(k) - controller.lag(loop) + 1
    if not 0 < first < xy.shape[1]:
        raise ValueError(f"causality_violation: k={k} with lag {controller.lag(loop)} changes nothing inside the series")
    rng = np.random.default_rng(seed)
    changed = xy.copy()
    scale = float(np.std(xy)) or 1.0
    changed[:, first:] += rng.normal(0.0, 3.0 * scale, size=changed[:, first:].shape)
    deps = list(done.values()) if done else []

    def command(signal):
        sim = simulate_controllers(signal, loop, deps + [controller]) if deps else None
        if sim is not None:
            return sim.results[controller.name].command
        return controller.run(signal, loop, {}).command

    a, b = command(xy), command(changed)
    return float(np.max(np.abs(a[:, : k + 1] - b[:, : k + 1])))
