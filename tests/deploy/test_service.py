"""The service in a subprocess on a loopback socket: every frame answered, gaps detected, clean stop."""

import numpy as np
import pytest

from predictive_pointing.deploy import frame
from predictive_pointing.deploy.replay import replay, start_service, stop_service
from predictive_pointing.deploy.runtime import load_controller
from predictive_pointing.deploy.service import check_endpoint
from predictive_pointing.errors import ConfigError
from tiny_bundle import TS, build, recorded_xy


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    return build(tmp_path_factory.getbasetemp() / "deploy")


def start(bundle, log=None):
    """``(process, bound endpoint)``: ``predictive-pointing serve`` on a free loopback port."""
    return start_service(bundle, "tcp://127.0.0.1:*", log=log)


def stop(p):
    return stop_service(p)


def test_endpoints():
    assert check_endpoint("tcp://127.0.0.1:5555") and check_endpoint("ipc:///tmp/x")
    with pytest.raises(ConfigError, match="127.0.0.1"):
        check_endpoint("tcp://0.0.0.0:5555")


def test_gap_is_detected_and_time_advances(tiny, tmp_path):
    _, res = tiny
    bundle = res / "export" / "feedforward"
    xy = recorded_xy(res)[:, :400]
    p, ep = start(bundle, log=tmp_path / "log.npz")
    try:
        rep = replay(ep, xy, TS, pace="asap", skip=(100, 101, 102))
    finally:
        assert stop(p) == 0  # clean shutdown on SIGTERM
    assert rep["frames_sent"] == 397 and rep["replies_out_of_order"] == 0
    assert rep["skipped_reported"] == 3 and rep["service"]["gaps"] == 1 and rep["service"]["skipped"] == 3
    assert rep["status"][103] & frame.GAP and not rep["status"][104] & frame.GAP
    valid = np.ones(xy.shape, dtype=bool)
    valid[:, 100:103] = False  # frames that never came are invalid frames (held, bridged by the feedforward)
    want = load_controller(bundle).run(xy, valid)
    sent = np.isfinite(rep["commands"][0])
    np.testing.assert_array_equal(rep["commands"][:, sent], want[:, sent])
    with np.load(tmp_path / "log.npz") as z:
        assert z["compute_s"].shape == (397,) and np.all(z["compute_s"] >= z["latency_s"])


def test_spinning_service_answers_the_same_commands_and_stops_cleanly(tiny):
    _, res = tiny
    bundle = res / "export" / "feedforward"
    xy = recorded_xy(res)[:, :300]
    p, ep = start_service(bundle, "tcp://127.0.0.1:*", spin=True)
    try:
        rep = replay(ep, xy, TS, pace="asap")
    finally:
        assert stop(p) == 0  # the busy loop sees the signal too
    assert rep["frames_sent"] == 300 and rep["replies_out_of_order"] == 0
    np.testing.assert_array_equal(rep["commands"], load_controller(bundle).run(xy))


def test_invalid_frame_is_held_and_stale_frame_changes_nothing(tiny):
    import zmq

    _, res = tiny
    p, ep = start(res / "export" / "traditional")
    ctx = zmq.Context()
    s = ctx.socket(zmq.REQ)
    s.connect(ep)
    try:
        def send(*a, **k):
            s.send(frame.pack_request(*a, **k))
            return frame.unpack_reply(s.recv())

        z = send(0, 0.0, float("nan"), 2.0, valid=False, reset=True)  # no series starts on an invalid sample
        assert z[3] & frame.HELD and np.isnan(z[1])
        a = send(0, 0.0, 1.0, 2.0, reset=True)
        b = send(1, TS, float("nan"), 5.0, valid=False)
        assert b[3] & frame.HELD
        c = send(1, TS, 9.0, 9.0)
        assert c[3] & frame.STALE and c[1:3] == b[1:3]
        s.send(b"PING")
        assert s.recv() == b"PONG"
        ctl = load_controller(res / "export" / "traditional")
        ctl.reset()
        assert a[1:3] == ctl.step(1.0, 2.0)[:2] and b[1:3] == ctl.step(1.0, 2.0)[:2]
    finally:
        s.close(0)
        ctx.term()
        assert stop(p) == 0


@pytest.mark.slow
def test_bundle_serves_from_a_non_editable_install(tiny, tmp_path):
    """``pip install .`` (a wheel, no source tree): the service runs a float64 bundle and the time-varying
    linear_adaptive one from the installed package alone, in a folder outside the repository, and answers
    the simulation's commands. The wheel is built and installed as tests/test_packaging.py does (no download)."""
    import json
    import shutil
    import site
    import subprocess
    import sys
    from pathlib import Path

    from predictive_pointing.config import load_config
    from predictive_pointing.deploy.export import export_bundles
    from predictive_pointing.deploy.replay import simulate_signal
    from tiny_bundle import CFG

    root = Path(__file__).resolve().parents[2]

    def run(cmd, cwd):
        p = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
        return p.stdout

    src = tmp_path / "src-copy"
    src.mkdir()
    for item in ("pyproject.toml", "README.md", "LICENSE", "src", "workflow", "config"):
        path = root / item
        if path.is_dir():
            shutil.copytree(path, src / item, symlinks=True,
                            ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build"))
        elif path.exists():
            shutil.copy2(path, src / item)
    run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", tmp_path / "dist", src],
        tmp_path)
    wheel = next((tmp_path / "dist").glob("predictive_pointing-*.whl"))
    venv = tmp_path / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", venv], tmp_path)
    py = venv / "bin" / "python"
    purelib = Path(run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp_path).strip())
    (purelib / "outer_env.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    run([sys.executable, "-m", "pip", "--python", py, "install", "--no-deps", "--ignore-installed", wheel], tmp_path)
    cfg0, res = tiny
    cfg = load_config({**CFG, "controllers": ["linear_adaptive"], "adaptive": {"linear": {"block": 128}}})
    bench = tmp_path / "bench"
    export_bundles(cfg, res, bench, controllers=["linear_adaptive"], check_windows=10)
    shutil.copytree(res / "export" / "linear", bench / "linear")
    xy = recorded_xy(res)
    np.savez(bench / "expected.npz", xy=xy, linear=simulate_signal(cfg0, res, xy, TS, "linear"),
             linear_adaptive=simulate_signal(cfg, res, xy, TS, "linear_adaptive"))
    code = ("import json, numpy as np, predictive_pointing\n"
            "from predictive_pointing.deploy.replay import round_trip\n"
            "z = np.load('expected.npz'); out = {'package': predictive_pointing.__file__}\n"
            "for c in ('linear', 'linear_adaptive'):\n"
            f"    r = round_trip(c, z['xy'], {TS!r}, z[c], pace='asap')\n"
            "    out[c] = [r['max_abs_diff'], r['replies_out_of_order'], r['exit_status'], r['frames_sent']]\n"
            "print(json.dumps(out))\n")
    got = json.loads(run([py, "-c", code], bench).strip().splitlines()[-1])
    assert str(purelib) in got["package"] and str(root) not in got["package"]
    for c in ("linear", "linear_adaptive"):
        diff, lost, status, frames = got[c]
        assert diff <= 1e-9 and lost == 0 and status == 0 and frames == xy.shape[1], (c, got[c])


def test_actuated_bundle_serves_what_the_mirror_is_driven_with(tiny, tmp_path):
    """A PID bundle with the actuator through the service: the replies are the runtime's (the stroke, the anti-windup),
    centred on the series' first frame, with SATURATED in the status where a limit acted; a gap is held as before."""
    from predictive_pointing.config import load_config
    from predictive_pointing.deploy.export import export_bundles
    from tiny_bundle import CFG

    _, res = tiny
    cfg = load_config({**CFG, "actuator": {"enabled": True, "stroke": 2.0, "slew_per_ms": 2.0, "dac_bits": 12,
                                           "centre": "start"}})
    export_bundles(cfg, res, tmp_path / "e", controllers=["traditional"], check_windows=10)
    bundle = tmp_path / "e" / "traditional"
    xy = recorded_xy(res)[:, :600]
    p, ep = start(bundle)
    try:
        rep = replay(ep, xy, TS, pace="asap", skip=(300, 301))
    finally:
        assert stop(p) == 0
    valid = np.ones(xy.shape, dtype=bool)
    valid[:, 300:302] = False
    ctl = load_controller(bundle)
    want = ctl.run(xy, valid)
    sent = np.isfinite(rep["commands"][0])
    np.testing.assert_array_equal(rep["commands"][:, sent], want[:, sent])
    flagged = (np.asarray(rep["status"]) & frame.SATURATED) > 0
    np.testing.assert_array_equal(flagged[sent], ctl.saturated.any(axis=0)[sent])
    assert flagged.any() and np.all(np.abs(want - xy[:, :1]) <= 1.0 + 1e-12)  # inside the stroke around frame 0
