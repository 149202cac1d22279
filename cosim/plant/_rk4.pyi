"""Types of the C extension _rk4.c (see rk4_kernel.py)."""

CALLS: tuple[str, ...]
EVENT: int

class Kernel:
    def __init__(
        self,
        version: int,
        instance: int | None,
        calls: tuple[int, int, int, int],
        flags: tuple[int, int],
        buffers: tuple[int, int, int, int],
        nx: int,
        inputs: tuple[int, int, int, int],
        outputs: tuple[int, int, int, int],
        owners: object,
    ) -> None: ...
    def substep(self, ta: float, tb: float, /) -> int: ...
    def step(self, ta: float, tb: float, /) -> int: ...
