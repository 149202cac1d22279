"""The fleet's cooperation measures of section 6, per tick: theta = G^T xi and V_c (eq. 20)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from operator import itemgetter, mul, truediv

import numpy as np

from agents.graph import Edge, laplacian, laplacian_factor
from agents.records import scalar_position


class CpfFleet:
    """Evaluated by the orchestrator from every vessel's record of a tick."""

    def __init__(self, n: int, edges: Sequence[Edge], d: Sequence[float], e: Sequence[float]) -> None:
        self.G = laplacian_factor(laplacian(n, edges))
        self.d = tuple(float(value) for value in d)
        self.e = tuple(float(value) for value in e)
        self.fields = {"theta": n - 1, "V_c": 1}

    def packed(self, where: Sequence[Mapping[str, slice]]) -> Callable[[Sequence[float]], list[float]]:
        """theta = G^T xi and V_c = sum d_i/e_i V3_i + 1/2 theta'theta + 1/2 zeta'E^-1 zeta from
        one tick's flat values (vessel i's field f at `values[where[i][f]]`), in plain floats:
        it runs every tick on the orchestrator's critical path."""
        xi_of, zeta_of, V3_of = (_getter([scalar_position(w, name) for w in where]) for name in ("xi", "zeta", "V3"))
        G_T = self.G.T
        e = self.e
        weights = [d_i / e_i for d_i, e_i in zip(self.d, e)]

        def evaluate(values: Sequence[float]) -> list[float]:
            theta = (G_T @ np.array(xi_of(values))).tolist()
            zeta = zeta_of(values)
            path_following = sum(map(mul, weights, V3_of(values)))
            speed = sum(map(truediv, map(mul, zeta, zeta), e))
            return [*theta, path_following + 0.5 * sum(map(mul, theta, theta)) + 0.5 * speed]

        return evaluate


def _getter(positions: Sequence[int]) -> Callable[[Sequence[float]], tuple[float, ...]]:
    """values -> the tuple of values at `positions` (itemgetter, which gives a bare value for one)."""
    if len(positions) == 1:
        (position,) = positions
        return lambda values: (values[position],)
    return itemgetter(*positions)
