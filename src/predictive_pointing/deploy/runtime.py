"""Per-sample controllers built from a bundle alone: what ``serve`` runs, one frame at a time.

Nothing here reads a results folder or imports training code: every number comes from the
bundle's manifest (and, for the Patch-MLP, its weight file). Each controller reproduces the
whole-segment simulation (``control.controllers.simulate_controllers``) sample by sample:

* the servo ``ref -> u`` is the closed loop ``C / (1 + C G)`` of the manifest's
  ``servo.ref_to_command`` run as a direct-form II transposed difference equation with the
  same operation order as ``scipy.signal.lfilter``, started in the steady state of
  ``ref[0]`` (``scipy.signal.lfilter_zi``), so it equals the simulation's ``lfilter`` to
  rounding;
* the traditional reference ``d(k Ts - delay)`` is the same linear interpolation as
  ``numpy.interp`` (``TimingModel.delayed``), holding ``d[0]`` before the start;
* the predictive reference is the forecast made ``forecast_age = horizon - lead`` samples
  earlier, the traditional one before ``switch_sample`` and wherever it is not finite;
* the feedforward is ``u[k] = sum_j h[j] d[k - L - j]`` with ``d`` held at ``d[0]`` before
  the start.

With the manifest's ``actuator`` (schema 1.2) every command goes through the mirror's limits with
``control/actuator.py``'s own arithmetic (:class:`MirrorLimits`): inside the PID-mirror loop with the
clamping anti-windup for the PID kinds, afterwards for the open-loop ones (:class:`Limited`), with
the adaptive fits' saturation feedback and lqg's mirror state told of the stroke and DAC, as the
simulation (``controllers.run_faulted``); the supervisor's candidates as those kinds, its blend through
the actuator and its state transfer at a trip as ``Supervisor.run`` (:class:`SupervisedController`).
:data:`NOT_ACTUATED` names the kinds refused with an actuator (none now).

A controller kind is one entry of :data:`BUILDERS` (manifest ``kind`` -> builder); a
time-varying controller (adaptive fits, the supervisor) adds one whose ``step`` calls the
package's own per-sample classes, so the service keeps exactly their state.
"""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import CheckpointError, ConfigError
from . import frame
from .manifest import read_bundle


class LFilter:
    """One SISO ``(b, a)`` difference equation, per sample, in ``lfilter``'s direct form II transposed."""

    def __init__(self, b, a):
        b = np.atleast_1d(np.asarray(b, dtype=float))
        a = np.atleast_1d(np.asarray(a, dtype=float))
        if a[0] == 0.0:
            raise CheckpointError("difference equation: a[0] must not be 0")
        b, a = b / a[0], a / a[0]
        n = max(b.size, a.size)
        self.plain = a.size == 1 and b.size == 1
        self.b_arr = np.concatenate([b, np.zeros(n - b.size)])
        self.a_arr = np.concatenate([a, np.zeros(n - a.size)])
        self.b = self.b_arr.tolist()
        self.a = self.a_arr.tolist()
        self.n = n
        self.z = [0.0] * (n - 1)
        from scipy.signal import lfilter_zi  # at load, not on the first frame

        self._lfilter_zi = lfilter_zi

    def start(self, x0: float, initial: str = "steady") -> None:
        """State of a constant input ``x0`` held forever (``steady``) or all zero (``rest``)."""
        if initial == "rest" or self.n == 1 or self.plain:
            self.z = [0.0] * (self.n - 1)
            return
        self.z = (self._lfilter_zi(self.b_arr, self.a_arr) * float(x0)).tolist()

    def step(self, x: float) -> float:
        b, a, z = self.b, self.a, self.z
        n = self.n
        if n == 1:
            return x * b[0]
        y = z[0] + b[0] * x
        for i in range(n - 2):
            z[i] = z[i + 1] + x * b[i + 1] - y * a[i + 1]
        z[n - 2] = x * b[n - 1] - y * a[n - 1]
        return y


class DelayedReference:
    """``d(k - D)`` by linear interpolation (``numpy.interp``'s arithmetic), ``d[0]`` before the start."""

    def __init__(self, delay_samples: float):
        self.D = float(delay_samples)
        self.keep = int(math.floor(self.D)) + 3
        self.reset()

    def reset(self) -> None:
        self.k = -1
        self.hist: deque = deque(maxlen=self.keep)  # (x, y) of samples k - keep + 1 .. k
        self.first = None

    def push(self, x: float, y: float) -> tuple[float, float]:
        self.k += 1
        self.hist.append((x, y))
        if self.first is None:
            self.first = (x, y)
        pos = float(self.k) - self.D
        if pos <= 0.0:
            return self.first
        j = int(math.floor(pos))
        h = self.hist
        back = self.k - j  # hist[-1 - back] is sample j
        lo = h[-1 - back]
        if pos == j:
            return lo
        hi = h[-back]
        frac = pos - j
        return ((hi[0] - lo[0]) * frac + lo[0], (hi[1] - lo[1]) * frac + lo[1])


# ---------------------------------------------------------------- predictors (forecast of d[k + horizon])
class PersistencePredictor:
    def __init__(self, spec: dict, root: Path, engine: str):
        self.horizon = int(spec["horizon"])

    def reset(self):
        pass

    def push(self, x, y):
        return x, y

    def clone(self):
        return self

    def background(self):
        pass


class LinearPredictor:
    """``sum`` of the manifest's coefficients over the last ``order`` scaled samples of both axes."""

    def __init__(self, spec: dict, root: Path, engine: str):
        self.horizon = int(spec["horizon"])
        self.p = int(spec["order"])
        coef = np.asarray(spec["coef"], dtype=float)
        if coef.shape != (1 + 2 * self.p, 2):
            raise CheckpointError(f"predictor.coef: expected shape ({1 + 2 * self.p}, 2), got {coef.shape}")
        self.c0 = coef[0].copy()
        # w[c, ci, l] multiplies axis ci at lag l for predicted axis c; stored oldest first
        w = coef[1:].reshape(self.p, 2, 2).transpose(2, 1, 0)[:, :, ::-1]
        self.w = np.ascontiguousarray(w.reshape(2, 2 * self.p))
        self.lo = np.asarray(spec["scaler"]["lo"], dtype=float)
        self.span = np.asarray(spec["scaler"]["hi"], dtype=float) - self.lo
        self.reset()

    def reset(self):
        self.cap = max(8 * self.p, 1024)
        self.buf = np.zeros((2, self.cap))
        self.n = 0
        self.pos = self.p - 1  # next column to write

    def clone(self):
        import copy

        c = copy.copy(self)
        c.buf = self.buf.copy()
        return c

    def push(self, x, y):
        if self.pos >= self.cap:
            self.buf[:, : self.p - 1] = self.buf[:, self.cap - self.p + 1 :]
            self.pos = self.p - 1
        self.buf[0, self.pos] = (x - self.lo[0]) / self.span[0]
        self.buf[1, self.pos] = (y - self.lo[1]) / self.span[1]
        self.pos += 1
        self.n += 1
        if self.n < self.p:
            return math.nan, math.nan
        win = self.buf[:, self.pos - self.p : self.pos].reshape(-1)  # [x oldest..newest, y oldest..newest]
        s = self.c0 + self.w @ win
        return s[0] * self.span[0] + self.lo[0], s[1] * self.span[1] + self.lo[1]

    def background(self):
        pass


class PatchMLPPredictor:
    """The Patch-MLP from the bundle: the exact streaming predictor (``model/streaming.py``) or ONNX."""

    def __init__(self, spec: dict, root: Path, engine: str):
        self.horizon = int(spec["horizon"])
        self.engine = engine
        self.window = int(spec["window"])
        if engine == "onnx":
            import onnxruntime as ort

            opts = ort.SessionOptions()
            opts.intra_op_num_threads = 1
            opts.inter_op_num_threads = 1
            self.sess = ort.InferenceSession(str(root / spec["onnx"]), opts, providers=["CPUExecutionProvider"])
            self.input = self.sess.get_inputs()[0].name
        elif engine == "streaming":
            import torch

            from ..model.patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig
            from ..model.streaming import StreamingPredictor, limit_blas_threads

            torch.set_num_threads(1)
            limit_blas_threads(1)
            model = PatchMLP(PatchMLPConfig.from_dict(spec["model_config"]))
            with np.load(root / spec["weights"], allow_pickle=False) as z:
                state = {k: torch.from_numpy(np.array(z[k])) for k in z.files}
            model.load_state_dict(state)
            model.eval()
            self.sp = StreamingPredictor(model, MinMaxScaler.from_dict(spec["scaler"]))
        else:
            raise CheckpointError(f"Patch-MLP engine: expected 'streaming' or 'onnx', got {engine!r}")
        self.reset()

    def reset(self):
        if self.engine == "streaming":
            self.sp.reset()
        else:
            self.buf = np.zeros((1, 2, 4 * self.window), dtype=np.float64)
            self.n = 0
            self.pos = self.window - 1

    def clone(self):
        """An independent copy of the state (the shadow that follows held frames)."""
        import copy

        if self.engine == "streaming":
            c = copy.copy(self)
            c.sp = copy.deepcopy(self.sp)
            return c
        c = copy.copy(self)
        c.buf = self.buf.copy()
        return c

    def push(self, x, y):
        if self.engine == "streaming":
            f = self.sp.push(x, y)
            return float(f[0]), float(f[1])
        if self.pos >= self.buf.shape[2]:
            self.buf[:, :, : self.window - 1] = self.buf[:, :, self.buf.shape[2] - self.window + 1 :]
            self.pos = self.window - 1
        self.buf[0, 0, self.pos] = x
        self.buf[0, 1, self.pos] = y
        self.pos += 1
        self.n += 1
        if self.n < self.window:
            return math.nan, math.nan
        out = self.sess.run(None, {self.input: self.buf[:, :, self.pos - self.window : self.pos]})[0]
        return float(out[0, 0]), float(out[0, 1])

    def background(self):
        if self.engine == "streaming":
            self.sp.background()


PREDICTORS = {"persistence": PersistencePredictor, "linear": LinearPredictor, "patchmlp": PatchMLPPredictor}


# ---------------------------------------------------------------- invalid frames
def held_frames(xy: np.ndarray, valid: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """``(held, valid)``: ``xy (2, n)`` with each invalid (or non-finite) sample replaced by the last valid one of
    its axis, the first valid one before it (``control.faults.hold_last_valid``, what the simulation feeds)."""
    from ..control.faults import hold_last_valid

    xy = np.asarray(xy, dtype=float)
    ok = np.isfinite(xy) if valid is None else (np.asarray(valid, dtype=bool) & np.isfinite(xy))
    try:
        return hold_last_valid(xy, ok), ok
    except ConfigError:
        raise CheckpointError("invalid frames: an axis has no valid frame at all") from None


class GapBridge:
    """The simulation's bridge over invalid frames (``controllers.bridge_gaps``), per axis, per sample: the
    first ``depth`` invalid frames of a gap take the controller's own forecast of them (where finite, else
    the held frame), the rest of the gap holds the last of them."""

    def __init__(self, depth: int):
        self.depth = int(depth)
        self.reset()

    def reset(self):
        self.g = [-1, -1]
        self.last = [0.0, 0.0]

    def value(self, i: int, held: float, forecast: float, valid: bool) -> float:
        if valid:
            self.g[i] = -1
            return held
        self.g[i] += 1
        if self.g[i] < self.depth:
            v = forecast if math.isfinite(forecast) else held
            self.last[i] = v
            return v
        return self.last[i]


ALL_VALID = (True, True)


# ---------------------------------------------------------------- the mirror's limits (manifest "actuator")
#: kinds whose simulation with the actuator a bundle cannot reproduce, and why (export refuses them too); none now:
#: the supervisor's saturation trips, its blend through the actuator and its state transfer run per sample
#: (control/supervisor_streaming.py, :class:`SupervisedController`)
NOT_ACTUATED: dict[str, str] = {}


class MirrorLimits:
    """The manifest's ``actuator`` one sample at a time: ``control.actuator``'s own arithmetic
    (:class:`~predictive_pointing.control.actuator.ActuatorStep`, ``Actuator.apply`` per sample, bit for bit;
    :class:`~predictive_pointing.control.actuator.ServoStep` for the PID servos). The centre: the manifest's
    ``fixed`` value, or (``start``) the first frame of the series, set by :meth:`centre` (docs/bench.md)."""

    def __init__(self, spec: dict, ts: float):
        from ..control.actuator import Actuator, ActuatorStep

        self.act = Actuator(stroke=spec["stroke"], slew_per_ms=spec["slew_per_ms"], dac_bits=int(spec["dac_bits"]),
                            anti_windup=bool(spec["anti_windup"]),
                            saturation_feedback=bool(spec["saturation_feedback"]))
        c = spec["centre"]
        self.fixed = [float(v) for v in c["value"]] if c["mode"] == "fixed" else None
        self.ts = float(ts)
        self.feedback = bool(self.act.saturation_feedback)
        self.stepper = ActuatorStep(self.act, self.ts, 2, centre=self.fixed)
        self.q, self.s = float(self.act.quantum), float(self.act.slew_per_sample(self.ts))

    def reset(self) -> None:
        self.stepper.reset()

    def centre(self, x: float, y: float) -> None:
        """Centre the stroke on the series' first frame (``start``); a fixed centre stays."""
        if not self.stepper.centred:
            self.stepper.centre_on((float(x), float(y)))

    @property
    def bounds(self) -> tuple[list, list]:
        return self.stepper.lo, self.stepper.hi

    def apply(self, ux: float, uy: float) -> tuple[list, list]:
        """``(v, saturated)`` per axis for this sample's commands (``Actuator.apply``)."""
        return self.stepper.step((ux, uy))

    def servos(self, manifest: dict) -> list:
        """Per axis the PID-mirror loop with the actuator inside (``simulate_servo``'s per-sample body)."""
        from ..control.actuator import ServoStep

        pid, mm = manifest["pid"], manifest["mirror_model"]["difference_equation"]
        return [ServoStep(float(pid["kp"]), float(pid["ki"]), float(pid["kd"]), self.ts, mm["b"], mm["a"], self.q,
                          self.s, bool(self.act.anti_windup)) for _ in range(2)]


def mirror_limits(manifest: dict, root=None) -> MirrorLimits | None:
    """The bundle's :class:`MirrorLimits`, or None (no ``actuator``, or one without a stroke or slew limit: an
    ideal mirror, as the simulation's inactive actuator). Refuses (``ConfigError``) the kinds of
    :data:`NOT_ACTUATED` and a ``rest`` initial state (the simulation starts the actuated servo steady)."""
    spec = manifest.get("actuator")
    if spec is None:
        return None
    kind = manifest["kind"]
    where = f"{root}: " if root is not None else ""
    if kind in NOT_ACTUATED:
        raise ConfigError(f"{where}kind {kind!r} with an actuator: {NOT_ACTUATED[kind]}")
    if manifest.get("initial_state", "steady") != "steady":
        raise ConfigError(f"{where}initial_state {manifest['initial_state']!r} with an actuator: the simulation starts "
                          "the actuated loop in the steady state of the first reference; expected 'steady'")
    lim = MirrorLimits(spec, float(manifest["sample_period_s"]))
    return lim if lim.act.active else None


def _status(sat) -> int:
    return frame.SATURATED if (sat[0] or sat[1]) else 0


# ---------------------------------------------------------------- controllers
class BundleController:
    """The per-sample form of one bundle: ``reset()``, ``step(x, y, valid) -> (ux, uy, status)``, ``background()``.

    ``x, y``: the frame, or where it is not to be trusted the last valid one of that axis (what the
    simulation's faulted path feeds, ``controllers.frames_seen``); ``valid``: ``(vx, vy)``, or None
    (both valid). Each kind treats invalid frames as the simulation does (docs/bench.md)."""

    def __init__(self, manifest: dict, root: Path):
        self.manifest = manifest
        self.root = root
        self.name = manifest["controller"]
        self.kind = manifest["kind"]
        self.ts = float(manifest["sample_period_s"])
        self.initial = manifest["initial_state"]
        #: the mirror's limits where the kind applies them itself (the PID servos, lqg's mirror state), else None
        self.limits = mirror_limits(manifest, root) if self.own_limits(manifest) else None
        self.sat = (False, False)  # where a limit acted on the last command, per axis

    @staticmethod
    def own_limits(manifest: dict) -> bool:
        """True where this kind runs the actuator inside its own loop (else :class:`Limited` applies it)."""
        return False

    def reset(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def step(self, x: float, y: float, valid=None) -> tuple[float, float, int]:  # pragma: no cover - abstract
        raise NotImplementedError

    def background(self) -> None:
        """Idle-time work after the reply was sent (the streaming Patch-MLP's deferred blocks)."""

    def run(self, xy: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
        """Stream a whole series ``(2, n)`` from a fresh state (tests, offline checks); ``valid (2, n)``: the
        frames to trust (the others are held, as the service holds them)."""
        xy = np.asarray(xy, dtype=float)
        held, ok = held_frames(xy, valid)
        self.reset()
        out = np.empty_like(xy)
        #: per sample where a limit of the mirror acted (the manifest's actuator), per axis, of the last run
        self.saturated = np.zeros(xy.shape, dtype=bool)
        every = bool(ok.all())
        for k, (x, y) in enumerate(zip(held[0].tolist(), held[1].tolist())):
            ux, uy, st = self.step(x, y, None if every else (bool(ok[0, k]), bool(ok[1, k])))
            self.background()
            out[0, k], out[1, k] = ux, uy
            self.saturated[0, k], self.saturated[1, k] = self.sat
        return out


class ServoController(BundleController):
    """A reference (delayed or forecast) through the PID-mirror closed loop ``ref -> u``.

    Invalid frames: the delayed reference follows the held frame; a predictor is fed the frames
    bridged with its own forecast of them (:class:`GapBridge`, depth ``horizon``), made by a copy of
    the predictor that follows the held frames (created at the first invalid frame, when the two
    have seen the same frames; the simulation runs the forecaster on the held signal for it)."""

    def __init__(self, manifest: dict, root: Path, engine: str = "streaming"):
        super().__init__(manifest, root)
        ref = manifest["reference"]
        self.delayed = DelayedReference(ref["delay_samples"])
        f = manifest["servo"]["ref_to_command"]
        self.filters = [LFilter(f["b"], f["a"]), LFilter(f["b"], f["a"])]
        self.predictor = None
        if ref["type"] == "forecast":
            spec = manifest["predictor"]
            self.predictor = PREDICTORS[spec["type"]](spec, root, engine)
            self.switch = int(ref["switch_sample"])
            self.age = int(ref["forecast_age"])
            self.h = int(spec["horizon"])
            self.bridge = GapBridge(self.h)
        self.servos = None if self.limits is None else self.limits.servos(manifest)
        self.reset()

    @staticmethod
    def own_limits(manifest: dict) -> bool:
        return True

    def reset(self):
        self.k = -1
        self.sat = (False, False)
        if self.limits is not None:
            self.limits.reset()
        self.delayed.reset()
        if self.predictor is not None:
            self.predictor.reset()
            self.past: deque = deque(maxlen=self.age + 1)
            self.recent: deque = deque(maxlen=self.h + 1)
            self.shadow = None
            self.bridge.reset()

    def _bridged(self, x, y, valid):
        if self.shadow is None:
            if valid[0] and valid[1]:
                return x, y
            self.shadow = self.predictor.clone()
            self.shadow_out = deque(self.recent, maxlen=self.h + 1)
        self.shadow_out.append(self.shadow.push(x, y))
        f = self.shadow_out[0] if len(self.shadow_out) == self.h + 1 else (math.nan, math.nan)
        return self.bridge.value(0, x, f[0], valid[0]), self.bridge.value(1, y, f[1], valid[1])

    def step(self, x, y, valid=None):
        self.k += 1
        rx, ry = self.delayed.push(x, y)
        status = 0
        if self.predictor is not None:
            bx, by = self._bridged(x, y, ALL_VALID if valid is None else valid)
            f = self.predictor.push(bx, by)
            self.past.append(f)
            if self.shadow is None:
                self.recent.append(f)
            if self.k >= self.switch and len(self.past) == self.age + 1:
                fx, fy = self.past[0]
                if math.isfinite(fx):
                    rx = fx
                if math.isfinite(fy):
                    ry = fy
                if not (math.isfinite(fx) and math.isfinite(fy)):
                    status = frame.WARMUP
            else:
                status = frame.WARMUP
        if self.servos is not None:
            return self._servo_step(x, y, rx, ry, status)
        if self.k == 0:
            self.filters[0].start(rx, self.initial)
            self.filters[1].start(ry, self.initial)
        return self.filters[0].step(rx), self.filters[1].step(ry), status

    def _servo_step(self, x, y, rx, ry, status):
        """The PID-mirror loop with the actuator inside (``actuator.simulate_servo``): what the mirror is driven with."""
        if self.k == 0:  # the stroke centred on the first frame (start) or the manifest's; the loop steady on ref[0]
            self.limits.centre(x, y)
            lo, hi = self.limits.bounds
            self.servos[0].start(rx, lo[0], hi[0])
            self.servos[1].start(ry, lo[1], hi[1])
        _, _, vx, sx = self.servos[0].step(rx)
        _, _, vy, sy = self.servos[1].step(ry)
        self.sat = (sx, sy)
        return vx, vy, status | _status(self.sat)

    def background(self):
        if self.predictor is not None:
            self.predictor.background()
            if self.shadow is not None:
                self.shadow.background()


class _FIR:
    """``u[k] = sum_j h[j] d[k - L - j]`` per axis, ``d`` held at ``d[0]`` before the start."""

    def __init__(self, taps, L: int):
        self.h_rev = np.ascontiguousarray(np.asarray(taps, dtype=float)[:, ::-1])  # oldest first
        self.L = int(L)
        self.span = self.L + self.h_rev.shape[1]
        self.reset()

    def reset(self):
        self.cap = max(8 * self.span, 4096)
        self.buf = np.zeros((2, self.cap))
        self.pos = 0
        self.started = False

    def copy(self) -> "_FIR":
        import copy

        c = copy.copy(self)
        c.buf = self.buf.copy()
        return c

    def push(self, x, y) -> tuple[float, float]:
        if not self.started:
            self.buf[0, : self.span], self.buf[1, : self.span] = x, y
            self.pos = self.span - 1
            self.started = True
        elif self.pos + 1 >= self.cap:
            self.buf[:, : self.span - 1] = self.buf[:, self.cap - self.span + 1 :]
            self.pos = self.span - 1
            self.buf[0, self.pos], self.buf[1, self.pos] = x, y
        else:
            self.pos += 1
            self.buf[0, self.pos], self.buf[1, self.pos] = x, y
        end = self.pos - self.L + 1
        win = self.buf[:, end - self.h_rev.shape[1] : end]
        u = np.einsum("ij,ij->i", self.h_rev, win)
        return float(u[0]), float(u[1])


class FeedforwardController(BundleController):
    """``u[k] = sum_j h[j] d[k - L - j]``, ``d`` held at ``d[0]`` before the start.

    Invalid frames (``kind = feedforward``, as ``controllers.Feedforward``): the first ``L + 1``
    frames of a gap are bridged with the mirror position the FIR commanded for them from the held
    frames, ``(G_model u_held)[j]`` (``fir.mirror_model``, steady start on ``u[0]``), the rest of the
    gap holds the last of them; a copy of the FIR following the held frames gives ``u_held``."""

    bridges = True

    def __init__(self, manifest: dict, root: Path, engine: str = "streaming"):
        super().__init__(manifest, root)
        fir = manifest["fir"]
        self.fir = _FIR(fir["taps"], fir["dead_time_samples"])
        self.L = self.fir.L
        mm = fir.get("mirror_model") if self.bridges else None
        self.g_model = None if mm is None else (mm["b"], mm["a"])
        self.bridge = GapBridge(self.L + 1)
        self.reset()

    def reset(self):
        self.fir.reset()
        self.k0 = True
        self.shadow = None
        self.bridge.reset()
        if self.g_model is not None:
            self.g = [LFilter(*self.g_model), LFilter(*self.g_model)]

    def _fir_step(self, x, y, valid):
        if self.g_model is None:  # no bridge: the held frames
            return self.fir.push(x, y)
        if self.shadow is None and not (valid[0] and valid[1]):
            self.shadow = (self.fir.copy(), [_copy_filter(f) for f in self.g])
        if self.shadow is not None:
            fir, g = self.shadow
            uh = fir.push(x, y)
            if self.k0:  # invalid from the first frame on: G_model starts on the first command
                for f, v in zip(g, uh):
                    f.start(v)
            mx, my = g[0].step(uh[0]), g[1].step(uh[1])
            x, y = self.bridge.value(0, x, mx, valid[0]), self.bridge.value(1, y, my, valid[1])
        u = self.fir.push(x, y)
        if self.shadow is None:  # G_model u, for the copy made at the first invalid frame
            if self.k0:
                for f, v in zip(self.g, u):
                    f.start(v)
            self.g[0].step(u[0])
            self.g[1].step(u[1])
        self.k0 = False
        return u

    def step(self, x, y, valid=None):
        ux, uy = self._fir_step(x, y, ALL_VALID if valid is None else valid)
        return ux, uy, 0


def _copy_filter(f: LFilter) -> LFilter:
    import copy

    c = copy.copy(f)
    c.z = list(f.z)
    return c


class NeuralFeedforwardController(FeedforwardController):
    """The neural feedforward: the network's output for the window ending at ``k - L`` (a Patch-MLP
    with output offset ``L``, exact streaming or ONNX), the linear warm-start FIR (``fir``) before
    ``switch_sample = window - 1 + L``. Invalid frames: the held frames (not bridged, as the simulation)."""

    bridges = False

    def __init__(self, manifest: dict, root: Path, engine: str = "streaming"):
        super().__init__(manifest, root, engine)
        spec = manifest["predictor"]
        self.net = PatchMLPPredictor(spec, root, engine)
        if int(spec["horizon"]) != self.L:
            raise CheckpointError(f"{root}: predictor.horizon {spec['horizon']} != fir.dead_time_samples {self.L}")
        self.switch = int(spec["window"]) - 1 + self.L
        self.reset()

    def reset(self):
        super().reset()
        if hasattr(self, "net"):
            self.net.reset()
            self.k = -1
            self.out: deque = deque(maxlen=self.L + 1)

    def step(self, x, y, valid=None):
        self.k += 1
        ux, uy, _ = super().step(x, y)
        self.out.append(self.net.push(x, y))
        if self.k >= self.switch:
            return self.out[0][0], self.out[0][1], 0
        return ux, uy, frame.WARMUP

    def background(self):
        self.net.background()


class SOSFilter:
    """Second-order sections per sample, in ``scipy.signal.sosfilt``'s operation order, steady start."""

    def __init__(self, sos):
        self.sos_arr = np.atleast_2d(np.asarray(sos, dtype=float))
        if self.sos_arr.shape[1] != 6 or np.any(self.sos_arr[:, 3] != 1.0):
            raise CheckpointError(f"sos: expected rows [b0, b1, b2, 1, a1, a2], got shape {self.sos_arr.shape}")
        self.sos = self.sos_arr.tolist()
        from scipy.signal import sosfilt_zi

        self._zi = sosfilt_zi(self.sos_arr)
        self.z = [[0.0, 0.0] for _ in self.sos]

    def start(self, x0: float) -> None:
        self.z = (self._zi * float(x0)).tolist()

    def step(self, x: float) -> float:
        for (b0, b1, b2, _a0, a1, a2), z in zip(self.sos, self.z):
            y = b0 * x + z[0]
            z[0] = b1 * x - a1 * y + z[1]
            z[1] = b2 * x - a2 * y
            x = y
        return x


def lqg_measurement_row(A, B, L: int, given=None) -> np.ndarray | None:
    """The row ``c`` of the LQG controller's state whose product is the Kalman filter's predicted measurement
    (``control.lqg.AxisLQG.meas``): the manifest's ``measurement`` where it has one; else, with a dead
    time ``L >= 1``, the unit row of the delay line's oldest state, the column ``j`` with
    ``A[:, j] = -B`` (the filter's gain enters through it: ``A = A0 - B c``, and nothing of ``A0`` reads
    that state). None where neither gives it (``L = 0`` without ``measurement``)."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float).reshape(-1)
    if given is not None:
        c = np.asarray(given, dtype=float).reshape(-1)
        if c.shape != B.shape:
            raise CheckpointError(f"lqg: measurement row of {c.size} for a state of {B.size}")
        return c
    if int(L) < 1:
        return None
    r = np.max(np.abs(A + B[:, None]), axis=0)
    j = int(np.argmin(r))
    scale = float(np.max(np.abs(A))) or 1.0
    if r[j] > 1e-12 * scale or np.sum(r <= 1e-12 * scale) != 1:
        return None
    c = np.zeros(B.size)
    c[j] = 1.0
    return c


class LQGController(BundleController):
    """``u[k] = mean + SOS(e[k])`` per axis, ``e = d[k - L] - mean``, ``d`` held at ``d[0]`` before the start.

    Invalid frames as the simulation (``control.lqg.bridged_measurement``): the controller's state-space
    form (manifest ``state_space``) runs beside the SOS filter for the Kalman filter's predicted
    measurement ``c x``; where ``d[k - L]`` is invalid ``e[k] = c x + lam`` (``lam``: the running mean
    of the valid frames' innovations, memory ``control.lqg.LEVEL_MEMORY_MS``), so the filter skips
    its measurement update; a gap that starts while the innovations' recent mean square is above
    ``GUARD_RATIO`` x their long one holds the last valid frame. Valid frames: the SOS filter on the
    frame as before."""

    #: the simulation's ``control.lqg`` constants (the bench imports no control code; a test ties them)
    LEVEL_MEMORY_MS = 50.0
    GUARD_SHORT_MS = 10.0
    GUARD_LONG_MS = 1000.0
    GUARD_RATIO = 9.0

    def __init__(self, manifest: dict, root: Path, engine: str = "streaming"):
        super().__init__(manifest, root)
        spec = manifest["lqg"]
        self.L = int(spec["dead_time_samples"])
        self.mean = [float(ax["mean"]) for ax in spec["axes"]]
        self.filters = [SOSFilter(ax["sos"]) for ax in spec["axes"]]
        self.A, self.B, self.c = [], [], []
        for ax in spec["axes"]:
            ss = ax["state_space"]
            A, B = np.asarray(ss["A"], dtype=float), np.asarray(ss["B"], dtype=float).reshape(-1)
            self.A.append(A)
            self.B.append(B)
            self.c.append(lqg_measurement_row(A, B, self.L, ss.get("measurement")))
        self.a, self.bs, self.bl = (float(-np.expm1(-self.ts / (ms * 1e-3)))
                                    for ms in (self.LEVEL_MEMORY_MS, self.GUARD_SHORT_MS, self.GUARD_LONG_MS))
        self.mloop = None
        if self.limits is not None:  # lqg.actuated: the mirror state told of the stroke and the DAC
            self.mloop = []
            for i, ax in enumerate(spec["axes"]):
                ml = ax.get("mirror_loop")
                if ml is None:
                    raise CheckpointError(f"{root}: lqg.axes[{i}]: no mirror_loop (Km, Acl, Bm); with an actuator and "
                                          "saturation_feedback the runtime needs it: re-export the bundle")
                km, acl, bm = ([float(v) for v in ml["Km"]], [[float(v) for v in r] for r in ml["Acl"]],
                               [float(v) for v in ml["Bm"]])
                if not (len(km) == len(bm) == len(acl) and all(len(r) == len(km) for r in acl)):
                    raise CheckpointError(f"{root}: lqg.axes[{i}].mirror_loop: Km, Acl, Bm of inconsistent sizes")
                self.mloop.append((km, acl, bm))
        self.reset()

    @staticmethod
    def own_limits(manifest: dict) -> bool:
        """With ``saturation_feedback`` (``control.lqg._through_actuator``): the mirror state follows the actuator."""
        spec = manifest.get("actuator")
        return spec is not None and bool(spec["saturation_feedback"])

    def reset(self):
        self.sat = (False, False)
        if self.limits is not None:
            self.limits.reset()
            self.e = [[0.0] * len(ml[0]) for ml in self.mloop]
            self.vprev = [None, None]
        self.hist: deque = deque(maxlen=self.L + 1)
        self.xs = [None, None]
        # per axis: level, short / long mean squares of the innovations, their bias corrections, last valid e,
        # whether the current gap is held, whether a gap is open
        self.g = [{"lam": 0.0, "ss": 0.0, "sl": 0.0, "cs": 1.0, "cl": 1.0, "last": 0.0, "hold": False, "gap": False}
                  for _ in range(2)]

    def _e(self, i: int, z: float, ok: bool, first: bool) -> float:
        e = z - self.mean[i]
        c = self.c[i]
        if c is None:
            if not ok:
                raise CheckpointError(f"{self.root}: lqg bundle without a measurement row (dead time 0): "
                                      "cannot bridge an invalid frame; re-export the bundle")
            return e
        if first:
            self.xs[i] = np.linalg.solve(np.eye(self.B[i].size) - self.A[i], self.B[i] * e)
        x = self.xs[i]
        g = self.g[i]
        pred = float(c @ x)
        if ok or first:
            inn = e - pred
            g["lam"] = (1.0 - self.a) * g["lam"] + self.a * inn
            g["ss"] = (1.0 - self.bs) * g["ss"] + self.bs * inn * inn
            g["sl"] = (1.0 - self.bl) * g["sl"] + self.bl * inn * inn
            g["cs"] *= 1.0 - self.bs
            g["cl"] *= 1.0 - self.bl
            g["last"], g["gap"] = e, False
        else:
            if not g["gap"]:
                g["hold"] = g["ss"] * (1.0 - g["cl"]) > self.GUARD_RATIO * g["sl"] * (1.0 - g["cs"])
                g["gap"] = True
            e = g["last"] if g["hold"] else pred + g["lam"]
        self.xs[i] = self.A[i] @ x + self.B[i] * e
        return e

    def step(self, x, y, valid=None):
        vx, vy = ALL_VALID if valid is None else valid
        first = not self.hist
        if first:
            for _ in range(self.L):
                self.hist.append((x, y, vx, vy))
            for f, v, mu in zip(self.filters, (x, y), self.mean):
                f.start(v - mu)
        self.hist.append((x, y, vx, vy))
        zx, zy, ox, oy = self.hist[0]
        ex, ey = self._e(0, zx, bool(ox), first), self._e(1, zy, bool(oy), first)
        ux, uy = self.filters[0].step(ex) + self.mean[0], self.filters[1].step(ey) + self.mean[1]
        if self.limits is None:
            return ux, uy, 0
        if first:
            self.limits.centre(x, y)
        vx, sx = self._actuated(0, ux)
        vy, sy = self._actuated(1, uy)
        self.sat = (sx, sy)
        return vx, vy, _status(self.sat)

    def _actuated(self, i: int, u0: float) -> tuple[float, bool]:
        """One sample of ``control.lqg.actuated``'s loop (``_sat_steps``, the same operations in the same order):
        ``u = u0 - Km e``, the actuator's stroke and DAC (``actuator.limit_sample``), the slew limit, and the
        mirror-state difference ``e <- Acl e + Bm (w - u)``, ``w`` before the slew limit (told of stroke and DAC)."""
        from ..control.actuator import limit_sample

        km, acl, bm = self.mloop[i]
        e = self.e[i]
        lim = self.limits
        c = 0.0
        for j in range(len(km)):
            c += km[j] * e[j]
        uk = u0 - c
        w, limited = limit_sample(uk, lim.bounds[0][i], lim.bounds[1][i], lim.q)
        told = w
        p = self.vprev[i]
        if p is not None:
            if w > p + lim.s:
                w, limited = p + lim.s, True
            elif w < p - lim.s:
                w, limited = p - lim.s, True
        dv = told - uk
        t = [0.0] * len(km)
        for a in range(len(km)):
            acc = bm[a] * dv
            row = acl[a]
            for j in range(len(km)):
                acc += row[j] * e[j]
            t[a] = acc
        self.e[i] = t
        self.vprev[i] = w
        return w, limited


def _inf(v) -> float:
    """The manifest's ``null`` number: infinity."""
    return math.inf if v is None else float(v)


def _settings(a: dict):
    """``AdaptSettings`` from a manifest's ``adaptive.feedforward`` / ``adaptive.linear`` section."""
    from ..control.adaptive import AdaptSettings

    return AdaptSettings(enabled=bool(a["enabled"]), mode=str(a["mode"]), memory_ms=float(a["memory_ms"]),
                         block=int(a["block"]), blend=float(a["blend"]), prior_samples=_inf(a["prior_samples"]),
                         anchor=float(a["anchor"]), max_condition=_inf(a["max_condition"]),
                         holdout=int(a["holdout"]), trust=_inf(a["trust"]), crossfade=int(a["crossfade"]))


def adaptive_feedforward(manifest: dict):
    """The package's per-sample adaptive feedforward (``control/adaptive_streaming.py``) from a manifest."""
    from ..control.adaptive_streaming import StreamingAdaptiveFeedforward

    fir, a = manifest["fir"], manifest["adaptive"]["feedforward"]
    mm = a["mirror_model"]
    return StreamingAdaptiveFeedforward(np.asarray(fir["taps"], dtype=float), int(fir["dead_time_samples"]), mm["b"],
                                        mm["a"], _settings(a), bool(a["intercept"]), int(a["update_lag"]),
                                        float(manifest["sample_period_s"]), saturation_feedback=_feedback(manifest))


def _feedback(manifest: dict) -> bool:
    """``adaptive.saturation_feedback``: an actuator with a limit and ``saturation_feedback`` on."""
    lim = mirror_limits(manifest)
    return lim is not None and lim.feedback


def adaptive_linear(manifest: dict):
    """The package's per-sample adaptive linear predictor (``control/adaptive_streaming.py``) from a manifest."""
    from ..control.adaptive_streaming import StreamingAdaptiveLinearForecaster

    spec, a = manifest["predictor"], manifest["adaptive"]["linear"]
    t = manifest["servo"]["ref_to_mirror"]
    return StreamingAdaptiveLinearForecaster(np.asarray(spec["coef"], dtype=float), spec["scaler"]["lo"],
                                             spec["scaler"]["hi"], int(spec["horizon"]), int(a["max_order"]),
                                             _settings(a), float(manifest["sample_period_s"]), str(a["objective"]),
                                             t["b"], t["a"],
                                             # AdaptiveLinearPID: the residual objective only (models the PID loop)
                                             saturation_feedback=_feedback(manifest) and a["objective"] == "residual")


class AdaptiveLinearPIDController(BundleController):
    """``linear_adaptive``: the PID-mirror loop following the adaptive linear predictor's forecast of ``d[k]``
    (``lead = 0``), the delayed reference before ``switch_sample``. Its refits are spread over the
    ``horizon`` samples before their first use. Invalid frames as the predictive PIDs: the predictor
    is fed the frames bridged with the forecast of a copy that follows the held frames; neither
    learns from a target whose window saw an invalid frame."""

    def __init__(self, manifest: dict, root: Path, engine: str = "streaming"):
        super().__init__(manifest, root)
        ref = manifest["reference"]
        if int(manifest["timing"]["lead"]) != 0 or int(ref["forecast_age"]) != int(manifest["predictor"]["horizon"]):
            raise CheckpointError(f"{root}: linear_adaptive runs with lead 0 only (forecast_age = horizon)")
        self.delayed = DelayedReference(ref["delay_samples"])
        f = manifest["servo"]["ref_to_command"]
        self.filters = [LFilter(f["b"], f["a"]), LFilter(f["b"], f["a"])]
        self.forecaster = adaptive_linear(manifest)
        self.forecaster.engine.deferred = True  # refit steps in background(), after the reply
        self.switch = int(ref["switch_sample"])
        self.bridge = GapBridge(int(manifest["predictor"]["horizon"]))
        self.servos = None if self.limits is None else self.limits.servos(manifest)
        self.reset()

    @staticmethod
    def own_limits(manifest: dict) -> bool:
        return True

    @property
    def log(self) -> list[dict]:
        return self.forecaster.log

    def reset(self):
        self.k = -1
        self.sat = (False, False)
        if self.limits is not None:
            self.limits.reset()
        self.delayed.reset()
        self.forecaster.reset()
        self.shadow = None
        self.bridge.reset()

    def step(self, x, y, valid=None):
        import copy

        self.k += 1
        rx, ry = self.delayed.push(x, y)
        v = ALL_VALID if valid is None else valid
        bx, by = x, y
        if self.shadow is None and not (v[0] and v[1]):
            self.shadow = copy.deepcopy(self.forecaster)
            self.shadow.feedback = False  # the batch bridges without the saturation mask (AdaptiveLinearPID.bridged)
        if self.shadow is not None:
            fh = self.shadow.step((x, y), v)
            bx, by = self.bridge.value(0, x, float(fh[0]), v[0]), self.bridge.value(1, y, float(fh[1]), v[1])
        fx, fy = self.forecaster.step((bx, by), v).tolist()
        status = frame.WARMUP
        if self.k >= self.switch:
            if math.isfinite(fx):
                rx = fx
            if math.isfinite(fy):
                ry = fy
            if math.isfinite(fx) and math.isfinite(fy):
                status = 0
        if self.servos is not None:
            out = ServoController._servo_step(self, x, y, rx, ry, status)
            if self.forecaster.feedback:
                self.forecaster.saturated(self.sat)
            return out
        if self.k == 0:
            self.filters[0].start(rx, self.initial)
            self.filters[1].start(ry, self.initial)
        return self.filters[0].step(rx), self.filters[1].step(ry), status

    def background(self):
        self.forecaster.background()
        if self.shadow is not None:
            self.shadow.background()


class AdaptiveFeedforwardController(BundleController):
    """``feedforward_adaptive``: the offline FIR plus the online safe block refits, one sample at a time
    (a refit spread over the ``update_lag`` samples before its use). Invalid frames: the held frame,
    and no target whose window saw one is learnt from (the simulation's)."""

    def __init__(self, manifest: dict, root: Path, engine: str = "streaming"):
        super().__init__(manifest, root)
        self.ff = AdaptiveFeedforwardStep(manifest, root)

    def reset(self):
        self.ff.reset()

    def step(self, x, y, valid=None):
        u = self.ff.step((x, y), valid)
        return float(u[0]), float(u[1]), 0

    def limit_acted(self, sat) -> None:
        """Where the actuator's limits acted on the last command (:class:`Limited`): the saturation feedback."""
        if self.ff.ff.feedback:
            self.ff.ff.saturated(sat)

    def background(self):
        self.ff.background()


class AdaptiveFeedforwardStep:
    """The adaptive feedforward's per-sample form as the simulation runs it on invalid frames: the correction
    (``StreamingAdaptiveFeedforward``, learning from the held frames) added to the static feedforward's
    command, whose gaps are bridged (:class:`FeedforwardController` with the model mirror), the static
    command alone where the correction's window holds a held frame. Clean frames: the FIR on them."""

    def __init__(self, manifest: dict, root: Path):
        self.ff = adaptive_feedforward(manifest)
        m = dict(manifest)
        m["fir"] = dict(manifest["fir"], mirror_model=manifest["adaptive"]["feedforward"]["mirror_model"])
        self.static = FeedforwardController(m, root)
        self.engine = self.ff.engine
        self.engine.deferred = True  # refit steps in background(), after the reply

    @property
    def log(self) -> list[dict]:
        return self.ff.log

    def reset(self):
        self.ff.reset()
        self.static.reset()

    def step(self, d, valid=None):
        if valid is None:
            valid = ALL_VALID
        sx, sy, _ = self.static.step(float(d[0]), float(d[1]), valid)
        return self.ff.step(d, valid, (sx, sy))

    def background(self):
        self.static.background()
        self.ff.background()


class SupervisedController(BundleController):
    """``supervised``: the traditional PID (``ServoController`` on the manifest's delayed reference) and the
    adaptive feedforward side by side, blended per axis by the package's per-sample supervisor.

    With the manifest's ``actuator`` (``Supervisor.run`` with ``loop.actuator``): the PID runs it inside its loop
    (``ServoController``), the adaptive feedforward's command passes it afterwards with the saturation feedback
    (as :class:`Limited`), both report where it acted (the supervisor's saturation trips), and the supervisor
    puts its blend, and the state transfer's commands at a trip, through it (``StreamingSupervisor``'s
    ``ActuatedTransfer``); every stroke centred alike (the manifest's fixed centre or the first frame)."""

    def __init__(self, manifest: dict, root: Path, engine: str = "streaming"):
        from ..control.supervisor_streaming import StreamingSupervisor

        super().__init__(manifest, root)
        self.pid = ServoController(manifest, root, engine)
        self.ff = AdaptiveFeedforwardStep(manifest, root)
        # the learned candidate's own limits (controllers.run_faulted: its command through Actuator.apply)
        self.ff_limits = None if self.limits is None else MirrorLimits(manifest["actuator"], self.ts)
        s = manifest["adaptive"]["supervisor"]
        mm = s["mirror_model"]
        self.sup = StreamingSupervisor(s["learned"], s["window"], s["dwell"], s["blend"], s["hold"], s["guard_hold"],
                                       s["ratio"], s["peaks"], _inf(s["guard"]), s["guard_window"], s["decision_lag"],
                                       s["guard_lag"], mm["b"], mm["a"], self.ts,
                                       # absent in bundles before these keys: the schema's defaults, as then
                                       saturation_allowed=s.get("saturation_allowed"),
                                       saturation_window=s.get("saturation_window"),
                                       **({"fault_hold": s["fault_hold"]} if "fault_hold" in s else {}),
                                       actuator=None if self.limits is None else self.limits.act,
                                       centre=None if self.limits is None else self.limits.fixed)
        import inspect

        self.sup_valid = "valid" in inspect.signature(self.sup.step).parameters
        self.reset()

    @staticmethod
    def own_limits(manifest: dict) -> bool:
        return True  # the candidates' and the blend's (class docstring)

    def reset(self):
        self.pid.reset()
        self.ff.reset()
        self.sup.reset()
        self.sat = (False, False)
        self.first = True
        if self.ff_limits is not None:
            self.ff_limits.reset()

    def step(self, x, y, valid=None):
        upx, upy, _ = self.pid.step(x, y, valid)
        ul = self.ff.step((x, y), valid)
        sat_p = sat_l = None
        if self.ff_limits is not None:
            if self.first:  # the strokes centred on the first frame (start) or the manifest's fixed centre
                self.ff_limits.centre(x, y)
                if self.limits.fixed is None:
                    self.sup.centre_on((x, y))
                self.first = False
            ul, sat_l = self.ff_limits.apply(float(ul[0]), float(ul[1]))
            if self.ff_limits.feedback and self.ff.ff.feedback:  # AdaptiveFeedforwardController.limit_acted
                self.ff.ff.saturated(sat_l)
            sat_p = self.pid.sat
        if self.sup_valid:
            u = self.sup.step((x, y), (upx, upy), ul, valid=ALL_VALID if valid is None else valid, sat_p=sat_p,
                              sat_l=sat_l)
        else:  # a supervisor without invalid-frame handling: the held frame
            u = self.sup.step((x, y), (upx, upy), ul)
        if self.ff_limits is None:
            return float(u[0]), float(u[1]), 0
        self.sat = tuple(self.sup.sat)
        return float(u[0]), float(u[1]), _status(self.sat)

    def background(self):
        self.pid.background()
        self.ff.background()


#: manifest ``kind`` -> builder(manifest, bundle_dir, engine)
BUILDERS: dict[str, Callable[..., BundleController]] = {
    "pid": ServoController,
    "predictive_pid": ServoController,
    "feedforward": FeedforwardController,
    "lqg": LQGController,
    "neural_feedforward": NeuralFeedforwardController,
    "feedforward_adaptive": AdaptiveFeedforwardController,
    "linear_adaptive": AdaptiveLinearPIDController,
    "supervised": SupervisedController,
}


class Limited(BundleController):
    """An open-loop kind's command through the mirror's limits (``controllers.run_faulted``: the command passes
    through ``Actuator.apply`` afterwards): the feedforwards, the neural feedforward, the adaptive feedforward
    (its ``limit_acted`` hook: the saturation feedback), lqg without ``saturation_feedback``. Everything else
    (``L``, ``ff``, ``log``, ...) is the wrapped controller's."""

    def __init__(self, inner: BundleController, limits: MirrorLimits):
        self.__dict__["inner"] = inner
        self.manifest, self.root, self.name, self.kind = inner.manifest, inner.root, inner.name, inner.kind
        self.ts, self.initial = inner.ts, inner.initial
        self.limits = limits
        self.hook = getattr(inner, "limit_acted", None) if limits.feedback else None
        self.reset()

    def __getattr__(self, name):
        inner = self.__dict__.get("inner")
        if inner is None:
            raise AttributeError(name)
        return getattr(inner, name)

    def reset(self):
        self.inner.reset()
        self.limits.reset()
        self.first = True
        self.sat = (False, False)

    def step(self, x, y, valid=None):
        if self.first:
            self.limits.centre(x, y)
            self.first = False
        ux, uy, st = self.inner.step(x, y, valid)
        v, sat = self.limits.apply(ux, uy)
        if self.hook is not None:
            self.hook(sat)
        self.sat = (sat[0], sat[1])
        return v[0], v[1], st | _status(sat)

    def background(self):
        self.inner.background()


def load_controller(bundle: str | Path, engine: str = "streaming") -> BundleController:
    """The per-sample controller of ``bundle`` (a folder with ``manifest.json``); with the manifest's ``actuator``
    every command goes through the mirror's limits (:class:`MirrorLimits`; refused kinds: :data:`NOT_ACTUATED`)."""
    manifest, root = read_bundle(bundle)
    kind = manifest["kind"]
    if kind not in BUILDERS:
        raise CheckpointError(f"{root}: manifest kind {kind!r} has no runtime (expected one of {', '.join(BUILDERS)})")
    limits = mirror_limits(manifest, root)  # refuses what it cannot run
    ctl = BUILDERS[kind](manifest, root, engine)
    if limits is None or ctl.own_limits(manifest):
        return ctl
    return Limited(ctl, limits)
