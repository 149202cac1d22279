"""Desired paths: derivatives, the paper's circle, continuity of sequences and lawnmowers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.errors import ControllerSettingsError
from agents.paths import Arc, Circle, Line, PathSequence, lawnmower

STEP = 1e-4


def central_difference(path, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """d/dgamma of eta_d and of eta_d' by central differences (fourth order)."""
    def at(k: int, index: int) -> np.ndarray:
        return path.evaluate(gamma + k * STEP)[index]

    def derivative(index: int) -> np.ndarray:
        return (8 * (at(1, index) - at(-1, index)) - (at(2, index) - at(-2, index))) / (12 * STEP)

    return derivative(0), derivative(1)


def assert_derivatives(path, gammas) -> None:
    for gamma in gammas:
        _, eta_d1, eta_d2 = path.evaluate(gamma)
        fd1, fd2 = central_difference(path, gamma)
        np.testing.assert_allclose(eta_d1, fd1, atol=1e-9, err_msg=f"eta_d' at {gamma}")
        np.testing.assert_allclose(eta_d2, fd2, atol=1e-9, err_msg=f"eta_d'' at {gamma}")


SMOOTH_PATHS = {
    "line": Line((3.0, -2.0), 0.7),
    "bounded line": Line((3.0, -2.0), -2.5, length=40.0),
    "arc ccw": Arc((1.0, 2.0), 12.0, start_angle=0.3, sweep=2.0),
    "arc cw": Arc((1.0, 2.0), 12.0, start_angle=-1.0, sweep=-4.0),
    "circle ccw": Circle(30.0),
    "circle cw offset": Circle(7.5, center=(4.0, -3.0), clockwise=True, start_angle=2.0),
}


@pytest.mark.parametrize("name", SMOOTH_PATHS)
def test_derivatives_match_finite_differences(name):
    path = SMOOTH_PATHS[name]
    assert_derivatives(path, [0.0, 1.3, 17.0, 39.9, 250.0])


def test_circle_is_the_papers_closed_form():
    for rho in (30.0, 40.0, 50.0):
        circle = Circle(rho)
        for gamma in (0.0, 5.0, 100.0, 3 * 2 * math.pi * rho + 1.0):
            eta_d, eta_d1, eta_d2 = circle.evaluate(gamma)
            a = gamma / rho
            np.testing.assert_allclose(
                eta_d, (rho * math.cos(a), rho * math.sin(a), a + math.pi / 2), rtol=1e-12, atol=1e-9
            )
            np.testing.assert_allclose(eta_d1, (-math.sin(a), math.cos(a), 1 / rho), atol=1e-12)
            np.testing.assert_allclose(
                eta_d2, (-math.cos(a) / rho, -math.sin(a) / rho, 0.0), atol=1e-12
            )
        assert circle.length == pytest.approx(2 * math.pi * rho)


def test_clockwise_circle_heading_decreases_without_wrapping():
    circle = Circle(10.0, clockwise=True)
    gamma = 5 * 2 * math.pi * 10.0  # five laps
    eta_d, _, _ = circle.evaluate(gamma)
    assert eta_d[2] == pytest.approx(-math.pi / 2 - 10 * math.pi)
    np.testing.assert_allclose(eta_d[:2], (10.0, 0.0), atol=1e-9)


def test_arc_is_travelled_at_unit_speed():
    arc = Arc((0.0, 0.0), 5.0, start_angle=1.0, sweep=-3.0)
    for gamma in np.linspace(0.0, arc.length, 7):
        assert np.linalg.norm(arc.evaluate(gamma)[1][:2]) == pytest.approx(1.0)
    assert arc.length == pytest.approx(15.0)


def _l_shape() -> PathSequence:
    """East 10 m, quarter turn left of radius 5, north 20 m."""
    return PathSequence(
        [
            Line((0.0, 0.0), 0.0, 10.0),
            Arc((10.0, 5.0), 5.0, start_angle=-math.pi / 2, sweep=math.pi / 2),
            Line((15.0, 5.0), math.pi / 2, 20.0),
        ]
    )


def test_sequence_derivatives_and_continuity_at_joins():
    path = _l_shape()
    joins = [10.0, 10.0 + 2.5 * math.pi]
    assert path.length == pytest.approx(30.0 + 2.5 * math.pi)
    inside = [1.0, 9.0, 11.0, 15.0, 19.0, 40.0]
    assert_derivatives(path, inside)
    for join in joins:
        before, after = path.evaluate(join - 1e-9), path.evaluate(join + 1e-9)
        np.testing.assert_allclose(before[0], after[0], atol=1e-8)  # position and heading
        np.testing.assert_allclose(before[1][:2], after[1][:2], atol=1e-8)  # tangent


def test_sequence_continues_along_tangents_beyond_both_ends():
    path = _l_shape()
    beyond = path.evaluate(path.length + 7.0)
    np.testing.assert_allclose(beyond[0], (15.0, 32.0, math.pi / 2), atol=1e-9)
    np.testing.assert_allclose(beyond[1], (0.0, 1.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(beyond[2], 0.0)
    before = path.evaluate(-3.0)
    np.testing.assert_allclose(before[0], (-3.0, 0.0, 0.0), atol=1e-12)
    assert_derivatives(path, [-2.0, path.length + 2.0])


def test_sequence_unwraps_a_heading_given_whole_turns_apart():
    heading = math.pi - 0.1
    end = (math.cos(heading), math.sin(heading))
    path = PathSequence([Line((0.0, 0.0), heading, 1.0), Line(end, heading - 2 * math.pi, 1.0)])
    assert path.evaluate(1.5)[0][2] == pytest.approx(heading)


def test_broken_sequence_is_a_config_error():
    with pytest.raises(ControllerSettingsError) as error:
        PathSequence([Line((0.0, 0.0), 0.0, 10.0), Line((10.0, 3.0), 0.0, 5.0)])
    assert str(error.value) == (
        "path segment 1 starts at (10.000, 3.000), 3 m from where segment 0 ends (10.000, 0.000)"
    )
    with pytest.raises(ControllerSettingsError) as error:
        PathSequence([Line((0.0, 0.0), 0.0, 10.0), Line((10.0, 0.0), 0.5, 5.0)])
    assert str(error.value) == (
        "path segment 1 starts with heading 0.500 rad but segment 0 ends with heading "
        "0.000 rad (difference 0.5 rad)"
    )
    with pytest.raises(ControllerSettingsError, match="path segment 0 is unbounded"):
        PathSequence([Line((0.0, 0.0), 0.0), Line((10.0, 0.0), 0.0)])


@pytest.mark.parametrize("turn", ["left", "right"])
def test_lawnmower_geometry_derivatives_and_joins(turn):
    heading, leg, spacing, legs = 0.4, 50.0, 8.0, 4
    path = lawnmower((5.0, -1.0), heading, leg, spacing, legs, turn)
    turn_length = math.pi * spacing / 2
    assert path.length == pytest.approx(legs * leg + (legs - 1) * turn_length)
    side = 1.0 if turn == "left" else -1.0
    along = np.array((math.cos(heading), math.sin(heading)))
    normal = side * np.array((-math.sin(heading), math.cos(heading)))
    starts = [k * (leg + turn_length) for k in range(legs)]
    for k, start in enumerate(starts):
        # leg k starts k spacings to the chosen side, runs alternately forward and back
        eta_d, eta_d1, _ = path.evaluate(start + 1.0)
        expected_start = np.array((5.0, -1.0)) + k * spacing * normal + (k % 2) * leg * along
        direction = along if k % 2 == 0 else -along
        np.testing.assert_allclose(eta_d[:2], expected_start + direction, atol=1e-9)
        np.testing.assert_allclose(eta_d1[:2], direction, atol=1e-12)
    joins = sorted(starts[1:] + [s + leg for s in starts[:-1]])
    assert_derivatives(path, [j + off for j in joins for off in (-0.5, 0.5)])
    headings = [path.evaluate(g)[0][2] for g in np.linspace(0.0, path.length, 2001)]
    assert max(abs(np.diff(headings))) < 0.05  # curvature 1/4 per m, never a 2 pi jump
    for join in joins:
        before, after = path.evaluate(join - 1e-9), path.evaluate(join + 1e-9)
        np.testing.assert_allclose(before[0], after[0], atol=1e-7)  # position and heading
        np.testing.assert_allclose(before[1][:2], after[1][:2], atol=1e-7)  # tangent


def test_lawnmower_rejects_bad_arguments():
    with pytest.raises(ControllerSettingsError) as error:
        lawnmower((0.0, 0.0), 0.0, 10.0, 2.0, 3, turn="up")
    assert str(error.value) == "lawnmower turn must be 'left' or 'right', got 'up'"
    with pytest.raises(ControllerSettingsError) as error:
        lawnmower((0.0, 0.0), 0.0, 10.0, -2.0, 3)
    assert str(error.value) == "path lawnmower spacing must be a positive finite number, got -2.0"
    with pytest.raises(ControllerSettingsError) as error:
        lawnmower((0.0, 0.0), 0.0, 10.0, 2.0, 0)
    assert str(error.value) == "lawnmower legs must be a positive integer, got 0"


def test_polyline_samples_the_path():
    points = Circle(10.0).polyline(5)
    np.testing.assert_allclose(points, [(10, 0), (0, 10), (-10, 0), (0, -10), (10, 0)], atol=1e-9)
    assert Line((0.0, 0.0), 0.0).polyline(3, end=4.0).tolist() == [[0, 0], [2, 0], [4, 0]]
    with pytest.raises(ValueError):
        Line((0.0, 0.0), 0.0).polyline(3)
