"""A recorded segment through a running service, compared with the simulation of the same segment.

:func:`replay` sends every sample of ``xy (2, n)`` as one frame (:mod:`.frame`), paced at ``Ts``
(``pace="ts"``: frame ``k`` leaves at ``t0 + k Ts``, busy-waiting the last 0.2 ms) or as fast
as the service answers (``pace="asap"``), and measures each round trip. With ``expected`` (the
simulation's commands) it reports the largest difference. :func:`simulated_commands` is that
simulation: ``control.controllers.simulate_controllers`` on the segment with the tuned loop and
the forecasters run live on it in float64 (the workflow's ``forecasts/<id>.npz`` are float32).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DataError
from . import frame


def simulated_commands(cfg: dict, results_dir: str | Path, segment: str, controller: str, actuator_centre=None):
    """``(xy, ts, command (2, n))`` of ``controller`` on ``segment`` by the package's simulation; ``actuator_centre``:
    see :func:`simulate_signal` (a bundle's fixed centre, :func:`bundle_centre`)."""
    from ..data.segments import read_index, read_segment

    results_dir = Path(results_dir)
    idx = read_index(results_dir / "data" / "index.csv")
    rows = idx[idx["segment_id"] == str(segment)]
    if rows.empty:
        raise DataError(f"{results_dir}/data/index.csv: no segment {segment!r}")
    seg = read_segment(rows.iloc[0]["path"], rows.iloc[0])
    return seg.xy, seg.ts, simulate_signal(cfg, results_dir, seg.xy, seg.ts, controller, seg.segment_id,
                                           actuator_centre=actuator_centre)


def simulate_signal(cfg: dict, results_dir: str | Path, xy: np.ndarray, ts: float, controller: str,
                    segment_id: str | None = None, valid: np.ndarray | None = None, actuator_centre=None,
                    result: bool = False):
    """The command ``(2, n)`` of ``controller`` on any signal ``xy`` by ``simulate_controllers`` with the
    results folder's tuned loop and models (forecasters live, float64 where they are); ``valid (2, n)``:
    the camera's flag (``Loop.valid``: the simulation's faulted path, invalid frames held).

    With ``actuator.enabled`` the loop carries the config's actuator, centred as the simulation centres
    it (``actuator.centre``) unless ``actuator_centre (2,)`` states the centre (a bundle's ``fixed``
    one, :func:`bundle_centre`). ``result``: the whole ``controllers.Result`` (its
    ``extra['saturated']``) instead of the command."""
    from dataclasses import replace

    from ..control.controllers import simulate_controllers
    from ..control.downstream import configure_loop
    from ..control.registry import Artefacts, build_controllers, load_loop, read_pid_info
    from ..forecast.registry import load_forecaster

    results_dir = Path(results_dir)
    xy = np.asarray(xy, dtype=float)
    control_dir = results_dir / "control"
    loop = load_loop(control_dir, ts, cfg)
    loop = configure_loop(loop, cfg, read_pid_info(control_dir / "pid.json"), segment_id or "replay", xy.shape[1])
    if valid is not None:
        loop = replace(loop, valid=np.asarray(valid, dtype=bool))
    if actuator_centre is not None and loop.actuator is not None:
        loop = replace(loop, actuator=replace(loop.actuator, centre=np.asarray(actuator_centre, dtype=float)))
    names = list(dict.fromkeys(list(cfg["predictors"]) + ["oracle"]))
    forecasters = {n: load_forecaster(n, cfg, results_dir / "models", device="cpu", segment_id=segment_id)
                   for n in names}
    warmup = max(f.warmup for f in forecasters.values())
    preds = {controller: forecasters[controller]} if controller in forecasters else {}
    extra = [] if controller in forecasters or controller == "traditional" else [controller]
    art = Artefacts(control_dir=control_dir, models_dir=results_dir / "models", forecasts=preds, warmup=warmup,
                    segment_id=segment_id)
    ctls = build_controllers({**cfg, "controllers": extra}, art, loop)
    needed = [r for c in ctls for r in getattr(c, "requires", ()) if r not in {x.name for x in ctls}]
    if needed:  # a supervisor's candidates run before it
        ctls = build_controllers({**cfg, "controllers": list(dict.fromkeys(needed + extra))}, art, loop)
    sim = simulate_controllers(xy, loop, ctls)
    if controller not in sim.results:
        raise ConfigError(f"replay --controller {controller!r}: not simulated (have {', '.join(sim.results)})")
    return sim.results[controller] if result else sim.results[controller].command


def bundle_centre(bundle: str | Path):
    """The stroke's centre a bundle states (``actuator.centre.mode: fixed``), or None (none, or ``start``: the
    simulation's own centring then gives the bundle's)."""
    from .manifest import read_bundle

    m, _ = read_bundle(bundle, check_files=False)
    c = (m.get("actuator") or {}).get("centre") or {}
    return c.get("value") if c.get("mode") == "fixed" else None


def _pct(a, q):
    return float(np.percentile(a, q)) if len(a) else math.nan


def replay(endpoint: str, xy: np.ndarray, ts: float, expected: np.ndarray | None = None, pace: str = "ts",
           skip: tuple[int, ...] = (), timeout_s: float = 5.0, valid: np.ndarray | None = None) -> dict:
    """Stream ``xy (2, n)`` through the service at ``endpoint``; returns the report (and ``commands``).

    ``skip``: sample numbers not sent (to test the service's gap handling); ``valid (n,)`` or ``(2, n)``:
    the frames' valid flag (a frame is flagged invalid where either axis is; NaN marks one axis).
    Frame 0 carries RESET.
    """
    import zmq

    if pace not in ("ts", "asap"):
        raise ConfigError(f"replay --pace: expected ts or asap, got {pace!r}")
    xy = np.asarray(xy, dtype=float)
    n = xy.shape[1]
    ctx = zmq.Context()
    sock = ctx.socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, int(timeout_s * 1000))
    sock.connect(endpoint)
    cmd = np.full((2, n), np.nan)
    rtt = np.full(n, np.nan)
    lat = np.full(n, np.nan)
    status = np.zeros(n, dtype=np.int64)
    skipped_seen = 0
    lost = 0
    xs, ys = xy[0].tolist(), xy[1].tolist()
    skip = set(int(s) for s in skip)
    flags = [True] * n if valid is None else np.atleast_2d(np.asarray(valid, dtype=bool)).all(axis=0).tolist()
    pack, unpack = frame.pack_request, frame.REPLY.unpack
    clock = time.perf_counter
    try:
        t_start = clock()
        for k in range(n):
            if k in skip:
                continue
            if pace == "ts":
                due = t_start + k * ts
                while True:
                    left = due - clock()
                    if left <= 0:
                        break
                    if left > 2e-4:
                        time.sleep(left - 2e-4)
            t0 = clock()
            sock.send(pack(k, k * ts, xs[k], ys[k], flags[k], reset=(k == 0)))
            try:
                rep = sock.recv()
            except zmq.Again:
                raise DataError(f"replay: no answer from {endpoint} for frame {k} within {timeout_s} s") from None
            rtt[k] = clock() - t0
            seq, ux, uy, st, skipped, latency = unpack(rep)
            if seq != k:
                lost += 1
            cmd[0, k], cmd[1, k], status[k], lat[k] = ux, uy, st, latency
            skipped_seen += skipped
        sock.send(b"STATS")
        service = json.loads(sock.recv())
    finally:
        sock.close(0)
        ctx.term()
    sent = np.isfinite(rtt)
    r = rtt[sent]
    report = {
        "endpoint": endpoint, "frames_sent": int(sent.sum()), "samples": int(n), "ts_s": float(ts), "pace": pace,
        "replies_out_of_order": int(lost), "skipped_reported": int(skipped_seen),
        "rtt_p50_s": _pct(r, 50), "rtt_p99_s": _pct(r, 99), "rtt_p999_s": _pct(r, 99.9),
        "rtt_max_s": float(r.max()) if r.size else math.nan, "rtt_over_ts": int(np.sum(r > ts)),
        "service": service,
    }
    if expected is not None:
        exp = np.asarray(expected, dtype=float)
        d = np.abs(cmd[:, sent] - exp[:, sent])
        scale = np.abs(exp[:, sent]).max(axis=1)
        report.update(max_abs_diff=float(d.max()), max_rel_diff=float(np.max(d.max(axis=1) / scale)),
                      first_diff_over_1e9=int(np.argmax(d.max(axis=0) > 1e-9)) if np.any(d > 1e-9) else -1)
    report["commands"] = cmd
    report["status"] = status
    return report


def start_service(bundle: str | Path, endpoint: str = "tcp://127.0.0.1:*", engine: str = "streaming",
                  log: str | Path | None = None, timeout_s: float = 120.0, spin: bool = False):
    """``(process, bound endpoint)``: ``predictive-pointing serve`` in a subprocess, once it listens
    (``spin``: ``serve --spin``)."""
    import os
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "predictive_pointing.cli", "serve", str(bundle), "--endpoint", endpoint,
           "--engine", engine]
    if log is not None:
        cmd += ["--log", str(log)]
    if spin:
        cmd.append("--spin")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    line = p.stdout.readline()
    if not line.startswith("ready "):
        p.kill()
        raise DataError(f"serve {bundle}: did not start ({line.strip()} {p.stderr.read()[-2000:]})")
    return p, line.split()[1]


def stop_service(p, timeout_s: float = 30.0) -> int:
    """SIGTERM, then the exit status (0: clean shutdown)."""
    import signal

    p.send_signal(signal.SIGTERM)
    return p.wait(timeout=timeout_s)


def round_trip(bundle: str | Path, xy: np.ndarray, ts: float, expected: np.ndarray | None = None,
               pace: str = "ts", engine: str = "streaming", endpoint: str = "tcp://127.0.0.1:*",
               valid: np.ndarray | None = None, spin: bool = False) -> dict:
    """Start a service on ``bundle``, replay ``xy`` through it, stop it; the report without the arrays,
    plus ``exit_status``."""
    p, ep = start_service(bundle, endpoint, engine, spin=spin)
    try:
        rep = replay(ep, xy, ts, expected, pace, valid=valid)
    finally:
        status = stop_service(p)
    rep.pop("commands")
    rep.pop("status")
    rep.update(exit_status=int(status), bundle=str(bundle), engine=engine)
    return rep
