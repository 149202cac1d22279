"""The CPF controller and the vessel plant written a second time, from docs/cpf-law.md alone.

Why a second implementation: `agents.cpf.law` expands every matrix product by hand for speed,
and the co-simulation runs that code; a slip in one component would be reproduced by any check
that calls it. Here every equation is the doc's matrix form (J, S, C, Phi_k, Phi_u, M, K1, ...
as numpy matrices, products with @), and nothing is imported from `agents`, so agreement with
the co-simulation to rounding error checks the law, the discretisation and the plumbing at once.

Vessels are indexed 0..n-1; paths are counter-clockwise circles (the paper's example).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

S = np.array(((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0)))  # skew: dJ/dt = r J S


def wrap(angle: float) -> float:
    """The angle in (-pi, pi]: the heading part of eta - eta_d is an angle difference."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def J(psi: float) -> np.ndarray:
    """Body-to-inertial rotation."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


def C(nu_r: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Coriolis and centripetal matrix of section 7 (from M's surge and sway entries)."""
    r = nu_r[2]
    return np.array(((0.0, -M[1, 1] * r, 0.0), (M[0, 0] * r, 0.0, 0.0), (0.0, 0.0, 0.0)))


def Phi_k(nu_r: np.ndarray) -> np.ndarray:
    """Regressor of the known phi_k = (X_u, N_r): columns 1 and 5 of the 3x6 Phi."""
    u, _, r = nu_r
    return np.array(((u, 0.0), (0.0, 0.0), (0.0, r)))


def Phi_u(nu_r: np.ndarray) -> np.ndarray:
    """Regressor of the uncertain phi_u = (X_|u|u, Y_uv, Y_ur, N_|r|r): columns 2, 3, 4, 6."""
    u, v, r = nu_r
    return np.array(((abs(u) * u, 0.0, 0.0, 0.0), (0.0, u * v, u * r, 0.0), (0.0, 0.0, 0.0, abs(r) * r)))


@dataclass(frozen=True)
class CirclePath:
    """Counter-clockwise circle, gamma the arc length from polar angle `start_angle`."""

    radius: float
    center: tuple[float, float]
    start_angle: float

    def at(self, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(eta_d, eta_d', eta_d'') at gamma; the heading gamma/rho + a0 + pi/2 is not wrapped."""
        rho = self.radius
        angle = gamma / rho + self.start_angle
        c, s = math.cos(angle), math.sin(angle)
        eta_d = np.array((self.center[0] + rho * c, self.center[1] + rho * s, angle + math.pi / 2))
        return eta_d, np.array((-s, c, 1.0 / rho)), np.array((-c / rho, -s / rho, 0.0))


@dataclass(frozen=True)
class Controller:
    """One vessel's CPF settings in matrix form: K1, K2, Sigma (3x3), Gamma (4x4), the nominal
    M (3x3) and phi_k (2,) the controller knows, path, speed factor R, and scalars e, b, d, v_L."""

    path: CirclePath
    R: float
    K1: np.ndarray
    K2: np.ndarray
    Sigma: np.ndarray
    Gamma: np.ndarray
    e: float
    b: float
    d: float
    v_L: float
    M: np.ndarray
    phi_k: np.ndarray


@dataclass(frozen=True)
class Plant:
    """True parameters of eq. 5: M (3x3), phi_k = (X_u, N_r), phi_u = (X_|u|u, Y_uv, Y_ur, N_|r|r)."""

    M: np.ndarray
    phi_k: np.ndarray
    phi_u: np.ndarray

    @classmethod
    def from_parameters(cls, p: Mapping[str, float]) -> Plant:
        """From the vessel FMU's parameter names."""
        return cls(
            M=np.diag((p["m_u"], p["m_v"], p["I_r"])),
            phi_k=np.array((p["X_u"], p["N_r"])),
            phi_u=np.array((p["X_uu"], p["Y_uv"], p["Y_ur"], p["N_rr"])),
        )


class Instant(NamedTuple):
    """The law at one instant: what it applies, how its state moves, and what the log holds."""

    tau: np.ndarray    # (3,)
    c_dot: np.ndarray  # (8,) rates of (gamma, gamma_dot, nu_c_hat_x, nu_c_hat_y, phi_hat (4))
    eta_d: np.ndarray  # (3,)
    z1: np.ndarray     # (3,)
    z2: np.ndarray     # (3,)
    xi: float
    zeta: float
    mu: float
    V3: float


def instant(
    k: Controller,
    eta: np.ndarray,
    nu_r: np.ndarray,
    c: np.ndarray,
    neighbour_xi: Sequence[float],
    true_current: np.ndarray,
    true_phi_u: np.ndarray,
) -> Instant:
    """Sections 5 and 6 at plant state (eta, nu_r), controller state c and neighbours' xi_j.

    The truth (current (2,), phi_u (4,)) enters V3 only; V3 weighs z2 with the controller's
    nominal M, as the co-simulation logs it.
    """
    gamma, gamma_dot = c[0], c[1]
    nu_c_hat = np.array((c[2], c[3], 0.0))
    phi_hat = c[4:8]
    eta_d, eta_d1, eta_d2 = k.path.at(gamma)
    v_d = k.R * k.v_L
    Jm = J(eta[2])
    r = nu_r[2]

    error = eta - eta_d
    error[2] = wrap(error[2])
    z1 = Jm.T @ error
    alpha = -Jm.T @ (nu_c_hat - eta_d1 * v_d) - k.K1 @ z1
    z2 = nu_r - alpha
    rho = Jm @ (z1 + k.K1 @ k.M @ z2)
    pi = Phi_u(nu_r).T @ z2
    nu_c_hat_dot = k.Sigma @ rho
    phi_hat_dot = k.Gamma @ pi
    sigma = (-k.K1 @ (nu_r - r * S @ z1 + Jm.T @ nu_c_hat)
             + r * S @ Jm.T @ (nu_c_hat - eta_d1 * v_d) - Jm.T @ nu_c_hat_dot)
    alpha_g = k.K1 @ Jm.T @ eta_d1 + Jm.T @ eta_d2 * v_d
    tau = (-z1 - k.K2 @ z2 + C(nu_r, k.M) @ nu_r - Phi_k(nu_r) @ k.phi_k - Phi_u(nu_r) @ phi_hat
           + k.M @ (sigma + alpha_g * v_d))
    mu = -eta_d1 @ Jm @ z1 - alpha_g @ k.M @ z2

    xi = gamma / k.R
    zeta = gamma_dot - v_d
    u = -k.d * mu - k.b * zeta - k.e / k.R * sum(xi - xi_j for xi_j in neighbour_xi)
    c_dot = np.concatenate(((gamma_dot, u), nu_c_hat_dot[:2], phi_hat_dot))

    nu_c_tilde = np.array((true_current[0], true_current[1], 0.0)) - nu_c_hat
    phi_tilde = true_phi_u - phi_hat
    V3 = 0.5 * (z1 @ z1 + z2 @ k.M @ z2 + nu_c_tilde @ np.linalg.pinv(k.Sigma) @ nu_c_tilde
                + phi_tilde @ np.linalg.inv(k.Gamma) @ phi_tilde)
    return Instant(tau, c_dot, eta_d, z1, z2, xi, zeta, mu, V3)


def plant_rate(p: Plant, x: np.ndarray, tau: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Eq. 5 for x = (eta, nu_r): eta_dot = J nu_r + nu_c, M nu_r_dot = tau - C nu_r + Phi phi."""
    eta, nu_r = x[:3], x[3:]
    eta_dot = J(eta[2]) @ nu_r + np.array((current[0], current[1], 0.0))
    force = tau - C(nu_r, p.M) @ nu_r + Phi_k(nu_r) @ p.phi_k + Phi_u(nu_r) @ p.phi_u
    return np.concatenate((eta_dot, np.linalg.solve(p.M, force)))


def rk4_step(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float) -> np.ndarray:
    """One classical RK4 step of the autonomous system x_dot = f(x)."""
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def held_controller(
    k: Controller, x: np.ndarray, neighbour_xi: Sequence[float], current: np.ndarray, phi_u: np.ndarray
) -> Callable[[np.ndarray], np.ndarray]:
    """c -> c_dot with the plant sample x = (eta, nu_r) and the neighbours' xi_j frozen: what
    an agent integrates over one tick, since it samples and exchanges once per tick."""
    eta, nu_r = x[:3].copy(), x[3:].copy()
    return lambda c: instant(k, eta, nu_r, c, neighbour_xi, current, phi_u).c_dot


def held_force_plant(p: Plant, tau: np.ndarray, current: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """x -> x_dot of eq. 5 with tau held over the tick (zero-order hold)."""
    return lambda x: plant_rate(p, x, tau, current)


@dataclass(frozen=True)
class Loop:
    """Tick-k values for k = 0..ticks, as the co-simulation logs them (vessel axis second)."""

    t: np.ndarray      # (T,)
    eta: np.ndarray    # (T, n, 3)
    nu_r: np.ndarray   # (T, n, 3)
    c: np.ndarray      # (T, n, 8)
    tau: np.ndarray    # (T, n, 3)
    eta_d: np.ndarray  # (T, n, 3)
    z1: np.ndarray     # (T, n, 3)
    z2: np.ndarray     # (T, n, 3)
    xi: np.ndarray     # (T, n)
    zeta: np.ndarray   # (T, n)
    mu: np.ndarray     # (T, n)
    V3: np.ndarray     # (T, n)
    V_c: np.ndarray    # (T,)


def sampled_loop(
    controllers: Sequence[Controller],
    plants: Sequence[Plant],
    neighbours: Sequence[Sequence[int]],
    current: np.ndarray,
    eta0: np.ndarray,
    nu_r0: np.ndarray,
    c0: np.ndarray,
    h: float,
    ticks: int,
    sub_steps: int = 1,
) -> Loop:
    """The lockstep discretisation at step h (doc: "Discretisation").

    At tick k every vessel reads its plant sample and its neighbours' xi_j(t_k) (neighbours in
    the order given), computes tau at t_k, advances its 8 controller states by one RK4 step of
    the held system (plant sample and xi_j fixed) and its plant by one RK4 step of eq. 5 with
    tau held. The last tick is evaluated but not advanced, like the log's last record.

    With `sub_steps` = n > 1 (control step h / n, doc: "Control sub-steps") each vessel does that
    n times per tick, over h / n each: sample, law, one RK4 step each; the neighbours' xi_j(t_k)
    are held, each moved on by the vessel's own xi - xi(t_k). Only the first is recorded.
    """
    n = len(controllers)
    A = np.zeros((n, n))
    for i, adjacent in enumerate(neighbours):
        A[i, list(adjacent)] = 1.0
    L = np.diag(A.sum(axis=1)) - A  # theta' theta = xi' G G' xi = xi' L xi
    weights = np.array([k.d / k.e for k in controllers])
    e = np.array([k.e for k in controllers])
    x = np.concatenate((eta0, nu_r0), axis=1).astype(float)
    c = np.array(c0, dtype=float)
    rows: list[tuple[np.ndarray, np.ndarray, list[Instant]]] = []
    for tick in range(ticks + 1):
        xi = [ci[0] / k.R for k, ci in zip(controllers, c)]
        now = [
            instant(k, x[i, :3], x[i, 3:], c[i], [xi[j] for j in neighbours[i]], current, plants[i].phi_u)
            for i, k in enumerate(controllers)
        ]
        rows.append((x.copy(), c.copy(), now))
        if tick == ticks:
            break
        dt = h / sub_steps
        for step in range(sub_steps):
            for i, (k, p) in enumerate(zip(controllers, plants)):
                moved_on = c[i, 0] / k.R - xi[i]
                neighbour_xi = [xi[j] + moved_on for j in neighbours[i]]
                tau = now[i].tau if step == 0 else instant(
                    k, x[i, :3], x[i, 3:], c[i], neighbour_xi, current, p.phi_u
                ).tau
                c[i] = rk4_step(held_controller(k, x[i], neighbour_xi, current, p.phi_u), c[i], dt)
                x[i] = rk4_step(held_force_plant(p, tau, current), x[i], dt)

    def field(name: str) -> np.ndarray:
        return np.array([[getattr(q, name) for q in now] for _, _, now in rows])

    xi_all, zeta, V3 = field("xi"), field("zeta"), field("V3")
    V_c = V3 @ weights + 0.5 * np.einsum("ti,ij,tj->t", xi_all, L, xi_all) + 0.5 * (zeta ** 2) @ (1.0 / e)
    states = np.array([state for state, _, _ in rows])
    return Loop(
        t=np.arange(ticks + 1) * h, eta=states[:, :, :3], nu_r=states[:, :, 3:],
        c=np.array([ci for _, ci, _ in rows]), tau=field("tau"), eta_d=field("eta_d"),
        z1=field("z1"), z2=field("z2"), xi=xi_all, zeta=zeta, mu=field("mu"), V3=V3, V_c=V_c,
    )
