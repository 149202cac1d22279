"""The vessel FMU stepped through the plant layer agrees with eq. 5 integrated here, independently.

Eq. 5 (docs/cpf-law.md): eta_dot = J(psi) nu_r + nu_c,  M nu_r_dot = tau - C(nu_r) nu_r + Phi(nu_r) phi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.plant.plant import open_plant
from cosim.plant.ports import PortBinding, PortMap
from cosim.plant.solver import SolverSettings


@dataclass(frozen=True)
class Vessel:
    m_u: float = 421.8
    m_v: float = 1008.1
    I_r: float = 690.5
    X_u: float = -0.5
    X_uu: float = -23.1
    Y_uv: float = -926.0
    Y_ur: float = 227.6
    N_r: float = -0.26
    N_rr: float = -1764.2
    u_c: float = 1.0
    v_c: float = -1.0

    def rhs(self, state: np.ndarray, tau: np.ndarray) -> np.ndarray:
        psi, nu_r = state[2], state[3:]
        u_r, v_r, r = nu_r
        J = np.array([[math.cos(psi), -math.sin(psi), 0.0], [math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, 1.0]])
        nu_c = np.array([self.u_c, self.v_c, 0.0])
        M = np.diag([self.m_u, self.m_v, self.I_r])
        C = np.array([[0.0, -self.m_v * r, 0.0], [self.m_u * r, 0.0, 0.0], [0.0, 0.0, 0.0]])
        Phi = np.array([
            [u_r, abs(u_r) * u_r, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, u_r * v_r, u_r * r, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, r, abs(r) * r],
        ])
        phi = np.array([self.X_u, self.X_uu, self.Y_uv, self.Y_ur, self.N_r, self.N_rr])
        eta_dot = J @ nu_r + nu_c
        nu_r_dot = np.linalg.solve(M, tau - C @ nu_r + Phi @ phi)
        return np.concatenate([eta_dot, nu_r_dot])


def rk4(f, x: np.ndarray, h: float) -> np.ndarray:
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def tau_at(t: float) -> np.ndarray:
    """A smooth input sequence, sampled at each macro step's start and held over it."""
    return np.array([300.0 + 200.0 * math.sin(0.1 * t), 60.0 * math.sin(0.23 * t), 25.0 * math.sin(0.17 * t + 0.5)])


def run_plant(plant, h: float, steps: int) -> np.ndarray:
    rows = [plant.outputs().copy()]
    for k in range(steps):
        t = k * h
        rows.append(plant.step(t, h, tau_at(t)).copy())
    return np.array(rows)


def run_reference(vessel: Vessel, x0: np.ndarray, h: float, steps: int, inner: int) -> np.ndarray:
    rows = [x0]
    x = x0
    for k in range(steps):
        tau = tau_at(k * h)
        for _ in range(inner):
            x = rk4(lambda s, tau=tau: vessel.rhs(s, tau), x, h / inner)
        rows.append(x)
    return np.array(rows)


H = 0.1
STEPS = 1000  # 100 s


@pytest.mark.parametrize("substeps", [1, 3])
def test_model_exchange_rk4_matches_eq5_rk4(vessel_fmu, substeps):
    with open_plant(vessel_fmu, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface="me",
                    solver=SolverSettings(method="rk4", substeps=substeps)) as plant:
        assert plant.interface == "me"
        got = run_plant(plant, H, STEPS)
        assert plant.time == pytest.approx(STEPS * H, abs=1e-9)
    expected = run_reference(Vessel(), np.zeros(6), H, STEPS, inner=substeps)
    assert np.max(np.abs(expected[:, 3])) > 1.0 and np.ptp(expected[:, 2]) > 1.0  # it really moves
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_model_exchange_cvode_matches_dop853(vessel_fmu):
    h, steps = 0.5, 200  # 100 s
    with open_plant(vessel_fmu, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface="me",
                    solver=SolverSettings(method="cvode", rtol=1e-11)) as plant:
        got = run_plant(plant, h, steps)
    vessel = Vessel()
    rows = [np.zeros(6)]
    for k in range(steps):
        tau = tau_at(k * h)
        sol = solve_ivp(lambda t, s, tau=tau: vessel.rhs(s, tau), (k * h, (k + 1) * h), rows[-1],
                        method="DOP853", rtol=1e-12, atol=1e-12)
        rows.append(sol.y[:, -1])
    np.testing.assert_allclose(got, np.array(rows), rtol=0, atol=1e-6)


def test_co_simulation_matches_eq5_rk4_at_the_fmu_internal_step(vessel_fmu):
    cs_max_step = 0.01
    with open_plant(vessel_fmu, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface="cs",
                    parameters={"cs_max_step": cs_max_step}) as plant:
        assert plant.interface == "cs"
        got = run_plant(plant, H, STEPS)
    inner = math.ceil(H / cs_max_step)
    expected = run_reference(Vessel(), np.zeros(6), H, STEPS, inner=inner)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_parameters_and_start_values_by_the_fmu_names(vessel_fmu):
    start = {"x": 5.0, "y": -3.0, "psi": 0.3, "u_r": 1.2, "v_r": -0.1, "r": 0.02}
    vessel = replace(Vessel(), m_u=500.0, u_c=0.5, v_c=0.25, N_rr=-1500.0)
    with open_plant(vessel_fmu, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, start_values=start,
                    parameters={"m_u": 500.0, "u_c": 0.5, "v_c": 0.25, "N_rr": -1500.0}) as plant:
        np.testing.assert_array_equal(plant.outputs(), list(start.values()))
        assert plant.get_variable("m_u") == 500.0
        got = run_plant(plant, H, 200)
    expected = run_reference(vessel, np.array(list(start.values())), H, 200, inner=1)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_start_time_is_the_plant_clock(vessel_fmu):
    with open_plant(vessel_fmu, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, start_time=10.0) as plant:
        assert plant.time == 10.0
        plant.step(10.0, H, (0.0, 0.0, 0.0))
        assert plant.time == 10.0 + H
        with pytest.raises(ValueError, match=r"step starts at t=10\.0 but the plant is at t=10\.1"):
            plant.step(10.0, H, (0.0, 0.0, 0.0))
        plant.step(10.1 + 1e-12, H, (0.0, 0.0, 0.0))  # within the 1e-9 relative tolerance


def test_port_map_renames_scales_and_offsets(vessel_fmu):
    """Canonical ports in other units: tau in kN, positions in km shifted by 1 km, heading in
    degrees, and a canonical 'speed' carried by the FMU's absolute surge velocity u."""
    port_map = PortMap(
        inputs={"tau_u": PortBinding("tau_u", scale=1000.0), "tau_v": PortBinding("tau_v", scale=1000.0),
                "tau_r": PortBinding("tau_r", scale=1000.0)},
        outputs={"x": PortBinding("x", scale=1e-3, offset=1.0), "y": PortBinding("y", scale=1e-3),
                 "psi": PortBinding("psi", scale=180.0 / math.pi), "speed": PortBinding("u")},
    )
    outputs = ("x", "y", "psi", "speed")
    with open_plant(vessel_fmu, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS) as plain, \
            open_plant(vessel_fmu, inputs=VESSEL_INPUTS, outputs=outputs, port_map=port_map) as mapped:
        np.testing.assert_allclose(mapped.outputs(), [1.0, 0.0, 0.0, plain.get_variable("u")], rtol=0, atol=1e-15)
        for k in range(100):
            t = k * H
            tau = tau_at(t)
            si = plain.step(t, H, tau)
            got = mapped.step(t, H, tau / 1000.0)
            expected = [si[0] * 1e-3 + 1.0, si[1] * 1e-3, si[2] * 180.0 / math.pi, plain.get_variable("u")]
            np.testing.assert_allclose(got, expected, rtol=1e-15, atol=1e-15)


def test_plants_of_one_fmu_in_one_process_are_independent(vessel_fmu):
    """A fleet opens the same FMU several times in one process (each gets its own copy of the
    binary); interleaved stepping must give each the bits it gets alone."""
    gains = (0.5, 1.0, 2.0)

    def alone(gain: float) -> np.ndarray:
        with open_plant(vessel_fmu, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS) as plant:
            return np.array([plant.step(k * H, H, gain * tau_at(k * H)).copy() for k in range(100)])

    plants = [open_plant(vessel_fmu, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, instance_name=f"v{i}")
              for i in range(len(gains))]
    try:
        together = [[], [], []]
        for k in range(100):
            for plant, gain, rows in zip(plants, gains, together):
                rows.append(plant.step(k * H, H, gain * tau_at(k * H)).copy())
    finally:
        for plant in plants:
            plant.close()
    for gain, rows in zip(gains, together):
        assert np.array(rows).tobytes() == alone(gain).tobytes()
