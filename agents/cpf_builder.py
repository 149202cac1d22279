"""Scenario -> the paper's CPF controller of one vessel, and the fleet's cooperation measures."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from operator import itemgetter, mul, truediv

import numpy as np

from agents.graph import laplacian, laplacian_factor
from agents.cpf.law import CPFGains, CPFLaw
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

    def packed(self, where: Sequence[Mapping[str, slice]]) -> Callable[[Sequence[float]], list[float]]:
        """theta = G^T xi and V_c (eq. 20) from flat values (see FleetEvaluator.packed): the
        products and sums of `cooperation_error` and `composite_Vc` in their order, on plain
        floats, so the result is theirs bit for bit without their conversions."""
        xi_of, zeta_of, V3_of = (_getter([_scalar_at(w, name) for w in where]) for name in ("xi", "zeta", "V3"))
        G_T = self.G.T
        e = self.e.tolist()
        weights = [d_i / e_i for d_i, e_i in zip(self.d.tolist(), e)]  # composite_Vc's d_i / e_i

        def evaluate(values: Sequence[float]) -> list[float]:
            theta = (G_T @ np.array(xi_of(values))).tolist()
            zeta = zeta_of(values)
            path_following = sum(map(mul, weights, V3_of(values)))
            speed = sum(map(truediv, map(mul, zeta, zeta), e))
            return [*theta, path_following + 0.5 * sum(map(mul, theta, theta)) + 0.5 * speed]

        return evaluate


def _scalar_at(where: Mapping[str, slice], name: str) -> int:
    place = where[name]
    if place.stop - place.start != 1:
        raise ValueError(f"record field {name!r} has length {place.stop - place.start}, expected 1")
    return place.start


def _getter(positions: Sequence[int]) -> Callable[[Sequence[float]], tuple[float, ...]]:
    """values -> the tuple of values at `positions` (itemgetter, which gives a bare value for one)."""
    if len(positions) == 1:
        (position,) = positions
        return lambda values: (values[position],)
    return itemgetter(*positions)


CPF_KIND = LawKind(record_fields=CPF_RECORD_FIELDS, message_size=1, build=build_cpf, fleet=CPFFleet)
