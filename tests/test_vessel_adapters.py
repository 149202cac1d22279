"""Third-party vessel FMUs behind the signal adapters: frames, allocation, velocity estimators,
the start-state check.

The FMUs (tests/vessel_fmus.py) integrate the project's vessel (eq. 5) in conventions of their
own: NED with the heading in degrees wrapped to [0, 360), inertial forces, thruster forces, no
velocity outputs, start values ignored. Driven through the adapters, each must be the same
physical vessel as the project's own C FMU: checked on a fixed open-loop manoeuvre (the same
force history for every FMU) against the native plant, against the FMU's raw variables read by
independent geometry, and in the paper's closed loop.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from contextlib import closing
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from agents.cpf.model import J
from cosim.adapters.estimators import DifferencePoseRates, DifferenceSettings, KalmanPoseRates, KalmanSettings
from cosim.adapters.frames import NED, PAPER, continuous
from cosim.adapters.vessel import AdaptedVesselPlant
from cosim.assembly import open_vessel_plant
from cosim.config.loading import load_scenario
from cosim.errors import ConfigError, FmuError
from cosim.log.reader import load_run
from cosim.plan import make_plan
from cosim.plant.plant import Plant
from cosim.run import run_scenario

from conftest import PAPER_SCENARIO
from vessel_fmus import VesselFmu, build_vessel_fmu

H = 0.1
STEPS = 600  # 60 s: the vessel turns about 1.5 times, so the wrapped headings wrap
U_C, V_C = 1.0, -1.0  # paper.yaml's current
# a stern pair (port, starboard; 1 m off the centre line) and two tunnel thrusters (3 m fore and
# aft), in NED body axes (y starboard, N about down: N = x F_y - y F_x)
THRUSTERS = ((1.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 1.0), (1.0, -1.0, 3.0, -3.0))
STERN_PAIR = ((1.0, 1.0), (0.0, 0.0), (1.0, -1.0))


def tau_of(t: float) -> tuple[float, float, float]:
    """The manoeuvre: canonical body forces (N, N, N m), the same for every plant."""
    return 300.0 + 150.0 * math.sin(0.1 * t), 120.0 * math.cos(0.07 * t), 60.0 * math.sin(0.05 * t)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, VesselFmu]:
    folder = tmp_path_factory.mktemp("vessel_fmus")
    build: Callable[..., VesselFmu] = lambda name, **kw: build_vessel_fmu(folder, name, **kw)  # noqa: E731
    return {
        "ned_body": build("ned_body", frame="ned", inputs="body", velocities="body"),
        "paper_body": build("paper_body", frame="paper", inputs="body", velocities="body", degrees=False),
        "ned_inertial": build("ned_inertial", frame="ned", inputs="inertial", velocities="body"),
        "ned_rates": build("ned_rates", frame="ned", inputs="body", velocities="inertial"),
        "ned_position": build("ned_position", frame="ned", inputs="inertial"),
        "paper_position": build("paper_position", frame="paper", inputs="inertial", degrees=False),
        "ned_thrusters": build("ned_thrusters", frame="ned", inputs="thrusters", velocities="body", thrusters=THRUSTERS),
        "ned_stern_pair": build("ned_stern_pair", frame="ned", inputs="thrusters", velocities="body", thrusters=STERN_PAIR),
        "forgetful": build("forgetful", frame="ned", inputs="body", velocities="body", start="ignored"),
        "by_parameters": build("by_parameters", frame="ned", inputs="body", velocities="body", start="parameters"),
    }


def through(fmu: VesselFmu, *extra: str, estimator: str | None = None) -> list[str]:
    """Scenario overrides that put every vessel on `fmu` with its port map."""
    return [
        f"fleet_defaults.fmu.path={fmu.path}",
        "fleet_defaults.fmu.interface=cs",
        f"fleet_defaults.fmu.port_map={fmu.port_map(estimator)}",
        f"fleet_defaults.fmu.current_parameters={fmu.current_parameters()}",
        *extra,
    ]


def first_vessel(overrides: Sequence[str] = ()):
    return make_plan(load_scenario(PAPER_SCENARIO, [*overrides, "time.duration=60"])).vessels[0]


def manoeuvre(overrides: Sequence[str] = (), steps: int = STEPS) -> np.ndarray:
    """Canonical outputs (steps + 1 rows of x, y, psi, u_r, v_r, r) of v1 under tau_of."""
    with closing(open_vessel_plant(first_vessel(overrides))) as plant:
        rows = [list(plant.outputs().tolist())]
        for k in range(steps):
            rows.append(list(plant.step(k * H, H, tau_of(k * H)).tolist()))
    return np.array(rows)


@pytest.fixture(scope="module")
def native() -> np.ndarray:
    return manoeuvre()


# ---- frames: the maps themselves, by hand ---------------------------------------------------


def test_the_ned_frame_by_hand() -> None:
    # canonical x east, y north: a vessel 60 m east and 10 m north, bow to the north (psi = pi/2)
    assert NED.vector_to_fmu(60.0, 10.0) == (10.0, 60.0)  # (north, east)
    assert NED.vector_from_fmu(10.0, 60.0) == (60.0, 10.0)
    compass = {0.0: 90.0, math.pi / 2: 0.0, math.pi: 270.0, -math.pi / 2: 180.0}  # east, north, west, south
    for psi, bearing in compass.items():
        assert math.degrees(NED.heading_to_fmu(psi)) % 360.0 == pytest.approx(bearing)
        assert math.remainder(NED.heading_from_fmu(math.radians(bearing)) - psi, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert NED.sense == -1.0 and PAPER.sense == 1.0 and PAPER.is_canonical and not NED.is_canonical


def test_a_wrapped_heading_is_made_continuous() -> None:
    assert continuous(math.radians(5.0), math.radians(355.0)) == pytest.approx(math.radians(365.0))
    assert continuous(-3.1, 3.1) == pytest.approx(2 * math.pi - 3.1)
    assert continuous(0.3, 0.2) == pytest.approx(0.3)


# ---- the same manoeuvre through every convention --------------------------------------------


def test_a_ned_fmu_in_degrees_is_the_native_vessel(fmus, native) -> None:
    fmu = fmus["ned_body"]
    adapted = manoeuvre(through(fmu))
    assert np.abs(native[:, 2]).max() > 2 * math.pi  # the heading went once round: the FMU's wrapped
    assert np.allclose(adapted, native, rtol=0.0, atol=1e-9)


def test_a_paper_frame_fmu_in_radians_is_the_native_vessel(fmus, native) -> None:
    adapted = manoeuvre(through(fmus["paper_body"]))
    assert np.allclose(adapted, native, rtol=0.0, atol=1e-9)


def test_the_ned_fmus_own_variables_are_the_manoeuvre_seen_from_north_east_down(fmus, native) -> None:
    """Read the FMU's raw variables and map the native trajectory onto them by geometry alone:
    north is the canonical y, east the x, the compass heading 90 deg - psi, sway and yaw rate
    to starboard are minus the canonical (port) ones."""
    fmu = fmus["ned_body"]
    with closing(open_vessel_plant(first_vessel(through(fmu)))) as plant:
        assert isinstance(plant, AdaptedVesselPlant)
        raw = plant.plant
        for k in range(200):
            plant.step(k * H, H, tau_of(k * H))
        x, y, psi, u, v, r = native[200]
        north, east, heading, surge, sway, yaw_rate = raw.outputs().tolist()
    assert (north, east) == pytest.approx((y, x), abs=1e-9)
    assert heading == pytest.approx((90.0 - math.degrees(psi)) % 360.0, abs=1e-7)
    assert 0.0 <= heading < 360.0
    assert (surge, sway, yaw_rate) == pytest.approx((u, -v, -math.degrees(r)), abs=1e-9)


def test_inertial_forces_are_the_body_forces_turned_by_the_heading(fmus) -> None:
    """From rest (r = 0, so the mid-step heading is the initial one) with the bow to the north:
    surge pushes north, a push to port pushes west, a moment to port is minus one about down."""
    for name, expected in (("ned_position", {"F_north": 100.0, "F_east": -50.0, "M_z": -10.0}),
                           ("paper_position", {"F_x": -50.0, "F_y": 100.0, "M_z": 10.0})):
        fmu = fmus[name]
        with closing(open_vessel_plant(first_vessel(through(fmu)))) as plant:
            plant.step(0.0, H, (100.0, 50.0, 10.0))
            got = {variable: plant.plant.get_variable(variable) for variable in expected}
        assert got == pytest.approx(expected, abs=1e-12), name


def test_inertial_inputs_held_over_a_step_stay_close_to_body_inputs_held(fmus, native) -> None:
    """The FMU holds the inertial force over the step while the native plant holds the body
    force; turned by the mid-step heading, the two differ by 0.24 mm after 60 s of turning at
    up to 0.18 rad/s (by the heading at the start of the step: 75 mm)."""
    adapted = manoeuvre(through(fmus["ned_inertial"]))
    assert np.abs(adapted[:, :2] - native[:, :2]).max() < 1e-3
    assert np.abs(adapted[:, 3:] - native[:, 3:]).max() < 5e-4
    assert np.abs(adapted[:, 2] - native[:, 2]).max() < 1e-12  # the moment needs no turning


def test_inertial_velocities_over_ground_less_the_current_are_the_native_ones(fmus, native) -> None:
    fmu = fmus["ned_rates"]
    x, y, psi = fmu.names["pose"]
    starts = f"fleet_defaults.fmu.start_values={{x: {x}, y: {y}, psi: {psi}}}"
    water = manoeuvre(through(fmu, "fleet_defaults.fmu.port_map.subtract_current=true", starts))
    assert np.allclose(water, native, rtol=0.0, atol=1e-9)
    # over ground a vessel at rest in the water moves with the current, which the scenario's
    # (water-relative) u_r = v_r = 0 does not say: the start check would stop it
    ground = manoeuvre(through(fmu, starts, "fleet_defaults.fmu.start_check=accept"), steps=50)
    body_current = np.array([J(p)[:2, :2].T @ (U_C, V_C) for p in native[:51, 2]])
    assert np.allclose(ground[:, 3:5], native[:51, 3:5] + body_current, rtol=0.0, atol=1e-9)


# ---- allocation -------------------------------------------------------------------------------


def test_thruster_forces_from_the_thrust_configuration_are_the_native_vessel(fmus, native) -> None:
    adapted = manoeuvre(through(fmus["ned_thrusters"]))
    assert np.allclose(adapted, native, rtol=0.0, atol=1e-9)


def test_an_explicit_allocation_matrix_is_the_same_map(fmus, native) -> None:
    fmu = fmus["ned_thrusters"]
    matrix = np.linalg.pinv(np.array(THRUSTERS)).tolist()
    variables = ", ".join(fmu.input_names)
    allocation = f"fleet_defaults.fmu.port_map.allocation={{variables: [{variables}], matrix: {matrix}}}"
    assert np.allclose(manoeuvre(through(fmu, allocation), steps=100), native[:101], rtol=0.0, atol=1e-9)


def test_an_underactuated_vessel_gets_the_least_squares_thrusts(fmus) -> None:
    """Two stern thrusters cannot push sideways: the adapter asks for the minimum-norm least
    squares thrusts of the NED body forces (tau_u, -tau_v, -tau_r)."""
    fmu = fmus["ned_stern_pair"]
    tau = (100.0, 50.0, 10.0)
    with closing(open_vessel_plant(first_vessel(through(fmu)))) as plant:
        plant.step(0.0, H, tau)
        thrusts = [plant.plant.get_variable(name) for name in fmu.input_names]
    wanted = np.linalg.lstsq(np.array(STERN_PAIR), np.array((100.0, -50.0, -10.0)), rcond=None)[0]
    assert thrusts == pytest.approx(wanted.tolist(), abs=1e-12)
    assert thrusts == pytest.approx([45.0, 55.0], abs=1e-12)  # X = 100, N = f0 - f1 = -10; sway dropped


# ---- velocity estimators -----------------------------------------------------------------------


def test_the_kalman_filter_is_the_textbook_filter_and_reaches_the_steady_state_gain() -> None:
    settings = KalmanSettings(position_process=0.5, heading_process=0.05, position_measurement=0.02, heading_measurement=0.003)
    rng = np.random.default_rng(7)
    poses = np.cumsum(rng.normal(0.0, 0.1, (400, 3)), axis=0)
    estimator = KalmanPoseRates(settings, poses[0], (0.3, -0.2, 0.01))
    got = np.array([estimator.update(H, pose) for pose in poses[1:]])
    F = np.array(((1.0, H), (0.0, 1.0)))
    Hm = np.array(((1.0, 0.0),))
    for axis, (q, sigma) in enumerate(((0.5, 0.02), (0.5, 0.02), (0.05, 0.003))):
        Q = q * np.array(((H**3 / 3, H**2 / 2), (H**2 / 2, H)))
        x = np.array((poses[0, axis], (0.3, -0.2, 0.01)[axis]))
        P = np.diag((sigma**2, 0.0))
        for k, z in enumerate(poses[1:, axis]):
            x, P = F @ x, F @ P @ F.T + Q
            K = P @ Hm.T / (Hm @ P @ Hm.T + sigma**2)
            x = x + (K * (z - Hm @ x)).ravel()
            P = (np.eye(2) - K @ Hm) @ P
            assert got[k, axis] == pytest.approx(x[1], rel=1e-9, abs=1e-12)
        steady = scipy.linalg.solve_discrete_are(F.T, Hm.T, Q, np.array(((sigma**2,),)))
        K_steady = steady @ Hm.T / (Hm @ steady @ Hm.T + sigma**2)
        assert K.ravel() == pytest.approx(K_steady.ravel(), rel=1e-6)


def test_finite_differences_through_a_first_order_filter() -> None:
    raw = DifferencePoseRates(DifferenceSettings(time_constant=0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    a = 0.7  # p = a t^2: the backward difference is the rate at mid-step, a (2 k - 1) h
    for k in range(1, 20):
        assert raw.update(H, (a * (k * H) ** 2, 0.0, 0.0))[0] == pytest.approx(a * (2 * k - 1) * H, rel=1e-12)
    T, speed, start = 2.0, 1.5, -0.5  # a ramp: the filtered rate relaxes exponentially to its slope
    filtered = DifferencePoseRates(DifferenceSettings(time_constant=T), (0.0, 0.0, 0.0), (0.0, 0.0, start))
    for k in range(1, 50):
        rate = filtered.update(H, (0.0, 0.0, speed * k * H))[2]
        assert rate == pytest.approx(speed + (start - speed) * math.exp(-k * H / T), rel=1e-12)


def test_velocities_estimated_from_positions_are_the_differences_of_the_pose_given(fmus) -> None:
    """The adapter's velocities from a position-only FMU, recomputed from the pose it gave:
    backward differences (T = 0) turned into the body axes, less the current if asked."""
    for extra in ((), ("fleet_defaults.fmu.port_map.subtract_current=true",)):
        out = manoeuvre(through(fmus["ned_position"], *extra, estimator="{type: difference}"), steps=300)
        rates = np.diff(out[:, :3], axis=0) / H
        if extra:
            rates[:, :2] -= (U_C, V_C)
        body = np.array([J(psi).T @ rate for psi, rate in zip(out[1:, 2], rates)])
        assert np.allclose(out[1:, 3:], body, rtol=0.0, atol=1e-9)
        assert out[0, 3:].tolist() == [0.0, 0.0, 0.0]  # the scenario's initial velocities


def test_both_conventions_drive_the_same_manoeuvre_with_estimated_velocities(fmus, native) -> None:
    kalman = "{type: kalman, process_noise: {position: 1.0, heading: 0.1}, measurement_noise: {position: 0.01, heading: 0.001}}"
    ned = manoeuvre(through(fmus["ned_position"], estimator=kalman))
    paper = manoeuvre(through(fmus["paper_position"], estimator=kalman))
    assert np.allclose(ned, paper, rtol=0.0, atol=1e-9)
    assert np.abs(ned[:, :3] - native[:, :3]).max() < 5e-3  # the pose: the FMU's own (inertial inputs)
    # velocities over ground (water + current), lagging by about half a step, once the filter
    # has caught up with the current its start (the scenario's velocity, at rest) knew nothing of
    ground = native[:, 3:5] + np.array([J(p)[:2, :2].T @ (U_C, V_C) for p in native[:, 2]])
    assert np.abs(ned[20:, 3:5] - ground[20:]).max() < 0.05
    assert np.abs(ned[20:, 5] - native[20:, 5]).max() < 0.01


# ---- the start-state check ----------------------------------------------------------------------


def test_an_fmu_that_ignores_start_values_is_stopped_by_name(fmus) -> None:
    fmu = fmus["forgetful"]
    with pytest.raises(FmuError) as caught:
        open_vessel_plant(first_vessel(through(fmu)))
    assert str(caught.value) == (
        f"{fmu.path}: vessel v1: after initialisation FMU output 'east' gives x = 0, but the scenario starts it "
        "at x = 60 (does the FMU ignore start values? fmu.start_check: warn or accept starts from the FMU's own state)"
    )


def test_start_check_warn_and_accept_go_on_from_the_fmus_own_state(fmus, caplog: pytest.LogCaptureFixture) -> None:
    fmu = fmus["forgetful"]
    warn = first_vessel(through(fmu, "fleet_defaults.fmu.start_check=warn"))
    with caplog.at_level(logging.WARNING, logger="cosim.adapters"), closing(open_vessel_plant(warn)) as plant:
        start = list(plant.outputs().tolist())
    assert [record.getMessage() for record in caplog.records] == [
        f"{fmu.path}: vessel v1: after initialisation FMU output 'east' gives x = 0, but the scenario starts it "
        "at x = 60; going on from the FMU's own state (fmu.start_check: warn)"
    ]
    # its own pose: the origin, bow to the north (heading 0 deg), taken nearest the scenario's heading
    assert start[:3] == pytest.approx([0.0, 0.0, math.pi / 2])
    caplog.clear()
    accept = first_vessel(through(fmu, "fleet_defaults.fmu.start_check=accept"))
    with caplog.at_level(logging.WARNING, logger="cosim.adapters"), closing(open_vessel_plant(accept)):
        pass
    assert caplog.records == []


def test_an_fmu_that_takes_its_pose_as_parameters(fmus) -> None:
    fmu = fmus["by_parameters"]
    with pytest.raises(FmuError, match="variable 'north' takes no start value"):
        open_vessel_plant(first_vessel(through(fmu)))
    starts = "fleet_defaults.fmu.start_values={x: north0, y: east0, psi: heading0_deg}"
    with closing(open_vessel_plant(first_vessel(through(fmu, starts)))) as plant:
        assert plant.outputs().tolist()[:3] == pytest.approx([60.0, 0.0, math.pi / 2], abs=1e-12)
        assert plant.plant.get_variable("heading0_deg") == pytest.approx(0.0)
        assert plant.plant.get_variable("north0") == 0.0 and plant.plant.get_variable("east0") == 60.0


def test_start_values_none_leaves_the_fmu_at_its_declared_start(fmus) -> None:
    with pytest.raises(FmuError, match="FMU output 'east' gives x = 0, but the scenario starts it at x = 60"):
        open_vessel_plant(first_vessel(through(fmus["ned_body"], "fleet_defaults.fmu.start_values=none")))


# ---- the default path and the closed loop ---------------------------------------------------------


def test_the_projects_own_vessel_needs_no_adapter() -> None:
    vessel = first_vessel()
    assert vessel.fmu.adapter is None
    with closing(open_vessel_plant(vessel)) as plant:
        assert type(plant) is Plant


def test_the_paper_run_through_a_ned_degree_position_only_fmu(fmus, paper_run, tmp_path: Path) -> None:
    """The paper's 600 s through an FMU in NED, heading in degrees wrapped to [0, 360), inertial
    force inputs and no velocity outputs, velocities from the Kalman filter on its pose with
    the scenario's current subtracted. The pose is exact but the velocities lag by about half a
    step, as large a change of the loop as the zero-order hold that sets the native residual of
    0.2 m (the continuous-time reference reaches 0.1 m), so the final |z1| may move by 0.1 m and
    |theta| by 0.005; both runs must end converged."""
    log = tmp_path / "ned.mcap"
    overrides = through(fmus["ned_position"], "fleet_defaults.fmu.port_map.subtract_current=true")
    run_scenario(load_scenario(PAPER_SCENARIO, overrides), run_id="ned", log_path=log, figures=False)
    adapted = load_run(log)
    for vessel_id, fields in paper_run.vessels.items():
        native_z1 = float(np.linalg.norm(fields["z1"][-1]))
        z1 = float(np.linalg.norm(adapted.vessels[vessel_id]["z1"][-1]))
        assert abs(z1 - native_z1) < 0.1 and z1 < 0.5, (vessel_id, z1, native_z1)
    native_theta = float(np.linalg.norm(paper_run.fleet["theta"][-1]))
    theta = float(np.linalg.norm(adapted.fleet["theta"][-1]))
    assert abs(theta - native_theta) < 0.005 and theta < 0.05, (theta, native_theta)


# ---- the scenario schema ------------------------------------------------------------------------------


def error_of(*overrides: str) -> str:
    """The whole one-line message (it starts with its source: the file, or the override)."""
    with pytest.raises(ConfigError) as caught:
        load_scenario(PAPER_SCENARIO, overrides)
    message = str(caught.value)
    assert "\n" not in message and message.startswith(f"{PAPER_SCENARIO}: ")
    return message


PORTS = "fleet_defaults.fmu.port_map"


@pytest.mark.parametrize(("overrides", "message"), [
    ((f"{PORTS}.frame=enu",), f"{PORTS}.frame: expected 'paper' or 'ned', got 'enu'"),
    ((f"{PORTS}.outputs.psi=null",),
     f"{PORTS}.outputs.psi: the FMU must give x, y and psi: only u_r, v_r and r can be estimated (null)"),
    ((f"{PORTS}.outputs.v_r=null", f"{PORTS}.velocity_estimator={{type: kalman}}"),
     f"{PORTS}.outputs.v_r: u_r and v_r are given or estimated together: u_r is given, v_r is null"),
    ((f"{PORTS}.outputs.r=null",),
     f"{PORTS}.velocity_estimator: outputs.r is null (not given by the FMU) but no velocity_estimator is set"),
    ((f"{PORTS}.velocity_estimator={{type: kalman}}",),
     f"{PORTS}.velocity_estimator: the FMU gives every velocity: set outputs u_r, v_r or r to null to estimate them"),
    ((f"{PORTS}.outputs.r=null", f"{PORTS}.velocity_estimator={{type: kalmann}}"),
     f"{PORTS}.velocity_estimator.type: expected one of 'kalman', 'difference', got 'kalmann' (did you mean 'kalman'?)"),
    ((f"{PORTS}.outputs.r=null", f"{PORTS}.velocity_estimator={{type: difference, time_constant: -1}}"),
     f"{PORTS}.velocity_estimator.time_constant: expected a number >= 0, got -1"),
    ((f"{PORTS}.outputs.r=null", f"{PORTS}.velocity_estimator={{type: kalman, process_noise: {{position: 1}}}}"),
     f"{PORTS}.velocity_estimator.process_noise.heading: required key is missing"),
    ((f"{PORTS}.allocation={{variables: [a, b], thrust_configuration: [[1, 1], [0, 0], [1, -1]]}}",),
     f"{PORTS}.inputs: give either inputs or allocation, not both (set inputs: null)"),
    ((f"{PORTS}.inputs=null",), f"{PORTS}.inputs: expected the FMU's input ports (or an allocation), got null"),
    ((f"{PORTS}.inputs=null", f"{PORTS}.allocation={{variables: [a, b], thrust_configuration: [[1, 1], [0, 0]]}}"),
     f"{PORTS}.allocation.thrust_configuration: expected a matrix of 3 rows (tau_u, tau_v, tau_r) of m numbers, "
     "got [[1, 1], [0, 0]]"),
    ((f"{PORTS}.inputs=null", f"{PORTS}.allocation={{variables: [a, b, c], thrust_configuration: [[1, 1], [0, 0], [1, -1]]}}"),
     f"{PORTS}.allocation.thrust_configuration: expected 3 columns, one per variable, got 2"),
    ((f"{PORTS}.inputs=null", f"{PORTS}.allocation={{variables: [a, b], matrix: [[1, 0, 0]]}}"),
     f"{PORTS}.allocation.matrix: expected 2 rows, one per variable, got 1"),
    ((f"{PORTS}.inputs=null", f"{PORTS}.allocation={{variables: [a], matrix: [[1, 0]]}}"),
     f"{PORTS}.allocation.matrix: expected a matrix of m rows of 3 numbers (FMU inputs x forces), got [[1, 0]]"),
    ((f"{PORTS}.inputs=null", f"{PORTS}.allocation={{variables: [a, b]}}"),
     f"{PORTS}.allocation: give exactly one of 'matrix' or 'thrust_configuration'"),
    ((f"{PORTS}.inputs=null", f"{PORTS}.allocation={{variables: [a, b], thrust_configuration: [[0, 0], [0, 0], [0, 0]]}}"),
     f"{PORTS}.allocation.thrust_configuration: the thrusters make no force at all (a zero matrix)"),
    ((f"{PORTS}.inputs=null", f"{PORTS}.allocation={{variables: [a, a], matrix: [[1, 0, 0], [0, 1, 0]]}}"),
     f"{PORTS}.allocation.variables[1]: FMU variable 'a' already receives allocation.variables[0]"),
    ((f"{PORTS}.velocity_frame=inertial", f"{PORTS}.outputs={{u_r: null, v_r: null}}",
      f"{PORTS}.velocity_estimator={{type: difference}}"),
     f"{PORTS}.velocity_frame: u_r and v_r are estimated: there is no FMU velocity to read as inertial"),
    (("fleet_defaults.fmu.start_check=warning",),
     "fleet_defaults.fmu.start_check: expected 'error', 'warn' or 'accept', got 'warning'"),
    (("fleet_defaults.fmu.start_values={z: z0}",),
     "fleet_defaults.fmu.start_values.z: unknown key (valid keys: x, y, psi, u_r, v_r, r)"),
    (("fleet_defaults.fmu.start_values=all",),
     "fleet_defaults.fmu.start_values: expected 'outputs', 'none' or a mapping of output slots (x, y, psi, ...) "
     "to FMU variables, got 'all'"),
    (("fleet_defaults.fmu.start_values={psi: m_u}",),
     "fleet_defaults.fmu.parameters.m_u: FMU variable 'm_u' receives the initial psi through start_values; "
     "set the vessel's initial.psi instead"),
])
def test_adapter_settings_are_checked_in_one_line(overrides: tuple[str, ...], message: str) -> None:
    assert error_of(*overrides).endswith(": " + message)


def test_an_adapted_scenario_round_trips(fmus, tmp_path: Path) -> None:
    overrides = through(
        fmus["ned_thrusters"], "fleet_defaults.fmu.start_check=warn", f"{PORTS}.outputs.r=null",
        f"{PORTS}.velocity_estimator={{type: difference, time_constant: 0.3}}",
    )
    scenario = load_scenario(PAPER_SCENARIO, overrides)
    resolved = tmp_path / "resolved.yaml"
    resolved.write_text(scenario.to_yaml())
    assert load_scenario(resolved) == scenario
    adapter = make_plan(scenario).vessels[0].fmu.adapter
    assert adapter is not None and adapter.given == ("x", "y", "psi", "u_r", "v_r")
    assert np.allclose(np.array(adapter.input_matrix), np.linalg.pinv(np.array(THRUSTERS)), atol=1e-15)
