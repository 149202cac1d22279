"""The line-of-sight baseline (`type: los`) in the framework: integral LOS guidance with PID
surge and heading control, each vessel following its path alone.

It exchanges nothing over the graph, so it shows what the paper's cooperation adds: the same
fleet on the same paths, with nothing holding the vessels in formation. Each vessel's desired
speed is `u_d` times its R, as the CPF's path speed is R v_L. The law itself is `agents.los`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Literal

import numpy as np

from agents.graph import Edge
from agents.los.fleet import LosFleet
from agents.los.law import LosController, LosSettings
from cosim import figures
from cosim.config.fields import NonNegativeNumber, PositiveNumber
from cosim.controllers.measures import effort, run_extent, time_to_converge
from cosim.controllers.spec import ControllerSpec, SummaryTable

if TYPE_CHECKING:
    from cosim.config.scenario import Scenario
    from cosim.log.reader import RunLog

# A vessel counts as settled when it is on its path at its speed.
CROSS_TRACK_TOLERANCE = 0.5  # m
SPEED_TOLERANCE = 0.01  # m/s


class LosSpec(ControllerSpec):
    type: Literal["los"] = "los"
    u_d: PositiveNumber = 0.4
    delta: PositiveNumber = 4.0
    k_s: PositiveNumber = 0.5
    sigma_y: NonNegativeNumber = 0.35
    kp_u: PositiveNumber = 400.0
    ki_u: NonNegativeNumber = 40.0
    kd_u: NonNegativeNumber = 0.0
    kp_psi: PositiveNumber = 300.0
    ki_psi: NonNegativeNumber = 20.0
    kd_psi: NonNegativeNumber = 910.0
    tau_u_max: PositiveNumber = 200.0
    tau_r_max: PositiveNumber = 200.0

    def check_fleet(self, scenario: Scenario) -> None:
        """Any fleet and graph will do: the vessels do not talk."""

    def vessel_settings(self, scenario: Scenario, index: int, plant_parameters: Mapping[str, float] | None) -> LosSettings:
        vessel = scenario.vessels[index]
        gains = self.model_dump(exclude={"type", "u_d"})
        return LosSettings(u_d=self.u_d * vessel.R, gamma0=vessel.initial_controller.gamma, R=vessel.R, **gains)


def fleet(settings: Sequence[LosSettings], edges: Sequence[Edge]) -> LosFleet:
    return LosFleet()


def message_size(settings: LosSettings) -> int:
    return LosController.message_size


def path_speed(settings: LosSettings) -> float:
    return settings.u_d


HISTORY_FIELDS = ("x", "y", "tau", "e_cross", "u_err")  # what metrics and figures read


def metrics(log: RunLog, settings: Sequence[LosSettings] | None) -> dict[str, float]:
    """Cross-track and speed errors per vessel, the fleet's spread along the formation, and the
    time from which every vessel stays on its path at its speed."""
    t = log.t
    result = run_extent(log)
    within = np.ones(t.size, dtype=bool)
    for vessel_id in log.vessel_ids:
        fields = log.vessels[vessel_id]
        cross = np.abs(fields["e_cross"])
        speed = np.abs(fields["u_err"])
        within &= (cross < CROSS_TRACK_TOLERANCE) & (speed < SPEED_TOLERANCE)
        result[f"{vessel_id}.cross_track_final"] = float(cross[-1])
        result[f"{vessel_id}.cross_track_peak"] = float(cross.max())
        result[f"{vessel_id}.speed_error_final"] = float(fields["u_err"][-1])
        result[f"{vessel_id}.effort"] = effort(log, vessel_id)
    spread = log.fleet["xi_spread"].reshape(-1)
    ids = log.vessel_ids
    result["cross_track_final_max"] = max(result[f"{v}.cross_track_final"] for v in ids)
    result["cross_track_peak_max"] = max(result[f"{v}.cross_track_peak"] for v in ids)
    result["xi_spread_final"] = float(spread[-1])
    result["xi_spread_peak"] = float(spread.max())
    result["effort_total"] = sum(result[f"{v}.effort"] for v in ids)
    result["time_to_converge"] = time_to_converge(t, within)
    return result


BATCH_METRICS = {
    "cross_track_final_max": "max |cross-track error| at the end (m)",
    "cross_track_peak_max": "max |cross-track error| peak (m)",
    "xi_spread_final": "formation spread max xi - min xi at the end (m)",
    "time_to_converge": "time to converge (s)",
}


def summary(log: RunLog, values: Mapping[str, float]) -> SummaryTable:
    rows = tuple(
        (v, f"{values[f'{v}.cross_track_final']:.4f}", f"{values[f'{v}.cross_track_peak']:.2f}",
         f"{values[f'{v}.speed_error_final']:+.5f}")
        for v in log.vessel_ids
    )
    settle = values["time_to_converge"]
    settled = (
        "never settled" if math.isnan(settle) else
        f"on the paths (|e| < {CROSS_TRACK_TOLERANCE} m, |u_d - u_r| < {SPEED_TOLERANCE} m/s) from t = {settle:.1f} s"
    )
    return SummaryTable(
        columns=("vessel", "|e| final (m)", "|e| peak (m)", "speed error final (m/s)"),
        rows=rows,
        notes=(f"formation spread max xi - min xi: final {values['xi_spread_final']:.2f} m "
               f"(peak {values['xi_spread_peak']:.2f} m), nothing holds it;  {settled}",),
    )


FIGURES = (figures.trajectories, figures.los_errors)  # trajectories; errors and spread
