"""Types of the C extension _step.c (see writer.py)."""

from typing_extensions import Buffer

class StepBytes:
    def __init__(
        self,
        vessels: int,
        record_length: int,
        norms: tuple[tuple[int, int], ...],
        pose: tuple[int, int, int],
        parent: bytes,
        children: tuple[bytes, ...],
    ) -> None: ...
    def records(self, head: bytes, values: Buffer, /) -> list[bytes]: ...
    def transforms(self, sec: int, nsec: int, values: Buffer, /) -> bytes: ...
