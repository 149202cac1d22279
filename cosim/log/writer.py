"""Write one run to one MCAP file: the scenario, every vessel's record per step, the network's
traffic, and Foxglove channels that show the fleet moving.

Timestamps are simulation time (log_time = publish_time = round(t * 1e9) ns). Chunks end only
where a step ends, and every `flush_every` steps the chunk is finished and handed to the OS, so
a killed run leaves a file whose linear scan recovers every step up to the last flush.
`finish_on_signals` turns SIGTERM/SIGINT into a clean close (summary and footer written).
"""

from __future__ import annotations

import json
import math
import operator
import re
import signal
import threading
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from itertools import accumulate
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

import numpy as np
import pydantic_core
from mcap.writer import CompressionType, Writer
from pydantic_core import core_schema

from cosim import __version__
from cosim.errors import CosimError
from cosim.log import foxglove, schemas, topics

LIBRARY = f"cosim-fleet {__version__}"
JSON = "json"
JSONSCHEMA = "jsonschema"

_POSE_FIELDS = ("x", "y", "psi")
_RESERVED_FIELDS = ("tick", "t")
_STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)
# Larger than any chunk can grow: the mcap writer must never cut a chunk in the middle of a
# step, chunks end only in `_flush`.
_UNBOUNDED_CHUNK = 2**62
# Chunks hold one or a few steps (a few kB of JSON each): lz4 halves them and is the cheapest
# per chunk (zstd shrinks them a little more but costs ~20 % more write time per step).
_COMPRESSION = CompressionType.LZ4

_encoder = json.JSONEncoder(separators=(",", ":"), allow_nan=False)

Value = float | np.ndarray
Record = Mapping[str, Value]


def _finite_or_null(item: Any) -> Any:
    if isinstance(item, float):
        return item if math.isfinite(item) else None
    if isinstance(item, dict):
        return {key: _finite_or_null(value) for key, value in item.items()}
    if isinstance(item, list):
        return [_finite_or_null(value) for value in item]
    return item


def _to_json(message: dict[str, Any]) -> bytes:
    """Compact JSON; float repr round-trips float64 exactly.

    JSON has no NaN or infinity (and Foxglove's parser rejects them), so a non-finite value
    is written as null; the reader turns null back into NaN.
    """
    try:
        return _encoder.encode(message).encode()
    except ValueError:
        return _encoder.encode(_finite_or_null(message)).encode()


def _field_value(owner: str, name: str, length: int, value: Value) -> float | list[float]:
    if length == 1:
        return float(value)
    if type(value) is list and len(value) == length:
        return value  # already plain floats (a decoded record)
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (length,):
        raise ValueError(f"{owner}: field {name!r} has shape {array.shape}, expected ({length},)")
    return array.tolist()


def _record_format(fields: Mapping[str, int], tick_slot: str, number_slot: str) -> str:
    """A record's compact JSON as a %-format: the tick, the time, then every field's numbers."""
    parts = ['{"tick":', tick_slot, ',"t":', number_slot]
    for name, length in fields.items():
        slot = number_slot if length == 1 else "[" + ",".join([number_slot] * length) + "]"
        parts.append(f",{json.dumps(name).replace('%', '%%')}:{slot}")
    return "".join(parts) + "}"


# pydantic_core's JSON writer gives every finite float the shortest digits that round-trip, as
# float.__repr__ (and so json) does, and the same text, except in two ranges: a one-digit
# exponent ("1e-7" where repr writes "1e-07") and magnitudes in [1e-5, 1e-4), written without
# an exponent ("0.00001234" where repr writes "1.234e-05"). Both are rewritten here.
_NO_EXPONENT_E05 = re.compile(rb"0\.0000([1-9])(\d*)")


def _two_digit_exponents(text: bytes) -> bytes:
    """1e-7 -> 1e-07 in a JSON array of numbers (a find loop: exponents are few, and memchr
    beats a regular expression's scan of the whole step)."""
    pieces = []
    start = 0
    at = text.find(b"e")
    while at >= 0:
        if text[at + 3] in b",]":  # e, sign, one digit, end of the number
            pieces += (text[start : at + 2], b"0")
            start = at + 2
        at = text.find(b"e", at + 3)
    if not pieces:
        return text
    pieces.append(text[start:])
    return b"".join(pieces)


def _with_exponent_e05(match: re.Match[bytes]) -> bytes:
    if match.string[match.start() - 1] in b"0123456789.":  # inside a longer number, e.g. 10.00001
        return match.group()
    first, rest = match.groups()
    return first + (b"." + rest if rest else b"") + b"e-05"


# A number of each shape the text of a float takes, to check the rewriting above once against
# float.__repr__ itself (a pydantic_core that formats differently turns the packed path off).
_PROBE_FLOATS = (
    0.0, -0.0, 1.0, 0.1, 1 / 3, -300.0, 10.00001, 1e-4, -1.5e-5, 1e-5, 9.9e-6, 1e-7, 1.234e-10, 5e-324,
    2.2250738585072014e-308, 1e15, 9999999999999998.0, 1e16, -1.5e17, 1e22, 1.7976931348623157e308,
)


class _NumberTexts:
    """Each number of a packed step as the JSON text `_to_json` writes for it, ~10x faster than
    float.__repr__: a step's numbers are most of what the orchestrator spends per tick.

    The step's first `ints` numbers are integers, the rest floats; a typed serializer skips
    pydantic's type inference.
    """

    def __init__(self, ints: int) -> None:
        items = [core_schema.int_schema()] * ints + [core_schema.float_schema()]
        schema = core_schema.tuple_schema(items, variadic_item_index=ints)
        self._serializer = pydantic_core.SchemaSerializer(schema, core_schema.CoreConfig(ser_json_inf_nan="null"))
        self._matches_repr = True  # to run the probe through __call__
        probe = (*range(ints), *_PROBE_FLOATS)
        self._matches_repr = self(probe) == [str(number).encode() for number in probe]

    def __call__(self, numbers: tuple[float, ...]) -> list[bytes] | None:
        """None when a number is not finite (JSON has no NaN or infinity: the general path writes
        null), or if this pydantic_core's text cannot be made float.__repr__'s."""
        if not self._matches_repr:
            return None
        text = self._serializer.to_json(numbers)
        if b"l" in text:  # null
            return None
        if b"e" in text:
            text = _two_digit_exponents(text)
        if b"0.0000" in text:
            text = _NO_EXPONENT_E05.sub(_with_exponent_e05, text)
        return text[1:-1].split(b",")


class _RecordTemplate:
    """A record's JSON written by one %-format: the text `_to_json` gives, several times faster.

    Records are written for every vessel at every step, where json.dumps of a dict was the
    largest cost of a run. Anything unusual (a missing field, a wrong length, a non-finite
    value) returns None, and the caller takes the general path with its precise errors.
    """

    def __init__(self, fields: Mapping[str, int]) -> None:
        self.fields = dict(fields)
        self.template = _record_format(self.fields, "%d", "%r")

    def encode(self, values: Record, tick: int, t: float) -> bytes | None:
        if len(values) != len(self.fields):
            return None
        flat: list[float] = [t]
        try:
            for name, length in self.fields.items():
                value = values[name]
                if length == 1:
                    flat.append(float(value))
                    continue
                items = value.tolist() if isinstance(value, np.ndarray) else [float(item) for item in value]
                if len(items) != length:
                    return None
                flat.extend(items)
        except (KeyError, TypeError, ValueError):
            return None
        if not math.isfinite(sum(flat)):
            return None
        return (self.template % (tick, *flat)).encode()


def _fields_of(fields: Mapping[str, int], flat: Sequence[float]) -> dict[str, float | list[float]]:
    """Flat values as a record: scalars as floats, vectors as lists (as `RecordLayout.decode` gives)."""
    record: dict[str, float | list[float]] = {}
    for (name, length), start in zip(fields.items(), accumulate(fields.values(), initial=0)):
        record[name] = flat[start] if length == 1 else list(flat[start : start + length])
    return record


def _stop_exception(signum: int) -> BaseException:
    if signum == signal.SIGINT:
        return KeyboardInterrupt()
    return SystemExit(128 + signum)


@dataclass(frozen=True)
class _VesselChannels:
    vessel_id: str
    frame: str
    color: dict[str, float]
    record_channel: int


@dataclass(frozen=True)
class _EdgeChannel:
    rank: int
    channel: int


class _PackedStep:
    """A whole step's messages from its numbers in one flat tuple, by one %-format.

    The tuple is [tick, sec, nsec, tick_sent, t, vessel values..., fleet values..., edge values...,
    sin(psi/2) per vessel..., cos(psi/2) per vessel...]; every number is formatted once
    (`_NumberTexts`) and the template picks each message's numbers. Messages come out
    separated by newlines, which compact JSON never contains.
    """

    TICK, SEC, NSEC, TICK_SENT, T = range(5)
    HEAD = 5
    _texts = _NumberTexts(ints=4)  # tick, sec, nsec and tick_sent

    def __init__(
        self,
        vessels: Sequence[_VesselChannels],
        vessel_fields: Mapping[str, int],
        fleet_fields: Mapping[str, int],
        edge_count: int,
        payload_length: int,
    ) -> None:
        count = len(vessels)
        self.record_length = sum(vessel_fields.values())
        self.vessel_length = count * self.record_length
        self.fleet_length = sum(fleet_fields.values())
        self.edge_length = edge_count * payload_length
        fleet_start = self.HEAD + self.vessel_length
        edge_start = fleet_start + self.fleet_length
        sin_start = edge_start + self.edge_length
        offsets = dict(zip(vessel_fields, accumulate(vessel_fields.values(), initial=0)))
        record_starts = [index * self.record_length for index in range(count)]
        self.psi_at = [start + offsets["psi"] for start in record_starts]

        texts: list[str] = []
        slots: list[int] = []
        record = _record_format(vessel_fields, "%s", "%s")
        for start in record_starts:
            texts.append(record)
            slots += [self.TICK, self.T, *range(self.HEAD + start, self.HEAD + start + self.record_length)]
        texts.append(foxglove.frame_transforms_template(topics.WORLD_FRAME, [vessel.frame for vessel in vessels]))
        for index, start in enumerate(record_starts):
            x_at, y_at = (self.HEAD + start + offsets[name] for name in ("x", "y"))
            slots += [self.SEC, self.NSEC, x_at, y_at, sin_start + index, sin_start + count + index]
        texts.append(_record_format(fleet_fields, "%s", "%s"))
        slots += [self.TICK, self.T, *range(fleet_start, edge_start)]
        edge = _record_format({"tick_sent": 1, "value": payload_length}, "%s", "%s")
        for rank in range(edge_count):
            start = edge_start + rank * payload_length
            texts.append(edge)
            slots += [self.TICK, self.T, self.TICK_SENT, *range(start, start + payload_length)]
        self.template = "\n".join(texts).encode("ascii")
        self.pick = operator.itemgetter(*slots)

    def encode(
        self, tick: int, t: float, sec: int, nsec: int, tick_sent: int,
        vessels: Sequence[float], fleet: Sequence[float], edges: Sequence[float],
    ) -> list[bytes] | None:
        """Every message of the step in writing order; None if a number is not finite."""
        halves = [0.5 * vessels[at] for at in self.psi_at]  # as foxglove.heading_quaternion
        try:
            sines, cosines = list(map(math.sin, halves)), list(map(math.cos, halves))
        except ValueError:  # an infinite heading
            return None
        tokens = self._texts((tick, sec, nsec, tick_sent, t, *vessels, *fleet, *edges, *sines, *cosines))
        if tokens is None:
            return None
        return (self.template % self.pick(tokens)).split(b"\n")


def _check_fields(owner: str, fields: Mapping[str, int]) -> dict[str, int]:
    for name, length in fields.items():
        if name in _RESERVED_FIELDS:
            raise ValueError(f"{owner}: field name {name!r} is reserved for the step itself")
        if not isinstance(length, int) or length < 1:
            raise ValueError(f"{owner}: field {name!r} has length {length!r}, expected an integer >= 1")
    return dict(fields)


class RunLogWriter:
    """One run's MCAP log. Use as a context manager: leaving the block finishes the file, and
    an exception that ends the block is recorded on `/run/events` first."""

    def __init__(
        self,
        path: Path,
        *,
        run_id: str,
        scenario_name: str,
        scenario_yaml: str,
        seed: int,
        vessel_ids: Sequence[str],
        edges: Sequence[tuple[str, str]],
        vessel_fields: Mapping[str, int],
        fleet_fields: Mapping[str, int],
        paths: Mapping[str, np.ndarray],
        edge_payload_length: int = 1,
        flush_every: int = 1,
    ) -> None:
        self.path = Path(path)
        self._vessel_ids = self._check_vessel_ids(vessel_ids)
        self._vessel_fields = _check_fields("vessel_fields", vessel_fields)
        for name in _POSE_FIELDS:
            if self._vessel_fields.get(name) != 1:
                raise ValueError(f"vessel_fields: needs scalar field {name!r} (the pose drawn in Foxglove)")
        self._fleet_fields = _check_fields("fleet_fields", fleet_fields)
        self._vessel_template = _RecordTemplate(self._vessel_fields)
        self._fleet_template = _RecordTemplate(self._fleet_fields)
        self._edge_list = self._check_edges(edges)
        self._paths = self._check_paths(paths)
        if edge_payload_length < 1:
            raise ValueError(f"edge_payload_length is {edge_payload_length}, expected >= 1")
        if flush_every < 1:
            raise ValueError(f"flush_every is {flush_every}, expected >= 1")
        self._payload_length = edge_payload_length
        self._flush_every = flush_every

        self._closed = False
        self._busy = False
        self._stop_signal: int | None = None
        self._stop_pending = False
        self._last_tick = -1
        self._last_log_time = 0
        self._steps_since_flush = 0

        if self.path.exists():  # never overwrite: a log already written stays
            raise CosimError(f"{self.path}: a file is already there; choose another log path or remove it")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._stream = open(self.path, "xb")
        except OSError as error:
            raise CosimError(f"{self.path}: cannot create the run log ({error.strerror})") from error
        try:
            self._mcap = Writer(self._stream, chunk_size=_UNBOUNDED_CHUNK, compression=_COMPRESSION)
            self._mcap.start(profile="", library=LIBRARY)
            self._write_preamble(run_id, scenario_name, scenario_yaml, seed)
            self._packed = _PackedStep(
                self._vessels, self._vessel_fields, self._fleet_fields, len(self._edge_list), self._payload_length
            )
            self._packed_channels = [
                *(vessel.record_channel for vessel in self._vessels),
                self._tf_channel,
                self._fleet_channel,
                *(self._edges[edge].channel for edge in self._edge_list),
            ]
        except BaseException:
            self._closed = True
            self._stream.close()
            raise

    # -- what a step holds ------------------------------------------------------------------

    @property
    def vessel_ids(self) -> tuple[str, ...]:
        return tuple(self._vessel_ids)

    @property
    def vessel_fields(self) -> dict[str, int]:
        return dict(self._vessel_fields)

    @property
    def fleet_fields(self) -> dict[str, int]:
        return dict(self._fleet_fields)

    @property
    def edges(self) -> tuple[tuple[str, str], ...]:
        """The graph's directed edges in logging order (by source, then destination, in vessel order)."""
        return tuple(self._edge_list)

    @property
    def edge_payload_length(self) -> int:
        return self._payload_length

    # -- validation -------------------------------------------------------------------------

    @staticmethod
    def _check_vessel_ids(vessel_ids: Sequence[str]) -> list[str]:
        ids = list(vessel_ids)
        if not ids:
            raise ValueError("vessel_ids is empty")
        if len(set(ids)) != len(ids):
            raise ValueError(f"vessel_ids {ids} has duplicates")
        for vessel_id in ids:
            if not topics.VESSEL_ID_PATTERN.fullmatch(vessel_id):
                raise ValueError(f"vessel id {vessel_id!r}: expected letters, digits, '_' or '-'")
        return ids

    def _check_edges(self, edges: Sequence[tuple[str, str]]) -> list[tuple[str, str]]:
        rank = {vessel_id: index for index, vessel_id in enumerate(self._vessel_ids)}
        checked: set[tuple[str, str]] = set()
        for source, destination in edges:
            if source not in rank or destination not in rank:
                raise ValueError(f"edge {source!r} -> {destination!r}: unknown vessel")
            if source == destination or (source, destination) in checked:
                raise ValueError(f"edge {source!r} -> {destination!r}: a self-loop or a duplicate")
            checked.add((source, destination))
        return sorted(checked, key=lambda edge: (rank[edge[0]], rank[edge[1]]))

    def _check_paths(self, paths: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        if set(paths) != set(self._vessel_ids):
            raise ValueError(f"paths are given for {sorted(paths)}, expected one per vessel {self._vessel_ids}")
        checked = {}
        for vessel_id in self._vessel_ids:
            points = np.asarray(paths[vessel_id], dtype=np.float64)
            if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2:
                raise ValueError(f"path of vessel {vessel_id!r} has shape {points.shape}, expected (N >= 2, 2)")
            checked[vessel_id] = points
        return checked

    # -- opening ----------------------------------------------------------------------------

    def _schema(self, schema: dict[str, Any]) -> int:
        return self._mcap.register_schema(schema["title"], JSONSCHEMA, json.dumps(schema).encode())

    def _write_preamble(self, run_id: str, scenario_name: str, scenario_yaml: str, seed: int) -> None:
        """What a log needs to reproduce and show its run, flushed before the first step."""
        self._mcap.add_attachment(
            create_time=0,
            log_time=0,
            name=topics.SCENARIO_ATTACHMENT,
            media_type=topics.SCENARIO_MEDIA_TYPE,
            data=scenario_yaml.encode(),
        )
        self._mcap.add_metadata(
            topics.RUN_METADATA,
            {"run_id": run_id, "scenario_name": scenario_name, "seed": str(seed), "created_by": LIBRARY},
        )
        self._mcap.add_metadata(
            topics.LAYOUT_METADATA,
            {
                "format_version": topics.FORMAT_VERSION,
                "vessel_ids": json.dumps(self._vessel_ids),
                "edges": json.dumps(self._edge_list),
                "vessel_fields": json.dumps(self._vessel_fields),
                "fleet_fields": json.dumps(self._fleet_fields),
                "edge_payload_length": str(self._payload_length),
            },
        )

        register = self._mcap.register_channel
        record_schema = self._schema(schemas.vessel_record(self._vessel_fields))
        self._vessels = [
            _VesselChannels(
                vessel_id=vessel_id,
                frame=topics.vessel_frame(vessel_id),
                color=foxglove.vessel_color(index),
                record_channel=register(topics.vessel_record_topic(vessel_id), JSON, record_schema),
            )
            for index, vessel_id in enumerate(self._vessel_ids)
        ]
        self._tf_channel = register(topics.TF_TOPIC, JSON, self._schema(schemas.FRAME_TRANSFORMS))
        scene_schema = self._schema(schemas.SCENE_UPDATE)
        hulls_channel = register(topics.SCENE_VESSELS_TOPIC, JSON, scene_schema)
        paths_channel = register(topics.SCENE_PATHS_TOPIC, JSON, scene_schema)
        self._fleet_channel = register(topics.FLEET_TOPIC, JSON, self._schema(schemas.fleet_record(self._fleet_fields)))
        self._events_channel = register(topics.EVENTS_TOPIC, JSON, self._schema(schemas.LOG))
        edge_schema = self._schema(schemas.edge_message(self._payload_length))
        self._edges = {
            edge: _EdgeChannel(rank=rank, channel=register(topics.edge_topic(*edge), JSON, edge_schema))
            for rank, edge in enumerate(self._edge_list)
        }

        start = foxglove.stamp(0)
        entities = [
            foxglove.path_entity(start, topics.WORLD_FRAME, vessel.vessel_id, vessel.color, self._paths[vessel.vessel_id])
            for vessel in self._vessels
        ]
        self._mcap.add_message(paths_channel, 0, _to_json(foxglove.scene_update(entities)), 0)
        hulls = [foxglove.vessel_entity(start, vessel.frame, vessel.vessel_id, vessel.color) for vessel in self._vessels]
        self._mcap.add_message(hulls_channel, 0, _to_json(foxglove.scene_update(hulls)), 0)
        self._flush()

    # -- steps ------------------------------------------------------------------------------

    def _record(self, owner: str, fields: dict[str, int], values: Record, tick: int, t: float) -> dict[str, Any]:
        if len(values) != len(fields) or any(name not in fields for name in values):
            extra = sorted(set(values) - set(fields))
            missing = sorted(set(fields) - set(values))
            raise ValueError(f"{owner} record: undeclared fields {extra}, missing fields {missing}")
        message: dict[str, Any] = {"tick": tick, "t": t}
        for name, length in fields.items():
            message[name] = _field_value(owner, name, length, values[name])
        return message

    def write_step(
        self,
        tick: int,
        t: float,
        vessels: Mapping[str, Record],
        fleet: Record,
        edge_messages: Sequence[tuple[str, str, int, Value]] = (),
    ) -> None:
        """Log one lockstep step, in a fixed order: per vessel its record, every vessel's
        transform in one message, the fleet record, then the edge messages in edge order."""
        self._busy = True
        try:
            self._write_step(int(tick), float(t), vessels, fleet, edge_messages)
        finally:
            self._busy = False
        self._raise_pending_stop()

    def write_packed_step(
        self,
        tick: int,
        t: float,
        vessels: Sequence[float],
        fleet: Sequence[float],
        edges: Sequence[float],
        tick_sent: int | None = None,
    ) -> None:
        """`write_step` for a step given as flat sequences of floats, the orchestrator's path
        (several times cheaper, the same bytes): `vessels` holds every vessel's record in
        `vessel_ids` order, each its `vessel_fields` in order; `fleet` the `fleet_fields` in
        order; `edges` one payload per edge in `edges` order, all sent at `tick_sent` (default
        `tick`)."""
        self._busy = True
        try:
            self._write_packed_step(int(tick), float(t), vessels, fleet, edges, int(tick if tick_sent is None else tick_sent))
        finally:
            self._busy = False
        self._raise_pending_stop()

    def _write_packed_step(
        self,
        tick: int,
        t: float,
        vessels: Sequence[float],
        fleet: Sequence[float],
        edges: Sequence[float],
        tick_sent: int,
    ) -> None:
        self._check_step("write_packed_step", tick, t)
        packed = self._packed
        if (len(vessels), len(fleet), len(edges)) != (packed.vessel_length, packed.fleet_length, packed.edge_length):
            raise ValueError(
                f"write_packed_step: {len(vessels)} vessel, {len(fleet)} fleet and {len(edges)} edge values,"
                f" expected {packed.vessel_length}, {packed.fleet_length} and {packed.edge_length}"
            )
        log_time = round(t * 1e9)
        sec, nsec = divmod(log_time, 1_000_000_000)
        messages = packed.encode(tick, t, sec, nsec, tick_sent, vessels, fleet, edges)
        if messages is None:  # a value that is not finite (JSON null): the general path writes it
            self._write_step(tick, t, *self._unpack(vessels, fleet, edges, tick_sent))
            return
        self._add_step(tick, log_time, zip(self._packed_channels, messages))

    def _unpack(
        self, vessels: Sequence[float], fleet: Sequence[float], edges: Sequence[float], tick_sent: int
    ) -> tuple[dict[str, Record], Record, list[tuple[str, str, int, Value]]]:
        """A packed step as `write_step` takes it."""
        length = self._packed.record_length
        records = {
            vessel_id: _fields_of(self._vessel_fields, vessels[index * length : (index + 1) * length])
            for index, vessel_id in enumerate(self._vessel_ids)
        }
        payload = {"value": self._payload_length}
        messages = [
            (source, destination, tick_sent, _fields_of(payload, edges[rank * payload["value"] :])["value"])
            for rank, (source, destination) in enumerate(self._edge_list)
        ]
        return records, _fields_of(self._fleet_fields, fleet), messages

    def _check_step(self, caller: str, tick: int, t: float) -> None:
        if self._closed:
            raise ValueError(f"{self.path}: {caller} after close")
        if tick <= self._last_tick:
            raise ValueError(f"{caller}: tick {tick} does not follow tick {self._last_tick}")
        if not t >= 0.0:
            raise ValueError(f"{caller}: simulation time {t} is not >= 0")

    def _write_step(
        self,
        tick: int,
        t: float,
        vessels: Mapping[str, Record],
        fleet: Record,
        edge_messages: Sequence[tuple[str, str, int, Value]],
    ) -> None:
        self._check_step("write_step", tick, t)
        if len(vessels) != len(self._vessels):
            raise ValueError(f"write_step: records for {sorted(vessels)}, expected {self._vessel_ids}")
        log_time = round(t * 1e9)
        stamp = foxglove.stamp(log_time)

        # Encode the whole step before adding any of it, so a bad record leaves no half step.
        payloads: list[tuple[int, bytes]] = []
        transforms = []
        for vessel in self._vessels:
            values = vessels.get(vessel.vessel_id)
            if values is None:
                raise ValueError(f"write_step: no record for vessel {vessel.vessel_id!r}")
            encoded = self._vessel_template.encode(values, tick, t)
            if encoded is None:
                encoded = _to_json(self._record(f"vessel {vessel.vessel_id!r}", self._vessel_fields, values, tick, t))
            payloads.append((vessel.record_channel, encoded))
            pose = (float(values["x"]), float(values["y"]), float(values["psi"]))
            transforms.append(foxglove.frame_transform(stamp, topics.WORLD_FRAME, vessel.frame, *pose))
        payloads.append((self._tf_channel, _to_json({"transforms": transforms})))
        encoded = self._fleet_template.encode(fleet, tick, t)
        if encoded is None:
            encoded = _to_json(self._record("fleet", self._fleet_fields, fleet, tick, t))
        payloads.append((self._fleet_channel, encoded))

        edge_payloads = []
        for source, destination, tick_sent, value in edge_messages:
            edge = self._edges.get((source, destination))
            if edge is None:
                raise ValueError(f"edge message {source!r} -> {destination!r}: not an edge of the graph")
            owner = f"edge {source!r} -> {destination!r}"
            message = {
                "tick": tick,
                "t": t,
                "tick_sent": int(tick_sent),
                "value": _field_value(owner, "value", self._payload_length, value),
            }
            edge_payloads.append((edge.rank, message["tick_sent"], edge.channel, _to_json(message)))
        edge_payloads.sort(key=lambda item: item[:2])
        payloads.extend((channel, data) for _, _, channel, data in edge_payloads)

        self._add_step(tick, log_time, payloads)

    def _add_step(self, tick: int, log_time: int, payloads: Iterable[tuple[int, bytes]]) -> None:
        add = self._mcap.add_message
        for channel, data in payloads:
            add(channel, log_time, data, log_time, tick)
        self._last_tick = tick
        self._last_log_time = log_time
        self._steps_since_flush += 1
        if self._steps_since_flush >= self._flush_every:
            self._flush()

    def _flush(self) -> None:
        """End the chunk and hand the bytes to the OS: enough to survive a killed process."""
        self._mcap.flush()
        self._steps_since_flush = 0

    # -- faults and closing -----------------------------------------------------------------

    def _note(self, message: str) -> None:
        stamp = foxglove.stamp(self._last_log_time)
        entry = foxglove.log_entry(stamp, foxglove.LOG_ERROR, message, LIBRARY)
        self._mcap.add_message(self._events_channel, self._last_log_time, _to_json(entry), self._last_log_time)
        self._flush()

    def _finish(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._mcap.finish()
        finally:
            self._stream.close()

    def close(self) -> None:
        """Write the summary and footer; the file is then complete. Closing twice is harmless."""
        self._busy = True
        try:
            self._finish()
        finally:
            self._busy = False
        self._raise_pending_stop()

    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        if exc is None:
            self.close()
            return
        self._busy = True
        try:
            if not self._closed:
                try:
                    self._note(self._ending(exc))
                finally:
                    self._finish()
        finally:
            self._busy = False
            # The run is already ending with `exc`; a stop signal that arrived meanwhile adds nothing.
            self._stop_pending = False

    def _ending(self, exc: BaseException) -> str:
        if self._stop_signal is not None:
            return f"run stopped by {signal.Signals(self._stop_signal).name}"
        return f"run ended by {type(exc).__name__}: {exc}"

    # -- signals ----------------------------------------------------------------------------

    def _on_stop_signal(self, signum: int) -> None:
        """Stop the run now, unless the writer is inside a step: then at the step's end, so
        the file never holds half a step or a half-built chunk."""
        self._stop_signal = signum
        if self._busy:
            self._stop_pending = True
            return
        raise _stop_exception(signum)

    def _raise_pending_stop(self) -> None:
        if self._stop_pending and self._stop_signal is not None:
            self._stop_pending = False
            raise _stop_exception(self._stop_signal)


@contextmanager
def finish_on_signals(writer: RunLogWriter) -> Iterator[RunLogWriter]:
    """Within the block, SIGTERM raises SystemExit(143) and SIGINT KeyboardInterrupt in the main
    thread (deferred to the end of a step being written), so the writer's with-block closes the
    file cleanly. Previous handlers are restored on exit. Off the main thread, which never
    receives signals in Python, it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield writer
        return

    def stop(signum: int, frame: FrameType | None) -> None:
        writer._on_stop_signal(signum)

    previous = {signum: signal.getsignal(signum) for signum in _STOP_SIGNALS}
    for signum in _STOP_SIGNALS:
        signal.signal(signum, stop)
    try:
        yield writer
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
