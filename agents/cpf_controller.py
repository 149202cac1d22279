"""The paper's CPF law packaged as a `ControlLaw` an agent can host.

It keeps the controller state c between ticks, shares xi with the neighbours, and reports what
the paper's figures and the composite Lyapunov function need. The true current and damping
parameters it is given serve evaluation only (V3 and the estimate errors in the log); they
never enter the control law.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from agents.cpf.law import CPFEvaluation, CPFLaw, integrate_controller, lyapunov_V3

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
        c0: np.ndarray,
        true_current: Sequence[float],
        true_phi_u: Sequence[float],
        substeps: int = 1,
    ) -> None:
        self.law = law
        self.c = np.array(c0, dtype=float)
        self.substeps = substeps
        self._true_current = np.asarray(true_current, dtype=float)
        self._true_phi_u = np.asarray(true_phi_u, dtype=float)
        self._held: tuple[np.ndarray, np.ndarray, list[float], CPFEvaluation] | None = None
        self._M = law.model.M

    def message(self) -> np.ndarray:
        return np.array([self.law.xi(self.c)])

    def control(
        self, t: float, outputs: np.ndarray, neighbour_messages: Sequence[np.ndarray]
    ) -> tuple[np.ndarray, dict[str, float | np.ndarray]]:
        eta, nu_r = outputs[:3].copy(), outputs[3:6].copy()
        neighbour_xi = [float(m[0]) for m in neighbour_messages]
        evaluation = self.law.evaluate(eta, nu_r, self.c, neighbour_xi)
        self._held = (eta, nu_r, neighbour_xi, evaluation)
        return evaluation.tau, self._record(evaluation)

    def advance(self, h: float) -> None:
        if self._held is None:
            raise RuntimeError("advance() before control(): nothing to hold over the step")
        eta, nu_r, neighbour_xi, start = self._held
        self.c, _ = integrate_controller(self.law, eta, nu_r, self.c, neighbour_xi, h, self.substeps, start=start)
        self._held = None

    def _record(self, ev: CPFEvaluation) -> dict[str, float | np.ndarray]:
        c, gains = self.c, self.law.gains
        V3 = lyapunov_V3(
            ev.z1, ev.z2, self._M,
            self._true_current - c[2:4], self._true_phi_u - c[4:8],
            gains.Sigma, gains.Gamma,
        )
        return {
            "eta_d": ev.eta_d, "z1": ev.z1, "z2": ev.z2,
            "gamma": c[0], "gamma_dot": c[1], "xi": ev.xi, "zeta": ev.zeta, "mu": ev.mu,
            "nu_c_hat": c[2:4], "phi_hat": c[4:8], "V3": V3,
        }
