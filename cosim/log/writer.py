"""Write one run to one MCAP file: the scenario, every vessel's record per step, the network's
traffic, and Foxglove channels that show the fleet moving.

Written by the Foxglove SDK's native MCAP writer, in a `foxglove.Context` of the writer's own
(never the global one, so runs in one process never share a channel): the Foxglove channels
with the SDK's typed messages and schemas (protobuf, the official schemas; /tf, every step,
encoded in C as the SDK's encoder does, `cosim/log/_step.c`), the project's records as flat
binary with ROS 1 schemas (`cosim.log.schemas`): a record per vessel, the fleet's, and one for
every edge's message together. With a `LiveView` every message also goes to its server.

Timestamps are simulation time (log_time = publish_time = round(t * 1e9) ns). Chunks (stored
uncompressed unless asked: `COMPRESSIONS`) end only where a step ends (no size limit), and
every `flush_every` steps the chunk is finished and handed to the OS, so a killed run leaves a
file whose linear scan recovers every step up to the last flush. `finish_on_signals` turns
SIGTERM/SIGINT into a clean close (summary and footer written).
"""

from __future__ import annotations

import json
import signal
import struct
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from itertools import accumulate
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

import foxglove as sdk
import numpy as np
import orjson
from foxglove.channels import LogChannel, SceneUpdateChannel
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import FrameTransforms

from cosim import __version__
from cosim.errors import CosimError
from cosim.log import foxglove, schemas, topics
from cosim.log._step import StepBytes
from cosim.log.live import LiveView

LIBRARY = f"cosim-fleet {__version__}"

_POSE_FIELDS = ("x", "y", "psi")
_RESERVED_FIELDS = ("tick", "t")
_STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)
# How a chunk may be compressed (`log.compression`). The records are float64 that lz4 shrinks by
# only about a fifth (the paper's log: 7.3 MB against 9.3) for a fifth more time writing a step,
# so chunks are stored as they are unless the scenario asks (zstd: a quarter smaller, slower).
COMPRESSIONS = {"none": None, "lz4": MCAPCompression.Lz4, "zstd": MCAPCompression.Zstd}


def _offsets(fields: Mapping[str, int]) -> dict[str, int]:
    return dict(zip(fields, accumulate(fields.values(), initial=0)))


def _stop_exception(signum: int) -> BaseException:
    if signum == signal.SIGINT:
        return KeyboardInterrupt()
    return SystemExit(128 + signum)


def _check_fields(owner: str, fields: Mapping[str, int]) -> dict[str, int]:
    for name, length in fields.items():
        if name in _RESERVED_FIELDS:
            raise ValueError(f"{owner}: field name {name!r} is reserved for the step itself")
        if not isinstance(length, int) or length < 1:
            raise ValueError(f"{owner}: field {name!r} has length {length!r}, expected an integer >= 1")
    return dict(fields)


@dataclass(frozen=True)
class _StepChannels:
    """The channels a step is logged on, in one context (the file's or the live server's)."""

    records: list[Any]
    tf: Any
    fleet: Any
    edges: Any  # None in a run without edges

    def log(self, log_time: int, records: list[bytes], transforms: bytes, fleet: bytes, edges: bytes) -> None:
        # log_time positional: a keyword costs the native call a quarter of a microsecond.
        for channel, record in zip(self.records, records):
            channel.log(record, log_time)
        self.tf.log(transforms, log_time)
        self.fleet.log(fleet, log_time)
        if self.edges is not None:
            self.edges.log(edges, log_time)


class _OneStep:
    """The block of one step: a stop signal arriving inside waits for its end (a class, not a
    generator context manager: it is entered every step)."""

    __slots__ = ("_writer",)

    def __init__(self, writer: RunLogWriter) -> None:
        self._writer = writer

    def __enter__(self) -> None:
        self._writer._busy = True

    def __exit__(self, kind: type[BaseException] | None, *rest: object) -> None:
        self._writer._busy = False
        if kind is None:
            self._writer._raise_pending_stop()


class _Both:
    """One channel of the file and its twin on the live server, logged together."""

    __slots__ = ("file", "live")

    def __init__(self, file: Any, live: Any) -> None:
        self.file, self.live = file, live

    def log(self, message: Any, *, log_time: int) -> None:
        self.file.log(message, log_time=log_time)
        self.live.log(message, log_time=log_time)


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
        norm_fields: Sequence[str] = (),
        live: LiveView | None = None,
        compression: str = "none",
    ) -> None:
        """`compression`: of every chunk, one of `COMPRESSIONS`. `edge_fields`: scalar fields
        every edge message has after its `value` (a run with link models: `sent`, `delivered`,
        `dropped` and `age`), given per edge after its payload in a packed step. `norm_fields`:
        vector vessel fields whose Euclidean norm the vessel record also carries (as
        `<name>_norm`, for Foxglove's plots; the reader leaves it out).
        `live`: a server to show the run on as well (every step, or at most
        `cosim.log.live.STEPS_PER_SECOND` a second); the writer stops it on closing."""
        self.path = Path(path)
        self._live = live
        try:
            self._check_layout(vessel_ids, edges, vessel_fields, fleet_fields, paths, edge_payload_length,
                               flush_every, edge_sources, edge_fields, norm_fields)
            if compression not in COMPRESSIONS:
                raise ValueError(f"compression is {compression!r}, expected one of {', '.join(map(repr, COMPRESSIONS))}")
        except BaseException:
            self._stop_live()
            raise
        self._closed = False
        self._busy = False
        self._step_guard = _OneStep(self)
        self._stop_signal: int | None = None
        self._stop_pending = False
        self._last_tick = -1
        self._last_log_time = 0
        self._steps_since_flush = 0
        self._realtime: Any = None

        if self.path.exists():  # never overwrite: a log already written stays
            self._stop_live()
            raise CosimError(f"{self.path}: a file is already there; choose another log path or remove it")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            open(self.path, "xb").close()  # the path claimed here, with the OS's own reason if it cannot be
        except OSError as error:
            self._stop_live()
            raise CosimError(f"{self.path}: cannot create the run log ({error.strerror})") from error
        try:
            self._context = sdk.Context()
            # By path the SDK writes the file itself: through a Python stream every record a flush
            # writes is a call into Python (some 40 % more a flush).
            # No chunk size: chunks end only in `_flush`, never in the middle of a step.
            options = MCAPWriteOptions(compression=COMPRESSIONS[compression], chunk_size=None, profile="")
            self._mcap = sdk.open_mcap(self.path, allow_overwrite=True, context=self._context, writer_options=options)
        except BaseException:
            self._stop_live()
            raise
        try:
            self._write_preamble(run_id, scenario_name, scenario_yaml, seed)
        except BaseException:
            self._finish()
            raise

    def _check_layout(
        self,
        vessel_ids: Sequence[str],
        edges: Sequence[tuple[str, str]],
        vessel_fields: Mapping[str, int],
        fleet_fields: Mapping[str, int],
        paths: Mapping[str, np.ndarray],
        edge_payload_length: int,
        flush_every: int,
        edge_sources: Mapping[tuple[str, str], str] | None,
        edge_fields: Mapping[str, int] | None,
        norm_fields: Sequence[str],
    ) -> None:
        self._vessel_ids = self._check_vessel_ids(vessel_ids)
        self._vessel_fields = _check_fields("vessel_fields", vessel_fields)
        for name in _POSE_FIELDS:
            if self._vessel_fields.get(name) != 1:
                raise ValueError(f"vessel_fields: needs scalar field {name!r} (the pose drawn in Foxglove)")
        self._fleet_fields = _check_fields("fleet_fields", fleet_fields)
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
        self._edge_stride = edge_payload_length + sum(self._edge_fields.values())
        self._norm_fields = self._check_norm_fields(norm_fields)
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

    def _check_norm_fields(self, names: Sequence[str]) -> list[str]:
        for name in names:
            if self._vessel_fields.get(name, 1) < 2:
                raise ValueError(f"norm_fields: {name!r} is not a vector field of the vessel records")
            if f"{name}{schemas.NORM_SUFFIX}" in self._vessel_fields:
                raise ValueError(f"norm_fields: the records already have a field {name + schemas.NORM_SUFFIX!r}")
        return list(names)

    # -- opening ----------------------------------------------------------------------------

    def _channel(self, make: Callable[[sdk.Context], Any]) -> Any:
        """A channel of the file, and of the live server too when there is one."""
        channel = make(self._context)
        return channel if self._live is None else _Both(channel, make(self._live.context))

    @staticmethod
    def _record_channel(context: sdk.Context, topic: str, layout: schemas.RecordLayout | schemas.EdgesLayout) -> Any:
        """The native channel behind `foxglove.Channel`: it logs bytes as they are, without the
        wrapper's checks for JSON and str (a third of the per-step cost of logging)."""
        schema = sdk.Schema(name=layout.name, encoding=schemas.SCHEMA_ENCODING, data=layout.schema())
        return sdk.Channel(topic, schema=schema, message_encoding=schemas.MESSAGE_ENCODING, context=context).base

    @staticmethod
    def _transforms_channel(context: sdk.Context) -> Any:
        """/tf as the SDK's typed channel has it (its schema, protobuf), logging the bytes
        `StepBytes.transforms` encodes as the SDK's `FrameTransforms.encode()` does."""
        schema = FrameTransforms.get_schema()
        return sdk.Channel(topics.TF_TOPIC, schema=schema, message_encoding=schema.encoding, context=context).base

    def _step_channels(self, context: sdk.Context) -> _StepChannels:
        vessel_layout = schemas.vessel_record(self._vessel_fields, self._norm_fields)
        edges_layout = schemas.EdgesLayout(tuple(self._edge_list), self._payload_length, self._edge_fields)
        return _StepChannels(
            records=[
                self._record_channel(context, topics.vessel_record_topic(vessel_id), vessel_layout)
                for vessel_id in self._vessel_ids
            ],
            tf=self._transforms_channel(context),
            fleet=self._record_channel(context, topics.FLEET_TOPIC, schemas.fleet_record(self._fleet_fields)),
            edges=self._record_channel(context, topics.EDGES_TOPIC, edges_layout) if self._edge_list else None,
        )

    def _static(self, make: Callable[[sdk.Context], Any], message: Any) -> None:
        """A message written once at the start, and sent to every live client that subscribes."""
        make(self._context).log(message, log_time=0)
        if self._live is not None:
            self._live.keep(make(self._live.context), message, 0)

    def _write_preamble(self, run_id: str, scenario_name: str, scenario_yaml: str, seed: int) -> None:
        """What a log needs to reproduce and show its run, flushed before the first step."""
        self._mcap.attach(
            log_time=0, create_time=0, name=topics.SCENARIO_ATTACHMENT, media_type=topics.SCENARIO_MEDIA_TYPE,
            data=scenario_yaml.encode(),
        )
        self._mcap.attach(
            log_time=0, create_time=0, name=topics.PATHS_ATTACHMENT, media_type=topics.PATHS_MEDIA_TYPE,
            data=orjson.dumps(self._paths, option=orjson.OPT_SERIALIZE_NUMPY),
        )
        # The SDK names itself in the MCAP header; the run metadata names this project.
        run = {"run_id": run_id, "scenario_name": scenario_name, "seed": str(seed), "created_by": LIBRARY}
        if self._edge_sources is not None:
            run["edge_sources"] = json.dumps(self._edge_sources)
        self._mcap.write_metadata(topics.RUN_METADATA, run)
        self._mcap.write_metadata(
            topics.LAYOUT_METADATA,
            {
                "format_version": topics.FORMAT_VERSION,
                "vessel_ids": json.dumps(self._vessel_ids),
                "edges": json.dumps(self._edge_list),
                "vessel_fields": json.dumps(self._vessel_fields),
                "fleet_fields": json.dumps(self._fleet_fields),
                "edge_payload_length": str(self._payload_length),
            }
            | ({"edge_fields": json.dumps(self._edge_fields)} if self._edge_fields else {})
            | ({"norm_fields": json.dumps(self._norm_fields)} if self._norm_fields else {}),
        )

        start = foxglove.stamp(0)
        colors = [foxglove.vessel_rgb(index) for index in range(len(self._vessel_ids))]
        paths = [
            foxglove.path_entity(start, topics.WORLD_FRAME, vessel_id, rgb, self._paths[vessel_id])
            for vessel_id, rgb in zip(self._vessel_ids, colors)
        ]
        self._static(lambda c: SceneUpdateChannel(topics.SCENE_PATHS_TOPIC, context=c), foxglove.scene_update(paths))
        hulls = [
            foxglove.vessel_entity(start, topics.vessel_frame(vessel_id), vessel_id, rgb)
            for vessel_id, rgb in zip(self._vessel_ids, colors)
        ]
        self._static(lambda c: SceneUpdateChannel(topics.SCENE_VESSELS_TOPIC, context=c), foxglove.scene_update(hulls))

        self._file_steps = self._step_channels(self._context)
        self._live_steps = None if self._live is None else self._step_channels(self._live.context)
        self._events = self._channel(lambda c: LogChannel(topics.EVENTS_TOPIC, context=c))

        # Per step, the records and /tf in one C call each (cosim/log/_step.c), from the
        # vessels' values as the recorder gathered them.
        offsets = _offsets(self._vessel_fields)
        self._step_bytes = StepBytes(
            vessels=len(self._vessel_ids),
            record_length=self._record_length,
            norms=tuple((offsets[name], self._vessel_fields[name]) for name in self._norm_fields),
            pose=tuple(offsets[name] for name in _POSE_FIELDS),
            parent=topics.WORLD_FRAME.encode(),
            children=tuple(topics.vessel_frame(vessel_id).encode() for vessel_id in self._vessel_ids),
        )
        vessel_counters = schemas.vessel_record(self._vessel_fields, self._norm_fields).counters
        self._pack_head = struct.Struct(f"<{len(vessel_counters)}qd").pack
        self._pack_fleet = schemas.fleet_record(self._fleet_fields).packer.pack
        self._pack_edges_head = struct.Struct(f"<{len(schemas.EdgesLayout.counters)}qd").pack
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
        """Log one lockstep step, given as flat float64 values (a numpy array as the orchestrator
        gathers them from the agents' records, or any sequence of floats; no per-field dicts on
        the per-tick path): `vessels` holds every vessel's record in `vessel_ids` order, each its
        `vessel_fields` in order; `fleet` the `fleet_fields` in order; `edges` one payload (and
        its `edge_fields`) per edge in `edges` order, all sent at `tick_sent` (default `tick`).
        Written in a fixed order: per vessel its record, every vessel's transform in one
        message, the fleet record, then every edge's message in one."""
        with self._step_guard:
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
        # Every message is encoded before any is logged, so a failure leaves no half step.
        values = np.ascontiguousarray(vessels, dtype="<f8")
        records = self._step_bytes.records(self._pack_head(tick, t), values)
        log_time = round(t * 1e9)
        transforms = self._step_bytes.transforms(*divmod(log_time, 1_000_000_000), values)
        fleet_record = self._pack_fleet(tick, t, *fleet)
        edge_message = self._pack_edges_head(tick, tick_sent, t) + np.asarray(edges, dtype="<f8").tobytes()

        self._file_steps.log(log_time, records, transforms, fleet_record, edge_message)
        self._last_tick = tick
        self._last_log_time = log_time
        self._steps_since_flush += 1
        if self._steps_since_flush >= self._flush_every:
            self._flush()
        if self._live_steps is not None and self._live is not None and self._live.due():
            self._live_steps.log(log_time, records, transforms, fleet_record, edge_message)
            self._live.broadcast_time(log_time)

    def _check_step(self, caller: str, tick: int, t: float) -> None:
        if self._closed:
            raise ValueError(f"{self.path}: {caller} after close")
        if tick <= self._last_tick:
            raise ValueError(f"{caller}: tick {tick} does not follow tick {self._last_tick}")
        if not t >= 0.0:
            raise ValueError(f"{caller}: simulation time {t} is not >= 0")

    def write_realtime(self, tick: int, t: float, factor: float, factor_mean: float, target: float) -> None:
        """The real-time factor a paced run achieved up to `tick`, on its own channel (wall-clock
        facts: not read back by `load_run`, so never compared between runs)."""
        if self._realtime is None:
            self._realtime = self._channel(lambda c: self._record_channel(c, topics.REALTIME_TOPIC, schemas.REALTIME))
            self._pack_realtime = schemas.REALTIME.packer.pack
        message = self._pack_realtime(tick, t, factor, factor_mean, target)
        self._realtime.log(message, log_time=round(t * 1e9))

    def _flush(self) -> None:
        """End the chunk and hand the bytes to the OS: enough to survive a killed process."""
        self._mcap.flush()
        self._steps_since_flush = 0

    # -- faults and closing -----------------------------------------------------------------

    def _note(self, message: str) -> None:
        entry = foxglove.error_entry(foxglove.stamp(self._last_log_time), message, LIBRARY)
        self._events.log(entry, log_time=self._last_log_time)
        self._flush()

    def _stop_live(self) -> None:
        if self._live is not None:
            self._live.close()

    def _finish(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._mcap.close()
        finally:
            self._stop_live()

    def close(self) -> None:
        """Write the summary and footer; the file is then complete. Closing twice is harmless."""
        with self._step_guard:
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
