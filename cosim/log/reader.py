"""Load a run log back into numpy arrays, also from a file whose run was killed.

A finished file is read through its summary (the indexed reader). A killed file has no footer:
it is read by a linear scan that stops at the first torn record, and only whole steps are kept
(a step counts when every vessel's record and the fleet record of its tick are present).
The records are flat little-endian binary (`cosim.log.schemas`): each channel's messages are read as one numpy
array, and every finite value comes back bit-identical to what was written; a non-finite one
(NaN or an infinity of a diverged run) comes back as NaN, as the run's in-memory history has it.
Only the project's channels are read (records, fleet, edges, events); the Foxglove scene and a
paced run's `/run/realtime` are for the viewer.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import reduce
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import orjson
import zstandard
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Footer, Message, Metadata
from mcap.stream_reader import StreamReader

from cosim.errors import CosimError
from cosim.log import schemas, topics

_MAGIC = b"\x89MCAP0\r\n"
# What a torn tail of a killed file can raise while being parsed or decompressed
# (lz4 raises RuntimeError, zstd ZstdError, a short read struct.error or EndOfFile).
_TORN_TAIL = (McapError, struct.error, ValueError, EOFError, RuntimeError, zstandard.ZstdError)


@dataclass
class RunLog:
    """One run as arrays. Vector fields are (K, length), scalar fields (K,), K = steps kept."""

    path: Path
    run: dict[str, str]
    scenario_yaml: str
    ticks: np.ndarray
    t: np.ndarray
    vessels: dict[str, dict[str, np.ndarray]]
    fleet: dict[str, np.ndarray]
    edges: dict[tuple[str, str], dict[str, np.ndarray]]
    paths: dict[str, np.ndarray]
    complete: bool
    faults: list[str] = field(default_factory=list)

    @property
    def vessel_ids(self) -> list[str]:
        return list(self.vessels)


@dataclass
class _Layout:
    vessel_ids: list[str]
    edges: list[tuple[str, str]]
    vessel_fields: dict[str, int]
    fleet_fields: dict[str, int]
    edge_payload_length: int
    edge_fields: dict[str, int]
    norm_fields: list[str]


class _Collector:
    """Gathers the raw messages from either reading path, by topic, in file order."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.run: dict[str, str] | None = None
        self.layout_metadata: dict[str, str] | None = None
        self.scenario_yaml: str | None = None
        self.paths_json: bytes | None = None
        self.by_topic: dict[str, list[bytes]] = {}

    def metadata(self, record: Metadata) -> None:
        if record.name == topics.RUN_METADATA:
            self.run = dict(record.metadata)
        elif record.name == topics.LAYOUT_METADATA:
            self.layout_metadata = dict(record.metadata)

    def attachment(self, record: Attachment) -> None:
        if record.name == topics.SCENARIO_ATTACHMENT:
            self.scenario_yaml = record.data.decode()
        elif record.name == topics.PATHS_ATTACHMENT:
            self.paths_json = record.data

    def message(self, topic: str, record: Message) -> None:
        self.by_topic.setdefault(topic, []).append(record.data)


def _is_wanted(topic: str) -> bool:
    """The project's own channels; the Foxglove scene repeats what the records hold."""
    return topic.startswith("/vessels/") or topic in (topics.FLEET_TOPIC, topics.EDGES_TOPIC, topics.EVENTS_TOPIC)


def _read_indexed(stream: BinaryIO, collector: _Collector) -> bool:
    """Read a finished file through its summary; False when it has none (a killed run)."""
    try:
        reader = SeekingReader(stream, validate_crcs=True)
        summary = reader.get_summary()
    except (*_TORN_TAIL, OSError):  # OSError: a file shorter than a footer cannot seek back to one
        return False
    if summary is None:
        return False
    for record in reader.iter_metadata():
        collector.metadata(record)
    for record in reader.iter_attachments():
        collector.attachment(record)
    wanted = [channel.topic for channel in summary.channels.values() if _is_wanted(channel.topic)]
    for _, channel, message in reader.iter_messages(topics=wanted, log_time_order=False):
        collector.message(channel.topic, message)
    return True


def _read_linear(stream: BinaryIO, collector: _Collector) -> bool:
    """Scan from the start, keeping every record before the first torn one; True if the
    footer was reached."""
    stream.seek(0)
    channels: dict[int, str] = {}
    records: Iterator[Any] = StreamReader(stream, validate_crcs=True).records
    while True:
        try:
            record = next(records)
        except StopIteration:
            return False
        except _TORN_TAIL:
            return False
        if isinstance(record, Channel):
            channels[record.id] = record.topic
        elif isinstance(record, Message):
            topic = channels.get(record.channel_id)
            if topic is not None and _is_wanted(topic):
                collector.message(topic, record)
        elif isinstance(record, Metadata):
            collector.metadata(record)
        elif isinstance(record, Attachment):
            collector.attachment(record)
        elif isinstance(record, Footer):
            return True


def _layout(collector: _Collector) -> _Layout:
    if collector.run is None or collector.layout_metadata is None:
        raise CosimError(f"{collector.path}: MCAP file without cosim 'run' and 'layout' metadata, not a run log")
    raw = collector.layout_metadata
    version = raw.get("format_version")
    if version != topics.FORMAT_VERSION:
        raise CosimError(
            f"{collector.path}: run log format {version}, this version of cosim-fleet reads format {topics.FORMAT_VERSION}"
        )
    try:
        return _Layout(
            vessel_ids=list(json.loads(raw["vessel_ids"])),
            edges=[(source, destination) for source, destination in json.loads(raw["edges"])],
            vessel_fields=dict(json.loads(raw["vessel_fields"])),
            fleet_fields=dict(json.loads(raw["fleet_fields"])),
            edge_payload_length=int(raw["edge_payload_length"]),
            edge_fields=dict(json.loads(raw.get("edge_fields", "{}"))),
            norm_fields=list(json.loads(raw.get("norm_fields", "[]"))),
        )
    except (KeyError, ValueError, TypeError) as error:
        raise CosimError(f"{collector.path}: malformed 'layout' metadata ({error})") from error


def _decode(path: Path, topic: str, messages: list[bytes], layout: schemas.RecordLayout | schemas.EdgesLayout) -> np.ndarray:
    """A channel's messages as one structured array, checked to be whole records of `layout`."""
    dtype = layout.dtype
    if any(size != dtype.itemsize for size in map(len, messages)):
        raise CosimError(f"{path}: unreadable message on {topic} (expected {dtype.itemsize}-byte {layout.name} records)")
    return np.frombuffer(b"".join(messages), dtype=dtype)


def _at(rows: np.ndarray, ticks: np.ndarray) -> np.ndarray:
    """The rows of `ticks` (each present once), in that order."""
    order = np.argsort(rows["tick"], kind="stable")
    return rows[order[np.searchsorted(rows["tick"][order], ticks)]]


def _values(rows: np.ndarray, name: str) -> np.ndarray:
    """A field as a float64 array of its own, every non-finite value as NaN."""
    values = np.array(rows[name], dtype=np.float64)
    values[~np.isfinite(values)] = np.nan
    return values


def _log_message(data: bytes) -> str:
    """The `message` (field 3) of a protobuf foxglove.Log: the top-level fields walked by their
    wire types (varint, 64-bit, length-delimited, 32-bit)."""
    position, text = 0, ""
    while position < len(data):
        key, position = _varint(data, position)
        kind = key & 7
        if kind == 0:
            _, position = _varint(data, position)
        elif kind == 1:
            position += 8
        elif kind == 5:
            position += 4
        elif kind == 2:
            length, position = _varint(data, position)
            if key >> 3 == 3:
                text = data[position : position + length].decode()
            position += length
        else:
            raise ValueError(f"protobuf wire type {kind}")
    return text


def _varint(data: bytes, position: int) -> tuple[int, int]:
    value, shift = 0, 0
    while True:
        byte = data[position]
        value |= (byte & 0x7F) << shift
        position += 1
        if byte < 0x80:
            return value, position
        shift += 7


def _assemble(collector: _Collector, complete: bool) -> RunLog:
    layout = _layout(collector)
    path, by_topic = collector.path, collector.by_topic
    vessel_layout = schemas.vessel_record(layout.vessel_fields, layout.norm_fields)
    vessel_rows = {
        vessel_id: _decode(path, topic, by_topic.get(topic, []), vessel_layout)
        for vessel_id in layout.vessel_ids
        for topic in [topics.vessel_record_topic(vessel_id)]
    }
    fleet_rows = _decode(path, topics.FLEET_TOPIC, by_topic.get(topics.FLEET_TOPIC, []), schemas.fleet_record(layout.fleet_fields))
    ticks = reduce(np.intersect1d, [rows["tick"] for rows in vessel_rows.values()], fleet_rows["tick"])

    vessels = {}
    for vessel_id, rows in vessel_rows.items():
        kept = _at(rows, ticks)
        vessels[vessel_id] = {name: _values(kept, name) for name in layout.vessel_fields}
    fleet_kept = _at(fleet_rows, ticks)
    fleet = {name: _values(fleet_kept, name) for name in layout.fleet_fields}

    # One record a step holds every edge's message; each edge gets its arrays of its own.
    edges_layout = schemas.EdgesLayout(tuple(layout.edges), layout.edge_payload_length, layout.edge_fields)
    rows = _decode(path, topics.EDGES_TOPIC, by_topic.get(topics.EDGES_TOPIC, []), edges_layout)
    rows = rows[np.isin(rows["tick"], ticks)]
    rows = rows[np.argsort(rows["tick"], kind="stable")]
    edges = {}
    for rank, edge in enumerate(layout.edges):
        messages = rows["edges"][:, rank]
        edges[edge] = {
            "tick": np.array(rows["tick"], dtype=np.int64),
            "t": _values(rows, "t"),
            "tick_sent": np.array(rows["tick_sent"], dtype=np.int64),
        } | {name: _values(messages, name) for name in edges_layout.member.fields}

    try:
        drawn = orjson.loads(collector.paths_json) if collector.paths_json is not None else {}
        faults = [_log_message(data) for data in by_topic.get(topics.EVENTS_TOPIC, [])]
    except (orjson.JSONDecodeError, ValueError, IndexError) as error:
        raise CosimError(f"{path}: unreadable paths or events ({error})") from error
    return RunLog(
        path=path,
        run=collector.run or {},
        scenario_yaml=collector.scenario_yaml or "",
        ticks=np.array(ticks, dtype=np.int64),
        t=_values(fleet_kept, "t"),
        vessels=vessels,
        fleet=fleet,
        edges=edges,
        paths={vessel_id: np.array(points, dtype=np.float64).reshape(-1, 2) for vessel_id, points in drawn.items()},
        complete=complete,
        faults=faults,
    )


def load_run(path: Path | str) -> RunLog:
    """Read a run log; `complete` is False when the file lacked its footer (a killed run)."""
    path = Path(path)
    try:
        stream = open(path, "rb")  # noqa: SIM115 - opened apart from the `with` so the two open errors get their own line
    except FileNotFoundError as error:
        raise CosimError(f"{path}: no such run log") from error
    except OSError as error:
        raise CosimError(f"{path}: cannot read the run log ({error.strerror})") from error
    with stream:
        if stream.read(len(_MAGIC)) != _MAGIC:
            raise CosimError(f"{path}: not an MCAP file (wrong magic bytes)")
        stream.seek(0)
        collector = _Collector(path)
        complete = _read_indexed(stream, collector)
        if not complete:
            collector = _Collector(path)
            complete = _read_linear(stream, collector)
        return _assemble(collector, complete)
