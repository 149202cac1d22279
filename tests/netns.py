"""Test hosts as Linux network namespaces on one private bridge, removed whatever happens.

Each host namespace gets a veth link to a bridge that lives in a hub namespace of its own, and
an address in TEST_SUBNET. Nothing is added to the machine's own namespace: the subnet exists
only between the namespaces a lab creates, so traffic to it never leaves them. Names carry the
pid and a sequence number, so labs of concurrent test processes never collide. A lab's links
can be rate-limited with `tc` (a tbf qdisc on each end), which goes with the namespaces.
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import json
import os
import shutil
import subprocess
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import pytest

TEST_SUBNET = "10.213.7"  # a /24 that exists only inside the namespaces a lab creates
_labs = itertools.count()


def _ip(*args: str) -> None:
    result = subprocess.run(["ip", *args], check=False, capture_output=True, text=True, timeout=10)
    if result.returncode != 0:
        raise RuntimeError(f"`ip {' '.join(args)}` failed: {result.stderr.strip()}")


def _tc(namespace: str, *args: str) -> str:
    result = subprocess.run(["tc", "-n", namespace, *args], check=False, capture_output=True, text=True, timeout=10)
    if result.returncode != 0:
        raise RuntimeError(f"`tc -n {namespace} {' '.join(args)}` failed: {result.stderr.strip()}")
    return result.stdout


def _delete_namespace(name: str) -> None:
    subprocess.run(["ip", "netns", "del", name], check=False, capture_output=True, timeout=10)


def namespaces() -> set[str]:
    listing = subprocess.run(["ip", "netns", "list"], check=False, capture_output=True, text=True, timeout=10).stdout
    return {line.split()[0] for line in listing.splitlines() if line.strip()}


@functools.cache
def netns_probe() -> str | None:
    """Why namespace labs cannot be built here, or None when they can (tried for real, once)."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "the `ip` command (iproute2) is not installed"
    first, second = f"cosim-probe-{os.getpid()}-a", f"cosim-probe-{os.getpid()}-b"
    try:
        _ip("netns", "add", first)
        _ip("netns", "add", second)
        _ip("link", "add", "eth0", "netns", first, "type", "veth", "peer", "name", "p0", "netns", second)
        _ip("-n", second, "link", "add", "br0", "type", "bridge")
    except (RuntimeError, OSError, subprocess.TimeoutExpired) as error:
        return f"cannot create network namespaces with veth links and a bridge here: {error}"
    finally:
        _delete_namespace(first)
        _delete_namespace(second)
    return None


def _tbf(rate: str, burst: str, latency: str) -> list[str]:
    return ["tbf", "rate", rate, "burst", burst, "latency", latency]


@functools.cache
def tc_probe() -> str | None:
    """Why a lab's links cannot be rate-limited here, or None when they can (tried for real, once)."""
    if (reason := netns_probe()) is not None:
        return reason
    if shutil.which("tc") is None:
        return "the `tc` command (iproute2) is not installed"
    probe = f"cosim-probe-{os.getpid()}-tc"
    try:
        _ip("netns", "add", probe)
        _ip("-n", probe, "link", "add", "name", "va", "type", "veth", "peer", "name", "vb")
        _tc(probe, "qdisc", "add", "dev", "va", "root", *_tbf("1mbit", "4kb", "50ms"))
    except (RuntimeError, OSError, subprocess.TimeoutExpired) as error:
        return f"cannot put a tbf qdisc on a veth link here: {error}"
    finally:
        _delete_namespace(probe)
    return None


def _require(reason: str | None) -> None:
    """Skip, saying why, where the lab cannot be built; but fail in CI, which runs as root."""
    if reason is None:
        return
    if os.environ.get("CI") and os.geteuid() == 0:
        pytest.fail(f"CI runs as root, so the namespace tests must run: {reason}")
    pytest.skip(reason)


def require_netns() -> None:
    """Skip where namespaces cannot be made, saying why (fail in CI as root)."""
    _require(netns_probe())


def require_tc() -> None:
    """As require_netns, and the links can be rate-limited."""
    _require(tc_probe())


def run_in_netns(ns: str, argv: Sequence[str], **popen_kwargs) -> subprocess.Popen:
    """Start `argv` inside namespace `ns` (`ip netns exec` execs it, so the pid is the program's)."""
    return subprocess.Popen(["ip", "netns", "exec", ns, *argv], **popen_kwargs)


@dataclass(frozen=True)
class Host:
    namespace: str
    address: str
    port: str  # the other end of its veth link, on the hub's bridge

    def endpoint(self, port: int) -> str:
        return f"tcp/{self.address}:{port}"


@dataclass
class NetnsLab:
    hub: str
    hosts: list[Host]
    processes: list[subprocess.Popen] = field(default_factory=list)

    def run(self, host: Host, argv: Sequence[str], **popen_kwargs) -> subprocess.Popen:
        """Start a process on `host`; the lab ends it on exit if it is still running."""
        process = run_in_netns(host.namespace, argv, **popen_kwargs)
        self.processes.append(process)
        return process

    def limit_rate(self, host: Host, rate: str, burst: str, latency: str) -> None:
        """A token bucket (`tc ... tbf rate R burst B latency L`) on both ends of `host`'s link,
        so both what it sends and what it is sent are held to `rate`: a slow real link."""
        _tc(host.namespace, "qdisc", "add", "dev", "eth0", "root", *_tbf(rate, burst, latency))
        _tc(self.hub, "qdisc", "add", "dev", host.port, "root", *_tbf(rate, burst, latency))

    def link_counters(self, host: Host) -> dict[str, dict[str, int]]:
        """The root qdisc counters of `host`'s link per direction, "out" from the host and "in" to
        it: bytes, packets, drops, and overlimits (packets a tbf held back: it really limited)."""
        ends = {"out": (host.namespace, "eth0"), "in": (self.hub, host.port)}
        counters = {}
        for direction, (namespace, device) in ends.items():
            (root,) = [qdisc for qdisc in json.loads(_tc(namespace, "-s", "-j", "qdisc", "show", "dev", device)) if qdisc.get("root")]
            counters[direction] = {name: root[name] for name in ("bytes", "packets", "drops", "overlimits")}
        return counters

    def _end_processes(self) -> None:
        for process in self.processes:
            if process.poll() is None:
                process.kill()
        for process in self.processes:
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.communicate(timeout=10)


@contextmanager
def netns_lab(host_count: int) -> Iterator[NetnsLab]:
    """`host_count` namespaces on one bridge at TEST_SUBNET.1, .2, ...; all of it gone on exit."""
    if not 1 <= host_count <= 200:
        raise ValueError(f"a lab has 1 to 200 hosts, not {host_count}")
    stem = f"cosim-{os.getpid()}-{next(_labs)}"
    created: list[str] = []
    lab = NetnsLab(hub=f"{stem}-hub", hosts=[])
    try:
        _ip("netns", "add", lab.hub)
        created.append(lab.hub)
        _ip("-n", lab.hub, "link", "add", "br0", "type", "bridge")
        _ip("-n", lab.hub, "link", "set", "br0", "up")
        for index in range(host_count):
            host = Host(namespace=f"{stem}-h{index}", address=f"{TEST_SUBNET}.{index + 1}", port=f"p{index}")
            _ip("netns", "add", host.namespace)
            created.append(host.namespace)
            _ip("link", "add", "eth0", "netns", host.namespace, "type", "veth", "peer", "name", host.port, "netns", lab.hub)
            _ip("-n", lab.hub, "link", "set", host.port, "master", "br0")
            _ip("-n", lab.hub, "link", "set", host.port, "up")
            _ip("-n", host.namespace, "addr", "add", f"{host.address}/24", "dev", "eth0")
            _ip("-n", host.namespace, "link", "set", "eth0", "up")
            _ip("-n", host.namespace, "link", "set", "lo", "up")
            lab.hosts.append(host)
        yield lab
    finally:
        lab._end_processes()
        for name in reversed(created):
            _delete_namespace(name)
