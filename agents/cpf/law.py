"""The paper's cooperative path-following law for one vessel, in the paper's symbols.

The equations as implemented, with the corrections to the printed ones, are derived in
`docs/cpf-law.md`.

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
from typing import Final

import numpy as np

from agents.cpf.model import NominalModel
from agents.errors import ControllerSettingsError
from agents.paths import DesiredPath

# Final: compiled, both are constants in the code, not module lookups.
_PI: Final = math.pi
_TWO_PI: Final = 2 * math.pi


def _diagonal(name: str, value: Sequence[float], size: int) -> np.ndarray:
    diagonal = np.array(value, dtype=float).reshape(-1)
    if diagonal.shape != (size,) or not np.all(np.isfinite(diagonal)) or np.any(diagonal <= 0):
        raise ControllerSettingsError(
            f"CPF gain {name} must be {size} positive numbers (its diagonal), "
            f"got {np.ravel(value).tolist()!r}"
        )
    diagonal.flags.writeable = False
    return diagonal


def _positive(label: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ControllerSettingsError(f"{label} must be a positive number, got {value!r}")
    return value


@dataclass(frozen=True, eq=False)
class CpfGains:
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
            raise ControllerSettingsError(
                "CPF gain Sigma must be its diagonal (s1, s2, 0) with s1, s2 > 0, "
                f"got {np.ravel(self.Sigma).tolist()!r}"
            )
        sigma.flags.writeable = False
        object.__setattr__(self, "Sigma", sigma)
        for name, size in (("K1", 3), ("K2", 3), ("Gamma", 4)):
            object.__setattr__(self, name, _diagonal(name, getattr(self, name), size))
        for name in ("e", "b", "d", "v_L"):
            object.__setattr__(self, name, _positive(f"CPF gain {name}", getattr(self, name)))


# The controller state's rates c_dot, in c's order.
Rates = tuple[float, float, float, float, float, float, float, float]
# phi_hat: the estimates of X_|u|u, Y_uv, Y_ur, N_|r|r.
PhiHat = tuple[float, float, float, float]


class CpfTerms:
    """Everything the law computes at one instant, as plain floats (a class, not a NamedTuple:
    compiled, it is made without a call into the interpreter, once per law evaluation)."""

    def __init__(
        self,
        tau: tuple[float, float, float],
        c_dot: Rates,
        z1: tuple[float, float, float],
        z2: tuple[float, float, float],
        alpha: tuple[float, float, float],
        xi: float,
        zeta: float,
        mu: float,
        rho: tuple[float, float, float],
        pi: tuple[float, float, float, float],
        eta_d: tuple[float, float, float],
    ) -> None:
        self.tau = tau
        self.c_dot = c_dot
        self.z1 = z1
        self.z2 = z2
        self.alpha = alpha
        self.xi = xi
        self.zeta = zeta
        self.mu = mu
        self.rho = rho
        self.pi = pi
        self.eta_d = eta_d


# The plant sample of one tick as the law reads it: (x, y, psi, u, v, r, cos psi, sin psi,
# |u|u, u v, u r, |r|r), the last four being Phi_u's non-zero entries. Made once per tick by
# `CpfLaw.hold` and shared by the force and every RK4 stage of the controller state.
HeldPlant = tuple[float, float, float, float, float, float, float, float, float, float, float, float]


class CpfLaw:
    """Path-following + cooperation law of one vessel following `path` with speed factor R."""

    def __init__(self, path: DesiredPath, R: float, gains: CpfGains, model: NominalModel) -> None:
        self.path = path
        self.R = _positive("CPF speed factor R", R)
        self.gains = gains
        self.model = model
        self.v_d = self.R * gains.v_L
        # Plain float attributes for the per-component arithmetic of `_law`: compiled (mypyc),
        # each is read straight from the object, with no boxing.
        K1, K2, Sigma, Gamma = (tuple(float(g) for g in gain.tolist()) for gain in (gains.K1, gains.K2, gains.Sigma, gains.Gamma))
        self._K1u, self._K1v, self._K1r = K1
        self._K2u, self._K2v, self._K2r = K2
        self._Su, self._Sv = Sigma[0], Sigma[1]
        self._G0, self._G1, self._G2, self._G3 = Gamma
        self._m_u, self._m_v, self._I_r = float(model.m_u), float(model.m_v), float(model.I_r)
        self._X_u, self._N_r = float(model.X_u), float(model.N_r)
        self._d, self._b, self._e_over_R = gains.d, gains.b, gains.e / self.R

    @staticmethod
    def hold(x: float, y: float, psi: float, u: float, v: float, r: float) -> HeldPlant:
        """The plant sample (eta, nu_r) with what the law derives from it alone (see HeldPlant)."""
        return (x, y, psi, u, v, r, math.cos(psi), math.sin(psi), abs(u) * u, u * v, u * r, abs(r) * r)

    def terms(self, plant: Sequence[float], c: Sequence[float], neighbour_xi: Sequence[float]) -> CpfTerms:
        """The law at plant outputs (x, y, psi, u_r, v_r, r), controller state c (8 floats) and
        the neighbours' xi_j."""
        return self.terms_held(self.hold(*plant), c, neighbour_xi)

    def terms_held(self, held: HeldPlant, c: Sequence[float], neighbour_xi: Sequence[float]) -> CpfTerms:
        """`terms` at a plant sample already held by `hold`; c a sequence of 8 floats."""
        gamma, gamma_dot, a, b, p0, p1, p2, p3 = c
        terms = self._law(held, gamma, gamma_dot, a, b, neighbour_xi, (p0, p1, p2, p3))[1]
        assert terms is not None  # phi_hat given: the whole law
        return terms

    def integrate(
        self,
        held: HeldPlant,
        c: Sequence[float],
        c_dot: Sequence[float],
        neighbour_xi: Sequence[float],
        h: float,
    ) -> list[float]:
        """c(t + h) by one classical RK4 step of the held system, plain floats.

        Discretisation: the plant sample and the neighbours' xi_j are held at their values at t
        (the lockstep protocol exchanges xi_j and samples the plant once per tick, so this is the
        most any agent can know, and it depends only on the tick's inputs, so every placement of
        agents gives bit-identical results); the force applied over the tick is the one at t.

        c_dot must be the rates at (held, c, neighbour_xi), as `terms_held` gave them. The
        stages carry only (gamma, gamma_dot, nu_c_hat): c_dot does not depend on phi_hat, which
        enters tau alone.
        """
        half = 0.5 * h
        sixth = h / 6.0
        # Written out per component, each c + h/6 (k1 + 2 k2 + 2 k3 + k4); self._law called
        # directly, as compiled that is a native call (a bound method in a local is a Python one).
        g, gd, a, b, f0, f1, f2, f3 = c
        g1, gd1, a1, b1, f01, f11, f21, f31 = c_dot
        g2, gd2, a2, b2, f02, f12, f22, f32 = self._law(
            held, g + half * g1, gd + half * gd1, a + half * a1, b + half * b1, neighbour_xi, None
        )[0]
        g3, gd3, a3, b3, f03, f13, f23, f33 = self._law(
            held, g + half * g2, gd + half * gd2, a + half * a2, b + half * b2, neighbour_xi, None
        )[0]
        g4, gd4, a4, b4, f04, f14, f24, f34 = self._law(
            held, g + h * g3, gd + h * gd3, a + h * a3, b + h * b3, neighbour_xi, None
        )[0]
        return [
            g + sixth * (g1 + 2.0 * g2 + 2.0 * g3 + g4),
            gd + sixth * (gd1 + 2.0 * gd2 + 2.0 * gd3 + gd4),
            a + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            b + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            f0 + sixth * (f01 + 2.0 * f02 + 2.0 * f03 + f04),
            f1 + sixth * (f11 + 2.0 * f12 + 2.0 * f13 + f14),
            f2 + sixth * (f21 + 2.0 * f22 + 2.0 * f23 + f24),
            f3 + sixth * (f31 + 2.0 * f32 + 2.0 * f33 + f34),
        ]

    def _law(
        self,
        held: HeldPlant,
        gamma: float,
        gamma_dot: float,
        a: float,
        b: float,
        neighbour_xi: Sequence[float],
        phi_hat: PhiHat | None,
    ) -> tuple[Rates, CpfTerms | None]:
        """Sections 5 and 6 written out per component (J, S, C, Phi expanded by hand), at
        c = (gamma, gamma_dot, nu_c_hat = (a, b), phi_hat): (c_dot, the whole law). With
        phi_hat None it stops at c_dot (what the RK4 stages need; phi_hat enters only tau).

        Plain floats, one name per component: the law runs for every vessel at every RK4
        stage, and numpy's per-call overhead on 3-vectors would cost several times the
        arithmetic; compiled by mypyc, every local is an unboxed C double.
        """
        K1u, K1v, K1r, m_u, m_v, I_r = self._K1u, self._K1v, self._K1r, self._m_u, self._m_v, self._I_r
        v_d, R, Su, Sv = self.v_d, self.R, self._Su, self._Sv
        x, y, psi, u, v, r, cs, sn, uu, uv, ur, rr = held  # uu = |u|u, uv = u v, ur = u r, rr = |r|r
        xd, yd, psid, d1x, d1y, d1p, d2x, d2y, d2p = self.path.evaluate_flat(gamma)  # eta_d, eta_d', eta_d''

        # z1 = J^T (eta - eta_d), heading difference wrapped into (-pi, pi] (agents.paths.wrap_angle,
        # inlined) (J^T w = (c w0 + s w1, -s w0 + c w1, w2)).
        ex, ey = x - xd, y - yd
        z1u, z1v, z1r = cs * ex + sn * ey, -sn * ex + cs * ey, _PI - (_PI - (psi - psid)) % _TWO_PI
        # drift = J^T (nu_c_hat - eta_d' v_d); alpha = -drift - K1 z1; z2 = nu_r - alpha.
        wx, wy = a - d1x * v_d, b - d1y * v_d
        drift_u, drift_v, drift_r = cs * wx + sn * wy, -sn * wx + cs * wy, -d1p * v_d
        alpha_u, alpha_v, alpha_r = -drift_u - K1u * z1u, -drift_v - K1v * z1v, -drift_r - K1r * z1r
        z2u, z2v, z2r = u - alpha_u, v - alpha_v, r - alpha_r
        Mz2u, Mz2v, Mz2r = m_u * z2u, m_v * z2v, I_r * z2r
        # rho = J (z1 + K1 M z2); pi = Phi_u^T z2.
        w0, w1 = z1u + K1u * Mz2u, z1v + K1v * Mz2v
        rho0, rho1 = cs * w0 - sn * w1, sn * w0 + cs * w1
        pi0, pi1, pi2, pi3 = uu * z2u, uv * z2v, ur * z2v, rr * z2r
        # Adaptation (18a, 18b as rates of the estimates); Sigma's third entry is 0.
        na, nb = Su * rho0, Sv * rho1  # nu_c_hat_dot
        # alpha^gamma = K1 J^T eta_d' + J^T eta_d'' v_d.
        ag_u = K1u * (cs * d1x + sn * d1y) + (cs * d2x + sn * d2y) * v_d
        ag_v = K1v * (-sn * d1x + cs * d1y) + (-sn * d2x + cs * d2y) * v_d
        ag_r = K1r * d1p + d2p * v_d
        # mu = -(eta_d')^T J z1 - (alpha^gamma)^T M z2.
        Jz1_x, Jz1_y = cs * z1u - sn * z1v, sn * z1u + cs * z1v
        mu = -(d1x * Jz1_x + d1y * Jz1_y + d1p * z1r) - (ag_u * Mz2u + ag_v * Mz2v + ag_r * Mz2r)

        # Section 6, eq. 24: neighbours summed in the caller's order (deterministic).
        xi = gamma / R
        zeta = gamma_dot - v_d
        disagreement = 0.0
        for xi_j in neighbour_xi:
            disagreement += xi - xi_j
        u_coop = -self._d * mu - self._b * zeta - self._e_over_R * disagreement
        # c_dot = (gamma_dot, u, nu_c_hat_dot, phi_hat_dot = Gamma pi).
        c_dot = (gamma_dot, u_coop, na, nb, self._G0 * pi0, self._G1 * pi1, self._G2 * pi2, self._G3 * pi3)
        if phi_hat is None:
            return c_dot, None

        # sigma = -K1 (nu_r - r S z1 + J^T nu_c_hat) + r S drift - J^T nu_c_hat_dot, S w = (-w1, w0, 0).
        sigma_u = -K1u * (u + r * z1v + cs * a + sn * b) - r * drift_v - (cs * na + sn * nb)
        sigma_v = -K1v * (v - r * z1u - sn * a + cs * b) + r * drift_u - (-sn * na + cs * nb)
        sigma_r = -K1r * r
        # tau = -z1 - K2 z2 + C nu_r - Phi_k phi_k - Phi_u phi_hat + M (sigma + alpha^gamma v_d).
        K2u, K2v, K2r, X_u, N_r = self._K2u, self._K2v, self._K2r, self._X_u, self._N_r
        ph0, ph1, ph2, ph3 = phi_hat
        tau = (
            -z1u - K2u * z2u - m_v * r * v - X_u * u - uu * ph0 + m_u * (sigma_u + ag_u * v_d),
            -z1v - K2v * z2v + m_u * r * u - uv * ph1 - ur * ph2 + m_v * (sigma_v + ag_v * v_d),
            -z1r - K2r * z2r - N_r * r - rr * ph3 + I_r * (sigma_r + ag_r * v_d),
        )
        return c_dot, CpfTerms(
            tau, c_dot, (z1u, z1v, z1r), (z2u, z2v, z2r), (alpha_u, alpha_v, alpha_r),
            xi, zeta, mu, (rho0, rho1, z1r + K1r * Mz2r), (pi0, pi1, pi2, pi3), (xd, yd, psid),
        )


def lyapunov_V3(
    z1: Sequence[float],
    z2: Sequence[float],
    M: Sequence[Sequence[float]],
    nu_c_tilde: Sequence[float],
    phi_tilde: Sequence[float],
    Sigma: Sequence[float],
    Gamma: Sequence[float],
) -> float:
    """Eq. 16: V3 = 1/2 z1'z1 + 1/2 z2'M z2 + 1/2 nu_c_tilde' Sigma^+ nu_c_tilde
    + 1/2 phi_tilde' Gamma^-1 phi_tilde, the path-following Lyapunov function of one vessel, on
    plain floats (M as rows): it is logged for every vessel at every tick.

    nu_c_tilde = nu_c - nu_c_hat has 2 components; Sigma^+ inverts Sigma's first two entries.
    """
    a1, a2, a3 = z1
    b1, b2, b3 = z2
    (m11, m12, m13), (m21, m22, m23), (m31, m32, m33) = M
    n1, n2 = nu_c_tilde
    s1, s2 = Sigma[0], Sigma[1]
    p1, p2, p3, p4 = phi_tilde
    g1, g2, g3, g4 = Gamma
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
