"""The paper's cooperative path-following law for one vessel, in the symbols of NOTES.md.

Section 5 (path following, adaptive in the current nu_c and the uncertain damping phi_u) gives
the force tau; section 6 (cooperation) gives the path parameter's acceleration
gamma_ddot = u from the neighbours' xi_j = gamma_j / R_j. Gains K1, K2, Sigma, Gamma are
diagonal and stored as their diagonals, so `K1 * z1` reads "K1 z1".

Controller state c (8,): (gamma, gamma_dot, nu_c_hat_x, nu_c_hat_y,
X_|u|u_hat, Y_uv_hat, Y_ur_hat, N_|r|r_hat); the third component of nu_c_hat is fixed at 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from agents.cpf.model import C, J, NominalModel, Phi_k, Phi_u, S
from agents.cpf.paths import Path, wrap_angle
from cosim.errors import ConfigError

__all__ = [
    "CONTROLLER_STATE_NAMES",
    "CPFEvaluation",
    "CPFGains",
    "CPFLaw",
    "NominalModel",
    "composite_Vc",
    "cooperation_error",
    "initial_estimates",
    "integrate_controller",
    "lyapunov_V3",
]

CONTROLLER_STATE_NAMES = (
    "gamma", "gamma_dot", "nu_c_hat_x", "nu_c_hat_y",
    "X_uu_hat", "Y_uv_hat", "Y_ur_hat", "N_rr_hat",
)


def _diagonal(name: str, value: Sequence[float], size: int) -> np.ndarray:
    diagonal = np.array(value, dtype=float).reshape(-1)
    if diagonal.shape != (size,) or not np.all(np.isfinite(diagonal)) or np.any(diagonal <= 0):
        raise ConfigError(
            f"CPF gain {name} must be {size} positive numbers (its diagonal), "
            f"got {np.ravel(value).tolist()!r}"
        )
    diagonal.flags.writeable = False
    return diagonal


def _positive(label: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{label} must be a positive number, got {value!r}")
    return value


@dataclass(frozen=True, eq=False)
class CPFGains:
    """Gains of one vessel. Sigma = diag(Sigma_1, 0): its third entry must be 0, because the
    current has no yaw component to estimate (paper, eq. 16)."""

    K1: np.ndarray
    K2: np.ndarray
    Sigma: np.ndarray
    Gamma: np.ndarray
    e: float
    b: float
    d: float
    v_L: float

    def __post_init__(self) -> None:
        sigma = np.array(self.Sigma, dtype=float).reshape(-1)
        if (sigma.shape != (3,) or sigma[2] != 0.0 or not np.all(np.isfinite(sigma))
                or np.any(sigma[:2] <= 0)):
            raise ConfigError(
                "CPF gain Sigma must be its diagonal (s1, s2, 0) with s1, s2 > 0, "
                f"got {np.ravel(self.Sigma).tolist()!r}"
            )
        sigma.flags.writeable = False
        object.__setattr__(self, "Sigma", sigma)
        for name, size in (("K1", 3), ("K2", 3), ("Gamma", 4)):
            object.__setattr__(self, name, _diagonal(name, getattr(self, name), size))
        for name in ("e", "b", "d", "v_L"):
            object.__setattr__(self, name, _positive(f"CPF gain {name}", getattr(self, name)))


class CPFEvaluation(NamedTuple):
    """Everything the law computes at one instant (for the plant, the log and the tests)."""

    tau: np.ndarray     # (3,) force and torque, body frame
    c_dot: np.ndarray   # (8,) = (gamma_dot, u, nu_c_hat_dot[:2], phi_hat_dot)
    z1: np.ndarray      # (3,) position error, body frame (heading part wrapped)
    z2: np.ndarray      # (3,) velocity error nu_r - alpha
    alpha: np.ndarray   # (3,) virtual control of step 2
    xi: float           # gamma / R, the coordination variable sent to neighbours
    zeta: float         # gamma_dot - R v_L
    mu: float           # coupling of path following into the speed loop
    rho: np.ndarray     # (3,) current-adaptation regressor
    pi: np.ndarray      # (4,) parameter-adaptation regressor
    eta_d: np.ndarray   # (3,) desired pose at gamma


class CPFLaw:
    """Path-following + cooperation law of one vessel following `path` with speed factor R."""

    def __init__(self, path: Path, R: float, gains: CPFGains, model: NominalModel) -> None:
        self.path = path
        self.R = _positive("CPF speed factor R", R)
        self.gains = gains
        self.model = model
        self.v_d = self.R * gains.v_L
        self._M = model.M
        self._phi_k = model.phi_k
        self._Sigma = gains.Sigma
        self._e_over_R = gains.e / self.R

    def xi(self, c: np.ndarray) -> float:
        """xi = gamma / R: the only quantity a vessel sends to its neighbours."""
        return float(c[0]) / self.R

    def initial_state(
        self, nu_c_hat: Sequence[float], phi_hat: Sequence[float], gamma: float = 0.0
    ) -> np.ndarray:
        """c(0) with the vessel already at its desired path speed (gamma_dot = R v_L)."""
        return np.array((gamma, self.v_d, nu_c_hat[0], nu_c_hat[1], *phi_hat), dtype=float)

    def evaluate(
        self,
        eta: np.ndarray,
        nu_r: np.ndarray,
        c: np.ndarray,
        neighbour_xi: Sequence[float],
    ) -> CPFEvaluation:
        """tau and c_dot at plant state (eta, nu_r), controller state c, neighbours' xi_j."""
        K1, K2, M, v_d = self.gains.K1, self.gains.K2, self._M, self.v_d
        gamma, gamma_dot, nu_c_hat_x, nu_c_hat_y = c[:4].tolist()
        nu_c_hat = np.array((nu_c_hat_x, nu_c_hat_y, 0.0))
        phi_hat = c[4:8]
        eta_d, eta_d1, eta_d2 = self.path.evaluate(gamma)
        J_ = J(eta[2])
        Jt = J_.T
        r = float(nu_r[2])
        Phi_u_ = Phi_u(nu_r)

        # Section 5, steps 1-4.
        error = eta - eta_d
        error[2] = wrap_angle(error[2])
        z1 = Jt @ error
        drift = Jt @ (nu_c_hat - eta_d1 * v_d)              # J^T (nu_c_hat - eta_d' v_d)
        alpha = -drift - K1 * z1
        z2 = nu_r - alpha
        M_z2 = M @ z2
        rho = J_ @ (z1 + K1 * M_z2)
        pi = Phi_u_.T @ z2
        nu_c_hat_dot = self._Sigma * rho                     # eq. 18a, third entry 0
        phi_hat_dot = self.gains.Gamma * pi                  # eq. 18b
        sigma = (
            -K1 * (nu_r - r * (S @ z1) + Jt @ nu_c_hat)
            + r * (S @ drift)
            - Jt @ nu_c_hat_dot
        )
        alpha_g = K1 * (Jt @ eta_d1) + (Jt @ eta_d2) * v_d
        tau = (
            -z1 - K2 * z2
            + C(nu_r, self.model.m_u, self.model.m_v) @ nu_r
            - Phi_k(nu_r) @ self._phi_k
            - Phi_u_ @ phi_hat
            + M @ (sigma + alpha_g * v_d)
        )
        mu = float(-(eta_d1 @ (J_ @ z1)) - alpha_g @ M_z2)

        # Section 6, eq. 24: neighbours summed in the caller's order (deterministic).
        xi = gamma / self.R
        zeta = gamma_dot - v_d
        disagreement = 0.0
        for xi_j in neighbour_xi:
            disagreement += xi - xi_j
        g = self.gains
        u = -g.d * mu - g.b * zeta - self._e_over_R * disagreement

        c_dot = np.empty(8)
        c_dot[0] = gamma_dot
        c_dot[1] = u
        c_dot[2:4] = nu_c_hat_dot[:2]
        c_dot[4:8] = phi_hat_dot
        return CPFEvaluation(tau, c_dot, z1, z2, alpha, xi, zeta, mu, rho, pi, eta_d)


def integrate_controller(
    law: CPFLaw,
    eta: np.ndarray,
    nu_r: np.ndarray,
    c: np.ndarray,
    neighbour_xi: Sequence[float],
    h: float,
    substeps: int = 1,
    start: CPFEvaluation | None = None,
) -> tuple[np.ndarray, CPFEvaluation]:
    """Advance the controller state over one tick [t, t + h]; return (c(t + h), evaluation at t).

    Discretisation: the plant measurement (eta, nu_r) and the neighbours' xi_j are held at
    their values at t, and c is integrated by classical RK4 (`substeps` equal steps). The
    force applied over the tick is the one evaluated at t (zero-order hold). Why: the lockstep
    protocol exchanges xi_j once per tick and samples the plant once per tick, so this is the
    most any agent can know; and it is deterministic, depending only on the tick's inputs, so
    every placement of agents gives bit-identical results. The coupling error is O(h).

    `start`, if given, must be `law.evaluate(eta, nu_r, c, neighbour_xi)` already computed
    this tick (saves one evaluation when the force was needed before the step).
    """
    if start is None:
        start = law.evaluate(eta, nu_r, c, neighbour_xi)
    dt = h / substeps
    x = np.array(c, dtype=float)
    for step in range(substeps):
        k1 = start.c_dot if step == 0 else law.evaluate(eta, nu_r, x, neighbour_xi).c_dot
        k2 = law.evaluate(eta, nu_r, x + 0.5 * dt * k1, neighbour_xi).c_dot
        k3 = law.evaluate(eta, nu_r, x + 0.5 * dt * k2, neighbour_xi).c_dot
        k4 = law.evaluate(eta, nu_r, x + dt * k3, neighbour_xi).c_dot
        x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x, start


def lyapunov_V3(
    z1: np.ndarray,
    z2: np.ndarray,
    M: np.ndarray,
    nu_c_tilde: np.ndarray,
    phi_tilde: np.ndarray,
    Sigma: np.ndarray,
    Gamma: np.ndarray,
) -> float:
    """Eq. 16: V3 = 1/2 z1'z1 + 1/2 z2'M z2 + 1/2 nu_c_tilde' Sigma^+ nu_c_tilde
    + 1/2 phi_tilde' Gamma^-1 phi_tilde, the path-following Lyapunov function of one vessel.

    nu_c_tilde = nu_c - nu_c_hat has 2 components; Sigma^+ inverts Sigma's first two entries.
    """
    return 0.5 * float(
        z1 @ z1 + z2 @ (M @ z2)
        + np.sum(np.asarray(nu_c_tilde) ** 2 / np.asarray(Sigma)[:2])
        + np.sum(np.asarray(phi_tilde) ** 2 / np.asarray(Gamma))
    )


def cooperation_error(xi: np.ndarray, G: np.ndarray) -> np.ndarray:
    """theta = G^T xi: zero exactly when every xi_i is equal (connected graph)."""
    return G.T @ np.asarray(xi)


def composite_Vc(
    V3: Sequence[float],
    theta: np.ndarray,
    zeta: np.ndarray,
    d: Sequence[float],
    e: Sequence[float],
) -> float:
    """Eq. 20 with V3_i in place of V_i: sum d_i/e_i V3_i + 1/2 theta'theta + 1/2 zeta'E^-1 zeta."""
    V3, zeta, d, e = (np.asarray(a, dtype=float) for a in (V3, zeta, d, e))
    theta = np.asarray(theta, dtype=float)
    return float(np.sum(d / e * V3) + 0.5 * theta @ theta + 0.5 * np.sum(zeta**2 / e))


def initial_estimates(
    true_current: Sequence[float],
    true_phi_u: Sequence[float],
    relative_error: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """(nu_c_hat(0), phi_hat(0)) each component off by exactly `relative_error` of its true
    value, with an independent random sign (current's two first, then phi_u's four).

    The paper says only "initialised with a 30% error (each vehicle has an independent
    initialization)"; a fixed magnitude with random sign is the literal reading.
    """
    truth = np.concatenate((np.asarray(true_current, float), np.asarray(true_phi_u, float)))
    signs = rng.choice((-1.0, 1.0), size=truth.size)
    estimate = truth * (1.0 + signs * relative_error)
    return estimate[:2], estimate[2:]
