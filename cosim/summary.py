"""What a run achieved, read off its log: the figures the paper's Theorem 1 promises.

The same metrics feed the summary table of `cosim run` and the results table of a batch.
"""

from __future__ import annotations

import math

import numpy as np

from cosim.log.reader import RunLog

# A vessel counts as converged when it is on its path, at its speed and in formation.
Z1_TOLERANCE = 0.5  # |z1| (m, rad mixed as in the paper's Fig. 3)
ZETA_TOLERANCE = 0.01  # m/s
THETA_TOLERANCE = 0.05  # |theta|, units of xi (m of the leader's path)


def time_to_converge(t: np.ndarray, within: np.ndarray) -> float:
    """First time from which `within` stays true to the end of the run (nan if never)."""
    if within.size == 0 or not within[-1]:
        return math.nan
    outside = np.flatnonzero(~within)
    return float(t[0] if outside.size == 0 else t[outside[-1] + 1])


def run_metrics(
    log: RunLog,
    true_current: tuple[float, float] | None = None,
    true_phi_u: tuple[float, ...] | None = None,
) -> dict[str, float]:
    """Flat metrics of one run (final and peak errors, convergence time, effort, estimates).

    Estimate errors need the truth, which only the scenario knows: the current as a distance
    (m/s), the damping parameters as the relative error |phi_hat - phi_u| / |phi_u|.
    """
    t = log.t
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    metrics: dict[str, float] = {"ticks": float(t.size), "duration": float(t[-1] - t[0]) if t.size else 0.0}
    within = np.ones(t.size, dtype=bool)
    for vessel_id, fields in log.vessels.items():
        z1 = np.linalg.norm(fields["z1"], axis=1)
        zeta = np.abs(fields["zeta"])
        tau = fields["tau"]
        within &= (z1 < Z1_TOLERANCE) & (zeta < ZETA_TOLERANCE)
        metrics[f"{vessel_id}.z1_final"] = float(z1[-1])
        metrics[f"{vessel_id}.z1_peak"] = float(z1.max())
        metrics[f"{vessel_id}.zeta_final"] = float(fields["zeta"][-1])
        metrics[f"{vessel_id}.effort"] = float(np.sum(tau**2) * dt)
        nu_c_hat = fields["nu_c_hat"][-1]
        metrics[f"{vessel_id}.u_c_hat"] = float(nu_c_hat[0])
        metrics[f"{vessel_id}.v_c_hat"] = float(nu_c_hat[1])
        if true_current is not None:
            metrics[f"{vessel_id}.current_error"] = float(np.hypot(*(nu_c_hat - np.asarray(true_current))))
        if true_phi_u is not None:
            truth = np.asarray(true_phi_u)
            metrics[f"{vessel_id}.phi_error"] = float(np.linalg.norm(fields["phi_hat"][-1] - truth) / np.linalg.norm(truth))
    theta = np.linalg.norm(log.fleet["theta"], axis=1) if "theta" in log.fleet else np.zeros(t.size)
    within &= theta < THETA_TOLERANCE
    z1_all = [metrics[f"{v}.z1_final"] for v in log.vessels]
    metrics["z1_final_max"] = max(z1_all)
    metrics["z1_peak_max"] = max(metrics[f"{v}.z1_peak"] for v in log.vessels)
    metrics["theta_final"] = float(theta[-1])
    metrics["theta_peak"] = float(theta.max())
    metrics["zeta_final_max"] = max(abs(metrics[f"{v}.zeta_final"]) for v in log.vessels)
    metrics["effort_total"] = sum(metrics[f"{v}.effort"] for v in log.vessels)
    if true_current is not None:
        metrics["current_error_max"] = max(metrics[f"{v}.current_error"] for v in log.vessels)
    if true_phi_u is not None:
        metrics["phi_error_max"] = max(metrics[f"{v}.phi_error"] for v in log.vessels)
    metrics["time_to_converge"] = time_to_converge(t, within)
    return metrics
