"""Runs over Zenoh with real processes: the same result as in-process, faults that end cleanly.

Every process is started by the test and ended by it (or by the run it started); every wait
is bounded. Zenoh traffic stays on loopback or inside network namespaces the test creates.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from mcap.reader import make_reader

from cosim.config.loading import load_scenario
from cosim.errors import FmuError, RunFault
from cosim.fmu.build import ensure_fmu
from cosim.local_agents import free_loopback_ports, tcp_endpoint
from cosim.log.reader import RunLog, load_run
from cosim.run import run_scenario

from conftest import PAPER_SCENARIO
from netns import NetnsLab, netns_lab, require_netns, require_tc
from tcp_relay import relay_argv, stop_relay, wait_listening

VESSELS = ("v1", "v2", "v3")


def cosim(*args: str) -> list[str]:
    return [sys.executable, "-m", "cosim", *args]


def scratch(tmp_path: Path) -> dict[str, str]:
    """Environment whose temporary files (unpacked FMUs) land in the test's own folder, so
    even a process the test kills leaves nothing behind elsewhere."""
    return {**os.environ, "TMPDIR": str(tmp_path)}


def assert_same_steps(run: RunLog, reference: RunLog, steps: int | None = None) -> None:
    """Every logged field of every step (the first `steps`, or all) bit for bit."""
    k = len(reference.t) if steps is None else steps
    assert len(run.t) >= k
    assert np.array_equal(run.ticks[:k], reference.ticks[:k])
    assert np.array_equal(run.t[:k], reference.t[:k])
    for vessel_id, fields in reference.vessels.items():
        assert fields.keys() == run.vessels[vessel_id].keys()
        for name, values in fields.items():
            assert np.array_equal(run.vessels[vessel_id][name][:k], values[:k]), (vessel_id, name)
    for name, values in reference.fleet.items():
        assert np.array_equal(run.fleet[name][:k], values[:k]), name
    assert run.edges.keys() == reference.edges.keys()
    for edge, fields in reference.edges.items():
        for name, values in fields.items():
            assert np.array_equal(run.edges[edge][name][:k], values[:k]), (edge, name)


def wait_for_steps(log_path: Path, steps: int, timeout: float = 90.0) -> None:
    """Until the (still open) log holds `steps` flushed steps; bounded by `timeout`."""
    give_up = time.monotonic() + timeout
    while time.monotonic() < give_up:
        if log_path.exists():
            try:
                if len(load_run(log_path).t) >= steps:
                    return
            except Exception:  # noqa: BLE001 - the file's first chunk is not written yet
                pass
        time.sleep(0.2)
    raise AssertionError(f"{log_path} did not reach {steps} steps within {timeout} s")


def children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def agent_pids(run_pid: int, give_up_after: float = 30.0) -> dict[str, int]:
    """The agent process of each vessel among the children of a `cosim run --transport zenoh`."""
    give_up = time.monotonic() + give_up_after
    while time.monotonic() < give_up:
        pids = {}
        for pid in children(run_pid):
            try:
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"--vessel" in argv:
                pids[argv[argv.index(b"--vessel") + 1].decode()] = pid
        if len(pids) == len(VESSELS):
            return pids
        time.sleep(0.1)
    raise AssertionError("the run did not start its agent processes")


def is_running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def end(processes: list[subprocess.Popen]) -> None:
    for process in processes:
        if process.poll() is None:
            process.kill()
        process.communicate(timeout=30)


def test_one_process_per_vessel_over_zenoh_equals_in_process(paper_run: RunLog, tmp_path: Path) -> None:
    log = tmp_path / "zenoh.mcap"
    run = subprocess.run(
        cosim("run", str(PAPER_SCENARIO), "--transport", "zenoh", "--log", str(log), "--no-figures"),
        capture_output=True, text=True, timeout=600, env=scratch(tmp_path),
    )
    assert run.returncode == 0, run.stderr
    zenoh_run = load_run(log)
    assert zenoh_run.complete
    assert_same_steps(zenoh_run, paper_run)


@pytest.mark.netns
@pytest.mark.parametrize("secure", [True, False], ids=["mutual TLS", "plain, --insecure"])
def test_agents_in_other_network_namespaces_give_the_same_result(paper_run: RunLog, tmp_path: Path, secure: bool) -> None:
    """Orchestrator on one namespace host, the agents on two others, over a veth bridge: with the
    run's keys a TLS router and its clients, else a plain peer mesh (refused without --insecure)."""
    require_netns()
    log = tmp_path / "netns.mcap"
    with netns_lab(3) as lab:
        clock_host, host_a, host_b = lab.hosts
        if secure:
            keys = tmp_path / "keys"
            made = subprocess.run(cosim("keys", "init", str(keys), str(PAPER_SCENARIO), "--host", clock_host.address),
                                  capture_output=True, text=True, timeout=60)
            assert made.returncode == 0, made.stderr
            clock_endpoint = clock_host.endpoint(7447).replace("tcp/", "tls/")
            security = ["--keys", str(keys)]
        else:
            clock_endpoint = clock_host.endpoint(7447)
            security = ["--insecure"]
        orchestrator = lab.run(
            clock_host,
            cosim("orchestrate", str(PAPER_SCENARIO), "--run-id", "netns", "--listen", clock_endpoint,
                  "--log", str(log), "--no-figures", *security),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=scratch(tmp_path),
        )
        for vessel, host, port in (("v1", host_a, 7450), ("v2", host_b, 7451), ("v3", host_a, 7452)):
            listen = [] if secure else ["--listen", host.endpoint(port)]
            lab.run(
                host,
                cosim("agent", str(PAPER_SCENARIO), "--vessel", vessel, "--run-id", "netns",
                      *listen, "--connect", clock_endpoint, *security),
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=scratch(tmp_path),
            )
        _, errors = orchestrator.communicate(timeout=600)
        assert orchestrator.returncode == 0, errors
        assert ("mutual TLS, per-edge access control" in errors) is secure
        for agent in lab.processes[1:]:
            _, agent_errors = agent.communicate(timeout=60)
            assert agent.returncode == 0, agent_errors
    run = load_run(log)
    assert_same_steps(run, paper_run)
    assert json.loads(run.run["edge_sources"]).keys() == {"v1->v2", "v2->v1", "v2->v3", "v3->v2"}


def messages_by_topic(log: Path) -> dict[str, list[tuple[int, bytes]]]:
    """Each topic's messages as (log_time, data), in the order written: the log's bytes, NaN and all."""
    topics: dict[str, list[tuple[int, bytes]]] = {}
    with open(log, "rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            topics.setdefault(channel.topic, []).append((message.log_time, message.data))
    return topics


# Loss and delay on every edge, bursty loss on one: what the lockstep layer decides, whatever the wire does.
LOSSY_LINKS = (
    "links={default: {loss: {model: bernoulli, p: 0.3}, delay: {ticks: 1, jitter_ticks: 2}}, edges: {"
    "v2->v3: {loss: {model: gilbert_elliott, p_good_to_bad: 0.1, p_bad_to_good: 0.3}}}}"
)
LOSSY_RUN = ["--set", LOSSY_LINKS, "--set", "time.duration=30"]
TBF = {"rate": "1mbit", "burst": "4kb", "latency": "100ms"}  # below what the relay's host carries
RELAY = {"delay_ms": 2.0, "jitter_ms": 3.0, "stall_every_ms": 250.0, "stall_ms": 50.0, "seed": 11, "lifetime": 90.0}


class NamespaceRun(NamedTuple):
    wall: float  # seconds from starting the orchestrator to its exit
    summary: str  # the orchestrator's last line: its ticks and its own wall time
    relay: dict[str, float] | None  # the relay's counters, when there was one


def lossy_run_across_namespaces(lab: NetnsLab, log: Path, impaired: bool) -> NamespaceRun:
    """The lossy run, routed: orchestrator on host 0, agents (its clients) on hosts 2 and 3.
    Impaired, every veth is rate-limited and the agents dial a relay on host 1 that delays
    and stalls what it forwards; else they dial the orchestrator."""
    clock_host, relay_host, host_a, host_b = lab.hosts
    clock_endpoint = clock_host.endpoint(7447)
    dialled, relay = clock_endpoint, None
    if impaired:
        for host in lab.hosts:
            lab.limit_rate(host, **TBF)
        relay = lab.run(relay_host, relay_argv(f"{relay_host.address}:7447", f"{clock_host.address}:7447", **RELAY),
                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_listening(relay)
        dialled = relay_host.endpoint(7447)
    began = time.monotonic()
    orchestrator = lab.run(
        clock_host,
        cosim("orchestrate", str(PAPER_SCENARIO), *LOSSY_RUN, "--run-id", "lossy", "--mode", "router",
              "--listen", clock_endpoint, "--log", str(log), "--no-figures", "--insecure"),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=scratch(log.parent),
    )
    agents = [
        lab.run(
            host,
            cosim("agent", str(PAPER_SCENARIO), *LOSSY_RUN, "--vessel", vessel, "--run-id", "lossy",
                  "--mode", "client", "--connect", dialled, "--insecure"),
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=scratch(log.parent),
        )
        for vessel, host in (("v1", host_a), ("v2", host_b), ("v3", host_a))
    ]
    _, errors = orchestrator.communicate(timeout=120)
    wall = time.monotonic() - began
    agent_errors = [agent.communicate(timeout=30)[1] for agent in agents]
    assert orchestrator.returncode == 0, (errors, agent_errors)
    assert all(agent.returncode == 0 for agent in agents), agent_errors
    return NamespaceRun(wall, errors.strip().splitlines()[-1], None if relay is None else stop_relay(relay))


@pytest.mark.netns
def test_impaired_real_links_change_only_the_timing_of_a_lossy_run(tmp_path: Path) -> None:
    """The link model is the lockstep layer's: a real network that is slow (tbf on every veth)
    and stalls (a relay holding each chunk 2-5 ms, and everything for 50 ms every 250 ms) makes
    the run slower, never different: every topic holds the in-process run's bytes at its times."""
    require_tc()
    reference = tmp_path / "in-process.mcap"
    run_scenario(load_scenario(PAPER_SCENARIO, LOSSY_RUN[1::2]), run_id="lossy", log_path=reference, figures=False)
    edges = load_run(reference).edges
    assert all(np.any(fields["dropped"] == 1) and np.nanmin(fields["age"]) >= 1 for fields in edges.values())
    expected = messages_by_topic(reference)
    with netns_lab(4) as lab:
        plain = lossy_run_across_namespaces(lab, tmp_path / "plain.mcap", impaired=False)
    with netns_lab(4) as lab:
        impaired = lossy_run_across_namespaces(lab, tmp_path / "impaired.mcap", impaired=True)
        links = {host.namespace: lab.link_counters(host) for host in lab.hosts}
    print(f"plain: {plain.wall:.2f} s wall, {plain.summary}; impaired: {impaired.wall:.2f} s wall, {impaired.summary}")
    print(f"relay: {impaired.relay}\ntbf: {links}")
    assert messages_by_topic(tmp_path / "plain.mcap") == expected
    assert messages_by_topic(tmp_path / "impaired.mcap") == expected
    relay = impaired.relay
    assert relay["connections"] - relay["refused_by_target"] >= 3  # every agent's session went through it
    assert relay["bytes_to_target"] > 0 and relay["bytes_from_target"] > 0
    assert relay["stalls"] > 0 and relay["stalled_s"] > 0 and relay["delayed_s"] > 0
    assert all(ends["out"]["bytes"] > 0 and ends["in"]["bytes"] > 0 for ends in links.values())
    assert any(end["overlimits"] > 0 for ends in links.values() for end in ends.values())  # a bucket ran dry


@pytest.mark.netns
def test_listening_beyond_loopback_without_tls_is_refused_in_one_line(tmp_path: Path) -> None:
    """(Inside a namespace of its own, so that not even a broken check could open a port here.)"""
    require_netns()
    with netns_lab(1) as lab:
        refused = lab.run(
            lab.hosts[0],
            cosim("orchestrate", str(PAPER_SCENARIO), "--run-id", "open", "--listen", "tcp/0.0.0.0:7447",
                  "--log", str(tmp_path / "never.mcap")),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=scratch(tmp_path),
        )
        _, errors = refused.communicate(timeout=60)
    assert refused.returncode == 2
    assert errors.strip() == (
        "cosim: error: refusing to listen on tcp/0.0.0.0:7447 without TLS: anyone who reaches it could join "
        "the run, read it and steer any vessel; give the run's keys (--keys DIR, see `cosim keys init`) or pass --insecure"
    )
    assert not (tmp_path / "never.mcap").exists()


def start_zenoh_run(log: Path, *overrides: str) -> subprocess.Popen:
    command = cosim("run", str(PAPER_SCENARIO), "--transport", "zenoh", "--log", str(log), "--no-figures")
    for override in overrides:
        command += ["--set", override]
    return subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=scratch(log.parent)
    )


def test_killed_agent_is_named_and_the_run_ends_cleanly(paper_run: RunLog, tmp_path: Path) -> None:
    log = tmp_path / "killed.mcap"
    run = start_zenoh_run(log)
    try:
        agents = agent_pids(run.pid)
        wait_for_steps(log, 100)
        os.kill(agents["v2"], signal.SIGKILL)
        _, errors = run.communicate(timeout=60)
    finally:
        end([run])
    assert run.returncode == 2
    last_line = errors.strip().splitlines()[-1]
    # Two watchers race to tell: Zenoh's liveliness, and the run's wait on its agent process.
    assert re.fullmatch(
        r"cosim: error: agent v2 (died at tick \d+ \(liveliness lost\)|was killed by signal 9 \(SIGKILL\): no output \(at tick \d+\))",
        last_line,
    ), errors
    assert "Traceback" not in errors
    assert not any(is_running(pid) for pid in agents.values())
    kept = load_run(log)
    assert kept.complete and kept.faults
    assert len(kept.t) >= 100
    assert_same_steps(kept, paper_run, steps=len(kept.t))


def test_stopped_agent_is_named_as_silent_after_the_deadline(paper_run: RunLog, tmp_path: Path) -> None:
    log = tmp_path / "stopped.mcap"
    run = start_zenoh_run(log, "transport.deadline=2")
    agents: dict[str, int] = {}
    try:
        agents = agent_pids(run.pid)
        wait_for_steps(log, 100)
        os.kill(agents["v3"], signal.SIGSTOP)
        stopped_at = time.monotonic()
        _, errors = run.communicate(timeout=60)
        elapsed = time.monotonic() - stopped_at
    finally:
        for pid in agents.values():
            if is_running(pid):
                os.kill(pid, signal.SIGKILL)
        end([run])
    assert run.returncode == 2
    last_line = errors.strip().splitlines()[-1]
    assert last_line.startswith("cosim: error: agent v3 sent no record for tick "), errors
    assert last_line.endswith("within 2.0 s"), errors
    assert 2.0 <= elapsed < 20.0
    kept = load_run(log)
    assert kept.complete
    assert_same_steps(kept, paper_run, steps=len(kept.t))


def test_agents_exit_by_themselves_when_the_orchestrator_dies(tmp_path: Path) -> None:
    log = tmp_path / "orphaned.mcap"
    clock_port, *agent_ports = free_loopback_ports(4)
    clock_endpoint = tcp_endpoint("127.0.0.1", clock_port)
    orchestrator = subprocess.Popen(
        cosim("orchestrate", str(PAPER_SCENARIO), "--run-id", "orphans", "--listen", clock_endpoint,
              "--log", str(log), "--no-figures"),
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=scratch(tmp_path),
    )
    agents = [
        subprocess.Popen(
            cosim("agent", str(PAPER_SCENARIO), "--vessel", vessel, "--run-id", "orphans",
                  "--listen", tcp_endpoint("127.0.0.1", port), "--connect", clock_endpoint),
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=scratch(tmp_path),
        )
        for vessel, port in zip(VESSELS, agent_ports)
    ]
    try:
        wait_for_steps(log, 100)
        orchestrator.kill()
        killed_at = time.monotonic()
        outcomes = [agent.communicate(timeout=30) for agent in agents]
        elapsed = time.monotonic() - killed_at
    finally:
        end([orchestrator, *agents])
    assert elapsed < 15.0
    for agent, (_, errors) in zip(agents, outcomes):
        assert agent.returncode == 2, errors
        assert "orchestrator" in errors.strip().splitlines()[-1], errors
    recovered = load_run(log)
    assert not recovered.complete and len(recovered.t) >= 100


def test_router_orchestrator_with_client_agents_equals_in_process(paper_run: RunLog, tmp_path: Path) -> None:
    """Where agents cannot reach each other: everything routed through the orchestrator."""
    log = tmp_path / "routed.mcap"
    (router_port,) = free_loopback_ports(1)
    router = tcp_endpoint("127.0.0.1", router_port)
    short = ["--set", "time.duration=20"]
    orchestrator = subprocess.Popen(
        cosim("orchestrate", str(PAPER_SCENARIO), *short, "--run-id", "routed", "--mode", "router",
              "--listen", router, "--log", str(log), "--no-figures"),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=scratch(tmp_path),
    )
    agents = [
        subprocess.Popen(
            cosim("agent", str(PAPER_SCENARIO), *short, "--vessel", vessel, "--run-id", "routed",
                  "--mode", "client", "--connect", router),
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=scratch(tmp_path),
        )
        for vessel in VESSELS
    ]
    try:
        _, errors = orchestrator.communicate(timeout=120)
        outcomes = [agent.communicate(timeout=30) for agent in agents]
    finally:
        end([orchestrator, *agents])
    assert orchestrator.returncode == 0, errors
    assert all(agent.returncode == 0 for agent in agents), outcomes
    routed = load_run(log)
    assert len(routed.t) == 201
    assert_same_steps(routed, paper_run, steps=201)


# ---- a bad FMU under `--transport zenoh` ----


def agent_processes_of(pid: int) -> list[int]:
    """The `cosim agent` processes among the children of `pid`."""
    found = []
    for child in children(pid):
        try:
            argv = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"agent" in argv and b"--vessel" in argv and is_running(child):
            found.append(child)
    return found


@pytest.fixture
def scratch_tmpdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Temporary files of this process and of the agents it spawns land in the test's folder."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setenv("TMPDIR", str(folder))
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def zenoh_scenario(*overrides: str):
    return load_scenario(PAPER_SCENARIO, [*overrides, "transport.kind=zenoh", "time.duration=1"])


def test_a_file_that_is_not_an_fmu_fails_a_zenoh_run_before_any_agent_or_log(
    tmp_path: Path, scratch_tmpdir: Path
) -> None:
    fake = tmp_path / "fake.fmu"
    fake.write_text("not a zip")
    log = tmp_path / "never.mcap"
    with pytest.raises(FmuError) as error:
        run_scenario(zenoh_scenario(f"vessels.1.fmu.path={fake}"), log_path=log, figures=False)
    assert str(error.value) == f"{fake}: not an FMU (not a zip archive)"
    assert not log.exists() and not list(tmp_path.rglob("*.mcap"))
    assert agent_processes_of(os.getpid()) == []
    assert list(scratch_tmpdir.iterdir()) == []  # not even the agents' folder was made


@pytest.fixture
def garbage_binary_fmu(tmp_path: Path) -> Path:
    """The project's FMI 2 vessel FMU, its description intact, its platform binary a few bytes."""
    unpacked = tmp_path / "unpacked"
    with zipfile.ZipFile(ensure_fmu("vessel3dof", 2)) as archive:
        archive.extractall(unpacked)
    libraries = list((unpacked / "binaries" / "linux64").glob("*.so"))
    assert libraries
    for library in libraries:
        library.write_bytes(b"\x7fELF garbage")
    broken = tmp_path / "garbage-binary.fmu"
    with zipfile.ZipFile(broken, "w", zipfile.ZIP_DEFLATED) as archive:
        for file in sorted(unpacked.rglob("*")):
            if file.is_file():
                archive.write(file, file.relative_to(unpacked).as_posix())
    return broken


def test_an_fmu_whose_binary_does_not_load_fails_a_zenoh_run_at_once_naming_agent_and_file(
    tmp_path: Path, scratch_tmpdir: Path, garbage_binary_fmu: Path
) -> None:
    """The archive passes every check the plan makes; only the agent loading it can tell. Its
    process exits, and the run fails in the time that takes, not after the 60 s start-up timeout."""
    scenario = zenoh_scenario(f"vessels.2.fmu.path={garbage_binary_fmu}")
    assert scenario.transport.start_timeout == 60.0
    log = tmp_path / "never.mcap"
    began = time.monotonic()
    with pytest.raises(RunFault) as fault:
        run_scenario(scenario, log_path=log, figures=False)
    elapsed = time.monotonic() - began
    message = str(fault.value)
    assert message.startswith("agent v3 exited with 2: "), message
    assert f"{garbage_binary_fmu}: cannot load its binary: " in message, message
    assert "\n" not in message and "Traceback" not in message
    assert elapsed < 15.0, f"the bad FMU took {elapsed:.1f} s to fail the run"
    print(f"bad FMU over zenoh failed the run in {elapsed:.2f} s")
    assert not log.exists() and not list(tmp_path.rglob("*.mcap"))
    assert agent_processes_of(os.getpid()) == []  # every agent process is ended
    # The agents' folder (scenario file, agent logs) goes with the run. (The healthy agents are
    # killed on the way out, so an FMU one of them had unpacked may be left in TMPDIR.)
    assert not [entry for entry in scratch_tmpdir.iterdir() if not entry.name.startswith("cosim-fmu-")]
