"""`controller.neighbour_data`: what the CPF law uses for a neighbour's xi_j without a fresh
message. `hold` (the default) is the law before the key, bit for bit; `predict` sends
(xi, xi_dot) and extrapolates xi_j by its own rate from the instant it was sent. Both converge
on the paper's example with 30 % loss and with 2 s of delay; on the 8-vessel ring with 3 s + up
to 1 s of delay, where hold does not converge, predict does (docs/cpf-law.md, "Links")."""

from __future__ import annotations

import numpy as np
import pytest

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
        ("vessels[0].controller={neighbour_data: predict}", "neighbour_data"),
    ],
)
def test_bad_neighbour_data_is_one_line_naming_the_key(setting: str, key: str) -> None:
    with pytest.raises(ConfigError) as caught:
        load_scenario(PAPER_SCENARIO, [setting])
    message = str(caught.value)
    assert "\n" not in message and key in message, message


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


@pytest.mark.parametrize("mode", ["hold", "predict"])
@pytest.mark.parametrize("links", [LOSS_30, DELAY_2S], ids=["loss30", "delay2s"])
def test_paper_example_converges_with_loss_and_delay(tmp_path_factory, links: str, mode: str) -> None:
    """Measured (600 s): 30 % loss, hold and predict alike: |z1| final 0.200 / 0.198 / 0.184 m,
    |theta| 0.0275, converged from 197.0 s. 2 s delay: hold |theta| 0.0278 (peak 1.073),
    converged from 198.7 s; predict 0.0276 (peak 1.048), from 196.9 s. Bounds: |z1| < 0.25 m,
    |theta| < 0.05, converged before 250 s, |theta| peak < 1.1."""
    log, metrics = run(tmp_path_factory, PAPER_SCENARIO, [links], mode)
    th = theta(log)
    assert th[-1] < 0.05 and th.max() < 1.1
    for vessel_id, fields in log.vessels.items():
        assert np.linalg.norm(fields["z1"][-1]) < 0.25, vessel_id
    assert metrics["time_to_converge"] < 250.0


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
