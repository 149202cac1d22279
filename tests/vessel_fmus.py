"""Third-party-style vessel FMUs for the adapter tests, generated with pythonfmu into a folder.

Each is an FMI 2.0 co-simulation FMU of the same vessel as the project's own (eq. 5, integrated
by `agents.cpf.model.plant_rhs` with classical RK4, inputs held over the step, the paper's
parameters as FMU parameters) but in a convention of its own:

- ``frame``: ``"ned"`` (north, east, heading clockwise from north, sway to starboard) or
  ``"paper"`` (the canonical x, y, heading counter-clockwise from x, sway to port). Eq. 5 is
  the same equation in both frames, so the FMU integrates it in its own;
- ``inputs``: body forces (X, Y, N), inertial forces (force along its two axes, and N), or
  thruster forces f with tau = T f for a thrust configuration T;
- ``velocities``: ``"body"``, its body velocities relative to the water (as eq. 5 has them);
  ``"inertial"``, the rates of its pose over ground (p_dot = J nu_r + nu_c, psi_dot); None: none;
- ``degrees``: heading in degrees (and yaw rate in deg/s), ``wrap``: heading in [0, 360) deg;
- ``start``: how it takes its initial pose: ``"outputs"``, start values of its outputs (as the
  project's own FMU); ``"ignored"``, it declares them but starts at its origin whatever they
  are; ``"parameters"``, from parameters named after its pose outputs with a ``0`` (its outputs
  then take no start value).

The FMUs are built by pythonfmu's command line in a subprocess, so nothing of the build stays
in the test process (pythonfmu imports the script to describe it).
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

NAMES = {
    "ned": {
        "pose": ("north", "east", "heading"),
        "velocity": ("surge", "sway", "yaw_rate"),
        "rates": ("north_dot", "east_dot", "heading_dot"),
        "body": ("X", "Y", "N"),
        "inertial": ("F_north", "F_east", "M_z"),
        "current": ("current_north", "current_east"),
    },
    "paper": {
        "pose": ("px", "py", "heading"),
        "velocity": ("surge", "sway", "yaw_rate"),
        "rates": ("x_dot", "y_dot", "heading_dot"),
        "body": ("X", "Y", "N"),
        "inertial": ("F_x", "F_y", "M_z"),
        "current": ("current_x", "current_y"),
    },
}


@dataclass(frozen=True)
class VesselFmu:
    """What a test needs to know of a generated FMU to write its port map."""

    path: Path
    frame: str
    inputs: str
    velocities: str | None
    degrees: bool
    thrusters: tuple[tuple[float, ...], ...] | None
    names: dict[str, tuple[str, ...]]
    wrap: bool

    @property
    def input_names(self) -> tuple[str, ...]:
        if self.inputs == "thrusters":
            return tuple(f"thrust_{i}" for i in range(len(self.thrusters[0])))
        return self.names[self.inputs]

    def port_map(self, estimator: str | None = None) -> str:
        """The scenario's port_map for this FMU (a YAML flow mapping), velocities estimated by
        `estimator` (a YAML flow mapping) when the FMU gives none."""
        x, y, psi = self.names["pose"]
        keys = [f"frame: {self.frame}", f"angle_unit: {'deg' if self.degrees else 'rad'}"]
        if self.wrap:
            keys.append("wrapped_heading: true")
        if self.inputs == "inertial":
            keys.append("input_frame: inertial")
        if self.inputs == "thrusters":
            keys.append("inputs: null")
            matrix = "[" + ", ".join("[" + ", ".join(repr(v) for v in row) + "]" for row in self.thrusters) + "]"
            keys.append(f"allocation: {{variables: [{', '.join(self.input_names)}], thrust_configuration: {matrix}}}")
        else:
            a, b, c = self.input_names
            keys.append(f"inputs: {{tau_u: {a}, tau_v: {b}, tau_r: {c}}}")
        if self.velocities:
            u, v, r = self.names["velocity" if self.velocities == "body" else "rates"]
            if self.velocities == "inertial":
                keys.append("velocity_frame: inertial")
            keys.append(f"outputs: {{x: {x}, y: {y}, psi: {psi}, u_r: {u}, v_r: {v}, r: {r}}}")
        else:
            keys.append(f"outputs: {{x: {x}, y: {y}, psi: {psi}, u_r: null, v_r: null, r: null}}")
            keys.append(f"velocity_estimator: {estimator or '{type: kalman}'}")
        return "{" + ", ".join(keys) + "}"

    def current_parameters(self) -> str:
        a, b = self.names["current"]
        return f"{{u_c: {a}, v_c: {b}}}"


TEMPLATE = '''\
"""{doc}"""
import math

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real

from agents.cpf.model import PAPER_VESSEL, VesselParameters, plant_rhs

INPUTS = {inputs!r}
VELOCITIES = {velocities!r}
DEGREES = {degrees!r}
WRAP = {wrap!r}
START = {start!r}
THRUSTERS = {thrusters!r}
NAMES = {names!r}


def _initial_name(name):
    return name[:-4] + "0_deg" if name.endswith("_deg") else name + "0"


PARAMETERS = ("m_u", "m_v", "I_r", "X_u", "X_uu", "Y_uv", "Y_ur", "N_r", "N_rr")


class {cls}(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.state = [0.0] * 6  # its own frame: p1, p2, heading (rad), u, v, r (rad/s)
        self.command = [0.0] * (len(THRUSTERS[0]) if THRUSTERS else 3)
        for name in PARAMETERS:
            setattr(self, name, getattr(PAPER_VESSEL, name))
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.current = [0.0, 0.0]
        for i, name in enumerate(NAMES["current"]):
            self.register_variable(Real(
                name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                getter=lambda i=i: self.current[i], setter=lambda value, i=i: self._set(self.current, i, value)))
        inputs = [f"thrust_{{i}}" for i in range(len(self.command))] if THRUSTERS else NAMES[INPUTS]
        for i, name in enumerate(inputs):
            self.register_variable(Real(
                name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                getter=lambda i=i: self.command[i], setter=lambda value, i=i: self._set(self.command, i, value)))
        outputs = list(NAMES["pose"]) + (list(NAMES["velocity" if VELOCITIES == "body" else "rates"]) if VELOCITIES else [])
        for i, name in enumerate(outputs):
            derived = START == "parameters" or (VELOCITIES == "inertial" and i >= 3)
            self.register_variable(Real(
                name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.calculated if derived else Fmi2Initial.exact, getter=lambda i=i: self._read(i),
                setter=None if derived else lambda value, i=i: self._write(i, value)))
        self.pose0 = [0.0, 0.0, 0.0]
        if START == "parameters":
            for i, name in enumerate(NAMES["pose"]):
                self.register_variable(Real(
                    _initial_name(name), causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                    getter=lambda i=i: self.pose0[i], setter=lambda value, i=i: self._set(self.pose0, i, value)))

    @staticmethod
    def _set(target, i, value):
        target[i] = float(value)

    def _read(self, i):
        value = self.state[i]
        if VELOCITIES == "inertial" and i in (3, 4, 5):
            value = self._rhs(np.array(self.state))[i - 3]
        if i in (2, 5) and DEGREES:
            value = math.degrees(value)
        if i == 2 and WRAP:
            value %= 360.0 if DEGREES else 2.0 * math.pi
        return value

    def _write(self, i, value):
        self.state[i] = math.radians(value) if i in (2, 5) and DEGREES else float(value)

    def exit_initialization_mode(self):
        if START == "ignored":
            self.state = [0.0] * 6
        if START == "parameters":
            for i, value in enumerate(self.pose0):
                self._write(i, value)
        self.vessel = VesselParameters(**{{name: getattr(self, name) for name in PARAMETERS}})

    def _forces(self, psi):
        if THRUSTERS:
            return np.array(THRUSTERS) @ np.array(self.command)
        if INPUTS == "inertial":
            c, s = math.cos(psi), math.sin(psi)
            f1, f2, n = self.command
            return np.array((c * f1 + s * f2, -s * f1 + c * f2, n))
        return np.array(self.command)

    def _rhs(self, x):
        eta_dot, nu_dot = plant_rhs(x[:3], x[3:], self._forces(x[2]), np.array(self.current), self.vessel)
        return np.concatenate((eta_dot, nu_dot))

    def do_step(self, current_time, step_size):
        x, h = np.array(self.state), step_size
        k1 = self._rhs(x)
        k2 = self._rhs(x + 0.5 * h * k1)
        k3 = self._rhs(x + 0.5 * h * k2)
        k4 = self._rhs(x + h * k3)
        self.state = (x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)).tolist()
        return True
'''


def build_vessel_fmu(
    folder: Path,
    name: str,
    *,
    frame: str = "ned",
    inputs: str = "inertial",
    velocities: str | None = None,
    degrees: bool = True,
    wrap: bool = True,
    start: str = "outputs",
    thrusters: tuple[tuple[float, ...], ...] | None = None,
) -> VesselFmu:
    """Write and build one vessel FMU; `name` (a Python identifier) names its script and class,
    which must differ between the FMUs one process loads (pythonfmu imports them by name)."""
    if (inputs == "thrusters") != (thrusters is not None):
        raise ValueError("thruster inputs need a thrust configuration, and only they take one")
    cls = "".join(part.capitalize() for part in name.split("_"))
    names = dict(NAMES[frame])
    names["pose"] = (*names["pose"][:2], names["pose"][2] + ("_deg" if degrees else ""))
    doc = f"Vessel of eq. 5 in frame {frame}, {inputs} inputs, velocities {velocities}, degrees {degrees}."
    script = folder / f"{name}.py"
    script.write_text(TEMPLATE.format(
        doc=doc, inputs=inputs, velocities=velocities, degrees=degrees, wrap=wrap,
        start=start, thrusters=thrusters, names=names, cls=cls,
    ))
    out = folder / "fmus"
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(out)],
        check=True, capture_output=True, timeout=120,
    )
    return VesselFmu(out / f"{cls}.fmu", frame, inputs, velocities, degrees, thrusters, names, wrap)
