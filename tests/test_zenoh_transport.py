"""The lockstep protocol over Zenoh with real agent processes on loopback.

Each run's orchestrator runs in this process (a `ZenohOrchestrator` clocked by `drive`, as
`cosim.run` does it); agents are `zenoh_toy_agent.py` processes. Every wait is bounded, every
process is ended by the `processes` fixture, every session has multicast scouting off and
uses loopback endpoints only.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from cosim.errors import RunFault
from cosim.local_agents import free_loopback_ports
from cosim.transport import frames
from cosim.transport.keys import RunKeys
from cosim.transport.lockstep import drive
from cosim.transport.protocol import (
    AgentStatus,
    Event,
    EventKind,
    Mailbox,
    Offer,
    Phase,
    StepAgent,
    TickInbox,
    blame_silent,
)
from cosim.transport.zenoh_agent import run_agent
from cosim.transport.zenoh_orchestrator import ZenohOrchestrator
from cosim.transport.zenoh_session import ZenohSettings, build_config, open_session

from zenoh_toy_agent import (
    Consensus,
    OutOfOrder,
    Processes,
    decode_record,
    lockstep_calls,
    orchestrate_zenoh,
    read_line,
    read_trace,
    run_in_process,
    step_in_process,
    toy_argv,
    wait_exit,
)

FOUR = Consensus(
    x0={"v1": 1.0, "v2": -2.0, "v3": 0.5, "v4": 3.25},
    edges=(("v1", "v2"), ("v2", "v1"), ("v2", "v3"), ("v3", "v2"), ("v3", "v4"), ("v4", "v3"), ("v4", "v1")),
)
LINE = Consensus(
    x0={"v1": 0.0, "v2": 1.0, "v3": 5.0},
    edges=(("v1", "v2"), ("v2", "v1"), ("v2", "v3"), ("v3", "v2")),
)


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


@pytest.fixture
def processes():
    started = Processes()
    try:
        yield started
    finally:
        started.end_all()


def start_agents(processes: Processes, consensus: Consensus, run_id: str, *, mode: str, router_port: int,
                 traces: Path | None = None, **extra_args: str) -> dict[str, object]:
    """One agent process per vessel; peers also listen on a port of their own for the mesh.
    With `traces`, each agent writes the calls it got to `traces / <vessel>.json` as it ends."""
    own_ports = free_loopback_ports(len(consensus.vessels))
    extra = [item for name, value in extra_args.items() for item in (f"--{name.replace('_', '-')}", value)]
    agents = {}
    for vessel, port in zip(consensus.vessels, own_ports):
        listen = [endpoint(port)] if mode == "peer" else []
        trace = ["--trace", str(traces / f"{vessel}.json")] if traces is not None else []
        argv = toy_argv("agent", consensus, run_id, mode=mode, listen=listen, connect=[endpoint(router_port)],
                        extra=["--vessel", vessel, *trace, *extra])
        agents[vessel] = processes.start(argv)
    return agents


def orchestrate(consensus: Consensus, run_id: str, settings: ZenohSettings, ticks: int, **kwargs) -> list[list[bytes]]:
    history: list[list[bytes]] = []

    def on_records(tick: int, records: dict[str, bytes]) -> None:
        assert tick == len(history)
        assert list(records) == list(consensus.vessels)
        history.append(list(records.values()))

    orchestrate_zenoh(consensus.vessels, RunKeys("cosim", run_id), settings, ticks, on_records, **kwargs)
    return history


def laplacian_trajectory(consensus: Consensus, ticks: int) -> np.ndarray:
    """x_k for k = 0..ticks-1, x_{k+1} = (I - gain L) x_k with L the in-degree Laplacian: the
    same law, written as numpy does it."""
    index = {v: i for i, v in enumerate(consensus.vessels)}
    adjacency = np.zeros((len(index), len(index)))
    for source, target in consensus.edges:
        adjacency[index[target], index[source]] = 1.0
    laplacian = np.diag(adjacency.sum(axis=1)) - adjacency
    x = np.array([consensus.x0[v] for v in consensus.vessels])
    rows = []
    for _ in range(ticks):
        rows.append(x)
        x = x - consensus.gain * laplacian @ x
    return np.array(rows)


def assert_matches_references(consensus: Consensus, history: list[list[bytes]], ticks: int) -> None:
    assert len(history) == ticks
    assert history == step_in_process(consensus, ticks)  # bit-identical to a plain loop ...
    assert history == run_in_process(consensus, ticks)[0]  # ... and to the in-process transport
    decoded = np.array([[decode_record(r) for r in row] for row in history])  # (tick, vessel, [x, u])
    states, inputs = decoded[..., 0], decoded[..., 1]
    # Each tick starts from the state the last one's advance integrated, bit for bit.
    assert np.array_equal(states[1:], states[:-1] + inputs[:-1])
    np.testing.assert_allclose(states, laplacian_trajectory(consensus, ticks), rtol=0, atol=1e-12)


def assert_exited_with_fault(agents: dict, vessels, expected: str) -> None:
    for vessel in vessels:
        code, stderr = wait_exit(agents[vessel], timeout=10)
        assert code == 1, (vessel, code, stderr)
        assert expected in stderr, (vessel, stderr)


# ---- the per-tick inbox ----


def test_inbox_keeps_first_frame_drops_stale_and_holds_future_ticks():
    inbox = TickInbox(["v3", "v1"])
    assert inbox.offer("v1", 0, b"a") is Offer.KEPT
    assert inbox.offer("v1", 0, b"again") is Offer.DUPLICATE
    assert inbox.offer("v3", 1, b"early") is Offer.KEPT
    assert inbox.offer("v9", 0, b"x") is Offer.UNKNOWN_SENDER
    assert inbox.offer("v1", 40, b"x") is Offer.TOO_EARLY
    assert not inbox.is_complete(0) and inbox.missing(0) == ("v3",)
    assert inbox.offer("v3", 0, b"c") is Offer.KEPT
    assert list(inbox.take(0).items()) == [("v1", b"a"), ("v3", b"c")]
    assert inbox.offer("v1", 0, b"late") is Offer.STALE
    assert inbox.missing(1) == ("v1",)
    assert inbox.offer("v1", 1, b"b") is Offer.KEPT
    assert inbox.take(1) == {"v1": b"b", "v3": b"early"}


def test_inbox_refuses_incomplete_or_taken_ticks():
    inbox = TickInbox(["v1", "v2"])
    inbox.offer("v2", 0, b"x")
    with pytest.raises(ValueError, match=r"^tick 0 is incomplete: no frame yet from v1$"):
        inbox.take(0)
    inbox.offer("v1", 0, b"y")
    inbox.take(0)
    with pytest.raises(ValueError, match=r"^tick 0 was already taken \(next is 1\)$"):
        inbox.take(0)
    assert TickInbox([]).take(0) == {}


def test_blame_falls_on_the_stuck_agent_not_on_those_waiting_for_it():
    waiting_for_v2 = AgentStatus(6, Phase.MESSAGES, ("v2",))
    assert blame_silent(["v1", "v2", "v3"], {"v1": waiting_for_v2, "v3": waiting_for_v2}, 6) == ("v2",)
    stepping = AgentStatus(6, Phase.STEPPING)
    assert blame_silent(["v1", "v2", "v3"], {"v1": waiting_for_v2, "v2": stepping, "v3": waiting_for_v2}, 6) == ("v2",)
    # v1 waits for v3, which did send its record: v1's input was lost, so v1 is named.
    assert blame_silent(["v1"], {"v1": AgentStatus(6, Phase.MESSAGES, ("v3",))}, 6) == ("v1",)
    # Everyone waits for everyone: nobody can be singled out.
    cycle = {"v1": AgentStatus(6, Phase.MESSAGES, ("v2",)), "v2": AgentStatus(6, Phase.MESSAGES, ("v1",))}
    assert blame_silent(["v1", "v2"], cycle, 6) == ("v1", "v2")
    assert AgentStatus.from_bytes(waiting_for_v2.to_bytes()) == waiting_for_v2


def test_toy_agent_follows_the_step_agent_protocol():
    assert isinstance(LINE.agent("v2"), StepAgent)
    assert LINE.agent("v2").in_neighbours == ("v1", "v3")


def test_toy_agent_integrates_in_advance_and_refuses_calls_out_of_order():
    agent = PAIR.agent("v1")
    with pytest.raises(OutOfOrder, match=r"^v1: step 0 called where message 0 was due$"):
        agent.step(0, {"v2": PAIR.agent("v2").message(0)})
    sent = agent.message(0)
    record = agent.step(0, {"v2": PAIR.agent("v2").message(0)})
    assert decode_record(record) == (2.0, 0.1 * (-1.0 - 2.0))
    with pytest.raises(OutOfOrder, match=r"^v1: message 1 called where advance 0 was due$"):
        agent.message(1)  # unadvanced, it would send tick 0's state again
    agent.advance(0)
    assert agent.message(1) != sent and decode_record(agent.step(1, {"v2": sent}))[0] == 2.0 + 0.1 * (-1.0 - 2.0)
    assert agent.calls == [("message", 0), ("step", 0), ("advance", 0), ("message", 1), ("step", 1)]
    assert lockstep_calls(2) == agent.calls


# ---- configuration ----


def test_config_states_endpoints_and_disables_multicast():
    config = build_config(ZenohSettings(mode="peer", listen=["tcp/127.0.0.1:7001"], connect=["tcp/127.0.0.1:7000"]))
    assert config.get_json("mode") == '"peer"'
    assert config.get_json("listen/endpoints") == '["tcp/127.0.0.1:7001"]'
    assert config.get_json("connect/endpoints") == '["tcp/127.0.0.1:7000"]'
    assert config.get_json("scouting/multicast/enabled") == "false"
    assert config.get_json("scouting/gossip/enabled") == "true"
    client = build_config(ZenohSettings(mode="client", connect=["tcp/127.0.0.1:7000"]))
    assert client.get_json("scouting/gossip/enabled") == "false"
    assert client.get_json("listen/endpoints") == "[]"


def test_settings_reject_a_client_without_router_and_unknown_modes():
    with pytest.raises(ValueError, match=r"^a zenoh client needs a router endpoint in `connect`"):
        ZenohSettings(mode="client")
    with pytest.raises(ValueError, match=r"^zenoh mode 'mesh' is not one of peer, client, router$"):
        ZenohSettings(mode="mesh")


def test_a_taken_port_is_a_one_line_run_fault():
    settings = ZenohSettings(listen=[endpoint(free_loopback_ports(1)[0])])
    with open_session(settings), pytest.raises(RunFault) as fault, open_session(settings):
        pass
    message = str(fault.value)
    assert message.startswith(f"cannot open a zenoh peer session (listen {settings.listen}, connect []): ")
    assert "Address already in use" in message and ".rs:" not in message and "\n" not in message


# ---- start-up gating ----


def test_agent_without_orchestrator_times_out_naming_what_is_missing():
    settings = ZenohSettings(listen=[endpoint(free_loopback_ports(1)[0])])
    expected = r"^agent v1: start-up timed out after 0.5 s: no liveliness from v2, the orchestrator$"
    with pytest.raises(RunFault, match=expected):
        run_agent(LINE.agent("v1"), RunKeys("cosim", "lonely"), settings, start_timeout=0.5)


def test_orchestrator_without_agents_names_them_at_start_up():
    settings = ZenohSettings(listen=[endpoint(free_loopback_ports(1)[0])])
    with pytest.raises(RunFault, match=r"^agents v1, v2, v3 not ready within 0.5 s \(not alive: v1, v2, v3\)$"):
        orchestrate(LINE, "empty", settings, ticks=3, start_timeout=0.5)


# ---- whole runs ----


PAIR = Consensus(x0={"v1": 2.0, "v2": -1.0}, edges=(("v1", "v2"), ("v2", "v1")))


def run_pair_in_threads(ticks: int, on_records, *, agents_listen: bool = True, start_timeout: float = 10,
                        mailbox: Mailbox | None = None) -> tuple[dict[str, object], BaseException | None]:
    """Both agents on threads of this process (each with its own session), the orchestrator here."""
    port, *own_ports = free_loopback_ports(3)
    keys = RunKeys("cosim", "threads")
    outcomes: dict[str, object] = {}

    def agent(vessel: str) -> None:
        # A peer of the mesh listens too: gossip gives its address to its neighbours.
        listen = [endpoint(own_ports[PAIR.vessels.index(vessel)])] if agents_listen else []
        settings = ZenohSettings(listen=listen, connect=[endpoint(port)])
        try:
            outcomes[vessel] = run_agent(PAIR.agent(vessel), keys, settings, start_timeout=10, tick_timeout=10)
        except RunFault as fault:
            outcomes[vessel] = fault

    threads = [threading.Thread(target=agent, args=(v,)) for v in PAIR.vessels]
    for thread in threads:
        thread.start()
    error = None
    try:
        orchestrate_zenoh(PAIR.vessels, keys, ZenohSettings(listen=[endpoint(port)]), ticks, on_records,
                          start_timeout=start_timeout, mailbox=mailbox)
    except BaseException as raised:  # noqa: BLE001 - whatever it is, the test checks it
        error = raised
    for thread in threads:
        thread.join(timeout=15)
    assert not any(thread.is_alive() for thread in threads)
    return outcomes, error


def test_agents_report_ticks_stepped_and_records_come_in_vessel_order():
    seen = []
    outcomes, error = run_pair_in_threads(25, lambda tick, records: seen.append((tick, list(records))))
    assert error is None
    assert outcomes == {"v1": 25, "v2": 25}
    assert seen == [(tick, ["v1", "v2"]) for tick in range(25)]


def test_a_failing_log_stops_the_agents_with_its_reason():
    def on_records(tick: int, records: dict[str, bytes]) -> None:
        if tick == 3:
            raise OSError("disk full")

    outcomes, error = run_pair_in_threads(25, on_records)
    assert isinstance(error, OSError)
    for vessel in PAIR.vessels:
        # Tick 4 was already out when tick 3's log failed (logging overlaps the next tick, see
        # the test of `drive` below): an agent is stopped done with it and waiting for tick 5, or
        # still waiting for its neighbour's message of tick 4 when the stop overtakes it.
        assert str(outcomes[vessel]) in [
            f"agent {vessel}: run stopped by the orchestrator at tick {tick}: orchestrator failed: OSError('disk full')"
            for tick in (4, 5)
        ], str(outcomes[vessel])


class ScriptedTransport:
    """A Transport that only writes down what `drive` asks of it."""

    def __init__(self, log: list[tuple[str, int]]) -> None:
        self.log = log

    def start(self) -> None:
        self.log.append(("start", -1))

    def release(self, tick: int) -> None:
        self.log.append(("release", tick))

    def collect(self, tick: int) -> dict[str, bytes]:
        self.log.append(("collect", tick))
        return {"v1": bytes([tick])}


def test_drive_releases_the_next_tick_before_handing_the_records_on():
    log: list[tuple[str, int]] = []

    def on_records(tick: int, records: dict[str, bytes]) -> None:
        assert records == {"v1": bytes([tick])}
        log.append(("records", tick))
        if tick == 2:
            raise OSError("disk full")

    drive(ScriptedTransport(log), 2, on_records)
    assert log == [("release", 0), ("collect", 0), ("release", 1), ("records", 0), ("collect", 1), ("records", 1)]
    log.clear()
    with pytest.raises(OSError, match=r"^disk full$"):
        drive(ScriptedTransport(log), 10, on_records)
    assert log[-3:] == [("collect", 2), ("release", 3), ("records", 2)]  # tick 3 was out when 2's log failed
    log.clear()
    drive(ScriptedTransport(log), 0, on_records)
    assert log == []


def test_peers_that_cannot_reach_each_other_are_named_with_what_they_miss():
    outcomes, error = run_pair_in_threads(5, lambda tick, records: None, agents_listen=False, start_timeout=1.0)
    expected = "agents v1, v2 not ready within 1.0 s (v1 sees no liveliness of v2; v2 sees no liveliness of v1)"
    assert isinstance(error, RunFault) and str(error) == expected
    assert str(outcomes["v1"]) == f"agent v1: run stopped by the orchestrator at tick 0: {expected}"


def test_keys_and_settings_must_agree_on_the_prefix():
    with pytest.raises(ValueError, match=r"^run keys use prefix 'fleet' but the zenoh settings say 'cosim'$"):
        run_agent(PAIR.agent("v1"), RunKeys("fleet", "r"), ZenohSettings())


@pytest.mark.parametrize(
    ("consensus", "name", "agent_mode", "orchestrator_mode"),
    [(FOUR, "mesh", "peer", "peer"), (LINE, "star", "client", "router")],
    ids=["peer mesh", "router with clients"],
)
def test_every_topology_matches_in_process_bit_for_bit(processes, consensus, name, agent_mode, orchestrator_mode):
    (port,) = free_loopback_ports(1)
    agents = start_agents(processes, consensus, name, mode=agent_mode, router_port=port)
    history = orchestrate(consensus, name, ZenohSettings(mode=orchestrator_mode, listen=[endpoint(port)]), ticks=60)
    assert_matches_references(consensus, history, 60)
    for process in agents.values():
        assert wait_exit(process, timeout=10)[0] == 0


def test_every_transport_calls_each_agent_in_lockstep_order_with_the_same_records(processes, tmp_path):
    """message 0, step 0, advance 0, message 1, ... for every agent, in process and over Zenoh."""
    ticks = 30
    in_process, calls = run_in_process(FOUR, ticks)
    expected = lockstep_calls(ticks)
    assert expected[:7] == [("message", 0), ("step", 0), ("advance", 0), ("message", 1), ("step", 1),
                            ("advance", 1), ("message", 2)]
    assert expected[-1] == ("step", ticks - 1) and len(expected) == 3 * ticks - 1
    assert calls == dict.fromkeys(FOUR.vessels, expected)  # `drive` ends on the last step

    (port,) = free_loopback_ports(1)
    # Told the run's length (as `cosim agent` is), an agent over Zenoh gets exactly these calls.
    (tmp_path / "known").mkdir()
    (tmp_path / "unknown").mkdir()
    agents = start_agents(processes, FOUR, "order", mode="peer", router_port=port, traces=tmp_path / "known",
                          run_ticks=str(ticks))
    over_zenoh = orchestrate(FOUR, "order", ZenohSettings(listen=[endpoint(port)]), ticks=ticks)
    for vessel, process in agents.items():
        assert wait_exit(process, timeout=10) == (0, ""), vessel
    assert over_zenoh == in_process  # bit-identical records
    assert_matches_references(FOUR, over_zenoh, ticks)
    for vessel in FOUR.vessels:
        assert read_trace(tmp_path / "known" / f"{vessel}.json") == expected, vessel

    # Not told, it finishes tick ticks-1 (advance, message ticks) as soon as its record is out, and
    # may step tick `ticks` (computed ahead of its clock) before the stop arrives; nothing of that
    # reaches a record.
    (port,) = free_loopback_ports(1)
    agents = start_agents(processes, FOUR, "order2", mode="peer", router_port=port, traces=tmp_path / "unknown")
    assert orchestrate(FOUR, "order2", ZenohSettings(listen=[endpoint(port)]), ticks=ticks) == in_process
    for vessel, process in agents.items():
        assert wait_exit(process, timeout=10) == (0, ""), vessel
    for vessel in FOUR.vessels:
        trace = read_trace(tmp_path / "unknown" / f"{vessel}.json")
        assert trace[:len(expected)] == expected, vessel
        assert trace[len(expected):] in (
            [("advance", ticks - 1), ("message", ticks)],
            [("advance", ticks - 1), ("message", ticks), ("step", ticks)],
        ), (vessel, trace[len(expected):])


def test_concurrent_runs_on_one_router_never_mix(processes):
    """Same vessel ids, different states and graphs, one shared router: only run ids keep them apart."""
    other = Consensus(x0={"v1": 10.0, "v2": -4.0, "v3": 7.5}, edges=(("v1", "v2"), ("v2", "v3"), ("v3", "v1")))
    (port,) = free_loopback_ports(1)
    client = ZenohSettings(mode="client", connect=[endpoint(port)])
    results: dict[str, object] = {}

    def run(name: str, consensus: Consensus) -> None:
        try:
            results[name] = orchestrate(consensus, name, client, ticks=60)
        except Exception as error:  # noqa: BLE001 - reported by the assertion below
            results[name] = error

    with open_session(ZenohSettings(mode="router", listen=[endpoint(port)])):
        agents = [*start_agents(processes, LINE, "run-a", mode="client", router_port=port).values(),
                  *start_agents(processes, other, "run-b", mode="client", router_port=port).values()]
        threads = [threading.Thread(target=run, args=(name, consensus))
                   for name, consensus in (("run-a", LINE), ("run-b", other))]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=60)
        assert not any(thread.is_alive() for thread in threads)
        for process in agents:
            assert wait_exit(process, timeout=10)[0] == 0
    assert_matches_references(LINE, results["run-a"], 60)
    assert_matches_references(other, results["run-b"], 60)


# ---- faults ----


def test_killed_agent_is_named_at_once_and_the_others_exit(processes):
    (port,) = free_loopback_ports(1)
    agents = start_agents(processes, LINE, "kill", mode="peer", router_port=port)
    killed_at: list[float] = []

    def on_tick(tick: int, records: dict[str, bytes]) -> None:
        if tick == 5:
            agents["v2"].send_signal(signal.SIGKILL)
            killed_at.append(time.monotonic())

    # Tick 6 was out when v2 was killed: its record of 6 may have left before it died, not that of 7.
    with pytest.raises(RunFault, match=r"^agent v2 died at tick (6|7) \(liveliness lost\)$"):
        orchestrate_zenoh(LINE.vessels, RunKeys("cosim", "kill"), ZenohSettings(listen=[endpoint(port)]), 5000,
                          on_tick)
    assert time.monotonic() - killed_at[0] < 3.0
    assert wait_exit(agents["v2"], timeout=5)[0] == -signal.SIGKILL
    assert_exited_with_fault(agents, ["v1", "v3"], "run stopped by the orchestrator at tick")


def test_an_exited_agent_fails_start_up_at_once_in_its_own_words():
    """What `local_agents` posts when an agent process ends: no waiting for the start-up timeout."""
    mailbox = Mailbox()
    words = "agent v2 exited with 2: cosim: error: /fmus/bad.fmu: cannot load its binary: invalid ELF header"
    settings = ZenohSettings(listen=[endpoint(free_loopback_ports(1)[0])])
    began = time.monotonic()
    with pytest.raises(RunFault) as fault, ZenohOrchestrator(
        LINE.vessels, RunKeys("cosim", "exited"), settings, start_timeout=30, mailbox=mailbox
    ) as orchestrator:
        mailbox.post(Event(EventKind.EXITED, "v2", words.encode()))
        orchestrator.start()
    assert str(fault.value) == words
    assert time.monotonic() - began < 5.0


def test_an_exited_agent_fails_the_tick_at_once_and_the_others_are_stopped_with_its_words():
    mailbox = Mailbox()
    words = "agent v2 exited with 1: boom"

    def on_records(tick: int, records: dict[str, bytes]) -> None:
        if tick == 3:
            mailbox.post(Event(EventKind.EXITED, "v2", words.encode()))

    began = time.monotonic()
    outcomes, error = run_pair_in_threads(5000, on_records, mailbox=mailbox)
    assert time.monotonic() - began < 10.0
    # Tick 4 was out when the news came; its records may already have been in.
    assert isinstance(error, RunFault)
    tick = {f"{words} (at tick {k})": k for k in (4, 5)}.get(str(error))
    assert tick is not None, str(error)
    for vessel in PAIR.vessels:
        # Each agent is stopped still on the failed tick, or done with it and waiting for the next.
        assert isinstance(outcomes[vessel], RunFault)
        assert str(outcomes[vessel]) in [
            f"agent {vessel}: run stopped by the orchestrator at tick {at}: {error}" for at in (tick, tick + 1)
        ], str(outcomes[vessel])


def test_the_orchestrator_is_a_transport_only_inside_its_block():
    settings = ZenohSettings(listen=[endpoint(free_loopback_ports(1)[0])])
    orchestrator = ZenohOrchestrator(LINE.vessels, RunKeys("cosim", "outside"), settings)
    with pytest.raises(RuntimeError, match=r"^the orchestrator is used outside its `with` block$"):
        orchestrator.start()
    with pytest.raises(ValueError, match=r"^vessel ids must be unique and at least one: \['v1', 'v1'\]$"):
        ZenohOrchestrator(["v1", "v1"], RunKeys("cosim", "twice"), settings)


def test_stopped_agent_is_named_as_silent_after_the_deadline(processes):
    (port,) = free_loopback_ports(1)
    agents = start_agents(processes, LINE, "pause", mode="peer", router_port=port)
    paused_at: list[float] = []

    def on_tick(tick: int, records: dict[str, bytes]) -> None:
        if tick == 5:
            os.kill(agents["v2"].pid, signal.SIGSTOP)
            paused_at.append(time.monotonic())

    try:
        with pytest.raises(RunFault, match=r"^agent v2 sent no record for tick (6|7) within 2.0 s$"):
            orchestrate_zenoh(LINE.vessels, RunKeys("cosim", "pause"), ZenohSettings(listen=[endpoint(port)]),
                              5000, on_tick, deadline=2.0)
        assert 2.0 <= time.monotonic() - paused_at[0] < 6.0
        assert_exited_with_fault(agents, ["v1", "v3"], "sent no record for tick")
    finally:
        agents["v2"].send_signal(signal.SIGCONT)
        agents["v2"].kill()


def test_agents_exit_when_the_orchestrator_is_killed(processes):
    (port,) = free_loopback_ports(1)
    agents = start_agents(processes, LINE, "headless", mode="peer", router_port=port)
    orchestrator = processes.start(
        toy_argv("orchestrator", LINE, "headless", mode="peer", listen=[endpoint(port)],
                 extra=["--ticks", "100000", "--announce-tick", "20", "--out", os.devnull]),
        stdout=subprocess.PIPE,
    )
    assert read_line(orchestrator, timeout=20) == "tick 20\n"
    orchestrator.kill()
    killed_at = time.monotonic()
    assert_exited_with_fault(agents, LINE.vessels, "orchestrator lost at tick")
    assert time.monotonic() - killed_at < 5.0


def intruder_on_edge(processes, run_id: str, claim_v1: bool) -> tuple[str, str, list[list[bytes]], dict]:
    """LINE over a peer mesh, a foreign session on the orchestrator's endpoint replaying frames of
    ticks already stepped on v2's in-edge from v1 (with no id, or claiming v1's session).
    Returns (the run's fault, the intruder's session id, the records taken, the agents)."""
    (port,) = free_loopback_ports(1)
    agents = start_agents(processes, LINE, run_id, mode="peer", router_port=port)
    settings = ZenohSettings(listen=[endpoint(port)])
    keys = RunKeys("cosim", run_id)
    history: list[list[bytes]] = []
    with open_session(ZenohSettings(connect=[endpoint(port)])) as intruder:
        v1_tokens: list[str] = []
        watch = intruder.liveliness().declare_subscriber(
            keys.agent_alive_any("v1"), lambda sample: v1_tokens.append(str(sample.key_expr)), history=True
        )
        junk = intruder.declare_publisher(keys.edge("v1", "v2"), congestion_control=zenoh.CongestionControl.BLOCK)

        def on_records(tick: int, records: dict[str, bytes]) -> None:
            history.append(list(records.values()))
            if claim_v1 and not v1_tokens:
                return  # not yet told which session v1 is
            claimed = v1_tokens[0].rsplit("/", 1)[1].encode() if claim_v1 else None
            junk.put(frames.pack(tick, b"\xff" * 8), attachment=claimed)  # v2 has stepped this tick: stale on arrival

        with pytest.raises(RunFault) as fault:
            orchestrate_zenoh(LINE.vessels, keys, settings, 5000, on_records)
        watch.undeclare()
        intruder_id = str(intruder.zid())
    return str(fault.value), intruder_id, history, agents


def test_a_foreign_writer_on_an_edge_is_named_and_never_used(processes):
    """Frames from another session than the sender's, even of ticks already stepped: the run
    stops, naming the key and the intruder's session; every record taken is exact."""
    message, intruder, history, agents = intruder_on_edge(processes, "replay", claim_v1=False)
    assert re.fullmatch(
        r"agent v2: intruder on cosim/replay/edge/v1/v2: a frame for tick \d+ from a session that gives no id, "
        rf"but agent v1 is session [0-9a-f]+; connected to the orchestrator and no agent: session {intruder}",
        message,
    ), message
    assert history and history == step_in_process(LINE, len(history))
    for vessel, process in agents.items():
        assert wait_exit(process, timeout=10)[0] == 1, vessel


def test_a_replay_claiming_the_senders_session_is_a_second_frame_for_its_tick(processes):
    message, intruder, history, _ = intruder_on_edge(processes, "replay-as-v1", claim_v1=True)
    assert re.fullmatch(
        r"agent v2: intruder on cosim/replay-as-v1/edge/v1/v2: a second frame for tick \d+, from session [0-9a-f]+ "
        rf"\(agent v1's own id: a replay or a forgery\); connected to the orchestrator and no agent: session {intruder}",
        message,
    ), message
    assert history and history == step_in_process(LINE, len(history))
