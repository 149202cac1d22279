"""One vessel's CPF controller settings as plain values: what the framework resolves a scenario
to, and all the controller library needs to build the vessel's law."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from agents.cpf.model import NominalModel

#: What the law uses for a neighbour's xi_j between fresh messages (docs/cpf-law.md, "Links"):
#: "hold" the last received value, carried by the own progress since it was sent; "predict" it
#: extrapolated by the neighbour's own rate xi_dot_j, sent along with it; "event" as predict,
#: but each vessel sends only when its xi departs from that prediction by more than a threshold
#: (or a heartbeat is due), so the exchange rate adapts to need.
NeighbourData = Literal["hold", "predict", "event"]

Triple = tuple[float, float, float]
Quadruple = tuple[float, float, float, float]


@dataclass(frozen=True)
class EvaluationTruth:
    """The true current (u_c, v_c) and uncertain parameters phi_u = (X_|u|u, Y_uv, Y_ur, N_|r|r)
    of the vessel's plant. It scores the estimates (V3 and the estimate errors in the log);
    the control law never sees it."""

    current: tuple[float, float]
    phi_u: Quadruple


@dataclass(frozen=True)
class CpfVesselSettings:
    """Gains as their diagonals; e, b, d are this vessel's entries of E, B, D."""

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
    truth: EvaluationTruth | None  # None when the plant's parameters are unknown here
    neighbour_data: NeighbourData = "hold"
    #: "event": send when |xi - predicted xi| > event_threshold (units of xi), and at the latest
    #: heartbeat_ticks ticks after the last message sent
    event_threshold: float = 0.0
    heartbeat_ticks: int = 1

    @property
    def v_d(self) -> float:
        """Desired path speed R_i v_L."""
        return self.R * self.v_L

    @property
    def message_size(self) -> int:
        """Floats per message: xi, and with "predict" or "event" its rate xi_dot = gamma_dot / R."""
        return 1 if self.neighbour_data == "hold" else 2
