"""Desired paths eta_d(gamma) = (x_d, y_d, psi_d), parameterised by arc length gamma.

The path-following law (docs/cpf-law.md, section 5 of the paper) needs eta_d, eta_d' = d eta_d / d gamma and
eta_d'' = d2 eta_d / d gamma2 at the current gamma. The heading psi_d is the tangent angle and
is kept continuous (unwrapped) in gamma, so eta_d' and eta_d'' are true derivatives even after
many laps or turns.
"""

from __future__ import annotations

import bisect
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from agents.errors import ControllerSettingsError

PathPoint = tuple[np.ndarray, np.ndarray, np.ndarray]
# (x_d, y_d, psi_d, x_d', y_d', psi_d', x_d'', y_d'', psi_d''): a PathPoint flattened to floats.
PathFloats = tuple[float, float, float, float, float, float, float, float, float]


class DesiredPath(ABC):
    """A planar path with its heading; `length` is math.inf for an unbounded path."""

    length: float

    @abstractmethod
    def evaluate_flat(self, gamma: float) -> PathFloats:
        """(eta_d, eta_d', eta_d'') at gamma as nine plain floats.

        The law reads the path at every RK4 stage of every vessel and tick; three small numpy
        arrays per reading would cost more than the geometry itself.
        """

    def evaluate(self, gamma: float) -> PathPoint:
        """(eta_d, eta_d', eta_d'') at gamma, each of shape (3,) ordered (x, y, psi)."""
        point = self.evaluate_flat(gamma)
        return np.array(point[:3]), np.array(point[3:6]), np.array(point[6:])

    def polyline(self, n: int, end: float | None = None) -> np.ndarray:
        """n points (x, y) from gamma = 0 to `end` (default: the path's length), for drawing."""
        stop = self.length if end is None else end
        if not math.isfinite(stop):
            raise ValueError("an unbounded path needs an explicit `end` to be drawn")
        return np.array([self.evaluate(g)[0][:2] for g in np.linspace(0.0, stop, n)])


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ControllerSettingsError(f"path {name} must be a positive finite number, got {value!r}")
    return value


class Line(DesiredPath):
    """Straight line from `start` along `heading` (rad); unbounded unless `length` is given."""

    def __init__(self, start: Sequence[float], heading: float, length: float = math.inf) -> None:
        self.start = (float(start[0]), float(start[1]))
        self.heading = float(heading)
        self.length = math.inf if length == math.inf else _positive("line length", length)
        self._tangent = (math.cos(self.heading), math.sin(self.heading))

    def evaluate_flat(self, gamma: float) -> PathFloats:
        x0, y0 = self.start
        c, s = self._tangent
        return (x0 + gamma * c, y0 + gamma * s, self.heading, c, s, 0.0, 0.0, 0.0, 0.0)


class Arc(DesiredPath):
    """Circular arc around `center`, starting at polar angle `start_angle` (rad, measured at
    the centre) and sweeping the signed angle `sweep` (positive: counter-clockwise).

    Evaluated outside [0, length] it continues around the same circle.
    """

    def __init__(
        self, center: Sequence[float], radius: float, start_angle: float, sweep: float
    ) -> None:
        self.center = (float(center[0]), float(center[1]))
        self.radius = _positive("arc radius", radius)
        self.start_angle = float(start_angle)
        if not (math.isfinite(sweep) and sweep != 0.0):
            raise ControllerSettingsError(f"path arc sweep must be a non-zero finite angle, got {sweep!r}")
        self.sweep = float(sweep)
        self.direction = 1.0 if sweep > 0.0 else -1.0
        self.length = self.radius * abs(self.sweep)
        # What does not depend on gamma: the heading's quarter turn from the radius and its
        # constant rate psi_d' = s / rho.
        self._quarter_turn = self.direction * math.pi / 2
        self._psi_d1 = self.direction / self.radius

    def evaluate_flat(self, gamma: float) -> PathFloats:
        rho, s = self.radius, self.direction
        angle = self.start_angle + s * gamma / rho
        c, sn = math.cos(angle), math.sin(angle)
        x0, y0 = self.center
        return (
            x0 + rho * c, y0 + rho * sn, angle + self._quarter_turn,
            -s * sn, s * c, self._psi_d1,
            -c / rho, -sn / rho, 0.0,
        )


class Circle(Arc):
    """Full circle, travelled for ever. For the paper's case (ccw, centre 0, start angle 0):
    eta_d = (rho cos(gamma/rho), rho sin(gamma/rho), gamma/rho + pi/2).

    `length` is one lap (for drawing); evaluate() is defined for every gamma.
    """

    def __init__(
        self,
        radius: float,
        center: Sequence[float] = (0.0, 0.0),
        clockwise: bool = False,
        start_angle: float = 0.0,
    ) -> None:
        super().__init__(center, radius, start_angle, -2 * math.pi if clockwise else 2 * math.pi)


def wrap_angle(angle: float) -> float:
    """The same angle in (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2 * math.pi)


class PathSequence(DesiredPath):
    """Segments joined end to start, parameterised by total arc length.

    Joins must match in position and heading (within `tolerance`, m and rad); a heading that
    differs by whole turns is shifted so psi_d stays continuous. Before gamma = 0 and beyond
    the end, the path continues along the tangent at that end, so gamma never runs out.
    """

    def __init__(self, segments: Sequence[DesiredPath], tolerance: float = 1e-6) -> None:
        if not segments:
            raise ControllerSettingsError("path sequence needs at least one segment")
        for index, segment in enumerate(segments[:-1]):
            if not math.isfinite(segment.length):
                raise ControllerSettingsError(
                    f"path segment {index} is unbounded but is followed by another segment"
                )
        self.segments = tuple(segments)
        self._offsets = [0.0]  # heading shift (whole turns) applied to each segment
        for index in range(1, len(segments)):
            previous_end = self._segment_point(index - 1, segments[index - 1].length)
            start = segments[index].evaluate_flat(0.0)
            gap = math.hypot(start[0] - previous_end[0], start[1] - previous_end[1])
            if gap > tolerance:
                raise ControllerSettingsError(
                    f"path segment {index} starts at ({start[0]:.3f}, {start[1]:.3f}), "
                    f"{gap:.3g} m from where segment {index - 1} ends "
                    f"({previous_end[0]:.3f}, {previous_end[1]:.3f})"
                )
            turn = wrap_angle(start[2] - previous_end[2])
            if abs(turn) > tolerance:
                raise ControllerSettingsError(
                    f"path segment {index} starts with heading {start[2]:.3f} rad but segment "
                    f"{index - 1} ends with heading {previous_end[2]:.3f} rad "
                    f"(difference {turn:.3g} rad)"
                )
            self._offsets.append(previous_end[2] - start[2] + turn)
        self._starts = [0.0]
        for segment in self.segments[:-1]:
            self._starts.append(self._starts[-1] + segment.length)
        self.length = self._starts[-1] + self.segments[-1].length
        self._head = self._end_pose(self._segment_point(0, 0.0))
        last = len(self.segments) - 1
        self._tail = self._end_pose(self._segment_point(last, self.segments[last].length)) if math.isfinite(
            self.length
        ) else None

    def _segment_point(self, index: int, local_gamma: float) -> PathFloats:
        x, y, psi, d1x, d1y, d1p, d2x, d2y, d2p = self.segments[index].evaluate_flat(local_gamma)
        return (x, y, psi + self._offsets[index], d1x, d1y, d1p, d2x, d2y, d2p)

    @staticmethod
    def _end_pose(point: PathFloats) -> tuple[float, float, float, float, float]:
        """(x, y, psi, cos psi, sin psi) at an end, for the tangent beyond it."""
        x, y, psi = point[:3]
        return x, y, psi, math.cos(psi), math.sin(psi)

    @staticmethod
    def _tangent_extension(end: tuple[float, float, float, float, float], distance: float) -> PathFloats:
        x, y, psi, c, s = end
        return (x + distance * c, y + distance * s, psi, c, s, 0.0, 0.0, 0.0, 0.0)

    def evaluate_flat(self, gamma: float) -> PathFloats:
        if gamma < 0.0:
            return self._tangent_extension(self._head, gamma)
        if self._tail is not None and gamma > self.length:
            return self._tangent_extension(self._tail, gamma - self.length)
        index = bisect.bisect_right(self._starts, gamma) - 1
        return self._segment_point(index, gamma - self._starts[index])


def lawnmower(
    origin: Sequence[float],
    heading: float,
    leg_length: float,
    spacing: float,
    legs: int,
    turn: str = "left",
) -> PathSequence:
    """Survey pattern: `legs` parallel straight legs `spacing` apart, joined by semicircles of
    radius spacing/2. The first turn goes to `turn` ("left" or "right"), then turns alternate
    so the pattern advances sideways.
    """
    if turn not in ("left", "right"):
        raise ControllerSettingsError(f"lawnmower turn must be 'left' or 'right', got {turn!r}")
    if isinstance(legs, bool) or not isinstance(legs, int) or legs < 1:
        raise ControllerSettingsError(f"lawnmower legs must be a positive integer, got {legs!r}")
    leg_length = _positive("lawnmower leg_length", leg_length)
    radius = _positive("lawnmower spacing", spacing) / 2
    side = 1.0 if turn == "left" else -1.0
    segments: list[DesiredPath] = [Line(origin, heading, leg_length)]
    for _ in range(legs - 1):
        end, _, _ = segments[-1].evaluate(segments[-1].length)
        x, y, psi = end
        normal = psi + side * math.pi / 2
        center = (x + radius * math.cos(normal), y + radius * math.sin(normal))
        arc = Arc(center, radius, start_angle=psi - side * math.pi / 2, sweep=side * math.pi)
        segments.append(arc)
        arc_end, _, _ = arc.evaluate(arc.length)
        segments.append(Line(arc_end[:2].tolist(), psi + side * math.pi, leg_length))
        side = -side
    return PathSequence(segments)
