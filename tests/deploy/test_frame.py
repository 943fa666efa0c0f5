"""The binary wire format: sizes, byte layout (little-endian), round trips."""

import struct

from predictive_pointing.deploy import frame


def test_sizes_and_layout():
    assert frame.REQUEST.size == 36 and frame.REPLY.size == 40
    buf = frame.pack_request(258, 0.5, 1.0, -2.0, valid=True, reset=True)
    assert buf[:8] == (258).to_bytes(8, "little")
    assert struct.unpack("<d", buf[16:24])[0] == 1.0 and struct.unpack("<d", buf[24:32])[0] == -2.0
    assert int.from_bytes(buf[32:36], "little") == frame.VALID | frame.RESET


def test_round_trip():
    assert frame.unpack_request(frame.pack_request(7, 1.25, 3.5, 4.5, valid=False)) == (7, 1.25, 3.5, 4.5, 0)
    rep = frame.pack_reply(7, 1.0, 2.0, frame.GAP | frame.WARMUP, 3, 1e-4)
    assert frame.unpack_reply(rep) == (7, 1.0, 2.0, frame.GAP | frame.WARMUP, 3, 1e-4)
    assert int.from_bytes(rep[24:28], "little") == 5 and int.from_bytes(rep[28:32], "little") == 3
