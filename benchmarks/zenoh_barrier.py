"""Ticks per second of the bare lockstep barrier over Zenoh: no physics, no control law.

Each tick: the orchestrator releases the clock, every agent process sends an 8-byte state on
each out-edge, waits for its in-neighbours' states, and returns an 8-byte record, which the
orchestrator collects. This is the ceiling any co-simulation over the Zenoh transport can
reach on this machine. The baseline, timed in the same run, is a raw Zenoh ping-pong between
two processes: the ratio says how many round trips one barrier tick costs.

    python benchmarks/zenoh_barrier.py [--ticks 2000]
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import queue
import struct
import time
from collections.abc import Mapping, Sequence

import zenoh

from cosim.local_agents import free_loopback_ports
from cosim.transport.keys import RunKeys
from cosim.transport.lockstep import drive
from cosim.transport.zenoh_agent import run_agent
from cosim.transport.zenoh_orchestrator import ZenohOrchestrator
from cosim.transport.zenoh_session import ZenohSettings, open_session

from process_cpu import TickMeter

_WORD = struct.Struct("<q")
Edges = Sequence[tuple[int, int]]


def line_edges(n: int) -> list[tuple[int, int]]:
    """Both directions between consecutive agents: 0 - 1 - ... - n-1."""
    return [edge for i in range(n - 1) for edge in ((i, i + 1), (i + 1, i))]


def ring_edges(n: int) -> list[tuple[int, int]]:
    """A line closed into a ring."""
    return [*line_edges(n), (n - 1, 0), (0, n - 1)]


def _vessel(index: int) -> str:
    return f"a{index:02d}"


class BareAgent:
    """Sends its tick, ignores what it hears beyond having heard it: the barrier and nothing else."""

    def __init__(self, vessel_id: str, in_neighbours: tuple[str, ...], out_neighbours: tuple[str, ...]) -> None:
        self.vessel_id = vessel_id
        self.in_neighbours = in_neighbours
        self.out_neighbours = out_neighbours

    def message(self, tick: int) -> bytes:
        return _WORD.pack(tick)

    def step(self, tick: int, inbox: Mapping[str, bytes]) -> bytes:
        return _WORD.pack(len(inbox))

    def advance(self, tick: int) -> None:
        """No plant to step."""


def _agent_process(agent: BareAgent, run_id: str, settings: ZenohSettings) -> None:
    run_agent(agent, RunKeys(settings.prefix, run_id), settings, start_timeout=60.0, tick_timeout=60.0)


def bare_barrier(n_agents: int, topology_edges: Edges, ticks: int, *, zenoh_mode: str = "peer") -> TickMeter:
    """Rate and CPU per tick of `ticks` bare barrier ticks with one process per agent on loopback.

    `topology_edges` are directed (source, target) agent indices. zenoh_mode "peer" builds the
    mesh (agents listen and connect to the orchestrator, gossip does the rest); "router" makes
    the orchestrator a router with agents as its clients. Start-up is not counted.
    """
    if ticks < 2:
        raise ValueError("a rate needs at least 2 ticks")
    vessels = [_vessel(i) for i in range(n_agents)]
    run_id = f"barrier-{n_agents}-{time.monotonic_ns()}"
    orchestrator_port, *agent_ports = free_loopback_ports(n_agents + 1)
    router = f"tcp/127.0.0.1:{orchestrator_port}"
    spawn = multiprocessing.get_context("spawn")  # never fork a process that has a Zenoh session
    processes = []
    for index, vessel in enumerate(vessels):
        agent = BareAgent(
            vessel,
            tuple(sorted(_vessel(s) for s, t in topology_edges if t == index)),
            tuple(sorted(_vessel(t) for s, t in topology_edges if s == index)),
        )
        if zenoh_mode == "peer":
            settings = ZenohSettings(mode="peer", listen=[f"tcp/127.0.0.1:{agent_ports[index]}"], connect=[router])
        else:
            settings = ZenohSettings(mode="client", connect=[router])
        processes.append(spawn.Process(target=_agent_process, args=(agent, run_id, settings), daemon=True))
    meter = TickMeter(last_tick=ticks - 1)
    try:
        for process in processes:
            process.start()
        settings = ZenohSettings(mode="peer" if zenoh_mode == "peer" else "router", listen=[router])
        with ZenohOrchestrator(vessels, RunKeys("cosim", run_id), settings, start_timeout=60.0) as orchestrator:
            orchestrator.start()
            drive(orchestrator, ticks, meter)
    finally:
        for process in processes:
            process.join(timeout=10)
            if process.is_alive():
                process.kill()
                process.join(timeout=5)
    return meter


def _echo_process(ping: str, pong: str, alive: str, listen: str) -> None:
    with open_session(ZenohSettings(mode="peer", listen=[listen])) as session:
        publisher = session.declare_publisher(pong, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        stop: queue.SimpleQueue[bool] = queue.SimpleQueue()

        def echo(sample: zenoh.Sample) -> None:
            payload = sample.payload.to_bytes()
            publisher.put(payload)
            if payload == b"":
                stop.put(True)

        with session.declare_subscriber(ping, echo), session.liveliness().declare_token(alive), \
                contextlib.suppress(queue.Empty):
            stop.get(timeout=120)  # the empty ping that ends it, or give up


def ping_pong_rate(rounds: int) -> float:
    """Round trips per second of a raw Zenoh put/subscribe echo between two processes."""
    ping, pong, alive = "bench/ping", "bench/pong", "bench/echo-alive"
    echo_port, own_port = free_loopback_ports(2)
    echo = multiprocessing.get_context("spawn").Process(
        target=_echo_process, args=(ping, pong, alive, f"tcp/127.0.0.1:{echo_port}"), daemon=True
    )
    echo.start()
    replies: queue.SimpleQueue[bytes] = queue.SimpleQueue()
    try:
        settings = ZenohSettings(mode="peer", listen=[f"tcp/127.0.0.1:{own_port}"],
                                 connect=[f"tcp/127.0.0.1:{echo_port}"])
        with open_session(settings) as session:
            seen = queue.SimpleQueue()
            with session.declare_subscriber(pong, lambda s: replies.put(s.payload.to_bytes())), \
                 session.liveliness().declare_subscriber(alive, lambda s: seen.put(True), history=True):
                seen.get(timeout=60)
                publisher = session.declare_publisher(ping, congestion_control=zenoh.CongestionControl.BLOCK,
                                                      express=True)
                start = time.perf_counter()
                for round_ in range(rounds):
                    publisher.put(_WORD.pack(round_))
                    replies.get(timeout=10)
                elapsed = time.perf_counter() - start
                publisher.put(b"")
    finally:
        echo.join(timeout=10)
        if echo.is_alive():
            echo.kill()
    return rounds / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    args = parser.parse_args()
    baseline = ping_pong_rate(args.ticks)
    print(f"baseline: raw zenoh ping-pong, 2 processes: {baseline:9.0f} round trips/s")
    cases = [("line", 3, line_edges(3)), ("ring", 8, ring_edges(8))]
    for mode in ("peer", "router"):
        for name, n, edges in cases:
            meter = bare_barrier(n, edges, args.ticks, zenoh_mode=mode)
            rate = meter.rate()
            print(f"bare barrier, {n} agents on a {name}, {mode:6s} topology: {rate:7.0f} ticks/s"
                  f"  = {baseline / rate:4.1f} ping-pong round trips per tick,"
                  f" {1e6 * meter.cpu_per_tick():5.0f} us of CPU per tick")


if __name__ == "__main__":
    main()
