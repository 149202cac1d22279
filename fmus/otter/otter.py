"""Fossen's Otter USV in 3 DOF (surge, sway, yaw) as an FMI 2.0 co-simulation slave for pythonfmu.

Deliberately in its own conventions, not the project's: the NED frame (x north, y east, z
down), heading in degrees clockwise from north, body forces in, position and heading out, and
its own variable names. The equations (T. I. Fossen, Handbook of Marine Craft Hydrodynamics
and Motion Control, 2nd ed., 2021, the Otter's 3-DOF model with linear damping), with
nu_r = (u_r, v_r, r) the body velocity relative to a constant irrotational current:

    d/dt (north, east, psi) = R(psi) nu_r + (current_north, current_east, 0)
    M d/dt nu_r + C(nu_r) nu_r + D nu_r = tau = (X_cmd, Y_cmd, N_cmd)

    R(psi) = [[cos psi, -sin psi, 0], [sin psi, cos psi, 0], [0, 0, 1]]
    M = [[M11, 0, 0], [0, M22, M23], [0, M23, M33]],   D = diag(D11, D22, D33)
    C(nu) = [[0, 0, -(M22 v + M23 r)], [0, 0, M11 u], [M22 v + M23 r, -M11 u, 0]]

C is the rigid-body plus added-mass Coriolis-centripetal matrix of this M (skew-symmetric, so it
does no work). With a constant current, the rigid-body and added-mass terms in nu and nu_r
combine into this one equation in nu_r (Fossen's Property 8.1). The hull starts at the pose
(north0, east0, heading0_deg) at rest relative to the water, i.e. drifting with the current.

doStep(h) integrates with classical RK4 in ceil(h / max_step) equal sub-steps, inputs held.
The heading output is not wrapped: it runs on continuously past 360 and below 0 degrees.

Only the standard library is used here, so the FMU runs wherever pythonfmu's loader does.
"""

from __future__ import annotations

import math
from xml.etree import ElementTree

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

#: Fossen's published Otter values: mass and added mass, linear damping (name: value, unit, text).
OTTER_PARAMETERS = {
    "M11": (85.5, "kg", "surge mass including added mass"),
    "M22": (162.5, "kg", "sway mass including added mass"),
    "M23": (12.25, "kg.m", "sway-yaw coupling of mass and added mass"),
    "M33": (42.65, "kg.m2", "yaw inertia including added inertia"),
    "D11": (77.55, "kg/s", "linear surge damping"),
    "D22": (162.5, "kg/s", "linear sway damping"),
    "D33": (42.65, "kg.m2/s", "linear yaw damping"),
}
INPUTS = {
    "X_cmd": ("N", "surge force, body frame"),
    "Y_cmd": ("N", "sway force, body frame (positive to starboard)"),
    "N_cmd": ("N.m", "yaw moment (positive turns the bow to starboard, clockwise seen from above)"),
}
OUTPUTS = {  # name: state slot, factor from the state's SI value, unit, text
    "north": (0, 1.0, "m", "position north of the origin"),
    "east": (1, 1.0, "m", "position east of the origin"),
    "heading_deg": (2, 180.0 / math.pi, "deg", "heading clockwise from north, not wrapped"),
}
OTHER_PARAMETERS = {
    "current_north": (0.0, "m/s", "constant current over ground, north component"),
    "current_east": (0.0, "m/s", "constant current over ground, east component"),
    "north0": (0.0, "m", "initial position north"),
    "east0": (0.0, "m", "initial position east"),
    "heading0_deg": (0.0, "deg", "initial heading clockwise from north"),
    "max_step": (0.01, "s", "largest internal RK4 step: doStep(h) takes ceil(h / max_step) equal sub-steps"),
}
#: SI base-unit exponents (and a factor) of every unit above, for the modelDescription.
UNITS = {
    "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2}, "m": {"m": 1},
    "deg": {"rad": 1, "factor": math.pi / 180.0}, "kg": {"kg": 1}, "kg.m": {"kg": 1, "m": 1},
    "kg.m2": {"kg": 1, "m": 2}, "kg/s": {"kg": 1, "s": -1}, "kg.m2/s": {"kg": 1, "m": 2, "s": -1},
    "m/s": {"m": 1, "s": -1}, "s": {"s": 1},
}
#: Relative slack on h / max_step before another sub-step is taken (0.1 / 0.01 is 10.000000000000002).
STEP_SLACK = 1e-9


class Otter(Fmi2Slave):
    author = "cosim-fleet"
    description = (
        "Otter USV, 3 DOF, NED frame: body forces X_cmd, Y_cmd [N] and yaw moment N_cmd [N.m] in; "
        "north, east [m] and heading_deg [deg, clockwise from north] out; constant current"
    )

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.X_cmd = self.Y_cmd = self.N_cmd = 0.0
        for name, (value, _, _) in (OTTER_PARAMETERS | OTHER_PARAMETERS).items():
            setattr(self, name, value)
        self._state: list[float] | None = None  # north, east, psi [rad], u_r, v_r, r once initialised
        self._units: dict[str, str] = {}
        for name, (unit, text) in INPUTS.items():
            self._register(name, unit, text, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
        for name, (slot, factor, unit, text) in OUTPUTS.items():
            self._register(name, unit, text, causality=Fmi2Causality.output,
                           variability=Fmi2Variability.continuous, getter=self._output(slot, factor))
        for name, (_, unit, text) in (OTTER_PARAMETERS | OTHER_PARAMETERS).items():
            self._register(name, unit, text, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)

    def _register(self, name: str, unit: str, text: str, **options) -> None:
        self._units[name] = unit
        self.register_variable(Real(name, description=f"{text} [{unit}]", **options))

    def to_xml(self, model_options: dict[str, str] | None = None) -> ElementTree.Element:
        """pythonfmu's description, completed: units, and the outputs as initial unknowns
        (FMI 2.0 lists every output computed in initialization mode there)."""
        root = super().to_xml(model_options or {})
        definitions = ElementTree.Element("UnitDefinitions")
        for unit in sorted(set(self._units.values())):
            element = ElementTree.SubElement(definitions, "Unit", name=unit)
            ElementTree.SubElement(element, "BaseUnit", {key: repr(value) if isinstance(value, float) else str(value)
                                                        for key, value in UNITS[unit].items()})
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, definitions)
        for variable in root.find("ModelVariables"):
            variable.find("Real").set("unit", self._units[variable.get("name")])
        structure = root.find("ModelStructure")
        initial = ElementTree.SubElement(structure, "InitialUnknowns")
        for unknown in structure.find("Outputs"):
            ElementTree.SubElement(initial, "Unknown", index=unknown.get("index"))
        return root

    # -- FMI ----------------------------------------------------------------------------------

    def exit_initialization_mode(self) -> None:
        problem = self._parameter_problem()
        if problem is not None:
            self.log(problem, Fmi2Status.error)
            raise ValueError(problem)
        self._state = self._initial_state()

    def _parameter_problem(self) -> str | None:
        for name in (*OTTER_PARAMETERS, "max_step"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                return f"parameter {name} must be a finite number > 0, got {value!r}"
        for name in OTHER_PARAMETERS:
            if not math.isfinite(getattr(self, name)):
                return f"parameter {name} must be finite, got {getattr(self, name)!r}"
        if not self.M22 * self.M33 - self.M23 * self.M23 > 0.0:
            return "M22 M33 - M23^2 must be > 0 (M positive definite)"
        return None

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._state is None:
            self._state = self._initial_state()
        count = max(1, math.ceil(step_size / self.max_step - STEP_SLACK))
        h = step_size / count
        tau = (self.X_cmd, self.Y_cmd, self.N_cmd)
        state = self._state
        for _ in range(count):
            state = self._rk4(state, tau, h)
        if not all(math.isfinite(x) for x in state):
            self.log(f"the state is no longer finite at t = {current_time + step_size!r}: {state!r}", Fmi2Status.error)
            return False
        self._state = state
        return True

    # -- the model --------------------------------------------------------------------------

    def _initial_state(self) -> list[float]:
        return [self.north0, self.east0, math.radians(self.heading0_deg), 0.0, 0.0, 0.0]

    def _output(self, slot: int, scale: float):
        def read() -> float:
            state = self._state if self._state is not None else self._initial_state()
            return state[slot] * scale

        return read

    def _rates(self, state: list[float], tau: tuple[float, float, float]) -> list[float]:
        _, _, psi, u, v, r = state
        m11, m22, m23, m33 = self.M11, self.M22, self.M23, self.M33
        c, s = math.cos(psi), math.sin(psi)
        a = m22 * v + m23 * r
        # right-hand side tau - C(nu_r) nu_r - D nu_r, then M^-1 by blocks (surge; sway-yaw)
        f_u = tau[0] + a * r - self.D11 * u
        f_v = tau[1] - m11 * u * r - self.D22 * v
        f_r = tau[2] - a * u + m11 * u * v - self.D33 * r
        det = m22 * m33 - m23 * m23
        return [
            c * u - s * v + self.current_north,
            s * u + c * v + self.current_east,
            r,
            f_u / m11,
            (m33 * f_v - m23 * f_r) / det,
            (m22 * f_r - m23 * f_v) / det,
        ]

    def _rk4(self, y: list[float], tau: tuple[float, float, float], h: float) -> list[float]:
        k1 = self._rates(y, tau)
        k2 = self._rates([a + 0.5 * h * b for a, b in zip(y, k1)], tau)
        k3 = self._rates([a + 0.5 * h * b for a, b in zip(y, k2)], tau)
        k4 = self._rates([a + h * b for a, b in zip(y, k3)], tau)
        return [a + h / 6.0 * (p + 2.0 * q + 2.0 * w + z) for a, p, q, w, z in zip(y, k1, k2, k3, k4)]
