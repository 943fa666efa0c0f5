"""The binary wire format between the sensor side and the controller service.

Every number is little-endian, fixed size, no padding (``struct`` format strings below).

Request, one sensor frame, :data:`REQUEST` ``"<QdddI"`` (36 bytes):

=======  ========  ==========================================================
offset   type      field
=======  ========  ==========================================================
0        uint64    ``seq``: sample number, +1 per sample period ``Ts``
8        float64   ``t_s``: the sensor's timestamp in seconds (logged only)
16       float64   ``x``: beam position, axis 0, in the manifest's units
24       float64   ``y``: beam position, axis 1
32       uint32    ``flags``: bit 0 :data:`VALID` (x, y measured), bit 1 :data:`RESET`
                   (forget every state; this frame is sample 0 of a new series)
=======  ========  ==========================================================

Reply, one mirror command, :data:`REPLY` ``"<QddIId"`` (40 bytes):

=======  ========  ==========================================================
0        uint64    ``seq``: the request's
8        float64   ``ux``: mirror command, axis 0 (manifest's units)
16       float64   ``uy``: mirror command, axis 1
24       uint32    ``status``: bit 0 :data:`GAP` (sequence numbers were skipped
                   before this frame), bit 1 :data:`HELD` (frame invalid: the last
                   valid sample was used), bit 2 :data:`WARMUP` (the predictor has no
                   forecast yet: traditional reference), bit 3 :data:`STALE` (seq
                   not newer than the last one: answered with the last command,
                   no state changed), bit 4 :data:`SATURATED` (a bundle with
                   an ``actuator``: a stroke or slew limit changed this command
                   on either axis; ``ux, uy`` are what the mirror is driven with)
28       uint32    ``skipped``: sequence numbers skipped before this frame
32       float64   ``latency_s``: service time from receipt to this reply
=======  ========  ==========================================================

Any other message is a text command: ``b"STATS"`` (answer: JSON of the service's timing
statistics since the last reset) or ``b"PING"`` (answer ``b"PONG"``).
"""

from __future__ import annotations

import struct

REQUEST = struct.Struct("<QdddI")
REPLY = struct.Struct("<QddIId")

VALID = 1
RESET = 2

GAP = 1
HELD = 2
WARMUP = 4
STALE = 8
SATURATED = 16


def pack_request(seq: int, t_s: float, x: float, y: float, valid: bool = True, reset: bool = False) -> bytes:
    return REQUEST.pack(int(seq), float(t_s), float(x), float(y), (VALID if valid else 0) | (RESET if reset else 0))


def unpack_request(buf: bytes) -> tuple[int, float, float, float, int]:
    """``(seq, t_s, x, y, flags)``; raises ``struct.error`` on a wrong size."""
    return REQUEST.unpack(buf)


def pack_reply(seq: int, ux: float, uy: float, status: int = 0, skipped: int = 0, latency_s: float = 0.0) -> bytes:
    return REPLY.pack(int(seq), float(ux), float(uy), int(status), int(skipped), float(latency_s))


def unpack_reply(buf: bytes) -> tuple[int, float, float, int, int, float]:
    """``(seq, ux, uy, status, skipped, latency_s)``."""
    return REPLY.unpack(buf)
