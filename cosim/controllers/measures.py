"""Measures every controller type's metrics share: the run's extent, control effort, and the
time from which a condition holds to the end."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from cosim.log.reader import RunLog


def run_extent(log: RunLog) -> dict[str, float]:
    """How many ticks the log holds and the time they span."""
    t = log.t
    return {"ticks": float(t.size), "duration": float(t[-1] - t[0]) if t.size else 0.0}


def effort(log: RunLog, vessel_id: str) -> float:
    """Sum of tau' tau dt over the run: what the vessel's actuators spent."""
    t = log.t
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    return float(np.sum(log.vessels[vessel_id]["tau"] ** 2) * dt)


def time_to_converge(t: np.ndarray, within: np.ndarray) -> float:
    """First time from which `within` stays true to the end of the run (nan if never)."""
    if within.size == 0 or not within[-1]:
        return math.nan
    outside = np.flatnonzero(~within)
    return float(t[0] if outside.size == 0 else t[outside[-1] + 1])
