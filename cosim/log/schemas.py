"""JSON Schemas of every channel in a run log.

Foxglove recognises its well-known message types by schema *name* (`foxglove.SceneUpdate`, ...);
the schema text itself drives its message-path completion and plotting, and Foxglove's JSON Schema
parser accepts neither `$ref` nor a list of types, so every sub-schema is written out inline with
exactly one `type`. The field names follow Foxglove's published schemas; only the fields this
project writes are described.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

Schema = dict[str, Any]

FRAME_TRANSFORM_NAME = "foxglove.FrameTransform"
FRAME_TRANSFORMS_NAME = "foxglove.FrameTransforms"
SCENE_UPDATE_NAME = "foxglove.SceneUpdate"
LOG_NAME = "foxglove.Log"
VESSEL_RECORD_NAME = "cosim.VesselRecord"
FLEET_RECORD_NAME = "cosim.FleetRecord"
EDGE_MESSAGE_NAME = "cosim.EdgeMessage"


def _number(description: str) -> Schema:
    return {"type": "number", "description": description}


def _object(title: str, description: str, properties: Mapping[str, Schema]) -> Schema:
    return {"title": title, "description": description, "type": "object", "properties": dict(properties)}


def _array(description: str, items: Schema) -> Schema:
    return {"type": "array", "description": description, "items": items}


def _enum(title: str, description: str, members: Mapping[str, int]) -> Schema:
    return {
        "title": title,
        "description": description,
        "oneOf": [{"title": name, "const": value} for name, value in members.items()],
    }


def _time(description: str) -> Schema:
    return {
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
    }


def _duration(description: str) -> Schema:
    return {
        "type": "object",
        "title": "duration",
        "description": description,
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
    }


def _xyz(title: str, description: str) -> Schema:
    return _object(title, description, {axis: _number(f"{axis} coordinate") for axis in "xyz"})


def _quaternion(description: str) -> Schema:
    return _object("foxglove.Quaternion", description, {part: _number(f"{part} value") for part in "xyzw"})


def _pose(description: str) -> Schema:
    return _object(
        "foxglove.Pose",
        description,
        {
            "position": _xyz("foxglove.Vector3", "Position in 3D space"),
            "orientation": _quaternion("Orientation in 3D space"),
        },
    )


def _color(description: str) -> Schema:
    return _object("foxglove.Color", description, {part: _number(f"{part} value between 0 and 1") for part in "rgba"})


def _line_primitive() -> Schema:
    return _object(
        "foxglove.LinePrimitive",
        "A series of points connected by lines",
        {
            "type": _enum(
                "foxglove.LineType",
                "Drawing primitive to use for lines",
                {"LINE_STRIP": 0, "LINE_LOOP": 1, "LINE_LIST": 2},
            ),
            "pose": _pose("Origin of the lines relative to the entity's frame"),
            "thickness": _number("Line thickness"),
            "scale_invariant": {"type": "boolean", "description": "Thickness in screen pixels (true) or metres (false)"},
            "points": _array("Points along the line", _xyz("foxglove.Point3", "A point in 3D space")),
            "color": _color("Solid colour of the whole line"),
        },
    )


def _text_primitive() -> Schema:
    return _object(
        "foxglove.TextPrimitive",
        "A text label",
        {
            "pose": _pose("Position of the centre of the text box"),
            "billboard": {"type": "boolean", "description": "Always face the camera"},
            "font_size": _number("Font size (height of one line of text)"),
            "scale_invariant": {"type": "boolean", "description": "Font size in screen pixels (true) or metres (false)"},
            "color": _color("Colour of the text"),
            "text": {"type": "string", "description": "Text"},
        },
    )


def _scene_entity() -> Schema:
    return _object(
        "foxglove.SceneEntity",
        "A visual element of the 3D scene, made of primitives sharing one frame",
        {
            "timestamp": _time("Timestamp of the entity"),
            "frame_id": {"type": "string", "description": "Frame of reference"},
            "id": {"type": "string", "description": "Identifier; replaces a prior entity with the same id on the topic"},
            "lifetime": _duration("Time after which the entity is removed; zero keeps it until replaced"),
            "frame_locked": {"type": "boolean", "description": "Follow the frame as it moves"},
            "lines": _array("Line primitives", _line_primitive()),
            "texts": _array("Text primitives", _text_primitive()),
        },
    )


FRAME_TRANSFORM: Schema = _object(
    FRAME_TRANSFORM_NAME,
    "A transform between two reference frames in 3D space",
    {
        "timestamp": _time("Timestamp of the transform"),
        "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
        "child_frame_id": {"type": "string", "description": "Name of the child frame"},
        "translation": _xyz("foxglove.Vector3", "Translation component of the transform"),
        "rotation": _quaternion("Rotation component of the transform"),
    },
)

FRAME_TRANSFORMS: Schema = _object(
    FRAME_TRANSFORMS_NAME,
    "An array of FrameTransform messages: every vessel's pose of one step in one message",
    {"transforms": _array("Array of transforms", FRAME_TRANSFORM)},
)

SCENE_UPDATE: Schema = _object(
    SCENE_UPDATE_NAME,
    "An update to the entities displayed in a 3D scene",
    {
        "deletions": _array(
            "Scene entities to delete",
            _object(
                "foxglove.SceneEntityDeletion",
                "Command to remove previously published entities",
                {
                    "timestamp": _time("Only matching entities earlier than this are deleted"),
                    "type": _enum("foxglove.SceneEntityDeletionType", "Type of deletion", {"MATCHING_ID": 0, "ALL": 1}),
                    "id": {"type": "string", "description": "Identifier to match for MATCHING_ID"},
                },
            ),
        ),
        "entities": _array("Scene entities to add or replace", _scene_entity()),
    },
)

LOG: Schema = _object(
    LOG_NAME,
    "A log message",
    {
        "timestamp": _time("Timestamp of the log message"),
        "level": _enum(
            "foxglove.LogLevel",
            "Log level",
            {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5},
        ),
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
)


def _value(length: int, description: str) -> Schema:
    """A scalar for length 1, else a fixed-length array: how records store vectors."""
    if length == 1:
        return _number(description)
    return {
        "type": "array",
        "description": description,
        "items": {"type": "number"},
        "minItems": length,
        "maxItems": length,
    }


def _step_record(title: str, description: str, fields: Mapping[str, Schema]) -> Schema:
    properties: dict[str, Schema] = {
        "tick": {"type": "integer", "minimum": 0, "description": "Lockstep clock tick"},
        "t": _number("Simulation time [s]"),
        **fields,
    }
    schema = _object(title, description, properties)
    schema["required"] = list(properties)
    return schema


def vessel_record(fields: Mapping[str, int]) -> Schema:
    return _step_record(
        VESSEL_RECORD_NAME,
        "One vessel's state, inputs, errors and estimates at one step",
        {name: _value(length, name) for name, length in fields.items()},
    )


def fleet_record(fields: Mapping[str, int]) -> Schema:
    return _step_record(
        FLEET_RECORD_NAME,
        "Fleet-wide cooperation quantities at one step",
        {name: _value(length, name) for name, length in fields.items()},
    )


#: What the extra edge fields of a run with link models say.
EDGE_FIELD_DESCRIPTIONS = {
    "dropped": "1 if the link model dropped the message sent at this tick, else 0",
    "age": "Age in ticks of the value the receiver used (sent at tick - age); null: nothing received yet",
}


def edge_message(payload_length: int, extra: Mapping[str, int] | None = None) -> Schema:
    """Without link models: the message sent and delivered at this tick. With them (`extra`
    fields, `dropped` and `age`): `value` is what the receiver used at this tick (null: nothing
    received yet), sent at tick - age."""
    fields: dict[str, Schema] = {
        "tick_sent": {"type": "integer", "minimum": 0, "description": "Tick at which the sender published it"},
        "value": _value(payload_length, "Payload"),
    }
    for name, length in (extra or {}).items():
        fields[name] = _value(length, EDGE_FIELD_DESCRIPTIONS.get(name, name))
    return _step_record(
        EDGE_MESSAGE_NAME,
        "A message delivered over one directed edge of the communication graph at this step",
        fields,
    )
