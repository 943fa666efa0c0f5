"""The mirror identified online from its position readback, and the feedforward that uses it.

Why (measured, ``docs/measurements/mirror_identification/``): a fixed controller designed
with a mirror model off by ``e`` in natural frequency leaves the extra residual
``(G_true - G_model) u``, the same for every command that cancels the disturbance. Training
over mirrors drawn from a range centred on the model (``feedforward_robust``,
``feedforward_neural_robust``) therefore leaves the loss at ``+-10 %`` where it was (ratio
1.02-1.03 of the nominal variants' loss); a design skewed toward one sign cuts the loss
on that side and raises it on the other (-5 % skew: 1.3 instead of 6.3 % at -10 %, 8.3
instead of 3.2 % at +10 %). What removes it is knowing the mirror.

Tip-tilt platforms report their position (strain gauges or capacitive sensors), so the
mirror's response to the commands already sent is measured (``control.mirror_readback:
true``, which this controller requires; downstream, the readback also makes every
controller's ``d_hat`` exact, see ``control/downstream.py``). :func:`identify_mirror` fits
``m = g G(f, zeta) u`` (the ZOH second-order mirror of ``control/mirror.py`` with a gain)
to the first ``identify_s`` seconds of readback by output-error least squares (unbiased
under white readback noise, unlike an ARX fit). :class:`IdentifiedFeedforward`
(``feedforward_identified``) runs the adaptive feedforward with the configured model until
then, and from then on the same adaptive feedforward with the identified mirror in its
regressors and its target: the adaptation now sees the residual the real mirror leaves.

The readback is one sensor (``control.readback``): the fit reads the loop's readback noise
(``Loop.readback_noise``, the same draw that enters ``d_hat`` downstream) and leaves its dropout
(``Loop.readback_valid``) out of the cost; the mirror-error sensitivity table, whose loop carries
no readback, gets one from ``control.readback`` (:func:`readback_loop`).

Causality: the fit uses commands and readback before ``n_id``; the second run's
solutions at samples ``k >= n_id`` use targets up to ``k - lag`` (its regressors are
recomputed with the identified mirror once, at ``n_id``, from the stored signal), so the
command at ``k`` depends on the signal up to ``k - lag`` only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .controllers import Controller, Loop, Result

NEEDS_READBACK = ("controllers: feedforward_identified fits the mirror to its position readback; set "
                  "control.mirror_readback: true (the mirror reports its position) or leave it out")

#: readback samples at the start of the fit window left out of the cost: the mirror's
#: transient from an unknown initial state (its impulse response decays by 1e-3 within
#: 7 / (zeta wn) = 16 ms at the paper's 200 Hz, zeta 0.35)
SKIP_S = 0.02


@dataclass(frozen=True)
class MirrorFit:
    """An identified mirror: ``g G(f_hz, zeta)``, and how well it explains the readback."""

    f_hz: float
    zeta: float
    gain: float
    rel_rms_error: float  # RMS(readback - fit) / RMS(readback change), fitted samples
    n_samples: int

    def tf(self, ts: float):
        """The identified mirror as a discrete ``control.TransferFunction`` at ``ts``."""
        from .mirror import mirror_tf

        return self.gain * mirror_tf(self.f_hz, self.zeta, ts)


def identify_mirror(u: np.ndarray, m: np.ndarray, ts: float, f0_hz: float, zeta0: float,
                    valid: np.ndarray | None = None) -> MirrorFit:
    """Fit ``m ~ g G(f, zeta) u`` (rows = axes, one mirror for all) by output-error least squares.

    ``u``, ``m``: command and readback ``(rows, n)``; the fit starts from the model
    ``(f0_hz, zeta0, 1)``. Both are taken relative to their first sample (the mirror at
    rest there), with a free offset per axis (the first readback sample is noisy too), and
    the first :data:`SKIP_S` seconds are left out of the cost. ``valid (n,)``: the samples
    where the readback reported (a dropout, ``control.readback.dropout_*``: left out of the cost;
    the command is known throughout, so the model's output stays exact across it).
    """
    from scipy.optimize import least_squares
    from scipy.signal import lfilter

    from .closed_loop import tf_coefficients
    from .mirror import mirror_tf

    u = np.atleast_2d(np.asarray(u, dtype=float))
    m = np.atleast_2d(np.asarray(m, dtype=float))
    if u.shape != m.shape:
        raise ValueError(f"identify_mirror: command {u.shape} and readback {m.shape} differ in shape")
    skip = int(math.ceil(SKIP_S / ts))
    if u.shape[1] < 2 * skip + 8:
        raise ConfigError(f"identification.identify_s: {u.shape[1]} samples are too few to identify the mirror "
                          f"(need more than {2 * skip + 8}, i.e. {(2 * skip + 8) * ts:.3f} s)")
    keep = np.ones(u.shape[1], bool) if valid is None else np.asarray(valid, bool).reshape(-1)
    if keep.shape != (u.shape[1],):
        raise ValueError(f"identify_mirror: valid has shape {np.shape(valid)}, expected ({u.shape[1]},)")
    keep = keep[skip:] & np.all(np.isfinite(m[:, skip:]), axis=0)
    if keep.sum() < 8:
        raise ConfigError(f"identification.identify_s: the readback reported on {int(keep.sum())} samples of the fit window "
                          "(control.readback.dropout_start_s / dropout_s); nothing to identify")
    du = u - u[:, :1]
    first = int(np.argmax(np.all(np.isfinite(m), axis=0)))  # the first sample the readback reported
    dm = (m - m[:, first:first + 1])[:, skip:][:, keep]
    scale = float(np.sqrt(np.mean(dm**2)))
    if not scale > 0:
        raise ConfigError("identification: the readback does not move in the fit window; nothing to identify")
    nyquist = 0.5 / ts

    rows = u.shape[0]

    def residual(p):
        f, z, g, offset = math.exp(p[0]), math.exp(p[1]), p[2], np.asarray(p[3:])[:, None]
        b, a = tf_coefficients(mirror_tf(min(f, 0.99 * nyquist), z, ts))
        return ((dm - g * lfilter(b, a, du, axis=1)[:, skip:][:, keep] - offset) / scale).ravel()

    sol = least_squares(residual, x0=[math.log(f0_hz), math.log(zeta0), 1.0] + [0.0] * rows,
                        x_scale=[0.1, 0.1, 0.1] + [scale] * rows, xtol=1e-10, ftol=1e-12)
    f, z, g = math.exp(sol.x[0]), math.exp(sol.x[1]), float(sol.x[2])
    return MirrorFit(f_hz=f, zeta=z, gain=g, rel_rms_error=float(np.sqrt(np.mean(sol.fun**2))),
                     n_samples=int(dm.size))


class IdentifiedFeedforward(Controller):
    """The adaptive feedforward that identifies the mirror from its readback (module docstring).

    With an actuator (``loop.actuator``) both adaptive runs pass their commands through it (and
    leave out the refit targets a limit touched, :class:`~.adaptive.AdaptiveFeedforward`), so the
    mirror is identified from what it was really driven with and its readback; the spliced
    command passes through the actuator once more (the slew limit at the splice).
    """

    lti = False
    #: hands ``loop.valid`` and ``loop.actuator`` to its adaptive feedforward
    fault_aware = True

    def __init__(self, adaptive, f0_hz: float, zeta0: float, identify_s: float, name: str = "feedforward_identified"):
        if not identify_s > 0:
            raise ConfigError(f"identification.identify_s: expected > 0 s, got {identify_s}")
        self.adaptive = adaptive
        self.f0_hz, self.zeta0 = float(f0_hz), float(zeta0)
        self.identify_s = float(identify_s)
        self.name = name

    @classmethod
    def from_config(cls, adaptive, cfg: dict, f0_hz: float, zeta0: float) -> "IdentifiedFeedforward":
        """From the loaded config's ``identification`` section; refused without ``control.mirror_readback``."""
        if not cfg["control"]["mirror_readback"]:
            raise ConfigError(NEEDS_READBACK)
        return cls(adaptive, f0_hz, zeta0, cfg["identification"]["identify_s"])

    @property
    def warmup(self) -> int:
        return self.adaptive.warmup

    def lag(self, loop: Loop) -> int:
        return self.adaptive.lag(loop)

    def readback(self, command: np.ndarray, loop: Loop) -> np.ndarray:
        """What the position sensor reports for the first ``command.shape[1]`` samples: the true mirror's
        response plus the loop's readback noise (``loop.readback_noise``: ``control.readback.noise``, the
        same draw that enters ``d_hat``), NaN where the readback drops out (``loop.readback_valid``)."""
        from .feedforward import mirror_filter

        m = mirror_filter(command, loop.mirror)
        n = m.shape[1]
        if getattr(loop, "readback_noise", None) is not None:
            m = m + np.asarray(loop.readback_noise, float)[:, :n]
        if getattr(loop, "readback_valid", None) is not None:
            m = np.where(np.asarray(loop.readback_valid, bool)[None, :n], m, np.nan)
        return m

    def run(self, xy, loop, done=None) -> Result:
        import pandas as pd

        from .feedforward import mirror_filter

        if not loop.mirror_readback:
            raise ConfigError(NEEDS_READBACK)
        xy = np.asarray(xy, dtype=float)
        first = self.adaptive.run(xy, loop, done)
        n = xy.shape[1]
        n_id = int(round(self.identify_s / loop.ts))
        if n_id >= n:
            return first
        m = self.readback(first.command[:, :n_id], loop)
        fit = identify_mirror(first.command[:, :n_id], m, loop.ts, self.f0_hz, self.zeta0,
                              valid=np.all(np.isfinite(m), axis=0))
        second = self.adaptive.run(xy, dataclasses.replace(loop, mirror_model=fit.tf(loop.ts)), done)
        u = first.command.copy()
        u[:, n_id:] = second.command[:, n_id:]
        extra = {k: np.where(np.arange(n) < n_id, v, second.extra[k]) for k, v in first.extra.items()
                 if k in second.extra}
        if getattr(loop, "actuator", None) is not None:  # each part is within the limits; the splice may not be
            u, sat = loop.actuator.apply(u, loop.ts)
            extra["saturated"] = np.maximum(extra["saturated"], sat.astype(float))
        ident = pd.DataFrame([{
            "sample": n_id, "time_s": n_id * loop.ts, "event": "mirror identified", "axis": "both",
            "from": f"model f {self.f0_hz:.1f} Hz, zeta {self.zeta0:.3f}",
            "to": f"f {fit.f_hz:.2f} Hz, zeta {fit.zeta:.4f}, gain {fit.gain:.4f} (fit error {fit.rel_rms_error:.2e})",
        }])
        events = _refit_events_around(first.events, second.events, n_id, ident)
        return Result(command=u, mirror=mirror_filter(u, loop.mirror), events=events,
                      extra={**extra, "identified_f_hz": np.full(xy.shape, fit.f_hz)})  # (2, n), as every extra


def _refit_events_around(before, after, n_id: int, ident):
    """The safe refits' events of the run in force: the first run's before ``n_id`` (its summary rows
    dropped), the identification row, the second run's from ``n_id`` on (rejections) and its summaries."""
    import pandas as pd

    from .safe_refit import SUMMARY

    parts = []
    if before is not None and len(before):
        parts.append(before[(before["sample"] < n_id) & (before["event"] != SUMMARY)])
    parts.append(ident)
    if after is not None and len(after):
        parts.append(after[(after["sample"] >= n_id) | (after["event"] == SUMMARY)])
    return pd.concat([p for p in parts if len(p)], ignore_index=True)


def adaptive_sensitivity_commands(cfg: dict, fir, xy: np.ndarray, loop: Loop, f0_hz: float, zeta0: float,
                                  segment_id: str = "train") -> dict:
    """The adaptive feedforwards for the mirror-error sensitivity table, those in ``controllers``.

    ``feedforward_adaptive`` (from ``fir``) adapts on the model mirror only, so upstream its
    command is the same for every true mirror: an array. ``feedforward_identified`` measures
    the true mirror: a function of it (``robust_feedforward.sensitivity_table`` runs it per row), through
    the readback of ``control.readback`` (:func:`readback_loop`; ``segment_id`` seeds its noise).
    """
    from .adaptive import AdaptiveFeedforward

    wanted = set(cfg["controllers"])
    if not wanted & {"feedforward_adaptive", "feedforward_identified"}:
        return {}
    adaptive = AdaptiveFeedforward.from_config(fir, cfg)
    ident = IdentifiedFeedforward.from_config(adaptive, cfg, f0_hz, zeta0) if "feedforward_identified" in wanted else None
    out = {"feedforward_adaptive": adaptive.run(xy, loop, {}).command}
    if ident is not None:
        rb = readback_loop(loop, cfg, xy, segment_id)
        out["feedforward_identified"] = lambda true_g: ident.run(xy, dataclasses.replace(rb, mirror=true_g), {}).command
    return out


def readback_loop(loop: Loop, cfg: dict, xy: np.ndarray, segment_id: str) -> Loop:
    """``loop`` with the position readback of ``control.readback`` on ``xy`` where it carries none (the
    sensitivity table's plain loop): noise std ``control.readback.noise`` x the RMS of ``xy`` per axis (the
    training minute's raw RMS, as :func:`~.downstream.sensed_loop` scales it), drawn as the segment's
    (:func:`~.downstream.readback_noise` of ``(control.readback.seed, segment_id)``), and its dropout window."""
    from .downstream import readback_noise, readback_valid

    if loop.mirror_readback and (loop.readback_noise is not None or loop.readback_valid is not None):
        return loop
    rb = cfg["control"]["readback"]
    xy = np.asarray(xy, float)
    level = float(rb["noise"])
    raw_rms = np.sqrt(np.mean((xy - xy.mean(axis=1, keepdims=True)) ** 2, axis=1))
    noise = readback_noise(xy.shape, level * raw_rms, int(rb["seed"]), segment_id) if level > 0 else None
    valid = readback_valid(xy.shape[1], loop.ts, float(rb["dropout_start_s"]), float(rb["dropout_s"]))
    return dataclasses.replace(loop, mirror_readback=True, readback_noise=noise, readback_valid=valid)


def _register():
    from .registry import register

    @register("feedforward_identified")
    def _feedforward_identified(cfg, art, loop):
        from .registry import FACTORIES

        mirror = cfg["control"]["mirror"]
        return IdentifiedFeedforward.from_config(FACTORIES["feedforward_adaptive"](cfg, art, loop), cfg,
                                                 mirror["f_hz"], mirror["zeta"])


_register()
