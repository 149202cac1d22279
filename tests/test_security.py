"""Secure distributed runs: the run's keys, mutual TLS, per-edge access control, and intruders
named by the protocol.

The attacks are real processes on loopback: `cosim orchestrate` and three `cosim agent` of the
paper's scenario (20 s, 201 ticks), and a rogue session (`zenoh_rogue.py`) that connects to the
orchestrator's endpoint, listens to the clock and forges frames for the coming ticks. Every
process is ended by the test (the `processes` fixture), every wait is bounded, nothing but
127.0.0.1 is dialled, multicast scouting is off everywhere.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import re
import shutil
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID

from cosim.config.loading import load_scenario
from cosim.errors import ConfigError
from cosim.keys_cli import DEFAULT_DAYS as CLI_DEFAULT_DAYS
from cosim.local_agents import free_loopback_ports, zenoh_settings
from cosim.log.reader import RunLog, load_run
from cosim.run import run_scenario
from cosim.security.access_control import access_control
from cosim.security.certificates import (
    DEFAULT_DAYS,
    ORCHESTRATOR,
    CertificateError,
    KeyFolder,
    certificate_hosts,
    common_name_of,
    names_host,
)
from cosim.transport.keys import RunKeys
from cosim.transport.sources import Intrusion, Sessions, second_frame
from cosim.transport.zenoh_session import ZenohSettings, build_config, endpoint_host, is_loopback

from conftest import PAPER_SCENARIO
from zenoh_toy_agent import Processes

ROGUE = Path(__file__).resolve().parent / "zenoh_rogue.py"
SHORT = ["--set", "time.duration=20"]
TICKS = 201
VESSELS = ("v1", "v2", "v3")
PAPER_EDGES = (("v1", "v2"), ("v2", "v1"), ("v2", "v3"), ("v3", "v2"))


def cosim(*args: str) -> list[str]:
    return [sys.executable, "-m", "cosim", *args]


@pytest.fixture
def processes():
    started = Processes()
    try:
        yield started
    finally:
        started.end_all()


@pytest.fixture(scope="module")
def keys(tmp_path_factory: pytest.TempPathFactory) -> KeyFolder:
    """One run's keys, made by the command line as a user would."""
    folder = tmp_path_factory.mktemp("run") / "keys"
    made = subprocess.run(cosim("keys", "init", str(folder), str(PAPER_SCENARIO)), capture_output=True, text=True,
                          timeout=60)
    assert made.returncode == 0, made.stderr
    assert "PRIVATE KEY" not in made.stdout + made.stderr  # keys are written, never shown
    return KeyFolder(folder)


@pytest.fixture(scope="module")
def short_reference(tmp_path_factory: pytest.TempPathFactory) -> RunLog:
    """The paper's scenario for 20 s, in process: what every attacked run must reproduce."""
    path = tmp_path_factory.mktemp("reference") / "in-process.mcap"
    run_scenario(load_scenario(PAPER_SCENARIO, ["time.duration=20"]), log_path=path, figures=False)
    return load_run(path)


def assert_same_records(run: RunLog, reference: RunLog, steps: int | None = None) -> None:
    k = len(reference.t) if steps is None else steps
    assert len(run.t) >= k
    assert np.array_equal(run.t[:k], reference.t[:k])
    for vessel, fields in reference.vessels.items():
        for name, values in fields.items():
            assert np.array_equal(run.vessels[vessel][name][:k], values[:k]), (vessel, name)
    for name, values in reference.fleet.items():
        assert np.array_equal(run.fleet[name][:k], values[:k]), name
    for edge, fields in reference.edges.items():
        for name, values in fields.items():
            assert np.array_equal(run.edges[edge][name][:k], values[:k]), (edge, name)


# ---- keys and certificates ----


def test_keys_init_makes_a_ca_and_one_owner_only_key_per_participant(keys: KeyFolder) -> None:
    folder = keys.folder
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    names = [ORCHESTRATOR, *VESSELS]
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        ["ca.crt", "ca.key", *(f"{n}.crt" for n in names), *(f"{n}.key" for n in names)]
    )
    for key in folder.glob("*.key"):
        assert stat.S_IMODE(key.stat().st_mode) == 0o600, key
    ca = x509.load_pem_x509_certificate((folder / "ca.crt").read_bytes())
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for name in names:
        certificate = x509.load_pem_x509_certificate(keys.certificate_path(name).read_bytes())
        assert common_name_of(certificate) == name
        certificate.verify_directly_issued_by(ca)
        life = certificate.not_valid_after_utc - certificate.not_valid_before_utc
        assert dt.timedelta(days=DEFAULT_DAYS) <= life <= dt.timedelta(days=DEFAULT_DAYS, minutes=10)
        usages = list(certificate.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value)
        if name == ORCHESTRATOR:
            # rustls checks the name dialled against the server certificate's SubjectAltName
            assert certificate_hosts(certificate) == ["localhost", "127.0.0.1", "::1"]
            assert usages == [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
        else:
            assert certificate_hosts(certificate) == []  # a vessel's key cannot pose as the orchestrator
            assert usages == [ExtendedKeyUsageOID.CLIENT_AUTH]
        assert keys.identity(name).certificate == keys.certificate_path(name)
    assert CLI_DEFAULT_DAYS == DEFAULT_DAYS


def test_keys_are_never_overwritten_and_add_issues_from_the_same_ca(tmp_path: Path) -> None:
    folder = KeyFolder(tmp_path / "k")
    folder.init("t", ["v1"], hosts=["10.0.0.1", "fleet.example"])
    assert certificate_hosts(x509.load_pem_x509_certificate(folder.certificate_path(ORCHESTRATOR).read_bytes())) == [
        "localhost", "fleet.example", "127.0.0.1", "::1", "10.0.0.1",
    ]
    with pytest.raises(CertificateError, match=r"already holds a run CA; `cosim keys add`"):
        folder.init("t", ["v1"])
    with pytest.raises(CertificateError, match=r"v1\.crt: already there; --replace issues a new one$"):
        folder.add("v1")
    old = folder.certificate_path("v1").read_bytes()
    folder.add("v1", replace=True)
    assert folder.certificate_path("v1").read_bytes() != old
    folder.add("v4")
    assert folder.identity("v4").name == "v4"
    assert stat.S_IMODE(folder.key_path("v4").stat().st_mode) == 0o600
    with pytest.raises(CertificateError, match=r"^participant name 'a/b': expected letters"):
        folder.add("a/b")
    with pytest.raises(CertificateError, match=r"^participant name 'ca' is the run CA's own"):
        folder.add("ca")
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(CertificateError, match=r"busy: is not empty; a run's keys go into a folder of their own$"):
        KeyFolder(tmp_path / "busy").init("t", ["v1"])
    with pytest.raises(CertificateError, match=r"^a vessel is called 'orchestrator'"):
        KeyFolder(tmp_path / "named").init("t", ["v1", "orchestrator"])
    assert not (tmp_path / "named").exists()


def test_keys_export_copies_what_one_machine_needs_and_never_the_ca_key(keys: KeyFolder, tmp_path: Path) -> None:
    out = tmp_path / "v2-machine"
    done = subprocess.run(cosim("keys", "export", str(keys.folder), "v2", str(out)), capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["ca.crt", "orchestrator.crt", "v2.crt", "v2.key"]
    assert stat.S_IMODE((out / "v2.key").stat().st_mode) == 0o600
    assert KeyFolder(out).identity("v2").name == "v2"


@pytest.fixture
def broken(keys: KeyFolder, tmp_path: Path) -> KeyFolder:
    """A copy of the run's keys to break."""
    copy = tmp_path / "broken"
    shutil.copytree(keys.folder, copy)
    return KeyFolder(copy)


def test_an_expired_certificate_is_refused_in_one_line(broken: KeyFolder) -> None:
    three_days_ago = dt.datetime.now(dt.UTC) - dt.timedelta(days=3)
    broken.add("v2", days=1, replace=True, now=three_days_ago)
    with pytest.raises(CertificateError) as error:
        broken.identity("v2")
    assert re.fullmatch(
        rf"{re.escape(str(broken.certificate_path('v2')))}: the certificate of v2 expired on \S+ \S+ UTC; "
        rf"`cosim keys add {re.escape(str(broken.folder))} v2 --replace` issues a new one",
        str(error.value),
    )
    later = dt.datetime.now(dt.UTC) + dt.timedelta(days=2)
    broken.add("v3", replace=True, now=later)
    with pytest.raises(CertificateError, match=r"v3\.crt: the certificate of v3 is not valid before .* clock right\?\)$"):
        broken.identity("v3")


def test_a_certificate_of_another_ca_a_wrong_name_or_key_and_an_open_key_are_refused(broken: KeyFolder,
                                                                                    tmp_path: Path) -> None:
    other = KeyFolder(tmp_path / "other")
    other.init("other", ["v1"])
    shutil.copyfile(other.certificate_path("v1"), broken.certificate_path("v1"))
    with pytest.raises(CertificateError, match=r"v1\.crt: was not issued by this run's CA \(.*/broken/ca\.crt\)$"):
        broken.identity("v1")
    shutil.copyfile(broken.certificate_path("v3"), broken.certificate_path("v2"))
    with pytest.raises(CertificateError, match=r"v2\.crt: is the certificate of 'v3', not of 'v2'$"):
        broken.identity("v2")
    shutil.copyfile(broken.key_path(ORCHESTRATOR), broken.key_path("v3"))
    with pytest.raises(CertificateError, match=r"v3\.key: is not the key of .*v3\.crt$"):
        broken.identity("v3")
    broken.key_path(ORCHESTRATOR).chmod(0o644)
    with pytest.raises(CertificateError, match=r"orchestrator\.key: can be read by others \(mode 0644\); `chmod 600 "):
        broken.identity(ORCHESTRATOR)
    with pytest.raises(CertificateError, match=r"v9\.crt: no such certificate; `cosim keys add .* v9` issues it$"):
        broken.identity("v9")


def test_the_agent_verb_refuses_bad_keys_in_one_line_before_connecting(broken: KeyFolder) -> None:
    """An expired certificate, one of another CA, one of another name: `cosim agent` says so, at once."""
    broken.add("v1", days=1, replace=True, now=dt.datetime.now(dt.UTC) - dt.timedelta(days=3))
    shutil.copyfile(broken.certificate_path("v3"), broken.certificate_path("v2"))
    for vessel, expected in (("v1", "the certificate of v1 expired on"), ("v2", "is the certificate of 'v3', not of 'v2'")):
        began = time.monotonic()
        agent = subprocess.run(
            cosim("agent", str(PAPER_SCENARIO), "--vessel", vessel, "--run-id", "bad", "--keys", str(broken.folder),
                  "--connect", "tls/127.0.0.1:9"),
            capture_output=True, text=True, timeout=60,
        )
        assert agent.returncode == 2, agent.stderr
        lines = agent.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("cosim: error: ") and expected in lines[0], agent.stderr
        assert time.monotonic() - began < 20


def test_an_address_the_orchestrators_certificate_does_not_name_is_refused(keys: KeyFolder) -> None:
    agent = subprocess.run(
        cosim("agent", str(PAPER_SCENARIO), "--vessel", "v1", "--run-id", "x", "--keys", str(keys.folder),
              "--connect", "tls/10.213.7.9:7447"),
        capture_output=True, text=True, timeout=60,
    )
    assert agent.returncode == 2
    assert agent.stderr.strip() == (
        f"cosim: error: connect tls/10.213.7.9:7447: the orchestrator's certificate {keys.folder}/orchestrator.crt "
        f"names localhost, 127.0.0.1, ::1, not 10.213.7.9; issue one that does with "
        f"`cosim keys add {keys.folder} orchestrator --host 10.213.7.9 --replace`"
    )
    assert names_host(["localhost", "::1"], "[::1]") and not names_host(["localhost"], "127.0.0.1")


# ---- settings: TLS makes a star, plain sessions stay on loopback ----


def test_tls_settings_make_a_star_of_tls_links_only(keys: KeyFolder) -> None:
    orchestrator = keys.identity(ORCHESTRATOR)
    with pytest.raises(ValueError, match=r"^a run with TLS is a star: the orchestrator is a router"):
        ZenohSettings(mode="peer", listen=["tls/127.0.0.1:7447"], tls=orchestrator)
    with pytest.raises(ValueError, match=r"^with TLS every endpoint is tls/: tcp/127.0.0.1:7447 \(e\.g\. tls/127"):
        ZenohSettings(mode="router", listen=["tcp/127.0.0.1:7447"], tls=orchestrator)
    with pytest.raises(ValueError, match=r"^a client of a run with TLS listens on nothing"):
        ZenohSettings(mode="client", listen=["tls/127.0.0.1:7448"], connect=["tls/127.0.0.1:7447"], tls=orchestrator)
    config = build_config(ZenohSettings(mode="router", listen=["tls/0.0.0.0:7447"], tls=orchestrator))
    assert config.get_json("transport/link/protocols") == '["tls"]'
    tls = json.loads(config.get_json("transport/link/tls"))
    assert tls["enable_mtls"] is True and tls["verify_name_on_connect"] is True
    assert tls["root_ca_certificate"] == str(keys.ca_path)
    assert tls["listen_certificate"] == str(keys.certificate_path(ORCHESTRATOR))
    assert config.get_json("scouting/gossip/enabled") == "false"
    assert config.get_json("scouting/multicast/enabled") == "false"
    scenario = load_scenario(PAPER_SCENARIO)
    agent = zenoh_settings(scenario, connect=["tls/127.0.0.1:7447"], tls=keys.identity("v1"))
    assert agent.mode == "client" and agent.secure
    assert zenoh_settings(scenario, listen=["tls/127.0.0.1:7447"], tls=orchestrator).mode == "router"


def test_plain_sessions_listen_beyond_loopback_only_when_told_insecure() -> None:
    for endpoint in ("tcp/127.0.0.1:7447", "tcp/[::1]:7447", "tcp/localhost:7447", "unixsock-stream//tmp/z.sock"):
        assert is_loopback(endpoint), endpoint
        ZenohSettings(listen=[endpoint])
    for endpoint in ("tcp/0.0.0.0:7447", "tcp/[::]:7447", "tcp/10.0.0.1:7447#iface=eth0", "udp/192.168.1.2:7447"):
        assert not is_loopback(endpoint), endpoint
        with pytest.raises(ValueError, match=rf"^refusing to listen on {re.escape(endpoint)} without TLS: "):
            ZenohSettings(listen=[endpoint])
        ZenohSettings(listen=[endpoint], insecure=True)
    assert endpoint_host("tls/[fe80::1]:7447?x=1") == ("tls", "fe80::1")
    with pytest.raises(ConfigError, match=r"^refusing to listen on tcp/0.0.0.0:7447 without TLS"):
        zenoh_settings(load_scenario(PAPER_SCENARIO), listen=["tcp/0.0.0.0:7447"])


# ---- the access control ----


def test_access_control_gives_each_vessel_exactly_its_edges() -> None:
    keys = RunKeys("cosim", "r")
    acl = access_control(keys, VESSELS, PAPER_EDGES)
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert [s["cert_common_names"] for s in acl["subjects"]] == [["v1"], ["v2"], ["v3"]]

    def allowed(vessel: str, flow: str, message: str) -> set[str]:
        rules = {r["id"]: r for r in acl["rules"]}
        (policy,) = [p for p in acl["policies"] if p["subjects"] == [vessel]]
        return {key for rule_id in policy["rules"] for key in rules[rule_id]["key_exprs"]
                if flow in rules[rule_id]["flows"] and message in rules[rule_id]["messages"]}

    assert allowed("v2", "ingress", "put") == {"cosim/r/edge/v2/v1", "cosim/r/edge/v2/v3", "cosim/r/record/v2"}
    assert allowed("v1", "ingress", "put") == {"cosim/r/edge/v1/v2", "cosim/r/record/v1"}
    assert allowed("v3", "ingress", "declare_subscriber") == {"cosim/r/edge/v2/v3", "cosim/r/clock"}
    assert allowed("v3", "egress", "put") == {"cosim/r/edge/v2/v3", "cosim/r/clock"}
    assert allowed("v1", "ingress", "liveliness_token") == {"cosim/r/alive/agent/v1/*"}
    assert allowed("v1", "ingress", "declare_liveliness_subscriber") == {
        "cosim/r/alive/agent/v2/*", "cosim/r/alive/orchestrator/*"}
    assert allowed("v1", "ingress", "reply") == allowed("v1", "egress", "query") == {"cosim/r/status/v1"}
    for vessel in VESSELS:  # only the orchestrator (the router's own session) puts on the clock
        assert "cosim/r/clock" not in allowed(vessel, "ingress", "put")
        assert allowed(vessel, "ingress", "query") == set()


def test_keys_acl_prints_the_generated_access_control() -> None:
    shown = subprocess.run(cosim("keys", "acl", str(PAPER_SCENARIO), "--run-id", "trial1"), capture_output=True,
                           text=True, timeout=60)
    assert shown.returncode == 0, shown.stderr
    assert json.loads(shown.stdout) == access_control(RunKeys("cosim", "trial1"), VESSELS, PAPER_EDGES)


# ---- sessions and intruders, in the protocol ----


def test_a_second_session_claiming_a_participant_or_a_foreign_frame_is_an_intrusion() -> None:
    certified = {"a1": "v1", "b2": "v3"}
    bound: list[str] = []
    sessions = Sessions(certified.get, on_bound=bound.append)
    assert sessions.alive("v1", "a1") and not sessions.alive("v1", "a1")
    assert bound == ["v1"] and sessions.of("v1") == "a1" and sessions.is_from("v1", b"a1")
    with pytest.raises(Intrusion, match=r"^two sessions claim to be agent v1: a1 and c3$"):
        sessions.alive("v1", "c3")
    with pytest.raises(Intrusion, match=r"^session b2 claims to be agent v2 but holds the certificate of 'v3'$"):
        sessions.alive("v2", "b2")
    with pytest.raises(Intrusion, match=r"^intruder on k: a frame for tick 4 from session c3, but agent v1 is session a1$"):
        sessions.check("v1", "k", 4, b"c3")
    with pytest.raises(Intrusion, match=r"^intruder on k: a frame for tick 4 from a session that gives no id before"):
        sessions.check("v2", "k", 4, b"")
    assert str(second_frame("k", 3, b"a1", "v1")) == (
        "intruder on k: a second frame for tick 3, from session a1 (agent v1's own id: a replay or a forgery)"
    )
    # A departed session keeps its name: its late frames are still its own, nobody else may take it.
    assert sessions.gone("v1", "a1") and not sessions.gone("v1", "c3") and sessions.is_from("v1", b"a1")
    with pytest.raises(Intrusion, match=r"^two sessions claim to be agent v1: a1 and c3$"):
        sessions.alive("v1", "c3")


# ---- attacks on real runs ----


def wait_for(path: Path, text: str, timeout: float, process: subprocess.Popen | None = None) -> str:
    """The content of `path` once it holds `text`; bounded, and cut short if `process` ends."""
    give_up = time.monotonic() + timeout
    while time.monotonic() < give_up:
        content = path.read_text(errors="replace") if path.exists() else ""
        if text in content:
            return content
        if process is not None and process.poll() is not None:
            break
        time.sleep(0.1)
    raise AssertionError(f"{path} did not show {text!r} within {timeout} s: {path.read_text() if path.exists() else ''}")


def rogue_reports(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.startswith("{")]


def attacked_run(processes: Processes, tmp_path: Path, keys: KeyFolder | None, rogue: list[str], run_id: str,
                 rogue_keys: tuple[Path, Path | None, Path | None] | None = None,
                 rogue_duration: float = 60) -> tuple[int, str, list[dict], Path]:
    """Orchestrator, then the rogue (connected before the run starts), then the three agents.
    Returns (the orchestrator's exit status, its stderr, the rogue's reports, the log). The rogue
    leaves when it hears the run's stop, or after `rogue_duration` seconds."""
    (port,) = free_loopback_ports(1)
    scheme = "tls" if keys is not None else "tcp"
    endpoint = f"{scheme}/127.0.0.1:{port}"
    security = ["--keys", str(keys.folder)] if keys is not None else []
    log = tmp_path / f"{run_id}.mcap"
    errors = tmp_path / "orchestrator.err"
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    with open(errors, "wb") as stderr:
        orchestrator = processes.start(
            cosim("orchestrate", str(PAPER_SCENARIO), *SHORT, "--run-id", run_id, "--listen", endpoint, "--log", str(log),
                  "--no-figures", *security),
            stderr=stderr, env=env,
        )
    wait_for(errors, "waiting for agents", 60, orchestrator)
    rogue_out = tmp_path / "rogue.out"
    rogue_tls = []
    if rogue_keys is not None:
        ca, certificate, key = rogue_keys
        rogue_tls = ["--ca", str(ca)]
        if certificate is not None:
            rogue_tls += ["--certificate", str(certificate), "--key", str(key)]
    mode = ["--mode", "client"] if keys is not None else ["--mode", "peer", "--listen", f"tcp/127.0.0.1:{free_loopback_ports(1)[0]}"]
    with open(rogue_out, "wb") as stdout:
        processes.start(
            [sys.executable, str(ROGUE), *mode, "--connect", endpoint, "--clock", f"cosim/{run_id}/clock",
             "--duration", str(rogue_duration), *rogue_tls, *rogue],
            stdout=stdout, stderr=subprocess.STDOUT,
        )
    wait_for(rogue_out, "{", 30)
    agents = []
    for vessel in VESSELS:
        connect = ["--connect", endpoint]
        own = [] if keys is not None else ["--listen", f"tcp/127.0.0.1:{free_loopback_ports(1)[0]}"]
        agents.append(processes.start(
            cosim("agent", str(PAPER_SCENARIO), *SHORT, "--vessel", vessel, "--run-id", run_id, *connect, *own, *security),
            env=env,
        ))
    orchestrator.wait(timeout=120)
    for agent in agents:
        agent.wait(timeout=30)
    give_up = time.monotonic() + rogue_duration
    while len(rogue_reports(rogue_out)) < 2 and "refused" not in rogue_out.read_text() and time.monotonic() < give_up:
        time.sleep(0.1)
    return orchestrator.returncode, errors.read_text(), rogue_reports(rogue_out), log


def test_without_tls_a_forged_frame_is_named_never_used(processes, tmp_path, short_reference) -> None:
    """The attack on a plain run: a fourth session on the orchestrator's endpoint forges v1's
    frames to v2 for the coming ticks. v2 takes none of them; the run stops naming the edge's key
    and the intruder's session, and every step it logged is the in-process one."""
    code, errors, reports, log = attacked_run(
        processes, tmp_path, None, ["--forge", "cosim/plain/edge/v1/v2", "--from-tick", "50"], "plain"
    )
    rogue = reports[0]["zid"]
    assert code == 2, errors
    last = errors.strip().splitlines()[-1]
    assert re.fullmatch(
        r"cosim: error: agent v2: intruder on cosim/plain/edge/v1/v2: a frame for tick \d+ from a session that gives "
        rf"no id, but agent v1 is session [0-9a-f]+; connected to the orchestrator and no agent: session {rogue}",
        last,
    ), errors
    assert reports[-1]["frames"] > 0  # it did forge
    kept = load_run(log)
    assert kept.complete and kept.faults and 50 <= len(kept.t) < TICKS
    assert_same_records(kept, short_reference, steps=len(kept.t))


def test_with_tls_a_rogue_without_a_certificate_cannot_connect(processes, tmp_path, keys, short_reference) -> None:
    code, errors, reports, log = attacked_run(
        processes, tmp_path, keys, ["--forge", "cosim/tls/edge/v1/v2", "--forge-clock"], "tls",
        rogue_keys=(keys.ca_path, None, None),
    )
    assert reports[0]["refused"].startswith("Unable to connect to any of"), reports
    assert code == 0, errors
    run = load_run(log)
    assert run.complete and len(run.t) == TICKS
    assert_same_records(run, short_reference)
    sources = json.loads(run.run["edge_sources"])
    assert sources.keys() == {f"{a}->{b}" for a, b in PAPER_EDGES}
    assert sources["v2->v1"] == sources["v2->v3"] != sources["v1->v2"]
    assert "warning" not in errors


def test_with_tls_a_rogue_holding_v3s_certificate_is_denied_and_reported(processes, tmp_path, keys,
                                                                         short_reference) -> None:
    """v3's certificate lets it onto the router, but the access control keeps it off v1's edge
    and off the clock: the run is the in-process one, and the orchestrator names the session."""
    code, errors, reports, log = attacked_run(
        processes, tmp_path, keys, ["--forge", "cosim/tls3/edge/v1/v2", "--forge-clock"], "tls3",
        rogue_keys=(keys.ca_path, keys.certificate_path("v3"), keys.key_path("v3")),
    )
    rogue = reports[0]["zid"]
    assert code == 0, errors
    done = reports[-1]
    # It was there all along, hearing the clock and forging (v1's frames to v2, clock ticks) ...
    assert done["stopped"] and done["clocks"] >= TICKS and done["frames"] > 0 and done["clock_frames"] > 0, done
    # ... yet not one of them reached v2 or any agent: each checks every frame's session and
    # would have stopped the run, and the router never told it of a subscriber to v1's edge.
    assert done["matching"] == [False]
    run = load_run(log)
    assert run.complete and len(run.t) == TICKS
    assert_same_records(run, short_reference)
    assert re.search(
        rf"cosim: warning: session {rogue} holds the certificate of v3, whose agent is session [0-9a-f]+: the access "
        r"control confines it to v3's keys, and a frame it sends there stops the run",
        errors.replace("\n", " "),
    ), errors
    assert rogue not in json.loads(run.run["edge_sources"]).values()


def test_with_tls_v3s_stolen_certificate_forging_on_v3s_own_edge_is_named(processes, tmp_path, keys,
                                                                          short_reference) -> None:
    """What the access control allows the thief (v3's own edges), the protocol catches."""
    code, errors, reports, log = attacked_run(
        processes, tmp_path, keys, ["--forge", "cosim/tls33/edge/v3/v2"], "tls33",
        rogue_keys=(keys.ca_path, keys.certificate_path("v3"), keys.key_path("v3")),
    )
    rogue = reports[0]["zid"]
    assert code == 2, errors
    assert re.fullmatch(
        r"cosim: error: agent v2: intruder on cosim/tls33/edge/v3/v2: a frame for tick \d+ from a session that gives "
        rf"no id, but agent v3 is session [0-9a-f]+; connected to the orchestrator and no agent: session {rogue} "
        r"\(certificate of 'v3'\)",
        errors.strip().splitlines()[-1],
    ), errors
    kept = load_run(log)
    assert_same_records(kept, short_reference, steps=len(kept.t))


def start_orchestrator(processes: Processes, tmp_path: Path, keys: KeyFolder, run_id: str) -> tuple[str, Path]:
    (port,) = free_loopback_ports(1)
    endpoint = f"tls/127.0.0.1:{port}"
    errors = tmp_path / f"{run_id}.err"
    with open(errors, "wb") as stderr:
        orchestrator = processes.start(
            cosim("orchestrate", str(PAPER_SCENARIO), *SHORT, "--run-id", run_id, "--listen", endpoint,
                  "--log", str(tmp_path / f"{run_id}.mcap"), "--no-figures", "--keys", str(keys.folder)),
            stderr=stderr, env={**os.environ, "TMPDIR": str(tmp_path)},
        )
    wait_for(errors, "waiting for agents", 60, orchestrator)
    return endpoint, errors


def test_the_router_refuses_expired_and_foreign_certificates(processes, tmp_path, keys, broken) -> None:
    """Past the command line's own checks: a hand-made session with an expired certificate, or
    one of another CA, or trusting another CA, cannot connect at all."""
    broken.add("v2", days=1, replace=True, now=dt.datetime.now(dt.UTC) - dt.timedelta(days=3))
    other = KeyFolder(tmp_path / "other")
    other.init("other", ["v1"])
    cases = {
        "expired": [keys.ca_path, broken.certificate_path("v2"), broken.key_path("v2")],
        "another CA's certificate": [keys.ca_path, other.certificate_path("v1"), other.key_path("v1")],
        "trusting another CA": [other.ca_path, other.certificate_path("v1"), other.key_path("v1")],
        "no certificate": [keys.ca_path],
    }
    endpoint, _ = start_orchestrator(processes, tmp_path, keys, "refusals")
    for label, files in cases.items():
        tls = [item for flag, path in zip(("--ca", "--certificate", "--key"), files) for item in (flag, str(path))]
        rogue = subprocess.run(
            [sys.executable, str(ROGUE), "--mode", "client", "--connect", endpoint, "--clock", "cosim/refusals/clock",
             "--duration", "1", *tls],
            capture_output=True, text=True, timeout=60,
        )
        (report,) = rogue_reports_of(rogue.stdout)
        assert report.get("refused", "").startswith("Unable to connect to any of"), (label, report)
        assert rogue.returncode == 3, label


def rogue_reports_of(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def test_a_certificate_of_the_ca_naming_no_agent_connects_is_reported_and_may_do_nothing(
    processes, tmp_path, keys, broken, short_reference
) -> None:
    broken.add("mallory")  # the run's CA (a copy of its folder), a name no agent has
    code, errors, reports, log = attacked_run(
        processes, tmp_path, keys, ["--forge", "cosim/mallory/edge/v1/v2", "--forge-clock"], "mallory",
        rogue_keys=(keys.ca_path, broken.certificate_path("mallory"), broken.key_path("mallory")), rogue_duration=25,
    )
    assert code == 0, errors
    assert reports[-1]["clocks"] == 0 and not reports[-1]["stopped"]  # denied even hearing the clock
    assert f"cosim: warning: session {reports[0]['zid']} connected with the certificate of 'mallory', which no agent of " \
           "this run holds: the access control denies it everything" in errors.replace("\n", " ")
    assert_same_records(load_run(log), short_reference)


# ---- spawned runs are secure by default ----


def test_a_spawned_run_uses_tls_with_throw_away_keys_and_equals_in_process(tmp_path, keys, short_reference) -> None:
    """`cosim run --transport zenoh`: throw-away keys by default, the run's with --keys, plain
    peers with --insecure; bit-identical every way, and each edge's session in the log."""
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    assert "edge_sources" not in short_reference.run  # nothing crossed a network in process
    for name, flags in (("throw-away", []), ("keys", ["--keys", str(keys.folder)]), ("plain", ["--insecure"])):
        log = tmp_path / f"spawned-{name}.mcap"
        run = subprocess.run(
            cosim("run", str(PAPER_SCENARIO), *SHORT, "--transport", "zenoh", "--log", str(log), "--no-figures", *flags),
            capture_output=True, text=True, timeout=300, env=env,
        )
        assert run.returncode == 0, run.stderr
        logged = load_run(log)
        assert_same_records(logged, short_reference)
        assert json.loads(logged.run["edge_sources"]).keys() == {f"{a}->{b}" for a, b in PAPER_EDGES}
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("cosim-")]  # the throw-away keys are gone
