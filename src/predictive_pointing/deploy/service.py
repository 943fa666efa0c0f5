"""The real-time loop: one bundle, one ZeroMQ REP socket, one sensor frame in, one command out.

``serve(bundle, endpoint)`` binds ``endpoint`` (``tcp://127.0.0.1:PORT`` or ``ipc://PATH``;
other hosts are refused unless ``allow_remote``), then per request: parse the frame
(:mod:`.frame`), advance the controller (:mod:`.runtime`) by one sample (or by the skipped
ones first, as invalid frames, when a sequence number was skipped), reply with the
command, and only then do the controller's idle-time work (the streaming Patch-MLP's deferred
blocks). It logs per frame the latency (receipt to reply) and the compute time (latency +
idle work) and writes them at shutdown (``log``, ``.npz``). SIGINT / SIGTERM end the loop
cleanly within one poll period (100 ms): the socket is closed and the log written.

Invalid frames (flag bit 0 clear, or a NaN / infinite axis): per axis, the last valid value is
held and the controller told which axes are invalid (``runtime.BundleController.step``), so each
kind treats them as the simulation's faulted path does (``controllers.run_faulted``).

A bundle with an ``actuator`` (the mirror's limits) replies with what the mirror is driven with and
sets :data:`~.frame.SATURATED` in the status where a limit acted (``runtime.MirrorLimits``); the
stroke's ``start`` centre is the frame that starts the series (always a valid one).
"""

from __future__ import annotations

import json
import logging
import math
import signal
import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from . import frame
from .runtime import load_controller

log = logging.getLogger(__name__)

POLL_MS = 100
#: the validity of a skipped sequence number (a frame that never came)
NONE_VALID = (False, False)


def check_endpoint(endpoint: str, allow_remote: bool = False) -> str:
    """Refuse anything but a loopback TCP address or an ``ipc://`` path (unless ``allow_remote``)."""
    if endpoint.startswith("ipc://"):
        return endpoint
    if endpoint.startswith("tcp://"):
        host = endpoint[6:].rsplit(":", 1)[0]
        if allow_remote or host in ("127.0.0.1", "localhost", "[::1]"):
            return endpoint
        raise ConfigError(f"serve --endpoint {endpoint}: only tcp://127.0.0.1:PORT or ipc:// (or --allow-remote)")
    raise ConfigError(f"serve --endpoint {endpoint!r}: expected tcp://HOST:PORT or ipc://PATH")


class FrameLog:
    """Per-frame timings of the current series (since the last reset), preallocated and growing."""

    def __init__(self, ts: float):
        self.ts = ts
        self.clear()

    def clear(self):
        self.n = 0
        self.latency = np.empty(1 << 16)
        self.compute = np.empty(1 << 16)
        self.skipped = 0
        self.gaps = 0
        self.held = 0
        self.stale = 0

    def add(self, latency: float, compute: float):
        if self.n == self.latency.size:
            self.latency = np.concatenate([self.latency, np.empty(self.n)])
            self.compute = np.concatenate([self.compute, np.empty(self.n)])
        self.latency[self.n] = latency
        self.compute[self.n] = compute
        self.n += 1

    def stats(self) -> dict:
        lat, comp = self.latency[: self.n], self.compute[: self.n]

        def pct(a, q):
            return float(np.percentile(a, q)) if a.size else math.nan

        return {
            "frames": int(self.n), "skipped": int(self.skipped), "gaps": int(self.gaps), "held": int(self.held),
            "stale": int(self.stale), "ts_s": self.ts,
            "latency_p50_s": pct(lat, 50), "latency_p99_s": pct(lat, 99), "latency_p999_s": pct(lat, 99.9),
            "latency_max_s": float(lat.max()) if lat.size else math.nan,
            "compute_p50_s": pct(comp, 50), "compute_p99_s": pct(comp, 99), "compute_p999_s": pct(comp, 99.9),
            "compute_max_s": float(comp.max()) if comp.size else math.nan,
            "compute_over_ts": int(np.sum(comp > self.ts)),
        }

    def save(self, path: str | Path, meta: dict) -> None:
        from ..io import write_npz

        write_npz(path, latency_s=self.latency[: self.n], compute_s=self.compute[: self.n],
                  stats=np.array(json.dumps({**meta, **self.stats()})))


def serve(bundle: str | Path, endpoint: str, log_path: str | Path | None = None, engine: str = "streaming",
          allow_remote: bool = False, max_frames: int | None = None, ready=None, spin: bool = False) -> dict:
    """Run the loop until a signal (or ``max_frames`` frames); returns the last series' statistics.

    ``ready``: called with the bound endpoint once the socket listens (tests, launchers). ``spin``:
    busy-poll the socket instead of sleeping in ``poll`` between frames (a real-time loop on a core
    of its own: no wake-up, caches and clock kept warm; it keeps one core at 100 %).
    """
    import zmq

    check_endpoint(endpoint, allow_remote)
    ctl = load_controller(bundle, engine=engine)
    flog = FrameLog(ctl.ts)
    import gc

    gc.collect()
    gc.freeze()  # the bundle's objects out of the collector's scans: its ~4 ms passes were the p99.9 spikes
    stop = {"flag": False}

    def on_signal(signum, _frame):
        stop["flag"] = True

    import threading

    main_thread = threading.current_thread() is threading.main_thread()
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)} if main_thread else {}
    ctx = zmq.Context()
    sock = ctx.socket(zmq.REP)
    sock.setsockopt(zmq.LINGER, 0)
    sock.bind(endpoint)
    bound = sock.getsockopt_string(zmq.LAST_ENDPOINT)
    poller = zmq.Poller()
    poller.register(sock, zmq.POLLIN)
    log.info("serving %s (%s, %s) on %s", ctl.name, ctl.kind, engine, bound)
    print(f"ready {bound}", flush=True)
    if ready is not None:
        ready(bound)
    clock = time.perf_counter
    unpack, pack = frame.REQUEST.unpack, frame.pack_reply
    size = frame.REQUEST.size
    expected = None  # next sequence number
    last = (math.nan, math.nan)  # last valid sample
    last_u = (math.nan, math.nan)
    total = 0
    try:
        while not stop["flag"]:
            if spin:
                try:
                    msg = sock.recv(zmq.NOBLOCK)
                except zmq.Again:
                    continue
            else:
                if not poller.poll(POLL_MS):
                    continue
                msg = sock.recv()
            t0 = clock()
            if len(msg) != size:
                sock.send(_command(msg, flog, ctl))
                continue
            seq, _t, x, y, flags = unpack(msg)
            status, skipped = 0, 0
            flag = bool(flags & frame.VALID)
            vx, vy = flag and math.isfinite(x), flag and math.isfinite(y)  # per axis, as frames_seen
            valid = vx and vy
            if (flags & frame.RESET or expected is None) and not valid:  # a series starts at a valid sample
                sock.send(pack(seq, math.nan, math.nan, frame.HELD | frame.WARMUP, 0, clock() - t0))
                expected = None
                continue
            if flags & frame.RESET or expected is None:
                ctl.reset()
                flog.clear()
                expected = seq
                last = (x, y)
            if seq < expected:  # duplicate / out of order: answer, change nothing
                flog.stale += 1
                sock.send(pack(seq, last_u[0], last_u[1], frame.STALE, 0, clock() - t0))
                continue
            if seq > expected:  # lost frames: invalid frames, the last valid sample held
                skipped = seq - expected
                status |= frame.GAP
                flog.gaps += 1
                flog.skipped += skipped
                for _ in range(skipped):
                    ctl.step(last[0], last[1], NONE_VALID)
                    ctl.background()
            last = (x if vx else last[0], y if vy else last[1])
            if not valid:
                status |= frame.HELD
                flog.held += 1
            ux, uy, st = ctl.step(last[0], last[1], None if valid else (vx, vy))
            last_u = (ux, uy)
            t1 = clock()
            sock.send(pack(seq, ux, uy, status | st, skipped, t1 - t0))
            ctl.background()
            flog.add(t1 - t0, clock() - t0)
            expected = seq + 1
            total += 1
            if max_frames is not None and total >= max_frames:
                break
    finally:
        sock.close(0)
        ctx.term()
        for s, h in old.items():
            signal.signal(s, h)
        stats = flog.stats()
        if log_path is not None:
            flog.save(log_path, {"controller": ctl.name, "kind": ctl.kind, "engine": engine})
        log.info("stopped after %d frames: %s", total, json.dumps(stats))
    return stats


def _command(msg: bytes, flog: FrameLog, ctl) -> bytes:
    if msg == b"STATS":
        return json.dumps({"controller": ctl.name, **flog.stats()}).encode()
    if msg == b"PING":
        return b"PONG"
    return json.dumps({"error": f"unknown message of {len(msg)} bytes (a frame has {frame.REQUEST.size})"}).encode()
