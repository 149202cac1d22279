"""Scenario -> the paper's CPF controller of one vessel, and the fleet's cooperation measures."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from agents.cpf.graph import laplacian, laplacian_factor
from agents.cpf.law import CPFGains, CPFLaw, composite_Vc, cooperation_error
from agents.cpf.model import NominalModel
from agents.cpf_controller import CPF_RECORD_FIELDS, CPFController
from agents.registry import LawKind
from cosim.config import Scenario


def build_cpf(scenario: Scenario, index: int) -> CPFController:
    vessel = scenario.resolved_vessels()[index]
    s = vessel.controller
    gains = CPFGains(K1=s.K1, K2=s.K2, Sigma=s.Sigma, Gamma=s.Gamma, e=s.e, b=s.b, d=s.d, v_L=s.v_L)
    model = NominalModel(s.model.m_u, s.model.m_v, s.model.I_r, s.model.X_u, s.model.N_r)
    law = CPFLaw(vessel.build_path(), s.R, gains, model)
    c0 = law.initial_state(s.nu_c_hat0, s.phi_hat0, gamma=s.gamma0)
    c0[1] = s.gamma_dot0
    controller_spec = scenario.controller
    return CPFController(
        law, c0,
        true_current=(scenario.current.u_c, scenario.current.v_c),
        true_phi_u=controller_spec.truth_phi_u.values(),
    )


class CPFFleet:
    """theta = G^T xi and the composite Lyapunov function V_c of section 6, per tick."""

    def __init__(self, scenario: Scenario) -> None:
        n = len(scenario.vessels)
        settings = [v.controller for v in scenario.resolved_vessels()]
        self.G = laplacian_factor(laplacian(n, scenario.edge_indices()))
        self.d = np.array([s.d for s in settings])
        self.e = np.array([s.e for s in settings])
        self.fields = {"theta": n - 1, "V_c": 1}

    def evaluate(self, records: Mapping[str, Mapping[str, float | np.ndarray]]) -> dict[str, float | np.ndarray]:
        values = list(records.values())
        xi = np.array([r["xi"] for r in values])
        zeta = np.array([r["zeta"] for r in values])
        theta = cooperation_error(xi, self.G)
        V_c = composite_Vc([r["V3"] for r in values], theta, zeta, self.d, self.e)
        return {"theta": theta, "V_c": V_c}


CPF_KIND = LawKind(record_fields=CPF_RECORD_FIELDS, message_size=1, build=build_cpf, fleet=CPFFleet)
