"""Messages in Foxglove's well-known shapes (JSON encoding), so the Foxglove app draws the fleet.

Frames: `world` is the inertial frame with z up; vessel `i` has frame `vessel_<i>`, rotated
about z by its heading `psi`, so body x points along the bow. The hull outline and label live
in `/scene/vessels` (locked to the vessel frames, so written once), the desired paths in
`/scene/paths`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

Message = dict[str, Any]

# The first colours of matplotlib's default cycle ("tab10"), so the Foxglove scene and the
# figures of cosim.plots colour each vessel alike.
_PALETTE_HEX = ("1f77b4", "ff7f0e", "2ca02c", "d62728", "9467bd", "8c564b", "e377c2", "7f7f7f", "bcbd22", "17becf")

# A small boat's outline in its body frame [m] (bow at +x); the paper's vessels weigh ~420 kg.
HULL_LENGTH = 4.0
HULL_BEAM = 1.6
_HULL_OUTLINE = (
    (0.5 * HULL_LENGTH, 0.0),
    (0.15 * HULL_LENGTH, 0.5 * HULL_BEAM),
    (-0.5 * HULL_LENGTH, 0.5 * HULL_BEAM),
    (-0.5 * HULL_LENGTH, -0.5 * HULL_BEAM),
    (0.15 * HULL_LENGTH, -0.5 * HULL_BEAM),
)
_HULL_POINTS = [{"x": px, "y": py, "z": 0.0} for px, py in _HULL_OUTLINE]
_LABEL_HEIGHT = 2.0  # m above the water, so the label does not hide the hull

LINE_STRIP = 0
LINE_LOOP = 1
LOG_ERROR = 4
FOREVER = {"sec": 0, "nsec": 0}
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_ORIGIN_POSE = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": _IDENTITY}


def vessel_color(index: int) -> Message:
    hex_rgb = _PALETTE_HEX[index % len(_PALETTE_HEX)]
    r, g, b = (int(hex_rgb[k : k + 2], 16) / 255.0 for k in (0, 2, 4))
    return {"r": r, "g": g, "b": b, "a": 1.0}


def stamp(log_time_ns: int) -> Message:
    """Foxglove time {sec, nsec} of a log time in integer nanoseconds."""
    sec, nsec = divmod(log_time_ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def heading_quaternion(psi: float) -> Message:
    """Rotation about z by psi, as the unit quaternion (x, y, z, w)."""
    half = 0.5 * psi
    if not math.isfinite(half):  # a diverged run: no rotation to draw (written as null)
        return {"x": 0.0, "y": 0.0, "z": math.nan, "w": math.nan}
    return {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}


def frame_transform(timestamp: Message, parent: str, child: str, x: float, y: float, psi: float) -> Message:
    return {
        "timestamp": timestamp,
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": {"x": x, "y": y, "z": 0.0},
        "rotation": heading_quaternion(psi),
    }


def vessel_entity(timestamp: Message, vessel_frame: str, vessel_id: str, color: Message) -> Message:
    """The hull outline and id label, drawn in the vessel's own frame and locked to it.

    Written once: Foxglove moves it with the vessel's `/tf` transform, so no step repeats it.
    """
    return {
        "timestamp": timestamp,
        "frame_id": vessel_frame,
        "id": vessel_id,
        "lifetime": FOREVER,
        "frame_locked": True,
        "lines": [
            {
                "type": LINE_LOOP,
                "pose": _ORIGIN_POSE,
                "thickness": 0.15,
                "scale_invariant": False,
                "points": _HULL_POINTS,
                "color": color,
            }
        ],
        "texts": [
            {
                "pose": {"position": {"x": 0.0, "y": 0.0, "z": _LABEL_HEIGHT}, "orientation": _IDENTITY},
                "billboard": True,
                "font_size": 14.0,
                "scale_invariant": True,
                "color": color,
                "text": vessel_id,
            }
        ],
    }


def path_entity(timestamp: Message, frame: str, vessel_id: str, color: Message, points: np.ndarray) -> Message:
    """A vessel's desired path as a line strip that stays for the whole run (lifetime 0)."""
    return {
        "timestamp": timestamp,
        "frame_id": frame,
        "id": vessel_id,
        "lifetime": FOREVER,
        "frame_locked": False,
        "lines": [
            {
                "type": LINE_STRIP,
                "pose": _ORIGIN_POSE,
                "thickness": 2.0,
                "scale_invariant": True,
                "points": [{"x": px, "y": py, "z": 0.0} for px, py in points.tolist()],
                "color": {**color, "a": 0.6},
            }
        ],
        "texts": [],
    }


def scene_update(entities: list[Message]) -> Message:
    return {"deletions": [], "entities": entities}


def log_entry(timestamp: Message, level: int, message: str, name: str) -> Message:
    return {"timestamp": timestamp, "level": level, "message": message, "name": name, "file": "", "line": 0}
