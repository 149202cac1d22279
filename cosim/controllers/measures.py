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


def link_measures(log: RunLog, message_size: int | None) -> dict[str, float]:
    """Per directed edge of a run with link models: messages sent (one per tick, fewer with
    event-triggered sending), delivered (arrived by the end of the run: not dropped by the
    link, nor still in flight), the mean age in ticks of the value its receiver used (over the
    ticks it had one) and the payload bytes sent per second (float64s of `message_size`, or as
    many as the log's payloads hold); and over the edges, the mean messages sent and delivered
    per second. Empty without link models."""
    result: dict[str, float] = {}
    span = log.t.size * (float(log.t[1] - log.t[0]) if log.t.size > 1 else math.nan)  # one message a tick
    sent_rates, delivered_rates = [], []
    for (source, target), edge in log.edges.items():
        if "sent" not in edge:
            continue
        sent, delivered, age = edge["sent"], edge["delivered"], edge["age"]
        held = age[~np.isnan(age)]
        count = float(np.count_nonzero(sent))
        size = message_size if message_size is not None else int(np.prod(edge["value"].shape[1:]))
        key = f"link.{source}->{target}"
        result[f"{key}.sent"] = count
        result[f"{key}.delivered"] = float(np.count_nonzero(delivered))
        result[f"{key}.mean_age"] = float(held.mean()) if held.size else math.nan
        result[f"{key}.bytes_per_s"] = count * 8 * size / span
        sent_rates.append(count / span)
        delivered_rates.append(result[f"{key}.delivered"] / span)
    if sent_rates:
        result["link_sent_rate"] = float(np.mean(sent_rates))
        result["link_delivered_rate"] = float(np.mean(delivered_rates))
    return result


def link_notes(values: dict[str, float]) -> tuple[str, ...]:
    """One summary line per edge from `link_measures`' values (none without link models)."""
    notes = []
    for key in values:
        if key.startswith("link.") and key.endswith(".sent"):
            edge = key[len("link.") : -len(".sent")]
            sent, delivered = values[key], values[f"link.{edge}.delivered"]
            share = delivered / sent if sent else math.nan
            notes.append(
                f"link {edge}: sent {sent:.0f}, delivered {delivered:.0f} ({share:.1%}), "
                f"mean age {values[f'link.{edge}.mean_age']:.2f} ticks, {values[f'link.{edge}.bytes_per_s']:.0f} B/s"
            )
    return tuple(notes)
