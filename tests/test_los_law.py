"""The LOS baseline in closed loop with the paper's vessel (eq. 5 written out here, not taken
from the library), stepped like an agent: tau held over each h, then the law advanced.

The strong checks: plain LOS on a straight line in a cross current settles at the offset its
geometry predicts, e = delta tan(asin(v_c / u_d)), and ILOS removes it.
"""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from agents.cpf.model import PAPER_VESSEL as P
from agents.errors import ControllerSettingsError
from agents.los.fleet import LosFleet
from agents.los.law import LOS_RECORD_FIELDS, LosSettings, build_los
from agents.paths import Circle, DesiredPath, Line, wrap_angle

H = 0.1
EAST = Line((0.0, 0.0), 0.0)
DEFAULTS = LosSettings()
PLAIN = dataclasses.replace(DEFAULTS, sigma_y=0.0)
E, U_R = 3, 3  # columns of e_cross in the records (after eta_d) and of u_r in the plant states


def plant_field(state: np.ndarray, tau: np.ndarray, nu_c: tuple[float, float]) -> np.ndarray:
    """Eq. 5 component by component: eta_dot = J nu_r + nu_c, M nu_r_dot = tau - C nu_r + damping."""
    _, _, psi, u, v, r = state
    c, s = math.cos(psi), math.sin(psi)
    force = np.array((
        tau[0] + P.m_v * r * v + P.X_u * u + P.X_uu * abs(u) * u,
        tau[1] - P.m_u * r * u + P.Y_uv * u * v + P.Y_ur * u * r,
        tau[2] + P.N_r * r + P.N_rr * abs(r) * r,
    ))
    eta_dot = np.array((c * u - s * v + nu_c[0], s * u + c * v + nu_c[1], r))
    return np.concatenate((eta_dot, force / np.array((P.m_u, P.m_v, P.I_r))))


def simulate(
    settings: LosSettings, path: DesiredPath, start: tuple[float, float, float], duration: float,
    current: tuple[float, float] = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(records, tau, plant states) per tick, from `start` = (x, y, psi) at rest."""
    law = build_los(settings, path)
    state = np.array((*start, 0.0, 0.0, 0.0))
    records, taus, states = [], [], []
    for tick in range(round(duration / H) + 1):
        tau, record = law.control(tick * H, state.tolist(), [])
        records.append(record), taus.append(tau), states.append(state)
        held = np.array(tau)
        k1 = plant_field(state, held, current)
        k2 = plant_field(state + 0.5 * H * k1, held, current)
        k3 = plant_field(state + 0.5 * H * k2, held, current)
        k4 = plant_field(state + H * k3, held, current)
        state = state + H / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        law.advance(H)
    return np.array(records), np.array(taus), np.array(states)


def after(seconds: float) -> slice:
    return slice(round(seconds / H), None)


@pytest.mark.parametrize("settings", [DEFAULTS, PLAIN], ids=["ilos", "plain"])
def test_straight_line_from_10_m_off(settings: LosSettings) -> None:
    # Measured with the defaults: |e| < 0.1 m for good from 50.3 s (ILOS), 60.0 s (plain LOS).
    records, taus, states = simulate(settings, EAST, (0.0, 10.0, 0.0), 120.0)
    assert np.abs(records[after(70.0), E]).max() < 0.1
    assert np.abs(records[-1, E]) < 0.01
    assert np.abs(states[after(70.0), U_R] - settings.u_d).max() < 1e-3
    assert np.all(taus[:, 1] == 0.0)  # LOS never uses the sway input


def test_cross_current_on_a_line_plain_los_offset_and_ilos_removes_it() -> None:
    current = (0.0, 0.1)  # pushes to the left of the path: e > 0
    plain = simulate(PLAIN, EAST, (0.0, 0.0, 0.0), 400.0, current)[0]
    ilos = simulate(DEFAULTS, EAST, (0.0, 0.0, 0.0), 400.0, current)[0]
    # Plain LOS holds the course whose cross-track ground speed is zero: U sin(atan(e/delta)) = v_c.
    predicted = DEFAULTS.delta * math.tan(math.asin(current[1] / DEFAULTS.u_d))
    assert plain[-1, E] == pytest.approx(predicted, rel=1e-3)
    assert np.abs(ilos[after(100.0), E]).max() < 0.01  # measured: below 0.1 m from 24.4 s
    assert abs(ilos[-1, E]) < 1e-4


def test_ilos_on_a_30_m_circle_in_a_weak_current_beats_plain_los() -> None:
    circle, start, two_laps = Circle(30.0), (40.0, 0.0, math.pi / 2), 4 * math.pi * 30.0 / DEFAULTS.u_d
    plain = simulate(PLAIN, circle, start, two_laps, (0.1, 0.0))[0]
    ilos = simulate(DEFAULTS, circle, start, two_laps, (0.1, 0.0))[0]
    last_lap = after(two_laps / 2)
    # Measured over the second lap: max |e| 0.79 m (plain LOS), 0.18 m (ILOS).
    assert np.abs(ilos[last_lap, E]).max() < 0.25
    assert np.abs(plain[last_lap, E]).max() > 3 * np.abs(ilos[last_lap, E]).max()


def test_saturation_and_anti_windup() -> None:
    # Facing away from the path, 10 m off, with small limits: both commands saturate for seconds.
    settings = dataclasses.replace(DEFAULTS, tau_u_max=20.0, tau_r_max=15.0, kd_u=50.0)
    records, taus, states = simulate(settings, EAST, (0.0, 10.0, math.pi), 300.0)
    assert np.abs(taus[:, 0]).max() == 20.0 and np.abs(taus[:, 2]).max() == 15.0
    assert np.count_nonzero(np.abs(taus[:, 0]) == 20.0) > 50
    assert np.count_nonzero(np.abs(taus[:, 2]) == 15.0) > 50
    # Integrators that kept running through saturation overshoot u to 0.68 m/s and leave e at
    # several metres after 150 s; frozen, they give 0.5016 m/s and e below 1e-3 m.
    assert states[:, U_R].max() < 1.02 * settings.u_d
    assert np.abs(records[after(150.0), E]).max() < 1e-3


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"u_d": 0}, "LOS setting u_d must be a positive finite number, got 0"),
        ({"delta": math.inf}, "LOS setting delta must be a positive finite number, got inf"),
        ({"k_s": -0.5}, "LOS setting k_s must be a positive finite number, got -0.5"),
        ({"sigma_y": -0.1}, "LOS setting sigma_y must be a non-negative finite number, got -0.1"),
        ({"ki_psi": math.nan}, "LOS setting ki_psi must be a non-negative finite number, got nan"),
        ({"tau_r_max": "200"}, "LOS setting tau_r_max must be a positive finite number, got '200'"),
        ({"kp_u": True}, "LOS setting kp_u must be a positive finite number, got True"),
        ({"gamma0": math.nan}, "LOS setting gamma0 must be a finite number, got nan"),
        ({"R": 0.0}, "LOS setting R must be a positive finite number, got 0.0"),
    ],
)
def test_bad_settings(changes: dict, message: str) -> None:
    with pytest.raises(ControllerSettingsError, match=f"^{re.escape(message)}$"):
        LosSettings(**changes)


def decoded(record: list[float]) -> dict[str, list[float]]:
    """The record split into its declared fields, in order."""
    fields, start = {}, 0
    for name, length in LOS_RECORD_FIELDS.items():
        fields[name], start = record[start:start + length], start + length
    assert start == len(record)
    return fields


def test_record_layout_and_no_messages() -> None:
    settings = LosSettings(gamma0=12.0, R=4 / 3)
    circle = Circle(40.0)
    outputs = [45.0, 3.0, 2.0, 0.3, 0.01, 0.02]
    law = build_los(settings, circle)
    assert law.message_size == 0 and tuple(law.message(0.0)) == ()
    assert list(law.record_fields.items()) == [
        ("eta_d", 3), ("e_cross", 1), ("s_along", 1), ("gamma", 1), ("gamma_dot", 1), ("xi", 1),
        ("chi_d", 1), ("psi_err", 1), ("u_err", 1), ("y_int", 1),
    ]
    tau, record = law.control(0.0, outputs, [])
    assert len(tau) == 3
    r = decoded(record)
    assert r["eta_d"] == list(circle.evaluate_flat(12.0)[:3])
    assert (r["gamma"], r["xi"], r["u_err"], r["y_int"]) == ([12.0], [12.0 / (4 / 3)], [settings.u_d - 0.3], [0.0])
    assert r["psi_err"][0] == pytest.approx(wrap_angle(r["chi_d"][0] - 2.0 - math.atan2(0.01, 0.3)), abs=1e-15)
    # Neighbour messages change nothing: LOS does not cooperate.
    other = build_los(settings, circle)
    assert other.control(0.0, outputs, [[1.0], [-7.0]]) == (tau, record)


def test_two_identical_runs_are_bit_identical() -> None:
    runs = [simulate(DEFAULTS, Circle(30.0), (40.0, 5.0, 2.0), 60.0, (0.1, -0.05)) for _ in range(2)]
    for first, second in zip(*runs, strict=True):
        assert first.tobytes() == second.tobytes()


def test_fleet_xi_spread() -> None:
    fleet = LosFleet()
    assert fleet.fields == {"xi_spread": 1}
    where = [{"xi": slice(1, 2), "eta_d": slice(2, 5)}, {"xi": slice(6, 7)}, {"xi": slice(0, 1)}]
    evaluate = fleet.packed(where)
    assert evaluate([4.0, 1.5, 0.0, 0.0, 0.0, 0.0, -2.5]) == [6.5]
    assert fleet.packed(where[:1])([0.0, 1.5]) == [0.0]
    with pytest.raises(ValueError, match=r"^record field 'xi' has length 3, expected 1$"):
        fleet.packed([{"xi": slice(2, 5)}])


def test_los_package_stands_alone() -> None:
    code = (
        "import sys, agents.los.law, agents.los.fleet; "
        "print([m for m in sys.modules if m == 'cosim' or m.startswith('cosim.')])"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
