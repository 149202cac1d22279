"""CPU time of this process and its children, read from /proc while they still run (Linux).

A co-simulation over Zenoh on a small machine is CPU-bound: its rate is set by the CPU time a
tick costs all its processes together, so the benchmarks print that beside each rate.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

_TICKS_PER_SECOND = os.sysconf("SC_CLK_TCK")


def _stat_fields(pid: str) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:  # gone meanwhile, or not a process
        return None
    return text[text.rindex(")") + 2 :].split()  # after "pid (command) "


def family_cpu_seconds() -> tuple[float, float]:
    """utime + stime of this process, and of every live process whose parent it is."""
    me = str(os.getpid())
    own = children = 0
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        fields = _stat_fields(entry)
        if fields is None:
            continue
        ticks = int(fields[11]) + int(fields[12])  # utime, stime in clock ticks
        if entry == me:
            own += ticks
        elif fields[1] == me:  # fields[1]: the parent's pid
            children += ticks
    return own / _TICKS_PER_SECOND, children / _TICKS_PER_SECOND


class TickMeter:
    """Wall time and the family's CPU time (this process's own apart) between the first and
    the last tick of a run."""

    def __init__(self, last_tick: int) -> None:
        self.last_tick = last_tick
        self.first: tuple[float, tuple[float, float]] | None = None
        self.last: tuple[float, tuple[float, float]] | None = None

    def __call__(self, tick: int, *_: object) -> None:
        if tick == 0:
            self.first = (time.perf_counter(), family_cpu_seconds())
        elif tick == self.last_tick:
            self.last = (time.perf_counter(), family_cpu_seconds())

    def rate(self) -> float:
        """Ticks per second."""
        (wall0, _), (wall1, _) = self._span()
        return self.last_tick / (wall1 - wall0)

    def cpu_per_tick(self) -> float:
        """CPU seconds all the run's processes spent per tick."""
        return self.own_cpu_per_tick() + self.children_cpu_per_tick()

    def own_cpu_per_tick(self) -> float:
        """CPU seconds this process (the orchestrator) spent per tick."""
        (_, (own0, _)), (_, (own1, _)) = self._span()
        return (own1 - own0) / self.last_tick

    def children_cpu_per_tick(self) -> float:
        """CPU seconds its child processes (the agents) spent per tick."""
        (_, (_, children0)), (_, (_, children1)) = self._span()
        return (children1 - children0) / self.last_tick

    def cores_busy(self) -> float:
        """How many cores the run's processes kept busy on average: near the machine's count,
        the rate is set by CPU time, not by message latency."""
        return self.cpu_per_tick() * self.rate()

    def _span(self) -> tuple[tuple[float, tuple[float, float]], tuple[float, tuple[float, float]]]:
        if self.first is None or self.last is None:
            raise RuntimeError("the run did not reach its first and last tick")
        return self.first, self.last
