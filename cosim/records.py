"""Fixed-layout float64 records: what an agent reports each tick, the same bytes on every transport."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


class RecordLayout:
    """Field name -> length, in a fixed order; a record is the concatenation as little-endian float64."""

    def __init__(self, fields: Mapping[str, int]) -> None:
        self.fields = dict(fields)
        self.slices: dict[str, slice] = {}
        offset = 0
        for name, length in self.fields.items():
            if length < 1:
                raise ValueError(f"record field {name!r} must have length >= 1, got {length}")
            self.slices[name] = slice(offset, offset + length)
            offset += length
        self.size = offset

    def encode(self, values: Mapping[str, float | np.ndarray]) -> bytes:
        flat = np.empty(self.size, dtype="<f8")
        for name, where in self.slices.items():
            flat[where] = values[name]
        return flat.tobytes()

    def decode(self, payload: bytes) -> dict[str, float | np.ndarray]:
        flat = np.frombuffer(payload, dtype="<f8")
        if flat.size != self.size:
            raise ValueError(f"record of {flat.size} values does not match its layout of {self.size}")
        return {
            name: float(flat[where.start]) if self.fields[name] == 1 else flat[where].copy()
            for name, where in self.slices.items()
        }
