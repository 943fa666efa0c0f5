"""Synthetic PHELIX twin: offline beam-centre segments with the real set's structure.

The model (documented in ``docs/synthetic_twin.md``) is a sum of independent stationary
Gaussian processes per axis, in micrometres:

* lightly damped structural modes of the pre-amplifier bridge (:data:`MODES`), each a
  discretised second-order resonator driven by white Gaussian noise (ground noise);
  some modes are shared by both axes (one drive, two weights);
* sub-Hz drift (:data:`DRIFT`), 1/f^2 between a very low corner and 1 Hz;
* white sensor noise (:data:`SENSOR_NOISE_UM`);
* a slow, smooth modulation of every mode's amplitude over the ~10 h day, a
  deterministic function of the segment's start time;
* rare outlier excursions (:data:`OUTLIERS`): short smooth bumps of a few to tens of ms;
* in flagged test segments only, a narrow-band 67.7 Hz line (the paper's "gantry").

Every segment is a pure function of ``(seed, number)`` (and of which segment trains,
which never gets an outlier or the novel line): each component draws from its own
``numpy.random.SeedSequence([seed, 1, number, component])``. Every resonator starts in
its exact stationary state, so no burn-in samples are needed (equivalent to an infinitely
long burn-in).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from datetime import datetime, timedelta
from typing import Iterator

import numpy as np
from scipy import signal

from ..config import schema_default
from ..errors import ConfigError
from .segments import Segment

GENERATOR = "predictive_pointing.data.synthetic"
GENERATOR_VERSION = "1"


@dataclass(frozen=True)
class Mode:
    """One structural mode: a resonator driven by white noise.

    ``amp_x``/``amp_y`` are the stationary RMS (um) the mode contributes to each axis at
    the day-modulation's mean. ``shared``: one drive feeds both axes (the weights may have
    opposite signs: a rotation of the bridge); otherwise each axis has its own drive.
    ``day_depth``/``day_phase`` set the slow amplitude modulation
    ``1 + day_depth * sin(2 pi t_h / DAY_PERIOD_H + day_phase)``.
    """

    f_hz: float
    zeta: float
    amp_x: float
    amp_y: float
    shared: bool
    day_depth: float = 0.0
    day_phase: float = 0.0


#: The bridge's modes. Most power lies at 5-60 Hz (ground noise on a bridge of a few
#: metres: first bending/sway modes near 8-13 Hz, higher bending and torsion to ~55 Hz);
#: damping ratios of 1-3 % are typical of bolted steel frames. Weak modes at 90-210 Hz
#: stand for optic mounts and table modes. Frequencies are fixed over the day (a shift
#: of a narrow peak would look like a "novel" peak to the diagnostics).
MODES: tuple[Mode, ...] = (
    Mode(8.1, 0.030, 1.10, 0.70, True, 0.20, 0.3),    # bridge sway, both axes
    Mode(12.9, 0.025, 1.40, 0.30, False, 0.15, 2.1),  # horizontal bending (mostly x)
    Mode(21.3, 0.020, 0.90, -1.50, True, 0.25, 4.0),  # torsion: x and y in antiphase
    Mode(29.4, 0.020, 0.40, 1.20, False, 0.20, 1.0),  # vertical bending (mostly y)
    Mode(36.8, 0.015, 1.00, 0.80, True, 0.20, 5.2),   # second sway
    Mode(47.6, 0.015, 0.80, 0.50, False, 0.15, 3.3),  # mirror-mount rocking
    Mode(55.2, 0.012, 0.60, 0.70, True, 0.25, 0.8),   # second torsion
    Mode(90.5, 0.010, 0.25, 0.20, False, 0.10, 2.6),  # weak: optic mounts / table
    Mode(140.5, 0.010, 0.15, 0.20, False, 0.10, 4.6),
    Mode(211.0, 0.008, 0.10, 0.12, False, 0.10, 1.7),
)

#: period (h) of the slow amplitude modulation: longer than the 10 h day, so each mode
#: shows a smooth trend or a single swell (temperature, traffic, building use)
DAY_PERIOD_H = 14.0


@dataclass(frozen=True)
class Drift:
    """Sub-Hz drift: white noise through two real poles (1/f^2 from ``corner_hz`` to
    ``rolloff_hz``, 1/f^4 above); ``rms_um`` is the stationary RMS per axis."""

    corner_hz: float = 0.02
    rolloff_hz: float = 1.0
    rms_um: tuple[float, float] = (0.6, 0.5)


#: thermal / air-path drift, much slower than every mode
DRIFT = Drift()

#: white sensor noise per axis (um RMS): centroid noise of the MAS camera
SENSOR_NOISE_UM: tuple[float, float] = (0.06, 0.06)


@dataclass(frozen=True)
class Outliers:
    """Rare excursions: a Hann-shaped bump on both axes (random signs and weights)."""

    probability: float = 0.05              # per segment (never the training one)
    max_count: int = 2                     # bumps in an affected segment (1..max_count)
    duration_ms: tuple[float, float] = (3.0, 40.0)
    amplitude_rms: tuple[float, float] = (5.0, 9.0)   # peak, in units of the axis RMS (P2V of noise ~ 8 RMS)


#: knocks, door slams, a pump starting: they dominate P2V of the segment they hit
OUTLIERS = Outliers()


@dataclass(frozen=True)
class NovelLine:
    """The "gantry" line: a very lightly damped resonator (slowly wandering amplitude and
    phase, bandwidth ~ zeta * f = 0.14 Hz, narrower than a Welch bin), scaled so its RMS
    is a fraction of the segment's other-jitter RMS on each axis."""

    zeta: float = 0.002
    ratio_x: tuple[float, float] = (0.55, 0.75)   # drawn per segment, uniform
    ratio_y: tuple[float, float] = (0.20, 0.30)


NOVEL_LINE = NovelLine()

#: first segment's start, and the acquisition rhythm of the real set
START = "2024-06-12T08:00:00"
GAP_MIN = 5
LONG_GAP_MIN = 10
LONG_GAP_FRACTION = 0.1

# component keys of the per-segment seed sequences
_TIMES, _SEGMENT = 0, 1
_MODES, _DRIFT, _NOISE, _LINE, _OUTLIER = range(5)


@dataclass
class SyntheticParams:
    """Settings of the twin (config section ``data.synthetic``; every default is the schema's)."""

    seed: int = schema_default("data.synthetic.seed")  # every segment is a pure function of (seed, number)
    n_segments: int = schema_default("data.synthetic.n_segments")  # 1 train + 110 test, like the real set
    duration_s: float = schema_default("data.synthetic.duration_s")  # seconds per segment
    ts_ms: float = schema_default("data.synthetic.ts_ms")  # sample period of the PHELIX MAS
    novel_line_hz: float = schema_default("data.synthetic.novel_line_hz")  # the "gantry" line absent from training
    novel_line_segments: list[int] = field(default_factory=lambda: schema_default("data.synthetic.novel_line_segments"))
    #: None: the whole minute; else the line starts this far into it
    novel_line_onset_s: float | None = schema_default("data.synthetic.novel_line_onset_s")
    mode_scale: float = schema_default("data.synthetic.mode_scale")  # variants: every mode's frequency times this
    scale: float = schema_default("data.synthetic.scale")  # variants: output units per micrometre (e.g. px/um)
    #: variants: constant beam position added (output units)
    offset: tuple[float, float] = tuple(schema_default("data.synthetic.offset"))
    units: str = schema_default("data.synthetic.units")  # unit label of the output
    #: None: as generated; a fraction f of Nyquist: the minute low-passed to f x Nyquist (real-data-like class)
    bandlimit: float | None = schema_default("data.synthetic.bandlimit")
    sensor_noise: float = schema_default("data.synthetic.sensor_noise")  # white sensor noise x SENSOR_NOISE_UM (0: none)

    @classmethod
    def from_config(cls, d: dict | None, train_segment: int = 0) -> "SyntheticParams":
        """Build from the ``data.synthetic`` section (missing keys take the defaults)."""
        d = dict(d or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f"data.synthetic.{unknown[0]}: unknown key (expected one of {sorted(known)})")
        kw = {}
        for key in ("seed", "n_segments"):
            if key in d:
                kw[key] = _as_int(d[key], key)
        for key in ("duration_s", "ts_ms", "novel_line_hz", "mode_scale", "scale", "sensor_noise"):
            if key in d:
                kw[key] = _as_float(d[key], key)
        if d.get("bandlimit") is not None:
            kw["bandlimit"] = _as_float(d["bandlimit"], "bandlimit")
        if d.get("novel_line_onset_s") is not None:
            kw["novel_line_onset_s"] = _as_float(d["novel_line_onset_s"], "novel_line_onset_s")
        if "offset" in d:
            off = d["offset"]
            if not isinstance(off, (list, tuple)) or len(off) != 2:
                raise ConfigError(f"data.synthetic.offset: expected [x, y], got {off!r}")
            kw["offset"] = (_as_float(off[0], "offset"), _as_float(off[1], "offset"))
        if "units" in d:
            kw["units"] = str(d["units"])
        if "novel_line_segments" in d:
            segs = d["novel_line_segments"] or []
            if not isinstance(segs, (list, tuple)):
                raise ConfigError(f"data.synthetic.novel_line_segments: expected a list of segment numbers, got {segs!r}")
            kw["novel_line_segments"] = [_as_int(s, "novel_line_segments") for s in segs]
        params = cls(**kw)
        params.validate(train_segment)
        return params

    @property
    def ts_s(self) -> float:
        return self.ts_ms / 1000.0

    @property
    def n_samples(self) -> int:
        return int(round(self.duration_s / self.ts_s))

    def validate(self, train_segment: int = 0) -> None:
        """Raise :class:`ConfigError` (naming the key) on an impossible setting."""
        if self.n_segments < 1:
            raise ConfigError(f"data.synthetic.n_segments: expected >= 1, got {self.n_segments}")
        if not self.ts_ms > 0:
            raise ConfigError(f"data.synthetic.ts_ms: expected > 0, got {self.ts_ms}")
        if not self.duration_s > 0 or self.n_samples < 2:
            raise ConfigError(f"data.synthetic.duration_s: expected at least two samples, got {self.duration_s} s")
        nyquist = 0.5 / self.ts_s
        if not 0 < self.novel_line_hz < nyquist:
            raise ConfigError(
                f"data.synthetic.novel_line_hz: expected in (0, {nyquist:.1f}) Hz, got {self.novel_line_hz}"
            )
        if self.novel_line_onset_s is not None and not 0 <= self.novel_line_onset_s < self.duration_s:
            raise ConfigError(
                f"data.synthetic.novel_line_onset_s: expected in [0, {self.duration_s}) s, got {self.novel_line_onset_s}"
            )
        top = max(m.f_hz for m in MODES) * self.mode_scale
        if not 0 < self.mode_scale or top >= nyquist:
            raise ConfigError(f"data.synthetic.mode_scale: expected > 0 with every mode below {nyquist:.1f} Hz, got {self.mode_scale}")
        if not self.scale > 0:
            raise ConfigError(f"data.synthetic.scale: expected > 0, got {self.scale}")
        if self.bandlimit is not None and not 0 < self.bandlimit <= 1:
            raise ConfigError(f"data.synthetic.bandlimit: expected a fraction of Nyquist in (0, 1] or null, got {self.bandlimit}")
        if not (np.isfinite(self.sensor_noise) and self.sensor_noise >= 0):
            raise ConfigError(f"data.synthetic.sensor_noise: expected a number >= 0, got {self.sensor_noise}")
        if not 0 <= train_segment < self.n_segments:
            raise ConfigError(f"data.train_segment: expected in [0, {self.n_segments - 1}], got {train_segment}")
        for s in self.novel_line_segments:
            if not 0 <= s < self.n_segments:
                raise ConfigError(
                    f"data.synthetic.novel_line_segments: segment {s} out of range [0, {self.n_segments - 1}]"
                )
            if s == train_segment:
                raise ConfigError(
                    f"data.synthetic.novel_line_segments: contains the training segment {s} (the line must be novel)"
                )


def _as_int(value, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not float(value).is_integer():
        raise ConfigError(f"data.synthetic.{key}: expected an integer, got {value!r}")
    return int(value)


def _as_float(value, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"data.synthetic.{key}: expected a number, got {value!r}")
    return float(value)


# ---------------------------------------------------------------------------- times


def start_minutes(params: SyntheticParams) -> np.ndarray:
    """Start of every segment in minutes after :data:`START` (5 min apart, 10 % of gaps 10 min)."""
    n_gaps = params.n_segments - 1
    gaps = np.full(n_gaps, GAP_MIN, dtype=np.int64)
    n_long = int(round(LONG_GAP_FRACTION * n_gaps))
    if n_long:
        rng = np.random.default_rng(np.random.SeedSequence([params.seed, _TIMES]))
        gaps[rng.choice(n_gaps, n_long, replace=False)] = LONG_GAP_MIN
    return np.concatenate([[0], np.cumsum(gaps)])


def start_times(params: SyntheticParams) -> list[str]:
    """ISO 8601 start time of every segment, in time order (deterministic from the seed)."""
    t0 = datetime.fromisoformat(START)
    return [(t0 + timedelta(minutes=int(m))).isoformat() for m in start_minutes(params)]


# ---------------------------------------------------------------------------- processes


def resonator(f_hz: float, zeta: float, ts: float) -> np.ndarray:
    """Denominator ``[1, a1, a2]`` of an all-pole resonator: the continuous poles of
    ``s^2 + 2 zeta wn s + wn^2`` mapped by ``z = exp(s Ts)`` (impulse invariance)."""
    wn = 2 * math.pi * f_hz
    r = math.exp(-zeta * wn * ts)
    theta = wn * math.sqrt(1 - zeta**2) * ts
    return np.array([1.0, -2 * r * math.cos(theta), r * r])


def ar2_stationary(a: np.ndarray, e: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Filter white noise ``e`` (rows, n) by ``1 / A(z)`` from an exact stationary start,
    normalised to unit stationary variance.

    The initial outputs ``(y[-1], y[-2])`` are drawn from the process's stationary
    covariance, so the series is stationary from its first sample (no burn-in needed).
    """
    e = np.atleast_2d(e)
    phi1, phi2 = -a[1], -a[2]
    g0 = (1 - phi2) / ((1 + phi2) * ((1 - phi2) ** 2 - phi1**2))
    g1 = phi1 * g0 / (1 - phi2)
    cov = np.array([[g0, g1], [g1, g0]])
    y1, y2 = rng.multivariate_normal(np.zeros(2), cov, size=e.shape[0], method="cholesky").T
    zi = np.stack([-a[1] * y1 - a[2] * y2, -a[2] * y1], axis=1)  # direct form II transposed
    y, _ = signal.lfilter([1.0], a, e, axis=-1, zi=zi)
    return y / math.sqrt(g0)


def day_factor(mode: Mode, hours: float) -> float:
    """Slow amplitude modulation of ``mode`` at ``hours`` after the first segment's start."""
    return 1.0 + mode.day_depth * math.sin(2 * math.pi * hours / DAY_PERIOD_H + mode.day_phase)


def _rng(params: SyntheticParams, number: int, component: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([params.seed, _SEGMENT, number, component]))


def modes_xy(params: SyntheticParams, number: int, hours: float) -> np.ndarray:
    """Sum of all structural modes, shape (2, n)."""
    n, ts = params.n_samples, params.ts_s
    rng = _rng(params, number, _MODES)
    out = np.zeros((2, n))
    for mode in MODES:
        a = resonator(mode.f_hz * params.mode_scale, mode.zeta, ts)
        k = day_factor(mode, hours)
        rows = 1 if mode.shared else 2
        y = ar2_stationary(a, rng.standard_normal((rows, n)), rng)
        out[0] += k * mode.amp_x * y[0]
        out[1] += k * mode.amp_y * y[-1]
    return out


def drift_xy(params: SyntheticParams, number: int) -> np.ndarray:
    """Sub-Hz drift per axis, shape (2, n)."""
    ts = params.ts_s
    p1 = math.exp(-2 * math.pi * DRIFT.corner_hz * ts)
    p2 = math.exp(-2 * math.pi * DRIFT.rolloff_hz * ts)
    a = np.array([1.0, -(p1 + p2), p1 * p2])
    rng = _rng(params, number, _DRIFT)
    y = ar2_stationary(a, rng.standard_normal((2, params.n_samples)), rng)
    return y * np.asarray(DRIFT.rms_um)[:, None]


def novel_line_xy(params: SyntheticParams, number: int, other_rms: np.ndarray) -> np.ndarray:
    """The narrow-band line, scaled to a drawn fraction of ``other_rms`` per axis."""
    rng = _rng(params, number, _LINE)
    a = resonator(params.novel_line_hz, NOVEL_LINE.zeta, params.ts_s)
    w = ar2_stationary(a, rng.standard_normal((1, params.n_samples)), rng)[0]
    w /= np.std(w)
    ratio = np.array([rng.uniform(*NOVEL_LINE.ratio_x), rng.uniform(*NOVEL_LINE.ratio_y)])
    line = (ratio * other_rms)[:, None] * w[None, :]
    if params.novel_line_onset_s is not None:
        line *= onset_envelope(params.n_samples, params.ts_s, params.novel_line_onset_s)[None, :]
    return line


#: rise time (s) of a line that starts mid-minute (raised cosine: a gantry accelerating)
ONSET_RISE_S = 0.05


def onset_envelope(n: int, ts: float, onset_s: float) -> np.ndarray:
    """0 before ``onset_s``, a raised-cosine rise over :data:`ONSET_RISE_S`, then 1."""
    t = np.arange(n) * ts - onset_s
    ramp = np.clip(t / ONSET_RISE_S, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * ramp)


def outliers_xy(params: SyntheticParams, number: int, axis_rms: np.ndarray) -> np.ndarray:
    """Outlier bumps (zero in most segments), shape (2, n)."""
    n, ts = params.n_samples, params.ts_s
    rng = _rng(params, number, _OUTLIER)
    out = np.zeros((2, n))
    if rng.random() >= OUTLIERS.probability:
        return out
    for _ in range(int(rng.integers(1, OUTLIERS.max_count + 1))):
        width = max(3, int(round(rng.uniform(*OUTLIERS.duration_ms) / 1000 / ts)))
        start = int(rng.integers(0, max(1, n - width)))
        peak = rng.uniform(*OUTLIERS.amplitude_rms) * axis_rms
        weights = np.array([1.0, rng.uniform(0.2, 1.0)])[rng.permutation(2)]
        signs = rng.choice([-1.0, 1.0], size=2)
        bump = signal.windows.hann(width)
        stop = min(n, start + width)
        out[:, start:stop] += (signs * weights * peak)[:, None] * bump[None, : stop - start]
    return out


#: order of the Butterworth low-pass of :func:`band_limit` (applied forward and backward: twice that)
BANDLIMIT_ORDER = 8


def band_limit(xy: np.ndarray, fraction: float) -> np.ndarray:
    """``xy`` low-passed to ``fraction`` of Nyquist, zero phase (``sosfiltfilt``, order 2 x
    :data:`BANDLIMIT_ORDER`): the real recordings' class (almost no power above a quarter of
    Nyquist; issue 18). Power at 1.5 x the cut-off drops by ~1e-11 of the pass band."""
    sos = signal.butter(BANDLIMIT_ORDER, float(fraction), output="sos")
    return signal.sosfiltfilt(sos, xy, axis=-1)


# ---------------------------------------------------------------------------- segments


def generate_segment(params: SyntheticParams, number: int, train_segment: int = 0) -> Segment:
    """Segment ``number`` alone: a pure function of ``(seed, number)`` and the training choice."""
    params.validate(train_segment)
    if not 0 <= number < params.n_segments:
        raise ConfigError(f"segment number {number} out of range [0, {params.n_segments - 1}]")
    minutes = start_minutes(params)
    hours = float(minutes[number]) / 60.0
    xy = modes_xy(params, number, hours) + drift_xy(params, number)
    noise = _rng(params, number, _NOISE).standard_normal((2, params.n_samples))
    xy += params.sensor_noise * np.asarray(SENSOR_NOISE_UM)[:, None] * noise
    other_rms = np.std(xy, axis=1)
    flagged = number in set(params.novel_line_segments)
    if flagged:
        xy += novel_line_xy(params, number, other_rms)
    bumps = outliers_xy(params, number, other_rms)
    if number != train_segment:
        xy += bumps
    if params.bandlimit is not None and params.bandlimit < 1:
        xy = band_limit(xy, params.bandlimit)
    xy = params.scale * xy + np.asarray(params.offset, dtype=float)[:, None]
    return Segment(
        segment_id=f"seg{number:03d}",
        xy=xy,
        ts=params.ts_s,
        start_time=start_times(params)[number],
        role="train" if number == train_segment else "test",
        source="synthetic",
        provenance=f"{GENERATOR} v{GENERATOR_VERSION} (synthetic PHELIX twin), seed={params.seed}, segment={number}",
        units=params.units,
        novel_line_hz=float(params.novel_line_hz) if flagged else float("nan"),
        extra={"outliers": bool(bumps.any()) and number != train_segment},
    )


def generate_all(params: SyntheticParams, train_segment: int = 0) -> Iterator[Segment]:
    """All segments in time order (one at a time, so memory stays at one segment)."""
    params.validate(train_segment)
    for number in range(params.n_segments):
        yield generate_segment(params, number, train_segment)
