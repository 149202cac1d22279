"""Fixed-layout float64 records: what an agent reports each tick, the same bytes on every transport."""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence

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
        self._struct = struct.Struct(f"<{self.size}d")

    def pack(self, flat: Sequence[float]) -> bytes:
        """The record of `flat`: every field's values already in layout order (the per-tick path)."""
        try:
            return self._struct.pack(*flat)
        except struct.error:
            raise ValueError(f"record of {len(flat)} values does not match its layout of {self.size}") from None

    def encode(self, values: Mapping[str, float | Sequence[float] | np.ndarray]) -> bytes:
        """The record of field name -> value (a scalar, or a vector of the field's length)."""
        flat: list[float] = []
        for name, length in self.fields.items():
            value = values[name]
            if isinstance(value, np.ndarray):
                items = value.reshape(-1).tolist()
            elif length == 1:
                items = [float(value)]
            else:
                items = [float(item) for item in value]
            if len(items) != length:
                raise ValueError(f"record field {name!r} has {len(items)} values, expected {length}")
            flat.extend(items)
        return self.pack(flat)

    def decode(self, payload: bytes) -> dict[str, float | list[float]]:
        """Scalars as floats, vectors as lists of floats (what the log writes, without numpy)."""
        flat = np.frombuffer(payload, dtype="<f8").tolist()
        if len(flat) != self.size:
            raise ValueError(f"record of {len(flat)} values does not match its layout of {self.size}")
        return {
            name: flat[where.start] if self.fields[name] == 1 else flat[where]
            for name, where in self.slices.items()
        }
