"""`controller.neighbour_data`: what the CPF law uses for a neighbour's xi_j without a fresh
message. `hold` (the default) is the law before the key, bit for bit; `predict` sends
(xi, xi_dot) and extrapolates xi_j by its own rate from the instant it was sent; `event`
predicts alike but each vessel sends only when its xi departs from that prediction by more
than `controller.event.threshold`, or when its heartbeat is due. All three converge on the
paper's example with 30 % loss and with 2 s of delay, event with a twentieth of the messages;
on the 8-vessel ring with 3 s + up to 1 s of delay, where hold does not converge, predict does
(docs/cpf-law.md, "Links"). Event-triggered runs are the same bits in process and over Zenoh."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_distributed import cosim, scratch
from test_links import MIXED, assert_same_bits

from agents.cpf.controller import EventTrigger
from cosim.config.loading import load_scenario
from cosim.errors import ConfigError
from cosim.log.reader import RunLog, load_run
from cosim.plan import make_plan
from cosim.run import run_scenario

from conftest import PAPER_SCENARIO

RING8 = PAPER_SCENARIO.parent / "ring8.yaml"
LOSS_30 = "links={default: {loss: {model: bernoulli, p: 0.3}}}"
DELAY_2S = "links={default: {delay: {ticks: 20}}}"
DELAY_3S_JITTER = "links={default: {delay: {ticks: 30, jitter_ticks: 10}}}"


def run(tmp_path_factory: pytest.TempPathFactory, scenario, settings: list[str], mode: str) -> tuple[RunLog, dict]:
    log = tmp_path_factory.mktemp("nd") / f"{mode}.mcap"
    loaded = load_scenario(scenario, [*settings, f"controller.neighbour_data={mode}"])
    result = run_scenario(loaded, run_id=mode, log_path=log, figures=False)
    return load_run(log), result.metrics


def theta(log: RunLog) -> np.ndarray:
    return np.linalg.norm(log.fleet["theta"], axis=1)


def test_default_is_hold_and_the_resolved_scenario_leaves_it_out() -> None:
    scenario = load_scenario(PAPER_SCENARIO)
    assert scenario.controller.neighbour_data == "hold"
    assert "neighbour_data" not in scenario.to_yaml()
    assert make_plan(scenario).message_size == 1
    predict = load_scenario(PAPER_SCENARIO, ["controller.neighbour_data=predict"])
    assert "neighbour_data: predict" in predict.to_yaml()
    plan = make_plan(predict)
    assert plan.message_size == 2
    assert all(v.layout.fields["rx." + v.neighbours[0]] == 2 for v in plan.vessels)
    assert plan.logged_fields == make_plan(scenario).logged_fields


@pytest.mark.parametrize(
    ("setting", "key"),
    [
        ("controller.neighbour_data=guess", "controller.neighbour_data"),
        ("vessels.v1.controller={neighbour_data: predict}", "vessels[0].controller.neighbour_data"),
    ],
)
def test_bad_neighbour_data_is_one_line_naming_the_key(setting: str, key: str) -> None:
    with pytest.raises(ConfigError) as caught:
        load_scenario(PAPER_SCENARIO, [setting])
    message = str(caught.value)
    assert "\n" not in message and f"{key}: " in message, message


def test_predict_without_links_is_hold_to_the_bit_but_sends_xi_dot(tmp_path_factory) -> None:
    """Without links every message is of the tick (age 0) and there are no sub-steps: the
    prediction's offset is exactly 0, so every vessel record is hold's; the edges carry
    (xi, gamma_dot / R) of the sender."""
    settings = ["time.duration=30"]
    hold, _ = run(tmp_path_factory, PAPER_SCENARIO, settings, "hold")
    predict, _ = run(tmp_path_factory, PAPER_SCENARIO, settings, "predict")
    for vessel_id, fields in hold.vessels.items():
        for name, values in fields.items():
            assert predict.vessels[vessel_id][name].tobytes() == values.tobytes(), (vessel_id, name)
    assert predict.fleet["theta"].tobytes() == hold.fleet["theta"].tobytes()
    R = {v.id: v.R for v in load_scenario(PAPER_SCENARIO).vessels}
    for (source, _), fields in predict.edges.items():
        value = fields["value"]
        assert value.shape == (hold.t.size, 2)
        sender = predict.vessels[source]
        np.testing.assert_array_equal(value[:, 0], hold.edges[(source, _)]["value"])
        np.testing.assert_allclose(value[:, 1], sender["gamma_dot"] / R[source], rtol=1e-15, atol=0)


@pytest.fixture(scope="module")
def paper_lossy(tmp_path_factory) -> dict[str, tuple[RunLog, dict]]:
    """The paper's example, 600 s, 30 % Bernoulli loss on every edge, under each policy."""
    return {mode: run(tmp_path_factory, PAPER_SCENARIO, [LOSS_30], mode) for mode in ("hold", "predict", "event")}


def assert_converges(log: RunLog, metrics: dict) -> None:
    """Theorem 1's promise with margins: |theta| < 0.05 and |z1| < 0.25 m at 600 s, converged
    (|z1| < 0.5 m, |zeta| < 0.01 m/s, |theta| < 0.05 to the end) before 250 s, |theta| peak
    within 6 % of the starting disagreement (1.04)."""
    th = theta(log)
    assert th[-1] < 0.05 and th.max() < 1.1
    for vessel_id, fields in log.vessels.items():
        assert np.linalg.norm(fields["z1"][-1]) < 0.25, vessel_id
    assert metrics["time_to_converge"] < 250.0


@pytest.mark.parametrize("mode", ["hold", "predict", "event"])
def test_paper_example_converges_with_30_percent_loss(paper_lossy, mode: str) -> None:
    """Measured (600 s): hold, predict and event alike end at |z1| 0.200 / 0.198 / 0.184 m
    (event 0.201 at most), |theta| 0.0275 (peak 1.04, event 1.048), converged from 197.0 s
    (event 196.9 s)."""
    assert_converges(*paper_lossy[mode])


@pytest.mark.parametrize("mode", ["hold", "predict", "event"])
def test_paper_example_converges_with_2s_delay(tmp_path_factory, mode: str) -> None:
    """Measured (600 s, every message 20 ticks late): hold |theta| 0.0278 (peak 1.073),
    converged from 198.7 s; predict 0.0276 (peak 1.048), from 196.9 s; event 0.0275 (peak
    1.051), from 196.6 s."""
    assert_converges(*run(tmp_path_factory, PAPER_SCENARIO, [DELAY_2S], mode))


def test_event_sends_a_twentieth_of_the_messages_and_the_log_says_which(paper_lossy) -> None:
    """Measured: event-triggered (threshold 0.01, heartbeat 2 s) sends 0.53 messages a second
    per edge against hold's and predict's 10, and converges as they do (above). Asserted:
    under a tenth of the ticks; every edge sends at tick 0 and at least every heartbeat
    (20 ticks); a message not sent is neither delivered nor dropped; the receiver's value is
    fresh (age 0) only at a tick whose message was sent and delivered."""
    log, metrics = paper_lossy["event"]
    ticks = log.t.size
    for (source, target), edge in log.edges.items():
        sent, delivered, dropped, age = edge["sent"], edge["delivered"], edge["dropped"], edge["age"]
        key = f"link.{source}->{target}"
        assert 0 < metrics[f"{key}.sent"] == np.count_nonzero(sent) < ticks / 10, key
        assert metrics[f"{key}.bytes_per_s"] == pytest.approx(16 * metrics[f"{key}.sent"] / (ticks * 0.1)), key
        assert sent[0] == 1 and np.diff(np.flatnonzero(sent)).max() <= 20, key
        assert not np.any((sent == 0) & ((delivered == 1) | (dropped == 1))), key
        assert np.array_equal(sent == 1, (delivered == 1) | (dropped == 1)), key
        assert np.array_equal(age == 0, (sent == 1) & (delivered == 1)), key
    for mode in ("hold", "predict"):
        assert paper_lossy[mode][1]["link_sent_rate"] == pytest.approx(10.0)
    assert metrics["link_sent_rate"] < 1.0


def test_event_trigger_sends_on_departure_from_the_prediction_and_on_heartbeat() -> None:
    """xi growing at its sent rate is never a surprise: only the heartbeat (every 5 ticks)
    sends; a step of more than the threshold sends at once and restarts the heartbeat."""
    trigger = EventTrigger(threshold=0.05, heartbeat_ticks=5)
    h, rate = 0.1, 0.4
    sends = [trigger.fires(k * h, rate * k * h, rate) for k in range(12)]
    assert sends == [k % 5 == 0 for k in range(12)]
    trigger = EventTrigger(threshold=0.05, heartbeat_ticks=5)
    xi = [rate * k * h + (0.06 if k >= 3 else 0.0) for k in range(10)]
    assert [trigger.fires(k * h, xi[k], rate) for k in range(10)] == [k in (0, 3, 8) for k in range(10)]


def test_event_with_a_heartbeat_of_one_tick_is_predict_to_the_bit(tmp_path_factory) -> None:
    """Sending at least every tick is sending every tick: the run is predict's over the same
    lossy links, every vessel record and every edge field (60 s)."""
    settings = ["time.duration=60", LOSS_30]
    predict, _ = run(tmp_path_factory, PAPER_SCENARIO, settings, "predict")
    event, _ = run(tmp_path_factory, PAPER_SCENARIO, [*settings, "controller.event.heartbeat=0.1"], "event")
    assert_same_bits(event, predict)


def test_event_triggered_run_is_the_same_bits_twice_and_over_zenoh(tmp_path: Path) -> None:
    """Loss, bursts, delay, jitter and a slow edge (test_links.MIXED) under event-triggered
    sending, 60 s: the same seed gives the same bits in process, and the same over Zenoh
    (loopback, no multicast scouting, every agent process ended by `cosim run`)."""
    settings = ["--set", MIXED, "--set", "time.duration=60", "--set", "controller.neighbour_data=event"]
    logs = []
    for name in ("first", "second"):
        path = tmp_path / f"{name}.mcap"
        run_scenario(load_scenario(PAPER_SCENARIO, settings[1::2]), run_id=name, log_path=path, figures=False)
        logs.append(load_run(path))
    assert_same_bits(logs[1], logs[0])
    log = tmp_path / "zenoh.mcap"
    done = subprocess.run(
        cosim("run", str(PAPER_SCENARIO), "--transport", "zenoh", "--log", str(log), "--no-figures", *settings),
        capture_output=True, text=True, timeout=600, env=scratch(tmp_path),
    )
    assert done.returncode == 0, done.stderr
    zenoh_run = load_run(log)
    assert zenoh_run.complete
    assert_same_bits(zenoh_run, logs[0])
    sent = logs[0].edges[("v1", "v2")]["sent"]
    assert 0 < np.count_nonzero(sent) < sent.size / 2


@pytest.mark.parametrize(
    ("setting", "key", "says"),
    [
        ("controller.event.threshold=-0.1", "controller.event.threshold", "expected a number >= 0, got -0.1"),
        ("controller.event.heartbeat=0.25", "controller.event.heartbeat",
         "expected a positive multiple of time.step = 0.1 s, got 0.25 s"),
        ("controller.event.heartbeat=0", "controller.event.heartbeat", "expected a number > 0, got 0"),
        ("controller.event.every=3", "controller.event.every", "unknown key"),
        ("vessels.v2.controller={event: {threshold: 0.1}}", "vessels[1].controller.event",
         "the same for every vessel: set controller.event instead"),
    ],
)
def test_bad_event_settings_are_one_line_naming_the_file_and_key(setting: str, key: str, says: str) -> None:
    with pytest.raises(ConfigError) as caught:
        load_scenario(PAPER_SCENARIO, [setting])
    message = str(caught.value)
    assert "\n" not in message and "paper.yaml" in message and f"{key}: " in message and says in message, message


@pytest.fixture(scope="module")
def ring_delayed(tmp_path_factory) -> dict[str, tuple[RunLog, dict]]:
    settings = ["time.duration=300", DELAY_3S_JITTER]
    return {mode: run(tmp_path_factory, RING8, settings, mode) for mode in ("hold", "predict")}


def test_ring8_with_3s_and_jitter_predict_converges_where_hold_does_not(ring_delayed) -> None:
    """Measured (300 s, delay 3 s + U{0..1 s}): hold ends at |theta| 0.182 (peak 2.07), never
    converged (README, "Where cooperation breaks"); predict at 0.0380 (peak 1.77), converged
    from 288.4 s, like the undelayed ring (0.0377, from 287.9 s). Asserted with margins:
    hold |theta| > 0.1 and not converged; predict |theta| < 0.045, converged, peak < 1.9."""
    hold_log, hold = ring_delayed["hold"]
    predict_log, predict = ring_delayed["predict"]
    assert theta(hold_log)[-1] > 0.1 and np.isnan(hold["time_to_converge"])
    th = theta(predict_log)
    assert th[-1] < 0.045 and th.max() < 1.9
    assert predict["time_to_converge"] < 300.0
    for vessel_id, fields in predict_log.vessels.items():
        assert np.linalg.norm(fields["z1"][-1]) < 0.25, vessel_id
