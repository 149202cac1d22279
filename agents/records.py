"""Fixed-layout float64 records: what an agent reports each tick, the same bytes on every transport."""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence


def scalar_position(where: Mapping[str, slice], name: str) -> int:
    """Where scalar field `name` lies in a flat tick of records (`where`: field -> slice)."""
    place = where[name]
    if place.stop - place.start != 1:
        raise ValueError(f"record field {name!r} has length {place.stop - place.start}, expected 1")
    return place.start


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
        self.byte_size = 8 * offset
        self._struct = struct.Struct(f"<{self.size}d")

    def pack(self, flat: Sequence[float]) -> bytes:
        """The record of `flat`: every field's values already in layout order (the per-tick path)."""
        try:
            return self._struct.pack(*flat)
        except struct.error:
            raise ValueError(f"record of {len(flat)} values does not match its layout of {self.size}") from None

    def decode(self, payload: bytes) -> dict[str, float | list[float]]:
        """Field name -> value (a float, or a list for a vector): for reading a record by name."""
        if len(payload) != self.byte_size:
            raise ValueError(f"record of {len(payload)} bytes does not match its layout of {self.byte_size}")
        flat = self._struct.unpack(payload)
        return {
            name: flat[where.start] if self.fields[name] == 1 else list(flat[where])
            for name, where in self.slices.items()
        }
