"""A toy Zenoh run spread over three network namespaces behaves exactly as in-process.

The orchestrator is on one host, the agents on two others: every message crosses a real
(virtual) link between network stacks, as between machines. Also the tools that impair those
links: a tbf rate limit that really holds traffic to its rate, and a relay that delays and
stalls but forwards every byte in order (that one on loopback, needing no namespace).
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time

import pytest

from cosim.local_agents import free_loopback_ports

from netns import TEST_SUBNET, namespaces, netns_lab, require_netns, require_tc
from tcp_relay import relay_argv, stop_relay, wait_listening
from zenoh_toy_agent import Consensus, run_in_process, step_in_process, toy_argv

FOUR = Consensus(
    x0={"v1": 1.0, "v2": -2.0, "v3": 0.5, "v4": 3.25},
    edges=(("v1", "v2"), ("v2", "v1"), ("v2", "v3"), ("v3", "v2"), ("v3", "v4"), ("v4", "v3"), ("v4", "v1")),
)
ORCHESTRATOR_PORT = 7447
TICKS = 40


@pytest.fixture
def require_namespaces() -> None:
    require_netns()


@pytest.mark.netns
@pytest.mark.usefixtures("require_namespaces")
def test_lab_is_removed_on_failure_and_leaves_the_host_namespace_alone():
    before = subprocess.run(["ip", "-o", "addr"], capture_output=True, text=True, check=True).stdout
    with pytest.raises(RuntimeError, match=r"^failing inside the lab$"), netns_lab(2) as lab:
        names = {lab.hub, *(host.namespace for host in lab.hosts)}
        assert names <= namespaces()
        assert [host.address for host in lab.hosts] == [f"{TEST_SUBNET}.1", f"{TEST_SUBNET}.2"]
        sleeper = lab.run(lab.hosts[0], ["sleep", "30"])
        raise RuntimeError("failing inside the lab")
    assert sleeper.returncode is not None
    assert not names & namespaces()
    after = subprocess.run(["ip", "-o", "addr"], capture_output=True, text=True, check=True).stdout
    assert TEST_SUBNET not in before + after


@pytest.mark.netns
@pytest.mark.usefixtures("require_namespaces")
@pytest.mark.parametrize("orchestrator_mode, agent_mode", [("peer", "peer"), ("router", "client")])
def test_toy_run_across_namespaces_matches_in_process(tmp_path, orchestrator_mode, agent_mode):
    placement = {"v1": 1, "v2": 1, "v3": 2, "v4": 2}  # host index of each agent; the orchestrator is on host 0
    out = tmp_path / "records.json"
    with netns_lab(3) as lab:
        orchestrator_host = lab.hosts[0]
        orchestrator = lab.run(
            orchestrator_host,
            toy_argv("orchestrator", FOUR, "netns", mode=orchestrator_mode,
                     listen=[orchestrator_host.endpoint(ORCHESTRATOR_PORT)],
                     extra=["--ticks", str(TICKS), "--out", str(out)]),
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )
        agents = {
            vessel: lab.run(
                lab.hosts[host],
                toy_argv("agent", FOUR, "netns", mode=agent_mode,
                         listen=[lab.hosts[host].endpoint(7450 + number)] if agent_mode == "peer" else [],
                         connect=[orchestrator_host.endpoint(ORCHESTRATOR_PORT)], extra=["--vessel", vessel]),
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            )
            for number, (vessel, host) in enumerate(placement.items())
        }
        _, stderr = orchestrator.communicate(timeout=30)
        assert orchestrator.returncode == 0, stderr.decode()
        for vessel, process in agents.items():
            _, stderr = process.communicate(timeout=10)
            assert process.returncode == 0, (vessel, stderr.decode())
    history = [[bytes.fromhex(record) for record in row] for row in json.loads(out.read_text())]
    assert history == step_in_process(FOUR, TICKS)
    assert history == run_in_process(FOUR, TICKS)[0]


SINK = """
import socket, sys
with socket.create_server((sys.argv[1], 7500)) as server:
    server.settimeout(20)
    connection, _ = server.accept()
    connection.settimeout(20)
    received = 0
    while chunk := connection.recv(65536):
        received += len(chunk)
    print(received)
"""
SEND = """
import socket, sys, time
for _ in range(100):  # until the sink listens: at most 10 s
    try:
        connection = socket.create_connection((sys.argv[1], 7500), timeout=20)
        break
    except OSError:
        time.sleep(0.1)
began = time.monotonic()
connection.sendall(bytes(int(sys.argv[2])))
connection.shutdown(socket.SHUT_WR)
connection.recv(1)  # the sink closes once it has read everything
print(time.monotonic() - began)
"""


@pytest.mark.netns
def test_a_rate_limited_link_carries_no_more_than_its_rate() -> None:
    """125 kB at 1 Mbit/s take 1 s less the bucket's 4 kB at least (0.9 s asked): a lower bound, so a slow
    machine cannot fail it, only a limit that is not applied."""
    require_tc()
    with netns_lab(2) as lab:
        sender_host, sink_host = lab.hosts
        lab.limit_rate(sink_host, rate="1mbit", burst="4kb", latency="200ms")
        sink = lab.run(sink_host, [sys.executable, "-c", SINK, sink_host.address], stdout=subprocess.PIPE, text=True)
        sender = lab.run(sender_host, [sys.executable, "-c", SEND, sink_host.address, "125000"],
                         stdout=subprocess.PIPE, text=True)
        received, _ = sink.communicate(timeout=30)
        elapsed, _ = sender.communicate(timeout=30)
        counters = lab.link_counters(sink_host)
    assert sink.returncode == 0 and sender.returncode == 0
    assert int(received) == 125_000
    print(f"125 kB over a 1 Mbit/s link in {float(elapsed):.2f} s; {counters}")
    assert float(elapsed) >= 0.9
    assert counters["in"]["bytes"] > 125_000 and counters["in"]["overlimits"] > 0


def echo_server() -> tuple[socket.socket, threading.Thread]:
    """A loopback server that echoes one connection, for the relay to sit in front of."""
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(10)

    def echo() -> None:
        connection, _ = server.accept()
        with connection:
            connection.settimeout(10)
            while chunk := connection.recv(65536):
                connection.sendall(chunk)

    thread = threading.Thread(target=echo, daemon=True)
    thread.start()
    return server, thread


def receive(connection: socket.socket, count: int) -> bytes:
    data = b""
    while len(data) < count and (chunk := connection.recv(65536)):
        data += chunk
    return data


def test_the_relay_forwards_every_byte_in_order_only_later() -> None:
    """40 round trips through a relay adding 5-10 ms each way and stalling 30 ms in every 100 ms,
    and a 200 kB blob: all back intact and in order, the delays and stalls taken and counted."""
    server, echo = echo_server()
    (port,) = free_loopback_ports(1)
    relay = subprocess.Popen(
        relay_argv(f"127.0.0.1:{port}", f"127.0.0.1:{server.getsockname()[1]}", delay_ms=5.0, jitter_ms=5.0,
                   stall_every_ms=100.0, stall_ms=30.0, seed=3, lifetime=30.0),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        wait_listening(relay)
        blob = bytes(range(256)) * 800
        with socket.create_connection(("127.0.0.1", port), timeout=10) as connection:
            connection.settimeout(10)
            began = time.monotonic()
            for number in range(40):
                connection.sendall(b"%04d" % number)
                assert receive(connection, 4) == b"%04d" % number
            elapsed = time.monotonic() - began
            connection.sendall(blob)
            assert receive(connection, len(blob)) == blob
        echo.join(timeout=10)
        counters = stop_relay(relay)
    finally:
        if relay.poll() is None:
            relay.kill()
            relay.communicate(timeout=10)
        server.close()
    print(f"40 round trips through the relay in {elapsed:.2f} s; {counters}")
    assert elapsed >= 40 * 2 * 0.005  # each round trip passes the relay twice
    assert counters["connections"] == 1 and counters["refused_by_target"] == 0
    assert counters["bytes_to_target"] == counters["bytes_from_target"] == 40 * 4 + len(blob)
    assert counters["stalls"] >= 1 and counters["delayed_s"] >= 40 * 2 * 0.005


def test_the_relay_reaches_only_loopback_and_the_test_subnet() -> None:
    refused = subprocess.run(
        relay_argv("127.0.0.1:7999", "192.0.2.1:7447", delay_ms=0.0, jitter_ms=0.0, stall_every_ms=100.0,
                   stall_ms=0.0, seed=0, lifetime=1.0),
        capture_output=True, text=True, timeout=30,
    )
    assert refused.returncode == 2
    assert f"192.0.2.1 is neither loopback nor in {TEST_SUBNET}.0/24" in refused.stderr
