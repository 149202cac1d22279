"""Write one run to one MCAP file: the scenario, every vessel's record per step, the network's
traffic, and Foxglove channels that show the fleet moving.

Timestamps are simulation time (log_time = publish_time = round(t * 1e9) ns). Chunks end only
where a step ends, and every `flush_every` steps the chunk is finished and handed to the OS, so
a killed run leaves a file whose linear scan recovers every step up to the last flush.
`finish_on_signals` turns SIGTERM/SIGINT into a clean close (summary and footer written).
"""

from __future__ import annotations

import json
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
import orjson
from mcap.writer import CompressionType, Writer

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

def _to_json(message: Mapping[str, Any]) -> bytes:
    """Compact JSON (orjson: every step's messages pass here, ten times faster than json).

    Floats are written with the shortest digits that round-trip float64 exactly. JSON has no
    NaN or infinity (and Foxglove's parser rejects them): a non-finite value is written as
    null, and the reader turns null back into NaN.
    """
    return orjson.dumps(message, option=orjson.OPT_SERIALIZE_NUMPY)


Place = tuple[str, int, int]  # (field, start, stop) in a flat record; stop 0 marks a scalar


def _places(fields: Mapping[str, int]) -> list[Place]:
    return [
        (name, start, 0 if length == 1 else start + length)
        for (name, length), start in zip(fields.items(), accumulate(fields.values(), initial=0))
    ]


def _message(head: dict[str, Any], places: Sequence[Place], flat: Sequence[float], offset: int) -> dict[str, Any]:
    """`head` followed by a record's fields, read from `flat` at `offset`."""
    message = dict(head)
    for name, start, stop in places:
        message[name] = flat[offset + start] if stop == 0 else flat[offset + start : offset + stop]
    return message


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
        edge_sources: Mapping[tuple[str, str], str] | None = None,
        edge_fields: Mapping[str, int] | None = None,
    ) -> None:
        """`edge_fields`: scalar fields every edge message has after its `value` (a run with
        link models: `dropped` and `age`), given per edge after its payload in a packed step."""
        self.path = Path(path)
        self._vessel_ids = self._check_vessel_ids(vessel_ids)
        self._vessel_fields = _check_fields("vessel_fields", vessel_fields)
        for name in _POSE_FIELDS:
            if self._vessel_fields.get(name) != 1:
                raise ValueError(f"vessel_fields: needs scalar field {name!r} (the pose drawn in Foxglove)")
        self._fleet_fields = _check_fields("fleet_fields", fleet_fields)
        self._vessel_places = _places(self._vessel_fields)
        self._fleet_places = _places(self._fleet_fields)
        self._record_length = sum(self._vessel_fields.values())
        self._edge_list = self._check_edges(edges)
        self._paths = self._check_paths(paths)
        if self._edge_list and edge_payload_length < 1:
            raise ValueError(f"edge_payload_length is {edge_payload_length}, expected >= 1 (the log has edges)")
        if flush_every < 1:
            raise ValueError(f"flush_every is {flush_every}, expected >= 1")
        self._payload_length = edge_payload_length
        self._edge_fields = _check_fields("edge_fields", edge_fields or {})
        if "value" in self._edge_fields or "tick_sent" in self._edge_fields:
            raise ValueError("edge_fields: 'value' and 'tick_sent' are every edge message's own")
        self._payload_places = _places({"value": edge_payload_length} | self._edge_fields)
        self._edge_stride = edge_payload_length + sum(self._edge_fields.values())
        # Lengths of a packed step's vessel, fleet and edge values.
        self._packed_lengths = (
            len(self._vessel_ids) * self._record_length,
            sum(self._fleet_fields.values()),
            len(self._edge_list) * self._edge_stride,
        )
        self._flush_every = flush_every
        # Which session each edge's messages came from (run metadata `edge_sources`, JSON
        # {"source->destination": session id}): once per run, nothing on the per-step path.
        self._edge_sources = self._check_edge_sources(edge_sources)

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
            self._stream = open(self.path, "xb")  # noqa: SIM115 - open as long as the writer, closed by _finish
        except OSError as error:
            raise CosimError(f"{self.path}: cannot create the run log ({error.strerror})") from error
        try:
            self._mcap = Writer(self._stream, chunk_size=_UNBOUNDED_CHUNK, compression=_COMPRESSION)
            self._mcap.start(profile="", library=LIBRARY)
            self._write_preamble(run_id, scenario_name, scenario_yaml, seed)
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

    def _check_edge_sources(self, sources: Mapping[tuple[str, str], str] | None) -> dict[str, str] | None:
        if sources is None:
            return None
        unknown = set(sources) - set(self._edge_list)
        if unknown:
            raise ValueError(f"edge_sources names edges the log does not have: {sorted(unknown)}")
        return {f"{a}->{b}": str(sources[(a, b)]) for a, b in self._edge_list if (a, b) in sources}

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
        run = {"run_id": run_id, "scenario_name": scenario_name, "seed": str(seed), "created_by": LIBRARY}
        if self._edge_sources is not None:
            run["edge_sources"] = json.dumps(self._edge_sources)
        self._mcap.add_metadata(topics.RUN_METADATA, run)
        self._mcap.add_metadata(
            topics.LAYOUT_METADATA,
            {
                "format_version": topics.FORMAT_VERSION,
                "vessel_ids": json.dumps(self._vessel_ids),
                "edges": json.dumps(self._edge_list),
                "vessel_fields": json.dumps(self._vessel_fields),
                "fleet_fields": json.dumps(self._fleet_fields),
                "edge_payload_length": str(self._payload_length),
            }
            | ({"edge_fields": json.dumps(self._edge_fields)} if self._edge_fields else {}),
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
        edge_schema = self._schema(schemas.edge_message(self._payload_length, self._edge_fields))
        self._edge_channels = [register(topics.edge_topic(*edge), JSON, edge_schema) for edge in self._edge_list]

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

    def write_packed_step(
        self,
        tick: int,
        t: float,
        vessels: Sequence[float],
        fleet: Sequence[float],
        edges: Sequence[float],
        tick_sent: int | None = None,
    ) -> None:
        """Log one lockstep step, given as flat sequences of floats (what the orchestrator
        unpacks from the agents' records; no per-field dicts on the per-tick path): `vessels`
        holds every vessel's record in `vessel_ids` order, each its `vessel_fields` in order;
        `fleet` the `fleet_fields` in order; `edges` one payload per edge in `edges` order, all
        sent at `tick_sent` (default `tick`). Written in a fixed order: per vessel its record,
        every vessel's transform in one message, the fleet record, then the edge messages."""
        with self._one_step():
            self._write_packed_step(int(tick), float(t), vessels, fleet, edges, int(tick if tick_sent is None else tick_sent))

    def _write_packed_step(
        self, tick: int, t: float, vessels: Sequence[float], fleet: Sequence[float], edges: Sequence[float], tick_sent: int
    ) -> None:
        self._check_step("write_packed_step", tick, t)
        lengths = self._packed_lengths
        if (len(vessels), len(fleet), len(edges)) != lengths:
            raise ValueError(
                f"write_packed_step: {len(vessels)} vessel, {len(fleet)} fleet and {len(edges)} edge values,"
                f" expected {lengths[0]}, {lengths[1]} and {lengths[2]}"
            )
        head = {"tick": tick, "t": t}
        records = [
            _message(head, self._vessel_places, vessels, index * self._record_length)
            for index in range(len(self._vessels))
        ]
        edge_head = {"tick": tick, "t": t, "tick_sent": tick_sent}
        edge_messages = [
            (channel, _message(edge_head, self._payload_places, edges, rank * self._edge_stride))
            for rank, channel in enumerate(self._edge_channels)
        ]
        log_time = round(t * 1e9)
        fleet_message = _message(head, self._fleet_places, fleet, 0)
        self._add_step(tick, log_time, self._encode_step(log_time, records, fleet_message, edge_messages))

    def _check_step(self, caller: str, tick: int, t: float) -> None:
        if self._closed:
            raise ValueError(f"{self.path}: {caller} after close")
        if tick <= self._last_tick:
            raise ValueError(f"{caller}: tick {tick} does not follow tick {self._last_tick}")
        if not t >= 0.0:
            raise ValueError(f"{caller}: simulation time {t} is not >= 0")

    def _encode_step(
        self,
        log_time: int,
        records: Sequence[Mapping[str, Any]],
        fleet: Mapping[str, Any],
        edge_messages: Sequence[tuple[int, Mapping[str, Any]]],
    ) -> list[tuple[int, bytes]]:
        """A step's messages in writing order: per vessel its record, every vessel's transform
        in one message, the fleet record, then the edge messages (channel, message) in edge
        order. Encoded whole before any is added, so a failure leaves no half step."""
        stamp = foxglove.stamp(log_time)
        payloads = [(vessel.record_channel, _to_json(record)) for vessel, record in zip(self._vessels, records)]
        transforms = [
            foxglove.frame_transform(stamp, topics.WORLD_FRAME, vessel.frame, record["x"], record["y"], record["psi"])
            for vessel, record in zip(self._vessels, records)
        ]
        payloads.append((self._tf_channel, _to_json({"transforms": transforms})))
        payloads.append((self._fleet_channel, _to_json(fleet)))
        payloads += [(channel, _to_json(message)) for channel, message in edge_messages]
        return payloads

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
        with self._one_step():
            self._finish()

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

    @contextmanager
    def _one_step(self) -> Iterator[None]:
        """A stop signal arriving inside the block waits for its end, then stops the run."""
        self._busy = True
        try:
            yield
        finally:
            self._busy = False
        self._raise_pending_stop()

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
