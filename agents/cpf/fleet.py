"""The fleet's cooperation measures of section 6, per tick: theta = G^T xi and V_c (eq. 20)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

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
        one tick's flat values (vessel i's field f at `values[where[i][f]]`).

        It runs every tick on the orchestrator's critical path, where a numpy call costs more
        than its arithmetic for fleets of a few vessels: so one gather of (xi, zeta, V3) and one
        product with a matrix made here, y = (theta, zeta_i / sqrt(e_i), sum d_i/e_i V3_i), and
        V_c = y_last + 1/2 |y without its last|^2."""
        n = len(where)
        positions = np.array([scalar_position(w, name) for name in ("xi", "zeta", "V3") for w in where], dtype=np.intp)
        e = np.array(self.e)
        terms = np.zeros((2 * n, 3 * n))
        terms[: n - 1, :n] = self.G.T
        terms[n - 1 : 2 * n - 1, n : 2 * n] = np.diag(1.0 / np.sqrt(e))
        terms[2 * n - 1, 2 * n :] = np.array(self.d) / e

        def evaluate(values: Sequence[float]) -> list[float]:
            y = terms @ np.asarray(values, dtype=np.float64)[positions]
            quadratic = y[:-1]
            return [*y[: n - 1].tolist(), float(y[-1] + 0.5 * (quadratic @ quadratic))]

        return evaluate
