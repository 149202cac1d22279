"""Integral line-of-sight (ILOS) guidance with PID surge and heading control, as a `ControlLaw`.

Guidance, in the path-tangential frame at the path parameter gamma (a controller state):

    (s, e)    = R(-psi_d) (x - x_d, y - y_d)      along-track and cross-track errors
    chi_d     = psi_d + atan2(-(e + sigma_y y_int), delta)
    y_int_dot = delta e / ((e + sigma_y y_int)^2 + delta^2)
    gamma_dot = U cos(chi - psi_d) + k_s s         the virtual target

The integral is Caharija et al.'s (2016): its rate is bounded by 1/2, so it winds up slowly
far from the path, and at a constant drift (current, sideslip) on a straight line it settles
where e = 0. With sigma_y = 0 this is plain LOS: y_int is still integrated and logged (it
shows the drift plain LOS leaves uncompensated) but does not enter chi_d.

The controller does not know the current, so U = |(u_r, v_r)| and the course
chi = psi + beta, beta = atan2(v_r, u_r), are water-relative. The heading command is
chi_d - beta: the measured hydrodynamic sideslip is compensated, the unmeasured current is
left to the integral. The heading PID therefore acts on psi_err = wrap(chi_d - chi).

Control: tau_u = PID(u_d - u_r), tau_r = PID(psi_err) with the derivative on the measurement
(-kd_psi r, and -kd_u du_r/dt by a backward difference over the last step), each saturated at
its limit; tau_v = 0, since LOS steers by heading alone (the underactuated-vessel baseline),
although the plant has a sway input. Anti-windup by conditional integration: an integrator is
frozen over a step whose command is saturated and whose error would push it further.

Like the CPF controller, `advance` integrates the controller states by classical RK4 of the
system held at what `control` saw: plain floats, deterministic. Holding the position over the
step leaves the virtual target U h / 2 behind the vessel when the loop is settled (s = 2.5 cm at
0.5 m/s and h = 0.1 s). Here h is the control step `advance` is given (a fraction of the
exchange step with control sub-steps); the surge derivative differences over it too, so nothing
here depends on the exchange step.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import NamedTuple

from agents.errors import ControllerSettingsError
from agents.paths import DesiredPath, wrap_angle

LOS_RECORD_FIELDS = {
    "eta_d": 3,
    "e_cross": 1,
    "s_along": 1,
    "gamma": 1,
    "gamma_dot": 1,
    "xi": 1,
    "chi_d": 1,
    "psi_err": 1,
    "u_err": 1,
    "y_int": 1,
}

#: Below this water-relative speed (m/s) the sideslip atan2(v_r, u_r) is meaningless: chi = psi.
U_MIN = 1e-3

_POSITIVE = {"expected": "a positive finite number", "test": lambda value: value > 0.0}
_NON_NEGATIVE = {"expected": "a non-negative finite number", "test": lambda value: value >= 0.0}
_FINITE = {"expected": "a finite number", "test": lambda value: True}


@dataclass(frozen=True)
class LosSettings:
    """One vessel's LOS settings (SI units, rad). Defaults: tuned for the paper's 420 kg vessel
    at 0.4-0.7 m/s on 30-50 m circles (tests/test_los_law.py)."""

    u_d: float = field(default=0.5, metadata=_POSITIVE)        # desired surge speed, m/s
    delta: float = field(default=4.0, metadata=_POSITIVE)      # lookahead distance, m
    k_s: float = field(default=0.5, metadata=_POSITIVE)        # virtual-target gain, 1/s
    sigma_y: float = field(default=0.35, metadata=_NON_NEGATIVE)  # ILOS gain; 0 = plain LOS
    kp_u: float = field(default=400.0, metadata=_POSITIVE)     # N s/m
    ki_u: float = field(default=40.0, metadata=_NON_NEGATIVE)  # N/m
    kd_u: float = field(default=0.0, metadata=_NON_NEGATIVE)   # N s^2/m
    kp_psi: float = field(default=300.0, metadata=_POSITIVE)   # N m/rad
    ki_psi: float = field(default=20.0, metadata=_NON_NEGATIVE)  # N m/(rad s)
    kd_psi: float = field(default=910.0, metadata=_NON_NEGATIVE)  # N m s/rad
    tau_u_max: float = field(default=200.0, metadata=_POSITIVE)  # |tau_u| limit, N
    tau_r_max: float = field(default=200.0, metadata=_POSITIVE)  # |tau_r| limit, N m
    gamma0: float = field(default=0.0, metadata=_FINITE)       # initial path parameter, m
    R: float = field(default=1.0, metadata=_POSITIVE)          # path-speed factor: xi = gamma / R

    def __post_init__(self) -> None:
        for setting in fields(self):
            value = getattr(self, setting.name)
            rule = setting.metadata
            if (isinstance(value, bool) or not isinstance(value, numbers.Real)
                    or not math.isfinite(value) or not rule["test"](value)):
                raise ControllerSettingsError(
                    f"LOS setting {setting.name} must be {rule['expected']}, got {value!r}"
                )
            object.__setattr__(self, setting.name, float(value))


class Guidance(NamedTuple):
    """The guidance at one (gamma, y_int) for a held plant sample."""

    eta_d: tuple[float, float, float]
    s: float
    e: float
    chi_d: float
    psi_err: float
    gamma_dot: float
    y_int_dot: float


class _Held(NamedTuple):
    """What `control` saw at t, held over [t, t+h] by `advance`."""

    x: float
    y: float
    chi: float
    U: float
    u: float
    k1: tuple[float, float, float]  # (gamma_dot, y_int_dot, q_psi_dot) at t
    integrate_psi: float  # 1.0, or 0.0 while anti-windup freezes q_psi
    q_u_dot: float


class LosController:
    record_fields = LOS_RECORD_FIELDS
    message_size = 0

    def __init__(self, settings: LosSettings, path: DesiredPath) -> None:
        self.settings = settings
        self.path = path
        self._gamma = settings.gamma0
        self._y_int = 0.0
        self._q_u = 0.0    # integral of the surge error
        self._q_psi = 0.0  # integral of the heading error
        self._held: _Held | None = None
        self._last_u: tuple[float, float] | None = None  # (u_r, h) of the last advanced step

    def message(self, t: float) -> tuple[()]:
        return ()

    def guidance(self, x: float, y: float, chi: float, U: float, gamma: float, y_int: float) -> Guidance:
        """chi_d, the errors and the guidance rates at (gamma, y_int) for position (x, y) and
        water-relative course chi and speed U."""
        g = self.settings
        xd, yd, psid = self.path.evaluate_flat(gamma)[:3]
        c, sn = math.cos(psid), math.sin(psid)
        dx, dy = x - xd, y - yd
        s, e = c * dx + sn * dy, -sn * dx + c * dy
        corrected = e + g.sigma_y * y_int
        chi_d = psid + math.atan2(-corrected, g.delta)
        return Guidance(
            (xd, yd, psid), s, e, chi_d,
            psi_err=wrap_angle(chi_d - chi),
            gamma_dot=U * math.cos(chi - psid) + g.k_s * s,
            y_int_dot=g.delta * e / (corrected * corrected + g.delta * g.delta),
        )

    def control(
        self, t: float, outputs: Sequence[float], neighbour_messages: Sequence[Sequence[float]]
    ) -> tuple[tuple[float, float, float], list[float]]:
        """tau and the record at t; neighbour messages are ignored (no cooperation)."""
        g = self.settings
        x, y, psi, u, v, r = outputs  # the canonical VESSEL_OUTPUTS: eta then nu_r
        U = math.hypot(u, v)
        chi = psi + math.atan2(v, u) if U > U_MIN else psi
        q = self.guidance(x, y, chi, U, self._gamma, self._y_int)

        u_err = g.u_d - u
        u_dot = 0.0 if self._last_u is None else (u - self._last_u[0]) / self._last_u[1]
        tau_u, integrate_u = _saturated(g.kp_u * u_err + g.ki_u * self._q_u - g.kd_u * u_dot, u_err, g.tau_u_max)
        tau_r, integrate_psi = _saturated(
            g.kp_psi * q.psi_err + g.ki_psi * self._q_psi - g.kd_psi * r, q.psi_err, g.tau_r_max
        )
        self._held = _Held(
            x, y, chi, U, u,
            (q.gamma_dot, q.y_int_dot, q.psi_err * integrate_psi), integrate_psi,
            u_err * integrate_u,
        )
        # In LOS_RECORD_FIELDS order.
        record = [
            *q.eta_d, q.e, q.s, self._gamma, q.gamma_dot, self._gamma / g.R, q.chi_d, q.psi_err, u_err, self._y_int,
        ]
        return (tau_u, 0.0, tau_r), record

    def received_ages(self, ages: Sequence[int]) -> None:
        """No messages, nothing to age."""

    def advance(self, h: float) -> None:
        """(gamma, y_int, q_psi) by RK4 of the held system; q_u exactly (its rate is held)."""
        if self._held is None:
            raise RuntimeError("advance() before control(): nothing to hold over the step")
        held, self._held = self._held, None
        x, y, chi, U, integrate_psi = held.x, held.y, held.chi, held.U, held.integrate_psi

        def rates(gamma: float, y_int: float) -> tuple[float, float, float]:
            q = self.guidance(x, y, chi, U, gamma, y_int)
            return q.gamma_dot, q.y_int_dot, q.psi_err * integrate_psi

        half, sixth = 0.5 * h, h / 6.0
        gamma, y_int = self._gamma, self._y_int
        k1 = held.k1
        k2 = rates(gamma + half * k1[0], y_int + half * k1[1])
        k3 = rates(gamma + half * k2[0], y_int + half * k2[1])
        k4 = rates(gamma + h * k3[0], y_int + h * k3[1])
        self._gamma = gamma + sixth * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        self._y_int = y_int + sixth * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        self._q_psi += sixth * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        self._q_u += h * held.q_u_dot
        self._last_u = (held.u, h)


def _saturated(command: float, error: float, limit: float) -> tuple[float, float]:
    """(command clipped to +-limit, 1.0 if its integrator may run over the step else 0.0):
    frozen when saturated with an error that would push it further (conditional integration)."""
    if command > limit:
        return limit, float(error < 0.0)
    if command < -limit:
        return -limit, float(error > 0.0)
    return command, 1.0


def build_los(settings: LosSettings, path: DesiredPath) -> LosController:
    return LosController(settings, path)
