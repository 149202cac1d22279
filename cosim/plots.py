"""Figures of a run, drawn from its log: each controller type's registry entry picks its own.

Trajectories (the paper's Fig. 2: desired paths and actual trajectories) suit every controller.
The CPF errors are the paper's Fig. 3: cooperation errors theta, along-path speed errors zeta_i
and path-following errors |z1_i| over time; the LOS errors show cross-track errors and the
formation spread that no one holds. Figures are built on
matplotlib's object API with the Agg canvas (no pyplot state, no screen), so batch workers
can draw in parallel. Vessel i keeps matplotlib's colour "Ci", as in the Foxglove scene.

Each figure has a `draw_*(log) -> Figure` that builds it (to inspect, or save elsewhere) and a
`plot_*(log, out) -> out` that draws and saves it as a PNG.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from cosim.errors import CosimError
from cosim.log.reader import RunLog

_DPI = 150


def _color(index: int) -> str:
    return f"C{index % 10}"


def _new_figure(height: float) -> Figure:
    figure = Figure(figsize=(6.4, height), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Figure, out: Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=_DPI)
    return out


def _vessel_field(log: RunLog, vessel_id: str, name: str, figure: str) -> np.ndarray:
    fields = log.vessels[vessel_id]
    if name not in fields:
        raise CosimError(f"{log.path}: run log has no vessel field {name!r}, needed for the {figure}")
    return fields[name]


def _fleet_field(log: RunLog, name: str, figure: str) -> np.ndarray:
    if name not in log.fleet:
        raise CosimError(f"{log.path}: run log has no fleet field {name!r}, needed for the {figure}")
    return log.fleet[name]


def _require_steps(log: RunLog) -> None:
    if len(log.ticks) == 0:
        raise CosimError(f"{log.path}: run log holds no steps to plot")


def _style(axes: Axes, ylabel: str) -> None:
    axes.set_ylabel(ylabel)
    axes.grid(True, linewidth=0.5, alpha=0.6)


def draw_trajectories(log: RunLog) -> Figure:
    """Paper Fig. 2: desired paths dashed, actual trajectories solid, start and end marked, equal axes."""
    _require_steps(log)
    figure = _new_figure(6.0)
    axes = figure.add_subplot()
    handles = []
    for index, vessel_id in enumerate(log.vessel_ids):
        color = _color(index)
        if vessel_id in log.paths:
            path = log.paths[vessel_id]
            axes.plot(path[:, 0], path[:, 1], linestyle="--", linewidth=1.0, color=color)
        x = _vessel_field(log, vessel_id, "x", "trajectory plot")
        y = _vessel_field(log, vessel_id, "y", "trajectory plot")
        axes.plot(x, y, linestyle="-", linewidth=1.6, color=color)
        axes.plot(x[0], y[0], marker="o", markersize=6, color=color, markeredgecolor="black", linestyle="none")
        axes.plot(x[-1], y[-1], marker="s", markersize=5, color=color, markeredgecolor="black", linestyle="none")
        handles.append(Line2D([], [], color=color, linewidth=1.6, label=f"vessel {vessel_id}"))
    handles += [
        Line2D([], [], color="0.35", linestyle="--", linewidth=1.0, label="desired path"),
        Line2D([], [], color="0.35", linestyle="-", linewidth=1.6, label="actual trajectory"),
        Line2D([], [], color="0.35", marker="o", markeredgecolor="black", linestyle="none", label="start"),
        Line2D([], [], color="0.35", marker="s", markeredgecolor="black", linestyle="none", label="end"),
    ]
    axes.set_aspect("equal", adjustable="datalim")
    axes.set_xlabel("x [m]")
    _style(axes, "y [m]")
    axes.set_title("Desired and actual trajectories")
    axes.legend(handles=handles, loc="best", fontsize="small", framealpha=0.9)
    return figure


def draw_cpf_errors(log: RunLog) -> Figure:
    """Paper Fig. 3: theta components, zeta_i and |z1_i| against time, in three stacked panels."""
    _require_steps(log)
    figure = _new_figure(7.2)
    theta_axes, zeta_axes, z1_axes = figure.subplots(3, 1, sharex=True)
    t = log.t

    theta = _fleet_field(log, "theta", "error plot").reshape(len(t), -1)
    for k in range(theta.shape[1]):
        theta_axes.plot(t, theta[:, k], linewidth=1.2, color=_color(k), label=rf"$\theta_{{{k + 1}}}$")
    _style(theta_axes, r"cooperation error $\theta$ [m]")
    theta_axes.legend(loc="upper right", fontsize="small", ncols=min(theta.shape[1], 4))
    theta_axes.set_title("Cooperation, along-path speed and path-following errors")

    for index, vessel_id in enumerate(log.vessel_ids):
        color = _color(index)
        zeta = _vessel_field(log, vessel_id, "zeta", "error plot")
        z1 = _vessel_field(log, vessel_id, "z1", "error plot").reshape(len(t), -1)
        zeta_axes.plot(t, zeta, linewidth=1.2, color=color, label=rf"$\zeta$ of {vessel_id}")
        z1_axes.plot(t, np.linalg.norm(z1, axis=1), linewidth=1.2, color=color, label=rf"$\|z_1\|$ of {vessel_id}")
    _style(zeta_axes, r"speed error $\zeta_i$ [m/s]")
    zeta_axes.legend(loc="upper right", fontsize="small", ncols=min(len(log.vessel_ids), 4))
    # z1 = J^T (eta - eta_d) stacks two positions [m] and a heading [rad].
    _style(z1_axes, r"path error $\|z_{1i}\|$ [m, rad]")
    z1_axes.legend(loc="upper right", fontsize="small", ncols=min(len(log.vessel_ids), 4))
    z1_axes.set_xlabel("time t [s]")
    z1_axes.set_xlim(t[0], t[-1])
    return figure


def draw_los_errors(log: RunLog) -> Figure:
    """Cross-track errors e_i and surge speed errors per vessel, and the formation spread
    max xi - min xi, against time, in three stacked panels."""
    _require_steps(log)
    figure = _new_figure(7.2)
    cross_axes, speed_axes, spread_axes = figure.subplots(3, 1, sharex=True)
    t = log.t
    for index, vessel_id in enumerate(log.vessel_ids):
        color = _color(index)
        cross_axes.plot(t, _vessel_field(log, vessel_id, "e_cross", "error plot"), linewidth=1.2, color=color,
                        label=f"e of {vessel_id}")
        speed_axes.plot(t, _vessel_field(log, vessel_id, "u_err", "error plot"), linewidth=1.2, color=color,
                        label=f"$u_d - u_r$ of {vessel_id}")
    _style(cross_axes, "cross-track error e [m]")
    cross_axes.legend(loc="upper right", fontsize="small", ncols=min(len(log.vessel_ids), 4))
    cross_axes.set_title("Line-of-sight baseline: path errors and formation spread")
    _style(speed_axes, "surge speed error [m/s]")
    speed_axes.legend(loc="upper right", fontsize="small", ncols=min(len(log.vessel_ids), 4))
    spread = _fleet_field(log, "xi_spread", "error plot").reshape(-1)
    spread_axes.plot(t, spread, linewidth=1.2, color="0.2", label=r"$\max_i \xi_i - \min_i \xi_i$")
    _style(spread_axes, r"formation spread [m]")
    spread_axes.legend(loc="upper right", fontsize="small")
    spread_axes.set_xlabel("time t [s]")
    spread_axes.set_xlim(t[0], t[-1])
    return figure


def plot_trajectories(log: RunLog, out: Path) -> Path:
    """`draw_trajectories` saved as a PNG at `out`."""
    return _save(draw_trajectories(log), out)


def plot_cpf_errors(log: RunLog, out: Path) -> Path:
    """`draw_cpf_errors` saved as a PNG at `out`."""
    return _save(draw_cpf_errors(log), out)


def plot_los_errors(log: RunLog, out: Path) -> Path:
    """`draw_los_errors` saved as a PNG at `out`."""
    return _save(draw_los_errors(log), out)
