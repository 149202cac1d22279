"""A vessel FMU that does not speak the canonical signals, put behind the agent's `VesselPlant`.

`AdaptedVesselPlant` wraps a generic `cosim.plant.plant.Plant` whose ports are the FMU's own
signals (in the FMU's frame and units, after each port's scale and offset). Every macro step:

1. the canonical body forces (tau_u, tau_v, tau_r) go to the FMU's frame (`frames.py`): body
   forces with the FMU's signs, or, for ``input_frame: inertial``, the force rotated by the
   heading at mid-step, psi + h r / 2 (the FMU holds an inertial force over the step while the
   controller meant a body force held: the mid-step heading makes the two agree to O((h r)^2)
   instead of O(h r));
2. a linear map (an m x 3 matrix, e.g. the pseudo-inverse of a thrust configuration) makes the
   FMU's m inputs of them, when the scenario gives one;
3. the FMU steps; its pose is mapped back to the canonical frame, the heading made continuous;
4. velocities the FMU gives are mapped back (rotated into the body axes if they are inertial);
   the others come from a pose-rate estimator (`estimators.py`), rotated into the body axes;
5. the scenario's current is subtracted from them when ``subtract_current`` says so.

The start check compares the canonical outputs an FMU gives after initialisation with the
scenario's initial state (`check_start`); it runs for bare plants too, once, at no cost per step.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from agents.vessel_agent import VESSEL_OUTPUTS
from cosim.adapters.estimators import DifferenceSettings, KalmanSettings, pose_rate_estimator
from cosim.adapters.frames import TWO_PI, Frame, continuous
from cosim.errors import FmuError
from cosim.plant.plant import Plant

START_TOLERANCE = 1e-6  # relative to max(1, |value|): start values go through scales and unit changes
StartCheck = Literal["error", "warn", "accept"]
_LOGGER = logging.getLogger("cosim.adapters")


@dataclass(frozen=True)
class AdapterSettings:
    """How one FMU's signals map onto the canonical ones (plain values, resolved from the scenario).

    ``given`` lists the output slots the FMU gives, in canonical order; x, y and psi always, and
    u_r with v_r, and r, unless they are estimated. ``current`` is the scenario's current
    (canonical inertial, m/s) to subtract from the velocities, or None to give them as they are.
    """

    frame: Frame
    angle_unit: float  # rad per FMU angle unit (heading, yaw rate)
    input_frame: Literal["body", "inertial"]
    input_matrix: tuple[tuple[float, float, float], ...] | None  # m x 3, FMU inputs = M (FMU-frame forces)
    velocity_frame: Literal["body", "inertial"]
    given: tuple[str, ...]
    estimator: KalmanSettings | DifferenceSettings | None
    current: tuple[float, float] | None


def fmu_frame_state(settings: AdapterSettings, state: Sequence[float]) -> dict[str, float]:
    """A canonical state (x, y, psi, u_r, v_r, r) as the FMU's six output slots, in its frame and
    angle unit (before any port's scale and offset): what the FMU's outputs read in that state."""
    frame, unit, s = settings.frame, settings.angle_unit, settings.frame.sense
    x, y, psi, u, v, r = state
    c, sn = math.cos(psi), math.sin(psi)
    if settings.current is not None:  # the FMU's velocities include the current the adapter takes off
        u_c, v_c = settings.current
        u, v = u + c * u_c + sn * v_c, v - sn * u_c + c * v_c
    x_f, y_f = frame.vector_to_fmu(x, y)
    if settings.velocity_frame == "body":
        u_f, v_f = u, s * v
    else:
        u_f, v_f = frame.vector_to_fmu(c * u - sn * v, sn * u + c * v)
    return {"x": x_f, "y": y_f, "psi": frame.heading_to_fmu(psi) / unit, "u_r": u_f, "v_r": v_f, "r": s * r / unit}


class _Outputs(list):
    """The canonical outputs of one step: a list of floats that the agent reads with tolist()."""

    __slots__ = ()

    def tolist(self) -> list[float]:
        return self


class AdaptedVesselPlant:
    """A generic plant over the FMU's own signals, as a `VesselPlant` over the canonical ones."""

    def __init__(
        self,
        plant: Plant,
        settings: AdapterSettings,
        initial: Sequence[float],
        start_check: StartCheck,
        vessel_id: str,
        variables: Mapping[str, str],
    ) -> None:
        """``initial`` is the scenario's canonical initial state; ``variables`` names the FMU
        variable of each output slot the FMU gives (for the start check's message)."""
        self._plant = plant
        frame = settings.frame
        self._sense = frame.sense
        (self._a11, self._a12), (self._a21, self._a22) = frame.axes
        self._offset = frame.heading_offset
        self._unit = settings.angle_unit
        self._inertial_inputs = settings.input_frame == "inertial"
        self._matrix = settings.input_matrix
        given = settings.given
        self._uv = (given.index("u_r"), given.index("v_r")) if "u_r" in given else None
        self._r = given.index("r") if "r" in given else None
        self._inertial_velocity = settings.velocity_frame == "inertial"
        self._current = settings.current
        self._psi = initial[2]  # the continuous heading: the first reading is taken nearest the scenario's

        raw = plant.outputs().tolist()
        pose = self._pose(raw)
        actual = dict(zip(("x", "y", "psi"), pose))
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        u0, v0, r0 = initial[3:6]
        if self._current is not None:
            u_c, v_c = self._current
            u0, v0 = u0 + c * u_c + sn * v_c, v0 - sn * u_c + c * v_c
        self._estimator = None
        self._start_rates = (c * u0 - sn * v0, sn * u0 + c * v0, r0)  # over ground, from the scenario
        if settings.estimator is not None:
            self._estimator = pose_rate_estimator(settings.estimator, pose, self._start_rates)
        outputs = self._outputs(raw, pose, None)
        actual |= {slot: outputs[VESSEL_OUTPUTS.index(slot)] for slot in given if slot not in actual}
        check_start(plant, vessel_id, start_check, initial, actual, carriers(settings, variables), continuous_heading=True)
        self._last = outputs
        self._r_now = outputs[5]

    # -- the VesselPlant protocol -----------------------------------------------------------

    def outputs(self) -> _Outputs:
        return self._last

    def step(self, t: float, h: float, inputs: Sequence[float]) -> _Outputs:
        tau_u, tau_v, tau_r = inputs
        s = self._sense
        if self._inertial_inputs:
            psi = self._psi + 0.5 * h * self._r_now
            c, sn = math.cos(psi), math.sin(psi)
            f_x, f_y = c * tau_u - sn * tau_v, sn * tau_u + c * tau_v
            forces = (self._a11 * f_x + self._a12 * f_y, self._a21 * f_x + self._a22 * f_y, s * tau_r)
        else:
            forces = (tau_u, s * tau_v, s * tau_r)
        if self._matrix is not None:
            f0, f1, f2 = forces
            forces = [m0 * f0 + m1 * f1 + m2 * f2 for m0, m1, m2 in self._matrix]
        raw = self._plant.step(t, h, forces).tolist()
        outputs = self._outputs(raw, self._pose(raw), h)
        self._last = outputs
        self._r_now = outputs[5]
        return outputs

    def close(self) -> None:
        self._plant.close()

    # -- what it is: the wrapped plant's, so callers treat both alike ----------------------

    @property
    def plant(self) -> Plant:
        """The generic plant over the FMU's own signals."""
        return self._plant

    @property
    def path(self) -> Path:
        return self._plant.path

    @property
    def fmi_version(self) -> int:
        return self._plant.fmi_version

    @property
    def interface(self) -> Literal["me", "cs"]:
        return self._plant.interface

    @property
    def time(self) -> float:
        return self._plant.time

    def __enter__(self) -> AdaptedVesselPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- FMU signals -> canonical -------------------------------------------------------------

    def _pose(self, raw: list[float]) -> tuple[float, float, float]:
        x_f, y_f, psi_f = raw[0], raw[1], raw[2]
        x = self._a11 * x_f + self._a21 * y_f
        y = self._a12 * x_f + self._a22 * y_f
        psi = continuous(self._sense * (psi_f * self._unit - self._offset), self._psi)
        self._psi = psi
        return x, y, psi

    def _outputs(self, raw: list[float], pose: tuple[float, float, float], h: float | None) -> _Outputs:
        x, y, psi = pose
        c, sn = math.cos(psi), math.sin(psi)
        s = self._sense
        rates = self._start_rates
        if self._estimator is not None and h is not None:
            rates = self._estimator.update(h, pose)
        if self._uv is not None:
            a, b = raw[self._uv[0]], raw[self._uv[1]]
            if self._inertial_velocity:
                x_dot, y_dot = self._a11 * a + self._a21 * b, self._a12 * a + self._a22 * b
                u, v = c * x_dot + sn * y_dot, -sn * x_dot + c * y_dot
            else:
                u, v = a, s * b
        else:
            u, v = c * rates[0] + sn * rates[1], -sn * rates[0] + c * rates[1]
        r = s * raw[self._r] * self._unit if self._r is not None else rates[2]
        if self._current is not None:
            u_c, v_c = self._current
            u, v = u - (c * u_c + sn * v_c), v - (-sn * u_c + c * v_c)
        return _Outputs((x, y, psi, u, v, r))


def carriers(settings: AdapterSettings, variables: Mapping[str, str]) -> dict[str, tuple[str, ...]]:
    """The FMU variables each canonical output is made of (canonical x is north in NED, ...)."""
    (a11, a12), (a21, a22) = settings.frame.axes
    found = {
        "x": tuple(variables[slot] for slot, a in (("x", a11), ("y", a21)) if a != 0.0),
        "y": tuple(variables[slot] for slot, a in (("x", a12), ("y", a22)) if a != 0.0),
        "psi": (variables["psi"],),
    }
    if "u_r" in variables:
        if settings.velocity_frame == "inertial":
            found["u_r"] = found["v_r"] = (variables["u_r"], variables["v_r"])
        else:
            found["u_r"], found["v_r"] = (variables["u_r"],), (variables["v_r"],)
    if "r" in variables:
        found["r"] = (variables["r"],)
    return found


def check_start(
    plant: Plant,
    vessel_id: str,
    mode: StartCheck,
    initial: Sequence[float],
    actual: Mapping[str, float],
    carriers: Mapping[str, tuple[str, ...]],
    continuous_heading: bool = False,
) -> None:
    """Compare the canonical outputs an FMU gives after initialisation (``actual``, by slot;
    ``carriers`` names the FMU variables each is read from) with the scenario's initial state;
    on a difference, fail (``error``), log a warning (``warn``) or go on silently (``accept``):
    in the last two the vessel starts from the FMU's own state. With ``continuous_heading`` psi
    is compared modulo 2 pi (the adapter takes the branch nearest the scenario's heading)."""
    if mode == "accept":
        return
    for slot, value in actual.items():
        expected = initial[VESSEL_OUTPUTS.index(slot)]
        difference = value - expected
        if slot == "psi" and continuous_heading:
            difference = math.remainder(difference, TWO_PI)
        if abs(difference) <= START_TOLERANCE * max(1.0, abs(expected)):
            continue
        names = carriers[slot]
        read = f"FMU output {names[0]!r} gives" if len(names) == 1 else (
            "FMU outputs " + " and ".join(repr(name) for name in names) + " give"
        )
        problem = (
            f"{plant.path}: vessel {vessel_id}: after initialisation {read} {slot} = {value:.9g}, "
            f"but the scenario starts it at {slot} = {expected:.9g}"
        )
        if mode == "error":
            raise FmuError(
                f"{problem} (does the FMU ignore start values? fmu.start_check: warn or accept "
                "starts from the FMU's own state)"
            )
        _LOGGER.warning("%s; going on from the FMU's own state (fmu.start_check: warn)", problem)
