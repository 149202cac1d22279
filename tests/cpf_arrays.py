"""The CPF law's float API seen through numpy arrays, for tests that do linear algebra on it."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from agents.cpf.law import CpfLaw


class Evaluation(NamedTuple):
    tau: np.ndarray
    c_dot: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    alpha: np.ndarray
    xi: float
    zeta: float
    mu: float
    rho: np.ndarray
    pi: np.ndarray
    eta_d: np.ndarray


def evaluate(law: CpfLaw, eta: np.ndarray, nu_r: np.ndarray, c: np.ndarray, neighbour_xi: Sequence[float]) -> Evaluation:
    q = law.terms([*np.asarray(eta, float).tolist(), *np.asarray(nu_r, float).tolist()],
                  np.asarray(c, float).tolist(), list(neighbour_xi))
    return Evaluation(
        np.array(q.tau), np.array(q.c_dot), np.array(q.z1), np.array(q.z2), np.array(q.alpha),
        q.xi, q.zeta, q.mu, np.array(q.rho), np.array(q.pi), np.array(q.eta_d),
    )


def integrate(law: CpfLaw, eta: np.ndarray, nu_r: np.ndarray, c: np.ndarray, neighbour_xi: Sequence[float], h: float) -> np.ndarray:
    """c after one tick of length h with the plant sample and the neighbours held."""
    held = law.hold(*np.asarray(eta, float).tolist(), *np.asarray(nu_r, float).tolist())
    start = np.asarray(c, float).tolist()
    c_dot = law.terms_held(held, start, list(neighbour_xi)).c_dot
    return np.array(law.integrate(held, start, c_dot, list(neighbour_xi), h))
