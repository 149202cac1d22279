"""Real-time pacing: hold the lockstep clock to wall time (`cosim run --realtime FACTOR`).

A wrapper around the per-tick recorder, so the tick loop itself stays as it is: after tick k
is recorded it waits until the wall clock has reached k's simulation time divided by the
factor (from tick 0), so a run never goes faster than asked; a slower run simply lags. What
the clock achieved goes on `/run/realtime` about once a simulated second, a channel of its
own: wall-clock facts differ between runs of one scenario, and the reader leaves the channel
out, so two logs of one run still compare equal.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping

from cosim.log.writer import RunLogWriter

Recorder = Callable[[int, Mapping[str, bytes]], None]

REPORT_EVERY = 1.0  # simulated seconds between two reports of the achieved factor


class Paced:
    """`recorder`, then a wait until wall time catches up with `factor` times simulation time."""

    def __init__(self, recorder: Recorder, writer: RunLogWriter, time_of: Callable[[int], float], factor: float) -> None:
        if not factor > 0.0:
            raise ValueError(f"real-time factor {factor}, expected > 0")
        self._recorder = recorder
        self._writer = writer
        self._time_of = time_of
        self.factor = factor
        self._start = (0.0, 0.0)  # (simulation time, wall time) at tick 0
        self._report = (0.0, 0.0)  # (simulation time, wall time) at the last report

    def __call__(self, tick: int, records: Mapping[str, bytes]) -> None:
        self._recorder(tick, records)
        t = self._time_of(tick)
        now = time.perf_counter()
        if tick == 0:
            self._start = self._report = (t, now)
            return
        t0, wall0 = self._start
        due = wall0 + (t - t0) / self.factor
        if due > now:
            time.sleep(due - now)
            now = time.perf_counter()
        last_t, last_wall = self._report
        if t - last_t >= REPORT_EVERY:
            self._writer.write_realtime(tick, t, (t - last_t) / (now - last_wall), (t - t0) / (now - wall0), self.factor)
            self._report = (t, now)


def paced(recorder: Recorder, writer: RunLogWriter, time_of: Callable[[int], float], factor: float | None) -> Recorder:
    """`recorder` itself without a factor, else paced to it."""
    return recorder if factor is None else Paced(recorder, writer, time_of, factor)
