"""The live view and real-time pacing: `cosim run --live` serves the running simulation on a
Foxglove WebSocket server (subprotocol foxglove.sdk.v1) with the file's channels and its
simulation time, the static scene re-sent to every late subscriber and never twice into the
file; `--realtime` paces the clock and logs what it achieved on a channel of its own.

Every network exchange is on 127.0.0.1, every wait bounded in count and time."""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import websockets

from cosim.config.loading import load_scenario
from cosim.local_agents import free_loopback_ports
from cosim.log.reader import load_run
from cosim.run import run_scenario

import log_messages
from conftest import PAPER_SCENARIO

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA, TIME = 1, 2  # binary opcodes of the server
TRANSFORMS_WANTED = 15


class LiveClient:
    """A minimal Foxglove WebSocket client: channels from `advertise`, subscriptions by topic,
    each message decoded by the schema its channel advertised."""

    def __init__(self, socket: websockets.ClientConnection) -> None:
        self.socket = socket
        self.channels: dict[int, dict] = {}
        self.subscriptions: dict[int, dict] = {}
        self.times: list[int] = []

    @classmethod
    async def connect(cls, port: int, deadline: float) -> LiveClient:
        while True:  # the server comes up once the run's agents are: retry until the deadline
            try:
                socket = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=5)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.1)
        assert socket.subprotocol == SUBPROTOCOL
        return cls(socket)

    async def subscribe(self, topics: list[str], deadline: float) -> None:
        while not set(topics) <= {channel["topic"] for channel in self.channels.values()}:
            await self.receive(deadline)
        wanted = [cid for cid, channel in self.channels.items() if channel["topic"] in topics]
        subscriptions = [{"id": index + 1, "channelId": cid} for index, cid in enumerate(wanted)]
        for subscription in subscriptions:
            channel = self.channels[subscription["channelId"]]
            schema = base64.b64decode(channel["schema"]) if channel["schemaEncoding"] == "protobuf" else channel["schema"].encode()
            decode = log_messages.decoder(channel["schemaName"], channel["schemaEncoding"], schema)
            self.subscriptions[subscription["id"]] = {"topic": channel["topic"], "decode": decode}
        await self.socket.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    async def receive(self, deadline: float) -> tuple[str, int, dict] | None:
        """The next message of a subscription (topic, log time, decoded), else None."""
        data = await asyncio.wait_for(self.socket.recv(), timeout=max(deadline - time.monotonic(), 0.01))
        if isinstance(data, str):
            message = json.loads(data)
            if message["op"] == "advertise":
                self.channels.update({channel["id"]: channel for channel in message["channels"]})
            return None
        if data[0] == TIME:
            self.times.append(struct.unpack_from("<Q", data, 1)[0])
        elif data[0] == MESSAGE_DATA:
            subscription, log_time = struct.unpack_from("<IQ", data, 1)
            wanted = self.subscriptions[subscription]
            return wanted["topic"], log_time, wanted["decode"](data[13:])
        return None

    async def collect(self, topic: str, count: int, deadline: float) -> list[tuple[int, dict]]:
        got = []
        for _ in range(100_000):
            if len(got) >= count:
                break
            received = await self.receive(deadline)
            if received is not None and received[0] == topic:
                got.append(received[1:])
        return got


async def watch(port: int, timeout: float) -> tuple[list, list, list, list]:
    """One client follows /tf; a second one, subscribing later, must still get the paths."""
    deadline = time.monotonic() + timeout
    first = await LiveClient.connect(port, deadline)
    async with first.socket:
        await first.subscribe(["/tf"], deadline)
        transforms = await first.collect("/tf", TRANSFORMS_WANTED, deadline)
        late = await LiveClient.connect(port, deadline)
        async with late.socket:
            await late.subscribe(["/scene/paths"], deadline)
            paths = await late.collect("/scene/paths", 1, deadline)
        more = await first.collect("/tf", 2, deadline)
    return transforms + more, paths, first.times, sorted(first.channels.values(), key=lambda c: c["id"])


@pytest.mark.parametrize("transport", ["inprocess", "zenoh"])
def test_a_live_run_serves_the_fleet_with_simulation_time(tmp_path: Path, transport: str) -> None:
    (port,) = free_loopback_ports(1)
    log = tmp_path / "live.mcap"
    command = [
        sys.executable, "-m", "cosim", "run", str(PAPER_SCENARIO), "--set", "time.duration=120", "--no-figures",
        "--transport", transport, "--insecure", "--log", str(log), "--live", f"127.0.0.1:{port}", "--realtime", "20",
    ]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        transforms, paths, times, channels = asyncio.run(watch(port, timeout=90.0))
        process.send_signal(signal.SIGTERM)  # the test ends the run
        _, errors = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate(timeout=10)
    assert process.returncode == 128 + signal.SIGTERM, errors

    # the same channels as the file
    served = {channel["topic"]: channel["schemaName"] for channel in channels}
    assert {"/tf", "/scene/paths", "/scene/vessels", "/fleet/cooperation", "/vessels/v1/record",
            "/network/edges", "/run/realtime"} <= set(served)
    assert served["/tf"] == "foxglove.FrameTransforms" and served["/vessels/v2/record"] == "cosim/VesselRecord"
    # every vessel's transform, at increasing simulation time, clocked by the server's time
    log_times = [log_time for log_time, _ in transforms]
    assert len(log_times) >= TRANSFORMS_WANTED and log_times == sorted(set(log_times))
    assert all(log_time % 100_000_000 == 0 for log_time in log_times)  # h = 0.1 s: ticks' times
    for _, decoded in transforms:
        frames = [item.child_frame_id for item in decoded["_message"].transforms]
        assert frames == ["vessel_v1", "vessel_v2", "vessel_v3"]
        assert log_messages.conformance_problems(decoded["_message"]) == []
    assert times and times == sorted(times) and times[-1] >= log_times[0]
    # the late client got the paths, which were written to the file once
    entities = paths[0][1]["_message"].entities
    assert [entity.id for entity in entities] == ["v1", "v2", "v3"] and len(entities[0].lines[0].points) > 100
    logged = load_run(log)
    assert logged.faults == ["run stopped by SIGTERM"] and len(logged.ticks) > TRANSFORMS_WANTED
    file_paths = [m for _, channel, m, _ in log_messages.messages(log) if channel.topic == "/scene/paths"]
    assert len(file_paths) == 1


def test_realtime_paces_the_clock_and_logs_the_factor_apart(tmp_path: Path) -> None:
    """At 50 times real time 10 s of simulation take at least 0.2 s of wall time (a lower
    bound, not a timing); the achieved factor is on /run/realtime about once a simulated
    second, and the records are those of the unpaced run, bit for bit."""
    duration, factor = 10.0, 50.0
    scenario = load_scenario(PAPER_SCENARIO, [f"time.duration={duration}", "log.figures=false"])
    started = time.perf_counter()
    run_scenario(scenario, run_id="paced", log_path=tmp_path / "paced.mcap", realtime=factor)
    assert time.perf_counter() - started >= duration / factor
    run_scenario(scenario, run_id="unpaced", log_path=tmp_path / "unpaced.mcap")

    reports = [decoded for _, channel, _, decoded in log_messages.messages(tmp_path / "paced.mcap")
               if channel.topic == "/run/realtime"]
    assert 8 <= len(reports) <= 10
    assert [report["t"] for report in reports] == pytest.approx([float(k) for k in range(1, len(reports) + 1)])
    for report in reports:
        assert report["target"] == factor
        assert 0.0 < report["factor_mean"] <= factor * 1.01 and 0.0 < report["factor"] <= factor * 1.5
    assert not [c for _, c, _, _ in log_messages.messages(tmp_path / "unpaced.mcap") if c.topic == "/run/realtime"]

    paced, unpaced = load_run(tmp_path / "paced.mcap"), load_run(tmp_path / "unpaced.mcap")
    for vessel_id, fields in unpaced.vessels.items():
        for name, values in fields.items():
            assert values.tobytes() == paced.vessels[vessel_id][name].tobytes(), (vessel_id, name)
    assert all(np.array_equal(paced.fleet[name], values) for name, values in unpaced.fleet.items())


def test_live_addresses_and_factors_are_checked_before_the_run() -> None:
    from cosim.errors import CosimError
    from cosim.run_cli import _factor, parse_address

    assert parse_address("127.0.0.1:8765") == ("127.0.0.1", 8765)
    assert parse_address(":9000") == ("127.0.0.1", 9000) and parse_address("localhost") == ("localhost", 8765)
    with pytest.raises(CosimError, match=r"^--live 127.0.0.1:http: expected HOST:PORT"):
        parse_address("127.0.0.1:http")
    with pytest.raises(CosimError, match=r"^--live :70000: port 70000 is not in 0..65535$"):
        parse_address(":70000")
    assert _factor("10") == 10.0
    for bad in ("0", "-1", "inf", "nan", "fast"):
        with pytest.raises(argparse.ArgumentTypeError, match="expected a number > 0"):
            _factor(bad)
