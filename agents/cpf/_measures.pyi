"""Types of the C extension _measures.c (see fleet.py)."""

from typing_extensions import Buffer

class CooperationMeasures:
    def __init__(self, n: int, G_T: Buffer, weights: Buffer, e: Buffer, positions: tuple[int, ...]) -> None: ...
    def __call__(self, values: Buffer, /) -> list[float]: ...
