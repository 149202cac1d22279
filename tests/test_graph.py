"""Communication graph: Laplacians, their factor G, connectivity and edge validation."""

from __future__ import annotations

import numpy as np
import pytest

from agents.errors import ControllerSettingsError
from agents.graph import (
    adjacency,
    laplacian,
    laplacian_factor,
    neighbours,
    require_connected,
    topology_edges,
)

HAND_WRITTEN = {
    "line": [[1, -1, 0, 0], [-1, 2, -1, 0], [0, -1, 2, -1], [0, 0, -1, 1]],
    "ring": [[2, -1, 0, -1], [-1, 2, -1, 0], [0, -1, 2, -1], [-1, 0, -1, 2]],
    "star": [[3, -1, -1, -1], [-1, 1, 0, 0], [-1, 0, 1, 0], [-1, 0, 0, 1]],
    "complete": [[3, -1, -1, -1], [-1, 3, -1, -1], [-1, -1, 3, -1], [-1, -1, -1, 3]],
}


@pytest.mark.parametrize("name", HAND_WRITTEN)
def test_laplacian_of_named_topologies(name):
    np.testing.assert_array_equal(laplacian(4, topology_edges(name, 4)), HAND_WRITTEN[name])


def test_papers_line_graph():
    edges = topology_edges("line", 3)
    assert edges == [(0, 1), (1, 2)]
    np.testing.assert_array_equal(adjacency(3, edges), [[0, 1, 0], [1, 0, 1], [0, 1, 0]])
    assert neighbours(3, edges) == [[1], [0, 2], [1]]


def test_neighbours_are_sorted_whatever_the_edge_order():
    assert neighbours(4, [(3, 1), (1, 0), (2, 1)]) == [[1], [0, 2, 3], [1], [1]]


GRAPHS = [
    (2, [(0, 1)]),
    (3, [(0, 1), (1, 2)]),
    (5, topology_edges("ring", 5)),
    (6, topology_edges("star", 6)),
    (5, topology_edges("complete", 5)),
    (7, [(0, 3), (3, 5), (5, 6), (1, 3), (2, 5), (4, 1), (6, 2)]),
]


@pytest.mark.parametrize("n, edges", GRAPHS)
def test_laplacian_factor(n, edges):
    L = laplacian(n, edges)
    G = laplacian_factor(L)
    assert G.shape == (n, n - 1)
    np.testing.assert_allclose(G @ G.T, L, atol=1e-12)
    np.testing.assert_allclose(G.T @ np.ones(n), 0.0, atol=1e-12)
    assert np.linalg.matrix_rank(G) == n - 1


def test_theta_vanishes_exactly_when_all_xi_agree():
    G = laplacian_factor(laplacian(4, topology_edges("line", 4)))
    np.testing.assert_allclose(G.T @ np.full(4, 3.7), 0.0, atol=1e-12)
    assert np.linalg.norm(G.T @ np.array([0.0, 0.0, 0.0, 1.0])) > 0.1


def test_disconnected_graph_names_the_vessels_cut_off():
    with pytest.raises(ControllerSettingsError) as error:
        require_connected(5, [(0, 1), (1, 2), (3, 4)])
    assert str(error.value) == (
        "communication graph is disconnected: vessels {3, 4} cannot reach vessel 0"
    )
    with pytest.raises(ControllerSettingsError) as error:
        require_connected(3, [(1, 2)])
    assert str(error.value) == (
        "communication graph is disconnected: vessels {1, 2} cannot reach vessel 0"
    )
    require_connected(4, topology_edges("star", 4))
    with pytest.raises(ControllerSettingsError, match="disconnected"):
        laplacian_factor(laplacian(4, [(0, 1), (2, 3)]))


@pytest.mark.parametrize(
    "edges, message",
    [
        ([(0, 0)], "communication graph edge (0, 0) is a self loop"),
        ([(0, 3)], "communication graph edge (0, 3) names vessel 3, but the fleet has vessels 0..2"),
        ([(-1, 2)], "communication graph edge (-1, 2) names vessel -1, but the fleet has vessels 0..2"),
        ([(0, 1), (1, 0)], "communication graph edge (1, 0) is listed twice"),
        ([(0, 1, 2)], "communication graph edge (0, 1, 2) must be a pair of vessel indices"),
        ([(0, 1.5)], "communication graph edge (0, 1.5) must be a pair of vessel indices"),
    ],
)
def test_bad_edges_are_config_errors(edges, message):
    with pytest.raises(ControllerSettingsError) as error:
        laplacian(3, edges)
    assert str(error.value) == message


def test_bad_topologies_are_config_errors():
    with pytest.raises(ControllerSettingsError) as error:
        topology_edges("mesh", 3)
    assert str(error.value) == "unknown topology 'mesh': expected one of line, ring, star, complete"
    with pytest.raises(ControllerSettingsError) as error:
        topology_edges("ring", 2)
    assert str(error.value) == "ring topology needs at least 3 vessels, got 2"
