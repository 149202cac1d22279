"""The paper's cooperative path-following law for one vessel, in the symbols of NOTES.md.

Section 5 (path following, adaptive in the current nu_c and the uncertain damping phi_u) gives
the force tau; section 6 (cooperation) gives the path parameter's acceleration
gamma_ddot = u from the neighbours' xi_j = gamma_j / R_j. Gains K1, K2, Sigma, Gamma are
diagonal and stored as their diagonals, so `K1 * z1` reads "K1 z1".

Controller state c (8,): (gamma, gamma_dot, nu_c_hat_x, nu_c_hat_y,
X_|u|u_hat, Y_uv_hat, Y_ur_hat, N_|r|r_hat); the third component of nu_c_hat is fixed at 0.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from agents.cpf.model import NominalModel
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
    "estimate_signs",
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


class _Terms(NamedTuple):
    """CPFEvaluation's content as plain floats (tuples), before any array is made."""

    tau: tuple[float, float, float]
    c_dot: list[float]
    z1: tuple[float, float, float]
    z2: tuple[float, float, float]
    alpha: tuple[float, float, float]
    xi: float
    zeta: float
    mu: float
    rho: tuple[float, float, float]
    pi: tuple[float, float, float, float]
    eta_d: np.ndarray


class CPFLaw:
    """Path-following + cooperation law of one vessel following `path` with speed factor R."""

    def __init__(self, path: Path, R: float, gains: CPFGains, model: NominalModel) -> None:
        self.path = path
        self.R = _positive("CPF speed factor R", R)
        self.gains = gains
        self.model = model
        self.v_d = self.R * gains.v_L
        # Plain floats for the per-component arithmetic of `_terms`.
        self._K1 = tuple(gains.K1.tolist())
        self._K2 = tuple(gains.K2.tolist())
        self._Sigma_xy = tuple(gains.Sigma[:2].tolist())
        self._Gamma = tuple(gains.Gamma.tolist())
        self._m = (model.m_u, model.m_v, model.I_r)
        self._phi_k = (model.X_u, model.N_r)
        self._d, self._b = gains.d, gains.b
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
        q = self._terms(eta, nu_r, c, neighbour_xi)
        return CPFEvaluation(
            tau=np.array(q.tau), c_dot=np.array(q.c_dot), z1=np.array(q.z1), z2=np.array(q.z2),
            alpha=np.array(q.alpha), xi=q.xi, zeta=q.zeta, mu=q.mu, rho=np.array(q.rho),
            pi=np.array(q.pi), eta_d=q.eta_d,
        )

    def rates(self, eta: np.ndarray, nu_r: np.ndarray, c: Sequence[float], neighbour_xi: Sequence[float]) -> list[float]:
        """c_dot alone: what the controller's integrator needs at its inner stages."""
        return self._terms(eta, nu_r, c, neighbour_xi).c_dot

    def _terms(self, eta: Sequence[float], nu_r: Sequence[float], c: Sequence[float], neighbour_xi: Sequence[float]) -> _Terms:
        """Sections 5 and 6 written out per component (J, S, C, Phi expanded by hand).

        Vectors here are 3-tuples of floats: the law runs for every vessel at every RK4 stage,
        and numpy's per-call overhead on 3-vectors would cost several times the arithmetic.
        """
        K1u, K1v, K1r = self._K1
        K2u, K2v, K2r = self._K2
        m_u, m_v, I_r = self._m
        v_d = self.v_d
        gamma, gamma_dot, a, b, ph0, ph1, ph2, ph3 = c.tolist() if isinstance(c, np.ndarray) else c
        eta_d, d1, d2 = self.path.evaluate(gamma)
        (xd, yd, psid), (d1x, d1y, d1p), (d2x, d2y, d2p) = eta_d.tolist(), d1.tolist(), d2.tolist()
        x, y, psi = eta.tolist() if isinstance(eta, np.ndarray) else eta
        u, v, r = nu_r.tolist() if isinstance(nu_r, np.ndarray) else nu_r
        cs, sn = math.cos(psi), math.sin(psi)

        # z1 = J^T (eta - eta_d), heading difference wrapped (J^T w = (c w0 + s w1, -s w0 + c w1, w2)).
        ex, ey = x - xd, y - yd
        z1 = (cs * ex + sn * ey, -sn * ex + cs * ey, wrap_angle(psi - psid))
        # drift = J^T (nu_c_hat - eta_d' v_d); alpha = -drift - K1 z1; z2 = nu_r - alpha.
        wx, wy = a - d1x * v_d, b - d1y * v_d
        drift = (cs * wx + sn * wy, -sn * wx + cs * wy, -d1p * v_d)
        alpha = (-drift[0] - K1u * z1[0], -drift[1] - K1v * z1[1], -drift[2] - K1r * z1[2])
        z2 = (u - alpha[0], v - alpha[1], r - alpha[2])
        Mz2 = (m_u * z2[0], m_v * z2[1], I_r * z2[2])
        # rho = J (z1 + K1 M z2); pi = Phi_u^T z2.
        w0, w1 = z1[0] + K1u * Mz2[0], z1[1] + K1v * Mz2[1]
        rho = (cs * w0 - sn * w1, sn * w0 + cs * w1, z1[2] + K1r * Mz2[2])
        pi = (abs(u) * u * z2[0], u * v * z2[1], u * r * z2[1], abs(r) * r * z2[2])
        # Adaptation (18a, 18b as rates of the estimates); Sigma's third entry is 0.
        Su, Sv = self._Sigma_xy
        nu_c_hat_dot = (Su * rho[0], Sv * rho[1])
        G0, G1, G2, G3 = self._Gamma
        phi_hat_dot = (G0 * pi[0], G1 * pi[1], G2 * pi[2], G3 * pi[3])
        # sigma = -K1 (nu_r - r S z1 + J^T nu_c_hat) + r S drift - J^T nu_c_hat_dot, S w = (-w1, w0, 0).
        na, nb = nu_c_hat_dot
        sigma = (
            -K1u * (u + r * z1[1] + cs * a + sn * b) - r * drift[1] - (cs * na + sn * nb),
            -K1v * (v - r * z1[0] - sn * a + cs * b) + r * drift[0] - (-sn * na + cs * nb),
            -K1r * r,
        )
        # alpha^gamma = K1 J^T eta_d' + J^T eta_d'' v_d.
        alpha_g = (
            K1u * (cs * d1x + sn * d1y) + (cs * d2x + sn * d2y) * v_d,
            K1v * (-sn * d1x + cs * d1y) + (-sn * d2x + cs * d2y) * v_d,
            K1r * d1p + d2p * v_d,
        )
        # tau = -z1 - K2 z2 + C nu_r - Phi_k phi_k - Phi_u phi_hat + M (sigma + alpha^gamma v_d).
        X_u, N_r = self._phi_k
        tau = (
            -z1[0] - K2u * z2[0] - m_v * r * v - X_u * u - abs(u) * u * ph0 + m_u * (sigma[0] + alpha_g[0] * v_d),
            -z1[1] - K2v * z2[1] + m_u * r * u - u * v * ph1 - u * r * ph2 + m_v * (sigma[1] + alpha_g[1] * v_d),
            -z1[2] - K2r * z2[2] - N_r * r - abs(r) * r * ph3 + I_r * (sigma[2] + alpha_g[2] * v_d),
        )
        # mu = -(eta_d')^T J z1 - (alpha^gamma)^T M z2.
        J_z1 = (cs * z1[0] - sn * z1[1], sn * z1[0] + cs * z1[1], z1[2])
        mu = -(d1x * J_z1[0] + d1y * J_z1[1] + d1p * J_z1[2]) - (
            alpha_g[0] * Mz2[0] + alpha_g[1] * Mz2[1] + alpha_g[2] * Mz2[2]
        )

        # Section 6, eq. 24: neighbours summed in the caller's order (deterministic).
        xi = gamma / self.R
        zeta = gamma_dot - v_d
        disagreement = 0.0
        for xi_j in neighbour_xi:
            disagreement += xi - xi_j
        u_coop = -self._d * mu - self._b * zeta - self._e_over_R * disagreement
        c_dot = [gamma_dot, u_coop, *nu_c_hat_dot, *phi_hat_dot]
        return _Terms(tau, c_dot, z1, z2, alpha, xi, zeta, mu, rho, pi, eta_d)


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
    x = [float(value) for value in c]
    for step in range(substeps):
        k1 = start.c_dot.tolist() if step == 0 else law.rates(eta, nu_r, x, neighbour_xi)
        k2 = law.rates(eta, nu_r, [xi + 0.5 * dt * ki for xi, ki in zip(x, k1)], neighbour_xi)
        k3 = law.rates(eta, nu_r, [xi + 0.5 * dt * ki for xi, ki in zip(x, k2)], neighbour_xi)
        k4 = law.rates(eta, nu_r, [xi + dt * ki for xi, ki in zip(x, k3)], neighbour_xi)
        x = [xi + (dt / 6.0) * (a + 2.0 * b + 2.0 * c_ + d) for xi, a, b, c_, d in zip(x, k1, k2, k3, k4)]
    return np.array(x), start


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
    Plain floats: it is logged for every vessel at every tick.
    """
    a1, a2, a3 = np.asarray(z1, dtype=float).tolist()
    b1, b2, b3 = np.asarray(z2, dtype=float).tolist()
    (m11, m12, m13), (m21, m22, m23), (m31, m32, m33) = np.asarray(M, dtype=float).tolist()
    n1, n2 = np.asarray(nu_c_tilde, dtype=float).tolist()
    s1, s2 = np.asarray(Sigma, dtype=float).tolist()[:2]
    p1, p2, p3, p4 = np.asarray(phi_tilde, dtype=float).tolist()
    g1, g2, g3, g4 = np.asarray(Gamma, dtype=float).tolist()
    kinetic = (
        b1 * (m11 * b1 + m12 * b2 + m13 * b3)
        + b2 * (m21 * b1 + m22 * b2 + m23 * b3)
        + b3 * (m31 * b1 + m32 * b2 + m33 * b3)
    )
    estimates = n1 * n1 / s1 + n2 * n2 / s2 + p1 * p1 / g1 + p2 * p2 / g2 + p3 * p3 / g3 + p4 * p4 / g4
    return 0.5 * (a1 * a1 + a2 * a2 + a3 * a3 + kinetic + estimates)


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
    V3, theta, zeta, d, e = (np.asarray(a, dtype=float).reshape(-1).tolist() for a in (V3, theta, zeta, d, e))
    path_following = sum(d_i / e_i * V3_i for d_i, e_i, V3_i in zip(d, e, V3))
    speed = sum(z * z / e_i for z, e_i in zip(zeta, e))
    return path_following + 0.5 * sum(t * t for t in theta) + 0.5 * speed


def estimate_signs(seed: int, index: int, count: int = 6) -> tuple[float, ...]:
    """Independent +-1 per estimate component of vessel `index`, a pure function of (seed, index).

    A hash rather than a random generator, so the draw never changes with a library version
    and adding a vessel leaves the others' draws as they were.
    """
    digest = hashlib.sha256(f"cosim/initial-estimates/{seed}/{index}".encode()).digest()
    return tuple(1.0 if digest[k] & 1 else -1.0 for k in range(count))


def initial_estimates(
    true_current: Sequence[float],
    true_phi_u: Sequence[float],
    relative_error: float,
    signs: Sequence[float],
) -> tuple[np.ndarray, np.ndarray]:
    """(nu_c_hat(0), phi_hat(0)), each component off by exactly `relative_error` of its true
    value in the direction of its sign (the current's two first, then phi_u's four).

    The paper says only "initialised with a 30% error (each vehicle has an independent
    initialization)"; a fixed magnitude with a drawn sign (`estimate_signs`) is the literal reading.
    """
    truth = np.concatenate((np.asarray(true_current, float), np.asarray(true_phi_u, float)))
    estimate = truth * (1.0 + np.asarray(signs, float) * relative_error)
    return estimate[:2], estimate[2:]
