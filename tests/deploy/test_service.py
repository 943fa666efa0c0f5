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
