"""The paper's cooperative path-following controller (`type: cpf`) in the framework: its
scenario section, and how a run of it is measured, summarised and drawn.

Every default is the paper's section-7 value, so a scenario that only lists vessels and paths
runs the paper's controller. The law itself is `agents.cpf`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import BeforeValidator, Field

from agents.cpf.fleet import CpfFleet
from agents.cpf.law import estimate_signs, initial_estimates
from agents.cpf.model import PAPER_VESSEL, NominalModel
from agents.cpf.settings import CpfVesselSettings, EvaluationTruth, NeighbourData
from agents.errors import ControllerSettingsError
from agents.graph import Edge, require_connected
from cosim import figures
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
from cosim.config.messages import show
from cosim.controllers.measures import effort, link_measures, link_notes, run_extent, time_to_converge
from cosim.controllers.spec import ControllerSpec, SummaryTable
from cosim.errors import ConfigError

if TYPE_CHECKING:
    from cosim.config.scenario import Scenario
    from cosim.log.reader import RunLog

# The cooperation gains given per vessel: one number for all, or a list of one per vessel.
PER_VESSEL_GAINS = ("E", "B", "D")

# The plant parameters phi_u = (X_|u|u, Y_uv, Y_ur, N_|r|r) are read by these names.
PHI_U_PARAMETERS = ("X_uu", "Y_uv", "Y_ur", "N_rr")

# A vessel counts as converged when it is on its path, at its speed and in formation.
Z1_TOLERANCE = 0.5  # |z1| (m, rad mixed as in the paper's Fig. 3)
ZETA_TOLERANCE = 0.01  # m/s
THETA_TOLERANCE = 0.05  # |theta|, units of xi (m of the leader's path)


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


class CpfGainsSpec(StrictModel):
    """Diagonal gains (a scalar c means c * I). E, B, D hold e_i, b_i, d_i per vessel."""

    K1: Diagonal3 = 0.0375
    K2: Diagonal3 = 200.0
    Sigma: SigmaDiagonal = (1.0e-3, 1.0e-3, 0.0)
    Gamma: GammaDiagonal = (50.0, 100.0, 100.0, 100.0)
    E: PerVessel = 0.1
    B: PerVessel = 1.0
    D: PerVessel = 0.01


class NominalModelSpec(StrictModel):
    """What the controller knows of the vessel: M = diag(m_u, m_v, I_r), phi_k = (X_u, N_r)."""

    m_u: PositiveNumber = PAPER_VESSEL.m_u
    m_v: PositiveNumber = PAPER_VESSEL.m_v
    I_r: PositiveNumber = PAPER_VESSEL.I_r
    X_u: Number = PAPER_VESSEL.X_u
    N_r: Number = PAPER_VESSEL.N_r

    def value(self) -> NominalModel:
        return NominalModel(self.m_u, self.m_v, self.I_r, self.X_u, self.N_r)


class EstimateDraw(StrictModel):
    """Estimates left null on a vessel start this relative error off the plant's true values
    (its current and its phi_u parameters), sign drawn from the seed."""

    relative_error: NonNegativeNumber = 0.3


def _diagonal3(value: float | tuple[float, ...]) -> tuple[float, float, float]:
    return (value, value, value) if isinstance(value, float) else tuple(value)


def _per_vessel(value: float | tuple[float, ...], index: int) -> float:
    return value if isinstance(value, float) else value[index]


def evaluation_truth(scenario: Scenario, plant_parameters: Mapping[str, float] | None) -> EvaluationTruth | None:
    """The plant's true current and phi_u, when its parameters are known and name them all."""
    if plant_parameters is None or not all(name in plant_parameters for name in PHI_U_PARAMETERS):
        return None
    phi_u = tuple(float(plant_parameters[name]) for name in PHI_U_PARAMETERS)
    return EvaluationTruth((scenario.current.u_c, scenario.current.v_c), phi_u)


class EventSpec(StrictModel):
    """Event-triggered sending (`neighbour_data: event`, docs/cpf-law.md, "Links"): a vessel
    sends (xi, xi_dot) when its xi departs from what its neighbours extrapolate from its last
    message by more than `threshold` (units of xi, m of the leader's path), and at the latest
    `heartbeat` seconds (a multiple of time.step) after its last message."""

    threshold: NonNegativeNumber = 0.01
    heartbeat: PositiveNumber = 2.0

    def heartbeat_ticks(self, step: float) -> int:
        """The heartbeat in ticks of `step` s (`check_fleet` makes sure it is a whole number)."""
        return round(self.heartbeat / step)


class CpfSpec(ControllerSpec):
    type: Literal["cpf"] = "cpf"
    v_L: PositiveNumber = 0.4
    gains: CpfGainsSpec = Field(default_factory=CpfGainsSpec)
    model: NominalModelSpec = Field(default_factory=NominalModelSpec)
    initial_estimates: EstimateDraw = Field(default_factory=EstimateDraw)
    #: What the law uses for a neighbour's xi_j without a fresh message (docs/cpf-law.md,
    #: "Links"): hold the last one (carried by the own progress), or predict it from the
    #: neighbour's xi_dot, sent along (2 floats a message), or predict it and send only when
    #: the own xi departs from that prediction (event, settings in `event`). Left out of the
    #: resolved scenario at its default, so that the scenarios (and case ids) from before the
    #: key stay as they were; `event` likewise.
    neighbour_data: NeighbourData = Field(default="hold", exclude_if=lambda v: v == "hold")
    event: EventSpec = Field(default_factory=EventSpec, exclude_if=lambda v: v == EventSpec())

    FLEET_WIDE: ClassVar[Mapping[str, str]] = {
        "v_L": "the leader's reference speed, the same for every vessel (their xi all follow it)",
        "neighbour_data": "what the fleet's messages carry, the same for every vessel",
        "event": "when the fleet's vessels send, the same for every vessel",
    }

    def check_vessel_override(self, override: Mapping[str, Any]) -> None:
        gains = override.get("gains")
        if not isinstance(gains, Mapping):
            return
        for name in PER_VESSEL_GAINS:
            value = gains.get(name)
            if isinstance(value, (list, tuple)):
                raise located(
                    f"expected a positive number (this vessel's own {name.lower()}_i; a list of one per "
                    f"vessel belongs in controller.gains.{name}), got {show(value)}",
                    ("gains", name),
                )

    def check_fleet(self, scenario: Scenario) -> None:
        step = scenario.time.step
        ticks = self.event.heartbeat_ticks(step)
        if ticks < 1 or abs(self.event.heartbeat / step - ticks) > 1e-9 * ticks:
            raise located(
                f"expected a positive multiple of time.step = {step:g} s, got {self.event.heartbeat:g} s",
                ("controller", "event", "heartbeat"),
            )
        count = len(scenario.vessels)
        for name in PER_VESSEL_GAINS:
            value = getattr(self.gains, name)
            if isinstance(value, tuple) and len(value) != count:
                raise located(
                    f"expected a positive number or a list of {count} (one per vessel), "
                    f"got a list of {len(value)}",
                    ("controller", "gains", name),
                )
        try:
            require_connected(count, scenario.edge_indices())
        except ControllerSettingsError as error:
            legend = ", ".join(f"{i} = {v.id}" for i, v in enumerate(scenario.vessels))
            raise located(f"{error} (vessel numbers: {legend})", ("graph",)) from None

    def _initial_estimates(
        self, scenario: Scenario, index: int, truth: EvaluationTruth | None
    ) -> tuple[tuple[float, float], tuple[float, float, float, float]]:
        """(nu_c_hat(0), phi_hat(0)) of vessel `index`: as stated, or drawn off the plant's truth."""
        vessel = scenario.vessels[index]
        if vessel.initial_estimates is not None:
            return vessel.initial_estimates.nu_c_hat, vessel.initial_estimates.phi_hat
        if truth is None:
            raise ConfigError(
                f"vessels[{index}] ({vessel.id}): initial_estimates: expected nu_c_hat and phi_hat, "
                f"because its plant's parameters {', '.join(PHI_U_PARAMETERS)} are unknown here, so "
                "estimates cannot be drawn off them"
            )
        nu_c_hat0, phi_hat0 = initial_estimates(
            truth.current, truth.phi_u,
            self.initial_estimates.relative_error, estimate_signs(scenario.seed, index),
        )
        return tuple(nu_c_hat0.tolist()), tuple(phi_hat0.tolist())

    def vessel_settings(
        self, scenario: Scenario, index: int, plant_parameters: Mapping[str, float] | None
    ) -> CpfVesselSettings:
        vessel = scenario.vessels[index]
        truth = evaluation_truth(scenario, plant_parameters)
        gamma_dot0 = vessel.initial_controller.gamma_dot
        nu_c_hat0, phi_hat0 = self._initial_estimates(scenario, index, truth)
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
            model=self.model.value(),
            gamma0=vessel.initial_controller.gamma,
            gamma_dot0=vessel.R * self.v_L if gamma_dot0 is None else gamma_dot0,
            nu_c_hat0=nu_c_hat0,
            phi_hat0=phi_hat0,
            truth=truth,
            neighbour_data=self.neighbour_data,
            event_threshold=self.event.threshold,
            heartbeat_ticks=self.event.heartbeat_ticks(scenario.time.step),
        )


def fleet(settings: Sequence[CpfVesselSettings], edges: Sequence[Edge]) -> CpfFleet:
    return CpfFleet(len(settings), edges, [s.d for s in settings], [s.e for s in settings])


HISTORY_FIELDS = ("x", "y", "tau", "z1", "zeta", "nu_c_hat", "phi_hat")  # what metrics and figures read


def metrics(log: RunLog, settings: Sequence[CpfVesselSettings] | None) -> dict[str, float]:
    """Final and peak errors, convergence time, effort and estimates: what Theorem 1 promises.

    Estimate errors need the plant's truth: the current as a distance (m/s), the damping
    parameters as the relative error |phi_hat - phi_u| / |phi_u|.
    """
    t = log.t
    result = run_extent(log)
    truths = [None] * len(log.vessel_ids) if settings is None else [s.truth for s in settings]
    within = np.ones(t.size, dtype=bool)
    for vessel_id, truth in zip(log.vessel_ids, truths):
        fields = log.vessels[vessel_id]
        z1 = np.linalg.norm(fields["z1"], axis=1)
        zeta = np.abs(fields["zeta"])
        within &= (z1 < Z1_TOLERANCE) & (zeta < ZETA_TOLERANCE)
        result[f"{vessel_id}.z1_final"] = float(z1[-1])
        result[f"{vessel_id}.z1_peak"] = float(z1.max())
        result[f"{vessel_id}.zeta_final"] = float(fields["zeta"][-1])
        result[f"{vessel_id}.effort"] = effort(log, vessel_id)
        nu_c_hat = fields["nu_c_hat"][-1]
        result[f"{vessel_id}.u_c_hat"] = float(nu_c_hat[0])
        result[f"{vessel_id}.v_c_hat"] = float(nu_c_hat[1])
        if truth is not None:
            result[f"{vessel_id}.current_error"] = float(np.hypot(*(nu_c_hat - np.asarray(truth.current))))
            phi_u = np.asarray(truth.phi_u)
            result[f"{vessel_id}.phi_error"] = float(np.linalg.norm(fields["phi_hat"][-1] - phi_u) / np.linalg.norm(phi_u))
    theta = np.linalg.norm(log.fleet["theta"], axis=1) if "theta" in log.fleet else np.zeros(t.size)
    within &= theta < THETA_TOLERANCE
    ids = log.vessel_ids
    result["z1_final_max"] = max(result[f"{v}.z1_final"] for v in ids)
    result["z1_peak_max"] = max(result[f"{v}.z1_peak"] for v in ids)
    result["theta_final"] = float(theta[-1])
    result["theta_peak"] = float(theta.max())
    result["zeta_final_max"] = max(abs(result[f"{v}.zeta_final"]) for v in ids)
    result["effort_total"] = sum(result[f"{v}.effort"] for v in ids)
    for name in ("current_error", "phi_error"):
        if all(f"{v}.{name}" in result for v in ids):
            result[f"{name}_max"] = max(result[f"{v}.{name}"] for v in ids)
    result["time_to_converge"] = time_to_converge(t, within)
    result |= link_measures(log, settings[0].message_size if settings else None)
    return result


BATCH_METRICS = {
    "z1_final_max": "max |z1| at the end (m)",
    "z1_peak_max": "max |z1| peak (m)",
    "theta_final": "|theta| at the end",
    "theta_peak": "|theta| peak",
    "time_to_converge": "time to converge (s)",
    "current_error_max": "max current estimate error (m/s)",
    "link_sent_rate": "messages sent per second per edge",
    "link_delivered_rate": "messages delivered per second per edge",
}


def summary(log: RunLog, values: Mapping[str, float]) -> SummaryTable:
    rows = tuple(
        (
            v, f"{values[f'{v}.z1_final']:.4f}", f"{values[f'{v}.z1_peak']:.2f}",
            f"{values[f'{v}.zeta_final']:+.5f}", f"{values[f'{v}.u_c_hat']:+.4f}", f"{values[f'{v}.v_c_hat']:+.4f}",
        )
        for v in log.vessel_ids
    )
    converge = values["time_to_converge"]
    converged = (
        "never converged" if math.isnan(converge) else
        f"converged (|z1| < {Z1_TOLERANCE} m, |zeta| < {ZETA_TOLERANCE} m/s, |theta| < {THETA_TOLERANCE}) from t = {converge:.1f} s"
    )
    return SummaryTable(
        columns=("vessel", "|z1| final (m)", "|z1| peak (m)", "zeta final (m/s)", "u_c hat", "v_c hat"),
        rows=rows,
        notes=(
            f"|theta| final {values['theta_final']:.4f} (peak {values['theta_peak']:.2f});  {converged}",
            *link_notes(values),
        ),
    )


FIGURES = (figures.trajectories, figures.cpf_errors)  # the paper's Fig. 2 and Fig. 3


def path_speed(settings: CpfVesselSettings) -> float:
    return settings.v_d


def skips_messages(settings: CpfVesselSettings) -> bool:
    return settings.neighbour_data == "event"
