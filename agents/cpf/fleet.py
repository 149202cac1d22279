"""The fleet's cooperation measures of section 6, per tick: theta = G^T xi and V_c (eq. 20).

Evaluated in C (`_measures.c`), every sum term by term in index order: the orchestrator
evaluates them every tick on the clock's critical path.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from agents.cpf._measures import CooperationMeasures
from agents.graph import Edge, laplacian, laplacian_factor
from agents.records import scalar_position


class CpfFleet:
    """Evaluated by the orchestrator from every vessel's record of a tick."""

    def __init__(self, n: int, edges: Sequence[Edge], d: Sequence[float], e: Sequence[float]) -> None:
        self.G = laplacian_factor(laplacian(n, edges))
        self.d = tuple(float(value) for value in d)
        self.e = tuple(float(value) for value in e)
        self.fields = {"theta": n - 1, "V_c": 1}

    def packed(self, where: Sequence[Mapping[str, slice]]) -> CooperationMeasures:
        """[*theta, V_c] from one tick's flat float64 values, vessel i's field f at
        `values[where[i][f]]` (any buffer of them: a memoryview of the tick, say)."""
        n = len(self.e)
        if len(where) != n:
            raise ValueError(f"the fleet has {n} vessels, the records {len(where)}")
        positions = tuple(scalar_position(w, name) for name in ("xi", "zeta", "V3") for w in where)
        weights = np.array([d_i / e_i for d_i, e_i in zip(self.d, self.e)])
        return CooperationMeasures(n, np.ascontiguousarray(self.G.T), weights, np.array(self.e), positions)
