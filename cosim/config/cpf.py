"""Settings of the paper's cooperative path-following controller (`type: cpf`).

Every default is the paper's section-7 value (NOTES.md, "The paper's example"), so a scenario
that only lists vessels and paths runs the paper's controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import BeforeValidator, Field

from cosim.config.controllers import ControllerSpec, register_controller
from cosim.config.fields import (
    Diagonal3,
    NonNegativeNumber,
    Number,
    PerVessel,
    PositiveNumber,
    StrictModel,
    expected,
    fixed_list,
    is_number,
    located,
)
from agents.errors import ControllerSettingsError

if TYPE_CHECKING:
    from cosim.config.scenario import Scenario

Triple = tuple[float, float, float]
Quadruple = tuple[float, float, float, float]


def _sigma(value: object) -> object:
    if not (
        isinstance(value, (list, tuple))
        and len(value) == 3
        and all(is_number(x) for x in value)
        and value[0] > 0
        and value[1] > 0
        and value[2] == 0
    ):
        raise expected(
            "a list of 3 numbers [s1, s2, 0] with s1, s2 > 0 (the current has no yaw component)"
        )
    return value


SigmaDiagonal = Annotated[tuple[Number, Number, Number], BeforeValidator(_sigma)]
GammaDiagonal = fixed_list(4, "a list of 4 positive numbers", lambda x: x > 0)


class CpfGains(StrictModel):
    """Diagonal gains (a scalar c means c * I). E, B, D hold e_i, b_i, d_i per vessel."""

    K1: Diagonal3 = 0.0375
    K2: Diagonal3 = 200.0
    Sigma: SigmaDiagonal = (1.0e-3, 1.0e-3, 0.0)
    Gamma: GammaDiagonal = (50.0, 100.0, 100.0, 100.0)
    E: PerVessel = 0.1
    B: PerVessel = 1.0
    D: PerVessel = 0.01


class NominalModel(StrictModel):
    """What the controller knows of the vessel: M = diag(m_u, m_v, I_r), phi_k = (X_u, N_r)."""

    m_u: PositiveNumber = 421.8
    m_v: PositiveNumber = 1008.1
    I_r: PositiveNumber = 690.5
    X_u: Number = -0.5
    N_r: Number = -0.26


class TruthPhiU(StrictModel):
    """True phi_u = (X_|u|u, Y_uv, Y_ur, N_|r|r): only for drawing initial estimates and for
    evaluation (V_c, estimate errors); the controller never sees it."""

    X_uu: Number = -23.1
    Y_uv: Number = -926.0
    Y_ur: Number = 227.6
    N_rr: Number = -1764.2

    def values(self) -> Quadruple:
        return (self.X_uu, self.Y_uv, self.Y_ur, self.N_rr)


class EstimateDraw(StrictModel):
    """Estimates left null on a vessel start this relative error off the truth, sign drawn."""

    relative_error: NonNegativeNumber = 0.3


@dataclass(frozen=True)
class CpfVesselSettings:
    """One vessel's controller settings, every gain as its diagonal."""

    v_L: float
    R: float
    K1: Triple
    K2: Triple
    Sigma: Triple
    Gamma: Quadruple
    e: float
    b: float
    d: float
    model: NominalModel
    gamma0: float
    gamma_dot0: float
    nu_c_hat0: tuple[float, float]
    phi_hat0: Quadruple

    @property
    def v_d(self) -> float:
        """Desired path speed R_i v_L."""
        return self.R * self.v_L


def _diagonal3(value: float | tuple[float, ...]) -> Triple:
    return (value, value, value) if isinstance(value, float) else tuple(value)


def _per_vessel(value: float | tuple[float, ...], index: int) -> float:
    return value if isinstance(value, float) else value[index]


@register_controller
class CpfController(ControllerSpec):
    type: Literal["cpf"] = "cpf"
    v_L: PositiveNumber = 0.4
    gains: CpfGains = Field(default_factory=CpfGains)
    model: NominalModel = Field(default_factory=NominalModel)
    truth_phi_u: TruthPhiU = Field(default_factory=TruthPhiU)
    initial_estimates: EstimateDraw = Field(default_factory=EstimateDraw)

    def check_fleet(self, scenario: Scenario) -> None:
        count = len(scenario.vessels)
        for name in ("E", "B", "D"):
            value = getattr(self.gains, name)
            if isinstance(value, tuple) and len(value) != count:
                raise located(
                    f"expected a positive number or a list of {count} (one per vessel), "
                    f"got a list of {len(value)}",
                    ("controller", "gains", name),
                )
        from agents.graph import require_connected

        try:
            require_connected(count, scenario.edge_indices())
        except ControllerSettingsError as error:
            legend = ", ".join(f"{i} = {v.id}" for i, v in enumerate(scenario.vessels))
            raise located(f"{error} (vessel numbers: {legend})", ("graph",)) from None

    def initial_estimates_of(self, scenario: Scenario, index: int) -> tuple[tuple[float, float], Quadruple]:
        """(nu_c_hat(0), phi_hat(0)) of vessel `index`: as stated, or drawn from the seed."""
        stated = scenario.vessels[index].initial_estimates
        if stated is not None:
            return stated.nu_c_hat, stated.phi_hat
        from agents.cpf.law import estimate_signs, initial_estimates

        nu_c_hat0, phi_hat0 = initial_estimates(
            (scenario.current.u_c, scenario.current.v_c), self.truth_phi_u.values(),
            self.initial_estimates.relative_error, estimate_signs(scenario.seed, index),
        )
        return tuple(nu_c_hat0.tolist()), tuple(phi_hat0.tolist())

    def vessel_settings(self, scenario: Scenario, index: int) -> CpfVesselSettings:
        vessel = scenario.vessels[index]
        gamma_dot0 = vessel.initial_controller.gamma_dot
        nu_c_hat0, phi_hat0 = self.initial_estimates_of(scenario, index)
        return CpfVesselSettings(
            v_L=self.v_L,
            R=vessel.R,
            K1=_diagonal3(self.gains.K1),
            K2=_diagonal3(self.gains.K2),
            Sigma=tuple(self.gains.Sigma),
            Gamma=tuple(self.gains.Gamma),
            e=_per_vessel(self.gains.E, index),
            b=_per_vessel(self.gains.B, index),
            d=_per_vessel(self.gains.D, index),
            model=self.model,
            gamma0=vessel.initial_controller.gamma,
            gamma_dot0=vessel.R * self.v_L if gamma_dot0 is None else gamma_dot0,
            nu_c_hat0=nu_c_hat0,
            phi_hat0=phi_hat0,
        )
