"""The vessel model of the paper (sections 2 and 7) in its own symbols.

    eta_dot = J(psi) nu_r + nu_c                                       (5a)
    M nu_r_dot = tau - C(nu_r) nu_r + Phi_k(nu_r) phi_k + Phi_u(nu_r) phi_u   (5b)

with phi_k = (X_u, N_r) known to the controller and phi_u = (X_|u|u, Y_uv, Y_ur, N_|r|r)
uncertain. `NominalModel` is what the controller knows; `VesselParameters` is the true plant
(used by the reference simulation and to score estimates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def J(psi: float) -> np.ndarray:
    """Rotation from body to inertial frame."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


def C(nu_r: np.ndarray, m_u: float, m_v: float) -> np.ndarray:
    """Coriolis and centripetal matrix of section 7."""
    r = float(nu_r[2])
    return np.array(((0.0, -m_v * r, 0.0), (m_u * r, 0.0, 0.0), (0.0, 0.0, 0.0)))


def Phi_k(nu_r: np.ndarray) -> np.ndarray:
    """Regressor columns of the known parameters (X_u, N_r)."""
    u, _, r = nu_r.tolist()
    return np.array(((u, 0.0), (0.0, 0.0), (0.0, r)))


def Phi_u(nu_r: np.ndarray) -> np.ndarray:
    """Regressor columns of the uncertain parameters (X_|u|u, Y_uv, Y_ur, N_|r|r)."""
    u, v, r = nu_r.tolist()
    return np.array(
        ((abs(u) * u, 0.0, 0.0, 0.0), (0.0, u * v, u * r, 0.0), (0.0, 0.0, 0.0, abs(r) * r))
    )


@dataclass(frozen=True)
class NominalModel:
    """The controller's known part of the vessel: M = diag(m_u, m_v, I_r), phi_k = (X_u, N_r)."""

    m_u: float
    m_v: float
    I_r: float
    X_u: float
    N_r: float

    @property
    def M(self) -> np.ndarray:
        return np.diag((self.m_u, self.m_v, self.I_r))

    @property
    def phi_k(self) -> np.ndarray:
        return np.array((self.X_u, self.N_r))


@dataclass(frozen=True)
class VesselParameters:
    """True plant parameters of eq. 5 (units: kg, kg m^2, kg/s, kg/m as in section 7)."""

    m_u: float
    m_v: float
    I_r: float
    X_u: float
    X_uu: float
    Y_uv: float
    Y_ur: float
    N_r: float
    N_rr: float

    @property
    def M(self) -> np.ndarray:
        return self.nominal().M

    @property
    def phi_k(self) -> np.ndarray:
        return self.nominal().phi_k

    @property
    def phi_u(self) -> np.ndarray:
        return np.array((self.X_uu, self.Y_uv, self.Y_ur, self.N_rr))

    def nominal(self) -> NominalModel:
        return NominalModel(self.m_u, self.m_v, self.I_r, self.X_u, self.N_r)


PAPER_VESSEL = VesselParameters(
    m_u=421.8, m_v=1008.1, I_r=690.5,
    X_u=-0.5, X_uu=-23.1, Y_uv=-926.0, Y_ur=227.6, N_r=-0.26, N_rr=-1764.2,
)


def plant_rhs(
    eta: np.ndarray, nu_r: np.ndarray, tau: np.ndarray, nu_c: np.ndarray, p: VesselParameters
) -> tuple[np.ndarray, np.ndarray]:
    """(eta_dot, nu_r_dot) of eq. 5 for the current nu_c = (u_c, v_c) (inertial, constant)."""
    eta_dot = J(eta[2]) @ nu_r + np.array((nu_c[0], nu_c[1], 0.0))
    force = tau - C(nu_r, p.m_u, p.m_v) @ nu_r + Phi_k(nu_r) @ p.phi_k + Phi_u(nu_r) @ p.phi_u
    return eta_dot, force / np.array((p.m_u, p.m_v, p.I_r))
