"""One self-contained bundle per configured controller, from a results folder.

``results/<name>/export/<controller>/manifest.json`` (+ model files): everything the
real-time service (or a real-time computer written in C) needs, in standard forms
(:mod:`.manifest`, docs/bench.md). Exported: the traditional PID, one predictive PID per
deployable predictor (``persistence``, ``linear``, ``patchmlp``; the oracle needs the
future), ``feedforward``, ``lqg``, the neural feedforwards and ``patchmlp_control``. Other
configured controllers are reported as skipped with the reason (:data:`NOT_EXPORTED`).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import logging
import subprocess
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DataError
from ..io import write_json, write_npz
from .manifest import FORMAT, MANIFEST, SCHEMA_VERSION, file_entry, validate_manifest
from .runtime import NOT_ACTUATED  # kinds refused with the actuator, and why (one home: the runtime refuses them too)

log = logging.getLogger(__name__)

#: predictors a predictive PID bundle can carry
PREDICTORS = ("persistence", "linear", "patchmlp")
#: the neural feedforwards (control/neural_feedforward.py): a Patch-MLP with output offset L
NEURAL_FF = ("feedforward_neural", "feedforward_neural_robust")
#: configured controllers without a bundle yet, and why
NOT_EXPORTED = {
    "oracle": "needs the future signal",
    "supervised": "the per-sample supervisor covers supervisor.learned: feedforward_adaptive only",
    "lqg_adaptive": "time-varying: control/lqg.py's re-identification has no per-sample form yet",
}


def git_revision(where: Path | None = None) -> str:
    """``git rev-parse HEAD`` of the checkout at ``where`` (cwd), plus ``+dirty``; ``unknown`` outside one."""
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=10)
        if rev.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=where,
                               capture_output=True, text=True, timeout=10)
        return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _filt(b, a, form: str | None = None) -> dict:
    d = {"b": [float(v) for v in np.asarray(b).ravel()], "a": [float(v) for v in np.asarray(a).ravel()]}
    if form:
        d["form"] = form
    return d


def _mat(m) -> list:
    return np.atleast_2d(np.asarray(m, dtype=float)).tolist()


def common_parts(cfg: dict, results_dir: Path, units: str) -> tuple[dict, object]:
    """The manifest fields every bundle of this results folder shares, and the tuned ``Loop``."""
    from scipy.signal import tf2ss

    from .. import __version__
    from ..control.closed_loop import tf_coefficients
    from ..control.pid import pid_coefficients
    from ..control.registry import load_loop, read_pid_info

    control_dir = results_dir / "control"
    info = read_pid_info(control_dir / "pid.json")
    ts = float(info["timing"]["ts"])
    loop = load_loop(control_dir, ts, cfg)
    simulation = simulation_settings(cfg)
    timing = loop.timing
    bu, au = loop.servo._bu, loop.servo._au
    bm, am = loop.servo._bm, loop.servo._am
    A, B, C, D = tf2ss(bu, au)
    bp, ap = pid_coefficients(loop.gains, ts)
    bg, ag = tf_coefficients(loop.mirror)
    cfg_text = json.dumps(cfg, sort_keys=True, default=str)
    sources = {}
    for name in ("control/pid.json", "control/feedforward.npz", "models/linear.npz", "models/patchmlp.pt",
                 "data/index.csv"):
        p = results_dir / name
        if p.is_file():
            sources[name] = file_entry(p, "source")["sha256"]
    for p in sorted((results_dir / "models").glob("*.pt")) + sorted((results_dir / "models").glob("*.npz")):
        sources.setdefault(f"models/{p.name}", file_entry(p, "source")["sha256"])
    training = {}
    training_xy = None
    try:
        from ..data.segments import read_index, read_segment

        row = read_index(results_dir / "data" / "index.csv").query("role == 'train'").iloc[0]
        seg_path = Path(str(row["path"]))
        if (cfg.get("actuator") or {}).get("enabled", False) and seg_path.is_file():
            training_xy = read_segment(seg_path, row).xy
        training = {"segment_id": str(row["segment_id"]), "path": str(seg_path), "start_time": str(row["start_time"]),
                    "source": str(row.get("source", "")), "provenance": str(row.get("provenance", "")),
                    "sha256": file_entry(seg_path, "source")["sha256"] if seg_path.is_file() else None}
    except (OSError, IndexError, KeyError, ValueError):
        pass
    common = {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        "sample_period_s": ts,
        "timing": {
            "delay_ms": timing.delay_ms,
            "model_latency_ms": timing.model_latency_ms,
            "horizon": timing.horizon,
            "lead": timing.lead,
            "delay_samples": timing.delay_samples,
            "latency_samples": timing.latency_samples,
        },
        "axes": [{"name": "x", "unit": units}, {"name": "y", "unit": units}],
        "initial_state": "steady",
        "pid": {
            "kp": loop.gains.kp, "ki": loop.gains.ki, "kd": loop.gains.kd,
            "difference_equation": _filt(bp, ap, "u[k] = b0 e[k] + b1 e[k-1] + b2 e[k-2] - a1 u[k-1] - a2 u[k-2]"),
            "form": "paper eq. (1): u[k] = Kp e[k] + Ki sum_{i<=k} e[i] + Kd (e[k] - e[k-1]) / Ts",
        },
        "mirror_model": {
            "f_hz": float(info["mirror"]["f_hz"]), "zeta": float(info["mirror"]["zeta"]),
            "difference_equation": _filt(bg, ag, "m = G u"),
            "discretisation": "zero-order hold of wn^2 / (s^2 + 2 zeta wn s + wn^2) at sample_period_s",
        },
        "servo": {
            "ref_to_command": _filt(bu, au, "u = C / (1 + C G) ref, direct form II transposed"),
            "ref_to_mirror": _filt(bm, am, "m = C G / (1 + C G) ref"),
            "state_space_ref_to_command": {"A": _mat(A), "B": _mat(B), "C": _mat(C), "D": _mat(D),
                                           "form": "x[k+1] = A x[k] + B ref[k], u[k] = C x[k] + D ref[k] "
                                                   "(scipy.signal.tf2ss of ref_to_command)"},
            "form": "per axis: the PID of 'pid' closed around the mirror model; the service runs ref_to_command",
        },
        "adaptive": None,
        "simulation": simulation,
        "provenance": {
            "git_revision": git_revision(Path(__file__).resolve().parent),
            "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "package_version": __version__,
            "config": json.loads(cfg_text),
            "config_sha256": hashlib.sha256(cfg_text.encode()).hexdigest(),
            "results_dir": str(results_dir),
            "sources": sources,
            "training_segment": training,
        },
    }
    act = actuator_spec(cfg, units, training_xy)
    if act is not None:  # absent: an ideal mirror (bundles without the actuator stay as before 1.2)
        common["actuator"] = act
    return common, loop


def simulation_settings(cfg: dict) -> dict:
    """The simulated plant around the controller, recorded for the bench; refuses what a bundle cannot reproduce.

    Refused (``ConfigError``): ``control.sensing: downstream`` (the loop closes through the sensor
    after the mirror) and a ``control.mirror_error`` (the servo filter would embed the simulated
    true mirror). ``actuator.enabled``: the limits travel in the manifest's ``actuator``
    (:func:`actuator_spec`) and the runtime applies them.
    """
    c = cfg["control"]
    if c.get("sensing", "upstream") != "upstream":
        raise ConfigError("control.sensing: export covers the paper's upstream sensing only (the bundle's "
                          "controllers see d itself); set control.sensing: upstream")
    act = dict(cfg.get("actuator", {}) or {})
    err = c.get("mirror_error", {}) or {}
    if float(err.get("f_pct", 0.0)) != 0.0 or float(err.get("zeta_pct", 0.0)) != 0.0:
        raise ConfigError("control.mirror_error: export takes the controllers as designed (mirror = model); the error "
                          "is a property of the simulated plant: set control.mirror_error f_pct and zeta_pct to 0")
    enabled = bool(act.get("enabled", False))
    out = {"sensing": "upstream", "mirror_error": {"f_pct": 0.0, "zeta_pct": 0.0},
           "noise_level": float((c.get("noise", {}) or {}).get("level", 0.0)),
           "actuator": {"enabled": enabled,
                        "form": "the simulation's limits, applied by the bundle ('actuator', docs/bench.md)" if enabled
                        else "an ideal mirror (no stroke, slew or DAC limit in the simulation)"}}
    for key in ("stroke", "slew_per_ms", "dac_bits", "anti_windup", "centre", "saturation_feedback"):
        if key in act:
            out["actuator"][key] = act[key]
    return out


def actuator_spec(cfg: dict, units: str, training_xy=None) -> dict | None:
    """The manifest's ``actuator`` (schema 1.2): the config's limits in the axes' units, or None (ideal mirror).

    The centre: ``actuator.centre: start`` -> ``mode start``: the runtime centres the stroke on the
    first frame of the series (the service's first valid frame; the simulation's ``seen[:, 0]``,
    the same number). ``mean`` (the segment's mean, which a causal service does not know) ->
    ``mode fixed`` at the training segment's mean (``training_xy``), the alignment recorded with
    the bundle; the simulation of another segment centres on that segment's own mean, so there
    the two agree only where the simulation is given this centre (``Actuator.centre``)."""
    from ..control.actuator import Actuator

    act = Actuator.from_config(cfg)
    if act is None:
        return None
    mode = act.centre_mode
    if mode == "start":
        centre = {"mode": "start", "config": "start",
                  "form": "centre = the series' first frame per axis (the service: its first valid frame)"}
    else:
        if training_xy is None:
            raise ConfigError("actuator.centre: mean needs the training segment (data/index.csv, role train) to state "
                              "the bundle's centre; set actuator.centre: start (the first frame)")
        c = np.nanmean(np.atleast_2d(np.asarray(training_xy, dtype=float)), axis=1)
        centre = {"mode": "fixed", "value": [float(v) for v in c], "config": "mean",
                  "form": "centre = the training segment's mean beam position (the alignment recorded at export); "
                          "the simulation centres each segment on its own mean"}
    return {"stroke": act.stroke, "slew_per_ms": act.slew_per_ms, "dac_bits": int(act.dac_bits),
            "anti_windup": bool(act.anti_windup), "saturation_feedback": bool(act.saturation_feedback),
            "centre": centre, "unit": units,
            "form": "per axis v[k] = slew(Q(clip(u[k], centre - stroke/2, centre + stroke/2))): Q the DAC grid "
                    "lo + i stroke/2^dac_bits (round half to even), slew |v[k] - v[k-1]| <= slew_per_ms 1e3 Ts "
                    "(control/actuator.py Actuator.apply); the PID servos run it inside their loop with the clamping "
                    "anti-windup (simulate_servo); saturated: a stroke or slew limit changed the command"}


def predictor_warmup(cfg: dict, forecasters: dict) -> int:
    """The forecasts' shared warm-up, as the forecast stage writes it (the largest, oracle included)."""
    return max([f.warmup for f in forecasters.values()] + [0])


def _reference(loop, kind: str, warmup: int = 0) -> dict:
    t = loop.timing
    ref = {"type": "delayed", "delay_samples": t.delay_samples,
           "form": "ref[k] = d(k - delay_samples): linear interpolation, d[0] before the first sample"}
    if kind == "forecast":
        ref.update(type="forecast", switch_sample=int(warmup + max(0, -t.lead)), forecast_age=int(t.horizon - t.lead),
                   form="ref[k] = F[k - forecast_age] (the forecast the predictor made after sample k - forecast_age) "
                        "for k >= switch_sample where finite, else the delayed reference")
    return ref


def _write_bundle(folder: Path, manifest: dict) -> Path:
    validate_manifest(manifest, str(folder / MANIFEST))
    write_json(folder / MANIFEST, manifest)
    return folder / MANIFEST


def export_bundles(cfg: dict, results_dir: str | Path, out_dir: str | Path, controllers=None,
                   check_segment: str | None = None, check_windows: int = 1000) -> dict:
    """Write one bundle per controller under ``out_dir``; returns ``{"bundles": {name: dir}, "skipped": {...},
    "onnx_check": {...}}``. ``check_segment``: the recorded segment whose windows check the ONNX
    export (default: the first test segment)."""
    from ..data.segments import read_index, read_segment
    from ..forecast.registry import load_forecaster

    results_dir, out_dir = Path(results_dir), Path(out_dir)
    index = read_index(results_dir / "data" / "index.csv")
    units = str(index.iloc[0].get("units", "") or "px")
    common, loop = common_parts(cfg, results_dir, units)
    models_dir = results_dir / "models"
    forecasters = {name: load_forecaster(name, cfg, models_dir, device="cpu") for name in cfg["predictors"]
                   if name in PREDICTORS or name == "oracle"}
    forecasters.setdefault("oracle", load_forecaster("oracle", cfg, models_dir))
    warmup = predictor_warmup(cfg, forecasters)
    stored = sorted((results_dir / "forecasts").glob("*.npz"))
    if stored:  # what the simulation used (covers predictors without a bundle, e.g. patchmlp_retrained)
        with np.load(stored[0], allow_pickle=False) as z:
            if int(z["warmup"]) != warmup:
                log.warning("%s: warmup %d, the configured predictors give %d; using the stored one",
                            stored[0], int(z["warmup"]), warmup)
                warmup = int(z["warmup"])
    wanted = ["traditional"] + [p for p in cfg["predictors"]] + list(cfg["controllers"])
    if controllers:
        unknown = sorted(set(controllers) - set(wanted))
        if unknown:
            raise ConfigError(f"export --controllers: {', '.join(unknown)} not configured (configured: {', '.join(wanted)})")
        wanted = [c for c in wanted if c in controllers]
    bundles, skipped, checks = {}, {}, {}
    for name in wanted:
        folder = out_dir / name
        if "actuator" in common and name in NOT_ACTUATED:
            why = f"{name} with actuator.enabled: {NOT_ACTUATED[name]}"
            if controllers:  # asked for by name: refused
                raise ConfigError(f"export --controllers {name}: {why}")
            log.warning("export: skipped %s", why)
            skipped[name] = why
            continue
        m = {**common, "controller": name, "files": {}}
        if name == "traditional":
            m.update(kind="pid", reference=_reference(loop, "delayed"),
                     description="traditional PID following the signal seen delay_ms late")
        elif name in PREDICTORS:
            m.update(kind="predictive_pid", reference=_reference(loop, "forecast", warmup),
                     description=f"predictive PID following the {name} forecast")
            m["predictor"] = _predictor_spec(name, forecasters[name], folder, m, index, check_segment, check_windows,
                                             checks)
        elif name == "feedforward":
            from ..control.feedforward import FeedforwardFIR

            ff = FeedforwardFIR.load(results_dir / "control" / "feedforward.npz")
            if ff.L != loop.timing.latency_samples:
                raise ConfigError(f"{results_dir}/control/feedforward.npz: L={ff.L}, the timing needs {loop.timing.latency_samples}")
            m.update(kind="feedforward", reference={"type": "none"},
                     description="control-aware linear feedforward: FIR command straight to the mirror, no PID",
                     fir={"taps": ff.h.tolist(), "dead_time_samples": int(ff.L), "mirror_model": _model_mirror(loop),
                          "form": "u[k] = sum_j taps[j] d[k - dead_time_samples - j], d[0] before the first sample; "
                                  "invalid frames bridged with mirror_model applied to the command (docs/bench.md)"})
            for key in ("pid", "servo"):
                m.pop(key, None)
        elif name == "feedforward_adaptive" or (name == "supervised" and cfg["supervisor"]["learned"] == "feedforward_adaptive"):
            from ..control.feedforward import FeedforwardFIR

            ff = FeedforwardFIR.load(results_dir / "control" / "feedforward.npz")
            m["fir"] = {"taps": ff.h.tolist(), "dead_time_samples": int(ff.L),
                        "form": "the offline FIR: u_static[k] = sum_j taps[j] d[k - dead_time_samples - j]"}
            m["adaptive"] = {"feedforward": _adaptive_feedforward_spec(cfg, loop)}
            if name == "feedforward_adaptive":
                m.update(kind="feedforward_adaptive", reference={"type": "none"},
                         description="control-aware FIR feedforward adapted online (safe block refits, "
                                     "control/adaptive.py): a command straight to the mirror, no PID")
                for key in ("pid", "servo"):
                    m.pop(key, None)
            else:
                m.update(kind="supervised", reference=_reference(loop, "delayed"),
                         description="supervisor: the traditional PID (pid, servo, reference) in shadow vs the "
                                     "adaptive feedforward (fir, adaptive.feedforward), switched per axis")
                m["adaptive"]["supervisor"] = _supervisor_spec(cfg, loop)
        elif name == "linear_adaptive":
            from ..forecast.linear import LinearForecaster

            base = LinearForecaster.load(models_dir / "linear.npz")
            if base.horizon != loop.timing.horizon:
                raise ConfigError(f"{models_dir / 'linear.npz'}: horizon {base.horizon}, the loop's is {loop.timing.horizon}")
            if loop.timing.lead != 0:
                raise ConfigError(f"control.lead {loop.timing.lead}: the linear_adaptive bundle runs with lead 0 "
                                  "(its forecast of d[k] is evaluated at k)")
            m.update(kind="linear_adaptive", reference=_reference(loop, "forecast", max(warmup, base.warmup)),
                     description="predictive PID following the linear predictor whose leading lags adapt online "
                                 "(safe block refits, control/adaptive.py)")
            m["predictor"] = _predictor_spec("linear", base, folder, m, index, check_segment, check_windows, checks)
            m["adaptive"] = {"linear": _adaptive_linear_spec(cfg, base)}
        elif name == "patchmlp_control":  # the predictive PID fed by the control-aware forecaster, its own warm-up
            from ..forecast.patchmlp_forecaster import PatchMLPForecaster

            f = PatchMLPForecaster.from_checkpoint(models_dir / "patchmlp_control.pt", horizon=loop.timing.horizon)
            m.update(kind="predictive_pid", reference=_reference(loop, "forecast", f.warmup),
                     description="predictive PID following the Patch-MLP fine-tuned on the closed-loop residual")
            m["predictor"] = _predictor_spec("patchmlp", f, folder, m, index, check_segment, check_windows, checks,
                                             files_as=name)
        elif name in NEURAL_FF:
            from ..control.neural_feedforward import NeuralFeedforwardModel

            net = NeuralFeedforwardModel.load(results_dir / "models" / f"{name}.pt")
            if net.L != loop.timing.latency_samples:
                raise ConfigError(f"{results_dir}/models/{name}.pt: L={net.L}, the timing needs {loop.timing.latency_samples}")
            m.update(kind="neural_feedforward", reference={"type": "none"},
                     description="neural feedforward: the Patch-MLP command from the window ending at k - L, trained "
                                 "through the mirror; the linear warm-start FIR before the first full window",
                     fir={"taps": net.warm_h.tolist(), "dead_time_samples": int(net.L),
                          "form": "before predictor.window - 1 + L: u[k] = sum_j taps[j] d[k - L - j]"})
            m["predictor"] = _network_spec(name, net.model, net.scaler, folder, m, index, check_segment,
                                           check_windows, checks)
            m["predictor"]["form"] = ("u[k] = network(window = d[k - L - window + 1 .. k - L]) for k >= window - 1 + L "
                                      "(the streaming form: push(d[k]) returns u[k + L])")
            for key in ("pid", "servo"):
                m.pop(key, None)
        elif name == "lqg":
            m.update(kind="lqg", reference={"type": "none"}, lqg=_lqg_spec(cfg, results_dir, loop),
                     description="steady-state LQG on the identified vibration modes: a command straight to the mirror")
            for key in ("pid", "servo"):
                m.pop(key, None)
        else:
            skipped[name] = NOT_EXPORTED.get(name, "no bundle form for this controller yet")
            continue
        bundles[name] = str(_write_bundle(folder, m).parent)
        log.info("bundle %s -> %s", name, folder)
    return {"bundles": bundles, "skipped": skipped, "onnx_check": checks, "warmup": warmup}


def _network_spec(name, model, scaler, folder: Path, manifest: dict, index, check_segment, check_windows,
                  checks) -> dict:
    """A Patch-MLP network as ONNX (scaler folded in) + state_dict, checked on real windows."""
    import torch

    from ..data.segments import read_segment
    from .onnx_export import check_onnx, export_patchmlp_onnx, real_windows

    model = model.cpu().eval()
    state = {k: v.detach().cpu().numpy() for k, v in model.state_dict().items()}
    write_npz(folder / f"{name}_weights.npz", **state)
    export_patchmlp_onnx(model, scaler, folder / f"{name}.onnx")
    rows = index[index["role"] == "test"] if (index["role"] == "test").any() else index
    if check_segment is not None:
        rows = index[index["segment_id"] == str(check_segment)]
        if rows.empty:
            raise DataError(f"export --check-segment: no segment {check_segment!r} in the index")
    row = rows.iloc[0]
    seg = read_segment(row["path"], row)
    torch.set_num_threads(1)
    check = check_onnx(folder / f"{name}.onnx", model, scaler, real_windows(seg.xy, model.cfg.window, check_windows))
    check["segment"] = str(row["segment_id"])
    checks[name] = check
    manifest["files"][f"{name}.onnx"] = file_entry(folder / f"{name}.onnx", f"{name}, scaler folded in (ONNX)")
    manifest["files"][f"{name}_weights.npz"] = file_entry(folder / f"{name}_weights.npz",
                                                          f"{name} state_dict (streaming form)")
    return {"type": "patchmlp", "horizon": int(model.cfg.horizon), "window": int(model.cfg.window),
            "model_config": model.cfg.to_dict(), "scaler": scaler.to_dict(), "onnx": f"{name}.onnx",
            "weights": f"{name}_weights.npz", "dtype": "float32", "onnx_check": check}


def _num(v) -> float | None:
    """A float for JSON: ``None`` for infinity (the manifest's convention)."""
    v = float(v)
    return None if np.isinf(v) else v


def _model_mirror(loop) -> dict:
    from ..control.closed_loop import tf_coefficients

    return _filt(*tf_coefficients(loop.mirror_model), "m = G_model u: the mirror model the controller was designed with")


def _adaptive_feedforward_spec(cfg: dict, loop) -> dict:
    """``adaptive.feedforward``: the settings of ``control/adaptive.py``'s safe block refits, as it runs them."""
    from ..control.adaptive import AdaptiveFeedforward, target_lag

    s = cfg["adaptive"]["feedforward"]
    if s["mode"] != "block":
        raise ConfigError(f"adaptive.feedforward.mode: export covers mode block, got {s['mode']!r}")
    return {"enabled": bool(s["enabled"]), "mode": "block", "memory_ms": float(s["memory_ms"]),
            "block": int(s["block"]), "blend": float(s["blend"]), "prior_samples": _num(s["prior_samples"]),
            "anchor": float(s["anchor"]), "max_condition": _num(s["max_condition"]), "holdout": int(s["holdout"]),
            "trust": _num(s["trust"]), "crossfade": int(s["crossfade"]), "intercept": bool(s["intercept"]),
            "update_lag": int(target_lag(loop) + 1), "mirror_model": _model_mirror(loop),
            "form": "u[k] = u_static[k] + psi[k] . theta, psi[k] = [1, d[k - L - j] - d[0]]; every `block` targets "
                    "(from j = L + taps) the safe refit of control/adaptive.py (forgetting exp(-Ts/memory), prior, "
                    "conditioning ridge, hold-out validation, trust region) on rows [1, (G_model d)[j - L - i] - d[0]] "
                    "and targets d[j] - sum_i taps[i] (G_model d)[j - L - i]; in force update_lag samples after its "
                    "last target, crossfaded over `crossfade` samples (control/adaptive_streaming.py)"}


def _adaptive_linear_spec(cfg: dict, base) -> dict:
    """``adaptive.linear``: the settings of ``AdaptiveLinearForecaster``'s safe block refits, as it runs them."""
    from ..control.adaptive import MIRROR_MEMORY

    s = cfg["adaptive"]["linear"]
    if s["mode"] != "block":
        raise ConfigError(f"adaptive.linear.mode: export covers mode block, got {s['mode']!r}")
    first = int(base.order) - 1 + int(base.horizon)
    return {"enabled": bool(s["enabled"]), "mode": "block", "memory_ms": float(s["memory_ms"]),
            "block": int(s["block"]), "blend": float(s["blend"]), "prior_samples": _num(s["prior_samples"]),
            "anchor": float(s["anchor"]), "max_condition": _num(s["max_condition"]), "holdout": int(s["holdout"]),
            "trust": _num(s["trust"]), "crossfade": int(s["crossfade"]), "max_order": int(s["max_order"]),
            "objective": str(s["objective"]), "update_lag": int(base.horizon),
            "invalid_span": first + (MIRROR_MEMORY if s["objective"] == "residual" else 0),
            "form": "F[k] = inverse(zs[k] + psi[k] . theta), psi[k] = [1, z_x[k-h-l], z_y[k-h-l]] (l < min(max_order, "
                    "order)), zs the static forecast (predictor) scaled; every `block` targets (from j = order - 1 + h) "
                    "the safe refit on rows [1, (T z)[j-h-l] per axis] (T = servo.ref_to_mirror; objective forecast: z) "
                    "and targets z[j] - (T zs)[j] (forecast: z[j] - zs[j]); in force for targets from update_lag "
                    "after its last one, crossfaded (control/adaptive_streaming.py)"}


def _supervisor_spec(cfg: dict, loop) -> dict:
    """``adaptive.supervisor``: ``control/supervisor.py``'s settings in samples."""
    from ..control.adaptive import target_lag
    from ..control.registry import FACTORIES, _load_plugins

    _load_plugins()
    sup = FACTORIES["supervised"](cfg, None, loop)
    window, dwell, blend = sup.samples(loop)
    allowed, sat_window = sup.saturation_samples(loop)
    ms = loop.ts * 1e3
    return {"learned": sup.learned, "window": int(window), "dwell": int(dwell), "blend": int(blend),
            "hold": int(sup.hold_samples(loop)), "guard_hold": int(round(sup.guard_hold_ms / ms)),
            "ratio": float(sup.ratio), "peaks": bool(sup.peaks), "guard": _num(sup.guard),
            "guard_window": max(int(round(sup.guard_window_ms / ms)), 2), "decision_lag": int(sup.decision_lag(loop)),
            "guard_lag": int(target_lag(loop)), "mirror_model": _model_mirror(loop),
            "saturation_allowed": int(allowed), "saturation_window": int(sat_window),
            "fault_hold": sup.fault_hold_samples(loop),
            "form": "per axis: residual powers (about the window mean) and peak-to-valley of d - G_model u_c over "
                    "`window`, compared decision_lag samples late with hysteresis `ratio`, `dwell`, `hold`; the guard "
                    "trips to the PID when G_model u_learned at k + 1 leaves the range of d over `guard_window` "
                    "(guard_lag samples late) by more than `guard` stds; u = (1 - a) u_pid + a u_learned, a ramping "
                    "1/blend per sample (control/supervisor_streaming.py)"}


def _lqg_spec(cfg: dict, results_dir: Path, loop) -> dict:
    """Per axis the LQG controller from ``z = d[k - L]`` to ``u`` as SOS and state space (``control/lqg.py``)."""
    from ..control.lqg import design_from_config
    from ..control.registry import Artefacts

    d = design_from_config(cfg, Artefacts(control_dir=results_dir / "control"), loop)
    axes = []
    for ax in d.axes:
        axes.append({"sos": np.asarray(ax.sos).tolist(), "mean": float(ax.model.mean),
                     "state_space": {"A": _mat(ax.Ac), "B": _mat(np.reshape(ax.Bc, (-1, 1))),
                                     "C": _mat(np.reshape(ax.Cc, (1, -1))), "D": _mat(ax.Dc),
                                     "form": "x[k+1] = A x[k] + B e[k], u[k] - mean = C x[k] + D e[k], e = d[k-L] - mean"},
                     "max_pole_radius": float(ax.max_pole_radius),
                     **({"mirror_loop": _mirror_loop(ax)} if (cfg.get("actuator") or {}).get("enabled", False) else {}),
                     "modes": [{"f_hz": float(mo.f_hz), "zeta": float(mo.zeta)} for mo in ax.model.modes]})
    return {"axes": axes, "dead_time_samples": int(d.L),
            "form": "per axis: u[k] = mean + sosfilt(sos, d[k - L] - mean), d[0] before the first sample, "
                    "every section started in the steady state of the first input (sosfilt_zi)"}


def _mirror_loop(ax) -> dict:
    """``lqg.AxisLQG.mirror_loop`` for the bundle: the runtime's form of ``control.lqg.actuated``."""
    km, acl, bm = ax.mirror_loop
    return {"Km": [float(v) for v in np.ravel(km)], "Acl": _mat(acl), "Bm": [float(v) for v in np.ravel(bm)],
            "form": "with the actuator (saturation_feedback): u[k] = u_lti[k] - Km . e, v[k] = the actuator's output, "
                    "e <- Acl e + Bm (w[k] - u[k]), w[k] = v[k] before the slew limit (control/lqg.py actuated)"}


def _predictor_spec(name, f, folder: Path, manifest: dict, index, check_segment, check_windows, checks,
                    files_as: str | None = None) -> dict:
    spec = {"type": name, "horizon": int(f.horizon)}
    if name == "persistence":
        spec["form"] = "F[k] = d[k]"
        spec["dtype"] = "float64"
    elif name == "linear":
        spec.update(order=int(f.order), coef=f.coef.tolist(), scaler=f.scaler.to_dict(), dtype="float64",
                    form="z = (d - lo) / (hi - lo); F_c[k] = inverse(coef[0, c] + sum_l sum_ci coef[1 + 2 l + ci, c] "
                         "z_ci[k - l]), l < order")
    elif name == "patchmlp":
        spec = _network_spec(files_as or name, f.model, f.scaler, folder, manifest, index, check_segment,
                             check_windows, checks)
        spec["form"] = ("F[k] = onnx(window = d[k - window + 1 .. k], raw units, oldest first); the weights file "
                        "holds the PatchMLP state_dict for the exact streaming form")
    return spec
