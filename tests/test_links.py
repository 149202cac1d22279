"""Seeded link models per directed edge (loss, delay, period), applied by the lockstep layer:
their statistics, the receiver's newest-delivered rule, bad input named in one line, the same
bits in-process and over Zenoh with losses, and the paper's example still converging at 30 %
Bernoulli loss with the CPF law holding the last received xi_j."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_distributed import cosim, scratch

from cosim.config.loading import load_scenario
from cosim.controllers.measures import link_notes
from cosim.errors import ConfigError
from cosim.log.reader import RunLog, load_run
from cosim.run import run_scenario
from cosim.transport.links import Bernoulli, EdgeLink, GilbertElliott, LinkedInbox, LinkParams
from cosim.transport.protocol import Offer

from conftest import PAPER_SCENARIO

N = 10_000
LOSS_30 = "links={default: {loss: {model: bernoulli, p: 0.3}}}"
MIXED = (
    "links={default: {loss: {model: bernoulli, p: 0.3}}, edges: {"
    "v2->v3: {loss: {model: gilbert_elliott, p_good_to_bad: 0.05, p_bad_to_good: 0.2},"
    " delay: {ticks: 2, jitter_ticks: 3}}, v3->v2: {period: 5, delay: {ticks: 1}}}}"
)


def assert_same_bits(run: RunLog, reference: RunLog) -> None:
    """Every logged array of every step, byte for byte (NaN where nothing was received yet included)."""
    assert run.ticks.tobytes() == reference.ticks.tobytes() and run.t.tobytes() == reference.t.tobytes()
    for vessel_id, fields in reference.vessels.items():
        assert fields.keys() == run.vessels[vessel_id].keys()
        for name, values in fields.items():
            assert run.vessels[vessel_id][name].tobytes() == values.tobytes(), (vessel_id, name)
    for name, values in reference.fleet.items():
        assert run.fleet[name].tobytes() == values.tobytes(), name
    assert run.edges.keys() == reference.edges.keys()
    for edge, fields in reference.edges.items():
        assert fields.keys() == run.edges[edge].keys()
        for name, values in fields.items():
            assert run.edges[edge][name].tobytes() == values.tobytes(), (edge, name)


def verdicts(params: LinkParams, seed: int = 7, edge: tuple[str, str] = ("v1", "v2"), n: int = N) -> list[int | None]:
    link = EdgeLink(params, seed, *edge)
    return [link.delivery(tick) for tick in range(n)]


def test_verdicts_are_a_function_of_seed_edge_and_tick_only() -> None:
    params = LinkParams(GilbertElliott(0.05, 0.25, 0.01, 0.9), delay_ticks=1, jitter_ticks=4)
    first = verdicts(params)
    assert verdicts(params) == first  # a fresh evaluator runs the same chain
    link = EdgeLink(params, 7, "v1", "v2")
    assert [link.delivery(tick) for tick in range(N)] == first
    assert [link.delivery(tick) for tick in range(N)] == first  # cached, asked again
    assert verdicts(params, seed=8) != first
    assert verdicts(params, edge=("v2", "v1")) != first


def test_bernoulli_loss_rate_over_10000_ticks_within_3_sigma() -> None:
    """p = 0.3 within 3 sigma = 3 sqrt(p (1 - p) / N) = 0.0137; a grid of 9 (p, seed) within
    4 sigma (so that 9 checks together fail by chance with probability < 1e-3)."""
    lost = sum(v is None for v in verdicts(LinkParams(Bernoulli(0.3)))) / N
    assert abs(lost - 0.3) < 3 * math.sqrt(0.3 * 0.7 / N), lost
    for p in (0.05, 0.3, 0.7):
        for seed in (0, 1, 2):
            lost = sum(v is None for v in verdicts(LinkParams(Bernoulli(p)), seed=seed)) / N
            assert abs(lost - p) < 4 * math.sqrt(p * (1 - p) / N), (p, seed, lost)
    assert all(v is None for v in verdicts(LinkParams(Bernoulli(1.0)), n=100))
    assert verdicts(LinkParams(Bernoulli(0.0)), n=100) == list(range(100))


def test_gilbert_elliott_bursts_and_stationary_loss_over_10000_ticks() -> None:
    """loss_good 0, loss_bad 1: a loss burst is a stay in the bad state, geometric with mean
    1 / p_bad_to_good (sd of the mean over ~B bursts: sqrt((1 - p) / p^2 / B)); the loss rate
    tends to p_gb / (p_gb + p_bg) (the time average of a two-state chain with lambda = 1 - p_gb
    - p_bg has variance pi_b pi_g (1 + lambda) / (1 - lambda) / N). Both within 3 sigma."""
    p_gb, p_bg = 0.05, 0.25
    model = GilbertElliott(p_gb, p_bg, 0.0, 1.0)
    for seed in (0, 1, 2):
        lost = np.array([v is None for v in verdicts(LinkParams(model), seed=seed)])
        starts = np.flatnonzero(lost & ~np.r_[False, lost[:-1]])
        ends = np.flatnonzero(lost & ~np.r_[lost[1:], False])
        bursts = (ends - starts + 1)[:-1] if lost[-1] else ends - starts + 1
        mean_burst = bursts.mean()
        burst_sigma = math.sqrt((1 - p_bg) / p_bg**2 / bursts.size)
        assert abs(mean_burst - 1 / p_bg) < 3 * burst_sigma, (seed, mean_burst)
        pi_b = model.stationary_loss
        lam = 1 - p_gb - p_bg
        rate_sigma = math.sqrt(pi_b * (1 - pi_b) * (1 + lam) / (1 - lam) / N)
        assert abs(lost.mean() - pi_b) < 3 * rate_sigma, (seed, lost.mean())


def test_delay_jitter_is_uniform_and_period_carries_every_mth_tick() -> None:
    delays = np.array(verdicts(LinkParams(delay_ticks=2, jitter_ticks=3))) - np.arange(N)
    assert set(delays) == {2, 3, 4, 5}
    for value in (2, 3, 4, 5):  # each a quarter, within 3 sigma
        assert abs(np.mean(delays == value) - 0.25) < 3 * math.sqrt(0.25 * 0.75 / N)
    carried = verdicts(LinkParams(period=5), n=100)
    assert carried == [tick if tick % 5 == 0 else None for tick in range(100)]


def test_receiver_holds_the_newest_delivered_message_and_waits_only_for_due_ones() -> None:
    """Delays with jitter reorder messages; at tick k the receiver holds, of those sent at s <= k
    and delivered by k, the one with the highest s, age k - s (a brute-force reference)."""
    params = {"a": LinkParams(Bernoulli(0.3), delay_ticks=1, jitter_ticks=4), "b": LinkParams(period=3)}
    inbox = LinkedInbox({s: EdgeLink(p, 11, s, "me") for s, p in params.items()})
    truth = {s: EdgeLink(p, 11, s, "me") for s, p in params.items()}
    ticks = 300
    for k in range(ticks):
        for sender in params:  # what each sender sends at k: only what its link delivers
            payload = f"{sender}{k}".encode()
            offer = inbox.offer(sender, k, payload)
            assert offer is (Offer.DROPPED if truth[sender].dropped(k) else Offer.KEPT)
        held = inbox.take(k)
        for sender, link in truth.items():
            delivered = [s for s in range(k + 1) if link.delivery(s) is not None and link.delivery(s) <= k]
            if not delivered:
                assert sender not in held
                continue
            newest = max(delivered)
            assert held[sender].payload == f"{sender}{newest}".encode()
            assert held[sender].age == k - newest


def test_receiver_does_not_wait_for_a_lost_or_delayed_message() -> None:
    link = LinkParams(delay_ticks=2)
    inbox = LinkedInbox({"a": EdgeLink(link, 0, "a", "me")})
    assert inbox.missing(0) == () and inbox.take(0) == {}  # nothing due yet: nothing held
    assert inbox.missing(1) == ()
    inbox.take(1)
    assert inbox.missing(2) == ("a",)  # tick 0's message is due at 2
    assert inbox.offer("a", 0, b"x") is Offer.KEPT
    assert inbox.take(2)["a"].age == 2
    assert inbox.offer("a", 0, b"x") is Offer.STALE  # a second copy of a message already taken


def test_an_empty_payload_is_nothing_sent_and_never_replaces_what_is_held() -> None:
    """Event-triggered sending: the frame of a tick without a message is empty; the receiver
    waits for it as for a message (it cannot know), then keeps the older value, one tick older."""
    inbox = LinkedInbox({"a": EdgeLink(LinkParams(), 0, "a", "me")})
    assert inbox.missing(0) == ("a",)
    assert inbox.offer("a", 0, b"") is Offer.KEPT
    assert inbox.take(0) == {}  # nothing heard yet
    inbox.offer("a", 1, b"x")
    assert inbox.take(1)["a"].age == 0
    assert inbox.missing(2) == ("a",)
    inbox.offer("a", 2, b"")
    held = inbox.take(2)["a"]
    assert held.payload == b"x" and held.age == 1


def test_messages_still_in_flight_at_the_end_are_not_delivered(tmp_path: Path) -> None:
    """10 s with every message 2 s late: the last 20 ticks' messages are sent, not dropped,
    but never arrive; the summary counts them as sent only."""
    log = tmp_path / "late.mcap"
    result = run_scenario(
        load_scenario(PAPER_SCENARIO, ["time.duration=10", "links={default: {delay: {ticks: 20}}}"]),
        run_id="late", log_path=log, figures=False,
    )
    for (source, target), edge in load_run(log).edges.items():
        key = f"link.{source}->{target}"
        assert result.metrics[f"{key}.sent"] == 101 and result.metrics[f"{key}.delivered"] == 81, key
        assert edge["dropped"].sum() == 0 and np.array_equal(edge["delivered"], np.arange(101) <= 80), key
        assert result.metrics[f"{key}.bytes_per_s"] == pytest.approx(8 * 10.0), key
    assert "link v1->v2: sent 101, delivered 81 (80.2%), mean age 20.00 ticks, 80 B/s" in link_notes(result.metrics)


@pytest.mark.parametrize(
    ("setting", "key"),
    [
        ("links={default: {loss: {model: bernoulli, p: 1.3}}}", "links.default.loss.p"),
        ("links={edges: {v2->v3: {loss: {model: gilbert_elliott, p_good_to_bad: -0.1, p_bad_to_good: 0.5}}}}",
         "links.edges.v2->v3.loss.p_good_to_bad"),
        ("links={default: {delay: {ticks: 6001}}}", "links.default.delay.ticks"),
        ("links={edges: {v1->v2: {delay: {ticks: 5000, jitter_ticks: 1001}}}}", "links.edges.v1->v2.delay.jitter_ticks"),
        ("links={edges: {v1->v3: {period: 2}}}", "links.edges.v1->v3"),
    ],
)
def test_bad_link_input_is_one_line_naming_the_key(setting: str, key: str) -> None:
    with pytest.raises(ConfigError) as caught:
        load_scenario(PAPER_SCENARIO, [setting])
    message = str(caught.value)
    assert "\n" not in message and f"{key}:" in message, message


def test_a_loss_without_its_model_names_the_key_and_the_models() -> None:
    """`--set links.default.loss.p=0.3` on a scenario without a loss: the model is missing."""
    with pytest.raises(ConfigError) as caught:
        load_scenario(PAPER_SCENARIO, ["links.default.loss.p=0.3"])
    message = str(caught.value)
    assert "\n" not in message and "paper.yaml" in message, message
    assert "links.default.loss.model: required key is missing: one of 'bernoulli', 'gilbert_elliott'" in message
    with pytest.raises(ConfigError) as caught:
        load_scenario(PAPER_SCENARIO, ["links.default.loss.model=bernouli"])
    assert "links.default.loss.model: expected one of 'bernoulli', 'gilbert_elliott', got 'bernouli' " \
        "(did you mean 'bernoulli'?)" in str(caught.value)


def test_the_cli_names_a_bad_link_in_one_line() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "cosim", "check", str(PAPER_SCENARIO), "--set", "links={edges: {v1->v3: {period: 2}}}"],
        capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "links.edges.v1->v3" in lines[0] and "not in the graph" in lines[0], done.stderr


@pytest.fixture(scope="module")
def lossy_run(tmp_path_factory: pytest.TempPathFactory):
    """The paper's example, 600 s, every edge losing 30 % of its messages (Bernoulli)."""
    log = tmp_path_factory.mktemp("lossy") / "lossy.mcap"
    result = run_scenario(load_scenario(PAPER_SCENARIO, [LOSS_30]), run_id="lossy", log_path=log, figures=False)
    return load_run(log), result


def test_paper_example_converges_with_30_percent_bernoulli_loss(lossy_run) -> None:
    """Measured: |z1| final 0.200 / 0.198 / 0.184 m, |theta| 0.0275, converged from 197 s:
    within 1e-4 of the lossless run (the held xi_j, carried by the own progress over their age,
    are close to fresh ones). Bounds: |z1| < 0.25 m, |theta| < 0.05, converged before 250 s."""
    log, result = lossy_run
    theta = np.linalg.norm(log.fleet["theta"], axis=1)
    assert theta[-1] < 0.05
    for vessel_id, fields in log.vessels.items():
        assert np.linalg.norm(fields["z1"][-1]) < 0.25, vessel_id
    assert result.metrics["time_to_converge"] < 250.0
    for edge, fields in log.edges.items():
        dropped = fields["dropped"]
        assert abs(dropped.mean() - 0.3) < 3 * math.sqrt(0.21 / dropped.size), edge
        age = fields["age"]
        held = ~np.isnan(age)
        # The value the receiver used is the newest delivered: age 0 exactly when this tick's
        # message came through, else one more than the tick before.
        assert np.array_equal(age[held] == 0, dropped[held] == 0), edge
        steps = np.flatnonzero(held[1:] & held[:-1] & (dropped[1:] == 1)) + 1
        assert np.array_equal(age[steps], age[steps - 1] + 1), edge
        assert np.all(np.isnan(fields["value"][~held])), edge
        values = result.metrics
        key = f"link.{edge[0]}->{edge[1]}"
        assert values[f"{key}.sent"] == len(log.t)
        assert values[f"{key}.delivered"] == np.count_nonzero(dropped == 0)
        assert values[f"{key}.mean_age"] == pytest.approx(np.nanmean(age))


def test_lossy_run_is_the_same_bits_over_zenoh_and_another_seed_drops_others(tmp_path: Path) -> None:
    settings = ["--set", MIXED, "--set", "time.duration=60"]
    reference = tmp_path / "inprocess.mcap"
    run_scenario(load_scenario(PAPER_SCENARIO, settings[1::2]), run_id="r", log_path=reference, figures=False)
    log = tmp_path / "zenoh.mcap"
    done = subprocess.run(
        cosim("run", str(PAPER_SCENARIO), "--transport", "zenoh", "--log", str(log), "--no-figures", *settings),
        capture_output=True, text=True, timeout=600, env=scratch(tmp_path),
    )
    assert done.returncode == 0, done.stderr
    assert "link v3->v2: sent 601" in done.stderr
    zenoh_run, inprocess = load_run(log), load_run(reference)
    assert zenoh_run.complete
    assert_same_bits(zenoh_run, inprocess)
    delayed = inprocess.edges[("v2", "v3")]["age"]
    assert np.nanmin(delayed) >= 2 and np.isnan(delayed[:2]).all()

    other = tmp_path / "other-seed.mcap"
    run_scenario(load_scenario(PAPER_SCENARIO, [*settings[1::2], "seed=2008"]), run_id="o", log_path=other,
                 figures=False)
    for edge, fields in load_run(other).edges.items():
        assert not np.array_equal(fields["dropped"], inprocess.edges[edge]["dropped"]), edge
