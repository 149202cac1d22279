"""Wire framing shared by every transport: each message carries the tick it belongs to.

A receiver files messages by tick, so a stale or duplicated message can never be taken for
the current one, and the payload bytes are the same whichever transport carried them.
"""

from __future__ import annotations

import struct

_TICK = struct.Struct("<q")
STOP_TICK = -1


def pack(tick: int, payload: bytes = b"") -> bytes:
    return _TICK.pack(tick) + payload


def unpack(frame: bytes | bytearray | memoryview) -> tuple[int, bytes]:
    if len(frame) < _TICK.size:
        raise ValueError(f"frame of {len(frame)} bytes is shorter than its tick header")
    (tick,) = _TICK.unpack_from(frame)
    return tick, bytes(frame[_TICK.size:])
