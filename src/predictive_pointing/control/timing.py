"""The timing model: what each controller may know at sample ``k``.

All numbers are config values; ``ts`` comes from the data.

* Traditional PID: ``ref[k] = d(k Ts - delay)``. The delay (paper: 0.6 ms = 2.46 samples
  at Ts = 0.244 ms) is fractional; :meth:`TimingModel.delayed` implements it exactly by
  linear interpolation between the two neighbouring samples,
  ``d(k - D) = (1 - f) d[k - n0] + f d[k - n0 - 1]`` with ``D = n0 + f``. Before the
  first sample the signal is held at ``d[0]`` (no NaN; the loop starts at rest on ``d[0]``).
* Predictive PID: ``ref[k] = forecast of d[k + lead]``, made from the window that ends at
  sample ``k + lead - horizon``. That window must have been measured and processed in
  time: its end may not be later than ``k - (delay + model_latency) / Ts``, i.e.
  ``horizon - lead >= (delay + model_latency) / Ts``. :meth:`TimingModel.check` refuses
  anything else. (The paper picks the horizon by the stricter integer rule
  ``horizon > ceil((T_model + T_sys) / Ts)``; see :attr:`TimingModel.paper_rule_ok`.)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..config import schema_default
from ..errors import ConfigError, TimingError

# tolerance for comparing sample counts built from ms / s floats
_EPS = 1e-9


@dataclass
class TimingModel:
    """Sample period (s), system delay and model latency (ms), forecast horizon and lead (samples).

    Defaults are the schema's ``control.delay_ms``, ``control.model_latency_ms``,
    ``model.horizon`` and ``control.lead``.
    """

    ts: float
    delay_ms: float = schema_default("control.delay_ms")
    model_latency_ms: float = schema_default("control.model_latency_ms")
    horizon: int = schema_default("model.horizon")
    lead: int = schema_default("control.lead")

    def __post_init__(self):
        self.ts = float(self.ts)
        self.delay_ms = float(self.delay_ms)
        self.model_latency_ms = float(self.model_latency_ms)
        if not (np.isfinite(self.ts) and self.ts > 0):
            raise ConfigError(f"ts: expected a positive sample period in seconds, got {self.ts}")
        if not (np.isfinite(self.delay_ms) and self.delay_ms >= 0):
            raise ConfigError(f"control.delay_ms: expected a non-negative number, got {self.delay_ms}")
        if not (np.isfinite(self.model_latency_ms) and self.model_latency_ms >= 0):
            raise ConfigError(
                f"control.model_latency_ms: expected a non-negative number, got {self.model_latency_ms}"
            )
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ConfigError(f"model.horizon: expected an integer >= 1, got {self.horizon}")
        if int(self.lead) != self.lead:
            raise ConfigError(f"control.lead: expected an integer, got {self.lead}")
        self.horizon = int(self.horizon)
        self.lead = int(self.lead)

    # ---- derived sample counts -------------------------------------------------
    @property
    def delay_samples(self) -> float:
        """System delay in (fractional) samples: ``delay / ts``."""
        return self.delay_ms * 1e-3 / self.ts

    @property
    def total_latency_samples(self) -> float:
        """``(delay + model_latency) / ts`` in (fractional) samples."""
        return (self.delay_ms + self.model_latency_ms) * 1e-3 / self.ts

    @property
    def latency_samples(self) -> int:
        """``ceil((delay + model_latency) / ts)``: the feedforward's dead time ``L``."""
        return int(math.ceil(self.total_latency_samples - _EPS))

    @property
    def paper_rule_ok(self) -> bool:
        """The paper's horizon rule ``horizon > ceil((T_model + T_sys) / Ts)``."""
        return self.horizon > self.latency_samples

    # ---- validation ------------------------------------------------------------
    def check(self) -> "TimingModel":
        """Raise :class:`TimingError` if the predictive reference would see the future."""
        need = self.total_latency_samples
        if self.horizon - self.lead < need - _EPS:
            raise TimingError(
                f"model.horizon={self.horizon} - control.lead={self.lead} = {self.horizon - self.lead} samples "
                f"< (control.delay_ms={self.delay_ms:g} + control.model_latency_ms={self.model_latency_ms:g}) ms "
                f"/ ts={self.ts * 1e3:g} ms = {need:.3f} samples: the forecast window would end after the "
                f"latest available sample"
            )
        return self

    # ---- references ------------------------------------------------------------
    def delayed(self, d: np.ndarray) -> np.ndarray:
        """Traditional PID reference ``d(k Ts - delay)``, exact fractional delay by linear interpolation.

        ``d`` has shape ``(n,)`` or ``(2, n)``; the result has the same shape, is float64 and
        NaN-free (positions before the first sample hold ``d[0]``).
        """
        d = np.asarray(d, dtype=float)
        if d.ndim == 1:
            n = d.shape[0]
            k = np.arange(n, dtype=float)
            return np.interp(k - self.delay_samples, k, d)
        if d.ndim == 2:
            return np.vstack([self.delayed(row) for row in d])
        raise ValueError(f"delayed: expected shape (n,) or (2, n), got {d.shape}")

    def predictive_reference(self, forecast: np.ndarray) -> np.ndarray:
        """Predictive PID reference ``ref[k] = forecast of d[k + lead]``.

        ``forecast[:, k]`` is the forecaster's output for ``d[k]`` (from a window ending at
        ``k - horizon``, the ``Forecaster`` contract), so the reference is that array
        shifted left by ``lead``. The last ``lead`` samples (no forecast in the array) hold
        the last value; leading NaNs (the forecaster's warm-up) are kept for the caller.
        """
        f = np.asarray(forecast, dtype=float)
        if self.lead == 0:
            return f.copy()
        out = np.empty_like(f)
        n = f.shape[-1]
        if self.lead > 0:
            s = min(self.lead, n)
            out[..., : n - s] = f[..., s:]
            out[..., n - s :] = f[..., -1:]
        else:
            s = min(-self.lead, n)
            out[..., s:] = f[..., : n - s]
            out[..., :s] = np.nan
        return out

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(
            delay_samples=self.delay_samples,
            total_latency_samples=self.total_latency_samples,
            latency_samples=self.latency_samples,
            paper_rule_ok=self.paper_rule_ok,
        )
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "TimingModel":
        """From :meth:`to_dict`'s output (e.g. ``pid.json``'s ``timing``); every field is required."""
        missing = [k for k in ("ts", "delay_ms", "model_latency_ms", "horizon", "lead") if k not in d]
        if missing:
            raise ConfigError(f"timing: lacks {', '.join(missing)} (written by an older tune stage? rerun it)")
        return cls(ts=d["ts"], delay_ms=d["delay_ms"], model_latency_ms=d["model_latency_ms"],
                   horizon=d["horizon"], lead=d["lead"])
