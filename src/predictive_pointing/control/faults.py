"""Sensor faults: config-driven injection, the camera's validity flag and a causal detector.

A beam camera misbehaves in a few typical ways (config ``faults.inject``: one mapping per
fault with ``kind``, ``start_s``, ``duration_ms``, ``magnitude``, ``rate``, ``seed``):

========  ==============================================  ===============  =====================
kind      what the controllers receive                     camera flags it  ``magnitude`` / ``rate``
========  ==============================================  ===============  =====================
missing   dropped frames (no value)                        yes              rate: share of frames
stale     a frame repeats the previous delivered one       no               rate: share of frames
outlier   an absurd centroid (hot pixel, reflection)       no               size x P2V; rate
blackout  no frames at all (shutter, saturated image)      yes              -
step      the *beam* steps (a bumped mount): d changes     -                size x P2V
stuck     the sensor repeats one value                     no               -
========  ==============================================  ===============  =====================

The window is ``[start_s, start_s + duration_ms)`` (``duration_ms: 0``: one frame); ``rate``
picks that share of its frames (seeded by ``seed``); ``magnitude`` is in units of the
segment's raw peak-to-peak (per axis, sign drawn from the seed for outliers). A step changes
the true disturbance ``d`` (the residual is ``d + step - m``), every other kind only what the
sensor reports.

:func:`inject` returns :class:`Frames`: the true beam, what the camera delivered (NaN where no
frame came) and the camera's validity flag. :func:`detect` is the controllers' own causal
check of the frames the camera does not flag (``faults.detector``):

* **stale / stuck**: a frame bit-identical (both axes) to the previous delivered frame is
  stale: a centroid of a real, noisy image never repeats exactly. Each repeat is invalid.
* **outlier**: a frame farther from the last good frame than ``outlier_sigma x s x g`` on
  either axis, where ``s`` is the running RMS of the good frames' steps (exponential memory
  ``memory_ms``) and ``g`` the frames since the last good one (a beam moves further in a
  longer gap). After ``max_reject_ms`` of consecutive rejections the new level is accepted
  (the beam really moved: a step), and the scale restarts from there.

Both use only frames up to the current one (causal). :func:`hold_last_valid` is the
sanitised input for controllers that do not handle validity themselves: each invalid frame
replaced by the last valid one (the first valid frame before the first one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import _schema, schema_default
from ..errors import ConfigError

#: fault kinds of ``faults.inject``
KINDS = ("missing", "stale", "outlier", "blackout", "step", "stuck")
#: kinds the camera flags itself
FLAGGED = ("missing", "blackout")


def _item_default(key: str):
    """Default of one key of a ``faults.inject`` item (the schema's items' properties)."""
    return _schema()["properties"]["faults"]["properties"]["inject"]["items"]["properties"][key]["default"]


@dataclass
class FaultSpec:
    """One injected fault (an item of ``faults.inject``)."""

    kind: str
    start_s: float
    duration_ms: float
    magnitude: float = _item_default("magnitude")
    rate: float = _item_default("rate")
    seed: int = _item_default("seed")

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ConfigError(f"faults.inject: kind {self.kind!r}, expected one of {', '.join(KINDS)}")
        self.start_s, self.duration_ms = float(self.start_s), float(self.duration_ms)
        self.magnitude, self.rate, self.seed = float(self.magnitude), float(self.rate), int(self.seed)
        if not (self.start_s >= 0 and self.duration_ms >= 0 and 0 < self.rate <= 1 and np.isfinite(self.magnitude)):
            raise ConfigError(f"faults.inject: {self.kind}: expected start_s >= 0, duration_ms >= 0, 0 < rate <= 1, "
                              f"a finite magnitude; got {self.start_s}, {self.duration_ms}, {self.rate}, {self.magnitude}")

    @classmethod
    def from_dict(cls, d: dict) -> "FaultSpec":
        unknown = sorted(set(d) - {"kind", "start_s", "duration_ms", "magnitude", "rate", "seed"})
        if unknown:
            raise ConfigError(f"faults.inject: unknown key {unknown[0]!r}")
        try:
            return cls(**d)
        except TypeError as exc:
            raise ConfigError(f"faults.inject: {d}: needs kind, start_s and duration_ms ({exc})") from None

    def window(self, ts: float, n: int) -> tuple[int, int]:
        """``(first, stop)`` sample of the window (at least one frame), clipped to ``n``."""
        a = int(round(self.start_s / ts))
        b = a + max(1, int(round(self.duration_ms * 1e-3 / ts)))
        if a >= n:
            raise ConfigError(f"faults.inject: {self.kind} at start_s={self.start_s} is after the segment's end "
                              f"({n * ts:.3f} s)")
        return a, min(b, n)

    @property
    def label(self) -> str:
        return self.kind


@dataclass
class Frames:
    """What a segment's camera delivered: ``truth`` (the beam, with a step fault), ``measured``
    (NaN where no frame came), ``valid`` (the camera's flag), all ``(2, n)``, and the faults' windows."""

    truth: np.ndarray
    measured: np.ndarray
    valid: np.ndarray
    windows: list  # (kind, first, stop) per fault


def inject(xy: np.ndarray, specs, ts: float) -> Frames:
    """Apply the faults ``specs`` (``FaultSpec`` or dicts) to the segment ``xy (2, n)``."""
    xy = np.asarray(xy, dtype=float)
    truth = xy.copy()
    n = xy.shape[1]
    specs = [s if isinstance(s, FaultSpec) else FaultSpec.from_dict(dict(s)) for s in specs]
    p2v = np.ptp(xy, axis=1)
    steps = [s for s in specs if s.kind == "step"]
    for s in steps:
        a, b = s.window(ts, n)
        truth[:, a:b] += s.magnitude * p2v[:, None]
    measured = truth.copy()
    valid = np.ones(xy.shape, dtype=bool)
    windows = []
    for s in specs:
        a, b = s.window(ts, n)
        windows.append((s.kind, a, b))
        rng = np.random.default_rng([s.seed, KINDS.index(s.kind)])
        idx = np.arange(a, b)
        if s.rate < 1:
            idx = idx[rng.random(idx.size) < s.rate]
        if s.kind in ("missing", "blackout"):
            sel = idx if s.kind == "missing" else np.arange(a, b)
            measured[:, sel] = np.nan
            valid[:, sel] = False
        elif s.kind == "stale":
            for k in idx:  # repeat the previous delivered frame (a repeat of a repeat stays the same value)
                if k > 0:
                    measured[:, k] = measured[:, k - 1]
        elif s.kind == "outlier":
            sign = rng.choice([-1.0, 1.0], size=(2, idx.size))
            measured[:, idx] = truth[:, idx] + s.magnitude * p2v[:, None] * sign
        elif s.kind == "stuck":
            measured[:, a:b] = measured[:, max(a - 1, 0)][:, None]
    return Frames(truth=truth, measured=measured, valid=valid, windows=windows)


@dataclass
class Detector:
    """The causal detector of unflagged faults (config ``faults.detector``)."""

    enabled: bool = schema_default("faults.detector.enabled")
    stale: bool = schema_default("faults.detector.stale")
    outlier_sigma: float = schema_default("faults.detector.outlier_sigma")
    memory_ms: float = schema_default("faults.detector.memory_ms")
    max_reject_ms: float = schema_default("faults.detector.max_reject_ms")

    @classmethod
    def from_config(cls, cfg: dict) -> "Detector":
        sec = (cfg.get("faults") or {}).get("detector") or {}
        return cls(**{k: sec[k] for k in ("enabled", "stale", "outlier_sigma", "memory_ms", "max_reject_ms") if k in sec})

    def __call__(self, measured: np.ndarray, valid: np.ndarray, ts: float) -> np.ndarray:
        return detect(measured, valid, ts, self)


def detect(measured: np.ndarray, valid: np.ndarray, ts: float, det: Detector | None = None) -> np.ndarray:
    """Validity after the causal detector: ``valid`` and not stale and not an outlier (see the module docstring).

    ``measured, valid (2, n)``; returns a new ``(2, n)`` bool array, the same for both axes
    where the detector rejects a frame (a frame is one image).
    """
    det = det or Detector()
    measured = np.asarray(measured, dtype=float)
    valid = np.asarray(valid, dtype=bool)
    ok = valid & np.isfinite(measured)
    if not det.enabled:
        return ok
    n = measured.shape[1]
    frame_ok = ok.all(axis=0)
    if det.stale:
        rep = np.zeros(n, dtype=bool)
        rep[1:] = np.all(measured[:, 1:] == measured[:, :-1], axis=0) & frame_ok[:-1]
        frame_ok &= ~rep
    # outliers: per-sample recursion over the frames still accepted (a Python loop, fault runs only)
    lam = float(np.exp(-ts / (det.memory_ms * 1e-3)))
    max_rej = max(1, int(round(det.max_reject_ms * 1e-3 / ts)))
    xs, ys = measured[0].tolist(), measured[1].tolist()
    good = frame_ok.tolist()
    out = list(good)
    last = None  # index of the last good frame
    var = None  # running mean square step per frame
    warm, rejected = 0, 0
    k_sig2 = det.outlier_sigma**2
    for k in range(n):
        if not good[k]:
            continue
        if last is None:
            last = k
            continue
        g = k - last
        dx, dy = xs[k] - xs[last], ys[k] - ys[last]
        step2 = max(dx * dx, dy * dy) / g
        if var is None or warm < 32:  # the first frames build the scale (accepted)
            var = step2 if var is None else lam * var + (1 - lam) * step2
            warm += 1
            last = k
            continue
        if step2 > k_sig2 * var * g and rejected < max_rej:
            out[k] = False
            rejected += 1
            continue
        if rejected >= max_rej:  # a new level: accept it and rebuild the scale from the next frames
            var, warm, rejected, last = None, 0, 0, k
            continue
        rejected = 0
        var = lam * var + (1 - lam) * step2
        last = k
    res = np.array(out, dtype=bool)
    return ok & res[None, :]


def hold_last_valid(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``x (rows, n)`` with every invalid sample replaced by the last valid one of its row (causal).

    Before a row's first valid sample, that sample is used (the loop starts there, as it starts
    on ``d[0]``); a row with no valid sample at all is refused.
    """
    x = np.asarray(x, dtype=float)
    valid = np.asarray(valid, dtype=bool) & np.isfinite(x)
    if valid.all():
        return x.copy()
    out = np.empty_like(x)
    n = x.shape[1]
    for r in range(x.shape[0]):
        good = np.nonzero(valid[r])[0]
        if good.size == 0:
            raise ConfigError("faults: an axis has no valid frame at all")
        idx = np.where(valid[r], np.arange(n), 0)
        np.maximum.accumulate(idx, out=idx)
        idx[: good[0]] = good[0]
        out[r] = x[r, idx]
    return out


def specs_from_config(cfg: dict) -> list[FaultSpec]:
    """The ``faults.inject`` list as :class:`FaultSpec` (one at a time is how the faults stage runs them)."""
    items = (cfg.get("faults") or {}).get("inject", schema_default("faults.inject"))
    return [FaultSpec.from_dict(dict(d)) for d in items]
