"""Runs over Zenoh: the orchestrator in this process, agents here or on other machines.

`drive_local_zenoh` is what `cosim run --transport zenoh` does: one `cosim agent` process per
vessel on this machine (spawned as new interpreters, never forked from a process holding a
Zenoh session), a peer mesh on loopback, every process ended when the run ends.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from cosim.assembly import fmu_file
from cosim.config import Scenario
from cosim.errors import RunFault
from cosim.step_recorder import StepRecorder
from cosim.transport.zenoh_orchestrator import run_orchestrator
from cosim.transport.zenoh_session import ZenohSettings

LOOPBACK = "127.0.0.1"
# After the orchestrator has finished, how long its agents get to leave before being killed.
AGENT_EXIT_GRACE = 10.0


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


def settings_for(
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


def drive_zenoh(scenario: Scenario, run_id: str, recorder: StepRecorder, settings: ZenohSettings) -> None:
    """Clock the run's agents, wherever they are, and hand every step to the recorder."""
    run_orchestrator(
        [v.id for v in scenario.vessels],
        settings.run_keys(run_id),
        settings,
        ticks=scenario.steps + 1,
        on_records=recorder,
        deadline=scenario.transport.deadline,
        start_timeout=scenario.transport.start_timeout,
    )


def agent_command(scenario_file: Path, vessel_id: str, run_id: str, listen: str, connect: str) -> list[str]:
    return [
        sys.executable, "-m", "cosim", "agent", str(scenario_file),
        "--vessel", vessel_id, "--run-id", run_id, "--mode", "peer",
        "--listen", listen, "--connect", connect,
    ]


def _end(processes: Sequence[subprocess.Popen], grace: float) -> None:
    """Wait for every process up to `grace` seconds in all, then kill what is left."""
    stop_at = time.monotonic() + grace
    for process in processes:
        try:
            process.wait(timeout=max(0.0, stop_at - time.monotonic()))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _own_exit(vessel_id: str, process: subprocess.Popen, log: Path) -> str | None:
    """What a failed agent last said, if it ended by itself: a child's error the user must see.

    Nothing for one that is still running, succeeded, or was killed by a signal (it said nothing).
    """
    if process.poll() is None or process.returncode <= 0:
        return None
    text = log.read_text(errors="replace").strip().splitlines()
    return f"agent {vessel_id} exited with {process.returncode}: {text[-1] if text else 'no output'}"


def drive_local_zenoh(scenario: Scenario, run_id: str, recorder: StepRecorder) -> None:
    """One agent process per vessel on this machine, peers on loopback, this process the clock."""
    for vessel in scenario.resolved_vessels():
        fmu_file(vessel.fmu)  # build the project's FMUs once, before the agents race for them
    vessel_ids = [v.id for v in scenario.vessels]
    orchestrator_port, *agent_ports = free_loopback_ports(len(vessel_ids) + 1)
    orchestrator_endpoint = tcp_endpoint(LOOPBACK, orchestrator_port)
    settings = settings_for(scenario, mode="peer", listen=[orchestrator_endpoint], connect=[])
    with tempfile.TemporaryDirectory(prefix=f"cosim-{run_id}-") as folder:
        scenario_file = Path(folder) / "scenario.yaml"
        scenario_file.write_text(scenario.to_yaml())
        logs = [Path(folder) / f"agent-{v}.log" for v in vessel_ids]
        processes: list[subprocess.Popen] = []
        try:
            for vessel_id, port, log in zip(vessel_ids, agent_ports, logs):
                command = agent_command(
                    scenario_file, vessel_id, run_id, tcp_endpoint(LOOPBACK, port), orchestrator_endpoint
                )
                with open(log, "wb") as output:
                    processes.append(
                        subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=output, stderr=subprocess.STDOUT)
                    )
            try:
                drive_zenoh(scenario, run_id, recorder, settings)
            except RunFault as fault:
                # The culprits' own last words explain the fault (a crash at start-up, say); a
                # stopped (SIGSTOP) culprit would never leave by itself, so it is ended at once.
                culprits = [i for i, v in enumerate(vessel_ids) if v in getattr(fault, "culprits", ())]
                said = [_own_exit(vessel_ids[i], processes[i], logs[i]) for i in culprits]
                for i in culprits:
                    processes[i].kill()
                _end(processes, AGENT_EXIT_GRACE)
                detail = "; ".join(line for line in said if line)
                raise RunFault(f"{fault} ({detail})" if detail else str(fault)) from None
            _end(processes, AGENT_EXIT_GRACE)
            failed = [_own_exit(v, p, log) for v, p, log in zip(vessel_ids, processes, logs)]
            if any(failed):
                raise RunFault("; ".join(line for line in failed if line))
        finally:
            for process in processes:
                if process.poll() is None:
                    process.kill()
                    process.wait()
