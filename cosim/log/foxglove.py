"""Foxglove's well-known messages of a run, built from the SDK's typed classes (`foxglove.messages`),
so each one conforms to the official schema by construction (the SDK encodes them as protobuf).
The one Foxglove message of every step, /tf, is encoded in C instead (`cosim/log/_step.c`), as
the SDK's encoder writes it.

Frames: `world` is the inertial frame with z up; vessel `i` has frame `vessel_<i>`, rotated
about z by its heading `psi`, so body x points along the bow. The hull outline and label live
in `/scene/vessels` (locked to the vessel frames, so written once), the desired paths in
`/scene/paths`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from foxglove.messages import (
    Color,
    Duration,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector3,
)

# The first colours of matplotlib's default cycle ("tab10"), so the Foxglove scene and the
# figures of cosim.plots colour each vessel alike.
_PALETTE_HEX = ("1f77b4", "ff7f0e", "2ca02c", "d62728", "9467bd", "8c564b", "e377c2", "7f7f7f", "bcbd22", "17becf")

# A small boat's outline in its body frame [m] (bow at +x); the paper's vessels weigh ~420 kg.
HULL_LENGTH = 4.0
HULL_BEAM = 1.6
HULL_OUTLINE = (
    (0.5 * HULL_LENGTH, 0.0),
    (0.15 * HULL_LENGTH, 0.5 * HULL_BEAM),
    (-0.5 * HULL_LENGTH, 0.5 * HULL_BEAM),
    (-0.5 * HULL_LENGTH, -0.5 * HULL_BEAM),
    (0.15 * HULL_LENGTH, -0.5 * HULL_BEAM),
)
_LABEL_HEIGHT = 2.0  # m above the water, so the label does not hide the hull
FOREVER = Duration(sec=0, nsec=0)  # a lifetime of zero keeps an entity until it is replaced


def _origin() -> Pose:
    return Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def vessel_rgb(index: int) -> tuple[float, float, float]:
    hex_rgb = _PALETTE_HEX[index % len(_PALETTE_HEX)]
    r, g, b = (int(hex_rgb[k : k + 2], 16) / 255.0 for k in (0, 2, 4))
    return r, g, b


def stamp(log_time_ns: int) -> Timestamp:
    """Foxglove time {sec, nsec} of a log time in integer nanoseconds."""
    sec, nsec = divmod(log_time_ns, 1_000_000_000)
    return Timestamp(sec=sec, nsec=nsec)


def _line(
    kind: LinePrimitiveLineType, points: Iterable[Sequence[float]], thickness: float, scale_invariant: bool, color: Color,
) -> LinePrimitive:
    """A line in the entity's frame through (x, y) points on the water (z = 0)."""
    return LinePrimitive(
        type=kind,
        pose=_origin(),
        thickness=thickness,
        scale_invariant=scale_invariant,
        points=[Point3(x=px, y=py, z=0.0) for px, py in points],
        color=color,
    )


def vessel_entity(timestamp: Timestamp, vessel_frame: str, vessel_id: str, rgb: tuple[float, float, float]) -> SceneEntity:
    """The hull outline and id label, drawn in the vessel's own frame and locked to it.

    Written once: Foxglove moves it with the vessel's `/tf` transform, so no step repeats it.
    """
    return SceneEntity(
        timestamp=timestamp,
        frame_id=vessel_frame,
        id=vessel_id,
        lifetime=FOREVER,
        frame_locked=True,
        lines=[_line(LinePrimitiveLineType.LineLoop, HULL_OUTLINE, 0.15, False, Color(r=rgb[0], g=rgb[1], b=rgb[2], a=1.0))],
        texts=[
            TextPrimitive(
                pose=Pose(position=Vector3(x=0.0, y=0.0, z=_LABEL_HEIGHT), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                billboard=True,
                font_size=14.0,
                scale_invariant=True,
                color=Color(r=rgb[0], g=rgb[1], b=rgb[2], a=1.0),
                text=vessel_id,
            )
        ],
    )


def path_entity(timestamp: Timestamp, frame: str, vessel_id: str, rgb: tuple[float, float, float], points: np.ndarray) -> SceneEntity:
    """A vessel's desired path as a line strip that stays for the whole run (lifetime 0)."""
    return SceneEntity(
        timestamp=timestamp,
        frame_id=frame,
        id=vessel_id,
        lifetime=FOREVER,
        frame_locked=False,
        lines=[_line(LinePrimitiveLineType.LineStrip, points.tolist(), 2.0, True, Color(r=rgb[0], g=rgb[1], b=rgb[2], a=0.6))],
    )


def scene_update(entities: list[SceneEntity]) -> SceneUpdate:
    return SceneUpdate(deletions=[], entities=entities)


def error_entry(timestamp: Timestamp, message: str, name: str) -> Log:
    return Log(timestamp=timestamp, level=LogLevel.Error, message=message, name=name, file="", line=0)
