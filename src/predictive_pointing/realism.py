"""How much of each controller's advantage survives a real loop: the robustness table.

Over a small grid (``realism`` config section): sensing (``downstream`` by default) x
sensor-noise level x mirror-model error, every controller (traditional PID, one predictive
PID per forecaster and the oracle, the config's ``controllers``) is simulated on a few test
segments (evenly spaced in time, the first ``duration_s`` seconds of each) with
:mod:`predictive_pointing.control.downstream`. Forecasters run on what the loop gives them
(``d_hat`` downstream, ``d + noise`` upstream), so they are loaded from ``models/``, not read
from the precomputed ``forecasts/``. A *reference* condition is always added: upstream, no
noise, exact mirror (the paper's setting) on the same samples.

Per condition, controller and axis: RMS of the residual about its mean (samples from the
same ``valid_from`` for every condition of a segment), the RMS reduction vs the
traditional PID **in the same conditions** ``(rms_PID - rms_c) / rms_PID x 100`` (mean and
std over segments), and ``retained_pct``: that reduction as a percentage of the reference
condition's. A loop that is unstable or whose relaxation does not converge is a flagged row
(``status``), never numbers made of NaNs.

Noise levels: a number is the std as a fraction of the training segment's raw RMS (per
axis); ``floor`` is the recording's own white-noise floor (``pid.json`` ``noise_floor``).
Mirror error ``p``: the true mirror's f and zeta are ``(1 + p/100)`` x the model's.

Readback (``realism.readback``, downstream only): ``false`` no position readback (``d_hat = y +
G_model u``), ``true`` the readback of ``control.readback`` (its noise level and dropout), a
number the readback with that noise level (a fraction of the training raw RMS; 0: exact).
``null`` (default): one value, ``control.mirror_readback`` and ``control.readback`` as set.
The column ``readback`` says ``no`` or the readback's noise level.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError, DataError

log = logging.getLogger(__name__)

#: columns of ``tables/realism.csv``
COLUMNS = ["sensing", "noise", "noise_std_x", "noise_std_y", "mirror_error_pct", "readback", "reference", "controller", "axis",
           "rms", "rms_traditional", "reduction_pct", "std_pct", "retained_pct", "n_segments", "iterations", "status"]
AXES = ("x", "y")


@dataclass(frozen=True)
class Condition:
    """One point of the grid."""

    sensing: str
    noise: object  # float fraction of the raw RMS, or "floor"
    mirror_error_pct: float
    reference: bool = False
    readback: object = False  # False: no position readback; a float: the readback's noise level

    @property
    def noise_label(self) -> str:
        return "floor" if self.noise == "floor" else f"{float(self.noise):g}"

    @property
    def readback_label(self) -> str:
        return "no" if self.readback is False else f"{float(self.readback):g}"


def readback_values(realism_cfg: dict, control_cfg: dict | None = None) -> list:
    """``realism.readback`` as a list of ``False`` (none) or readback noise levels (see the module docstring)."""
    rb = (control_cfg or {}).get("readback", {})
    level = float(rb.get("noise", 0.0))
    values = realism_cfg.get("readback")
    if values is None:
        return [level if (control_cfg or {}).get("mirror_readback", False) else False]
    out = []
    for v in values:
        if isinstance(v, bool):
            out.append(level if v else False)
        elif isinstance(v, (int, float)) and np.isfinite(v) and v >= 0:
            out.append(float(v))
        else:
            raise ConfigError(f"realism.readback: expected false, true or a non-negative noise level, got {v!r}")
    unique = {(v is False, v): v for v in out}  # False == 0.0 in Python: keep "none" and "exact" apart
    return list(unique.values())


def conditions(realism_cfg: dict, control_cfg: dict | None = None) -> list[Condition]:
    """The reference (upstream, no noise, exact mirror, no readback) and the grid sensing x readback x
    noise x mirror error (the readback only downstream: upstream the controllers see ``d + n``)."""
    out = [Condition("upstream", 0.0, 0.0, reference=True)]
    readbacks = readback_values(realism_cfg, control_cfg)
    for s in realism_cfg["sensing"]:
        for rb in (readbacks if str(s) == "downstream" else [False]):
            for noise in realism_cfg["noise_levels"]:
                for pct in realism_cfg["mirror_error_pct"]:
                    noise = noise if noise == "floor" else float(noise)
                    out.append(Condition(str(s), noise, float(pct), readback=rb))
    return out


def select_segments(index, n: int) -> list:
    """``n`` test segments evenly spaced in time (rows of the index), in time order."""
    import pandas as pd

    test = index[index["role"] == "test"].copy()
    if test.empty:
        raise DataError("index: no test segments for the realism table")
    test["_t"] = pd.to_datetime(test["start_time"], errors="coerce", utc=True)
    test = test.sort_values("_t", kind="stable")
    pos = np.unique(np.round(np.linspace(0, len(test) - 1, min(int(n), len(test)))).astype(int))
    return [test.iloc[int(p)] for p in pos]


def load_forecasters(cfg: dict, models_dir: str | Path) -> dict:
    """The config's predictors plus the oracle, as :class:`Forecaster` objects (they must run on ``d_hat``).

    Predictors with per-segment models (``patchmlp_retrained``) are left out of the table.
    """
    from .forecast.registry import PREDICTORS, load_forecaster

    names = [p for p in cfg["predictors"] if p in PREDICTORS]
    skipped = [p for p in cfg["predictors"] if p not in PREDICTORS]
    if skipped:
        log.info("realism: leaving out predictors %s (no single model to rerun on d_hat)", ", ".join(skipped))
    names += [] if "oracle" in names else ["oracle"]
    return {name: load_forecaster(name, cfg, models_dir) for name in names}


def _rms(r: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((r - r.mean(axis=-1, keepdims=True)) ** 2, axis=-1))


def condition_loop(base, info: dict, cond: Condition, segment_id: str, n: int, cfg: dict):
    """The :class:`Loop` of one condition (gains tuned for its sensing, noise, true mirror)."""
    from .control.downstream import sensed_loop

    level, floor = (0.0, True) if cond.noise == "floor" else (float(cond.noise), False)
    rel, rb = cfg["control"]["relaxation"], cfg["control"]["readback"]
    return sensed_loop(base, info, segment_id, n, sensing=cond.sensing, level=level, floor=floor,
                       seed=cfg["control"]["noise"]["seed"], f_pct=cond.mirror_error_pct,
                       zeta_pct=cond.mirror_error_pct, tol=rel["tol"], max_iter=rel["max_iter"],
                       servo_gains=cfg["control"]["servo_gains"], readback=cond.readback is not False,
                       readback_level=0.0 if cond.readback is False else float(cond.readback),
                       readback_seed=rb["seed"], dropout_start_s=rb["dropout_start_s"], dropout_s=rb["dropout_s"])


def simulate_condition(xy: np.ndarray, loop, controllers) -> tuple[dict, dict]:
    """``(residuals, status)``: per controller name its residual ``(2, n)`` or a status message.

    Each controller is simulated on its own (with its requirements), so one diverging loop
    flags one row; an unstable traditional PID flags the whole condition.
    """
    from .control.controllers import run_order
    from .control.downstream import LoopDivergence, as_sensed, run_sensed, sense_one

    order = [as_sensed(c, loop) for c in run_order(controllers)]
    by_name = {c.name: c for c in order}
    residuals, status, iterations = {}, {}, {}
    for c in order:
        try:
            if loop.sensing == "upstream":
                res = run_sensed(xy, loop, [c] + [by_name[r] for r in _requirements(c, by_name)])[c.name]
            else:
                res = sense_one(c, xy, loop, by_name)
        except LoopDivergence as exc:
            status[c.name] = f"diverged: {exc}"
            log.warning("%s", exc)
            continue
        residuals[c.name] = res.residual(xy)
        status[c.name] = "ok"
        iterations[c.name] = int(getattr(res, "iterations", 1))
    return residuals, {"status": status, "iterations": iterations}


def _requirements(c, by_name) -> list[str]:
    from .control.downstream import _transitive

    return [r.name for r in _transitive(c, by_name)]


def valid_from_of(loops, controllers, n: int) -> int:
    """First sample every condition's metrics count from: max warm-up + settling of every loop."""
    from .control.controllers import SETTLE_TOL
    from .control.downstream import LoopDivergence, settle_samples

    warm = max([c.warmup for c in controllers] + [0])
    cap = max(n // 10, 1)
    settle = 1
    for loop in loops:
        settle = max(settle, loop.servo.settling_samples(SETTLE_TOL, cap=cap))
        if loop.sensing == "downstream":
            try:
                settle = max(settle, settle_samples(loop, SETTLE_TOL, cap))
            except LoopDivergence:
                pass  # flagged per condition
    lead = max(0, -loops[0].timing.lead)
    return int(warm) + lead + settle


def realism_segment(cfg: dict, seg, info: dict, control_dir: str | Path, forecasters: dict,
                    conds: list[Condition], models_dir: str | Path | None = None) -> list[dict]:
    """Per-segment rows (condition, controller, axis, rms, status) for every condition."""
    from .control.downstream import LoopDivergence, settle_samples
    from .control.registry import Artefacts, build_controllers, load_loop

    dur = cfg["realism"]["duration_s"]
    n = seg.xy.shape[1] if dur is None else min(seg.xy.shape[1], int(round(float(dur) / seg.ts)))
    xy = np.asarray(seg.xy[:, :n], dtype=float)
    base = load_loop(control_dir, seg.ts, cfg)
    warmup = max([f.warmup for f in forecasters.values()] + [0])
    art = Artefacts(control_dir=Path(control_dir), models_dir=Path(models_dir) if models_dir else None,
                    forecasts=forecasters, warmup=warmup, segment_id=seg.segment_id)
    only = cfg["realism"]["controllers"]
    controllers = build_controllers(cfg if only is None else {**cfg, "controllers": list(only)}, art, base)
    loops = [condition_loop(base, info, c, seg.segment_id, n, cfg) for c in conds]
    valid_from = valid_from_of(loops, controllers, n)
    if valid_from >= n - 100:
        raise ConfigError(f"realism.duration_s={dur}: {n} samples leave none after valid_from={valid_from} "
                          f"(warm-up {warmup} + settling)")
    rows = []
    for cond, loop in zip(conds, loops):
        t0 = time.perf_counter()
        std = np.zeros(2) if loop.noise is None else np.std(loop.noise, axis=1)
        head = {"segment_id": seg.segment_id, "sensing": cond.sensing, "noise": cond.noise_label,
                "noise_std_x": float(std[0]), "noise_std_y": float(std[1]),
                "mirror_error_pct": cond.mirror_error_pct, "readback": cond.readback_label, "reference": cond.reference}
        try:
            if cond.sensing == "downstream":
                settle_samples(loop, 1e-3, n)  # raises if the traditional PID is unstable downstream
            residuals, meta = simulate_condition(xy, loop, controllers)
        except LoopDivergence as exc:
            log.warning("segment %s %s: %s", seg.segment_id, cond, exc)
            for c in controllers:
                for axis in AXES:
                    rows.append({**head, "controller": c.name, "axis": axis, "rms": float("nan"),
                                 "iterations": 0, "status": f"unstable: {exc}"})
            continue
        for c in controllers:
            ok = c.name in residuals
            rms = _rms(residuals[c.name][:, valid_from:]) if ok else [float("nan")] * 2
            for i, axis in enumerate(AXES):
                rows.append({**head, "controller": c.name, "axis": axis, "rms": float(rms[i]),
                             "iterations": meta["iterations"].get(c.name, 0), "status": meta["status"][c.name]})
        log.info("segment %s, %s noise %s, mirror %+g %%, readback %s: %.1f s (relaxation runs %s)", seg.segment_id,
                 cond.sensing, cond.noise_label, cond.mirror_error_pct, cond.readback_label, time.perf_counter() - t0,
                 ", ".join(f"{k} {v}" for k, v in meta["iterations"].items()))
    return rows


def summarise(rows):
    """``tables/realism.csv`` from the per-segment rows (see the module docstring)."""
    import pandas as pd

    seg = pd.DataFrame(rows)
    if "readback" not in seg:
        seg["readback"] = "no"
    keys = ["sensing", "noise", "mirror_error_pct", "readback", "reference"]
    trad = seg[seg["controller"] == "traditional"][["segment_id", *keys, "axis", "rms", "status"]]
    trad = trad.rename(columns={"rms": "rms_traditional", "status": "status_traditional"})
    seg = seg.merge(trad, on=["segment_id", *keys, "axis"], how="left")
    ok = (seg["status"] == "ok") & (seg["status_traditional"] == "ok")
    seg["reduction_pct"] = np.where(ok, (seg["rms_traditional"] - seg["rms"]) / seg["rms_traditional"] * 100.0, np.nan)
    group = keys + ["controller", "axis"]
    out = []
    for key, g in seg.groupby(group, sort=False, dropna=False):
        good = g[(g["status"] == "ok") & (g["status_traditional"] == "ok")]
        bad = g[~g.index.isin(good.index)]
        row = dict(zip(group, key))
        row.update(noise_std_x=float(g["noise_std_x"].mean()), noise_std_y=float(g["noise_std_y"].mean()),
                   n_segments=int(len(good)), iterations=int(g["iterations"].max()))
        if len(bad):
            row.update(status=str(bad["status"].iloc[0] if bad["status"].iloc[0] != "ok"
                                  else "traditional " + str(bad["status_traditional"].iloc[0])))
        else:
            row.update(status="ok")
        if len(good):
            row.update(rms=float(good["rms"].mean()), rms_traditional=float(good["rms_traditional"].mean()),
                       reduction_pct=float(good["reduction_pct"].mean()),
                       std_pct=float(good["reduction_pct"].std(ddof=1)) if len(good) > 1 else 0.0)
        out.append(row)
    table = pd.DataFrame(out)
    ref = table[table["reference"]].set_index(["controller", "axis"])["reduction_pct"]
    idx = list(zip(table["controller"], table["axis"]))
    base = np.array([ref.get(i, np.nan) for i in idx], dtype=float)
    red = table["reduction_pct"].to_numpy(dtype=float) if "reduction_pct" in table else np.full(len(table), np.nan)
    table["retained_pct"] = np.where(base > 0, red / np.where(base > 0, base, 1.0) * 100.0, np.nan)
    for c in COLUMNS:
        if c not in table:
            table[c] = np.nan
    return table[COLUMNS]


def realism_table(cfg: dict, index: str | Path, control_dir: str | Path, models_dir: str | Path):
    """Simulate the grid on the selected segments; ``(table, per-segment rows frame, synthetic)``."""
    import pandas as pd

    from .control.registry import read_pid_info
    from .data.segments import read_index, read_segment

    idx = read_index(index)
    info = read_pid_info(Path(control_dir) / "pid.json")
    for key in ("by_sensing", "noise_floor", "raw_rms"):
        if key not in info:
            raise DataError(f"{Path(control_dir) / 'pid.json'}: lacks {key!r} (rerun the tune stage)")
    forecasters = load_forecasters(cfg, models_dir)
    conds = conditions(cfg["realism"], cfg["control"])
    rows = []
    for r in select_segments(idx, cfg["realism"]["segments"]):
        seg = read_segment(r["path"], r)
        t0 = time.perf_counter()
        rows += realism_segment(cfg, seg, info, control_dir, forecasters, conds, models_dir)
        log.info("segment %s: %d conditions in %.1f s", seg.segment_id, len(conds), time.perf_counter() - t0)
    synthetic = bool((idx["source"].astype(str) == "synthetic").any())
    return summarise(rows), pd.DataFrame(rows), synthetic
