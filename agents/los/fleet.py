"""The LOS fleet's formation measure, per tick: how far apart the vessels are in xi.

With xi_i = gamma_i / R_i as in the CPF scenarios, equal xi puts the vessels in formation; LOS
never coordinates them, so xi_spread shows the drift the cooperative law would remove.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import ClassVar

from agents.records import scalar_position


class LosFleet:
    """xi_spread = max_i xi_i - min_i xi_i. Needs neither the vessels' settings nor the graph,
    so a registry entry builds it as `lambda settings, edges: LosFleet()`."""

    fields: ClassVar[Mapping[str, int]] = {"xi_spread": 1}

    def packed(self, where: Sequence[Mapping[str, slice]]) -> Callable[[Sequence[float]], list[float]]:
        """xi_spread from one tick's flat values (see FleetEvaluator.packed)."""
        positions = [scalar_position(w, "xi") for w in where]

        def evaluate(values: Sequence[float]) -> list[float]:
            xi = [values[position] for position in positions]
            return [max(xi) - min(xi)]

        return evaluate
