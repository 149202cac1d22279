"""A toy Zenoh run spread over three network namespaces behaves exactly as in-process.

The orchestrator is on one host, the agents on two others: every message crosses a real
(virtual) link between network stacks, as between machines.
"""

from __future__ import annotations

import json
import subprocess

import pytest

from netns import TEST_SUBNET, namespaces, netns_lab, require_netns
from zenoh_toy_agent import Consensus, run_in_process, step_in_process, toy_argv

pytestmark = pytest.mark.netns

FOUR = Consensus(
    x0={"v1": 1.0, "v2": -2.0, "v3": 0.5, "v4": 3.25},
    edges=(("v1", "v2"), ("v2", "v1"), ("v2", "v3"), ("v3", "v2"), ("v3", "v4"), ("v4", "v3"), ("v4", "v1")),
)
ORCHESTRATOR_PORT = 7447
TICKS = 40


@pytest.fixture(scope="module", autouse=True)
def require_namespaces():
    require_netns()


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
