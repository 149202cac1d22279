"""Decoding a run log's messages in the tests, independently of the reader: the records by
parsing their embedded ros1msg schema, the Foxglove messages through the protobuf descriptors
the file carries (google.protobuf, not the SDK), and the official schema's rules checked on
each Foxglove message."""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory, unknown_fields
from mcap.reader import make_reader

_ROS1MSG_LINE = re.compile(r"^(int64|float64|[A-Za-z][A-Za-z0-9_]*/[A-Za-z][A-Za-z0-9_]*)(?:\[(\d+)\])? ([A-Za-z][A-Za-z0-9_]*)$")
_SEPARATOR = re.compile(r"^=+$")


def _ros1msg_types(schema: bytes) -> tuple[list[tuple[str, str, int]], dict[str, list[tuple[str, str, int]]]]:
    """The top-level fields and every nested type's fields, (name, type, count) each, as ROS 1
    concatenates a definition and its dependencies (`====` lines, then `MSG: <type>`)."""
    sections = [[]]
    for line in schema.decode().splitlines():
        if _SEPARATOR.match(line.strip()):
            sections.append([])
        else:
            sections[-1].append(line)
    parsed = []
    for lines in sections:
        name, fields = None, []
        for line in lines:
            if line.startswith("MSG: "):
                name = line[len("MSG: ") :].strip()
                continue
            line = line.split("#", 1)[0].strip()
            if line:
                match = _ROS1MSG_LINE.match(line)
                assert match, f"unexpected ros1msg line {line!r}"
                fields.append((match[3], match[1], int(match[2] or 0)))
        parsed.append((name, fields))
    (_, top), nested = parsed[0], dict(parsed[1:])
    return top, nested


def record_decoder(schema: bytes) -> Callable[[bytes], dict[str, Any]]:
    """A decoder for the project's flat records: int64 and float64 scalars and fixed arrays,
    and nested messages of those (decoded as dicts)."""
    top, nested = _ros1msg_types(schema)

    def size(fields: list[tuple[str, str, int]]) -> int:
        return sum(8 * max(count, 1) if kind in ("int64", "float64") else size(nested[kind]) for _, kind, count in fields)

    def decode_fields(fields: list[tuple[str, str, int]], data: bytes, position: int) -> tuple[dict[str, Any], int]:
        decoded: dict[str, Any] = {}
        for name, kind, count in fields:
            if kind in ("int64", "float64"):
                code = "q" if kind == "int64" else "d"
                values = struct.unpack_from(f"<{max(count, 1)}{code}", data, position)
                decoded[name] = values[0] if count == 0 else list(values)
                position += 8 * max(count, 1)
            else:
                assert count == 0, f"arrays of nested messages are not in the project's records: {name}"
                decoded[name], position = decode_fields(nested[kind], data, position)
        return decoded, position

    expected = size(top)

    def decode(data: bytes) -> dict[str, Any]:
        assert len(data) == expected, (len(data), expected)
        return decode_fields(top, data, 0)[0]

    return decode


def protobuf_class(name: str, schema: bytes) -> type:
    """The message class of a protobuf schema, from its FileDescriptorSet alone."""
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def protobuf_decoder(name: str, schema: bytes) -> Callable[[bytes], dict[str, Any]]:
    cls = protobuf_class(name, schema)

    def decode(data: bytes) -> dict[str, Any]:
        message = cls.FromString(data)
        assert len(unknown_fields.UnknownFieldSet(message)) == 0, f"{name}: fields the schema does not have"
        return json_format.MessageToDict(
            message, preserving_proto_field_name=True, always_print_fields_with_no_presence=True,
            use_integers_for_enums=True,
        ) | {"_message": message}

    return decode


def decoder(schema_name: str, schema_encoding: str, schema: bytes) -> Callable[[bytes], dict[str, Any]]:
    if schema_encoding == "ros1msg":
        return record_decoder(schema)
    assert schema_encoding == "protobuf", schema_encoding
    return protobuf_decoder(schema_name, schema)


def messages(path: Path) -> Iterator[tuple[Any, Any, Any, dict[str, Any]]]:
    """(schema, channel, message, decoded) of every message, in file order."""
    decoders: dict[int, Callable[[bytes], dict[str, Any]]] = {}
    with open(path, "rb") as stream:
        for schema, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            if schema.id not in decoders:
                decoders[schema.id] = decoder(schema.name, schema.encoding, schema.data)
            yield schema, channel, message, decoders[schema.id](message.data)


def conformance_problems(message: Any, where: str = "") -> list[str]:
    """What a decoded Foxglove protobuf message breaks of the official schema's meaning: every
    number finite, every time stamp's nanoseconds below a second, every frame id and entity id
    set, colours in [0, 1], rotations unit quaternions."""
    problems = []
    for field, value in message.ListFields():
        path = f"{where}.{field.name}"
        values = value if field.is_repeated else [value]
        for index, item in enumerate(values):
            at = f"{path}[{index}]" if field.is_repeated else path
            if field.type == field.TYPE_MESSAGE:
                problems += conformance_problems(item, at)
            elif field.type in (field.TYPE_DOUBLE, field.TYPE_FLOAT) and not math.isfinite(item):
                problems.append(f"{at} = {item}")
    kind = message.DESCRIPTOR.full_name
    if kind == "google.protobuf.Timestamp" and not 0 <= message.nanos < 1_000_000_000:
        problems.append(f"{where}: nanos {message.nanos}")
    if kind == "foxglove.FrameTransform" and not (message.parent_frame_id and message.child_frame_id):
        problems.append(f"{where}: a frame id is empty")
    if kind == "foxglove.SceneEntity" and not (message.frame_id and message.id):
        problems.append(f"{where}: frame_id or id is empty")
    if kind == "foxglove.Color" and not all(0.0 <= c <= 1.0 for c in (message.r, message.g, message.b, message.a)):
        problems.append(f"{where}: colour outside [0, 1]")
    if kind == "foxglove.Quaternion":
        norm = math.sqrt(message.x**2 + message.y**2 + message.z**2 + message.w**2)
        if not math.isclose(norm, 1.0, rel_tol=1e-9):
            problems.append(f"{where}: quaternion of norm {norm}")
    return problems
