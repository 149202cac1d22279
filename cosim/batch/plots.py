"""Figures that compare the cases of a batch, drawn from its results table.

One figure per swept axis: the key metrics against that axis's values, one line per
combination of the other axes (or every case as a point, with the median per value, when
there are too many combinations to tell apart). A grid of exactly two axes also gets heat
maps, the clearest answer to "where does it break" over a plane such as current speed x
direction. A run that never converged is drawn at the run's length, marked as such.
Matplotlib's object API on the Agg canvas: no pyplot state, no screen.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from cosim.batch.loading import Batch
from cosim.batch.spec import BASE_AXIS
from cosim.batch.worker import OK
from cosim.controllers.registry import CONTROLLER_TYPES

# The fleet-wide metrics every controller type names for comparing cases, with their labels.
METRICS = {
    name: label for kind in CONTROLLER_TYPES.values() for name, label in kind.batch_metrics.items()
} | {"effort_total": "control effort, sum of tau^2 dt"}
NEVER = "time_to_converge"
MAX_LINES = 8
LOG_SPAN = 100.0  # a positive metric spanning more than this ratio is drawn on a log scale
_DPI = 120
_HEAT = colormaps["viridis"].with_extremes(bad="0.85")  # grey: no value (failed, never, not run)


def _save(figure: Figure, out: Path) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(figure)
    figure.savefig(out, dpi=_DPI)
    return out


def _numeric(values: pd.Series) -> bool:
    return all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in values)


def _labels(table: pd.DataFrame, axis: str) -> dict:
    """Tick label of each value of a categorical axis; base files also show their fleet size."""
    labels = {}
    for value in pd.unique(table[axis]):
        text = Path(value).stem if axis == BASE_AXIS else str(value)
        if axis == BASE_AXIS:
            sizes = table.loc[table[axis] == value, "vessels"].dropna()
            if len(sizes):
                text += f" ({int(sizes.iloc[0])} vessels)"
        labels[value] = text
    return labels


def _positions(table: pd.DataFrame, axis: str) -> tuple[pd.Series, dict | None]:
    """x of every row, and the tick labels for a categorical axis (None when numeric)."""
    if _numeric(table[axis]):
        return table[axis].astype(float), None
    labels = _labels(table, axis)
    order = {value: i for i, value in enumerate(labels)}
    return table[axis].map(order).astype(float), labels


def _never_converged(table: pd.DataFrame, metric: str) -> pd.Series:
    """Successful rows to mark as never converged (drawn at the run's length, off the lines)."""
    if metric != NEVER:
        return pd.Series(False, index=table.index)
    return (table["status"] == OK) & table[metric].isna()


def _wide(values: pd.Series) -> bool:
    """Positive values over more than LOG_SPAN: a log scale shows them better."""
    finite = values[np.isfinite(values)]
    return bool(len(finite)) and bool((finite > 0).all()) and finite.max() / finite.min() > LOG_SPAN


def _group_label(others: Sequence[str], key: tuple) -> str:
    return ", ".join(f"{axis.rsplit('.', 1)[-1]}={value}" for axis, value in zip(others, key))


def _axis_panel(
    ax: Axes, table: pd.DataFrame, axis: str, others: list[str], metric: str, connect: bool, log_x: bool
) -> None:
    x, labels = _positions(table, axis)
    y = table[metric].astype(float)
    never = _never_converged(table, metric)
    done = table[table["status"] == OK]
    groups = (
        [(key, frame.index) for key, frame in done.groupby(others, sort=False, dropna=False)]
        if others else [((), done.index)]
    )
    if len(groups) <= MAX_LINES:
        for i, (key, rows) in enumerate(groups):
            order = x[rows].sort_values().index
            style = "o-" if connect else "o"
            ax.plot(x[order], y[order], style, color=f"C{i}", ms=4, label=_group_label(others, key) or None)
    else:
        ax.plot(x[done.index], y[done.index], "o", color="C0", ms=3, alpha=0.5)
        median = y[done.index].groupby(x[done.index]).median()
        ax.plot(median.index, median.values, "-", color="k", lw=1.5, label="median")
    if never.any():
        ax.plot(x[never], table.loc[never, "duration"], "x", color="red", ms=8, mew=2, label="never converged")
    failed = table["status"] != OK
    if failed.any():  # at the foot of the panel: a failed run has no metrics
        ax.plot(x[failed], [0.03] * int(failed.sum()), "v", color="k", ms=7,
                transform=ax.get_xaxis_transform(), label="run failed")
    if labels is not None:
        ax.set_xticks(range(len(labels)), list(labels.values()), rotation=20, ha="right")
    if _wide(y):
        ax.set_yscale("log")
    if labels is None and (log_x or _wide(x)):
        ax.set_xscale("log")
    ax.set_xlabel(axis)
    ax.set_ylabel(METRICS[metric])
    ax.grid(True, alpha=0.3)


def plot_axis(
    table: pd.DataFrame, others: list[str], axis: str, out: Path, title: str,
    connect: bool = True, log_x: bool = False,
) -> Path:
    """Key metrics against `axis`, one line per combination of the `others` axes' values
    (points only, unless `connect`: random draws of several axes make no line); a log x
    axis when `log_x` (log-uniform draws) or when the values span decades."""
    metrics = [m for m in METRICS if m in table.columns]
    columns = 3
    rows = math.ceil(len(metrics) / columns)
    figure = Figure(figsize=(5 * columns, 3.6 * rows), layout="constrained")
    panels = figure.subplots(rows, columns, squeeze=False).ravel()
    for ax, metric in zip(panels, metrics):
        _axis_panel(ax, table, axis, others, metric, connect, log_x)
    for ax in panels[len(metrics):]:
        ax.set_visible(False)
    handles, names = panels[0].get_legend_handles_labels()
    for ax in panels[1:len(metrics)]:  # "never converged" appears only in its own panel
        for handle, name in zip(*ax.get_legend_handles_labels()):
            if name not in names:
                handles.append(handle)
                names.append(name)
    if names:
        figure.legend(handles, names, loc="outside right upper", fontsize="small")
    figure.suptitle(f"{title}: metrics against {axis}")
    return _save(figure, out)


def _cell_text(value: float, status: str | None, never: bool) -> str:
    if status is None:
        return ""
    if status != OK:
        return "failed"
    return "never" if never else ("-" if not np.isfinite(value) else f"{value:.3g}")


def _norm(finite: np.ndarray) -> Normalize:
    if not finite.size:
        return Normalize(0.0, 1.0)
    if (finite > 0).all() and finite.max() / finite.min() > LOG_SPAN:
        return LogNorm(finite.min(), finite.max())
    return Normalize(finite.min(), finite.max())


def plot_heatmaps(table: pd.DataFrame, rows_axis: str, columns_axis: str, out: Path, title: str) -> Path:
    metrics = [m for m in METRICS if m in table.columns]
    row_values = list(pd.unique(table[rows_axis]))
    column_values = list(pd.unique(table[columns_axis]))
    if _numeric(table[rows_axis]):
        row_values.sort()
    if _numeric(table[columns_axis]):
        column_values.sort()
    row_labels = _labels(table, rows_axis)
    column_labels = _labels(table, columns_axis)
    columns = 3
    figure = Figure(figsize=(5.2 * columns, 4.2 * math.ceil(len(metrics) / columns)), layout="constrained")
    panels = figure.subplots(math.ceil(len(metrics) / columns), columns, squeeze=False).ravel()
    for ax, metric in zip(panels, metrics):
        grid = np.full((len(row_values), len(column_values)), np.nan)
        status = np.full(grid.shape, None, dtype=object)  # None: the case has not run (yet)
        never = np.zeros_like(grid, dtype=bool)
        for _, row in table.iterrows():
            i, j = row_values.index(row[rows_axis]), column_values.index(row[columns_axis])
            grid[i, j] = row[metric]
            status[i, j] = row["status"]
            never[i, j] = metric == NEVER and row["status"] == OK and not np.isfinite(row[metric])
        norm = _norm(grid[np.isfinite(grid)])
        image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=_HEAT, norm=norm)
        for (i, j), value in np.ndenumerate(grid):
            dark = np.isfinite(value) and norm(value) < 0.6
            text = _cell_text(value, status[i, j], never[i, j])
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color="w" if dark else "k")
        ax.set_xticks(range(len(column_values)), [column_labels[v] for v in column_values], rotation=20, ha="right")
        ax.set_yticks(range(len(row_values)), [row_labels[v] for v in row_values])
        ax.set_xlabel(columns_axis)
        ax.set_ylabel(rows_axis)
        ax.set_title(METRICS[metric], fontsize="medium")
        figure.colorbar(image, ax=ax, shrink=0.8)
    for ax in panels[len(metrics):]:
        ax.set_visible(False)
    figure.suptitle(f"{title}: {rows_axis} x {columns_axis} (grey: no value)")
    return _save(figure, out)


def plot_batch(table: pd.DataFrame, batch: Batch, folder: Path) -> list[Path]:
    """Every comparison figure of the batch's cases, as PNGs in `folder` (failed cases are
    marked where they sit on the axes)."""
    sweep = batch.spec.sweep
    if not (table["status"] == OK).any() or not batch.axes:
        return []
    table = table.reset_index(drop=True)
    # Grid axes vary independently; zipped or randomly drawn axes move with their block,
    # so an axis's lines follow every axis outside its block (and the other grid axes).
    blocks = [list(block) for block in (sweep.zip, sweep.random and sweep.random.axes) if block]
    blocks += [[axis] for axis in sweep.grid or ()]
    figures = []
    for axis in batch.axes:
        block = next(block for block in blocks if axis in block)
        others = [other for other in batch.axes if other not in block]
        drawn = sweep.random.axes.get(axis) if sweep.random is not None else None
        figures.append(plot_axis(
            table, others, axis, folder / f"axis-{axis}.png", batch.name,
            connect=drawn is None, log_x=drawn is not None and drawn.loguniform is not None,
        ))
    if sweep.grid is not None and len(sweep.grid) == 2 and sweep.zip is None and sweep.random is None:
        first, second = sweep.grid
        figures.append(plot_heatmaps(table, first, second, folder / f"heatmap-{first}-{second}.png", batch.name))
    return figures
