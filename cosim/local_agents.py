"""Agents of a run as processes on this machine: what `cosim run --transport zenoh` starts.

One `cosim agent` process per vessel, spawned as a new interpreter (never forked from a process
holding a Zenoh session), on loopback. By default the run is secure as a distributed one is:
throw-away keys made for it in its temporary folder (unless the scenario names a key folder),
the orchestrator a TLS router applying the run's access control, the agents its clients. With
`secure=False` they are plain peers on loopback. A watcher per process tells the orchestrator at
once when one ends, in its own words, so a bad FMU fails the run in the time the agent takes
to say so, not after the start-up timeout. Every process is ended when the block ends.

Also here: the Zenoh settings of one process from its scenario and command line, the one place
that decides modes and endpoints of secure and plain runs alike.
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
from cosim.errors import ConfigError, RunFault
from cosim.plan import RunPlan
from cosim.security.certificates import ORCHESTRATOR, THROWAWAY_DAYS, KeyFolder, TlsIdentity, names_host
from cosim.transport.protocol import Event, EventKind, Mailbox
from cosim.transport.zenoh_orchestrator import ZenohOrchestrator
from cosim.transport.zenoh_session import ZenohSettings, endpoint_host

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


def tls_endpoint(host: str, port: int) -> str:
    return f"tls/{host}:{port}"


def zenoh_settings(
    scenario: Scenario,
    *,
    mode: str | None = None,
    listen: Sequence[str] | None = None,
    connect: Sequence[str] | None = None,
    tls: TlsIdentity | None = None,
    insecure: bool = False,
) -> ZenohSettings:
    """The scenario's Zenoh settings, with what the command line says taking precedence.

    With `tls` the run is a star whatever the scenario's mode: the orchestrator a router, an
    agent its client (an explicit `mode` that is neither is refused)."""
    spec = scenario.transport.zenoh
    if tls is not None and mode is None:
        mode = "router" if tls.name == ORCHESTRATOR else "client"
    try:
        return ZenohSettings(
            mode=mode or spec.mode,
            listen=list(spec.listen if listen is None else listen),
            connect=list(spec.connect if connect is None else connect),
            multicast_scouting=spec.multicast_scouting,
            prefix=spec.prefix,
            tls=tls,
            insecure=insecure,
        )
    except ValueError as error:
        raise ConfigError(str(error)) from None


def check_server_names(keys: KeyFolder, endpoints: Sequence[str], role: str) -> None:
    """Endpoints naming a host the orchestrator's certificate does not name would fail every
    TLS handshake (the agents check the name): say so now, in one line."""
    hosts = keys.server_hosts()
    if hosts is None:
        return  # an agent's folder may hold only its own pair and the CA
    for endpoint in endpoints:
        host = endpoint_host(endpoint)[1]
        if host in ("0.0.0.0", "::", "") or names_host(hosts, host):
            continue
        raise ConfigError(
            f"{role} {endpoint}: the orchestrator's certificate {keys.certificate_path(ORCHESTRATOR)} names "
            f"{', '.join(hosts)}, not {host}; issue one that does with "
            f"`cosim keys add {keys.folder} {ORCHESTRATOR} --host {host} --replace`"
        )


def agent_process_argv(
    scenario_file: Path, vessel_id: str, run_id: str, connect: str, *, listen: str | None = None,
    keys: Path | None = None,
) -> list[str]:
    argv = [sys.executable, "-m", "cosim", "agent", str(scenario_file), "--vessel", vessel_id, "--run-id", run_id]
    if keys is not None:
        return [*argv, "--mode", "client", "--connect", connect, "--keys", str(keys)]
    return [*argv, "--mode", "peer", "--listen", listen or "", "--connect", connect]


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
def local_agents(
    scenario: Scenario, run_id: str, mailbox: Mailbox, orchestrator_endpoint: str, folder: Path,
    keys: Path | None = None,
) -> Iterator[None]:
    """One agent process per vessel for the block, connecting to the orchestrator's endpoint:
    clients of it with the certificates in `keys`, or else plain peers listening on loopback.
    `folder` holds their scenario file and logs.

    On a clean exit the agents get `AGENT_EXIT_GRACE` seconds to leave and any that failed is
    reported; on a fault they get `FAULT_EXIT_GRACE` seconds, then what is left is killed.
    """
    vessel_ids = [v.id for v in scenario.vessels]
    ports = free_loopback_ports(len(vessel_ids))
    done = threading.Event()
    scenario_file = folder / "scenario.yaml"
    scenario_file.write_text(scenario.to_yaml())
    logs = [folder / f"agent-{v}.log" for v in vessel_ids]
    processes: list[subprocess.Popen] = []
    try:
        for vessel_id, port, log in zip(vessel_ids, ports, logs):
            argv = agent_process_argv(
                scenario_file, vessel_id, run_id, orchestrator_endpoint, listen=tcp_endpoint(LOOPBACK, port), keys=keys
            )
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


@contextmanager
def spawned_orchestrator(
    plan: RunPlan, run_id: str, *, secure: bool = True, deadline: float, start_timeout: float
) -> Iterator[ZenohOrchestrator]:
    """The orchestrator of a run whose agents are spawned here, for the block.

    Secure (the default): keys from the scenario's `transport.zenoh.tls` folder, or throw-away
    ones made for this run in its temporary folder (the CA's key never written), a TLS router on
    loopback with the run's access control, the agents its clients. Otherwise plain peers."""
    scenario = plan.scenario
    mailbox = Mailbox()
    port = free_loopback_ports(1)[0]
    with tempfile.TemporaryDirectory(prefix=f"cosim-{run_id}-") as temporary:
        folder = Path(temporary)
        keys: Path | None = None
        if secure:
            keys = Path(scenario.transport.zenoh.tls) if scenario.transport.zenoh.tls else folder / "keys"
            if scenario.transport.zenoh.tls is None:
                KeyFolder(keys).init(f"cosim run {run_id}", plan.ids, days=THROWAWAY_DAYS, keep_ca_key=False)
            key_folder = KeyFolder(keys)
            for vessel in plan.ids:
                key_folder.identity(vessel)  # every agent's keys are good, before any starts
            endpoint = tls_endpoint(LOOPBACK, port)
            check_server_names(key_folder, [endpoint], "listen")
            settings = zenoh_settings(scenario, listen=[endpoint], connect=[], tls=key_folder.identity(ORCHESTRATOR))
        else:
            endpoint = tcp_endpoint(LOOPBACK, port)
            settings = zenoh_settings(scenario, mode="peer", listen=[endpoint], connect=[])
        with local_agents(scenario, run_id, mailbox, endpoint, folder, keys), ZenohOrchestrator(
            plan.ids, settings.run_keys(run_id), settings, mailbox=mailbox, edges=plan.edges,
            deadline=deadline, start_timeout=start_timeout,
        ) as orchestrator:
            yield orchestrator


def _end(processes: Sequence[subprocess.Popen], grace: float) -> None:
    """Wait for every process up to `grace` seconds in all, then kill what is left."""
    stop_at = time.monotonic() + grace
    for process in processes:
        try:
            process.wait(timeout=max(0.0, stop_at - time.monotonic()))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
