"""The run log: bit-identical round trip, simulation-time stamps, the records' ROS 1 schemas and
Foxglove's official ones, the scenario inside the file, and recovery of killed or signalled runs."""

from __future__ import annotations

import math
import os
import re
import selectors
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from cosim.errors import CosimError
from cosim.log import schemas
from cosim.log.reader import load_run
from cosim.log.writer import RunLogWriter, finish_on_signals

import log_messages
import synthetic_run as synthetic
from synthetic_run import write_step

HELPER = Path(__file__).with_name("synthetic_run.py")
STEPS = 200


def write_synthetic(path: Path, steps: int = STEPS, **overrides) -> Path:
    with RunLogWriter(**{**synthetic.writer_arguments(path), **overrides}) as log:
        for tick in range(steps):
            write_step(log, tick, *synthetic.step(tick))
    return path


def bits(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).view(np.uint64)


def assert_steps_match(log, ticks: range) -> None:
    """Every field of every kept step is bit-identical to what the synthetic run wrote."""
    assert log.ticks.tolist() == list(ticks)
    assert len(ticks) > 0, "no steps to compare"
    expected = [synthetic.step(tick) for tick in ticks]
    assert np.array_equal(bits(log.t), bits([t for t, _, _, _ in expected]))
    for vessel_id in synthetic.VESSEL_IDS:
        for name in synthetic.VESSEL_FIELDS:
            written = [vessels[vessel_id][name] for _, vessels, _, _ in expected]
            assert np.array_equal(bits(log.vessels[vessel_id][name]), bits(written)), (vessel_id, name)
    for name in synthetic.FLEET_FIELDS:
        assert np.array_equal(bits(log.fleet[name]), bits([fleet[name] for _, _, fleet, _ in expected])), name
    for edge in synthetic.EDGES:
        sent = [(m[2], m[3]) for _, _, _, messages in expected for m in messages if (m[0], m[1]) == edge]
        assert log.edges[edge]["tick"].tolist() == list(ticks)
        assert log.edges[edge]["tick_sent"].tolist() == [tick_sent for tick_sent, _ in sent]
        assert np.array_equal(bits(log.edges[edge]["value"]), bits([value for _, value in sent]))


def raw_messages(path: Path):
    """(schema, channel, message, decoded), decoded by the schemas the file carries."""
    yield from log_messages.messages(path)


def stamp_ns(timestamp) -> int:
    return timestamp.seconds * 1_000_000_000 + timestamp.nanos


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    return write_synthetic(tmp_path_factory.mktemp("log") / "run.mcap")


def test_every_field_reads_back_bit_identical(run_file):
    log = load_run(run_file)
    assert log.complete
    assert log.faults == []
    assert log.vessel_ids == list(synthetic.VESSEL_IDS)
    assert_steps_match(log, range(STEPS))
    assert log.vessels["v1"]["tau"].shape == (STEPS, 3)
    assert log.vessels["v1"]["gamma"].shape == (STEPS,)
    assert log.fleet["theta"].shape == (STEPS, 2)
    for vessel_id, path in synthetic.PATHS.items():
        assert np.array_equal(bits(log.paths[vessel_id]), bits(path))


def test_awkward_floats_survive(run_file):
    """Subnormals, -0.0 and the extremes of float64 keep their exact bits."""
    probe = load_run(run_file).vessels["v1"]["probe"]
    assert np.signbit(probe[1, 1]) and probe[1, 1] == 0.0  # tick 1, vessel 0 -> -0.0
    assert probe[0, 0] == 5e-324
    assert probe[2, 2] == 1.7976931348623157e308


def test_log_time_is_simulation_time_in_nanoseconds(run_file):
    seen_topics = set()
    for _, channel, message, decoded in raw_messages(run_file):
        seen_topics.add(channel.topic)
        if "t" in decoded:  # step records and edge messages
            expected = round(decoded["t"] * 1e9)
        else:  # Foxglove messages carry the time as a protobuf Timestamp
            foxglove_message = decoded["_message"]
            stamped = foxglove_message.transforms[0] if channel.topic == "/tf" else foxglove_message.entities[0]
            expected = stamp_ns(stamped.timestamp)
        assert message.log_time == message.publish_time == expected, channel.topic
    last_step = round(synthetic.step_time(STEPS - 1) * 1e9)
    with open(run_file, "rb") as stream:
        statistics = make_reader(stream).get_summary().statistics
    assert (statistics.message_start_time, statistics.message_end_time) == (0, last_step)
    assert "/tf" in seen_topics and "/scene/paths" in seen_topics


EXPECTED_SCHEMAS = {
    "/tf": "foxglove.FrameTransforms",
    "/scene/vessels": "foxglove.SceneUpdate",
    "/scene/paths": "foxglove.SceneUpdate",
    "/fleet/cooperation": "cosim/FleetRecord",
    "/vessels/v1/record": "cosim/VesselRecord",
    "/vessels/v2/record": "cosim/VesselRecord",
    "/vessels/v3/record": "cosim/VesselRecord",
    "/network/edges": "cosim/EdgeMessages",
}


def test_channels_carry_the_official_foxglove_schemas_and_flat_records(run_file):
    """Foxglove's channels in protobuf with the SDK's schemas, the project's records as ros1
    with a ros1msg schema; every message decodes by the schema in the file alone, and every Foxglove
    message keeps the official schema's rules (a channel with no message is not in the file:
    /run/events of a run without faults)."""
    with open(run_file, "rb") as stream:
        summary = make_reader(stream).get_summary()
    channels = {channel.topic: channel for channel in summary.channels.values()}
    assert {topic: summary.schemas[c.schema_id].name for topic, c in channels.items()} == EXPECTED_SCHEMAS
    for topic, channel in channels.items():
        schema = summary.schemas[channel.schema_id]
        if topic.startswith(("/tf", "/scene/")):
            assert (channel.message_encoding, schema.encoding) == ("protobuf", "protobuf"), topic
        else:
            assert (channel.message_encoding, schema.encoding) == ("ros1", "ros1msg"), topic
    counts = dict.fromkeys(channels, 0)
    for schema, channel, _, decoded in raw_messages(run_file):
        counts[channel.topic] += 1
        if schema.encoding == "protobuf":
            assert log_messages.conformance_problems(decoded["_message"]) == [], channel.topic
    assert counts["/tf"] == STEPS and counts["/scene/paths"] == counts["/scene/vessels"] == 1


def test_every_foxglove_message_of_a_paper_run_keeps_the_official_schema(tmp_path):
    """A short run of the paper's scenario, as `cosim run` writes it: every foxglove.* message
    decodes by the file's own protobuf descriptors with no field the schema lacks, and keeps
    the schema's rules; the vessel records carry |z1| for the plots."""
    from cosim.config.loading import load_scenario
    from cosim.locations import CONFIGS
    from cosim.run import run_scenario

    path = tmp_path / "paper.mcap"
    run_scenario(load_scenario(CONFIGS / "paper.yaml", ["time.duration=20"]), log_path=path, figures=False)
    checked = {}
    for schema, channel, _, decoded in raw_messages(path):
        if schema.name.startswith("foxglove."):
            assert schema.encoding == "protobuf" and channel.message_encoding == "protobuf"
            assert log_messages.conformance_problems(decoded["_message"]) == [], channel.topic
            checked[schema.name] = checked.get(schema.name, 0) + 1
        elif channel.topic == "/vessels/v1/record":
            assert decoded["z1_norm"] == pytest.approx(math.hypot(*decoded["z1"]), rel=1e-15)
    assert checked == {"foxglove.SceneUpdate": 2, "foxglove.FrameTransforms": 201}


def test_record_schemas_name_every_field_in_order(run_file):
    """What Foxglove plots by: the ros1msg schema of a record is its fields in order, vectors as
    fixed-length arrays, after the tick and the time."""
    record = next(decoded for _, channel, _, decoded in raw_messages(run_file) if channel.topic == "/vessels/v1/record")
    assert list(record) == ["tick", "t", *synthetic.VESSEL_FIELDS]
    assert len(record["tau"]) == 3 and isinstance(record["zeta"], float)
    edges = next(decoded for _, channel, _, decoded in raw_messages(run_file) if channel.topic == "/network/edges")
    assert list(edges) == ["tick", "tick_sent", "t", "from_v1_to_v2", "from_v2_to_v1", "from_v2_to_v3", "from_v3_to_v2"]
    assert list(edges["from_v2_to_v3"]) == ["value"]


def test_transforms_move_hulls_locked_to_each_vessel_frame(run_file):
    tick = 121
    _, vessels, _, _ = synthetic.step(tick)
    log_time = round(synthetic.step_time(tick) * 1e9)
    transforms, scenes = {}, []
    for _, channel, message, decoded in raw_messages(run_file):
        if channel.topic == "/tf" and message.log_time == log_time:
            transforms.update({item.child_frame_id: item for item in decoded["_message"].transforms})
        if channel.topic == "/scene/vessels":
            scenes.append(decoded["_message"])
    assert len(transforms) == 3 and len(scenes) == 1  # hulls written once, moved by /tf
    for vessel_id, record in vessels.items():
        transform = transforms[f"vessel_{vessel_id}"]
        assert transform.parent_frame_id == "world"
        translation = transform.translation
        assert (translation.x, translation.y, translation.z) == (record["x"], record["y"], 0.0)
        q = transform.rotation
        assert math.isclose(math.hypot(q.z, q.w), 1.0) and q.x == q.y == 0.0
        # the body x axis rotated by q points along the heading psi
        bow = (q.w**2 - q.z**2, 2.0 * q.w * q.z)
        assert bow == pytest.approx((math.cos(record["psi"]), math.sin(record["psi"])), abs=1e-12)

    entities = {entity.id: entity for entity in scenes[0].entities}
    assert list(entities) == list(synthetic.VESSEL_IDS)
    hull = entities["v2"].lines[0]
    assert entities["v2"].frame_id == "vessel_v2" and entities["v2"].frame_locked is True
    assert hull.type == 1 and len(hull.points) >= 3  # LINE_LOOP outline
    assert hull.points[0].x > 0.0 and hull.points[0].y == 0.0  # bow along body x
    assert entities["v2"].texts[0].text == "v2"

    paths = next(decoded["_message"] for _, channel, _, decoded in raw_messages(run_file) if channel.topic == "/scene/paths")
    for entity in paths.entities:
        assert entity.frame_id == "world" and (entity.lifetime.seconds, entity.lifetime.nanos) == (0, 0)
        assert entity.lines[0].type == 0  # LINE_STRIP
        points = [(point.x, point.y) for point in entity.lines[0].points]
        assert np.array_equal(bits(points), bits(synthetic.PATHS[entity.id]))


def test_scenario_attachment_and_run_metadata_reproduce_the_run(run_file):
    with open(run_file, "rb") as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        attachments = list(reader.iter_attachments())
        metadata = {record.name: record.metadata for record in reader.iter_metadata()}
    assert header.library.startswith("foxglove-sdk-python/")  # the SDK names itself; the run metadata names us
    assert [(a.name, a.media_type) for a in attachments] == [("scenario.yaml", "application/yaml"), ("paths.json", "application/json")]
    assert attachments[0].data.decode() == synthetic.SCENARIO_YAML
    run = {"run_id": "synthetic-0001", "scenario_name": "synthetic", "seed": "42", "created_by": "cosim-fleet 0.1.0"}
    assert metadata["run"] == run
    log = load_run(run_file)
    assert log.run == run
    assert log.scenario_yaml == synthetic.SCENARIO_YAML


def test_non_finite_values_are_native_doubles_and_come_back_as_nan(tmp_path):
    """float64 holds NaN and infinities as they are (the schema allows any double); the
    reader gives every non-finite value as NaN, as the run's in-memory history does."""
    path = tmp_path / "nan.mcap"
    t, vessels, fleet, edges = synthetic.step(0)
    vessels["v2"]["zeta"] = float("nan")
    vessels["v3"]["tau"] = np.array([1.0, float("inf"), -2.0])
    with RunLogWriter(**synthetic.writer_arguments(path)) as log:
        write_step(log, 0, t, vessels, fleet, edges)
    records = {channel.topic: decoded for _, channel, _, decoded in raw_messages(path) if "record" in channel.topic}
    assert math.isnan(records["/vessels/v2/record"]["zeta"]) and records["/vessels/v3/record"]["tau"][1] == math.inf
    loaded = load_run(path)
    assert np.isnan(loaded.vessels["v2"]["zeta"][0])
    tau = loaded.vessels["v3"]["tau"][0]
    assert tau[0] == 1.0 and np.isnan(tau[1]) and tau[2] == -2.0


def test_steps_flushed_before_a_crash_are_recovered_without_the_footer(tmp_path):
    path, snapshot = tmp_path / "run.mcap", tmp_path / "killed.mcap"
    with RunLogWriter(**synthetic.writer_arguments(path), flush_every=5) as log:
        for tick in range(23):
            write_step(log, tick, *synthetic.step(tick))
        shutil.copyfile(path, snapshot)  # what the disk holds if the process dies now
    recovered = load_run(snapshot)
    assert not recovered.complete
    assert_steps_match(recovered, range(20))
    assert recovered.scenario_yaml == synthetic.SCENARIO_YAML
    assert recovered.run["run_id"] == "synthetic-0001"
    assert set(recovered.paths) == set(synthetic.VESSEL_IDS)
    finished = load_run(path)
    assert finished.complete and len(finished.ticks) == 23


def test_a_torn_last_chunk_is_dropped(tmp_path):
    path, torn = tmp_path / "run.mcap", tmp_path / "torn.mcap"
    with RunLogWriter(**synthetic.writer_arguments(path)) as log:
        for tick in range(10):
            write_step(log, tick, *synthetic.step(tick))
            if tick == 8:
                size_after_nine_steps = path.stat().st_size
        size_after_ten_steps = path.stat().st_size
    data = path.read_bytes()
    torn.write_bytes(data[: (size_after_nine_steps + size_after_ten_steps) // 2])
    recovered = load_run(torn)
    assert not recovered.complete
    assert_steps_match(recovered, range(9))


@pytest.mark.parametrize("compression, stored_as", [("none", ""), ("lz4", "lz4"), ("zstd", "zstd")])
def test_chunks_are_compressed_as_asked_and_read_back_whole_or_torn(tmp_path, compression, stored_as):
    path, torn, sizes = tmp_path / "run.mcap", tmp_path / "torn.mcap", []
    with RunLogWriter(**synthetic.writer_arguments(path), flush_every=5, compression=compression) as log:
        for tick in range(23):
            write_step(log, tick, *synthetic.step(tick))
            if tick in (14, 19):
                sizes.append(path.stat().st_size)
    with path.open("rb") as stream:
        chunks = [record for record in StreamReader(stream, emit_chunks=True).records if isinstance(record, Chunk)]
    assert len(chunks) >= 5 and {chunk.compression for chunk in chunks} == {stored_as}
    assert_steps_match(load_run(path), range(23))
    torn.write_bytes(path.read_bytes()[: sum(sizes) // 2])  # the fourth chunk cut short
    assert_steps_match(load_run(torn), range(15))


def test_an_unknown_compression_is_refused_before_any_file(tmp_path):
    path = tmp_path / "run.mcap"
    with pytest.raises(ValueError, match=r"^compression is 'gzip', expected one of 'none', 'lz4', 'zstd'$"):
        RunLogWriter(**synthetic.writer_arguments(path), compression="gzip")
    assert not path.exists()


def start_helper(path: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(HELPER), str(path), "100000", "0.02"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for_line(process: subprocess.Popen, wanted: str, timeout: float = 20.0) -> None:
    """Read the helper's output until `wanted` appears, within a bounded time."""
    deadline = time.monotonic() + timeout
    with selectors.DefaultSelector() as selector:
        selector.register(process.stdout, selectors.EVENT_READ)
        while time.monotonic() < deadline:
            if selector.select(timeout=max(deadline - time.monotonic(), 0.0)):
                line = process.stdout.readline()
                if line.strip() == wanted:
                    return
                if not line:
                    break
    process.kill()
    process.wait(timeout=10)
    raise AssertionError(f"helper never printed {wanted!r}: {process.stderr.read()}")


def test_a_run_killed_with_sigkill_leaves_every_flushed_step(tmp_path):
    path = tmp_path / "killed.mcap"
    process = start_helper(path)
    try:
        wait_for_line(process, "flushed 30")
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
        process.stdout.close()
        process.stderr.close()
    recovered = load_run(path)
    assert not recovered.complete
    kept = len(recovered.ticks)
    assert kept >= 31
    assert_steps_match(recovered, range(kept))


@pytest.mark.parametrize(
    ("stop_signal", "returncode"),
    [(signal.SIGTERM, 128 + signal.SIGTERM), (signal.SIGINT, -signal.SIGINT)],
)
def test_a_stop_signal_finishes_the_file(tmp_path, stop_signal, returncode):
    path = tmp_path / "stopped.mcap"
    process = start_helper(path)
    try:
        wait_for_line(process, "flushed 20")
        process.send_signal(stop_signal)
        assert process.wait(timeout=10) == returncode  # SIGINT: uncaught KeyboardInterrupt
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=10)
        process.stdout.close()
        process.stderr.close()
    log = load_run(path)
    assert log.complete
    assert log.faults == [f"run stopped by {stop_signal.name}"]
    assert len(log.ticks) >= 21
    assert_steps_match(log, range(len(log.ticks)))


class SignalOnRead(list):
    """Values that send SIGTERM to this process the first time the writer looks at them (their
    length, checked first), i.e. in the middle of writing a step."""

    sent = False

    def __len__(self):
        if not self.sent:
            self.sent = True
            os.kill(os.getpid(), signal.SIGTERM)
        return super().__len__()


def test_a_signal_inside_a_step_stops_the_run_after_that_step(tmp_path):
    path = tmp_path / "deferred.mcap"
    before = signal.getsignal(signal.SIGTERM)
    with (
        pytest.raises(SystemExit) as stopped,
        RunLogWriter(**synthetic.writer_arguments(path)) as log,
        finish_on_signals(log),
    ):
        for tick in range(3):
            write_step(log, tick, *synthetic.step(tick))
        t, *step = synthetic.step(3)
        vessels, fleet, edges, tick_sent = synthetic.packed_step(log, *step)
        values = SignalOnRead(vessels)
        log.write_packed_step(3, t, values, fleet, edges, tick_sent=tick_sent)
        raise AssertionError("write_packed_step returned although SIGTERM arrived during it")
    assert values.sent
    assert stopped.value.code == 143
    assert signal.getsignal(signal.SIGTERM) is before
    loaded = load_run(path)
    assert loaded.complete
    assert loaded.faults == ["run stopped by SIGTERM"]
    assert_steps_match(loaded, range(4))  # step 3 is whole


def test_handlers_are_restored_after_a_clean_run(tmp_path):
    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    with RunLogWriter(**synthetic.writer_arguments(tmp_path / "clean.mcap")) as log, finish_on_signals(log):
        assert signal.getsignal(signal.SIGTERM) is not before[signal.SIGTERM]
        write_step(log, 0, *synthetic.step(0))
    assert {s: signal.getsignal(s) for s in before} == before


def test_a_fault_is_recorded_before_close(tmp_path):
    raised = tmp_path / "raised.mcap"
    with pytest.raises(RuntimeError), RunLogWriter(**synthetic.writer_arguments(raised)) as log:
        write_step(log, 0, *synthetic.step(0))
        raise RuntimeError("plant of v3 diverged")
    loaded = load_run(raised)
    assert loaded.complete and loaded.faults == ["run ended by RuntimeError: plant of v3 diverged"]
    assert loaded.ticks.tolist() == [0]


class Unwritable:
    """Not a number: packing a record fails on it."""


def test_a_step_that_fails_to_encode_writes_nothing_of_itself(tmp_path):
    """Every message of a step is encoded before any is added: a value that fails in the last
    vessel's record leaves none of the earlier vessels' records in the file."""
    path = tmp_path / "bad.mcap"
    with RunLogWriter(**synthetic.writer_arguments(path)) as log:
        write_step(log, 0, *synthetic.step(0))
        t, *step = synthetic.step(1)
        vessels, fleet, edges, tick_sent = synthetic.packed_step(log, *step)
        vessels[-1] = Unwritable()  # v3's last field, encoded after v1's and v2's records
        with pytest.raises(TypeError):
            log.write_packed_step(1, t, vessels, fleet, edges, tick_sent=tick_sent)
        write_step(log, 1, *synthetic.step(1))
    assert_steps_match(load_run(path), range(2))
    # tick 1 once: 3 vessel records, /tf, the fleet record and the edges' message
    tick_1 = round(synthetic.step_time(1) * 1e9)
    assert [message.log_time for _, _, message, _ in raw_messages(path)].count(tick_1) == 3 + 1 + 1 + 1


def test_unreadable_files_name_the_file(tmp_path):
    missing = tmp_path / "missing.mcap"
    with pytest.raises(CosimError) as error:
        load_run(missing)
    assert str(error.value) == f"{missing}: no such run log"

    text = tmp_path / "notes.mcap"
    text.write_text("not a log\n")
    with pytest.raises(CosimError) as error:
        load_run(text)
    assert str(error.value) == f"{text}: not an MCAP file (wrong magic bytes)"

    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        writer.finish()
    with pytest.raises(CosimError) as error:
        load_run(foreign)
    assert str(error.value) == f"{foreign}: MCAP file without cosim 'run' and 'layout' metadata, not a run log"


def test_an_uncreatable_log_names_the_file(tmp_path):
    blocker = tmp_path / "blocker"
    blocker.write_text("a file where a directory should be\n")
    path = blocker / "run.mcap"
    with pytest.raises(CosimError, match="^" + re.escape(f"{path}: cannot create the run log (")):
        RunLogWriter(**synthetic.writer_arguments(path))


def test_a_file_cut_at_any_byte_gives_whole_steps_or_a_clear_error(tmp_path):
    """Wherever a crash truncates the file, the reader keeps a prefix of whole, exact steps or
    says the file is no run log; it never fails with anything else."""
    data = write_synthetic(tmp_path / "full.mcap", steps=30).read_bytes()
    cut_file = tmp_path / "cut.mcap"
    kept_counts = []
    for cut in [*range(0, 400, 13), *range(400, len(data), len(data) // 80)]:
        cut_file.write_bytes(data[:cut])
        try:
            log = load_run(cut_file)
        except CosimError as error:
            assert str(error).startswith(f"{cut_file}: "), error
            continue
        assert not log.complete
        kept_counts.append(len(log.ticks))
        if len(log.ticks):
            assert_steps_match(log, range(len(log.ticks)))
    assert kept_counts == sorted(kept_counts) and kept_counts[-1] >= 28


# -- the orchestrator's packed path ---------------------------------------------------------

# Numbers whose JSON text is easy to get wrong: exponents of one and three digits, the
# boundaries where the shortest text switches to an exponent (1e-4, 1e16), [1e-5, 1e-4) and
# its neighbours inside longer numbers (10.00001), subnormals, extremes, and -0.0.
AWKWARD_TEXTS = (
    1e-5, -1.234e-5, 9.999999999999999e-05, 1e-4, 0.00012, 1e-7, -3.2e-9, 1e-10, 1.5e-100, 5e-324,
    2.2250738585072014e-308, 10.00001, -20.0000123, 0.1, 1 / 3, -0.0, 0.0, 1e15, 9999999999999998.0, 1e16,
    1.2345678901234567e17, 1e22, 1.7976931348623157e308, 123456789.98765432, 2.0**60, 300.0,
)


def awkward_numbers(rng: np.random.Generator, count: int) -> list[float]:
    """A mix of every exponent (random bits, so also NaN and infinity now and then), everyday
    magnitudes, short decimals, and AWKWARD_TEXTS."""
    kind = rng.integers(0, 4, count)
    bits_drawn = rng.integers(0, 2**64, count, dtype=np.uint64).view(np.float64)
    everyday = rng.normal(size=count) * 10.0 ** rng.uniform(-12, 18, count)
    short = np.round(rng.normal(size=count) * 1e4) / 10.0 ** rng.integers(0, 10, count)
    awkward = np.array(AWKWARD_TEXTS)[rng.integers(0, len(AWKWARD_TEXTS), count)]
    return np.choose(kind, [bits_drawn, everyday, short, awkward]).tolist()


def random_step(rng: np.random.Generator) -> tuple[dict, dict, list]:
    def record(fields):
        return {name: (awkward_numbers(rng, 1)[0] if length == 1 else awkward_numbers(rng, length))
                for name, length in fields.items()}

    vessels = {vessel_id: record(synthetic.VESSEL_FIELDS) for vessel_id in synthetic.VESSEL_IDS}
    return vessels, record(synthetic.FLEET_FIELDS), [awkward_numbers(rng, 1)[0] for _ in synthetic.EDGES]


def packed(fields: dict[str, int], records: list[dict]) -> list[float]:
    flat = []
    for values in records:
        for name, length in fields.items():
            flat += [values[name]] if length == 1 else list(values[name])
    return flat


def raw_records(path: Path) -> list[tuple[str, int, int, int, bytes]]:
    with open(path, "rb") as stream:
        return [(channel.topic, message.log_time, message.publish_time, message.sequence, message.data)
                for _, channel, message in make_reader(stream).iter_messages(log_time_order=False)]


def step_message(counters: tuple[int, ...], t: float, fields: dict[str, int], values: dict) -> bytes:
    """A record as the log must hold it, spelt out: the int64 counters, the time, then every
    field in declared order as little-endian float64, non-finite values as they are."""
    flat = []
    for name, length in fields.items():
        flat += [float(values[name])] if length == 1 else [float(value) for value in values[name]]
    return struct.pack(f"<{len(counters)}q", *counters) + struct.pack(f"<{1 + len(flat)}d", t, *flat)


def test_packed_steps_write_every_number_exactly(tmp_path):
    """write_packed_step writes each step's messages in the fixed order, each record the flat binary
    of its fields, so every number of every kind keeps its bits in the file, and every finite one
    reads back bit for bit (the rest as NaN); the dict helper the other tests use writes the
    same bytes."""
    rng = np.random.default_rng(2024)
    steps = [random_step(rng) for _ in range(300)]
    nan_step = synthetic.step(0)[1:]
    nan_step[0]["v1"]["psi"] = float("nan")
    nan_step[0]["v2"]["tau"] = np.array([1.0, float("inf"), -float("inf")])
    nan_step[1]["V_c"] = float("nan")
    steps.insert(3, (*nan_step[:2], [float("nan"), 1.0, 2.0, 3.0]))
    edge_order = list(synthetic.EDGES)  # already the writer's edge order
    by_dict, by_packed = tmp_path / "dict.mcap", tmp_path / "packed.mcap"
    with RunLogWriter(**synthetic.writer_arguments(by_packed)) as log:
        assert list(log.edges) == edge_order
        for tick, (vessels, fleet, edges) in enumerate(steps):
            log.write_packed_step(
                tick, synthetic.step_time(tick),
                packed(synthetic.VESSEL_FIELDS, [vessels[vessel_id] for vessel_id in synthetic.VESSEL_IDS]),
                packed(synthetic.FLEET_FIELDS, [fleet]), edges, tick_sent=tick - 1,
            )
    with RunLogWriter(**synthetic.writer_arguments(by_dict)) as log:
        for tick, (vessels, fleet, edges) in enumerate(steps):
            messages = [(source, destination, tick - 1, value) for (source, destination), value in zip(edge_order, edges)]
            write_step(log, tick, synthetic.step_time(tick), vessels, fleet, messages)
    assert by_packed.read_bytes() == by_dict.read_bytes()

    per_step = len(synthetic.VESSEL_IDS) + 3  # records, /tf, fleet, edges
    written = [record for record in raw_records(by_packed) if record[0] not in ("/scene/paths", "/scene/vessels")]
    assert len(written) == per_step * len(steps)
    for tick, (vessels, fleet, edges) in enumerate(steps):
        t = synthetic.step_time(tick)
        expected = [(f"/vessels/{v}/record", step_message((tick,), t, synthetic.VESSEL_FIELDS, vessels[v]))
                    for v in synthetic.VESSEL_IDS]
        expected.append(("/tf", None))
        expected.append(("/fleet/cooperation", step_message((tick,), t, synthetic.FLEET_FIELDS, fleet)))
        every_edge = {f"e{rank}": 1 for rank in range(len(edge_order))}
        expected.append(("/network/edges", step_message((tick, tick - 1), t, every_edge, dict(zip(every_edge, edges)))))
        got = written[tick * per_step : (tick + 1) * per_step]
        log_time = round(t * 1e9)
        assert [(topic, lt, pt) for topic, lt, pt, _, _ in got] == [(topic, log_time, log_time) for topic, _ in expected], tick
        for (topic, data), (*_, actual) in zip(expected, got):
            if data is not None:
                assert actual == data, (tick, topic)

    loaded = load_run(by_packed)
    assert np.isnan(loaded.fleet["V_c"][3]) and np.isnan(loaded.edges[("v1", "v2")]["value"][3])
    assert np.isnan(loaded.vessels["v1"]["psi"][3]) and np.isnan(loaded.vessels["v2"]["tau"][3, 1:]).all()
    # Every finite number reads back exactly, the rest as NaN.
    for vessel_id in synthetic.VESSEL_IDS:
        for name in synthetic.VESSEL_FIELDS:
            written_values = np.array([vessels[vessel_id][name] for vessels, _, _ in steps], dtype=float)
            finite = np.isfinite(written_values)
            read = loaded.vessels[vessel_id][name].reshape(written_values.shape)
            assert np.array_equal(bits(read[finite]), bits(written_values[finite])), (vessel_id, name)
            assert np.isnan(read[~finite]).all(), (vessel_id, name)
    for name in synthetic.FLEET_FIELDS:
        written_values = np.array([fleet[name] for _, fleet, _ in steps], dtype=float)
        finite = np.isfinite(written_values)
        read = loaded.fleet[name].reshape(written_values.shape)
        assert np.array_equal(bits(read[finite]), bits(written_values[finite])) and np.isnan(read[~finite]).all(), name
    for rank, edge in enumerate(edge_order):
        written_values = np.array([edges[rank] for _, _, edges in steps], dtype=float)
        finite = np.isfinite(written_values)
        read = loaded.edges[edge]["value"]
        assert np.array_equal(bits(read[finite]), bits(written_values[finite])) and np.isnan(read[~finite]).all(), edge
        assert loaded.edges[edge]["tick_sent"].tolist() == [tick - 1 for tick in range(len(steps))]


def test_a_bad_packed_step_writes_nothing_of_itself(tmp_path):
    path = tmp_path / "bad.mcap"
    t, vessels, fleet, _ = synthetic.step(0)
    flat = packed(synthetic.VESSEL_FIELDS, [vessels[vessel_id] for vessel_id in synthetic.VESSEL_IDS])
    with RunLogWriter(**synthetic.writer_arguments(path)) as log:
        log.write_packed_step(0, t, flat, packed(synthetic.FLEET_FIELDS, [fleet]), [1.0, 2.0, 3.0, 4.0])
        with pytest.raises(ValueError, match=r"^write_packed_step: 74 vessel, 3 fleet and 4 edge values, expected 75, 3 and 4$"):
            log.write_packed_step(1, t, flat[:-1], packed(synthetic.FLEET_FIELDS, [fleet]), [1.0, 2.0, 3.0, 4.0])
        with pytest.raises(ValueError, match=r"^write_packed_step: tick 0 does not follow tick 0$"):
            log.write_packed_step(0, t, flat, packed(synthetic.FLEET_FIELDS, [fleet]), [1.0, 2.0, 3.0, 4.0])
    assert load_run(path).ticks.tolist() == [0]


def test_a_diverged_pose_is_logged_with_no_transform(tmp_path):
    """An infinite psi (a run blowing up) still logs its step: the record holds it as it is,
    and /tf leaves that vessel out (no number the schema could carry) rather than failing the
    run's last steps; Foxglove keeps the hull where it last was."""
    path = tmp_path / "diverged.mcap"
    t, vessels, fleet, _ = synthetic.step(0)
    flat = packed(synthetic.VESSEL_FIELDS, [vessels[vessel_id] for vessel_id in synthetic.VESSEL_IDS])
    flat[list(synthetic.VESSEL_FIELDS).index("psi")] = float("inf")  # v1's heading
    with RunLogWriter(**synthetic.writer_arguments(path)) as log:
        log.write_packed_step(0, t, flat, packed(synthetic.FLEET_FIELDS, [fleet]), [1.0, 2.0, 3.0, 4.0])
    tf = [decoded["_message"] for _, channel, _, decoded in raw_messages(path) if channel.topic == "/tf"]
    assert [transform.child_frame_id for transform in tf[0].transforms] == ["vessel_v2", "vessel_v3"]
    assert log_messages.conformance_problems(tf[0]) == []
    assert np.isnan(load_run(path).vessels["v1"]["psi"][0])


def paper_recorder_parts(tmp_path: Path, name: str):
    """The paper scenario's run plan and a log opened for it, as a run opens one."""
    from cosim.config.loading import load_scenario
    from cosim.locations import CONFIGS
    from cosim.plan import make_plan
    from cosim.run import open_log

    plan = make_plan(load_scenario(CONFIGS / "paper.yaml", ["log.figures=false"]))
    return plan, open_log(plan, "packed-test", tmp_path / name)


def fleet_record(decoded: dict, fleet) -> dict:
    """theta and V_c by the fleet's own arithmetic, from records decoded into dicts (laid out
    here as every xi, then every zeta, then every V3)."""
    records = list(decoded.values())
    n = len(records)
    values = np.array([r[name] for name in ("xi", "zeta", "V3") for r in records], dtype=float)
    where = [{"xi": slice(i, i + 1), "zeta": slice(n + i, n + i + 1), "V3": slice(2 * n + i, 2 * n + i + 1)}
             for i in range(n)]
    *theta, V_c = fleet.packed(where)(memoryview(values))
    return {"theta": np.array(theta), "V_c": V_c}


@pytest.mark.filterwarnings("ignore:overflow encountered in matmul:RuntimeWarning")
def test_the_step_recorder_logs_what_decoding_every_record_would(tmp_path):
    """The recorder's packed path against the plain one (decode each record, split off what
    crossed each edge, evaluate the fleet from dicts, write the step): the same file, byte for byte."""
    from agents.vessel_agent import received_field
    from cosim.step_recorder import StepRecorder

    rng = np.random.default_rng(7)
    plan, plain_writer = paper_recorder_parts(tmp_path, "plain.mcap")
    layouts = {vessel.id: vessel.layout for vessel in plan.vessels}
    ticks = [
        {vessel_id: layout.pack(awkward_numbers(rng, layout.size)) for vessel_id, layout in layouts.items()}
        for _ in range(200)
    ]
    with plain_writer:
        for tick, records in enumerate(ticks):
            decoded = {vessel_id: layouts[vessel_id].decode(records[vessel_id]) for vessel_id in layouts}
            edges = [(source, vessel.id, tick, decoded[vessel.id].pop(received_field(source)))
                     for vessel in plan.vessels for source in vessel.neighbours]
            assert sorted((source, target) for source, target, _, _ in edges) == sorted(plan.edges)
            write_step(plain_writer, tick, plan.time_of(tick), decoded, fleet_record(decoded, plan.fleet), edges)
    plan, packed_writer = paper_recorder_parts(tmp_path, "packed.mcap")
    steps_seen = []
    with packed_writer:
        recorder = StepRecorder(plan, packed_writer, steps_seen.append)
        for tick, records in enumerate(ticks):
            recorder(tick, records)
    assert recorder.ticks_done == len(ticks) and steps_seen == list(range(len(ticks)))
    assert raw_records(tmp_path / "packed.mcap") == raw_records(tmp_path / "plain.mcap")
    assert (tmp_path / "packed.mcap").read_bytes() == (tmp_path / "plain.mcap").read_bytes()


def test_the_plan_gives_every_vessel_the_record_the_recorder_reads(tmp_path):
    """What the recorder relies on: each vessel's record is the logged fields and one payload
    per neighbour it hears, and the log's edges are exactly those it hears over."""
    from agents.vessel_agent import received_field

    plan, writer = paper_recorder_parts(tmp_path, "run.mcap")
    with writer:
        assert writer.vessel_fields == dict(plan.logged_fields)
        assert sorted(writer.edges) == sorted(plan.edges)
        assert writer.edge_payload_length == plan.message_size
    for vessel in plan.vessels:
        expected = dict(plan.logged_fields) | {received_field(source): plan.message_size for source in vessel.neighbours}
        assert vessel.layout.fields == expected, vessel.id
    assert {target: sorted(source for source, t in plan.edges if t == target) for target in plan.ids} == {
        vessel.id: sorted(vessel.neighbours) for vessel in plan.vessels
    }


def test_the_step_recorder_rejects_records_that_do_not_fit(tmp_path):
    from cosim.step_recorder import StepRecorder

    plan, writer = paper_recorder_parts(tmp_path, "run.mcap")
    layouts = {vessel.id: vessel.layout for vessel in plan.vessels}
    with writer:
        recorder = StepRecorder(plan, writer)
        records = {vessel_id: bytes(layout.byte_size) for vessel_id, layout in layouts.items()}
        short = {**records, "v2": records["v2"][:-8]}
        size = layouts["v2"].byte_size
        with pytest.raises(ValueError, match=f"^vessel v2: record of {size - 8} bytes at tick 0, its layout has {size}$"):
            recorder(0, short)
        assert recorder.ticks_done == 0
        recorder(0, records)  # nothing of the rejected tick was written: tick 0 still follows none
    assert load_run(tmp_path / "run.mcap").ticks.tolist() == [0]


def test_every_edge_gets_a_ros1_field_name_of_its_own():
    """The edges' record names each edge `from_<a>_to_<b>`: a ROS 1 name however the ids are
    spelt, and never one name for two edges."""
    layout = schemas.EdgesLayout((("v1", "v2"), ("p", "x_y"), ("p", "x_y_3"), ("p", "x-y")), 1)
    assert layout.names == ("from_v1_to_v2", "from_p_to_x_y", "from_p_to_x_y_3", "from_p_to_x_y_3_3")
    assert len(set(layout.names)) == len(layout.names)
    assert all(re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name) for name in layout.names)
    assert log_messages.record_decoder(layout.schema())(bytes(layout.dtype.itemsize))["from_p_to_x_y_3_3"] == {"value": 0.0}
