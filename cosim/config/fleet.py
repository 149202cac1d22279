"""A generated fleet: a scenario's `fleet:` section, in place of a `vessels:` list.

The section names a vessel count, a formation pattern (each vessel's path and R) and where
the vessels start. It is expanded, before anything is validated, into the list of vessel
entries an author would have written: ids ``<id_prefix><n>`` with n = 1..count zero-padded to
the digits of count (v1..v3 for three vessels, v001..v100 for a hundred), each with `path`, `R`
and `initial: {x, y, psi}`. That list then goes through the scenario's own validation like any
other (fleet_defaults laid under every entry), so a generated fleet *is* the explicit fleet of
the same values, and the resolved scenario a log carries lists every vessel. Named topologies
(`graph.topology`) are laid over the generated order.

Patterns, vessel i = 0..count-1 (vessel i + 1 in the ids):

- ``concentric_circles``: circle of radius ``radius + i * spacing`` around `center`, and
  R_i = radius_i / radius, so that equal xi puts every vessel on one radius (the paper's
  section 7, whose leader is the innermost vessel);
- ``parallel_lines``: the line from ``origin + i * step`` along `heading`, R_i = 1, so that
  equal xi means abreast (`step` is a vector: across the heading for a line abreast, with a
  component along it for an echelon).

Starts: ``offset`` (the default: on the path's start point, heading along it) places each
vessel `along` metres ahead of its path's point at gamma = 0 and `lateral` metres to its left,
turned `heading` rad from the path's heading; ``line`` places vessel i at ``origin + i * step``
with heading `psi` (the paper's fleet: origin (60, 0), step (10, 10), psi = pi / 2).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, ValidationError, WrapValidator, model_validator

from cosim.config.fields import (
    Number,
    Point,
    PositiveInt,
    PositiveNumber,
    StrictModel,
    expected,
    located,
    pattern_text,
    suggestion,
    unknown_key,
)
from cosim.config.messages import first_problem
from cosim.config.paths import CirclePath, LinePath, PathSpecBase, build_path

FLEET_KEY = "fleet"
VESSELS_KEY = "vessels"


class ConcentricCircles(StrictModel):
    """Circles of radius `radius` + i `spacing` around `center`; R_i = radius_i / `radius`."""

    type: Literal["concentric_circles"] = "concentric_circles"
    center: Point = (0.0, 0.0)
    radius: PositiveNumber  # r0: the first vessel's circle (R = 1)
    spacing: PositiveNumber  # m between neighbouring circles
    direction: Literal["ccw", "cw"] = "ccw"
    start_angle: Number = 0.0

    def paths(self, count: int) -> Iterator[tuple[PathSpecBase, float]]:
        for i in range(count):
            radius = self.radius + i * self.spacing
            path = CirclePath(radius=radius, center=self.center, direction=self.direction, start_angle=self.start_angle)
            yield path, radius / self.radius


class ParallelLines(StrictModel):
    """Line i from `origin` + i `step` along `heading` (rad); R_i = 1."""

    type: Literal["parallel_lines"] = "parallel_lines"
    origin: Point = (0.0, 0.0)
    step: Point  # m from one line's start to the next one's
    heading: Number = 0.0
    length: PositiveNumber | None = None  # unbounded when null

    @model_validator(mode="after")
    def _lines_apart(self) -> ParallelLines:
        across = abs(-self.step[0] * math.sin(self.heading) + self.step[1] * math.cos(self.heading))
        if across < 1e-9 * max(1.0, math.hypot(*self.step)):
            raise located("expected a step across the heading: these lines would lie on one another", ("step",))
        return self

    def paths(self, count: int) -> Iterator[tuple[PathSpecBase, float]]:
        (x0, y0), (dx, dy) = self.origin, self.step
        for i in range(count):
            yield LinePath(start=(x0 + i * dx, y0 + i * dy), heading=self.heading, length=self.length), 1.0


class OffsetStart(StrictModel):
    """Every vessel `along` m ahead of its path's start point and `lateral` m to its left
    (negative: right), heading `heading` rad from the path's heading there."""

    type: Literal["offset"] = "offset"
    along: Number = 0.0
    lateral: Number = 0.0
    heading: Number = 0.0

    def pose(self, index: int, path: PathSpecBase) -> tuple[float, float, float]:
        x, y, psi, c, s = build_path(path).evaluate_flat(0.0)[:5]  # (c, s): the unit tangent
        return x + self.along * c - self.lateral * s, y + self.along * s + self.lateral * c, psi + self.heading


class LineStart(StrictModel):
    """Vessel i at `origin` + i `step`, heading `psi` (rad)."""

    type: Literal["line"] = "line"
    origin: Point
    step: Point
    psi: Number = 0.0

    def pose(self, index: int, path: PathSpecBase) -> tuple[float, float, float]:
        return self.origin[0] + index * self.step[0], self.origin[1] + index * self.step[1], self.psi


def _chooser(kinds: dict[str, type[BaseModel]], what: str, default: str | None = None):
    """A validator picking the model `type` names (our messages, not a pydantic union's)."""
    choices = ", ".join(repr(name) for name in kinds)

    def choose(value: Any, handler: Any) -> Any:
        if isinstance(value, tuple(kinds.values())):
            return value
        if not isinstance(value, Mapping):
            raise expected(f"{what}: a mapping with a 'type' key")
        kind = value.get("type", default)
        if kind is None:
            raise located(f"required key is missing: one of {choices}", ("type",))
        model = kinds.get(kind) if isinstance(kind, str) else None
        if model is None:
            hint = suggestion(kind, kinds) if isinstance(kind, str) else ""
            raise located(f"expected one of {choices}, got {kind!r}{hint}", ("type",))
        return model.model_validate(value)

    return WrapValidator(choose)


PATTERNS: dict[str, type[BaseModel]] = {"concentric_circles": ConcentricCircles, "parallel_lines": ParallelLines}
STARTS: dict[str, type[BaseModel]] = {"offset": OffsetStart, "line": LineStart}

IdPrefix = pattern_text(r"[A-Za-z0-9_]*", "an id prefix of letters, digits and '_'")


class FleetSpec(StrictModel):
    count: PositiveInt
    pattern: Annotated[ConcentricCircles | ParallelLines, _chooser(PATTERNS, "a formation pattern")]
    start: Annotated[OffsetStart | LineStart, _chooser(STARTS, "a start", default="offset")] = Field(
        default_factory=OffsetStart
    )
    id_prefix: IdPrefix = "v"

    def ids(self) -> list[str]:
        width = len(str(self.count))
        return [f"{self.id_prefix}{n:0{width}d}" for n in range(1, self.count + 1)]

    def vessel_entries(self) -> list[dict[str, Any]]:
        """The `vessels` list this fleet stands for, as plain YAML-like data."""
        entries = []
        for index, (vessel_id, (path, ratio)) in enumerate(zip(self.ids(), self.pattern.paths(self.count))):
            x, y, psi = self.start.pose(index, path)
            entries.append({
                "id": vessel_id,
                "path": path.model_dump(mode="json"),
                "R": ratio,
                "initial": {"x": x, "y": y, "psi": psi},
            })
        return entries


def _scenario_keys(keys: Iterable[str]) -> list[str]:
    """The scenario's keys as an author may write them: `fleet` beside `vessels`."""
    listed: list[str] = []
    for key in keys:
        listed.append(key)
        if key == VESSELS_KEY:
            listed.append(FLEET_KEY)
    return listed


def expand_fleet(data: Mapping[str, Any], keys: Iterable[str]) -> Mapping[str, Any]:
    """Scenario input `data` (whose valid keys are `keys`, besides `fleet`) with its `fleet`
    section replaced by the `vessels` list it generates; without one, `data` as it is."""
    valid = _scenario_keys(keys)
    for key in data:
        if key not in valid:
            raise unknown_key(key, valid)
    fleet = data.get(FLEET_KEY)
    vessels = data.get(VESSELS_KEY)
    if fleet is None:
        if vessels is None:
            raise located("required key is missing: a list of vessels, or a 'fleet' section to generate them", (VESSELS_KEY,))
        if FLEET_KEY not in data:
            return data
        return {key: value for key, value in data.items() if key != FLEET_KEY}
    if vessels is not None:
        raise located(
            "give either 'fleet' or 'vessels', not both: a generated fleet's vessels are not listed"
            " or set one by one (set the other to null to replace an inherited one)",
            (FLEET_KEY,),
        )
    try:
        spec = FleetSpec.model_validate(fleet)
    except ValidationError as error:
        loc, message = first_problem(error)
        raise located(message, (FLEET_KEY, *loc)) from None
    expanded = {key: value for key, value in data.items() if key != FLEET_KEY}
    expanded[VESSELS_KEY] = spec.vessel_entries()
    return expanded
