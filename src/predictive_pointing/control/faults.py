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
readback  (``readback_dropout``) the mirror's position       the hardware     -
          readback is missing: downstream ``d_hat = y +
          G_model v`` there (with ``control.mirror_readback``)
========  ==============================================  ===============  =====================

The window is ``[start_s, start_s + duration_ms)`` (``duration_ms: 0``: one frame); ``rate``
picks that share of its frames (seeded by ``seed``); ``magnitude`` is in units of the
segment's raw peak-to-peak (per axis, sign drawn from the seed for outliers). A step changes
the true disturbance ``d`` (the residual is ``d + step - m``), every other kind only what the
sensor reports. Downstream (``control.sensing: downstream``) the camera reads the residual, so
the faults are applied to that reading inside the loop (:class:`ReadingMap`, :func:`reading_map`).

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
from ..errors import ConfigError, DataError

#: fault kinds of ``faults.inject`` (``readback_dropout``: the mirror's position readback, downstream only)
KINDS = ("missing", "stale", "outlier", "blackout", "step", "stuck", "readback_dropout")
#: kinds that act on the mirror's readback, not on the camera
READBACK = ("readback_dropout",)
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
        if s.kind in READBACK:  # not the camera's: see reading_map
            continue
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
class ReadingMap:
    """The camera faults of :func:`inject` as a map of *any* reading ``y (2, n)``: what the camera delivers.

    Frame ``k`` delivers ``y[:, src[k]] + offset[:, k]`` (``src[k] <= k``: a stale or stuck frame
    repeats an earlier reading, an outlier adds an offset), NaN where ``nan``; ``valid`` is the
    camera's flag, ``readback`` (``(n,)`` bool or None) False where the mirror's position readback
    drops out (kind ``readback_dropout``). Downstream the reading is the residual
    ``y = d - G v + n``, which depends on the loop, so the faults are applied to it inside the loop
    (:func:`~predictive_pointing.control.downstream_faults.run_faulted_sensed`); upstream
    ``reading_map(xy).apply(truth)`` is :func:`inject`'s ``measured`` (tested).
    """

    src: np.ndarray
    offset: np.ndarray
    nan: np.ndarray
    valid: np.ndarray
    readback: np.ndarray | None = None

    def apply(self, y: np.ndarray) -> np.ndarray:
        """What the camera delivers for the reading ``y (2, n)`` (or a prefix of it: the first ``y.shape[1]`` frames)."""
        y = np.asarray(y, dtype=float)
        k = y.shape[1]
        out = y[:, self.src[:k]] + self.offset[:, :k]
        out[self.nan[:, :k]] = np.nan
        return out


def reading_map(xy: np.ndarray, specs, ts: float) -> ReadingMap:
    """The :class:`ReadingMap` of ``specs`` on the segment ``xy (2, n)`` (the same draws as :func:`inject`;
    ``magnitude`` in units of ``xy``'s P2V). A ``step`` changes the beam, not the reading: take it
    from :func:`inject`'s ``truth``."""
    xy = np.asarray(xy, dtype=float)
    n = xy.shape[1]
    specs = [s if isinstance(s, FaultSpec) else FaultSpec.from_dict(dict(s)) for s in specs]
    p2v = np.ptp(xy, axis=1)
    src = np.arange(n)
    off = np.zeros(xy.shape)
    nan = np.zeros(xy.shape, dtype=bool)
    valid = np.ones(xy.shape, dtype=bool)
    readback = None
    for s in specs:
        a, b = s.window(ts, n)
        rng = np.random.default_rng([s.seed, KINDS.index(s.kind)])
        idx = np.arange(a, b)
        if s.kind in READBACK:
            readback = np.ones(n, dtype=bool) if readback is None else readback
            readback[a:b] = False
            continue
        if s.rate < 1:
            idx = idx[rng.random(idx.size) < s.rate]
        if s.kind in ("missing", "blackout"):
            sel = idx if s.kind == "missing" else np.arange(a, b)
            nan[:, sel] = True
            valid[:, sel] = False
        elif s.kind == "stale":
            for k in idx:
                if k > 0:
                    src[k], off[:, k], nan[:, k] = src[k - 1], off[:, k - 1], nan[:, k - 1]
        elif s.kind == "outlier":
            sign = rng.choice([-1.0, 1.0], size=(2, idx.size))
            src[idx] = idx
            off[:, idx] = s.magnitude * p2v[:, None] * sign
            nan[:, idx] = False
        elif s.kind == "stuck":
            j = max(a - 1, 0)
            src[a:b], off[:, a:b], nan[:, a:b] = src[j], off[:, j][:, None], nan[:, j][:, None]
    return ReadingMap(src=src, offset=off, nan=nan, valid=valid, readback=readback)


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

    def __call__(self, measured: np.ndarray, valid: np.ndarray, ts: float, frames: np.ndarray | None = None) -> np.ndarray:
        return detect(measured, valid, ts, self, frames)


def detect(measured: np.ndarray, valid: np.ndarray, ts: float, det: Detector | None = None,
           frames: np.ndarray | None = None) -> np.ndarray:
    """Validity after the causal detector: ``valid`` and not stale and not an outlier (see the module docstring).

    ``measured, valid (2, n)``; returns a new ``(2, n)`` bool array, the same for both axes
    where the detector rejects a frame (a frame is one image). ``frames``: what the camera
    delivered, where the stale check looks for repeats (default ``measured``); downstream the
    camera delivers the residual and the outlier check runs on ``d_hat`` (``measured``), the
    beam's scale, as upstream.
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
        fr = measured if frames is None else np.asarray(frames, dtype=float)
        rep = np.zeros(n, dtype=bool)
        rep[1:] = np.all(fr[:, 1:] == fr[:, :-1], axis=0) & frame_ok[:-1]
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


# ---- the faults study (stage ``faults``, ``tables/faults.csv``) -------------------------------------

#: columns of ``tables/faults.csv``
COLUMNS = ["segment_id", "fault", "start_s", "duration_ms", "controller", "axis", "rms_fault", "p2v_fault", "rms_after",
           "p2v_after", "rms_fault_clean", "rms_after_clean", "peak_command", "peak_command_clean", "recovery_ms",
           "recovered", "saturated_fraction", "invalid_frames", "max_abs_residual", "bound", "bounded"]
AXES = ("x", "y")


def _running_rms(x: np.ndarray, win: int) -> np.ndarray:
    from scipy.ndimage import uniform_filter1d

    return np.sqrt(np.maximum(uniform_filter1d(x * x, max(int(win), 1), axis=-1, mode="nearest"), 0.0))


def recovery_samples(r: np.ndarray, r0: np.ndarray, stop: int, tol: float, win: int) -> tuple[int, bool]:
    """Samples after ``stop`` until the residual ``r`` is back within ``tol`` x its fault-free ``r0`` for good.

    Both are compared through a centred running RMS of ``win`` samples: the deviation
    ``rms(r - r0)`` against ``tol x rms(r0 - mean r0)``. Returns ``(samples, recovered)``; a
    run that is still off at the segment's end is ``(n - stop, False)``.
    """
    dev = _running_rms(r - r0, win)
    base = _running_rms(r0 - r0.mean(), win)
    off = np.nonzero(dev[stop:] > tol * base[stop:])[0]
    if off.size == 0:
        return 0, True
    last = int(off[-1]) + 1
    tail = r.size - stop
    return (last, True) if last < tail - win else (tail, False)


def mirror_l1(mirror, n: int = 4096) -> float:
    """``sum |g[k]|`` of the mirror's impulse response: ``max |G v| <= that x max |v|``."""
    from scipy.signal import lfilter

    from .closed_loop import tf_coefficients

    b, a = tf_coefficients(mirror)
    imp = np.zeros(n)
    imp[0] = 1.0
    return float(np.sum(np.abs(lfilter(b, a, imp))))


def fault_rows(segment_id: str, label: str, spec_window, xy_true, sim, clean, seen_valid, actuator, ts: float,
               cfg_faults: dict, l1: float, start_s: float, duration_ms: float) -> list[dict]:
    """The table's rows of one fault on one segment: every controller and axis (see :data:`COLUMNS`)."""
    a, b = spec_window
    n = xy_true.shape[1]
    after = int(round(cfg_faults["after_ms"] * 1e-3 / ts))
    c_end = min(n, b + after)
    win = max(1, int(round(cfg_faults["recovery_window_ms"] * 1e-3 / ts)))
    tol = float(cfg_faults["recovery_tol"])
    rows = []
    centre = np.zeros(2) if actuator is None or actuator.centre is None else np.asarray(actuator.centre, float)
    # one centre per axis for every controller: the fault-free traditional PID's mean residual (the loop's
    # alignment), so two controllers that put the mirror in the same place over a window have the same RMS there
    centre_ref = clean.results.get("traditional")
    mu_ref = None if centre_ref is None else np.mean(centre_ref.residual(clean.xy)[:, clean.valid_from:], axis=1)
    for c, res in sim.results.items():
        r = res.residual(xy_true)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(res.command))):
            raise DataError(f"faults: {c} on {segment_id} under {label}: non-finite residual or command")
        ref = clean.results[c]
        r0 = ref.residual(clean.xy)
        sat = res.extra.get("saturated")
        trusted = seen_valid if seen_valid is not None else res.extra["valid"] > 0  # downstream: per controller
        for i, axis in enumerate(AXES):
            mu = float(np.mean(r0[i, clean.valid_from:])) if mu_ref is None else float(mu_ref[i])
            fw, aw = r[i, a:b] - mu, r[i, b:c_end] - mu
            fw0, aw0 = r0[i, a:b] - mu, r0[i, b:c_end] - mu
            steps, ok = recovery_samples(r[i], r0[i], b, tol, win)
            span = slice(a, c_end)
            bound = float(np.max(np.abs(xy_true[i] - centre[i])) + l1 * actuator.stroke / 2) \
                if actuator is not None and actuator.stroke is not None else float("inf")
            peak = float(np.max(np.abs(r[i])))
            rows.append({
                "segment_id": segment_id, "fault": label, "start_s": start_s, "duration_ms": duration_ms,
                "controller": c, "axis": axis,
                "rms_fault": float(np.sqrt(np.mean(fw**2))), "p2v_fault": float(np.ptp(r[i, a:b])),
                "rms_after": float(np.sqrt(np.mean(aw**2))) if aw.size else 0.0,
                "p2v_after": float(np.ptp(r[i, b:c_end])) if aw.size else 0.0,
                "rms_fault_clean": float(np.sqrt(np.mean(fw0**2))),
                "rms_after_clean": float(np.sqrt(np.mean(aw0**2))) if aw0.size else 0.0,
                "peak_command": float(np.max(np.abs(res.command[i, span] - centre[i]))),
                "peak_command_clean": float(np.max(np.abs(ref.command[i, span] - centre[i]))),
                "recovery_ms": steps * ts * 1e3, "recovered": bool(ok),
                "saturated_fraction": float(np.mean(sat[i, span])) if sat is not None else 0.0,
                "invalid_frames": int(np.sum(~trusted[i])),
                "max_abs_residual": peak, "bound": bound if np.isfinite(bound) else -1.0,
                "bounded": bool(peak <= bound),
            })
    return rows


@dataclass
class _Clean:
    """A fault-free run, with the signal it ran on."""

    xy: np.ndarray
    results: dict
    valid_from: int


def study_segment(xy: np.ndarray, ts: float, segment_id: str, loop, controllers, cfg: dict,
                  windup_controllers=None, p2v=None) -> list[dict]:
    """Every fault of ``faults.inject`` (one at a time) and the windup check on one segment: table rows.

    ``loop`` is the tuned, ideal loop; the study adds the actuator (the configured one, or the
    schema's default limits where ``actuator.enabled`` is false: the study is about a real
    mirror) and the detector. ``windup_controllers`` (default: ``controllers``) run the windup
    check (stroke ``windup.stroke_p2v`` x ``p2v``, the raw minute's P2V per axis, default this
    segment's; a ``windup.step_p2v`` x P2V step held ``hold_ms``).
    """
    from dataclasses import replace

    import logging

    from .actuator import Actuator
    from .controllers import frames_seen, simulate_controllers
    from .downstream_faults import simulate_faulted_sensed

    fcfg = cfg["faults"]
    act = Actuator.from_config(cfg) or Actuator()
    det = Detector.from_config(cfg)
    l1 = mirror_l1(loop.mirror)
    xy = np.asarray(xy, dtype=float)
    n = xy.shape[1]
    ones = np.ones(xy.shape, dtype=bool)
    act_c = act.centred(xy)
    sensed = loop.sensing != "upstream" or loop.noise is not None  # the faults act on the sensor's reading in the loop

    def run(truth, fr, actuator, ctrls):
        if sensed:
            fmap = None if fr is None else reading_map(xy, [fr], ts)
            sim = simulate_faulted_sensed(truth, replace(loop, detector=det, actuator=actuator), ctrls, fmap)
            return sim, None  # each controller's trusted frames are in its Result.extra['valid']
        measured, valid = (truth, ones) if fr is None else (fr.measured, fr.valid)
        lp = replace(loop, measured=measured, valid=valid, detector=det, actuator=actuator)
        return simulate_controllers(truth, lp, ctrls), frames_seen(truth, lp)[1]

    clean_sim, _ = run(xy, None, act_c, controllers)
    clean = _Clean(xy, clean_sim.results, clean_sim.valid_from)
    rows = []
    for spec in specs_from_config(cfg):
        if spec.kind in READBACK and not (sensed and loop.mirror_readback and loop.sensing == "downstream"):
            logging.getLogger(__name__).warning("faults: %s needs control.sensing: downstream and "
                                                "control.mirror_readback: true; skipped", spec.kind)
            continue
        fr = inject(xy, [spec], ts)
        sim, seen_valid = run(fr.truth, spec if sensed else fr, act_c, controllers)
        rows += fault_rows(segment_id, spec.kind, fr.windows[0][1:], fr.truth, sim, clean, seen_valid, act_c, ts, fcfg,
                           l1, spec.start_s, spec.duration_ms)
    # the windup check: a stroke of stroke_p2v x P2V, a step of step_p2v x P2V held, then removed
    w = fcfg["windup"]
    p2v = np.ptp(xy, axis=1) if p2v is None else np.asarray(p2v, float)
    stroke = float(w["stroke_p2v"] * np.max(p2v))
    act_w = replace(act, stroke=stroke, dac_bits=act.dac_bits).centred(xy)
    ctrls = list(windup_controllers or controllers)
    step = FaultSpec("step", w["start_s"], w["hold_ms"], magnitude=w["step_p2v"])
    a, b = step.window(ts, n)
    truth = xy.copy()
    truth[:, a:b] += w["step_p2v"] * p2v[:, None]
    clean_w, _ = run(xy, None, act_w, ctrls)
    sim, seen_valid = run(truth, None, act_w, ctrls)
    rows += fault_rows(segment_id, "windup", (a, b), truth, sim, _Clean(xy, clean_w.results, clean_w.valid_from),
                       seen_valid, act_w, ts, fcfg, l1, step.start_s, step.duration_ms)
    return rows


def summary(table):
    """Mean over segments and axes per fault and controller (the README's numbers)."""
    cols = ["rms_fault", "p2v_fault", "rms_after", "p2v_after", "rms_fault_clean", "rms_after_clean", "peak_command",
            "recovery_ms", "saturated_fraction"]
    g = table.groupby(["fault", "controller"], sort=False)
    out = g[cols].mean()
    out["recovered_share"] = g["recovered"].mean()
    out["all_bounded"] = g["bounded"].all()
    return out.reset_index()


def study(cfg: dict, index, control_dir, models_dir) -> tuple[list[dict], bool]:
    """The faults study on the selected segments (stage ``faults``): ``(rows, synthetic)``."""
    import copy
    import logging
    import time
    from pathlib import Path

    from ..data.segments import read_index, read_segment
    from ..realism import load_forecasters, select_segments
    from .controllers import TraditionalPID
    from .downstream import _configured
    from .registry import Artefacts, build_controllers, load_loop

    log = logging.getLogger(__name__)
    fcfg = cfg["faults"]
    info = None
    if cfg["control"]["sensing"] != "upstream" or float(cfg["control"]["noise"]["level"]) > 0 \
            or cfg["control"]["noise"]["floor"]:
        from .registry import read_pid_info

        info = read_pid_info(Path(control_dir) / "pid.json")
        log.info("faults: control.sensing: %s, sensor noise %s, mirror_readback %s: the faults act on the sensor's "
                 "reading inside the loop (docs/faults.md, 'Downstream sensing')", cfg["control"]["sensing"],
                 cfg["control"]["noise"]["level"], cfg["control"]["mirror_readback"])
    ccfg = copy.deepcopy(cfg)
    if fcfg["controllers"] is not None:
        ccfg["controllers"] = list(fcfg["controllers"])
    idx = read_index(index)
    forecasters = load_forecasters(cfg, models_dir)
    warmup = max([f.warmup for f in forecasters.values()] + [0])
    rows = []
    for r in select_segments(idx, fcfg["segments"]):
        seg = read_segment(r["path"], r)
        p2v = np.ptp(seg.xy, axis=1)  # the raw minute's
        n = seg.xy.shape[1] if fcfg["duration_s"] is None else min(seg.xy.shape[1], int(round(fcfg["duration_s"] / seg.ts)))
        xy = seg.xy[:, :n]
        loop = load_loop(control_dir, seg.ts, cfg)
        if info is not None:  # the configured sensing, noise, mirror error and readback (not the actuator)
            loop = _configured(loop, cfg, info, seg.segment_id, n)
        art = Artefacts(control_dir=Path(control_dir), models_dir=Path(models_dir), forecasts=forecasters,
                        warmup=warmup, segment_id=seg.segment_id)
        ctrls = build_controllers(ccfg, art, loop)
        windup = ctrls + [TraditionalPID("traditional_no_antiwindup", anti_windup=False)]
        t0 = time.perf_counter()
        rows += study_segment(xy, seg.ts, seg.segment_id, loop, ctrls, cfg, windup_controllers=windup, p2v=p2v)
        log.info("faults: segment %s in %.1f s", seg.segment_id, time.perf_counter() - t0)
    synthetic = bool((idx["source"].astype(str) == "synthetic").any())
    return rows, synthetic
