"""Agents of a run as processes on this machine: what `cosim run --transport zenoh` starts.

One `cosim agent` process per vessel, spawned as a new interpreter (never forked from a process
holding a Zenoh session), peers on loopback. A watcher per process tells the orchestrator at
once when one ends, in its own words, so a bad FMU fails the run in the time the agent takes
to say so, not after the start-up timeout. Every process is ended when the block ends.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from cosim.config.scenario import Scenario
from cosim.errors import RunFault
from cosim.transport.protocol import Event, EventKind, Mailbox
from cosim.transport.zenoh_session import ZenohSettings

LOOPBACK = "127.0.0.1"
# After the orchestrator has finished, how long its agents get to leave before being killed.
AGENT_EXIT_GRACE = 10.0
# After a fault (the orchestrator has sent stop), how long the others get to leave and clean up
# (their unpacked FMUs) before the ones still there, the culprits among them, are killed.
FAULT_EXIT_GRACE = 3.0


def free_loopback_ports(count: int) -> list[int]:
    """Ports the kernel just handed out on loopback (held open together so they differ)."""
    sockets = [socket.socket(socket.AF_INET, socket.SOCK_STREAM) for _ in range(count)]
    try:
        for s in sockets:
            s.bind((LOOPBACK, 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def tcp_endpoint(host: str, port: int) -> str:
    return f"tcp/{host}:{port}"


def zenoh_settings(
    scenario: Scenario,
    *,
    mode: str | None = None,
    listen: Sequence[str] | None = None,
    connect: Sequence[str] | None = None,
) -> ZenohSettings:
    """The scenario's Zenoh settings, with what the command line says taking precedence."""
    spec = scenario.transport.zenoh
    return ZenohSettings(
        mode=mode or spec.mode,
        listen=list(spec.listen if listen is None else listen),
        connect=list(spec.connect if connect is None else connect),
        multicast_scouting=spec.multicast_scouting,
        prefix=spec.prefix,
    )


def agent_process_argv(scenario_file: Path, vessel_id: str, run_id: str, listen: str, connect: str) -> list[str]:
    return [
        sys.executable, "-m", "cosim", "agent", str(scenario_file),
        "--vessel", vessel_id, "--run-id", run_id, "--mode", "peer",
        "--listen", listen, "--connect", connect,
    ]


def _last_words(vessel_id: str, returncode: int, log: Path) -> str:
    lines = log.read_text(errors="replace").strip().splitlines()
    said = lines[-1] if lines else "no output"
    if returncode < 0:
        return f"agent {vessel_id} was killed by signal {-returncode} ({signal.Signals(-returncode).name}): {said}"
    return f"agent {vessel_id} exited with {returncode}: {said}"


class _Watcher(threading.Thread):
    """Waits for one agent process and posts EXITED unless the run is already over."""

    def __init__(self, vessel_id: str, process: subprocess.Popen, log: Path, mailbox: Mailbox, done: threading.Event) -> None:
        super().__init__(name=f"watch-{vessel_id}", daemon=True)
        self.vessel_id, self.process, self.log, self.mailbox, self.done = vessel_id, process, log, mailbox, done

    def run(self) -> None:
        returncode = self.process.wait()
        if not self.done.is_set():
            words = _last_words(self.vessel_id, returncode, self.log)
            self.mailbox.post(Event(EventKind.EXITED, self.vessel_id, words.encode("utf-8")))


@contextmanager
def local_agents(scenario: Scenario, run_id: str, mailbox: Mailbox, orchestrator_endpoint: str) -> Iterator[None]:
    """One agent process per vessel for the block, connecting to the orchestrator's endpoint.

    On a clean exit the agents get `AGENT_EXIT_GRACE` seconds to leave and any that failed is
    reported; on a fault they get `FAULT_EXIT_GRACE` seconds, then what is left is killed.
    """
    vessel_ids = [v.id for v in scenario.vessels]
    ports = free_loopback_ports(len(vessel_ids))
    done = threading.Event()
    with tempfile.TemporaryDirectory(prefix=f"cosim-{run_id}-") as folder:
        scenario_file = Path(folder) / "scenario.yaml"
        scenario_file.write_text(scenario.to_yaml())
        logs = [Path(folder) / f"agent-{v}.log" for v in vessel_ids]
        processes: list[subprocess.Popen] = []
        try:
            for vessel_id, port, log in zip(vessel_ids, ports, logs):
                argv = agent_process_argv(scenario_file, vessel_id, run_id, tcp_endpoint(LOOPBACK, port), orchestrator_endpoint)
                with open(log, "wb") as output:
                    process = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=output, stderr=subprocess.STDOUT)
                processes.append(process)
                _Watcher(vessel_id, process, log, mailbox, done).start()
            yield
            done.set()
            _end(processes, AGENT_EXIT_GRACE)
            failed = [_last_words(v, p.returncode, log) for v, p, log in zip(vessel_ids, processes, logs) if p.returncode]
            if failed:
                raise RunFault("; ".join(failed))
        finally:
            done.set()
            _end(processes, FAULT_EXIT_GRACE)


def _end(processes: Sequence[subprocess.Popen], grace: float) -> None:
    """Wait for every process up to `grace` seconds in all, then kill what is left."""
    stop_at = time.monotonic() + grace
    for process in processes:
        try:
            process.wait(timeout=max(0.0, stop_at - time.monotonic()))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
