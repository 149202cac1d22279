"""Load a run log back into numpy arrays, also from a file whose run was killed.

A finished file is read through its summary (the indexed reader). A killed file has no footer:
it is read by a linear scan that stops at the first torn record, and only whole steps are kept
(a step counts when every vessel's record and the fleet record of its tick are present).
Values come back bit-identical to what was written (JSON float repr round-trips float64);
a value logged as null (non-finite) comes back as NaN.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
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
from cosim.log import topics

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


class _Collector:
    """Gathers decoded records from either reading path, keyed by topic and tick."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.run: dict[str, str] | None = None
        self.layout_metadata: dict[str, str] | None = None
        self.scenario_yaml: str | None = None
        self.by_topic: dict[str, list[dict[str, Any]]] = {}

    def metadata(self, record: Metadata) -> None:
        if record.name == topics.RUN_METADATA:
            self.run = dict(record.metadata)
        elif record.name == topics.LAYOUT_METADATA:
            self.layout_metadata = dict(record.metadata)

    def attachment(self, record: Attachment) -> None:
        if record.name == topics.SCENARIO_ATTACHMENT:
            self.scenario_yaml = record.data.decode()

    def message(self, topic: str, record: Message) -> None:
        try:
            decoded = orjson.loads(record.data)
        except orjson.JSONDecodeError as error:
            raise CosimError(f"{self.path}: unreadable message on {topic} at log time {record.log_time} ns") from error
        self.by_topic.setdefault(topic, []).append(decoded)


def _is_wanted(topic: str) -> bool:
    """Everything but the Foxglove-only channels, which repeat what the records hold."""
    return topic not in (topics.TF_TOPIC, topics.SCENE_VESSELS_TOPIC)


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
    try:
        return _Layout(
            vessel_ids=list(json.loads(raw["vessel_ids"])),
            edges=[(source, destination) for source, destination in json.loads(raw["edges"])],
            vessel_fields=dict(json.loads(raw["vessel_fields"])),
            fleet_fields=dict(json.loads(raw["fleet_fields"])),
            edge_payload_length=int(raw["edge_payload_length"]),
            edge_fields=dict(json.loads(raw.get("edge_fields", "{}"))),
        )
    except (KeyError, ValueError, TypeError) as error:
        raise CosimError(f"{collector.path}: malformed 'layout' metadata ({error})") from error


def _column(records: Iterable[dict[str, Any]], name: str, length: int) -> np.ndarray:
    values = [record[name] for record in records]
    if not values:
        return np.empty((0,) if length == 1 else (0, length), dtype=np.float64)
    return np.array(values, dtype=np.float64)


def _by_tick(messages: list[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    return {message["tick"]: message for message in messages}


def _assemble(collector: _Collector, complete: bool) -> RunLog:
    layout = _layout(collector)
    vessel_steps = {
        vessel_id: _by_tick(collector.by_topic.get(topics.vessel_record_topic(vessel_id), []))
        for vessel_id in layout.vessel_ids
    }
    fleet_steps = _by_tick(collector.by_topic.get(topics.FLEET_TOPIC, []))
    whole = set(fleet_steps).intersection(*(steps.keys() for steps in vessel_steps.values()))
    ticks = sorted(whole)

    fleet_records = [fleet_steps[tick] for tick in ticks]
    vessels = {
        vessel_id: {
            name: _column((steps[tick] for tick in ticks), name, length)
            for name, length in layout.vessel_fields.items()
        }
        for vessel_id, steps in vessel_steps.items()
    }
    fleet = {name: _column(fleet_records, name, length) for name, length in layout.fleet_fields.items()}

    edges = {}
    for edge in layout.edges:
        delivered = [m for m in collector.by_topic.get(topics.edge_topic(*edge), []) if m["tick"] in whole]
        edges[edge] = {
            "tick": np.array([m["tick"] for m in delivered], dtype=np.int64),
            "t": _column(delivered, "t", 1),
            "tick_sent": np.array([m["tick_sent"] for m in delivered], dtype=np.int64),
            "value": _column(delivered, "value", layout.edge_payload_length),
        } | {name: _column(delivered, name, length) for name, length in layout.edge_fields.items()}

    paths = {}
    for update in collector.by_topic.get(topics.SCENE_PATHS_TOPIC, []):
        for entity in update["entities"]:
            points = entity["lines"][0]["points"]
            paths[entity["id"]] = np.array([(point["x"], point["y"]) for point in points], dtype=np.float64)

    return RunLog(
        path=collector.path,
        run=collector.run or {},
        scenario_yaml=collector.scenario_yaml or "",
        ticks=np.array(ticks, dtype=np.int64),
        t=_column(fleet_records, "t", 1),
        vessels=vessels,
        fleet=fleet,
        edges=edges,
        paths=paths,
        complete=complete,
        faults=[entry["message"] for entry in collector.by_topic.get(topics.EVENTS_TOPIC, [])],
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
