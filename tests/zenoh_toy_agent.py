"""A small real StepAgent for transport tests: discrete consensus on a directed graph.

    u_i(k)   = gain * sum_{j in N_i, sorted} (x_j(k) - x_i(k))     in step k
    x_i(k+1) = x_i(k) + u_i(k)                                      in advance k

Like a vessel agent, it computes its input in `step` and integrates its state in `advance`, so
the message it sends at tick k + 1 is right only if it was advanced after step k. It records
every call it gets and refuses one out of the lockstep order (message k, step k, advance k,
message k + 1, ...). It exchanges float64 states, so its trajectory is checkable exactly against
the same agents stepped by a plain loop or by `InProcessTransport`, and closely against numpy's
Laplacian form. Run as a script it is one process of a Zenoh run: `agent` (one vessel) or
`orchestrator`; the tests start such processes with the helpers at the end of this module.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import selectors
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import RunFault
from cosim.transport.inprocess import InProcessTransport
from cosim.transport.keys import RunKeys
from cosim.transport.lockstep import drive
from cosim.transport.protocol import Mailbox
from cosim.transport.zenoh_agent import run_agent
from cosim.transport.zenoh_orchestrator import ZenohOrchestrator
from cosim.transport.zenoh_session import ZenohSettings

_STATE = struct.Struct("<d")  # a message: x_i(k)
_RECORD = struct.Struct("<2d")  # a record: x_i(k), u_i(k)

Call = tuple[str, int]  # ("message" | "step" | "advance", tick)


@dataclass(frozen=True)
class Consensus:
    """Initial states, directed edges (source, target) and the gain of one toy run."""

    x0: dict[str, float]
    edges: tuple[tuple[str, str], ...]
    gain: float = 0.1

    @property
    def vessels(self) -> tuple[str, ...]:
        return tuple(sorted(self.x0))

    def to_json(self) -> str:
        return json.dumps({"x0": self.x0, "edges": self.edges, "gain": self.gain})

    @classmethod
    def from_json(cls, text: str) -> Consensus:
        data = json.loads(text)
        return cls(dict(data["x0"]), tuple((s, t) for s, t in data["edges"]), float(data["gain"]))

    def agent(self, vessel: str) -> ConsensusAgent:
        return ConsensusAgent(
            vessel_id=vessel,
            in_neighbours=tuple(sorted(s for s, t in self.edges if t == vessel)),
            out_neighbours=tuple(sorted(t for s, t in self.edges if s == vessel)),
            x=self.x0[vessel],
            gain=self.gain,
        )


class OutOfOrder(AssertionError):
    """A transport called an agent out of the lockstep order."""


def next_call(last: Call | None) -> Call:
    """The only call the lockstep protocol allows after `last`."""
    if last is None:
        return ("message", 0)
    name, tick = last
    return {"message": ("step", tick), "step": ("advance", tick), "advance": ("message", tick + 1)}[name]


def lockstep_calls(ticks: int) -> list[Call]:
    """Every call of a run of `ticks` ticks as the protocol orders them, from message 0 to step ticks-1."""
    calls: list[Call] = []
    for tick in range(ticks):
        if tick:
            calls.append(("advance", tick - 1))
        calls += [("message", tick), ("step", tick)]
    return calls


class ConsensusAgent:
    def __init__(
        self, vessel_id: str, in_neighbours: tuple[str, ...], out_neighbours: tuple[str, ...], x: float, gain: float
    ) -> None:
        self.vessel_id = vessel_id
        self.in_neighbours = in_neighbours
        self.out_neighbours = out_neighbours
        self.x = x
        self.gain = gain
        self.u: float | None = None  # the input of the tick stepped last, until advance applies it
        self.calls: list[Call] = []

    def _called(self, name: str, tick: int) -> None:
        expected = next_call(self.calls[-1] if self.calls else None)
        if (name, tick) != expected:
            raise OutOfOrder(f"{self.vessel_id}: {name} {tick} called where {expected[0]} {expected[1]} was due")
        self.calls.append((name, tick))

    def message(self, tick: int) -> bytes:
        self._called("message", tick)
        return _STATE.pack(self.x)

    def step(self, tick: int, inbox: Mapping[str, bytes]) -> bytes:
        self._called("step", tick)
        pull = 0.0
        for neighbour in self.in_neighbours:
            (x_j,) = _STATE.unpack(inbox[neighbour])
            pull += x_j - self.x
        self.u = self.gain * pull
        return _RECORD.pack(self.x, self.u)

    def advance(self, tick: int) -> None:
        self._called("advance", tick)
        self.x = self.x + self.u
        self.u = None


def decode_record(record: bytes) -> tuple[float, float]:
    """(x_i(k), u_i(k)) of one record."""
    return _RECORD.unpack(record)


def step_in_process(consensus: Consensus, ticks: int) -> list[list[bytes]]:
    """The reference: the same agents stepped by a plain loop (no transport code at all),
    records per tick in vessel order."""
    agents = [consensus.agent(v) for v in consensus.vessels]
    history = []
    sent = {agent.vessel_id: agent.message(0) for agent in agents}
    for tick in range(ticks):
        history.append([agent.step(tick, {j: sent[j] for j in agent.in_neighbours}) for agent in agents])
        for agent in agents:
            agent.advance(tick)
        sent = {agent.vessel_id: agent.message(tick + 1) for agent in agents}
    return history


def run_in_process(consensus: Consensus, ticks: int) -> tuple[list[list[bytes]], dict[str, list[Call]]]:
    """The same agents on `InProcessTransport` clocked by `drive`: records per tick in vessel
    order, and the calls each agent saw."""
    agents = [consensus.agent(v) for v in consensus.vessels]
    transport = InProcessTransport(agents)
    history: list[list[bytes]] = []
    transport.start()
    drive(transport, ticks, lambda tick, records: history.append(list(records.values())))
    return history, {agent.vessel_id: agent.calls for agent in agents}


def orchestrate_zenoh(
    vessels: Sequence[str],
    keys: RunKeys,
    settings: ZenohSettings,
    ticks: int,
    on_records: Callable[[int, dict[str, bytes]], None],
    *,
    deadline: float = 10.0,
    start_timeout: float = 30.0,
    mailbox: Mailbox | None = None,
) -> None:
    """One whole run's orchestrator over Zenoh, as `cosim.run` drives one."""
    with ZenohOrchestrator(vessels, keys, settings, deadline=deadline, start_timeout=start_timeout,
                           mailbox=mailbox) as orchestrator:
        orchestrator.start()
        drive(orchestrator, ticks, on_records)


def _settings(args: argparse.Namespace) -> ZenohSettings:
    # Plain sessions may listen beyond loopback here: the tests' hosts are network namespaces
    # that exist only inside the lab a test made.
    return ZenohSettings(mode=args.mode, listen=args.listen, connect=args.connect, prefix=args.prefix, insecure=True)


def _run_agent(args: argparse.Namespace) -> int:
    consensus = Consensus.from_json(args.scenario)
    keys = RunKeys(args.prefix, args.run_id)
    agent = consensus.agent(args.vessel)
    try:
        run_agent(agent, keys, _settings(args), start_timeout=args.start_timeout, tick_timeout=args.tick_timeout,
                  ticks=args.run_ticks)
    finally:
        if args.trace:
            Path(args.trace).write_text(json.dumps(agent.calls))
    return 0


def _run_orchestrator(args: argparse.Namespace) -> int:
    consensus = Consensus.from_json(args.scenario)
    keys = RunKeys(args.prefix, args.run_id)
    history: list[list[str]] = []

    def on_records(tick: int, records: dict[str, bytes]) -> None:
        history.append([records[v].hex() for v in consensus.vessels])
        if tick == args.announce_tick:
            print(f"tick {tick}", flush=True)

    orchestrate_zenoh(consensus.vessels, keys, _settings(args), args.ticks, on_records,
                      deadline=args.deadline, start_timeout=args.start_timeout)
    Path(args.out).write_text(json.dumps(history))
    return 0


def read_trace(path: Path) -> list[Call]:
    return [(name, tick) for name, tick in json.loads(path.read_text())]


# ---- launching toy runs as real processes (used by the tests) ----


def toy_argv(role: str, consensus: Consensus, run_id: str, *, mode: str, listen: Sequence[str] = (),
             connect: Sequence[str] = (), extra: Sequence[str] = ()) -> list[str]:
    argv = [sys.executable, str(Path(__file__).resolve()), role,
            "--scenario", consensus.to_json(), "--run-id", run_id, "--mode", mode]
    for endpoint in listen:
        argv += ["--listen", endpoint]
    for endpoint in connect:
        argv += ["--connect", endpoint]
    return argv + list(extra)


class Processes:
    """Every process a test starts, each ended (SIGCONT, then SIGKILL) when the test ends."""

    def __init__(self) -> None:
        self.started: list[subprocess.Popen] = []

    def start(self, argv: Sequence[str], **popen_kwargs) -> subprocess.Popen:
        popen_kwargs.setdefault("stdout", subprocess.DEVNULL)
        popen_kwargs.setdefault("stderr", subprocess.PIPE)
        process = subprocess.Popen(list(argv), **popen_kwargs)
        self.started.append(process)
        return process

    def end_all(self) -> None:
        for process in self.started:
            if process.poll() is None:
                try:
                    process.send_signal(signal.SIGCONT)  # a stopped process is resumed so nothing lingers
                    process.kill()
                except ProcessLookupError:
                    pass
        for process in self.started:
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.communicate(timeout=10)


def wait_exit(process: subprocess.Popen, timeout: float) -> tuple[int, str]:
    """Return code and stderr of a process that must end within `timeout` seconds."""
    _, stderr = process.communicate(timeout=timeout)
    return process.returncode, (stderr or b"").decode()


def read_line(process: subprocess.Popen, timeout: float) -> str:
    """One line of the process's stdout, or '' if none came within `timeout` seconds."""
    with selectors.DefaultSelector() as selector:
        selector.register(process.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            if selector.select(left):
                return process.stdout.readline().decode()
    return ""


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("role", choices=["agent", "orchestrator"])
    parser.add_argument("--scenario", required=True, help="Consensus as JSON")
    parser.add_argument("--run-id", required=True)
    parser.add_argument("--prefix", default="cosim")
    parser.add_argument("--mode", default="peer", choices=["peer", "client", "router"])
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--start-timeout", type=float, default=20.0)
    parser.add_argument("--vessel", help="agent: which vessel")
    parser.add_argument("--tick-timeout", type=float, default=20.0, help="agent: wait for a clock tick")
    parser.add_argument("--trace", help="agent: JSON file of the calls it got, written when it ends")
    parser.add_argument("--run-ticks", type=int, help="agent: the run's length, if it is to know it")
    parser.add_argument("--ticks", type=int, default=10, help="orchestrator: ticks to run")
    parser.add_argument("--deadline", type=float, default=10.0, help="orchestrator: wait for a record")
    parser.add_argument("--out", help="orchestrator: JSON file of the records (hex) per tick")
    parser.add_argument("--announce-tick", type=int, default=-1, help="orchestrator: print 'tick N' at that tick")
    args = parser.parse_args(argv)
    try:
        return _run_agent(args) if args.role == "agent" else _run_orchestrator(args)
    except RunFault as fault:
        print(f"{args.role} {args.vessel or ''}: {fault}".replace("  ", " "), file=sys.stderr, flush=True)
        return 1
    except OutOfOrder as wrong:
        print(f"{args.role} {args.vessel or ''}: out of order: {wrong}".replace("  ", " "), file=sys.stderr, flush=True)
        return 3


if __name__ == "__main__":
    sys.exit(main())
