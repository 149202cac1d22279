"""Communication graph of the fleet (paper, section 3). Vessels are indexed 0..n-1 here.

Links are bidirectional, so edges are unordered pairs; they are normalised to (i, j) with
i < j. The Laplacian L = Delta - A and its factor G (L = G G^T, G^T 1 = 0) define the
cooperation error theta = G^T xi.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from agents.errors import ControllerSettingsError

Edge = tuple[int, int]
TOPOLOGIES = ("line", "ring", "star", "complete")


def validate_edges(n: int, edges: Iterable[Sequence[int]]) -> list[Edge]:
    """Edges as sorted pairs (i < j), in the given order; bad input raises ControllerSettingsError."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ControllerSettingsError(f"fleet size must be a positive integer, got {n!r}")
    normalised: list[Edge] = []
    seen: set[Edge] = set()
    for edge in edges:
        pair = tuple(edge)
        if len(pair) != 2 or not all(
            isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in pair
        ):
            raise ControllerSettingsError(f"communication graph edge {pair!r} must be a pair of vessel indices")
        i, j = int(pair[0]), int(pair[1])
        for vessel in (i, j):
            if not 0 <= vessel < n:
                raise ControllerSettingsError(
                    f"communication graph edge ({i}, {j}) names vessel {vessel}, "
                    f"but the fleet has vessels 0..{n - 1}"
                )
        if i == j:
            raise ControllerSettingsError(f"communication graph edge ({i}, {j}) is a self loop")
        key = (min(i, j), max(i, j))
        if key in seen:
            raise ControllerSettingsError(f"communication graph edge ({i}, {j}) is listed twice")
        seen.add(key)
        normalised.append(key)
    return normalised


def adjacency(n: int, edges: Iterable[Sequence[int]]) -> np.ndarray:
    """A: A[i, j] = 1 if vessels i and j communicate."""
    a = np.zeros((n, n))
    for i, j in validate_edges(n, edges):
        a[i, j] = a[j, i] = 1.0
    return a


def laplacian(n: int, edges: Iterable[Sequence[int]]) -> np.ndarray:
    """L = Delta - A, with Delta the diagonal matrix of vertex degrees."""
    a = adjacency(n, edges)
    return np.diag(a.sum(axis=1)) - a


def neighbours(n: int, edges: Iterable[Sequence[int]]) -> list[list[int]]:
    """N_i for every vessel, each list sorted so sums over neighbours are reproducible."""
    result: list[list[int]] = [[] for _ in range(n)]
    for i, j in validate_edges(n, edges):
        result[i].append(j)
        result[j].append(i)
    return [sorted(ns) for ns in result]


def require_connected(n: int, edges: Iterable[Sequence[int]]) -> None:
    """The cooperation law needs a connected graph (rank L = n - 1); name who is cut off."""
    adjacent = neighbours(n, edges)
    reached = {0}
    frontier = [0]
    while frontier:
        vessel = frontier.pop()
        for other in adjacent[vessel]:
            if other not in reached:
                reached.add(other)
                frontier.append(other)
    unreachable = sorted(set(range(n)) - reached)
    if unreachable:
        names = "{" + ", ".join(str(v) for v in unreachable) + "}"
        raise ControllerSettingsError(
            f"communication graph is disconnected: vessels {names} cannot reach vessel 0"
        )


def laplacian_factor(L: np.ndarray) -> np.ndarray:
    """G (n x (n-1)) with L = G G^T and G^T 1 = 0, from L's eigendecomposition.

    L is symmetric positive semidefinite with eigenvector 1 for eigenvalue 0; dropping that
    eigenpair leaves G = V diag(sqrt(lambda)), whose columns are orthogonal to 1.
    """
    eigenvalues, eigenvectors = np.linalg.eigh(L)
    n = L.shape[0]
    if n > 1 and eigenvalues[1] <= 1e-9 * max(1.0, eigenvalues[-1]):
        raise ControllerSettingsError("communication graph is disconnected: its Laplacian has rank < n - 1")
    return eigenvectors[:, 1:] * np.sqrt(eigenvalues[1:])


def topology_edges(name: str, n: int) -> list[Edge]:
    """Edges of a named topology over vessels 0..n-1 (star: vessel 0 is the hub)."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ControllerSettingsError(f"fleet size must be a positive integer, got {n!r}")
    if name == "line":
        return [(i, i + 1) for i in range(n - 1)]
    if name == "ring":
        if n < 3:
            raise ControllerSettingsError(f"ring topology needs at least 3 vessels, got {n}")
        return [(i, i + 1) for i in range(n - 1)] + [(0, n - 1)]
    if name == "star":
        return [(0, j) for j in range(1, n)]
    if name == "complete":
        return [(i, j) for i in range(n) for j in range(i + 1, n)]
    raise ControllerSettingsError(f"unknown topology {name!r}: expected one of {', '.join(TOPOLOGIES)}")
