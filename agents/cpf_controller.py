"""The paper's CPF law packaged as a `ControlLaw` an agent can host.

It keeps the controller state c between ticks, shares xi with the neighbours, and reports what
the paper's figures and the composite Lyapunov function need. The true current and damping
parameters it is given serve evaluation only (V3 and the estimate errors in the log); they
never enter the control law.

Every tick runs in plain floats from the plant's outputs to the record (see `CPFLaw.terms_held`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from agents.cpf.law import CPFLaw, HeldPlant, lyapunov_V3_floats

CPF_RECORD_FIELDS = {
    "eta_d": 3,
    "z1": 3,
    "z2": 3,
    "gamma": 1,
    "gamma_dot": 1,
    "xi": 1,
    "zeta": 1,
    "mu": 1,
    "nu_c_hat": 2,
    "phi_hat": 4,
    "V3": 1,
}


class CPFController:
    record_fields = CPF_RECORD_FIELDS
    message_size = 1

    def __init__(
        self,
        law: CPFLaw,
        c0: Sequence[float] | np.ndarray,
        true_current: Sequence[float],
        true_phi_u: Sequence[float],
        substeps: int = 1,
    ) -> None:
        self.law = law
        self._c = [float(value) for value in c0]
        self.substeps = substeps
        self._true_current = tuple(float(value) for value in true_current)
        self._true_phi_u = tuple(float(value) for value in true_phi_u)
        # What `control` saw, for `advance`: the held plant sample, the neighbours' xi_j, c_dot.
        self._held: tuple[HeldPlant, list[float], list[float]] | None = None
        self._M = tuple(tuple(row) for row in law.model.M.tolist())
        self._Sigma = tuple(law.gains.Sigma.tolist())
        self._Gamma = tuple(law.gains.Gamma.tolist())

    @property
    def c(self) -> np.ndarray:
        """The controller state (a copy): gamma, gamma_dot, nu_c_hat (2), phi_hat (4)."""
        return np.array(self._c)

    def message(self) -> tuple[float]:
        return (self._c[0] / self.law.R,)

    def control(
        self, t: float, outputs: Sequence[float], neighbour_messages: Sequence[Sequence[float]]
    ) -> tuple[tuple[float, float, float], list[float]]:
        law, c = self.law, self._c
        x, y, psi, u, v, r = outputs  # the canonical VESSEL_OUTPUTS: eta then nu_r
        held = law.hold_floats(x, y, psi, u, v, r)
        neighbour_xi = [m[0] for m in neighbour_messages]
        q = law.terms_held(held, c, neighbour_xi)
        self._held = (held, neighbour_xi, q.c_dot)
        (uc, vc), (p1, p2, p3, p4) = self._true_current, self._true_phi_u
        V3 = lyapunov_V3_floats(
            q.z1, q.z2, self._M,
            (uc - c[2], vc - c[3]), (p1 - c[4], p2 - c[5], p3 - c[6], p4 - c[7]),
            self._Sigma, self._Gamma,
        )
        # In CPF_RECORD_FIELDS order: eta_d, z1, z2, gamma, gamma_dot, xi, zeta, mu, nu_c_hat, phi_hat, V3.
        record = [*q.eta_d, *q.z1, *q.z2, c[0], c[1], q.xi, q.zeta, q.mu, *c[2:], V3]
        return q.tau, record

    def advance(self, h: float) -> None:
        if self._held is None:
            raise RuntimeError("advance() before control(): nothing to hold over the step")
        held, neighbour_xi, c_dot = self._held
        self._c = self.law.integrate(held, self._c, c_dot, neighbour_xi, h, self.substeps)
        self._held = None
