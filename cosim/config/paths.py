"""Desired paths as scenario data: one model per `type`, chosen by the `type` key.

The geometry lives in `agents.paths`; `build_path` turns a spec into that library's
object, which is also how a scenario check finds paths that cannot exist (a sequence
whose segments do not join).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import SerializeAsAny, WrapValidator, field_validator

from agents import paths
from agents.paths import DesiredPath
from cosim.config.fields import (
    Number,
    Point,
    PositiveInt,
    PositiveNumber,
    StrictModel,
    expected,
    model_for_type,
)


class PathSpecBase(StrictModel):
    type: str

    def describe(self) -> str:
        """A few words for summaries, e.g. "circle r=30 m ccw"."""
        raise NotImplementedError


class CirclePath(PathSpecBase):
    """Full circle, travelled for ever from polar angle `start_angle` (rad, at the centre)."""

    type: Literal["circle"] = "circle"
    radius: PositiveNumber
    center: Point = (0.0, 0.0)
    direction: Literal["ccw", "cw"] = "ccw"
    start_angle: Number = 0.0

    def describe(self) -> str:
        return f"circle r={self.radius:g} m {self.direction}"


class ArcPath(PathSpecBase):
    """Arc from polar angle `start_angle` sweeping the signed angle `sweep` (positive: ccw)."""

    type: Literal["arc"] = "arc"
    center: Point = (0.0, 0.0)
    radius: PositiveNumber
    start_angle: Number = 0.0
    sweep: Number

    @field_validator("sweep")
    @classmethod
    def _non_zero(cls, value: float) -> float:
        if value == 0.0:
            raise expected("a non-zero angle in rad (positive: counter-clockwise)")
        return value

    def describe(self) -> str:
        return f"arc r={self.radius:g} m sweep {self.sweep:g} rad"


class LinePath(PathSpecBase):
    """Straight line from `start` along `heading` (rad); unbounded when `length` is null."""

    type: Literal["line"] = "line"
    start: Point = (0.0, 0.0)
    heading: Number = 0.0
    length: PositiveNumber | None = None

    def describe(self) -> str:
        extent = "unbounded" if self.length is None else f"{self.length:g} m"
        return f"line heading {self.heading:g} rad, {extent}"


class LawnmowerPath(PathSpecBase):
    """`legs` parallel legs `spacing` apart joined by half circles; the first turn is `turn`."""

    type: Literal["lawnmower"] = "lawnmower"
    origin: Point = (0.0, 0.0)
    heading: Number = 0.0
    leg_length: PositiveNumber
    spacing: PositiveNumber
    legs: PositiveInt
    turn: Literal["left", "right"] = "left"

    def describe(self) -> str:
        return f"lawnmower {self.legs} legs of {self.leg_length:g} m, {self.spacing:g} m apart"


def _non_empty(value: Any, handler: Any) -> Any:
    if isinstance(value, (list, tuple)) and not value:
        raise expected("a list of at least one path")
    return handler(value)


class SequencePath(PathSpecBase):
    """Segments joined end to start (each must start where and how the previous one ends)."""

    type: Literal["sequence"] = "sequence"
    segments: Annotated[tuple[PathSpec, ...], WrapValidator(_non_empty)]

    def describe(self) -> str:
        return "sequence of " + ", ".join(segment.type for segment in self.segments)


PATH_TYPES: dict[str, type[PathSpecBase]] = {
    "circle": CirclePath,
    "arc": ArcPath,
    "line": LinePath,
    "lawnmower": LawnmowerPath,
    "sequence": SequencePath,
}


def _choose_path_model(value: Any, handler: Any) -> PathSpecBase:
    """Validate a path by the model its `type` names (a discriminated union with our messages)."""
    if isinstance(value, PathSpecBase):
        return value
    return model_for_type(value, PATH_TYPES, "a path: a mapping with a 'type' key").model_validate(value)


PathSpec = Annotated[SerializeAsAny[PathSpecBase], WrapValidator(_choose_path_model)]
SequencePath.model_rebuild()


def build_path(spec: PathSpecBase) -> DesiredPath:
    """The `agents.paths` object a spec describes (raises that library's ControllerSettingsError)."""
    if isinstance(spec, CirclePath):
        return paths.Circle(spec.radius, spec.center, spec.direction == "cw", spec.start_angle)
    if isinstance(spec, ArcPath):
        return paths.Arc(spec.center, spec.radius, spec.start_angle, spec.sweep)
    if isinstance(spec, LinePath):
        return paths.Line(spec.start, spec.heading, math.inf if spec.length is None else spec.length)
    if isinstance(spec, LawnmowerPath):
        return paths.lawnmower(
            spec.origin, spec.heading, spec.leg_length, spec.spacing, spec.legs, spec.turn
        )
    if isinstance(spec, SequencePath):
        return paths.PathSequence([build_path(segment) for segment in spec.segments])
    raise TypeError(f"no path builder for {type(spec).__name__}")
